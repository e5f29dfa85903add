//! User protocols: any DBC plus a TOML mapping from the simulator's signals to the DBC's
//! messages and signals, for a board whose firmware speaks its own protocol.
//!
//! The mapping lists the messages the bench receives (`[[rx]]`: which simulator input each
//! signal drives) and sends (`[[tx]]`: which simulator quantity each signal carries, at what
//! rate), with extra scaling where the board's units are not the simulator's, and how each
//! message is E2E-protected (counter and CRC signals, CRC polynomial, data ID and its mode,
//! counter range: AUTOSAR E2E profile 1 or the reference protocol's scheme). Names are
//! resolved once, at start, into indices; receiving and sending never allocate.
//!
//! Scaling: a sent signal's DBC value is `scale · simulator value + offset`; a received
//! signal's simulator value is `(DBC value − offset) / scale`.

use std::path::Path;

use can_protocol::{Crc8, Crc8Params, DataIdMode, Database, E2eLayout, E2eReceiver, E2eSender, Frame};
use hil_core::{FrameKind, LoopStatus, RxFrame};
use serde::Deserialize;

use crate::config::ConfigError;
use crate::protocol::{e2e_accepts, Inbound, RxCounters, TvcCommand, VehicleTelemetry};

/// A mapping file (`[bus] mapping = "board.toml"`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MappingFile {
    /// Messages the bench receives.
    #[serde(default)]
    pub rx: Vec<RxMessageConfig>,
    /// Messages the bench sends.
    #[serde(default)]
    pub tx: Vec<TxMessageConfig>,
}

/// `[[rx]]`: one received message.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RxMessageConfig {
    /// The DBC message.
    pub message: String,
    /// Each valid frame starts one cycle of a stepped run (the board paces the bench).
    #[serde(default)]
    pub sync: bool,
    /// A signal counting the sync frames, to count the gaps (sync messages only).
    #[serde(default)]
    pub sync_counter: Option<String>,
    /// E2E protection; absent: none.
    #[serde(default)]
    pub e2e: Option<E2eConfig>,
    /// Which simulator input each signal drives.
    #[serde(default)]
    pub signals: Vec<RxSignalConfig>,
}

/// One received signal.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RxSignalConfig {
    /// The DBC signal.
    pub signal: String,
    /// The simulator input (see [`SINK_NAMES`]).
    pub to: String,
    /// Simulator value = (DBC value − offset) / scale.
    #[serde(default = "one")]
    pub scale: f64,
    /// See `scale`.
    #[serde(default)]
    pub offset: f64,
}

/// `[[tx]]`: one sent message.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TxMessageConfig {
    /// The DBC message.
    pub message: String,
    /// Send period, ms (a whole number of loop periods); absent: the DBC's
    /// `GenMsgCycleTime`, or every cycle without one.
    #[serde(default)]
    pub period_ms: Option<f64>,
    /// E2E protection; absent: none.
    #[serde(default)]
    pub e2e: Option<E2eConfig>,
    /// What each signal carries; signals not listed are sent as raw 0.
    #[serde(default)]
    pub signals: Vec<TxSignalConfig>,
}

/// One sent signal: a simulator quantity (`from`) or a `constant`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TxSignalConfig {
    /// The DBC signal.
    pub signal: String,
    /// The simulator quantity (see [`source_names`]).
    #[serde(default)]
    pub from: Option<String>,
    /// A fixed DBC value instead.
    #[serde(default)]
    pub constant: Option<f64>,
    /// DBC value = scale · simulator value + offset.
    #[serde(default = "one")]
    pub scale: f64,
    /// See `scale`.
    #[serde(default)]
    pub offset: f64,
    /// Wrap the raw value modulo the signal's range instead of clamping (angles).
    #[serde(default)]
    pub wrap: bool,
}

fn one() -> f64 {
    1.0
}

/// The E2E schemes a message may follow; every parameter can be overridden.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum E2eProfile {
    /// The reference protocol's: CRC-8 SAE J1850 (0x1D, init 0xFF, xor 0xFF), both data ID
    /// bytes, every counter value.
    TvcBench,
    /// AUTOSAR E2E profile 1: the J1850 polynomial with init and xor 0x00, counter 0..=14.
    AutosarP1,
}

/// The data ID modes of AUTOSAR E2E profile 1.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DataIdModeConfig {
    /// Both bytes, low first (variant 1A).
    Both,
    /// Low byte for even counters, high byte for odd (1B).
    Alternating,
    /// Low byte only.
    Low,
    /// Low byte in the CRC, the high byte's low nibble in a signal (1C).
    Nibble,
}

