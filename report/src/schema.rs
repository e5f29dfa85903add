//! The run directory's files as types (docs/run-directory.md): `summary.json`,
//! `histograms.json`, `cyclictest.json` and `report.json`. This is the one definition: the
//! `tvc-hil` binary writes these records and the report reads them back, so writer and
//! reader cannot drift apart.
//!
//! Reading is tolerant where files written by older versions lack a key (`#[serde(default)]`,
//! `Option`: `None` means "not recorded"); writing always fills every field, and keys that
//! hold `null` today (`standin`, `vehicle`, `watchdog`, `faults` of a run without them,
//! `protocol.mapping`, ...) keep holding `null`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub use crate::machine::MachineFacts;
pub use bench::faults::FaultReport;
pub use bench::standin::StandinReport;
pub use bench::system::Tracking;
pub use bench::watchdog::WatchdogReport;
pub use hil_core::Percentiles;

/// A distribution's figures: count, min, avg, p50, p99, p99.9, max (the unit is in the key
/// that holds it).
pub type Figures = Percentiles;

/// Latency figures in µs, the percentile record of `cyclictest.json`.
pub type LatencyUs = Percentiles;

// ---- summary.json ----------------------------------------------------------------------

/// The content of `summary.json`, written by `tvc-hil run --out` and `tvc-hil latency --out`.
///
/// A latency run writes `kind` and `rounds` and none of the bench's records (`protocol`,
/// `rx`, `tx`, `tracking`, `standin`, `vehicle`, `watchdog`, `faults`); a bench run writes no
/// `kind` and no `rounds`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// `"latency"` for `tvc-hil latency`; absent for `tvc-hil run`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    /// Cycles executed (a latency run: every round's).
    pub cycles: u64,
    /// `realtime` or `stepped`.
    pub clock: String,
    /// Bus interface (`none (idle loop)` for a latency run).
    #[serde(default)]
    pub bus: Option<String>,
    /// Loop period, s.
    pub period_s: f64,
    /// Turns the loop took (latency runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rounds: Option<u64>,
    /// Physics substeps per period (0 for a latency run).
    #[serde(default)]
    pub substeps: u32,
    /// Why the run ended: `duration`, `sync_timeout`, `signal`, `peer_closed`, `overrun`.
    #[serde(default)]
    pub stop_reason: Option<String>,
    /// The protocol the run spoke (bench runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub protocol: Option<ProtocolRecord>,
    /// What happened to received frames (bench runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rx: Option<RxRecord>,
    /// What happened to sent frames (bench runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tx: Option<TxRecord>,
    /// The loop's timing.
    pub timing: SummaryTiming,
    /// Real-time setup asked and obtained (`None`: not recorded).
    #[serde(default)]
    pub rt: Option<RtRecord>,
    /// The machine (`None`: not recorded).
    #[serde(default)]
    pub machine: Option<MachineFacts>,
    /// The log writer.
    pub log: LogRecord,
    /// Command-tracking figures (bench runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking: Option<Tracking>,
    /// The flight-computer stand-in (bench runs; `null` without one).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "present")]
    pub standin: Option<Option<StandinReport>>,
    /// The vehicle at the end of the run (bench runs; `null` without a `[vehicle]`).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "present")]
    pub vehicle: Option<Option<VehicleRecord>>,
    /// What the command watchdog did (bench runs; `null` when not configured).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "present")]
    pub watchdog: Option<Option<WatchdogReport>>,
    /// What each fault of the scenario did (bench runs; `null` without a scenario).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "present")]
    pub faults: Option<Option<Vec<FaultReport>>>,
}

/// A key that a bench run writes, maybe as `null`, and a latency run leaves out: `None`
/// absent, `Some(None)` `null`, `Some(Some(v))` a value.
mod present {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub(super) fn serialize<T: Serialize, S: Serializer>(v: &Option<Option<T>>, s: S) -> Result<S::Ok, S::Error> {
        // Only called for `Some` (skip_serializing_if): the inner option, `null` or a value.
        match v {
            Some(inner) => inner.serialize(s),
            None => s.serialize_none(),
        }
    }

