//! The bench system run by the loop: the test stand wired to the protocol.
//!
//! Read: each accepted TVC command is clamped to the gimbal range and turned into
//! stroke commands once (inverse kinematics). Update: `substeps` physics steps.
//! Write: telemetry from the actuators' measured strokes (through the configured stroke
//! sensor models; the deflection is recovered from them, as the EMA controllers do from
//! their LVDTs), and under the realtime clock the loop's own health (TVC_LOOP).

use hil_core::{BenchSystem, FrameKind, LoopStatus, RxFrame, TxQueue};
use nalgebra::Vector2;
use serde::Serialize;

use ema_models::sensor::Sensor;

use crate::config::{CutPoint, SafeAction, WatchdogConfig};
use crate::faults::{FaultSet, SensorFault};
use crate::mapping::{EmaSignals, MappedProtocol, SimSignals};
use crate::protocol::{BenchProtocol, BoardMeasurements, EmaStatus, Inbound, RxCounters, TvcCommand, VehicleTelemetry};
use crate::stand::{angles_from_strokes, strokes_from_angles, ActuatorGeometry, TestStand};
use crate::vehicle::{Vehicle, VehicleOutputs};
use ema_models::{Ema, EmaDemand, EmaInput, EmaOutputs, LineFaults};

/// What the actuators move: the engine on a rigid stand, or the engine on the vehicle
/// multibody model (clamped or flying).
#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // one per bench, built once, never moved in the loop
pub enum Mechanics {
    /// The engine on a rigid test stand (no vehicle).
    Stand(TestStand),
    /// The vehicle with its gimballed engine, propellant and slosh.
    Vehicle(Box<Vehicle>),
}

impl Mechanics {
    /// Actuator geometry.
    pub fn geometry(&self) -> &[ActuatorGeometry; 2] {
        match self {
            Mechanics::Stand(s) => s.geometry(),
            Mechanics::Vehicle(v) => v.geometry(),
        }
    }

    /// One physics substep, each actuator driven by its input.
    pub fn step(&mut self, inputs: &[EmaInput; 2], dt: f64) {
        match self {
            Mechanics::Stand(s) => s.step(inputs, dt),
            Mechanics::Vehicle(v) => v.step(inputs, dt),
        }
    }

    /// True strokes, m.
    pub fn strokes_m(&self) -> Vector2<f64> {
        match self {
            Mechanics::Stand(s) => s.strokes_m(),
            Mechanics::Vehicle(v) => v.strokes_m(),
        }
    }

    /// True gimbal deflection, rad.
    pub fn angles_rad(&self) -> Vector2<f64> {
        match self {
            Mechanics::Stand(s) => s.angles_rad(),
            Mechanics::Vehicle(v) => v.angles_rad(),
        }
    }

    /// Actuator outputs.
    pub fn ema_outputs(&self, k: usize) -> EmaOutputs {
        match self {
            Mechanics::Stand(s) => s.ema_outputs(k),
            Mechanics::Vehicle(v) => v.ema_outputs(k),
        }
    }

    /// The actuators.
    pub fn emas(&self) -> &[Ema; 2] {
        match self {
            Mechanics::Stand(s) => s.emas(),
            Mechanics::Vehicle(v) => v.emas(),
        }
    }

    /// Largest physics step allowed, and what sets it.
    pub fn max_step_s(&self) -> (f64, String) {
        match self {
            Mechanics::Stand(s) => s.max_step_s(),
            Mechanics::Vehicle(v) => v.max_step_s(),
        }
    }

    /// Actuator `k`, to switch its torque or inject its faults.
    pub fn ema_mut(&mut self, k: usize) -> &mut Ema {
        match self {
            Mechanics::Stand(s) => s.ema_mut(k),
            Mechanics::Vehicle(v) => v.ema_mut(k),
        }
    }

    /// The vehicle, when there is one.
    pub fn vehicle(&self) -> Option<&Vehicle> {
        match self {
            Mechanics::Stand(_) => None,
            Mechanics::Vehicle(v) => Some(v),
        }
    }
}