/// `e2e = { ... }` of a message.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct E2eConfig {
    /// The scheme whose defaults apply.
    pub profile: E2eProfile,
    /// The alive-counter signal.
    pub counter: String,
    /// The CRC signal (8 bits, byte-aligned).
    pub crc: String,
    /// Data ID; default: the CAN identifier's low 16 bits.
    #[serde(default)]
    pub data_id: Option<u16>,
    /// Which data ID bytes the CRC covers; default `both`.
    #[serde(default)]
    pub data_id_mode: Option<DataIdModeConfig>,
    /// The 4-bit signal carrying the data ID nibble (`nibble` mode).
    #[serde(default)]
    pub data_id_nibble: Option<String>,
    /// CRC generator polynomial (top bit implicit).
    #[serde(default)]
    pub polynomial: Option<u8>,
    /// CRC initial value.
    #[serde(default)]
    pub init: Option<u8>,
    /// CRC final XOR.
    #[serde(default)]
    pub xor_out: Option<u8>,
    /// Counter values (the counter runs 0..counter_modulus).
    #[serde(default)]
    pub counter_modulus: Option<u16>,
    /// Received messages: largest accepted counter step; default `[bus] max_counter_jump`.
    #[serde(default)]
    pub max_counter_jump: Option<u16>,
}

impl MappingFile {
    /// Read and parse a mapping file (checked against the DBC by [`MappedProtocol::new`]).
    pub fn from_file(path: &Path) -> Result<MappingFile, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Read { file: file.clone(), reason: e.to_string() })?;
        Self::from_toml(&text, &file)
    }

    /// Parse TOML text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<MappingFile, ConfigError> {
        crate::config::parse_toml(text, file)
    }
}

/// A per-actuator quantity the bench can send.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum EmaQuantity {
    StrokeM,
    StrokeRateMS,
    MotorAngleRad,
    ResolverRad,
    MotorSpeedRadS,
    MotorTorqueNM,
    ForceN,
    CurrentA,
    PhaseCurrentA(usize),
}

const EMA_QUANTITIES: [(&str, EmaQuantity); 11] = [
    ("stroke_m", EmaQuantity::StrokeM),
    ("stroke_rate_m_s", EmaQuantity::StrokeRateMS),
    ("motor_angle_rad", EmaQuantity::MotorAngleRad),
    ("resolver_rad", EmaQuantity::ResolverRad),
    ("motor_speed_rad_s", EmaQuantity::MotorSpeedRadS),
    ("motor_torque_n_m", EmaQuantity::MotorTorqueNM),
    ("force_n", EmaQuantity::ForceN),
    ("current_a", EmaQuantity::CurrentA),
    ("phase_a_current_a", EmaQuantity::PhaseCurrentA(0)),
    ("phase_b_current_a", EmaQuantity::PhaseCurrentA(1)),
    ("phase_c_current_a", EmaQuantity::PhaseCurrentA(2)),
];

/// A quantity the bench can send.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Source {
    Cycle,
    TimeS,
    WatchdogTripped,
    /// Measured deflection (pitch 0, yaw 1), deg.
    GimbalDeg(usize),
    /// Command in force, deg.
    GimbalCmdDeg(usize),
    Ema(usize, EmaQuantity),
    /// Index into [`VEHICLE_SOURCES`].
    Vehicle(usize),
    LoopOverruns,
    LoopComputeTimeS,
    LoopWakeLatencyS,
}

const GLOBAL_SOURCES: [(&str, Source); 10] = [
    ("cycle", Source::Cycle),
    ("time_s", Source::TimeS),
    ("watchdog_tripped", Source::WatchdogTripped),
    ("gimbal.pitch_deg", Source::GimbalDeg(0)),
    ("gimbal.yaw_deg", Source::GimbalDeg(1)),
    ("gimbal.pitch_cmd_deg", Source::GimbalCmdDeg(0)),
    ("gimbal.yaw_cmd_deg", Source::GimbalCmdDeg(1)),
    ("loop.overruns", Source::LoopOverruns),
    ("loop.compute_time_s", Source::LoopComputeTimeS),
    ("loop.wake_latency_s", Source::LoopWakeLatencyS),
];

/// The vehicle's quantities (with `[vehicle]` only), body axes B / world W.
const VEHICLE_SOURCES: [&str; 22] = [
    "vehicle.rate_x_rad_s",
    "vehicle.rate_y_rad_s",
    "vehicle.rate_z_rad_s",
    "vehicle.specific_force_x_m_s2",
    "vehicle.specific_force_y_m_s2",
    "vehicle.specific_force_z_m_s2",
    "vehicle.quat_w",
    "vehicle.quat_x",
    "vehicle.quat_y",
    "vehicle.quat_z",
    "vehicle.position_x_m",
    "vehicle.position_y_m",
    "vehicle.position_z_m",
    "vehicle.velocity_x_m_s",
    "vehicle.velocity_y_m_s",
    "vehicle.velocity_z_m_s",
    "vehicle.thrust_n",
    "vehicle.propellant_kg",
    "vehicle.slosh1_y_deg",
    "vehicle.slosh1_z_deg",
    "vehicle.slosh2_y_deg",
    "vehicle.slosh2_z_deg",
];

