//! Electric motor (paper section 5.2).
//! - Level 1, [`TorqueSourceMotor`]: the demanded torque acts on the rotor inertia.
//! - Level 2, [`PmsmDq`]: the permanent-magnet synchronous machine in the rotor frame,
//!   isotropic or salient (MSL `Electrical.Machines`; Krishnan 2017):
//!   `v_d = R·i_d + L_d·di_d/dt − ω_e·L_q·i_q`,
//!   `v_q = R·i_q + L_q·di_q/dt + ω_e·(L_d·i_d + ψ_m)`,
//!   `τ = 1.5·p·(ψ_m·i_q + (L_d − L_q)·i_d·i_q)`, `ω_e = p·ω`, fed with phase voltages that
//!   it turns into dq with its own rotor angle. The currents are integrated with the
//!   trapezoidal rule (implicit, A-stable, second order) at the rotor speed of the start of
//!   the step; torque, losses and power use the step's mean current `(i₀ + i₁)/2`, so the
//!   terminal energy `1.5·v·ī·dt` splits exactly into copper loss, the change of magnetic
//!   energy and mechanical work. (Backward Euler would dissipate `0.75·L·Δi²` per step of
//!   numerical energy: negligible for smooth voltages, a few % under PWM ripple.)
//! - Level 3: level 2 plus, each as its own named loss (MSL `Machines.Losses` forms):
//!   friction `P = P_ref·(|ω|/ω_ref)^k`; core loss as a conductance on the induced voltage
//!   `v_m = v − R·i`, `P = P_ref·(r_h·ω_ref/|ω_e| + 1 − r_h)·(|v_m|/V_ref)²` (hysteresis ∝ f,
//!   eddy currents ∝ f²), drawn as an extra current in phase with the terminal voltage;
//!   permanent-magnet loss `P = P_ref·(c + (1 − c)·(|i|/I_ref)²)·|ω|/ω_ref` as a braking
//!   torque; and cogging `τ = Σ T_k·sin(k·N_L·θ + φ_k)`, `N_L = lcm(slots, 2p)`, a
//!   conservative torque with potential `Σ T_k/(k·N_L)·cos(k·N_L·θ + φ_k)`. The braking
//!   torques are linear below 0.1% of their reference speeds, so they never chatter at rest.
//! - An open phase (a fault, levels 2–3, [`PmsmDq::set_open_phase`]): one terminal
//!   disconnected. The star has an isolated neutral, so the two healthy phases y, z carry
//!   `i` and `−i` in series and the state is that one loop current, with the loop equation
//!   `v_y − v_z = 2R·i + dλ/dt`, `λ = ψ_y − ψ_z = 2·L_u(θ_e)·i + √3·ψ_m·cos(γ − θ_e)`,
//!   `L_u = L_d·cos²(γ − θ_e) + L_q·sin²(γ − θ_e)`, γ the stator angle of the loop's current
//!   vector (phase x's axis + 90°). This is the phase-frame inductance the dq model implies,
//!   `T⁻¹·diag(L_d, L_q)·T`, on the only currents left, `[0, i, −i]`; a zero-sequence
//!   inductance would only move the floating neutral (no zero-sequence current flows, and it
//!   cancels in `ψ_y − ψ_z`), so it needs no parameter. Integrated by the trapezoidal rule on
//!   λ (the magnet's flux change over the step is exact); the torque is the dq torque of the
//!   step's mean constrained current at the step's mid angle. At level 3 the terminal-side
//!   core conductances lose the open phase's: `G/2` across the loop on its induced voltage.

use serde::{Deserialize, Serialize};

use crate::dq::{abc_to_dq_at, dq_to_abc_at};
use crate::params::{MotorLossParams, MotorParams};
use crate::ports::{DriveOutput, Motor, MotorFeedback, MotorOutput, ShaftState};

const SQRT3: f64 = 1.732_050_807_568_877_2;

/// One of the motor's three phases (`"a"`, `"b"`, `"c"` in a configuration).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// Phase a (its axis at electrical angle 0).
    A,
    /// Phase b (at +2π/3).
    B,
    /// Phase c (at −2π/3).
    C,
}

impl Phase {
    /// Index in `[a, b, c]` arrays.
    pub fn index(self) -> usize {
        match self {
            Phase::A => 0,
            Phase::B => 1,
            Phase::C => 2,
        }
    }

    /// `(sin γ, cos γ)` of the stator angle γ of the current vector that `[0, i, −i]` makes
    /// with this phase open (its two healthy phases taken in a→b→c order): the phase's
    /// axis φ + 90°, so `(cos φ, −sin φ)`.
    fn loop_direction(self) -> (f64, f64) {
        match self {
            Phase::A => (1.0, 0.0),
            Phase::B => (-0.5, -0.5 * SQRT3),
            Phase::C => (-0.5, 0.5 * SQRT3),
        }
    }

    /// Phase currents with this phase open and `i` in the loop (into the motor at the first
    /// healthy phase, out at the second).
    fn loop_currents(self, i: f64) -> [f64; 3] {
        let x = self.index();
        let mut out = [0.0; 3];
        out[(x + 1) % 3] = i;
        out[(x + 2) % 3] = -i;
        out
    }

    /// Loop voltage `v_y − v_z` of phase voltages.
    fn loop_voltage(self, volts: [f64; 3]) -> f64 {
        let x = self.index();
        volts[(x + 1) % 3] - volts[(x + 2) % 3]
    }
}

