//! Ground contact (the paper's section 7 and appendix B): a flat ground plane and a contact
//! force element at a point of a body (a leg tip, the nozzle exit). Penalty-based, as in the
//! paper: the normal force is an ElastoGap, the tangential force a bristle friction law that
//! sticks below the static limit and slides at the dynamic one. Pure: no I/O, no allocation.
//!
//! ## Frames
//! Everything here is in the vehicle model's world axes W ([`crate::vehicle`]: launch site,
//! x up along the local vertical, flat and non-rotating). The ground is the plane through
//! `point_m` with the unit normal `normal` (default `[1, 0, 0]`: level ground at the height
//! of `point_m`); its "off-ground" axis is the normal, its "on-ground" axes the plane.
//!
//! ## Normal force (MSL `Translational.Components.ElastoGap`)
//! With the penetration `δ = (p_g − p)·n̂` of the point `p` (moving at `v`) and its rate
//! `δ̇ = −v·n̂`, in contact (`δ > 0`):
//!
//! ```text
//! f_c = k·δⁿ                    spring (n = 1: linear)
//! f_d = clamp(c·δ̇, −f_c, f_c)   damper, never stronger than the spring
//! N   = f_c + f_d ≥ 0           normal load: the ground never pulls
//! ```
//!
//! so a body leaving the ground separates when `k·δⁿ + c·δ̇` reaches 0, before `δ = 0`.
//!
//! ## Tangential force (elasto-plastic bristle with a Stribeck cap)
//! With the tangential velocity `v_t = v − (v·n̂)·n̂`, the slip speed `s = |v_t|`, the
//! Stribeck curve `μ(s) = μd + (μs − μd)·exp(−(s/v_s)²)` and the bristle deflection `z` (in
//! the plane, m), an elastic spring anchored where the point stuck, yielding at the cap:
//!
//! ```text
//! z_trial = z0 + Δp_t                    Δp_t: tangential travel since z0
//! cap     = μs/σ0 stuck, μ(s)/σ0 sliding  (the mode at the end of the last substep)
//! z       = z_trial                  if |z_trial| ≤ cap   (elastic)
//!         = z_trial·cap/|z_trial|    otherwise            (yield: the anchor follows, sliding)
//! F_t     = −N·(σ0·z + σ1·v_t)   elastic, clamped to |F_t| ≤ σ0·cap·N
//!         = −N·σ0·z              yield,   |F_t| = σ0·cap·N
//! ```
//!
//! A stuck point breaks away at `μs·N`; the Stribeck coefficient acts only once it slides
//! (the bristle's own elastic rate is not slip), and a sliding point whose bristle falls
//! back inside the cap sticks again: the stuck/sliding modes of MSL's `Brake`.
//!
//! `σ0 = μs/d` with `d` the stick displacement (the deflection at which static friction is
//! fully loaded), `σ1` the bristle damping (sticking only). Below `μs·N` the point is held by
//! the spring: it yields `F/(N·σ0) < d` and stays there, with no creep however long the load
//! lasts (a velocity-regularised Coulomb law, `F = μ·N·v/v_reg` near rest, lets a body on a
//! slope creep at `v_reg·F/(μ·N)` for ever; a LuGre bristle yields `d·ln(1/(1 − F/(μs·N)))`,
//! unbounded near the limit). Above it the point slides at `μ(s)·N` → `μd·N` beyond a few
//! `v_s`, against the direction the bristle was dragged, which turns to the slip direction
//! within a travel of about `2d`. This is the "braking" the paper's GroundForce applies
//! while `ElastoGap.contact` is true (MSL `Brake`: stuck/sliding with static and dynamic
//! coefficients), as a penalty force.
//!
//! ## Integration
//! `z` is the contact's own state: the multibody evaluates [`ContactPoint::force`] at each
//! stage of a substep (the point's position and velocity; `Δp_t` from where the substep
//! began, so a stuck point is an exact spring at every stage) and commits the end of the
//! substep with [`ContactPoint::step`], which keeps `z`. The cap is a projection, stable at
//! any step; out of contact the bristle relaxes (`z = 0`). The remaining stiffness, the
//! normal spring-damper and the stuck bristle (`N·σ0`, `N·σ1`), is what
//! [`Ground::max_step_s`] checks.

