//! The multibody equations of the vehicle (Kane's equations of a star tree, the children
//! eliminated by a Schur complement, a 6×6 Cholesky solve for the base) and their
//! integration over one substep: see the [module documentation](super).

use ema_models::LoadPort;
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Matrix6, Quaternion, UnitQuaternion, Vector2, Vector3, Vector6};

use super::{point_inertia, s_from_b, Vehicle, MAX_CHILDREN};
use crate::aero::AeroLoad;
use crate::gimbal::Pose;
use crate::mount::{ActuatorMount, Multibody};
use crate::params::VehicleMode;

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// The integrated state.
#[derive(Clone, Copy, Debug)]
pub(super) struct State {
    /// Position of O, world axes, m.
    pub(super) position_w: Vector3<f64>,
    /// Attitude, body to world (not normalized between stages).
    pub(super) attitude_wb: Quaternion<f64>,
    /// Velocity of O, structure axes, m/s.
    pub(super) velocity_s: Vector3<f64>,
    /// Base angular rate, structure axes, rad/s.
    pub(super) rate_s: Vector3<f64>,
    /// Joint angles of each child, rad (child 0: the engine `[pitch, yaw]`).
    pub(super) joint: [Vector2<f64>; MAX_CHILDREN],
    /// Joint rates, rad/s.
    pub(super) joint_rate: [Vector2<f64>; MAX_CHILDREN],
}

/// Time derivative of [`State`], plus what the step reports from it.
#[derive(Clone, Copy, Debug)]
pub(super) struct Derivative {
    pub(super) position_w: Vector3<f64>,
    pub(super) attitude_wb: Quaternion<f64>,
    pub(super) velocity_s: Vector3<f64>,
    pub(super) rate_s: Vector3<f64>,
    pub(super) joint: [Vector2<f64>; MAX_CHILDREN],
    pub(super) joint_rate: [Vector2<f64>; MAX_CHILDREN],
    /// Inertial acceleration of O, S axes.
    pub(super) accel_o_s: Vector3<f64>,
    /// Stroke accelerations of the two actuators, m/s².
    pub(super) stroke_accel: [f64; 2],
    /// Wrench the stand exerts on the vehicle, about O, S axes (stand mode), N and N·m.
    pub(super) reaction: Vector6<f64>,
    /// The aerodynamic load of this state.
    pub(super) aero: AeroLoad,
}

impl State {
    fn advanced(&self, d: &Derivative, h: f64, children: usize) -> State {
        let mut s = *self;
        s.position_w += d.position_w * h;
        s.attitude_wb += d.attitude_wb * h;
        s.velocity_s += d.velocity_s * h;
        s.rate_s += d.rate_s * h;
        for k in 0..children {
            s.joint[k] += d.joint[k] * h;
            s.joint_rate[k] += d.joint_rate[k] * h;
        }
        s
    }
}

/// A body on a Cardan joint at a point of the base, held constant over a substep.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Child {
    pub(super) hinge_s: Vector3<f64>,
    pub(super) mass_kg: f64,
    /// Centre of mass, child axes, m.
    pub(super) com_m: Vector3<f64>,
    /// Inertia about the hinge, child axes, kg·m².
    pub(super) inertia_hinge: Matrix3<f64>,
    /// Hinge damping, N·m·s/rad.
    pub(super) damping: f64,
    /// Suppression spring, N·m/rad (0 unless suppressed).
    pub(super) spring: f64,
}

/// The base and its children's parameters for one substep.
#[derive(Clone, Copy, Debug)]
pub(super) struct Substep {
    pub(super) children: [Child; MAX_CHILDREN],
    /// Base (dry vehicle and fixed propellant): mass, first moment about O, inertia about O.
    pub(super) base_mass_kg: f64,
    pub(super) base_moment_s: Vector3<f64>,
    pub(super) base_inertia_o: Matrix3<f64>,
    /// `Σ İ₀` of the fixed propellant, S axes.
    pub(super) inertia_rate_s: Matrix3<f64>,
    pub(super) thrust_n: f64,
    pub(super) mass_flow_kg_s: f64,
    pub(super) gravity_w: Vector3<f64>,
    pub(super) suppressed: bool,
}