/// Level 3's loss and cogging models, evaluated once per step.
#[derive(Clone, Copy, Debug)]
struct PmsmLosses {
    friction_torque_ref: f64,
    friction_ref_speed: f64,
    friction_exponent: f64,
    core_g_ref: f64,
    core_ref_speed: f64,
    core_hysteresis_ratio: f64,
    magnet_torque_ref: f64,
    magnet_ref_speed: f64,
    magnet_ref_current: f64,
    magnet_constant_share: f64,
    cogging_order: f64,
    /// `N_L / p`: cogging periods per electrical period.
    cogging_per_electrical: u32,
    cogging: [[f64; 2]; 8],
    /// `(sin φ_k, cos φ_k)` of each harmonic's phase.
    cogging_phase_sin_cos: [(f64, f64); 8],
    cogging_len: usize,
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// A braking torque `(P_ref/ω_ref)·f(|ω|)·sign(ω)`, made linear in ω below 0.1% of ω_ref.
fn braking_torque(torque_at_ref: f64, ref_speed: f64, speed: f64, shape: impl Fn(f64) -> f64) -> f64 {
    let linear_below = 1e-3 * ref_speed;
    if speed.abs() >= linear_below {
        torque_at_ref * shape(speed.abs() / ref_speed) * speed.signum()
    } else {
        torque_at_ref * shape(1e-3) * speed / linear_below
    }
}

impl PmsmLosses {
    fn new(p: &MotorLossParams, pole_pairs: u32) -> Self {
        let mut cogging = [[0.0; 2]; 8];
        for (slot, h) in cogging.iter_mut().zip(&p.cogging) {
            *slot = *h;
        }
        let two_p = 2 * pole_pairs;
        PmsmLosses {
            friction_torque_ref: p.friction_ref_power_w / p.friction_ref_speed_rad_s,
            friction_ref_speed: p.friction_ref_speed_rad_s,
            friction_exponent: p.friction_exponent,
            core_g_ref: p.core_ref_power_w / (1.5 * p.core_ref_voltage_v * p.core_ref_voltage_v),
            core_ref_speed: p.core_ref_speed_rad_s,
            core_hysteresis_ratio: p.core_hysteresis_ratio,
            magnet_torque_ref: p.magnet_ref_power_w / p.magnet_ref_speed_rad_s,
            magnet_ref_speed: p.magnet_ref_speed_rad_s,
            magnet_ref_current: p.magnet_ref_current_a,
            magnet_constant_share: p.magnet_constant_share,
            cogging_order: f64::from(p.slots / gcd(p.slots, two_p) * two_p),
            cogging_per_electrical: p.slots / gcd(p.slots, two_p) * 2,
            cogging_phase_sin_cos: cogging.map(|h| h[1].sin_cos()),
            cogging,
            cogging_len: p.cogging.len().min(8),
        }
    }

    fn friction_torque(&self, speed: f64) -> f64 {
        let power = self.friction_exponent - 1.0;
        // Whole exponents (the usual 1, 2, 3) by multiplication: powf is the dearest call here.
        let whole = power.fract() == 0.0 && power.abs() <= 8.0;
        let shape = |x: f64| if whole { x.powi(power as i32) } else { x.powf(power) };
        braking_torque(self.friction_torque_ref, self.friction_ref_speed, speed, shape)
    }

    /// Magnet-loss braking torque for the current vector's squared magnitude `current_sq` (A²).
    fn magnet_torque(&self, speed: f64, current_sq: f64) -> f64 {
        let c = self.magnet_constant_share;
        let share = c + (1.0 - c) * current_sq / (self.magnet_ref_current * self.magnet_ref_current);
        braking_torque(self.magnet_torque_ref * share, self.magnet_ref_speed, speed, |_| 1.0)
    }

    /// Core conductance at electrical speed `w_e` (hysteresis part ∝ 1/|ω_e|, limited at 1%
    /// of the reference speed).
    fn core_conductance(&self, w_e: f64) -> f64 {
        let w = w_e.abs().max(0.01 * self.core_ref_speed);
        let r = self.core_hysteresis_ratio;
        self.core_g_ref * (r * self.core_ref_speed / w + 1.0 - r)
    }

    /// `(sin, cos)` of `k·N_L·θ + φ_k` for each harmonic k, by the angle-addition recurrence
    /// from `(sin, cos)` of `N_L·θ` (the harmonics' own sines were a tenth of the motor's step).
    fn cogging_terms(&self, (s1, c1): (f64, f64)) -> impl Iterator<Item = (f64, f64, f64, f64)> + '_ {
        let (mut s, mut c) = (0.0, 1.0); // k = 0
        self.cogging[..self.cogging_len].iter().zip(&self.cogging_phase_sin_cos).enumerate().map(
            move |(k, (h, &(sp, cp)))| {
                (s, c) = (s * c1 + c * s1, c * c1 - s * s1); // now k + 1
                let order = (k + 1) as f64 * self.cogging_order;
                (h[0], order, s * cp + c * sp, c * cp - s * sp)
            },
        )
    }

    /// Cogging torque from `(sin, cos)` of `N_L·θ`.
    fn cogging_torque_at(&self, base: (f64, f64)) -> f64 {
        self.cogging_terms(base).map(|(amplitude, _, sin, _)| amplitude * sin).sum()
    }

    /// `(sin, cos)` of `N_L·θ` from those of the electrical angle `p·θ`: `N_L = lcm(slots, 2p)`
    /// is a whole multiple of p, so a few angle additions replace a `sin_cos`.
    fn cogging_base(&self, (se, ce): (f64, f64)) -> (f64, f64) {
        let (mut s, mut c) = (se, ce);
        for _ in 1..self.cogging_per_electrical {
            (s, c) = (s * ce + c * se, c * ce - s * se);
        }
        (s, c)
    }

    fn cogging_energy(&self, angle: f64) -> f64 {
        let base = (self.cogging_order * angle).sin_cos();
        self.cogging_terms(base).map(|(amplitude, order, _, cos)| amplitude / order * cos).sum()
    }
}

/// Level 1: an ideal torque source on the rotor inertia.
#[derive(Clone, Copy, Debug)]
pub struct TorqueSourceMotor {
    rotor_inertia_kg_m2: f64,
}

impl Motor for TorqueSourceMotor {
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, _dt: f64) -> MotorOutput {
        // Validation pairs this level with torque-output drives only; anything else gives no torque.
        let torque_n_m = match feed {
            DriveOutput::Torque { torque_n_m } => torque_n_m,
            DriveOutput::PhaseVoltages { .. } => 0.0,
        };
        MotorOutput { torque_n_m, electrical_power_w: torque_n_m * shaft.speed_rad_s, ..MotorOutput::default() }
    }

    fn rotor_inertia_kg_m2(&self) -> f64 {
        self.rotor_inertia_kg_m2
    }
}