use ema_models::ParamError;
use nalgebra::Vector3;
use serde::Deserialize;

use crate::mount::OMEGA_DT;

/// Steepest ground the model accepts, deg: steeper is a wall, not a landing pad.
pub const MAX_SLOPE_DEG: f64 = 60.0;

/// `ground`: a flat ground plane, its normal spring-damper and its friction.
#[derive(Clone, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct GroundParams {
    /// A point of the ground plane, world axes (x up), m, each −1e6..=1e6 (as the vehicle's
    /// initial position). Default the origin: the ground at the launch site's height 0.
    #[serde(default)]
    #[garde(inner(range(min = -1e6, max = 1e6)))]
    pub point_m: [f64; 3],
    /// Normal of the plane pointing off the ground, world axes, each −1..=1 (normalised at
    /// build; not zero, and at most `MAX_SLOPE_DEG` = 60° from the vertical x). Default
    /// `[1, 0, 0]`: level ground.
    #[serde(default = "up")]
    #[garde(inner(range(min = -1.0, max = 1.0)))]
    pub normal: [f64; 3],
    /// Normal contact stiffness `k`, N/mⁿ (N/m for the linear spring), 1e2..=1e12. The
    /// physics step must resolve it (see [`Ground::max_step_s`]).
    #[garde(range(min = 1e2, max = 1e12))]
    pub stiffness_n_m: f64,
    /// Normal contact damping `c`, N·s/m, 0..=1e10 (clamped so the ground never pulls).
    #[garde(range(min = 0.0, max = 1e10))]
    pub damping_n_s_m: f64,
    /// Spring exponent `n` of the ElastoGap, `f_c = k·δⁿ`, 1..=3 (1: linear; 1.5: Hertz).
    /// MSL's ElastoGap asks n ≥ 1 (below, the stiffness at first touch is infinite).
    #[serde(default = "one")]
    #[garde(range(min = 1.0, max = 3.0))]
    pub exponent: f64,
    /// Static friction coefficient `μs`, 0..=2 (0: frictionless ground).
    #[garde(range(min = 0.0, max = 2.0))]
    pub friction_static: f64,
    /// Dynamic (sliding) friction coefficient `μd`, 0..=2, and at most `friction_static`.
    #[garde(range(min = 0.0, max = 2.0))]
    pub friction_dynamic: f64,
    /// Regularisation (Stribeck) velocity `v_s` of the friction law, m/s, 1e-5..=1: the
    /// coefficient falls from μs to μd over a few `v_s` of slip. Default 0.01.
    #[serde(default = "stribeck_velocity")]
    #[garde(range(min = 1e-5, max = 1.0))]
    pub stribeck_velocity_m_s: f64,
    /// Stick displacement `d`, m, 1e-6..=0.1: how far the point yields tangentially when
    /// static friction is fully loaded (the bristle stiffness is `σ0 = μs/d` per unit
    /// normal load). Default 1e-3. A point at rest under a load below `μs·N` moves less.
    #[serde(default = "stick_displacement")]
    #[garde(range(min = 1e-6, max = 0.1))]
    pub stick_displacement_m: f64,
    /// Bristle damping `σ1` per unit normal load, s/m, 0..=1e3 (while sticking). A point
    /// carrying its weight `m·g` is critically damped tangentially at `σ1 = 2·sqrt(σ0/g)`.
    /// Default 15 (critical for the default d and μs = 0.6 at 1 g).
    #[serde(default = "stick_damping")]
    #[garde(range(min = 0.0, max = 1e3))]
    pub stick_damping_s_m: f64,
}