/// Extra `signals.csv` columns when the vehicle model runs.
pub const VEHICLE_SIGNAL_NAMES: [&str; 26] = [
    "rate_x_deg_s",
    "rate_y_deg_s",
    "rate_z_deg_s",
    "specific_force_x_m_s2",
    "specific_force_y_m_s2",
    "specific_force_z_m_s2",
    "quat_w",
    "quat_x",
    "quat_y",
    "quat_z",
    "position_x_m",
    "position_y_m",
    "position_z_m",
    "velocity_x_m_s",
    "velocity_y_m_s",
    "velocity_z_m_s",
    "thrust_n",
    "propellant_kg",
    "slosh1_y_deg",
    "slosh1_z_deg",
    "slosh2_y_deg",
    "slosh2_z_deg",
    "stand_force_x_n",
    "stand_force_z_n",
    "stand_moment_y_n_m",
    "stand_moment_z_n_m",
];

fn vehicle_signals(o: &VehicleOutputs) -> [f64; 26] {
    let d = f64::to_degrees;
    [
        d(o.rate_b_rad_s[0]),
        d(o.rate_b_rad_s[1]),
        d(o.rate_b_rad_s[2]),
        o.specific_force_b_m_s2[0],
        o.specific_force_b_m_s2[1],
        o.specific_force_b_m_s2[2],
        o.attitude_wb[0],
        o.attitude_wb[1],
        o.attitude_wb[2],
        o.attitude_wb[3],
        o.position_w_m[0],
        o.position_w_m[1],
        o.position_w_m[2],
        o.velocity_w_m_s[0],
        o.velocity_w_m_s[1],
        o.velocity_w_m_s[2],
        o.thrust_n,
        o.propellant_kg,
        d(o.slosh_rad[0][0]),
        d(o.slosh_rad[0][1]),
        d(o.slosh_rad[1][0]),
        d(o.slosh_rad[1][1]),
        o.stand_force_b_n[0],
        o.stand_force_b_n[2],
        o.stand_moment_b_n_m[1],
        o.stand_moment_b_n_m[2],
    ]
}

/// Command-tracking figures of a run (command minus actual deflection).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Tracking {
    /// RMS pitch error, deg.
    pub pitch_rms_deg: f64,
    /// Largest pitch error, deg.
    pub pitch_max_deg: f64,
    /// RMS yaw error, deg.
    pub yaw_rms_deg: f64,
    /// Largest yaw error, deg.
    pub yaw_max_deg: f64,
}

/// How the bench talks on the bus: the reference protocol (`tvc_bench.dbc`, or a DBC with
/// its names), or a user protocol (any DBC and a mapping).
#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // one per bench, built once, never moved in the loop
pub enum BusProtocol {
    /// The reference protocol's messages, looked up by name.
    Reference(BenchProtocol),
    /// A DBC and a mapping file.
    Mapped(MappedProtocol),
}

impl From<BenchProtocol> for BusProtocol {
    fn from(p: BenchProtocol) -> Self {
        BusProtocol::Reference(p)
    }
}

impl From<MappedProtocol> for BusProtocol {
    fn from(p: MappedProtocol) -> Self {
        BusProtocol::Mapped(p)
    }
}

impl BusProtocol {
    /// Receive counters.
    pub fn counters(&self) -> RxCounters {
        match self {
            BusProtocol::Reference(p) => p.counters(),
            BusProtocol::Mapped(p) => p.counters(),
        }
    }
    /// Sent values clamped to their DBC range so far.
    pub fn tx_clamped(&self) -> u64 {
        match self {
            BusProtocol::Reference(p) => p.tx_clamped(),
            BusProtocol::Mapped(p) => p.tx_clamped(),
        }
    }
    /// A message the bench sends or receives as CAN FD, if any (the interface must carry FD).
    pub fn fd_message(&self) -> Option<&str> {
        match self {
            BusProtocol::Reference(p) => p.database().messages.iter().find(|m| m.fd).map(|m| m.name.as_str()),
            BusProtocol::Mapped(p) => p.fd_message(),
        }
    }
    /// The received messages whose arrival period the runner records: SYNC and TVC_CMD of
    /// the reference protocol, every received message of a mapping.
    pub fn periodic_rx(&self) -> Vec<(can_protocol::CanId, String)> {
        match self {
            BusProtocol::Reference(p) => ["SYNC", "TVC_CMD"]
                .iter()
                .filter_map(|name| p.database().message(name).map(|m| (m.id, m.name.clone())))
                .collect(),
            BusProtocol::Mapped(p) => p.received_messages().map(|m| (m.id, m.name.clone())).collect(),
        }
    }
}

