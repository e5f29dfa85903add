"""Closed-loop landing (vcan, stepped clock, issue 14): the landing computer of
tvc_peer.landing_computer lands the vehicle of configs/callisto-landing.toml over CAN.

The simulator runs ``tvc-hil run --config <landing config at a 20 ms period> --clock stepped --bus
vcan0 --duration 15 --out DIR``. To keep the VM's run short (the Python side's per-cycle work under
the VM's emulation dominates) the loop period is 20 ms instead of the config's 1 ms, with 200
substeps so that the physics step stays the config's 100 us (within the landing's step limit: the
simulator refuses a larger one); the computer's loops (1.5 rad/s attitude, 2 1/s vertical velocity)
are far below the 25 Hz Nyquist rate of 50 Hz. The vehicle starts hovering 20 m above the pad with
its legs stowed; every cycle the computer sends a TVC_CMD and a TVC_VEHICLE_CMD (engine, throttle,
legs, RCS) from the IMU, altimeter, navigation, engine and leg-switch frames (never the truth frames).

Expectations, from the configuration and physics only (never from the simulator's output):
1. the bench contract of any stepped run (tvc_peer.bench), the receive counters as the contract's
   model computes them from the frames the peer sent: every TVC_VEHICLE_CMD accepted, no E2E error;
   no frame the computer received failed its E2E check; no value clamped to the DBC range;
2. touchdown, with all four legs latched and in contact at the end (summary.json vehicle.landing);
3. the vertical velocity at the last cycle before the first touch (signals.csv) below the
   touchdown limit the legs are sized for, and summary.json's figure is that one;
4. the landing point within one body radius (the legs' hinge radius, from the config) of the
   target, the point the vehicle started above;
5. no tipping: after touchdown the tilt stays below a quarter of the static tipping angle
   atan((R/sqrt 2)/h) (R the footprint radius from the leg geometry, h the centre of mass above
   the feet), and at the end it is below 1 deg (four legs on a level pad);
6. the body rates decay after touchdown: smaller over the last half second than over the half
   second after the touch, and below 0.5 deg/s at the end.

Run on these machines (from the repo root, after cargo build --release):
    TVC_HIL_BIN=$PWD/target/release/tvc-hil vcan-setup/with-vcan.sh --rwdir $PWD/target \\
        --ro-cache $PWD/.venv --ro-cache $PWD/target/release -- \\
        .venv/bin/python -m pytest -v tests/test_landing_closed_loop.py
(or ./test.sh -- -k landing_closed_loop).
"""

import math
import re
import time
import tomllib

import pytest

from tvc_peer.flight_computer import tilt_rad
from tvc_peer.landing_computer import TOUCHDOWN_SPEED_LIMIT_M_S, LandingController, LandingParams, run_landing

RUN_S = 15.0
PERIOD_S = 0.02
PHYSICS_STEP_S = 1e-4      # the config's: 1 ms / 10 substeps


@pytest.fixture(scope="module")
def landing_config_path(repo_root):
    path = repo_root / "configs" / "callisto-landing.toml"
    if not path.is_file():
        pytest.fail(f"landing config missing: {path}", pytrace=False)
    return path


def coarse_config(path, tmp_path):
    """The landing config at the test's period, the physics step unchanged."""
    text = path.read_text()
    substeps = round(PERIOD_S / PHYSICS_STEP_S)
    text, n1 = re.subn(r"(?m)^period_s = [0-9.e-]+", f"period_s = {PERIOD_S}", text, count=1)
    text, n2 = re.subn(r"(?m)^substeps = [0-9]+", f"substeps = {substeps}", text, count=1)
    assert n1 == 1 and n2 == 1, "the landing config's [loop] has no period_s/substeps line"
    out = tmp_path / "callisto-landing-coarse.toml"
    out.write_text(text)
    config = tomllib.loads(text)
    assert config["loop"]["period_s"] / config["loop"]["substeps"] == pytest.approx(PHYSICS_STEP_S)
    return out, config


def footprint_and_tipping(config, params):
    """Footprint radius of the deployed feet and the static tipping angle, from the leg geometry:
    the tip at (x, r) in the leg's plane, turned by the latch angle about the hinge."""
    legs = config["vehicle"]["legs"]["leg"]
    radii, feet_x = [], []
    for leg in legs:
        (hx, hr), (tx, tr) = leg["hinge_m"], leg["tip_m"]
        lam = math.radians(leg["latch_angle_deg"])
        dx, dr = tx - hx, tr - hr
        # opening by lambda swings the stowed (forward-pointing) leg outward and aft
        x = hx + dx * math.cos(lam) + dr * math.sin(lam)
        r = hr - dx * math.sin(lam) + dr * math.cos(lam)
        radii.append(r)
        feet_x.append(x)
    r_foot = min(radii)
    h = max(feet_x) + params.l_c_m   # centre of mass l_c forward of the gimbal, feet x aft of it
    return r_foot, math.degrees(math.atan((r_foot / math.sqrt(2)) / h))