fn up() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}
fn one() -> f64 {
    1.0
}
fn stribeck_velocity() -> f64 {
    0.01
}
fn stick_displacement() -> f64 {
    1e-3
}
fn stick_damping() -> f64 {
    15.0
}

/// `[[contact]]`: a point of a body that can touch the ground.
#[derive(Clone, Debug, Deserialize, PartialEq, garde::Validate)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ContactPointParams {
    /// Name used in telemetry and error keys, e.g. `leg1` or `nozzle_exit`; not empty.
    #[garde(skip)]
    pub name: String,
    /// Position on its body, the body's axes (the vehicle's structure axes: origin at the
    /// gimbal, x aft), m, each −100..=100.
    #[garde(inner(range(min = -100.0, max = 100.0)))]
    pub position_m: [f64; 3],
}

impl GroundParams {
    /// Range and consistency checks, keys `ground.<field>`.
    pub fn validate(&self) -> Result<(), ParamError> {
        ema_models::ranges(self).map_err(|e| e.within("ground"))?;
        let finite = |key: &str, v: &[f64; 3]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(ParamError::new(key, "must be finite"))
            }
        };
        finite("ground.point_m", &self.point_m)?;
        finite("ground.normal", &self.normal)?;
        let n = Vector3::from(self.normal);
        let norm = n.norm();
        if norm < 1e-6 {
            return Err(ParamError::new("ground.normal", "must not be zero (the plane's off-ground direction)"));
        }
        let slope_deg = (n[0] / norm).clamp(-1.0, 1.0).acos().to_degrees();
        if slope_deg > MAX_SLOPE_DEG {
            return Err(ParamError::new(
                "ground.normal",
                format!(
                    "must be within {MAX_SLOPE_DEG}° of the vertical (world +x), got a slope of {slope_deg:.1}° \
                     (steeper is a wall, not a landing pad)"
                ),
            ));
        }
        crate::params::positive("ground.stiffness_n_m", self.stiffness_n_m)?;
        crate::params::non_negative("ground.damping_n_s_m", self.damping_n_s_m)?;
        if !(self.exponent.is_finite() && self.exponent >= 1.0) {
            return Err(ParamError::new("ground.exponent", format!("must be at least 1, got {}", self.exponent)));
        }
        crate::params::non_negative("ground.friction_static", self.friction_static)?;
        crate::params::non_negative("ground.friction_dynamic", self.friction_dynamic)?;
        if self.friction_dynamic > self.friction_static {
            return Err(ParamError::new(
                "ground.friction_dynamic",
                format!(
                    "must not exceed ground.friction_static ({}), got {} (sliding never grips harder than sticking)",
                    self.friction_static, self.friction_dynamic
                ),
            ));
        }
        crate::params::positive("ground.stribeck_velocity_m_s", self.stribeck_velocity_m_s)?;
        crate::params::positive("ground.stick_displacement_m", self.stick_displacement_m)?;
        crate::params::non_negative("ground.stick_damping_s_m", self.stick_damping_s_m)?;
        Ok(())
    }
}

impl ContactPointParams {
    /// Range checks, keys `contact[index].<field>`.
    pub fn validate(&self, index: usize) -> Result<(), ParamError> {
        let key = format!("contact[{index}]");
        ema_models::ranges(self).map_err(|e| e.within(&key))?;
        if self.name.trim().is_empty() {
            return Err(ParamError::new(format!("{key}.name"), "must not be empty"));
        }
        if !self.position_m.iter().all(|x| x.is_finite()) {
            return Err(ParamError::new(format!("{key}.position_m"), "must be finite"));
        }
        Ok(())
    }
}

/// The ground, built once from validated parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ground {
    point: Vector3<f64>,
    normal: Vector3<f64>,
    stiffness: f64,
    damping: f64,
    exponent: f64,
    mu_static: f64,
    mu_dynamic: f64,
    stribeck_velocity: f64,
    /// σ0, 1/m (per unit normal load).
    bristle_stiffness: f64,
    /// σ1, s/m (per unit normal load).
    bristle_damping: f64,
}

