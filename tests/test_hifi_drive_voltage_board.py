"""Issue 16: a board at the `drive_voltage` cut point on motor 3 with the compliant screw.

configs/callisto-hifi.toml, EMA1 at the cut point: the simulator runs motor 3 (dq PMSM with
losses and cogging) through an ideal inverter and transmission 6 (compliant screw with
friction, efficiencies and backlash). `tvc_peer.ema_board.VoltageBoard` plays the board: the
stiff P-P cascade of test_hifi_ema_controller_board.py (w = 100 rad/s), i_q = τ/K_t with
i_d = 0, its own dq current PIs (w_c = 300 rad/s, back-EMF feedforward) at the 1 kHz loop rate,
and commands a 3 mm stroke step at cycle 20.

Prediction, independent of the simulator (`tvc_peer.hifi_chain.VoltageLoop`): the chain's
linear model with the q winding `L_q·i_q' = v_q − R·i_q − p·ψ·ω` in place of the drive's lag,
torque `K_t·i_q`, discretised exactly with the board's voltage held over each period, closed by
the board's own law.

Tolerance, as in test_hifi_ema_controller_board.py (each left-out effect a bounded
disturbance carried to the stroke by the L1 norm of the closed loop's impulse response):
breakaway friction plus max(1/η_d − 1, 1 − η_b)·|F|peak at the nut; the cogging amplitudes
and the core and magnet loss torques on the rotor; ½ LSB of the voltage frame on v_q; ½ LSB
of the stroke, speed and phase-current readings (an i_q error of at most ½ LSB of each of two
phases' share, ≤ 0.05 A) through the board's law; backlash/2 and ½ LSB of the stroke
reading. Not bounded: the d axis (i_d stays near 0 by the board's own loop; its reluctance
torque 1.5·p·(L_d − L_q)·i_d·i_q is second order) and the simulator's integrator.
"""

import numpy as np

from test_hifi_ema_controller_board import CYCLES, STEP_M, hifi_cut_point, ref
from tvc_peer.ema_board import BoardDesign, MotorDesign, VoltageBoard, run_board_session
from tvc_peer.hifi_chain import OMEGA, TAU, X, Chain, VoltageLoop


def tolerance(c: dict, loop: VoltageLoop, speed_peak: float, iq_peak: float, peak_force: float) -> float:
    a = c["actuator"][0]
    t, m, losses = a["transmission"], a["motor"], a["motor"]["losses"]
    p = m["pole_pairs"]
    assert p * speed_peak <= losses["core_ref_speed_rad_s"] and speed_peak <= losses["magnet_ref_speed_rad_s"]
    assert iq_peak <= losses["magnet_ref_current_a"]
    assert p * speed_peak * m["flux_linkage_wb"] <= losses["core_ref_voltage_v"]
    eff = max(1.0 / t["efficiency_direct"] - 1.0, 1.0 - t["efficiency_back"])
    nut = t["breakaway_friction_n"] + eff * peak_force
    rotor = sum(abs(h[0]) for h in losses["cogging"]) \
        + losses["core_ref_power_w"] * p / losses["core_ref_speed_rad_s"] \
        + losses["magnet_ref_power_w"] / losses["magnet_ref_speed_rad_s"]
    readings = loop.l1_noise(X) * 1e-6 + loop.l1_noise(OMEGA) * 0.025 + loop.l1_noise(TAU) * loop.kt * 0.05
    return (loop.l1_gain(1) * nut + loop.l1_gain(2) * rotor + loop.l1_gain(0) * 0.005 + readings
            + t["backlash_m"] / 2 + 1e-6)


def test_voltage_board_tracks_on_motor3_and_the_compliant_screw(tvc_hil_bin, vcan_iface, dbc_path, repo_root,
                                                                period_s, tmp_path):
    import cantools

    cfg, c = hifi_cut_point(repo_root, tmp_path, "drive_voltage")
    chain = Chain.from_config(c, 0)
    design = BoardDesign.from_config(c, 0, chain.load_mass, w=100.0)
    motor = MotorDesign.from_config(c, 0)
    loop = VoltageLoop(chain, design, motor, period_s, substeps=c["loop"]["substeps"])
    want, vq, speed, iq = loop.response(ref, CYCLES)
    assert float(np.max(np.abs(vq))) < 327.0 and float(np.max(np.abs(iq))) * loop.kt < design.torque_limit_n_m
    bound = tolerance(c, loop, float(np.max(np.abs(speed))), float(np.max(np.abs(iq))),
                      loop.peak_chain_force(ref, CYCLES))
    assert bound < 0.2 * STEP_M, bound

    db = cantools.database.load_file(str(dbc_path))
    board = VoltageBoard(db, design, motor, period_s)
    run = run_board_session(tvc_hil_bin, vcan_iface, dbc_path, cfg, period_s, tmp_path / "run", CYCLES, board, ref)
    problems = run.common_problems()
    assert not problems, "\n".join(problems[:20])
    assert run.summary["rx"]["demand_accepted"] == CYCLES

    fb = db.get_message_by_name("EMA1_FEEDBACK").frame_id
    strokes = {r.cycle: r.signals["Stroke"] * 1e-3 for r in run.emu.received if r.arbitration_id == fb}
    assert sorted(strokes) == list(range(CYCLES)), "EMA1_FEEDBACK every cycle"
    got = np.array([strokes[k] for k in range(CYCLES)])
    worst = float(np.max(np.abs(got - want)))
    at = int(np.argmax(np.abs(got - want)))
    assert worst <= bound, (f"stroke off the linear prediction by {worst * 1e3:.4f} mm at cycle {at} "
                            f"(bound {bound * 1e3:.4f} mm)")
