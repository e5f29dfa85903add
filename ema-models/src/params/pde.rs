//! Power drive records (paper section 5.3).

use serde::Deserialize;

use super::check::{only_level, positive, ranges, required, ParamError};

/// Power drive electronics (paper section 5.3), one record per level. Level 1: the torque
/// demand passes straight to the motor. Level 2: second-order torque dynamics set by the
/// current loop's natural frequency and damping. Level 3: dq current PI loops and an ideal
/// voltage source limited by the DC bus. Level 4: level 3's loops sampled once per carrier
/// period driving a two-level inverter by PWM, with dead time.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(try_from = "RawPdeParams")]
pub enum PdeParams {
    /// Level 1: no dynamics.
    L1,
    /// Level 2: second-order torque dynamics.
    L2(SecondOrderDriveParams),
    /// Level 3: field-oriented current control on an ideal voltage source.
    L3(FieldOrientedDriveParams),
    /// Level 4: level 3's loops switching a PWM inverter.
    L4(PwmDriveParams),
}

/// PDE level 2: the closed current (torque) loop as a second-order system.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SecondOrderDriveParams {
    /// Natural frequency of the closed current (torque) loop, rad/s.
    pub current_loop_natural_frequency_rad_s: f64,
    /// Damping ratio of the closed current loop.
    pub current_loop_damping_ratio: f64,
}

/// PDE level 3: dq current PI loops (gains from the motor's R and L) on a DC bus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldOrientedDriveParams {
    /// Bandwidth of the d and q current PI loops, rad/s.
    pub current_loop_bandwidth_rad_s: f64,
    /// DC bus voltage feeding the inverter, V.
    pub dc_bus_voltage_v: f64,
    /// Limit on the amplitude of the dq current vector `|i_dq|` (the phase current's peak),
    /// A; `None`: no limit. The d axis has priority (field weakening first), `i_q` gets the rest.
    pub current_limit_a: Option<f64>,
    /// Weaken the field (negative `i_d`) when the back-EMF leaves too little voltage for the
    /// current asked.
    pub field_weakening: bool,
}

/// PDE level 4: level 3's current loops, sampled once per carrier period, switching a
/// two-level inverter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PwmDriveParams {
    /// The current loops and the DC bus (as level 3).
    pub current_loops: FieldOrientedDriveParams,
    /// PWM carrier (switching) frequency, Hz. The current loop runs once per carrier period.
    pub carrier_frequency_hz: f64,
    /// Inverter dead time (both switches of a leg off after each command edge), s.
    pub dead_time_s: f64,
    /// Add the dead time's lost volt-seconds back to each leg's reference, by the sign of
    /// its reference current (what EMA drives do); `false` shows the raw distortion.
    pub dead_time_compensation: bool,
}

/// The configuration's shape of [`PdeParams`]: the level and every level's fields.
#[derive(Clone, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[cfg_attr(feature = "schema", schemars(rename = "PdeParams"))]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPdeParams {
    /// Fidelity level, 1..=4: 1 ideal (the torque demand reaches the motor), 2 second-order
    /// torque dynamics, 3 dq current PI loops on an ideal voltage source, 4 level 3's loops
    /// switching a PWM inverter. Levels 1–2 drive only motor level 1, levels 3–4 motor 2–3.
    #[garde(range(min = 1, max = 4))]
    pub(crate) level: u8,
    /// Natural frequency of the closed current (torque) loop, rad/s. Level 2. Integrated
    /// exactly, so any value in range is stable at any step.
    #[serde(default)]
    #[garde(range(min = 1.0, max = 1e5))]
    pub(crate) current_loop_natural_frequency_rad_s: Option<f64>,
    /// Damping ratio of the closed current loop. Level 2.
    #[serde(default)]
    #[garde(range(min = 0.01, max = 10.0))]
    pub(crate) current_loop_damping_ratio: Option<f64>,
    /// Bandwidth of the d and q current PI loops, rad/s. Levels 3–4. Level 3 samples the
    /// loops at the physics step, which must resolve it; level 4 once per carrier period,
    /// at most 0.2·carrier_frequency_hz.
    #[serde(default)]
    #[garde(range(min = 1.0, max = 1e5))]
    pub(crate) current_loop_bandwidth_rad_s: Option<f64>,
    /// DC bus voltage feeding the inverter, V. Levels 3–4. From low-voltage lab drives to
    /// high-voltage booster drives.
    #[serde(default)]
    #[garde(range(min = 1.0, max = 1e4))]
    pub(crate) dc_bus_voltage_v: Option<f64>,
    /// Limit on the peak phase current (the amplitude of the dq current vector), A. Levels
    /// 3–4; absent: no limit. The torque demand is saturated before the current loops, the
    /// d axis (field weakening) has priority and `i_q` gets what is left.
    #[serde(default)]
    #[garde(range(min = 0.1, max = 1e4))]
    pub(crate) current_limit_a: Option<f64>,
    /// Field weakening: a negative `i_d` reference when the back-EMF at speed leaves too
    /// little of the bus voltage for the current asked. Levels 3–4.
    #[serde(default = "default_true")]
    #[garde(skip)]
    pub(crate) field_weakening: bool,
    /// PWM carrier (switching) frequency, Hz; the current loops run once per carrier
    /// period. Level 4. Around the 10–20 kHz of EMA drives.
    #[serde(default)]
    #[garde(range(min = MIN_CARRIER_HZ, max = MAX_CARRIER_HZ))]
    pub(crate) carrier_frequency_hz: Option<f64>,
    /// Inverter dead time (both switches of a leg off after each command edge), s. Level 4.
    /// At most 5% of the carrier period (5e-5 s is 5% of the slowest carrier's period).
    #[serde(default)]
    #[garde(range(min = 0.0, max = 5e-5))]
    pub(crate) dead_time_s: Option<f64>,
    /// Add the dead time's lost volt-seconds back to each leg's reference, by the sign of
    /// its reference current (what EMA drives do); `false` shows the raw distortion. Level 4.
    #[serde(default = "default_true")]
    #[garde(skip)]
    pub(crate) dead_time_compensation: bool,
}

