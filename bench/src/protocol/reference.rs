//! The bench's side of the reference protocol (`tvc_bench.dbc`): messages and
//! signals are looked up by name once, at start, and kept as indices, so the loop
//! never searches by string. What each sent signal carries is a name of the signal
//! catalogue ([`crate::signals`]), resolved at start too.

use can_protocol::{CanId, Database, E2eReceiver, E2eSender, Frame, MessageDef};
use hil_core::{FrameKind, OverrunCause, RxFrame};

use super::landing::{VehicleCmdMessage, LANDING_MESSAGES};
use super::{
    e2e_accepts, every_cycles, vehicle_cmd_accepts, Inbound, Inbounds, Protocol, ProtocolError, RxCounters, TvcCommand,
};
use crate::signals::{resolve_all, SignalRef, Snapshot};

const EMA_STATUS_SIGNALS: [&str; 5] = ["Stroke", "StrokeRate", "MotorSpeed", "MotorTorque", "Force"];
const EMA_STATUS_MESSAGES: [&str; 2] = ["EMA1_STATUS", "EMA2_STATUS"];
/// What each EMA*_STATUS signal carries, in [`EMA_STATUS_SIGNALS`] order.
const EMA_STATUS_VALUES: [[&str; 5]; 2] = [
    [
        "ema1.stroke_meas_mm",
        "ema1.stroke_rate_mm_s",
        "ema1.motor_speed_true_rad_s",
        "ema1.motor_torque_n_m",
        "ema1.force_true_n",
    ],
    [
        "ema2.stroke_meas_mm",
        "ema2.stroke_rate_mm_s",
        "ema2.motor_speed_true_rad_s",
        "ema2.motor_torque_n_m",
        "ema2.force_true_n",
    ],
];
/// What EMA*_FEEDBACK's ResolverAngle, MotorSpeed and Stroke and EMA*_PHASES' CurrentA,
/// CurrentB, CurrentC and Load carry: what the board's sensors read.
const BOARD_FEEDBACK_VALUES: [[&str; 3]; 2] = [
    ["ema1.resolver_meas_rad", "ema1.motor_speed_meas_rad_s", "ema1.stroke_meas_mm"],
    ["ema2.resolver_meas_rad", "ema2.motor_speed_meas_rad_s", "ema2.stroke_meas_mm"],
];
/// What EMA*_FEEDBACK's optional Trips carries: the board's latched protection trips.
const BOARD_TRIPS_VALUES: [&str; 2] = ["ema1.trip_flags", "ema2.trip_flags"];
const BOARD_PHASES_VALUES: [[&str; 4]; 2] = [
    ["ema1.phase_a_current_meas_a", "ema1.phase_b_current_meas_a", "ema1.phase_c_current_meas_a", "ema1.force_meas_n"],
    ["ema2.phase_a_current_meas_a", "ema2.phase_b_current_meas_a", "ema2.phase_c_current_meas_a", "ema2.force_meas_n"],
];
/// What TVC_STATE's Pitch and Yaw carry: the deflection the EMA controllers recover from
/// their transducers.
const STATE_VALUES: [&str; 2] = ["gimbal.pitch_meas_deg", "gimbal.yaw_meas_deg"];

/// Name-resolved view of the reference protocol.
#[derive(Debug)]
pub struct ReferenceProtocol {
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
    /// FAULT_CMD and its FaultIndex and Active signals, when the DBC has it.
    fault_cmd: Option<(usize, usize, usize)>,
    /// TVC_STATE's `Watchdog` flag, when the DBC has it.
    state_watchdog: Option<usize>,
    status: [usize; 2],
    status_signals: [[usize; 5]; 2],
    status_values: [[SignalRef; 5]; 2],
    state_values: [SignalRef; 2],
    cmd_e2e: E2eReceiver,
    state_e2e: E2eSender,
    /// The ema_controller cut point's messages, when the DBC has them: per actuator the
    /// board's demand (message, TorqueDemand, E2E check) and the simulator's feedback.
    demand: [Option<(usize, usize, E2eReceiver)>; 2],
    /// The drive_voltage cut point's demand: message, Vd, Vq, E2E check.
    voltage: [Option<(usize, [usize; 2], E2eReceiver)>; 2],
    feedback: [Option<BoardFeedback>; 2],
    status_e2e: [E2eSender; 2],
    status_every_cycles: u64,
    state_every_cycles: u64,
    last_sync_counter: Option<u8>,
    counters: RxCounters,
    tx_clamped: u64,
    /// TVC_LOOP, when the DBC has it: message, its four value signals, sender, period.
    loop_status: Option<LoopStatusMessage>,
    /// The vehicle frames (`VEH_*`, in [`VEHICLE_MESSAGES`] then [`LANDING_MESSAGES`] order),
    /// each when the DBC has it, with its gate.
    vehicle: [Option<(VehicleMessage, Gate)>; ALL_VEHICLE_MESSAGES],
    /// TVC_VEHICLE_CMD, when the DBC has it.
    vehicle_cmd: Option<VehicleCmdMessage>,
}

/// The vehicle messages with the landing ones.
const ALL_VEHICLE_MESSAGES: usize = VEHICLE_MESSAGES.len() + LANDING_MESSAGES.len();
/// The most value signals a vehicle message has (VEH_LANDING's).
const MAX_VEHICLE_SIGNALS: usize = 8;

