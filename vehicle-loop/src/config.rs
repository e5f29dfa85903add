//! The bench configuration (TOML). Every table refuses unknown keys, so a typo is
//! an error that names the key rather than a silently ignored setting.
//!
//! Errors name the file, the dotted key and the reason.

use std::path::{Path, PathBuf};

use ema_models::sensor::SensorParams;
use ema_models::{ControllerParams, EmaParams, MotorParams, ParamError, PdeParams, TransmissionParams};
use hil_core::OverrunPolicy;
use serde::Deserialize;
use thiserror::Error;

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

/// Which clock paces the loop.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    /// Absolute deadlines on the monotonic clock.
    Realtime,
    /// One period per SYNC frame.
    Stepped,
}

/// `[loop]`: timing of the fixed-step loop.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// Loop period, s.
    pub period_s: f64,
    /// Physics substeps per period.
    pub substeps: u32,
    /// Default clock.
    pub clock: ClockKind,
    /// Default run length, s (model time).
    pub duration_s: f64,
    /// Stepped clock: stop when no SYNC arrives for this long, s.
    pub sync_timeout_s: f64,
    /// Realtime clock: what an overrun does, `"skip"` (drop the missed cycles and count
    /// them), `"halt"` (stop the run) or `"allow N"` (skip up to N, stop at the next).
    #[serde(default, deserialize_with = "overrun_policy")]
    pub overrun_policy: OverrunPolicy,
}

fn overrun_policy<'de, D: serde::Deserializer<'de>>(d: D) -> Result<OverrunPolicy, D::Error> {
    let text = String::deserialize(d)?;
    text.parse().map_err(serde::de::Error::custom)
}

/// `[realtime]`: how the loop thread runs under the realtime clock. What the process may
/// not do (no privileges) is reported and the loop runs on at normal priority.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority 1..=99; 0 runs at normal priority.
    pub priority: u8,
    /// Pin the loop thread to this CPU.
    pub cpu: Option<usize>,
    /// Lock the process's memory (`mlockall`).
    pub lock_memory: bool,
    /// Sleep to this long before each deadline and spin the rest, µs (0: no busy wait).
    pub busy_wait_us: u64,
    /// Stack touched before the loop starts, KiB.
    pub prefault_stack_kib: usize,
    /// Keep idle CPUs out of deep sleep states during the run (`/dev/cpu_dma_latency` = 0,
    /// as cyclictest does): costs power, saves the C-state exit on every wake-up.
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
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// Write `signals.csv` every this many cycles (1: every cycle).
    pub signal_decimation: u32,
}

impl Default for LogConfig {
    fn default() -> Self {
        LogConfig { signal_decimation: 1 }
    }
}

/// `[bus]`: where frames go.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// `loopback` or a SocketCAN interface name (`vcan0`, `can0`).
    pub interface: String,
    /// DBC file (relative to the config file); the embedded reference DBC when absent.
    #[serde(default)]
    pub dbc: Option<PathBuf>,
    /// A user protocol's mapping (relative to the config file): which simulator signal each
    /// of the DBC's signals carries (see `mapping.rs`). Absent: the DBC must follow the
    /// reference protocol's message and signal names.
    #[serde(default)]
    pub mapping: Option<PathBuf>,
    /// Largest accepted forward step of a command's alive counter.
    pub max_counter_jump: u16,
}

/// `[actuator.board_sensors]`: the sensors of an EMA board at a cut point, each a sensor
/// model (delay, bias, seeded noise, range, resolution or ADC bits) in the signal's SI unit.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoardSensorsConfig {
    /// The resolver: rotor angle, rad (applied before the angle is taken modulo 2π).
    #[serde(default)]
    pub resolver: Option<SensorParams>,
    /// Motor speed, rad/s.
    #[serde(default)]
    pub speed: Option<SensorParams>,
    /// Each phase current, A (one model per phase, with seeds `seed`, `seed + 1`, `seed + 2`).
    #[serde(default)]
    pub phase_current: Option<SensorParams>,
    /// Load (force along the actuator line), N.
    #[serde(default)]
    pub load: Option<SensorParams>,
}

/// `[stand.nozzle]`: the gimballed engine's moving part.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NozzleConfig {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass aft of the gimbal point along the engine axis, m.
    pub com_offset_m: f64,
    /// Principal moments of inertia about the gimbal point (axial, pitch, yaw), kg·m².
    pub inertia_about_gimbal_kg_m2: [f64; 3],
}

