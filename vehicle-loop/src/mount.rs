//! The actuator mount: the engine's gimbal ([`crate::gimbal`]) with its two EMAs and hard
//! stops, as the test stand and the vehicle both carry it. It owns the actuators, their
//! geometry and their stroke kinematics at the current gimbal state, and runs the order of
//! one substep: drive both actuators from the strokes of the substep's start, let the
//! multibody model move under their load ports, complete both actuators with the strokes it
//! reached.

use ema_models::{Ema, EmaInput, EmaOutputs, LoadPort, ParamError, StrokeState};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

use crate::gimbal::{angular_jacobian, hard_stop_torque, stroke_kinematics, stroke_kinematics_at};
use crate::gimbal::{ActuatorGeometry, Pose, StrokeKinematics};
use crate::params::{ActuatorParams, HardStopParams, StandParams};

/// The engine's gimbal, its hard stops and its two actuators.
#[derive(Clone, Debug)]
pub struct ActuatorMount {
    geometry: [ActuatorGeometry; 2],
    emas: [Ema; 2],
    /// Nozzle inertia about the gimbal, nozzle axes, kg·m².
    inertia: Matrix3<f64>,
    hard_stop: HardStopParams,
    /// Smaller of the nozzle's own inertias about the two gimbal axes, kg·m².
    stop_inertia_kg_m2: f64,
    /// The load's inertia seen along each stroke at zero deflection, kg.
    load_mass_kg: [f64; 2],
    /// Stroke kinematics of the current gimbal state.
    kin: [StrokeKinematics; 2],
}

/// The largest ω·dt a physics step may take for the fastest mode it must resolve.
/// Semi-implicit Euler is stable up to ω·dt = 2 (Kutta's RK3 to about 1.7 on an oscillation);
/// at 0.2 the frequency error is below 0.2% (error ≈ (ω·dt)²/24).
pub(crate) const OMEGA_DT: f64 = 0.2;

/// What a mount's actuators move: a multibody model that carries the mount.
pub(crate) trait Multibody {
    /// The mount it carries.
    fn actuator_mount(&mut self) -> &mut ActuatorMount;

    /// One multibody step of `dt` with the actuators' load ports held over it. Moves the
    /// mount to the new gimbal state ([`ActuatorMount::move_to`]) and returns the step's
    /// stroke accelerations, m/s².
    fn integrate(&mut self, ports: &[LoadPort; 2], dt: f64) -> [f64; 2];
}

/// One substep of the actuators and what they move, each actuator driven by its input:
/// drive both actuators, integrate the multibody, complete both actuators.
#[inline]
pub(crate) fn step<M: Multibody>(body: &mut M, inputs: &[EmaInput; 2], dt: f64) {
    let mount = body.actuator_mount();
    let load = [mount.stroke_state(0), mount.stroke_state(1)];
    let ports = [mount.emas[0].drive(&inputs[0], load[0], dt), mount.emas[1].drive(&inputs[1], load[1], dt)];
    let stroke_accel = body.integrate(&ports, dt);
    let mount = body.actuator_mount();
    let after = [mount.stroke_state(0), mount.stroke_state(1)];
    for ((ema, accel), after) in mount.emas.iter_mut().zip(stroke_accel).zip(after) {
        ema.complete(accel, after, dt);
    }
}

impl ActuatorMount {
    /// Geometry and actuators from the parameters (already validated), at zero deflection
    /// and at rest (the actuators are not yet reset to it: see [`Self::reset_emas`]).
    pub(crate) fn new(stand: &StandParams, actuators: &[ActuatorParams]) -> Result<Self, ParamError> {
        let geometry = [
            ActuatorGeometry::new(actuators[0].structure_attach_m, actuators[0].nozzle_attach_m),
            ActuatorGeometry::new(actuators[1].structure_attach_m, actuators[1].nozzle_attach_m),
        ];
        let i = stand.nozzle.inertia_about_gimbal_kg_m2;
        let inertia = Matrix3::from_diagonal(&Vector3::new(i[0], i[1], i[2]));
        let zero = Vector2::zeros();
        let mass_matrix = angular_jacobian(zero).transpose() * inertia * angular_jacobian(zero);
        let inv = mass_matrix.try_inverse().ok_or_else(|| ParamError::new("stand.nozzle", "singular inertia"))?;
        let neutral = [stroke_kinematics(&geometry[0], zero, zero), stroke_kinematics(&geometry[1], zero, zero)];
        let mut emas = Vec::with_capacity(2);
        let mut load_mass_kg = [0.0; 2];
        for (k, (a, kin)) in actuators.iter().zip(&neutral).enumerate() {
            // The load's inertia seen along this stroke at zero deflection: 1/(a M⁻¹ aᵀ).
            let jac = kin.jacobian;
            let compliance = (jac * inv * jac.transpose())[0];
            if !(compliance.is_finite() && compliance > 0.0) {
                return Err(ParamError::new(
                    format!("actuator[{k}].nozzle_attach_m"),
                    "the actuator has no lever arm about the gimbal",
                ));
            }
            load_mass_kg[k] = 1.0 / compliance;
            emas.push(Ema::new(&a.ema, load_mass_kg[k]).map_err(|e| e.within(&format!("actuator[{k}]")))?);
        }
        let jac = Matrix2::from_rows(&[neutral[0].jacobian, neutral[1].jacobian]);
        if jac.determinant().abs() < 1e-6 {
            return Err(ParamError::new("actuator", "the two actuators cannot move pitch and yaw independently"));
        }
        Ok(ActuatorMount {
            geometry,
            emas: [emas[0], emas[1]],
            inertia,
            hard_stop: stand.hard_stop.clone(),
            stop_inertia_kg_m2: mass_matrix[(0, 0)].min(mass_matrix[(1, 1)]),
            load_mass_kg,
            kin: neutral,
        })
    }

