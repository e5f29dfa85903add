"""The interface goes down and comes back during a REALTIME run (`ip link set vcan0 down`, then
`up`; tests/test_link_down.py is the stepped case). Under the realtime clock nothing waits for
the link: the loop keeps its absolute deadlines, its cycles go on through the outage, and the
frames it cannot send are counted as send errors. After `up` the same socket sends again.

The VM is several times slower than a bench and its timer is jittery, so nothing here depends
on wall-clock speed: the down/up instants are wall-clock (DOWN_AT_S after the simulator's ready
line, once the peer has seen MIN_CYCLES_BEFORE cycles, for OUTAGE_S; the step command goes out
right after `up`), but every assertion is about what the frames and the run directory say,
which holds however many cycles fit before, in and after the outage. (The wall clock bounds
them from above only: the realtime loop cannot run ahead of its deadlines, so the step acts
before cycle ~(DOWN_AT_S + OUTAGE_S)/T and leaves most of the run to watch it.)

- the run ends normally after exactly the requested cycles: summary.json `cycles` counts the
  executed cycles (deadlines skipped after overruns are `timing.skipped_cycles`, apart), each
  advancing model time by one period, so cycles x period = the duration; signals.csv and
  timing.csv have one row per cycle 0..N-1 and t_s = (k+1)T;
- the TVC_STATEs the peer received carry SimCycle 0..N-1 with ONE gap, a contiguous run of cycles
  after the down: every cycle ran, in order, once (no repeat, no burst), and sending resumed;
- every frame the simulator attempted is accounted for: the frames due per cycle follow from the
  DBC rates (TVC_STATE every cycle, EMA1/2_STATUS every 5, TVC_LOOP every 100 under the realtime
  clock); the ones the kernel accepted are in tx_frames.jsonl with their cycle, and the peer
  received exactly those, in order, but for one block just before the first refused send (see
  below); the refused ones (tx.errors + tx.queue_full, exactly) form one contiguous run of
  cycles, partial only at its two ends (where the link went down and came up), and the TVC_STATE
  gap is exactly the TVC_STATEs of that block and that run;
- the E2E counters count attempts: each protected message's counter minus its attempt index is
  constant, so across the outage it jumps by exactly the number of that message's frames lost;
- the outage is reported and the socket kept: tx.errors >= the TVC_STATEs refused >= 1,
  rx.bus_reopened == 0, and the kernel's single ENETDOWN is rx.errors 0 or 1 (see below);
- the peer's commands are served before and after: what the simulator read (can.log) is, in
  order, the commands delivered on the bus (the peer's own frames, echoed back) up to its last
  cycle, its receive counters are exactly those of the contract fed with them, and a 2 deg pitch step sent after the link came back acts from a cycle signals.csv shows; from that
  cycle on TVC_STATE follows the config's closed loop (the stepped tests' tolerance) and is in the
  2 % band from 0.3 s after the step on.

Accepted but not delivered: `ip link set down` first marks the device not running, then (after
an RCU grace period, long under emulation) clears IFF_UP. In between, a send passes the CAN
core's IFF_UP check and returns success, and the frame's local delivery (netif_rx) is refused by
the receive backlog of a device that is not running: dropped, counted only in the second column
of /proc/net/softnet_stat. No socket option can tell the sender; the simulator counts such frames
in tx.frames (the kernel took them) and the peer sees them missing (a counter gap). The test
requires them to be one block, all before the refused sends, and no more than the kernel's own
count of dropped frames over the run (which also covers the peer's commands lost the same way).

Why rx.errors may be 0: the kernel reports a link going down by setting a pending error
(ENETDOWN) on every CAN socket bound to it, returned ONCE by the socket's next receive OR send
(sock_alloc_send_skb checks it). The stepped loop is always waiting in receive then; the
realtime loop may be in its update or write phase, and then a send takes the ENETDOWN (that send
fails anyway: the link is down) and it is counted in tx.errors. Which one happens depends on the
instant of the `ip link set down`, so the test only bounds rx.errors.
"""

import subprocess
import time
from collections import Counter

import numpy as np

from tvc_peer.analysis import LoopDesign
from tvc_peer.contract import SimRxModel
from tvc_peer.e2e import E2EProfile
from tvc_peer.fc_emulator import TVC_CMD_ID, TVC_STATE_ID
from tvc_peer.realtime_peer import RealtimePeer, softnet_dropped, unwrap_sim_cycles
from tvc_peer.sim import SimProcess, read_signals_csv, read_summary, read_tx_frames

