//! The inverter's conduction and switching losses (issue 16), for the voltage-fed drives
//! (PDE 3–4), averaged over a switching period. Each leg's output current `i` flows through
//! its upper IGBT while the leg is high (duty `d`) and the lower diode while it is low when
//! `i > 0`, and through the upper diode and the lower IGBT when `i < 0`:
//!
//! ```text
//! P_cond = d·(V_T·|i| + r_T·i²) + (1 − d)·(V_D·|i| + r_D·i²)      (i ≥ 0; the devices swap for i < 0)
//! P_sw   = f_sw·(E_on + E_off + E_rr)·(|i|/I_ref)·(V_dc/V_ref)
//! d      = ½ + v_k/V_dc                                               (v_k: the leg's phase voltage)
//! ```
//!
//! The energies scale linearly with current and voltage from the datasheet's reference
//! point (the usual first-order scaling). The losses do not feed back on the motor's
//! voltages: the drive's current loops take up the few volts the devices drop.

pub use crate::params::InverterParams;

/// The losses of one step, W.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InverterLosses {
    /// Conduction loss of the IGBTs.
    pub igbt_conduction_w: f64,
    /// Conduction loss of the diodes.
    pub diode_conduction_w: f64,
    /// Switching loss (IGBT turn-on and turn-off, diode recovery).
    pub switching_w: f64,
    /// Their sum.
    pub total_w: f64,
}

/// Losses of a two-level bridge from its phase currents and voltages.
#[derive(Clone, Copy, Debug)]
pub struct Inverter {
    p: InverterParams,
    dc_bus_v: f64,
}

impl Inverter {
    /// From validated figures and the DC bus the drive runs on.
    pub fn new(p: &InverterParams, dc_bus_v: f64) -> Self {
        Inverter { p: *p, dc_bus_v }
    }

    /// The DC bus the switching energies scale with from now on, V.
    pub fn set_dc_bus_voltage(&mut self, dc_bus_v: f64) {
        self.dc_bus_v = dc_bus_v;
    }

    /// The losses with phase currents `i` (A) and phase-to-neutral voltages `v` (V, the
    /// mean over the step).
    pub fn losses(&self, i: [f64; 3], v: [f64; 3]) -> InverterLosses {
        let p = &self.p;
        let mut out = InverterLosses::default();
        let sw_per_amp = p.switching_frequency_hz * (p.switching_energy_j + p.recovery_energy_j)
            / p.reference_current_a
            * (self.dc_bus_v / p.reference_voltage_v);
        for (&ik, &vk) in i.iter().zip(&v) {
            if !(ik.is_finite() && vk.is_finite()) {
                continue;
            }
            let d = (0.5 + vk / self.dc_bus_v).clamp(0.0, 1.0);
            let a = ik.abs();
            let igbt = p.igbt_threshold_v * a + p.igbt_resistance_ohm * a * a;
            let diode = p.diode_threshold_v * a + p.diode_resistance_ohm * a * a;
            // The share of the period the current is in an IGBT: d while it flows out of the
            // leg (upper IGBT), 1 − d while it flows in (lower IGBT).
            let in_igbt = if ik >= 0.0 { d } else { 1.0 - d };
            out.igbt_conduction_w += in_igbt * igbt;
            out.diode_conduction_w += (1.0 - in_igbt) * diode;
            out.switching_w += sw_per_amp * a;
        }
        out.total_w = out.igbt_conduction_w + out.diode_conduction_w + out.switching_w;
        out
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Figures of a 100 A / 600 V class IGBT module (test values).
    pub(crate) fn figures() -> InverterParams {
        InverterParams {
            igbt_threshold_v: 0.9,
            igbt_resistance_ohm: 0.012,
            diode_threshold_v: 0.8,
            diode_resistance_ohm: 0.009,
            switching_energy_j: 4.0e-3,
            recovery_energy_j: 1.2e-3,
            reference_voltage_v: 300.0,
            reference_current_a: 100.0,
            switching_frequency_hz: 20e3,
        }
    }

    /// Sinusoidal PWM with modulation index m and a current lagging by φ: the period mean of
    /// the loss model against the closed forms of the inverter literature (e.g. Semikron's
    /// application manual, §3.7): per IGBT `V_T·Î·(1/2π + m·cosφ/8) + r_T·Î²·(1/8 + m·cosφ/3π)`,
    /// per diode `V_D·Î·(1/2π − m·cosφ/8) + r_D·Î²·(1/8 − m·cosφ/3π)`, switching per leg
    /// `f_sw·(E_on + E_off + E_rr)·(Î/(π·I_ref))·(V_dc/V_ref)` summed over both devices' halves
    /// (`2/π` of Î per leg in total), six devices of each kind.
    #[test]
    fn the_period_mean_matches_the_sinusoidal_closed_forms() {
        let f = figures();
        let vdc = 270.0;
        let inverter = Inverter::new(&f, vdc);
        for (m, phi, peak) in [(0.9, 0.3, 60.0), (0.4, 1.2, 25.0), (0.95, -0.5, 80.0)] {
            let n = 200_000;
            let mut sum = InverterLosses::default();
            for k in 0..n {
                let wt = 2.0 * PI * (k as f64 + 0.5) / n as f64;
                let phase = |shift: f64| wt - shift;
                let shifts = [0.0, 2.0 * PI / 3.0, 4.0 * PI / 3.0];
                let v = shifts.map(|s| 0.5 * vdc * m * phase(s).cos());
                let i = shifts.map(|s| peak * (phase(s) - phi).cos());
                let l = inverter.losses(i, v);
                sum.igbt_conduction_w += l.igbt_conduction_w / n as f64;
                sum.diode_conduction_w += l.diode_conduction_w / n as f64;
                sum.switching_w += l.switching_w / n as f64;
            }
            let c = phi.cos();
            let igbt = f.igbt_threshold_v * peak * (1.0 / (2.0 * PI) + m * c / 8.0)
                + f.igbt_resistance_ohm * peak * peak * (1.0 / 8.0 + m * c / (3.0 * PI));
            let diode = f.diode_threshold_v * peak * (1.0 / (2.0 * PI) - m * c / 8.0)
                + f.diode_resistance_ohm * peak * peak * (1.0 / 8.0 - m * c / (3.0 * PI));
            let switching = 3.0
                * f.switching_frequency_hz
                * (f.switching_energy_j + f.recovery_energy_j)
                * (2.0 * peak / (PI * f.reference_current_a))
                * (vdc / f.reference_voltage_v);
            let case = format!("m {m}, φ {phi}, Î {peak} A: {sum:?}");
            assert!((sum.igbt_conduction_w / (6.0 * igbt) - 1.0).abs() < 1e-6, "IGBTs vs {}: {case}", 6.0 * igbt);
            assert!((sum.diode_conduction_w / (6.0 * diode) - 1.0).abs() < 1e-6, "diodes vs {}: {case}", 6.0 * diode);
            assert!((sum.switching_w / switching - 1.0).abs() < 1e-6, "switching vs {switching}: {case}");
        }
    }

    #[test]
    fn no_current_no_loss_and_bad_samples_are_skipped() {
        let inverter = Inverter::new(&figures(), 270.0);
        assert_eq!(inverter.losses([0.0; 3], [10.0, -5.0, -5.0]).total_w, 0.0);
        let l = inverter.losses([f64::NAN, 10.0, -10.0], [0.0; 3]);
        assert!(l.total_w.is_finite() && l.total_w > 0.0);
        let mut bad = figures();
        bad.igbt_threshold_v = f64::NAN;
        assert!(bad.validate().unwrap_err().to_string().contains("igbt_threshold_v"));
    }
}