/// The normal (ElastoGap) part of the contact at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NormalForce {
    /// Penetration `δ`, m (0 out of contact).
    pub penetration_m: f64,
    /// Spring part `k·δⁿ`, N (≥ 0).
    pub spring_n: f64,
    /// Damper part, clamped to ±spring, N (positive while pressing in).
    pub damping_n: f64,
}

impl NormalForce {
    /// Normal load `spring + damping`, N, never negative.
    #[inline]
    pub fn load_n(&self) -> f64 {
        self.spring_n + self.damping_n
    }
}

impl Ground {
    /// Build from the parameters (checked here: the errors name `ground.<field>`).
    pub fn new(p: &GroundParams) -> Result<Self, ParamError> {
        p.validate()?;
        let bristle_stiffness = if p.friction_static > 0.0 { p.friction_static / p.stick_displacement_m } else { 0.0 };
        Ok(Ground {
            point: Vector3::from(p.point_m),
            normal: Vector3::from(p.normal).normalize(),
            stiffness: p.stiffness_n_m,
            damping: p.damping_n_s_m,
            exponent: p.exponent,
            mu_static: p.friction_static,
            mu_dynamic: p.friction_dynamic,
            stribeck_velocity: p.stribeck_velocity_m_s,
            bristle_stiffness,
            bristle_damping: p.stick_damping_s_m,
        })
    }

    /// Unit normal, off the ground, world axes.
    #[inline]
    pub fn normal(&self) -> Vector3<f64> {
        self.normal
    }

    /// Signed height of a point above the plane along its normal, m (negative: inside).
    #[inline]
    pub fn height_m(&self, p_w: &Vector3<f64>) -> f64 {
        (p_w - self.point).dot(&self.normal)
    }

    /// The ElastoGap at penetration `δ` (m) and penetration rate `δ̇` (m/s).
    #[inline]
    pub fn normal_force(&self, penetration_m: f64, penetration_rate_m_s: f64) -> NormalForce {
        if penetration_m.is_nan() || penetration_m <= 0.0 {
            return NormalForce::default();
        }
        let spring =
            self.stiffness * if self.exponent == 1.0 { penetration_m } else { penetration_m.powf(self.exponent) };
        let damping = (self.damping * penetration_rate_m_s).clamp(-spring, spring);
        NormalForce { penetration_m, spring_n: spring, damping_n: damping }
    }

    /// The Stribeck friction coefficient `μ(s) = μd + (μs − μd)·exp(−(s/v_s)²)` at slip
    /// speed `s`, m/s.
    #[inline]
    pub fn friction_coefficient(&self, slip_m_s: f64) -> f64 {
        let r = slip_m_s / self.stribeck_velocity;
        self.mu_dynamic + (self.mu_static - self.mu_dynamic) * (-r * r).exp()
    }

    /// Largest physics step that resolves this ground's contact under a body of effective
    /// mass `effective_mass_kg` at the point (for a point of a rigid body,
    /// `1/(1/m + (r×n̂)ᵀ·I⁻¹·(r×n̂))`; the body's mass is a safe upper bound only for a point
    /// under the CoM) carrying up to `peak_load_n` (the largest normal load expected, e.g.
    /// the impact's), s, with what sets it. Each mode `m·ẍ + c·ẋ + k·x = 0` (the normal
    /// spring-damper linearised at the peak load; the stuck bristle `k = σ0·N`, `c = σ1·N`)
    /// has its fastest rate `ω` (`ω_n` underdamped, the fast real root overdamped), and the
    /// step must keep `ω·dt ≤ 0.2` as the other stiff elements do. The bristle's relaxation
    /// is integrated exactly and sets no limit.
    pub fn max_step_s(&self, effective_mass_kg: f64, peak_load_n: f64) -> (f64, String) {
        let m = effective_mass_kg.max(f64::MIN_POSITIVE);
        let load = peak_load_n.max(0.0);
        let n = self.exponent;
        // k_lin = d(k·δⁿ)/dδ at the penetration carrying the load: n·k^(1/n)·N^((n−1)/n).
        let k_lin = if n == 1.0 {
            self.stiffness
        } else {
            n * self.stiffness.powf(1.0 / n) * load.max(1.0).powf((n - 1.0) / n)
        };
        let normal = fastest_rate(k_lin, self.damping, m);
        let mut worst = (
            OMEGA_DT / normal,
            format!(
                "the ground contact's normal spring-damper ({normal:.0} rad/s: k = {k_lin:.3e} N/m, c = {:.3e} N·s/m \
                 on {m:.3e} kg)",
                self.damping
            ),
        );
        if self.mu_static > 0.0 && load > 0.0 {
            let tangential = fastest_rate(self.bristle_stiffness * load, self.bristle_damping * load, m);
            if OMEGA_DT / tangential < worst.0 {
                worst = (
                    OMEGA_DT / tangential,
                    format!(
                        "the ground contact's stuck friction ({tangential:.0} rad/s: stick displacement {:.3e} m \
                         under {load:.3e} N on {m:.3e} kg)",
                        self.mu_static / self.bristle_stiffness
                    ),
                );
            }
        }
        worst
    }
}

