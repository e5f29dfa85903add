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

//!
//! The equations and their solve are in `dynamics.rs`, the tanks' depletion and the
//! parameters held over a substep in `tanks.rs`, the landing parts (legs as bodies of the
//! tree, ground contact, RCS, the commanded engine) in `landing.rs`, the flight computer's
//! vehicle command and the landing telemetry in `command.rs`.

use ema_models::{EmaInput, ParamError};
use nalgebra::{Matrix3, UnitQuaternion, Vector2, Vector3};

use crate::aero::{Aero, AeroLoad};
use crate::gimbal::Pose;
use crate::mount::{self, ActuatorMount};
use crate::params::{ActuatorParams, StandParams, SuppressionParams, VehicleMode};
use crate::slosh::SloshTable;

use dynamics::{Child, Derivative, State, Substep};
use landing::Landing;
use tanks::Tank;

pub use crate::params::G0_M_S2;
pub use crate::rcs::MAX_RCS;
pub use command::{CommandOutcome, LandingOutputs, LegTelemetry, VehicleCommand};
pub use config::VehicleParams;

mod command;
mod config;
mod dynamics;
mod landing;
mod tanks;

/// Tanks the vehicle can carry.
pub const MAX_TANKS: usize = 3;
/// Slosh modes per tank.
pub const MAX_MODES: usize = 3;
const MAX_CHILDREN: usize = 1 + MAX_TANKS * MAX_MODES;
/// Smallest specific impulse with depletion, s (0 turns depletion off): below it the mass
/// flow empties a tank within a few steps.
pub const MIN_ISP_S: f64 = 10.0;

/// `R_SB = R_BS = diag(−1, 1, −1)`: structure axes from body axes and back.
#[inline]
fn s_from_b(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(-v[0], v[1], -v[2])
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
    /// The legs, the ground contact, the commanded engine and the RCS.
    pub landing: LandingOutputs,
}

/// The vehicle, its engine, its propellant and its two actuators.
#[derive(Clone, Debug)]
pub struct Vehicle {
    mode: VehicleMode,
    mount: ActuatorMount,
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
    suppression: SuppressionParams,
    children: usize,
    state: State,
    time_s: f64,
    last: Derivative,
    substep: Substep,
    landing: Landing,
    nonfinite_steps: u64,
}