/// Every name a `from` may use.
pub fn source_names() -> Vec<String> {
    let mut names: Vec<String> = GLOBAL_SOURCES.iter().map(|(n, _)| n.to_string()).collect();
    for k in 1..=2 {
        names.extend(EMA_QUANTITIES.iter().map(|(q, _)| format!("ema{k}.{q}")));
    }
    names.extend(VEHICLE_SOURCES.iter().map(|n| n.to_string()));
    names
}

fn parse_source(name: &str) -> Option<Source> {
    if let Some((_, s)) = GLOBAL_SOURCES.iter().find(|(n, _)| *n == name) {
        return Some(*s);
    }
    if let Some(i) = VEHICLE_SOURCES.iter().position(|n| *n == name) {
        return Some(Source::Vehicle(i));
    }
    let (ema, quantity) = name.split_once('.')?;
    let k = match ema {
        "ema1" => 0,
        "ema2" => 1,
        _ => return None,
    };
    EMA_QUANTITIES.iter().find(|(q, _)| *q == quantity).map(|(_, q)| Source::Ema(k, *q))
}

/// What one actuator reports, for the mapped frames.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EmaSignals {
    /// Measured stroke (after the sensor model and sensor faults), m.
    pub stroke_m: f64,
    /// Stroke rate, m/s.
    pub stroke_rate_m_s: f64,
    /// Rotor angle, unwrapped, rad.
    pub motor_angle_rad: f64,
    /// Motor speed, rad/s.
    pub motor_speed_rad_s: f64,
    /// Motor torque, N·m.
    pub motor_torque_n_m: f64,
    /// Force along the actuator line, N.
    pub force_n: f64,
    /// Current amplitude, A.
    pub current_a: f64,
    /// Phase currents, A.
    pub phase_currents_a: [f64; 3],
}

/// Everything a mapped message may carry, as the bench has it at the end of a cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimSignals {
    /// Model time at the end of the cycle, s.
    pub time_s: f64,
    /// The command watchdog has tripped.
    pub watchdog_tripped: bool,
    /// Measured deflection, pitch and yaw, deg.
    pub gimbal_deg: [f64; 2],
    /// Command in force, deg.
    pub gimbal_cmd_deg: [f64; 2],
    /// The two actuators.
    pub ema: [EmaSignals; 2],
    /// The vehicle, when the mechanics is one.
    pub vehicle: Option<VehicleTelemetry>,
    /// The loop's health (realtime runs; zero when stepped, so frames stay bit-identical).
    pub overruns: u64,
    /// Compute time of the previous cycle, s.
    pub compute_time_s: f64,
    /// Wake-up latency of this cycle, s.
    pub wake_latency_s: f64,
}

impl SimSignals {
    /// The loop's health from the runner's status.
    pub fn set_loop_status(&mut self, status: &LoopStatus) {
        self.overruns = status.overruns;
        self.compute_time_s = status.last_compute_ns as f64 * 1e-9;
        self.wake_latency_s = status.wake_latency_ns as f64 * 1e-9;
    }

    fn value(&self, cycle: u64, source: Source) -> f64 {
        match source {
            Source::Cycle => cycle as f64,
            Source::TimeS => self.time_s,
            Source::WatchdogTripped => f64::from(u8::from(self.watchdog_tripped)),
            Source::GimbalDeg(axis) => self.gimbal_deg[axis],
            Source::GimbalCmdDeg(axis) => self.gimbal_cmd_deg[axis],
            Source::LoopOverruns => self.overruns as f64,
            Source::LoopComputeTimeS => self.compute_time_s,
            Source::LoopWakeLatencyS => self.wake_latency_s,
            Source::Vehicle(i) => self.vehicle.map_or(0.0, |v| vehicle_value(&v, i)),
            Source::Ema(k, q) => {
                let e = &self.ema[k];
                match q {
                    EmaQuantity::StrokeM => e.stroke_m,
                    EmaQuantity::StrokeRateMS => e.stroke_rate_m_s,
                    EmaQuantity::MotorAngleRad => e.motor_angle_rad,
                    EmaQuantity::ResolverRad => e.motor_angle_rad.rem_euclid(std::f64::consts::TAU),
                    EmaQuantity::MotorSpeedRadS => e.motor_speed_rad_s,
                    EmaQuantity::MotorTorqueNM => e.motor_torque_n_m,
                    EmaQuantity::ForceN => e.force_n,
                    EmaQuantity::CurrentA => e.current_a,
                    EmaQuantity::PhaseCurrentA(p) => e.phase_currents_a[p],
                }
            }
        }
    }
}

