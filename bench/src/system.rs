//! The bench system run by the loop: the mechanics wired to the protocol, in three steps.
//!
//! - **read** ([`BenchSystem::on_frame`]): a valid TVC command is clamped to the gimbal range
//!   and turned into stroke commands once (inverse kinematics); a board's demand at its cut
//!   point replaces the simulated controller's; a fault switch switches.
//! - **update**: the watchdog and the fault scenario of the cycle, then `substeps` physics
//!   steps, each actuator driven by ONE input built here from what the read step, the
//!   watchdog and the faults decided (the only owner of an actuator's commands); then the
//!   sensors' readings and this cycle's [`Snapshot`].
//! - **write**: the protocol's frames from the snapshot, then the scenario's bus faults on
//!   the queued frames.

use ema_models::{EmaDemand, EmaInput, LineFaults};
use hil_core::{BenchSystem, FrameKind, LoopStatus, RxFrame, TxQueue};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use vehicle_loop::gimbal::{angles_from_strokes, strokes_from_angles};
use vehicle_loop::mechanics::Mechanics;
use vehicle_loop::vehicle::{LandingOutputs, VehicleCommand};

use crate::config::{CutPoint, SafeAction};
use crate::faults::{FaultSet, GncFaults, SensorFault};
use crate::metrics::{MetricsAccumulator, RunMetrics};
use crate::protocol::{Inbound, Protocol, TvcCommand};
use crate::sensors::{ActuatorSensors, VehicleSensors};
use crate::signals::{SignalRef, Snapshot};
use crate::watchdog::{Watchdog, WatchdogEvent, WatchdogReport, WatchedPeer};

/// Command-tracking figures of a run (command minus measured deflection).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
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

/// What the landing did over a run (with a vehicle that has legs or a ground), gathered per
/// cycle without allocating.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LandingStats {
    /// The largest normal load on any leg tip, N.
    pub max_tip_load_n: f64,
    /// The vertical velocity of the gimbal point (world x, up) at the end of the last cycle
    /// before the first touch, m/s; `None` before a touchdown.
    pub touchdown_vertical_velocity_m_s: Option<f64>,
    /// Vehicle commands whose throttle lay outside the engine's range (or was not finite) and
    /// was clamped.
    pub throttle_clamped: u64,
    /// The vertical velocity at the end of the previous cycle, m/s.
    last_vertical_velocity_m_s: f64,
}

impl LandingStats {
    fn observe(&mut self, landing: &LandingOutputs, vertical_velocity_m_s: f64) {
        for leg in &landing.legs[..landing.leg_count.min(landing.legs.len())] {
            self.max_tip_load_n = self.max_tip_load_n.max(leg.load_n);
        }
        if landing.touchdown && self.touchdown_vertical_velocity_m_s.is_none() {
            self.touchdown_vertical_velocity_m_s = Some(self.last_vertical_velocity_m_s);
        }
        self.last_vertical_velocity_m_s = vertical_velocity_m_s;
    }
}

/// Everything a bench is made of, built by [`crate::build::build_bench`] from the
/// configuration; the bench takes it whole, so no half-built bench exists.
#[derive(Debug)]
pub struct BenchParts {
    /// The protocol binding.
    pub protocol: Box<dyn Protocol>,
    /// What the actuators move.
    pub mechanics: Box<dyn Mechanics>,
    /// Commands are clamped to ±this, deg.
    pub gimbal_limit_deg: f64,
    /// The gimbal's hard stops, ±this on both axes, deg (the time against them is counted).
    pub hard_stop_deg: f64,
    /// Loop period, s.
    pub period_s: f64,
    /// Physics substeps per period.
    pub substeps: u32,
    /// Where each actuator meets the hardware.
    pub cut_points: [CutPoint; 2],
    /// Each actuator's sensor models.
    pub sensors: [ActuatorSensors; 2],
    /// The vehicle's GNC sensors (with a vehicle).
    pub vehicle_sensors: Option<VehicleSensors>,
    /// The command watchdog, when configured.
    pub watchdog: Option<Watchdog>,
    /// The fault scenario, when configured.
    pub faults: Option<FaultSet>,
    /// Put the loop's health (TVC_LOOP) on the bus: for the realtime clock, where it means
    /// something; stepped runs leave it out so that their frames stay bit-identical.
    pub send_loop_status: bool,
    /// The `signals.csv` columns after `cycle,t_s`.
    pub signal_columns: Vec<String>,
}