    /// The actuator geometry.
    pub fn geometry(&self) -> &[ActuatorGeometry; 2] {
        &self.geometry
    }

    /// Measured strokes, m.
    #[inline]
    pub fn strokes_m(&self) -> Vector2<f64> {
        Vector2::new(self.kin[0].stroke_m, self.kin[1].stroke_m)
    }

    /// Actuator outputs.
    #[inline]
    pub fn ema_outputs(&self, k: usize) -> EmaOutputs {
        self.emas[k].outputs()
    }

    /// The actuators (read-only).
    pub fn emas(&self) -> &[Ema; 2] {
        &self.emas
    }

    /// Largest physics step that resolves the mount's stiffest mode (the gimbal hard stops,
    /// or an actuator's fastest rate at its load mass), s, with the name of what sets it.
    /// Semi-implicit Euler is stable up to ω·dt = 2; we ask ω·dt ≤ 0.2, where its frequency
    /// error is below 0.2% (error ≈ (ω·dt)²/24). An actuator's electrical rates (its drive)
    /// are resolved by its electrical step, the physics step over its electrical substeps.
    pub fn max_step_s(&self) -> (f64, String) {
        let mut worst = (
            OMEGA_DT / (self.hard_stop.stiffness_n_m_per_rad / self.stop_inertia_kg_m2).sqrt(),
            "the gimbal hard stops".to_string(),
        );
        for (k, (ema, load_mass)) in self.emas.iter().zip(&self.load_mass_kg).enumerate() {
            let rates = ema.step_rates(*load_mass);
            let n = ema.electrical_substeps();
            for ((omega, what), steps) in [(rates.mechanical, 1), (rates.electrical, n)] {
                let limit = f64::from(steps) * OMEGA_DT / omega;
                if omega > 0.0 && limit < worst.0 {
                    let per = if steps > 1 {
                        format!(" at {steps} electrical steps per physics step")
                    } else {
                        String::new()
                    };
                    worst = (limit, format!("actuator[{k}]'s {what} ({omega:.0} rad/s){per}"));
                }
            }
        }
        worst
    }

    /// Largest electrical step (the drive's and the windings' step) that resolves the
    /// actuators' fastest electrical rate, s, with what sets it; `None` when no drive has one.
    pub fn max_electrical_step_s(&self) -> Option<(f64, String)> {
        let mut worst: Option<(f64, String)> = None;
        for (k, ema) in self.emas.iter().enumerate() {
            let (omega, what) = ema.step_rates(0.0).electrical;
            if omega > 0.0 && worst.as_ref().is_none_or(|w| OMEGA_DT / omega < w.0) {
                worst = Some((OMEGA_DT / omega, format!("actuator[{k}]'s {what} ({omega:.0} rad/s)")));
            }
        }
        worst
    }

    /// Electrical steps per physics step for both actuators (the multi-rate split; 1 is a
    /// single rate).
    pub fn set_electrical_substeps(&mut self, n: u32) {
        for ema in &mut self.emas {
            ema.set_electrical_substeps(n);
        }
    }

    /// Nozzle inertia about the gimbal, nozzle axes, kg·m².
    #[inline]
    pub(crate) fn inertia(&self) -> Matrix3<f64> {
        self.inertia
    }

    /// Stroke kinematics of the current gimbal state.
    #[inline]
    pub(crate) fn kinematics(&self) -> &[StrokeKinematics; 2] {
        &self.kin
    }

    /// Hard-stop torques on the two gimbal angles at `q`, `qd`, N·m.
    #[inline]
    pub(crate) fn hard_stop_torques(&self, q: Vector2<f64>, qd: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(hard_stop_torque(&self.hard_stop, q[0], qd[0]), hard_stop_torque(&self.hard_stop, q[1], qd[1]))
    }

    /// The gimbal moved to `pose` at rates `qd`: the strokes follow.
    #[inline]
    pub(crate) fn move_to(&mut self, pose: &Pose, qd: Vector2<f64>) {
        for k in 0..2 {
            self.kin[k] = stroke_kinematics_at(&self.geometry[k], pose, qd);
        }
    }

    /// The actuators at rest on the current strokes.
    pub(crate) fn reset_emas(&mut self) {
        for k in 0..2 {
            let stroke = self.stroke_state(k);
            self.emas[k].reset_to(stroke);
        }
    }

    #[inline]
    fn stroke_state(&self, k: usize) -> StrokeState {
        StrokeState { stroke_m: self.kin[k].stroke_m, stroke_rate_m_s: self.kin[k].rate_m_s }
    }
}