/// Vehicle quantity `i` in [`VEHICLE_SOURCES`] order.
fn vehicle_value(v: &VehicleTelemetry, i: usize) -> f64 {
    // q and -q are the same rotation: w >= 0, as the reference protocol sends it.
    let q = if v.attitude_wb[0] < 0.0 { v.attitude_wb.map(|c| -c) } else { v.attitude_wb };
    match i {
        0..=2 => v.rate_b_rad_s[i],
        3..=5 => v.specific_force_b_m_s2[i - 3],
        6..=9 => q[i - 6],
        10..=12 => v.position_w_m[i - 10],
        13..=15 => v.velocity_w_m_s[i - 13],
        16 => v.thrust_n,
        17 => v.propellant_kg,
        18 => v.slosh_deg[0][0],
        19 => v.slosh_deg[0][1],
        20 => v.slosh_deg[1][0],
        _ => v.slosh_deg[1][1],
    }
}

/// Every name a `to` may use.
pub const SINK_NAMES: [&str; 18] = [
    "gimbal.pitch_cmd_deg",
    "gimbal.yaw_cmd_deg",
    "ema1.torque_demand_n_m",
    "ema2.torque_demand_n_m",
    "ema1.voltage_d_v",
    "ema1.voltage_q_v",
    "ema2.voltage_d_v",
    "ema2.voltage_q_v",
    "fault.index",
    "fault.active",
    "ema1.current_demand_a",
    "ema2.current_demand_a",
    "ema1.voltage_a_v",
    "ema1.voltage_b_v",
    "ema1.voltage_c_v",
    "ema2.voltage_a_v",
    "ema2.voltage_b_v",
    "ema2.voltage_c_v",
];

// Indices into SINK_NAMES, by what they drive.
const PITCH_CMD: usize = 0;
const YAW_CMD: usize = 1;
const TORQUE: [usize; 2] = [2, 3];
const VOLTAGE_DQ: [[usize; 2]; 2] = [[4, 5], [6, 7]];
const FAULT_INDEX: usize = 8;
const FAULT_ACTIVE: usize = 9;
const CURRENT: [usize; 2] = [10, 11];
const VOLTAGE_ABC: [[usize; 3]; 2] = [[12, 13, 14], [15, 16, 17]];

/// The inputs that only make sense together in one message (a command is a pitch and a
/// yaw, a voltage demand its d and q or its three phase components, a fault switch an index
/// and a state).
const SINK_GROUPS: [&[usize]; 6] = [
    &[PITCH_CMD, YAW_CMD],
    &VOLTAGE_DQ[0],
    &VOLTAGE_DQ[1],
    &[FAULT_INDEX, FAULT_ACTIVE],
    &VOLTAGE_ABC[0],
    &VOLTAGE_ABC[1],
];

#[derive(Debug)]
struct RxSignal {
    signal: usize,
    /// Index into [`SINK_NAMES`].
    sink: usize,
    scale: f64,
    offset: f64,
}

#[derive(Debug)]
struct RxMessage {
    index: usize,
    e2e: Option<E2eReceiver>,
    sync: bool,
    sync_counter: Option<usize>,
    last_sync_counter: Option<u64>,
    signals: Vec<RxSignal>,
    /// Which of [`SINK_NAMES`] the message drives.
    drives: [bool; SINK_NAMES.len()],
}

#[derive(Clone, Copy, Debug)]
enum TxValue {
    Source(Source),
    Constant(f64),
}

#[derive(Debug)]
struct TxSignal {
    signal: usize,
    value: TxValue,
    scale: f64,
    offset: f64,
    wrap: bool,
}

#[derive(Debug)]
struct TxMessage {
    index: usize,
    e2e: Option<E2eSender>,
    every_cycles: u64,
    phase: u64,
    signals: Vec<TxSignal>,
}

/// What one received frame asks of the bench: at most a command, two torque demands, two
/// voltage demands and a fault switch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inbounds {
    items: [Option<Inbound>; 6],
    len: usize,
}

impl Inbounds {
    fn push(&mut self, inbound: Inbound) {
        if let Some(slot) = self.items.get_mut(self.len) {
            *slot = Some(inbound);
            self.len += 1;
        }
    }
    /// The requests, in the order the frame's mapping lists them.
    pub fn iter(&self) -> impl Iterator<Item = Inbound> + '_ {
        self.items[..self.len].iter().flatten().copied()
    }
}