CYCLES = 6000          # 6 s of model time at 1 kHz
DOWN_AT_S = 2.0        # the link goes down this long (wall time) after the ready line ...
MIN_CYCLES_BEFORE = 100  # ... and once the peer has seen this cycle's TVC_STATE
OUTAGE_S = 1.0         # wall time down (how many cycles that is does not matter)
STEP_DEG = 2.0         # pitch command from right after the link is up (0 before)
CURVE_TOL_DEG = 0.02   # TVC_STATE pitch against the closed-loop prediction (as the stepped tests)
BAND_FRAC = 0.02       # settled: within 2 % of the step
SETTLED_AFTER_S = 0.3  # ... on every frame this long after the step
REST_TOL_DEG = 0.01    # pitch before the step, and yaw throughout
# What the simulator sends with configs/callisto.toml (reference protocol, flight-computer cut
# point, no [vehicle]) under the realtime clock (docs/protocol.md).
SIM_MESSAGES = ("TVC_LOOP", "EMA1_STATUS", "EMA2_STATUS", "TVC_STATE")
# Log records of a run: per cycle one signals row, one timing row, one per frame sent (at most
# 1.41) and one per frame received (a command every 5 ms): about 3.6. The writer's ring holds
# 65536, so N cycles cannot overflow it even if the writer never ran during the run.
LOG_RING_RECORDS = 1 << 16


def set_link(iface, state):
    subprocess.run(["ip", "link", "set", iface, state], check=True, capture_output=True, text=True)


def every_cycles(message, period_s):
    """Cycles between two sends of a message (GenMsgCycleTime rounded to periods, at least 1)."""
    return max(1, round((message.cycle_time or 0) / 1000.0 / period_s))


