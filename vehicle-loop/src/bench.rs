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

use crate::protocol::{BenchProtocol, EmaStatus, TvcCommand};
use crate::stand::{angles_from_strokes, strokes_from_angles, TestStand};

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

/// The engine on its stand, wired to the bench protocol.
#[derive(Debug)]
pub struct TvcBench {
    protocol: BenchProtocol,
    stand: TestStand,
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
    pub fn new(protocol: BenchProtocol, stand: TestStand, gimbal_limit_deg: f64, period_s: f64, substeps: u32) -> Self {
        TvcBench {
            protocol,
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
        }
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
    pub fn protocol(&self) -> &BenchProtocol {
        &self.protocol
    }

    /// The test stand.
    pub fn stand(&self) -> &TestStand {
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
}

impl BenchSystem for TvcBench {
    fn on_frame(&mut self, rx: &RxFrame) -> FrameKind {
        let (kind, command) = self.protocol.receive(rx);
        if let Some(command) = command {
            self.set_command(command);
        }
        kind
    }

    fn update(&mut self, _cycle: u64) {
        for _ in 0..self.substeps {
            self.stand.step(self.stroke_cmd_m, self.substep_s);
        }
        let truth = self.stand.strokes_m();
        for (k, sensor) in self.stroke_sensors.iter_mut().enumerate() {
            self.measured_strokes_m[k] = sensor.as_mut().map_or(truth[k], |s| s.sample(truth[k]));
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
        let status = [self.status(0), self.status(1)];
        let (pitch, yaw) = (self.measured_deg[0], self.measured_deg[1]);
        let health = self.send_loop_status.then_some(loop_status);
        self.protocol.telemetry(cycle, pitch, yaw, &status, health, &mut |frame| tx.push(frame));
    }

    fn signal_names(&self) -> Vec<String> {
        SIGNAL_NAMES.iter().map(|s| s.to_string()).collect()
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
    }
}
