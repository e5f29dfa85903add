//! The landing phase on the vehicle multibody (paper §6–7, issue 14): the legs as bodies of
//! the tree on their hinges, the ground contact forces at the leg tips and at configured
//! points, the RCS, the commanded engine, and the latch's and the stowed stop's impacts. See
//! the [module documentation](super) for the equations.
//!
//! ## Legs in the tree
//! Leg l turns about its hinge axis `e` (fixed in S) at `A`; with `ρ = c − A` its CoM
//! offset, `I_c` its inertia about the CoM (both at λ), `Ω = ω + λ̇·e`, its row of Kane's
//! equations and its coupling column are
//!
//! ```text
//! J·λ̈ + b_Fᵀ·a_O + b_Mᵀ·ω̇ = T + (e×ρ)·m(g − β) − e·(I_c·λ̇(ω×e) + Ω×I_cΩ) + Σ (e×(p−A))·f
//! b_F = m·(e×ρ),  b_M = I_c·e + m·c×(e×ρ),  J = e·I_c·e + m·|e×ρ|²
//! β   = ω×(ω×A) + λ̇(ω×e)×ρ + Ω×(Ω×ρ)          (the CoM's velocity-product acceleration)
//! ```
//!
//! with `T` the release spring and the primary strut ([`crate::legs::Leg::drive`]: an
//! internal force pair along the strut, so it enters no base row) and `f` the external
//! forces on the leg at points `p` (the ground at the tip, the drag at the centre of
//! pressure). A held leg (stowed before its command, latched, or `rigid`) has no row: its
//! mass rides on the base. The latch and the stowed stop are plastic impacts: the leg is
//! locked and the other speeds are re-solved so that every remaining generalized momentum
//! (the system's linear and angular momentum among them) is what it was.

use nalgebra::{Matrix3, Vector3, Vector6};

use super::command::{CommandOutcome, LandingOutputs, LegTelemetry, VehicleCommand};
use super::dynamics::{Assembly, State};
use crate::contact::{ContactOutputs, ContactPoint, ContactPointParams, Ground};
use crate::engine::{Engine, EngineCommand, EngineOutputs};
use crate::legs::{LegAeroParams, LegAt, LegsAssembly, LegsLevel, LegsParams, MAX_LEGS};
use crate::rcs::Rcs;
use crate::vehicle::VehicleParams;
use ema_models::ParamError;

/// Running sums of the base rows while the landing parts add to them.
pub(super) struct Sums {
    pub(super) mass: f64,
    pub(super) first: Vector3<f64>,
    pub(super) inertia_o: Matrix3<f64>,
    pub(super) r_f: Vector3<f64>,
    pub(super) r_m: Vector3<f64>,
}

/// Which body a contact point is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum ContactBody {
    /// The vehicle's structure, at the point's configured position.
    Base,
    /// The tip of leg l.
    LegTip(usize),
}

/// A contact point and its body.
#[derive(Clone, Debug)]
pub(super) struct Contact {
    pub(super) point: ContactPoint,
    pub(super) body: ContactBody,
}

impl Contact {
    /// Where the point is on the vehicle, S axes, m; `tip(l)` gives leg l's tip.
    #[inline]
    pub(super) fn position_s(&self, tip: impl FnOnce(usize) -> Vector3<f64>) -> Vector3<f64> {
        match self.body {
            ContactBody::Base => self.point.position_body_m(),
            ContactBody::LegTip(k) => tip(k),
        }
    }
}

/// The landing parts of a vehicle; inactive (and costless) when it has none.
#[derive(Clone, Debug)]
pub(super) struct Landing {
    pub(super) legs: Option<LegsAssembly>,
    level: LegsLevel,
    leg_aero: Option<LegAeroParams>,
    pub(super) ground: Option<Ground>,
    pub(super) contacts: Vec<Contact>,
    pub(super) contact_out: Vec<ContactOutputs>,
    pub(super) rcs: Option<Rcs>,
    pub(super) engine: Option<Engine>,
    pub(super) engine_command: EngineCommand,
    pub(super) engine_out: EngineOutputs,
    touchdown_time_s: Option<f64>,
    active: bool,
    /// Each held leg's pose over the substep (its λ does not move): computed once.
    held: [Option<LegAt>; MAX_LEGS],
    /// The held legs together, rigid on the base over the substep: mass, first moment and
    /// inertia about O (S axes).
    held_body: (f64, Vector3<f64>, Matrix3<f64>),
}

