//! The open-phase fault of the dq motor (levels 2–3, [`PmsmDq::set_open_phase`]): one
//! terminal disconnected. The star has an isolated neutral, so the two healthy phases y, z
//! carry `i` and `−i` in series and the state is that one loop current, with the loop
//! equation `v_y − v_z = 2R·i + dλ/dt`, `λ = ψ_y − ψ_z = 2·L_u(θ_e)·i + √3·ψ_m·cos(γ − θ_e)`,
//! `L_u = L_d·cos²(γ − θ_e) + L_q·sin²(γ − θ_e)`, γ the stator angle of the loop's current
//! vector (phase x's axis + 90°). This is the phase-frame inductance the dq model implies,
//! `T⁻¹·diag(L_d, L_q)·T`, on the only currents left, `[0, i, −i]`; a zero-sequence
//! inductance would only move the floating neutral (no zero-sequence current flows, and it
//! cancels in `ψ_y − ψ_z`), so it needs no parameter. Integrated by the trapezoidal rule on
//! λ (the magnet's flux change over the step is exact); the torque is the dq torque of the
//! step's mean constrained current at the step's mid angle. At level 3 the terminal-side
//! core conductances lose the open phase's: `G/2` across the loop on its induced voltage.

use super::phase::{Phase, SQRT3};
use super::pmsm::PmsmDq;
#[cfg(doc)]
use crate::ports::MotorLosses;
use crate::ports::{DriveOutput, MotorOutput, ShaftState};

impl PmsmDq {
    /// Open one phase (a fault: that terminal disconnected) or, with `None`, reconnect it.
    /// Takes effect at the start of the next step, at that step's rotor angle. Opening keeps
    /// the flux linkage of the healthy phases' loop (its voltage stays finite), so the loop
    /// current starts at the L-weighted projection of the present currents onto `[0, i, −i]`
    /// (for `L_d = L_q`, `i = (i_y − i_z)/2`) and the rest of the magnetic energy is booked in
    /// [`MotorLosses::fault_w`]; reconnecting continues from the same phase currents, the dq
    /// currents of `[0, i, −i]`.
    pub fn set_open_phase(&mut self, phase: Option<Phase>) {
        self.open_phase_request = phase;
    }

    /// The open phase in the state (the fault takes effect at the next step).
    pub fn open_phase(&self) -> Option<Phase> {
        self.open_phase
    }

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
    pub(super) fn switch_open_phase(&mut self, sin_cos: (f64, f64)) -> f64 {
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
        let before = self.magnetic_energy_j();
        let i = SQRT3 * (self.ld_h * self.id_a * axis.0 + self.lq_h * self.iq_a * axis.1) / (2.0 * lu);
        self.loop_current_a = i;
        [self.id_a, self.iq_a] = Self::constrained_dq(i, axis);
        self.core_current_dq_a = [0.0; 2];
        self.open_phase = Some(new);
        // An L-orthogonal projection: never more energy after than before.
        (before - lu * i * i).max(0.0)
    }

    /// One step with `phase` open: the healthy phases' loop, trapezoidal on its flux linkage
    /// `λ = 2·L_u(θ)·i + √3·ψ_m·cos δ` between the step's start angle and the angle the
    /// start-of-step speed reaches, `λ₁ − λ₀ = dt·(v_loop − R·(i₀ + i₁))`. `losses.total_w`
    /// leaves out the fault's share, which the caller adds.
    pub(super) fn step_open(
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
        let r = self.copper.resistance_ohm;
        let magnet = SQRT3 * self.flux_wb;
        let i0 = self.loop_current_a;
        let i1 = (dt * v - dt * r * i0 + 2.0 * lu0 * i0 + magnet * (axis0.0 - axis1.0)) / (2.0 * lu1 + dt * r);
        self.loop_current_a = i1;
        [self.id_a, self.iq_a] = Self::constrained_dq(i1, axis1);
        let i = 0.5 * (i0 + i1);
        let [id, iq] = Self::constrained_dq(i, axism);
        let electromagnetic = self.torque_for(id, iq);
        let copper_w = self.copper.loop_power_w(i);
        let mut out = MotorOutput::of_windings(electromagnetic, v * i, copper_w);
        let mut core_current = 0.0;
        if let Some(l) = self.losses {
            let speed = shaft.speed_rad_s;
            let parts = l.step(speed, id * id + iq * iq, sc0);
            // Core loss: the terminal-side conductance of each phase (see the module text),
            // with phase x's cut off by its open terminal: two in series across the loop, on
            // the loop's induced voltage.
            let g = 0.5 * l.core.conductance(w_e);
            let induced = v - 2.0 * r * i;
            core_current = g * induced;
            let core_w = g * induced * induced;
            parts.add_to(&mut out, electromagnetic, core_w);
        }
        self.phase_currents_a = phase.loop_currents(i1 + core_current);
        out.phase_currents_a = self.phase_currents_a;
        out
    }
}