/// `[stand]`: the engine on its test stand.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StandConfig {
    /// Gravity in stand axes (x along the engine axis, aft), m/s².
    pub gravity_m_s2: [f64; 3],
    /// Gimbal range: commands are clamped to ±this, deg.
    pub gimbal_limit_deg: f64,
    /// The nozzle.
    pub nozzle: NozzleConfig,
    /// The gimbal's hard stops.
    pub hard_stop: HardStopConfig,
}

/// `[stand.hard_stop]`: the engine bay's mechanical stops on each gimbal axis, one-sided
/// spring-dampers that push back beyond the stop angle and never pull (like Modelica's
/// ElastoGap).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HardStopConfig {
    /// Stop angle on each side of each axis, deg.
    pub angle_deg: f64,
    /// Contact stiffness, N·m/rad.
    pub stiffness_n_m_per_rad: f64,
    /// Contact damping, N·m·s/rad.
    pub damping_n_m_s_per_rad: f64,
}

/// Where the real hardware meets the simulation, per actuator.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, serde::Serialize)]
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
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ActuatorConfig {
    /// Name (`EMA1` moves pitch, `EMA2` yaw in the reference geometry).
    pub name: String,
    /// Attach point on the structure, stand axes (origin at the gimbal), m.
    pub structure_attach_m: [f64; 3],
    /// Attach point on the nozzle, nozzle axes at zero deflection, m.
    pub nozzle_attach_m: [f64; 3],
    /// EMA control system.
    pub controller: ControllerParams,
    /// Power drive electronics.
    pub pde: PdeParams,
    /// Motor.
    pub motor: MotorParams,
    /// Roller screw.
    pub transmission: TransmissionParams,
    /// The stroke transducer (LVDT) as the telemetry sees it, sampled once per loop period:
    /// delay, bias, seeded noise, range, resolution. Absent: ideal.
    #[serde(default)]
    pub stroke_sensor: Option<SensorParams>,
    /// What a board at a cut point measures besides the stroke (resolver, speed, phase
    /// currents, load), sampled once per loop period. Absent: ideal.
    #[serde(default)]
    pub board_sensors: Option<BoardSensorsConfig>,
    /// `flight_computer` (default) or `ema_controller`.
    #[serde(default)]
    pub cut_point: CutPoint,
}

impl ActuatorConfig {
    /// The motor's torque constant `1.5·p·ψ_m`, N·m/A (amplitude-invariant dq, i_d = 0), for a
    /// motor with windings (level 2 or 3); None for a level-1 torque source.
    pub fn torque_constant_n_m_per_a(&self) -> Option<f64> {
        self.motor.torque_constant_n_m_per_a()
    }

    /// The component parameters as one record.
    pub fn ema_params(&self) -> EmaParams {
        EmaParams {
            controller: self.controller.clone(),
            pde: self.pde.clone(),
            motor: self.motor.clone(),
            transmission: self.transmission.clone(),
        }
    }
}

/// What the bench does when the flight computer's commands stop.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize)]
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
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WatchdogConfig {
    /// Longest gap between valid commands, s (model time; at least one period).
    pub command_timeout_s: f64,
    /// `hold`, `neutral` or `zero_torque`.
    pub safe_action: SafeAction,
}

/// `[vehicle] mode`: what holds the vehicle.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleMode {
    /// Clamped to a test stand at its initial attitude: the stand's reaction is reported.
    Stand,
    /// Free 6-DOF flight.
    Flight,
}

/// `[vehicle.dry]`: the vehicle without propellant and without the gimballed engine.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DryConfig {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass, structure axes (origin at the gimbal, x aft), m.
    pub com_m: [f64; 3],
    /// Principal inertias about the centre of mass along the structure axes, kg·m².
    pub inertia_kg_m2: [f64; 3],
}

/// `[vehicle.propulsion]`: thrust and mass flow.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PropulsionConfig {
    /// Thrust profile `[t_s, thrust_n]`, linear between points, held after the last.
    pub thrust_n: Vec<[f64; 2]>,
    /// Specific impulse, s: mass flow = thrust / (isp_s · g0). 0: no depletion.
    pub isp_s: f64,
    /// Nozzle exit aft of the gimbal along the engine axis, m (where jet damping acts).
    pub nozzle_exit_m: f64,
    /// Share of the mass flow drawn from each `[[vehicle.tank]]`, in order; sums to 1.
    #[serde(default)]
    pub tank_flow_share: Vec<f64>,
}

