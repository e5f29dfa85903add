"""The landing computer's control law (tests/tvc_peer/landing_computer.py) without a bus: it flies
a point-mass model of configs/callisto-landing.toml written here from the configuration (vertical
and horizontal translation of the centre of mass under thrust along the body axis and gravity, the
engine's first-order lag, small-angle attitude about pitch and yaw from the gimbal moment T l_c
sin(delta) and about roll from the RCS thrusters' couples, the legs latching a deployment time
after the command, the pad at the lowest contact point), and the TVC_VEHICLE_CMD frames it sends
are checked with cantools and the peer's independent E2E code.

Expectations from the configuration and physics: touchdown below the touchdown speed limit, the
legs latched before it, the engine cut on contact, the landing within one body radius of the target
from an offset start, the throttle always inside the engine's range, the attitude small.
"""

import math
import tomllib

import cantools
import pytest

from tvc_peer.e2e import E2EProfile
from tvc_peer.landing_computer import (TOUCHDOWN_SPEED_LIMIT_M_S, VEHICLE_CMD_ID, Command, LandingComputer,
                                       LandingController, LandingParams, Observation)

DT = 0.02          # the controller's period (the vcan test's loop period)
SUBSTEPS = 10
DEPLOY_S = 0.9     # the config's deployment time (its [vehicle.legs.helium] comment)
NOZZLE_EXIT_M = 1.0
FOOT_BELOW_NOZZLE_M = 0.66   # deployed feet below the nozzle exit (the config's latch_angle_deg comment)