def test_landing_closed_loop(tvc_hil_bin, vcan_iface, dbc_path, landing_config_path, tmp_path):
    path, config = coarse_config(landing_config_path, tmp_path)
    params = LandingParams.from_config(config)
    cycles = round(RUN_S / PERIOD_S)
    controller = LandingController(params, target_yz_m=params.initial_position_m[1:])
    t0 = time.monotonic()
    landing = run_landing(tvc_hil_bin, vcan_iface, dbc_path, path, PERIOD_S, tmp_path / "landing", cycles,
                          controller)
    wall_s = time.monotonic() - t0
    run, computer = landing.run, landing.computer
    summary = run.summary
    rx = summary.get("rx", {})
    veh = summary.get("vehicle") or {}
    land = veh.get("landing") or {}
    cols = run.signals
    t = cols["t_s"]
    touched = [k for k, v in enumerate(cols["vehicle.touchdown"]) if v >= 0.5]
    report = (f"\nwall time {wall_s:.1f} s for {cycles} cycles; computer cut the engine at {controller.cut_at_s} s\n"
              f"summary rx {rx}\nsummary vehicle.landing {land}\n"
              f"final position {veh.get('position_world_m')}, velocity {veh.get('velocity_world_m_s')}")
    print(report)

    # 1. the contract, the vehicle commands, E2E both ways
    probs = run.common_problems(extra_signal_columns_ok=True)
    assert not probs, "stepped run broke the contract:\n  " + "\n  ".join(probs[:40]) + report
    assert rx.get("vehicle_cmd_accepted") == cycles and rx.get("vehicle_cmd_e2e_errors") == 0, report
    assert not computer.rejected, "frames failed E2E at the computer:\n" + "\n".join(computer.rejected[:20])
    assert summary["tx"].get("clamped_values") == 0, f"values clamped to the DBC range: {summary['tx']}{report}"

    # 2. touchdown on four legs
    assert touched, "no touchdown in the run" + report
    assert land.get("touchdown") is True and land.get("legs") == 4, report
    assert land.get("legs_latched") == 4 and land.get("legs_in_contact") == 4, report

    # 3. touchdown speed
    k0 = touched[0]
    assert k0 > 0, report
    v_td = cols["vehicle.velocity_x_m_s"][k0 - 1]
    assert -v_td < TOUCHDOWN_SPEED_LIMIT_M_S, f"touchdown at {-v_td:.3f} m/s{report}"
    assert land.get("touchdown_vertical_velocity_m_s") == pytest.approx(v_td, abs=1e-9), report
    legs_latched_at = [next((k for k, v in enumerate(cols[f"vehicle.leg{n}_latched"]) if v >= 0.5), None)
                       for n in range(1, 5)]
    assert all(k is not None and k < k0 for k in legs_latched_at), f"legs latched at {legs_latched_at}{report}"

    # 4. the landing point
    y, z = cols["vehicle.position_y_m"][-1], cols["vehicle.position_z_m"][-1]
    ty, tz = params.initial_position_m[1:]
    miss = math.hypot(y - ty, z - tz)
    assert miss < params.body_radius_m, f"landed {miss:.3f} m from the target{report}"

    # 5. no tipping
    r_foot, tipping_deg = footprint_and_tipping(config, params)
    tilt = [math.degrees(tilt_rad((w, x, yq, zq))) for w, x, yq, zq in
            zip(cols["vehicle.quat_w"], cols["vehicle.quat_x"], cols["vehicle.quat_y"], cols["vehicle.quat_z"])]
    after = tilt[k0:]
    assert max(after) < tipping_deg / 4, (f"tilt {max(after):.2f} deg after touchdown, tipping angle "
                                          f"{tipping_deg:.2f} deg (footprint {r_foot:.2f} m){report}")
    assert tilt[-1] < 1.0, f"final tilt {tilt[-1]:.3f} deg{report}"

    # 6. rates decay
    half = round(0.5 / PERIOD_S)
    assert len(t) - k0 > 4 * half, f"only {len(t) - k0} cycles after touchdown{report}"

    def rate_max(rows):
        return max(math.sqrt(sum(cols[f"vehicle.rate_{a}_deg_s"][k] ** 2 for a in "xyz")) for k in rows)

    early, late = rate_max(range(k0, k0 + half)), rate_max(range(len(t) - half, len(t)))
    assert late < early and late < 0.5, f"body rate {early:.3f} deg/s after the touch, {late:.3f} at the end{report}"
