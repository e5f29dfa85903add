"""Faulty frames are counted and ignored; the last good command holds.

After valid 1 deg commands (cycles 0..9, counters 0..9) the emulator stops commanding and,
before SYNC 50, injects: TVC_CMD with a bad CRC (3 deg), TVC_CMD with a repeated counter and a
valid CRC (3 deg), an unknown ID (0x555), TVC_CMD with DLC 5, SYNC with DLC 0 and with DLC 2
(wrong DLC: must not step the clock, so no telemetry may follow them), then seeded random junk
on cycles 60..64 (unknown standard and extended IDs of random length, TVC_CMD of random bytes
with a wrong CRC). At cycle 400 a new valid command, 1.5 deg with the counter continuing (10),
must be accepted again.

Expectations: the contract's receive rules applied to the frames sent (tvc_peer.contract) and
the closed loop predicted from the config; none comes from the simulator's output.
"""

import random

import numpy as np

from tvc_peer.analysis import LoopDesign, step_figures
from tvc_peer.contract import SimRxModel
from tvc_peer.e2e import E2EProfile
from tvc_peer.fc_emulator import FcEmulator, RawFrame

CYCLES = 600
GOOD_UNTIL = 10          # valid 1 deg commands in cycles 0..9 (counters 0..9)
INJECT_AT = 50
JUNK_CYCLES = range(60, 65)
NEW_CMD_AT = 400
FIRST_DEG, BAD_DEG, NEW_DEG = 1.0, 3.0, 1.5


def build_injections(emu: FcEmulator):
    cmd_e2e = E2EProfile.from_message(emu.cmd_msg)
    last_good = GOOD_UNTIL - 1
    nxt = GOOD_UNTIL % 16
    inject = {INJECT_AT: [
        RawFrame(0x100, emu.make_cmd(BAD_DEG, 0.0, nxt, crc_xor=0xA5), note="bad CRC"),
        RawFrame(0x100, emu.make_cmd(BAD_DEG, 0.0, last_good), note="repeated counter"),
        RawFrame(0x555, emu.make_cmd(BAD_DEG, 0.0, nxt), note="unknown id"),
        RawFrame(0x100, emu.make_cmd(BAD_DEG, 0.0, nxt)[:5], note="TVC_CMD DLC 5"),
        RawFrame(0x080, b"", note="SYNC DLC 0"),
        RawFrame(0x080, bytes([INJECT_AT % 256, 0]), note="SYNC DLC 2"),
    ]}
    known_ids = {m.frame_id for m in emu.db.messages}  # junk must not hit a DBC message
    rng = random.Random(20240602)
    hand = {"bad_crc": 1, "bad_counter": 1, "unknown_id": 1, "bad_dlc": 3}
    for k in JUNK_CYCLES:
        frames = []
        for _ in range(3):
            fid = rng.choice([i for i in range(0x800) if i not in known_ids])
            frames.append(RawFrame(fid, bytes(rng.randrange(256) for _ in range(rng.randrange(9))), note="junk std"))
            hand["unknown_id"] += 1
        frames.append(RawFrame(rng.randrange(0x800, 1 << 29), bytes(rng.randrange(256) for _ in range(8)),
                               is_extended=True, note="junk ext"))
        hand["unknown_id"] += 1
        while True:
            data = bytes(rng.randrange(256) for _ in range(8))
            if not cmd_e2e.crc_ok(data):
                break
        frames.append(RawFrame(0x100, data, note="junk TVC_CMD"))
        hand["bad_crc"] += 1
        inject[k] = frames
    return inject, hand


def profile(k):
    if k < GOOD_UNTIL:
        return (FIRST_DEG, 0.0)
    if k == NEW_CMD_AT:
        return (NEW_DEG, 0.0)
    return None


def test_bad_frames_are_counted_and_ignored(bench, dbc_path, config, period_s, vcan_iface):
    # the frames are built with the emulator's own encoder (no bus needed for that)
    inject, hand = build_injections(FcEmulator(vcan_iface, dbc_path))
    run = bench(CYCLES, profile, inject, quiet_s=0.1)
    T = period_s

    # 1. receive counters: the contract model of what was sent, and the hand count
    model: SimRxModel = run.expected_rx
    assert run.emu.cmd_counter.next == GOOD_UNTIL + 1, "the emulator should have sent counters 0..9, then 10 for the new command"
    for key, n in hand.items():
        assert model.counts[key] == n, f"model/hand count mismatch for {key}: {model.counts[key]} vs {n}"
    assert model.counts["cmd_accepted"] == GOOD_UNTIL + 1
    assert model.counts["sync"] == CYCLES
    rx = run.summary.get("rx", {})
    print(f"\nsummary.json rx: {rx}\nexpected:         {dict(model.counts, sync_gaps=0)}")
    run.assert_common()  # includes rx.* == model counts, lockstep, no telemetry after bad SYNCs

    # 2. the command that held in each cycle (the simulator's log against the contract model)
    cmd_log = np.array(run.signals["gimbal.pitch_cmd_deg"])
    want_cmd = np.array([c[0] for c in model.cycle_commands])
    assert want_cmd[NEW_CMD_AT - 1] == FIRST_DEG and want_cmd[NEW_CMD_AT] == NEW_DEG
    wrong = np.nonzero(np.abs(cmd_log - want_cmd) > 1e-9)[0]
    assert len(wrong) == 0, (f"pitch_cmd_deg differs from the last good command in {len(wrong)} cycles, "
                             f"first at cycle {wrong[0]}: {cmd_log[wrong[0]]} vs {want_cmd[wrong[0]]}")
    assert np.all(np.abs(np.array(run.signals["gimbal.yaw_cmd_deg"])) <= 1e-9)

    # 3. the pitch on the bus keeps following the 1 deg command, then the new one
    pitch = run.state_series("Pitch")
    t = run.state_times()
    design = LoopDesign.from_config(config, actuator=0)
    pred = design.response([(0.0, FIRST_DEG), (NEW_CMD_AT * T, NEW_DEG)], t)
    t_fine, y_fine = design.step(NEW_CMD_AT * T)
    settle = step_figures(t_fine, y_fine, 0.0, 1.0).settling_time
    hold = (t >= 1.1 * settle) & (np.arange(CYCLES) < NEW_CMD_AT)
    err = np.abs(pitch - pred)
    report = (f"max |pitch - predicted| {err.max():.4f} deg at cycle {int(err.argmax())}; "
              f"pitch at cycle {NEW_CMD_AT - 1}: {pitch[NEW_CMD_AT - 1]:.3f} deg, "
              f"at cycle {CYCLES - 1}: {pitch[-1]:.3f} deg (predicted {pred[-1]:.3f})")
    print(report)
    assert np.all(np.abs(pitch[hold] - FIRST_DEG) <= 0.02 * FIRST_DEG), \
        f"pitch left the 2 % band around {FIRST_DEG} deg while the command held; {report}"
    assert err.max() <= 0.1, f"pitch departs from the response to the good commands; {report}"
    assert pitch[-1] > FIRST_DEG + 0.9 * (NEW_DEG - FIRST_DEG), f"new command not followed; {report}"
