//! Parameter records (serde), one per component, validated once at construction.
//! Every component record carries the `level` that selects its fidelity.

use serde::Deserialize;
use thiserror::Error;

/// A parameter that cannot be used, with the dotted path of its field.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{field}: {reason}")]
pub struct ParamError {
    /// Dotted field path, e.g. `motor.rotor_inertia_kg_m2`.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl ParamError {
    /// An error on `field`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        ParamError { field: field.into(), reason: reason.into() }
    }
    /// The same error with `prefix.` in front of its field path.
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = format!("{prefix}.{}", self.field);
        self
    }
}

pub(crate) fn positive(field: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("must be a positive finite number, got {value}")))
    }
}

pub(crate) fn only_level(field: &str, level: u8, implemented: &[u8]) -> Result<(), ParamError> {
    if implemented.contains(&level) {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("level {level} is not available; implemented levels: {implemented:?}")))
    }
}

/// The EMA control system (paper section 5.4): a P motor-speed loop inside a PI
/// stroke loop, tuned by imposing the composed loop's natural frequency and damping.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
    /// Natural frequency of the dominant closed-loop pole pair, rad/s.
    pub natural_frequency_rad_s: f64,
    /// Damping ratio of the dominant pair.
    pub damping_ratio: f64,
    /// Third (real) closed-loop pole, as a multiple of the natural frequency.
    pub third_pole_ratio: f64,
    /// Motor speed reference limit, rad/s.
    pub speed_limit_rad_s: f64,
    /// Motor torque demand limit, N·m.
    pub torque_limit_n_m: f64,
}

impl ControllerParams {
    /// Check values.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("natural_frequency_rad_s", self.natural_frequency_rad_s)?;
        positive("damping_ratio", self.damping_ratio)?;
        positive("third_pole_ratio", self.third_pole_ratio)?;
        positive("speed_limit_rad_s", self.speed_limit_rad_s)?;
        positive("torque_limit_n_m", self.torque_limit_n_m)
    }
}

/// Power drive electronics. Level 1: the torque demand passes straight to the motor.
/// Level 2: second-order torque dynamics set by the current loop's natural frequency
/// and damping. Level 3: dq current PI loops and an ideal voltage source limited by the
/// DC bus. Level 4: level 3's loops sampled once per carrier period driving a two-level
/// inverter by PWM, with dead time.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PdeParams {
    /// Fidelity level (paper section 5.3).
    pub level: u8,
    /// Level 2: natural frequency of the closed current (torque) loop, rad/s.
    #[serde(default)]
    pub current_loop_natural_frequency_rad_s: Option<f64>,
    /// Level 2: damping ratio of the closed current loop.
    #[serde(default)]
    pub current_loop_damping_ratio: Option<f64>,
    /// Level 3: bandwidth of the d and q current PI loops, rad/s (gains from Rs and L).
    #[serde(default)]
    pub current_loop_bandwidth_rad_s: Option<f64>,
    /// Levels 3–4: DC bus voltage feeding the inverter, V.
    #[serde(default)]
    pub dc_bus_voltage_v: Option<f64>,
    /// Level 4: PWM carrier (switching) frequency, Hz. The current loop runs once per carrier period.
    #[serde(default)]
    pub carrier_frequency_hz: Option<f64>,
    /// Level 4: inverter dead time (both switches of a leg off after each command edge), s.
    #[serde(default)]
    pub dead_time_s: Option<f64>,
    /// Level 4: add the dead time's lost volt-seconds back to each leg's reference, by the
    /// sign of its reference current (what EMA drives do); `false` shows the raw distortion.
    #[serde(default = "default_true")]
    pub dead_time_compensation: bool,
}

fn default_true() -> bool {
    true
}

impl Default for PdeParams {
    /// Level 1, nothing else set; dead-time compensation on, as when read from TOML.
    fn default() -> Self {
        PdeParams {
            level: 1,
            current_loop_natural_frequency_rad_s: None,
            current_loop_damping_ratio: None,
            current_loop_bandwidth_rad_s: None,
            dc_bus_voltage_v: None,
            carrier_frequency_hz: None,
            dead_time_s: None,
            dead_time_compensation: true,
        }
    }
}

