//! The DC bus an actuator's inverter runs on (issue 16). Each actuator has its own: the DC
//! link of its controller board, fed by the vehicle's supply through the board's input.
//!
//! - Level 1 ([`IdealSource`], no `[actuator.dc_bus]`): a stiff source at
//!   `pde.dc_bus_voltage_v` that gives or takes any power.
//! - Level 2 ([`DcLink`], `[actuator.dc_bus]`): a supply of open-circuit voltage `V_s` (the
//!   drive's `pde.dc_bus_voltage_v`) behind its internal resistance `R_s`, optionally current
//!   limited, that never sinks current (a diode-fed or unidirectional supply); the DC-link
//!   capacitor `C`, whose voltage `V` is the state; the inverter's DC current from the power
//!   balance `I_dc = (P_ac + P_loss)/V`; a brake chopper switching its resistor `R_b` across
//!   the link above `V_on` and out again below `V_off`:
//!
//! ```text
//! C·dV/dt = i_s − I_dc − b·V/R_b,   i_s = clamp((V_s − V)/R_s, 0, I_max),   b ∈ {0, 1}
//! ```
//!
//! Regeneration (`P_ac < 0`, the load back-driving the motor) makes `I_dc` negative: with
//! the supply blocked it charges the capacitor, `½C(V² − V0²)` = the energy returned, until
//! the chopper burns it. Over a step the inverter's power is held (zero-order hold) and the
//! chopper's state is the one the comparator latched at the step's start; the linear ODE is
//! then solved exactly, piece by piece where the supply changes mode (conducting, blocked,
//! at its limit), and `I_dc` is the held power over the step's mean voltage (one refinement
//! of the first guess at the start voltage), so the energies each term reports add up to the
//! capacitor's.
//!
//! A shared supply (several boards on one bus) would add the coupling between actuators: one
//! actuator's regeneration charging the others' links, the supply's drop under their summed
//! current. It is not modelled: each board's link and its share of the supply are its own.

use crate::params::DcBusParams;

/// What the bus did over one step (means over the step, W and A; voltage at its end).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DcBusOutput {
    /// The link's voltage at the end of the step, V.
    pub voltage_v: f64,
    /// The inverter's DC current (positive drawing from the link), A.
    pub dc_current_a: f64,
    /// The power the inverter draws from the link (`I_dc`·mean voltage), W.
    pub inverter_power_w: f64,
    /// The supply's current into the link, A.
    pub supply_current_a: f64,
    /// The power the supply delivers into the link (after its internal resistance), W.
    pub supply_power_w: f64,
    /// The power lost inside the supply (its internal resistance, or the regulator while it
    /// limits the current), W.
    pub supply_loss_w: f64,
    /// The power the brake chopper's resistor burns, W.
    pub chopper_power_w: f64,
    /// Whether the chopper's resistor was switched in during the step.
    pub chopper_on: bool,
}

/// A DC bus: the inverter's power in, the link's voltage out.
pub trait DcBus {
    /// The link's voltage now, V: what the drive's modulator and voltage limit work with.
    fn voltage_v(&self) -> f64;
    /// One step of length `dt` (s) with the inverter drawing `inverter_power_w` (W; AC power
    /// plus its losses, negative when regenerating) held over it.
    fn step(&mut self, inverter_power_w: f64, dt: f64) -> DcBusOutput;
    /// Energy stored in the link, J.
    fn stored_energy_j(&self) -> f64 {
        0.0
    }
}

/// Level 1: an ideal source.
#[derive(Clone, Copy, Debug)]
pub struct IdealSource {
    voltage_v: f64,
}

impl IdealSource {
    /// A source at `voltage_v`.
    pub fn new(voltage_v: f64) -> Self {
        IdealSource { voltage_v }
    }
}

impl DcBus for IdealSource {
    fn voltage_v(&self) -> f64 {
        self.voltage_v
    }

    fn step(&mut self, inverter_power_w: f64, _dt: f64) -> DcBusOutput {
        let i = inverter_power_w / self.voltage_v;
        DcBusOutput {
            voltage_v: self.voltage_v,
            dc_current_a: i,
            inverter_power_w,
            supply_current_a: i,
            supply_power_w: inverter_power_w,
            ..DcBusOutput::default()
        }
    }
}