/// The engine on its stand, wired to the bench protocol.
#[derive(Debug)]
pub struct TvcBench {
    protocol: BusProtocol,
    period_s: f64,
    stand: Mechanics,
    gimbal_limit_deg: f64,
    command: TvcCommand,
    stroke_cmd_m: Vector2<f64>,
    substeps: u32,
    substep_s: f64,
    measured_deg: Vector2<f64>,
    error_sq_sum: Vector2<f64>,
    error_max: Vector2<f64>,
    cycles: u64,
    send_loop_status: bool,
    /// Stroke transducers (ideal when absent), and this cycle's readings, m.
    stroke_sensors: [Option<Sensor>; 2],
    measured_strokes_m: Vector2<f64>,
    /// What each board measures at its cut point, and this cycle's readings.
    board_sensors: [BoardSensors; 2],
    board_readings: [BoardReadings; 2],
    /// The command watchdog, when configured, and which of its peers (see [`Peer`]) sent a
    /// valid command or demand this cycle.
    watchdog: Option<Watchdog>,
    seen_this_cycle: [bool; 3],
    /// Board demands that came while the watchdog held a hold or neutral safe state: the
    /// latest per actuator, applied when it recovers.
    held_demands: [Option<Inbound>; 2],
    /// The fault scenario, when configured; the watchdog's zero-torque action.
    faults: Option<FaultSet>,
    watchdog_torque_off: bool,
    /// Where each actuator meets the hardware.
    cut_points: [CutPoint; 2],
    /// What each actuator is driven by besides the stroke command: its board's latest
    /// demand at a cut point (`None`: the simulated controller follows the stroke command).
    board_demands: [Option<EmaDemand>; 2],
    /// This cycle's line faults and torque enable of each actuator.
    line_faults: [LineFaults; 2],
    torque_enabled: [bool; 2],
}

/// The sensor models of one EMA board (each ideal when absent).
#[derive(Clone, Debug, Default)]
pub struct BoardSensors {
    resolver: Option<Sensor>,
    speed: Option<Sensor>,
    phase_currents: Option<[Sensor; 3]>,
    load: Option<Sensor>,
}

/// What a board reads in one cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct BoardReadings {
    motor_angle_rad: f64,
    motor_speed_rad_s: f64,
    phase_currents_a: [f64; 3],
    force_n: f64,
}

impl BoardSensors {
    /// The models of `[actuator.board_sensors]`, sampled every `period_s`.
    pub fn new(config: &crate::config::BoardSensorsConfig, period_s: f64) -> Result<Self, ema_models::ParamError> {
        let one = |p: &Option<ema_models::sensor::SensorParams>, name: &str| {
            p.as_ref().map(|p| Sensor::new(p, period_s, 0.0).map_err(|e| e.within(name))).transpose()
        };
        let phase_currents = match &config.phase_current {
            None => None,
            Some(p) => {
                // Three independent noise streams: seeds seed, seed + 1, seed + 2.
                let seed = p.seed.unwrap_or(1);
                let phase = |j: u64| {
                    let p = ema_models::sensor::SensorParams { seed: Some(seed.wrapping_add(j)), ..p.clone() };
                    Sensor::new(&p, period_s, 0.0).map_err(|e| e.within("phase_current"))
                };
                Some([phase(0)?, phase(1)?, phase(2)?])
            }
        };
        Ok(BoardSensors {
            resolver: one(&config.resolver, "resolver")?,
            speed: one(&config.speed, "speed")?,
            phase_currents,
            load: one(&config.load, "load")?,
        })
    }

    fn sample(&mut self, o: &EmaOutputs) -> BoardReadings {
        let read = |s: &mut Option<Sensor>, truth: f64| s.as_mut().map_or(truth, |s| s.sample(truth));
        let mut phase_currents_a = o.phase_currents_a;
        if let Some(sensors) = self.phase_currents.as_mut() {
            for (i, s) in phase_currents_a.iter_mut().zip(sensors) {
                *i = s.sample(*i);
            }
        }
        BoardReadings {
            motor_angle_rad: read(&mut self.resolver, o.motor_angle_rad),
            motor_speed_rad_s: read(&mut self.speed, o.motor_speed_rad_s),
            phase_currents_a,
            force_n: read(&mut self.load, o.force_n),
        }
    }
}

