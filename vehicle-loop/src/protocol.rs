//! The bench's side of the reference protocol (`tvc_bench.dbc`): messages and
//! signals are looked up by name once, at start, and kept as indices, so the loop
//! never searches by string. Receive checks (DLC, E2E counter and CRC) and their
//! counters live here too.

use can_protocol::{Database, E2eError, E2eReceiver, E2eSender, Frame, MessageDef};
use hil_core::{FrameKind, LoopStatus, OverrunCause, RxFrame};
use serde::Serialize;
use thiserror::Error;

/// The DBC lacks something the bench needs.
#[derive(Debug, Error)]
pub enum ProtocolError {
    /// A message is missing.
    #[error("the DBC has no message `{0}`, which the bench needs")]
    MissingMessage(&'static str),
    /// A signal is missing.
    #[error("DBC message `{message}` has no signal `{signal}`, which the bench needs")]
    MissingSignal {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
    },
    /// A command or telemetry message has no counter/CRC pair.
    #[error("DBC message `{0}` must carry E2E protection (signals `Counter` and `CRC`)")]
    Unprotected(&'static str),
}

/// What happened to received frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RxCounters {
    /// Frames received.
    pub frames: u64,
    /// TVC commands accepted.
    pub cmd_accepted: u64,
    /// Commands rejected for a bad CRC.
    pub bad_crc: u64,
    /// Commands rejected for a repeated or jumping counter.
    pub bad_counter: u64,
    /// Frames with an identifier the bench does not receive.
    pub unknown_id: u64,
    /// Frames of a known message with the wrong length.
    pub bad_dlc: u64,
    /// SYNC frames.
    pub sync: u64,
    /// SYNC counter gaps (SYNCs lost or repeated on the way).
    pub sync_gaps: u64,
}

/// Signal values of one EMA status frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EmaStatus {
    /// Stroke, mm.
    pub stroke_mm: f64,
    /// Stroke rate, mm/s.
    pub stroke_rate_mm_s: f64,
    /// Motor speed, rad/s.
    pub motor_speed_rad_s: f64,
    /// Motor torque, N·m.
    pub motor_torque_n_m: f64,
    /// Actuator force, N.
    pub force_n: f64,
}

const EMA_STATUS_SIGNALS: [&str; 5] = ["Stroke", "StrokeRate", "MotorSpeed", "MotorTorque", "Force"];
const EMA_STATUS_MESSAGES: [&str; 2] = ["EMA1_STATUS", "EMA2_STATUS"];

/// A received TVC command, deg.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TvcCommand {
    /// Pitch, deg.
    pub pitch_deg: f64,
    /// Yaw, deg.
    pub yaw_deg: f64,
}

/// Name-resolved view of the bench protocol.
#[derive(Debug)]
pub struct BenchProtocol {
    db: Database,
    sync: usize,
    sync_counter: usize,
    cmd: usize,
    cmd_pitch: usize,
    cmd_yaw: usize,
    state: usize,
    state_pitch: usize,
    state_yaw: usize,
    state_cycle: usize,
    status: [usize; 2],
    status_signals: [[usize; 5]; 2],
    cmd_e2e: E2eReceiver,
    state_e2e: E2eSender,
    status_e2e: [E2eSender; 2],
    status_every_cycles: u64,
    state_every_cycles: u64,
    last_sync_counter: Option<u8>,
    counters: RxCounters,
    tx_clamped: u64,
    /// TVC_LOOP, when the DBC has it: message, its four value signals, sender, period.
    loop_status: Option<LoopStatusMessage>,
}

/// The loop-health message (`TVC_LOOP`): optional in a user's DBC.
#[derive(Debug)]
struct LoopStatusMessage {
    index: usize,
    /// OverrunCount, ComputeTime, WakeLatency, LastOverrunCause.
    signals: [usize; 4],
    e2e: E2eSender,
    every_cycles: u64,
}

/// The signals of `TVC_LOOP`, in the order of [`LoopStatusMessage::signals`].
const LOOP_SIGNALS: [&str; 4] = ["OverrunCount", "ComputeTime", "WakeLatency", "LastOverrunCause"];