/// Level 2: the dq model of a PMSM.
#[derive(Clone, Copy, Debug)]
pub struct PmsmDq {
    rotor_inertia_kg_m2: f64,
    pole_pairs: f64,
    resistance_ohm: f64,
    ld_h: f64,
    lq_h: f64,
    flux_wb: f64,
    id_a: f64,
    iq_a: f64,
    /// Core-loss current (dq) drawn with the winding current, A.
    core_current_dq_a: [f64; 2],
    /// Terminal phase currents at the end of the last step (computed once per step).
    phase_currents_a: [f64; 3],
    losses: Option<PmsmLosses>,
    /// The open phase asked for (a fault); the state follows at the start of the next step.
    open_phase_request: Option<Phase>,
    /// The phase open in the state: `Some` while the state is `loop_current_a` (`id_a`,
    /// `iq_a` then follow it as the constrained dq currents at the step's end).
    open_phase: Option<Phase>,
    /// Current of the healthy phases' series loop while a phase is open, A.
    loop_current_a: f64,
}

impl PmsmDq {
    /// A motor at rest with zero currents, from a validated level-2 record.
    pub fn from_params(p: &MotorParams) -> Self {
        PmsmDq {
            rotor_inertia_kg_m2: p.rotor_inertia_kg_m2,
            pole_pairs: f64::from(p.pole_pairs.unwrap_or(1)),
            resistance_ohm: p.stator_resistance_ohm.unwrap_or(1.0),
            ld_h: p.d_inductance_h.unwrap_or(1.0),
            lq_h: p.q_inductance_h.unwrap_or(1.0),
            flux_wb: p.flux_linkage_wb.unwrap_or(0.0),
            id_a: 0.0,
            iq_a: 0.0,
            core_current_dq_a: [0.0; 2],
            phase_currents_a: [0.0; 3],
            losses: if p.level >= 3 {
                p.losses.as_ref().map(|l| PmsmLosses::new(l, p.pole_pairs.unwrap_or(1)))
            } else {
                None
            },
            open_phase_request: None,
            open_phase: None,
            loop_current_a: 0.0,
        }
    }

    /// Open one phase (a fault: that terminal disconnected) or, with `None`, reconnect it.
    /// Takes effect at the start of the next step, at that step's rotor angle. Opening keeps
    /// the flux linkage of the healthy phases' loop (its voltage stays finite), so the loop
    /// current starts at the L-weighted projection of the present currents onto `[0, i, −i]`
    /// (for `L_d = L_q`, `i = (i_y − i_z)/2`) and the rest of the magnetic energy is booked in
    /// [`MotorOutput::fault_loss_w`]; reconnecting continues from the same phase currents,
    /// the dq currents of `[0, i, −i]`.
    pub fn set_open_phase(&mut self, phase: Option<Phase>) {
        self.open_phase_request = phase;
    }

    /// The open phase in the state (the fault takes effect at the next step).
    pub fn open_phase(&self) -> Option<Phase> {
        self.open_phase
    }

    /// Cogging order `N_L = lcm(slots, 2·pole_pairs)` (level 3; 0 otherwise).
    pub fn cogging_order(&self) -> f64 {
        self.losses.map_or(0.0, |l| l.cogging_order)
    }

    /// dq currents, A.
    pub fn currents_dq_a(&self) -> [f64; 2] {
        [self.id_a, self.iq_a]
    }

    /// Torque for dq currents: `1.5·p·(ψ_m·i_q + (L_d − L_q)·i_d·i_q)`.
    pub fn torque_for(&self, id_a: f64, iq_a: f64) -> f64 {
        1.5 * self.pole_pairs * (self.flux_wb * iq_a + (self.ld_h - self.lq_h) * id_a * iq_a)
    }
}

impl PmsmDq {
    /// `(cos δ, sin δ)` of `δ = γ − θ_e`: the rotor-frame direction of the loop's current
    /// vector with `phase` open, at the electrical angle whose `(sin, cos)` is given.
    fn loop_axis(phase: Phase, (s, c): (f64, f64)) -> (f64, f64) {
        let (sg, cg) = phase.loop_direction();
        (cg * c + sg * s, sg * c - cg * s)
    }

    /// The loop's inductance `L_u = L_d·cos²δ + L_q·sin²δ` (half the loop inductance
    /// `d(ψ_y − ψ_z)/di`), H.
    fn loop_inductance(&self, (cd, sd): (f64, f64)) -> f64 {
        self.ld_h * cd * cd + self.lq_h * sd * sd
    }

    /// The dq currents of `[0, i, −i]`: `(2/√3)·i·(cos δ, sin δ)`.
    fn constrained_dq(i: f64, (cd, sd): (f64, f64)) -> [f64; 2] {
        let m = 2.0 / SQRT3 * i;
        [m * cd, m * sd]
    }

    /// Bring the state into the mode asked by [`PmsmDq::set_open_phase`] at the step's start
    /// angle; returns the magnetic energy an opening phase dissipated, J.
    fn switch_open_phase(&mut self, sin_cos: (f64, f64)) -> f64 {
        if self.open_phase_request == self.open_phase {
            return 0.0;
        }
        if let Some(old) = self.open_phase.take() {
            // Reconnected: the phase currents carry on, now as free dq currents.
            [self.id_a, self.iq_a] = Self::constrained_dq(self.loop_current_a, Self::loop_axis(old, sin_cos));
        }
        let Some(new) = self.open_phase_request else { return 0.0 };
        // Opened: the loop's flux linkage ψ_y − ψ_z = √3·(ψ_d·cos δ + ψ_q·sin δ) is kept; its
        // magnet part is the same before and after, so only the current terms are matched.
        let axis = Self::loop_axis(new, sin_cos);
        let lu = self.loop_inductance(axis);
        let before = 0.75 * (self.ld_h * self.id_a * self.id_a + self.lq_h * self.iq_a * self.iq_a);
        let i = SQRT3 * (self.ld_h * self.id_a * axis.0 + self.lq_h * self.iq_a * axis.1) / (2.0 * lu);
        self.loop_current_a = i;
        [self.id_a, self.iq_a] = Self::constrained_dq(i, axis);
        self.core_current_dq_a = [0.0; 2];
        self.open_phase = Some(new);
        // An L-orthogonal projection: never more energy after than before.
        (before - lu * i * i).max(0.0)
    }

