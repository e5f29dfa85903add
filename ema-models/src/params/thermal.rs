//! The thermal network's records (`[actuator.thermal]`, `[[actuator.thermal.node]]`); the
//! model is [`crate::thermal`].

use serde::Deserialize;

use super::check::finite;
use super::{ranges, ParamError};

/// A loss that heats a node.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum HeatSource {
    /// The windings' copper loss.
    Copper,
    /// The core (iron) loss (motor level 3).
    Core,
    /// Bearing and windage friction (motor level 3).
    Friction,
    /// The permanent magnets' loss (motor level 3).
    Magnet,
    /// The inverter's conduction and switching losses (`[actuator.inverter]`).
    Inverter,
}

impl HeatSource {
    /// Every loss, in a fixed order.
    pub const ALL: [HeatSource; 5] =
        [HeatSource::Copper, HeatSource::Core, HeatSource::Friction, HeatSource::Magnet, HeatSource::Inverter];
}

/// `[[actuator.thermal.node]]`: one lumped node.
#[derive(Clone, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ThermalNodeParams {
    /// Its name (`winding`, `housing`, …), unique in the network.
    #[garde(length(min = 1))]
    pub name: String,
    /// Heat capacity, J/K, 1e-3..=1e7.
    #[garde(range(min = 1e-3, max = 1e7))]
    pub capacitance_j_per_k: f64,
    /// Thermal resistance to the node it sheds its heat to (`to`), or to the ambient, K/W,
    /// 1e-4..=1e3.
    #[garde(range(min = 1e-4, max = 1e3))]
    pub resistance_k_per_w: f64,
    /// The node it sheds its heat to, by name, listed after it; absent: the ambient.
    #[serde(default)]
    #[garde(skip)]
    pub to: Option<String>,
    /// The losses that heat it (each loss heats at most one node; a loss no node takes is
    /// not counted in the temperatures).
    #[serde(default)]
    #[garde(skip)]
    pub heated_by: Vec<HeatSource>,
}

/// `[actuator.thermal]`: the actuator's thermal network.
#[derive(Clone, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ThermalParams {
    /// Ambient (structure, coolant) temperature, °C, −100..=200; every node starts at it.
    #[garde(range(min = -100.0, max = 200.0))]
    pub ambient_temperature_c: f64,
    /// Temperature coefficient of the winding resistance, 1/K, 0..=0.01 (copper: 3.93e-3 at
    /// 20 °C).
    #[garde(range(min = 0.0, max = 0.01))]
    pub resistance_temperature_coefficient_per_k: f64,
    /// Temperature at which the motor's `stator_resistance_ohm` holds, °C, −100..=200.
    #[garde(range(min = -100.0, max = 200.0))]
    pub resistance_reference_temperature_c: f64,
    /// The node whose temperature is the winding's, by name.
    #[garde(length(min = 1))]
    pub winding_node: String,
    /// The nodes, 1..=4.
    #[garde(length(min = 1, max = 4), dive)]
    pub node: Vec<ThermalNodeParams>,
}

impl ThermalParams {
    /// The ranges, unique names, `to` naming a later node (so the network is a tree rooted at
    /// the ambient), the winding node, each loss on one node at most.
    pub fn validate(&self) -> Result<(), ParamError> {
        ranges(self)?;
        // The ranges let a NaN through (it compares false with both bounds).
        finite("ambient_temperature_c", self.ambient_temperature_c)?;
        finite("resistance_temperature_coefficient_per_k", self.resistance_temperature_coefficient_per_k)?;
        finite("resistance_reference_temperature_c", self.resistance_reference_temperature_c)?;
        for (i, n) in self.node.iter().enumerate() {
            finite(&format!("node[{i}].capacitance_j_per_k"), n.capacitance_j_per_k)?;
            finite(&format!("node[{i}].resistance_k_per_w"), n.resistance_k_per_w)?;
        }
        let index = |name: &str| self.node.iter().position(|n| n.name == name);
        for (i, n) in self.node.iter().enumerate() {
            if index(&n.name) != Some(i) {
                return Err(ParamError::new(format!("node[{i}].name"), format!("`{}` names two nodes", n.name)));
            }
            if let Some(to) = &n.to {
                match index(to) {
                    Some(j) if j > i => {}
                    Some(_) => {
                        return Err(ParamError::new(
                            format!("node[{i}].to"),
                            format!("`{to}` must be listed after `{}` (the heat flows on towards the ambient)", n.name),
                        ))
                    }
                    None => return Err(ParamError::new(format!("node[{i}].to"), format!("no node is named `{to}`"))),
                }
            }
        }
        if index(&self.winding_node).is_none() {
            return Err(ParamError::new("winding_node", format!("no node is named `{}`", self.winding_node)));
        }
        for source in HeatSource::ALL {
            let takers = self.node.iter().filter(|n| n.heated_by.contains(&source)).count();
            if takers > 1 {
                return Err(ParamError::new("node", format!("{source:?} loss heats {takers} nodes: at most one")));
            }
        }
        Ok(())
    }
}
