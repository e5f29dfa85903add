"""Issue 6, user protocols: a board of another protocol, over CAN FD vcan (stepped clock).

The run config `configs/callisto-acme-fd.toml` is callisto.toml's stand with `[bus] dbc` and
`mapping` pointing at the example ACME EMA-FD board (`configs/boards/acme-ema-fd.{dbc,toml}`:
CAN FD, 29-bit IDs, Motorola signals, AUTOSAR E2E profile 1) and both EMAs at the
`ema_controller` cut point. `tvc_peer.acme_board` plays the board: python-can on an FD socket,
cantools for the DBC, `autosar-e2e` as the independent E2E reference. Its ACT_DEMAND is the
sync of this protocol: each accepted one starts one cycle, whose ACT_FEEDBACK the board waits
for before it computes the next demand (lockstep, deterministic, no wall-clock assertion).

The steps: axis A (EMA1, pitch) +5 mm at cycle 50, axis B (EMA2, yaw) −3 mm at cycle 300,
while A holds. Both move, so both directions of the mapping are exercised on both axes; they
are staggered so that B moves while A rests. The two axes of the Cardan stand are decoupled
to first order in angle: what couples them is second order (the other axis' angle changes an
actuator's pin-to-pin length by c·θ², c ≈ 0.073 m here, ≈ 9 µm at A's 0.64°; the Cardan's
mass matrix by (I_pitch − I_axial)·sin²(yaw)/I_pitch ≈ 4e-5; velocity-product terms need both
axes moving at once, which the stagger avoids), far below the 1%-of-step tolerance (30 µm on B).
So each axis is predicted alone, by the exact zero-order-hold simulation of the board's sampled
cascade on `m·x'' = N·τ − k·x` (`tvc_peer.ema_board.StrokeAxisPlant`, the model of
test_ema_controller_cut_point.py, EMA2's lever arm and the yaw inertia from the config the same
way).

Hostile frames go out between cycles in the same run; the contract model `AcmeRxModel` gives
the receive counters summary.json must show, exactly. None of them may start a cycle (the
board would see a feedback it did not ask for, and the run would end early), and the loop
keeps serving after each (the next valid demand is answered).

Last, the refusal: an FD protocol on a classic interface must not start. (A new vcan is FD
capable, MTU 72, vcan0 included: the test makes a classic one, MTU 16, of its own.)
"""

import math
import re
import tomllib

import numpy as np
import pytest

from tvc_peer.acme_board import (ACME_CONFIG, COUNTER_MODULUS, COUNTS_PER_TURN, DEMAND_ID, FEEDBACK_DATA_ID,
                                 FEEDBACK_ID, STATUS_SLOW_ID, AcmeFrame, load_plants, run_acme_session)
from tvc_peer.contract import RX_COUNTERS
from tvc_peer.sim import run_cli

CYCLES = 600
A_STEP_AT, A_STEP_M = 50, 0.005
B_STEP_AT, B_STEP_M = 300, -0.003
SLOW_EVERY = 10  # ACT_STATUS_SLOW: period_ms = 10 in the mapping, 1 ms cycles
SIM_STATUS_RUNNING = 2
HOSTILE_TORQUES = (9.0, -9.0)  # N·m: far from what the loop needs, were one accepted

with open(ACME_CONFIG, "rb") as _f:
    CONFIG = tomllib.load(_f)
PERIOD_S = float(CONFIG["loop"]["period_s"])


def stroke_refs(k: int):
    return (A_STEP_M if k >= A_STEP_AT else 0.0, B_STEP_M if k >= B_STEP_AT else 0.0)


# -- hostile frames: each builder returns frames whose note is the counter the contract puts
# them in; they are built from the board's state after the feedback of the cycle they follow.
def bad_crc(b):
    return [b.demand_frame(b.next_counter, HOSTILE_TORQUES, crc_xor=0x5A, note="bad_crc")]


