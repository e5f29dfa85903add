//! Power drive electronics (paper section 5.3). Level 1 passes the torque demand
//! straight to the motor. Higher levels (second-order current-loop dynamics, dq
//! current control, PWM inverter) slot in as further [`PdeModel`] variants.

use crate::params::PdeParams;

/// What the drive feeds the motor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DriveOutput {
    /// An electromagnetic torque (PDE levels 1–2, for motor level 1).
    Torque {
        /// Torque, N·m.
        torque_n_m: f64,
    },
}

/// A power drive: torque demand in, motor feed out.
pub trait PowerDrive {
    /// One step of length `dt` (s).
    fn step(&mut self, torque_demand_n_m: f64, dt: f64) -> DriveOutput;
}

/// Level 1: no dynamics.
#[derive(Clone, Copy, Debug, Default)]
pub struct IdealDrive;

impl PowerDrive for IdealDrive {
    fn step(&mut self, torque_demand_n_m: f64, _dt: f64) -> DriveOutput {
        DriveOutput::Torque { torque_n_m: torque_demand_n_m }
    }
}

/// The drive chosen by the configuration.
#[derive(Clone, Copy, Debug)]
pub enum PdeModel {
    /// Level 1.
    Ideal(IdealDrive),
}

impl PdeModel {
    /// The model for a validated parameter record.
    pub fn from_params(params: &PdeParams) -> Self {
        // Level 1 is the only one so far (validation refuses others).
        let _ = params;
        PdeModel::Ideal(IdealDrive)
    }
}

impl PowerDrive for PdeModel {
    fn step(&mut self, torque_demand_n_m: f64, dt: f64) -> DriveOutput {
        match self {
            PdeModel::Ideal(drive) => drive.step(torque_demand_n_m, dt),
        }
    }
}