def test_the_realtime_loop_runs_through_the_interface_going_down_and_up(
        tvc_hil_bin, vcan_iface, dbc_path, config, config_path, period_s, tmp_path):
    assert CYCLES * 4 < LOG_RING_RECORDS
    peer = RealtimePeer(vcan_iface, dbc_path)
    outage = {}
    softnet_before = softnet_dropped()
    # The peer's socket is bound before the simulator starts: it hears every frame.
    with peer, SimProcess(tvc_hil_bin, vcan_iface, cycles=CYCLES, period_s=period_s, outdir=tmp_path,
                          config=config_path, clock="realtime",
                          extra_args=["--priority", "0", "--overrun", "skip"]) as sim:
        ready = sim.start()
        t_ready = time.monotonic()
        peer.start()
        running = lambda: sim.proc.poll() is None  # noqa: E731
        try:
            peer.wait_until(lambda: (peer.last_cycle or -1) >= MIN_CYCLES_BEFORE
                            and time.monotonic() - t_ready >= DOWN_AT_S, 120.0,
                            f"the TVC_STATE of cycle {MIN_CYCLES_BEFORE}", running)
            outage["peer_cycle_at_down"] = peer.last_cycle
            set_link(vcan_iface, "down")
            try:
                time.sleep(OUTAGE_S)
            finally:
                set_link(vcan_iface, "up")
            # Sent from now on, so delivered after the link is up: it acts after the outage.
            peer.command = (STEP_DEG, 0.0)
            outage["peer_cycle_at_step"] = peer.last_cycle
            result = sim.wait(240.0)
        except BaseException:
            sim.kill()
            raise
        finally:
            peer.stop()
        peer_drops = peer.kernel_drops()
    softnet_after = softnet_dropped()
    peer_errors = Counter((e.op, e.errno) for e in peer.errors)

    # -- the run: normal end, exactly the requested cycles, model time = cycles x period ----------
    assert result.returncode == 0, result.describe()
    assert ready.get("clock") == "realtime" and ready.get("bus") == vcan_iface, ready
    s = read_summary(tmp_path)
    rx, tx, timing = s["rx"], s["tx"], s["timing"]
    assert (s["clock"], s["stop_reason"], s["cycles"]) == ("realtime", "duration", CYCLES), \
        (s["clock"], s["stop_reason"], s["cycles"])
    assert abs(s["cycles"] * s["period_s"] - CYCLES * period_s) < 1e-9, (s["cycles"], s["period_s"])
    assert timing["overrun_policy"] == "skip", timing["overrun_policy"]
    assert s["log"]["dropped"] == 0, s["log"]
    sig = read_signals_csv(tmp_path)
    assert sig["cycle"] == list(range(CYCLES)), \
        f"signals.csv cycles {sig['cycle'][:3]}..{sig['cycle'][-3:]} ({len(sig['cycle'])} rows)"
    bad_t = [k for k, t in zip(sig["cycle"], sig["t_s"]) if abs(t - (k + 1) * period_s) > 1e-9]
    assert not bad_t, f"signals.csv t_s != (cycle+1)*T from cycle {bad_t[0]} ({len(bad_t)} rows)"
    timing_rows = (tmp_path / "timing.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in timing_rows] == list(range(CYCLES)), \
        f"timing.csv: {len(timing_rows)} rows, expected one per executed cycle ({CYCLES})"

    # -- what the peer received: what the simulator sent, but for the outage ---------------------
    assert peer_drops == 0, f"the peer's socket dropped {peer_drops} frames: the exact accounting below needs all"
    db = peer.db
    names = {m.frame_id: m.name for m in db.messages}
    sim_rx = peer.sim_frames()
    got_names = Counter(names.get(r.arbitration_id, hex(r.arbitration_id)) for r in sim_rx)
    assert set(got_names) <= set(SIM_MESSAGES), got_names
    sent = read_tx_frames(tmp_path)  # what the kernel accepted, with the cycle of each
    assert len(sent) == tx["frames"], (len(sent), tx)
    on_bus = [(r.arbitration_id, r.data.hex()) for r in sim_rx]
    logged = [(f["id"], f["data"]) for f in sent]
    # The peer's frames must be the log's with (at most) one contiguous block taken out: the
    # frames the kernel accepted while `ip link set down` ran and then dropped.
    p = next((i for i, (a, b) in enumerate(zip(on_bus, logged)) if a != b), min(len(on_bus), len(logged)))
    q = next((i for i, (a, b) in enumerate(zip(reversed(on_bus[p:]), reversed(logged[p:]))) if a != b),
             min(len(on_bus), len(logged)) - p)
    assert p + q == len(on_bus), (f"the peer's {len(on_bus)} frames are not tx_frames.jsonl's {len(logged)} less one "
                                  f"block: first difference at #{p}: bus {on_bus[p:p + 3]} log {logged[p:p + 3]}")
    dropped = sent[p:len(sent) - q]  # accepted by the kernel, never delivered
    delivered = sent[:p] + sent[len(sent) - q:]  # zip with sim_rx: the cycle of each received frame

    # -- TVC_STATE: every cycle once, in order, but for one contiguous run after the down ---------
    state_rx = [(f, r) for f, r in zip(delivered, sim_rx) if r.arbitration_id == TVC_STATE_ID]
    state_sig = {}
    for f, r in state_rx:
        state_sig[f["cycle"]] = dict(db.get_message_by_frame_id(TVC_STATE_ID).decode(
            r.data, decode_choices=False, scaling=True))
    cycles_seen = unwrap_sim_cycles([int(state_sig[f["cycle"]]["SimCycle"]) for f, _ in state_rx])
    assert all(b > a for a, b in zip(cycles_seen, cycles_seen[1:])), "SimCycle not strictly increasing"
    assert cycles_seen == [f["cycle"] for f, _ in state_rx], "a TVC_STATE's SimCycle is not its cycle"
    assert cycles_seen and cycles_seen[0] == 0 and cycles_seen[-1] == CYCLES - 1, (cycles_seen[:3], cycles_seen[-3:])
    jumps = [(a, b) for a, b in zip(cycles_seen, cycles_seen[1:]) if b != a + 1]
    assert len(jumps) == 1, f"expected one gap in SimCycle (the outage), got {jumps}"
    (last_before, first_after), = jumps
    gap_first, gap_last = last_before + 1, first_after - 1
    lost_states = gap_last - gap_first + 1  # >= 1: the cycles went on while the link was down
    assert gap_first > outage["peer_cycle_at_down"], \
        f"TVC_STATE lost from cycle {gap_first}; the peer had seen cycle {outage['peer_cycle_at_down']} before the down"

    # -- every attempt accounted for: delivered, dropped by the kernel, or a counted send error ---
    messages = {n: db.get_message_by_name(n) for n in SIM_MESSAGES}
    every = {n: every_cycles(m, period_s) for n, m in messages.items()}
    due = lambda k: Counter(n for n in SIM_MESSAGES if k % every[n] == 0)  # noqa: E731

    def per_cycle(frames):
        out = {}
        for f in frames:
            out.setdefault(f["cycle"], Counter())[f["name"]] += 1
        return out

    def shortfall(frames):
        """{cycle: the due frames not in `frames`}; fails if `frames` has any not due."""
        got_in, out = per_cycle(frames), {}
        for k in range(CYCLES):
            got, want = got_in.get(k, Counter()), due(k)
            assert not (got - want), f"cycle {k}: {dict(got)}, only {dict(want)} are due"
            if want - got:
                out[k] = want - got
        return out

    def one_block(lost, what):
        """`lost` cycles form one run; the cycles inside it lost all their frames."""
        ks = sorted(lost)
        assert ks == list(range(ks[0], ks[-1] + 1)), f"{what} in cycles {ks[:5]}..{ks[-5:]}: not one run"
        partial = [k for k in ks[1:-1] if lost[k] != due(k)]
        assert not partial, f"{what}: cycles inside the run with a frame through: {partial[:5]}"
        return ks[0], ks[-1]

    refused = shortfall(sent)  # sends that returned an error
    undelivered = shortfall(delivered)  # refused, or accepted and dropped
    attempts = sum(sum(due(k).values()) for k in range(CYCLES))
    n_refused = sum(sum(c.values()) for c in refused.values())
    lost_first, lost_last = one_block(undelivered, "frames lost")
    refused_first, refused_last = one_block(refused, "sends refused")
    assert lost_first == gap_first and lost_last in (gap_last, gap_last + 1), (lost_first, lost_last, gap_first, gap_last)
    # Dropped (link going down) all come before the refusals (link down); after `up` every send
    # goes through, so the last cycle with a loss is the last with a refusal.
    assert all(f["cycle"] <= refused_first for f in dropped), ([f["cycle"] for f in dropped], refused_first)
    assert refused_last == lost_last, (refused_last, lost_last)
    states_refused = sum(c["TVC_STATE"] for c in refused.values())
    states_dropped = sum(f["name"] == "TVC_STATE" for f in dropped)
    assert lost_states == states_refused + states_dropped, (lost_states, states_refused, states_dropped)
    assert tx["overflow"] == 0, tx
    assert tx["frames"] + tx["errors"] + tx["queue_full"] == attempts, (tx, attempts)
    assert tx["errors"] + tx["queue_full"] == n_refused, (tx, n_refused)
    # The outage is reported: at least every TVC_STATE of the gap that was refused is a counted
    # send error, and there is one: the link was down for OUTAGE_S while the cycles went on.
    assert tx["errors"] >= states_refused >= 1, (tx, states_refused)

    # -- the peer's commands: delivered ones as sent, but for one block dropped going down -------
    cmds = peer.delivered_commands()
    assert all(c.arbitration_id == TVC_CMD_ID for c in cmds), {hex(c.arbitration_id) for c in cmds}
    sent_cmds = [c.data for c in peer.sent]
    cp = next((i for i, (a, b) in enumerate(zip(cmds, sent_cmds)) if a.data != b), len(cmds))
    cq = len(cmds) - cp
    assert [c.data for c in cmds[cp:]] == sent_cmds[len(sent_cmds) - cq:], "the peer's delivered commands are not " \
        "the accepted ones less one block"
    cmds_dropped = len(sent_cmds) - len(cmds)
    # Every frame accepted but not delivered was dropped by the kernel's receive backlog.
    kernel_dropped = softnet_after - softnet_before
    assert len(dropped) + cmds_dropped <= kernel_dropped, (len(dropped), cmds_dropped, kernel_dropped)

    print(f"\noutage: peer at cycle {outage['peer_cycle_at_down']} when the link went down; TVC_STATE lost for "
          f"cycles {gap_first}..{gap_last} ({lost_states}: {states_dropped} accepted by the kernel and dropped "
          f"going down, {states_refused} refused); sends refused in cycles {refused_first}..{refused_last}: {n_refused} "
          f"frames ({dict(sum(refused.values(), Counter()))}); dropped going down: {len(dropped)} of the simulator's "
          f"frames and {cmds_dropped} of the peer's (softnet_stat dropped +{kernel_dropped}); step sent at peer cycle "
          f"{outage['peer_cycle_at_step']}\nsummary: tx {tx}, rx.errors {rx['errors']}, overruns {timing['overruns']}, "
          f"skipped deadlines {timing['skipped_cycles']}; peer: {len(peer.sent)} commands accepted by its kernel, "
          f"errors {dict(peer_errors)}")

    # -- the E2E counters count attempts ---------------------------------------------------------
    for name in SIM_MESSAGES:
        profile = E2EProfile.from_message(messages[name])
        frames = [(f["cycle"], r) for f, r in zip(delivered, sim_rx) if f["name"] == name]
        bad_crc = [k for k, r in frames if not profile.crc_ok(r.data)]
        assert not bad_crc, f"{name}: bad CRC in cycles {bad_crc[:5]}"
        offsets = {(profile.counter_of(r.data) - k // every[name]) % profile.counter_modulus for k, r in frames}
        assert len(offsets) == 1, (f"{name}: counter - attempt index takes the values {sorted(offsets)}: the "
                                   f"counter does not advance once per attempt")

    # -- the socket was kept; receive side exactly the contract's --------------------------------
    assert rx["bus_reopened"] == 0, rx
    assert rx["errors"] in (0, 1), f"one link down gives one ENETDOWN (to a receive or a send): {rx}"
    assert rx["kernel_drops"] == 0, rx
    # What the simulator read (can.log, every frame it received) is the delivered commands up to
    # its last cycle, in order: a prefix (the rest came after it had stopped reading).
    read = [bytes.fromhex(line.split("#", 1)[1]) for line in (tmp_path / "can.log").read_text().splitlines()
            if line.split()[2].split("#", 1)[0] == f"{TVC_CMD_ID:03X}"]
    assert read == [c.data for c in cmds[:len(read)]], "the commands the simulator read are not the delivered ones"
    model = SimRxModel(db)
    for data in read:
        model.feed(TVC_CMD_ID, data)
    got_rx = {k: rx[k] for k in model.counts}
    assert got_rx == model.counts, f"simulator {got_rx}\ncontract  {model.counts} (fed the {len(read)} commands it read)"

    # -- the command sent after the outage is served ---------------------------------------------
    cmd = np.array(sig["gimbal.pitch_cmd_deg"])
    stepped = np.nonzero(cmd == STEP_DEG)[0]
    assert len(stepped), "the step command never reached the simulator"
    k0 = int(stepped[0])
    assert np.all(cmd[:k0] == 0.0) and np.all(cmd[k0:] == STEP_DEG), "the command in force is not 0 then the step"
    assert k0 > gap_last, f"the step acted from cycle {k0}, inside the outage {gap_first}..{gap_last}"
    assert np.all(np.array(sig["gimbal.yaw_cmd_deg"]) == 0.0)
    pitch = {k: d["Pitch"] for k, d in state_sig.items()}
    yaw = np.array([d["Yaw"] for d in state_sig.values()])
    before = np.array([p for k, p in pitch.items() if k < k0])
    assert np.max(np.abs(before)) <= REST_TOL_DEG, f"pitch moved before the step: max {np.max(np.abs(before))}"
    assert np.max(np.abs(yaw)) <= REST_TOL_DEG, f"yaw moved: max {np.max(np.abs(yaw))}"
    ks = np.arange(k0, CYCLES)  # all after the gap: every one received
    measured = np.array([pitch[k] for k in ks])
    t = (ks + 1 - k0) * period_s
    predicted = STEP_DEG * LoopDesign.from_config(config, actuator=0).response([(0.0, 1.0)], t)
    error = np.abs(measured - predicted)
    settled = t >= SETTLED_AFTER_S
    assert np.any(settled), f"the step acted from cycle {k0}: less than {SETTLED_AFTER_S} s of the run left"
    worst_settled = float(np.max(np.abs(measured[settled] - STEP_DEG)))
    print(f"step: acts from cycle {k0} ({CYCLES - k0} cycles to the end); max |measured - predicted| "
          f"{np.max(error):.4f} deg; max |pitch - {STEP_DEG}| from {SETTLED_AFTER_S} s after it {worst_settled:.4f} deg")
    assert np.max(error) <= CURVE_TOL_DEG, \
        f"pitch off the closed loop by {np.max(error):.4f} deg at {t[np.argmax(error)]:.3f} s after the step"
    assert worst_settled <= BAND_FRAC * STEP_DEG, f"pitch outside the 2 % band after {SETTLED_AFTER_S} s"