/// A user protocol resolved against its DBC.
#[derive(Debug)]
pub struct MappedProtocol {
    db: Database,
    rx: Vec<RxMessage>,
    tx: Vec<TxMessage>,
    /// For each DBC message, its index in `rx` (None: not received).
    rx_of_message: Vec<Option<usize>>,
    /// N·m/A per actuator (0 where no current demand is mapped).
    torque_constants_n_m_per_a: [f64; 2],
    counters: RxCounters,
    tx_clamped: u64,
}

/// Where a mapping error is: `file`, `key`.
struct Place<'a> {
    file: &'a str,
}

impl Place<'_> {
    fn error(&self, key: String, reason: impl Into<String>) -> ConfigError {
        ConfigError::Key { file: self.file.to_string(), key, reason: reason.into() }
    }
}

fn check_scale(place: &Place, key: &str, scale: f64, offset: f64) -> Result<(), ConfigError> {
    if !(scale.is_finite() && scale != 0.0) {
        return Err(place.error(format!("{key}.scale"), format!("must be a finite, non-zero number, got {scale}")));
    }
    if !offset.is_finite() {
        return Err(place.error(format!("{key}.offset"), format!("must be finite, got {offset}")));
    }
    Ok(())
}

/// What a mapping needs of the rest of the configuration.
#[derive(Clone, Copy, Debug)]
pub struct MappingContext<'a> {
    /// Loop period, s.
    pub period_s: f64,
    /// `[bus] max_counter_jump`, the default for received E2E messages.
    pub max_counter_jump: u16,
    /// The mechanics is a vehicle (vehicle quantities exist).
    pub has_vehicle: bool,
    /// Each actuator's motor torque constant `1.5·p·ψ_m`, N·m/A (motors with windings only):
    /// it turns a board's q-axis current demand into the torque demand the drive tracks.
    pub torque_constants_n_m_per_a: [Option<f64>; 2],
    /// The mapping file's name, for errors.
    pub file: &'a str,
}