fn default_true() -> bool {
    true
}

impl TryFrom<RawPdeParams> for PdeParams {
    type Error = ParamError;

    fn try_from(raw: RawPdeParams) -> Result<Self, ParamError> {
        only_level("level", raw.level, &[1, 2, 3, 4])?;
        ranges(&raw)?;
        let level = raw.level;
        Ok(match level {
            1 => PdeParams::L1,
            2 => PdeParams::L2(SecondOrderDriveParams {
                current_loop_natural_frequency_rad_s: required(
                    "current_loop_natural_frequency_rad_s",
                    raw.current_loop_natural_frequency_rad_s,
                    level,
                )?,
                current_loop_damping_ratio: required(
                    "current_loop_damping_ratio",
                    raw.current_loop_damping_ratio,
                    level,
                )?,
            }),
            _ => {
                let current_loops = FieldOrientedDriveParams {
                    current_loop_bandwidth_rad_s: required(
                        "current_loop_bandwidth_rad_s",
                        raw.current_loop_bandwidth_rad_s,
                        level,
                    )?,
                    dc_bus_voltage_v: required("dc_bus_voltage_v", raw.dc_bus_voltage_v, level)?,
                    current_limit_a: raw.current_limit_a,
                    field_weakening: raw.field_weakening,
                };
                if level == 3 {
                    PdeParams::L3(current_loops)
                } else {
                    PdeParams::L4(PwmDriveParams {
                        current_loops,
                        carrier_frequency_hz: required("carrier_frequency_hz", raw.carrier_frequency_hz, level)?,
                        dead_time_s: required("dead_time_s", raw.dead_time_s, level)?,
                        dead_time_compensation: raw.dead_time_compensation,
                    })
                }
            }
        })
    }
}

impl PdeParams {
    /// Fidelity level, 1..=4.
    pub fn level(&self) -> u8 {
        match self {
            PdeParams::L1 => 1,
            PdeParams::L2(_) => 2,
            PdeParams::L3(_) => 3,
            PdeParams::L4(_) => 4,
        }
    }

    /// The current loops of levels 3 and 4.
    pub fn current_loops(&self) -> Option<&FieldOrientedDriveParams> {
        match self {
            PdeParams::L3(p) => Some(p),
            PdeParams::L4(p) => Some(&p.current_loops),
            PdeParams::L1 | PdeParams::L2(_) => None,
        }
    }

    /// Check values.
    pub fn validate(&self) -> Result<(), ParamError> {
        if let Some(loops) = self.current_loops() {
            positive("current_loop_bandwidth_rad_s", loops.current_loop_bandwidth_rad_s)?;
            positive("dc_bus_voltage_v", loops.dc_bus_voltage_v)?;
            if let Some(limit) = loops.current_limit_a {
                positive("current_limit_a", limit)?;
            }
        }
        match self {
            PdeParams::L4(p) => p.validate(),
            PdeParams::L2(p) => {
                positive("current_loop_natural_frequency_rad_s", p.current_loop_natural_frequency_rad_s)?;
                positive("current_loop_damping_ratio", p.current_loop_damping_ratio)
            }
            PdeParams::L1 | PdeParams::L3(_) => Ok(()),
        }
    }
}

impl PwmDriveParams {
    /// The carrier, the current loop's speed against it and the dead time.
    fn validate(&self) -> Result<(), ParamError> {
        let w = self.current_loops.current_loop_bandwidth_rad_s;
        let f = self.carrier_frequency_hz;
        if !(f.is_finite() && (MIN_CARRIER_HZ..=MAX_CARRIER_HZ).contains(&f)) {
            return Err(ParamError::new(
                "carrier_frequency_hz",
                format!("must be within {MIN_CARRIER_HZ}..={MAX_CARRIER_HZ} Hz, got {f}"),
            ));
        }
        // The PI loops are sampled once per carrier period: keep ω_c·T_c small so the
        // sampled loop stays the first-order loop it was designed as.
        let w_max = MAX_CURRENT_LOOP_OMEGA_T * f;
        if w > w_max {
            return Err(ParamError::new(
                "current_loop_bandwidth_rad_s",
                format!(
                    "{w} rad/s is too fast for a {f} Hz carrier (the loop is sampled once per period): \
                     at most {w_max:.0} rad/s"
                ),
            ));
        }
        let td = self.dead_time_s;
        let td_max = MAX_DEAD_TIME_SHARE / f;
        if !(td.is_finite() && (0.0..=td_max).contains(&td)) {
            return Err(ParamError::new(
                "dead_time_s",
                format!("must be within 0..={td_max:e} s (5% of the carrier period), got {td}"),
            ));
        }
        Ok(())
    }
}

/// Carrier frequencies accepted by PDE level 4, Hz: around the 10–20 kHz of EMA drives.
pub const MIN_CARRIER_HZ: f64 = 1.0e3;
/// See [`MIN_CARRIER_HZ`].
pub const MAX_CARRIER_HZ: f64 = 1.0e5;
/// Largest `ω_c·T_c` for the current loop sampled once per carrier period.
pub const MAX_CURRENT_LOOP_OMEGA_T: f64 = 0.2;
/// Largest dead time as a share of the carrier period.
pub const MAX_DEAD_TIME_SHARE: f64 = 0.05;

#[cfg(feature = "schema")]
super::schema_of_raw!(PdeParams, RawPdeParams);