impl PdeParams {
    /// Check values.
    pub fn validate(&self) -> Result<(), ParamError> {
        only_level("level", self.level, &[1, 2, 3, 4])?;
        if self.level >= 3 {
            let w = required("current_loop_bandwidth_rad_s", self.current_loop_bandwidth_rad_s, self.level)?;
            positive("current_loop_bandwidth_rad_s", w)?;
            positive("dc_bus_voltage_v", required("dc_bus_voltage_v", self.dc_bus_voltage_v, self.level)?)?;
        }
        if self.level == 4 {
            let w = self.current_loop_bandwidth_rad_s.unwrap_or(0.0);
            let f = required("carrier_frequency_hz", self.carrier_frequency_hz, 4)?;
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
            let td = required("dead_time_s", self.dead_time_s, 4)?;
            let td_max = MAX_DEAD_TIME_SHARE / f;
            if !(td.is_finite() && (0.0..=td_max).contains(&td)) {
                return Err(ParamError::new(
                    "dead_time_s",
                    format!("must be within 0..={td_max:e} s (5% of the carrier period), got {td}"),
                ));
            }
        }
        if self.level == 2 {
            let w = required("current_loop_natural_frequency_rad_s", self.current_loop_natural_frequency_rad_s, 2)?;
            positive("current_loop_natural_frequency_rad_s", w)?;
            let z = required("current_loop_damping_ratio", self.current_loop_damping_ratio, 2)?;
            positive("current_loop_damping_ratio", z)?;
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

/// A parameter that a level needs.
pub(crate) fn required(field: &str, value: Option<f64>, level: u8) -> Result<f64, ParamError> {
    value.ok_or_else(|| ParamError::new(field, format!("is required by level {level}")))
}

/// Electric motor. Level 1: the demanded torque acts on the rotor inertia. Level 2: the
/// PMSM in the rotor (dq) frame, isotropic or salient.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Fidelity level (paper section 5.2).
    pub level: u8,
    /// Rotor inertia, kg·m².
    pub rotor_inertia_kg_m2: f64,
    /// Level 2+: pole pairs.
    #[serde(default)]
    pub pole_pairs: Option<u32>,
    /// Level 2+: stator phase resistance, Ω.
    #[serde(default)]
    pub stator_resistance_ohm: Option<f64>,
    /// Level 2+: d-axis inductance, H.
    #[serde(default)]
    pub d_inductance_h: Option<f64>,
    /// Level 2+: q-axis inductance, H (equal to d for an isotropic machine).
    #[serde(default)]
    pub q_inductance_h: Option<f64>,
    /// Level 2+: permanent-magnet flux linkage, Wb.
    #[serde(default)]
    pub flux_linkage_wb: Option<f64>,
    /// Level 3: the loss and cogging records.
    #[serde(default)]
    pub losses: Option<MotorLossParams>,
}

/// Motor level 3: losses (after the Modelica Standard Library's machine losses) and cogging.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotorLossParams {
    /// Bearing/windage friction power at the reference speed, W.
    pub friction_ref_power_w: f64,
    /// Reference (mechanical) speed of the friction record, rad/s.
    pub friction_ref_speed_rad_s: f64,
    /// Friction power grows as speed^exponent (1: Coulomb-like, 2: viscous).
    pub friction_exponent: f64,
    /// Core loss at the reference induced voltage and electrical speed, W.
    pub core_ref_power_w: f64,
    /// Reference induced voltage (dq magnitude), V.
    pub core_ref_voltage_v: f64,
    /// Reference electrical speed of the core record, rad/s.
    pub core_ref_speed_rad_s: f64,
    /// Hysteresis share of the core loss at the reference speed, 0..=1 (rest: eddy currents).
    pub core_hysteresis_ratio: f64,
    /// Permanent-magnet loss at the reference speed and current, W.
    pub magnet_ref_power_w: f64,
    /// Reference (mechanical) speed of the magnet record, rad/s.
    pub magnet_ref_speed_rad_s: f64,
    /// Reference current (dq magnitude) of the magnet record, A.
    pub magnet_ref_current_a: f64,
    /// Share of the magnet loss that does not depend on current, 0..=1.
    pub magnet_constant_share: f64,
    /// Stator slots (cogging order `N_L = lcm(slots, 2·pole_pairs)`).
    pub slots: u32,
    /// Cogging harmonics k = 1, 2, ...: `[amplitude N·m, phase rad]`,
    /// `τ_cog = Σ T_k·sin(k·N_L·θ + φ_k)`.
    pub cogging: Vec<[f64; 2]>,
}

impl MotorLossParams {
    /// Check values.
    pub fn validate(&self) -> Result<(), ParamError> {
        non_negative("friction_ref_power_w", self.friction_ref_power_w)?;
        positive("friction_ref_speed_rad_s", self.friction_ref_speed_rad_s)?;
        if !(self.friction_exponent >= 1.0 && self.friction_exponent <= 3.0) {
            return Err(ParamError::new(
                "friction_exponent",
                format!("must be in [1, 3], got {}", self.friction_exponent),
            ));
        }
        non_negative("core_ref_power_w", self.core_ref_power_w)?;
        positive("core_ref_voltage_v", self.core_ref_voltage_v)?;
        positive("core_ref_speed_rad_s", self.core_ref_speed_rad_s)?;
        share("core_hysteresis_ratio", self.core_hysteresis_ratio)?;
        non_negative("magnet_ref_power_w", self.magnet_ref_power_w)?;
        positive("magnet_ref_speed_rad_s", self.magnet_ref_speed_rad_s)?;
        positive("magnet_ref_current_a", self.magnet_ref_current_a)?;
        share("magnet_constant_share", self.magnet_constant_share)?;
        if self.slots == 0 || self.slots > 1000 {
            return Err(ParamError::new("slots", format!("must be 1..=1000, got {}", self.slots)));
        }
        if self.cogging.len() > 8 {
            return Err(ParamError::new("cogging", "at most 8 harmonics"));
        }
        for (k, h) in self.cogging.iter().enumerate() {
            if !h.iter().all(|v| v.is_finite()) || h[0] < 0.0 {
                return Err(ParamError::new(
                    format!("cogging[{k}]"),
                    "needs a finite amplitude >= 0 and a finite phase",
                ));
            }
        }
        Ok(())
    }
}

fn share(field: &str, value: f64) -> Result<(), ParamError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("must be in [0, 1], got {value}")))
    }
}

