//! Motor level 3's cogging: the magnets' attraction to the stator teeth,
//! `τ = Σ T_k·sin(k·N_L·θ + φ_k)`, `N_L = lcm(slots, 2p)`, a conservative torque with
//! potential `Σ T_k/(k·N_L)·cos(k·N_L·θ + φ_k)` (it stores energy, it loses none).

use crate::params::MotorLossParams;

/// The cogging torque series.
#[derive(Clone, Copy, Debug)]
pub(super) struct Cogging {
    /// `N_L = lcm(slots, 2·pole_pairs)`.
    pub(super) order: f64,
    /// `N_L / p`: cogging periods per electrical period.
    per_electrical: u32,
    harmonics: [[f64; 2]; 8],
    /// `(sin φ_k, cos φ_k)` of each harmonic's phase.
    phase_sin_cos: [(f64, f64); 8],
    len: usize,
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

impl Cogging {
    /// From a validated record (at most 8 harmonics), for a machine of `pole_pairs`.
    pub(super) fn new(p: &MotorLossParams, pole_pairs: u32) -> Self {
        let mut harmonics = [[0.0; 2]; 8];
        for (slot, h) in harmonics.iter_mut().zip(&p.cogging) {
            *slot = *h;
        }
        let two_p = 2 * pole_pairs;
        Cogging {
            order: f64::from(p.slots / gcd(p.slots, two_p) * two_p),
            per_electrical: p.slots / gcd(p.slots, two_p) * 2,
            phase_sin_cos: harmonics.map(|h| h[1].sin_cos()),
            harmonics,
            len: p.cogging.len().min(8),
        }
    }

    /// `(sin, cos)` of `k·N_L·θ + φ_k` for each harmonic k, by the angle-addition recurrence
    /// from `(sin, cos)` of `N_L·θ` (the harmonics' own sines were a tenth of the motor's step).
    fn terms(&self, (s1, c1): (f64, f64)) -> impl Iterator<Item = (f64, f64, f64, f64)> + '_ {
        let (mut s, mut c) = (0.0, 1.0); // k = 0
        self.harmonics[..self.len].iter().zip(&self.phase_sin_cos).enumerate().map(move |(k, (h, &(sp, cp)))| {
            (s, c) = (s * c1 + c * s1, c * c1 - s * s1); // now k + 1
            let order = (k + 1) as f64 * self.order;
            (h[0], order, s * cp + c * sp, c * cp - s * sp)
        })
    }

    /// Cogging torque from `(sin, cos)` of `N_L·θ`, N·m.
    pub(super) fn torque_at(&self, base: (f64, f64)) -> f64 {
        self.terms(base).map(|(amplitude, _, sin, _)| amplitude * sin).sum()
    }

    /// `(sin, cos)` of `N_L·θ` from those of the electrical angle `p·θ`: `N_L = lcm(slots, 2p)`
    /// is a whole multiple of p, so a few angle additions replace a `sin_cos`.
    pub(super) fn base(&self, (se, ce): (f64, f64)) -> (f64, f64) {
        let (mut s, mut c) = (se, ce);
        for _ in 1..self.per_electrical {
            (s, c) = (s * ce + c * se, c * ce - s * se);
        }
        (s, c)
    }

    /// The potential at rotor angle `angle` (mechanical rad), J.
    pub(super) fn energy_j(&self, angle: f64) -> f64 {
        let base = (self.order * angle).sin_cos();
        self.terms(base).map(|(amplitude, order, _, cos)| amplitude / order * cos).sum()
    }
}