/// The bus chosen by the configuration.
#[derive(Clone, Copy, Debug)]
pub enum DcBusModel {
    /// Level 1: no `[actuator.dc_bus]`.
    Ideal(IdealSource),
    /// Level 2.
    Link(DcLink),
}

impl DcBusModel {
    /// The modelled link, if any.
    pub fn link_mut(&mut self) -> Option<&mut DcLink> {
        match self {
            DcBusModel::Link(l) => Some(l),
            DcBusModel::Ideal(_) => None,
        }
    }
}

impl DcBus for DcBusModel {
    fn voltage_v(&self) -> f64 {
        match self {
            DcBusModel::Ideal(b) => b.voltage_v(),
            DcBusModel::Link(b) => b.voltage_v(),
        }
    }
    fn step(&mut self, inverter_power_w: f64, dt: f64) -> DcBusOutput {
        match self {
            DcBusModel::Ideal(b) => b.step(inverter_power_w, dt),
            DcBusModel::Link(b) => b.step(inverter_power_w, dt),
        }
    }
    fn stored_energy_j(&self) -> f64 {
        match self {
            DcBusModel::Ideal(b) => b.stored_energy_j(),
            DcBusModel::Link(b) => b.stored_energy_j(),
        }
    }
}

/// How the supply feeds the link over a piece of a step.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Supply {
    /// Through its resistance, `i_s = (V_s − V)/R_s`.
    Conducting,
    /// Blocked: the link is above the open-circuit voltage.
    Blocked,
    /// At its current limit.
    Limited,
}

/// The integrals of `V` and `V²` over a piece of length `h` of `C·dV/dt = a − g·V`, and `V`
/// at its end.
#[derive(Clone, Copy, Debug, Default)]
struct Piece {
    v_end: f64,
    int_v: f64,
    int_v2: f64,
}

fn solve(c: f64, a: f64, g: f64, v0: f64, h: f64) -> Piece {
    if g > 0.0 {
        let (tau, v_inf) = (c / g, a / g);
        let d = v0 - v_inf;
        let e1 = -tau * (-h / tau).exp_m1();
        let e2 = -0.5 * tau * (-2.0 * h / tau).exp_m1();
        Piece {
            v_end: v_inf + d * (-h / tau).exp(),
            int_v: v_inf * h + d * e1,
            int_v2: v_inf * v_inf * h + 2.0 * v_inf * d * e1 + d * d * e2,
        }
    } else {
        let s = a / c;
        Piece {
            v_end: v0 + s * h,
            int_v: v0 * h + 0.5 * s * h * h,
            int_v2: v0 * v0 * h + v0 * s * h * h + s * s * h * h * h / 3.0,
        }
    }
}

/// A step's pieces together: the integrals, and what the supply's source gave (`∫V_s·i_s`),
/// what reached the link (`∫V·i_s`) and the charge it carried (`∫i_s`).
#[derive(Clone, Copy, Debug)]
struct Ledger {
    piece: Piece,
    source_j: f64,
    delivered_j: f64,
    charge_c: f64,
}

/// When `C·dV/dt = a − g·V` from `v0` first reaches `target` within `h`, s.
fn crossing(c: f64, a: f64, g: f64, v0: f64, target: f64, h: f64) -> Option<f64> {
    let t = if g > 0.0 {
        let v_inf = a / g;
        let ratio = (target - v_inf) / (v0 - v_inf);
        if !(ratio > 0.0 && ratio < 1.0) {
            return None;
        }
        -(c / g) * ratio.ln()
    } else {
        let s = a / c;
        if s == 0.0 {
            return None;
        }
        (target - v0) / s
    };
    (t > 0.0 && t < h).then_some(t)
}

