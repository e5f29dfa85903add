//! What the actuators move, behind one interface: the engine on a rigid test stand, or the
//! engine on the vehicle multibody model (clamped or flying).

use ema_models::{Ema, EmaOutputs};
use nalgebra::Vector2;

use crate::stand::{ActuatorGeometry, TestStand};
use crate::vehicle::Vehicle;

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

    /// One physics substep.
    pub fn step(&mut self, stroke_cmd_m: Vector2<f64>, dt: f64) {
        match self {
            Mechanics::Stand(s) => s.step(stroke_cmd_m, dt),
            Mechanics::Vehicle(v) => v.step(stroke_cmd_m, dt),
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
