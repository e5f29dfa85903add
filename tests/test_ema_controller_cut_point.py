"""Issue 6: the `ema_controller` cut point, closed over vcan (stepped clock).

EMA1 is at the cut point: a real EMA controller board would run its position and speed loops
and send a motor torque demand; here `tvc_peer.ema_board` plays that board. The simulator
bypasses its own EMA1 controller and runs the drive, motor and screw, sending the board its
resolver, speed, stroke, phase currents and load every cycle. EMA2 stays at the
flight-computer cut point (the peer commands 0 deg yaw).

The board commands a 5 mm stroke step at cycle 50. Expected, from the config's physics alone:
the plant along the stroke is the rotor plus the nozzle's pitch inertia seen through the lever
arm, `m = J_rotor·N² + J_pitch/r²` (level-1 drive, motor and screw: the torque is the demand),
with the nozzle's weight on a vertical stand acting as a spring `k = m_E·g·l/r²` at small
angles; the board's sampled cascade on it, each demand computed from the previous cycle's
feedback and held over the period, is simulated here exactly (zero-order hold) and the
simulator's strokes must follow it within 1% of the step. The demand frames are all accepted,
EMA1 alone sends feedback (every frame E2E-valid), and the phase currents are zero (a level-1
motor has no windings) while the load is the force the stroke needs.
"""

import math

import numpy as np

from tvc_peer.ema_board import EmaBoard, StrokeAxisPlant, run_board_session

CYCLES = 600
STEP_AT = 50
STEP_M = 0.005


def test_ema_board_closes_its_loop_through_the_simulated_drive(tvc_hil_bin, vcan_iface, dbc_path, config_path,
                                                               config, period_s, tmp_path):
    import cantools

    text = config_path.read_text()
    first = text.index('name = "EMA1"')
    text = text[:first] + 'name = "EMA1"\ncut_point = "ema_controller"' + text[first + len('name = "EMA1"'):]
    cfg = tmp_path / "cut_point.toml"
    cfg.write_text(text)

    plant = StrokeAxisPlant.from_config(config, 0)
    assert plant.lever_m == 0.45  # EMA1's lever arm about the pitch axis at neutral (attach points: z = 0.45 m)
    design, spring = plant.design, plant.spring_n_m
    expected = plant.predicted_strokes(period_s, lambda k: STEP_M if k >= STEP_AT else 0.0, CYCLES)

    db = cantools.database.load_file(str(dbc_path))
    board = EmaBoard(db, design, actuator=0)
    run = run_board_session(tvc_hil_bin, vcan_iface, dbc_path, cfg, period_s, tmp_path / "run", CYCLES, board,
                            lambda k: STEP_M if k >= STEP_AT else 0.0)
    problems = run.common_problems()
    assert not problems, "\n".join(problems[:20])
    assert run.summary["rx"]["demand_accepted"] == CYCLES

    fb1, fb2 = (db.get_message_by_name(f"EMA{i}_FEEDBACK").frame_id for i in (1, 2))
    ph1 = db.get_message_by_name("EMA1_PHASES").frame_id
    strokes = {}
    phases = []
    for rec in run.emu.received:
        assert rec.arbitration_id != fb2, "EMA2 is at the flight-computer cut point: no feedback"
        if rec.arbitration_id == fb1:
            assert rec.e2e_error is None, rec.e2e_error
            strokes[rec.cycle] = rec.signals["Stroke"] * 1e-3
        if rec.arbitration_id == ph1:
            assert rec.e2e_error is None, rec.e2e_error
            phases.append(rec.signals)
    assert sorted(strokes) == list(range(CYCLES)), "EMA1_FEEDBACK every cycle"
    got = np.array([strokes[k] for k in range(CYCLES)])
    worst = float(np.max(np.abs(got - expected)))
    assert worst < 0.01 * STEP_M, f"stroke off the predicted closed loop by {worst * 1e3:.4f} mm"
    assert abs(got[-1] - STEP_M) < 0.02 * STEP_M, f"final stroke {got[-1]}"
    assert all(p["CurrentA"] == 0 and p["CurrentB"] == 0 and p["CurrentC"] == 0 for p in phases)
    # At rest at the end the load holds the nozzle's weight moment: k·x.
    assert math.isclose(phases[-1]["Load"], spring * got[-1], abs_tol=2.0 + 0.05 * spring * got[-1])
