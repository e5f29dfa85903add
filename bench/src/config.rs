//! The bench configuration (TOML). Every table refuses unknown keys, so a typo is
//! an error that names the key rather than a silently ignored setting.
//!
//! Errors name the file, the dotted key and the reason.

use std::path::{Path, PathBuf};

use ema_models::sensor::SensorParams;
use ema_models::{ControllerParams, EmaParams, MotorParams, ParamError, PdeParams, TransmissionParams};
use hil_core::{ClockKind, OverrunPolicy};
use nalgebra::Vector2;
use serde::Deserialize;
use thiserror::Error;
use vehicle_loop::gimbal::{strokes_from_angles, ActuatorGeometry};
use vehicle_loop::params::{non_negative, positive, ActuatorParams, StandParams};
use vehicle_loop::vehicle::VehicleParams;

/// The configuration shipped in the repository and embedded in the binary.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../../configs/callisto.toml");
/// Name shown for the embedded configuration in messages.
pub const DEFAULT_CONFIG_NAME: &str = "<embedded configs/callisto.toml>";

/// A configuration that cannot be used.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Read {
        /// File.
        file: String,
        /// OS error.
        reason: String,
    },
    /// A key has the wrong type, is unknown, missing, or its value is out of range.
    #[error("{file}: key `{key}`: {reason}")]
    Key {
        /// File.
        file: String,
        /// Dotted key path.
        key: String,
        /// Why.
        reason: String,
    },
}

pub use crate::run_limits::{run_cycles, MAX_CYCLES, MAX_DURATION_S, MAX_PERIOD_S, MAX_SYNC_TIMEOUT_S, MIN_PERIOD_S};
pub use crate::standin::MAX_ANGLE_DEG as MAX_STANDIN_ANGLE_DEG;

/// `[loop]`: timing of the fixed-step loop.
#[derive(Clone, Debug, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// Loop period, s. At least 10 µs: a cycle's read–update–write takes a few µs on one core
    /// (docs/performance.md), so a shorter period cannot be kept on any machine; at most 1 s.
    #[garde(range(min = 1e-5, max = 1.0))]
    pub period_s: f64,
    /// Physics substeps per period.
    #[garde(range(min = 1, max = 1000))]
    pub substeps: u32,
    /// Electrical steps per physics substep (the multi-rate split): the drives and the
    /// motors' windings take this many equal steps in each physics substep, the
    /// controllers, transmissions, gimbal and vehicle one (docs/models.md, "Multi-rate
    /// physics"). 1, the default, is a single rate.
    #[serde(default = "one")]
    #[garde(range(min = 1, max = 1000))]
    pub electrical_substeps: u32,
    /// Default clock.
    #[garde(skip)]
    pub clock: ClockKind,
    /// Default run length, s (model time); 0 runs until stopped (Ctrl-C). At most 1e7 s
    /// (about 116 days), and at most 2⁵³ cycles at the period.
    #[garde(range(min = 0.0, max = 1e7))]
    pub duration_s: f64,
    /// Stepped clock: stop when no SYNC arrives for this long, s. At least 1 ms (shorter
    /// trips on the operating system's scheduling noise), at most 1e4 s.
    #[garde(range(min = 1e-3, max = 1e4))]
    pub sync_timeout_s: f64,
    /// Realtime clock: what an overrun does, `"skip"` (drop the missed cycles and count
    /// them), `"halt"` (stop the run) or `"allow N"` (skip up to N, stop at the next).
    #[serde(default, deserialize_with = "overrun_policy")]
    #[schemars(with = "String", regex(pattern = r"^(skip|halt|allow [0-9]+)$"))]
    #[garde(skip)]
    pub overrun_policy: OverrunPolicy,
}

fn one() -> u32 {
    1
}

fn overrun_policy<'de, D: serde::Deserializer<'de>>(d: D) -> Result<OverrunPolicy, D::Error> {
    let text = String::deserialize(d)?;
    text.parse().map_err(serde::de::Error::custom)
}

/// `[realtime]`: how the loop thread runs under the realtime clock. What the process may
/// not do (no privileges) is reported and the loop runs on at normal priority.
#[derive(Clone, Debug, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority 1..=99; 0 runs at normal priority.
    #[garde(range(max = 99))]
    pub priority: u8,
    /// Pin the loop thread to this CPU (below 1024, the kernel's CPU_SETSIZE).
    #[garde(range(max = 1023))]
    pub cpu: Option<usize>,
    /// Lock the process's memory (`mlockall`).
    #[garde(skip)]
    pub lock_memory: bool,
    /// Sleep to this long before each deadline and spin the rest, µs (0: no busy wait);
    /// shorter than the loop period.
    #[garde(skip)]
    pub busy_wait_us: u64,
    /// Stack touched before the loop starts, KiB (at most 4096: 4 MiB).
    #[garde(range(max = 4096))]
    pub prefault_stack_kib: usize,
    /// Keep idle CPUs out of deep sleep states during the run (`/dev/cpu_dma_latency` = 0,
    /// as cyclictest does): costs power, saves the C-state exit on every wake-up.
    #[garde(skip)]
    pub zero_cpu_wakeup_latency: bool,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        RealtimeConfig {
            priority: 80,
            cpu: None,
            lock_memory: true,
            busy_wait_us: 0,
            prefault_stack_kib: 512,
            zero_cpu_wakeup_latency: true,
        }
    }
}

