//! Parameter records (serde), one per component, validated once at construction.
//!
//! Each component's record is an enum with one typed record per fidelity level, holding
//! exactly the fields that level uses. In a configuration the level is the integer key
//! `level = N` beside the level's fields; serde cannot tag an enum by an integer, so each
//! record is read through a private raw shape (every field optional) and converted: a
//! missing field or an unknown level is refused there with the field it concerns. The
//! values themselves are checked by `validate()`, which the configuration loader calls
//! once everything is read, so a bad value names its full key path.

/// A record read through its raw shape (`serde(try_from)`) has the raw shape's schema.
#[cfg(feature = "schema")]
macro_rules! schema_of_raw {
    ($public:ty, $raw:ty) => {
        impl schemars::JsonSchema for $public {
            fn schema_name() -> std::borrow::Cow<'static, str> {
                <$raw as schemars::JsonSchema>::schema_name()
            }
            fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
                <$raw as schemars::JsonSchema>::json_schema(generator)
            }
        }
    };
}
#[cfg(feature = "schema")]
pub(crate) use schema_of_raw;

mod check;
mod dc_bus;
mod inverter;
mod motor;
mod pde;
mod protection;
mod thermal;
mod transmission;

use serde::Deserialize;

use check::positive;
pub use check::{ranges, ParamError};
pub use dc_bus::{ChopperParams, DcBusParams};
pub use inverter::InverterParams;
#[cfg(test)]
pub(crate) use motor::RawMotorParams;
pub use motor::{MotorLossParams, MotorParams, PmsmParams, TorqueSourceParams};
#[cfg(test)]
pub(crate) use pde::RawPdeParams;
pub use pde::{
    FieldOrientedDriveParams, PdeParams, PwmDriveParams, SecondOrderDriveParams, MAX_CARRIER_HZ,
    MAX_CURRENT_LOOP_OMEGA_T, MAX_DEAD_TIME_SHARE, MIN_CARRIER_HZ,
};
pub use protection::{DeratingParams, ProtectionParams};
pub use thermal::{HeatSource, ThermalNodeParams, ThermalParams};
#[cfg(test)]
pub(crate) use transmission::RawTransmissionParams;
pub use transmission::{
    Backlash, Compliance, CompliantScrewParams, DryFriction, ScrewEfficiency, TransmissionParams, ViscousFriction,
};

/// The EMA control system (paper section 5.4): a P motor-speed loop inside a PI
/// stroke loop, tuned by imposing the composed loop's natural frequency and damping.
/// It runs at the `flight_computer` cut point (the default); at the others a board sends the
/// torque demand or the drive voltages instead.
#[derive(Clone, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
    /// Natural frequency of the dominant closed-loop pole pair, rad/s. TVC stroke loops close
    /// at 5–100 rad/s; the speed loop it implies, (2·damping_ratio + third_pole_ratio) times
    /// this, is sampled at the physics step, which must resolve it.
    #[garde(range(min = 0.1, max = 1e3))]
    pub natural_frequency_rad_s: f64,
    /// Damping ratio of the dominant pair.
    #[garde(range(min = 0.01, max = 10.0))]
    pub damping_ratio: f64,
    /// Third (real) closed-loop pole, as a multiple of the natural frequency (beyond 10 it
    /// no longer shapes the response, only speeds up the speed loop).
    #[garde(range(min = 0.1, max = 10.0))]
    pub third_pole_ratio: f64,
    /// Motor speed reference limit, rad/s.
    #[garde(range(min = 0.1, max = 1e4))]
    pub speed_limit_rad_s: f64,
    /// Motor torque demand limit, N·m.
    #[garde(range(min = 1e-3, max = 1e4))]
    pub torque_limit_n_m: f64,
}

