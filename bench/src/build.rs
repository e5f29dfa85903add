//! Configuration → bench, in one call: the protocol binding (the reference protocol, or the
//! DBC with the configured mapping), the mechanics, the sensors, the watchdog and the fault
//! scenario, checked against each other, handed to [`TvcBench::new`] whole.

use can_protocol::Database;
use ema_models::ParamError;
use thiserror::Error;
use vehicle_loop::mechanics::{new_mechanics, Mechanics};

use crate::config::{BenchConfig, ConfigError};
use crate::faults::{ActuatorModels, FaultSet};
use crate::mapping::{MappedProtocol, MappingContext, MappingFile};
use crate::protocol::{Protocol, ProtocolError, ReferenceProtocol};
use crate::sensors::{ActuatorSensors, VehicleSensors};
use crate::signals::{
    landing_csv_columns, ALTIMETER_CSV_COLUMNS, CSV_COLUMNS, IMU_CSV_COLUMNS, POWER_CSV_COLUMNS, THERMAL_CSV_COLUMNS,
    VEHICLE_CSV_COLUMNS,
};
use crate::system::{BenchParts, TvcBench};
use crate::watchdog::Watchdog;

/// Why a configuration makes no bench.
#[derive(Debug, Error)]
pub enum BuildError {
    /// A key of the configuration or of its mapping file.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The DBC lacks what the reference protocol needs.
    #[error("{path}: {source}")]
    Protocol {
        /// The DBC file.
        path: String,
        /// Why.
        source: ProtocolError,
    },
    /// More `signals.csv` columns than a log record holds: refused rather than cut short.
    #[error(
        "{config}: the configuration makes {count} signals.csv columns, more than the {max} a log record holds \
         (hil_core::log::MAX_SIGNALS)"
    )]
    TooManySignals {
        /// The configuration's name.
        config: String,
        /// Columns it makes.
        count: usize,
        /// The most a record holds.
        max: usize,
    },
}

/// What the bench is built from besides the configuration.
#[derive(Clone, Copy, Debug)]
pub struct BuildInputs<'a> {
    /// The configuration's name, for errors.
    pub config_name: &'a str,
    /// The DBC the configuration names (or the embedded reference DBC).
    pub database: &'a Database,
    /// Its name, for errors.
    pub dbc_name: &'a str,
    /// Send the loop's health (TVC_LOOP): realtime runs.
    pub send_loop_status: bool,
}

/// The bench `config` describes.
pub fn build_bench(config: &BenchConfig, inputs: BuildInputs) -> Result<TvcBench, BuildError> {
    let c = config;
    let key_error =
        |e: ParamError| ConfigError::Key { file: inputs.config_name.to_string(), key: e.field, reason: e.reason };
    let protocol = build_protocol(c, inputs)?;
    let mut mechanics = new_mechanics(&c.stand, c.vehicle.as_ref(), &c.actuator_params()).map_err(key_error)?;
    mechanics.set_electrical_substeps(c.loop_.electrical_substeps);
    check_step(c, mechanics.as_ref()).map_err(key_error)?;
    let mut sensors = [ActuatorSensors::default(), ActuatorSensors::default()];
    for (k, (slot, a)) in sensors.iter_mut().zip(&c.actuator).enumerate() {
        *slot =
            ActuatorSensors::new(a, c.loop_.period_s).map_err(|e| key_error(e.within(&format!("actuator[{k}]"))))?;
    }
    let cut_points = [c.actuator[0].cut_point, c.actuator[1].cut_point];
    let has_altimeter = c.vehicle.as_ref().is_some_and(|v| v.altimeter.is_some());
    if let Some((i, why)) = FaultSet::check_gnc(&c.fault, c.vehicle.is_some(), has_altimeter) {
        return Err(key_error(ParamError::new(format!("fault[{i}].target"), why)).into());
    }
    let imu_faults = FaultSet::targets_imu(&c.fault);
    let vehicle_sensors = c
        .vehicle
        .as_ref()
        .map(|v| VehicleSensors::new(v, c.loop_.period_s, imu_faults))
        .transpose()
        .map_err(key_error)?;
    let faults = if c.fault.is_empty() {
        None
    } else {
        let names: Vec<String> = c.actuator.iter().map(|a| a.name.clone()).collect();
        let models: Vec<ActuatorModels> = c.actuator.iter().map(|a| ActuatorModels::of(&a.ema_params())).collect();
        if let Some((i, why)) = FaultSet::check_models(&c.fault, &names, &models) {
            return Err(key_error(ParamError::new(format!("fault[{i}].kind"), why)).into());
        }
        Some(FaultSet::new(&c.fault, &names, inputs.database, c.loop_.period_s).map_err(key_error)?)
    };
    let vehicle_columns = if c.vehicle.is_some() { &VEHICLE_CSV_COLUMNS[..] } else { &[][..] };
    // The GNC sensors' columns only when configured: other configurations keep their columns.
    let imu_modelled = c.vehicle.as_ref().is_some_and(|v| v.imu.is_some()) || (c.vehicle.is_some() && imu_faults);
    let imu_columns = if imu_modelled { &IMU_CSV_COLUMNS[..] } else { &[][..] };
    let altimeter_columns = if has_altimeter { &ALTIMETER_CSV_COLUMNS[..] } else { &[][..] };
    // The actuators' losses and winding temperatures when one has a thermal network or
    // inverter losses.
    let thermal = c.actuator.iter().any(|a| a.thermal.is_some() || a.inverter.is_some());
    let thermal_columns = if thermal { &THERMAL_CSV_COLUMNS[..] } else { &[][..] };
    // The DC links and protections when one actuator has either.
    let power = c.actuator.iter().any(|a| a.dc_bus.is_some() || a.protection.is_some());
    let power_columns = if power { &POWER_CSV_COLUMNS[..] } else { &[][..] };
    // The landing's columns when the vehicle has legs or a ground.
    let landing_columns = match c.vehicle.as_ref() {
        Some(v) if v.legs.is_some() || v.ground.is_some() => landing_csv_columns(
            v.legs.as_ref().map_or(0, |l| l.leg.len()),
            v.rcs.as_ref().map_or(0, |r| r.thruster.len()),
        ),
        _ => Vec::new(),
    };
    let signal_columns: Vec<String> = CSV_COLUMNS
        .iter()
        .chain(vehicle_columns)
        .chain(imu_columns)
        .chain(altimeter_columns)
        .chain(thermal_columns)
        .chain(power_columns)
        .map(|s| s.to_string())
        .chain(landing_columns)
        .collect();
    check_signal_count(inputs.config_name, signal_columns.len())?;
    Ok(TvcBench::new(BenchParts {
        protocol,
        mechanics,
        gimbal_limit_deg: c.stand.gimbal_limit_deg,
        hard_stop_deg: c.stand.hard_stop.angle_deg,
        period_s: c.loop_.period_s,
        substeps: c.loop_.substeps,
        cut_points,
        sensors,
        vehicle_sensors,
        watchdog: c.watchdog.as_ref().map(|w| Watchdog::new(w, c.loop_.period_s, cut_points)),
        faults,
        send_loop_status: inputs.send_loop_status,
        signal_columns,
    }))
}