/// `[log]`: what the run directory records.
#[derive(Clone, Debug, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// Write `signals.csv` every this many cycles (1: every cycle).
    #[garde(range(min = 1))]
    pub signal_decimation: u32,
}

impl Default for LogConfig {
    fn default() -> Self {
        LogConfig { signal_decimation: 1 }
    }
}

/// `[bus]`: where frames go.
#[derive(Clone, Debug, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// `loopback` or a SocketCAN interface name (`vcan0`, `can0`).
    #[garde(skip)]
    pub interface: String,
    /// DBC file (relative to the config file); the embedded reference DBC when absent.
    #[serde(default)]
    #[garde(skip)]
    pub dbc: Option<PathBuf>,
    /// A user protocol's mapping (relative to the config file): which simulator signal each
    /// of the DBC's signals carries (see `mapping.rs`). Absent: the DBC must follow the
    /// reference protocol's message and signal names.
    #[serde(default)]
    #[garde(skip)]
    pub mapping: Option<PathBuf>,
    /// Largest accepted forward step of a command's alive counter.
    #[garde(range(min = 1))]
    pub max_counter_jump: u16,
}

/// `[actuator.board_sensors]`: the sensors of an EMA board at a cut point, each a sensor
/// model (delay, bias, seeded noise, range, resolution or ADC bits) in the signal's SI unit.
#[derive(Clone, Debug, Default, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields)]
pub struct BoardSensorsConfig {
    // The sensor records are ema-models' (`SensorParams`), whose own `validate()` (ranges
    // included) `BenchConfig::validate` runs with the key of each: not dived into here.
    /// The resolver: rotor angle, rad (applied before the angle is taken modulo 2π).
    #[serde(default)]
    #[garde(skip)]
    pub resolver: Option<SensorParams>,
    /// Motor speed, rad/s.
    #[serde(default)]
    #[garde(skip)]
    pub speed: Option<SensorParams>,
    /// Each phase current, A (one model per phase, with seeds `seed`, `seed + 1`, `seed + 2`).
    #[serde(default)]
    #[garde(skip)]
    pub phase_current: Option<SensorParams>,
    /// Load (force along the actuator line), N.
    #[serde(default)]
    #[garde(skip)]
    pub load: Option<SensorParams>,
}

/// Where the real hardware meets the simulation, per actuator.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CutPoint {
    /// The flight computer sends TVC angles; the simulator runs the EMA controller.
    #[default]
    FlightComputer,
    /// A real EMA controller board sends the motor torque demand (EMA*_DEMAND) and gets the
    /// resolver, speed, stroke, phase currents and load (EMA*_FEEDBACK, EMA*_PHASES); the
    /// simulator runs the drive, motor and screw.
    EmaController,
    /// A board running its own current loops sends dq voltages (EMA*_VOLTAGE) and gets the
    /// same measurements; the simulator runs the motor (level 2–3) and screw.
    DriveVoltage,
}

/// `[[actuator]]`: one EMA, its attach points and its component models.
#[derive(Clone, Debug, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields)]
pub struct ActuatorConfig {
    /// Name (`EMA1` moves pitch, `EMA2` yaw in the reference geometry).
    #[garde(skip)]
    pub name: String,
    /// Attach point on the structure, stand axes (origin at the gimbal), m. Each coordinate
    /// within ±10 m of the gimbal (a large booster's engine is a few m across). The
    /// actuator's pin-to-pin length at zero deflection must hold its screw: see
    /// `nozzle_attach_m`.
    #[garde(inner(range(min = -10.0, max = 10.0)))]
    pub structure_attach_m: [f64; 3],
    /// Attach point on the nozzle, nozzle axes at zero deflection, m, within ±10 m. The
    /// pin-to-pin length at zero deflection, `|nozzle_attach_m − structure_attach_m|`, must be
    /// at least the travel the gimbal asks of the actuator between its hard stops
    /// (`stand.hard_stop.angle_deg` on both axes) plus the stroke it retracts by: a screw
    /// actuator's closed length is at least its travel (the screw lies inside its body).
    #[garde(inner(range(min = -10.0, max = 10.0)))]
    pub nozzle_attach_m: [f64; 3],
    /// EMA control system.
    #[garde(skip)]
    pub controller: ControllerParams,
    /// Power drive electronics.
    #[garde(skip)]
    pub pde: PdeParams,
    /// Motor.
    #[garde(skip)]
    pub motor: MotorParams,
    /// Roller screw.
    #[garde(skip)]
    pub transmission: TransmissionParams,
    /// The stroke transducer (LVDT) as the telemetry sees it, sampled once per loop period:
    /// delay, bias, seeded noise, range, resolution. Absent: ideal.
    #[serde(default)]
    #[garde(skip)]
    pub stroke_sensor: Option<SensorParams>,
    /// What a board at a cut point measures besides the stroke (resolver, speed, phase
    /// currents, load), sampled once per loop period. Absent: ideal.
    #[serde(default)]
    #[garde(dive)]
    pub board_sensors: Option<BoardSensorsConfig>,
    /// `flight_computer` (default) or `ema_controller`.
    #[serde(default)]
    #[garde(skip)]
    pub cut_point: CutPoint,
    /// The thermal network the motor's losses heat (`[actuator.thermal]` and its
    /// `[[actuator.thermal.node]]`s); the winding node's temperature sets the winding
    /// resistance. Absent: none.
    #[serde(default)]
    #[garde(skip)]
    pub thermal: Option<ema_models::ThermalParams>,
    /// The inverter's device figures (`[actuator.inverter]`) for its conduction and switching
    /// losses (PDE 3–4). Absent: ideal switches.
    #[serde(default)]
    #[garde(skip)]
    pub inverter: Option<ema_models::InverterParams>,
    /// The actuator's own DC link (`[actuator.dc_bus]`, with an optional
    /// `[actuator.dc_bus.chopper]`): supply resistance and current limit, capacitor, brake
    /// chopper (PDE 3–4). Absent: an ideal source at `pde.dc_bus_voltage_v`.
    #[serde(default)]
    #[garde(skip)]
    pub dc_bus: Option<ema_models::DcBusParams>,
    /// The board's trips (over-current, over-/under-voltage, over-temperature) and its
    /// thermal derating of the current limit (`[actuator.protection]`, with an optional
    /// `[actuator.protection.derating]`). Absent: none.
    #[serde(default)]
    #[garde(skip)]
    pub protection: Option<ema_models::ProtectionParams>,
}