def wrong_data_id_nibble(b):
    # DataIdNib 0x2 and a CRC that autosar-e2e computes for data ID 0x2A5: the CRC itself is
    # right (nibble mode puts only the low byte 0xA5 in it), only the nibble check catches it.
    return [b.demand_frame(b.next_counter, HOSTILE_TORQUES, data_id=0x2A5, note="bad_crc")]


def repeated_counter(b):
    return [b.demand_frame(b.last_counter, HOSTILE_TORQUES, note="bad_counter")]


def counter_15(b):
    # Right CRC, invalid counter. Not after 14: a receiver that wrongly resynchronised on 15
    # (mod 16) would then still accept 0; after any other value it rejects the next demand.
    assert b.last_counter != COUNTER_MODULUS - 1, "move this injection: last counter 14"
    return [b.demand_frame(15, HOSTILE_TORQUES, note="bad_counter")]


def jumped_counter(b):
    # A step of 3 > max_counter_jump 2: rejected, and the receiver resynchronises on it, so the
    # board's next valid demand continues from there (a receiver that did not resync would
    # reject it: a step of 4).
    value = (b.last_counter + 3) % COUNTER_MODULUS
    b.next_counter = (value + 1) % COUNTER_MODULUS
    return [b.demand_frame(value, HOSTILE_TORQUES, note="bad_counter")]


def classic_on_demand_id(b):
    data = b.codec.demand_bytes(*HOSTILE_TORQUES, b.next_counter)[:8]
    return [AcmeFrame(DEMAND_ID, data, is_fd=False, bitrate_switch=False, note="bad_dlc")]


def standard_id(b):
    # A perfect ACT_DEMAND (next counter, right CRC) on standard ID 0x010: the 29-bit ID's low
    # 11 bits, a different identifier.
    data = b.codec.demand_bytes(*HOSTILE_TORQUES, b.next_counter)
    return [AcmeFrame(DEMAND_ID & 0x7FF, data, is_extended=False, note="unknown_id")]


def own_tx_messages(b):
    return [AcmeFrame(FEEDBACK_ID, b.feedback[b.cycle].data, note="unknown_id"),
            AcmeFrame(STATUS_SLOW_ID, bytes(8), is_fd=False, bitrate_switch=False, note="unknown_id")]


def burst(b):
    return (bad_crc(b) + wrong_data_id_nibble(b) + repeated_counter(b) + counter_15(b) + classic_on_demand_id(b)
            + standard_id(b) + own_tx_messages(b))


INJECTIONS = {
    100: bad_crc,
    120: wrong_data_id_nibble,
    140: repeated_counter,
    160: counter_15,
    180: jumped_counter,
    200: classic_on_demand_id,
    220: standard_id,
    240: own_tx_messages,
    330: burst,  # while axis B moves
    331: jumped_counter,
    332: repeated_counter,
}


@pytest.fixture(scope="module")
def plants():
    return load_plants(ACME_CONFIG)


@pytest.fixture(scope="module")
def acme_run(tvc_hil_bin, vcan_fd_iface, plants, tmp_path_factory):
    outdir = tmp_path_factory.mktemp("acme") / "run"
    return run_acme_session(tvc_hil_bin, vcan_fd_iface, ACME_CONFIG, PERIOD_S, outdir, CYCLES,
                            [p.design for p in plants], stroke_refs, INJECTIONS)


def axes_of(run, k):
    fb = run.board.feedback[k].signals
    return run.board.codec.axis(fb, "A"), run.board.codec.axis(fb, "B")


def test_run_completes_in_lockstep(acme_run):
    run = acme_run
    assert run.sim.returncode == 0, run.sim.describe()
    assert run.sim.ready.get("bus") == run.iface and run.sim.ready.get("clock") == "stepped", run.sim.ready
    assert not run.board.anomalies, "\n".join(run.board.anomalies[:20])
    assert sorted(run.board.feedback) == list(range(CYCLES)), "one ACT_FEEDBACK per cycle, each answered"
    s = run.summary
    for key, want in (("cycles", CYCLES), ("clock", "stepped"), ("bus", run.iface), ("period_s", PERIOD_S),
                      ("stop_reason", "duration")):
        assert s.get(key) == want, f"summary.json {key}={s.get(key)!r}, expected {want!r}"
    assert s["tx"].get("frames") == len(run.board.received) and s["tx"].get("errors") == 0, \
        f"summary.json tx={s['tx']}, the board received {len(run.board.received)} frames"