/// What the command watchdog did in a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WatchdogReport {
    /// The safe action configured.
    pub safe_action: SafeAction,
    /// Cycles without a valid command that trip it.
    pub timeout_cycles: u64,
    /// Times it tripped.
    pub trips: u64,
    /// Times valid commands came back after a trip.
    pub recoveries: u64,
    /// Tripped at the end of the run.
    pub tripped: bool,
    /// Cycle of the first trip.
    pub first_trip_cycle: Option<u64>,
}

/// Trips when one of the peers the bench depends on has sent nothing valid for
/// `timeout_cycles` cycles since its last frame (each peer armed by its first), and recovers
/// once none is silent.
#[derive(Clone, Debug)]
struct Watchdog {
    /// Per [`Peer`], the cycle of its last valid command or demand.
    last_seen: [Option<u64>; 3],
    report: WatchdogReport,
}

/// The peers the watchdog watches: the flight computer (TVC commands; expected when an
/// actuator is at the `flight_computer` cut point) and the board of each actuator at a
/// board cut point (its demands).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Peer {
    FlightComputer,
    Board(usize),
}

impl Peer {
    fn index(self) -> usize {
        match self {
            Peer::FlightComputer => 0,
            Peer::Board(k) => 1 + k,
        }
    }
}

/// Columns of `signals.csv`.
pub const SIGNAL_NAMES: [&str; 18] = [
    "pitch_cmd_deg",
    "yaw_cmd_deg",
    "pitch_deg",
    "yaw_deg",
    "stroke1_mm",
    "stroke2_mm",
    "stroke1_cmd_mm",
    "stroke2_cmd_mm",
    "stroke_rate1_mm_s",
    "stroke_rate2_mm_s",
    "motor_speed1_rad_s",
    "motor_speed2_rad_s",
    "motor_torque1_n_m",
    "motor_torque2_n_m",
    "force1_n",
    "force2_n",
    "motor_current1_a",
    "motor_current2_a",
];

impl TvcBench {
    /// A bench at rest with a zero command.
    pub fn new(
        protocol: impl Into<BusProtocol>,
        stand: Mechanics,
        gimbal_limit_deg: f64,
        period_s: f64,
        substeps: u32,
    ) -> Self {
        TvcBench {
            protocol: protocol.into(),
            period_s,
            stand,
            gimbal_limit_deg,
            command: TvcCommand::default(),
            stroke_cmd_m: Vector2::zeros(),
            substeps,
            substep_s: period_s / f64::from(substeps),
            measured_deg: Vector2::zeros(),
            error_sq_sum: Vector2::zeros(),
            error_max: Vector2::zeros(),
            cycles: 0,
            send_loop_status: false,
            stroke_sensors: [None, None],
            measured_strokes_m: Vector2::zeros(),
            board_sensors: [BoardSensors::default(), BoardSensors::default()],
            board_readings: [BoardReadings::default(); 2],
            watchdog: None,
            seen_this_cycle: [false; 3],
            held_demands: [None, None],
            faults: None,
            watchdog_torque_off: false,
            cut_points: [CutPoint::FlightComputer; 2],
            board_demands: [None; 2],
            line_faults: [LineFaults::default(); 2],
            torque_enabled: [true; 2],
        }
    }

    /// Put actuators at their cut points: at `ema_controller` the simulated controller is
    /// bypassed and the board's torque demand (zero until its first frame) drives the motor;
    /// at `drive_voltage` controller and drive are bypassed and the board's dq voltages feed
    /// the motor.
    pub fn set_cut_points(&mut self, cut_points: [CutPoint; 2]) {
        for (demand, cut) in self.board_demands.iter_mut().zip(cut_points) {
            *demand = match cut {
                CutPoint::FlightComputer => None,
                CutPoint::EmaController => Some(EmaDemand::MotorTorque { torque_n_m: 0.0 }),
                CutPoint::DriveVoltage => Some(EmaDemand::VoltageDq { volts_dq: [0.0; 2] }),
            };
        }
        self.cut_points = cut_points;
    }

    /// Run a fault scenario.
    pub fn set_faults(&mut self, faults: FaultSet) {
        self.faults = Some(faults);
    }

    /// The fault scenario (none when not configured).
    pub fn faults(&self) -> Option<&FaultSet> {
        self.faults.as_ref()
    }