impl ActuatorConfig {
    /// The motor's torque constant `1.5·p·ψ_m`, N·m/A (amplitude-invariant dq, i_d = 0), for a
    /// motor with windings (level 2 or 3); None for a level-1 torque source.
    pub fn torque_constant_n_m_per_a(&self) -> Option<f64> {
        self.motor.torque_constant_n_m_per_a()
    }

    /// What the mechanics needs of this actuator: attach points and component models.
    pub fn physics(&self) -> ActuatorParams {
        ActuatorParams {
            structure_attach_m: self.structure_attach_m,
            nozzle_attach_m: self.nozzle_attach_m,
            ema: self.ema_params(),
        }
    }

    /// The component parameters as one record.
    pub fn ema_params(&self) -> EmaParams {
        EmaParams {
            controller: self.controller.clone(),
            pde: self.pde.clone(),
            motor: self.motor.clone(),
            transmission: self.transmission.clone(),
            thermal: self.thermal.clone(),
            inverter: self.inverter,
            dc_bus: self.dc_bus,
            protection: self.protection.clone(),
        }
    }
}

/// What the bench does when the flight computer's commands stop.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SafeAction {
    /// Hold the deflection the gimbal had when the watchdog tripped.
    Hold,
    /// Return to zero deflection.
    Neutral,
    /// Disable the actuators' torque (the engine hangs free).
    ZeroTorque,
}

/// `[watchdog]`: the reaction to a flight computer that stops commanding. Armed by the first
/// valid TVC_CMD; trips when no valid command has come for `command_timeout_s`, applies the
/// safe action and reports it (TVC_STATE `Watchdog`, summary); the next valid command ends it.
#[derive(Clone, Debug, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields)]
pub struct WatchdogConfig {
    /// Longest gap between valid commands, s (model time; at least one period, at most
    /// 100 s).
    #[garde(range(min = 1e-5, max = 100.0))]
    pub command_timeout_s: f64,
    /// `hold`, `neutral` or `zero_torque`.
    #[garde(skip)]
    pub safe_action: SafeAction,
}

/// `[standin]`: the built-in flight-computer stand-in used on the loopback bus.
#[derive(Clone, Debug, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields)]
pub struct StandinConfig {
    /// Time-tagged command steps: `[t_s, pitch_deg, yaw_deg]`, held until the next. Times
    /// are s of model time, from 0 to 1e7 and strictly increasing. Angles are deg, at most
    /// 90 in magnitude (refused beyond: no TVC command is a quarter turn); an angle beyond
    /// `stand.gimbal_limit_deg` is kept and clamped to the limit when commanded, as every
    /// command is, and [`BenchConfig::notes`] says so (`tvc-hil run` prints it at start).
    #[garde(skip)] // per element, which garde cannot say: `check_standin_steps`
    #[schemars(schema_with = "standin_steps_schema")]
    pub steps: Vec<[f64; 3]>,
}

/// The schema of `standin.steps`: each `[t_s, pitch_deg, yaw_deg]` with its own range (as
/// `BenchConfig::check_standin_steps` enforces them).
fn standin_steps_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
    let angle = |axis: &str| {
        schemars::json_schema!({
            "type": "number",
            "description": format!("{axis}, deg"),
            "minimum": -MAX_STANDIN_ANGLE_DEG,
            "maximum": MAX_STANDIN_ANGLE_DEG,
        })
    };
    schemars::json_schema!({
        "type": "array",
        "items": {
            "type": "array",
            "prefixItems": [
                { "type": "number", "description": "Time, s of model time", "minimum": 0.0, "maximum": MAX_DURATION_S },
                angle("Pitch"),
                angle("Yaw"),
            ],
            "items": false,
            "minItems": 3,
            "maxItems": 3,
        },
    })
}

