//! The engine's two-axis (Cardan) gimbal and the kinematics of the actuators across it,
//! shared by the test stand ([`crate::stand`]) and the vehicle ([`crate::vehicle`]).
//!
//! Coordinates `q = [pitch, yaw]`: the outer gimbal turns about the stand's y axis
//! (pitch), the inner one about the nozzle's z axis (yaw): `R(q) = Ry(pitch)·Rz(yaw)`,
//! so the body angular velocity is `ω = Jω(q)·q̇` with `Jω = [Rz(yaw)ᵀ·e_y, e_z]`.
//!
//! Actuator i acts between an attach point `A_i` on the structure and `B_i` on the nozzle:
//! its pin-to-pin length is `L_i = |R·B_i − A_i|`, its stroke Jacobian `a_i = ∂L_i/∂q`, and
//! `c_i = L̈_i − a_i q̈` its velocity-product term. The hard stops are one-sided contacts on
//! each gimbal angle.

use nalgebra::{Matrix2, Matrix3, Matrix3x2, RowVector2, Vector2, Vector3};

use crate::params::HardStopParams;

/// A one-sided contact at ±`angle_rad`: beyond the stop a spring-damper pushes back;
/// the damping part is limited by the spring part so the contact never pulls
/// (Modelica `ElastoGap`). Returns the generalized torque, N·m.
#[inline]
pub fn hard_stop_torque(stop: &HardStopParams, angle_rad: f64, rate_rad_s: f64) -> f64 {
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
#[inline]
pub fn rotation(q: Vector2<f64>) -> Matrix3<f64> {
    Pose::new(q, Vector2::zeros()).r
}

/// `Jω(q)`: body angular velocity per coordinate rate.
#[inline]
pub(crate) fn angular_jacobian(q: Vector2<f64>) -> Matrix3x2<f64> {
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
    #[inline]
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

#[inline]
pub(crate) fn stroke_kinematics(g: &ActuatorGeometry, q: Vector2<f64>, qd: Vector2<f64>) -> StrokeKinematics {
    stroke_kinematics_at(g, &Pose::new(q, qd), qd)
}

#[inline]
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The default configuration's actuator geometry.
    fn default_geometry() -> [ActuatorGeometry; 2] {
        let a = crate::shipped::load("callisto.toml").actuators();
        [0, 1].map(|k| ActuatorGeometry::new(a[k].structure_attach_m, a[k].nozzle_attach_m))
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
        let geometry = default_geometry();
        for q in grid() {
            let strokes = strokes_from_angles(&geometry, q);
            let back = angles_from_strokes(&geometry, strokes).unwrap();
            assert!((back - q).amax() < 1e-11, "{q} -> {strokes} -> {back}");
        }
    }

    /// Zero deflection, default geometry: EMA1 along x at z = 0.45 m from the gimbal
    /// moves pitch with a 0.45 m lever arm; EMA2 at y = -0.45 m moves yaw likewise.
    #[test]
    fn lever_arms_at_neutral_are_the_attach_offsets() {
        let geometry = default_geometry();
        let a1 = stroke_kinematics(&geometry[0], Vector2::zeros(), Vector2::zeros()).jacobian;
        let a2 = stroke_kinematics(&geometry[1], Vector2::zeros(), Vector2::zeros()).jacobian;
        assert!((a1[0] - 0.45).abs() < 1e-12 && a1[1].abs() < 1e-12, "{a1}");
        assert!(a2[0].abs() < 1e-12 && (a2[1] - 0.45).abs() < 1e-12, "{a2}");
    }

    #[test]
    fn stroke_jacobian_and_velocity_term_match_finite_differences() {
        let geometry = default_geometry();
        let h = 1e-6;
        for g in &geometry {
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
}
