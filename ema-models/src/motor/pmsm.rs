//! Motor level 2, the dq PMSM's electrical part (MSL `Electrical.Machines`; Krishnan 2017):
//! `v_d = R·i_d + L_d·di_d/dt − ω_e·L_q·i_q`,
//! `v_q = R·i_q + L_q·di_q/dt + ω_e·(L_d·i_d + ψ_m)`,
//! `τ = 1.5·p·(ψ_m·i_q + (L_d − L_q)·i_d·i_q)`, `ω_e = p·ω`, fed with phase voltages that it
//! turns into dq with its own rotor angle. The currents are integrated with the trapezoidal
//! rule (implicit, A-stable, second order) at the rotor speed of the start of the step;
//! torque, losses and power use the step's mean current `(i₀ + i₁)/2`, so the terminal
//! energy `1.5·v·ī·dt` splits exactly into copper loss, the change of magnetic energy and
//! mechanical work. (Backward Euler would dissipate `0.75·L·Δi²` per step of numerical
//! energy: negligible for smooth voltages, a few % under PWM ripple.) At level 3 the loss
//! parts of [`super::losses`] and the cogging act on the same step.

use super::losses::{CopperLoss, PmsmLosses};
use super::phase::Phase;
use crate::dq::{abc_to_dq_at, dq_to_abc_at};
use crate::params::{MotorLossParams, PmsmParams};
use crate::ports::{DriveOutput, MotorOutput, ShaftState};

/// Levels 2–3: the dq model of a PMSM (the open-phase fault in [`super::open_phase`]).
#[derive(Clone, Copy, Debug)]
pub struct PmsmDq {
    pub(super) rotor_inertia_kg_m2: f64,
    pub(super) pole_pairs: f64,
    /// The windings' resistance and its loss.
    pub(super) copper: CopperLoss,
    /// The resistance as configured (at the thermal network's reference temperature), Ω.
    pub(super) resistance_ref_ohm: f64,
    pub(super) ld_h: f64,
    pub(super) lq_h: f64,
    pub(super) flux_wb: f64,
    pub(super) id_a: f64,
    pub(super) iq_a: f64,
    /// Core-loss current (dq) drawn with the winding current, A.
    pub(super) core_current_dq_a: [f64; 2],
    /// Terminal phase currents at the end of the last step (computed once per step).
    pub(super) phase_currents_a: [f64; 3],
    /// Level 3's loss parts and cogging.
    pub(super) losses: Option<PmsmLosses>,
    /// The open phase asked for (a fault); the state follows at the start of the next step.
    pub(super) open_phase_request: Option<Phase>,
    /// The phase open in the state: `Some` while the state is `loop_current_a` (`id_a`,
    /// `iq_a` then follow it as the constrained dq currents at the step's end).
    pub(super) open_phase: Option<Phase>,
    /// Current of the healthy phases' series loop while a phase is open, A.
    pub(super) loop_current_a: f64,
}

impl PmsmDq {
    /// A motor at rest with zero currents, from a validated machine record and, at
    /// level 3, its losses.
    pub fn new(p: &PmsmParams, losses: Option<&MotorLossParams>) -> Self {
        PmsmDq {
            rotor_inertia_kg_m2: p.rotor_inertia_kg_m2,
            pole_pairs: f64::from(p.pole_pairs),
            copper: CopperLoss { resistance_ohm: p.stator_resistance_ohm },
            resistance_ref_ohm: p.stator_resistance_ohm,
            ld_h: p.d_inductance_h,
            lq_h: p.q_inductance_h,
            flux_wb: p.flux_linkage_wb,
            id_a: 0.0,
            iq_a: 0.0,
            core_current_dq_a: [0.0; 2],
            phase_currents_a: [0.0; 3],
            losses: losses.map(|l| PmsmLosses::new(l, p.pole_pairs)),
            open_phase_request: None,
            open_phase: None,
            loop_current_a: 0.0,
        }
    }

    /// Pole pairs.
    pub fn pole_pairs(&self) -> f64 {
        self.pole_pairs
    }

    /// Cogging order `N_L = lcm(slots, 2·pole_pairs)` (level 3; 0 otherwise).
    pub fn cogging_order(&self) -> f64 {
        self.losses.map_or(0.0, |l| l.cogging.order)
    }

    /// dq currents, A.
    pub fn currents_dq_a(&self) -> [f64; 2] {
        [self.id_a, self.iq_a]
    }

    /// Torque for dq currents: `1.5·p·(ψ_m·i_q + (L_d − L_q)·i_d·i_q)`.
    pub fn torque_for(&self, id_a: f64, iq_a: f64) -> f64 {
        1.5 * self.pole_pairs * (self.flux_wb * iq_a + (self.ld_h - self.lq_h) * id_a * iq_a)
    }

    /// The windings' magnetic energy, J (with a phase open, `(id_a, iq_a)` are the loop's
    /// constrained currents: the same expression is its energy `L_u·i²`).
    pub(super) fn magnetic_energy_j(&self) -> f64 {
        0.75 * (self.ld_h * self.id_a * self.id_a + self.lq_h * self.iq_a * self.iq_a)
    }

    /// One step of the healthy machine in the rotor frame. `losses.total_w` leaves it
    /// without the fault's share, which the caller adds.
    pub(super) fn step_dq(
        &mut self,
        feed: DriveOutput,
        shaft: ShaftState,
        dt: f64,
        sin_cos: (f64, f64),
    ) -> MotorOutput {
        let w_e = self.pole_pairs * shaft.speed_rad_s;
        let v = match feed {
            DriveOutput::PhaseVoltages { volts } => abc_to_dq_at(volts, sin_cos),
            DriveOutput::Torque { .. } => [0.0, 0.0],
        };
        // Trapezoidal: v = R·ī + L·Δi/dt + ω_e-terms(ī), with ī = (i₀ + i₁)/2.
        let (r, ld, lq) = (self.copper.resistance_ohm, self.ld_h, self.lq_h);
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
        let copper_w = self.copper.dq_power_w(id, iq);
        let mut out = MotorOutput::of_windings(electromagnetic, 1.5 * (v[0] * id + v[1] * iq), copper_w);
        self.core_current_dq_a = [0.0; 2];
        if let Some(l) = self.losses {
            let speed = shaft.speed_rad_s;
            let parts = l.step(speed, id * id + iq * iq, sin_cos);
            // Core loss from the induced voltage, drawn in phase with the terminal voltage.
            let induced = [v[0] - r * id, v[1] - r * iq];
            let core_loss = 1.5 * l.core.conductance(w_e) * (induced[0] * induced[0] + induced[1] * induced[1]);
            let v_sq = v[0] * v[0] + v[1] * v[1];
            if v_sq > 0.0 {
                let g = core_loss / (1.5 * v_sq);
                self.core_current_dq_a = [g * v[0], g * v[1]];
            }
            // Without a terminal voltage there is nothing to draw the core current from.
            let core_w = if v_sq > 0.0 { core_loss } else { 0.0 };
            parts.add_to(&mut out, electromagnetic, core_w);
        }
        // At the terminals: winding plus core-loss current, at the step's rotor angle.
        let terminal = [self.id_a + self.core_current_dq_a[0], self.iq_a + self.core_current_dq_a[1]];
        self.phase_currents_a = dq_to_abc_at(terminal, sin_cos);
        out.phase_currents_a = self.phase_currents_a;
        out
    }
}