def test_closed_loop_follows_the_predicted_strokes(acme_run, plants):
    run = acme_run
    for axis, plant, step in (("A", plants[0], A_STEP_M), ("B", plants[1], B_STEP_M)):
        i = "AB".index(axis)
        expected = plant.predicted_strokes(PERIOD_S, lambda k: stroke_refs(k)[i], CYCLES)
        got = np.array([axes_of(run, k)[i].stroke_m for k in range(CYCLES)])
        err = np.abs(got - expected)
        worst = int(np.argmax(err))
        assert err[worst] < 0.01 * abs(step), (
            f"axis {axis}: stroke off the predicted closed loop by {err[worst] * 1e6:.1f} um at cycle {worst} "
            f"(got {got[worst] * 1e3:.4f} mm, predicted {expected[worst] * 1e3:.4f} mm)")
        assert abs(got[-1] - step) < 0.02 * abs(step), f"axis {axis}: final stroke {got[-1]}"


def test_feedback_frames_are_e2e_protected_and_numbered(acme_run):
    import e2e.p01 as p01

    run = acme_run
    assert not run.board.e2e_errors, "\n".join(run.board.e2e_errors[:20])
    for k in range(CYCLES):
        rec = run.board.feedback[k]
        assert rec.is_extended and rec.is_fd and rec.bitrate_switch and len(rec.data) == 64, (k, rec)
        assert p01.e2e_p01_check(bytearray(rec.data), FEEDBACK_DATA_ID, data_id_mode=p01.E2E_P01_DATAID_BOTH), \
            f"cycle {k}: ACT_FEEDBACK {rec.data.hex()} fails autosar-e2e's P01 check with data ID 0x2B6"
        sig = rec.signals
        assert sig["AliveCnt"] == k % COUNTER_MODULUS, f"cycle {k}: AliveCnt {sig['AliveCnt']}"
        assert sig["SimCycle"] == k
        assert sig["SimStatus"] == SIM_STATUS_RUNNING
        assert sig["WatchdogTripped"] == 0


def frame_cycles(run):
    """Each received frame's cycle as the simulator's tx_frames.jsonl records it, after checking
    that the log is the bus: the same frames in the same order. The log decides only the order
    within a cycle (ACT_STATUS_SLOW before or after ACT_FEEDBACK); causality bounds it: a frame of
    cycle j arrives after demand j was sent and before the feedback of cycle j+1."""
    logged = run.tx_frames
    bus = [(r.arbitration_id, r.data.hex()) for r in run.board.received]
    assert [(f["id"], f["data"]) for f in logged] == bus, "tx_frames.jsonl is not what came over the bus"
    cycles = []
    for f, r in zip(logged, run.board.received):
        c = int(f["cycle"])
        assert r.after_feedback <= c <= r.after_demand, \
            f"rx #{r.index} {r.name}: logged in cycle {c}, received after demand {r.after_demand} and " \
            f"after the feedback of cycle {r.after_feedback}"
        if r.name == "ACT_FEEDBACK":
            assert c == r.signals["SimCycle"]
        cycles.append(c)
    return cycles