impl Vehicle {
    /// The accelerations of a state with the actuators' ports held.
    pub(super) fn derivative(&self, st: &State, ports: &[LoadPort; 2]) -> Derivative {
        let s = &self.substep;
        let attitude = UnitQuaternion::new_normalize(st.attitude_wb);
        let r_wb = attitude.to_rotation_matrix().into_inner();
        let r_ws = Matrix3::new(
            -r_wb[(0, 0)],
            r_wb[(0, 1)],
            -r_wb[(0, 2)],
            -r_wb[(1, 0)],
            r_wb[(1, 1)],
            -r_wb[(1, 2)],
            -r_wb[(2, 0)],
            r_wb[(2, 1)],
            -r_wb[(2, 2)],
        );
        let g = r_ws.transpose() * s.gravity_w;
        let (v, w) = (st.velocity_s, st.rate_s);

        let mut mass = s.base_mass_kg;
        let mut first = s.base_moment_s;
        let mut inertia_o = s.base_inertia_o;
        let mut r_f = -w.cross(&w.cross(&s.base_moment_s));
        let mut r_m = -w.cross(&(s.base_inertia_o * w)) - s.inertia_rate_s * w;
        // Per child: coupling block, joint mass matrix and right-hand side.
        let mut coupling = [nalgebra::Matrix6x2::<f64>::zeros(); MAX_CHILDREN];
        let mut joint_mass = [Matrix2::<f64>::zeros(); MAX_CHILDREN];
        let mut joint_rhs = [Vector2::<f64>::zeros(); MAX_CHILDREN];
        // The actuators' lever arms and velocity terms of the substep's start, held over it
        // like their ports (their change over one substep is ~1e-5 relative; recomputing
        // them per stage was a tenth of the step).
        let kin = *self.mount.kinematics();
        let mut engine_axis = Vector3::x();
        for k in 0..self.children {
            let c = &s.children[k];
            let (q, qd) = (st.joint[k], st.joint_rate[k]);
            if c.mass_kg <= 0.0 {
                joint_mass[k] = Matrix2::identity();
                continue;
            }
            let pose = Pose::new(q, qd);
            let rk = pose.r;
            // G = R·Jω, column by column: Jω = [(sin b, cos b, 0), (0, 0, 1)].
            let gk = Matrix3x2::from_columns(&[
                rk.column(0) * pose.jw[(0, 0)] + rk.column(1) * pose.jw[(1, 0)],
                rk.column(2).into_owned(),
            ]);
            let w_rel = gk * qd;
            let alpha_rel_bias = rk * pose.jdot_qdot;
            if k == 0 {
                // The engine: a rigid body hinged at O itself (P = 0), so the hinge-offset
                // terms of the general equations vanish.
                let h = rk * (c.com_m * c.mass_kg);
                let j = rk * c.inertia_hinge * rk.transpose();
                let omega = w + w_rel;
                let beta = alpha_rel_bias + w.cross(&w_rel);
                let j_omega = j * omega;
                let bias_m = j * beta + omega.cross(&j_omega);
                let moment_p = h.cross(&g) - bias_m;
                let j_g = j * gk;
                let mut d = gk.transpose() * j_g;
                let mut tau = self.mount.hard_stop_torques(q, qd);
                engine_axis = rk.column(0).into_owned();
                for (k, port) in kin.iter().zip(ports) {
                    let a = k.jacobian;
                    d += a.transpose() * a * port.rigid_mass_kg;
                    tau += a.transpose() * (port.force_n - port.rigid_mass_kg * k.velocity_term);
                }
                joint_rhs[k] = gk.transpose() * moment_p + tau;
                joint_mass[k] = d;
                // B_F = −[h×]·G, column by column; B_M = J·G.
                let b_f = Matrix3x2::from_columns(&[gk.column(0).cross(&h), gk.column(1).cross(&h)]);
                coupling[k].fixed_rows_mut::<3>(0).copy_from(&b_f);
                coupling[k].fixed_rows_mut::<3>(3).copy_from(&j_g);
                r_f -= beta.cross(&h) + omega.cross(&omega.cross(&h));
                r_m -= bias_m;
                mass += c.mass_kg;
                first += h;
                inertia_o += j;
            } else {
                // A pendulum: a point mass at r = P + L·n, n the pendulum's axis.
                let m = c.mass_kg;
                let d = rk.column(0) * c.com_m[0];
                let r = c.hinge_s + d;
                // ∂r/∂q: the joint axes crossed with the arm.
                let jr = Matrix3x2::from_columns(&[gk.column(0).cross(&d), gk.column(1).cross(&d)]);
                let v_rel = w_rel.cross(&d);
                let bias =
                    w.cross(&w.cross(&r)) + w.cross(&v_rel) * 2.0 + alpha_rel_bias.cross(&d) + w_rel.cross(&v_rel);
                let tau = -qd * c.damping - q * c.spring;
                joint_rhs[k] = jr.transpose() * ((g - bias) * m) + tau;
                joint_mass[k] = jr.transpose() * jr * m;
                let b_m = Matrix3x2::from_columns(&[r.cross(&jr.column(0)), r.cross(&jr.column(1))]) * m;
                coupling[k].fixed_rows_mut::<3>(0).copy_from(&(jr * m));
                coupling[k].fixed_rows_mut::<3>(3).copy_from(&b_m);
                r_f -= bias * m;
                r_m -= r.cross(&bias) * m;
                mass += m;
                first += r * m;
                inertia_o += point_inertia(m, &r);
            }
        }
        // External forces on the whole system: gravity, thrust, jet damping.
        r_f += g * mass;
        r_m += first.cross(&g);
        r_f += -engine_axis * s.thrust_n;
        let arm = self.nozzle_exit_s - first / mass;
        let jet = -w.cross(&arm) * s.mass_flow_kg_s;
        r_f += jet;
        r_m += self.nozzle_exit_s.cross(&jet);
        let mut aero_load = AeroLoad::default();
        if let Some(aero) = &self.aero {
            aero_load = aero.load(&v, &w, st.position_w[0]);
            r_f += aero_load.force_s;
            r_m += aero_load.point_s.cross(&aero_load.force_s);
        }

        let mut base_rhs = Vector6::new(r_f[0], r_f[1], r_f[2], r_m[0], r_m[1], r_m[2]);
        let mut a = Matrix6::<f64>::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * mass));
        a.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&first)));
        a.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&first));
        a.fixed_view_mut::<3, 3>(3, 3).copy_from(&inertia_o);
        let full_a = a;
        let full_rhs = base_rhs;
        let mut joint_inv = [Matrix2::<f64>::zeros(); MAX_CHILDREN];
        for k in 0..self.children {
            // D_k is symmetric positive definite for a body with mass; a massless child is frozen.
            joint_inv[k] = if s.children[k].mass_kg > 0.0 {
                joint_mass[k].try_inverse().unwrap_or_else(Matrix2::zeros)
            } else {
                Matrix2::zeros()
            };
            let bd = coupling[k] * joint_inv[k];
            a -= bd * coupling[k].transpose();
            base_rhs -= bd * joint_rhs[k];
        }
        let x = match self.mode {
            VehicleMode::Stand => Vector6::zeros(),
            VehicleMode::Flight => solve_spd6(&a, &base_rhs),
        };
        let mut out = Derivative::zero();
        out.aero = aero_load;
        let mut child_terms = Vector6::zeros();
        let clamped = self.mode == VehicleMode::Stand;
        for k in 0..self.children {
            let wd = joint_inv[k] * (joint_rhs[k] - coupling[k].transpose() * x);
            out.joint[k] = st.joint_rate[k];
            out.joint_rate[k] = wd;
            if clamped {
                child_terms += coupling[k] * wd;
            }
        }
        if clamped {
            out.reaction = full_a * x + child_terms - full_rhs;
        }
        let accel_o = Vector3::new(x[0], x[1], x[2]);
        let rate_dot = Vector3::new(x[3], x[4], x[5]);
        out.accel_o_s = accel_o;
        out.velocity_s = accel_o - w.cross(&v);
        out.rate_s = rate_dot;
        out.position_w = r_ws * v;
        let w_b = s_from_b(w);
        out.attitude_wb = st.attitude_wb * Quaternion::new(0.0, w_b[0], w_b[1], w_b[2]) * 0.5;
        for (accel, k) in out.stroke_accel.iter_mut().zip(&kin) {
            *accel = (k.jacobian * out.joint_rate[0])[0] + k.velocity_term;
        }
        out
    }
}