/// `[vehicle.slosh_suppression]`: the paper's switch for near-zero non-gravitational
/// acceleration, where the pendulum analogy is not valid: a critically damped spring at
/// each hinge brings the pendulum back to neutral.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SuppressionConfig {
    /// Whether the switch acts.
    pub enabled: bool,
    /// Below this non-gravitational acceleration the slosh is suppressed, m/s².
    pub acceleration_threshold_m_s2: f64,
    /// A pendulum at rest at any angle is back within 1% of it after this long, s.
    pub settle_time_s: f64,
}

impl Default for SuppressionConfig {
    fn default() -> Self {
        SuppressionConfig { enabled: true, acceleration_threshold_m_s2: 0.5, settle_time_s: 1.0 }
    }
}

impl SuppressionConfig {
    /// Natural frequency of the critically damped return: θ(t) = θ0·(1 + ωt)·e^(−ωt) falls
    /// to 1% at ωt = 6.64; designed for 0.8 × the settle time to leave room for the
    /// vehicle's coupling (which raises the damping ratio a little above 1).
    pub fn omega_rad_s(&self) -> f64 {
        6.64 / (0.8 * self.settle_time_s)
    }
}

/// `[vehicle]`: the vehicle multibody model (replaces the rigid stand when present).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// `stand` (clamped) or `flight` (free).
    pub mode: VehicleMode,
    /// Gravity magnitude along world −x, m/s².
    #[serde(default = "standard_gravity")]
    pub gravity_m_s2: f64,
    /// Initial attitude, body to world, as roll, pitch, yaw (z-y-x), deg.
    #[serde(default)]
    pub initial_attitude_deg: [f64; 3],
    /// Initial body rate, body axes, deg/s (flight).
    #[serde(default)]
    pub initial_rate_deg_s: [f64; 3],
    /// Initial position of the gimbal point, world axes, m.
    #[serde(default)]
    pub initial_position_m: [f64; 3],
    /// Initial velocity of the gimbal point, world axes, m/s (flight).
    #[serde(default)]
    pub initial_velocity_m_s: [f64; 3],
    /// IMU position, structure axes, m.
    pub imu_position_m: [f64; 3],
    /// The dry vehicle.
    pub dry: DryConfig,
    /// Thrust and mass flow.
    pub propulsion: PropulsionConfig,
    /// Propellant tanks (at most three).
    #[serde(default)]
    pub tank: Vec<crate::slosh::TankConfig>,
    /// Slosh suppression at near-zero acceleration.
    #[serde(default)]
    pub slosh_suppression: SuppressionConfig,
    /// Aerodynamic coefficient tables; absent: no aerodynamics.
    #[serde(default)]
    pub aero: Option<crate::aero::AeroConfig>,
}

fn standard_gravity() -> f64 {
    9.80665
}