/// Fastest rate of `m·ẍ + c·ẋ + k·x = 0`, rad/s: `ω_n` underdamped, `ζω_n + ω_n·sqrt(ζ² − 1)`
/// overdamped (and `c/m` with no spring).
fn fastest_rate(k: f64, c: f64, m: f64) -> f64 {
    let omega = (k / m).sqrt();
    let half = c / (2.0 * m);
    if half <= omega {
        omega
    } else {
        half + (half * half - omega * omega).sqrt()
    }
}

/// What the contact does at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactOutputs {
    /// Force the ground exerts on the body at the point, world axes, N.
    pub force_w_n: Vector3<f64>,
    /// In contact (penetration above zero: the ElastoGap's `contact` flag; the load may be
    /// zero while the point leaves faster than the spring recovers).
    pub contact: bool,
    /// Height of the point above the ground along its normal, m (negative: inside).
    pub height_m: f64,
    /// Penetration, m (0 out of contact).
    pub penetration_m: f64,
    /// Normal load, N, never negative.
    pub normal_load_n: f64,
    /// Spring part of the normal load, N (the stored energy is `k·δⁿ⁺¹/(n+1)`).
    pub spring_n: f64,
    /// Damper part of the normal load, N (its power `damping_n·δ̇` is dissipated).
    pub damping_n: f64,
    /// Friction part of the force (in the ground plane), world axes, N.
    pub friction_w_n: Vector3<f64>,
    /// Slip velocity: the point's velocity in the ground plane, world axes, m/s.
    pub slip_w_m_s: Vector3<f64>,
    /// Sliding: the friction at its limit, the bristle yielding (else stuck or no contact).
    pub sliding: bool,
}

/// A contact point and its friction state.
#[derive(Clone, Debug)]
pub struct ContactPoint {
    name: String,
    position_body_m: Vector3<f64>,
    ground: Ground,
    /// Bristle deflection at the start of the substep, world axes (in the plane), m.
    bristle_m: Vector3<f64>,
    /// The point's position at the start of the substep (None before the first step).
    start_w_m: Option<Vector3<f64>>,
    /// Sliding at the start of the substep (else stuck, or out of contact).
    sliding: bool,
}

impl ContactPoint {
    /// A contact point on `ground` (`index`: its place in the config, for error keys).
    pub fn new(ground: &Ground, params: &ContactPointParams, index: usize) -> Result<Self, ParamError> {
        params.validate(index)?;
        Ok(ContactPoint {
            name: params.name.clone(),
            position_body_m: Vector3::from(params.position_m),
            ground: *ground,
            bristle_m: Vector3::zeros(),
            start_w_m: None,
            sliding: false,
        })
    }

    /// Its name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Position on its body, body axes, m.
    pub fn position_body_m(&self) -> Vector3<f64> {
        self.position_body_m
    }

