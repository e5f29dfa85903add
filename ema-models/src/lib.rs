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
pub mod dc_bus;
pub mod dq;
pub mod ema;
pub mod foc;
pub mod inverter;
pub mod motor;
pub mod params;
pub mod pde;
pub mod ports;
pub mod protection;
pub mod pwm;
pub mod sensor;
pub mod thermal;
pub mod transmission;

pub use controller::{CascadeGains, ControllerInput, ControllerOutput, StrokeController};
pub use dc_bus::DcBusOutput;
pub use ema::{Ema, EmaDemand, EmaInput, EmaOutputs, LineFaults, StepRates};
pub use motor::{MotorModel, Phase, PmsmDq};
pub use params::{
    ranges, Backlash, ChopperParams, Compliance, CompliantScrewParams, ControllerParams, DcBusParams, DeratingParams,
    DryFriction, EmaParams, FieldOrientedDriveParams, InverterParams, MotorLossParams, MotorParams, ParamError,
    PdeParams, PmsmParams, ProtectionParams, PwmDriveParams, ScrewEfficiency, SecondOrderDriveParams,
    ThermalNodeParams, ThermalParams, TorqueSourceParams, TransmissionParams, ViscousFriction,
};
pub use pde::PdeModel;
pub use ports::{
    Coupling, DriveOutput, LoadPort, Motor, MotorFeedback, MotorLosses, MotorOutput, PowerDrive, ShaftState,
    StrokeState, Transmission,
};
pub use protection::TripFlags;
pub use transmission::TransmissionModel;
