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
//! The file's records are in [`file`], their resolution against the DBC in `resolve.rs`, the
//! codec that runs in the loop here. Sent quantities are names of the signal catalogue
//! ([`crate::signals`]).
//!
//! Scaling: a sent signal's DBC value is `scale · simulator value + offset`; a received
//! signal's simulator value is `(DBC value − offset) / scale`.

pub mod file;
mod resolve;

use can_protocol::{CanId, Database, E2eReceiver, E2eSender, Frame};
use hil_core::{FrameKind, RxFrame};

use vehicle_loop::vehicle::{VehicleCommand, MAX_RCS};

use crate::protocol::{e2e_accepts, Inbound, Inbounds, Protocol, RxCounters, TvcCommand, VehicleFields};
use crate::signals::{SignalRef, Snapshot};

pub use file::{MappingFile, RxMessageConfig, RxSignalConfig, TxMessageConfig, TxSignalConfig};
pub use resolve::MappingContext;

/// Every name a `to` may use.
pub const SINK_NAMES: [&str; 21 + MAX_RCS] = [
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
    "vehicle.throttle_cmd",
    "vehicle.engine_on_cmd",
    "vehicle.legs_deploy_cmd",
    "vehicle.rcs1_cmd",
    "vehicle.rcs2_cmd",
    "vehicle.rcs3_cmd",
    "vehicle.rcs4_cmd",
    "vehicle.rcs5_cmd",
    "vehicle.rcs6_cmd",
    "vehicle.rcs7_cmd",
    "vehicle.rcs8_cmd",
];
// One `vehicle.rcs<N>_cmd` per thruster the vehicle may have.
const _: () = assert!(MAX_RCS == 8, "list a vehicle.rcs<N>_cmd input per RCS thruster");

// Indices into SINK_NAMES, by what they drive.
const PITCH_CMD: usize = 0;
const YAW_CMD: usize = 1;
const TORQUE: [usize; 2] = [2, 3];
const VOLTAGE_DQ: [[usize; 2]; 2] = [[4, 5], [6, 7]];
const FAULT_INDEX: usize = 8;
const FAULT_ACTIVE: usize = 9;
const CURRENT: [usize; 2] = [10, 11];
const VOLTAGE_ABC: [[usize; 3]; 2] = [[12, 13, 14], [15, 16, 17]];
const THROTTLE_CMD: usize = 18;
const ENGINE_ON_CMD: usize = 19;
const LEGS_DEPLOY_CMD: usize = 20;
const RCS_CMD: usize = 21;

/// Whether sink `i` is a vehicle command input (needs a `[vehicle]`).
fn is_vehicle_sink(i: usize) -> bool {
    i >= THROTTLE_CMD
}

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
    Source(SignalRef),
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

impl MappedProtocol {
    /// The messages received, in mapping order.
    pub fn received_messages(&self) -> impl Iterator<Item = &can_protocol::MessageDef> {
        self.rx.iter().map(|r| &self.db.messages[r.index])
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
                if r.drives[THROTTLE_CMD..].iter().any(|d| *d) {
                    self.counters.vehicle_cmd_e2e_errors += 1;
                }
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
        let mut fields = VehicleFields::none();
        // A flag is on when its value is non-zero (a NaN is off).
        let on = |v: f64| v != 0.0 && !v.is_nan();
        let mut command = VehicleCommand { throttle: values[THROTTLE_CMD], ..VehicleCommand::default() };
        if r.drives[THROTTLE_CMD] {
            fields = fields.with_throttle();
        }
        if r.drives[ENGINE_ON_CMD] {
            fields = fields.with_engine_on();
            command.engine_on = on(values[ENGINE_ON_CMD]);
        }
        if r.drives[LEGS_DEPLOY_CMD] {
            fields = fields.with_legs_deploy();
            command.legs_deploy = on(values[LEGS_DEPLOY_CMD]);
        }
        for n in 0..MAX_RCS {
            if r.drives[RCS_CMD + n] {
                fields = fields.with_rcs(n);
                command.rcs_on[n] = on(values[RCS_CMD + n]);
            }
        }
        if fields.any() {
            self.counters.vehicle_cmd_accepted += 1;
            inbound(Inbound::Vehicle { command, fields });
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
}

impl Protocol for MappedProtocol {
    /// Classify and check one received frame; what a valid one asks is returned (a frame
    /// may drive several inputs: a command, both actuators' demands, a fault switch).
    fn receive(&mut self, rx: &RxFrame) -> (FrameKind, Inbounds) {
        let mut inbounds = Inbounds::default();
        let kind = self.classify(rx, &mut |i| inbounds.push(i));
        (kind, inbounds)
    }

    /// Queue the mapped messages due in `cycle`, in mapping order.
    fn transmit(&mut self, snapshot: &Snapshot, out: &mut dyn FnMut(Frame)) {
        let cycle = snapshot.cycle;
        for t in &mut self.tx {
            if cycle % t.every_cycles != t.phase {
                continue;
            }
            let m = &self.db.messages[t.index];
            let mut frame = m.new_frame();
            for s in &t.signals {
                let def = &m.signals[s.signal];
                let value = match s.value {
                    TxValue::Source(source) => s.scale * source.value(snapshot) + s.offset,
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

    fn counters(&self) -> RxCounters {
        self.counters
    }

    fn tx_clamped(&self) -> u64 {
        self.tx_clamped
    }

    /// The DBC, with the mapping's E2E definitions.
    fn database(&self) -> &Database {
        &self.db
    }

    /// A mapped message that is CAN FD, if any.
    fn fd_message(&self) -> Option<&str> {
        let mut messages = self.rx.iter().map(|r| r.index).chain(self.tx.iter().map(|t| t.index));
        messages.find(|&i| self.db.messages[i].fd).map(|i| self.db.messages[i].name.as_str())
    }

    /// Every received message.
    fn periodic_rx(&self) -> Vec<(CanId, String)> {
        self.received_messages().map(|m| (m.id, m.name.clone())).collect()
    }
}