/// `count` signals.csv columns fit a log record ([`hil_core::log::MAX_SIGNALS`]), or the
/// configuration is refused: the runner would otherwise log only the first ones.
pub fn check_signal_count(config: &str, count: usize) -> Result<(), BuildError> {
    let max = hil_core::log::MAX_SIGNALS;
    if count > max {
        return Err(BuildError::TooManySignals { config: config.to_string(), count, max });
    }
    Ok(())
}

/// The protocol binding: the reference protocol's names in the DBC, or the configured mapping.
pub fn build_protocol(c: &BenchConfig, inputs: BuildInputs) -> Result<Box<dyn Protocol>, BuildError> {
    let Some(path) = &c.bus.mapping else {
        let protocol = ReferenceProtocol::new(inputs.database.clone(), c.loop_.period_s, c.bus.max_counter_jump)
            .map_err(|source| BuildError::Protocol { path: inputs.dbc_name.to_string(), source })?;
        return Ok(Box::new(protocol));
    };
    let mapping = MappingFile::from_file(path)?;
    let file = path.display().to_string();
    let ctx = MappingContext {
        period_s: c.loop_.period_s,
        max_counter_jump: c.bus.max_counter_jump,
        has_vehicle: c.vehicle.is_some(),
        torque_constants_n_m_per_a: [
            c.actuator[0].torque_constant_n_m_per_a(),
            c.actuator[1].torque_constant_n_m_per_a(),
        ],
        file: &file,
    };
    Ok(Box::new(MappedProtocol::new(inputs.database.clone(), &mapping, ctx)?))
}

/// The physics step must resolve the stiffest mechanical mode of the chosen models, and the
/// electrical step (the physics step over `loop.electrical_substeps`) their drives.
fn check_step(c: &BenchConfig, mechanics: &dyn Mechanics) -> Result<(), ParamError> {
    let step_s = c.loop_.period_s / f64::from(c.loop_.substeps);
    let n = c.loop_.electrical_substeps;
    let electrical_step_s = step_s / f64::from(n);
    if let Some((max_s, limited_by)) = mechanics.max_electrical_step_s() {
        if electrical_step_s > max_s {
            let needed = (step_s / max_s).ceil();
            let (key, fix) = if n == 1 {
                let substeps = (c.loop_.period_s / max_s).ceil();
                ("loop.substeps", format!("substeps >= {substeps} at period {} s, or loop.electrical_substeps >= {needed} to step the drives alone that finely", c.loop_.period_s))
            } else {
                (
                    "loop.electrical_substeps",
                    format!("electrical_substeps >= {needed} at a physics step of {:.1} us", step_s * 1e6),
                )
            };
            return Err(ParamError::new(
                key,
                format!(
                    "an electrical step of {:.3} us is too large for {limited_by}: the largest step allowed is {:.3} us ({fix})",
                    electrical_step_s * 1e6,
                    max_s * 1e6,
                ),
            ));
        }
    }
    let (max_step_s, limited_by) = mechanics.max_step_s();
    if step_s <= max_step_s {
        return Ok(());
    }
    let needed = (c.loop_.period_s / max_step_s).ceil();
    Err(ParamError::new(
        "loop.substeps",
        format!(
            "a physics step of {:.1} us is too large for {limited_by}: the largest step allowed is {:.1} us \
             (substeps >= {needed} at period {} s)",
            step_s * 1e6,
            max_step_s * 1e6,
            c.loop_.period_s
        ),
    ))
}