/// The whole configuration.
#[derive(Clone, Debug, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields)]
pub struct BenchConfig {
    /// Loop timing.
    #[serde(rename = "loop")]
    // garde 0.22 parses `rename` but does not apply it: `with_hint` spells the key `loop`.
    #[garde(dive)]
    pub loop_: LoopConfig,
    /// Bus.
    #[garde(dive)]
    pub bus: BusConfig,
    /// Test stand.
    #[garde(skip)]
    pub stand: StandParams,
    /// Actuators (exactly two).
    #[garde(dive)]
    pub actuator: Vec<ActuatorConfig>,
    /// Flight-computer stand-in for the loopback bus.
    #[garde(dive)]
    pub standin: StandinConfig,
    /// Real-time treatment of the loop thread.
    #[serde(default)]
    #[garde(dive)]
    pub realtime: RealtimeConfig,
    /// Run-directory logging.
    #[serde(default)]
    #[garde(dive)]
    pub log: LogConfig,
    /// The vehicle multibody model; absent: the engine on a rigid test stand.
    #[serde(default)]
    #[garde(skip)]
    pub vehicle: Option<VehicleParams>,
    /// The command watchdog; absent: commands are held forever.
    #[serde(default)]
    #[garde(dive)]
    pub watchdog: Option<WatchdogConfig>,
    /// The fault scenario (`[[fault]]`, see `faults.rs`), checked against the DBC at start.
    #[serde(default)]
    #[garde(dive)]
    pub fault: Vec<crate::faults::FaultConfig>,
}

/// A `--scenario` file: only `[[fault]]` tables.
#[derive(Debug, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// The faults to arm, each with its start, length and target.
    #[serde(default)]
    pub fault: Vec<crate::faults::FaultConfig>,
}

/// The fault list of a scenario file's TOML text; `file` names it in errors.
pub fn scenario_from_toml(text: &str, file: &str) -> Result<Vec<crate::faults::FaultConfig>, ConfigError> {
    parse_toml::<ScenarioFile>(text, file).map(|s| s.fault)
}

/// Deserialize TOML text; a syntax error or a bad key names `file`, the dotted key and why.
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, ConfigError> {
    let deserializer = toml::Deserializer::parse(text).map_err(|e| ConfigError::Key {
        file: file.to_string(),
        key: "(syntax)".to_string(),
        reason: one_line(&e.to_string()),
    })?;
    serde_path_to_error::deserialize(deserializer).map_err(|e| {
        let key = e.path().to_string();
        let key = if key.is_empty() || key == "." { "(top level)".to_string() } else { key };
        let inner = e.into_inner();
        // A record checked as it is read (a fidelity level's fields) says which field:
        // `field: reason`. Name it in the key, as every other key error does.
        match inner.message().split_once(": ") {
            Some((field, why)) if is_field_path(field) && key != "(top level)" => {
                ConfigError::Key { file: file.to_string(), key: format!("{key}.{field}"), reason: why.to_string() }
            }
            _ => ConfigError::Key { file: file.to_string(), key, reason: one_line(&inner.to_string()) },
        }
    })
}

/// `name`, `name.inner` or `name[3]`: the field path a parameter error starts with.
fn is_field_path(text: &str) -> bool {
    !text.is_empty()
        && text.chars().next().is_some_and(|c| c.is_ascii_lowercase())
        && text.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || "_.[]".contains(c))
}

impl BenchConfig {
    /// The embedded default.
    pub fn embedded() -> Result<Self, ConfigError> {
        Self::from_toml(DEFAULT_CONFIG_TOML, DEFAULT_CONFIG_NAME)
    }

    /// The actuators as the mechanics takes them.
    pub fn actuator_params(&self) -> Vec<ActuatorParams> {
        self.actuator.iter().map(ActuatorConfig::physics).collect()
    }