impl Vehicle {
    /// Build from the parameters (already validated).
    pub fn new(
        vehicle: &VehicleParams,
        stand: &StandParams,
        actuators: &[ActuatorParams],
    ) -> Result<Self, ema_models::ParamError> {
        let mount = ActuatorMount::new(stand, actuators)?;
        let mut tanks = Vec::with_capacity(vehicle.tank.len());
        for (i, t) in vehicle.tank.iter().enumerate() {
            let table = SloshTable::from_params(t)?;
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
            inertia_hinge: mount.inertia(),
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
            leg_angle: [0.0; crate::legs::MAX_LEGS],
            leg_rate: [0.0; crate::legs::MAX_LEGS],
            strut_gas: [0.0; crate::legs::MAX_LEGS],
            vessel_gas: 0.0,
        };
        let landing = Landing::new(vehicle)?;
        let mut v = Vehicle {
            mode: vehicle.mode,
            mount,
            engine,
            dry_mass_kg: d.mass_kg,
            dry_com_s: Vector3::from(d.com_m),
            dry_inertia_com_s: Matrix3::from_diagonal(&Vector3::from(d.inertia_kg_m2)),
            tanks,
            thrust_profile: vehicle.propulsion.thrust_n.clone(),
            isp_s: vehicle.propulsion.isp_s.unwrap_or(0.0),
            nozzle_exit_s: Vector3::new(vehicle.propulsion.nozzle_exit_m, 0.0, 0.0),
            gravity_w: Vector3::new(-vehicle.gravity_m_s2, 0.0, 0.0),
            imu_s: Vector3::from(vehicle.imu_position_m),
            aero: vehicle.aero.as_ref().map(Aero::new).transpose()?,
            suppression: vehicle.slosh_suppression.clone(),
            children,
            state,
            time_s: 0.0,
            last: Derivative::zero(),
            substep: Substep::empty(),
            landing,
            nonfinite_steps: 0,
        };
        v.landing.initial_state(&mut v.state);
        if let Some(c) = v.landing.clearance_at(&v.state) {
            if c < 0.0 {
                return Err(ParamError::new(
                    "vehicle.ground.point_m",
                    format!(
                        "the ground is inside the vehicle at the start: its lowest contact point is {:.3} m below it \
                         (raise vehicle.initial_position_m or lower the ground)",
                        -c
                    ),
                ));
            }
        }
        if let Some(e) = &v.landing.engine {
            let c = e.initial_command();
            v.landing.engine_out.throttle_target = if c.on { c.throttle } else { 0.0 };
        }
        v.update_substep();
        v.mount.reset_emas();
        Ok(v)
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
            landing: self.landing.outputs(st),
        }
    }

    /// A new flight computer command (held until the next): the commanded engine's on/off
    /// and throttle, the legs' deployment, the RCS thrusters.
    pub fn command(&mut self, cmd: &VehicleCommand) -> CommandOutcome {
        self.landing.command(cmd)
    }

    /// Contact points (leg tips first, then `[[vehicle.contact]]`) with their last outputs.
    pub fn contacts(&self) -> impl Iterator<Item = (&str, &crate::contact::ContactOutputs)> + '_ {
        self.landing.contacts.iter().map(|c| c.point.name()).zip(&self.landing.contact_out)
    }

    /// Substeps whose result was not finite and was dropped (the state held at rest): a
    /// physics step too long for what the contact was driven to; 0 in any sane run.
    pub fn nonfinite_steps(&self) -> u64 {
        self.nonfinite_steps
    }

    /// The legs, when the vehicle has them.
    pub fn legs(&self) -> Option<&crate::legs::LegsAssembly> {
        self.landing.legs.as_ref()
    }

    /// The ground, when there is one.
    pub fn ground(&self) -> Option<&crate::contact::Ground> {
        self.landing.ground.as_ref()
    }

    /// Bodies of the current instant as `(mass, CoM in S, velocity of the CoM in S, inertia
    /// about the CoM in S, angular velocity in S)`, the base first.
    fn bodies(&self) -> impl Iterator<Item = (f64, Vector3<f64>, Vector3<f64>, Matrix3<f64>, Vector3<f64>)> + '_ {
        self.bodies_at(&self.state)
    }

    /// As [`Self::bodies`], at the state `st` (the substep's parameters held).
    fn bodies_at<'a>(
        &'a self,
        st: &'a State,
    ) -> impl Iterator<Item = (f64, Vector3<f64>, Vector3<f64>, Matrix3<f64>, Vector3<f64>)> + 'a {
        let s = &self.substep;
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
        let legs = self.landing.legs.iter().flat_map(|l| l.legs().iter().enumerate()).map(move |(k, leg)| {
            let mp = leg.mass_properties_at(st.leg_angle[k]);
            let omega = w + mp.axis * st.leg_rate[k];
            let velocity = v + w.cross(&mp.com_m) + mp.axis.cross(&(mp.com_m - mp.hinge_m)) * st.leg_rate[k];
            (mp.mass_kg, mp.com_m, velocity, mp.inertia_about_com_kg_m2, omega)
        });
        std::iter::once(base).chain(children).chain(legs)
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

    /// Kinetic energy of the whole system and its potential energy in the uniform gravity
    /// (zero at world height 0), J.
    pub fn energy_j(&self) -> (f64, f64) {
        let r_ws = self.rotation_ws();
        let g = self.gravity_w.norm();
        let mut kinetic = 0.0;
        let mut potential = 0.0;
        for (m, com, v, inertia, omega) in self.bodies() {
            kinetic += 0.5 * m * v.norm_squared() + 0.5 * omega.dot(&(inertia * omega));
            potential += m * g * (self.state.position_w + r_ws * com)[0];
        }
        (kinetic, potential)
    }

    /// Mass, CoM and inertia of the whole vehicle now.
    pub fn mass_properties(&self) -> MassProperties {
        self.mass_properties_at(&self.state)
    }

    /// Mass, CoM and inertia of the whole vehicle at the state `st`.
    fn mass_properties_at(&self, st: &State) -> MassProperties {
        let mut mass = 0.0;
        let mut first = Vector3::zeros();
        let mut inertia_o = Matrix3::zeros();
        for (m, com, _, inertia, _) in self.bodies_at(st) {
            mass += m;
            first += com * m;
            inertia_o += inertia + point_inertia(m, &com);
        }
        let com = first / mass;
        MassProperties { mass_kg: mass, com_s_m: com, inertia_com_s: inertia_o - point_inertia(mass, &com) }
    }
}