    /// Watch the commands: after `config.command_timeout_s` without a valid one, apply the
    /// safe action until the next.
    pub fn set_watchdog(&mut self, config: &WatchdogConfig, period_s: f64) {
        let timeout_cycles = ((config.command_timeout_s / period_s) - 1e-9).ceil().max(1.0) as u64;
        self.watchdog = Some(Watchdog {
            last_seen: [None; 3],
            report: WatchdogReport {
                safe_action: config.safe_action,
                timeout_cycles,
                trips: 0,
                recoveries: 0,
                tripped: false,
                first_trip_cycle: None,
            },
        });
    }

    /// What the watchdog did so far (none when not configured).
    pub fn watchdog(&self) -> Option<WatchdogReport> {
        self.watchdog.as_ref().map(|w| w.report)
    }

    /// The watchdog's part of the read step: note which peers sent valid frames; trip and
    /// apply the safe action once one of them has been silent for the timeout, recover
    /// when none is.
    ///
    /// Safe actions: `hold` and `neutral` put both actuators under the simulated EMA
    /// controllers, holding the strokes of the moment or returning to neutral (a board's
    /// demands are kept aside meanwhile, and the latest applied on recovery); `zero_torque`
    /// disables both drives.
    fn watch_commands(&mut self, cycle: u64) {
        let Some(w) = self.watchdog.as_mut() else { return };
        for (last, seen) in w.last_seen.iter_mut().zip(&mut self.seen_this_cycle) {
            if std::mem::take(seen) {
                *last = Some(cycle);
            }
        }
        let cut_points = self.cut_points;
        let expected = |peer: usize| match peer {
            0 => cut_points.contains(&CutPoint::FlightComputer),
            k => cut_points[k - 1] != CutPoint::FlightComputer,
        };
        let timeout = w.report.timeout_cycles;
        let silent = (0..3).any(|p| expected(p) && w.last_seen[p].is_some_and(|last| cycle - last >= timeout));
        if w.report.tripped && !silent {
            w.report.tripped = false;
            w.report.recoveries += 1;
            self.watchdog_torque_off = false;
            for k in 0..2 {
                if let Some(demand) = self.held_demands[k].take() {
                    self.apply(demand);
                }
            }
            return;
        }
        if w.report.tripped || !silent {
            return;
        }
        w.report.tripped = true;
        w.report.trips += 1;
        w.report.first_trip_cycle.get_or_insert(cycle);
        match w.report.safe_action {
            SafeAction::Hold => {
                let q = self.stand.angles_rad().map(f64::to_degrees);
                self.command = TvcCommand { pitch_deg: q[0], yaw_deg: q[1] };
                self.stroke_cmd_m = self.stand.strokes_m();
                self.hand_boards_to_the_simulated_controllers();
            }
            SafeAction::Neutral => {
                self.set_command(TvcCommand::default());
                self.hand_boards_to_the_simulated_controllers();
            }
            SafeAction::ZeroTorque => self.watchdog_torque_off = true,
        }
    }

    /// The actuators at board cut points follow the simulated EMA controller (the stroke
    /// command the safe action set) until the watchdog recovers.
    fn hand_boards_to_the_simulated_controllers(&mut self) {
        for k in 0..2 {
            if self.cut_points[k] != CutPoint::FlightComputer {
                self.board_demands[k] = None;
            }
        }
    }

    /// The actuator whose board sent `inbound`, when it is a demand its cut point takes.
    fn board_of(&self, inbound: &Inbound) -> Option<usize> {
        let (k, cut) = match *inbound {
            Inbound::TorqueDemand { actuator, .. } => (actuator, CutPoint::EmaController),
            Inbound::VoltageDemand { actuator, .. } | Inbound::PhaseVoltageDemand { actuator, .. } => {
                (actuator, CutPoint::DriveVoltage)
            }
            Inbound::Command(_) | Inbound::Fault { .. } => return None,
        };
        (self.cut_points.get(k) == Some(&cut)).then_some(k)
    }

    /// True while the watchdog holds a hold or neutral safe state (boards' demands wait).
    fn boards_held(&self) -> bool {
        self.watchdog.as_ref().is_some_and(|w| w.report.tripped && w.report.safe_action != SafeAction::ZeroTorque)
    }

    /// Put sensor models on what each board measures (sampled once per period).
    pub fn set_board_sensors(&mut self, sensors: [BoardSensors; 2]) {
        self.board_sensors = sensors;
    }

    /// Put a sensor model on each actuator's stroke measurement (sampled once per period).
    pub fn set_stroke_sensors(&mut self, sensors: [Option<Sensor>; 2]) {
        self.stroke_sensors = sensors;
    }