impl MotorParams {
    /// Check values.
    pub fn validate(&self) -> Result<(), ParamError> {
        only_level("level", self.level, &[1, 2, 3])?;
        positive("rotor_inertia_kg_m2", self.rotor_inertia_kg_m2)?;
        if self.level >= 3 {
            let losses = self.losses.as_ref().ok_or_else(|| ParamError::new("losses", "is required by level 3"))?;
            losses.validate().map_err(|e| e.within("losses"))?;
        }
        if self.level >= 2 {
            let p = self.pole_pairs.ok_or_else(|| ParamError::new("pole_pairs", "is required by level 2"))?;
            if p == 0 || p > 64 {
                return Err(ParamError::new("pole_pairs", format!("must be 1..=64, got {p}")));
            }
            for (field, value) in [
                ("stator_resistance_ohm", self.stator_resistance_ohm),
                ("d_inductance_h", self.d_inductance_h),
                ("q_inductance_h", self.q_inductance_h),
                ("flux_linkage_wb", self.flux_linkage_wb),
            ] {
                positive(field, required(field, value, self.level)?)?;
            }
        }
        Ok(())
    }
}

/// Mechanical power transmission (roller screw), paper section 5.1.
/// Level 1: perfect conversion by the lead (rigid). Level 2: adds a mechanical efficiency
/// and an equivalent structural compliance (spring-damper) for the whole transmission.
/// Level 3: removes the efficiency, adds viscous friction and the translating screw mass.
/// Level 4: adds Coulomb and Stribeck friction with true stiction.
/// Level 5: adds friction that grows with the transmitted load, as distinct direct and
/// back-driving efficiencies. Level 6: adds backlash and a preload spring across it.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TransmissionParams {
    /// Fidelity level (paper section 5.1).
    pub level: u8,
    /// Screw lead: stroke per motor revolution, m.
    pub lead_m: f64,
    /// Level 2: efficiency of the screw, in (0, 1] (the same driving and back-driven).
    #[serde(default)]
    pub efficiency: Option<f64>,
    /// Levels 2+: stiffness of the whole transmission (screw, nut, bearings, rod ends), N/m.
    #[serde(default)]
    pub stiffness_n_per_m: Option<f64>,
    /// Levels 2+: structural damping across that stiffness, N·s/m.
    #[serde(default)]
    pub damping_n_s_per_m: Option<f64>,
    /// Levels 3+: viscous friction of the screw, N·s/m of nut speed.
    #[serde(default)]
    pub viscous_friction_n_s_per_m: Option<f64>,
    /// Levels 3+: translating mass of the screw rod, moving with the load, kg.
    #[serde(default)]
    pub screw_mass_kg: Option<f64>,
    /// Levels 4+: Coulomb (sliding) friction force at the nut, N.
    #[serde(default)]
    pub coulomb_friction_n: Option<f64>,
    /// Levels 4+: breakaway (static, Stribeck peak) friction force, N (at least the Coulomb force).
    #[serde(default)]
    pub breakaway_friction_n: Option<f64>,
    /// Levels 4+: Stribeck velocity, where the friction has fallen 1/e of the way from
    /// breakaway to Coulomb, m/s of nut speed.
    #[serde(default)]
    pub stribeck_velocity_m_s: Option<f64>,
    /// Levels 5+: efficiency while the motor drives the load, in (0, 1].
    #[serde(default)]
    pub efficiency_direct: Option<f64>,
    /// Levels 5+: efficiency while the load drives the motor back, in (0, 1].
    #[serde(default)]
    pub efficiency_back: Option<f64>,
    /// Level 6: total axial play of the screw and nut, m.
    #[serde(default)]
    pub backlash_m: Option<f64>,
    /// Level 6: stiffness of the preload spring acting inside the play, N/m (0: free play).
    #[serde(default)]
    pub preload_stiffness_n_per_m: Option<f64>,
}