impl ControllerParams {
    /// Check values.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("natural_frequency_rad_s", self.natural_frequency_rad_s)?;
        positive("damping_ratio", self.damping_ratio)?;
        positive("third_pole_ratio", self.third_pole_ratio)?;
        positive("speed_limit_rad_s", self.speed_limit_rad_s)?;
        positive("torque_limit_n_m", self.torque_limit_n_m)?;
        ranges(self)
    }
}

/// One actuator's parameters.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
    /// The thermal network the motor's losses heat (absent: none; the winding resistance
    /// stays at its configured value).
    pub thermal: Option<ThermalParams>,
    /// The inverter's device figures, for its conduction and switching losses (PDE 3–4;
    /// absent: ideal switches).
    pub inverter: Option<InverterParams>,
    /// The actuator's DC link: supply resistance and current limit, capacitor, brake chopper
    /// (PDE 3–4; absent: an ideal source at `pde.dc_bus_voltage_v`).
    pub dc_bus: Option<DcBusParams>,
    /// The board's trips and thermal derating (absent: none).
    pub protection: Option<ProtectionParams>,
}

impl EmaParams {
    /// Check every record and the compatibility of the chosen levels.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.controller.validate().map_err(|e| e.within("controller"))?;
        self.pde.validate().map_err(|e| e.within("pde"))?;
        self.motor.validate().map_err(|e| e.within("motor"))?;
        self.transmission.validate().map_err(|e| e.within("transmission"))?;
        if let Some(t) = &self.thermal {
            t.validate().map_err(|e| e.within("thermal"))?;
        }
        if let Some(inv) = &self.inverter {
            inv.validate().map_err(|e| e.within("inverter"))?;
            match &self.pde {
                PdeParams::L4(p)
                    if (inv.switching_frequency_hz - p.carrier_frequency_hz).abs() > 1e-9 * p.carrier_frequency_hz =>
                {
                    return Err(ParamError::new(
                        "inverter.switching_frequency_hz",
                        format!("must be the carrier's {} Hz with PDE level 4", p.carrier_frequency_hz),
                    ));
                }
                PdeParams::L1 | PdeParams::L2(_) => {
                    return Err(ParamError::new("inverter", "needs a voltage-fed drive (PDE level 3 or 4)"));
                }
                _ => {}
            }
        }
        if let Some(bus) = &self.dc_bus {
            let Some(loops) = self.pde.current_loops() else {
                return Err(ParamError::new("dc_bus", "needs a voltage-fed drive (PDE level 3 or 4)"));
            };
            bus.validate(loops.dc_bus_voltage_v).map_err(|e| e.within("dc_bus"))?;
        }
        if let Some(prot) = &self.protection {
            self.validate_protection(prot).map_err(|e| e.within("protection"))?;
        }
        // Paper 5.3: PDE levels 1-2 drive only motor level 1, levels 3-4 only motor levels 2-3.
        let pde_torque_output = self.pde.level() <= 2;
        let motor_torque_input = self.motor.level() == 1;
        if pde_torque_output != motor_torque_input {
            return Err(ParamError::new(
                "pde.level",
                format!(
                    "PDE level {} cannot drive motor level {} (PDE 1-2 need motor 1, PDE 3-4 need motor 2-3)",
                    self.pde.level(),
                    self.motor.level()
                ),
            ));
        }
        Ok(())
    }
}