/// The engine's mechanics wired to the bench protocol.
#[derive(Debug)]
pub struct TvcBench {
    protocol: Box<dyn Protocol>,
    mechanics: Box<dyn Mechanics>,
    gimbal_limit_deg: f64,
    period_s: f64,
    substeps: u32,
    substep_s: f64,
    cut_points: [CutPoint; 2],
    sensors: [ActuatorSensors; 2],
    vehicle_sensors: Option<VehicleSensors>,
    watchdog: Option<Watchdog>,
    faults: Option<FaultSet>,
    send_loop_status: bool,
    signal_columns: Vec<String>,
    signal_refs: Vec<SignalRef>,
    /// The command in force, and the stroke commands it makes (inverse kinematics).
    command: TvcCommand,
    stroke_cmd_m: Vector2<f64>,
    /// A board's demand per actuator at its cut point; `None`: the simulated EMA controller
    /// follows `stroke_cmd_m` (flight-computer cut point, or a board handed back by the
    /// watchdog).
    board_demand: [Option<EmaDemand>; 2],
    /// Board demands that came while the watchdog held a hold or neutral safe state: the
    /// latest per actuator, applied when it recovers.
    held_demands: [Option<Inbound>; 2],
    /// The flight computer's vehicle command in force (from the vehicle's initial state until
    /// the first), and what the landing did.
    vehicle_cmd: VehicleCommand,
    landing: LandingStats,
    error_sq_sum: Vector2<f64>,
    error_max: Vector2<f64>,
    cycles: u64,
    snapshot: Snapshot,
    metrics: MetricsAccumulator,
}

impl TvcBench {
    /// A bench at rest with a zero command; boards at their cut points demand nothing (zero
    /// torque or zero volts) until their first frame.
    pub fn new(parts: BenchParts) -> Self {
        let board_demand = parts.cut_points.map(|cut| match cut {
            CutPoint::FlightComputer => None,
            CutPoint::EmaController => Some(EmaDemand::MotorTorque { torque_n_m: 0.0 }),
            CutPoint::DriveVoltage => Some(EmaDemand::VoltageDq { volts_dq: [0.0; 2] }),
        });
        let signal_refs = parts
            .signal_columns
            .iter()
            .map(|name| SignalRef::find(name).unwrap_or_else(|| panic!("`{name}` is not in the signal catalogue")))
            .collect();
        // Until the flight computer's first vehicle command the vehicle keeps its initial
        // state: a frame that carries only some parts (a user protocol) changes only those.
        let vehicle_cmd = parts.mechanics.vehicle().map_or_else(VehicleCommand::default, |v| {
            let l = v.outputs().landing;
            VehicleCommand {
                engine_on: l.engine_on,
                throttle: l.throttle_target,
                legs_deploy: false,
                rcs_on: l.rcs_firing,
            }
        });
        let initial_attitude = parts.mechanics.vehicle().map(|v| v.outputs().attitude_wb);
        let metrics = MetricsAccumulator::new(parts.hard_stop_deg, parts.period_s, initial_attitude);
        TvcBench {
            metrics,
            vehicle_cmd,
            landing: LandingStats::default(),
            substep_s: parts.period_s / f64::from(parts.substeps),
            protocol: parts.protocol,
            mechanics: parts.mechanics,
            gimbal_limit_deg: parts.gimbal_limit_deg,
            period_s: parts.period_s,
            substeps: parts.substeps,
            cut_points: parts.cut_points,
            sensors: parts.sensors,
            vehicle_sensors: parts.vehicle_sensors,
            watchdog: parts.watchdog,
            faults: parts.faults,
            send_loop_status: parts.send_loop_status,
            signal_columns: parts.signal_columns,
            signal_refs,
            command: TvcCommand::default(),
            stroke_cmd_m: Vector2::zeros(),
            board_demand,
            held_demands: [None, None],
            error_sq_sum: Vector2::zeros(),
            error_max: Vector2::zeros(),
            cycles: 0,
            snapshot: Snapshot::default(),
        }
    }