impl TransmissionParams {
    /// Check values: each level needs its own fields.
    pub fn validate(&self) -> Result<(), ParamError> {
        only_level("level", self.level, &[1, 2, 3, 4, 5, 6])?;
        positive("lead_m", self.lead_m)?;
        if self.level >= 2 {
            positive("stiffness_n_per_m", required("stiffness_n_per_m", self.stiffness_n_per_m, self.level)?)?;
            non_negative("damping_n_s_per_m", required("damping_n_s_per_m", self.damping_n_s_per_m, self.level)?)?;
        }
        if self.level == 2 {
            let eta = required("efficiency", self.efficiency, 2)?;
            if !(eta > 0.0 && eta <= 1.0) {
                return Err(ParamError::new("efficiency", format!("must be in (0, 1], got {eta}")));
            }
        }
        if self.level >= 3 {
            let b = required("viscous_friction_n_s_per_m", self.viscous_friction_n_s_per_m, self.level)?;
            non_negative("viscous_friction_n_s_per_m", b)?;
            non_negative("screw_mass_kg", required("screw_mass_kg", self.screw_mass_kg, self.level)?)?;
        }
        if self.level >= 4 {
            let coulomb = required("coulomb_friction_n", self.coulomb_friction_n, self.level)?;
            non_negative("coulomb_friction_n", coulomb)?;
            let breakaway = required("breakaway_friction_n", self.breakaway_friction_n, self.level)?;
            if !(breakaway.is_finite() && breakaway >= coulomb) {
                return Err(ParamError::new(
                    "breakaway_friction_n",
                    format!("must be finite and >= coulomb_friction_n ({coulomb}), got {breakaway}"),
                ));
            }
            positive(
                "stribeck_velocity_m_s",
                required("stribeck_velocity_m_s", self.stribeck_velocity_m_s, self.level)?,
            )?;
        }
        if self.level >= 5 {
            for (field, value) in
                [("efficiency_direct", self.efficiency_direct), ("efficiency_back", self.efficiency_back)]
            {
                let eta = required(field, value, self.level)?;
                if !(eta > 0.0 && eta <= 1.0) {
                    return Err(ParamError::new(field, format!("must be in (0, 1], got {eta}")));
                }
            }
        }
        if self.level >= 6 {
            non_negative("backlash_m", required("backlash_m", self.backlash_m, 6)?)?;
            let kp = required("preload_stiffness_n_per_m", self.preload_stiffness_n_per_m, 6)?;
            non_negative("preload_stiffness_n_per_m", kp)?;
        }
        Ok(())
    }
}

pub(crate) fn non_negative(field: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("must be a finite number >= 0, got {value}")))
    }
}

/// One actuator's parameters.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EmaParams {
    /// Control system.
    pub controller: ControllerParams,
    /// Power drive.
    pub pde: PdeParams,
    /// Motor.
    pub motor: MotorParams,
    /// Roller screw.
    pub transmission: TransmissionParams,
}

