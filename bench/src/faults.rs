//! Fault injection, as a HIL bench inserts faults: scheduled in the configuration
//! (`[[fault]]`, time-tagged in model time) or switched over CAN (`FAULT_CMD`, by the
//! fault's index in the configuration).
//!
//! - Sensor faults act on an actuator's stroke transducer (LVDT), so both the simulated EMA
//!   controller and the telemetry see them: `sensor_stuck` (the reading freezes at its value
//!   when the fault starts), `sensor_bias` (`value` m added), `sensor_noise` (seeded Gaussian,
//!   σ = `value` m, a new draw each cycle), `sensor_dropout` (the reading falls to 0).
//! - The same four kinds act on the vehicle's GNC sensors when the target names one
//!   ([`VEHICLE_SENSOR_TARGETS`]: `imu.gyro_x` … `imu.accel_z`, `imu.gyro`, `imu.accel`, `imu`,
//!   `altimeter`): stuck (the reading of the cycle it starts in is held), bias (`value` rad/s,
//!   m/s² or m added), noise (σ = `value`), dropout (the IMU's frame of that triad is not sent;
//!   the altimeter's reading is invalid).
//! - Actuator faults: `friction` (`value` N of extra dry friction at the nut), `jam` (the
//!   screw seizes at the stroke it has when the fault starts), `drive_off` (the bridge is
//!   disabled: no torque), `backlash_growth` (`value` m more play in a compliant screw),
//!   `winding_short` (the motor's terminals shorted: its back-EMF drives braking currents),
//!   `open_phase` (`phase` = "a", "b" or "c" disconnected: the other two carry one current
//!   in series, so a balanced drive's torque ripples at twice the electrical frequency).
//! - Power and heat faults on an actuator (issue 16): `supply_sag` (`value` = the share of
//!   the supply's open-circuit voltage lost, 0..=1; 1 is a brown-out to nothing; with
//!   `[actuator.dc_bus]`), `chopper_open` (the brake chopper never switches its resistor in;
//!   with `[actuator.dc_bus.chopper]`), `cooling_loss` (the thermal network's resistances to
//!   the ambient multiplied by `value`, 1..=1e3; with `[actuator.thermal]`).
//! - Bus faults on the simulator's own side, on the frames of the `target` message:
//!   `drop` (not sent), `corrupt` (bit 0 of the first payload byte flipped: the receiver's CRC
//!   must catch it), `delay` (sent `value` cycles late), `stop_sending` (the simulator sends
//!   nothing at all), `babble` (`value` extra frames of the target's ID per cycle with
//!   seeded random payload).
//!
//! Nothing here allocates after construction: the delay line is a fixed ring.

use can_protocol::{CanId, Database, Frame};
use ema_models::sensor::{Sensor, SensorParams};
use ema_models::{LineFaults, ParamError, Phase};
use hil_core::TxQueue;
use serde::{Deserialize, Serialize};

/// What a fault does.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The stroke reading freezes.
    SensorStuck,
    /// The stroke reading is offset by `value` m.
    SensorBias,
    /// Seeded Gaussian noise of σ = `value` m on the stroke reading.
    SensorNoise,
    /// The stroke reading falls to 0.
    SensorDropout,
    /// `value` N of extra dry friction at the nut.
    Friction,
    /// The screw seizes where it is.
    Jam,
    /// The drive's bridge is disabled.
    DriveOff,
    /// The screw's play grows by `value` m (compliant screws, transmission levels 2–6).
    BacklashGrowth,
    /// The motor's terminals are shorted: short-circuit currents brake (motor levels 2–3).
    WindingShort,
    /// One motor phase (`phase`) is disconnected (motor levels 2–3).
    OpenPhase,
    /// The supply loses `value` (0..=1) of its open-circuit voltage (`[actuator.dc_bus]`).
    SupplySag,
    /// The brake chopper never switches its resistor in (`[actuator.dc_bus.chopper]`).
    ChopperOpen,
    /// The thermal resistances to the ambient are multiplied by `value`, 1..=1e3
    /// (`[actuator.thermal]`).
    CoolingLoss,
    /// The target message is not sent.
    Drop,
    /// The target message's first payload byte has bit 0 flipped.
    Corrupt,
    /// The target message is sent `value` cycles late.
    Delay,
    /// Nothing is sent.
    StopSending,
    /// `value` extra frames per cycle with the target's ID and random payload.
    Babble,
}

