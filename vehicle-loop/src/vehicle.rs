//! The vehicle as one multibody system: the dry vehicle (a 6-DOF rigid body carrying the
//! tanks' non-sloshing propellant), the gimballed engine on its two-axis (Cardan) joint, and
//! per tank up to three slosh pendulums on universal joints. The Tail-Wags-Dog reaction,
//! the slosh and the depletion act through the joints as internal forces.
//!
//! ## Frames
//! - Structure axes S: origin at the gimbal point O, x along the vehicle axis pointing aft
//!   (the stand's axes; every configured point is given in them).
//! - Body axes B (telemetry): same origin, x forward (toward the nose), y = y_S, z = −z_S:
//!   `R_SB = diag(−1, 1, −1)`.
//! - World W: launch site, x up along the local vertical; identity attitude = vertical.
//!
//! ## Equations (reduced coordinates, solved exactly each stage)
//! Generalized speeds: the velocity `v` of O and the rate `ω` of the base (both S axes),
//! and the rates `w_k` of each child's two joint angles. A child k (the engine, or a
//! pendulum as a point mass) is hinged at `P_k` (fixed in S), turns by `R_k = Ry(a)·Rz(b)`,
//! and has mass `m_k`, first moment `h_k = m_k·R_k·c_k` and inertia `J_k` about its hinge.
//! With `G_k = R_k·Jω(q_k)` its joint rates map to angular velocity. Kane's equations of
//! the tree, with `a_O = v̇ + ω × v` the inertial acceleration of O:
//!
//! ```text
//! ⎡ m·1     −[S×]   B_Fk ⎤ ⎡ a_O ⎤   ⎡ r_F ⎤        B_Fk = −[h_k×]·G_k
//! ⎢ [S×]     I_O    B_Mk ⎥ ⎢ ω̇   ⎥ = ⎢ r_M ⎥        B_Mk = (J_k − [P_k×][h_k×])·G_k
//! ⎣ B_Fkᵀ   B_Mkᵀ   D_k  ⎦ ⎣ ẇ_k ⎦   ⎣ r_k ⎦        D_k  = G_kᵀ J_k G_k (+ Σ m_r·aᵀa)
//! ```
//!
//! `m`, `S` and `I_O` are the whole system's mass, first moment and inertia about O; the
//! right-hand sides hold the external forces (gravity, thrust, jet damping), the joint
//! torques (EMA forces `aᵀf`, hard stops, hinge dampers) and the velocity products. Each
//! child couples only to the base, so the children's 2×2 blocks are eliminated (a Schur
//! complement: the articulated-body algorithm of a star tree) and a 6×6 Cholesky solve
//! gives the base. In `stand` mode the base is clamped (`a_O = ω̇ = 0`) and the same rows
//! give the clamp's reaction.
//!
//! ## Depletion
//! The engine's mass flow `ṁ = T/(Isp·g0)` drains the tanks in configured shares; each
//! tank's split into a fixed mass and pendulums follows its fill-level table
//! ([`crate::slosh`]). The parameters are updated once per substep and held over it. As in
//! the paper (section 4) the fixed mass carries the `İ₀·ω` term; the exhaust adds jet
//! damping, a force `−ṁ·ω × (r_exit − r_CoM)` at the nozzle exit. The thrust itself (which
//! already accounts for the momentum the exhaust carries away) acts along the engine axis
//! through the nozzle exit.
//!
//! Integration: Kutta's third-order Runge-Kutta per physics substep (three evaluations), with
//! the actuators' ports held over it. Momentum stays to round-off (~3e-11 over 10 s) at
//! 100 us; classic RK4 bought nothing more and the midpoint rule drifted 5e-8.

use ema_models::{Ema, EmaInput, EmaOutputs, LoadPort, StrokeState};
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Matrix6, Quaternion, UnitQuaternion, Vector2, Vector3, Vector6};