impl Landing {
    /// From the vehicle's parameters (the records already validated by `VehicleParams::validate`).
    pub(super) fn new(p: &VehicleParams) -> Result<Landing, ParamError> {
        let legs = p.legs.as_ref().map(LegsAssembly::new).transpose()?;
        let level = p.legs.as_ref().map_or(LegsLevel::Multibody, |l| l.level);
        let ground = p.ground.as_ref().map(Ground::new).transpose().map_err(|e| e.within("vehicle"))?;
        let mut contacts = Vec::new();
        if let Some(g) = &ground {
            if let Some(l) = &legs {
                for (i, leg) in l.legs().iter().enumerate() {
                    let params = ContactPointParams { name: format!("{} tip", leg.name()), position_m: [0.0; 3] };
                    contacts.push(Contact { point: ContactPoint::new(g, &params, i)?, body: ContactBody::LegTip(i) });
                }
            }
            for (i, c) in p.contact.iter().enumerate() {
                let point = ContactPoint::new(g, c, i).map_err(|e| e.within("vehicle"))?;
                contacts.push(Contact { point, body: ContactBody::Base });
            }
        }
        let contact_out = vec![ContactOutputs::default(); contacts.len()];
        let rcs = p.rcs.as_ref().map(Rcs::new).transpose()?;
        let engine = p.engine.clone().map(Engine::new).transpose()?;
        let engine_command = engine.as_ref().map_or(EngineCommand::default(), Engine::initial_command);
        let active = legs.is_some() || !contacts.is_empty() || rcs.is_some();
        let mut landing = Landing {
            legs,
            level,
            leg_aero: p.legs.as_ref().and_then(|l| l.aero.clone()),
            ground,
            contacts,
            contact_out,
            rcs,
            engine,
            engine_command,
            engine_out: EngineOutputs::default(),
            touchdown_time_s: None,
            active,
            held: [None; MAX_LEGS],
            held_body: (0.0, Vector3::zeros(), Matrix3::zeros()),
        };
        let deployed =
            p.legs.as_ref().is_some_and(|l: &LegsParams| l.initially_deployed || l.level == LegsLevel::Rigid);
        if let (Some(l), true) = (&mut landing.legs, deployed) {
            for leg in l.legs_mut() {
                leg.latch(None);
            }
        }
        Ok(landing)
    }

    /// Whether anything here acts on the multibody.
    #[inline]
    pub(super) fn is_active(&self) -> bool {
        self.active
    }

    /// Legs the vehicle has.
    #[inline]
    pub(super) fn leg_count(&self) -> usize {
        self.legs.as_ref().map_or(0, |l| l.legs().len())
    }

    /// The legs' part of a state at the start: λ, λ̇ and the gas.
    pub(super) fn initial_state(&self, st: &mut State) {
        if let Some(l) = &self.legs {
            for (k, leg) in l.legs().iter().enumerate() {
                st.leg_angle[k] = leg.lambda_rad();
                st.leg_rate[k] = 0.0;
                st.strut_gas[k] = leg.strut_gas_kg();
            }
            st.vessel_gas = l.vessel().gas_kg();
        }
    }

    /// A new command: the engine's (counted when clamped), the legs', the RCS's.
    pub(super) fn command(&mut self, cmd: &VehicleCommand) -> CommandOutcome {
        let mut outcome = CommandOutcome::default();
        if let Some(e) = &self.engine {
            let [min, max] = e.params().throttle_range;
            outcome.throttle_clamped =
                cmd.engine_on && !(cmd.throttle.is_finite() && (min..=max).contains(&cmd.throttle));
            self.engine_command = EngineCommand { on: cmd.engine_on, throttle: cmd.throttle };
        }
        if cmd.legs_deploy && self.level == LegsLevel::Multibody {
            if let Some(l) = &mut self.legs {
                for leg in l.legs_mut() {
                    leg.command();
                }
            }
        }
        if let Some(r) = &mut self.rcs {
            r.command(&cmd.rcs_on);
        }
        outcome
    }