impl MappedProtocol {
    /// Resolve `mapping` against `db`: every name must exist, every E2E layout must fit
    /// its message, and every rate must be a whole number of loop periods. With a mapping
    /// the DBC's own `Counter`/`CRC` convention does not apply: a message is protected
    /// exactly when its mapping entry has an `e2e` table.
    pub fn new(mut db: Database, mapping: &MappingFile, ctx: MappingContext) -> Result<MappedProtocol, ConfigError> {
        let place = Place { file: ctx.file };
        for m in &mut db.messages {
            m.e2e = None;
        }
        let mut used = vec![None::<String>; db.messages.len()];
        let mut claim = |db: &Database, key: String, name: &str| -> Result<usize, ConfigError> {
            let index = db.message_index(name).ok_or_else(|| {
                let reason = match db.skipped.iter().find(|s| s.name == name) {
                    Some(s) => format!("the DBC's message `{name}` cannot be used: {}", s.reason),
                    None => format!("the DBC has no message `{name}`"),
                };
                place.error(format!("{key}.message"), reason)
            })?;
            if let Some(first) = &used[index] {
                return Err(place.error(format!("{key}.message"), format!("`{name}` is already mapped at {first}")));
            }
            used[index] = Some(key);
            Ok(index)
        };
        let mut rx = Vec::with_capacity(mapping.rx.len());
        let mut rx_of_message = vec![None; db.messages.len()];
        for (n, r) in mapping.rx.iter().enumerate() {
            let key = format!("rx[{n}]");
            let index = claim(&db, key.clone(), &r.message)?;
            let e2e = match &r.e2e {
                None => None,
                Some(e) => {
                    db.messages[index].e2e = Some(resolve_e2e(&db, index, e, &place, &key)?);
                    Some(E2eReceiver::new(e.max_counter_jump.unwrap_or(ctx.max_counter_jump)))
                }
            };
            let m = &db.messages[index];
            let signal = |k: String, name: &str| {
                m.signal_index(name)
                    .ok_or_else(|| place.error(k, format!("message `{}` has no signal `{name}`", m.name)))
            };
            let mut drives = [false; SINK_NAMES.len()];
            let mut signals = Vec::with_capacity(r.signals.len());
            for (j, s) in r.signals.iter().enumerate() {
                let skey = format!("{key}.signals[{j}]");
                let sink = SINK_NAMES.iter().position(|n| *n == s.to).ok_or_else(|| {
                    place.error(
                        format!("{skey}.to"),
                        format!("unknown input `{}`; known: {}", s.to, SINK_NAMES.join(", ")),
                    )
                })?;
                if std::mem::replace(&mut drives[sink], true) {
                    return Err(
                        place.error(format!("{skey}.to"), format!("`{}` is driven twice by this message", s.to))
                    );
                }
                check_scale(&place, &skey, s.scale, s.offset)?;
                signals.push(RxSignal {
                    signal: signal(format!("{skey}.signal"), &s.signal)?,
                    sink,
                    scale: s.scale,
                    offset: s.offset,
                });
            }
            for group in SINK_GROUPS {
                let have = group.iter().find(|&&s| drives[s]);
                let lack = group.iter().find(|&&s| !drives[s]);
                if let (Some(&have), Some(&lack)) = (have, lack) {
                    return Err(place.error(
                        format!("{key}.signals"),
                        format!("`{}` needs `{}` in the same message", SINK_NAMES[have], SINK_NAMES[lack]),
                    ));
                }
            }
            for k in 0..2 {
                if drives[VOLTAGE_DQ[k][0]] && drives[VOLTAGE_ABC[k][0]] {
                    return Err(
                        place.error(format!("{key}.signals"), format!("ema{} gets both dq and phase voltages", k + 1))
                    );
                }
                if drives[CURRENT[k]] && drives[TORQUE[k]] {
                    return Err(place.error(
                        format!("{key}.signals"),
                        format!("ema{} gets both a torque and a current demand", k + 1),
                    ));
                }
                if drives[CURRENT[k]] && ctx.torque_constants_n_m_per_a[k].is_none() {
                    return Err(place.error(
                        format!("{key}.signals"),
                        format!(
                            "ema{}.current_demand_a needs a motor with windings (motor.level 2 or 3): its torque \
                             constant 1.5·p·ψ_m turns the current into the torque demand",
                            k + 1
                        ),
                    ));
                }
            }
            let sync_counter = match (&r.sync_counter, r.sync) {
                (Some(name), true) => Some(signal(format!("{key}.sync_counter"), name)?),
                (Some(_), false) => {
                    return Err(place.error(format!("{key}.sync_counter"), "only a `sync = true` message has one"))
                }
                (None, _) => None,
            };
            if !r.sync && signals.is_empty() {
                return Err(
                    place.error(format!("{key}.signals"), "a received message must drive an input or be a sync")
                );
            }
            rx_of_message[index] = Some(rx.len());
            rx.push(RxMessage { index, e2e, sync: r.sync, sync_counter, last_sync_counter: None, signals, drives });
        }
        let mut tx = Vec::with_capacity(mapping.tx.len());
        let mut slow_messages = 0u64;
        for (n, t) in mapping.tx.iter().enumerate() {
            let key = format!("tx[{n}]");
            let index = claim(&db, key.clone(), &t.message)?;
            let e2e = match &t.e2e {
                None => None,
                Some(e) => {
                    if e.max_counter_jump.is_some() {
                        return Err(
                            place.error(format!("{key}.e2e.max_counter_jump"), "applies to received messages only")
                        );
                    }
                    db.messages[index].e2e = Some(resolve_e2e(&db, index, e, &place, &key)?);
                    Some(E2eSender::default())
                }
            };
            let m = &db.messages[index];
            let period_ms = match t.period_ms {
                Some(ms) => ms,
                None => f64::from(m.cycle_time_ms.unwrap_or(0)),
            };
            let every_cycles = if period_ms == 0.0 && t.period_ms.is_none() {
                1
            } else {
                let cycles = period_ms * 1e-3 / ctx.period_s;
                if !(cycles.is_finite() && cycles >= 1.0 - 1e-9 && (cycles - cycles.round()).abs() < 1e-6) {
                    return Err(place.error(
                        format!("{key}.period_ms"),
                        format!("{period_ms} ms is not a whole number of loop periods ({} ms)", ctx.period_s * 1e3),
                    ));
                }
                cycles.round() as u64
            };
            // Slower messages are spread over the cycles so that they do not all go out in one.
            let phase = if every_cycles > 1 {
                slow_messages += 1;
                (slow_messages - 1) % every_cycles
            } else {
                0
            };
            let mut signals = Vec::with_capacity(t.signals.len());
            let mut seen = vec![false; m.signals.len()];
            for (j, s) in t.signals.iter().enumerate() {
                let skey = format!("{key}.signals[{j}]");
                let signal = m.signal_index(&s.signal).ok_or_else(|| {
                    place.error(format!("{skey}.signal"), format!("message `{}` has no signal `{}`", m.name, s.signal))
                })?;
                let e2e_owned = m.e2e.is_some_and(|e| {
                    signal == e.counter_signal || signal == e.crc_signal || Some(signal) == e.data_id_nibble_signal
                });
                if e2e_owned {
                    return Err(place
                        .error(format!("{skey}.signal"), format!("`{}` is written by the E2E protection", s.signal)));
                }
                if std::mem::replace(&mut seen[signal], true) {
                    return Err(place.error(format!("{skey}.signal"), format!("`{}` is mapped twice", s.signal)));
                }
                let value = match (&s.from, s.constant) {
                    (Some(name), None) => {
                        let source = parse_source(name).ok_or_else(|| {
                            place.error(
                                format!("{skey}.from"),
                                format!("unknown quantity `{name}`; known: {}", source_names().join(", ")),
                            )
                        })?;
                        if matches!(source, Source::Vehicle(_)) && !ctx.has_vehicle {
                            return Err(place.error(format!("{skey}.from"), format!("`{name}` needs a [vehicle]")));
                        }
                        TxValue::Source(source)
                    }
                    (None, Some(c)) if c.is_finite() => TxValue::Constant(c),
                    (None, Some(c)) => {
                        return Err(place.error(format!("{skey}.constant"), format!("must be finite, got {c}")))
                    }
                    _ => return Err(place.error(skey, "give exactly one of `from` and `constant`")),
                };
                check_scale(&place, &skey, s.scale, s.offset)?;
                if s.wrap && m.signals[signal].value_type != can_protocol::ValueType::Integer {
                    return Err(
                        place.error(format!("{skey}.wrap"), "wraps an integer signal's raw value; this is a float")
                    );
                }
                signals.push(TxSignal { signal, value, scale: s.scale, offset: s.offset, wrap: s.wrap });
            }
            tx.push(TxMessage { index, e2e, every_cycles, phase, signals });
        }
        let torque_constants_n_m_per_a = ctx.torque_constants_n_m_per_a.map(|kt| kt.unwrap_or(0.0));
        Ok(MappedProtocol {
            db,
            rx,
            tx,
            rx_of_message,
            torque_constants_n_m_per_a,
            counters: RxCounters::default(),
            tx_clamped: 0,
        })
    }