use crate::aero::{Aero, AeroLoad};
use crate::config::{ActuatorConfig, HardStopConfig, StandConfig, SuppressionConfig, VehicleConfig, VehicleMode};
use crate::slosh::{SloshState, SloshTable};
use crate::stand::{
    hard_stop_torque, max_step_s, stroke_kinematics_at, ActuatorGeometry, EngineMount, Pose, StrokeKinematics,
};

/// Tanks the vehicle can carry.
pub const MAX_TANKS: usize = 3;
/// Slosh modes per tank.
pub const MAX_MODES: usize = 3;
const MAX_CHILDREN: usize = 1 + MAX_TANKS * MAX_MODES;
/// Standard gravity for the rocket equation's `Isp·g0`, m/s².
pub const G0_M_S2: f64 = 9.80665;

/// `R_SB = R_BS = diag(−1, 1, −1)`: structure axes from body axes and back.
fn s_from_b(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(-v[0], v[1], -v[2])
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// The integrated state.
#[derive(Clone, Copy, Debug)]
struct State {
    /// Position of O, world axes, m.
    position_w: Vector3<f64>,
    /// Attitude, body to world (not normalized between stages).
    attitude_wb: Quaternion<f64>,
    /// Velocity of O, structure axes, m/s.
    velocity_s: Vector3<f64>,
    /// Base angular rate, structure axes, rad/s.
    rate_s: Vector3<f64>,
    /// Joint angles of each child, rad (child 0: the engine `[pitch, yaw]`).
    joint: [Vector2<f64>; MAX_CHILDREN],
    /// Joint rates, rad/s.
    joint_rate: [Vector2<f64>; MAX_CHILDREN],
}

/// Time derivative of [`State`], plus what the step reports from it.
#[derive(Clone, Copy, Debug)]
struct Derivative {
    position_w: Vector3<f64>,
    attitude_wb: Quaternion<f64>,
    velocity_s: Vector3<f64>,
    rate_s: Vector3<f64>,
    joint: [Vector2<f64>; MAX_CHILDREN],
    joint_rate: [Vector2<f64>; MAX_CHILDREN],
    /// Inertial acceleration of O, S axes.
    accel_o_s: Vector3<f64>,
    /// Stroke accelerations of the two actuators, m/s².
    stroke_accel: [f64; 2],
    /// Wrench the stand exerts on the vehicle, about O, S axes (stand mode), N and N·m.
    reaction: Vector6<f64>,
    /// The aerodynamic load of this state.
    aero: AeroLoad,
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
struct Child {
    hinge_s: Vector3<f64>,
    mass_kg: f64,
    /// Centre of mass, child axes, m.
    com_m: Vector3<f64>,
    /// Inertia about the hinge, child axes, kg·m².
    inertia_hinge: Matrix3<f64>,
    /// Hinge damping, N·m·s/rad.
    damping: f64,
    /// Suppression spring, N·m/rad (0 unless suppressed).
    spring: f64,
}

/// The base and its children's parameters for one substep.
#[derive(Clone, Copy, Debug)]
struct Substep {
    children: [Child; MAX_CHILDREN],
    /// Base (dry vehicle and fixed propellant): mass, first moment about O, inertia about O.
    base_mass_kg: f64,
    base_moment_s: Vector3<f64>,
    base_inertia_o: Matrix3<f64>,
    /// `Σ İ₀` of the fixed propellant, S axes.
    inertia_rate_s: Matrix3<f64>,
    thrust_n: f64,
    mass_flow_kg_s: f64,
    gravity_w: Vector3<f64>,
    suppressed: bool,
}

/// One tank: its table, where it is, how the engine drains it, and its liquid now.
#[derive(Clone, Debug)]
struct Tank {
    table: SloshTable,
    bottom_s: Vector3<f64>,
    flow_share: f64,
    modes: usize,
    liquid_kg: f64,
    now: SloshState,
}

/// Mass properties of the whole vehicle (structure axes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassProperties {
    /// Total mass, kg.
    pub mass_kg: f64,
    /// Centre of mass, S axes, m.
    pub com_s_m: Vector3<f64>,
    /// Inertia about the centre of mass, S axes, kg·m².
    pub inertia_com_s: Matrix3<f64>,
}

/// The vehicle telemetry of one instant (what the IMU, the navigation truth and the
/// logging frames carry).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleOutputs {
    /// Body rate, body axes, rad/s.
    pub rate_b_rad_s: [f64; 3],
    /// Specific force at the IMU, body axes, m/s².
    pub specific_force_b_m_s2: [f64; 3],
    /// Attitude, body to world, `[w, x, y, z]`.
    pub attitude_wb: [f64; 4],
    /// Position of the gimbal point, world, m.
    pub position_w_m: [f64; 3],
    /// Velocity of the gimbal point, world, m/s.
    pub velocity_w_m_s: [f64; 3],
    /// Thrust, N.
    pub thrust_n: f64,
    /// Propellant left, kg.
    pub propellant_kg: f64,
    /// First-mode pendulum angles of tanks 1 and 2 about body y and z, rad.
    pub slosh_rad: [[f64; 2]; 2],
    /// Force the stand exerts on the vehicle, body axes, N (stand mode; zero in flight).
    pub stand_force_b_n: [f64; 3],
    /// Moment the stand exerts about the gimbal point, body axes, N·m.
    pub stand_moment_b_n_m: [f64; 3],
}