@pytest.fixture(scope="module")
def config(repo_root):
    with open(repo_root / "configs" / "callisto-landing.toml", "rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="module")
def params(config):
    return LandingParams.from_config(config)


def quat_small(rx, ry, rz):
    n = math.sqrt(1 + (rx * rx + ry * ry + rz * rz) / 4)
    return (1 / n, rx / 2 / n, ry / 2 / n, rz / 2 / n)


def fly(p: LandingParams, tau_s: float, start_yz=(0.0, 0.0), start_v_yz=(0.0, 0.0), t_end=30.0,
        controller=None, roll_rate_rad_s=0.0):
    """Fly the point mass; returns the log of the flight."""
    c = controller or LandingController(p)
    x, (y, z) = p.initial_position_m[0], start_yz
    vx, (vy, vz) = 0.0, start_v_yz
    th = [0.0, 0.0, 0.0]   # small rotation angles about body x, y, z
    om = [roll_rate_rad_s, 0.0, 0.0]
    m = p.mass_dry_kg + p.propellant_kg
    thrust = m * p.gravity_m_s2          # hovering at the start
    deploy_at = None
    touchdown = None
    log = dict(throttle=[], tilt=[], roll=[], rcs_on=0, touchdown=None, latched_at=None, cut_at=None, final=None)
    t = 0.0
    i_x = p.inertia_kg_m2[0]
    while t < t_end:
        latched = deploy_at is not None and t >= deploy_at + DEPLOY_S
        offset = NOZZLE_EXIT_M + (FOOT_BELOW_NOZZLE_M if latched else 0.0)
        clearance = x - offset
        contact = touchdown is not None
        o = Observation(t_s=t, height_m=clearance, position_m=(x, y, z), velocity_m_s=(vx, vy, vz),
                        quat=quat_small(*th), rate_rad_s=tuple(om), thrust_n=thrust, propellant_kg=None,
                        legs_latched=p.leg_count if latched else 0, legs_contact=p.leg_count if contact else 0)
        cmd = c.step(o)
        if cmd.legs_deploy and deploy_at is None:
            deploy_at = t
        if latched and log["latched_at"] is None:
            log["latched_at"] = t
        if not cmd.engine_on and log["cut_at"] is None:
            log["cut_at"] = t
        log["throttle"].append(cmd.throttle)
        target = cmd.throttle * p.rated_thrust_n if cmd.engine_on else 0.0
        roll_torque = sum(tq * sign for (sign, tq), on in zip(p.rcs_roll, cmd.rcs) if on)
        log["rcs_on"] += any(cmd.rcs)
        h = DT / SUBSTEPS
        for _ in range(SUBSTEPS):
            thrust += (target - thrust) * (1 - math.exp(-h / tau_s))
            if touchdown is None:
                # thrust along x_B: world (1, th_z, -th_y) for small angles
                ax = thrust / m - p.gravity_m_s2
                ay, az = thrust / m * th[2], -thrust / m * th[1]
                vx, vy, vz = vx + ax * h, vy + ay * h, vz + az * h
                x, y, z = x + vx * h, y + vy * h, z + vz * h
                authority = thrust * p.l_c_m
                alpha = [roll_torque / i_x,
                         -authority * math.sin(math.radians(cmd.pitch_deg)) / p.inertia_kg_m2[1],
                         authority * math.sin(math.radians(cmd.yaw_deg)) / p.inertia_kg_m2[2]]
                for j in range(3):
                    om[j] += alpha[j] * h
                    th[j] += om[j] * h
                if x - offset <= 0.0:
                    touchdown = dict(t=t, vx=vx, y=y, z=z, latched=latched)
                    log["touchdown"] = touchdown
        log["tilt"].append(math.degrees(math.hypot(th[1], th[2])))
        log["roll"].append((math.degrees(th[0]), math.degrees(om[0])))
        t += DT
        if touchdown is not None and log["cut_at"] is not None and t > touchdown["t"] + 1.0:
            break
    log["final"] = dict(x=x, y=y, z=z)
    return log


def test_the_configuration_gives_the_controllers_vehicle(params, config):
    # hover: the config's initial throttle holds the mass the computer computes, within 1%
    hover = params.mass_dry_kg + params.propellant_kg
    want = config["vehicle"]["engine"]["initial_throttle"] * params.rated_thrust_n / params.gravity_m_s2
    assert abs(hover - want) / want < 0.01, (hover, want)
    assert params.leg_count == 4 and params.l_c_m > 0
    # two thrusters each way about roll
    assert sorted(s for s, _ in params.rcs_roll) == [-1, -1, 1, 1]


@pytest.mark.parametrize("start_yz,start_v_yz", [((0.0, 0.0), (0.0, 0.0)), ((0.4, -0.3), (0.2, 0.1))])
def test_the_point_mass_lands_softly_on_its_legs_near_the_target(params, config, start_yz, start_v_yz):
    tau = config["vehicle"]["engine"]["response_time_constant_s"]
    log = fly(params, tau, start_yz, start_v_yz)
    td = log["touchdown"]
    assert td is not None, "no touchdown in 30 s"
    assert td["latched"], "touched down before the legs latched"
    assert -td["vx"] < TOUCHDOWN_SPEED_LIMIT_M_S, td
    assert math.hypot(td["y"], td["z"]) < params.body_radius_m, td
    assert log["cut_at"] is not None and log["cut_at"] >= td["t"], log["cut_at"]
    lo, hi = params.throttle_range
    assert all(lo <= u <= hi for u in log["throttle"])
    assert max(log["tilt"]) < LandingController(params).max_tilt_deg + 1.0


def test_without_the_descent_profile_the_touchdown_is_too_hard(params, config):
    # The check above can fail: a controller that asks for 3 m/s down to the ground lands too hard.
    tau = config["vehicle"]["engine"]["response_time_constant_s"]
    hard = LandingController(params, v_touch_m_s=3.0, v_max_m_s=3.0)
    td = fly(params, tau, controller=hard)["touchdown"]
    assert td is not None and -td["vx"] > TOUCHDOWN_SPEED_LIMIT_M_S, td


class _FakeEmu:
    def __init__(self, db):
        self.db = db
        self.received = []


def test_the_vehicle_command_frame_decodes_with_cantools_and_passes_e2e(repo_root, params):
    db = cantools.database.load_file(str(repo_root / "can-protocol" / "dbc" / "tvc_bench.dbc"))
    lc = LandingComputer(_FakeEmu(db), LandingController(params), DT)
    profile = E2EProfile.from_message(db.get_message_by_frame_id(VEHICLE_CMD_ID))
    for n in range(20):
        cmd = Command(throttle=0.4 + 0.01 * n, engine_on=n % 2 == 0, legs_deploy=n > 3,
                      rcs=(n % 3 == 0, False, True, n % 5 == 0))
        f = lc.vehicle_frame(cmd)
        assert f.arbitration_id == VEHICLE_CMD_ID and len(f.data) == 8
        assert profile.crc_ok(f.data) and profile.counter_of(f.data) == n % profile.counter_modulus
        sig = db.decode_message(VEHICLE_CMD_ID, f.data, decode_choices=False)
        assert abs(sig["Throttle"] - cmd.throttle) <= 0.5e-4
        assert (sig["EngineOn"], sig["LegsDeploy"]) == (int(cmd.engine_on), int(cmd.legs_deploy))
        assert [sig[f"Rcs{k}"] for k in range(1, 9)] == [int(b) for b in cmd.rcs] + [0] * 4


def test_the_rcs_stops_a_roll_and_holds_it_within_the_deadband(params, config):
    # A 1 deg/s roll at the start: the thrusters' couple (2 x 27.5 N m on I_x) stops it, and the
    # roll stays within the deadband plus what the switching line lets overshoot; without the
    # RCS (no thrusters) it would be 12 deg by the touchdown.
    tau = config["vehicle"]["engine"]["response_time_constant_s"]
    c = LandingController(params)
    log = fly(params, tau, roll_rate_rad_s=math.radians(1.0), controller=c)
    assert log["rcs_on"] > 0, "the RCS never fired"
    td = log["touchdown"]
    assert td is not None
    n_td = round(td["t"] / DT)
    late = log["roll"][n_td // 2:n_td]
    bound = math.degrees(c.roll_deadband_rad) + 1.0
    assert max(abs(r) for r, _ in late) < bound, max(abs(r) for r, _ in late)
    assert max(abs(w) for _, w in late) < 0.5