/// The vehicle messages and their value signals (at most [`MAX_VEHICLE_SIGNALS`] each, each
/// with the catalogue signal it carries), in sending order, and when each is sent (besides
/// its cycle time).
pub(super) type VehicleSignals = &'static [(&'static str, &'static str)];
pub(super) type Gate = fn(&Snapshot) -> bool;
const VEHICLE_MESSAGES: [(&str, VehicleSignals, Gate); 10] = [
    (
        "VEH_IMU_RATE",
        &[
            ("RateX", "vehicle.imu_rate_x_meas_rad_s"),
            ("RateY", "vehicle.imu_rate_y_meas_rad_s"),
            ("RateZ", "vehicle.imu_rate_z_meas_rad_s"),
        ],
        |s| !s.gnc.gyro_dropout,
    ),
    (
        "VEH_IMU_ACCEL",
        &[
            ("SpecForceX", "vehicle.imu_specific_force_x_meas_m_s2"),
            ("SpecForceY", "vehicle.imu_specific_force_y_meas_m_s2"),
            ("SpecForceZ", "vehicle.imu_specific_force_z_meas_m_s2"),
        ],
        |s| !s.gnc.accel_dropout,
    ),
    (
        "VEH_ATTITUDE",
        &[
            ("QuatW", "vehicle.quat_w"),
            ("QuatX", "vehicle.quat_x"),
            ("QuatY", "vehicle.quat_y"),
            ("QuatZ", "vehicle.quat_z"),
        ],
        |_| true,
    ),
    (
        "VEH_NAV_POS",
        &[("PosX", "vehicle.position_x_m"), ("PosY", "vehicle.position_y_m"), ("PosZ", "vehicle.position_z_m")],
        |_| true,
    ),
    (
        "VEH_NAV_VEL",
        &[("VelX", "vehicle.velocity_x_m_s"), ("VelY", "vehicle.velocity_y_m_s"), ("VelZ", "vehicle.velocity_z_m_s")],
        |_| true,
    ),
    (
        "VEH_ENGINE",
        &[
            ("GimbalPitch", "gimbal.pitch_true_deg"),
            ("GimbalYaw", "gimbal.yaw_true_deg"),
            ("Thrust", "vehicle.thrust_n"),
            ("PropellantMass", "vehicle.propellant_kg"),
        ],
        |_| true,
    ),
    (
        "VEH_SLOSH",
        &[
            ("Tank1AngleY", "vehicle.slosh1_y_deg"),
            ("Tank1AngleZ", "vehicle.slosh1_z_deg"),
            ("Tank2AngleY", "vehicle.slosh2_y_deg"),
            ("Tank2AngleZ", "vehicle.slosh2_z_deg"),
        ],
        |_| true,
    ),
    // After the others, so that adding them moved no other message's phase; only when the
    // IMU is modelled or an altimeter fitted, so that other configurations send what they did.
    (
        "VEH_TRUTH_RATE",
        &[("RateX", "vehicle.rate_x_rad_s"), ("RateY", "vehicle.rate_y_rad_s"), ("RateZ", "vehicle.rate_z_rad_s")],
        |s| s.gnc.imu_modelled,
    ),
    (
        "VEH_TRUTH_ACCEL",
        &[
            ("SpecForceX", "vehicle.specific_force_x_m_s2"),
            ("SpecForceY", "vehicle.specific_force_y_m_s2"),
            ("SpecForceZ", "vehicle.specific_force_z_m_s2"),
        ],
        |s| s.gnc.imu_modelled,
    ),
    (
        "VEH_ALTIMETER",
        &[("Height", "vehicle.altimeter_height_meas_m"), ("Valid", "vehicle.altimeter_meas_valid")],
        |s| s.gnc.altimeter_fitted,
    ),
];
/// Index of `VEH_ATTITUDE` in [`VEHICLE_MESSAGES`].
const ATTITUDE: usize = 2;

/// The measurements an EMA board gets at the ema_controller cut point (EMA*_FEEDBACK and
/// EMA*_PHASES), resolved in the DBC.
#[derive(Debug)]
struct BoardFeedback {
    feedback: usize,
    /// ResolverAngle, MotorSpeed, Stroke.
    feedback_signals: [usize; 3],
    feedback_values: [SignalRef; 3],
    /// Trips, when the DBC has it.
    trips: Option<(usize, SignalRef)>,
    feedback_e2e: E2eSender,
    phases: usize,
    /// CurrentA, CurrentB, CurrentC, Load.
    phases_signals: [usize; 4],
    phases_values: [SignalRef; 4],
    phases_e2e: E2eSender,
}