impl EmaParams {
    /// Check every record and the compatibility of the chosen levels.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.controller.validate().map_err(|e| e.within("controller"))?;
        self.pde.validate().map_err(|e| e.within("pde"))?;
        self.motor.validate().map_err(|e| e.within("motor"))?;
        self.transmission.validate().map_err(|e| e.within("transmission"))?;
        // Paper 5.3: PDE levels 1-2 drive only motor level 1, levels 3-4 only motor levels 2-3.
        let pde_torque_output = self.pde.level <= 2;
        let motor_torque_input = self.motor.level == 1;
        if pde_torque_output != motor_torque_input {
            return Err(ParamError::new(
                "pde.level",
                format!(
                    "PDE level {} cannot drive motor level {} (PDE 1-2 need motor 1, PDE 3-4 need motor 2-3)",
                    self.pde.level, self.motor.level
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pwm_drive() -> PdeParams {
        PdeParams {
            level: 4,
            current_loop_bandwidth_rad_s: Some(2000.0),
            dc_bus_voltage_v: Some(270.0),
            carrier_frequency_hz: Some(20e3),
            dead_time_s: Some(1e-6),
            ..PdeParams::default()
        }
    }

    fn error(p: PdeParams) -> String {
        p.validate().unwrap_err().to_string()
    }

    #[test]
    fn a_complete_level_4_record_is_accepted() {
        pwm_drive().validate().unwrap();
    }

    #[test]
    fn level_4_needs_its_carrier_and_dead_time() {
        let msg = error(PdeParams { carrier_frequency_hz: None, ..pwm_drive() });
        assert!(msg.contains("carrier_frequency_hz") && msg.contains("required by level 4"), "{msg}");
        let msg = error(PdeParams { dead_time_s: None, ..pwm_drive() });
        assert!(msg.contains("dead_time_s") && msg.contains("required by level 4"), "{msg}");
        let msg = error(PdeParams { dc_bus_voltage_v: None, ..pwm_drive() });
        assert!(msg.contains("dc_bus_voltage_v"), "{msg}");
    }

    #[test]
    fn level_4_refuses_a_carrier_out_of_range_and_too_long_a_dead_time() {
        for f in [500.0, 2e5, f64::NAN] {
            let msg = error(PdeParams { carrier_frequency_hz: Some(f), ..pwm_drive() });
            assert!(msg.contains("carrier_frequency_hz") && msg.contains("1000..=100000"), "{msg}");
        }
        // 5% of 50 µs is 2.5 µs.
        let msg = error(PdeParams { dead_time_s: Some(3e-6), ..pwm_drive() });
        assert!(msg.contains("dead_time_s") && msg.contains("2.5e-6"), "{msg}");
        assert!(PdeParams { dead_time_s: Some(2.4e-6), ..pwm_drive() }.validate().is_ok());
        let msg = error(PdeParams { dead_time_s: Some(-1e-7), ..pwm_drive() });
        assert!(msg.contains("dead_time_s"), "{msg}");
    }

    /// The current loop runs once per carrier period: ω_c·T_c ≤ 0.2, 4000 rad/s at 20 kHz.
    #[test]
    fn level_4_refuses_a_current_loop_too_fast_for_its_carrier() {
        let msg = error(PdeParams { current_loop_bandwidth_rad_s: Some(4100.0), ..pwm_drive() });
        assert!(msg.contains("current_loop_bandwidth_rad_s") && msg.contains("at most 4000 rad/s"), "{msg}");
        assert!(PdeParams { current_loop_bandwidth_rad_s: Some(3900.0), ..pwm_drive() }.validate().is_ok());
    }

    #[test]
    fn level_4_cannot_drive_a_torque_source_motor() {
        let ema = EmaParams {
            controller: ControllerParams {
                natural_frequency_rad_s: 30.0,
                damping_ratio: 0.7,
                third_pole_ratio: 1.0,
                speed_limit_rad_s: 600.0,
                torque_limit_n_m: 15.0,
            },
            pde: pwm_drive(),
            motor: MotorParams { level: 1, rotor_inertia_kg_m2: 1.5e-4, ..Default::default() },
            transmission: TransmissionParams { level: 1, lead_m: 0.005, ..Default::default() },
        };
        let msg = ema.validate().unwrap_err().to_string();
        assert!(msg.contains("PDE level 4 cannot drive motor level 1"), "{msg}");
    }

    #[test]
    fn level_5_does_not_exist() {
        let msg = error(PdeParams { level: 5, ..pwm_drive() });
        assert!(msg.contains("level 5 is not available") && msg.contains("[1, 2, 3, 4]"), "{msg}");
    }
}
