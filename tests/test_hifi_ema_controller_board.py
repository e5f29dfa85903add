"""Issue 16: a board at the `ema_controller` cut point on the high-fidelity chain (stepped clock).

configs/callisto-hifi.toml, EMA1 at the cut point: PDE 3 (field-oriented current control),
motor 3 (dq PMSM with losses and cogging), transmission 6 (compliant screw with friction,
efficiencies and backlash). `tvc_peer.ema_board.EmaBoard` plays the board with a stiff P-P
cascade (w = 100 rad/s, z = 0.8; at the default 30 rad/s the friction band below would be 11x
wider and mean nothing) and commands a 3 mm stroke step at cycle 20.

Prediction, independent of the simulator (`tvc_peer.hifi_chain`): the linear chain (rotor with
the motor's viscous friction, the compliant screw's spring and damper, the nut's viscous
friction, load plus screw mass along the stroke with the nozzle's gravity spring, the drive's
current loop as a first-order lag at its 1800 rad/s bandwidth) discretised exactly with the
board's demand held over each 1 ms period.

Tolerance, from the config's figures, for what the linear model leaves out, each a bounded
disturbance held over a 100 us physics substep and carried to the stroke through the closed
loop by the L1 norm of its impulse response (G_F per N at the nut, G_T per N·m on the rotor;
for this loop G_F ≈ 1.02 × the static 1/(N²·Kv·Kp), i.e. the dynamic counterpart of the dead
band |e| ≤ F/(N²·Kv·Kp)):
- at the nut: the breakaway friction F_S (the Stribeck peak; sliding friction stays below it)
  plus the efficiency loss, at most max(1/η_d − 1, 1 − η_b)·|F| of the chain force F, |F|
  taken at its peak along the linear response;
- on the rotor: the cogging amplitudes' sum, the core and magnet loss torques (their loss
  powers grow at least linearly with speed below their reference speeds, so the torque P/ω is
  at most P_ref·p/ω_e,ref + P_mag,ref/ω_mag,ref at the speeds and currents reached, which the
  test checks), and the frames' quantisation as the torque it makes in the board's law
  (½ LSB of torque, Kv·Kp·N·½ LSB of stroke, Kv·½ LSB of speed);
- backlash/2 (inside the play the nut and the load are apart by up to b/2 with only the
  preload spring between them) plus ½ LSB of the stroke reading.
Asserted: every stroke within that of the linear prediction, and the final stroke (at rest)
within the static dead band (F_S + 0.2·k_g·x)/(N²·Kv·Kp) (0.2: that efficiency factor) + cogging/(N·Kv·Kp) + b/2 of the
linear model's. What is not bounded: the real current loop's sampling and voltage limits
against the first-order lag (the demand stays below the torque limit and the back-EMF far below
the bus voltage, checked), the simulator's integrator at 100 us (the chain mode, 738 rad/s,
gets 85 physics steps per oscillation).
"""

import tomllib

import numpy as np

from tvc_peer.ema_board import BoardDesign, EmaBoard, run_board_session
from tvc_peer.hifi_chain import OMEGA, Chain, Loop, X

CYCLES = 300
STEP_AT = 20
STEP_M = 0.003


def ref(k):
    return STEP_M if k >= STEP_AT else 0.0


def hifi_cut_point(repo_root, tmp_path, cut_point):
    text = (repo_root / "configs" / "callisto-hifi.toml").read_text()
    first = text.index('name = "EMA1"')
    text = text[:first] + f'name = "EMA1"\ncut_point = "{cut_point}"' + text[first + len('name = "EMA1"'):]
    cfg = tmp_path / f"{cut_point}.toml"
    cfg.write_text(text)
    with open(cfg, "rb") as fh:
        return cfg, tomllib.load(fh)