    /// Put the loop's health (TVC_LOOP) on the bus: for the realtime clock, where it means
    /// something; stepped runs leave it out so that their frames stay bit-identical.
    pub fn send_loop_status(&mut self, on: bool) {
        self.send_loop_status = on;
    }

    /// The protocol binding (counters, DBC).
    pub fn protocol(&self) -> &BusProtocol {
        &self.protocol
    }

    /// What the actuators move.
    pub fn stand(&self) -> &Mechanics {
        &self.stand
    }

    /// Apply a command (clamped to the gimbal range).
    pub fn set_command(&mut self, command: TvcCommand) {
        let limit = self.gimbal_limit_deg;
        self.command = TvcCommand {
            pitch_deg: command.pitch_deg.clamp(-limit, limit),
            yaw_deg: command.yaw_deg.clamp(-limit, limit),
        };
        let q = Vector2::new(self.command.pitch_deg.to_radians(), self.command.yaw_deg.to_radians());
        self.stroke_cmd_m = strokes_from_angles(self.stand.geometry(), q);
    }

    /// Deflection recovered from the measured strokes, deg.
    pub fn measured_deg(&self) -> Vector2<f64> {
        self.measured_deg
    }

    /// Command-tracking figures so far.
    pub fn tracking(&self) -> Tracking {
        let n = self.cycles.max(1) as f64;
        Tracking {
            pitch_rms_deg: (self.error_sq_sum[0] / n).sqrt(),
            pitch_max_deg: self.error_max[0],
            yaw_rms_deg: (self.error_sq_sum[1] / n).sqrt(),
            yaw_max_deg: self.error_max[1],
        }
    }

    fn status(&self, k: usize) -> EmaStatus {
        let o = self.stand.ema_outputs(k);
        EmaStatus {
            stroke_mm: self.measured_strokes_m[k] * 1e3,
            stroke_rate_mm_s: o.stroke_rate_m_s * 1e3,
            motor_speed_rad_s: o.motor_speed_rad_s,
            motor_torque_n_m: o.motor_torque_n_m,
            force_n: o.force_n,
        }
    }

    /// Everything a mapped message may carry, at the end of `cycle`.
    fn sim_signals(&self, cycle: u64, loop_status: &LoopStatus) -> SimSignals {
        let ema = |k: usize| {
            let o = self.stand.ema_outputs(k);
            let r = self.board_readings[k];
            EmaSignals {
                stroke_m: self.measured_strokes_m[k],
                stroke_rate_m_s: o.stroke_rate_m_s,
                motor_angle_rad: r.motor_angle_rad,
                motor_speed_rad_s: r.motor_speed_rad_s,
                motor_torque_n_m: o.motor_torque_n_m,
                force_n: r.force_n,
                current_a: o.motor_current_a,
                phase_currents_a: r.phase_currents_a,
            }
        };
        let mut sim = SimSignals {
            time_s: (cycle + 1) as f64 * self.period_s,
            watchdog_tripped: self.watchdog.as_ref().is_some_and(|w| w.report.tripped),
            gimbal_deg: [self.measured_deg[0], self.measured_deg[1]],
            gimbal_cmd_deg: [self.command.pitch_deg, self.command.yaw_deg],
            ema: [ema(0), ema(1)],
            vehicle: self.stand.vehicle().map(|v| vehicle_telemetry(v.outputs(), v.angles_rad())),
            ..SimSignals::default()
        };
        if self.send_loop_status {
            sim.set_loop_status(loop_status);
        }
        sim
    }