    pub(super) fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<Option<T>>, D::Error> {
        Option::<T>::deserialize(d).map(Some)
    }
}

/// `protocol` of summary.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProtocolRecord {
    /// The DBC file (or the embedded reference DBC).
    pub dbc: String,
    /// The mapping file of a user protocol; `None` for the reference protocol.
    #[serde(default)]
    pub mapping: Option<String>,
}

/// `rx` of summary.json: the bench's frame counters and the loop's bus counters. Every
/// counter is written; one absent from a file (older versions wrote fewer) is `None`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RxRecord {
    /// Frames received.
    pub frames: Option<u64>,
    /// TVC commands accepted.
    pub cmd_accepted: Option<u64>,
    /// Commands rejected for a bad CRC.
    pub bad_crc: Option<u64>,
    /// Commands rejected for a repeated or jumping counter.
    pub bad_counter: Option<u64>,
    /// Frames with an identifier the bench does not receive.
    pub unknown_id: Option<u64>,
    /// Frames of a known message with the wrong length.
    pub bad_dlc: Option<u64>,
    /// SYNC frames.
    pub sync: Option<u64>,
    /// SYNC counter gaps.
    pub sync_gaps: Option<u64>,
    /// FAULT_CMD frames received.
    pub fault_cmds: Option<u64>,
    /// EMA*_DEMAND and EMA*_VOLTAGE frames accepted.
    pub demand_accepted: Option<u64>,
    /// Vehicle commands (TVC_VEHICLE_CMD) accepted.
    #[serde(default)]
    pub vehicle_cmd_accepted: Option<u64>,
    /// Vehicle commands dropped by their E2E check (also in `bad_crc`/`bad_counter`).
    #[serde(default)]
    pub vehicle_cmd_e2e_errors: Option<u64>,
    /// Frames the backend discarded (remote, error, malformed).
    pub discarded: Option<u64>,
    /// Frames the kernel dropped before the loop read them.
    pub kernel_drops: Option<u64>,
    /// The controller's error frames.
    pub error_frames: Option<u64>,
    /// Bus-off events.
    pub bus_off: Option<u64>,
    /// Controller restarts.
    pub bus_restarts: Option<u64>,
    /// Times the interface was re-created and the socket reopened.
    pub bus_reopened: Option<u64>,
    /// Receive errors.
    pub errors: Option<u64>,
}

/// `tx` of summary.json. As in [`RxRecord`], `None`: not in the file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TxRecord {
    /// Frames sent.
    pub frames: Option<u64>,
    /// Send errors other than a full queue.
    pub errors: Option<u64>,
    /// Frames not sent because the transmit queue was full.
    pub queue_full: Option<u64>,
    /// Frames queued beyond the per-cycle capacity.
    pub overflow: Option<u64>,
    /// Values clamped to their DBC range.
    pub clamped_values: Option<u64>,
}

/// `timing` of summary.json: the runner's figures, ns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryTiming {
    /// Wake-up latency (empty for the stepped clock).
    pub wake_latency_ns: Figures,
    /// Compute time per cycle.
    pub compute_ns: Figures,
    /// From a command's receive timestamp to the telemetry sent in answer.
    pub rx_to_tx_ns: Figures,
    /// Cycles that ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped to catch up after overruns.
    pub skipped_cycles: u64,
    /// `skip`, `halt` or `allow N` (`None`: not recorded).
    #[serde(default)]
    pub overrun_policy: Option<String>,
    /// `late_wakeup` or `compute`; `None`: no overrun (or not recorded).
    #[serde(default)]
    pub last_overrun_cause: Option<String>,
    /// Inter-arrival time of each periodic incoming message, by name.
    #[serde(default)]
    pub inter_arrival_ns: BTreeMap<String, Figures>,
}

/// `log` of summary.json.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogRecord {
    /// Log records dropped because the writer was too slow.
    pub dropped: u64,
}