    /// Before a substep's stages: the held legs' poses (λ fixed over the substep), and
    /// their sum as one rigid body on the base.
    pub(super) fn prepare(&mut self, st: &State) {
        self.held_body = (0.0, Vector3::zeros(), Matrix3::zeros());
        if let Some(l) = &self.legs {
            for (k, leg) in l.legs().iter().enumerate() {
                self.held[k] = (!leg.is_free()).then(|| leg.at(st.leg_angle[k], 0.0));
                if let Some(at) = &self.held[k] {
                    let (m, c) = (leg.mass_kg(), at.com_m);
                    self.held_body.0 += m;
                    self.held_body.1 += c * m;
                    self.held_body.2 += at.inertia_about_com_kg_m2 + super::point_inertia(m, &c);
                }
            }
        }
    }

    /// Adds the legs' bodies and rows, the contact and drag forces and the RCS to a state's
    /// equations (`g`: gravity in S).
    pub(super) fn assemble(&self, st: &State, g: &Vector3<f64>, sums: &mut Sums, asm: &mut Assembly) {
        let (v, w) = (st.velocity_s, st.rate_s);
        // Per leg, for the external forces below: hinge, axis, tip.
        let mut hinge = [Vector3::zeros(); MAX_LEGS];
        let mut axis = [Vector3::zeros(); MAX_LEGS];
        let mut tips = [Vector3::zeros(); MAX_LEGS];
        if let Some(l) = &self.legs {
            let pv = l.vessel().pressure_at(st.vessel_gas);
            let (ambient, rt) = (l.ambient_pa(), l.vessel().rt());
            for (k, leg) in l.legs().iter().enumerate() {
                let (lam, lamd) = (st.leg_angle[k], st.leg_rate[k]);
                // The scratch holds the last stage's rows: this leg's are set below or reset.
                (asm.leg_coupling[k], asm.leg_inertia[k], asm.leg_rhs[k]) = (Vector6::zeros(), 1.0, 0.0);
                asm.strut_flow[k] = 0.0;
                let held = self.held[k];
                let at = held.unwrap_or_else(|| leg.at(lam, lamd));
                let (m, p, e, c, ic) = (leg.mass_kg(), leg.hinge_s(), leg.axis(), at.com_m, at.inertia_about_com_kg_m2);
                hinge[k] = p;
                axis[k] = e;
                tips[k] = at.tip_m;
                let free = leg.is_free();
                asm.leg_free[k] = free;
                let drive = (leg.is_commanded() && self.level == LegsLevel::Multibody)
                    .then(|| leg.drive_with(&at.primary, lam, st.strut_gas[k], pv, ambient, rt));
                if let Some(d) = &drive {
                    asm.strut_flow[k] = d.flow_kg_s;
                }
                // A leg held since `prepare` is in `held_body` (and has no row).
                if held.is_none() {
                    let rho = c - p;
                    let big_w = w + e * lamd;
                    let w_e = w.cross(&e) * lamd;
                    let e_rho = e.cross(&rho);
                    let beta = w.cross(&w.cross(&p)) + w_e.cross(&rho) + big_w.cross(&big_w.cross(&rho));
                    let bias_rot = ic * w_e + big_w.cross(&(ic * big_w));
                    sums.mass += m;
                    sums.first += c * m;
                    sums.inertia_o += ic + super::point_inertia(m, &c);
                    sums.r_f += (g - beta) * m;
                    sums.r_m += c.cross(&((g - beta) * m)) - bias_rot;
                    if let (true, Some(d)) = (free, &drive) {
                        let b_m = ic * e + c.cross(&e_rho) * m;
                        asm.leg_coupling[k] =
                            Vector6::new(e_rho[0] * m, e_rho[1] * m, e_rho[2] * m, b_m[0], b_m[1], b_m[2]);
                        asm.leg_inertia[k] = e.dot(&(ic * e)) + m * e_rho.norm_squared();
                        asm.leg_rhs[k] = d.torque_n_m + e_rho.dot(&(g - beta)) * m - e.dot(&bias_rot);
                    }
                }
                if let Some(aero) = &self.leg_aero {
                    // Cross-flow drag at the centre of pressure, the air at rest in W.
                    let tip = at.tip_m;
                    let cp = p + (tip - p) * aero.center_of_pressure;
                    let wind = -(v + w.cross(&cp) + e.cross(&(cp - p)) * lamd);
                    let along = (tip - p) / leg.length_m();
                    let speed2 = wind.norm_squared();
                    let across = wind - along * wind.dot(&along);
                    let across2 = across.norm_squared();
                    if across2 > 1e-24 * speed2 {
                        // ½ρ|v|²S·c(φ) along the cross-flow: sin²φ = |across|²/|v|².
                        let q = 0.5 * aero.air_density_kg_m3 * aero.area_m2;
                        let f = if aero.table.is_empty() {
                            across * (q * aero.coefficient_90 * across2.sqrt())
                        } else {
                            let phi = (wind.dot(&along) / speed2.sqrt()).clamp(-1.0, 1.0).acos();
                            across * (q * speed2 * aero.coefficient(phi) / across2.sqrt())
                        };
                        Self::apply(sums, asm, &f, &cp, free.then_some((k, p, e)));
                    }
                }
            }
        }
        if self.held_body.0 > 0.0 {
            // The held legs as one body rigid on the base (λ̇ = 0): the terms of each leg
            // summed, m·c×(ω×(ω×c)) + ω×(I_c·ω) = ω×(I_O·ω) for each.
            let (m, first, inertia_o) = &self.held_body;
            sums.mass += m;
            sums.first += first;
            sums.inertia_o += inertia_o;
            sums.r_f += g * *m - w.cross(&w.cross(first));
            sums.r_m += first.cross(g) - w.cross(&(inertia_o * w));
        }
        for c in &self.contacts {
            let p_s = c.position_s(|k| tips[k]);
            let p_w = st.position_w + asm.r_ws * p_s;
            if !c.point.touches(&p_w) {
                continue; // the points in the air cost a transform only
            }
            let rel = match c.body {
                ContactBody::Base => Vector3::zeros(),
                ContactBody::LegTip(k) => axis[k].cross(&(tips[k] - hinge[k])) * st.leg_rate[k],
            };
            let v_s = v + w.cross(&p_s) + rel;
            let out = c.point.force(p_w, asm.r_ws * v_s);
            if out.contact {
                let f_s = asm.r_ws.transpose() * out.force_w_n;
                let leg = match c.body {
                    ContactBody::LegTip(k) if asm.leg_free[k] => Some((k, hinge[k], axis[k])),
                    _ => None,
                };
                Self::apply(sums, asm, &f_s, &p_s, leg);
            }
        }
        if let Some(r) = &self.rcs {
            let (f, m) = r.wrench_s();
            sums.r_f += f;
            sums.r_m += m;
        }
    }