    /// Read and check a file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Read { file: file.clone(), reason: e.to_string() })?;
        Self::from_toml_in(&text, &file, path.parent().unwrap_or(Path::new(".")))
    }

    /// Parse and check the TOML text of a file in `dir` (its relative DBC and mapping paths
    /// are taken from there); `file` names it in errors.
    pub fn from_toml_in(text: &str, file: &str, dir: &Path) -> Result<Self, ConfigError> {
        let mut config = Self::from_toml(text, file)?;
        for file in [config.bus.dbc.as_mut(), config.bus.mapping.as_mut()].into_iter().flatten() {
            if file.is_relative() {
                *file = dir.join(&*file);
            }
        }
        Ok(config)
    }

    /// Parse and check TOML text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ConfigError> {
        let config: BenchConfig = parse_toml(text, file)?;
        config.validate().map_err(|e| ConfigError::Key { file: file.to_string(), key: e.field, reason: e.reason })?;
        Ok(config)
    }

    /// Range and consistency checks serde cannot express: first the declared ranges (the
    /// `garde` attributes, which are also the schema's minimum and maximum), then the
    /// checks that refuse NaN and infinities with their reason, and the cross-field ones.
    pub fn validate(&self) -> Result<(), ParamError> {
        ema_models::ranges(self).map_err(with_hint)?;
        let l = &self.loop_;
        positive("loop.period_s", l.period_s)?;
        non_negative("loop.duration_s", l.duration_s)?;
        run_cycles(l.duration_s, l.period_s).map_err(|why| ParamError::new("loop.duration_s", why))?;
        positive("loop.sync_timeout_s", l.sync_timeout_s)?;
        if self.bus.interface.is_empty() {
            return Err(ParamError::new("bus.interface", "must not be empty"));
        }
        let rt = &self.realtime;
        if rt.busy_wait_us as f64 * 1e-6 >= l.period_s {
            return Err(ParamError::new("realtime.busy_wait_us", "must be shorter than the loop period"));
        }
        if rt.prefault_stack_kib.saturating_mul(1024) > hil_core::rt::MAX_PREFAULT_STACK_BYTES {
            return Err(ParamError::new(
                "realtime.prefault_stack_kib",
                format!("at most {} KiB", hil_core::rt::MAX_PREFAULT_STACK_BYTES / 1024),
            ));
        }
        self.stand.validate()?;
        if self.actuator.len() != 2 {
            return Err(ParamError::new(
                "actuator",
                format!("exactly two [[actuator]] tables are needed, found {}", self.actuator.len()),
            ));
        }
        for (i, a) in self.actuator.iter().enumerate() {
            let at = format!("actuator[{i}]");
            let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
            if !finite(&a.structure_attach_m) || !finite(&a.nozzle_attach_m) {
                return Err(ParamError::new(format!("{at}.structure_attach_m"), "attach points must be finite"));
            }
            a.ema_params().validate().map_err(|e| e.within(&at))?;
            if a.cut_point == CutPoint::DriveVoltage && !a.motor.has_windings() {
                return Err(ParamError::new(
                    format!("{at}.cut_point"),
                    "drive_voltage needs a motor with windings (motor.level 2 or 3)",
                ));
            }
            if let Some(sensor) = &a.stroke_sensor {
                sensor.validate().map_err(|e| e.within(&format!("{at}.stroke_sensor")))?;
            }
            if let Some(b) = &a.board_sensors {
                for (name, sensor) in [
                    ("resolver", &b.resolver),
                    ("speed", &b.speed),
                    ("phase_current", &b.phase_current),
                    ("load", &b.load),
                ] {
                    if let Some(s) = sensor {
                        s.validate().map_err(|e| e.within(&format!("{at}.board_sensors.{name}")))?;
                    }
                }
            }
        }
        self.check_actuator_lengths()?;
        if let Some(v) = &self.vehicle {
            v.validate()?;
        }
        if let Some(w) = &self.watchdog {
            positive("watchdog.command_timeout_s", w.command_timeout_s)?;
            if w.command_timeout_s < l.period_s {
                return Err(ParamError::new(
                    "watchdog.command_timeout_s",
                    format!("must be at least one loop period ({} s)", l.period_s),
                ));
            }
        }
        self.check_standin_steps()
    }

    /// Each actuator's pin-to-pin length at zero deflection must hold the screw that moves
    /// the gimbal between its hard stops: a screw actuator's closed length is at least its
    /// travel (the screw retracts into the body), so the neutral length `L0` must be at least
    /// the travel `s_max − s_min` plus the retraction `−s_min`, the strokes taken over the
    /// hard stops' box (both axes ±`stand.hard_stop.angle_deg`).
    fn check_actuator_lengths(&self) -> Result<(), ParamError> {
        let geometry = [0, 1]
            .map(|k| ActuatorGeometry::new(self.actuator[k].structure_attach_m, self.actuator[k].nozzle_attach_m));
        // Beyond a quarter turn the stop is no gimbal's (the stand's own check bounds it).
        let stop = self.stand.hard_stop.angle_deg.min(90.0).to_radians();
        const N: i32 = 8;
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for i in -N..=N {
            for j in -N..=N {
                let q = Vector2::new(stop * f64::from(i) / f64::from(N), stop * f64::from(j) / f64::from(N));
                let s = strokes_from_angles(&geometry, q);
                for k in 0..2 {
                    lo[k] = lo[k].min(s[k]);
                    hi[k] = hi[k].max(s[k]);
                }
            }
        }
        for (k, g) in geometry.iter().enumerate() {
            let length = g.neutral_length_m;
            let needed = (hi[k] - lo[k]) - lo[k];
            if !(length.is_finite() && needed.is_finite() && length >= needed) {
                return Err(ParamError::new(
                    format!("actuator[{k}].nozzle_attach_m"),
                    format!(
                        "the actuator is {length:.4} m long at zero deflection (|nozzle_attach_m - \
                         structure_attach_m|), too short for its screw: moving the gimbal between its hard \
                         stops (±{} deg) takes a stroke of {:.4}..{:.4} m, and a screw actuator's closed \
                         length is at least its travel, so it must be at least {needed:.4} m long",
                        self.stand.hard_stop.angle_deg, lo[k], hi[k]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Stand-in steps: see [`crate::standin::check_steps`].
    fn check_standin_steps(&self) -> Result<(), ParamError> {
        crate::standin::check_steps(&self.standin.steps, MAX_DURATION_S, self.stand.gimbal_limit_deg)
    }

    /// What a valid configuration does that its author may not expect, one sentence each,
    /// for the user to see at start (`tvc-hil run` prints them): today, stand-in steps
    /// beyond the gimbal limit, which are clamped to it.
    pub fn notes(&self) -> Vec<String> {
        let limit = self.stand.gimbal_limit_deg;
        let beyond = crate::standin::steps_beyond(&self.standin.steps, limit);
        let keys: Vec<String> = beyond.iter().map(|i| format!("standin.steps[{i}]")).collect();
        (!keys.is_empty())
            .then(|| {
                format!(
                    "{} command(s) beyond the gimbal limit (stand.gimbal_limit_deg = {limit} deg): {}; clamped to \
                     ±{limit} deg when commanded",
                    keys.len(),
                    keys.join(", ")
                )
            })
            .into_iter()
            .collect()
    }
}

/// A declared range broken: the key as the file spells it (garde names the Rust field,
/// `loop_`), the reason, and why the bound is there where it is not obvious.
fn with_hint(e: ParamError) -> ParamError {
    let field = match e.field.strip_prefix("loop_.") {
        Some(rest) => format!("loop.{rest}"),
        None => e.field,
    };
    let hint = match field.as_str() {
        "loop.period_s" if e.reason.contains("at least") => {
            " s: a cycle's read-update-write on one core takes a few µs (docs/performance.md), \
             so a shorter period cannot be kept on any machine"
        }
        "loop.period_s" => " s, the longest period this bench supports",
        "realtime.priority" => " (0..=99; 0: normal priority)",
        "realtime.cpu" => " (the kernel's CPU_SETSIZE is 1024)",
        "realtime.prefault_stack_kib" => " KiB (4 MiB)",
        "loop.duration_s" => " s of model time",
        _ => "",
    };
    ParamError::new(field, format!("{}{hint}", e.reason))
}

/// toml's messages span several lines (with a source excerpt); keep them readable in one.
pub(crate) fn one_line(message: &str) -> String {
    message.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_default_loads() {
        let c = BenchConfig::embedded().unwrap();
        assert_eq!(c.actuator.len(), 2);
        assert_eq!(c.bus.interface, "loopback");
    }

    fn error_for(edit: impl Fn(&str) -> String) -> String {
        let text = edit(DEFAULT_CONFIG_TOML);
        BenchConfig::from_toml(&text, "bench.toml").unwrap_err().to_string()
    }

    #[test]
    fn a_wrong_type_names_file_key_and_reason() {
        let msg = error_for(|t| t.replacen("period_s = 0.001", "period_s = \"fast\"", 1));
        assert!(msg.contains("bench.toml") && msg.contains("loop.period_s") && msg.contains("invalid type"), "{msg}");
    }

    #[test]
    fn an_unknown_key_is_an_error() {
        let msg = error_for(|t| t.replacen("substeps = 10", "substeps = 10\nsubstepz = 3", 1));
        assert!(msg.contains("substepz") && msg.contains("unknown field"), "{msg}");
    }

    #[test]
    fn an_out_of_range_value_names_its_key() {
        let msg = error_for(|t| t.replacen("rotor_inertia_kg_m2 = 1.5e-4", "rotor_inertia_kg_m2 = -1.0", 1));
        assert!(msg.contains("actuator[0].motor.rotor_inertia_kg_m2"), "{msg}");
    }

    #[test]
    fn the_overrun_policy_and_realtime_table_are_read_and_checked() {
        let c = BenchConfig::embedded().unwrap();
        assert_eq!(c.loop_.overrun_policy, OverrunPolicy::Skip);
        assert_eq!(c.realtime, RealtimeConfig::default());
        let text = DEFAULT_CONFIG_TOML.replacen("overrun_policy = \"skip\"", "overrun_policy = \"allow 5\"", 1);
        let c = BenchConfig::from_toml(&text, "x.toml").unwrap();
        assert_eq!(c.loop_.overrun_policy, OverrunPolicy::Allow(5));
        let msg = error_for(|t| t.replacen("overrun_policy = \"skip\"", "overrun_policy = \"sometimes\"", 1));
        assert!(msg.contains("loop.overrun_policy") && msg.contains("\"skip\", \"halt\" or \"allow N\""), "{msg}");
        let msg = error_for(|t| t.replacen("priority = 80 ", "priority = 120 ", 1));
        assert!(msg.contains("realtime.priority") && msg.contains("0..=99"), "{msg}");
        let msg = error_for(|t| t.replacen("busy_wait_us = 0 ", "busy_wait_us = 1000 ", 1));
        assert!(msg.contains("realtime.busy_wait_us"), "{msg}");
        let msg = error_for(|t| t.replacen("signal_decimation = 1 ", "signal_decimation = 0 ", 1));
        assert!(msg.contains("log.signal_decimation"), "{msg}");
    }

    /// A stroke sensor table in the first actuator: read, and its bad values named by key.
    #[test]
    fn a_stroke_sensor_is_read_and_checked() {
        let with_sensor = |body: &str| {
            let second = DEFAULT_CONFIG_TOML.match_indices("[[actuator]]").nth(1).unwrap().0;
            let (head, tail) = DEFAULT_CONFIG_TOML.split_at(second);
            format!("{head}[actuator.stroke_sensor]\n{body}\n\n{tail}")
        };
        let c = BenchConfig::from_toml(&with_sensor("noise_std = 1e-5\nresolution = 1e-5"), "x.toml").unwrap();
        let sensor = c.actuator[0].stroke_sensor.as_ref().unwrap();
        assert_eq!((sensor.noise_std, sensor.resolution), (Some(1e-5), Some(1e-5)));
        assert!(c.actuator[1].stroke_sensor.is_none());
        let msg = BenchConfig::from_toml(&with_sensor("resolution = -1.0"), "x.toml").unwrap_err().to_string();
        assert!(msg.contains("actuator[0].stroke_sensor.resolution"), "{msg}");
        let msg = BenchConfig::from_toml(&with_sensor("noise = 1.0"), "x.toml").unwrap_err().to_string();
        assert!(msg.contains("noise") && msg.contains("unknown field"), "{msg}");
    }

    #[test]
    fn board_sensors_are_read_and_checked() {
        let with = |table: &str, body: &str| {
            let second = DEFAULT_CONFIG_TOML.match_indices("[[actuator]]").nth(1).unwrap().0;
            let (head, tail) = DEFAULT_CONFIG_TOML.split_at(second);
            format!("{head}[actuator.board_sensors.{table}]\n{body}\n\n{tail}")
        };
        let c = BenchConfig::from_toml(&with("resolver", "resolution = 1e-3"), "x.toml").unwrap();
        let b = c.actuator[0].board_sensors.as_ref().unwrap();
        assert_eq!(b.resolver.as_ref().unwrap().resolution, Some(1e-3));
        assert!(b.speed.is_none() && c.actuator[1].board_sensors.is_none());
        let msg = BenchConfig::from_toml(&with("load", "adc_bits = 12"), "x.toml").unwrap_err().to_string();
        assert!(msg.contains("actuator[0].board_sensors.load.adc_bits") && msg.contains("range"), "{msg}");
        let msg = BenchConfig::from_toml(&with("torque", "bias = 1.0"), "x.toml").unwrap_err().to_string();
        assert!(msg.contains("torque") && msg.contains("unknown field"), "{msg}");
    }

    /// The drive_voltage cut point needs windings: refused with a torque-source motor.
    #[test]
    fn drive_voltage_needs_a_dq_motor() {
        let text = DEFAULT_CONFIG_TOML.replacen("name = \"EMA1\"", "name = \"EMA1\"\ncut_point = \"drive_voltage\"", 1);
        let msg = BenchConfig::from_toml(&text, "x.toml").unwrap_err().to_string();
        assert!(msg.contains("actuator[0].cut_point") && msg.contains("motor.level 2 or 3"), "{msg}");
        let text =
            DEFAULT_CONFIG_TOML.replacen("name = \"EMA1\"", "name = \"EMA1\"\ncut_point = \"ema_controller\"", 1);
        let c = BenchConfig::from_toml(&text, "x.toml").unwrap();
        assert_eq!(c.actuator[0].cut_point, CutPoint::EmaController);
        assert_eq!(c.actuator[1].cut_point, CutPoint::FlightComputer);
    }

    /// A field a fidelity level needs, missing, and a level that does not exist: the key is
    /// the field's own, as for every other key error.
    #[test]
    fn a_level_field_missing_and_an_unknown_level_name_the_field() {
        let pwm = include_str!("../../configs/callisto-pwm.toml");
        let text = pwm.replacen("carrier_frequency_hz = 20000.0", "", 1);
        let msg = BenchConfig::from_toml(&text, "pwm.toml").unwrap_err().to_string();
        assert_eq!(msg, "pwm.toml: key `actuator[0].pde.carrier_frequency_hz`: is required by level 4");
        let msg = error_for(|t| t.replacen("level = 1", "level = 7", 1));
        assert!(msg.contains("key `actuator[0].") && msg.contains(".level`: level 7 is not available"), "{msg}");
    }

    fn loads(edit: impl Fn(&str) -> String) -> BenchConfig {
        let text = edit(DEFAULT_CONFIG_TOML);
        BenchConfig::from_toml(&text, "bench.toml").unwrap_or_else(|e| panic!("{e}"))
    }

    /// The default with `from` replaced by `to`, once.
    fn edit(from: &'static str, to: String) -> impl Fn(&str) -> String {
        move |t: &str| t.replacen(from, &to, 1)
    }

    fn refused(edit: impl Fn(&str) -> String, key: &str, bound: &str) {
        let msg = error_for(edit);
        assert!(msg.contains(&format!("key `{key}`")) && msg.contains(bound), "{msg}");
    }

    /// Issue 19: a period no loop can keep (a typo, 1e-300 for 1e-3) is refused with the
    /// smallest allowed and why; the bounds themselves load.
    #[test]
    fn the_period_is_bounded_on_both_sides() {
        let period = |v: &str| edit("period_s = 0.001 ", format!("period_s = {v} "));
        refused(period("1e-300"), "loop.period_s", "at least");
        refused(period("0.0000099"), "loop.period_s", "at least");
        assert!(error_for(period("1e-300")).contains("performance.md"));
        assert_eq!(loads(period("0.00001")).loop_.period_s, MIN_PERIOD_S);
        assert_eq!(loads(period("1.0")).loop_.period_s, MAX_PERIOD_S);
        refused(period("1.001"), "loop.period_s", "at most");
        refused(period("nan"), "loop.period_s", "positive");
    }

    #[test]
    fn the_duration_and_the_cycles_it_makes_are_bounded() {
        let duration = |v: &str| edit("duration_s = 3.5 ", format!("duration_s = {v} "));
        assert_eq!(loads(duration("1e7")).loop_.duration_s, MAX_DURATION_S);
        assert_eq!(loads(duration("0.0")).loop_.duration_s, 0.0);
        refused(duration("1.0001e7"), "loop.duration_s", "at most");
        refused(duration("-1.0"), "loop.duration_s", "at least");
        assert_eq!(run_cycles(3.5, 1e-3), Ok(Some(3500)));
        assert_eq!(run_cycles(0.0, 1e-3), Ok(None));
        assert_eq!(run_cycles(1e-9, 1e-3), Ok(Some(1)));
        // Not reachable through the ranges today (1e7 s at 10 µs is 1e12 cycles), but the
        // counters are checked in their own right.
        let why = run_cycles(1e7, 1e-12).unwrap_err();
        assert!(why.contains("counters"), "{why}");
        assert!(run_cycles(1e300, 1e-3).unwrap_err().contains("longest run"));
        assert!(run_cycles(f64::NAN, 1e-3).is_err());
    }

    #[test]
    fn the_sync_timeout_the_stack_and_the_cpu_are_bounded() {
        let sync = |v: &str| edit("sync_timeout_s = 10.0 ", format!("sync_timeout_s = {v} "));
        refused(sync("1e5"), "loop.sync_timeout_s", "at most");
        refused(sync("1e-4"), "loop.sync_timeout_s", "at least");
        assert_eq!(loads(sync("1e4")).loop_.sync_timeout_s, MAX_SYNC_TIMEOUT_S);
        let stack = |v: &str| edit("prefault_stack_kib = 512 ", format!("prefault_stack_kib = {v} "));
        assert_eq!(loads(stack("4096")).realtime.prefault_stack_kib * 1024, hil_core::rt::MAX_PREFAULT_STACK_BYTES);
        refused(stack("4097"), "realtime.prefault_stack_kib", "at most");
        refused(stack("9223372036854775807"), "realtime.prefault_stack_kib", "at most");
        let cpu = |v: &str| edit("# cpu = 1 ", format!("cpu = {v} "));
        assert_eq!(loads(cpu("1023")).realtime.cpu, Some(1023));
        refused(cpu("1024"), "realtime.cpu", "at most");
        refused(edit("max_counter_jump = 2 ", "max_counter_jump = 0 ".into()), "bus.max_counter_jump", "at least");
        refused(edit("substeps = 10 ", "substeps = 1001 ".into()), "loop.substeps", "at most");
        refused(edit("substeps = 10 ", "substeps = 0 ".into()), "loop.substeps", "at least");
    }

    /// Issue 19: attach points far away, and an actuator too short for the stroke the gimbal
    /// asks of it, are refused with the numbers.
    #[test]
    fn attach_points_are_bounded_and_the_actuator_must_hold_its_screw() {
        let attach = |v: &str| edit("structure_attach_m = [-0.35, 0.0, 0.45]", v.to_string());
        refused(attach("structure_attach_m = [-1e6, 0.0, 0.45]"), "actuator[0].structure_attach_m[0]", "at least");
        refused(attach("structure_attach_m = [-10.01, 0.0, 0.45]"), "actuator[0].structure_attach_m[0]", "at least");
        let c = loads(attach("structure_attach_m = [-9.99, 0.0, 0.45]"));
        assert_eq!(c.actuator[0].structure_attach_m[0], -9.99);
        let nozzle = edit("nozzle_attach_m = [0.25, -0.45, 0.0]", "nozzle_attach_m = [0.25, -0.45, 10.5]".into());
        refused(nozzle, "actuator[1].nozzle_attach_m[2]", "at most");
        // 0.1 m pin to pin at a 0.45 m lever: ±7° of stops ask ±55 mm of it.
        let short = attach("structure_attach_m = [0.15, 0.0, 0.45]");
        let msg = error_for(short);
        assert!(msg.contains("key `actuator[0].nozzle_attach_m`") && msg.contains("0.1000 m long"), "{msg}");
        assert!(msg.contains("-0.0489..0.0578 m") && msg.contains("must be at least 0.1556 m"), "{msg}");
        // 0.2 m holds it.
        loads(attach("structure_attach_m = [0.05, 0.0, 0.45]"));
    }

    /// Issue 19: stand-in steps: times from 0 and increasing, absurd angles refused, angles
    /// beyond the gimbal limit kept (they are clamped when commanded) and noted.
    #[test]
    fn standin_steps_are_checked_and_clamped_steps_noted() {
        let step = |v: &str| edit("[1.7, -2.5, -1.0],", v.to_string());
        refused(step("[1.7, -1e6, -1.0],"), "standin.steps[3]", "at most 90");
        refused(step("[1.7, -2.5, 90.5],"), "standin.steps[3]", "at most 90");
        refused(step("[0.9, -2.5, -1.0],"), "standin.steps[3]", "after the previous");
        refused(step("[1.0, -2.5, -1.0],"), "standin.steps[3]", "after the previous");
        refused(edit("[0.0, 0.0, 0.0],", "[-0.1, 0.0, 0.0],".into()), "standin.steps[0]", "0..=");
        assert!(BenchConfig::embedded().unwrap().notes().is_empty());
        let c = loads(step("[1.7, -90.0, -1.0],"));
        assert_eq!(c.standin.steps[3][1], -90.0);
        let notes = c.notes();
        assert!(notes.len() == 1 && notes[0].contains("standin.steps[3]") && notes[0].contains("clamped"), "{notes:?}");
    }

    #[test]
    fn a_fault_out_of_its_range_is_refused_at_load() {
        let fault = |body: &'static str| {
            move |t: &str| format!("{t}\n[[fault]]\nname = \"f\"\nkind = \"friction\"\ntarget = \"EMA1\"\n{body}\n")
        };
        loads(fault("at_s = 1.0\nvalue = 1e7"));
        refused(fault("at_s = 1.0\nvalue = 1.1e7"), "fault[0].value", "at most");
        refused(fault("at_s = 1.1e7\nvalue = 10.0"), "fault[0].at_s", "at most");
        refused(fault("at_s = -1.0"), "fault[0].at_s", "at least");
    }

    #[test]
    fn a_syntax_error_is_reported() {
        let msg = error_for(|t| format!("{t}\n[[[oops"));
        assert!(msg.contains("bench.toml"), "{msg}");
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
            let _ = BenchConfig::from_toml(&text, "x.toml");
        }

        #[test]
        fn mutated_default_never_panics(pos in 0usize..4000, byte in 0u8..128) {
            let mut bytes = DEFAULT_CONFIG_TOML.as_bytes().to_vec();
            let at = pos % bytes.len();
            bytes[at] = byte;
            if let Ok(text) = String::from_utf8(bytes) {
                let _ = BenchConfig::from_toml(&text, "x.toml");
            }
        }
    }
}
