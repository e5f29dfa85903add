//! Electric motor (paper section 5.2). Level 1: the demanded torque acts on the
//! rotor inertia (an ideal torque source). The dq PMSM levels slot in as further
//! [`MotorModel`] variants.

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
}

/// A motor: drive feed and shaft motion in, electromagnetic torque out.
pub trait Motor {
    /// One step of length `dt` (s).
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, dt: f64) -> MotorOutput;
    /// Rotor inertia, kg·m².
    fn rotor_inertia_kg_m2(&self) -> f64;
}

/// Level 1: an ideal torque source on the rotor inertia.
#[derive(Clone, Copy, Debug)]
pub struct TorqueSourceMotor {
    rotor_inertia_kg_m2: f64,
}

impl Motor for TorqueSourceMotor {
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, _dt: f64) -> MotorOutput {
        let DriveOutput::Torque { torque_n_m } = feed;
        MotorOutput { torque_n_m, electrical_power_w: torque_n_m * shaft.speed_rad_s }
    }

    fn rotor_inertia_kg_m2(&self) -> f64 {
        self.rotor_inertia_kg_m2
    }
}

/// The motor chosen by the configuration.
#[derive(Clone, Copy, Debug)]
pub enum MotorModel {
    /// Level 1.
    TorqueSource(TorqueSourceMotor),
}

impl MotorModel {
    /// The model for a validated parameter record.
    pub fn from_params(params: &MotorParams) -> Self {
        // Level 1 is the only one so far (validation refuses others).
        MotorModel::TorqueSource(TorqueSourceMotor { rotor_inertia_kg_m2: params.rotor_inertia_kg_m2 })
    }
}

impl Motor for MotorModel {
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, dt: f64) -> MotorOutput {
        match self {
            MotorModel::TorqueSource(m) => m.step(feed, shaft, dt),
        }
    }

    fn rotor_inertia_kg_m2(&self) -> f64 {
        match self {
            MotorModel::TorqueSource(m) => m.rotor_inertia_kg_m2(),
        }
    }
}