    /// An external force `f` at `at` (S axes): on the base rows, and on the row of the free
    /// leg it acts on.
    #[inline]
    fn apply(
        sums: &mut Sums,
        asm: &mut Assembly,
        f: &Vector3<f64>,
        at: &Vector3<f64>,
        leg: Option<(usize, Vector3<f64>, Vector3<f64>)>,
    ) {
        sums.r_f += f;
        sums.r_m += at.cross(f);
        if let Some((k, hinge, axis)) = leg {
            asm.leg_rhs[k] += axis.cross(&(at - hinge)).dot(f);
        }
    }

    /// The legs whose stop or latch the state `st` has passed (λ < 0 or λ ≥ λ_latch) while
    /// free; a non-finite leg state is held where it was.
    pub(super) fn stops_passed(&self, st: &State) -> [bool; MAX_LEGS] {
        let mut hit = [false; MAX_LEGS];
        if let Some(l) = &self.legs {
            for (k, leg) in l.legs().iter().enumerate() {
                let lam = st.leg_angle[k];
                hit[k] = leg.is_free() && (lam >= leg.latch_rad() || lam < 0.0 || !lam.is_finite());
            }
        }
        hit
    }

    /// Apply the stops to a state: latched at λ_latch (the leg locked from now), or held at
    /// λ = 0 on the stowed stop (a non-finite λ where it was); the caller re-solves the speeds.
    pub(super) fn apply_stops(&mut self, st: &mut State, hit: &[bool; MAX_LEGS], t_s: f64) {
        let Some(l) = &mut self.legs else { return };
        for (k, leg) in l.legs_mut().iter_mut().enumerate().filter(|(k, _)| hit[*k]) {
            let lam = st.leg_angle[k];
            st.leg_angle[k] = if !lam.is_finite() {
                leg.lambda_rad()
            } else if lam >= leg.latch_rad() {
                leg.latch(Some(t_s));
                leg.latch_rad()
            } else {
                0.0
            };
            st.leg_rate[k] = 0.0;
        }
    }