    /// Act on one valid request from the bus.
    fn apply(&mut self, inbound: Inbound) {
        if let (true, Some(k)) = (self.boards_held(), self.board_of(&inbound)) {
            // The safe state holds: the board is alive, its demand waits for the recovery.
            self.seen_this_cycle[Peer::Board(k).index()] = true;
            self.held_demands[k] = Some(inbound);
            return;
        }
        match inbound {
            Inbound::Command(command) => {
                self.set_command(command);
                self.seen_this_cycle[Peer::FlightComputer.index()] = true;
            }
            // Only a board at the ema_controller cut point drives its actuator.
            Inbound::TorqueDemand { actuator, torque_n_m } if self.cut_points[actuator] == CutPoint::EmaController => {
                self.seen_this_cycle[Peer::Board(actuator).index()] = true;
                self.board_demands[actuator] = Some(EmaDemand::MotorTorque { torque_n_m });
            }
            Inbound::TorqueDemand { .. } => {}
            Inbound::VoltageDemand { actuator, volts_dq } if self.cut_points[actuator] == CutPoint::DriveVoltage => {
                self.seen_this_cycle[Peer::Board(actuator).index()] = true;
                self.board_demands[actuator] = Some(EmaDemand::VoltageDq { volts_dq });
            }
            Inbound::VoltageDemand { .. } => {}
            Inbound::PhaseVoltageDemand { actuator, volts_abc }
                if self.cut_points[actuator] == CutPoint::DriveVoltage =>
            {
                self.seen_this_cycle[Peer::Board(actuator).index()] = true;
                self.board_demands[actuator] = Some(EmaDemand::VoltageAbc { volts_abc });
            }
            Inbound::PhaseVoltageDemand { .. } => {}
            Inbound::Fault { index, active } => {
                // An index beyond the scenario is ignored (counted as a fault command only).
                if let Some(f) = self.faults.as_mut() {
                    f.switch(usize::from(index), active);
                }
            }
        }
    }

    /// The write step of the reference protocol: vehicle frames, board feedback at the cut
    /// points, EMA statuses and loop health when due, TVC_STATE last.
    fn write_reference(&mut self, cycle: u64, loop_status: &LoopStatus, tx: &mut TxQueue) {
        let status = [self.status(0), self.status(1)];
        let (pitch, yaw) = (self.measured_deg[0], self.measured_deg[1]);
        let health = self.send_loop_status.then_some(loop_status);
        let BusProtocol::Reference(protocol) = &mut self.protocol else { return };
        if let Some(v) = self.stand.vehicle() {
            let telemetry = vehicle_telemetry(v.outputs(), v.angles_rad());
            protocol.vehicle_telemetry(cycle, &telemetry, &mut |frame| tx.push(frame));
        }
        for k in 0..2 {
            if self.cut_points[k] != CutPoint::FlightComputer {
                let r = self.board_readings[k];
                let board = BoardMeasurements {
                    resolver_rad: r.motor_angle_rad,
                    motor_speed_rad_s: r.motor_speed_rad_s,
                    stroke_mm: self.measured_strokes_m[k] * 1e3,
                    phase_currents_a: r.phase_currents_a,
                    load_n: r.force_n,
                };
                protocol.board_feedback(k, &board, &mut |frame| tx.push(frame));
            }
        }
        let tripped = self.watchdog.as_ref().is_some_and(|w| w.report.tripped);
        protocol.telemetry(cycle, pitch, yaw, tripped, &status, health, &mut |frame| tx.push(frame));
    }
}

/// The vehicle's telemetry from its outputs and gimbal angles (rad).
fn vehicle_telemetry(o: VehicleOutputs, gimbal_rad: Vector2<f64>) -> VehicleTelemetry {
    let d = f64::to_degrees;
    VehicleTelemetry {
        rate_b_rad_s: o.rate_b_rad_s,
        specific_force_b_m_s2: o.specific_force_b_m_s2,
        attitude_wb: o.attitude_wb,
        position_w_m: o.position_w_m,
        velocity_w_m_s: o.velocity_w_m_s,
        gimbal_deg: [d(gimbal_rad[0]), d(gimbal_rad[1])],
        thrust_n: o.thrust_n,
        propellant_kg: o.propellant_kg,
        slosh_deg: o.slosh_rad.map(|a| a.map(d)),
    }
}

impl BenchSystem for TvcBench {
    fn on_frame(&mut self, rx: &RxFrame) -> FrameKind {
        match &mut self.protocol {
            BusProtocol::Reference(p) => {
                let (kind, inbound) = p.receive(rx);
                if let Some(inbound) = inbound {
                    self.apply(inbound);
                }
                kind
            }
            BusProtocol::Mapped(p) => {
                let (kind, inbounds) = p.receive(rx);
                for inbound in inbounds.iter() {
                    self.apply(inbound);
                }
                kind
            }
        }
    }