impl EmaParams {
    /// The protection's own checks, and what it watches present: a DC bus for the voltage
    /// trips, windings for the over-current, a thermal network (with the junction node) for
    /// the temperatures, a current limit to derate.
    fn validate_protection(&self, prot: &ProtectionParams) -> Result<(), ParamError> {
        prot.validate()?;
        let loops = self.pde.current_loops();
        if loops.is_none() && (prot.over_voltage_v.is_some() || prot.under_voltage_v.is_some()) {
            return Err(ParamError::new("over_voltage_v", "the voltage trips need a voltage-fed drive (PDE 3 or 4)"));
        }
        if prot.over_current_a.is_some() && self.motor.level() == 1 {
            return Err(ParamError::new("over_current_a", "needs a motor with windings (level 2 or 3)"));
        }
        if prot.watches_temperature() {
            let Some(thermal) = &self.thermal else {
                let field = if prot.winding_over_temperature_c.is_some() {
                    "winding_over_temperature_c"
                } else if prot.junction_node.is_some() {
                    "junction_node"
                } else {
                    "derating"
                };
                return Err(ParamError::new(field, "needs a thermal network ([actuator.thermal])"));
            };
            if let Some(name) = &prot.junction_node {
                if !thermal.node.iter().any(|n| &n.name == name) {
                    return Err(ParamError::new("junction_node", format!("no thermal node is named `{name}`")));
                }
            }
        }
        if prot.derating.is_some() && loops.and_then(|l| l.current_limit_a).is_none() {
            return Err(ParamError::new("derating", "needs the drive's pde.current_limit_a (PDE 3 or 4) to derate"));
        }
        Ok(())
    }
}

/// Tests build records in the configuration's shape and convert them as the loader does.
#[cfg(test)]
mod raw_for_tests {
    use super::*;

    impl Default for RawPdeParams {
        /// Level 1, nothing else set; dead-time compensation and field weakening on, as when
        /// read from TOML.
        fn default() -> Self {
            RawPdeParams {
                level: 1,
                current_loop_natural_frequency_rad_s: None,
                current_loop_damping_ratio: None,
                current_loop_bandwidth_rad_s: None,
                dc_bus_voltage_v: None,
                current_limit_a: None,
                field_weakening: true,
                carrier_frequency_hz: None,
                dead_time_s: None,
                dead_time_compensation: true,
            }
        }
    }

    impl RawPdeParams {
        /// The typed record of a complete raw one.
        pub(crate) fn typed(self) -> PdeParams {
            self.try_into().unwrap()
        }
        /// Convert, then check the values.
        pub(crate) fn validate(self) -> Result<(), ParamError> {
            PdeParams::try_from(self)?.validate()
        }
    }

    impl RawPdeParams {
        /// The current loops of a level 3–4 record.
        pub(crate) fn loops(&self) -> FieldOrientedDriveParams {
            *self.clone().typed().current_loops().unwrap()
        }
        /// A level-4 record's PWM drive.
        pub(crate) fn pwm(&self) -> PwmDriveParams {
            match self.clone().typed() {
                PdeParams::L4(p) => p,
                other => panic!("not a PWM drive: {other:?}"),
            }
        }
    }

    impl RawMotorParams {
        /// The typed record of a complete raw one.
        pub(crate) fn typed(self) -> MotorParams {
            self.try_into().unwrap()
        }
        /// The machine of a level 2–3 record.
        pub(crate) fn machine(&self) -> PmsmParams {
            *self.clone().typed().machine().unwrap()
        }
    }

    impl RawTransmissionParams {
        /// The typed record of a complete raw one.
        pub(crate) fn typed(self) -> TransmissionParams {
            self.try_into().unwrap()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use super::{
        RawMotorParams as MotorParams, RawPdeParams as PdeParams, RawTransmissionParams as TransmissionParams,
    };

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
        for (f, bound) in [(500.0, "at least"), (2e5, "at most"), (f64::NAN, "1000..=100000")] {
            let msg = error(PdeParams { carrier_frequency_hz: Some(f), ..pwm_drive() });
            assert!(msg.contains("carrier_frequency_hz") && msg.contains(bound), "{msg}");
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
            pde: pwm_drive().typed(),
            motor: MotorParams { level: 1, rotor_inertia_kg_m2: 1.5e-4, ..Default::default() }.typed(),
            transmission: TransmissionParams { level: 1, lead_m: 0.005, ..Default::default() }.typed(),
            thermal: None,
            inverter: None,
            dc_bus: None,
            protection: None,
        };
        let msg = ema.validate().unwrap_err().to_string();
        assert!(msg.contains("PDE level 4 cannot drive motor level 1"), "{msg}");
    }

