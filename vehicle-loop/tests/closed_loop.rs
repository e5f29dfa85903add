//! Closed-loop validation of the actuators through the whole stand model: the gimballed
//! nozzle moved by both EMAs, stepped at the configuration's physics step, against what the
//! controller design (paper §5.4) and the limits predict.
//!
//! - Small amplitude: each stroke loop's measured −3 dB and −90° frequencies against the
//!   designed closed loop `a2(Kp s + Ki)/((s² + 2ζωs + ω²)(s + p))` (`ema-models/src/controller.rs`).
//! - Large amplitude: a 10° pitch slew runs at the speed limit (less the P speed loop's droop
//!   under load), and its reversal decelerates at the torque limit over the total inertia.
//!
//! Strokes are measured, not angles: the designed transfer function is stroke over stroke
//! command, and each actuator closes its own loop on its own stroke; the angle would add the
//! kinematics (and mix both actuators) for nothing.

use std::f64::consts::{FRAC_1_SQRT_2, TAU};

use nalgebra::{Complex, Vector2, Vector3};
use vehicle_loop::gimbal::strokes_from_angles;
use vehicle_loop::mechanics::{stroke_inputs, Mechanics};
use vehicle_loop::stand::TestStand;

mod shipped;
use shipped::Shipped;

fn config(name: &str) -> Shipped {
    shipped::load(name)
}

fn physics_step_s(c: &Shipped) -> f64 {
    c.loop_.period_s / f64::from(c.loop_.substeps)
}

/// The designed stroke loop: `X/Xc = a2(Kp s + Ki) / (s³ + a2(1 + δ)s² + a2·Kp·s + a2·Ki)`.
/// δ = 0 is the design, whose denominator is `(s² + 2ζωs + ω²)(s + p)`; δ > 0 adds viscous
/// damping `c` at the nut, which the speed loop sees as `Kv + c/N²`, so `δ = c/(N²·Kv)`.
#[derive(Clone, Copy, Debug)]
struct DesignedLoop {
    a2: f64,
    kp: f64,
    ki: f64,
}

impl DesignedLoop {
    fn new(w: f64, zeta: f64, third_pole_ratio: f64) -> Self {
        let p = third_pole_ratio * w;
        let a2 = 2.0 * zeta * w + p;
        DesignedLoop { a2, kp: (w * w + 2.0 * zeta * w * p) / a2, ki: w * w * p / a2 }
    }

    fn of(c: &Shipped) -> Self {
        let p = &c.actuator[0].controller;
        for a in &c.actuator {
            assert_eq!(&a.controller, p, "both actuators are tuned alike in the shipped configs");
        }
        Self::new(p.natural_frequency_rad_s, p.damping_ratio, p.third_pole_ratio)
    }

    fn response(&self, w_rad_s: f64, extra_damping: f64) -> Complex<f64> {
        let s = Complex::new(0.0, w_rad_s);
        let numerator = (s * self.kp + self.ki) * self.a2;
        numerator
            / (s * s * s + s * s * (self.a2 * (1.0 + extra_damping)) + s * (self.a2 * self.kp) + self.a2 * self.ki)
    }

    /// The −90° crossing in closed form: with `N = b1·jΩ + b0` and
    /// `D = (a0 − a2Ω²) + j(a1Ω − Ω³)`, `Re(N·D̄) = b0a0 + (b1a1 − b0a2)Ω² − b1Ω⁴ = 0`.
    fn phase_crossing_closed_form_rad_s(&self) -> f64 {
        let (b1, b0) = (self.a2 * self.kp, self.a2 * self.ki);
        let (a2, a1, a0) = (self.a2, self.a2 * self.kp, self.a2 * self.ki);
        let (qa, qb, qc) = (-b1, b1 * a1 - b0 * a2, b0 * a0);
        ((-qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa)).sqrt()
    }
}