/// The real-time setup asked for (`rt.requested`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtRequested {
    /// SCHED_FIFO priority; `None`: normal priority.
    #[serde(default)]
    pub priority: Option<u8>,
    /// CPU to pin to.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// `mlockall` asked.
    #[serde(default)]
    pub lock_memory: bool,
    /// Busy-wait tail before each deadline, µs.
    #[serde(default)]
    pub busy_wait_us: u64,
    /// Stack bytes to prefault.
    #[serde(default)]
    pub prefault_stack_bytes: usize,
    /// A zero CPU wake-up latency (PM QoS) asked.
    #[serde(default)]
    pub zero_cpu_wakeup_latency: bool,
}

/// The real-time setup obtained (`rt.obtained`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtObtained {
    /// `SCHED_FIFO`, `SCHED_OTHER`...
    pub policy: String,
    /// Static priority (0 for SCHED_OTHER).
    pub priority: i32,
    /// CPU pinned to.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// `mlockall` succeeded.
    #[serde(default)]
    pub memory_locked: bool,
    /// Stack bytes prefaulted.
    #[serde(default)]
    pub stack_prefaulted_bytes: usize,
    /// A zero CPU wake-up latency is held for the run.
    #[serde(default)]
    pub zero_cpu_wakeup_latency: bool,
}

/// `rt` of summary.json (hil-core's `RtStatus`, read tolerantly).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtRecord {
    /// Asked.
    pub requested: RtRequested,
    /// Obtained.
    pub obtained: RtObtained,
    /// Why something asked was not obtained.
    #[serde(default)]
    pub warnings: Vec<String>,
}

impl From<&hil_core::rt::RtStatus> for RtRecord {
    fn from(s: &hil_core::rt::RtStatus) -> Self {
        let (r, o) = (&s.requested, &s.obtained);
        RtRecord {
            requested: RtRequested {
                priority: r.priority,
                cpu: r.cpu,
                lock_memory: r.lock_memory,
                busy_wait_us: r.busy_wait_us,
                prefault_stack_bytes: r.prefault_stack_bytes,
                zero_cpu_wakeup_latency: r.zero_cpu_wakeup_latency,
            },
            obtained: RtObtained {
                policy: o.policy.clone(),
                priority: o.priority,
                cpu: o.cpu,
                memory_locked: o.memory_locked,
                stack_prefaulted_bytes: o.stack_prefaulted_bytes,
                zero_cpu_wakeup_latency: o.zero_cpu_wakeup_latency,
            },
            warnings: s.warnings.clone(),
        }
    }
}

/// `vehicle` of summary.json: the vehicle at the end of the run, mass properties and the
/// navigation truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleRecord {
    /// `stand` or `flight`.
    pub mode: String,
    /// Model time, s.
    pub time_s: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass, structure axes, m.
    pub com_structure_m: [f64; 3],
    /// Inertia about the centre of mass, structure axes, kg·m².
    pub inertia_com_structure_kg_m2: [[f64; 3]; 3],
    /// Propellant left, kg.
    pub propellant_kg: f64,
    /// Thrust, N.
    pub thrust_n: f64,
    /// Position of the gimbal point, world, m.
    pub position_world_m: [f64; 3],
    /// Velocity of the gimbal point, world, m/s.
    pub velocity_world_m_s: [f64; 3],
    /// Attitude, body to world, `[w, x, y, z]`.
    pub attitude_wb: [f64; 4],
    /// Body rate, body axes, rad/s.
    pub rate_body_rad_s: [f64; 3],
    /// Force the stand exerts, body axes, N.
    pub stand_force_body_n: [f64; 3],
    /// Moment the stand exerts about the gimbal point, body axes, N·m.
    pub stand_moment_body_n_m: [f64; 3],
    /// The landing (a vehicle with legs or a ground; absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub landing: Option<LandingRecord>,
}