    /// The DBC in use, with the mapping's E2E definitions.
    pub fn database(&self) -> &Database {
        &self.db
    }

    /// Receive counters.
    pub fn counters(&self) -> RxCounters {
        self.counters
    }

    /// Sent values clamped to their DBC range so far.
    pub fn tx_clamped(&self) -> u64 {
        self.tx_clamped
    }

    /// The messages received, in mapping order.
    pub fn received_messages(&self) -> impl Iterator<Item = &can_protocol::MessageDef> {
        self.rx.iter().map(|r| &self.db.messages[r.index])
    }

    /// A mapped message that is CAN FD, if any.
    pub fn fd_message(&self) -> Option<&str> {
        let mut messages = self.rx.iter().map(|r| r.index).chain(self.tx.iter().map(|t| t.index));
        messages.find(|&i| self.db.messages[i].fd).map(|i| self.db.messages[i].name.as_str())
    }

    /// Classify and check one received frame; what a valid one asks is returned (a frame
    /// may drive several inputs: a command, both actuators' demands, a fault switch).
    pub fn receive(&mut self, rx: &RxFrame) -> (FrameKind, Inbounds) {
        let mut inbounds = Inbounds::default();
        let kind = self.classify(rx, &mut |i| inbounds.push(i));
        (kind, inbounds)
    }

