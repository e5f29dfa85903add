//! The shipped configurations' physics, for this crate's tests and benchmarks: the bench's
//! TOML files (`configs/*.toml`) read leniently (the tables the physics does not use, and an
//! actuator's bench keys, are ignored) and checked as the bench checks them. The physics
//! crate has no TOML dependency of its own; this module is compiled only into tests and
//! benchmarks (`toml` is a dev-dependency).
#![allow(dead_code)]

use std::path::Path;

use ema_models::{ControllerParams, EmaParams, MotorParams, PdeParams, TransmissionParams};
use serde::Deserialize;
use vehicle_loop::params::{ActuatorParams, StandParams};
use vehicle_loop::vehicle::VehicleParams;

/// `[loop]`, the part the physics tests use.
#[derive(Clone, Debug, Deserialize)]
pub struct LoopTable {
    /// Loop period, s.
    pub period_s: f64,
    /// Physics substeps per period.
    pub substeps: u32,
}

/// `[[actuator]]`, the part the physics uses.
#[derive(Clone, Debug, Deserialize)]
pub struct ActuatorTable {
    /// Attach point on the structure, m.
    pub structure_attach_m: [f64; 3],
    /// Attach point on the nozzle, m.
    pub nozzle_attach_m: [f64; 3],
    /// Controller.
    pub controller: ControllerParams,
    /// Power drive.
    pub pde: PdeParams,
    /// Motor.
    pub motor: MotorParams,
    /// Roller screw.
    pub transmission: TransmissionParams,
    /// Thermal network.
    #[serde(default)]
    pub thermal: Option<ema_models::ThermalParams>,
    /// Inverter losses.
    #[serde(default)]
    pub inverter: Option<ema_models::InverterParams>,
    /// DC bus.
    #[serde(default)]
    pub dc_bus: Option<ema_models::DcBusParams>,
    /// Protection.
    #[serde(default)]
    pub protection: Option<ema_models::ProtectionParams>,
}

/// A shipped configuration's physics tables.
#[derive(Clone, Debug, Deserialize)]
pub struct Shipped {
    /// `[loop]`.
    #[serde(rename = "loop")]
    pub loop_: LoopTable,
    /// `[stand]`.
    pub stand: StandParams,
    /// `[[actuator]]`.
    pub actuator: Vec<ActuatorTable>,
    /// `[vehicle]`.
    #[serde(default)]
    pub vehicle: Option<VehicleParams>,
}

impl Shipped {
    /// The actuators as the mechanics takes them.
    pub fn actuators(&self) -> Vec<ActuatorParams> {
        self.actuator
            .iter()
            .map(|a| ActuatorParams {
                structure_attach_m: a.structure_attach_m,
                nozzle_attach_m: a.nozzle_attach_m,
                ema: EmaParams {
                    controller: a.controller.clone(),
                    pde: a.pde.clone(),
                    motor: a.motor.clone(),
                    transmission: a.transmission.clone(),
                    thermal: a.thermal.clone(),
                    inverter: a.inverter,
                    dc_bus: a.dc_bus,
                    protection: a.protection.clone(),
                },
            })
            .collect()
    }
}

/// `configs/<name>`, parsed and checked.
pub fn load(name: &str) -> Shipped {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let shipped: Shipped = toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    shipped.stand.validate().expect("a valid [stand]");
    for a in shipped.actuators() {
        a.ema.validate().expect("valid actuator models");
    }
    if let Some(v) = &shipped.vehicle {
        v.validate().expect("a valid [vehicle]");
    }
    shipped
}