    /// Peak forces, currents, hard-stop time and vehicle attitude so far.
    pub fn run_metrics(&self) -> RunMetrics {
        self.metrics.metrics()
    }

    /// The protocol binding (counters, DBC).
    pub fn protocol(&self) -> &dyn Protocol {
        self.protocol.as_ref()
    }

    /// What the actuators move.
    pub fn mechanics(&self) -> &dyn Mechanics {
        self.mechanics.as_ref()
    }

    /// The fault scenario (none when not configured).
    pub fn faults(&self) -> Option<&FaultSet> {
        self.faults.as_ref()
    }

    /// What the watchdog did so far (none when not configured).
    pub fn watchdog(&self) -> Option<WatchdogReport> {
        self.watchdog.as_ref().map(Watchdog::report)
    }

    /// Apply a command (clamped to the gimbal range).
    pub fn set_command(&mut self, command: TvcCommand) {
        let limit = self.gimbal_limit_deg;
        self.command = TvcCommand {
            pitch_deg: command.pitch_deg.clamp(-limit, limit),
            yaw_deg: command.yaw_deg.clamp(-limit, limit),
        };
        let q = Vector2::new(self.command.pitch_deg.to_radians(), self.command.yaw_deg.to_radians());
        self.stroke_cmd_m = strokes_from_angles(self.mechanics.geometry(), q);
    }

    /// What the landing did so far, and the throttle commands clamped.
    pub fn landing(&self) -> LandingStats {
        self.landing
    }

    /// The vehicle command in force.
    pub fn vehicle_command(&self) -> VehicleCommand {
        self.vehicle_cmd
    }

    /// A vehicle command: the parts the frame carries replace those in force; the vehicle
    /// clamps the throttle into its engine's range, and a clamp is counted. A non-finite
    /// throttle is kept as 0 in the command in force (the engine was told, and clamped it).
    fn command_vehicle(&mut self, command: VehicleCommand, fields: crate::protocol::VehicleFields) {
        let merged = fields.merge(&self.vehicle_cmd, &command);
        let outcome = self.mechanics.command(&merged);
        if outcome.throttle_clamped {
            self.landing.throttle_clamped += 1;
        }
        self.vehicle_cmd =
            VehicleCommand { throttle: if merged.throttle.is_finite() { merged.throttle } else { 0.0 }, ..merged };
    }

    /// Act on one request as if it came valid off the bus: what a frame-less host (the FMU,
    /// `tvc-fmu`) drives the bench by; a board's demand counts only at its actuator's cut
    /// point, and a command is clamped to the gimbal range.
    pub fn request(&mut self, inbound: Inbound) {
        self.apply(inbound);
    }

    /// Everything the last cycle produced (what `signals.csv` and the frames read).
    pub fn snapshot(&self) -> &Snapshot {
        &self.snapshot
    }