impl Multibody for Vehicle {
    fn actuator_mount(&mut self) -> &mut ActuatorMount {
        &mut self.mount
    }

    /// One Runge-Kutta step (Kutta's third order) of the multibody system; returns the step's
    /// mean stroke accelerations.
    fn integrate(&mut self, ports: &[LoadPort; 2], dt: f64) -> [f64; 2] {
        let n = self.children;
        let s0 = self.state;
        let k1 = self.derivative(&s0, ports);
        let k2 = self.derivative(&s0.advanced(&k1, 0.5 * dt, n), ports);
        let k3 = self.derivative(&s0.advanced(&k1, -dt, n).advanced(&k2, 2.0 * dt, n), ports);
        let mut next = s0;
        for (k, weight) in [(&k1, 1.0), (&k2, 4.0), (&k3, 1.0)] {
            next = next.advanced(k, dt * weight / 6.0, n);
        }
        next.attitude_wb = *UnitQuaternion::new_normalize(next.attitude_wb).quaternion();
        self.state = next;
        self.time_s += dt;
        let mut mean = Derivative::zero();
        for (k, weight) in [(&k1, 1.0), (&k2, 4.0), (&k3, 1.0)] {
            let f = weight / 6.0;
            mean.accel_o_s += k.accel_o_s * f;
            mean.rate_s += k.rate_s * f;
            mean.reaction += k.reaction * f;
            for i in 0..2 {
                mean.stroke_accel[i] += k.stroke_accel[i] * f;
            }
        }
        mean.aero = k1.aero;
        self.last = mean;
        let pose = Pose::new(next.joint[0], next.joint_rate[0]);
        self.mount.move_to(&pose, next.joint_rate[0]);
        mean.stroke_accel
    }
}

