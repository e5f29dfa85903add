//! Motor level 3's losses, each its own part with its own record and its own power, after
//! the Modelica Standard Library's `Machines.Losses` (the copper loss is the winding's
//! resistance, present from level 2):
//! - copper: `P = 1.5·R·|i|²` in the rotor frame (`2R·i²` for an open phase's series loop);
//! - friction (bearings, windage): `P = P_ref·(|ω|/ω_ref)^k`, a braking torque;
//! - core (iron): a conductance on the induced voltage `v_m = v − R·i`,
//!   `P = P_ref·(r_h·ω_ref/|ω_e| + 1 − r_h)·(|v_m|/V_ref)²` (hysteresis ∝ f, eddy currents
//!   ∝ f²), drawn as an extra current in phase with the terminal voltage;
//! - permanent magnet: `P = P_ref·(c + (1 − c)·(|i|/I_ref)²)·|ω|/ω_ref`, a braking torque.
//!
//! The braking torques are linear below 0.1% of their reference speeds, so they never
//! chatter at rest. Cogging, a conservative torque, is in [`super::cogging`].

use super::cogging::Cogging;
use crate::params::MotorLossParams;
use crate::ports::{MotorLosses, MotorOutput};

/// The winding resistance's copper loss.
#[derive(Clone, Copy, Debug)]
pub(super) struct CopperLoss {
    pub(super) resistance_ohm: f64,
}

impl CopperLoss {
    /// Loss for the mean dq currents of a step (amplitude-invariant: 1.5·R·|i|²), W.
    pub(super) fn dq_power_w(&self, id_a: f64, iq_a: f64) -> f64 {
        1.5 * self.resistance_ohm * (id_a * id_a + iq_a * iq_a)
    }

    /// Loss of the two healthy phases in series carrying `i`, W.
    pub(super) fn loop_power_w(&self, i_a: f64) -> f64 {
        2.0 * self.resistance_ohm * i_a * i_a
    }
}

/// A braking torque `(P_ref/ω_ref)·f(|ω|)·sign(ω)`, made linear in ω below 0.1% of ω_ref.
fn braking_torque(torque_at_ref: f64, ref_speed: f64, speed: f64, shape: impl Fn(f64) -> f64) -> f64 {
    let linear_below = 1e-3 * ref_speed;
    if speed.abs() >= linear_below {
        torque_at_ref * shape(speed.abs() / ref_speed) * speed.signum()
    } else {
        torque_at_ref * shape(1e-3) * speed / linear_below
    }
}

/// Bearing and windage friction.
#[derive(Clone, Copy, Debug)]
pub(super) struct FrictionLoss {
    torque_ref: f64,
    ref_speed: f64,
    exponent: f64,
}

impl FrictionLoss {
    /// The braking torque at rotor speed `speed`, N·m (its power is `torque·speed`).
    pub(super) fn torque(&self, speed: f64) -> f64 {
        let power = self.exponent - 1.0;
        // Whole exponents (the usual 1, 2, 3) by multiplication: powf is the dearest call here.
        let whole = power.fract() == 0.0 && power.abs() <= 8.0;
        let shape = |x: f64| if whole { x.powi(power as i32) } else { x.powf(power) };
        braking_torque(self.torque_ref, self.ref_speed, speed, shape)
    }
}

/// Core (iron) loss as a conductance on the induced voltage.
#[derive(Clone, Copy, Debug)]
pub(super) struct CoreLoss {
    g_ref: f64,
    ref_speed: f64,
    hysteresis_ratio: f64,
}

impl CoreLoss {
    /// Conductance at electrical speed `w_e` (hysteresis part ∝ 1/|ω_e|, limited at 1% of
    /// the reference speed), S per phase (dq, amplitude-invariant: `P = 1.5·G·|v_m|²`).
    pub(super) fn conductance(&self, w_e: f64) -> f64 {
        let w = w_e.abs().max(0.01 * self.ref_speed);
        let r = self.hysteresis_ratio;
        self.g_ref * (r * self.ref_speed / w + 1.0 - r)
    }
}

/// Permanent-magnet (eddy-current) loss.
#[derive(Clone, Copy, Debug)]
pub(super) struct MagnetLoss {
    torque_ref: f64,
    ref_speed: f64,
    ref_current: f64,
    constant_share: f64,
}

