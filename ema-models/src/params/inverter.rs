//! The inverter's loss record (`[actuator.inverter]`): datasheet-style device figures of a
//! two-level IGBT bridge; the model is [`crate::inverter`].

use serde::Deserialize;

use super::check::finite;
use super::{ranges, ParamError};

/// `[actuator.inverter]`: conduction and switching figures of one leg's devices (each leg an
/// upper and a lower IGBT with its antiparallel diode), as datasheets give them.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct InverterParams {
    /// IGBT threshold voltage `V_ce0`, V, 0..=10.
    #[garde(range(min = 0.0, max = 10.0))]
    pub igbt_threshold_v: f64,
    /// IGBT on-state slope resistance `r_ce`, Ω, 0..=1.
    #[garde(range(min = 0.0, max = 1.0))]
    pub igbt_resistance_ohm: f64,
    /// Diode threshold voltage `V_f0`, V, 0..=10.
    #[garde(range(min = 0.0, max = 10.0))]
    pub diode_threshold_v: f64,
    /// Diode slope resistance `r_f`, Ω, 0..=1.
    #[garde(range(min = 0.0, max = 1.0))]
    pub diode_resistance_ohm: f64,
    /// IGBT turn-on plus turn-off energy `E_on + E_off` at the reference voltage and current, J,
    /// 0..=1.
    #[garde(range(min = 0.0, max = 1.0))]
    pub switching_energy_j: f64,
    /// Diode reverse-recovery energy `E_rr` at the reference voltage and current, J, 0..=1.
    #[garde(range(min = 0.0, max = 1.0))]
    pub recovery_energy_j: f64,
    /// The voltage the energies are given at, V, 1..=1e4.
    #[garde(range(min = 1.0, max = 1e4))]
    pub reference_voltage_v: f64,
    /// The current the energies are given at, A, 0.1..=1e4.
    #[garde(range(min = 0.1, max = 1e4))]
    pub reference_current_a: f64,
    /// Switching frequency, Hz, 100..=1e5: PDE 3 has no carrier of its own; with PDE 4 it
    /// must be the carrier frequency.
    #[garde(range(min = 100.0, max = 1e5))]
    pub switching_frequency_hz: f64,
}

impl InverterParams {
    /// The ranges, and every value finite (the ranges let a NaN through).
    pub fn validate(&self) -> Result<(), ParamError> {
        ranges(self)?;
        let fields = [
            ("igbt_threshold_v", self.igbt_threshold_v),
            ("igbt_resistance_ohm", self.igbt_resistance_ohm),
            ("diode_threshold_v", self.diode_threshold_v),
            ("diode_resistance_ohm", self.diode_resistance_ohm),
            ("switching_energy_j", self.switching_energy_j),
            ("recovery_energy_j", self.recovery_energy_j),
            ("reference_voltage_v", self.reference_voltage_v),
            ("reference_current_a", self.reference_current_a),
            ("switching_frequency_hz", self.switching_frequency_hz),
        ];
        fields.into_iter().try_for_each(|(field, v)| finite(field, v))
    }
}
