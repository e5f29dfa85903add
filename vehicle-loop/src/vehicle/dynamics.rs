//! The multibody equations of the vehicle (Kane's equations of a star tree, the children
//! eliminated by a Schur complement, a 6×6 Cholesky solve for the base) and their
//! integration over one substep: see the [module documentation](super).

use ema_models::LoadPort;
use nalgebra::{
    Matrix2, Matrix3, Matrix3x2, Matrix6, Matrix6x2, Quaternion, UnitQuaternion, Vector2, Vector3, Vector6,
};

use super::{point_inertia, s_from_b, Vehicle, MAX_CHILDREN};
use crate::aero::AeroLoad;
use crate::gimbal::Pose;
use crate::legs::MAX_LEGS;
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
    /// Each leg's opening angle λ, rad.
    pub(super) leg_angle: [f64; MAX_LEGS],
    /// Each leg's λ̇, rad/s.
    pub(super) leg_rate: [f64; MAX_LEGS],
    /// Gas in each leg's primary strut, kg.
    pub(super) strut_gas: [f64; MAX_LEGS],
    /// Gas in the legs' helium vessel, kg.
    pub(super) vessel_gas: f64,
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
    pub(super) leg_angle: [f64; MAX_LEGS],
    pub(super) leg_rate: [f64; MAX_LEGS],
    pub(super) strut_gas: [f64; MAX_LEGS],
    pub(super) vessel_gas: f64,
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
    /// `self += d·h` in place (the state is a few hundred bytes: no copies per stage).
    fn advance(&mut self, d: &Derivative, h: f64, children: usize, legs: usize) {
        let s = self;
        s.position_w += d.position_w * h;
        s.attitude_wb += d.attitude_wb * h;
        s.velocity_s += d.velocity_s * h;
        s.rate_s += d.rate_s * h;
        for k in 0..children {
            s.joint[k] += d.joint[k] * h;
            s.joint_rate[k] += d.joint_rate[k] * h;
        }
        for l in 0..legs {
            s.leg_angle[l] += d.leg_angle[l] * h;
            s.leg_rate[l] += d.leg_rate[l] * h;
            s.strut_gas[l] += d.strut_gas[l] * h;
        }
        if legs > 0 {
            s.vessel_gas += d.vessel_gas * h;
        }
    }

    /// Every component finite.
    fn is_finite(&self) -> bool {
        let v3 = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        v3(&self.position_w)
            && v3(&self.velocity_s)
            && v3(&self.rate_s)
            && self.attitude_wb.coords.iter().all(|x| x.is_finite())
            && self.joint.iter().chain(&self.joint_rate).all(|j| j.iter().all(|x| x.is_finite()))
            && self.leg_angle.iter().chain(&self.leg_rate).chain(&self.strut_gas).all(|x| x.is_finite())
            && self.vessel_gas.is_finite()
    }

    /// Structure-to-world rotation of this state's attitude.
    pub(super) fn rotation_ws(&self) -> Matrix3<f64> {
        let r_wb = UnitQuaternion::new_normalize(self.attitude_wb).to_rotation_matrix().into_inner();
        Matrix3::new(
            -r_wb[(0, 0)],
            r_wb[(0, 1)],
            -r_wb[(0, 2)],
            -r_wb[(1, 0)],
            r_wb[(1, 1)],
            -r_wb[(1, 2)],
            -r_wb[(2, 0)],
            r_wb[(2, 1)],
            -r_wb[(2, 2)],
        )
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

/// The equations of one state: the mass matrix in blocks (the base's 6×6 of the whole
/// system, each child's coupling and joint block, each leg's), and the right-hand sides.
#[derive(Clone, Copy, Debug)]
pub(super) struct Assembly {
    /// Base block (the whole system's mass, first moment and inertia about O).
    pub(super) a: Matrix6<f64>,
    pub(super) rhs: Vector6<f64>,
    pub(super) coupling: [Matrix6x2<f64>; MAX_CHILDREN],
    pub(super) joint_mass: [Matrix2<f64>; MAX_CHILDREN],
    pub(super) joint_rhs: [Vector2<f64>; MAX_CHILDREN],
    /// Each leg's coupling column, hinge inertia and right-hand side (free legs only).
    pub(super) leg_coupling: [Vector6<f64>; MAX_LEGS],
    pub(super) leg_inertia: [f64; MAX_LEGS],
    pub(super) leg_rhs: [f64; MAX_LEGS],
    pub(super) leg_free: [bool; MAX_LEGS],
    /// Pipe flow into each strut, kg/s.
    pub(super) strut_flow: [f64; MAX_LEGS],
    pub(super) r_ws: Matrix3<f64>,
    pub(super) aero: AeroLoad,
}

/// The accelerations (or, for a momentum right-hand side, the speeds) the tree solve gives.
#[derive(Clone, Copy, Debug)]
pub(super) struct Solution {
    pub(super) base: Vector6<f64>,
    pub(super) joint: [Vector2<f64>; MAX_CHILDREN],
    pub(super) leg: [f64; MAX_LEGS],
    /// `Σ coupling·joint` of the children and legs (for the clamp's reaction).
    pub(super) child_terms: Vector6<f64>,
}

impl Vehicle {
    /// The accelerations of a state with the actuators' ports held (`asm`: the scratch the
    /// equations are assembled in, reused over the stages).
    pub(super) fn derivative(&self, st: &State, ports: &[LoadPort; 2], asm: &mut Assembly) -> Derivative {
        self.assemble(st, ports, asm);
        let asm = &*asm;
        let sol = self.solve(asm, &asm.rhs, &asm.joint_rhs, &asm.leg_rhs);
        let (v, w) = (st.velocity_s, st.rate_s);
        let r_ws = asm.r_ws;
        let x = sol.base;
        let mut out = Derivative::zero();
        out.aero = asm.aero;
        for k in 0..self.children {
            out.joint[k] = st.joint_rate[k];
            out.joint_rate[k] = sol.joint[k];
        }
        let legs = self.landing.leg_count();
        for l in 0..legs {
            out.leg_angle[l] = if asm.leg_free[l] { st.leg_rate[l] } else { 0.0 };
            out.leg_rate[l] = sol.leg[l];
            out.strut_gas[l] = asm.strut_flow[l];
            out.vessel_gas -= asm.strut_flow[l];
        }
        if self.mode == VehicleMode::Stand {
            out.reaction = asm.a * x + sol.child_terms - asm.rhs;
        }
        let accel_o = Vector3::new(x[0], x[1], x[2]);
        let rate_dot = Vector3::new(x[3], x[4], x[5]);
        out.accel_o_s = accel_o;
        out.velocity_s = accel_o - w.cross(&v);
        out.rate_s = rate_dot;
        out.position_w = r_ws * v;
        let w_b = s_from_b(w);
        out.attitude_wb = st.attitude_wb * Quaternion::new(0.0, w_b[0], w_b[1], w_b[2]) * 0.5;
        for (accel, k) in out.stroke_accel.iter_mut().zip(self.mount.kinematics()) {
            *accel = (k.jacobian * out.joint_rate[0])[0] + k.velocity_term;
        }
        out
    }

    /// The mass matrix and right-hand sides of a state with the actuators' ports held,
    /// written over `asm` (every block the solve reads is set: the children's and legs'
    /// up to their counts).
    pub(super) fn assemble(&self, st: &State, ports: &[LoadPort; 2], asm: &mut Assembly) {
        let s = &self.substep;
        let r_ws = st.rotation_ws();
        let g = r_ws.transpose() * s.gravity_w;
        let (v, w) = (st.velocity_s, st.rate_s);

        let mut mass = s.base_mass_kg;
        let mut first = s.base_moment_s;
        let mut inertia_o = s.base_inertia_o;
        let mut r_f = -w.cross(&w.cross(&s.base_moment_s));
        let mut r_m = -w.cross(&(s.base_inertia_o * w)) - s.inertia_rate_s * w;
        // Per child: coupling block, joint mass matrix and right-hand side, written in place
        // (the assembly is a few kB: no copies of it per stage).
        asm.r_ws = r_ws;
        // The actuators' lever arms and velocity terms of the substep's start, held over it
        // like their ports (their change over one substep is ~1e-5 relative; recomputing
        // them per stage was a tenth of the step).
        let kin = *self.mount.kinematics();
        let mut engine_axis = Vector3::x();
        for k in 0..self.children {
            let c = &s.children[k];
            let (q, qd) = (st.joint[k], st.joint_rate[k]);
            if c.mass_kg <= 0.0 {
                asm.coupling[k] = Matrix6x2::zeros();
                asm.joint_mass[k] = Matrix2::identity();
                asm.joint_rhs[k] = Vector2::zeros();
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
                asm.joint_rhs[k] = gk.transpose() * moment_p + tau;
                asm.joint_mass[k] = d;
                // B_F = −[h×]·G, column by column; B_M = J·G.
                let b_f = Matrix3x2::from_columns(&[gk.column(0).cross(&h), gk.column(1).cross(&h)]);
                asm.coupling[k].fixed_rows_mut::<3>(0).copy_from(&b_f);
                asm.coupling[k].fixed_rows_mut::<3>(3).copy_from(&j_g);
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
                asm.joint_rhs[k] = jr.transpose() * ((g - bias) * m) + tau;
                asm.joint_mass[k] = jr.transpose() * jr * m;
                let b_m = Matrix3x2::from_columns(&[r.cross(&jr.column(0)), r.cross(&jr.column(1))]) * m;
                asm.coupling[k].fixed_rows_mut::<3>(0).copy_from(&(jr * m));
                asm.coupling[k].fixed_rows_mut::<3>(3).copy_from(&b_m);
                r_f -= bias * m;
                r_m -= r.cross(&bias) * m;
                mass += m;
                first += r * m;
                inertia_o += point_inertia(m, &r);
            }
        }
        // External forces on the whole system: gravity (on the legs, in their terms), thrust,
        // jet damping.
        r_f += g * mass;
        r_m += first.cross(&g);
        if self.landing.is_active() {
            let mut sums = super::landing::Sums { mass, first, inertia_o, r_f, r_m };
            self.landing.assemble(st, &g, &mut sums, asm);
            (mass, first, inertia_o, r_f, r_m) = (sums.mass, sums.first, sums.inertia_o, sums.r_f, sums.r_m);
        }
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

        asm.aero = aero_load;
        asm.rhs = Vector6::new(r_f[0], r_f[1], r_f[2], r_m[0], r_m[1], r_m[2]);
        let a = &mut asm.a;
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * mass));
        a.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&first)));
        a.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&first));
        a.fixed_view_mut::<3, 3>(3, 3).copy_from(&inertia_o);
    }

    /// The tree solve of `M·u = (base_rhs, joint_rhs, leg_rhs)` with the blocks of `asm`: the
    /// children and free legs eliminated (a Schur complement), a 6×6 Cholesky solve for the
    /// base (zero when clamped), then each child and leg from its own row. Held legs have no
    /// row (their rate stays 0).
    pub(super) fn solve(
        &self,
        asm: &Assembly,
        base_rhs: &Vector6<f64>,
        joint_rhs: &[Vector2<f64>; MAX_CHILDREN],
        leg_rhs: &[f64; MAX_LEGS],
    ) -> Solution {
        let mut a = asm.a;
        let mut rhs = *base_rhs;
        let mut joint_inv = [Matrix2::<f64>::zeros(); MAX_CHILDREN];
        let s = &self.substep;
        for k in 0..self.children {
            // D_k is symmetric positive definite for a body with mass; a massless child is frozen.
            joint_inv[k] = if s.children[k].mass_kg > 0.0 {
                asm.joint_mass[k].try_inverse().unwrap_or_else(Matrix2::zeros)
            } else {
                Matrix2::zeros()
            };
            let bd = asm.coupling[k] * joint_inv[k];
            a -= bd * asm.coupling[k].transpose();
            rhs -= bd * joint_rhs[k];
        }
        let legs = self.landing.leg_count();
        for l in (0..legs).filter(|&l| asm.leg_free[l]) {
            let bd = asm.leg_coupling[l] / asm.leg_inertia[l];
            a -= bd * asm.leg_coupling[l].transpose();
            rhs -= bd * leg_rhs[l];
        }
        let x = match self.mode {
            VehicleMode::Stand => Vector6::zeros(),
            VehicleMode::Flight => solve_spd6(&a, &rhs),
        };
        let mut sol = Solution {
            base: x,
            joint: [Vector2::zeros(); MAX_CHILDREN],
            leg: [0.0; MAX_LEGS],
            child_terms: Vector6::zeros(),
        };
        let clamped = self.mode == VehicleMode::Stand;
        for k in 0..self.children {
            let wd = joint_inv[k] * (joint_rhs[k] - asm.coupling[k].transpose() * x);
            sol.joint[k] = wd;
            if clamped {
                sol.child_terms += asm.coupling[k] * wd;
            }
        }
        for l in (0..legs).filter(|&l| asm.leg_free[l]) {
            let ld = (leg_rhs[l] - asm.leg_coupling[l].dot(&x)) / asm.leg_inertia[l];
            sol.leg[l] = ld;
            if clamped {
                sol.child_terms += asm.leg_coupling[l] * ld;
            }
        }
        sol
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
        let legs = self.landing.leg_count();
        let s0 = self.state;
        if legs > 0 {
            self.landing.prepare(&s0);
        }
        let mut asm = Assembly::empty();
        let k1 = self.derivative(&s0, ports, &mut asm);
        let mut stage = s0;
        stage.advance(&k1, 0.5 * dt, n, legs);
        let k2 = self.derivative(&stage, ports, &mut asm);
        stage = s0;
        stage.advance(&k1, -dt, n, legs);
        stage.advance(&k2, 2.0 * dt, n, legs);
        let k3 = self.derivative(&stage, ports, &mut asm);
        let mut next = s0;
        for (k, weight) in [(&k1, 1.0), (&k2, 4.0), (&k3, 1.0)] {
            next.advance(k, dt * weight / 6.0, n, legs);
        }
        next.attitude_wb = *UnitQuaternion::new_normalize(next.attitude_wb).quaternion();
        if legs > 0 {
            self.leg_stops(&mut next, ports, dt, &mut asm);
        }
        if !next.is_finite() {
            // The step blew up (a contact driven far beyond what the step resolves): hold
            // the last finite state at rest rather than let a NaN in, and count it.
            next = s0;
            next.velocity_s = Vector3::zeros();
            next.rate_s = Vector3::zeros();
            next.joint_rate = [Vector2::zeros(); MAX_CHILDREN];
            next.leg_rate = [0.0; MAX_LEGS];
            self.nonfinite_steps += 1;
        }
        self.state = next;
        self.time_s += dt;
        if self.landing.is_active() {
            let r_ws = next.rotation_ws();
            self.landing.commit(&next, &r_ws, self.time_s);
        }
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

impl Vehicle {
    /// A leg that passed its latch (or its stowed stop) in the substep just integrated is
    /// locked there: a plastic impact. The speeds are re-solved so that every generalized
    /// momentum but the locked leg's own is what it was (the base rows: the system's linear
    /// momentum and its angular momentum about O).
    #[allow(clippy::needless_range_loop)] // parallel fixed-size arrays, indexed by child
    fn leg_stops(&mut self, next: &mut State, ports: &[LoadPort; 2], dt: f64, before: &mut Assembly) {
        let hit = self.landing.stops_passed(next);
        if !hit.iter().any(|h| *h) {
            return;
        }
        self.assemble(next, ports, before);
        let before = &*before;
        let u = Vector6::new(
            next.velocity_s[0],
            next.velocity_s[1],
            next.velocity_s[2],
            next.rate_s[0],
            next.rate_s[1],
            next.rate_s[2],
        );
        let mut p_base = before.a * u;
        let mut p_joint = [Vector2::zeros(); MAX_CHILDREN];
        let mut p_leg = [0.0; MAX_LEGS];
        for k in 0..self.children {
            p_base += before.coupling[k] * next.joint_rate[k];
            p_joint[k] = before.coupling[k].transpose() * u + before.joint_mass[k] * next.joint_rate[k];
        }
        let legs = self.landing.leg_count();
        for l in (0..legs).filter(|&l| before.leg_free[l]) {
            let rate = if next.leg_rate[l].is_finite() { next.leg_rate[l] } else { 0.0 };
            p_base += before.leg_coupling[l] * rate;
            p_leg[l] = before.leg_coupling[l].dot(&u) + before.leg_inertia[l] * rate;
        }
        self.landing.apply_stops(next, &hit, self.time_s + dt);
        let mut after = Assembly::empty();
        self.assemble(next, ports, &mut after);
        for (free, h) in after.leg_free.iter_mut().zip(&hit) {
            *free &= !h;
        }
        let sol = self.solve(&after, &p_base, &p_joint, &p_leg);
        if self.mode == VehicleMode::Flight {
            next.velocity_s = Vector3::new(sol.base[0], sol.base[1], sol.base[2]);
            next.rate_s = Vector3::new(sol.base[3], sol.base[4], sol.base[5]);
        }
        for k in (0..self.children).filter(|&k| self.substep.children[k].mass_kg > 0.0) {
            next.joint_rate[k] = sol.joint[k];
        }
        for l in 0..legs {
            next.leg_rate[l] = if after.leg_free[l] { sol.leg[l] } else { 0.0 };
        }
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
            leg_angle: [0.0; MAX_LEGS],
            leg_rate: [0.0; MAX_LEGS],
            strut_gas: [0.0; MAX_LEGS],
            vessel_gas: 0.0,
            accel_o_s: Vector3::zeros(),
            stroke_accel: [0.0; 2],
            reaction: Vector6::zeros(),
            aero: AeroLoad::default(),
        }
    }
}

impl Assembly {
    /// All blocks zero (a scratch for [`Vehicle::assemble`]).
    pub(super) fn empty() -> Self {
        Assembly {
            a: Matrix6::zeros(),
            rhs: Vector6::zeros(),
            coupling: [Matrix6x2::zeros(); MAX_CHILDREN],
            joint_mass: [Matrix2::zeros(); MAX_CHILDREN],
            joint_rhs: [Vector2::zeros(); MAX_CHILDREN],
            leg_coupling: [Vector6::zeros(); MAX_LEGS],
            leg_inertia: [1.0; MAX_LEGS],
            leg_rhs: [0.0; MAX_LEGS],
            leg_free: [false; MAX_LEGS],
            strut_flow: [0.0; MAX_LEGS],
            r_ws: Matrix3::zeros(),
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