impl VehicleConfig {
    /// Range and consistency checks.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("vehicle.dry.mass_kg", self.dry.mass_kg)?;
        for (i, v) in self.dry.inertia_kg_m2.iter().enumerate() {
            positive(&format!("vehicle.dry.inertia_kg_m2[{i}]"), *v)?;
        }
        let finite3 = |key: &str, v: &[f64; 3]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(ParamError::new(key, "must be finite"))
            }
        };
        finite3("vehicle.dry.com_m", &self.dry.com_m)?;
        finite3("vehicle.imu_position_m", &self.imu_position_m)?;
        finite3("vehicle.initial_attitude_deg", &self.initial_attitude_deg)?;
        finite3("vehicle.initial_rate_deg_s", &self.initial_rate_deg_s)?;
        finite3("vehicle.initial_position_m", &self.initial_position_m)?;
        finite3("vehicle.initial_velocity_m_s", &self.initial_velocity_m_s)?;
        non_negative("vehicle.gravity_m_s2", self.gravity_m_s2)?;
        let p = &self.propulsion;
        non_negative("vehicle.propulsion.isp_s", p.isp_s)?;
        non_negative("vehicle.propulsion.nozzle_exit_m", p.nozzle_exit_m)?;
        if p.thrust_n.is_empty() {
            return Err(ParamError::new("vehicle.propulsion.thrust_n", "needs at least one [t_s, thrust_n] point"));
        }
        for (i, point) in p.thrust_n.iter().enumerate() {
            if !(point[0].is_finite() && point[1].is_finite() && point[1] >= 0.0) {
                return Err(ParamError::new(
                    format!("vehicle.propulsion.thrust_n[{i}]"),
                    "must be [t_s, thrust_n] with finite t and thrust >= 0",
                ));
            }
            if i > 0 && point[0] <= p.thrust_n[i - 1][0] {
                return Err(ParamError::new(
                    format!("vehicle.propulsion.thrust_n[{i}]"),
                    "times must increase strictly",
                ));
            }
        }
        if self.tank.len() > crate::vehicle::MAX_TANKS {
            return Err(ParamError::new(
                "vehicle.tank",
                format!("at most {} tanks, found {}", crate::vehicle::MAX_TANKS, self.tank.len()),
            ));
        }
        if p.tank_flow_share.len() != self.tank.len() {
            return Err(ParamError::new(
                "vehicle.propulsion.tank_flow_share",
                format!("needs one share per tank ({} tanks, {} shares)", self.tank.len(), p.tank_flow_share.len()),
            ));
        }
        for (i, share) in p.tank_flow_share.iter().enumerate() {
            if !(share.is_finite() && (0.0..=1.0).contains(share)) {
                return Err(ParamError::new(format!("vehicle.propulsion.tank_flow_share[{i}]"), "must be in 0..=1"));
            }
        }
        let total: f64 = p.tank_flow_share.iter().sum();
        if !self.tank.is_empty() && (total - 1.0).abs() > 1e-9 {
            return Err(ParamError::new("vehicle.propulsion.tank_flow_share", format!("must sum to 1, got {total}")));
        }
        for t in &self.tank {
            crate::slosh::SloshTable::from_config(t)?;
        }
        if let Some(a) = &self.aero {
            crate::aero::Aero::new(a)?;
        }
        let s = &self.slosh_suppression;
        non_negative("vehicle.slosh_suppression.acceleration_threshold_m_s2", s.acceleration_threshold_m_s2)?;
        positive("vehicle.slosh_suppression.settle_time_s", s.settle_time_s)?;
        Ok(())
    }
}

/// `[standin]`: the built-in flight-computer stand-in used on the loopback bus.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StandinConfig {
    /// Time-tagged command steps: `[t_s, pitch_deg, yaw_deg]`, held until the next.
    pub steps: Vec<[f64; 3]>,
}

/// The whole configuration.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BenchConfig {
    /// Loop timing.
    #[serde(rename = "loop")]
    pub loop_: LoopConfig,
    /// Bus.
    pub bus: BusConfig,
    /// Test stand.
    pub stand: StandConfig,
    /// Actuators (exactly two).
    pub actuator: Vec<ActuatorConfig>,
    /// Flight-computer stand-in for the loopback bus.
    pub standin: StandinConfig,
    /// Real-time treatment of the loop thread.
    #[serde(default)]
    pub realtime: RealtimeConfig,
    /// Run-directory logging.
    #[serde(default)]
    pub log: LogConfig,
    /// The vehicle multibody model; absent: the engine on a rigid test stand.
    #[serde(default)]
    pub vehicle: Option<VehicleConfig>,
    /// The command watchdog; absent: commands are held forever.
    #[serde(default)]
    pub watchdog: Option<WatchdogConfig>,
    /// The fault scenario (`[[fault]]`, see `faults.rs`), checked against the DBC at start.
    #[serde(default)]
    pub fault: Vec<crate::faults::FaultConfig>,
}

/// A `--scenario` file: only `[[fault]]` tables.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    #[serde(default)]
    fault: Vec<crate::faults::FaultConfig>,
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
        ConfigError::Key {
            file: file.to_string(),
            key: if key.is_empty() || key == "." { "(top level)".to_string() } else { key },
            reason: one_line(&e.into_inner().to_string()),
        }
    })
}

impl BenchConfig {
    /// The embedded default.
    pub fn embedded() -> Result<Self, ConfigError> {
        Self::from_toml(DEFAULT_CONFIG_TOML, DEFAULT_CONFIG_NAME)
    }