/// Level 2: supply resistance and limit, capacitor, brake chopper.
#[derive(Clone, Copy, Debug)]
pub struct DcLink {
    open_circuit_v: f64,
    resistance_ohm: f64,
    current_limit_a: f64,
    capacitance_f: f64,
    /// `(on, off, conductance)` of the chopper: `V_on`, `V_off`, `1/R_b`.
    chopper: Option<(f64, f64, f64)>,
    voltage_v: f64,
    chopper_on: bool,
    /// The supply's open-circuit voltage as a share of its configured value (a sag fault).
    supply_factor: f64,
    /// The chopper cannot switch its resistor in (an open-chopper fault).
    chopper_open: bool,
}

impl DcLink {
    /// A link charged to the supply's open-circuit voltage `open_circuit_v` (V), at rest.
    pub fn new(p: &DcBusParams, open_circuit_v: f64) -> Self {
        DcLink {
            open_circuit_v,
            resistance_ohm: p.supply_resistance_ohm,
            current_limit_a: p.supply_current_limit_a.unwrap_or(f64::INFINITY),
            capacitance_f: p.capacitance_f,
            chopper: p.chopper.map(|c| (c.on_voltage_v, c.off_voltage_v, 1.0 / c.resistance_ohm)),
            voltage_v: open_circuit_v,
            chopper_on: false,
            supply_factor: 1.0,
            chopper_open: false,
        }
    }

    /// The supply's open-circuit voltage as `factor` of its configured value (1: healthy,
    /// below: a sag, 0: lost).
    pub fn set_supply_factor(&mut self, factor: f64) {
        self.supply_factor = factor;
    }

    /// An open chopper: its resistor is never switched in.
    pub fn set_chopper_open(&mut self, open: bool) {
        self.chopper_open = open;
    }

    /// Set the link's voltage (a precharge, or a test's initial state), V.
    pub fn set_voltage_v(&mut self, voltage_v: f64) {
        self.voltage_v = voltage_v;
    }

    /// The supply's mode at `v` with the link moving at `C·dV/dt = rest − g_b·V` besides it
    /// (`rest` = −I_dc): at a boundary, the mode the motion goes into.
    fn mode_at(&self, vs: f64, v: f64, rest: f64, g_b: f64) -> Supply {
        let knee = vs - self.resistance_ohm * self.current_limit_a;
        if v < knee || (v == knee && self.current_limit_a + rest - g_b * v < 0.0) {
            Supply::Limited
        } else if v < vs || (v == vs && rest - g_b * v < 0.0) {
            Supply::Conducting
        } else {
            Supply::Blocked
        }
    }

    /// The link over `dt` with the inverter drawing `i_dc` (A) held, piece by piece.
    fn integrate(&self, vs: f64, i_dc: f64, g_b: f64, dt: f64) -> Ledger {
        let (c, r) = (self.capacitance_f, self.resistance_ohm);
        let mut total = Piece { v_end: self.voltage_v, ..Piece::default() };
        let (mut source_j, mut delivered_j, mut charge_c) = (0.0, 0.0, 0.0);
        let mut left = dt;
        for _ in 0..4 {
            if left <= 0.0 {
                break;
            }
            let v0 = total.v_end;
            let mode = self.mode_at(vs, v0, -i_dc, g_b);
            let (a, g) = match mode {
                Supply::Conducting => (vs / r - i_dc, 1.0 / r + g_b),
                Supply::Blocked => (-i_dc, g_b),
                Supply::Limited => (self.current_limit_a - i_dc, g_b),
            };
            // The boundary this mode ends at, in the direction the voltage moves.
            let knee = vs - r * self.current_limit_a;
            let boundary = match mode {
                Supply::Conducting if a - g * v0 > 0.0 => Some(vs),
                Supply::Conducting => knee.is_finite().then_some(knee),
                Supply::Blocked => Some(vs),
                Supply::Limited => Some(knee),
            };
            let h = boundary.and_then(|b| crossing(c, a, g, v0, b, left)).unwrap_or(left);
            let piece = solve(c, a, g, v0, h);
            match mode {
                Supply::Conducting => {
                    source_j += vs * (vs * h - piece.int_v) / r;
                    delivered_j += (vs * piece.int_v - piece.int_v2) / r;
                    charge_c += (vs * h - piece.int_v) / r;
                }
                Supply::Limited => {
                    source_j += vs * self.current_limit_a * h;
                    delivered_j += self.current_limit_a * piece.int_v;
                    charge_c += self.current_limit_a * h;
                }
                Supply::Blocked => {}
            }
            total.int_v += piece.int_v;
            total.int_v2 += piece.int_v2;
            // A piece that ends on its boundary ends exactly there.
            total.v_end = if h < left { boundary.unwrap_or(piece.v_end) } else { piece.v_end };
            left -= h;
        }
        Ledger { piece: total, source_j, delivered_j, charge_c }
    }
}