/// `vehicle.landing` of summary.json: what the landing did, and where it ended.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LandingRecord {
    /// A contact point has touched the ground.
    pub touchdown: bool,
    /// Model time of the first touch, s (`None` without one).
    pub touchdown_time_s: Option<f64>,
    /// Vertical velocity of the gimbal point (world x, up) at the end of the last cycle
    /// before the first touch, m/s (negative: descending).
    pub touchdown_vertical_velocity_m_s: Option<f64>,
    /// Legs the vehicle has.
    pub legs: usize,
    /// Legs latched at the end.
    pub legs_latched: usize,
    /// Legs whose tip touches the ground at the end.
    pub legs_in_contact: usize,
    /// Contact points touching at the end (tips and `[[vehicle.contact]]` points).
    pub contacts_touching: usize,
    /// The largest normal load on a leg tip over the run, N.
    pub max_tip_load_n: f64,
    /// Each leg's tip load at the end, N.
    pub final_tip_load_n: Vec<f64>,
    /// Height of the gimbal point above the ground at the end, m.
    pub final_height_above_ground_m: f64,
    /// Clearance of the lowest contact point at the end, m.
    pub final_clearance_m: f64,
    /// The commanded engine runs at the end.
    pub engine_on: bool,
    /// Its throttle target at the end, fraction of rated.
    pub throttle_target: f64,
    /// RCS propellant left, kg.
    pub rcs_propellant_kg: f64,
    /// Vehicle commands whose throttle was clamped into the engine's range.
    pub throttle_clamped: u64,
}

// ---- histograms.json -------------------------------------------------------------------

/// `(value, count)` buckets in increasing value: each HDR bucket's highest equivalent value.
pub type Buckets = Vec<(u64, u64)>;

/// The content of `histograms.json`: every histogram of a run, bucket by bucket, ns.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Histograms {
    /// Wake-up latency.
    pub wake_latency_ns: Buckets,
    /// Compute time.
    pub compute_ns: Buckets,
    /// RX-to-TX latency.
    pub rx_to_tx_ns: Buckets,
    /// Inter-arrival time per message.
    #[serde(default)]
    pub inter_arrival_ns: BTreeMap<String, Buckets>,
}

impl From<&hil_core::HistogramDump> for Histograms {
    fn from(h: &hil_core::HistogramDump) -> Self {
        let pairs = |b: &[[u64; 2]]| b.iter().map(|&[v, c]| (v, c)).collect();
        Histograms {
            wake_latency_ns: pairs(&h.wake_latency_ns),
            compute_ns: pairs(&h.compute_ns),
            rx_to_tx_ns: pairs(&h.rx_to_tx_ns),
            inter_arrival_ns: h.inter_arrival_ns.iter().map(|(k, b)| (k.clone(), pairs(b))).collect(),
        }
    }
}

// ---- cyclictest.json -------------------------------------------------------------------

/// The content of `cyclictest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CyclictestResult {
    /// cyclictest ran and its output was understood.
    pub available: bool,
    /// The command run.
    pub command: String,
    /// Wake-up interval, µs.
    pub period_us: u64,
    /// SCHED_FIFO priority asked for (`null`: SCHED_OTHER).
    pub priority: Option<u8>,
    /// Run length, s.
    pub duration_s: u64,
    /// CPU pinned to.
    pub cpu: Option<usize>,
    /// Figures (`null` when not available).
    pub latency_us: Option<LatencyUs>,
    /// Non-empty 1 µs buckets `[us, count]`, increasing.
    pub histogram_us: Vec<(u64, u64)>,
    /// Samples past the histogram's range.
    pub overflows: u64,
    /// Why it is not available.
    pub error: Option<String>,
    /// When it ran: `"after"` the run (on the loop's CPU), `"during"` the run (on another
    /// CPU, the same window of host noise) or `"rounds"` (alternating with the idle loop).
    #[serde(default)]
    pub when: Option<String>,
}

// ---- report.json -----------------------------------------------------------------------

