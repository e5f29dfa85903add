//! Electric motor (paper section 5.2), one part per effect:
//! - Level 1, [`TorqueSourceMotor`]: the demanded torque acts on the rotor inertia.
//! - Level 2, [`PmsmDq`]: the permanent-magnet synchronous machine in the rotor frame,
//!   isotropic or salient, its windings' copper loss included ([`pmsm`]).
//! - Level 3: level 2 plus each loss as its own named part that reports its power
//!   (friction, core, magnet: [`losses`], after MSL's `Machines.Losses`), and cogging
//!   ([`cogging`]). A step's [`MotorLosses`] lists them by name.
//! - An open phase (a fault, levels 2–3): the healthy phases' series loop ([`open_phase`]).

pub mod cogging;
pub mod losses;
pub mod open_phase;
pub mod phase;
pub mod pmsm;

pub use phase::Phase;
pub use pmsm::PmsmDq;

use crate::params::MotorParams;
#[cfg(doc)]
use crate::ports::MotorLosses;
use crate::ports::{DriveOutput, Motor, MotorFeedback, MotorOutput, ShaftState};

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

impl Motor for PmsmDq {
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, dt: f64) -> MotorOutput {
        let sin_cos = (self.pole_pairs * shaft.angle_rad).sin_cos();
        let fault_energy_j = self.switch_open_phase(sin_cos);
        let mut out = match self.open_phase {
            Some(phase) => self.step_open(phase, feed, shaft, dt, sin_cos),
            None => self.step_dq(feed, shaft, dt, sin_cos),
        };
        out.losses.fault_w = fault_energy_j / dt;
        out.losses.total_w += out.losses.fault_w;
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
        self.magnetic_energy_j() + self.losses.map_or(0.0, |l| l.cogging.energy_j(shaft.angle_rad))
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
        match params {
            MotorParams::L1(p) => {
                MotorModel::TorqueSource(TorqueSourceMotor { rotor_inertia_kg_m2: p.rotor_inertia_kg_m2 })
            }
            MotorParams::L2(machine) => MotorModel::Dq(PmsmDq::new(machine, None)),
            MotorParams::L3 { machine, losses } => MotorModel::Dq(PmsmDq::new(machine, Some(losses))),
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

    /// The winding resistance as `factor` times its configured value, from the next step
    /// on (the thermal network's `1 + α·(T − T_ref)`). A torque source has none.
    pub fn set_resistance_factor(&mut self, factor: f64) {
        if let MotorModel::Dq(m) = self {
            m.copper.resistance_ohm = m.resistance_ref_ohm * factor;
        }
    }

    /// The winding resistance now, Ω (`None` for a torque source).
    pub fn resistance_ohm(&self) -> Option<f64> {
        match self {
            MotorModel::TorqueSource(_) => None,
            MotorModel::Dq(m) => Some(m.copper.resistance_ohm),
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
pub(crate) mod tests;