/// The vehicle, its engine, its propellant and its two actuators.
#[derive(Clone, Debug)]
pub struct Vehicle {
    mode: VehicleMode,
    geometry: [ActuatorGeometry; 2],
    emas: [Ema; 2],
    load_mass_kg: [f64; 2],
    stop_inertia_kg_m2: f64,
    hard_stop: HardStopConfig,
    engine: Child,
    dry_mass_kg: f64,
    dry_com_s: Vector3<f64>,
    dry_inertia_com_s: Matrix3<f64>,
    tanks: Vec<Tank>,
    thrust_profile: Vec<[f64; 2]>,
    isp_s: f64,
    nozzle_exit_s: Vector3<f64>,
    gravity_w: Vector3<f64>,
    imu_s: Vector3<f64>,
    aero: Option<Aero>,
    suppression: SuppressionConfig,
    children: usize,
    state: State,
    time_s: f64,
    kin: [StrokeKinematics; 2],
    last: Derivative,
    substep: Substep,
}

impl Vehicle {
    /// Build from the configuration (already validated).
    pub fn new(
        vehicle: &VehicleConfig,
        stand: &StandConfig,
        actuators: &[ActuatorConfig],
    ) -> Result<Self, ema_models::ParamError> {
        let mount = EngineMount::new(stand, actuators)?;
        let mut tanks = Vec::with_capacity(vehicle.tank.len());
        for (i, t) in vehicle.tank.iter().enumerate() {
            let table = SloshTable::from_config(t)?;
            let liquid_kg = t.propellant_mass_kg;
            let now = table.at_mass(liquid_kg);
            tanks.push(Tank {
                table,
                bottom_s: Vector3::from(t.bottom_m),
                flow_share: vehicle.propulsion.tank_flow_share.get(i).copied().unwrap_or(0.0),
                modes: t.slosh_modes,
                liquid_kg,
                now,
            });
        }
        let children = 1 + tanks.iter().map(|t| t.modes).sum::<usize>();
        let n = &stand.nozzle;
        let engine = Child {
            hinge_s: Vector3::zeros(),
            mass_kg: n.mass_kg,
            com_m: Vector3::new(n.com_offset_m, 0.0, 0.0),
            inertia_hinge: mount.inertia,
            damping: 0.0,
            spring: 0.0,
        };
        let d = &vehicle.dry;
        let zero2 = Vector2::zeros();
        let attitude = UnitQuaternion::from_euler_angles(
            vehicle.initial_attitude_deg[0].to_radians(),
            vehicle.initial_attitude_deg[1].to_radians(),
            vehicle.initial_attitude_deg[2].to_radians(),
        );
        let rate_b = Vector3::from(vehicle.initial_rate_deg_s).map(f64::to_radians);
        let velocity_w = Vector3::from(vehicle.initial_velocity_m_s);
        let r_ws = attitude.to_rotation_matrix().into_inner() * Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0));
        let clamped = vehicle.mode == VehicleMode::Stand;
        let state = State {
            position_w: Vector3::from(vehicle.initial_position_m),
            attitude_wb: *attitude.quaternion(),
            velocity_s: if clamped { Vector3::zeros() } else { r_ws.transpose() * velocity_w },
            rate_s: if clamped { Vector3::zeros() } else { s_from_b(rate_b) },
            joint: [zero2; MAX_CHILDREN],
            joint_rate: [zero2; MAX_CHILDREN],
        };
        let mut v = Vehicle {
            mode: vehicle.mode,
            geometry: mount.geometry,
            emas: mount.emas,
            load_mass_kg: mount.load_mass_kg,
            stop_inertia_kg_m2: mount.stop_inertia_kg_m2,
            hard_stop: stand.hard_stop.clone(),
            engine,
            dry_mass_kg: d.mass_kg,
            dry_com_s: Vector3::from(d.com_m),
            dry_inertia_com_s: Matrix3::from_diagonal(&Vector3::from(d.inertia_kg_m2)),
            tanks,
            thrust_profile: vehicle.propulsion.thrust_n.clone(),
            isp_s: vehicle.propulsion.isp_s,
            nozzle_exit_s: Vector3::new(vehicle.propulsion.nozzle_exit_m, 0.0, 0.0),
            gravity_w: Vector3::new(-vehicle.gravity_m_s2, 0.0, 0.0),
            imu_s: Vector3::from(vehicle.imu_position_m),
            aero: vehicle.aero.as_ref().map(Aero::new).transpose()?,
            suppression: vehicle.slosh_suppression.clone(),
            children,
            state,
            time_s: 0.0,
            kin: mount.neutral,
            last: Derivative::zero(),
            substep: Substep::empty(),
        };
        v.update_substep();
        for k in 0..2 {
            let stroke = v.stroke_state(k);
            v.emas[k].reset_to(stroke);
        }
        Ok(v)
    }

    /// Largest physics step that resolves the stiffest mode, s, and what sets it.
    pub fn max_step_s(&self) -> (f64, String) {
        max_step_s(&self.hard_stop, self.stop_inertia_kg_m2, &self.emas, &self.load_mass_kg)
    }

    /// The actuator geometry.
    pub fn geometry(&self) -> &[ActuatorGeometry; 2] {
        &self.geometry
    }

    /// Gimbal deflection `[pitch, yaw]`, rad.
    pub fn angles_rad(&self) -> Vector2<f64> {
        self.state.joint[0]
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

    /// Clamped on a stand or flying.
    pub fn mode(&self) -> VehicleMode {
        self.mode
    }

    /// Model time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Liquid left in each tank, kg.
    pub fn liquid_kg(&self) -> impl Iterator<Item = f64> + '_ {
        self.tanks.iter().map(|t| t.liquid_kg)
    }

    /// Set a tank's liquid (scenario setup, tests): the split follows its table at once.
    pub fn set_liquid_kg(&mut self, tank: usize, liquid_kg: f64) {
        if let Some(t) = self.tanks.get_mut(tank) {
            t.liquid_kg = liquid_kg.clamp(0.0, t.table.capacity_kg());
        }
        self.update_substep();
    }

    /// Displace a slosh pendulum (scenario setup, tests): joint angles about S y, then the
    /// pendulum's z, rad; at rest.
    pub fn displace_slosh(&mut self, tank: usize, mode: usize, angles_rad: Vector2<f64>) {
        if let Some(k) = self.child_index(tank, mode) {
            self.state.joint[k] = angles_rad;
            self.state.joint_rate[k] = Vector2::zeros();
        }
    }

    /// The aerodynamic load at the start of the last substep (none without `[vehicle.aero]`).
    pub fn aero_load(&self) -> Option<AeroLoad> {
        self.aero.as_ref().map(|_| self.last.aero)
    }

    /// Whether the slosh suppression is active in this substep.
    pub fn slosh_suppressed(&self) -> bool {
        self.substep.suppressed
    }

    /// Pendulum angles of a tank's mode (about S y, then the pendulum's z), rad.
    pub fn slosh_angles_rad(&self, tank: usize, mode: usize) -> Vector2<f64> {
        self.child_index(tank, mode).map_or(Vector2::zeros(), |k| self.state.joint[k])
    }

    fn child_index(&self, tank: usize, mode: usize) -> Option<usize> {
        let t = self.tanks.get(tank)?;
        (mode < t.modes).then(|| 1 + self.tanks[..tank].iter().map(|t| t.modes).sum::<usize>() + mode)
    }

    fn stroke_state(&self, k: usize) -> StrokeState {
        StrokeState { stroke_m: self.kin[k].stroke_m, stroke_rate_m_s: self.kin[k].rate_m_s }
    }

    /// Thrust at model time `t`: the profile's linear interpolation, held after its end;
    /// zero once a tank the engine draws from is empty.
    fn thrust_at(&self, t: f64) -> f64 {
        if self.tanks.iter().any(|tank| tank.flow_share > 0.0 && tank.liquid_kg <= 0.0) {
            return 0.0;
        }
        let p = &self.thrust_profile;
        let Some(first) = p.first() else { return 0.0 };
        if t <= first[0] {
            return first[1];
        }
        for w in p.windows(2) {
            if t < w[1][0] {
                let f = (t - w[0][0]) / (w[1][0] - w[0][0]);
                return w[0][1] + f * (w[1][1] - w[0][1]);
            }
        }
        p[p.len() - 1][1]
    }

    /// Parameters held over the next substep (and describing the current instant): tank
    /// splits at the current fill, base mass properties, pendulum dampers or suppression
    /// springs, thrust and mass flow.
    fn update_substep(&mut self) {
        let thrust = self.thrust_at(self.time_s);
        let mass_flow = if self.isp_s > 0.0 { thrust / (self.isp_s * G0_M_S2) } else { 0.0 };
        let mut s = Substep::empty();
        s.thrust_n = thrust;
        s.mass_flow_kg_s = mass_flow;
        s.gravity_w = self.gravity_w;
        s.children[0] = self.engine;
        // Base: the dry vehicle plus each tank's fixed mass.
        let mut mass = self.dry_mass_kg;
        let mut moment = self.dry_com_s * self.dry_mass_kg;
        let mut inertia = self.dry_inertia_com_s + point_inertia(self.dry_mass_kg, &self.dry_com_s);
        let axis_up = -Vector3::x();
        for tank in &mut self.tanks {
            tank.now = tank.table.at_mass(tank.liquid_kg);
            let st = &tank.now;
            let at = tank.bottom_s + axis_up * st.fixed_height_m;
            let own = Matrix3::from_diagonal(&Vector3::new(
                st.fixed_inertia_kg_m2[0],
                st.fixed_inertia_kg_m2[1],
                st.fixed_inertia_kg_m2[1],
            ));
            mass += st.fixed_mass_kg;
            moment += at * st.fixed_mass_kg;
            inertia += own + point_inertia(st.fixed_mass_kg, &at);
            let rate = tank.table.d_dm(tank.liquid_kg);
            let dm_dt = -tank.flow_share * mass_flow;
            s.inertia_rate_s += Matrix3::from_diagonal(&Vector3::new(
                rate.fixed_inertia_kg_m2[0],
                rate.fixed_inertia_kg_m2[1],
                rate.fixed_inertia_kg_m2[1],
            )) * dm_dt;
        }
        s.base_mass_kg = mass;
        s.base_moment_s = moment;
        s.base_inertia_o = inertia;
        // The non-gravitational acceleration that settles the liquid: the stand's reaction
        // to gravity when clamped, thrust over mass in flight.
        let total_mass = mass
            + self.engine.mass_kg
            + self.tanks.iter().map(|t| t.now.mode_mass_kg.iter().take(t.modes).sum::<f64>()).sum::<f64>();
        let settling = match self.mode {
            VehicleMode::Stand => self.gravity_w.norm(),
            VehicleMode::Flight => (thrust - self.last.aero.force_s[0]).abs() / total_mass,
        };
        s.suppressed = self.suppression.enabled && settling < self.suppression.acceleration_threshold_m_s2;
        let omega_s = self.suppression.omega_rad_s();
        let mut k = 1;
        for tank in &self.tanks {
            let st = &tank.now;
            for n in 0..tank.modes {
                let (m, l) = (st.mode_mass_kg[n], st.mode_length_m[n]);
                let inertia = m * l * l;
                let (damping, spring) = if s.suppressed {
                    (2.0 * inertia * omega_s, inertia * omega_s * omega_s)
                } else {
                    (2.0 * st.damping_ratio * inertia * (settling / l).sqrt(), 0.0)
                };
                s.children[k] = Child {
                    hinge_s: tank.bottom_s + axis_up * st.hinge_height_m[n],
                    mass_kg: m,
                    com_m: Vector3::new(l, 0.0, 0.0),
                    inertia_hinge: Matrix3::from_diagonal(&Vector3::new(0.0, inertia, inertia)),
                    damping,
                    spring,
                };
                k += 1;
            }
        }
        self.substep = s;
    }

    /// The liquid drains at the substep's flow.
    fn drain(&mut self, dt: f64) {
        let mass_flow = self.substep.mass_flow_kg_s;
        for tank in &mut self.tanks {
            tank.liquid_kg = (tank.liquid_kg - tank.flow_share * mass_flow * dt).max(0.0);
        }
    }

    /// The accelerations of a state with the actuators' ports held.
    fn derivative(&self, st: &State, ports: &[LoadPort; 2]) -> Derivative {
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
        let kin = self.kin;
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
                let mut tau = Vector2::new(
                    hard_stop_torque(&self.hard_stop, q[0], qd[0]),
                    hard_stop_torque(&self.hard_stop, q[1], qd[1]),
                );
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

    /// Advance by `dt`, each actuator driven by its input.
    pub fn step(&mut self, inputs: &[EmaInput; 2], dt: f64) {
        let load = [self.stroke_state(0), self.stroke_state(1)];
        let ports = [self.emas[0].drive(&inputs[0], load[0], dt), self.emas[1].drive(&inputs[1], load[1], dt)];
        let stroke_accel = self.integrate(&ports, dt);
        let after = [self.stroke_state(0), self.stroke_state(1)];
        for ((ema, accel), after) in self.emas.iter_mut().zip(stroke_accel).zip(after) {
            ema.complete(accel, after, dt);
        }
        self.drain(dt);
        self.update_substep();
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
        for i in 0..2 {
            self.kin[i] = stroke_kinematics_at(&self.geometry[i], &pose, next.joint_rate[0]);
        }
        mean.stroke_accel
    }

    fn rotation_ws(&self) -> Matrix3<f64> {
        let r_wb = UnitQuaternion::new_normalize(self.state.attitude_wb).to_rotation_matrix().into_inner();
        r_wb * Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0))
    }

    /// Telemetry of the current instant.
    pub fn outputs(&self) -> VehicleOutputs {
        let st = &self.state;
        let r_ws = self.rotation_ws();
        let g = r_ws.transpose() * self.gravity_w;
        let w = st.rate_s;
        let p = self.imu_s;
        let accel_imu = self.last.accel_o_s + self.last.rate_s.cross(&p) + w.cross(&w.cross(&p));
        let to_b = |v: Vector3<f64>| [-v[0], v[1], -v[2]];
        let q = st.attitude_wb;
        let mut slosh = [[0.0; 2]; 2];
        for (tank, angles) in slosh.iter_mut().enumerate() {
            let a = self.slosh_angles_rad(tank, 0);
            // About y_S = y_B, and about the pendulum's z (z_S = −z_B).
            *angles = [a[0], -a[1]];
        }
        let reaction = self.last.reaction;
        VehicleOutputs {
            rate_b_rad_s: to_b(w),
            specific_force_b_m_s2: to_b(accel_imu - g),
            attitude_wb: [q.w, q.i, q.j, q.k],
            position_w_m: st.position_w.into(),
            velocity_w_m_s: (r_ws * st.velocity_s).into(),
            thrust_n: self.substep.thrust_n,
            propellant_kg: self.tanks.iter().map(|t| t.liquid_kg).sum(),
            slosh_rad: slosh,
            stand_force_b_n: to_b(Vector3::new(reaction[0], reaction[1], reaction[2])),
            stand_moment_b_n_m: to_b(Vector3::new(reaction[3], reaction[4], reaction[5])),
        }
    }

    /// Bodies of the current instant as `(mass, CoM in S, velocity of the CoM in S, inertia
    /// about the CoM in S, angular velocity in S)`, the base first.
    fn bodies(&self) -> impl Iterator<Item = (f64, Vector3<f64>, Vector3<f64>, Matrix3<f64>, Vector3<f64>)> + '_ {
        let s = &self.substep;
        let st = &self.state;
        let (v, w) = (st.velocity_s, st.rate_s);
        let base_com = s.base_moment_s / s.base_mass_kg;
        let base_inertia = s.base_inertia_o - point_inertia(s.base_mass_kg, &base_com);
        let base = (s.base_mass_kg, base_com, v + w.cross(&base_com), base_inertia, w);
        let children = (0..self.children).filter(|k| s.children[*k].mass_kg > 0.0).map(move |k| {
            let c = &s.children[k];
            let pose = Pose::new(st.joint[k], st.joint_rate[k]);
            let d = pose.r * c.com_m;
            let omega = w + pose.r * pose.jw * st.joint_rate[k];
            let com = c.hinge_s + d;
            let velocity = v + w.cross(&c.hinge_s) + omega.cross(&d);
            let j = pose.r * c.inertia_hinge * pose.r.transpose();
            (c.mass_kg, com, velocity, j - point_inertia(c.mass_kg, &d), omega)
        });
        std::iter::once(base).chain(children)
    }

    /// Linear momentum of the whole system, world axes, kg·m/s.
    pub fn linear_momentum_w(&self) -> Vector3<f64> {
        self.rotation_ws() * self.bodies().map(|(m, _, v, _, _)| v * m).sum::<Vector3<f64>>()
    }

    /// Angular momentum of the whole system about the world origin, world axes, kg·m²/s.
    pub fn angular_momentum_w(&self) -> Vector3<f64> {
        let r_ws = self.rotation_ws();
        let origin = self.state.position_w;
        self.bodies()
            .map(|(m, com, v, inertia, omega)| {
                let r = origin + r_ws * com;
                r.cross(&(r_ws * v * m)) + r_ws * (inertia * omega)
            })
            .sum()
    }

    /// Mass, CoM and inertia of the whole vehicle now.
    pub fn mass_properties(&self) -> MassProperties {
        let mut mass = 0.0;
        let mut first = Vector3::zeros();
        let mut inertia_o = Matrix3::zeros();
        for (m, com, _, inertia, _) in self.bodies() {
            mass += m;
            first += com * m;
            inertia_o += inertia + point_inertia(m, &com);
        }
        let com = first / mass;
        MassProperties { mass_kg: mass, com_s_m: com, inertia_com_s: inertia_o - point_inertia(mass, &com) }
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

/// `m·(|r|²·1 − r·rᵀ)`: a point mass's inertia about the origin.
fn point_inertia(m: f64, r: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * m
}

impl Derivative {
    fn zero() -> Self {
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
    fn empty() -> Self {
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
