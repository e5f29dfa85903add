//! What the actuators move, behind one interface: the engine on a rigid test stand
//! ([`TestStand`]), or the engine on the vehicle multibody model ([`Vehicle`], clamped or
//! flying). Both carry one [`ActuatorMount`]; the accessors of the actuators are the mount's.
//! The trait is implemented here, over what each model offers the crate, so that the
//! models import nothing of this module (the arrows run from here down).

use ema_models::{Ema, EmaInput, EmaOutputs, ParamError};
use nalgebra::Vector2;

use crate::gimbal::ActuatorGeometry;
use crate::mount::{ActuatorMount, Multibody};
use crate::params::{ActuatorParams, StandParams};
use crate::stand::TestStand;
use crate::vehicle::VehicleParams;
use crate::vehicle::{CommandOutcome, Vehicle, VehicleCommand};

/// What the actuators move: the engine on a rigid stand, or the engine on the vehicle
/// multibody model (clamped or flying).
pub trait Mechanics: std::fmt::Debug + Send {
    /// The actuator mount.
    fn mount(&self) -> &ActuatorMount;

    /// One physics substep of `dt`, each actuator driven by its input (the bench builds
    /// them: the one owner of an actuator's commands).
    fn step(&mut self, inputs: &[EmaInput; 2], dt: f64);

    /// True gimbal deflection `[pitch, yaw]`, rad.
    fn angles_rad(&self) -> Vector2<f64>;

    /// The vehicle, when there is one.
    fn vehicle(&self) -> Option<&Vehicle> {
        None
    }

    /// A flight computer's vehicle command (engine, legs, RCS), held until the next; a
    /// stand has none of these and ignores it.
    fn command(&mut self, _cmd: &VehicleCommand) -> CommandOutcome {
        CommandOutcome::default()
    }

    /// Largest physics step allowed, s, and what sets it (the mount's stiffest mode:
    /// [`ActuatorMount::max_step_s`]).
    fn max_step_s(&self) -> (f64, String) {
        self.mount().max_step_s()
    }

    /// Largest electrical step (drive and windings), s, and what sets it; `None` when no
    /// drive has a rate to resolve ([`ActuatorMount::max_electrical_step_s`]).
    fn max_electrical_step_s(&self) -> Option<(f64, String)> {
        self.mount().max_electrical_step_s()
    }

    /// Electrical steps per physics step for both actuators (the multi-rate split: the
    /// drives and windings step `n` times in each physics step; 1 is a single rate).
    fn set_electrical_substeps(&mut self, n: u32);

    /// Actuator geometry.
    fn geometry(&self) -> &[ActuatorGeometry; 2] {
        self.mount().geometry()
    }

    /// True strokes, m.
    fn strokes_m(&self) -> Vector2<f64> {
        self.mount().strokes_m()
    }

    /// Actuator outputs.
    fn ema_outputs(&self, k: usize) -> EmaOutputs {
        self.mount().ema_outputs(k)
    }

    /// The actuators.
    fn emas(&self) -> &[Ema; 2] {
        self.mount().emas()
    }
}

impl Mechanics for TestStand {
    fn mount(&self) -> &ActuatorMount {
        self.actuator_mount_ref()
    }

    fn step(&mut self, inputs: &[EmaInput; 2], dt: f64) {
        self.advance(inputs, dt);
    }

    fn set_electrical_substeps(&mut self, n: u32) {
        self.actuator_mount().set_electrical_substeps(n);
    }

    fn angles_rad(&self) -> Vector2<f64> {
        self.deflection_rad()
    }
}

impl Mechanics for Vehicle {
    fn mount(&self) -> &ActuatorMount {
        self.actuator_mount_ref()
    }

    /// The multibody with its actuators; then the tanks drain.
    fn step(&mut self, inputs: &[EmaInput; 2], dt: f64) {
        self.advance(inputs, dt);
    }

    fn set_electrical_substeps(&mut self, n: u32) {
        self.actuator_mount().set_electrical_substeps(n);
    }

    fn angles_rad(&self) -> Vector2<f64> {
        self.deflection_rad()
    }

    fn vehicle(&self) -> Option<&Vehicle> {
        Some(self)
    }

    fn command(&mut self, cmd: &VehicleCommand) -> CommandOutcome {
        Vehicle::command(self, cmd)
    }

    /// The mount's limit, or the vehicle's fastest slosh mode's or landing part's when
    /// that is faster.
    fn max_step_s(&self) -> (f64, String) {
        let mut worst = self.mount().max_step_s();
        for limit in [self.slosh_max_step_s(), self.landing_max_step_s()].into_iter().flatten() {
            if limit.0 < worst.0 {
                worst = limit;
            }
        }
        worst
    }
}

/// Inputs that drive both actuators by stroke commands, m (torque enabled, no faults): what
/// a test or a comparison without a bench gives [`Mechanics::step`].
pub fn stroke_inputs(stroke_cmd_m: Vector2<f64>) -> [EmaInput; 2] {
    [EmaInput::stroke(stroke_cmd_m[0]), EmaInput::stroke(stroke_cmd_m[1])]
}

/// The mechanics the parameters describe: the vehicle when there is a `vehicle` record, the
/// rigid test stand otherwise.
pub fn new_mechanics(
    stand: &StandParams,
    vehicle: Option<&VehicleParams>,
    actuators: &[ActuatorParams],
) -> Result<Box<dyn Mechanics>, ParamError> {
    Ok(match vehicle {
        None => Box::new(TestStand::new(stand, actuators)?),
        Some(v) => Box::new(Vehicle::new(v, stand, actuators)?),
    })
}
