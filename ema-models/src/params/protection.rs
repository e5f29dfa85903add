//! The protection record (`[actuator.protection]`, `[actuator.protection.derating]`); the
//! model is [`crate::protection`].

use serde::Deserialize;

use super::check::finite;
use super::{ranges, ParamError};

/// `[actuator.protection]`: the trips a controller board latches, and its thermal derating.
/// Every threshold is optional (absent: that trip is not armed).
#[derive(Clone, Debug, Default, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ProtectionParams {
    /// Trip when the motor's current vector amplitude (the peak phase current) exceeds this,
    /// A, 0.1..=1e4.
    #[serde(default)]
    #[garde(range(min = 0.1, max = 1e4))]
    pub over_current_a: Option<f64>,
    /// Trip when the DC bus exceeds this, V, 1..=1e4 (PDE 3–4).
    #[serde(default)]
    #[garde(range(min = 1.0, max = 1e4))]
    pub over_voltage_v: Option<f64>,
    /// Trip when the DC bus falls below this, V, 1..=1e4 (PDE 3–4).
    #[serde(default)]
    #[garde(range(min = 1.0, max = 1e4))]
    pub under_voltage_v: Option<f64>,
    /// Trip when the winding's temperature exceeds this, °C, −100..=400 (with `[actuator.thermal]`).
    #[serde(default)]
    #[garde(range(min = -100.0, max = 400.0))]
    pub winding_over_temperature_c: Option<f64>,
    /// The thermal node whose temperature is the inverter's junction (or heatsink), by name.
    #[serde(default)]
    #[garde(skip)]
    pub junction_node: Option<String>,
    /// Trip when the junction node's temperature exceeds this, °C, −100..=400 (with
    /// `junction_node`).
    #[serde(default)]
    #[garde(range(min = -100.0, max = 400.0))]
    pub junction_over_temperature_c: Option<f64>,
    /// A linear derating of the drive's current limit with temperature (absent: none).
    #[serde(default)]
    #[garde(dive)]
    pub derating: Option<DeratingParams>,
}

/// `[actuator.protection.derating]`: the current limit `pde.current_limit_a` scaled by a
/// factor falling linearly from 1 at `start_temperature_c` to 0 at `end_temperature_c`, of the
/// hotter of the winding and the junction node.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct DeratingParams {
    /// Temperature where the derating starts (factor 1), °C, −100..=400.
    #[garde(range(min = -100.0, max = 400.0))]
    pub start_temperature_c: f64,
    /// Temperature where the current limit reaches zero, °C, −100..=400, above the start.
    #[garde(range(min = -100.0, max = 400.0))]
    pub end_temperature_c: f64,
}

impl ProtectionParams {
    /// The ranges, every value finite, the under-voltage below the over-voltage, the
    /// derating's end above its start.
    pub fn validate(&self) -> Result<(), ParamError> {
        ranges(self)?;
        let optional = [
            ("over_current_a", self.over_current_a),
            ("over_voltage_v", self.over_voltage_v),
            ("under_voltage_v", self.under_voltage_v),
            ("winding_over_temperature_c", self.winding_over_temperature_c),
            ("junction_over_temperature_c", self.junction_over_temperature_c),
        ];
        for (field, v) in optional {
            if let Some(v) = v {
                finite(field, v)?;
            }
        }
        if let (Some(under), Some(over)) = (self.under_voltage_v, self.over_voltage_v) {
            if under >= over {
                return Err(ParamError::new("under_voltage_v", format!("must be below over_voltage_v ({over} V)")));
            }
        }
        if self.junction_over_temperature_c.is_some() && self.junction_node.is_none() {
            return Err(ParamError::new("junction_over_temperature_c", "needs junction_node"));
        }
        if let Some(d) = &self.derating {
            finite("derating.start_temperature_c", d.start_temperature_c)?;
            finite("derating.end_temperature_c", d.end_temperature_c)?;
            if d.end_temperature_c <= d.start_temperature_c {
                return Err(ParamError::new(
                    "derating.end_temperature_c",
                    format!("must be above start_temperature_c ({} °C)", d.start_temperature_c),
                ));
            }
        }
        Ok(())
    }

    /// Whether it watches a temperature (and so needs a thermal network).
    pub fn watches_temperature(&self) -> bool {
        self.winding_over_temperature_c.is_some() || self.junction_node.is_some() || self.derating.is_some()
    }
}