    /// Deflection recovered from the measured strokes, deg.
    pub fn measured_deg(&self) -> Vector2<f64> {
        Vector2::from(self.snapshot.gimbal_meas_deg)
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

    /// The actuator whose board sent `inbound`, when it is a demand its cut point takes, and
    /// the demand.
    fn board_demand_of(&self, inbound: &Inbound) -> Option<(usize, EmaDemand)> {
        let (k, cut, demand) = match *inbound {
            Inbound::TorqueDemand { actuator, torque_n_m } => {
                (actuator, CutPoint::EmaController, EmaDemand::MotorTorque { torque_n_m })
            }
            Inbound::VoltageDemand { actuator, volts_dq } => {
                (actuator, CutPoint::DriveVoltage, EmaDemand::VoltageDq { volts_dq })
            }
            Inbound::PhaseVoltageDemand { actuator, volts_abc } => {
                (actuator, CutPoint::DriveVoltage, EmaDemand::VoltageAbc { volts_abc })
            }
            Inbound::Command(_) | Inbound::Fault { .. } | Inbound::Vehicle { .. } => return None,
        };
        (self.cut_points.get(k) == Some(&cut)).then_some((k, demand))
    }

    /// Act on one valid request from the bus (a demand for an actuator not at its board's
    /// cut point is ignored).
    fn apply(&mut self, inbound: Inbound) {
        let board = self.board_demand_of(&inbound);
        if let Some((k, demand)) = board {
            if let Some(w) = self.watchdog.as_mut() {
                w.saw(WatchedPeer::Board(k));
                if w.holds_boards() {
                    // The safe state holds: the board is alive, its demand waits for the recovery.
                    self.held_demands[k] = Some(inbound);
                    return;
                }
            }
            self.board_demand[k] = Some(demand);
            return;
        }
        match inbound {
            Inbound::Command(command) => {
                self.set_command(command);
                if let Some(w) = self.watchdog.as_mut() {
                    w.saw(WatchedPeer::FlightComputer);
                }
            }
            Inbound::Vehicle { command, fields } => self.command_vehicle(command, fields),
            Inbound::Fault { index, active } => {
                // An index beyond the scenario is ignored (counted as a fault command only).
                if let Some(f) = self.faults.as_mut() {
                    f.switch(usize::from(index), active);
                }
            }
            Inbound::TorqueDemand { .. } | Inbound::VoltageDemand { .. } | Inbound::PhaseVoltageDemand { .. } => {}
        }
    }

    /// The watchdog's part of the update: on a trip, `hold` and `neutral` put both actuators
    /// under the simulated EMA controllers, holding the strokes of the moment or returning to
    /// neutral (a board's demands are kept aside meanwhile, and the latest applied on
    /// recovery); `zero_torque` disables both drives while it lasts.
    fn watch_commands(&mut self, cycle: u64) {
        let Some(event) = self.watchdog.as_mut().map(|w| w.check(cycle)) else { return };
        match event {
            WatchdogEvent::Quiet | WatchdogEvent::Tripped(SafeAction::ZeroTorque) => {}
            WatchdogEvent::Recovered => {
                for k in 0..2 {
                    if let Some(demand) = self.held_demands[k].take() {
                        self.apply(demand);
                    }
                }
            }
            WatchdogEvent::Tripped(SafeAction::Hold) => {
                let q = self.mechanics.angles_rad().map(f64::to_degrees);
                self.command = TvcCommand { pitch_deg: q[0], yaw_deg: q[1] };
                self.stroke_cmd_m = self.mechanics.strokes_m();
                self.board_demand = [None, None];
            }
            WatchdogEvent::Tripped(SafeAction::Neutral) => {
                self.set_command(TvcCommand::default());
                self.board_demand = [None, None];
            }
        }
    }

    /// This cycle's faults: how each stroke transducer reads, each actuator's line faults
    /// and whether its drive is on.
    fn faults_of_cycle(&mut self, cycle: u64) -> ([SensorFault; 2], [LineFaults; 2], [bool; 2]) {
        let torque_on = !self.watchdog.as_ref().is_some_and(Watchdog::torque_off);
        let Some(f) = self.faults.as_mut() else {
            return ([SensorFault::default(); 2], [LineFaults::default(); 2], [torque_on; 2]);
        };
        let truth = self.mechanics.strokes_m();
        f.begin_cycle(cycle, [truth[0], truth[1]]);
        ([f.sensor(0), f.sensor(1)], [f.line(0), f.line(1)], [f.drive_on(0) && torque_on, f.drive_on(1) && torque_on])
    }

    /// The sensors' readings and everything else of the cycle just run, for every consumer.
    fn take_snapshot(&mut self, cycle: u64, sensor_faults: [SensorFault; 2]) -> Snapshot {
        let truth = self.mechanics.strokes_m();
        let ema = [self.mechanics.ema_outputs(0), self.mechanics.ema_outputs(1)];
        let meas = [0, 1].map(|k| self.sensors[k].sample(&ema[k], sensor_faults[k].read(truth[k])));
        let measured_strokes_m = Vector2::new(meas[0].stroke_m, meas[1].stroke_m);
        let q = angles_from_strokes(self.mechanics.geometry(), measured_strokes_m)
            .unwrap_or_else(|| self.mechanics.angles_rad());
        let gimbal_true_rad = self.mechanics.angles_rad();
        let vehicle = self.mechanics.vehicle().map(|v| v.outputs());
        let gnc = match (vehicle.as_ref(), self.vehicle_sensors.as_mut()) {
            (Some(v), Some(sensors)) => {
                let faults = self.faults.as_mut().map_or_else(GncFaults::default, FaultSet::gnc);
                sensors.sample(v, &faults)
            }
            _ => Default::default(),
        };
        Snapshot {
            cycle,
            time_s: (cycle + 1) as f64 * self.period_s,
            gimbal_cmd_deg: [self.command.pitch_deg, self.command.yaw_deg],
            gimbal_meas_deg: [q[0].to_degrees(), q[1].to_degrees()],
            gimbal_true_rad: [gimbal_true_rad[0], gimbal_true_rad[1]],
            stroke_cmd_m: [self.stroke_cmd_m[0], self.stroke_cmd_m[1]],
            ema,
            meas,
            at_board: self.cut_points.map(|c| c != CutPoint::FlightComputer),
            watchdog_tripped: self.watchdog.as_ref().is_some_and(Watchdog::tripped),
            vehicle,
            gnc,
            vehicle_cmd: self.vehicle_cmd,
            loop_status: None,
        }
    }
}

impl BenchSystem for TvcBench {
    fn on_frame(&mut self, rx: &RxFrame) -> FrameKind {
        let (kind, inbounds) = self.protocol.receive(rx);
        for inbound in inbounds.iter() {
            self.apply(inbound);
        }
        kind
    }