/// Solve `a·x = b` for a symmetric positive definite 6×6 `a` by Cholesky, unrolled on plain
/// arrays (nalgebra's generic decomposition was a fifth of the vehicle's step). A matrix
/// that is not positive definite (a configuration error caught at build) gives zero.
fn solve_spd6(a: &Matrix6<f64>, b: &Vector6<f64>) -> Vector6<f64> {
    let mut l = [[0.0f64; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let mut sum = a[(i, j)];
            for (lik, ljk) in l[i][..j].iter().zip(&l[j][..j]) {
                sum -= lik * ljk;
            }
            if i == j {
                if sum <= 0.0 {
                    return Vector6::zeros();
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 6];
    for i in 0..6 {
        let mut sum = b[i];
        for k in 0..i {
            sum -= l[i][k] * y[k];
        }
        y[i] = sum / l[i][i];
    }
    let mut x = Vector6::zeros();
    for i in (0..6).rev() {
        let mut sum = y[i];
        for k in i + 1..6 {
            sum -= l[k][i] * x[k];
        }
        x[i] = sum / l[i][i];
    }
    x
}

impl Derivative {
    pub(super) fn zero() -> Self {
        let z2 = Vector2::zeros();
        Derivative {
            position_w: Vector3::zeros(),
            attitude_wb: Quaternion::new(0.0, 0.0, 0.0, 0.0),
            velocity_s: Vector3::zeros(),
            rate_s: Vector3::zeros(),
            joint: [z2; MAX_CHILDREN],
            joint_rate: [z2; MAX_CHILDREN],
            accel_o_s: Vector3::zeros(),
            stroke_accel: [0.0; 2],
            reaction: Vector6::zeros(),
            aero: AeroLoad::default(),
        }
    }
}

impl Substep {
    pub(super) fn empty() -> Self {
        Substep {
            children: [Child::default(); MAX_CHILDREN],
            base_mass_kg: 0.0,
            base_moment_s: Vector3::zeros(),
            base_inertia_o: Matrix3::zeros(),
            inertia_rate_s: Matrix3::zeros(),
            thrust_n: 0.0,
            mass_flow_kg_s: 0.0,
            gravity_w: Vector3::zeros(),
            suppressed: false,
        }
    }
}