def test_status_slow_every_10_cycles_with_model_time_and_gimbal(acme_run, plants):
    """ACT_STATUS_SLOW: classic 8-byte extended frames exactly every 10 cycles. Uptime is the
    model time at write, as signals.csv's t_s and TVC_STATE define it: the end of the cycle,
    (k+1)·T. The gimbal angles against the same cycle's strokes, small-angle θ ≈ s/r: for an
    actuator along x with nozzle attach point B and neutral length L0, `s = r·θ − c·θ²` to
    second order in either angle, c = B_x/2 − B_x²/(2·L0) (the attach point's motion along the
    actuator, less the lateral one's length change), so |θ − s/r| ≤ (c/r)·(pitch² + yaw²)
    (×1.25 for higher orders), plus the stroke's 1 µm and the angle's 0.01° quantisation."""
    run = acme_run
    cycles = frame_cycles(run)
    slow = [(c, r) for c, r in zip(cycles, run.board.received) if r.name == "ACT_STATUS_SLOW"]
    assert slow, "no ACT_STATUS_SLOW"
    got_cycles = [c for c, _ in slow]
    assert got_cycles[0] < SLOW_EVERY and np.all(np.diff(got_cycles) == SLOW_EVERY) and \
        len(got_cycles) == CYCLES // SLOW_EVERY, f"ACT_STATUS_SLOW in cycles {got_cycles[:5]}...{got_cycles[-3:]}"
    bounds = []
    for i, a in enumerate(CONFIG["actuator"][:2]):
        bx, length = a["nozzle_attach_m"][0], a["nozzle_attach_m"][0] - a["structure_attach_m"][0]
        bounds.append(1.25 * (bx / 2 - bx * bx / (2 * length)) / plants[i].lever_m)
    for c, r in slow:
        assert r.is_extended and not r.is_fd and len(r.data) == 8
        assert abs(r.signals["Uptime"] - (c + 1) * PERIOD_S) < 1e-6, \
            f"cycle {c}: Uptime {r.signals['Uptime']} s, expected (cycle+1)*T = {(c + 1) * PERIOD_S} s"
        fa, fb = axes_of(run, c)
        pitch, yaw = fa.stroke_m / plants[0].lever_m, fb.stroke_m / plants[1].lever_m
        for name, got, angle, bound, lever in (("GimbalPitch", r.signals["GimbalPitch"], pitch, bounds[0],
                                                 plants[0].lever_m),
                                                ("GimbalYaw", r.signals["GimbalYaw"], yaw, bounds[1],
                                                 plants[1].lever_m)):
            tol = 0.005 + math.degrees(bound * (pitch ** 2 + yaw ** 2) + 0.5e-6 / lever) + 1e-9
            assert abs(got - math.degrees(angle)) <= tol, \
                f"cycle {c}: {name} {got} deg, strokes say {math.degrees(angle):.5f} deg (tolerance {tol:.5f})"