    fn update(&mut self, cycle: u64) {
        self.watch_commands(cycle);
        // Faults of this cycle: which act, how each transducer reads, the actuators' line.
        let mut sensor = [SensorFault::default(); 2];
        let truth = self.stand.strokes_m();
        if let Some(f) = self.faults.as_mut() {
            f.begin_cycle(cycle, [truth[0], truth[1]]);
        }
        for (k, reading) in sensor.iter_mut().enumerate() {
            let (line, drive_on) = match self.faults.as_mut() {
                Some(f) => {
                    *reading = f.sensor(k);
                    (f.line(k), f.drive_on(k))
                }
                None => (LineFaults::default(), true),
            };
            self.line_faults[k] = line;
            self.torque_enabled[k] = drive_on && !self.watchdog_torque_off;
        }
        let faulty_sensor = sensor.iter().any(|s| *s != SensorFault::default());
        for _ in 0..self.substeps {
            // The EMA controllers close their loops on the (possibly faulty) transducer:
            // commanding c against a reading r of the true stroke s is commanding c + s − r.
            let cmd = if faulty_sensor {
                let s = self.stand.strokes_m();
                Vector2::new(
                    self.stroke_cmd_m[0] + s[0] - sensor[0].read(s[0]),
                    self.stroke_cmd_m[1] + s[1] - sensor[1].read(s[1]),
                )
            } else {
                self.stroke_cmd_m
            };
            let input = |k: usize| EmaInput {
                demand: self.board_demands[k].unwrap_or(EmaDemand::Stroke { stroke_m: cmd[k] }),
                torque_enabled: self.torque_enabled[k],
                line_faults: self.line_faults[k],
            };
            let inputs = [input(0), input(1)];
            self.stand.step(&inputs, self.substep_s);
        }
        let truth = self.stand.strokes_m();
        for (k, s) in self.stroke_sensors.iter_mut().enumerate() {
            let transducer = sensor[k].read(truth[k]);
            self.measured_strokes_m[k] = s.as_mut().map_or(transducer, |s| s.sample(transducer));
        }
        for (k, sensors) in self.board_sensors.iter_mut().enumerate() {
            self.board_readings[k] = sensors.sample(&self.stand.ema_outputs(k));
        }
        let q = angles_from_strokes(self.stand.geometry(), self.measured_strokes_m)
            .unwrap_or_else(|| self.stand.angles_rad());
        self.measured_deg = q.map(f64::to_degrees);
        let error = Vector2::new(self.command.pitch_deg, self.command.yaw_deg) - self.measured_deg;
        self.error_sq_sum += error.component_mul(&error);
        self.error_max = self.error_max.sup(&error.abs());
        self.cycles += 1;
    }

    fn write(&mut self, cycle: u64, loop_status: &LoopStatus, tx: &mut TxQueue) {
        if matches!(self.protocol, BusProtocol::Mapped(_)) {
            let sim = self.sim_signals(cycle, loop_status);
            if let BusProtocol::Mapped(p) = &mut self.protocol {
                p.transmit(cycle, &sim, &mut |frame| tx.push(frame));
            }
        } else {
            self.write_reference(cycle, loop_status, tx);
        }
        if let Some(f) = self.faults.as_mut() {
            f.on_send(cycle, tx);
        }
    }

    fn signal_names(&self) -> Vec<String> {
        let vehicle = self.stand.vehicle().map_or(&[][..], |_| &VEHICLE_SIGNAL_NAMES[..]);
        SIGNAL_NAMES.iter().chain(vehicle).map(|s| s.to_string()).collect()
    }

    fn signals(&self, out: &mut [f64]) {
        let e = [self.stand.ema_outputs(0), self.stand.ema_outputs(1)];
        let values = [
            self.command.pitch_deg,
            self.command.yaw_deg,
            self.measured_deg[0],
            self.measured_deg[1],
            e[0].stroke_m * 1e3,
            e[1].stroke_m * 1e3,
            self.stroke_cmd_m[0] * 1e3,
            self.stroke_cmd_m[1] * 1e3,
            e[0].stroke_rate_m_s * 1e3,
            e[1].stroke_rate_m_s * 1e3,
            e[0].motor_speed_rad_s,
            e[1].motor_speed_rad_s,
            e[0].motor_torque_n_m,
            e[1].motor_torque_n_m,
            e[0].force_n,
            e[1].force_n,
            e[0].motor_current_a,
            e[1].motor_current_a,
        ];
        for (slot, value) in out.iter_mut().zip(values) {
            *slot = value;
        }
        if let Some(v) = self.stand.vehicle() {
            for (slot, value) in out.iter_mut().skip(SIGNAL_NAMES.len()).zip(vehicle_signals(&v.outputs())) {
                *slot = value;
            }
        }
    }
}