impl DcBus for DcLink {
    fn voltage_v(&self) -> f64 {
        self.voltage_v
    }

    fn step(&mut self, inverter_power_w: f64, dt: f64) -> DcBusOutput {
        let v0 = self.voltage_v;
        // The chopper's comparator, with hysteresis, on the voltage at the step's start.
        if let Some((on, off, _)) = self.chopper {
            self.chopper_on = !self.chopper_open && (v0 >= on || (self.chopper_on && v0 > off));
        }
        let g_b = match self.chopper {
            Some((_, _, g)) if self.chopper_on => g,
            _ => 0.0,
        };
        let vs = self.open_circuit_v * self.supply_factor;
        // The inverter cannot draw its power from a collapsed link: below 1% of the rated
        // voltage its current is that of 1% (the drive's voltage limit has long cut its power).
        let floor = 0.01 * self.open_circuit_v;
        let guess = inverter_power_w / v0.max(floor);
        let first = self.integrate(vs, guess, g_b, dt).piece;
        let i_dc = inverter_power_w / (first.int_v / dt).max(floor);
        let Ledger { piece, source_j, delivered_j, charge_c } = self.integrate(vs, i_dc, g_b, dt);
        self.voltage_v = piece.v_end.max(0.0);
        DcBusOutput {
            voltage_v: self.voltage_v,
            dc_current_a: i_dc,
            inverter_power_w: i_dc * piece.int_v / dt,
            supply_current_a: charge_c / dt,
            supply_power_w: delivered_j / dt,
            supply_loss_w: (source_j - delivered_j) / dt,
            chopper_power_w: g_b * piece.int_v2 / dt,
            chopper_on: g_b > 0.0,
        }
    }