impl MagnetLoss {
    /// The braking torque for the current vector's squared magnitude `current_sq` (A²), N·m.
    pub(super) fn torque(&self, speed: f64, current_sq: f64) -> f64 {
        let c = self.constant_share;
        let share = c + (1.0 - c) * current_sq / (self.ref_current * self.ref_current);
        braking_torque(self.torque_ref * share, self.ref_speed, speed, |_| 1.0)
    }
}

/// Level 3's parts beyond the dq machine, evaluated once per step.
#[derive(Clone, Copy, Debug)]
pub(super) struct PmsmLosses {
    pub(super) friction: FrictionLoss,
    pub(super) core: CoreLoss,
    pub(super) magnet: MagnetLoss,
    pub(super) cogging: Cogging,
}

/// What level 3's parts add to one step.
#[derive(Clone, Copy, Debug)]
pub(super) struct LossStep {
    /// Friction's braking torque, N·m.
    friction_n_m: f64,
    /// The magnet loss's braking torque, N·m.
    magnet_n_m: f64,
    /// Cogging torque, N·m.
    cogging_n_m: f64,
    /// Friction loss, W.
    pub(super) friction_w: f64,
    /// Magnet loss, W.
    pub(super) magnet_w: f64,
    /// Braking torques' power together, `(τ_friction + τ_magnet)·ω`, W.
    pub(super) braking_w: f64,
}

impl PmsmLosses {
    /// From a validated record, for a machine of `pole_pairs`.
    pub(super) fn new(p: &MotorLossParams, pole_pairs: u32) -> Self {
        PmsmLosses {
            friction: FrictionLoss {
                torque_ref: p.friction_ref_power_w / p.friction_ref_speed_rad_s,
                ref_speed: p.friction_ref_speed_rad_s,
                exponent: p.friction_exponent,
            },
            core: CoreLoss {
                g_ref: p.core_ref_power_w / (1.5 * p.core_ref_voltage_v * p.core_ref_voltage_v),
                ref_speed: p.core_ref_speed_rad_s,
                hysteresis_ratio: p.core_hysteresis_ratio,
            },
            magnet: MagnetLoss {
                torque_ref: p.magnet_ref_power_w / p.magnet_ref_speed_rad_s,
                ref_speed: p.magnet_ref_speed_rad_s,
                ref_current: p.magnet_ref_current_a,
                constant_share: p.magnet_constant_share,
            },
            cogging: Cogging::new(p, pole_pairs),
        }
    }

    /// The mechanical parts' torques and powers at rotor speed `speed` with mean squared
    /// current `current_sq`, the cogging at the electrical angle whose `(sin, cos)` is given.
    pub(super) fn step(&self, speed: f64, current_sq: f64, electrical_sin_cos: (f64, f64)) -> LossStep {
        let friction = self.friction.torque(speed);
        let magnet = self.magnet.torque(speed, current_sq);
        let cogging = self.cogging.torque_at(self.cogging.base(electrical_sin_cos));
        LossStep {
            friction_n_m: friction,
            magnet_n_m: magnet,
            cogging_n_m: cogging,
            friction_w: friction * speed,
            magnet_w: magnet * speed,
            braking_w: (friction + magnet) * speed,
        }
    }
}

impl LossStep {
    /// Add these parts and the step's core loss `core_w` (W) to a windings-only output
    /// whose electromagnetic torque is `electromagnetic_n_m`.
    pub(super) fn add_to(&self, out: &mut MotorOutput, electromagnetic_n_m: f64, core_w: f64) {
        let copper_w = out.losses.copper_w;
        out.torque_n_m = electromagnetic_n_m - self.friction_n_m - self.magnet_n_m + self.cogging_n_m;
        out.electrical_power_w += core_w;
        out.losses = MotorLosses {
            copper_w,
            core_w,
            friction_w: self.friction_w,
            magnet_w: self.magnet_w,
            fault_w: 0.0,
            total_w: copper_w + (self.braking_w + core_w),
        };
    }
}

impl MotorOutput {
    /// A step of the windings alone (level 2): torque, terminal power and copper loss; the
    /// phase currents are filled in after.
    pub(super) fn of_windings(torque_n_m: f64, electrical_power_w: f64, copper_w: f64) -> Self {
        MotorOutput {
            torque_n_m,
            electrical_power_w,
            losses: MotorLosses { copper_w, total_w: copper_w, ..MotorLosses::default() },
            phase_currents_a: [0.0; 3],
        }
    }
}
