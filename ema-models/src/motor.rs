//! Electric motor (paper section 5.2).
//! - Level 1, [`TorqueSourceMotor`]: the demanded torque acts on the rotor inertia.
//! - Level 2, [`PmsmDq`]: the permanent-magnet synchronous machine in the rotor frame,
//!   isotropic or salient (MSL `Electrical.Machines`; Krishnan 2017):
//!   `v_d = R·i_d + L_d·di_d/dt − ω_e·L_q·i_q`,
//!   `v_q = R·i_q + L_q·di_q/dt + ω_e·(L_d·i_d + ψ_m)`,
//!   `τ = 1.5·p·(ψ_m·i_q + (L_d − L_q)·i_d·i_q)`, `ω_e = p·ω`, fed with phase voltages that
//!   it turns into dq with its own rotor angle. The currents are integrated with implicit
//!   (backward) Euler at the rotor speed of the start of the step: unconditionally stable,
//!   first-order accurate in `dt·R/L`.

use crate::dq::{abc_to_dq, dq_to_abc};
use crate::params::MotorParams;
use crate::pde::DriveOutput;

/// Rotor motion.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShaftState {
    /// Rotor angle, rad.
    pub angle_rad: f64,
    /// Rotor speed, rad/s.
    pub speed_rad_s: f64,
}

/// What the motor produces in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorOutput {
    /// Electromagnetic torque on the rotor, N·m.
    pub torque_n_m: f64,
    /// Electrical power drawn, W (for level 1, the mechanical power τ·ω).
    pub electrical_power_w: f64,
    /// Copper loss, W.
    pub copper_loss_w: f64,
    /// Phase currents, A (zero for level 1).
    pub phase_currents_a: [f64; 3],
}

/// What the drive's sensors read from the motor: phase currents and rotor position.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorFeedback {
    /// Phase currents, A.
    pub phase_currents_a: [f64; 3],
    /// Rotor (mechanical) angle, rad.
    pub rotor_angle_rad: f64,
    /// Rotor speed, rad/s.
    pub rotor_speed_rad_s: f64,
}

/// A motor: drive feed and shaft motion in, electromagnetic torque out.
pub trait Motor {
    /// One step of length `dt` (s).
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, dt: f64) -> MotorOutput;
    /// Rotor inertia, kg·m².
    fn rotor_inertia_kg_m2(&self) -> f64;
    /// What current and position sensors read now.
    fn feedback(&self, shaft: ShaftState) -> MotorFeedback {
        MotorFeedback {
            phase_currents_a: [0.0; 3],
            rotor_angle_rad: shaft.angle_rad,
            rotor_speed_rad_s: shaft.speed_rad_s,
        }
    }
    /// Magnetic energy stored in the windings, J.
    fn magnetic_energy_j(&self) -> f64 {
        0.0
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
    /// Rotor angle the currents were last expressed at (for the phase-current feedback).
    theta_e_rad: f64,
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
            theta_e_rad: 0.0,
        }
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

impl Motor for PmsmDq {
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, dt: f64) -> MotorOutput {
        let theta_e = self.pole_pairs * shaft.angle_rad;
        let w_e = self.pole_pairs * shaft.speed_rad_s;
        let v = match feed {
            DriveOutput::PhaseVoltages { volts } => abc_to_dq(volts, theta_e),
            DriveOutput::Torque { .. } => [0.0, 0.0],
        };
        // Backward Euler: [[L_d/dt + R, −ω_e·L_q], [ω_e·L_d, L_q/dt + R]]·i' = rhs.
        let (r, ld, lq) = (self.resistance_ohm, self.ld_h, self.lq_h);
        let a11 = ld / dt + r;
        let a12 = -w_e * lq;
        let a21 = w_e * ld;
        let a22 = lq / dt + r;
        let b1 = ld / dt * self.id_a + v[0];
        let b2 = lq / dt * self.iq_a + v[1] - w_e * self.flux_wb;
        let det = a11 * a22 - a12 * a21;
        self.id_a = (b1 * a22 - a12 * b2) / det;
        self.iq_a = (a11 * b2 - a21 * b1) / det;
        self.theta_e_rad = theta_e;
        let torque_n_m = self.torque_for(self.id_a, self.iq_a);
        MotorOutput {
            torque_n_m,
            electrical_power_w: 1.5 * (v[0] * self.id_a + v[1] * self.iq_a),
            copper_loss_w: 1.5 * r * (self.id_a * self.id_a + self.iq_a * self.iq_a),
            phase_currents_a: dq_to_abc([self.id_a, self.iq_a], theta_e),
        }
    }

    fn rotor_inertia_kg_m2(&self) -> f64 {
        self.rotor_inertia_kg_m2
    }

    fn feedback(&self, shaft: ShaftState) -> MotorFeedback {
        MotorFeedback {
            phase_currents_a: dq_to_abc([self.id_a, self.iq_a], self.theta_e_rad),
            rotor_angle_rad: shaft.angle_rad,
            rotor_speed_rad_s: shaft.speed_rad_s,
        }
    }

    fn magnetic_energy_j(&self) -> f64 {
        0.75 * (self.ld_h * self.id_a * self.id_a + self.lq_h * self.iq_a * self.iq_a)
    }
}

/// The motor chosen by the configuration.
#[derive(Clone, Copy, Debug)]
pub enum MotorModel {
    /// Level 1.
    TorqueSource(TorqueSourceMotor),
    /// Level 2.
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

    fn magnetic_energy_j(&self) -> f64 {
        self.inner().magnetic_energy_j()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn salient() -> MotorParams {
        MotorParams {
            level: 2,
            rotor_inertia_kg_m2: 1.5e-4,
            pole_pairs: Some(4),
            stator_resistance_ohm: Some(0.2),
            d_inductance_h: Some(0.8e-3),
            q_inductance_h: Some(1.0e-3),
            flux_linkage_wb: Some(0.05),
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
}