    /// The end of a substep: the legs take the state, the contacts commit their friction
    /// state, the touchdown is noted.
    pub(super) fn commit(&mut self, st: &State, r_ws: &Matrix3<f64>, t_s: f64) {
        if let Some(l) = &mut self.legs {
            for (k, leg) in l.legs_mut().iter_mut().enumerate() {
                if leg.is_free() {
                    leg.set_state(st.leg_angle[k], st.leg_rate[k], st.strut_gas[k]);
                } else {
                    let lam = leg.lambda_rad();
                    leg.set_state(lam, 0.0, st.strut_gas[k]);
                }
            }
            l.vessel_mut().set_gas(st.vessel_gas);
        }
        let (v, w) = (st.velocity_s, st.rate_s);
        for (c, out) in self.contacts.iter_mut().zip(self.contact_out.iter_mut()) {
            // A leg held over the substep has its pose from `prepare`.
            let held = &self.held;
            let p_s = c.position_s(|k| held[k].map_or_else(|| tip_s(&self.legs, k, st.leg_angle[k]), |at| at.tip_m));
            let rel = match (c.body, &self.legs) {
                (ContactBody::LegTip(k), Some(l)) => {
                    let leg = &l.legs()[k];
                    leg.axis().cross(&(p_s - leg.hinge_s())) * st.leg_rate[k]
                }
                _ => Vector3::zeros(),
            };
            let v_s = v + w.cross(&p_s) + rel;
            *out = c.point.step(st.position_w + r_ws * p_s, r_ws * v_s);
            if out.contact && self.touchdown_time_s.is_none() {
                self.touchdown_time_s = Some(t_s);
            }
        }
    }

    /// The lowest contact point's height above the ground at a state, m (None without any).
    pub(super) fn clearance_at(&self, st: &State) -> Option<f64> {
        let g = self.ground.as_ref()?;
        let r_ws = st.rotation_ws();
        self.contacts
            .iter()
            .map(|c| {
                let p_s = c.position_s(|k| tip_s(&self.legs, k, st.leg_angle[k]));
                g.height_m(&(st.position_w + r_ws * p_s))
            })
            .reduce(f64::min)
    }

    /// The landing telemetry at a state.
    pub(super) fn outputs(&self, st: &State) -> LandingOutputs {
        let mut o = LandingOutputs {
            leg_count: self.leg_count(),
            has_ground: self.ground.is_some(),
            contacts_touching: self.contact_out.iter().filter(|c| c.contact).count(),
            touchdown: self.touchdown_time_s.is_some(),
            touchdown_time_s: self.touchdown_time_s.unwrap_or(0.0),
            engine_on: self.engine.is_none() || self.engine_command.on,
            throttle_target: self.engine_out.throttle_target,
            rcs_firing: self.rcs.as_ref().map_or([false; super::MAX_RCS], Rcs::firing),
            rcs_propellant_kg: self.rcs.as_ref().map_or(0.0, Rcs::propellant_kg),
            ..LandingOutputs::default()
        };
        if let Some(g) = &self.ground {
            o.height_above_ground_m = g.height_m(&st.position_w);
            o.clearance_m = self.clearance_at(st).unwrap_or(o.height_above_ground_m);
        }
        if let Some(l) = &self.legs {
            for (k, leg) in l.legs().iter().enumerate() {
                let contact =
                    self.contacts.iter().zip(&self.contact_out).find(|(c, _)| c.body == ContactBody::LegTip(k));
                o.legs[k] = LegTelemetry {
                    lambda_rad: leg.lambda_rad(),
                    lambda_rate_rad_s: leg.lambda_rate_rad_s(),
                    commanded: leg.is_commanded(),
                    latched: leg.is_latched(),
                    contact: contact.is_some_and(|(_, out)| out.contact),
                    tip_height_m: contact.map_or(0.0, |(_, out)| out.height_m),
                    load_n: contact.map_or(0.0, |(_, out)| out.normal_load_n),
                };
            }
        }
        o
    }
}

/// Leg k's tip at `lambda`, S axes, m (the origin without legs).
pub(super) fn tip_s(legs: &Option<LegsAssembly>, k: usize, lambda: f64) -> Vector3<f64> {
    legs.as_ref().map_or(Vector3::zeros(), |l| l.legs()[k].tip_at(lambda))
}