impl Vehicle {
    /// Largest physics step that resolves the slosh pendulums, s, with what sets it; None
    /// without a pendulum. The fastest pendulum swings at sqrt(a/L) with `a` the largest
    /// settling acceleration (the peak thrust over the vehicle without propellant in
    /// flight, the gravity on a stand) and `L` the shortest length of its table; the
    /// suppression's critically damped return at [`SuppressionParams::omega_rad_s`].
    pub fn slosh_max_step_s(&self) -> Option<(f64, String)> {
        let settling = match self.mode {
            VehicleMode::Stand => self.gravity_w.norm(),
            VehicleMode::Flight => {
                let peak = match &self.landing.engine {
                    Some(e) => e.params().rated_thrust_n * e.params().throttle_range[1],
                    None => self.thrust_profile.iter().map(|p| p[1]).fold(0.0, f64::max),
                };
                peak / (self.dry_mass_kg + self.engine.mass_kg)
            }
        };
        let mut worst: Option<(f64, String)> = None;
        let mut consider = |omega: f64, what: String| {
            if omega > 0.0 && worst.as_ref().is_none_or(|w| mount::OMEGA_DT / omega < w.0) {
                worst = Some((mount::OMEGA_DT / omega, what));
            }
        };
        for (i, tank) in self.tanks.iter().enumerate() {
            for n in 0..tank.modes {
                let shortest = tank.table.rows().iter().map(|r| r.mode_length_m[n]).fold(f64::INFINITY, f64::min);
                let omega = (settling / shortest).sqrt();
                consider(omega, format!("slosh mode {} of vehicle.tank[{i}] ({omega:.0} rad/s)", n + 1));
            }
        }
        if self.suppression.enabled && self.tanks.iter().any(|t| t.modes > 0) {
            let omega = self.suppression.omega_rad_s();
            consider(omega, format!("the slosh suppression's return ({omega:.0} rad/s)"));
        }
        worst
    }

    /// Largest physics step the landing parts allow, s, with what sets it; None without
    /// any. The legs: their own fastest rate ([`crate::legs::LegsAssembly::rate_max`]); each
    /// contact point: [`crate::contact::Ground::max_step_s`] under the effective mass of the
    /// vehicle at the point along the ground normal (`1/(1/m + (r×n)ᵀ·I⁻¹·(r×n))`, the legs
    /// deployed, the vehicle upright) carrying up to twice the vehicle's weight (an
    /// engineering bound: a symmetric landing shares the weight among the legs, a hard
    /// one-leg-first touchdown has been seen to load one leg with about 1.5 weights).
    pub fn landing_max_step_s(&self) -> Option<(f64, String)> {
        let mut worst: Option<(f64, String)> = None;
        let mut consider = |dt: f64, what: String| {
            if worst.as_ref().is_none_or(|w| dt < w.0) {
                worst = Some((dt, what));
            }
        };
        if let Some(l) = &self.landing.legs {
            let rate = l.rate_max();
            if rate > 0.0 {
                consider(mount::OMEGA_DT / rate, format!("the legs' struts and springs ({rate:.0} 1/s)"));
            }
        }
        if let Some(g) = &self.landing.ground {
            let mut deployed = self.state;
            if let Some(l) = &self.landing.legs {
                for (k, leg) in l.legs().iter().enumerate() {
                    deployed.leg_angle[k] = leg.latch_rad();
                }
            }
            let props = self.mass_properties_at(&deployed);
            let inv = props.inertia_com_s.try_inverse().unwrap_or_else(Matrix3::zeros);
            let weight = props.mass_kg * self.gravity_w.norm().max(9.80665);
            let n = -Vector3::x();
            for c in &self.landing.contacts {
                let legs = &self.landing.legs;
                let p =
                    c.position_s(|k| landing::tip_s(legs, k, legs.as_ref().map_or(0.0, |l| l.legs()[k].latch_rad())));
                let rn = (p - props.com_s_m).cross(&n);
                let m_eff = 1.0 / (1.0 / props.mass_kg + rn.dot(&(inv * rn)));
                let (dt, what) = g.max_step_s(m_eff, 2.0 * weight);
                consider(dt, format!("{what} at {}", c.point.name()));
            }
        }
        worst
    }

    /// The actuator mount.
    pub(crate) fn actuator_mount_ref(&self) -> &ActuatorMount {
        &self.mount
    }

    /// One substep: the multibody with its actuators, then the tanks drain and the next
    /// substep's parameters follow (see [`crate::mechanics::Mechanics::step`]).
    pub(crate) fn advance(&mut self, inputs: &[EmaInput; 2], dt: f64) {
        mount::step(self, inputs, dt);
        self.drain(dt);
        if let Some(engine) = &mut self.landing.engine {
            // An empty tank starves the engine: its thrust decays as at a shutdown.
            let starved = self.tanks.iter().any(|t| t.flow_share > 0.0 && t.liquid_kg <= 0.0);
            let mut cmd = self.landing.engine_command;
            cmd.on &= !starved;
            self.landing.engine_out = engine.step(cmd, dt);
        }
        if let Some(rcs) = &mut self.landing.rcs {
            rcs.drain(dt);
        }
        self.update_substep();
    }

    /// Gimbal deflection `[pitch, yaw]`, rad.
    pub(crate) fn deflection_rad(&self) -> Vector2<f64> {
        self.state.joint[0]
    }
}

/// `m·(|r|²·1 − r·rᵀ)`: a point mass's inertia about the origin.
#[inline]
fn point_inertia(m: f64, r: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * m
}
