"""An EMA controller board, emulated, for the `ema_controller` cut point.

The simulator runs the drive, motor and screw of an actuator at that cut point and sends the
board's measurements every cycle (EMA*_FEEDBACK: resolver, motor speed, stroke; EMA*_PHASES:
phase currents, load). The board runs its own cascade, as real EMA firmware does: a P
position loop on the stroke gives a motor speed reference, a P speed loop the motor torque
demand, sent as EMA*_DEMAND (E2E-sealed) before the next SYNC. Its gains are designed from
the plant the config describes, a rotor inertia plus the load's inertia reflected through the
screw (`J = J_rotor + m_load / N²`, `N = 2π / lead`), for a closed loop with natural frequency
`w` and damping `z`: `Kv = 2·z·w·J` (N·m per rad/s), `Kp = w² · J / Kv` (1/s, on the motor
angle `N·x`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from .e2e import seal
from .fc_emulator import FcEmulator, RawFrame


@dataclass
class BoardDesign:
    inertia_kg_m2: float  # J_rotor + m_load / N²
    ratio_rad_per_m: float  # N
    w: float = 30.0
    z: float = 0.8
    torque_limit_n_m: float = 15.0

    @property
    def kv(self) -> float:
        return 2.0 * self.z * self.w * self.inertia_kg_m2

    @property
    def kp(self) -> float:
        return self.w ** 2 * self.inertia_kg_m2 / self.kv

    @classmethod
    def from_config(cls, config: dict, actuator: int, load_mass_kg: float, **kw) -> "BoardDesign":
        a = config["actuator"][actuator]
        ratio = 2.0 * math.pi / float(a["transmission"]["lead_m"])
        j = float(a["motor"]["rotor_inertia_kg_m2"]) + load_mass_kg / ratio ** 2
        return cls(j, ratio, torque_limit_n_m=float(a["controller"]["torque_limit_n_m"]), **kw)

    def torque(self, stroke_ref_m: float, stroke_m: float, speed_rad_s: float) -> float:
        """The cascade's demand from the board's measurements."""
        speed_ref = self.kp * self.ratio_rad_per_m * (stroke_ref_m - stroke_m)
        t = self.kv * (speed_ref - speed_rad_s)
        return max(-self.torque_limit_n_m, min(self.torque_limit_n_m, t))


@dataclass(frozen=True)
class StrokeAxisPlant:
    """One actuator's axis of the stand as its board sees it, to first order about neutral:
    `m·x'' = N·τ − k·x` along the stroke x, with the motor torque τ as input.

    For an actuator along the stand's x axis (its two attach points differ only in x) attached
    at B on the nozzle, the stroke per radian is the lever arm `r = B_z` about the pitch axis
    (EMA1: y) or `r = −B_y` about the yaw axis (EMA2: z) (`∂L/∂q = (B × e_x)·e_axis`). The
    nozzle's inertia about that axis seen along the stroke is `J_axis / r²`; with the rotor
    reflected through the screw (level-1 motor and screw: rigid, the torque is the demand) the
    mass is `m = J_rotor·N² + J_axis/r²`. On a vertical stand (gravity along the engine axis x,
    the centre of mass `l` aft of the gimbal on that axis) the weight is a spring of `m_E·g·l`
    per radian about either axis at small angles, i.e. `k = m_E·g·l / r²` along the stroke.
    The second-order terms it leaves out (geometry ~0.07·θ² m of stroke at this stand's
    attach points, the Cardan's inertia coupling ~θ²) are far below a percent of a few-mm step.
    """

    actuator: int
    lever_m: float
    inertia_about_axis_kg_m2: float
    design: BoardDesign
    mass_kg: float
    spring_n_m: float

    @classmethod
    def from_config(cls, config: dict, actuator: int, **design_kw) -> "StrokeAxisPlant":
        a = config["actuator"][actuator]
        structure, nozzle_attach = a["structure_attach_m"], a["nozzle_attach_m"]
        if structure[1:] != nozzle_attach[1:]:
            raise ValueError(f"actuator {actuator}: not along the stand's x axis ({structure} -> {nozzle_attach})")
        nozzle = config["stand"]["nozzle"]
        # Actuator 0 moves pitch (about y), actuator 1 yaw (about z): the stand's convention.
        lever = float(nozzle_attach[2]) if actuator == 0 else -float(nozzle_attach[1])
        inertia = float(nozzle["inertia_about_gimbal_kg_m2"][1 + actuator])
        design = BoardDesign.from_config(config, actuator, inertia / lever ** 2, **design_kw)
        n = design.ratio_rad_per_m
        gravity = config["stand"]["gravity_m_s2"]
        if any(gravity[1:]):
            raise ValueError(f"gravity {gravity}: this first-order plant assumes a vertical stand")
        spring = float(nozzle["mass_kg"]) * float(gravity[0]) * float(nozzle["com_offset_m"]) / lever ** 2
        return cls(actuator, lever, inertia, design, design.inertia_kg_m2 * n ** 2, spring)

    def predicted_strokes(self, period_s: float, stroke_ref: Callable[[int], float], cycles: int) -> np.ndarray:
        return predicted_strokes(self.design, self.mass_kg, self.spring_n_m, period_s, stroke_ref, cycles)


def predicted_strokes(design: BoardDesign, mass_kg: float, spring_n_m: float, period_s: float,
                      stroke_ref: Callable[[int], float], cycles: int) -> np.ndarray:
    """Stroke at the end of each cycle 0..cycles-1 under the board's law, exact ZOH of
    m·x'' = N·τ − k·x: the demand of cycle k is computed from the feedback of cycle k−1 (none:
    0 N·m in cycle 0) with the reference `stroke_ref(k)`, and held over the period."""
    from scipy.linalg import expm

    a = np.array([[0.0, 1.0], [-spring_n_m / mass_kg, 0.0]])
    b = np.array([[0.0], [design.ratio_rad_per_m / mass_kg]])
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2:] = a, b
    phi = expm(aug * period_s)
    ad, bd = phi[:2, :2], phi[:2, 2]
    x = np.zeros(2)  # stroke, stroke rate
    out = []
    feedback = None
    for k in range(cycles):
        ref = stroke_ref(k)
        tau = 0.0 if feedback is None else design.torque(ref, feedback[0], feedback[1] * design.ratio_rad_per_m)
        x = ad @ x + bd * tau
        feedback = x.copy()
        out.append(x[0])
    return np.array(out)


class EmaBoard:
    """One board: reads its feedback frames, writes its demand frames."""

    def __init__(self, db, design: BoardDesign, actuator: int = 0):
        self.design = design
        self.demand_msg = db.get_message_by_name(f"EMA{actuator + 1}_DEMAND")
        self.feedback_id = db.get_message_by_name(f"EMA{actuator + 1}_FEEDBACK").frame_id
        self.counter = 0
        self.last_feedback: Optional[dict] = None

    def observe(self, received) -> None:
        """Take the cycle's feedback (the last one of the cycle's frames, when present)."""
        for rec in received:
            if rec.arbitration_id == self.feedback_id and rec.signals is not None and rec.e2e_error is None:
                self.last_feedback = rec.signals

    def demand(self, stroke_ref_m: float) -> RawFrame:
        fb = self.last_feedback
        torque = 0.0 if fb is None else self.design.torque(stroke_ref_m, fb["Stroke"] * 1e-3, fb["MotorSpeed"])
        data = seal(self.demand_msg, {"TorqueDemand": torque}, self.counter)
        self.counter += 1
        return RawFrame(self.demand_msg.frame_id, data, note=f"demand {torque:.4f} N.m")


@dataclass
class MotorDesign:
    """A dq PMSM's parameters as the board's current loops need them."""
    pole_pairs: int
    resistance_ohm: float
    ld_h: float
    lq_h: float
    flux_wb: float

    @classmethod
    def from_config(cls, config: dict, actuator: int) -> "MotorDesign":
        m = config["actuator"][actuator]["motor"]
        return cls(int(m["pole_pairs"]), float(m["stator_resistance_ohm"]), float(m["d_inductance_h"]),
                   float(m["q_inductance_h"]), float(m["flux_linkage_wb"]))


def park(abc, theta_e: float):
    """Amplitude-invariant Clarke then Park: phase currents to (d, q) at electrical angle theta_e."""
    a, b, c = abc
    alpha = (2.0 * a - b - c) / 3.0
    beta = (b - c) / math.sqrt(3.0)
    s, co = math.sin(theta_e), math.cos(theta_e)
    return alpha * co + beta * s, -alpha * s + beta * co


class CurrentLoops:
    """The board's dq current PIs at the loop rate, with back-EMF and cross-coupling
    feedforward: `K_p = L·w_c`, `K_i = R·w_c` (the PI zero cancels the winding's pole)."""

    def __init__(self, motor: MotorDesign, w_c: float, period_s: float):
        self.m, self.w_c, self.T = motor, w_c, period_s
        self.integral = [0.0, 0.0]

    def volts(self, i_ref, i, omega_e: float):
        m = self.m
        out = []
        for axis, (l, ref, meas) in enumerate(((m.ld_h, i_ref[0], i[0]), (m.lq_h, i_ref[1], i[1]))):
            err = ref - meas
            self.integral[axis] += err * self.T
            out.append(l * self.w_c * err + m.resistance_ohm * self.w_c * self.integral[axis])
        out[0] -= omega_e * m.lq_h * i[1]
        out[1] += omega_e * (m.ld_h * i[0] + m.flux_wb)
        return out


class VoltageBoard:
    """A board at the `drive_voltage` cut point: position and speed cascade (as `EmaBoard`),
    the torque turned into `i_q = τ/(1.5·p·ψ)` with `i_d = 0`, its own current loops, and the
    resulting dq voltages sent as EMA*_VOLTAGE."""

    def __init__(self, db, design: BoardDesign, motor: MotorDesign, period_s: float, w_c: float = 300.0,
                 actuator: int = 0):
        self.design, self.motor = design, motor
        self.loops = CurrentLoops(motor, w_c, period_s)
        self.msg = db.get_message_by_name(f"EMA{actuator + 1}_VOLTAGE")
        self.feedback_id = db.get_message_by_name(f"EMA{actuator + 1}_FEEDBACK").frame_id
        self.phases_id = db.get_message_by_name(f"EMA{actuator + 1}_PHASES").frame_id
        self.counter = 0
        self.feedback: Optional[dict] = None
        self.phases: Optional[dict] = None

    def observe(self, received) -> None:
        for rec in received:
            if rec.signals is None or rec.e2e_error is not None:
                continue
            if rec.arbitration_id == self.feedback_id:
                self.feedback = rec.signals
            elif rec.arbitration_id == self.phases_id:
                self.phases = rec.signals

    def control(self, stroke_ref_m: float, stroke_m: float, speed_rad_s: float, i_dq, theta_e: float):
        """dq voltages for the measured state (also used by the test's prediction)."""
        torque = self.design.torque(stroke_ref_m, stroke_m, speed_rad_s)
        iq_ref = torque / (1.5 * self.motor.pole_pairs * self.motor.flux_wb)
        return self.loops.volts((0.0, iq_ref), i_dq, self.motor.pole_pairs * speed_rad_s)

    def demand(self, stroke_ref_m: float) -> RawFrame:
        if self.feedback is None or self.phases is None:
            v = [0.0, 0.0]
        else:
            fb, ph = self.feedback, self.phases
            theta_e = self.motor.pole_pairs * fb["ResolverAngle"]
            i_dq = park((ph["CurrentA"], ph["CurrentB"], ph["CurrentC"]), theta_e)
            v = self.control(stroke_ref_m, fb["Stroke"] * 1e-3, fb["MotorSpeed"], i_dq, theta_e)
        limit = 327.0  # the frame's range, V
        v = [max(-limit, min(limit, x)) for x in v]
        data = seal(self.msg, {"Vd": v[0], "Vq": v[1]}, self.counter)
        self.counter += 1
        return RawFrame(self.msg.frame_id, data, note=f"v_dq {v[0]:.3f} {v[1]:.3f} V")


def run_board_session(binary, iface: str, dbc_path, config, period_s: float, outdir, cycles: int, board,
                      stroke_ref, command=(0.0, 0.0)):
    """A stepped run with `board` at its cut point: each cycle the flight computer's `command`
    (for the other actuator) and the board's demand for `stroke_ref(k)` go out before SYNC k,
    and the board reads the cycle's frames. Returns the `BenchRun`."""
    from .bench import BenchRun, SimProcess

    emu = FcEmulator(iface, dbc_path, cycle_timeout=5.0)
    outdir.mkdir(parents=True, exist_ok=True)
    with emu, SimProcess(binary, iface, cycles=cycles, period_s=period_s, outdir=outdir, config=config) as sim:
        sim.start()
        seen = 0
        for k in range(cycles):
            emu.step(k, command, [board.demand(stroke_ref(k))])
            board.observe(emu.received[seen:])
            seen = len(emu.received)
        result = sim.wait(60.0)
    return BenchRun(emu, result, outdir, cycles, period_s, iface)
