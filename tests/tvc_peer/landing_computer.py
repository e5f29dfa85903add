"""A flight computer that lands the vehicle of configs/callisto-landing.toml over CAN (issue 14).

It runs on top of the lockstep emulator (`fc_emulator.FcEmulator`, one SYNC per period): before
each cycle k it reads the frames of cycle k-1 (the state at model time k*T) and sends, besides
TVC_CMD (pitch and yaw of the gimbal), a TVC_VEHICLE_CMD sealed with its own alive counter and
CRC (engine on/off, throttle, legs, RCS).

What it uses: the altimeter (VEH_ALTIMETER: the lowest contact point's height over the pad),
navigation (VEH_NAV_POS, VEH_NAV_VEL), the attitude (VEH_ATTITUDE), the IMU's rate (VEH_IMU_RATE),
the engine (VEH_ENGINE: thrust, propellant) and the legs' contact switches (VEH_LEGn Contact) -
never the truth frames (VEH_TRUTH_*). A frame whose E2E check fails is not used.

The control law (`LandingController`, bus-free: tests/host/test_landing_computer.py flies it
against a point-mass model):
- legs: deployed at once, from the hover (the config starts at 20 m with them stowed); the
  descent starts once every leg reports latched or after `deploy_wait_s`;
- vertical: a descent-rate profile v_ref(h) = -clamp(k_h h, v_touch, v_max) on the altimeter's
  height h, tracked by a PI loop on the vertical velocity whose output is an acceleration; the
  throttle is m (g + a) / T_rated with the mass from the configuration and VEH_ENGINE's
  propellant, within the engine's throttle range;
- horizontal: a PD loop on the navigation position and velocity asks for a small tilt (at most
  `max_tilt_deg`) toward the target;
- pitch and yaw: the PD attitude loop of tvc_peer.flight_computer through the gimbal, about the
  tilt reference;
- roll: the RCS thrusters with a deadband (bang-bang on a PD switching line);
- touchdown: when `contacts_to_cut` leg switches report contact, the engine is cut and the gimbal
  centred; the RCS stops.

The per-cycle work uses plain floats (the VM's emulation is slow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

from .bench import BenchRun, run_stepped
from .e2e import CounterSender, E2EProfile, seal
from .fc_emulator import FcEmulator, RawFrame
from .flight_computer import G0, attitude_error, quat_from_euler_zyx

VEHICLE_CMD_ID = 0x101
TOUCHDOWN_SPEED_LIMIT_M_S = 1.0  # the touchdown the legs are sized for (docs/models.md, landing)


@dataclass(frozen=True)
class LandingParams:
    """What the landing computer takes from the configuration."""

    mass_dry_kg: float            # everything but the engine's propellant
    propellant_kg: float          # at t = 0
    rated_thrust_n: float
    throttle_range: Tuple[float, float]
    l_c_m: float                  # centre of mass forward of the gimbal point, legs deployed
    inertia_kg_m2: Tuple[float, float, float]
    gimbal_limit_deg: float
    gravity_m_s2: float
    initial_position_m: Tuple[float, float, float]
    # per RCS thruster: its roll torque sign (+1, -1, or 0) and torque, N m
    rcs_roll: Tuple[Tuple[int, float], ...]
    leg_count: int
    body_radius_m: float          # the legs' hinge radius: the vehicle's skin

    @classmethod
    def from_config(cls, config: Mapping) -> "LandingParams":
        v = config["vehicle"]
        dry = v["dry"]
        nozzle = config["stand"]["nozzle"]
        engine = v["engine"]
        # (mass, x of the centre of mass in structure axes, x forward = negative)
        parts = [(float(dry["mass_kg"]), float(dry["com_m"][0])),
                 (float(nozzle["mass_kg"]), float(nozzle["com_offset_m"]))]
        legs = v.get("legs", {}).get("leg", [])
        for leg in legs:
            parts.append((float(leg["mass_kg"]), float(leg["hinge_m"][0])))
        rcs = v.get("rcs", {})
        if rcs:
            parts.append((float(rcs["propellant_kg"]), float(rcs["supply_position_m"][0])))
        propellant = 0.0
        for tank in v.get("tank", []):
            m = float(tank["propellant_mass_kg"])
            parts.append((m, float(tank["bottom_m"][0])))
            propellant += m
        mass = sum(p[0] for p in parts)
        x_c = sum(p[0] * p[1] for p in parts) / mass
        i_dry = [float(i) for i in dry["inertia_kg_m2"]]
        i_t = i_dry[1] + sum(m * (x - x_c) ** 2 for m, x in parts)
        roll = []
        for t in rcs.get("thruster", []):
            r, d, f = t["position_m"], t["direction"], float(t["thrust_n"])
            # roll moment about the structure x axis: (r x F)_x = r_y F_z - r_z F_y; body x = -x_S
            m_x = -(float(r[1]) * float(d[2]) - float(r[2]) * float(d[1])) * f
            roll.append((0 if abs(m_x) < 1e-9 else (1 if m_x > 0 else -1), abs(m_x)))
        return cls(
            mass_dry_kg=mass - propellant,
            propellant_kg=propellant,
            rated_thrust_n=float(engine["rated_thrust_n"]),
            throttle_range=tuple(float(t) for t in engine["throttle_range"]),
            l_c_m=-x_c,
            inertia_kg_m2=(i_dry[0], i_t, i_t),
            gimbal_limit_deg=float(config["stand"]["gimbal_limit_deg"]),
            gravity_m_s2=float(v.get("gravity_m_s2", G0)),
            initial_position_m=tuple(float(p) for p in v.get("initial_position_m", (0.0, 0.0, 0.0))),
            rcs_roll=tuple(roll),
            leg_count=len(legs),
            body_radius_m=max((float(leg["hinge_m"][1]) for leg in legs), default=0.5),
        )


@dataclass
class Observation:
    """What the computer knows at the start of a cycle (None: not received yet)."""

    t_s: float
    height_m: Optional[float] = None        # altimeter, valid readings only
    position_m: Optional[Sequence[float]] = None   # world, gimbal point
    velocity_m_s: Optional[Sequence[float]] = None
    quat: Optional[Sequence[float]] = None  # body -> world
    rate_rad_s: Optional[Sequence[float]] = None   # body
    thrust_n: Optional[float] = None
    propellant_kg: Optional[float] = None
    legs_latched: int = 0
    legs_contact: int = 0


@dataclass
class Command:
    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    engine_on: bool = True
    throttle: float = 0.0
    legs_deploy: bool = False
    rcs: Tuple[bool, ...] = ()


@dataclass
class LandingController:
    p: LandingParams
    target_yz_m: Tuple[float, float] = (0.0, 0.0)
    v_max_m_s: float = 2.5
    v_touch_m_s: float = 0.5
    k_h_per_s: float = 0.4           # v_ref = -k_h h between v_touch and v_max
    kv_per_s: float = 2.0            # vertical velocity loop
    ki_per_s2: float = 0.5
    omega_att_rad_s: float = 1.5
    zeta_att: float = 0.8
    omega_pos_rad_s: float = 0.4     # horizontal position loop (through the tilt)
    zeta_pos: float = 0.9
    max_tilt_deg: float = 2.0
    roll_deadband_rad: float = math.radians(0.5)
    roll_rate_gain_s: float = 2.0
    deploy_wait_s: float = 2.5
    contacts_to_cut: int = 2
    integral: float = 0.0
    descending: bool = False
    cut: bool = False
    cut_at_s: Optional[float] = None
    _last_t: Optional[float] = None

    def mass_kg(self, o: Observation) -> float:
        prop = self.p.propellant_kg if o.propellant_kg is None else o.propellant_kg
        return self.p.mass_dry_kg + prop

    def v_ref(self, h: float) -> float:
        return -max(self.v_touch_m_s, min(self.v_max_m_s, self.k_h_per_s * h))

    def step(self, o: Observation) -> Command:
        p = self.p
        dt = 0.0 if self._last_t is None else max(0.0, o.t_s - self._last_t)
        self._last_t = o.t_s
        if not self.cut and o.legs_contact >= self.contacts_to_cut:
            self.cut, self.cut_at_s = True, o.t_s
        n_rcs = len(p.rcs_roll)
        if self.cut:
            return Command(0.0, 0.0, False, p.throttle_range[0], True, (False,) * n_rcs)
        if not self.descending and (o.legs_latched >= p.leg_count or o.t_s >= self.deploy_wait_s):
            self.descending = True
        g = p.gravity_m_s2
        # vertical: hold the height until the legs are out, then follow the descent profile
        v = o.velocity_m_s[0] if o.velocity_m_s is not None else 0.0
        v_ref = self.v_ref(o.height_m) if (self.descending and o.height_m is not None) else 0.0
        e = v_ref - v
        self.integral = max(-2.0, min(2.0, self.integral + self.ki_per_s2 * e * dt))
        a = self.kv_per_s * e + self.integral
        t_lo, t_hi = p.throttle_range
        throttle = max(t_lo, min(t_hi, self.mass_kg(o) * (g + a) / p.rated_thrust_n))
        # horizontal: a tilt toward the target (small angles: the thrust's sideways share)
        tilt_y = tilt_z = 0.0
        if o.position_m is not None and o.velocity_m_s is not None:
            wn, z = self.omega_pos_rad_s, self.zeta_pos
            ay = -(wn * wn * (o.position_m[1] - self.target_yz_m[0]) + 2 * z * wn * o.velocity_m_s[1])
            az = -(wn * wn * (o.position_m[2] - self.target_yz_m[1]) + 2 * z * wn * o.velocity_m_s[2])
            lim = math.radians(self.max_tilt_deg)
            # a rotation psi about z points x_B toward +y; one theta about y toward -z
            tilt_z = max(-lim, min(lim, ay / g))
            tilt_y = max(-lim, min(lim, -az / g))
        pitch = yaw = 0.0
        rcs = [False] * n_rcs
        if o.quat is not None and o.rate_rad_s is not None:
            q_ref = quat_from_euler_zyx(0.0, tilt_y, tilt_z)
            err = attitude_error(o.quat, q_ref)
            w = o.rate_rad_s
            kp, kd = self.omega_att_rad_s ** 2, 2 * self.zeta_att * self.omega_att_rad_s
            thrust = o.thrust_n if (o.thrust_n and o.thrust_n > 0.05 * p.rated_thrust_n) else throttle * p.rated_thrust_n
            authority = thrust * p.l_c_m
            lim = p.gimbal_limit_deg

            def angle(s: float) -> float:
                return max(-lim, min(lim, math.degrees(math.asin(max(-1.0, min(1.0, s))))))

            m_y = -p.inertia_kg_m2[1] * (kp * err[1] + kd * w[1])
            m_z = -p.inertia_kg_m2[2] * (kp * err[2] + kd * w[2])
            # M_y = -T l_c sin(pitch), M_z = +T l_c sin(yaw) (flight_computer.py)
            pitch, yaw = angle(-m_y / authority), angle(m_z / authority)
            # roll: fire the thrusters whose torque opposes the switching function
            s = err[0] + w[0] * self.roll_rate_gain_s
            if abs(s) > self.roll_deadband_rad:
                want = -1 if s > 0 else 1
                rcs = [sign == want for sign, _ in p.rcs_roll]
        return Command(pitch, yaw, True, throttle, True, tuple(rcs))


class LandingComputer:
    """The controller on the bus: `fc(k)` returns the TVC command of cycle k and queues that
    cycle's TVC_VEHICLE_CMD for the emulator (`inject(k)`)."""

    def __init__(self, emu: FcEmulator, controller: LandingController, period_s: float):
        self.emu = emu
        self.controller = controller
        self.period_s = period_s
        self.vehicle_msg = emu.db.get_message_by_frame_id(VEHICLE_CMD_ID)
        self.vehicle_profile = E2EProfile.from_message(self.vehicle_msg)
        self.counter = CounterSender(self.vehicle_profile.counter_modulus)
        self.latest: Dict[str, Dict[str, float]] = {}
        self.rejected: List[str] = []
        self.commands: List[Tuple[int, Command]] = []
        self._seen = 0

    def absorb(self) -> None:
        received = self.emu.received
        for rec in received[self._seen:]:
            if rec.name is None or rec.signals is None:
                continue
            if rec.e2e_error:
                self.rejected.append(f"cycle {rec.cycle} {rec.name}: {rec.e2e_error}")
                continue
            self.latest[rec.name] = rec.signals
        self._seen = len(received)

    def observation(self, k: int) -> Observation:
        L = self.latest
        o = Observation(t_s=k * self.period_s)
        alt = L.get("VEH_ALTIMETER")
        if alt is not None and alt["Valid"]:
            o.height_m = alt["Height"]
        if (pos := L.get("VEH_NAV_POS")) is not None:
            o.position_m = (pos["PosX"], pos["PosY"], pos["PosZ"])
        if (vel := L.get("VEH_NAV_VEL")) is not None:
            o.velocity_m_s = (vel["VelX"], vel["VelY"], vel["VelZ"])
        if (att := L.get("VEH_ATTITUDE")) is not None:
            o.quat = (att["QuatW"], att["QuatX"], att["QuatY"], att["QuatZ"])
        if (rate := L.get("VEH_IMU_RATE")) is not None:
            o.rate_rad_s = (rate["RateX"], rate["RateY"], rate["RateZ"])
        if (eng := L.get("VEH_ENGINE")) is not None:
            o.thrust_n, o.propellant_kg = eng["Thrust"], eng["PropellantMass"]
        for n in range(1, self.controller.p.leg_count + 1):
            leg = L.get(f"VEH_LEG{n}")
            if leg is not None:
                o.legs_latched += int(leg["Latched"])
                o.legs_contact += int(leg["Contact"])
        return o

    def vehicle_frame(self, c: Command) -> RawFrame:
        signals = {"Throttle": c.throttle, "EngineOn": int(c.engine_on), "LegsDeploy": int(c.legs_deploy)}
        for n in range(8):
            signals[f"Rcs{n + 1}"] = int(n < len(c.rcs) and c.rcs[n])
        data = seal(self.vehicle_msg, signals, self.counter.take())
        return RawFrame(VEHICLE_CMD_ID, data, note="TVC_VEHICLE_CMD")

    def step(self, k: int) -> Tuple[Tuple[float, float], RawFrame]:
        self.absorb()
        c = self.controller.step(self.observation(k))
        self.commands.append((k, c))
        return (c.pitch_deg, c.yaw_deg), self.vehicle_frame(c)


@dataclass
class LandingRun:
    run: BenchRun
    computer: LandingComputer


def run_landing(binary, iface: str, dbc_path, config_path, period_s: float, outdir: Path, cycles: int,
                controller: LandingController, cycle_timeout: float = 20.0) -> LandingRun:
    """One stepped session of the simulator flown by the landing computer: every cycle a
    TVC_VEHICLE_CMD (before SYNC) and a TVC_CMD."""
    emu = FcEmulator(iface, dbc_path, cycle_timeout=cycle_timeout)
    computer = LandingComputer(emu, controller, period_s)
    pending: Dict[int, RawFrame] = {}

    def profile(k: int):
        cmd, frame = computer.step(k)
        pending[k] = frame
        return cmd

    class Injections(dict):
        """The frame `profile` queued for cycle k (never empty: the emulator skips an empty mapping)."""

        def __bool__(self):
            return True

        def get(self, k, default=()):
            frame = pending.pop(k, None)
            return (frame,) if frame is not None else default

    run = run_stepped(binary, iface, dbc_path, config_path, period_s, outdir, cycles, profile=profile,
                      injections=Injections(), quiet_s=0.0, emulator=emu)
    computer.absorb()
    return LandingRun(run, computer)