impl FaultKind {
    fn on_actuator(self) -> bool {
        use FaultKind::*;
        matches!(
            self,
            SensorStuck
                | SensorBias
                | SensorNoise
                | SensorDropout
                | Friction
                | Jam
                | DriveOff
                | BacklashGrowth
                | WindingShort
                | OpenPhase
                | SupplySag
                | ChopperOpen
                | CoolingLoss
        )
    }
    fn on_message(self) -> bool {
        use FaultKind::*;
        matches!(self, Drop | Corrupt | Delay | Babble)
    }
}

/// `[[fault]]`: one fault of the scenario.
#[derive(Clone, Debug, Deserialize, PartialEq, schemars::JsonSchema, garde::Validate)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// Name, for the report.
    #[garde(skip)]
    pub name: String,
    /// What it does.
    #[garde(skip)]
    pub kind: FaultKind,
    /// An actuator's name (sensor and actuator faults), a GNC sensor (`imu.gyro_x` …
    /// `imu.accel_z`, `imu.gyro`, `imu.accel`, `imu`, `altimeter`: sensor faults) or a DBC
    /// message's (bus faults).
    #[serde(default)]
    #[garde(skip)]
    pub target: Option<String>,
    /// Start, s of model time (0 to 1e7, the longest run); absent: only when switched on
    /// over CAN.
    #[serde(default)]
    #[garde(range(min = 0.0, max = 1e7))]
    pub at_s: Option<f64>,
    /// End, s of model time (after `at_s`, at most 1e7); absent: to the end of the run.
    #[serde(default)]
    #[garde(range(min = 0.0, max = 1e7))]
    pub until_s: Option<f64>,
    /// Size, by kind: m for `sensor_bias` (−1..=1) and `sensor_noise` (σ, 0..=1) on a stroke
    /// transducer, rad/s (±10), m/s² (±1000) or m (±1e4) on a gyro, an accelerometer or the
    /// altimeter, N for
    /// `friction` (0..=1e7), m for `backlash_growth` (0..=0.1), cycles for `delay` (1..=100),
    /// frames per cycle for `babble` (1..=32), the share of the supply's voltage lost for
    /// `supply_sag` (0..=1), the factor on the resistances to the ambient for `cooling_loss`
    /// (1..=1e3); the other kinds take none.
    #[serde(default)]
    #[garde(range(min = -1e7, max = 1e7))]
    pub value: f64,
    /// Seed of the noise or the babble.
    #[serde(default = "one")]
    #[garde(skip)]
    pub seed: u64,
    /// The motor phase an `open_phase` fault disconnects (`"a"`, `"b"` or `"c"`); no other
    /// kind takes one.
    #[serde(default)]
    #[garde(skip)]
    pub phase: Option<Phase>,
}

fn one() -> u64 {
    1
}

/// The largest stroke reading fault (bias, noise σ), m: a metre is beyond any TVC stroke.
pub const MAX_SENSOR_FAULT_M: f64 = 1.0;
/// The largest extra friction, N: ten times a large booster actuator's force (~1 MN).
pub const MAX_FRICTION_FAULT_N: f64 = 1e7;
/// The largest backlash growth, m: 100 mm, beyond a screw's whole lead many times over.
pub const MAX_BACKLASH_GROWTH_M: f64 = 0.1;
/// The largest factor a cooling loss puts on the resistances to the ambient (a thousandfold:
/// the cooling all but gone).
pub const MAX_COOLING_LOSS_FACTOR: f64 = 1e3;
/// The largest delay, cycles, and babble, frames per cycle.
pub const MAX_DELAY_CYCLES: f64 = 100.0;
/// Frames per cycle a babbling simulator adds at most.
pub const MAX_BABBLE_FRAMES: f64 = 32.0;
const DELAY_SLOTS: usize = 256;
/// The largest GNC sensor fault (bias, noise σ) in each unit: a gyro's, rad/s (beyond any
/// gyro's range of ±35 rad/s over ten), an accelerometer's, m/s² (about 100 g), the
/// altimeter's, m.
pub const MAX_GYRO_FAULT_RAD_S: f64 = 10.0;
/// See [`MAX_GYRO_FAULT_RAD_S`].
pub const MAX_ACCEL_FAULT_M_S2: f64 = 1000.0;
/// See [`MAX_GYRO_FAULT_RAD_S`].
pub const MAX_ALTIMETER_FAULT_M: f64 = 1e4;