fn message(db: &Database, name: &'static str) -> Result<usize, ProtocolError> {
    db.message_index(name).ok_or(ProtocolError::MissingMessage(name))
}

fn signal(m: &MessageDef, message: &'static str, signal: &'static str) -> Result<usize, ProtocolError> {
    m.signal_index(signal).ok_or(ProtocolError::MissingSignal { message, signal })
}

fn protected(db: &Database, index: usize, name: &'static str) -> Result<(), ProtocolError> {
    db.messages[index].e2e.map(|_| ()).ok_or(ProtocolError::Unprotected(name))
}

/// Cycles between two sends of a message with this cycle time (at least every cycle).
fn every_cycles(m: &MessageDef, period_s: f64) -> u64 {
    let cycle_s = f64::from(m.cycle_time_ms.unwrap_or(0)) / 1000.0;
    ((cycle_s / period_s).round() as u64).max(1)
}

impl BenchProtocol {
    /// Resolve the bench's messages in `db`.
    pub fn new(db: Database, period_s: f64, max_counter_jump: u16) -> Result<Self, ProtocolError> {
        let sync = message(&db, "SYNC")?;
        let cmd = message(&db, "TVC_CMD")?;
        let state = message(&db, "TVC_STATE")?;
        let status = [message(&db, EMA_STATUS_MESSAGES[0])?, message(&db, EMA_STATUS_MESSAGES[1])?];
        for (index, name) in
            [(cmd, "TVC_CMD"), (state, "TVC_STATE"), (status[0], "EMA1_STATUS"), (status[1], "EMA2_STATUS")]
        {
            protected(&db, index, name)?;
        }
        let mut status_signals = [[0usize; 5]; 2];
        for k in 0..2 {
            for (j, name) in EMA_STATUS_SIGNALS.iter().enumerate() {
                status_signals[k][j] = signal(&db.messages[status[k]], EMA_STATUS_MESSAGES[k], name)?;
            }
        }
        let loop_status = match db.message_index("TVC_LOOP") {
            None => None,
            Some(index) => {
                protected(&db, index, "TVC_LOOP")?;
                let mut signals = [0usize; 4];
                for (slot, name) in signals.iter_mut().zip(LOOP_SIGNALS) {
                    *slot = signal(&db.messages[index], "TVC_LOOP", name)?;
                }
                let every_cycles = every_cycles(&db.messages[index], period_s);
                Some(LoopStatusMessage { index, signals, e2e: E2eSender::default(), every_cycles })
            }
        };
        Ok(BenchProtocol {
            loop_status,
            sync_counter: signal(&db.messages[sync], "SYNC", "SyncCounter")?,
            cmd_pitch: signal(&db.messages[cmd], "TVC_CMD", "PitchCmd")?,
            cmd_yaw: signal(&db.messages[cmd], "TVC_CMD", "YawCmd")?,
            state_pitch: signal(&db.messages[state], "TVC_STATE", "Pitch")?,
            state_yaw: signal(&db.messages[state], "TVC_STATE", "Yaw")?,
            state_cycle: signal(&db.messages[state], "TVC_STATE", "SimCycle")?,
            status_every_cycles: every_cycles(&db.messages[status[0]], period_s),
            state_every_cycles: every_cycles(&db.messages[state], period_s),
            sync,
            cmd,
            state,
            status,
            status_signals,
            cmd_e2e: E2eReceiver::new(max_counter_jump),
            state_e2e: E2eSender::default(),
            status_e2e: [E2eSender::default(); 2],
            last_sync_counter: None,
            counters: RxCounters::default(),
            tx_clamped: 0,
            db,
        })
    }

    /// The DBC in use.
    pub fn database(&self) -> &Database {
        &self.db
    }

    /// Receive counters.
    pub fn counters(&self) -> RxCounters {
        self.counters
    }

    /// Telemetry values clamped to their DBC range so far.
    pub fn tx_clamped(&self) -> u64 {
        self.tx_clamped
    }