/// The content of `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReportSummary {
    /// The run directory.
    pub run_dir: String,
    /// `realtime` or `stepped`.
    pub clock: String,
    /// Bus interface.
    pub bus: Option<String>,
    /// Loop period, s.
    pub period_s: f64,
    /// Cycles executed.
    pub cycles: u64,
    /// Why the run ended.
    pub stop_reason: Option<String>,
    /// Timing.
    pub timing: ReportTiming,
    /// Log records dropped by the writer.
    pub log_dropped: u64,
    /// Real-time setup asked and obtained (`None`: not recorded).
    pub rt: Option<RtRecord>,
    /// The machine (`None`: not recorded).
    pub machine: Option<MachineFacts>,
    /// cyclictest's run (`None`: no cyclictest.json).
    pub cyclictest: Option<CyclictestBrief>,
    /// Loop against cyclictest (both present, cyclictest available, wake-up latency measured).
    pub comparison: Option<Comparison>,
    /// Inconsistencies found in the run directory, and real-time warnings.
    pub warnings: Vec<String>,
    /// The protocol the run spoke: the DBC and, for a user protocol, the mapping file.
    #[serde(default)]
    pub protocol: Option<ProtocolRecord>,
    /// The bus counters of summary.json: `rx.*` and `tx.*`, by name.
    #[serde(default)]
    pub bus_counters: BTreeMap<String, serde_json::Value>,
}

/// The loop's timing in `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReportTiming {
    /// Wake-up latency, ns.
    pub wake_latency_ns: Figures,
    /// Compute time per cycle, ns.
    pub compute_ns: Figures,
    /// Command received to telemetry sent, ns.
    pub rx_to_tx_ns: Figures,
    /// Inter-arrival time of each periodic incoming message, ns.
    pub inter_arrival_ns: BTreeMap<String, Figures>,
    /// Compute time p99.9 as a share of the period (0.3 = 30%).
    pub compute_p999_of_period: f64,
    /// Cycles that ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped after overruns.
    pub skipped_cycles: u64,
    /// `skip`, `halt` or `allow N`.
    pub overrun_policy: Option<String>,
    /// `late_wakeup` or `compute`.
    pub last_overrun_cause: Option<String>,
}

/// cyclictest's run, without its buckets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CyclictestBrief {
    /// It ran and was understood.
    pub available: bool,
    /// The command.
    pub command: String,
    /// Figures, µs.
    pub latency_us: Option<LatencyUs>,
    /// Samples past its histogram.
    pub overflows: u64,
    /// Why not available.
    pub error: Option<String>,
    /// When it ran relative to the loop (`after`, `during`, `rounds`).
    pub when: Option<String>,
}

/// The loop's wake-up latency beside cyclictest's, µs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// The loop's wake-up latency, µs.
    pub loop_wake_latency_us: FiguresUs,
    /// cyclictest's, µs.
    pub cyclictest_latency_us: FiguresUs,
    /// Loop p99 / cyclictest p99 (`None` when cyclictest's p99 is 0).
    pub p99_ratio: Option<f64>,
}

/// Figures in µs (fractional, for the side-by-side comparison).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FiguresUs {
    /// Samples.
    pub count: u64,
    /// Smallest.
    pub min: f64,
    /// Mean.
    pub avg: f64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest.
    pub max: f64,
}

impl From<&hil_core::RunReport> for SummaryTiming {
    fn from(r: &hil_core::RunReport) -> Self {
        let t = &r.timing;
        SummaryTiming {
            wake_latency_ns: t.wake_latency_ns,
            compute_ns: t.compute_ns,
            rx_to_tx_ns: t.rx_to_tx_ns,
            overruns: t.overruns,
            skipped_cycles: t.skipped_cycles,
            overrun_policy: Some(r.overrun_policy.to_string()),
            last_overrun_cause: r.last_overrun_cause.as_ref().and_then(name_of),
            inter_arrival_ns: r.inter_arrival_ns.iter().cloned().collect(),
        }
    }
}

/// The name a unit enum serializes to (`late_wakeup`, `duration`...).
pub fn name_of(value: &impl Serialize) -> Option<String> {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => Some(s),
        _ => None,
    }
}