/// The vehicle's GNC sensor channels a fault can act on: gyro x, y, z, accelerometer x, y, z,
/// the altimeter.
pub const GNC_CHANNELS: usize = 7;
/// Index of the altimeter among the [`GNC_CHANNELS`].
pub const ALTIMETER: usize = 6;
/// The GNC sensor targets and the channels each covers (bit i: channel i).
pub const VEHICLE_SENSOR_TARGETS: [(&str, u8); 10] = [
    ("imu.gyro_x", 0b000_0001),
    ("imu.gyro_y", 0b000_0010),
    ("imu.gyro_z", 0b000_0100),
    ("imu.accel_x", 0b000_1000),
    ("imu.accel_y", 0b001_0000),
    ("imu.accel_z", 0b010_0000),
    ("imu.gyro", 0b000_0111),
    ("imu.accel", 0b011_1000),
    ("imu", 0b011_1111),
    ("altimeter", 0b100_0000),
];

/// The GNC channels a sensor fault on a GNC target acts on.
fn gnc_target(c: &FaultConfig) -> Option<u8> {
    use FaultKind::*;
    let sensor_kind = matches!(c.kind, SensorStuck | SensorBias | SensorNoise | SensorDropout);
    let target = c.target.as_deref()?;
    VEHICLE_SENSOR_TARGETS.iter().find(|(n, _)| *n == target).filter(|_| sensor_kind).map(|(_, m)| *m)
}

/// What the faults do to the vehicle's GNC sensors this cycle, per channel (gyro x, y, z,
/// accelerometer x, y, z, altimeter): the reading held, offset, or gone.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GncFaults {
    /// The reading is held at its value of the cycle the fault started in.
    pub stuck: [bool; GNC_CHANNELS],
    /// Added to the reading (bias, noise).
    pub offset: [f64; GNC_CHANNELS],
    /// No reading.
    pub dropout: [bool; GNC_CHANNELS],
}

/// What a fault did in a run.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct FaultReport {
    /// Its name.
    pub name: String,
    /// Its kind.
    pub kind: FaultKind,
    /// Its target.
    pub target: Option<String>,
    /// Times it became active.
    pub activations: u64,
    /// Cycles it was active.
    pub active_cycles: u64,
    /// First cycle it was active.
    pub first_active_cycle: Option<u64>,
    /// Frames it dropped, corrupted, delayed or added (bus faults).
    pub frames_affected: u64,
    /// Frames a delay could not hold because its delay line was full (lost, not sent).
    pub frames_lost: u64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Target {
    None,
    Actuator(usize),
    Id(CanId),
    /// GNC sensor channels (bit i: channel i).
    Gnc(u8),
}

#[derive(Debug)]
struct Fault {
    kind: FaultKind,
    target: Target,
    start_cycle: Option<u64>,
    end_cycle: Option<u64>,
    value: f64,
    /// The open phase (`open_phase`).
    phase: Option<Phase>,
    /// Switched over CAN: overrides the schedule.
    forced: Option<bool>,
    active: bool,
    /// The stuck reading or the jam stroke, taken when it starts.
    held: f64,
    noise: Option<Sensor>,
    rng: u64,
    report: FaultReport,
}

/// How the stroke transducer of one actuator reads this cycle: `replace.unwrap_or(truth) + offset`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorFault {
    /// The reading replaced by this value (stuck, dropout).
    pub replace: Option<f64>,
    /// Added to the reading (bias, noise).
    pub offset: f64,
}

impl SensorFault {
    /// The reading of `truth`.
    pub fn read(&self, truth: f64) -> f64 {
        self.replace.unwrap_or(truth) + self.offset
    }
}