    /// Classify and check one received frame; a valid command is returned.
    pub fn receive(&mut self, rx: &RxFrame) -> (FrameKind, Option<TvcCommand>) {
        self.counters.frames += 1;
        let frame = &rx.frame;
        let Some(index) = self.db.index_of_id(frame.id()) else {
            self.counters.unknown_id += 1;
            return (FrameKind::Other, None);
        };
        if index != self.sync && index != self.cmd {
            // Our own telemetry IDs coming back from another node: not ours to receive.
            self.counters.unknown_id += 1;
            return (FrameKind::Other, None);
        }
        let m = &self.db.messages[index];
        if frame.len() != m.len {
            self.counters.bad_dlc += 1;
            return (FrameKind::Other, None);
        }
        if index == self.sync {
            self.counters.sync += 1;
            let counter = m.signals[self.sync_counter].decode_raw(frame.data()) as u8;
            if let Some(last) = self.last_sync_counter {
                if counter != last.wrapping_add(1) {
                    self.counters.sync_gaps += 1;
                }
            }
            self.last_sync_counter = Some(counter);
            return (FrameKind::Sync, None);
        }
        match self.cmd_e2e.check(m, frame) {
            Ok(()) => {}
            Err(E2eError::BadCrc { .. }) => {
                self.counters.bad_crc += 1;
                return (FrameKind::Other, None);
            }
            Err(E2eError::RepeatedCounter(_)) | Err(E2eError::CounterJump { .. }) => {
                self.counters.bad_counter += 1;
                return (FrameKind::Other, None);
            }
        }
        self.counters.cmd_accepted += 1;
        let command = TvcCommand {
            pitch_deg: m.signals[self.cmd_pitch].decode(frame.data()),
            yaw_deg: m.signals[self.cmd_yaw].decode(frame.data()),
        };
        (FrameKind::Command, Some(command))
    }

    /// Queue this cycle's telemetry: EMA statuses when due, the loop's health when due and
    /// asked for (`loop_status`), then TVC_STATE (always last).
    pub fn telemetry(
        &mut self,
        cycle: u64,
        pitch_deg: f64,
        yaw_deg: f64,
        status: &[EmaStatus; 2],
        loop_status: Option<&LoopStatus>,
        out: &mut impl FnMut(Frame),
    ) {
        if let (Some(l), Some(health)) = (self.loop_status.as_mut(), loop_status) {
            if cycle.is_multiple_of(l.every_cycles) {
                let m = &self.db.messages[l.index];
                let mut frame = m.new_frame();
                let us = |ns: u64| (ns / 1000).min(0xFFFF);
                let cause = match health.last_overrun_cause {
                    None => 0,
                    Some(OverrunCause::LateWakeup) => 1,
                    Some(OverrunCause::Compute) => 2,
                };
                let raw = [health.overruns.min(0xFFFF), us(health.last_compute_ns), us(health.wake_latency_ns), cause];
                for (j, value) in raw.into_iter().enumerate() {
                    m.signals[l.signals[j]].encode_raw(frame.data_mut(), value);
                }
                l.e2e.seal(m, &mut frame);
                out(frame);
            }
        }
        if cycle.is_multiple_of(self.status_every_cycles) {
            for (k, s) in status.iter().enumerate() {
                let m = &self.db.messages[self.status[k]];
                let mut frame = m.new_frame();
                let values = [s.stroke_mm, s.stroke_rate_mm_s, s.motor_speed_rad_s, s.motor_torque_n_m, s.force_n];
                for (j, value) in values.iter().enumerate() {
                    if m.signals[self.status_signals[k][j]].encode(frame.data_mut(), *value) {
                        self.tx_clamped += 1;
                    }
                }
                self.status_e2e[k].seal(m, &mut frame);
                out(frame);
            }
        }
        if cycle.is_multiple_of(self.state_every_cycles) {
            let m = &self.db.messages[self.state];
            let mut frame = m.new_frame();
            let data = frame.data_mut();
            let clamped =
                [m.signals[self.state_pitch].encode(data, pitch_deg), m.signals[self.state_yaw].encode(data, yaw_deg)];
            m.signals[self.state_cycle].encode_raw(data, cycle & 0xFFFF);
            self.tx_clamped += clamped.iter().filter(|c| **c).count() as u64;
            self.state_e2e.seal(m, &mut frame);
            out(frame);
        }
    }
}