    /// One step of the healthy machine in the rotor frame.
    fn step_dq(&mut self, feed: DriveOutput, shaft: ShaftState, dt: f64, sin_cos: (f64, f64)) -> MotorOutput {
        let w_e = self.pole_pairs * shaft.speed_rad_s;
        let v = match feed {
            DriveOutput::PhaseVoltages { volts } => abc_to_dq_at(volts, sin_cos),
            DriveOutput::Torque { .. } => [0.0, 0.0],
        };
        // Trapezoidal: v = R·ī + L·Δi/dt + ω_e-terms(ī), with ī = (i₀ + i₁)/2.
        let (r, ld, lq) = (self.resistance_ohm, self.ld_h, self.lq_h);
        let (id0, iq0) = (self.id_a, self.iq_a);
        let a11 = ld / dt + 0.5 * r;
        let a12 = -0.5 * w_e * lq;
        let a21 = 0.5 * w_e * ld;
        let a22 = lq / dt + 0.5 * r;
        let b1 = v[0] + (ld / dt - 0.5 * r) * id0 + 0.5 * w_e * lq * iq0;
        let b2 = v[1] - w_e * self.flux_wb + (lq / dt - 0.5 * r) * iq0 - 0.5 * w_e * ld * id0;
        let det = a11 * a22 - a12 * a21;
        self.id_a = (b1 * a22 - a12 * b2) / det;
        self.iq_a = (a11 * b2 - a21 * b1) / det;
        let (id, iq) = (0.5 * (id0 + self.id_a), 0.5 * (iq0 + self.iq_a));
        let electromagnetic = self.torque_for(id, iq);
        let mut out = MotorOutput {
            torque_n_m: electromagnetic,
            electrical_power_w: 1.5 * (v[0] * id + v[1] * iq),
            copper_loss_w: 1.5 * r * (id * id + iq * iq),
            iron_friction_magnet_loss_w: 0.0,
            fault_loss_w: 0.0,
            phase_currents_a: [0.0; 3],
        };
        self.core_current_dq_a = [0.0; 2];
        if let Some(l) = self.losses {
            let speed = shaft.speed_rad_s;
            let friction = l.friction_torque(speed);
            let magnet = l.magnet_torque(speed, id * id + iq * iq);
            // Core loss from the induced voltage, drawn in phase with the terminal voltage.
            let induced = [v[0] - r * id, v[1] - r * iq];
            let core_loss = 1.5 * l.core_conductance(w_e) * (induced[0] * induced[0] + induced[1] * induced[1]);
            let v_sq = v[0] * v[0] + v[1] * v[1];
            if v_sq > 0.0 {
                let g = core_loss / (1.5 * v_sq);
                self.core_current_dq_a = [g * v[0], g * v[1]];
            }
            out.torque_n_m = electromagnetic - friction - magnet + l.cogging_torque_at(l.cogging_base(sin_cos));
            out.electrical_power_w += if v_sq > 0.0 { core_loss } else { 0.0 };
            out.iron_friction_magnet_loss_w = (friction + magnet) * speed + if v_sq > 0.0 { core_loss } else { 0.0 };
        }
        // At the terminals: winding plus core-loss current, at the step's rotor angle.
        let terminal = [self.id_a + self.core_current_dq_a[0], self.iq_a + self.core_current_dq_a[1]];
        self.phase_currents_a = dq_to_abc_at(terminal, sin_cos);
        out.phase_currents_a = self.phase_currents_a;
        out
    }

    /// One step with `phase` open: the healthy phases' loop, trapezoidal on its flux linkage
    /// `λ = 2·L_u(θ)·i + √3·ψ_m·cos δ` between the step's start angle and the angle the
    /// start-of-step speed reaches, `λ₁ − λ₀ = dt·(v_loop − R·(i₀ + i₁))`.
    fn step_open(
        &mut self,
        phase: Phase,
        feed: DriveOutput,
        shaft: ShaftState,
        dt: f64,
        sc0: (f64, f64),
    ) -> MotorOutput {
        let w_e = self.pole_pairs * shaft.speed_rad_s;
        let v = match feed {
            DriveOutput::PhaseVoltages { volts } => phase.loop_voltage(volts),
            DriveOutput::Torque { .. } => 0.0,
        };
        // Mid-step and end-of-step angles by rotating the start by half the step's angle twice.
        let (sh, ch) = (0.5 * w_e * dt).sin_cos();
        let rotate = |(s, c): (f64, f64)| (s * ch + c * sh, c * ch - s * sh);
        let (scm, sc1) = (rotate(sc0), rotate(rotate(sc0)));
        let (axis0, axism, axis1) =
            (Self::loop_axis(phase, sc0), Self::loop_axis(phase, scm), Self::loop_axis(phase, sc1));
        let (lu0, lu1) = (self.loop_inductance(axis0), self.loop_inductance(axis1));
        let r = self.resistance_ohm;
        let magnet = SQRT3 * self.flux_wb;
        let i0 = self.loop_current_a;
        let i1 = (dt * v - dt * r * i0 + 2.0 * lu0 * i0 + magnet * (axis0.0 - axis1.0)) / (2.0 * lu1 + dt * r);
        self.loop_current_a = i1;
        [self.id_a, self.iq_a] = Self::constrained_dq(i1, axis1);
        let i = 0.5 * (i0 + i1);
        let [id, iq] = Self::constrained_dq(i, axism);
        let electromagnetic = self.torque_for(id, iq);
        let mut out = MotorOutput {
            torque_n_m: electromagnetic,
            electrical_power_w: v * i,
            copper_loss_w: 2.0 * r * i * i,
            iron_friction_magnet_loss_w: 0.0,
            fault_loss_w: 0.0,
            phase_currents_a: [0.0; 3],
        };
        let mut core_current = 0.0;
        if let Some(l) = self.losses {
            let speed = shaft.speed_rad_s;
            let friction = l.friction_torque(speed);
            let magnet_loss = l.magnet_torque(speed, id * id + iq * iq);
            // Core loss: the terminal-side conductance of each phase (see the level-3 text),
            // with phase x's cut off by its open terminal: two in series across the loop, on
            // the loop's induced voltage.
            let g = 0.5 * l.core_conductance(w_e);
            let induced = v - 2.0 * r * i;
            core_current = g * induced;
            let core_loss = g * induced * induced;
            out.torque_n_m = electromagnetic - friction - magnet_loss + l.cogging_torque_at(l.cogging_base(sc0));
            out.electrical_power_w += core_loss;
            out.iron_friction_magnet_loss_w = (friction + magnet_loss) * speed + core_loss;
        }
        self.phase_currents_a = phase.loop_currents(i1 + core_current);
        out.phase_currents_a = self.phase_currents_a;
        out
    }
}