/// First frequency above `from` where `f` falls through zero: 0.5% scan steps, then bisection.
fn first_root(f: impl Fn(f64) -> f64, from: f64) -> f64 {
    assert!(f(from) > 0.0, "the scan must start above the crossing");
    let (mut lo, mut hi) = (from, from * 1.005);
    while f(hi) > 0.0 {
        (lo, hi) = (hi, hi * 1.005);
        assert!(hi < 1e4 * from, "no crossing");
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// −3 dB frequency of a low-pass response (unit gain at DC), rad/s.
fn bandwidth_rad_s(h: impl Fn(f64) -> Complex<f64>, from: f64) -> f64 {
    first_root(|w| h(w).norm() - FRAC_1_SQRT_2, from)
}

/// −90° frequency: where the real part first vanishes, with the response below the real axis.
fn phase_crossing_rad_s(h: impl Fn(f64) -> Complex<f64>, from: f64) -> f64 {
    let w = first_root(|w| h(w).re, from);
    assert!(h(w).im < 0.0, "a +90° crossing, not −90°");
    w
}

#[test]
fn the_crossing_finders_match_closed_forms() {
    // Second order ω²/(s² + 2ζωs + ω²): −3 dB at ω·√(1 − 2ζ² + √(4ζ⁴ − 4ζ² + 2)), −90° at ω.
    let (w, z) = (30.0f64, 0.7f64);
    let second_order = |x: f64| {
        let s = Complex::new(0.0, x);
        Complex::new(w * w, 0.0) / (s * s + s * (2.0 * z * w) + w * w)
    };
    let closed = w * (1.0 - 2.0 * z * z + (4.0 * z.powi(4) - 4.0 * z * z + 2.0).sqrt()).sqrt();
    assert!((bandwidth_rad_s(second_order, 1e-3 * w) / closed - 1.0).abs() < 1e-9);
    assert!((phase_crossing_rad_s(second_order, 1e-3 * w) / w - 1.0).abs() < 1e-9);
    // The designed third order at ζ = 0.7, p = ω has a +3.2 dB peak at 0.72ω and falls through
    // −3 dB at ≈1.69ω; its −90° crossing, from the quadratic in Ω², is 1.2854ω.
    let d = DesignedLoop::new(1.0, 0.7, 1.0);
    let bw = bandwidth_rad_s(|x| d.response(x, 0.0), 1e-3);
    assert!((bw - 1.69).abs() < 0.005, "{bw}");
    assert!((d.response(bw, 0.0).norm() - FRAC_1_SQRT_2).abs() < 1e-12);
    let closed = d.phase_crossing_closed_form_rad_s();
    // Ω² = (3.36 + √(3.36² + 4·2.4))/(2·2.4) for these values (b0a0 = 1, b1a1 − b0a2 = 3.36, b1 = 2.4).
    assert!((closed - ((3.36 + (3.36f64 * 3.36 + 9.6).sqrt()) / 4.8).sqrt()).abs() < 1e-12, "{closed}");
    assert!((phase_crossing_rad_s(|x| d.response(x, 0.0), 1e-3) / closed - 1.0).abs() < 1e-9);
}

/// Seconds the closed loop gets to forget its start: the slowest designed pole is −ζω
/// (21 rad/s here), e^{−21·0.4} ≈ 2e-4.
const SETTLE_S: f64 = 0.4;
/// At least this long of whole periods is correlated (2.5 periods at the lowest frequency).
const WINDOW_S: f64 = 0.4;

/// Frequencies around the design's crossings: 13 points from 0.8ω to 2.4ω, 9.6% apart.
fn frequency_grid(c: &Shipped) -> Vec<f64> {
    let w = c.actuator[0].controller.natural_frequency_rad_s;
    (0..13).map(|k| 0.8 * w * 3f64.powf(f64::from(k) / 12.0)).collect()
}

/// Each actuator's stroke over its stroke command at each frequency, both axes driven by
/// `amplitude_deg`·sin(Ωt) at once (their coupling is of second order: it lands at 2Ω, which
/// whole-period correlation rejects). Commands change every physics step; no limit may act.
fn sweep(c: &Shipped, amplitude_deg: f64, freqs: &[f64]) -> Vec<[Complex<f64>; 2]> {
    let dt = physics_step_s(c);
    let mut stand = TestStand::new(&c.stand, &c.actuators()).expect("valid stand");
    let amplitude = amplitude_deg.to_radians();
    freqs
        .iter()
        .map(|&w| {
            stand.reset();
            let period = TAU / w;
            let settle = (SETTLE_S / period).ceil() * period;
            let window = (WINDOW_S / period).ceil() * period;
            let first = (settle / dt).round() as usize;
            let end = ((settle + window) / dt).round() as usize;
            let zero = Complex::new(0.0, 0.0);
            let (mut command, mut stroke) = ([zero; 2], [zero; 2]);
            for i in 0..end {
                let t = i as f64 * dt;
                let cmd = strokes_from_angles(stand.geometry(), Vector2::repeat(amplitude * (w * t).sin()));
                stand.step(&stroke_inputs(cmd), dt);
                for k in 0..2 {
                    assert!(
                        !stand.ema_outputs(k).limited,
                        "{amplitude_deg} deg at {w} rad/s: EMA{} hit a limit",
                        k + 1
                    );
                }
                if i >= first {
                    // The command acts over the step from t, the stroke is the state at t + dt.
                    let measured = stand.strokes_m();
                    for k in 0..2 {
                        command[k] += Complex::from_polar(cmd[k], -w * t);
                        stroke[k] += Complex::from_polar(measured[k], -w * (t + dt));
                    }
                }
            }
            [stroke[0] / command[0], stroke[1] / command[1]]
        })
        .collect()
}

/// Where sampled values first fall through `level`, interpolated linearly in log-frequency.
fn interpolated_crossing(freqs: &[f64], values: &[f64], level: f64) -> Option<f64> {
    assert!(values[0] > level, "the grid starts below the level: {values:?}");
    (1..freqs.len()).find(|&i| values[i] <= level).map(|i| {
        let f = (values[i - 1] - level) / (values[i - 1] - values[i]);
        (freqs[i - 1].ln() + f * (freqs[i].ln() - freqs[i - 1].ln())).exp()
    })
}

/// Measured −3 dB and −90° frequencies of each actuator's stroke loop, rad/s.
fn measured_crossings(c: &Shipped, amplitude_deg: f64) -> [(f64, f64); 2] {
    let freqs = frequency_grid(c);
    let points = sweep(c, amplitude_deg, &freqs);
    [0, 1].map(|k| {
        let gain_db: Vec<f64> = points.iter().map(|p| 20.0 * p[k].norm().log10()).collect();
        let phase_deg: Vec<f64> = points.iter().map(|p| p[k].arg().to_degrees()).collect();
        let bw = interpolated_crossing(&freqs, &gain_db, 20.0 * FRAC_1_SQRT_2.log10());
        let ph = interpolated_crossing(&freqs, &phase_deg, -90.0);
        (
            bw.unwrap_or_else(|| panic!("EMA{}: no −3 dB crossing on the grid: {gain_db:?}", k + 1)),
            ph.unwrap_or_else(|| panic!("EMA{}: no −90° crossing on the grid: {phase_deg:?}", k + 1)),
        )
    })
}

fn assert_crossings_near(name: &str, measured: [(f64, f64); 2], bw: f64, ph: f64, tolerance: f64) {
    for (k, (m_bw, m_ph)) in measured.into_iter().enumerate() {
        println!(
            "{name} EMA{}: −3 dB {m_bw:.2} rad/s (predicted {bw:.2}, {:+.1}%), −90° {m_ph:.2} rad/s (predicted {ph:.2}, {:+.1}%)",
            k + 1,
            100.0 * (m_bw / bw - 1.0),
            100.0 * (m_ph / ph - 1.0)
        );
        assert!((m_bw / bw - 1.0).abs() < tolerance, "{name} EMA{}: −3 dB at {m_bw} rad/s, predicted {bw}", k + 1);
        assert!((m_ph / ph - 1.0).abs() < tolerance, "{name} EMA{}: −90° at {m_ph} rad/s, predicted {ph}", k + 1);
    }
}

/// The rigid, lossless level-1 chain is the plant the gains were designed for; what differs
/// is gravity's pendulum stiffness (m·g·l/r² ≈ 1.9 kN/m along the stroke, 0.5% of the load's
/// inertial stiffness m·Ω² at the bandwidth) and the 100 µs sampling (Ω·dt = 0.005), so 2%
/// (a fifth of the 10% asked of every chain) is ample; a stroke-loop gain 5% off already
/// fails it (a speed-loop gain 5% off moves the −90° crossing by 1.9%).
#[test]
fn the_level_1_chain_has_the_designed_bandwidth_and_phase_crossing() {
    let c = config("callisto.toml");
    let d = DesignedLoop::of(&c);
    let w = c.actuator[0].controller.natural_frequency_rad_s;
    let (bw, ph) = (bandwidth_rad_s(|x| d.response(x, 0.0), 1e-3 * w), d.phase_crossing_closed_form_rad_s());
    assert_crossings_near("level 1 at 0.2°", measured_crossings(&c, 0.2), bw, ph, 0.02);
}

/// The hi-fi chain's Coulomb friction at the nut acts on the loop, to first order, like a
/// viscous damper `4·F_C/(π·V)` that grows as the nut speed amplitude V shrinks (describing
/// function). At 1° (V ≈ 0.25 m/s near the bandwidth) that is 1 kN·s/m against the speed
/// loop's N²·Kv = 28 kN·s/m, and with the 500 N·s/m of viscous friction the bandwidth moves
/// by about 4%: inside the 10% asked. (At 0.2° it is five times larger: see the next test.)
#[test]
fn the_hifi_chain_has_the_designed_bandwidth_at_one_degree() {
    let c = config("callisto-hifi.toml");
    let d = DesignedLoop::of(&c);
    let w = c.actuator[0].controller.natural_frequency_rad_s;
    let (bw, ph) = (bandwidth_rad_s(|x| d.response(x, 0.0), 1e-3 * w), d.phase_crossing_closed_form_rad_s());
    assert_crossings_near("hi-fi at 1°", measured_crossings(&c, 1.0), bw, ph, 0.10);
}

/// At 0.2° the hi-fi chain's bandwidth falls well below the design's: the nut's Coulomb
/// friction, as a describing function, is a damper `4·F_C/(π·V)` that grows as the nut speed
/// amplitude V shrinks (5 kN·s/m at 0.2°, a fifth of the speed loop's N²·Kv). Predicted: the
/// designed loop with `δ = (b + 4·F_C/(π·V))/(N²·Kv)`, V = |H|·X·Ω solved at each frequency.
/// The design alone (δ = 0) is 18% off here, so this is no restatement of the test above.
/// 5% tolerance: the prediction leaves out the screw efficiencies (which act like a further
/// ~0.7 kN·s/m at the nut), the motor's losses, the Stribeck peak and the compliance's small
/// resonant lift; a fuller estimate with them lowers the crossings by 2–4%, about as far below
/// the measurement as this one is above it.
#[test]
fn the_hifi_chain_loses_bandwidth_at_small_amplitude_as_its_nut_friction_predicts() {
    let c = config("callisto-hifi.toml");
    assert_eq!(c.actuator[0].transmission, c.actuator[1].transmission, "EMA2 mirrors EMA1");
    let inertia = c.stand.nozzle.inertia_about_gimbal_kg_m2;
    assert_eq!(inertia[1], inertia[2], "yaw mirrors pitch");
    let (d, chain) = (DesignedLoop::of(&c), PitchChain::of(&c));
    let amplitude_deg = 0.2f64;
    let stroke_amplitude_m = chain.lever_m(0.0) * amplitude_deg.to_radians();
    let scale = chain.ratio * chain.ratio * chain.kv;
    let describing = |w: f64| {
        let mut v = stroke_amplitude_m * w;
        let mut h = d.response(w, 0.0);
        for _ in 0..200 {
            let damping = chain.viscous_n_s_per_m + 4.0 * chain.coulomb_n / (std::f64::consts::PI * v);
            h = d.response(w, damping / scale);
            v = 0.5 * v + 0.5 * h.norm() * stroke_amplitude_m * w;
        }
        h
    };
    let w = c.actuator[0].controller.natural_frequency_rad_s;
    let (bw, ph) = (bandwidth_rad_s(describing, 1e-2 * w), phase_crossing_rad_s(describing, 1e-2 * w));
    let design = bandwidth_rad_s(|x| d.response(x, 0.0), 1e-3 * w);
    println!(
        "hi-fi at 0.2°: describing-function prediction −3 dB {bw:.2} rad/s, −90° {ph:.2} rad/s (design {design:.2})"
    );
    assert_crossings_near("hi-fi at 0.2°", measured_crossings(&c, amplitude_deg), bw, ph, 0.05);
}

/// EMA1's lever arm about the pitch axis at `pitch_rad`: the stroke rate per pitch rate,
/// `u·(e_y × P)` with `P = Ry(pitch)·B` the nozzle attach point and `u` the unit vector from
/// the structure attach point A to it, m.
fn pitch_lever_arm_m(structure: [f64; 3], nozzle: [f64; 3], pitch_rad: f64) -> f64 {
    let (s, c) = pitch_rad.sin_cos();
    let p = Vector3::new(c * nozzle[0] + s * nozzle[2], nozzle[1], -s * nozzle[0] + c * nozzle[2]);
    let d = p - Vector3::from(structure);
    d.dot(&Vector3::new(p.z, 0.0, -p.x)) / d.norm()
}

/// EMA1 and the pitch axis it moves, from the configuration alone.
#[derive(Clone, Copy, Debug)]
struct PitchChain {
    /// Motor rad per m, 2π/lead.
    ratio: f64,
    rotor_kg_m2: f64,
    pitch_inertia_kg_m2: f64,
    structure: [f64; 3],
    nozzle: [f64; 3],
    screw_mass_kg: f64,
    coulomb_n: f64,
    viscous_n_s_per_m: f64,
    efficiency_direct: f64,
    efficiency_back: f64,
    /// Pendulum stiffness m·g·l of the nozzle, N·m (gravity along the engine axis).
    pendulum_n_m: f64,
    speed_limit_rad_s: f64,
    torque_limit_n_m: f64,
    /// Speed-loop gain as designed, `J(0)·a2`, N·m per rad/s.
    kv: f64,
    a2: f64,
}

impl PitchChain {
    fn of(c: &Shipped) -> Self {
        let a = &c.actuator[0];
        let t = &a.transmission;
        let ratio = TAU / t.lead_m();
        let screw = t.compliant_screw();
        let mut chain = PitchChain {
            ratio,
            rotor_kg_m2: a.motor.rotor_inertia_kg_m2(),
            pitch_inertia_kg_m2: c.stand.nozzle.inertia_about_gimbal_kg_m2[1],
            structure: a.structure_attach_m,
            nozzle: a.nozzle_attach_m,
            screw_mass_kg: screw.and_then(|s| s.viscous).map_or(0.0, |v| v.screw_mass_kg),
            coulomb_n: screw.and_then(|s| s.dry_friction).map_or(0.0, |f| f.coulomb_friction_n),
            viscous_n_s_per_m: screw.and_then(|s| s.viscous).map_or(0.0, |v| v.viscous_friction_n_s_per_m),
            efficiency_direct: screw.and_then(|s| s.efficiency).map_or(1.0, |e| e.efficiency_direct),
            efficiency_back: screw.and_then(|s| s.efficiency).map_or(1.0, |e| e.efficiency_back),
            pendulum_n_m: c.stand.nozzle.mass_kg * c.stand.gravity_m_s2[0] * c.stand.nozzle.com_offset_m,
            speed_limit_rad_s: a.controller.speed_limit_rad_s,
            torque_limit_n_m: a.controller.torque_limit_n_m,
            kv: 0.0,
            a2: DesignedLoop::of(c).a2,
        };
        chain.kv = chain.inertia_at_motor(0.0, 1.0) * chain.a2;
        chain
    }

    fn lever_m(&self, pitch_rad: f64) -> f64 {
        pitch_lever_arm_m(self.structure, self.nozzle, pitch_rad)
    }

    /// Load mass along the stroke at `pitch_rad`: nozzle inertia over the lever arm², plus the screw.
    fn load_mass_kg(&self, pitch_rad: f64) -> f64 {
        self.pitch_inertia_kg_m2 / self.lever_m(pitch_rad).powi(2) + self.screw_mass_kg
    }

    /// Inertia the motor accelerates: the rotor plus the load reflected through the screw, whose
    /// efficiency scales it (η_d while the motor drives, η_b while the load drives the motor), kg·m².
    fn inertia_at_motor(&self, pitch_rad: f64, efficiency: f64) -> f64 {
        self.rotor_kg_m2 + efficiency * self.load_mass_kg(pitch_rad) / (self.ratio * self.ratio)
    }

    /// Nut friction torque at stroke rate `v`, N·m (Coulomb and viscous, through the screw).
    fn nut_friction_n_m(&self, v_m_s: f64) -> f64 {
        (self.coulomb_n + self.viscous_n_s_per_m * v_m_s.abs()) / self.ratio
    }

    /// Gravity's restoring force along the stroke at `pitch_rad`, N.
    fn gravity_force_n(&self, pitch_rad: f64) -> f64 {
        self.pendulum_n_m * pitch_rad.sin() / self.lever_m(pitch_rad)
    }

    /// The force a constant stroke rate `v` needs because the lever arm changes with pitch:
    /// stroke acceleration `r·θ̈ + r'·θ̇²` = 0 asks `θ̈ = −r'·v²/r³`, i.e. `|I·r'|·v²/r⁴` along the stroke, N.
    fn lever_variation_force_n(&self, pitch_rad: f64, v_m_s: f64) -> f64 {
        let h = 1e-4;
        let slope = (self.lever_m(pitch_rad + h) - self.lever_m(pitch_rad - h)) / (2.0 * h);
        self.pitch_inertia_kg_m2 * slope.abs() * v_m_s * v_m_s / self.lever_m(pitch_rad).powi(4)
    }
}

/// Motor-level-3 losses at speed ω with a small current, as braking torques, N·m: friction
/// `P_ref(ω/ω_ref)^k/ω`; the core loss `P_ref(r_h·ω_ref/ω_e + 1 − r_h)(v/V_ref)²/ω` with the
/// induced voltage taken as the back-EMF ψ·p·ω; the magnet loss's current-free share
/// `c·P_ref/ω_ref`. Returns (friction, core + magnet).
fn motor_loss_torques_n_m(c: &Shipped, w: f64) -> (f64, f64) {
    let m = &c.actuator[0].motor;
    let Some(l) = m.losses() else { return (0.0, 0.0) };
    let friction = l.friction_ref_power_w * (w / l.friction_ref_speed_rad_s).powf(l.friction_exponent) / w;
    let w_e = f64::from(m.pole_pairs().unwrap_or(1)) * w;
    let v = m.flux_linkage_wb().unwrap_or(0.0) * w_e;
    let core_w = l.core_ref_power_w
        * (l.core_hysteresis_ratio * l.core_ref_speed_rad_s / w_e + 1.0 - l.core_hysteresis_ratio)
        * (v / l.core_ref_voltage_v).powi(2);
    let magnet = l.magnet_constant_share * l.magnet_ref_power_w / l.magnet_ref_speed_rad_s;
    (friction, core_w / w + magnet)
}

/// One sample of the slew.
#[derive(Clone, Copy, Debug)]
struct Sample {
    t_s: f64,
    pitch_rad: f64,
    speed_rad_s: f64,
    stroke_rate_m_s: f64,
    torque_demand_n_m: f64,
    /// Net torque on the rotor from the motor (electromagnetic, less its losses, plus cogging), N·m.
    motor_torque_n_m: f64,
    /// Force on the load along the stroke, N.
    force_n: f64,
    limited: bool,
}

/// Hold −5° pitch for 1 s, command +5° at t = 0, and once the pitch passes `reverse_at_deg`
/// command −5° again; record EMA1 until 25 ms after the reversal. Returns the samples from
/// t = 0 and the index of the first sample after the reversal.
fn slew_and_reverse(c: &Shipped, reverse_at_deg: f64) -> (Vec<Sample>, usize) {
    let dt = physics_step_s(c);
    let mut stand = TestStand::new(&c.stand, &c.actuators()).expect("valid stand");
    let at = |deg: f64| Vector2::new(deg.to_radians(), 0.0);
    for _ in 0..(1.0 / dt).round() as usize {
        stand.step(&stroke_inputs(strokes_from_angles(stand.geometry(), at(-5.0))), dt);
    }
    let mut samples = Vec::new();
    let mut reversal = None;
    for i in 0.. {
        if reversal.is_none() && stand.angles_rad()[0] > reverse_at_deg.to_radians() {
            reversal = Some(i);
        }
        let target = if reversal.is_some() { -5.0 } else { 5.0 };
        stand.step(&stroke_inputs(strokes_from_angles(stand.geometry(), at(target))), dt);
        let o = stand.ema_outputs(0);
        samples.push(Sample {
            t_s: (i + 1) as f64 * dt,
            pitch_rad: stand.angles_rad()[0],
            speed_rad_s: o.motor_speed_rad_s,
            stroke_rate_m_s: o.stroke_rate_m_s,
            torque_demand_n_m: o.torque_demand_n_m,
            motor_torque_n_m: o.motor_torque_n_m,
            force_n: o.force_n,
            limited: o.limited,
        });
        match reversal {
            Some(r) if i > r + (0.025 / dt) as usize => return (samples, r),
            None if i as f64 * dt > 1.0 => panic!("never reached {reverse_at_deg}°"),
            _ => {}
        }
    }
    unreachable!()
}

fn mean(samples: &[Sample], f: impl Fn(&Sample) -> f64) -> f64 {
    samples.iter().map(f).sum::<f64>() / samples.len() as f64
}

/// A −5° → +5° pitch command: the stroke error (78 mm) asks far more than the speed limit,
/// so the speed reference sits at ω_max until the error falls below ω_max/(N·Kp) = 21 mm.
///
/// Rate limit: the P speed loop holds `ω = ω_max − τ_load/Kv`. The load torque at full speed
/// is the nut friction `(F_C + b·v)/N` and the motor's own friction (both certain, so they set
/// the upper bound), plus the motor's core and magnet losses, gravity and the lever arm's change
/// with pitch through η_d (estimates, taken 20% high for the lower bound); the lower bound also
/// allows the exponential approach's remainder `ω_max·e^{−a2·t}`, t ≥ 6/a2 in the window.
/// The stroke rate is the rotor speed over N: exactly for the rigid screw, within 0.5% for the
/// compliant one (its deflection follows the slowly changing load force; the chain's ringing
/// averages out over the window).
///
/// Torque limit: from rest the step is *not* torque limited: the first demand is
/// `Kv·ω_max = J·a2·ω_max` = 14.0 N·m, under the 15 N·m limit. Reversing the command at full
/// speed asks `Kv·2ω_max` and holds the demand at the limit down to ω ≈ 55 rad/s. Then the
/// rotor and the load, reflected through η_b (the load drives the screw back), decelerate as
/// one inertia: `dω/dt = −(τ + nut friction + η_b·gravity)/(J_r + η_b·m/N²)`. The compliant
/// screw rings at ~700 rad/s on top of that, so its rotor speed is combined with the load's
/// (N·v) in the inertia-weighted mean speed, in which the spring force cancels; the window
/// ends before the ringing reverses the chain's force (then η_d would apply).
/// Two checks: with τ the torque the motor delivers (mean over the window), within 1% (the
/// inertia and friction are then all there is); with τ = τ_max, within 0.5% for the ideal
/// drive and 6% for the dq drive, which tracks the demand only so well at high speed: there,
/// where the DC-bus voltage limits it, the torque it delivers overshoots the demand by up to
/// ~27% for ~2 ms, then runs 2–5% short.
fn check_rate_and_torque_limits(name: &str, c: &Shipped) {
    let chain = PitchChain::of(c);
    let (samples, reversal) = slew_and_reverse(c, 1.8);
    let (w_max, n) = (chain.speed_limit_rad_s, chain.ratio);

    // --- Speed plateau.
    let t0 = 6.0 / chain.a2;
    let plateau: Vec<Sample> = samples[..reversal].iter().filter(|s| s.t_s >= t0).copied().collect();
    assert!(plateau.len() > 100, "{name}: plateau too short");
    assert!(plateau.iter().all(|s| s.limited), "{name}: the speed reference left the limit before the reversal");
    let speed = mean(&plateau, |s| s.speed_rad_s);
    let rate = mean(&plateau, |s| s.stroke_rate_m_s);
    let pitch = mean(&plateau, |s| s.pitch_rad);
    let max_pitch = plateau.iter().map(|s| s.pitch_rad.abs()).fold(0.0, f64::max);
    let peak = samples[..reversal].iter().map(|s| s.speed_rad_s).fold(f64::MIN, f64::max);
    let (motor_friction, core_magnet) = motor_loss_torques_n_m(c, speed);
    let certain = chain.nut_friction_n_m(rate) + motor_friction;
    let load_force = chain.gravity_force_n(max_pitch) + chain.lever_variation_force_n(pitch, rate);
    let estimated = core_magnet + load_force / (n * chain.efficiency_direct);
    let upper = w_max - certain / chain.kv + 0.002 * w_max;
    let lower = w_max - 1.2 * (certain + estimated) / chain.kv - w_max * (-chain.a2 * t0).exp();
    println!(
        "{name}: plateau speed {speed:.1} rad/s (peak {peak:.1}) in [{lower:.1}, {upper:.1}], limit {w_max}; \
         stroke rate {rate:.4} m/s, limit/N {:.4} m/s",
        w_max / n
    );
    assert!(peak <= w_max, "{name}: the rotor ran past the speed limit: {peak} rad/s");
    assert!(lower <= speed && speed <= upper, "{name}: plateau {speed} rad/s outside [{lower}, {upper}]");
    let rate_tolerance = if c.actuator[0].transmission.level() == 1 { 1e-9 } else { 5e-3 };
    assert!((rate * n / speed - 1.0).abs() < rate_tolerance, "{name}: stroke rate {rate} m/s vs speed {speed} rad/s");
    assert!(lower / n <= rate && rate <= upper / n, "{name}: stroke rate {rate} m/s outside the band");

    // --- Torque-limited deceleration after the reversal: from 1 ms on (the dq drive's lag)
    // while the demand stays at the limit and the load still drives the screw back (F < 0).
    let dt = physics_step_s(c);
    let start = reversal + (1e-3 / dt).round() as usize;
    let braking = |s: &Sample| s.torque_demand_n_m.abs() >= chain.torque_limit_n_m * (1.0 - 1e-12) && s.force_n < 0.0;
    let end = start + samples[start..].iter().take_while(|s| braking(s)).count() - 1;
    assert!(end > start + (3e-3 / dt) as usize, "{name}: torque limited for only {} steps", end - start);
    let window = &samples[start..=end];
    // The drive delivers the demand, not more: its current limit and field weakening keep the
    // current vector reachable and its voltage is turned out at the step's mid-angle (before
    // those, the hi-fi drive's voltage-limited current gave up to 25% more than the demand).
    let peak = samples[reversal..=end].iter().map(|s| -s.motor_torque_n_m).fold(0.0, f64::max);
    println!("{name}: peak braking torque {peak:.2} N·m against the {} N·m limit", chain.torque_limit_n_m);
    assert!(
        peak <= 1.1 * chain.torque_limit_n_m,
        "{name}: the motor gave {peak} N·m for a {} N·m demand",
        chain.torque_limit_n_m
    );
    let pitch = mean(window, |s| s.pitch_rad);
    let (rotor, load) = (chain.rotor_kg_m2, chain.inertia_at_motor(pitch, chain.efficiency_back) - chain.rotor_kg_m2);
    let mean_speed = |s: &Sample| (rotor * s.speed_rad_s + load * n * s.stroke_rate_m_s) / (rotor + load);
    let (first, last) = (&samples[start], &samples[end]);
    let measured = (mean_speed(last) - mean_speed(first)) / (last.t_s - first.t_s);
    let resisting = chain.nut_friction_n_m(mean(window, |s| s.stroke_rate_m_s))
        + chain.efficiency_back * chain.gravity_force_n(pitch) / n;
    let delivered = -mean(window, |s| s.motor_torque_n_m);
    let at_limit = -(chain.torque_limit_n_m + resisting) / (rotor + load);
    let with_delivered = -(delivered + resisting) / (rotor + load);
    println!(
        "{name}: torque-limited deceleration {measured:.0} rad/s² over {:.1} ms; τ_max/J predicts {at_limit:.0} \
         ({:+.2}%); the delivered {delivered:.2} N·m over J predicts {with_delivered:.0} ({:+.2}%)",
        1e3 * (last.t_s - first.t_s),
        100.0 * (measured / at_limit - 1.0),
        100.0 * (measured / with_delivered - 1.0)
    );
    assert!((measured / with_delivered - 1.0).abs() < 0.01, "{name}: {measured} rad/s² vs {with_delivered}");
    let tolerance = if c.actuator[0].pde.level() == 1 { 0.005 } else { 0.06 };
    assert!((measured / at_limit - 1.0).abs() < tolerance, "{name}: {measured} rad/s² vs {at_limit}");
}

#[test]
fn the_level_1_chain_is_rate_and_torque_limited_as_its_limits_predict() {
    check_rate_and_torque_limits("level 1", &config("callisto.toml"));
}

#[test]
fn the_hifi_chain_is_rate_and_torque_limited_as_its_limits_predict() {
    check_rate_and_torque_limits("hi-fi", &config("callisto-hifi.toml"));
}
