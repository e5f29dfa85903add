//! The DC bus record (`[actuator.dc_bus]`, `[actuator.dc_bus.chopper]`); the model is
//! [`crate::dc_bus`].

use serde::Deserialize;

use super::check::finite;
use super::{ranges, ParamError};

/// `[actuator.dc_bus]`: the actuator's own DC link (its controller board's supply input and
/// capacitor bank). The supply's open-circuit voltage is the drive's `pde.dc_bus_voltage_v`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct DcBusParams {
    /// The supply's internal resistance (source, harness and input filter), Ω, 1e-4..=100.
    #[garde(range(min = 1e-4, max = 100.0))]
    pub supply_resistance_ohm: f64,
    /// The most current the supply delivers, A, 0.1..=1e4 (absent: no limit). The supply
    /// never sinks current: regenerated energy charges the capacitor (or the chopper burns it).
    #[serde(default)]
    #[garde(range(min = 0.1, max = 1e4))]
    pub supply_current_limit_a: Option<f64>,
    /// The DC-link capacitance, F, 1e-6..=1.
    #[garde(range(min = 1e-6, max = 1.0))]
    pub capacitance_f: f64,
    /// A brake chopper across the link (absent: none).
    #[serde(default)]
    #[garde(dive)]
    pub chopper: Option<ChopperParams>,
}

/// `[actuator.dc_bus.chopper]`: a brake resistor switched across the DC link with hysteresis.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ChopperParams {
    /// Bus voltage at which the chopper switches its resistor in, V, 1..=1e4.
    #[garde(range(min = 1.0, max = 1e4))]
    pub on_voltage_v: f64,
    /// Bus voltage at which it switches the resistor out again, V, 1..=1e4, below `on_voltage_v`.
    #[garde(range(min = 1.0, max = 1e4))]
    pub off_voltage_v: f64,
    /// The brake resistor, Ω, 1e-2..=1e4.
    #[garde(range(min = 1e-2, max = 1e4))]
    pub resistance_ohm: f64,
}

impl DcBusParams {
    /// The ranges, every value finite, the chopper's hysteresis the right way round and its
    /// threshold above the supply's `open_circuit_v` (or the chopper would burn the supply's power).
    pub fn validate(&self, open_circuit_v: f64) -> Result<(), ParamError> {
        ranges(self)?;
        finite("supply_resistance_ohm", self.supply_resistance_ohm)?;
        finite("capacitance_f", self.capacitance_f)?;
        if let Some(limit) = self.supply_current_limit_a {
            finite("supply_current_limit_a", limit)?;
        }
        if let Some(c) = &self.chopper {
            finite("chopper.on_voltage_v", c.on_voltage_v)?;
            finite("chopper.off_voltage_v", c.off_voltage_v)?;
            finite("chopper.resistance_ohm", c.resistance_ohm)?;
            if c.off_voltage_v >= c.on_voltage_v {
                return Err(ParamError::new(
                    "chopper.off_voltage_v",
                    format!("must be below on_voltage_v ({} V)", c.on_voltage_v),
                ));
            }
            if c.off_voltage_v <= open_circuit_v {
                return Err(ParamError::new(
                    "chopper.off_voltage_v",
                    format!(
                        "must be above the supply's open-circuit voltage (pde.dc_bus_voltage_v, {open_circuit_v} V)"
                    ),
                ));
            }
        }
        Ok(())
    }
}