    /// The ground it touches.
    pub fn ground(&self) -> &Ground {
        &self.ground
    }

    /// Bristle deflection (the friction state), world axes, m.
    pub fn bristle_m(&self) -> Vector3<f64> {
        self.bristle_m
    }

    /// Start afresh at `p_w` (scenario setup): the bristle relaxed.
    pub fn reset(&mut self, p_w: Vector3<f64>) {
        self.bristle_m = Vector3::zeros();
        self.start_w_m = Some(p_w);
        self.sliding = false;
    }

    /// Sliding (the bristle at its cap at the end of the last substep), else stuck.
    pub fn sliding(&self) -> bool {
        self.sliding
    }

    /// Whether the point at `p_w` is in contact (below the ground; the same test as
    /// [`Self::force`]'s, so a point that fails it gets no force).
    #[inline]
    pub fn touches(&self, p_w: &Vector3<f64>) -> bool {
        self.ground.height_m(p_w) < 0.0
    }

    /// The contact with the point at `p_w` moving at `v_w` (world axes), at any stage of the
    /// current substep of the multibody's integrator. The state is not changed.
    #[inline]
    pub fn force(&self, p_w: Vector3<f64>, v_w: Vector3<f64>) -> ContactOutputs {
        self.evaluate(p_w, v_w).0
    }

    /// End of a substep, the point now at `p_w` moving at `v_w`: the friction state is
    /// advanced and the next substep starts here. Returns the contact at the end.
    pub fn step(&mut self, p_w: Vector3<f64>, v_w: Vector3<f64>) -> ContactOutputs {
        let (out, bristle) = self.evaluate(p_w, v_w);
        // Out of contact the bristles unload; a non-finite input must not poison the state.
        let keep = out.contact && bristle.iter().all(|x| x.is_finite());
        self.bristle_m = if keep { bristle } else { Vector3::zeros() };
        self.sliding = keep && out.sliding;
        if p_w.iter().all(|x| x.is_finite()) {
            self.start_w_m = Some(p_w);
        }
        out
    }

    fn evaluate(&self, p_w: Vector3<f64>, v_w: Vector3<f64>) -> (ContactOutputs, Vector3<f64>) {
        let g = &self.ground;
        let n = g.normal;
        let height = g.height_m(&p_w);
        let v_n = v_w.dot(&n);
        let slip = v_w - n * v_n;
        let mut out = ContactOutputs { height_m: height, slip_w_m_s: slip, ..Default::default() };
        if height.is_nan() || height >= 0.0 {
            return (out, Vector3::zeros());
        }
        let normal = g.normal_force(-height, -v_n);
        let load = normal.load_n();
        out.contact = true;
        out.penetration_m = normal.penetration_m;
        out.spring_n = normal.spring_n;
        out.damping_n = normal.damping_n;
        out.normal_load_n = load;
        let mut bristle = Vector3::zeros();
        let mut friction = Vector3::zeros();
        if g.mu_static > 0.0 {
            let mu = if self.sliding { g.friction_coefficient(slip.norm()) } else { g.mu_static };
            let travel = match self.start_w_m {
                Some(start) => {
                    let d = p_w - start;
                    d - n * d.dot(&n)
                }
                None => Vector3::zeros(),
            };
            bristle = self.bristle_m + travel;
            let cap = mu / g.bristle_stiffness;
            let deflection = bristle.norm();
            if deflection > cap {
                out.sliding = true;
                bristle *= cap / deflection;
                friction = -bristle * (g.bristle_stiffness * load);
            } else {
                // The damper never lifts the force above the cap (a point on the cap moving
                // outward slides, it does not grip harder).
                friction = -(bristle * g.bristle_stiffness + slip * g.bristle_damping) * load;
                let limit = mu * load;
                let f = friction.norm();
                if f > limit {
                    friction *= limit / f;
                }
            }
        }
        out.friction_w_n = friction;
        out.force_w_n = n * load + friction;
        (out, bristle)
    }
}