    fn classify(&mut self, rx: &RxFrame, inbound: &mut impl FnMut(Inbound)) -> FrameKind {
        self.counters.frames += 1;
        let frame = &rx.frame;
        let Some(r) = self.db.index_of_id(frame.id()).and_then(|i| self.rx_of_message[i]) else {
            self.counters.unknown_id += 1;
            return FrameKind::Other;
        };
        let r = &mut self.rx[r];
        let m = &self.db.messages[r.index];
        if frame.len() != m.len {
            self.counters.bad_dlc += 1;
            return FrameKind::Other;
        }
        if let Some(e2e) = r.e2e.as_mut() {
            if !e2e_accepts(e2e, m, frame, &mut self.counters) {
                return FrameKind::Other;
            }
        }
        let mut values = [0.0; SINK_NAMES.len()];
        for s in &r.signals {
            values[s.sink] = (m.signals[s.signal].decode(frame.data()) - s.offset) / s.scale;
        }
        let mut kind = FrameKind::Other;
        if r.drives[PITCH_CMD] {
            self.counters.cmd_accepted += 1;
            inbound(Inbound::Command(TvcCommand { pitch_deg: values[PITCH_CMD], yaw_deg: values[YAW_CMD] }));
            kind = FrameKind::Command;
        }
        let mut demand = false;
        for k in 0..2 {
            if r.drives[TORQUE[k]] {
                inbound(Inbound::TorqueDemand { actuator: k, torque_n_m: values[TORQUE[k]] });
                demand = true;
            }
            if r.drives[CURRENT[k]] {
                let torque_n_m = self.torque_constants_n_m_per_a[k] * values[CURRENT[k]];
                inbound(Inbound::TorqueDemand { actuator: k, torque_n_m });
                demand = true;
            }
            if r.drives[VOLTAGE_ABC[k][0]] {
                let volts_abc = VOLTAGE_ABC[k].map(|i| values[i]);
                inbound(Inbound::PhaseVoltageDemand { actuator: k, volts_abc });
                demand = true;
            }
            if r.drives[VOLTAGE_DQ[k][0]] {
                inbound(Inbound::VoltageDemand { actuator: k, volts_dq: VOLTAGE_DQ[k].map(|i| values[i]) });
                demand = true;
            }
        }
        if demand {
            self.counters.demand_accepted += 1;
            kind = FrameKind::Command;
        }
        if r.drives[FAULT_INDEX] {
            self.counters.fault_cmds += 1;
            // A fault index is a small whole number; anything else switches nothing.
            let index = values[FAULT_INDEX].round();
            if (0.0..=f64::from(u8::MAX)).contains(&index) {
                inbound(Inbound::Fault { index: index as u8, active: values[FAULT_ACTIVE] != 0.0 });
            }
        }
        if r.sync {
            self.counters.sync += 1;
            if let Some(c) = r.sync_counter {
                let counter = m.signals[c].decode_raw(frame.data());
                let size = m.signals[c].size;
                let next =
                    |last: u64| if size >= 64 { last.wrapping_add(1) } else { (last + 1) & ((1u64 << size) - 1) };
                if r.last_sync_counter.is_some_and(|last| counter != next(last)) {
                    self.counters.sync_gaps += 1;
                }
                r.last_sync_counter = Some(counter);
            }
            kind = FrameKind::Sync;
        }
        kind
    }

    /// Queue the mapped messages due in `cycle`, in mapping order.
    pub fn transmit(&mut self, cycle: u64, sim: &SimSignals, out: &mut impl FnMut(Frame)) {
        for t in &mut self.tx {
            if cycle % t.every_cycles != t.phase {
                continue;
            }
            let m = &self.db.messages[t.index];
            let mut frame = m.new_frame();
            for s in &t.signals {
                let def = &m.signals[s.signal];
                let value = match s.value {
                    TxValue::Source(source) => s.scale * sim.value(cycle, source) + s.offset,
                    TxValue::Constant(c) => c,
                };
                if s.wrap && value.is_finite() {
                    // The raw value modulo the signal's range: 2π is resolver count 0, not a clamp.
                    let raw = ((value - def.offset) / def.factor).round();
                    let range = 2f64.powi(i32::from(def.size.min(63)));
                    def.encode_raw(frame.data_mut(), raw.rem_euclid(range) as u64);
                } else if def.encode(frame.data_mut(), value) {
                    self.tx_clamped += 1;
                }
            }
            if let Some(e2e) = t.e2e.as_mut() {
                e2e.seal(m, &mut frame);
            }
            out(frame);
        }
    }
}

/// The E2E definition an `e2e = { ... }` entry gives message `index`.
fn resolve_e2e(
    db: &Database,
    index: usize,
    e: &E2eConfig,
    place: &Place,
    key: &str,
) -> Result<can_protocol::E2eDef, ConfigError> {
    let m = &db.messages[index];
    let (crc, modulus) = match e.profile {
        E2eProfile::TvcBench => (Crc8::SAE_J1850.params(), None),
        E2eProfile::AutosarP1 => (Crc8::AUTOSAR_P1.params(), Some(15)),
    };
    let params = Crc8Params {
        polynomial: e.polynomial.unwrap_or(crc.polynomial),
        init: e.init.unwrap_or(crc.init),
        xor_out: e.xor_out.unwrap_or(crc.xor_out),
    };
    let layout = E2eLayout {
        counter: &e.counter,
        crc: &e.crc,
        // Default: the identifier's low 16 bits; truncation intended.
        data_id: e.data_id.unwrap_or(m.id.raw() as u16),
        data_id_mode: match e.data_id_mode.unwrap_or(DataIdModeConfig::Both) {
            DataIdModeConfig::Both => DataIdMode::Both,
            DataIdModeConfig::Alternating => DataIdMode::Alternating,
            DataIdModeConfig::Low => DataIdMode::Low,
            DataIdModeConfig::Nibble => DataIdMode::Nibble,
        },
        data_id_nibble: e.data_id_nibble.as_deref(),
        counter_modulus: e.counter_modulus.or(modulus),
        crc_algorithm: Crc8::new(params),
    };
    layout.resolve(m).map_err(|reason| place.error(format!("{key}.e2e"), format!("message `{}`: {reason}", m.name)))
}
