"""An independent linear model of one actuator's high-fidelity chain (drive, motor, compliant
screw, load) as a board sees it, with bounds on what it leaves out.

Written from the physics the config describes, not from the simulator's code:

- rotor `J·ω' = τ − b_m·ω − (F + b·v_n)/N`, nut `x_n = θ/N`, `v_n = ω/N` (N = 2π/lead), with
  the motor's friction loss `P_ref·(ω/ω_ref)²` as the viscous torque `b_m = P_ref/ω_ref²`
  (exponent 2 only);
- the chain force `F = k·(x_n − x) + c·(v_n − v)` (stiffness and damping of the whole
  transmission) on the load side, the screw mass moving with the load:
  `(J_axis/r² + m_s)·x'' = F − k_g·x`, `k_g = m_E·g·l/r²` (the nozzle's weight on a vertical
  stand, as in `ema_board.StrokeAxisPlant`);
- the delivered motor torque, in the `ema_controller` case, as a first-order lag of the
  demand at the drive's current-loop bandwidth `w_c`: `τ' = w_c·(τ_dem − τ)`.

Discretised exactly (scipy `expm`) with the board's demand held over each period. The nonlinear
parts (dry friction with stiction, efficiencies, cogging, the motor's other losses, backlash,
the frames' quantisation) enter as bounded disturbances; `l1_gain` gives the worst stroke they
can cause through the closed loop (the sum of the absolute impulse response, for a disturbance
held over each 100 µs physics substep), i.e. a rigorous bound for a linear loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# State: rotor angle θ, rotor speed ω, load stroke x, stroke rate v, delivered torque τ.
THETA, OMEGA, X, V, TAU = range(5)
# Size of the measurement error whose response `VoltageLoop.l1_noise` scales (small enough to
# keep the board's torque limit out of the linear response).
NOISE_PROBE = 1e-6


@dataclass(frozen=True)
class Chain:
    ratio: float  # N, rad/m
    rotor_j: float  # kg·m²
    motor_viscous: float  # b_m, N·m·s/rad
    stiffness: float  # k, N/m
    damping: float  # c, N·s/m
    nut_viscous: float  # b, N·s/m
    load_mass: float  # J_axis/r² + m_s, kg
    spring: float  # k_g, N/m
    current_bw: float  # w_c, rad/s

    @classmethod
    def from_config(cls, config: dict, actuator: int) -> "Chain":
        a = config["actuator"][actuator]
        t, m, pde = a["transmission"], a["motor"], a["pde"]
        nozzle = config["stand"]["nozzle"]
        lever = float(a["nozzle_attach_m"][2]) if actuator == 0 else -float(a["nozzle_attach_m"][1])
        losses = m.get("losses", {})
        bm = 0.0
        if losses.get("friction_ref_power_w"):
            if float(losses.get("friction_exponent", 2.0)) != 2.0:
                raise ValueError("the linear model takes the motor friction as viscous: exponent 2 only")
            bm = float(losses["friction_ref_power_w"]) / float(losses["friction_ref_speed_rad_s"]) ** 2
        g = config["stand"]["gravity_m_s2"]
        if any(g[1:]):
            raise ValueError("vertical stand only")
        return cls(
            ratio=2.0 * math.pi / float(t["lead_m"]),
            rotor_j=float(m["rotor_inertia_kg_m2"]),
            motor_viscous=bm,
            stiffness=float(t["stiffness_n_per_m"]),
            damping=float(t.get("damping_n_s_per_m", 0.0)),
            nut_viscous=float(t.get("viscous_friction_n_s_per_m", 0.0)),
            load_mass=float(nozzle["inertia_about_gimbal_kg_m2"][1 + actuator]) / lever ** 2
            + float(t.get("screw_mass_kg", 0.0)),
            spring=float(nozzle["mass_kg"]) * float(g[0]) * float(nozzle["com_offset_m"]) / lever ** 2,
            current_bw=float(pde.get("current_loop_bandwidth_rad_s", 0.0)),
        )

    def continuous(self):
        """(A, B) with inputs [τ_dem, nut force disturbance, rotor torque disturbance]; the
        disturbances oppose nothing in particular: they are added with their sign."""
        n, j, k, c = self.ratio, self.rotor_j, self.stiffness, self.damping
        a = np.zeros((5, 5))
        b = np.zeros((5, 3))
        a[THETA, OMEGA] = 1.0
        # J·ω' = τ − b_m·ω − (k·(θ/N − x) + c·(ω/N − v) + b·ω/N)/N
        a[OMEGA, THETA] = -k / (n * n * j)
        a[OMEGA, OMEGA] = -(self.motor_viscous + (c + self.nut_viscous) / (n * n)) / j
        a[OMEGA, X] = k / (n * j)
        a[OMEGA, V] = c / (n * j)
        a[OMEGA, TAU] = 1.0 / j
        b[OMEGA, 1] = -1.0 / (n * j)
        b[OMEGA, 2] = 1.0 / j
        a[X, V] = 1.0
        ml = self.load_mass
        a[V, THETA] = k / (n * ml)
        a[V, OMEGA] = c / (n * ml)
        a[V, X] = -(k + self.spring) / ml
        a[V, V] = -c / ml
        a[TAU, TAU] = -self.current_bw
        b[TAU, 0] = self.current_bw
        return a, b


def zoh(a, b, dt: float):
    from scipy.linalg import expm

    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    phi = expm(aug * dt)
    return phi[:n, :n], phi[:n, n:]


@dataclass
class Loop:
    """The board's P-P cascade on the chain, sampled at `period_s`: the demand of cycle k from
    the feedback (stroke, rotor speed) at the end of cycle k−1, held over cycle k."""
    chain: Chain
    kp: float  # 1/s, on the motor angle N·x
    kv: float  # N·m per rad/s
    period_s: float
    substeps: int = 10

    def gain_row(self) -> np.ndarray:
        g = np.zeros(5)
        g[X] = self.kv * self.kp * self.chain.ratio
        g[OMEGA] = self.kv
        return g

    def closed(self):
        a, b = self.chain.continuous()
        ad, bd = zoh(a, b, self.period_s)
        acl = ad - np.outer(bd[:, 0], self.gain_row())
        return ad, bd, acl

    def response(self, ref, cycles: int):
        """(states at the end of each cycle, demands) for the reference `ref(k)`."""
        ad, bd, _ = self.closed()
        s = np.zeros(5)
        out, dem = [], []
        for k in range(cycles):
            r = ref(k)
            u = self.kv * (self.kp * self.chain.ratio * r) - self.gain_row() @ s if k > 0 else 0.0
            s = ad @ s + bd[:, 0] * u
            out.append(s.copy())
            dem.append(u)
        return np.array(out), np.array(dem)

    def l1_gain(self, column: int, horizon: int = 2000) -> float:
        """Worst |stroke| at a cycle's end from a disturbance (input `column`) of magnitude ≤ 1
        held over each physics substep: Σ|impulse response| over substeps and cycles."""
        a, b = self.chain.continuous()
        h = self.period_s / self.substeps
        af, bf = zoh(a, b[:, [column]], h)
        _, _, acl = self.closed()
        # The disturbance of substep j of a cycle reaches its end through the remaining substeps.
        ends = []
        p = np.eye(5)
        for _ in range(self.substeps):
            ends.append(p @ bf[:, 0])
            p = af @ p
        total = 0.0
        for e in ends:
            s = e.copy()
            for _ in range(horizon):
                total += abs(s[X])
                s = acl @ s
        return total

    def spectral_radius(self) -> float:
        return float(max(abs(np.linalg.eigvals(self.closed()[2]))))

    def peak_chain_force(self, ref, cycles: int) -> float:
        """Largest |k·(x_n − x) + c·(v_n − v)| of the linear response, on the substep grid."""
        a, b = self.chain.continuous()
        af, bf = zoh(a, b[:, [0]], self.period_s / self.substeps)
        ch = self.chain
        _, dem = self.response(ref, cycles)
        s = np.zeros(5)
        peak = 0.0
        for u in dem:
            for _ in range(self.substeps):
                s = af @ s + bf[:, 0] * u
                f = ch.stiffness * (s[THETA] / ch.ratio - s[X]) + ch.damping * (s[OMEGA] / ch.ratio - s[V])
                peak = max(peak, abs(f))
        return peak


class VoltageLoop:
    """A `drive_voltage` board (`ema_board.VoltageBoard`'s law: P-P cascade, i_q = τ/K_t with
    i_d = 0, dq current PIs with back-EMF feedforward at the loop rate) on the chain, the drive's
    lag replaced by the q winding: `L_q·i_q' = v_q − R·i_q − p·ψ·ω`, torque `K_t·i_q`,
    `K_t = 1.5·p·ψ` (state TAU = K_t·i_q). The d axis is left out: with i_d ≈ 0 its current and
    the reluctance torque stay second order. Linear while the limits are not reached."""

    def __init__(self, chain: Chain, design, motor, period_s: float, w_c: float = 300.0, substeps: int = 10):
        from .ema_board import CurrentLoops

        self.chain, self.design, self.motor = chain, design, motor
        self.period_s, self.substeps, self.w_c = period_s, substeps, w_c
        self.kt = 1.5 * motor.pole_pairs * motor.flux_wb
        a, b = chain.continuous()
        p, lq = motor.pole_pairs, motor.lq_h
        a[TAU, :] = 0.0
        a[TAU, TAU] = -motor.resistance_ohm / lq
        a[TAU, OMEGA] = -self.kt * p * motor.flux_wb / lq
        b[TAU, :] = 0.0
        b[TAU, 0] = self.kt / lq
        self.a, self.b = a, b
        self.ad, self.bd = zoh(a, b, period_s)
        self.af, self.bf = zoh(a, b, period_s / substeps)
        self._loops = lambda: CurrentLoops(motor, w_c, period_s)

    def _run(self, ref, cycles, kick=None, noise=None):
        """Strokes at each cycle's end, and the v_q's; `kick` = (column, substep): a unit
        disturbance in that substep of cycle 0; `noise` = (state index): an error in that
        measurement of cycle 0's end (as the board reads it in cycle 1), of size NOISE_PROBE."""
        loops = self._loops()
        s = np.zeros(5)
        xs, vs = [], []
        for k in range(cycles):
            if k == 0:
                vq = 0.0
            else:
                meas = s.copy()
                if noise is not None and k == 1:
                    meas[noise] += NOISE_PROBE
                t = self.design.torque(ref(k), meas[X], meas[OMEGA])
                vq = loops.volts((0.0, t / self.kt), (0.0, meas[TAU] / self.kt),
                                 self.motor.pole_pairs * meas[OMEGA])[1]
            if kick is None or k > 0:
                s = self.ad @ s + self.bd[:, 0] * vq
            else:
                col, j = kick
                for i in range(self.substeps):
                    s = self.af @ s + self.bf[:, 0] * vq + (self.bf[:, col] if i == j else 0.0)
            xs.append(s[X])
            vs.append(vq)
        return np.array(xs), np.array(vs)

    def response(self, ref, cycles: int):
        """(strokes, v_q, speeds, i_q) of the reference response."""
        loops = self._loops()
        s = np.zeros(5)
        out = []
        for k in range(cycles):
            vq = 0.0
            if k > 0:
                t = self.design.torque(ref(k), s[X], s[OMEGA])
                vq = loops.volts((0.0, t / self.kt), (0.0, s[TAU] / self.kt), self.motor.pole_pairs * s[OMEGA])[1]
            s = self.ad @ s + self.bd[:, 0] * vq
            out.append((s[X], vq, s[OMEGA], s[TAU] / self.kt))
        return np.array(out).T

    def l1_gain(self, column: int, horizon: int = 600) -> float:
        return sum(float(np.sum(np.abs(self._run(lambda k: 0.0, horizon, kick=(column, j))[0])))
                   for j in range(self.substeps))

    def l1_noise(self, index: int, horizon: int = 600) -> float:
        return float(np.sum(np.abs(self._run(lambda k: 0.0, horizon, noise=index)[0]))) / NOISE_PROBE

    def peak_chain_force(self, ref, cycles: int) -> float:
        _, vq, _, _ = self.response(ref, cycles)
        ch, s, peak = self.chain, np.zeros(5), 0.0
        for u in vq:
            for _ in range(self.substeps):
                s = self.af @ s + self.bf[:, 0] * u
                f = ch.stiffness * (s[THETA] / ch.ratio - s[X]) + ch.damping * (s[OMEGA] / ch.ratio - s[V])
                peak = max(peak, abs(f))
        return peak