impl Motor for PmsmDq {
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, dt: f64) -> MotorOutput {
        let sin_cos = (self.pole_pairs * shaft.angle_rad).sin_cos();
        let fault_energy_j = self.switch_open_phase(sin_cos);
        let mut out = match self.open_phase {
            Some(phase) => self.step_open(phase, feed, shaft, dt, sin_cos),
            None => self.step_dq(feed, shaft, dt, sin_cos),
        };
        out.fault_loss_w = fault_energy_j / dt;
        out
    }

    fn rotor_inertia_kg_m2(&self) -> f64 {
        self.rotor_inertia_kg_m2
    }

    fn feedback(&self, shaft: ShaftState) -> MotorFeedback {
        MotorFeedback {
            phase_currents_a: self.phase_currents_a,
            rotor_angle_rad: shaft.angle_rad,
            rotor_speed_rad_s: shaft.speed_rad_s,
        }
    }

    fn stored_energy_j(&self, shaft: ShaftState) -> f64 {
        // With a phase open, (id_a, iq_a) are the loop's constrained currents: the same
        // expression is its energy L_u·i².
        let magnetic = 0.75 * (self.ld_h * self.id_a * self.id_a + self.lq_h * self.iq_a * self.iq_a);
        magnetic + self.losses.map_or(0.0, |l| l.cogging_energy(shaft.angle_rad))
    }
}

/// The motor chosen by the configuration. Unboxed on purpose: models never allocate.
#[derive(Clone, Copy, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum MotorModel {
    /// Level 1.
    TorqueSource(TorqueSourceMotor),
    /// Levels 2 and 3.
    Dq(PmsmDq),
}

impl MotorModel {
    /// The model for a validated parameter record.
    pub fn from_params(params: &MotorParams) -> Self {
        match params.level {
            1 => MotorModel::TorqueSource(TorqueSourceMotor { rotor_inertia_kg_m2: params.rotor_inertia_kg_m2 }),
            _ => MotorModel::Dq(PmsmDq::from_params(params)),
        }
    }

    /// Pole pairs of a dq motor (levels 2–3); `None` for the torque source.
    pub fn pole_pairs(&self) -> Option<f64> {
        match self {
            MotorModel::TorqueSource(_) => None,
            MotorModel::Dq(m) => Some(m.pole_pairs),
        }
    }

    /// Open one phase, or reconnect it (`None`); see [`PmsmDq::set_open_phase`]. A torque
    /// source has no windings: nothing to open (configurations are refused before this).
    pub fn set_open_phase(&mut self, phase: Option<Phase>) {
        if let MotorModel::Dq(m) = self {
            m.set_open_phase(phase);
        }
    }

    fn inner(&self) -> &dyn Motor {
        match self {
            MotorModel::TorqueSource(m) => m,
            MotorModel::Dq(m) => m,
        }
    }
}