    #[test]
    fn level_5_does_not_exist() {
        let msg = error(PdeParams { level: 5, ..pwm_drive() });
        assert!(msg.contains("level 5 is not available") && msg.contains("[1, 2, 3, 4]"), "{msg}");
    }

    /// Run a record through the loader's path (raw shape, conversion, value checks).
    fn check<R: TryInto<T, Error = ParamError>, T>(
        raw: R,
        validate: impl Fn(&T) -> Result<(), ParamError>,
    ) -> Result<(), ParamError> {
        validate(&raw.try_into()?)
    }

    /// Every declared bound: a value just outside is refused with its key and the bound it
    /// broke, a value just inside is taken. Cases: (record with the value outside, record
    /// with it inside, key, "at least" or "at most").
    #[test]
    fn values_beyond_the_declared_ranges_are_refused_by_name() {
        type Case<R> = (R, R, &'static str, &'static str);
        fn run<R: Clone + std::fmt::Debug>(cases: Vec<Case<R>>, check: impl Fn(R) -> Result<(), ParamError>) {
            for (outside, inside, key, bound) in cases {
                let err = check(outside.clone()).expect_err(key);
                assert_eq!(err.field, key, "{outside:?}: {err}");
                assert!(err.reason.contains(bound), "{key}: {err}");
                check(inside.clone()).unwrap_or_else(|e| panic!("{key} inside its range: {e}"));
            }
        }

        let c = ControllerParams {
            natural_frequency_rad_s: 30.0,
            damping_ratio: 0.7,
            third_pole_ratio: 1.0,
            speed_limit_rad_s: 600.0,
            torque_limit_n_m: 15.0,
        };
        run(
            vec![
                (
                    ControllerParams { natural_frequency_rad_s: 1.01e3, ..c.clone() },
                    ControllerParams { natural_frequency_rad_s: 0.99e3, ..c.clone() },
                    "natural_frequency_rad_s",
                    "at most",
                ),
                (
                    ControllerParams { natural_frequency_rad_s: 0.09, ..c.clone() },
                    ControllerParams { natural_frequency_rad_s: 0.11, ..c.clone() },
                    "natural_frequency_rad_s",
                    "at least",
                ),
                (
                    ControllerParams { damping_ratio: 10.1, ..c.clone() },
                    ControllerParams { damping_ratio: 9.9, ..c.clone() },
                    "damping_ratio",
                    "at most",
                ),
                (
                    ControllerParams { third_pole_ratio: 10.1, ..c.clone() },
                    ControllerParams { third_pole_ratio: 9.9, ..c.clone() },
                    "third_pole_ratio",
                    "at most",
                ),
                (
                    ControllerParams { third_pole_ratio: 0.09, ..c.clone() },
                    ControllerParams { third_pole_ratio: 0.11, ..c.clone() },
                    "third_pole_ratio",
                    "at least",
                ),
                (
                    ControllerParams { speed_limit_rad_s: 1.01e4, ..c.clone() },
                    ControllerParams { speed_limit_rad_s: 0.99e4, ..c.clone() },
                    "speed_limit_rad_s",
                    "at most",
                ),
                (
                    ControllerParams { torque_limit_n_m: 0.9e-3, ..c.clone() },
                    ControllerParams { torque_limit_n_m: 1.1e-3, ..c.clone() },
                    "torque_limit_n_m",
                    "at least",
                ),
            ],
            |p| p.validate(),
        );

        let l2 = PdeParams {
            level: 2,
            current_loop_natural_frequency_rad_s: Some(2000.0),
            current_loop_damping_ratio: Some(0.7),
            ..PdeParams::default()
        };
        let l3 = PdeParams {
            level: 3,
            current_loop_bandwidth_rad_s: Some(1800.0),
            dc_bus_voltage_v: Some(270.0),
            ..PdeParams::default()
        };
        run(
            vec![
                (
                    PdeParams { current_loop_natural_frequency_rad_s: Some(1.01e5), ..l2.clone() },
                    PdeParams { current_loop_natural_frequency_rad_s: Some(0.99e5), ..l2.clone() },
                    "current_loop_natural_frequency_rad_s",
                    "at most",
                ),
                (
                    PdeParams { current_loop_damping_ratio: Some(0.009), ..l2.clone() },
                    PdeParams { current_loop_damping_ratio: Some(0.011), ..l2.clone() },
                    "current_loop_damping_ratio",
                    "at least",
                ),
                (
                    PdeParams { current_loop_bandwidth_rad_s: Some(1.01e5), ..l3.clone() },
                    PdeParams { current_loop_bandwidth_rad_s: Some(0.99e5), ..l3.clone() },
                    "current_loop_bandwidth_rad_s",
                    "at most",
                ),
                (
                    PdeParams { dc_bus_voltage_v: Some(1.01e4), ..l3.clone() },
                    PdeParams { dc_bus_voltage_v: Some(0.99e4), ..l3.clone() },
                    "dc_bus_voltage_v",
                    "at most",
                ),
                (
                    PdeParams { dc_bus_voltage_v: Some(0.99), ..l3.clone() },
                    PdeParams { dc_bus_voltage_v: Some(1.01), ..l3.clone() },
                    "dc_bus_voltage_v",
                    "at least",
                ),
                (
                    PdeParams {
                        carrier_frequency_hz: Some(1.01e3),
                        dead_time_s: Some(5.1e-5),
                        current_loop_bandwidth_rad_s: Some(100.0),
                        ..pwm_drive()
                    },
                    PdeParams {
                        carrier_frequency_hz: Some(1.01e3),
                        dead_time_s: Some(4.9e-5),
                        current_loop_bandwidth_rad_s: Some(100.0),
                        ..pwm_drive()
                    },
                    "dead_time_s",
                    "at most",
                ),
            ],
            |p| p.validate(),
        );

        let m3 = MotorParams {
            level: 3,
            rotor_inertia_kg_m2: 1.5e-4,
            pole_pairs: Some(3),
            stator_resistance_ohm: Some(0.2),
            d_inductance_h: Some(0.8e-3),
            q_inductance_h: Some(1.0e-3),
            flux_linkage_wb: Some(0.06),
            losses: Some(crate::motor::tests::losses()),
        };
        let losses = |edit: &dyn Fn(&mut MotorLossParams)| {
            let mut l = crate::motor::tests::losses();
            edit(&mut l);
            MotorParams { losses: Some(l), ..m3.clone() }
        };
        run(
            vec![
                (
                    MotorParams { rotor_inertia_kg_m2: 0.9e-7, ..m3.clone() },
                    MotorParams { rotor_inertia_kg_m2: 1.1e-7, ..m3.clone() },
                    "rotor_inertia_kg_m2",
                    "at least",
                ),
                (
                    MotorParams { rotor_inertia_kg_m2: 1.01, ..m3.clone() },
                    MotorParams { rotor_inertia_kg_m2: 0.99, ..m3.clone() },
                    "rotor_inertia_kg_m2",
                    "at most",
                ),
                (
                    MotorParams { pole_pairs: Some(65), ..m3.clone() },
                    MotorParams { pole_pairs: Some(64), ..m3.clone() },
                    "pole_pairs",
                    "at most",
                ),
                (
                    MotorParams { stator_resistance_ohm: Some(101.0), ..m3.clone() },
                    MotorParams { stator_resistance_ohm: Some(99.0), ..m3.clone() },
                    "stator_resistance_ohm",
                    "at most",
                ),
                (
                    MotorParams { d_inductance_h: Some(0.9e-6), ..m3.clone() },
                    MotorParams { d_inductance_h: Some(1.1e-6), ..m3.clone() },
                    "d_inductance_h",
                    "at least",
                ),
                (
                    MotorParams { q_inductance_h: Some(1.01), ..m3.clone() },
                    MotorParams { q_inductance_h: Some(0.99), ..m3.clone() },
                    "q_inductance_h",
                    "at most",
                ),
                (
                    MotorParams { flux_linkage_wb: Some(10.1), ..m3.clone() },
                    MotorParams { flux_linkage_wb: Some(9.9), ..m3.clone() },
                    "flux_linkage_wb",
                    "at most",
                ),
                (
                    losses(&|l| l.magnet_ref_current_a = 0.09),
                    losses(&|l| l.magnet_ref_current_a = 0.11),
                    "losses.magnet_ref_current_a",
                    "at least",
                ),
                (
                    losses(&|l| l.friction_ref_speed_rad_s = 0.9),
                    losses(&|l| l.friction_ref_speed_rad_s = 1.1),
                    "losses.friction_ref_speed_rad_s",
                    "at least",
                ),
                (
                    losses(&|l| l.core_ref_speed_rad_s = 1.01e6),
                    losses(&|l| l.core_ref_speed_rad_s = 0.99e6),
                    "losses.core_ref_speed_rad_s",
                    "at most",
                ),
                (
                    losses(&|l| l.core_ref_voltage_v = 0.99),
                    losses(&|l| l.core_ref_voltage_v = 1.01),
                    "losses.core_ref_voltage_v",
                    "at least",
                ),
                (
                    losses(&|l| l.magnet_ref_power_w = 1.01e5),
                    losses(&|l| l.magnet_ref_power_w = 0.99e5),
                    "losses.magnet_ref_power_w",
                    "at most",
                ),
                (losses(&|l| l.slots = 1001), losses(&|l| l.slots = 1000), "losses.slots", "at most"),
                (
                    losses(&|l| l.cogging = vec![[0.04, 0.0], [101.0, 0.5]]),
                    losses(&|l| l.cogging = vec![[0.04, 0.0], [99.0, 0.5]]),
                    "losses.cogging[1][0]",
                    "at most",
                ),
                (
                    losses(&|l| l.cogging = vec![[0.04, -101.0]]),
                    losses(&|l| l.cogging = vec![[0.04, -99.0]]),
                    "losses.cogging[0][1]",
                    "at least",
                ),
                (
                    losses(&|l| l.cogging = vec![[0.01, 0.0]; 9]),
                    losses(&|l| l.cogging = vec![[0.01, 0.0]; 8]),
                    "losses.cogging",
                    "at most",
                ),
            ],
            |p| check(p, super::MotorParams::validate),
        );

        let t6 = TransmissionParams {
            level: 6,
            lead_m: 0.005,
            stiffness_n_per_m: Some(5e7),
            damping_n_s_per_m: Some(2e3),
            viscous_friction_n_s_per_m: Some(500.0),
            screw_mass_kg: Some(2.0),
            coulomb_friction_n: Some(200.0),
            breakaway_friction_n: Some(300.0),
            stribeck_velocity_m_s: Some(0.002),
            efficiency_direct: Some(0.9),
            efficiency_back: Some(0.8),
            backlash_m: Some(30e-6),
            preload_stiffness_n_per_m: Some(1e6),
            ..TransmissionParams::default()
        };
        let t2 = TransmissionParams {
            level: 2,
            lead_m: 0.005,
            stiffness_n_per_m: Some(5e7),
            damping_n_s_per_m: Some(2e3),
            efficiency: Some(0.9),
            ..TransmissionParams::default()
        };
        run(
            vec![
                (
                    TransmissionParams { lead_m: 0.101, ..t6.clone() },
                    TransmissionParams { lead_m: 0.099, ..t6.clone() },
                    "lead_m",
                    "at most",
                ),
                (
                    TransmissionParams { lead_m: 0.9e-5, ..t6.clone() },
                    TransmissionParams { lead_m: 1.1e-5, ..t6.clone() },
                    "lead_m",
                    "at least",
                ),
                (
                    TransmissionParams { efficiency: Some(0.009), ..t2.clone() },
                    TransmissionParams { efficiency: Some(0.011), ..t2.clone() },
                    "efficiency",
                    "at least",
                ),
                (
                    TransmissionParams { stiffness_n_per_m: Some(1.01e10), ..t6.clone() },
                    TransmissionParams { stiffness_n_per_m: Some(0.99e10), ..t6.clone() },
                    "stiffness_n_per_m",
                    "at most",
                ),
                (
                    TransmissionParams { stiffness_n_per_m: Some(0.99e3), ..t6.clone() },
                    TransmissionParams { stiffness_n_per_m: Some(1.01e3), ..t6.clone() },
                    "stiffness_n_per_m",
                    "at least",
                ),
                (
                    TransmissionParams { damping_n_s_per_m: Some(1.01e7), ..t6.clone() },
                    TransmissionParams { damping_n_s_per_m: Some(0.99e7), ..t6.clone() },
                    "damping_n_s_per_m",
                    "at most",
                ),
                (
                    TransmissionParams { viscous_friction_n_s_per_m: Some(1.01e7), ..t6.clone() },
                    TransmissionParams { viscous_friction_n_s_per_m: Some(0.99e7), ..t6.clone() },
                    "viscous_friction_n_s_per_m",
                    "at most",
                ),
                (
                    TransmissionParams { screw_mass_kg: Some(1001.0), ..t6.clone() },
                    TransmissionParams { screw_mass_kg: Some(999.0), ..t6.clone() },
                    "screw_mass_kg",
                    "at most",
                ),
                (
                    TransmissionParams { breakaway_friction_n: Some(1.01e6), ..t6.clone() },
                    TransmissionParams { breakaway_friction_n: Some(0.99e6), ..t6.clone() },
                    "breakaway_friction_n",
                    "at most",
                ),
                (
                    TransmissionParams {
                        coulomb_friction_n: Some(1.01e6),
                        breakaway_friction_n: Some(1e6),
                        ..t6.clone()
                    },
                    TransmissionParams {
                        coulomb_friction_n: Some(0.99e6),
                        breakaway_friction_n: Some(1e6),
                        ..t6.clone()
                    },
                    "coulomb_friction_n",
                    "at most",
                ),
                (
                    TransmissionParams { stribeck_velocity_m_s: Some(0.9e-6), ..t6.clone() },
                    TransmissionParams { stribeck_velocity_m_s: Some(1.1e-6), ..t6.clone() },
                    "stribeck_velocity_m_s",
                    "at least",
                ),
                (
                    TransmissionParams { efficiency_back: Some(0.009), ..t6.clone() },
                    TransmissionParams { efficiency_back: Some(0.011), ..t6.clone() },
                    "efficiency_back",
                    "at least",
                ),
                (
                    TransmissionParams { backlash_m: Some(0.0101), ..t6.clone() },
                    TransmissionParams { backlash_m: Some(0.0099), ..t6.clone() },
                    "backlash_m",
                    "at most",
                ),
                (
                    TransmissionParams { preload_stiffness_n_per_m: Some(1.01e10), ..t6.clone() },
                    TransmissionParams { preload_stiffness_n_per_m: Some(0.99e10), ..t6.clone() },
                    "preload_stiffness_n_per_m",
                    "at most",
                ),
            ],
            |p| check(p, super::TransmissionParams::validate),
        );
    }

    /// The bounds read as the configs write them.
    #[test]
    fn bounds_are_written_in_the_configs_notation() {
        let err = MotorParams { level: 1, rotor_inertia_kg_m2: 1e-300, ..Default::default() }
            .try_into()
            .map(|_: super::MotorParams| ())
            .unwrap_err();
        assert_eq!(err.reason, "must be at least 1e-7");
        let err = TransmissionParams { level: 1, lead_m: 1e300, ..Default::default() }
            .try_into()
            .map(|_: super::TransmissionParams| ())
            .unwrap_err();
        assert_eq!(err.reason, "must be at most 0.1");
    }
}