/// What an actuator's models are, as far as a fault needs them to be.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActuatorModels {
    /// The screw is compliant (transmission levels 2–6): it has a play to grow.
    pub compliant_screw: bool,
    /// The motor has phase windings (levels 2–3): they can be shorted or open a phase.
    pub windings: bool,
    /// A DC link is modelled (`[actuator.dc_bus]`): its supply can sag.
    pub dc_bus: bool,
    /// The DC link has a brake chopper to fail open.
    pub chopper: bool,
    /// A thermal network is modelled: its cooling can be lost.
    pub thermal: bool,
}

impl ActuatorModels {
    /// The models of `params`.
    pub fn of(params: &ema_models::EmaParams) -> Self {
        ActuatorModels {
            compliant_screw: params.transmission.compliant_screw().is_some(),
            windings: params.motor.has_windings(),
            dc_bus: params.dc_bus.is_some(),
            chopper: params.dc_bus.is_some_and(|b| b.chopper.is_some()),
            thermal: params.thermal.is_some(),
        }
    }
}

/// The scenario's faults while a run goes.
#[derive(Debug)]
pub struct FaultSet {
    faults: Vec<Fault>,
    delayed: [Option<(u64, Frame)>; DELAY_SLOTS],
}

impl FaultSet {
    /// Check and resolve the scenario: targets against the actuators' names and the DBC.
    pub fn new(
        configs: &[FaultConfig],
        actuator_names: &[String],
        db: &Database,
        period_s: f64,
    ) -> Result<Self, ParamError> {
        let mut faults = Vec::with_capacity(configs.len());
        for (i, c) in configs.iter().enumerate() {
            let key = |k: &str| format!("fault[{i}].{k}");
            let gnc = gnc_target(c);
            let target = if let Some(mask) = gnc {
                if actuator_names.iter().any(|n| Some(n.as_str()) == c.target.as_deref()) {
                    return Err(ParamError::new(
                        key("target"),
                        "names both an actuator and a GNC sensor: rename the actuator",
                    ));
                }
                Target::Gnc(mask)
            } else if c.kind.on_actuator() {
                let name = c.target.as_deref().ok_or_else(|| ParamError::new(key("target"), "names an actuator"))?;
                let k = actuator_names.iter().position(|n| n == name).ok_or_else(|| {
                    ParamError::new(key("target"), format!("no actuator `{name}` (have {actuator_names:?})"))
                })?;
                Target::Actuator(k)
            } else if c.kind.on_message() {
                let name = c.target.as_deref().ok_or_else(|| ParamError::new(key("target"), "names a DBC message"))?;
                let m = db
                    .message(name)
                    .ok_or_else(|| ParamError::new(key("target"), format!("the DBC has no message `{name}`")))?;
                Target::Id(m.id)
            } else {
                Target::None
            };
            for (k, v) in [("at_s", c.at_s), ("until_s", c.until_s)] {
                if let Some(v) = v {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(ParamError::new(key(k), format!("must be a time >= 0, got {v}")));
                    }
                }
            }
            if let (Some(a), Some(u)) = (c.at_s, c.until_s) {
                if u <= a {
                    return Err(ParamError::new(key("until_s"), "must be after at_s"));
                }
            }
            let max_sensor = match gnc {
                Some(m) if m & 0b000_0111 != 0 => MAX_GYRO_FAULT_RAD_S,
                Some(m) if m & 0b011_1000 != 0 => MAX_ACCEL_FAULT_M_S2,
                Some(_) => MAX_ALTIMETER_FAULT_M,
                None => MAX_SENSOR_FAULT_M,
            };
            let range = match c.kind {
                FaultKind::SensorNoise => Some((0.0, max_sensor)),
                FaultKind::SensorBias => Some((-max_sensor, max_sensor)),
                FaultKind::Friction => Some((0.0, MAX_FRICTION_FAULT_N)),
                FaultKind::BacklashGrowth => Some((0.0, MAX_BACKLASH_GROWTH_M)),
                FaultKind::SupplySag => Some((0.0, 1.0)),
                FaultKind::CoolingLoss => Some((1.0, MAX_COOLING_LOSS_FACTOR)),
                FaultKind::Delay => Some((1.0, MAX_DELAY_CYCLES)),
                FaultKind::Babble => Some((1.0, MAX_BABBLE_FRAMES)),
                _ => None,
            };
            if let Some((lo, hi)) = range {
                if !(c.value.is_finite() && c.value >= lo && c.value <= hi) {
                    return Err(ParamError::new(key("value"), format!("must be in {lo}..={hi} for {:?}", c.kind)));
                }
            }
            match (c.kind, c.phase) {
                (FaultKind::OpenPhase, None) => {
                    return Err(ParamError::new(
                        key("phase"),
                        "open_phase names the phase it opens: \"a\", \"b\" or \"c\"",
                    ));
                }
                (FaultKind::OpenPhase, Some(p)) => {
                    // One open phase is modelled; two would leave the motor with no current
                    // path at all, a different model (refused rather than half-modelled).
                    let other = configs[..i].iter().position(|o| {
                        o.kind == FaultKind::OpenPhase && o.target == c.target && o.phase.is_some_and(|q| q != p)
                    });
                    if let Some(j) = other {
                        return Err(ParamError::new(
                            key("phase"),
                            format!(
                                "fault[{j}] opens another phase of the same actuator; two open phases are not modelled"
                            ),
                        ));
                    }
                }
                (kind, Some(_)) => {
                    return Err(ParamError::new(key("phase"), format!("only open_phase takes a phase, not {kind:?}")));
                }
                (_, None) => {}
            }
            let noise = (c.kind == FaultKind::SensorNoise)
                .then(|| {
                    let p = SensorParams { noise_std: Some(c.value), seed: Some(c.seed), ..SensorParams::default() };
                    Sensor::new(&p, period_s, 0.0)
                })
                .transpose()
                .map_err(|e| e.within(&format!("fault[{i}]")))?;
            let cycle = |t: f64| (t / period_s - 1e-9).ceil().max(0.0) as u64;
            faults.push(Fault {
                kind: c.kind,
                target,
                start_cycle: c.at_s.map(cycle),
                end_cycle: c.until_s.map(cycle),
                value: c.value,
                phase: c.phase,
                forced: None,
                active: false,
                held: 0.0,
                noise,
                rng: c.seed.max(1).wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
                report: FaultReport {
                    name: c.name.clone(),
                    kind: c.kind,
                    target: c.target.clone(),
                    activations: 0,
                    active_cycles: 0,
                    first_active_cycle: None,
                    frames_affected: 0,
                    frames_lost: 0,
                },
            });
        }
        Ok(FaultSet { faults, delayed: [None; DELAY_SLOTS] })
    }

    /// Switch fault `index` on or off (over CAN), overriding its schedule; `false` when there
    /// is no such fault.
    pub fn switch(&mut self, index: usize, on: bool) -> bool {
        match self.faults.get_mut(index) {
            Some(f) => {
                f.forced = Some(on);
                true
            }
            None => false,
        }
    }

    /// Which faults act in `cycle`; `strokes_m` are the true strokes now (what a stuck sensor
    /// or a seizing screw keeps).
    pub fn begin_cycle(&mut self, cycle: u64, strokes_m: [f64; 2]) {
        for f in &mut self.faults {
            let scheduled = f.start_cycle.is_some_and(|s| cycle >= s) && f.end_cycle.is_none_or(|e| cycle < e);
            let active = f.forced.unwrap_or(scheduled);
            if active && !f.active {
                f.report.activations += 1;
                f.report.first_active_cycle.get_or_insert(cycle);
                if let Target::Actuator(k) = f.target {
                    f.held = strokes_m[k];
                }
            }
            f.active = active;
            if active {
                f.report.active_cycles += 1;
            }
        }
    }

    /// The stroke transducer of actuator `k` this cycle (draws the noise: call once per cycle).
    pub fn sensor(&mut self, k: usize) -> SensorFault {
        let mut s = SensorFault::default();
        for f in self.faults.iter_mut().filter(|f| f.active && f.target == Target::Actuator(k)) {
            match f.kind {
                FaultKind::SensorStuck => s.replace = Some(f.held),
                FaultKind::SensorDropout => s.replace = Some(0.0),
                FaultKind::SensorBias => s.offset += f.value,
                FaultKind::SensorNoise => s.offset += f.noise.as_mut().map_or(0.0, |n| n.sample(0.0)),
                _ => {}
            }
        }
        s
    }

    /// What the faults do to the GNC sensors this cycle (draws the noise: call once per cycle).
    pub fn gnc(&mut self) -> GncFaults {
        let mut g = GncFaults::default();
        for f in self.faults.iter_mut().filter(|f| f.active) {
            let Target::Gnc(mask) = f.target else { continue };
            for i in (0..GNC_CHANNELS).filter(|i| mask & (1 << i) != 0) {
                match f.kind {
                    FaultKind::SensorStuck => g.stuck[i] = true,
                    FaultKind::SensorDropout => g.dropout[i] = true,
                    FaultKind::SensorBias => g.offset[i] += f.value,
                    FaultKind::SensorNoise => g.offset[i] += f.noise.as_mut().map_or(0.0, |n| n.sample(0.0)),
                    _ => {}
                }
            }
        }
        g
    }

    /// Whether a fault of `configs` acts on the IMU (its truth frames are then sent).
    pub fn targets_imu(configs: &[FaultConfig]) -> bool {
        configs.iter().any(|c| gnc_target(c).is_some_and(|m| m & 0b011_1111 != 0))
    }

    /// A GNC sensor fault the configuration cannot have: `(fault index, why)` for the first
    /// (a fault on the IMU without a `[vehicle]`, on the altimeter without one fitted).
    pub fn check_gnc(configs: &[FaultConfig], has_vehicle: bool, has_altimeter: bool) -> Option<(usize, String)> {
        configs.iter().enumerate().find_map(|(i, c)| {
            let mask = gnc_target(c)?;
            if !has_vehicle {
                let name = c.target.as_deref().unwrap_or_default();
                Some((i, format!("`{name}` needs a [vehicle] (the GNC sensors are the vehicle's)")))
            } else if mask & (1 << ALTIMETER) != 0 && !has_altimeter {
                Some((i, "`altimeter` needs a [vehicle.altimeter] table (no altimeter is fitted)".to_string()))
            } else {
                None
            }
        })
    }

    /// The line faults of actuator `k` this cycle.
    pub fn line(&self, k: usize) -> LineFaults {
        let mut l = LineFaults::default();
        for f in self.faults.iter().filter(|f| f.active && f.target == Target::Actuator(k)) {
            match f.kind {
                FaultKind::Friction => l.friction_n += f.value,
                FaultKind::Jam => l.jammed_at_m = Some(f.held),
                FaultKind::BacklashGrowth => l.extra_backlash_m += f.value,
                FaultKind::WindingShort => l.winding_short = true,
                FaultKind::OpenPhase => l.open_phase = f.phase,
                FaultKind::SupplySag => l.supply_sag = l.supply_sag.max(f.value),
                FaultKind::ChopperOpen => l.chopper_open = true,
                FaultKind::CoolingLoss => l.cooling_loss = Some(l.cooling_loss.unwrap_or(1.0) * f.value),
                _ => {}
            }
        }
        l
    }

    /// Whether actuator `k`'s drive is on this cycle.
    pub fn drive_on(&self, k: usize) -> bool {
        !self.faults.iter().any(|f| f.active && f.kind == FaultKind::DriveOff && f.target == Target::Actuator(k))
    }

    /// Apply the bus faults to the frames queued this cycle. Frames delayed earlier whose
    /// time has come (untouched by this cycle's faults) and babble go out first, so that the
    /// cycle's last frame stays the last (TVC_STATE closes a stepped cycle).
    pub fn on_send(&mut self, cycle: u64, tx: &mut TxQueue) {
        self.apply(cycle, tx);
        let kept = tx.frames().len();
        for slot in &mut self.delayed {
            if let Some((due, frame)) = *slot {
                if due <= cycle {
                    tx.push(frame);
                    *slot = None;
                }
            }
        }
        let added = tx.frames().len() - kept;
        tx.frames_mut().rotate_right(added);
    }

    fn apply(&mut self, cycle: u64, tx: &mut TxQueue) {
        for i in 0..self.faults.len() {
            let f = &mut self.faults[i];
            if !f.active {
                continue;
            }
            let Target::Id(id) = f.target else {
                if f.kind == FaultKind::StopSending {
                    f.report.frames_affected += tx.frames().len() as u64;
                    tx.clear();
                }
                continue;
            };
            match f.kind {
                FaultKind::Drop => {
                    let before = tx.frames().len();
                    tx.retain(|frame| frame.id() != id);
                    f.report.frames_affected += (before - tx.frames().len()) as u64;
                }
                FaultKind::Corrupt => {
                    for frame in tx.frames_mut().iter_mut().filter(|frame| frame.id() == id) {
                        if let Some(byte) = frame.data_mut().first_mut() {
                            *byte ^= 0x01;
                            f.report.frames_affected += 1;
                        }
                    }
                }
                FaultKind::Delay => {
                    let due = cycle + f.value as u64;
                    let mut kept = 0u64;
                    let mut overflow = 0u64;
                    let delayed = &mut self.delayed;
                    tx.retain(|frame| {
                        if frame.id() != id {
                            return true;
                        }
                        match delayed.iter_mut().find(|slot| slot.is_none()) {
                            Some(slot) => {
                                *slot = Some((due, *frame));
                                kept += 1;
                            }
                            None => overflow += 1,
                        }
                        false
                    });
                    f.report.frames_affected += kept;
                    f.report.frames_lost += overflow;
                }
                FaultKind::Babble => {
                    // Babble goes out first (the cycle's last frame stays last); moved to the
                    // front at once, so the faults after it in the list see it in place.
                    let mut babbled = 0usize;
                    for _ in 0..f.value as u32 {
                        let mut payload = [0u8; 8];
                        for b in &mut payload {
                            f.rng ^= f.rng << 13;
                            f.rng ^= f.rng >> 7;
                            f.rng ^= f.rng << 17;
                            *b = (f.rng >> 24) as u8;
                        }
                        if let Ok(frame) = Frame::new(id, &payload) {
                            let len = tx.frames().len();
                            tx.push(frame);
                            if tx.frames().len() > len {
                                babbled += 1;
                                f.report.frames_affected += 1;
                            }
                        }
                    }
                    tx.frames_mut().rotate_right(babbled);
                }
                _ => {}
            }
        }
    }

    /// What every fault did.
    pub fn reports(&self) -> Vec<FaultReport> {
        self.faults.iter().map(|f| f.report.clone()).collect()
    }

    /// Faults a configured actuator cannot have: `(fault index, why)` for the first, given
    /// what each actuator's models are.
    pub fn check_models(
        configs: &[FaultConfig],
        actuator_names: &[String],
        models: &[ActuatorModels],
    ) -> Option<(usize, String)> {
        configs.iter().enumerate().find_map(|(i, c)| {
            let k = actuator_names.iter().position(|n| Some(n.as_str()) == c.target.as_deref())?;
            let m = models[k];
            match c.kind {
                FaultKind::BacklashGrowth if !m.compliant_screw => {
                    Some((i, "backlash_growth needs a compliant screw (transmission.level 2..6)".to_string()))
                }
                FaultKind::WindingShort if !m.windings => {
                    Some((i, "winding_short needs a motor with windings (motor.level 2 or 3)".to_string()))
                }
                FaultKind::OpenPhase if !m.windings => Some((
                    i,
                    "open_phase needs a motor with phase windings (motor.level 2 or 3); motor.level 1 is a torque source"
                        .to_string(),
                )),
                FaultKind::SupplySag if !m.dc_bus => {
                    Some((i, "supply_sag needs a modelled DC link ([actuator.dc_bus])".to_string()))
                }
                FaultKind::ChopperOpen if !m.chopper => {
                    Some((i, "chopper_open needs a brake chopper ([actuator.dc_bus.chopper])".to_string()))
                }
                FaultKind::CoolingLoss if !m.thermal => {
                    Some((i, "cooling_loss needs a thermal network ([actuator.thermal])".to_string()))
                }
                _ => None,
            }
        })
    }
}