impl Motor for MotorModel {
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, dt: f64) -> MotorOutput {
        match self {
            MotorModel::TorqueSource(m) => m.step(feed, shaft, dt),
            MotorModel::Dq(m) => m.step(feed, shaft, dt),
        }
    }

    fn rotor_inertia_kg_m2(&self) -> f64 {
        self.inner().rotor_inertia_kg_m2()
    }

    fn feedback(&self, shaft: ShaftState) -> MotorFeedback {
        self.inner().feedback(shaft)
    }

    fn stored_energy_j(&self, shaft: ShaftState) -> f64 {
        self.inner().stored_energy_j(shaft)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::dq::dq_to_abc;

    pub(crate) fn salient() -> MotorParams {
        MotorParams {
            level: 2,
            rotor_inertia_kg_m2: 1.5e-4,
            pole_pairs: Some(4),
            stator_resistance_ohm: Some(0.2),
            d_inductance_h: Some(0.8e-3),
            q_inductance_h: Some(1.0e-3),
            flux_linkage_wb: Some(0.05),
            losses: None,
        }
    }

    /// Locked rotor, constant voltage on the d axis only: i_d = (V/R)(1 − e^{−tR/L_d}).
    #[test]
    fn locked_rotor_current_rises_with_the_electrical_time_constant() {
        let mut m = PmsmDq::from_params(&salient());
        let dt = 1e-7;
        let (v, r, ld) = (2.0, 0.2, 0.8e-3);
        let volts = dq_to_abc([v, 0.0], 0.0);
        let tau_e = ld / r;
        let mut t = 0.0;
        while t < 3.0 * tau_e {
            m.step(DriveOutput::PhaseVoltages { volts }, ShaftState::default(), dt);
            t += dt;
            let expected = v / r * (1.0 - (-t / tau_e).exp());
            assert!((m.id_a - expected).abs() < 2e-4 * v / r, "t {t}: {} vs {expected}", m.id_a);
        }
        assert!(m.iq_a.abs() < 1e-12);
    }

    /// Spinning at constant speed with shorted terminals: the steady currents solve
    /// 0 = R·i_d − ω·L_q·i_q, 0 = R·i_q + ω·(L_d·i_d + ψ) (closed form below).
    #[test]
    fn short_circuit_at_constant_speed_reaches_the_closed_form_steady_state() {
        let p = salient();
        let mut m = PmsmDq::from_params(&p);
        let (r, ld, lq, psi) = (0.2, 0.8e-3, 1.0e-3, 0.05);
        let speed = 100.0; // mechanical rad/s
        let w = 4.0 * speed;
        let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
        let dt = 1e-6;
        for _ in 0..200_000 {
            m.step(DriveOutput::PhaseVoltages { volts: [0.0; 3] }, shaft, dt);
            shaft.angle_rad += speed * dt;
        }
        let den = r * r + w * w * ld * lq;
        let id = -w * w * lq * psi / den;
        let iq = -r * w * psi / den;
        assert!((m.id_a - id).abs() < 1e-3 * id.abs(), "{} vs {id}", m.id_a);
        assert!((m.iq_a - iq).abs() < 2e-3 * iq.abs(), "{} vs {iq}", m.iq_a);
        // Torque of a salient machine: reluctance term included.
        let torque = 1.5 * 4.0 * (psi * iq + (ld - lq) * id * iq);
        assert!((m.torque_for(m.id_a, m.iq_a) - torque).abs() < 1e-9);
    }

    pub(crate) fn losses() -> MotorLossParams {
        MotorLossParams {
            friction_ref_power_w: 20.0,
            friction_ref_speed_rad_s: 500.0,
            friction_exponent: 2.0,
            core_ref_power_w: 30.0,
            core_ref_voltage_v: 100.0,
            core_ref_speed_rad_s: 2000.0,
            core_hysteresis_ratio: 0.3,
            magnet_ref_power_w: 5.0,
            magnet_ref_speed_rad_s: 500.0,
            magnet_ref_current_a: 40.0,
            magnet_constant_share: 0.2,
            slots: 12,
            cogging: vec![[0.05, 0.3], [0.01, 0.0]],
        }
    }

    fn level3() -> PmsmDq {
        let mut p = salient();
        p.level = 3;
        p.losses = Some(losses());
        PmsmDq::from_params(&p)
    }

    /// No current, rotor turned by hand: the torque is the cogging series with
    /// N_L = lcm(12 slots, 2·4 poles) = 24, i.e. a period of 2π/24 and the given amplitudes.
    #[test]
    fn cogging_has_the_slot_pole_period_and_the_configured_amplitude() {
        let mut m = level3();
        assert_eq!(m.cogging_order(), 24.0);
        let mut worst = 0.0f64;
        for k in 0..2_000 {
            let angle = k as f64 * 1e-3;
            let out = m.step(
                DriveOutput::PhaseVoltages { volts: [0.0; 3] },
                ShaftState { angle_rad: angle, speed_rad_s: 0.0 },
                1e-6,
            );
            let expected = 0.05 * (24.0 * angle + 0.3).sin() + 0.01 * (48.0 * angle).sin();
            worst = worst.max((out.torque_n_m - expected).abs());
            // Periodic in 2π/24.
            let shifted = angle + std::f64::consts::TAU / 24.0;
            let again = 0.05 * (24.0 * shifted + 0.3).sin() + 0.01 * (48.0 * shifted).sin();
            assert!((again - expected).abs() < 1e-12);
        }
        assert!(worst < 1e-9, "cogging off by {worst} N·m");
    }

    /// Friction power P_ref·(ω/ω_ref)^k at constant speed: at half the reference speed with
    /// k = 2, a quarter of P_ref.
    #[test]
    fn friction_loss_follows_its_power_law() {
        let l = PmsmLosses::new(&losses(), 4);
        let speed = 250.0;
        assert!((l.friction_torque(speed) * speed - 20.0 / 4.0).abs() < 1e-12);
        assert!((l.friction_torque(-speed) + l.friction_torque(speed)).abs() < 1e-15);
        assert!(l.friction_torque(0.0) == 0.0);
        // A fractional exponent: P = P_ref·(ω/ω_ref)^1.5, 20 W·0.5^1.5 at half speed.
        let mut p = losses();
        p.friction_exponent = 1.5;
        let l = PmsmLosses::new(&p, 4);
        assert!((l.friction_torque(speed) * speed - 20.0 * 0.5f64.powf(1.5)).abs() < 1e-12);
    }

    /// Spinning with the terminal voltage equal to the back-EMF (so no winding current):
    /// the core loss is P_ref·(r_h·ω_ref/ω_e + 1 − r_h)·(V/V_ref)²; at half the reference
    /// speed (and so half the voltage) that is P_ref·(2·0.3 + 0.7)/4.
    #[test]
    fn core_loss_follows_the_hysteresis_and_eddy_current_law() {
        for (w_e, expected) in [
            (2000.0, 30.0 * (0.06f64 * 2000.0 / 100.0).powi(2)),
            (1000.0, 30.0 * 1.3 * (0.06f64 * 1000.0 / 100.0).powi(2)),
        ] {
            let mut p = salient();
            p.level = 3;
            p.flux_linkage_wb = Some(0.06);
            p.losses = Some(losses());
            let mut m = PmsmDq::from_params(&p);
            let speed = w_e / 4.0;
            let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
            let mut out = MotorOutput::default();
            for _ in 0..100 {
                let volts = dq_to_abc([0.0, w_e * 0.06], 4.0 * shaft.angle_rad);
                out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, 1e-6);
                shaft.angle_rad += speed * 1e-6;
            }
            assert!(m.id_a.abs() < 1e-6 && m.iq_a.abs() < 1e-6, "currents {} {}", m.id_a, m.iq_a);
            let l = PmsmLosses::new(&losses(), 4);
            let core =
                out.iron_friction_magnet_loss_w - (l.friction_torque(speed) + l.magnet_torque(speed, 0.0)) * speed;
            assert!((core - expected).abs() < 1e-3 * expected, "ω_e {w_e}: {core} W vs {expected} W");
        }
    }

    fn isotropic() -> MotorParams {
        MotorParams { d_inductance_h: Some(1.0e-3), q_inductance_h: Some(1.0e-3), ..salient() }
    }

    const PHASES: [Phase; 3] = [Phase::A, Phase::B, Phase::C];

    /// Stator angle of the current vector `[0, i, −i]` makes with `phase` open: its axis
    /// (a at 0, b at +2π/3, c at −2π/3) plus π/2.
    fn loop_angle(phase: Phase) -> f64 {
        use std::f64::consts::{FRAC_PI_2, PI};
        [0.0, 2.0 * PI / 3.0, -2.0 * PI / 3.0][phase.index()] + FRAC_PI_2
    }

    /// Locked rotor at a fixed angle, a DC voltage across the two healthy phases: the loop
    /// is `2R` in series with `2·L_u`, `L_u = L_d·cos²δ + L_q·sin²δ`, `δ = γ − p·θ` (= L for
    /// L_d = L_q), so `i = V/(2R)·(1 − e^{−t·R/L_u})`: checked at one time constant
    /// (1 − e⁻¹) and settled, for each phase open and for an isotropic and a salient motor.
    /// The open phase carries exactly nothing in every step and the other two exactly
    /// opposite currents, whatever voltage the open terminal is given.
    #[test]
    fn a_locked_rotor_loop_charges_with_its_loop_time_constant() {
        let angle = 0.3; // mechanical rad: θ_e = 1.2
        for params in [isotropic(), salient()] {
            let (r, ld, lq) = (0.2, params.d_inductance_h.unwrap(), params.q_inductance_h.unwrap());
            for phase in PHASES {
                let mut m = PmsmDq::from_params(&params);
                m.set_open_phase(Some(phase));
                let x = phase.index();
                let (y, z) = ((x + 1) % 3, (x + 2) % 3);
                let mut volts = [0.0; 3];
                volts[x] = 37.0; // a floating terminal: whatever the drive puts there is not seen
                volts[y] = 10.0;
                volts[z] = -2.0;
                let delta = loop_angle(phase) - 4.0 * angle;
                let lu = ld * delta.cos().powi(2) + lq * delta.sin().powi(2);
                let (final_a, tau) = (12.0 / (2.0 * r), 2.0 * lu / (2.0 * r));
                let dt = tau / 5000.0;
                let shaft = ShaftState { angle_rad: angle, speed_rad_s: 0.0 };
                let mut at_tau = f64::NAN;
                for k in 1..=(15.0 * tau / dt).round() as usize {
                    let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, dt);
                    let i = out.phase_currents_a;
                    assert_eq!(i[x], 0.0, "step {k}: the open phase");
                    assert_eq!(i[y], -i[z], "step {k}: a series loop");
                    if k == 5000 {
                        at_tau = i[y];
                    }
                }
                let expected_at_tau = final_a * (1.0 - (-1.0f64).exp());
                assert!(
                    (at_tau / expected_at_tau - 1.0).abs() < 1e-6,
                    "{phase:?}, L_u {lu}: {at_tau} vs {expected_at_tau}"
                );
                let settled = m.phase_currents_a[y];
                assert!((settled / final_a - 1.0).abs() < 1e-6, "{phase:?}: {settled} vs {final_a}");
            }
        }
    }

    /// Opening keeps the healthy loop's flux: for L_d = L_q the loop current starts at
    /// `(i_y − i_z)/2`, and the energy of what was interrupted, `0.75·L·|i_dq|² − L·i²`, is
    /// booked as the step's fault loss. Reconnecting continues from `[0, i, −i]`: the first
    /// step after it (a nanosecond, so the currents cannot move) reads the same phase currents.
    #[test]
    fn opening_keeps_the_loop_flux_and_reconnecting_keeps_the_phase_currents() {
        let mut m = PmsmDq::from_params(&isotropic());
        let shaft = ShaftState { angle_rad: 0.1, speed_rad_s: 50.0 };
        let volts = dq_to_abc([3.0, 8.0], 0.4);
        for _ in 0..2_000 {
            m.step(DriveOutput::PhaseVoltages { volts }, ShaftState { speed_rad_s: 0.0, ..shaft }, 1e-5);
        }
        let before = m.phase_currents_a;
        let [id, iq] = m.currents_dq_a();
        assert!(before[0].abs() > 1.0, "a current to interrupt: {before:?}");
        m.set_open_phase(Some(Phase::A));
        let dt = 1e-9;
        let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, dt);
        let i = 0.5 * (before[1] - before[2]);
        let after = out.phase_currents_a;
        assert!((after[1] - i).abs() < 1e-6 * i.abs() && after[0] == 0.0 && after[2] == -after[1], "{after:?} vs {i}");
        let lost = 0.75 * 1e-3 * (id * id + iq * iq) - 1e-3 * i * i;
        assert!((out.fault_loss_w * dt / lost - 1.0).abs() < 1e-6, "{} J vs {lost} J", out.fault_loss_w * dt);
        // Open for a while at speed, then reconnected.
        for _ in 0..500 {
            m.step(DriveOutput::PhaseVoltages { volts }, shaft, 1e-5);
        }
        let open = m.phase_currents_a;
        m.set_open_phase(None);
        let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, dt);
        for k in 0..3 {
            assert!(
                (out.phase_currents_a[k] - open[k]).abs() < 1e-6 * open[1].abs(),
                "{:?} vs {open:?}",
                out.phase_currents_a
            );
        }
        assert_eq!(out.fault_loss_w, 0.0, "closing interrupts nothing");
        assert!(out.phase_currents_a[0] != 0.0 || open[0] == 0.0);
    }

    /// Spinning at a held speed with phase a open. Fed the back-EMF, the loop carries no
    /// current and the motor no torque (an open circuit). With the loop shorted (terminals
    /// at 0 V), the loop is `R_l = 2R`, `L_l = 2L` driven by the line-to-line back-EMF of
    /// amplitude `E = √3·ω_e·ψ_m`, so its mean power is `E²/2·R_l/(R_l² + (ω_e·L_l)²)` and the
    /// mean braking torque that over the shaft speed (here 300 W at 100 rad/s: −3 N·m).
    #[test]
    fn a_shorted_open_phase_loop_brakes_with_the_two_phase_short_circuit_torque() {
        let (r, l, psi, p) = (0.2, 1.0e-3, 0.05, 4.0);
        let speed = 100.0;
        let w_e = p * speed;
        let dt = 1e-6;
        let period = std::f64::consts::TAU / w_e;
        let settle = (0.1 / dt) as usize; // 20 L/R
        let window = (10.0 * period / dt).round() as usize;
        for shorted in [false, true] {
            let mut m = PmsmDq::from_params(&isotropic());
            m.set_open_phase(Some(Phase::A));
            let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
            let (mut work, mut peak) = (0.0, 0.0f64);
            for k in 0..settle + window {
                let volts = if shorted {
                    [0.0; 3]
                } else {
                    dq_to_abc([0.0, w_e * psi], p * (shaft.angle_rad + 0.5 * speed * dt))
                };
                let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, dt);
                if k >= settle {
                    work += out.torque_n_m * dt;
                    peak = peak.max(out.phase_currents_a[1].abs());
                }
                shaft.angle_rad += speed * dt;
            }
            let mean = work / (window as f64 * dt);
            if shorted {
                let (r_l, x_l, e) = (2.0 * r, w_e * 2.0 * l, 3f64.sqrt() * w_e * psi);
                let power = e * e / 2.0 * r_l / (r_l * r_l + x_l * x_l);
                let expected = -power / speed;
                assert!((mean / expected - 1.0).abs() < 0.01, "mean torque {mean} vs {expected} N·m");
                // The loop current's amplitude E/|Z|.
                let amplitude = e / (r_l * r_l + x_l * x_l).sqrt();
                assert!((peak / amplitude - 1.0).abs() < 0.01, "peak {peak} vs {amplitude} A");
            } else {
                assert!(peak < 1e-3 && mean.abs() < 1e-4, "open circuit: {peak} A, {mean} N·m");
            }
        }
    }

    /// A field-oriented drive (PDE 3) asking a constant torque of a motor spinning at a held
    /// speed with phase a open. For L_d = L_q the torque is `√3·p·ψ_m·i·sin δ`, δ = γ − θ_e:
    /// zero twice per electrical period whatever the drive does. Projected on the loop, the
    /// drive's proportional feedback `−K_p·(2/√3)·i` and its feedforward `ω_e·ψ_m·sin δ` are
    /// time-invariant, so (integrators steady) the loop current is a sinusoid at ω_e,
    /// `I·sin(δ + φ)`, and the torque `(√3·p·ψ_m·I/2)·(cos φ − cos(2δ + φ))`: a mean and a
    /// ripple at 2·ω_e at least as large as the mean, nothing else. With voltage to spare
    /// (100 rad/s) the q integrator still zeroes the mean i_q error, and the torque is linear
    /// in i_q, so the mean holds the demand; where the drive's limit on the whole dq voltage
    /// binds (600 rad/s: the phase-open loop needs more of it than the healthy machine, which
    /// still holds the demand there) the mean falls. Healthy, the torque is flat.
    #[test]
    fn with_a_phase_open_a_constant_torque_demand_ripples_at_twice_the_electrical_frequency() {
        use crate::params::PdeParams;
        use crate::foc::FieldOrientedDrive;
        use crate::ports::PowerDrive;
        let pde = PdeParams {
            level: 3,
            current_loop_bandwidth_rad_s: Some(2000.0),
            dc_bus_voltage_v: Some(270.0),
            ..PdeParams::default()
        };
        let (demand, dt) = (2.0, 1e-6);
        for speed in [100.0, 600.0] {
            let w_e = 4.0 * speed;
            let period = std::f64::consts::TAU / w_e;
            let (settle, window) = ((0.1 / dt) as usize, (10.0 * period / dt).round() as usize);
            for open in [None, Some(Phase::A)] {
                let mut drive = FieldOrientedDrive::new(&pde, &isotropic());
                let mut m = PmsmDq::from_params(&isotropic());
                m.set_open_phase(open);
                let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
                let mut torque = Vec::with_capacity(window);
                for k in 0..settle + window {
                    let feed = drive.step(demand, m.feedback(shaft), dt);
                    let out = m.step(feed, shaft, dt);
                    if k >= settle {
                        torque.push(out.torque_n_m);
                        assert!(open.is_none() || out.phase_currents_a[0] == 0.0);
                    }
                    shaft.angle_rad += speed * dt;
                }
                let span = window as f64 * dt;
                let mean = torque.iter().sum::<f64>() * dt / span;
                // Amplitude of each harmonic k·ω_e over the window's whole periods.
                let harmonic = |k: f64| {
                    let (mut re, mut im) = (0.0, 0.0);
                    for (n, x) in torque.iter().enumerate() {
                        let t = (n as f64 + 0.5) * dt;
                        re += x * (k * w_e * t).cos() * dt;
                        im += x * (k * w_e * t).sin() * dt;
                    }
                    2.0 * re.hypot(im) / span
                };
                let amplitudes: Vec<f64> = (1..=8).map(|k| harmonic(k as f64)).collect();
                let least = torque.iter().fold(f64::MAX, |a, &b| a.min(b.abs()));
                let case =
                    format!("{speed} rad/s, {open:?}: mean {mean} N·m, least |τ| {least}, harmonics {amplitudes:?}");
                if open.is_none() {
                    assert!((mean / demand - 1.0).abs() < 1e-3, "{case}");
                    assert!(amplitudes.iter().all(|a| *a < 1e-3 * demand), "{case}");
                    continue;
                }
                let dominant = 1 + (0..8).max_by(|&a, &b| amplitudes[a].total_cmp(&amplitudes[b])).unwrap();
                assert_eq!(dominant, 2, "{case}");
                assert!(amplitudes[1] >= 0.99 * mean, "{case}");
                assert!(least < 0.01 * demand, "{case}");
                if speed == 100.0 {
                    assert!((mean / demand - 1.0).abs() < 0.01, "{case}");
                    for (k, a) in amplitudes.iter().enumerate().filter(|(k, _)| *k != 1) {
                        assert!(*a < 1e-3 * amplitudes[1], "harmonic {}: {case}", k + 1);
                    }
                } else {
                    assert!(mean < 0.9 * demand, "{case}");
                }
            }
        }
    }

    /// Level 3 with phase c open: the core-loss current flows in the loop too, so the open
    /// terminal still carries exactly nothing.
    #[test]
    fn level_3_losses_keep_the_open_phase_at_zero_current() {
        let mut m = level3();
        m.set_open_phase(Some(Phase::C));
        let speed = 200.0;
        let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
        let mut seen = 0.0f64;
        for _ in 0..20_000 {
            let volts = dq_to_abc([0.0, 60.0], 4.0 * shaft.angle_rad);
            let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, 1e-6);
            assert_eq!(out.phase_currents_a[2], 0.0);
            assert_eq!(out.phase_currents_a[0], -out.phase_currents_a[1]);
            assert!(out.iron_friction_magnet_loss_w > 0.0);
            seen = seen.max(out.phase_currents_a[0].abs());
            shaft.angle_rad += speed * 1e-6;
        }
        assert!(seen > 1.0, "the loop carries current: {seen} A");
    }
}