    fn stored_energy_j(&self) -> f64 {
        0.5 * self.capacitance_f * self.voltage_v * self.voltage_v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ChopperParams;

    const VS: f64 = 270.0;
    const C: f64 = 1e-3;

    fn link(limit: Option<f64>, chopper: Option<ChopperParams>) -> DcLink {
        let p = DcBusParams { supply_resistance_ohm: 0.1, supply_current_limit_a: limit, capacitance_f: C, chopper };
        p.validate(VS).unwrap();
        DcLink::new(&p, VS)
    }

    const CHOPPER: ChopperParams = ChopperParams { on_voltage_v: 330.0, off_voltage_v: 320.0, resistance_ohm: 10.0 };

    /// Every step's energies add up: what the supply delivers is what the capacitor stores
    /// plus what the inverter and the chopper take, and the source's is that plus its loss.
    fn check_step_ledger(before_j: f64, after_j: f64, out: &DcBusOutput, dt: f64) {
        let residual = out.supply_power_w - out.inverter_power_w - out.chopper_power_w - (after_j - before_j) / dt;
        let scale = out.supply_power_w.abs() + out.inverter_power_w.abs() + out.chopper_power_w.abs() + 1.0;
        assert!(residual.abs() < 1e-7 * scale, "ledger off by {residual} W: {out:?}");
        assert!(out.supply_loss_w >= -1e-9 && out.supply_current_a >= 0.0, "{out:?}");
    }

    /// Regeneration into a blocked supply (the link starts at the open-circuit voltage) with
    /// no chopper: `d(½CV²)/dt = −P`, so `V(t) = √(V0² + 2|P|t/C)`.
    #[test]
    fn regeneration_charges_the_capacitor_as_its_closed_form() {
        let mut bus = link(None, None);
        let (p, dt) = (-500.0, 1e-5);
        for k in 1..=5_000 {
            let before = bus.stored_energy_j();
            let out = bus.step(p, dt);
            check_step_ledger(before, bus.stored_energy_j(), &out, dt);
            assert_eq!(out.supply_current_a, 0.0, "the supply sank current: {out:?}");
            let t = k as f64 * dt;
            let expected = (VS * VS + 2.0 * -p * t / C).sqrt();
            assert!(
                (out.voltage_v - expected).abs() < 1e-6 * (expected - VS),
                "t {t}: {} V vs {expected} V",
                out.voltage_v
            );
        }
        assert!(bus.voltage_v() > 350.0);
    }

    /// A constant-power load in steady state: `V = V_s − R_s·I` with `I = P/V`, the larger root
    /// of `V² − V_s·V + R_s·P = 0`.
    #[test]
    fn the_supply_sags_by_its_resistance_under_load() {
        let mut bus = link(None, None);
        let (p, dt) = (2000.0, 1e-5);
        let mut out = DcBusOutput::default();
        for _ in 0..1_000 {
            let before = bus.stored_energy_j();
            out = bus.step(p, dt);
            check_step_ledger(before, bus.stored_energy_j(), &out, dt);
        }
        let expected = 0.5 * (VS + (VS * VS - 4.0 * 0.1 * p).sqrt());
        assert!((out.voltage_v - expected).abs() < 1e-9 * VS, "{} V vs {expected} V", out.voltage_v);
        assert!((out.voltage_v - (VS - 0.1 * out.supply_current_a)).abs() < 1e-9 * VS, "{out:?}");
        assert!((out.dc_current_a - p / expected).abs() < 1e-9, "{out:?}");
        assert!((out.supply_loss_w - 0.1 * out.supply_current_a.powi(2)).abs() < 1e-6, "{out:?}");
    }

    /// A load beyond a 5 A supply: once the supply reaches its limit (at `V_s − R_s·I_max`) the
    /// capacitor makes up the rest, `C·V·dV/dt = I_max·V − P`, whose solution with
    /// `u = I_max·V − P` is `t = (C/I_max²)·((u − u0) + P·ln(u/u0))`.
    #[test]
    fn a_current_limited_supply_lets_the_link_discharge_as_its_closed_form() {
        let (limit, p, dt) = (5.0, 2000.0, 1e-6);
        let mut bus = link(Some(limit), None);
        let knee = VS - 0.1 * limit;
        let (mut t, mut at_knee) = (0.0, None);
        while bus.voltage_v() > 200.0 {
            let before = bus.stored_energy_j();
            let out = bus.step(p, dt);
            check_step_ledger(before, bus.stored_energy_j(), &out, dt);
            assert!(out.supply_current_a <= limit * (1.0 + 1e-12), "{out:?}");
            t += dt;
            if at_knee.is_none() && out.voltage_v <= knee {
                at_knee = Some(t);
            }
            assert!(t < 1.0, "never reached 200 V");
        }
        let u = |v: f64| limit * v - p;
        let expected = C / (limit * limit) * ((u(200.0) - u(knee)) + p * (u(200.0) / u(knee)).ln());
        let got = t - at_knee.unwrap();
        assert!((got - expected).abs() < 3.0 * dt, "{got} s vs {expected} s");
    }

    /// Charged above the chopper's threshold and unloaded, the link discharges into the
    /// resistor with `τ = R_b·C` until the comparator sees `V_off`: `t = τ·ln(V0/V_off)`; then
    /// the resistor is out and the voltage stays (the supply is blocked above its own).
    #[test]
    fn the_chopper_discharges_the_link_to_its_off_threshold() {
        let mut bus = link(None, Some(CHOPPER));
        bus.set_voltage_v(335.0);
        let dt = 1e-6;
        let mut off_at = None;
        let mut burnt = 0.0;
        for k in 1..=5_000 {
            let before = bus.stored_energy_j();
            let out = bus.step(0.0, dt);
            check_step_ledger(before, bus.stored_energy_j(), &out, dt);
            burnt += out.chopper_power_w * dt;
            if off_at.is_none() && !out.chopper_on {
                off_at = Some((k - 1) as f64 * dt);
            }
        }
        let expected = 10.0 * C * (335.0f64 / 320.0).ln();
        let off_at = off_at.expect("the chopper never switched off");
        assert!((off_at - expected).abs() <= 1.5 * dt, "off at {off_at} s vs {expected} s");
        let v = bus.voltage_v();
        assert!(v <= 320.0 && v > 320.0 - 0.1, "{v} V");
        assert!((burnt - 0.5 * C * (335.0f64.powi(2) - v * v)).abs() < 1e-9, "{burnt} J");
    }

    /// Under a steady regeneration of 3 kW the link charges as its closed form to `V_on`
    /// (`t = C·(V_on² − V_s²)/(2P)`), then the chopper holds it between its thresholds
    /// (within one step's swing), switching in and out; open, it lets the voltage climb on.
    #[test]
    fn the_chopper_holds_the_link_between_its_thresholds() {
        let (p, dt) = (-3000.0, 1e-6);
        let mut bus = link(None, Some(CHOPPER));
        let (mut first_on, mut switches, mut was_on) = (None, 0, false);
        for k in 0..40_000 {
            let before = bus.stored_energy_j();
            let out = bus.step(p, dt);
            check_step_ledger(before, bus.stored_energy_j(), &out, dt);
            if out.chopper_on && !was_on {
                switches += 1;
                first_on.get_or_insert(k as f64 * dt);
            }
            was_on = out.chopper_on;
            if first_on.is_some() {
                let swing = 0.05; // V in a step: |P|/(C·V)·dt ≈ 9 mV, the resistor's V/(R·C)·dt ≈ 33 mV
                assert!((320.0 - swing..=330.0 + swing).contains(&out.voltage_v), "step {k}: {out:?}");
            }
        }
        let expected = C * (330.0f64.powi(2) - VS * VS) / (2.0 * -p);
        let first_on = first_on.expect("the chopper never switched in");
        assert!((first_on - expected).abs() <= 2.0 * dt, "first on at {first_on} s vs {expected} s");
        assert!(switches >= 3, "{switches} switchings");
        bus.set_chopper_open(true);
        for _ in 0..10_000 {
            assert!(!bus.step(p, dt).chopper_on);
        }
        assert!(bus.voltage_v() > 340.0, "{} V", bus.voltage_v());
    }

    /// A sagging supply: the link settles at the sagged open-circuit voltage less the drop.
    #[test]
    fn a_supply_sag_lowers_the_link() {
        let mut bus = link(None, None);
        bus.set_supply_factor(0.5);
        let mut out = DcBusOutput::default();
        for _ in 0..200_000 {
            out = bus.step(100.0, 1e-5);
        }
        let vs = 0.5 * VS;
        let expected = 0.5 * (vs + (vs * vs - 4.0 * 0.1 * 100.0).sqrt());
        assert!((out.voltage_v - expected).abs() < 1e-6, "{} V vs {expected} V", out.voltage_v);
    }

    #[test]
    fn bad_records_are_refused_with_their_field() {
        let good = DcBusParams {
            supply_resistance_ohm: 0.1,
            supply_current_limit_a: None,
            capacitance_f: C,
            chopper: Some(CHOPPER),
        };
        assert!(good.validate(VS).is_ok());
        let cases = [
            (DcBusParams { capacitance_f: f64::NAN, ..good }, "capacitance_f"),
            (DcBusParams { supply_resistance_ohm: 0.0, ..good }, "supply_resistance_ohm"),
            (DcBusParams { supply_current_limit_a: Some(f64::INFINITY), ..good }, "supply_current_limit_a"),
            (
                DcBusParams { chopper: Some(ChopperParams { off_voltage_v: 335.0, ..CHOPPER }), ..good },
                "chopper.off_voltage_v",
            ),
            (
                DcBusParams { chopper: Some(ChopperParams { resistance_ohm: f64::NAN, ..CHOPPER }), ..good },
                "chopper.resistance_ohm",
            ),
        ];
        for (p, field) in cases {
            let msg = p.validate(VS).unwrap_err().to_string();
            assert!(msg.starts_with(field), "{field}: {msg}");
        }
        let msg = good.validate(325.0).unwrap_err().to_string();
        assert!(msg.contains("open-circuit"), "{msg}");
    }
}