    /// Read and check a file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Read { file: file.clone(), reason: e.to_string() })?;
        let mut config = Self::from_toml(&text, &file)?;
        for file in [config.bus.dbc.as_mut(), config.bus.mapping.as_mut()].into_iter().flatten() {
            if file.is_relative() {
                *file = path.parent().unwrap_or(Path::new(".")).join(&*file);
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

    /// Range and consistency checks serde cannot express.
    pub fn validate(&self) -> Result<(), ParamError> {
        let l = &self.loop_;
        positive("loop.period_s", l.period_s)?;
        if l.period_s > 1.0 {
            return Err(ParamError::new(
                "loop.period_s",
                format!("{} s is longer than the 1 s this bench supports", l.period_s),
            ));
        }
        if l.substeps == 0 || l.substeps > 1000 {
            return Err(ParamError::new("loop.substeps", format!("must be 1..=1000, got {}", l.substeps)));
        }
        non_negative("loop.duration_s", l.duration_s)?;
        positive("loop.sync_timeout_s", l.sync_timeout_s)?;
        if self.bus.interface.is_empty() {
            return Err(ParamError::new("bus.interface", "must not be empty"));
        }
        let rt = &self.realtime;
        if rt.priority > 99 {
            return Err(ParamError::new(
                "realtime.priority",
                format!("must be 0..=99 (0: normal), got {}", rt.priority),
            ));
        }
        if rt.busy_wait_us as f64 * 1e-6 >= l.period_s {
            return Err(ParamError::new("realtime.busy_wait_us", "must be shorter than the loop period"));
        }
        if rt.prefault_stack_kib * 1024 > hil_core::rt::MAX_PREFAULT_STACK_BYTES {
            return Err(ParamError::new(
                "realtime.prefault_stack_kib",
                format!("at most {} KiB", hil_core::rt::MAX_PREFAULT_STACK_BYTES / 1024),
            ));
        }
        if self.log.signal_decimation == 0 {
            return Err(ParamError::new("log.signal_decimation", "must be at least 1"));
        }
        if self.bus.max_counter_jump == 0 {
            return Err(ParamError::new("bus.max_counter_jump", "must be at least 1"));
        }
        let s = &self.stand;
        if s.gravity_m_s2.iter().any(|g| !g.is_finite()) {
            return Err(ParamError::new("stand.gravity_m_s2", "must be finite"));
        }
        positive("stand.gimbal_limit_deg", s.gimbal_limit_deg)?;
        if s.gimbal_limit_deg >= 30.0 {
            return Err(ParamError::new(
                "stand.gimbal_limit_deg",
                "must be below 30 deg (the Cardan model's range of validity here)",
            ));
        }
        positive("stand.hard_stop.angle_deg", s.hard_stop.angle_deg)?;
        if s.hard_stop.angle_deg < s.gimbal_limit_deg {
            return Err(ParamError::new(
                "stand.hard_stop.angle_deg",
                "must not be inside the commanded gimbal range (stand.gimbal_limit_deg)",
            ));
        }
        positive("stand.hard_stop.stiffness_n_m_per_rad", s.hard_stop.stiffness_n_m_per_rad)?;
        non_negative("stand.hard_stop.damping_n_m_s_per_rad", s.hard_stop.damping_n_m_s_per_rad)?;
        positive("stand.nozzle.mass_kg", s.nozzle.mass_kg)?;
        non_negative("stand.nozzle.com_offset_m", s.nozzle.com_offset_m)?;
        for (i, inertia) in s.nozzle.inertia_about_gimbal_kg_m2.iter().enumerate() {
            positive(&format!("stand.nozzle.inertia_about_gimbal_kg_m2[{i}]"), *inertia)?;
        }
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
            if a.cut_point == CutPoint::DriveVoltage && a.motor.level() < 2 {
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
        for (i, step) in self.standin.steps.iter().enumerate() {
            if step.iter().any(|v| !v.is_finite()) {
                return Err(ParamError::new(format!("standin.steps[{i}]"), "must be finite"));
            }
        }
        Ok(())
    }
}

fn positive(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("must be a positive finite number, got {v}")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("must be a finite number >= 0, got {v}")))
    }
}

/// toml's messages span several lines (with a source excerpt); keep them readable in one.
fn one_line(message: &str) -> String {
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
