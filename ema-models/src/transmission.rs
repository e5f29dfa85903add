//! Mechanical power transmission (paper section 5.1), a roller screw. Level 1:
//! perfect conversion of torque and speed into force and velocity by the lead,
//! `F = τ·2π/lead`, `v = ω·lead/2π`; being rigid, the rotor inertia moves with
//! the stroke and is handed to the load's solver as reflected mass `J·(2π/lead)²`.
//! Compliant levels (spring-damper, friction, backlash) slot in as further
//! [`TransmissionModel`] variants with their own states.

use std::f64::consts::TAU;

use crate::motor::ShaftState;
use crate::params::TransmissionParams;
use crate::{LoadPort, StrokeState};

/// A transmission between the motor shaft and the load's stroke.
pub trait Transmission {
    /// The force offered to the load for a motor torque, given the rotor inertia.
    fn load_port(&self, motor_torque_n_m: f64, rotor_inertia_kg_m2: f64, load: StrokeState) -> LoadPort;
    /// Rotor motion once the load's motion over the step is known.
    fn shaft_after(&mut self, shaft: ShaftState, load: StrokeState, dt: f64) -> ShaftState;
    /// Motor rad per m of stroke.
    fn ratio_rad_per_m(&self) -> f64;
}

/// Level 1: a rigid, lossless screw.
#[derive(Clone, Copy, Debug)]
pub struct RigidScrew {
    ratio_rad_per_m: f64,
}

impl RigidScrew {
    /// A screw of the given lead (m per revolution).
    pub fn new(lead_m: f64) -> Self {
        RigidScrew { ratio_rad_per_m: TAU / lead_m }
    }
}

impl Transmission for RigidScrew {
    fn load_port(&self, motor_torque_n_m: f64, rotor_inertia_kg_m2: f64, _load: StrokeState) -> LoadPort {
        LoadPort {
            force_n: self.ratio_rad_per_m * motor_torque_n_m,
            rigid_mass_kg: rotor_inertia_kg_m2 * self.ratio_rad_per_m * self.ratio_rad_per_m,
        }
    }

    fn shaft_after(&mut self, _shaft: ShaftState, load: StrokeState, _dt: f64) -> ShaftState {
        ShaftState {
            angle_rad: self.ratio_rad_per_m * load.stroke_m,
            speed_rad_s: self.ratio_rad_per_m * load.stroke_rate_m_s,
        }
    }

    fn ratio_rad_per_m(&self) -> f64 {
        self.ratio_rad_per_m
    }
}

/// The transmission chosen by the configuration.
#[derive(Clone, Copy, Debug)]
pub enum TransmissionModel {
    /// Level 1.
    Rigid(RigidScrew),
}

impl TransmissionModel {
    /// The model for a validated parameter record.
    pub fn from_params(params: &TransmissionParams) -> Self {
        // Level 1 is the only one so far (validation refuses others).
        TransmissionModel::Rigid(RigidScrew::new(params.lead_m))
    }
}

impl Transmission for TransmissionModel {
    fn load_port(&self, motor_torque_n_m: f64, rotor_inertia_kg_m2: f64, load: StrokeState) -> LoadPort {
        match self {
            TransmissionModel::Rigid(t) => t.load_port(motor_torque_n_m, rotor_inertia_kg_m2, load),
        }
    }

    fn shaft_after(&mut self, shaft: ShaftState, load: StrokeState, dt: f64) -> ShaftState {
        match self {
            TransmissionModel::Rigid(t) => t.shaft_after(shaft, load, dt),
        }
    }

    fn ratio_rad_per_m(&self) -> f64 {
        match self {
            TransmissionModel::Rigid(t) => t.ratio_rad_per_m(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Virtual work of an ideal screw: F·lead = τ·2π, and the reflected mass is J(2π/lead)².
    #[test]
    fn level_1_force_is_torque_times_two_pi_over_lead() {
        let screw = RigidScrew::new(0.005);
        let port = screw.load_port(2.0, 1.5e-4, StrokeState::default());
        assert!((port.force_n - 2.0 * 2.0 * std::f64::consts::PI / 0.005).abs() < 1e-9);
        assert!((port.force_n - 2_513.274_122_871_834_6).abs() < 1e-9);
        assert!((port.rigid_mass_kg - 1.5e-4 * (2.0 * std::f64::consts::PI / 0.005f64).powi(2)).abs() < 1e-9);
    }

    #[test]
    fn rigid_shaft_follows_the_stroke() {
        let mut screw = RigidScrew::new(0.01);
        let shaft =
            screw.shaft_after(ShaftState::default(), StrokeState { stroke_m: 0.01, stroke_rate_m_s: 0.02 }, 1e-4);
        assert!((shaft.angle_rad - TAU).abs() < 1e-12);
        assert!((shaft.speed_rad_s - 2.0 * TAU).abs() < 1e-12);
    }
}