def tolerance(c: dict, loop: Loop, dem, states, peak_force: float):
    """(dynamic bound, static bound), m: the derivation is in the module docstring."""
    a = c["actuator"][0]
    t, m, losses = a["transmission"], a["motor"], a["motor"]["losses"]
    ch, n = loop.chain, loop.chain.ratio
    eff = max(1.0 / t["efficiency_direct"] - 1.0, 1.0 - t["efficiency_back"])
    nut = t["breakaway_friction_n"] + eff * peak_force
    cogging = sum(abs(h[0]) for h in losses["cogging"])
    p = m["pole_pairs"]
    # The loss-torque bound holds below the reference speeds and current: check they are not reached.
    kt = 1.5 * p * m["flux_linkage_wb"]
    speed = float(np.max(np.abs(states[:, OMEGA])))
    assert p * speed <= losses["core_ref_speed_rad_s"] and speed <= losses["magnet_ref_speed_rad_s"], speed
    assert float(np.max(np.abs(dem))) / kt <= losses["magnet_ref_current_a"]
    assert p * speed * m["flux_linkage_wb"] <= losses["core_ref_voltage_v"]
    loss_torque = losses["core_ref_power_w"] * p / losses["core_ref_speed_rad_s"] \
        + losses["magnet_ref_power_w"] / losses["magnet_ref_speed_rad_s"]
    quant = 0.0005 + loop.kv * loop.kp * n * 1e-6 + loop.kv * 0.025
    half_play = t["backlash_m"] / 2
    dynamic = loop.l1_gain(1) * nut + loop.l1_gain(2) * (cogging + loss_torque + quant) + half_play + 1e-6
    stiff = n * n * loop.kv * loop.kp
    static = (t["breakaway_friction_n"] + eff * ch.spring * STEP_M) / stiff + cogging * n / stiff + half_play + 1e-6
    return dynamic, static


def test_board_tracks_on_the_high_fidelity_chain(tvc_hil_bin, vcan_iface, dbc_path, repo_root, period_s, tmp_path):
    import cantools

    cfg, c = hifi_cut_point(repo_root, tmp_path, "ema_controller")
    chain = Chain.from_config(c, 0)
    design = BoardDesign.from_config(c, 0, chain.load_mass, w=100.0)
    loop = Loop(chain, design.kp, design.kv, period_s, c["loop"]["substeps"])
    assert loop.spectral_radius() < 0.99
    states, dem = loop.response(ref, CYCLES)
    assert float(np.max(np.abs(dem))) < design.torque_limit_n_m, "the linear model must not saturate"
    dynamic, static = tolerance(c, loop, dem, states, loop.peak_chain_force(ref, CYCLES))
    assert dynamic < 0.2 * STEP_M and static < 0.05 * STEP_M, (dynamic, static)  # bounds that mean something

    db = cantools.database.load_file(str(dbc_path))
    board = EmaBoard(db, design, actuator=0)
    run = run_board_session(tvc_hil_bin, vcan_iface, dbc_path, cfg, period_s, tmp_path / "run", CYCLES, board, ref)
    problems = run.common_problems()
    assert not problems, "\n".join(problems[:20])
    assert run.summary["rx"]["demand_accepted"] == CYCLES

    fb = db.get_message_by_name("EMA1_FEEDBACK").frame_id
    strokes = {r.cycle: r.signals["Stroke"] * 1e-3 for r in run.emu.received if r.arbitration_id == fb}
    assert sorted(strokes) == list(range(CYCLES)), "EMA1_FEEDBACK every cycle"
    got = np.array([strokes[k] for k in range(CYCLES)])
    want = states[:, X]
    worst = float(np.max(np.abs(got - want)))
    at = int(np.argmax(np.abs(got - want)))
    assert worst <= dynamic, (f"stroke off the linear prediction by {worst * 1e3:.4f} mm at cycle {at} "
                              f"(bound {dynamic * 1e3:.4f} mm)")
    assert abs(got[-1] - want[-1]) <= static, (f"final stroke {got[-1] * 1e3:.4f} mm, linear {want[-1] * 1e3:.4f} "
                                               f"mm, static band {static * 1e3:.4f} mm")
