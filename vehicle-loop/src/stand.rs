//! The engine on a test stand: a nozzle on a two-axis (Cardan) gimbal, moved by
//! two EMAs acting between attach points on the structure and on the nozzle.
//!
//! Coordinates `q = [pitch, yaw]`: the outer gimbal turns about the stand's y axis
//! (pitch), the inner one about the nozzle's z axis (yaw): `R(q) = Ry(pitch)·Rz(yaw)`,
//! so the body angular velocity is `ω = Jω(q)·q̇` with `Jω = [Rz(yaw)ᵀ·e_y, e_z]`.
//!
//! Dynamics (a rigid body about a fixed point, in reduced coordinates, solved
//! exactly with a 2×2 mass-matrix solve each substep):
//!
//! ```text
//! (Jωᵀ I Jω + Σ m_i a_iᵀ a_i) q̈ = Σ a_iᵀ (f_i − m_i c_i) + Jωᵀ (τ_gravity − I J̇ω q̇ − ω × I ω)
//! ```
//!
//! with `I` the nozzle inertia about the gimbal, `a_i = ∂L_i/∂q` the stroke Jacobian of
//! actuator i (pin-to-pin length `L_i = |R·B_i − A_i|`), `c_i = L̈_i − a_i q̈` its
//! velocity-product term, and `(f_i, m_i)` the actuator's [`LoadPort`]: its force and
//! the mass rigidly tied to its stroke (the rotor reflected through the screw).
//! The thrust acts through the gimbal point and so exerts no moment about it.
//! Integration: semi-implicit (symplectic) Euler per substep.

use ema_models::{Ema, EmaInput, EmaOutputs, LoadPort, StrokeState};
use nalgebra::{Matrix2, Matrix3, Matrix3x2, RowVector2, Vector2, Vector3};

use crate::config::{ActuatorConfig, HardStopConfig, StandConfig};

/// A one-sided contact at ±`angle_rad`: beyond the stop a spring-damper pushes back;
/// the damping part is limited by the spring part so the contact never pulls
/// (Modelica `ElastoGap`). Returns the generalized torque, N·m.
pub fn hard_stop_torque(stop: &HardStopConfig, angle_rad: f64, rate_rad_s: f64) -> f64 {
    let limit = stop.angle_deg.to_radians();
    let penetration = angle_rad.abs() - limit;
    if penetration <= 0.0 {
        return 0.0;
    }
    let spring = stop.stiffness_n_m_per_rad * penetration;
    // Along the outward direction: the spring pushes inward, the damper opposes outward motion.
    let outward_rate = rate_rad_s * angle_rad.signum();
    let damper = (stop.damping_n_m_s_per_rad * outward_rate).clamp(-spring, spring);
    -(spring + damper) * angle_rad.signum()
}

/// Attach-point geometry of one actuator.
#[derive(Clone, Copy, Debug)]
pub struct ActuatorGeometry {
    /// Attach point on the structure, stand axes, m.
    pub structure_attach_m: Vector3<f64>,
    /// Attach point on the nozzle, nozzle axes, m.
    pub nozzle_attach_m: Vector3<f64>,
    /// Pin-to-pin length at zero deflection, m.
    pub neutral_length_m: f64,
}

impl ActuatorGeometry {
    /// Geometry from the configured attach points.
    pub fn new(structure: [f64; 3], nozzle: [f64; 3]) -> Self {
        let structure_attach_m = Vector3::from(structure);
        let nozzle_attach_m = Vector3::from(nozzle);
        ActuatorGeometry {
            structure_attach_m,
            nozzle_attach_m,
            neutral_length_m: (nozzle_attach_m - structure_attach_m).norm(),
        }
    }
}

/// Rotation of the nozzle, `Ry(pitch)·Rz(yaw)`.
pub fn rotation(q: Vector2<f64>) -> Matrix3<f64> {
    Pose::new(q, Vector2::zeros()).r
}

/// `Jω(q)`: body angular velocity per coordinate rate.
fn angular_jacobian(q: Vector2<f64>) -> Matrix3x2<f64> {
    Pose::new(q, Vector2::zeros()).jw
}

/// The gimbal's orientation terms at one configuration and rate: computed once per
/// substep and shared by both actuators and the mass-matrix solve (recomputing their sines
/// and cosines at each use was most of the stand's step time).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pose {
    /// `R(q)`.
    pub(crate) r: Matrix3<f64>,
    /// `Jω(q)`.
    pub(crate) jw: Matrix3x2<f64>,
    /// `J̇ω(q, q̇)·q̇`.
    pub(crate) jdot_qdot: Vector3<f64>,
}