    fn update(&mut self, cycle: u64) {
        self.watch_commands(cycle);
        let (sensor, line_faults, torque_enabled) = self.faults_of_cycle(cycle);
        let faulty_sensor = sensor.iter().any(|s| *s != SensorFault::default());
        for _ in 0..self.substeps {
            // The EMA controllers close their loops on the (possibly faulty) transducer:
            // commanding c against a reading r of the true stroke s is commanding c + s − r.
            let stroke_cmd = if faulty_sensor {
                let s = self.mechanics.strokes_m();
                [self.stroke_cmd_m[0] + s[0] - sensor[0].read(s[0]), self.stroke_cmd_m[1] + s[1] - sensor[1].read(s[1])]
            } else {
                [self.stroke_cmd_m[0], self.stroke_cmd_m[1]]
            };
            let inputs = [0, 1].map(|k| EmaInput {
                demand: self.board_demand[k].unwrap_or(EmaDemand::Stroke { stroke_m: stroke_cmd[k] }),
                torque_enabled: torque_enabled[k],
                line_faults: line_faults[k],
            });
            self.mechanics.step(&inputs, self.substep_s);
        }
        self.snapshot = self.take_snapshot(cycle, sensor);
        self.metrics.observe(&self.snapshot);
        if let Some(v) = self.snapshot.vehicle.as_ref() {
            self.landing.observe(&v.landing, v.velocity_w_m_s[0]);
        }
        let error = Vector2::new(self.command.pitch_deg, self.command.yaw_deg) - self.measured_deg();
        self.error_sq_sum += error.component_mul(&error);
        self.error_max = self.error_max.sup(&error.abs());
        self.cycles += 1;
    }

    fn write(&mut self, cycle: u64, loop_status: &LoopStatus, tx: &mut TxQueue) {
        self.snapshot.cycle = cycle;
        self.snapshot.loop_status = self.send_loop_status.then_some(*loop_status);
        self.protocol.transmit(&self.snapshot, &mut |frame| tx.push(frame));
        if let Some(f) = self.faults.as_mut() {
            f.on_send(cycle, tx);
        }
    }

    fn signal_names(&self) -> Vec<String> {
        self.signal_columns.clone()
    }

    fn signals(&self, out: &mut [f64]) {
        for (slot, signal) in out.iter_mut().zip(&self.signal_refs) {
            *slot = signal.value(&self.snapshot);
        }
    }
}
