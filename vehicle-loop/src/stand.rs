//! The engine on a test stand: a nozzle on a two-axis (Cardan) gimbal ([`crate::gimbal`]),
//! moved by the two EMAs of its [`ActuatorMount`], which act between attach points on the
//! structure and on the nozzle.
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

use ema_models::{EmaInput, LoadPort};
use nalgebra::{Vector2, Vector3};

use crate::gimbal::{angular_jacobian, rotation, Pose};
use crate::mount::{self, ActuatorMount, Multibody};
use crate::params::{ActuatorParams, StandParams};

/// The nozzle and its two actuators.
#[derive(Clone, Debug)]
pub struct TestStand {
    mount: ActuatorMount,
    mass_kg: f64,
    com_body_m: Vector3<f64>,
    gravity_m_s2: Vector3<f64>,
    q: Vector2<f64>,
    qd: Vector2<f64>,
    /// Orientation terms of `(q, qd)`.
    pose: Pose,
}

impl TestStand {
    /// Build from the parameters (already validated).
    pub fn new(stand: &StandParams, actuators: &[ActuatorParams]) -> Result<Self, ema_models::ParamError> {
        let mount = ActuatorMount::new(stand, actuators)?;
        let zero = Vector2::zeros();
        let mut test_stand = TestStand {
            mount,
            mass_kg: stand.nozzle.mass_kg,
            com_body_m: Vector3::new(stand.nozzle.com_offset_m, 0.0, 0.0),
            gravity_m_s2: Vector3::from(stand.gravity_m_s2),
            q: zero,
            qd: zero,
            pose: Pose::new(zero, zero),
        };
        test_stand.reset();
        Ok(test_stand)
    }

    /// Back to rest at zero deflection.
    pub fn reset(&mut self) {
        self.q = Vector2::zeros();
        self.qd = Vector2::zeros();
        self.update_kinematics();
        self.mount.reset_emas();
    }

    /// Deflection rates, rad/s.
    pub fn rates_rad_s(&self) -> Vector2<f64> {
        self.qd
    }

    fn update_kinematics(&mut self) {
        self.pose = Pose::new(self.q, self.qd);
        self.mount.move_to(&self.pose, self.qd);
    }

    /// Mechanical energy: kinetic (nozzle and the rotors rigidly tied to it) plus
    /// gravitational potential (the hard stops' elastic energy is not included), J.
    pub fn mechanical_energy_j(&self) -> f64 {
        let w = angular_jacobian(self.q) * self.qd;
        let inertia = self.mount.inertia();
        let mut energy = 0.5 * w.dot(&(inertia * w));
        let (emas, kin) = (self.mount.emas(), self.mount.kinematics());
        for k in 0..2 {
            let rotor_speed = emas[k].ratio_rad_per_m() * kin[k].rate_m_s;
            energy += 0.5 * emas[k].rotor_inertia_kg_m2() * rotor_speed * rotor_speed;
        }
        let com_stand = rotation(self.q) * self.com_body_m;
        energy - self.mass_kg * self.gravity_m_s2.dot(&com_stand)
    }
}

impl Multibody for TestStand {
    fn actuator_mount(&mut self) -> &mut ActuatorMount {
        &mut self.mount
    }

    /// The multibody step for given actuator ports; returns the stroke accelerations.
    fn integrate(&mut self, ports: &[LoadPort; 2], dt: f64) -> [f64; 2] {
        // Pose of the current (q, q̇): update_kinematics ran after they last changed.
        let Pose { r, jw, jdot_qdot } = self.pose;
        let w = jw * self.qd;
        let inertia = self.mount.inertia();
        let gravity_torque = self.com_body_m.cross(&(r.transpose() * (self.gravity_m_s2 * self.mass_kg)));
        let gyro = inertia * jdot_qdot + w.cross(&(inertia * w));
        let mut mass = jw.transpose() * inertia * jw;
        let stops = self.mount.hard_stop_torques(self.q, self.qd);
        let mut force = jw.transpose() * (gravity_torque - gyro) + stops;
        let kin = self.mount.kinematics();
        for (kin, port) in kin.iter().zip(ports) {
            let a = kin.jacobian;
            mass += a.transpose() * a * port.rigid_mass_kg;
            force += a.transpose() * (port.force_n - port.rigid_mass_kg * kin.velocity_term);
        }
        // The mass matrix is symmetric positive definite; a 2×2 inverse cannot fail for it.
        let qdd = mass.try_inverse().map_or(Vector2::zeros(), |inv| inv * force);
        let stroke_accel =
            [(kin[0].jacobian * qdd)[0] + kin[0].velocity_term, (kin[1].jacobian * qdd)[0] + kin[1].velocity_term];
        self.qd += qdd * dt;
        self.q += self.qd * dt;
        self.update_kinematics();
        stroke_accel
    }
}

impl TestStand {
    /// The actuator mount.
    pub(crate) fn actuator_mount_ref(&self) -> &ActuatorMount {
        &self.mount
    }

    /// One substep: the actuators and the nozzle (see [`crate::mechanics::Mechanics::step`]).
    pub(crate) fn advance(&mut self, inputs: &[EmaInput; 2], dt: f64) {
        mount::step(self, inputs, dt);
    }

    /// Deflection `[pitch, yaw]`, rad.
    pub(crate) fn deflection_rad(&self) -> Vector2<f64> {
        self.q
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanics::Mechanics;

    fn default_stand() -> TestStand {
        let c = crate::shipped::load("callisto.toml");
        TestStand::new(&c.stand, &c.actuators()).unwrap()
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
    use crate::gimbal::hard_stop_torque;
    use crate::mechanics::Mechanics;
    use crate::params::HardStopParams;

    fn stop(damping: f64) -> HardStopParams {
        HardStopParams { angle_deg: 7.0, stiffness_n_m_per_rad: 2.0e6, damping_n_m_s_per_rad: damping }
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
        let mut c = crate::shipped::load("callisto.toml");
        c.stand.gravity_m_s2 = [0.0; 3];
        c.stand.hard_stop = stop(0.0);
        let mut stand = TestStand::new(&c.stand, &c.actuators()).unwrap();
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