def test_feedback_values_decode_as_the_dbc_says(acme_run, plants):
    """Level-1 screw (rigid): motor angle = N·stroke, so the resolver reads
    round((x/lead mod 1)·65536) mod 65536 (±6.6 counts from the stroke's ±0.5 µm, +1 for its
    own count) and the speed N·stroke rate (±0.05 rpm, ±0.005 mm/s); the level-1 drive and
    motor put the demanded torque on the rotor (the demand of the same cycle, ±1 LSB); a
    level-1 motor has no windings (zero phase currents); at rest at the end the load holds the
    nozzle's weight moment k·x."""
    run = acme_run
    demands = [s.torques for s in run.board.sent if s.kind == "demand"]
    assert len(demands) == CYCLES
    for i, plant in enumerate(plants):
        n = plant.design.ratio_rad_per_m
        lead = 2 * math.pi / n
        res_tol = 0.5e-6 / lead * COUNTS_PER_TURN + 1.0
        speed_tol = n * 0.005e-3 + 0.05 * 2 * math.pi / 60 + 1e-9
        for k in range(CYCLES):
            ax = axes_of(run, k)[i]
            want = round((ax.stroke_m / lead) % 1.0 * COUNTS_PER_TURN) % COUNTS_PER_TURN
            diff = (ax.resolver_counts - want + COUNTS_PER_TURN // 2) % COUNTS_PER_TURN - COUNTS_PER_TURN // 2
            assert abs(diff) <= res_tol, \
                f"axis {'AB'[i]} cycle {k}: resolver {ax.resolver_counts} counts, the stroke " \
                f"{ax.stroke_m * 1e6:.0f} um says {want}"
            assert abs(ax.speed_rad_s - n * ax.stroke_rate_m_s) <= speed_tol, \
                f"axis {'AB'[i]} cycle {k}: speed {ax.speed_rad_s} rad/s, N x stroke rate {n * ax.stroke_rate_m_s}"
            assert abs(ax.torque_n_m - demands[k][i]) <= 0.001 + 1e-9, \
                f"axis {'AB'[i]} cycle {k}: motor torque {ax.torque_n_m}, demanded {demands[k][i]}"
            assert ax.phase_currents_a == (0.0, 0.0, 0.0)
        last = axes_of(run, CYCLES - 1)[i]
        want_load = plant.spring_n_m * last.stroke_m
        assert math.isclose(last.load_n, want_load, abs_tol=2.0 + 0.05 * abs(want_load)), \
            f"axis {'AB'[i]}: load {last.load_n} N at rest, k*x = {want_load} N"
    # Negative motor angles wrap to the top of the range (a clamp would read 0): B's first
    # 0.1 mm below zero are 0..-0.02 turn.
    near_zero = [axes_of(run, k)[1] for k in range(CYCLES) if -1e-4 < axes_of(run, k)[1].stroke_m < -5e-6]
    assert near_zero and all(a.resolver_counts > COUNTS_PER_TURN * 0.97 for a in near_zero), \
        [(a.stroke_m, a.resolver_counts) for a in near_zero[:5]]


def test_hostile_frames_are_counted_exactly_and_start_no_cycle(acme_run):
    run = acme_run
    model = run.expected_rx
    # The model agrees with what each frame was built to be.
    for s in run.board.sent:
        want = "demand_accepted" if s.kind == "demand" else s.frame.note
        assert model.kinds[s.index] == want, f"sent #{s.index} ({s.frame.note or s.kind}): model says " \
                                             f"{model.kinds[s.index]}"
    assert model.counts["demand_accepted"] == model.counts["sync"] == CYCLES
    injected = [s for s in run.board.sent if s.kind == "inject"]
    assert {s.frame.note for s in injected} == {"bad_crc", "bad_counter", "bad_dlc", "unknown_id"}
    got = run.summary.get("rx", {})
    wrong = {k: (got.get(k), model.counts[k]) for k in RX_COUNTERS if got.get(k) != model.counts[k]}
    assert not wrong, (f"summary.json rx counters (got, expected from the {len(run.board.sent)} frames sent: "
                       f"{CYCLES} demands, {len(injected)} hostile): {wrong}; all rx: {got}")
    # No hostile frame started a cycle: exactly one feedback per demand, none in a quiet window.
    assert not run.board.anomalies, "\n".join(run.board.anomalies[:20])
    assert run.summary["cycles"] == CYCLES and sorted(run.board.feedback) == list(range(CYCLES))


def test_fd_protocol_refused_on_a_classic_interface(tvc_hil_bin, vcan_classic_iface, tmp_path):
    """A DBC with FD messages on an MTU-16 interface: a clear error naming the MTU, a non-zero
    exit, no panic, nothing started."""
    iface = vcan_classic_iface
    r = run_cli(tvc_hil_bin, ["run", "--bus", iface, "--clock", "stepped", "--duration", "0.01",
                              "--config", str(ACME_CONFIG), "--out", str(tmp_path / "out")], timeout=60)
    out = r.stdout + r.stderr
    assert r.returncode not in (0, 101) and r.returncode > 0, f"exit code {r.returncode}\n{out}"
    assert "tvc-hil ready" not in r.stdout, out
    assert re.search(r"mtu", out, re.IGNORECASE), f"the error does not mention the MTU:\n{out}"
    assert not re.search(r"panick|backtrace", out, re.IGNORECASE), out