impl Pose {
    pub(crate) fn new(q: Vector2<f64>, qd: Vector2<f64>) -> Self {
        let (sp, cp) = q[0].sin_cos();
        let (sy, cy) = q[1].sin_cos();
        // Ry(pitch)·Rz(yaw), multiplied out.
        let r = Matrix3::new(cp * cy, -cp * sy, sp, sy, cy, 0.0, -sp * cy, sp * sy, cp);
        Pose {
            r,
            jw: Matrix3x2::new(sy, 0.0, cy, 0.0, 0.0, 1.0),
            jdot_qdot: Vector3::new(cy, -sy, 0.0) * (qd[1] * qd[0]),
        }
    }
}

/// Kinematics of one actuator at a configuration.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StrokeKinematics {
    /// Stroke (length minus neutral length), m.
    pub(crate) stroke_m: f64,
    /// Stroke rate, m/s.
    pub(crate) rate_m_s: f64,
    /// `∂L/∂q`.
    pub(crate) jacobian: RowVector2<f64>,
    /// `L̈ − a·q̈`, m/s².
    pub(crate) velocity_term: f64,
}

fn stroke_kinematics(g: &ActuatorGeometry, q: Vector2<f64>, qd: Vector2<f64>) -> StrokeKinematics {
    stroke_kinematics_at(g, &Pose::new(q, qd), qd)
}

pub(crate) fn stroke_kinematics_at(g: &ActuatorGeometry, pose: &Pose, qd: Vector2<f64>) -> StrokeKinematics {
    let (r, jw) = (pose.r, pose.jw);
    let p = r * g.nozzle_attach_m; // attach point on the nozzle, stand axes
    let d = p - g.structure_attach_m;
    let length = d.norm();
    let u = d / length;
    // a = (B × Rᵀu)ᵀ Jω
    let lever = g.nozzle_attach_m.cross(&(r.transpose() * u));
    let jacobian = lever.transpose() * jw;
    let omega_s = r * (jw * qd);
    let p_dot = omega_s.cross(&p);
    let rate = u.dot(&p_dot);
    let alpha_vel_s = r * pose.jdot_qdot;
    let p_ddot_vel = alpha_vel_s.cross(&p) + omega_s.cross(&p_dot);
    let velocity_term = u.dot(&p_ddot_vel) + (p_dot.norm_squared() - rate * rate) / length;
    StrokeKinematics { stroke_m: length - g.neutral_length_m, rate_m_s: rate, jacobian, velocity_term }
}

/// Strokes at a deflection (the inverse kinematics of the commands).
pub fn strokes_from_angles(geometry: &[ActuatorGeometry; 2], q: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(
        stroke_kinematics(&geometry[0], q, Vector2::zeros()).stroke_m,
        stroke_kinematics(&geometry[1], q, Vector2::zeros()).stroke_m,
    )
}

/// Inputs that drive both actuators by stroke commands, m (torque enabled, no faults).
pub fn stroke_inputs(stroke_cmd_m: Vector2<f64>) -> [EmaInput; 2] {
    [EmaInput::stroke(stroke_cmd_m[0]), EmaInput::stroke(stroke_cmd_m[1])]
}

