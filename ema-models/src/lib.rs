//! Electro-mechanical actuator (EMA) models, after the architecture of the VLVLib
//! paper (section 5): an EMA is a control system, a power drive (PDE), an electric
//! motor (EM) and a mechanical power transmission (MPT, a roller screw). Each
//! component is one trait ([`PowerDrive`], [`Motor`], [`Transmission`]) with one
//! type per fidelity level behind it, chosen by the `level` of its parameter
//! record; [`Ema`] composes them.
//!
//! Models are pure systems: explicit state, `step(inputs, dt) -> outputs`, no I/O,
//! no globals, no allocation after construction. The multibody solver of the
//! load lives elsewhere (`vehicle-loop`): an actuator offers its load a
//! [`LoadPort`], the force it applies as an affine function of the load's stroke
//! acceleration, so a rigid transmission's reflected rotor inertia is solved
//! exactly with the load instead of through a stiff spring.
#![deny(missing_docs, missing_debug_implementations)]

pub mod controller;
pub mod dq;
pub mod ema;
pub mod motor;
pub mod params;
pub mod pde;
pub mod pwm;
pub mod sensor;
pub mod transmission;

pub use controller::{CascadeGains, ControllerInput, ControllerOutput, StrokeController};
pub use ema::{Ema, EmaOutputs, LineFaults};
pub use motor::{Motor, MotorModel, MotorOutput, Phase, ShaftState};
pub use params::{ControllerParams, EmaParams, MotorParams, ParamError, PdeParams, TransmissionParams};
pub use pde::{DriveOutput, PdeModel, PowerDrive};
pub use transmission::{Transmission, TransmissionModel};

/// Motion of the actuator's load side: pin-to-pin stroke (relative to its length at
/// zero deflection) and its rate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StrokeState {
    /// Stroke, m (positive = extended).
    pub stroke_m: f64,
    /// Stroke rate, m/s.
    pub stroke_rate_m_s: f64,
}

/// The force an actuator applies to its load along its line (positive pushing),
/// affine in the load's stroke acceleration `a`: `F = force_n - rigid_mass_kg * a`.
/// `rigid_mass_kg` is the inertia rigidly tied to the stroke (for a rigid screw,
/// the rotor inertia reflected through the lead), which the load's solver adds to
/// its mass matrix.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoadPort {
    /// Force at zero stroke acceleration, N.
    pub force_n: f64,
    /// Mass rigidly attached to the stroke, kg.
    pub rigid_mass_kg: f64,
}

impl LoadPort {
    /// The force for a given stroke acceleration.
    pub fn force_at(&self, stroke_accel_m_s2: f64) -> f64 {
        self.force_n - self.rigid_mass_kg * stroke_accel_m_s2
    }
}