/// One vehicle message resolved in the DBC: optional in a user's DBC, like `TVC_LOOP`.
#[derive(Debug)]
struct VehicleMessage {
    index: usize,
    /// The value signals in [`VEHICLE_MESSAGES`] order, and what each carries; the first
    /// `count` are used.
    signals: [(usize, Option<SignalRef>); MAX_VEHICLE_SIGNALS],
    count: usize,
    /// Sealed with counter and CRC when the DBC defines them for this message.
    e2e: Option<E2eSender>,
    every_cycles: u64,
    /// Sent when `cycle % every_cycles == phase`: the slower messages are spread over the
    /// cycles without EMA status frames, so that no cycle's burst outlasts a 1 ms period on a
    /// 1 Mbit/s bus.
    phase: u64,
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

impl ReferenceProtocol {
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
        let mut vehicle: [Option<(VehicleMessage, Gate)>; ALL_VEHICLE_MESSAGES] = Default::default();
        for (slot, &(name, names, gate)) in vehicle.iter_mut().zip(VEHICLE_MESSAGES.iter().chain(&LANDING_MESSAGES)) {
            let Some(index) = db.message_index(name) else { continue };
            let m = &db.messages[index];
            let mut signals = [(0usize, None); MAX_VEHICLE_SIGNALS];
            for (j, &(signal_name, value)) in names.iter().enumerate() {
                signals[j] = (signal(m, name, signal_name)?, SignalRef::find(value));
            }
            let vm = VehicleMessage {
                index,
                signals,
                count: names.len(),
                e2e: m.e2e.map(|_| E2eSender::default()),
                every_cycles: every_cycles(m, period_s),
                phase: 0,
            };
            *slot = Some((vm, gate));
        }
        let status_every = every_cycles(&db.messages[status[0]], period_s);
        let mut next_phase = 1u64;
        for (vm, _) in vehicle.iter_mut().flatten().filter(|(vm, _)| vm.every_cycles > 1) {
            while status_every > 1 && next_phase.is_multiple_of(status_every) {
                next_phase += 1;
            }
            vm.phase = next_phase % vm.every_cycles;
            next_phase += 1;
        }
        let mut demand: [Option<(usize, usize, E2eReceiver)>; 2] = [None, None];
        let mut voltage: [Option<(usize, [usize; 2], E2eReceiver)>; 2] = [None, None];
        for (k, name) in ["EMA1_VOLTAGE", "EMA2_VOLTAGE"].into_iter().enumerate() {
            if let Some(i) = db.message_index(name) {
                protected(&db, i, name)?;
                let m = &db.messages[i];
                voltage[k] =
                    Some((i, [signal(m, name, "Vd")?, signal(m, name, "Vq")?], E2eReceiver::new(max_counter_jump)));
            }
        }
        let mut feedback: [Option<BoardFeedback>; 2] = [None, None];
        for k in 0..2 {
            let names =
                [["EMA1_DEMAND", "EMA1_FEEDBACK", "EMA1_PHASES"], ["EMA2_DEMAND", "EMA2_FEEDBACK", "EMA2_PHASES"]][k];
            if let Some(i) = db.message_index(names[0]) {
                protected(&db, i, names[0])?;
                demand[k] =
                    Some((i, signal(&db.messages[i], names[0], "TorqueDemand")?, E2eReceiver::new(max_counter_jump)));
            }
            if let (Some(f), Some(p)) = (db.message_index(names[1]), db.message_index(names[2])) {
                protected(&db, f, names[1])?;
                protected(&db, p, names[2])?;
                let fm = &db.messages[f];
                let pm = &db.messages[p];
                feedback[k] = Some(BoardFeedback {
                    feedback: f,
                    feedback_signals: [
                        signal(fm, names[1], "ResolverAngle")?,
                        signal(fm, names[1], "MotorSpeed")?,
                        signal(fm, names[1], "Stroke")?,
                    ],
                    feedback_values: resolve_all(BOARD_FEEDBACK_VALUES[k]),
                    trips: fm
                        .signals
                        .iter()
                        .position(|s| s.name == "Trips")
                        .zip(SignalRef::find(BOARD_TRIPS_VALUES[k])),
                    feedback_e2e: E2eSender::default(),
                    phases: p,
                    phases_signals: [
                        signal(pm, names[2], "CurrentA")?,
                        signal(pm, names[2], "CurrentB")?,
                        signal(pm, names[2], "CurrentC")?,
                        signal(pm, names[2], "Load")?,
                    ],
                    phases_values: resolve_all(BOARD_PHASES_VALUES[k]),
                    phases_e2e: E2eSender::default(),
                });
            }
        }
        Ok(ReferenceProtocol {
            status_values: EMA_STATUS_VALUES.map(resolve_all),
            state_values: resolve_all(STATE_VALUES),
            demand,
            voltage,
            feedback,
            loop_status,
            vehicle,
            vehicle_cmd: VehicleCmdMessage::resolve(&db, max_counter_jump)?,
            sync_counter: signal(&db.messages[sync], "SYNC", "SyncCounter")?,
            cmd_pitch: signal(&db.messages[cmd], "TVC_CMD", "PitchCmd")?,
            cmd_yaw: signal(&db.messages[cmd], "TVC_CMD", "YawCmd")?,
            state_pitch: signal(&db.messages[state], "TVC_STATE", "Pitch")?,
            state_yaw: signal(&db.messages[state], "TVC_STATE", "Yaw")?,
            state_cycle: signal(&db.messages[state], "TVC_STATE", "SimCycle")?,
            state_watchdog: db.messages[state].signal_index("Watchdog"),
            fault_cmd: match db.message_index("FAULT_CMD") {
                None => None,
                Some(i) => Some((
                    i,
                    signal(&db.messages[i], "FAULT_CMD", "FaultIndex")?,
                    signal(&db.messages[i], "FAULT_CMD", "Active")?,
                )),
            },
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

    /// Classify and check one received frame; what a valid one asks is returned.
    fn receive_one(&mut self, rx: &RxFrame) -> (FrameKind, Option<Inbound>) {
        self.counters.frames += 1;
        let frame = &rx.frame;
        let Some(index) = self.db.index_of_id(frame.id()) else {
            self.counters.unknown_id += 1;
            return (FrameKind::Other, None);
        };
        let fault_cmd = self.fault_cmd.filter(|(i, _, _)| *i == index);
        let demand = self.demand.iter().position(|d| d.as_ref().is_some_and(|(i, _, _)| *i == index));
        let voltage = self.voltage.iter().position(|d| d.as_ref().is_some_and(|(i, _, _)| *i == index));
        let vehicle_cmd = self.vehicle_cmd.as_ref().is_some_and(|v| v.index == index);
        if index != self.sync
            && index != self.cmd
            && fault_cmd.is_none()
            && demand.is_none()
            && voltage.is_none()
            && !vehicle_cmd
        {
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
        if let Some(k) = demand {
            let Some((_, torque, e2e)) = self.demand[k].as_mut() else { return (FrameKind::Other, None) };
            if !e2e_accepts(e2e, m, frame, &mut self.counters) {
                return (FrameKind::Other, None);
            }
            self.counters.demand_accepted += 1;
            let torque_n_m = m.signals[*torque].decode(frame.data());
            return (FrameKind::Command, Some(Inbound::TorqueDemand { actuator: k, torque_n_m }));
        }
        if let Some(k) = voltage {
            let Some((_, signals, e2e)) = self.voltage[k].as_mut() else { return (FrameKind::Other, None) };
            if !e2e_accepts(e2e, m, frame, &mut self.counters) {
                return (FrameKind::Other, None);
            }
            self.counters.demand_accepted += 1;
            let volts_dq = [m.signals[signals[0]].decode(frame.data()), m.signals[signals[1]].decode(frame.data())];
            return (FrameKind::Command, Some(Inbound::VoltageDemand { actuator: k, volts_dq }));
        }
        if let Some(v) = self.vehicle_cmd.as_mut().filter(|_| vehicle_cmd) {
            if !vehicle_cmd_accepts(&mut v.e2e, m, frame, &mut self.counters) {
                return (FrameKind::Other, None);
            }
            return (FrameKind::Command, Some(v.decode(m, frame)));
        }
        if let Some((_, fault_index, active)) = fault_cmd {
            self.counters.fault_cmds += 1;
            let index = m.signals[fault_index].decode_raw(frame.data()) as u8;
            let active = m.signals[active].decode_raw(frame.data()) != 0;
            return (FrameKind::Other, Some(Inbound::Fault { index, active }));
        }
        if !e2e_accepts(&mut self.cmd_e2e, m, frame, &mut self.counters) {
            return (FrameKind::Other, None);
        }
        self.counters.cmd_accepted += 1;
        let command = TvcCommand {
            pitch_deg: m.signals[self.cmd_pitch].decode(frame.data()),
            yaw_deg: m.signals[self.cmd_yaw].decode(frame.data()),
        };
        (FrameKind::Command, Some(Inbound::Command(command)))
    }

    /// Queue actuator `k`'s board feedback (EMA*_FEEDBACK, EMA*_PHASES) for a board at its
    /// cut point (every cycle; before the telemetry).
    fn board_feedback(&mut self, k: usize, snapshot: &Snapshot, out: &mut dyn FnMut(Frame)) {
        let Some(fb) = self.feedback[k].as_mut() else { return };
        let m = &self.db.messages[fb.feedback];
        let mut frame = m.new_frame();
        for (&signal, value) in
            fb.feedback_signals.iter().zip(&fb.feedback_values).chain(fb.trips.iter().map(|(s, v)| (s, v)))
        {
            self.tx_clamped += u64::from(m.signals[signal].encode(frame.data_mut(), value.value(snapshot)));
        }
        fb.feedback_e2e.seal(m, &mut frame);
        out(frame);
        let m = &self.db.messages[fb.phases];
        let mut frame = m.new_frame();
        for (&signal, value) in fb.phases_signals.iter().zip(&fb.phases_values) {
            self.tx_clamped += u64::from(m.signals[signal].encode(frame.data_mut(), value.value(snapshot)));
        }
        fb.phases_e2e.seal(m, &mut frame);
        out(frame);
    }

    /// Queue the vehicle frames due this cycle (call before `telemetry`, which sends TVC_STATE last).
    ///
    /// Each `VEH_*` message of the DBC goes out when `cycle` is a multiple of its
    /// `GenMsgCycleTime` in periods, in table order (IMU rate, IMU specific force, attitude,
    /// position, velocity, engine, slosh, the IMU's truth, the altimeter); messages the DBC
    /// lacks are not sent, nor an IMU frame whose triad has dropped out, nor the IMU's truth
    /// unless the IMU is modelled, nor the altimeter's frame unless one is fitted. Values outside
    /// the DBC range are clamped and counted in [`tx_clamped`](Self::tx_clamped), except a
    /// quaternion component that rounds to +1, which the Q15 format cannot hold: it is sent as
    /// the largest code without counting. The quaternion goes out with w >= 0.
    pub(crate) fn vehicle_frames(&mut self, snapshot: &Snapshot, out: &mut dyn FnMut(Frame)) {
        let cycle = snapshot.cycle;
        for (k, slot) in self.vehicle.iter_mut().enumerate() {
            let Some((vm, gate)) = slot.as_mut() else { continue };
            if cycle % vm.every_cycles != vm.phase || !gate(snapshot) {
                continue;
            }
            let m = &self.db.messages[vm.index];
            let mut frame = m.new_frame();
            for &(signal_index, source) in &vm.signals[..vm.count] {
                let value = source.map_or(0.0, |v| v.value(snapshot));
                let s = &m.signals[signal_index];
                let value = if k == ATTITUDE && value > s.max && value < 1.0 + 0.5 * s.factor { s.max } else { value };
                if s.encode(frame.data_mut(), value) {
                    self.tx_clamped += 1;
                }
            }
            if let Some(e2e) = vm.e2e.as_mut() {
                e2e.seal(m, &mut frame);
            }
            out(frame);
        }
    }

    /// Queue this cycle's telemetry: the loop's health when due and known (realtime runs),
    /// EMA statuses when due, then TVC_STATE (always last).
    fn telemetry(&mut self, snapshot: &Snapshot, out: &mut dyn FnMut(Frame)) {
        let cycle = snapshot.cycle;
        if let (Some(l), Some(health)) = (self.loop_status.as_mut(), snapshot.loop_status.as_ref()) {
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
            for k in 0..2 {
                let m = &self.db.messages[self.status[k]];
                let mut frame = m.new_frame();
                for (j, value) in self.status_values[k].iter().enumerate() {
                    if m.signals[self.status_signals[k][j]].encode(frame.data_mut(), value.value(snapshot)) {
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
            let [pitch, yaw] = self.state_values.map(|v| v.value(snapshot));
            let clamped =
                [m.signals[self.state_pitch].encode(data, pitch), m.signals[self.state_yaw].encode(data, yaw)];
            m.signals[self.state_cycle].encode_raw(data, cycle & 0xFFFF);
            if let Some(w) = self.state_watchdog {
                m.signals[w].encode_raw(data, u64::from(snapshot.watchdog_tripped));
            }
            self.tx_clamped += clamped.iter().filter(|c| **c).count() as u64;
            self.state_e2e.seal(m, &mut frame);
            out(frame);
        }
    }
}

impl Protocol for ReferenceProtocol {
    fn receive(&mut self, rx: &RxFrame) -> (FrameKind, Inbounds) {
        let (kind, inbound) = self.receive_one(rx);
        (kind, inbound.map_or_else(Inbounds::default, Inbounds::one))
    }

    /// The vehicle frames (with a vehicle), each board's feedback at its cut point, the
    /// EMA statuses and loop health when due, TVC_STATE last.
    fn transmit(&mut self, snapshot: &Snapshot, out: &mut dyn FnMut(Frame)) {
        if snapshot.vehicle.is_some() {
            self.vehicle_frames(snapshot, out);
        }
        for k in 0..2 {
            if snapshot.at_board[k] {
                self.board_feedback(k, snapshot, out);
            }
        }
        self.telemetry(snapshot, out);
    }

    fn counters(&self) -> RxCounters {
        self.counters
    }

    fn tx_clamped(&self) -> u64 {
        self.tx_clamped
    }

    fn database(&self) -> &Database {
        &self.db
    }

    fn fd_message(&self) -> Option<&str> {
        self.db.messages.iter().find(|m| m.fd).map(|m| m.name.as_str())
    }

    /// SYNC and TVC_CMD.
    fn periodic_rx(&self) -> Vec<(CanId, String)> {
        ["SYNC", "TVC_CMD"].iter().filter_map(|name| self.db.message(name).map(|m| (m.id, m.name.clone()))).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use can_protocol::TVC_BENCH_DBC;
    use vehicle_loop::sensors::{AltimeterReading, ImuReading};
    use vehicle_loop::vehicle::VehicleOutputs;

    use crate::signals::GncMeasurements;

    const PERIOD_S: f64 = 0.001;

    fn protocol_from(text: &str, period_s: f64) -> ReferenceProtocol {
        ReferenceProtocol::new(Database::from_dbc_str(text).expect("DBC loads"), period_s, 2).expect("resolves")
    }

    fn protocol() -> ReferenceProtocol {
        protocol_from(TVC_BENCH_DBC, PERIOD_S)
    }

    /// The shipped DBC without the named messages (their BO_ block and every CM_/BA_ line
    /// about them).
    fn without(names: &[&str]) -> String {
        let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
        let ids: Vec<u32> = names.iter().map(|n| db.message(n).expect(n).id.raw()).collect();
        let mut out = String::new();
        let mut skipping = false;
        for line in TVC_BENCH_DBC.lines() {
            let mut tokens = line.split_whitespace();
            if tokens.next() == Some("BO_") {
                let name = tokens.nth(1).unwrap_or("").trim_end_matches(':');
                skipping = names.contains(&name);
            }
            if skipping {
                if line.trim().is_empty() {
                    skipping = false;
                }
                continue;
            }
            if ids.iter().any(|id| line.contains(&format!("BO_ {id} ")) || line.contains(&format!("SG_ {id} "))) {
                continue;
            }
            out.push_str(line);
            out.push('\n');
        }
        out
    }

    /// A vehicle's outputs with the true gimbal angles: what the vehicle frames carry.
    #[derive(Clone, Copy, Debug, Default)]
    struct VehicleSample {
        outputs: VehicleOutputs,
        gimbal_deg: [f64; 2],
        gnc: GncMeasurements,
    }

    fn vehicle_at(attitude_wb: [f64; 4]) -> VehicleSample {
        VehicleSample { outputs: VehicleOutputs { attitude_wb, ..VehicleOutputs::default() }, ..Default::default() }
    }

    fn sample() -> VehicleSample {
        let q = [0.98, 0.05, -0.17, 0.09];
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        let slosh_deg: [[f64; 2]; 2] = [[1.234, -2.3456], [-300.0, 0.0041]];
        VehicleSample {
            outputs: VehicleOutputs {
                rate_b_rad_s: [0.12345, -1.98765, 3.2],
                specific_force_b_m_s2: [38.1234, -0.0049, -65.5],
                attitude_wb: q.map(|v| v / n),
                position_w_m: [1234.567, -9876.543, 0.004],
                velocity_w_m_s: [345.6789, -1000.0004, -0.0007],
                thrust_n: 40123.4,
                propellant_kg: 2345.67,
                slosh_rad: slosh_deg.map(|a| a.map(f64::to_radians)),
                ..VehicleOutputs::default()
            },
            gimbal_deg: [-5.4321, 3.2109],
            // An IMU that reads a little off the truth, and an altimeter.
            gnc: GncMeasurements {
                imu: ImuReading {
                    rate_rad_s: [0.12455, -1.98975, 3.2],
                    specific_force_m_s2: [38.1734, 0.0051, -65.53],
                },
                imu_modelled: true,
                altimeter: AltimeterReading { height_m: 1234.5678, valid: true },
                altimeter_true_m: 1234.5,
                altimeter_fitted: true,
                ..GncMeasurements::default()
            },
        }
    }

    fn snapshot(cycle: u64, v: &VehicleSample) -> Snapshot {
        Snapshot {
            cycle,
            vehicle: Some(v.outputs),
            gnc: v.gnc,
            gimbal_true_rad: v.gimbal_deg.map(f64::to_radians),
            ..Snapshot::default()
        }
    }

    /// (message, signal, value) of every vehicle signal of `v`, read through the catalogue.
    fn expected(v: &VehicleSample) -> Vec<(&'static str, &'static str, f64)> {
        let s = snapshot(0, v);
        let mut out = Vec::new();
        for (message, names, _) in VEHICLE_MESSAGES {
            for (name, value) in names {
                out.push((message, *name, SignalRef::find(value).unwrap().value(&s)));
            }
        }
        out
    }

    fn frames(p: &mut ReferenceProtocol, cycle: u64, v: &VehicleSample) -> Vec<Frame> {
        let mut out = Vec::new();
        p.vehicle_frames(&snapshot(cycle, v), &mut |f| out.push(f));
        out
    }

    /// Every vehicle frame over one period of the slowest message (cycles 0..10).
    fn one_round(p: &mut ReferenceProtocol, v: &VehicleSample) -> Vec<Frame> {
        (0..10).flat_map(|cycle| frames(p, cycle, v)).collect()
    }

    fn name_of(p: &ReferenceProtocol, f: &Frame) -> &'static str {
        let m = &p.database().messages[p.database().index_of_id(f.id()).expect("a DBC message")];
        VEHICLE_MESSAGES.iter().find(|(n, _, _)| *n == m.name).expect("a vehicle message").0
    }

    #[test]
    fn encoded_values_decode_within_half_an_lsb() {
        let mut p = protocol();
        let v = sample();
        let sent = one_round(&mut p, &v);
        let slow: Vec<_> = sent.iter().filter(|f| f.id().raw() >= 0x223).collect();
        assert_eq!(slow.len(), 7, "every slow vehicle message once in 10 cycles");
        assert_eq!(p.tx_clamped(), 0);
        for (message, signal, value) in expected(&v) {
            let m = p.database().message(message).unwrap();
            let f = sent.iter().find(|f| f.id() == m.id).unwrap_or_else(|| panic!("{message} not sent"));
            let s = m.signal(signal).unwrap();
            let got = s.decode(f.data());
            assert!((got - value).abs() <= 0.5 * s.factor * (1.0 + 1e-9), "{message}.{signal}: {got} for {value}");
        }
        // The 21-bit signals really use their upper bits (sign and magnitude across bytes).
        let m = p.database().message("VEH_NAV_VEL").unwrap();
        let f = sent.iter().find(|f| f.id() == m.id).unwrap();
        assert_eq!(m.signal("VelY").unwrap().decode_raw(f.data()), (-1_000_000i64 as u64) & 0x1F_FFFF);
    }

    /// Fast messages every cycle; each slower one once per its cycle time, at a fixed phase,
    /// and (where the rates allow) never in a cycle that carries the EMA status frames.
    #[test]
    fn rates_come_from_the_cycle_times_and_the_slow_ones_avoid_the_status_cycles() {
        for (period_s, slow_every, status_every) in [(0.001, 10u64, 5u64), (0.002, 5, 3), (0.02, 1, 1)] {
            let mut p = protocol_from(TVC_BENCH_DBC, period_s);
            let v = sample();
            let fast = ["VEH_IMU_RATE", "VEH_IMU_ACCEL", "VEH_ATTITUDE"];
            let mut seen: std::collections::BTreeMap<&str, Vec<u64>> = Default::default();
            for cycle in 0..60 {
                let names: Vec<_> = frames(&mut p, cycle, &v).iter().map(|f| name_of(&p, f)).collect();
                assert_eq!(&names[..3], &fast, "period {period_s} s, cycle {cycle}");
                for name in &names[3..] {
                    seen.entry(name).or_default().push(cycle);
                }
            }
            assert_eq!(seen.len(), 7, "period {period_s}: {seen:?}");
            for (name, cycles) in &seen {
                assert!(cycles.windows(2).all(|w| w[1] - w[0] == slow_every), "{name} at {cycles:?}");
                if period_s == 0.001 {
                    assert!(cycles.iter().all(|c| c % status_every != 0), "{name} shares a status cycle: {cycles:?}");
                }
            }
        }
    }

    /// The IMU frames carry the IMU's reading and the truth frames the truth (each within
    /// half an LSB); the truth and altimeter frames go out only when the IMU is modelled or
    /// an altimeter fitted; a dropped-out triad's frame is not sent, the other triad's is.
    #[test]
    fn the_gnc_frames_follow_what_is_configured_and_what_drops_out() {
        let mut p = protocol();
        let v = sample();
        let sent = one_round(&mut p, &v);
        let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
        let value = |message: &str, signal: &str| {
            let m = db.message(message).unwrap();
            let f = sent.iter().find(|f| f.id() == m.id).unwrap_or_else(|| panic!("{message} not sent"));
            (m.signal(signal).unwrap().decode(f.data()), m.signal(signal).unwrap().factor)
        };
        for (j, (rate, force)) in
            [("RateX", "SpecForceX"), ("RateY", "SpecForceY"), ("RateZ", "SpecForceZ")].into_iter().enumerate()
        {
            for (message, signal, want) in [
                ("VEH_IMU_RATE", rate, v.gnc.imu.rate_rad_s[j]),
                ("VEH_TRUTH_RATE", rate, v.outputs.rate_b_rad_s[j]),
                ("VEH_IMU_ACCEL", force, v.gnc.imu.specific_force_m_s2[j]),
                ("VEH_TRUTH_ACCEL", force, v.outputs.specific_force_b_m_s2[j]),
            ] {
                let (got, lsb) = value(message, signal);
                assert!((got - want).abs() <= 0.5 * lsb * (1.0 + 1e-9), "{message}.{signal}: {got} for {want}");
            }
        }
        assert!((value("VEH_ALTIMETER", "Height").0 - 1234.5678).abs() <= 0.005 + 1e-9);
        assert_eq!(value("VEH_ALTIMETER", "Valid").0, 1.0);

        let mut bare = sample();
        bare.gnc.imu_modelled = false;
        bare.gnc.altimeter_fitted = false;
        let mut p = protocol();
        let names: Vec<_> = one_round(&mut p, &bare).iter().map(|f| name_of(&p, f)).collect();
        assert_eq!(names.len(), 3 * 10 + 4, "{names:?}");
        assert!(names.iter().all(|n| !n.starts_with("VEH_TRUTH") && *n != "VEH_ALTIMETER"), "{names:?}");

        let mut dropped = sample();
        dropped.gnc.gyro_dropout = true;
        let names: Vec<_> = frames(&mut p, 0, &dropped).iter().map(|f| name_of(&p, f)).collect();
        assert_eq!(names, ["VEH_IMU_ACCEL", "VEH_ATTITUDE"]);
        dropped.gnc = GncMeasurements { accel_dropout: true, ..sample().gnc };
        let names: Vec<_> = frames(&mut p, 0, &dropped).iter().map(|f| name_of(&p, f)).collect();
        assert_eq!(names, ["VEH_IMU_RATE", "VEH_ATTITUDE"]);
    }

    #[test]
    fn messages_missing_from_the_dbc_are_not_sent() {
        let mut p = protocol_from(&without(&["VEH_SLOSH", "VEH_NAV_POS"]), PERIOD_S);
        let sent = one_round(&mut p, &sample());
        let mut names: Vec<_> = sent.iter().map(|f| name_of(&p, f)).collect();
        names.sort();
        names.dedup();
        assert_eq!(
            names,
            [
                "VEH_ALTIMETER",
                "VEH_ATTITUDE",
                "VEH_ENGINE",
                "VEH_IMU_ACCEL",
                "VEH_IMU_RATE",
                "VEH_NAV_VEL",
                "VEH_TRUTH_ACCEL",
                "VEH_TRUTH_RATE"
            ]
        );

        // A DBC of the stand-only bench (no vehicle messages): nothing at all.
        let all: Vec<&str> = VEHICLE_MESSAGES.iter().chain(&LANDING_MESSAGES).map(|(n, _, _)| *n).collect();
        let text = without(&all);
        let mut p = protocol_from(&text, PERIOD_S);
        assert!(p.database().messages.iter().all(|m| !m.name.starts_with("VEH_")), "{text}");
        for cycle in 0..20 {
            assert!(frames(&mut p, cycle, &sample()).is_empty());
        }
        assert_eq!(p.tx_clamped(), 0);
    }

    #[test]
    fn a_vehicle_message_without_a_signal_is_refused() {
        let text = TVC_BENCH_DBC.replace(" SG_ Thrust : ", " SG_ ThrustMag : ");
        let err = ReferenceProtocol::new(Database::from_dbc_str(&text).unwrap(), PERIOD_S, 2).unwrap_err();
        assert!(matches!(err, ProtocolError::MissingSignal { message: "VEH_ENGINE", signal: "Thrust" }), "{err}");
    }

    #[test]
    fn imu_frames_are_sealed_and_the_others_carry_no_e2e() {
        let mut p = protocol();
        let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
        let protected = ["VEH_IMU_RATE", "VEH_IMU_ACCEL", "VEH_ALTIMETER"];
        for (name, _, _) in VEHICLE_MESSAGES {
            assert_eq!(db.message(name).unwrap().e2e.is_some(), protected.contains(&name), "{name}");
        }
        let mut receivers = vec![E2eReceiver::new(1); db.messages.len()];
        let mut checked = 0;
        for cycle in 0..40 {
            let mut v = sample();
            v.outputs.rate_b_rad_s[0] = 0.001 * cycle as f64;
            for f in frames(&mut p, cycle, &v) {
                let index = db.index_of_id(f.id()).unwrap();
                let m = &db.messages[index];
                if m.e2e.is_some() {
                    // Each counter moves by exactly one per frame, and the CRC is right.
                    receivers[index].check(m, &f).unwrap_or_else(|e| panic!("{} cycle {cycle}: {e:?}", m.name));
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 84, "two IMU frames a cycle, the altimeter's every 10");

        // A user DBC that leaves the counter and CRC out: sent, unsealed.
        let text = TVC_BENCH_DBC.replace(
            "BO_ 544 VEH_IMU_RATE: 8 SIM\n SG_ RateX : 0|16@1- (0.0001,0) [-3.2768|3.2767] \"rad/s\" FC\n SG_ RateY : 16|16@1- (0.0001,0) [-3.2768|3.2767] \"rad/s\" FC\n SG_ RateZ : 32|16@1- (0.0001,0) [-3.2768|3.2767] \"rad/s\" FC\n SG_ Counter : 48|4@1+ (1,0) [0|15] \"\" FC\n SG_ CRC : 56|8@1+ (1,0) [0|255] \"\" FC\n",
            "BO_ 544 VEH_IMU_RATE: 6 SIM\n SG_ RateX : 0|16@1- (0.0001,0) [-3.2768|3.2767] \"rad/s\" FC\n SG_ RateY : 16|16@1- (0.0001,0) [-3.2768|3.2767] \"rad/s\" FC\n SG_ RateZ : 32|16@1- (0.0001,0) [-3.2768|3.2767] \"rad/s\" FC\n",
        );
        assert_ne!(text, TVC_BENCH_DBC);
        let mut p = protocol_from(&text, PERIOD_S);
        let sent = frames(&mut p, 0, &sample());
        let rate = sent.iter().find(|f| f.id() == CanId::Standard(0x220)).expect("VEH_IMU_RATE sent");
        assert_eq!(rate.len(), 6);
    }

    #[test]
    fn out_of_range_values_are_clamped_and_counted() {
        let mut p = protocol();
        let mut v = sample();
        v.outputs.rate_b_rad_s[2] = 10.0;
        v.gnc.imu.rate_rad_s[2] = 10.0;
        v.outputs.position_w_m[0] = 2.0e4;
        v.outputs.velocity_w_m_s[1] = -1.0e9;
        v.outputs.thrust_n = -1.0;
        v.outputs.slosh_rad[1][1] = f64::NAN;
        let sent = one_round(&mut p, &v);
        // The IMU's RateZ is clamped in each of the ten cycles, the others (the truth's RateZ
        // among them) once.
        assert_eq!(p.tx_clamped(), 10 + 5);
        let db = p.database();
        let value = |message: &str, signal: &str| {
            let m = db.message(message).unwrap();
            m.signal(signal).unwrap().decode(sent.iter().find(|f| f.id() == m.id).unwrap().data())
        };
        assert_eq!(value("VEH_IMU_RATE", "RateZ"), 3.2767);
        assert_eq!(value("VEH_NAV_POS", "PosX"), 10485.75);
        assert_eq!(value("VEH_NAV_VEL", "VelY"), -1048.576);
        assert_eq!(value("VEH_ENGINE", "Thrust"), 0.0);
        assert_eq!(value("VEH_SLOSH", "Tank2AngleZ"), 0.0);
    }

    #[test]
    fn the_quaternion_goes_out_with_w_positive_and_plus_one_is_not_clamping() {
        let mut p = protocol();
        let quat = |p: &ReferenceProtocol, f: &[Frame]| {
            let m = p.database().message("VEH_ATTITUDE").unwrap();
            let f = f.iter().find(|f| f.id() == m.id).unwrap();
            ["QuatW", "QuatX", "QuatY", "QuatZ"].map(|n| m.signal(n).unwrap().decode(f.data()))
        };
        let max = 1.0 - 1.0 / 32768.0;
        for (q, want) in [
            ([1.0, 0.0, 0.0, 0.0], [max, 0.0, 0.0, 0.0]),
            ([-1.0, 0.0, 0.0, 0.0], [max, 0.0, 0.0, 0.0]),
            ([0.0, 1.0, 0.0, 0.0], [0.0, max, 0.0, 0.0]),
            ([0.0, 0.0, -1.0, 0.0], [0.0, 0.0, -1.0, 0.0]),
            ([-0.6, 0.8, 0.0, 0.0], [0.6, -0.8, 0.0, 0.0]),
            ([0.999_999_9, 0.0, 0.0, 4.0e-4], [max, 0.0, 0.0, 13.0 / 32768.0]),
        ] {
            let v = vehicle_at(q);
            let sent = frames(&mut p, 0, &v);
            let got = quat(&p, &sent);
            for j in 0..4 {
                assert!((got[j] - want[j]).abs() <= 0.5 / 32768.0, "{q:?}: sent {got:?}, expected {want:?}");
            }
        }
        assert_eq!(p.tx_clamped(), 0);
        // A component really beyond 1 (not a unit quaternion) is clamping.
        let v = vehicle_at([1.2, 0.0, 0.0, 0.0]);
        frames(&mut p, 0, &v);
        assert_eq!(p.tx_clamped(), 1);
    }
}