/// Deflection from the two strokes (as a controller would from its LVDTs), by
/// Newton's method from zero deflection. `None` when the strokes are unreachable.
pub fn angles_from_strokes(geometry: &[ActuatorGeometry; 2], strokes_m: Vector2<f64>) -> Option<Vector2<f64>> {
    let mut q = Vector2::zeros();
    for _ in 0..20 {
        let k0 = stroke_kinematics(&geometry[0], q, Vector2::zeros());
        let k1 = stroke_kinematics(&geometry[1], q, Vector2::zeros());
        let residual = Vector2::new(k0.stroke_m, k1.stroke_m) - strokes_m;
        if residual.amax() < 1e-13 {
            return Some(q);
        }
        let jac = Matrix2::from_rows(&[k0.jacobian, k1.jacobian]);
        q -= jac.try_inverse()? * residual;
        if !q.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    None
}

/// The engine's gimbal and its two actuators, as the stand and the vehicle both build them.
#[derive(Clone, Debug)]
pub(crate) struct EngineMount {
    pub(crate) geometry: [ActuatorGeometry; 2],
    pub(crate) emas: [Ema; 2],
    /// Nozzle inertia about the gimbal, nozzle axes, kg·m².
    pub(crate) inertia: Matrix3<f64>,
    /// Smaller of the nozzle's own inertias about the two gimbal axes, kg·m².
    pub(crate) stop_inertia_kg_m2: f64,
    /// The load's inertia seen along each stroke at zero deflection, kg.
    pub(crate) load_mass_kg: [f64; 2],
    /// Stroke kinematics at zero deflection, at rest.
    pub(crate) neutral: [StrokeKinematics; 2],
}

impl EngineMount {
    /// Geometry and actuators from the configuration (already validated).
    pub(crate) fn new(stand: &StandConfig, actuators: &[ActuatorConfig]) -> Result<Self, ema_models::ParamError> {
        let geometry = [
            ActuatorGeometry::new(actuators[0].structure_attach_m, actuators[0].nozzle_attach_m),
            ActuatorGeometry::new(actuators[1].structure_attach_m, actuators[1].nozzle_attach_m),
        ];
        let i = stand.nozzle.inertia_about_gimbal_kg_m2;
        let inertia = Matrix3::from_diagonal(&Vector3::new(i[0], i[1], i[2]));
        let zero = Vector2::zeros();
        let mass_matrix = angular_jacobian(zero).transpose() * inertia * angular_jacobian(zero);
        let inv =
            mass_matrix.try_inverse().ok_or_else(|| ema_models::ParamError::new("stand.nozzle", "singular inertia"))?;
        let neutral = [stroke_kinematics(&geometry[0], zero, zero), stroke_kinematics(&geometry[1], zero, zero)];
        let mut emas = Vec::with_capacity(2);
        let mut load_mass_kg = [0.0; 2];
        for (k, (a, kin)) in actuators.iter().zip(&neutral).enumerate() {
            // The load's inertia seen along this stroke at zero deflection: 1/(a M⁻¹ aᵀ).
            let jac = kin.jacobian;
            let compliance = (jac * inv * jac.transpose())[0];
            if !(compliance.is_finite() && compliance > 0.0) {
                return Err(ema_models::ParamError::new(
                    format!("actuator[{k}].nozzle_attach_m"),
                    "the actuator has no lever arm about the gimbal",
                ));
            }
            load_mass_kg[k] = 1.0 / compliance;
            emas.push(Ema::new(&a.ema_params(), load_mass_kg[k]).map_err(|e| e.within(&format!("actuator[{k}]")))?);
        }
        let jac = Matrix2::from_rows(&[neutral[0].jacobian, neutral[1].jacobian]);
        if jac.determinant().abs() < 1e-6 {
            return Err(ema_models::ParamError::new(
                "actuator",
                "the two actuators cannot move pitch and yaw independently",
            ));
        }
        Ok(EngineMount {
            geometry,
            emas: [emas[0], emas[1]],
            inertia,
            stop_inertia_kg_m2: mass_matrix[(0, 0)].min(mass_matrix[(1, 1)]),
            load_mass_kg,
            neutral,
        })
    }
}

/// Largest physics step that resolves the gimbal's stiffest mode, s, with the name of what
/// sets it. Semi-implicit Euler is stable up to ω·dt = 2; we ask ω·dt ≤ 0.2, where its
/// frequency error is below 0.2% (error ≈ (ω·dt)²/24).
pub(crate) fn max_step_s(
    hard_stop: &HardStopConfig,
    stop_inertia_kg_m2: f64,
    emas: &[Ema; 2],
    load_mass_kg: &[f64; 2],
) -> (f64, String) {
    const OMEGA_DT: f64 = 0.2;
    let mut worst =
        (OMEGA_DT / (hard_stop.stiffness_n_m_per_rad / stop_inertia_kg_m2).sqrt(), "the gimbal hard stops".to_string());
    for (k, (ema, load_mass)) in emas.iter().zip(load_mass_kg).enumerate() {
        let (omega, what) = ema.fastest_rate_rad_s(*load_mass);
        if omega > 0.0 && OMEGA_DT / omega < worst.0 {
            worst = (OMEGA_DT / omega, format!("actuator[{k}]'s {what} ({omega:.0} rad/s)"));
        }
    }
    worst
}

/// The nozzle and its two actuators.
#[derive(Clone, Debug)]
pub struct TestStand {
    geometry: [ActuatorGeometry; 2],
    emas: [Ema; 2],
    inertia: Matrix3<f64>,
    mass_kg: f64,
    com_body_m: Vector3<f64>,
    gravity_m_s2: Vector3<f64>,
    hard_stop: HardStopConfig,
    /// Smaller of the nozzle's own inertias about the two gimbal axes, kg·m².
    stop_inertia_kg_m2: f64,
    /// The load's inertia seen along each stroke at zero deflection, kg.
    load_mass_kg: [f64; 2],
    q: Vector2<f64>,
    qd: Vector2<f64>,
    /// Orientation terms of `(q, qd)`.
    pose: Pose,
    kin: [StrokeKinematics; 2],
}

impl TestStand {
    /// Build from the configuration (already validated).
    pub fn new(stand: &StandConfig, actuators: &[ActuatorConfig]) -> Result<Self, ema_models::ParamError> {
        let mount = EngineMount::new(stand, actuators)?;
        let zero = Vector2::zeros();
        let mut test_stand = TestStand {
            geometry: mount.geometry,
            emas: mount.emas,
            inertia: mount.inertia,
            mass_kg: stand.nozzle.mass_kg,
            com_body_m: Vector3::new(stand.nozzle.com_offset_m, 0.0, 0.0),
            gravity_m_s2: Vector3::from(stand.gravity_m_s2),
            hard_stop: stand.hard_stop.clone(),
            stop_inertia_kg_m2: mount.stop_inertia_kg_m2,
            load_mass_kg: mount.load_mass_kg,
            q: zero,
            qd: zero,
            pose: Pose::new(zero, zero),
            kin: mount.neutral,
        };
        test_stand.reset();
        Ok(test_stand)
    }

    /// Largest physics step that resolves the stand's stiffest mode, s, with the name of
    /// what sets it.
    pub fn max_step_s(&self) -> (f64, String) {
        max_step_s(&self.hard_stop, self.stop_inertia_kg_m2, &self.emas, &self.load_mass_kg)
    }

    /// Back to rest at zero deflection.
    pub fn reset(&mut self) {
        self.q = Vector2::zeros();
        self.qd = Vector2::zeros();
        self.update_kinematics();
        for k in 0..2 {
            self.emas[k].reset_to(self.stroke_state(k));
        }
    }

    /// The actuator geometry.
    pub fn geometry(&self) -> &[ActuatorGeometry; 2] {
        &self.geometry
    }

    /// Deflection `[pitch, yaw]`, rad.
    pub fn angles_rad(&self) -> Vector2<f64> {
        self.q
    }

    /// Deflection rates, rad/s.
    pub fn rates_rad_s(&self) -> Vector2<f64> {
        self.qd
    }

    /// Measured strokes, m.
    pub fn strokes_m(&self) -> Vector2<f64> {
        Vector2::new(self.kin[0].stroke_m, self.kin[1].stroke_m)
    }

    /// Actuator outputs.
    pub fn ema_outputs(&self, k: usize) -> EmaOutputs {
        self.emas[k].outputs()
    }

    /// The actuators (read-only).
    pub fn emas(&self) -> &[Ema; 2] {
        &self.emas
    }

    /// Actuator `k`, to switch its torque or inject its faults.
    pub fn ema_mut(&mut self, k: usize) -> &mut Ema {
        &mut self.emas[k]
    }

    fn stroke_state(&self, k: usize) -> StrokeState {
        StrokeState { stroke_m: self.kin[k].stroke_m, stroke_rate_m_s: self.kin[k].rate_m_s }
    }

    fn update_kinematics(&mut self) {
        self.pose = Pose::new(self.q, self.qd);
        for k in 0..2 {
            self.kin[k] = stroke_kinematics_at(&self.geometry[k], &self.pose, self.qd);
        }
    }

    /// Mechanical energy: kinetic (nozzle and the rotors rigidly tied to it) plus
    /// gravitational potential (the hard stops' elastic energy is not included), J.
    pub fn mechanical_energy_j(&self) -> f64 {
        let w = angular_jacobian(self.q) * self.qd;
        let mut energy = 0.5 * w.dot(&(self.inertia * w));
        for k in 0..2 {
            let rotor_speed = self.emas[k].ratio_rad_per_m() * self.kin[k].rate_m_s;
            energy += 0.5 * self.emas[k].rotor_inertia_kg_m2() * rotor_speed * rotor_speed;
        }
        let com_stand = rotation(self.q) * self.com_body_m;
        energy - self.mass_kg * self.gravity_m_s2.dot(&com_stand)
    }

    /// Advance by `dt`, each actuator driven by its input.
    pub fn step(&mut self, inputs: &[EmaInput; 2], dt: f64) {
        let load = [self.stroke_state(0), self.stroke_state(1)];
        let ports = [self.emas[0].drive(&inputs[0], load[0], dt), self.emas[1].drive(&inputs[1], load[1], dt)];
        let stroke_accel = self.integrate(&ports, dt);
        let load_after = [self.stroke_state(0), self.stroke_state(1)];
        for ((ema, accel), after) in self.emas.iter_mut().zip(stroke_accel).zip(load_after) {
            ema.complete(accel, after, dt);
        }
    }

    /// The multibody step for given actuator ports; returns the stroke accelerations.
    fn integrate(&mut self, ports: &[LoadPort; 2], dt: f64) -> [f64; 2] {
        // Pose of the current (q, q̇): update_kinematics ran after they last changed.
        let Pose { r, jw, jdot_qdot } = self.pose;
        let w = jw * self.qd;
        let gravity_torque = self.com_body_m.cross(&(r.transpose() * (self.gravity_m_s2 * self.mass_kg)));
        let gyro = self.inertia * jdot_qdot + w.cross(&(self.inertia * w));
        let mut mass = jw.transpose() * self.inertia * jw;
        let stops = Vector2::new(
            hard_stop_torque(&self.hard_stop, self.q[0], self.qd[0]),
            hard_stop_torque(&self.hard_stop, self.q[1], self.qd[1]),
        );
        let mut force = jw.transpose() * (gravity_torque - gyro) + stops;
        for (kin, port) in self.kin.iter().zip(ports) {
            let a = kin.jacobian;
            mass += a.transpose() * a * port.rigid_mass_kg;
            force += a.transpose() * (port.force_n - port.rigid_mass_kg * kin.velocity_term);
        }
        // The mass matrix is symmetric positive definite; a 2×2 inverse cannot fail for it.
        let qdd = mass.try_inverse().map_or(Vector2::zeros(), |inv| inv * force);
        let stroke_accel = [
            (self.kin[0].jacobian * qdd)[0] + self.kin[0].velocity_term,
            (self.kin[1].jacobian * qdd)[0] + self.kin[1].velocity_term,
        ];
        self.qd += qdd * dt;
        self.q += self.qd * dt;
        self.update_kinematics();
        stroke_accel
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BenchConfig;

    fn default_stand() -> TestStand {
        let c = BenchConfig::embedded().unwrap();
        TestStand::new(&c.stand, &c.actuator).unwrap()
    }

    fn grid() -> impl Iterator<Item = Vector2<f64>> {
        (-6..=6).flat_map(|p| (-6..=6).map(move |y| Vector2::new(f64::from(p).to_radians(), f64::from(y).to_radians())))
    }

    /// The multiplied-out rotation is nalgebra's `Ry(pitch)·Rz(yaw)` from axis angles.
    #[test]
    fn the_pose_rotation_is_pitch_about_y_then_yaw_about_z() {
        use nalgebra::{Rotation3, Vector3 as V3};
        for q in grid() {
            let expected =
                Rotation3::from_axis_angle(&V3::y_axis(), q[0]) * Rotation3::from_axis_angle(&V3::z_axis(), q[1]);
            assert!((rotation(q) - expected.matrix()).abs().max() < 1e-15, "{q:?}");
        }
    }

    #[test]
    fn angles_and_strokes_round_trip_over_the_gimbal_range() {
        let stand = default_stand();
        for q in grid() {
            let strokes = strokes_from_angles(stand.geometry(), q);
            let back = angles_from_strokes(stand.geometry(), strokes).unwrap();
            assert!((back - q).amax() < 1e-11, "{q} -> {strokes} -> {back}");
        }
    }

    /// Zero deflection, default geometry: EMA1 along x at z = 0.45 m from the gimbal
    /// moves pitch with a 0.45 m lever arm; EMA2 at y = -0.45 m moves yaw likewise.
    #[test]
    fn lever_arms_at_neutral_are_the_attach_offsets() {
        let stand = default_stand();
        let a1 = stroke_kinematics(&stand.geometry()[0], Vector2::zeros(), Vector2::zeros()).jacobian;
        let a2 = stroke_kinematics(&stand.geometry()[1], Vector2::zeros(), Vector2::zeros()).jacobian;
        assert!((a1[0] - 0.45).abs() < 1e-12 && a1[1].abs() < 1e-12, "{a1}");
        assert!(a2[0].abs() < 1e-12 && (a2[1] - 0.45).abs() < 1e-12, "{a2}");
    }

    #[test]
    fn stroke_jacobian_and_velocity_term_match_finite_differences() {
        let stand = default_stand();
        let h = 1e-6;
        for g in stand.geometry() {
            for q in grid().step_by(7) {
                let qd = Vector2::new(0.3, -0.2);
                let qdd = Vector2::new(1.5, 2.0);
                let k = stroke_kinematics(g, q, qd);
                let length = |q: Vector2<f64>| stroke_kinematics(g, q, Vector2::zeros()).stroke_m;
                for j in 0..2 {
                    let mut e = Vector2::zeros();
                    e[j] = h;
                    let fd = (length(q + e) - length(q - e)) / (2.0 * h);
                    assert!((fd - k.jacobian[j]).abs() < 1e-8, "dL/dq{j}: {fd} vs {}", k.jacobian[j]);
                }
                // L along q(t) = q + qd t + qdd t²/2: L̈(0) by central differences.
                let path = |t: f64| length(q + qd * t + qdd * (0.5 * t * t));
                let dt = 1e-4;
                let l_ddot = (path(dt) - 2.0 * path(0.0) + path(-dt)) / (dt * dt);
                let l_dot = (path(dt) - path(-dt)) / (2.0 * dt);
                assert!((l_dot - k.rate_m_s).abs() < 1e-8, "{l_dot} vs {}", k.rate_m_s);
                let predicted = (k.jacobian * qdd)[0] + k.velocity_term;
                assert!((l_ddot - predicted).abs() < 1e-5, "{l_ddot} vs {predicted}");
            }
        }
    }

    /// Unpowered actuators (zero torque, rotors still tied to the strokes): the nozzle is
    /// a pendulum. Small-angle frequency ω² = m·g·l / (J_yy + J_rotor·N²·r²), r = 0.45 m;
    /// energy is conserved by the (symplectic) integrator to within its O(dt) wobble.
    #[test]
    fn unpowered_nozzle_swings_as_the_closed_form_pendulum() {
        let mut stand = default_stand();
        let ratio = stand.emas()[0].ratio_rad_per_m();
        let rotor = stand.emas()[0].rotor_inertia_kg_m2();
        let rigid = rotor * ratio * ratio;
        let ports = [LoadPort { force_n: 0.0, rigid_mass_kg: rigid }; 2];
        stand.q = Vector2::new(0.2f64.to_radians(), 0.0);
        stand.update_kinematics();
        let e0 = stand.mechanical_energy_j();
        let dt = 1e-4;
        let mut crossings = Vec::new();
        let mut prev = stand.q[0];
        let mut worst_energy = 0.0f64;
        for i in 1..=200_000 {
            stand.integrate(&ports, dt);
            let now = stand.q[0];
            if prev > 0.0 && now <= 0.0 {
                crossings.push(i as f64 * dt - dt * now / (now - prev));
            }
            prev = now;
            worst_energy = worst_energy.max((stand.mechanical_energy_j() - e0).abs());
        }
        let periods = (crossings.len() - 1) as f64;
        let measured_period = (crossings[crossings.len() - 1] - crossings[0]) / periods;
        let omega = (100.0 * 9.80665 * 0.4 / (30.0 + rigid * 0.45 * 0.45)).sqrt();
        let expected_period = 2.0 * std::f64::consts::PI / omega;
        assert!((measured_period / expected_period - 1.0).abs() < 0.002, "{measured_period} vs {expected_period}");
        let swing_energy = 100.0 * 9.80665 * 0.4 * (1.0 - 0.2f64.to_radians().cos());
        assert!(worst_energy < 0.01 * swing_energy, "energy error {worst_energy} J of {swing_energy} J");
        // EMA2's rotor, tied to a stroke that pitch changes at second order, couples a
        // little into yaw (the geometry has no y-mirror symmetry); it must stay tiny.
        assert!(stand.q[1].abs() < 1e-5, "yaw moved: {}", stand.q[1]);
    }

    /// With gravity off and both axes swinging, the Cardan coupling must still conserve energy.
    #[test]
    fn coupled_free_motion_conserves_energy() {
        let mut stand = default_stand();
        stand.gravity_m_s2 = Vector3::zeros();
        let rigid = stand.emas()[0].rotor_inertia_kg_m2() * stand.emas()[0].ratio_rad_per_m().powi(2);
        let ports = [LoadPort { force_n: 0.0, rigid_mass_kg: rigid }; 2];
        stand.q = Vector2::new(0.03, -0.02);
        stand.qd = Vector2::new(0.5, 0.8);
        stand.update_kinematics();
        let e0 = stand.mechanical_energy_j();
        for _ in 0..1000 {
            stand.integrate(&ports, 1e-5);
        }
        let e1 = stand.mechanical_energy_j();
        assert!((e1 / e0 - 1.0).abs() < 1e-4, "{e0} -> {e1}");
    }
}

#[cfg(test)]
mod hard_stop_tests {
    use super::*;
    use crate::config::BenchConfig;

    fn stop(damping: f64) -> HardStopConfig {
        HardStopConfig { angle_deg: 7.0, stiffness_n_m_per_rad: 2.0e6, damping_n_m_s_per_rad: damping }
    }

    #[test]
    fn the_stop_pushes_back_only_beyond_its_angle_and_never_pulls() {
        let s = stop(5.0e4);
        let at = 7.0f64.to_radians();
        assert_eq!(hard_stop_torque(&s, at - 1e-6, 10.0), 0.0);
        // Pressed in, at rest: the spring alone.
        let t = hard_stop_torque(&s, at + 1e-3, 0.0);
        assert!((t + 2.0e6 * 1e-3).abs() < 1e-6, "{t}");
        // Leaving fast: the damper would pull; it is limited to cancel the spring, not more.
        assert_eq!(hard_stop_torque(&s, at + 1e-3, -100.0), 0.0);
        // Mirror image on the negative side.
        assert!((hard_stop_torque(&s, -(at + 1e-3), 0.0) - 2.0e6 * 1e-3).abs() < 1e-6);
    }

    /// An undamped stop is elastic: the nozzle comes back at the speed it hit with, and
    /// penetrates v·√(J/k) (J the inertia about the pitch axis with the rotor reflected
    /// through the lever arm at the stop angle).
    #[test]
    fn an_undamped_impact_is_elastic_with_the_closed_form_penetration() {
        let mut c = BenchConfig::embedded().unwrap();
        c.stand.gravity_m_s2 = [0.0; 3];
        c.stand.hard_stop = stop(0.0);
        let mut stand = TestStand::new(&c.stand, &c.actuator).unwrap();
        let rigid = stand.emas()[0].rotor_inertia_kg_m2() * stand.emas()[0].ratio_rad_per_m().powi(2);
        let ports = [LoadPort { force_n: 0.0, rigid_mass_kg: rigid }; 2];
        let v0 = 0.5;
        stand.q = Vector2::new(6.9f64.to_radians(), 0.0);
        stand.qd = Vector2::new(v0, 0.0);
        stand.update_kinematics();
        let mut deepest = 0.0f64;
        for _ in 0..20_000 {
            stand.integrate(&ports, 1e-5);
            deepest = deepest.max(stand.q[0] - 7.0f64.to_radians());
            if stand.q[0] < 6.9f64.to_radians() {
                break;
            }
        }
        // EMA1's lever arm at the stop, by hand: P = (0.25c + 0.45s, 0, 0.45c − 0.25s),
        // A = (−0.35, 0, 0.45), lever = u·∂P/∂θ (EMA2's share is ~1e-3 of it: left out).
        let (s7, c7) = 7.0f64.to_radians().sin_cos();
        let d = [0.25 * c7 + 0.45 * s7 + 0.35, 0.45 * c7 - 0.25 * s7 - 0.45];
        let dp = [0.45 * c7 - 0.25 * s7, -0.45 * s7 - 0.25 * c7];
        let lever = (d[0] * dp[0] + d[1] * dp[1]) / (d[0] * d[0] + d[1] * d[1]).sqrt();
        let j = 30.0 + rigid * lever * lever;
        let expected = v0 * (j / 2.0e6).sqrt();
        assert!((deepest / expected - 1.0).abs() < 0.02, "{deepest} vs {expected}");
        assert!((stand.qd[0] + v0).abs() < 0.01 * v0, "rebound {}", stand.qd[0]);
    }
}
