//! The actuator's thermal network (issue 16): a few lumped nodes (winding, stator/housing,
//! magnet, …), each with a heat capacity `C` and a thermal resistance `R` to the node it
//! sheds its heat to (or to the ambient), heated by the motor's losses by name. A tree rooted
//! at the ambient (a Cauer ladder is the chain case):
//!
//! ```text
//! C·θ̇ = P − G·θ        θ: each node's rise above the ambient, K;  P: the losses it takes, W
//! ```
//!
//! with `G` the conductance matrix of the resistances. The losses are held over a step, so
//! the step is integrated exactly: `θ(t + dt) = θ∞ + e^{A·dt}·(θ(t) − θ∞)`, `A = −C⁻¹·G`,
//! `θ∞ = G⁻¹·P` (the steady state of those losses). `e^{A·dt}` is formed once per step size
//! (scaling and squaring of its Taylor series); nothing is allocated per step. The winding
//! node's temperature sets the winding resistance, `R(T) = R_ref·(1 + α·(T − T_ref))`.

pub use crate::params::{HeatSource, ThermalNodeParams, ThermalParams};
use crate::ports::MotorLosses;

/// A loss's power in a step's losses (the motor's, the inverter's), W.
fn power_w(source: HeatSource, l: &MotorLosses, inverter_w: f64) -> f64 {
    match source {
        HeatSource::Copper => l.copper_w,
        HeatSource::Core => l.core_w,
        HeatSource::Friction => l.friction_w,
        HeatSource::Magnet => l.magnet_w,
        HeatSource::Inverter => inverter_w,
    }
}

/// Nodes a network holds at most.
pub const MAX_THERMAL_NODES: usize = 4;

type Mat = [[f64; MAX_THERMAL_NODES]; MAX_THERMAL_NODES];
type Vector = [f64; MAX_THERMAL_NODES];

/// The network's state and its constant matrices.
#[derive(Clone, Copy, Debug)]
pub struct ThermalNetwork {
    nodes: usize,
    ambient_c: f64,
    alpha_per_k: f64,
    reference_c: f64,
    winding: usize,
    /// The node each loss of [`HeatSource::ALL`] heats.
    heats: [Option<usize>; 5],
    capacitance: Vector,
    /// Resistance of each node to its parent (or the ambient), K/W, and the parent.
    resistance: Vector,
    parent: [Option<usize>; MAX_THERMAL_NODES],
    /// The factor on the resistances to the ambient (a cooling-loss fault), 1 when healthy.
    ambient_factor: f64,
    /// `G⁻¹`, K/W: the steady rise of a loss vector.
    steady: Mat,
    /// `A = −C⁻¹·G`, 1/s.
    system: Mat,
    /// `e^{A·dt}` for `transition_dt`.
    transition: Mat,
    transition_dt: f64,
    /// Each node's rise above the ambient, K.
    rise_k: Vector,
    /// The losses of the last step, by node, W.
    power_w: Vector,
}

impl ThermalNetwork {
    /// From validated parameters ([`ThermalParams::validate`]); every node at the ambient.
    pub fn new(p: &ThermalParams) -> Self {
        let n = p.node.len().min(MAX_THERMAL_NODES);
        let index = |name: &str| p.node.iter().position(|x| x.name == name);
        let mut capacitance = [1.0; MAX_THERMAL_NODES];
        let mut resistance = [1.0; MAX_THERMAL_NODES];
        let mut parent = [None; MAX_THERMAL_NODES];
        for (i, node) in p.node.iter().take(n).enumerate() {
            capacitance[i] = node.capacitance_j_per_k;
            resistance[i] = node.resistance_k_per_w;
            parent[i] = node.to.as_deref().and_then(index);
        }
        let heats = HeatSource::ALL.map(|s| p.node.iter().take(n).position(|x| x.heated_by.contains(&s)));
        let mut net = ThermalNetwork {
            nodes: n,
            ambient_c: p.ambient_temperature_c,
            alpha_per_k: p.resistance_temperature_coefficient_per_k,
            reference_c: p.resistance_reference_temperature_c,
            winding: index(&p.winding_node).unwrap_or(0),
            heats,
            capacitance,
            resistance,
            parent,
            ambient_factor: 1.0,
            steady: identity(),
            system: identity(),
            transition: identity(),
            transition_dt: 0.0,
            rise_k: [0.0; MAX_THERMAL_NODES],
            power_w: [0.0; MAX_THERMAL_NODES],
        };
        net.form_matrices();
        net
    }

    /// `G⁻¹` and `A = −C⁻¹·G` from the resistances (those to the ambient times
    /// `ambient_factor`); the next step forms its transition anew.
    fn form_matrices(&mut self) {
        let n = self.nodes;
        let mut g = [[0.0; MAX_THERMAL_NODES]; MAX_THERMAL_NODES];
        for i in 0..n {
            let c = 1.0 / self.resistance_to_parent(i);
            g[i][i] += c;
            if let Some(j) = self.parent[i] {
                g[j][j] += c;
                g[i][j] -= c;
                g[j][i] -= c;
            }
        }
        // Unused nodes: identity rows, no coupling (they stay at zero rise).
        for (i, row) in g.iter_mut().enumerate().skip(n) {
            row[i] = 1.0;
        }
        self.steady = inverse(&g, n);
        let mut system = [[0.0; MAX_THERMAL_NODES]; MAX_THERMAL_NODES];
        for i in 0..n {
            for j in 0..n {
                system[i][j] = -g[i][j] / self.capacitance[i];
            }
        }
        self.system = system;
        self.transition_dt = 0.0;
    }

    /// Node `i`'s resistance to its parent, or to the ambient times the cooling's factor, K/W.
    fn resistance_to_parent(&self, i: usize) -> f64 {
        match self.parent[i] {
            Some(_) => self.resistance[i],
            None => self.resistance[i] * self.ambient_factor,
        }
    }

    /// The resistances to the ambient multiplied by `factor` from now on (1: as configured;
    /// above: a cooling loss). A change forms the matrices anew (no allocation).
    pub fn set_ambient_resistance_factor(&mut self, factor: f64) {
        if factor != self.ambient_factor && factor.is_finite() && factor > 0.0 {
            self.ambient_factor = factor;
            self.form_matrices();
        }
    }

    /// The node of that name's index, if the network has it.
    pub fn node_index(p: &ThermalParams, name: &str) -> Option<usize> {
        p.node.iter().take(MAX_THERMAL_NODES).position(|x| x.name == name)
    }

    /// One step of `dt` with the motor's and the inverter's losses held over it.
    pub fn step(&mut self, losses: &MotorLosses, inverter_w: f64, dt: f64) {
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        let mut p = [0.0; MAX_THERMAL_NODES];
        for (source, node) in HeatSource::ALL.iter().zip(self.heats) {
            let w = power_w(*source, losses, inverter_w);
            if let (Some(i), true) = (node, w.is_finite()) {
                p[i] += w;
            }
        }
        if dt != self.transition_dt {
            // Once per step size (the bench's step is fixed): a few hundred flops, no allocation.
            self.transition = exp_scaled(&self.system, dt, self.nodes);
            self.transition_dt = dt;
        }
        let target = mul(&self.steady, &p, self.nodes);
        let mut delta = [0.0; MAX_THERMAL_NODES];
        for i in 0..self.nodes {
            delta[i] = self.rise_k[i] - target[i];
        }
        let delta = mul(&self.transition, &delta, self.nodes);
        for i in 0..self.nodes {
            self.rise_k[i] = target[i] + delta[i];
        }
        self.power_w = p;
    }

    /// Nodes in the network.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Each node's temperature, °C (the ambient's beyond the network's nodes).
    pub fn temperatures_c(&self) -> [f64; MAX_THERMAL_NODES] {
        self.rise_k.map(|r| self.ambient_c + r)
    }

    /// The winding's temperature, °C.
    pub fn winding_temperature_c(&self) -> f64 {
        self.ambient_c + self.rise_k[self.winding]
    }

    /// The winding resistance's factor over its reference value, `1 + α·(T − T_ref)`.
    pub fn resistance_factor(&self) -> f64 {
        (1.0 + self.alpha_per_k * (self.winding_temperature_c() - self.reference_c)).max(0.0)
    }

    /// Heat stored above the ambient, `Σ C·θ`, J.
    pub fn stored_heat_j(&self) -> f64 {
        (0..self.nodes).map(|i| self.capacitance[i] * self.rise_k[i]).sum()
    }

    /// Heat flowing to the ambient now, W (through the resistances of the nodes with no
    /// parent).
    pub fn to_ambient_w(&self) -> f64 {
        (0..self.nodes)
            .filter(|&i| self.parent[i].is_none())
            .map(|i| self.rise_k[i] / self.resistance_to_parent(i))
            .sum()
    }

    /// The losses the last step put into the nodes, W.
    pub fn heating_w(&self) -> f64 {
        self.power_w.iter().sum()
    }
}

fn identity() -> Mat {
    let mut m = [[0.0; MAX_THERMAL_NODES]; MAX_THERMAL_NODES];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn mul(a: &Mat, x: &Vector, n: usize) -> Vector {
    let mut y = [0.0; MAX_THERMAL_NODES];
    for i in 0..n {
        y[i] = (0..n).map(|j| a[i][j] * x[j]).sum();
    }
    y
}

fn mat_mul(a: &Mat, b: &Mat, n: usize) -> Mat {
    let mut c = [[0.0; MAX_THERMAL_NODES]; MAX_THERMAL_NODES];
    for i in 0..n {
        for j in 0..n {
            c[i][j] = (0..n).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// `G⁻¹` of the leading n×n block by Gauss–Jordan with partial pivoting (G is symmetric
/// positive definite: every node reaches the ambient).
fn inverse(g: &Mat, n: usize) -> Mat {
    let mut a = *g;
    let mut inv = identity();
    for col in 0..n {
        let pivot = (col..n).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs())).unwrap_or(col);
        a.swap(col, pivot);
        inv.swap(col, pivot);
        let d = a[col][col];
        for j in 0..n {
            a[col][j] /= d;
            inv[col][j] /= d;
        }
        for row in 0..n {
            if row != col {
                let f = a[row][col];
                for j in 0..n {
                    a[row][j] -= f * a[col][j];
                    inv[row][j] -= f * inv[col][j];
                }
            }
        }
    }
    inv
}

/// `e^{A·dt}` of the leading n×n block: scaled until `‖A·dt‖ ≤ 1/2`, its Taylor series to
/// the 16th term (below 1e-17 there), squared back.
fn exp_scaled(a: &Mat, dt: f64, n: usize) -> Mat {
    let norm = (0..n).map(|i| (0..n).map(|j| (a[i][j] * dt).abs()).sum::<f64>()).fold(0.0, f64::max);
    let squarings = if norm > 0.5 { (norm / 0.5).log2().ceil() as i32 } else { 0 };
    let h = dt / 2f64.powi(squarings);
    let mut scaled = [[0.0; MAX_THERMAL_NODES]; MAX_THERMAL_NODES];
    for i in 0..n {
        for j in 0..n {
            scaled[i][j] = a[i][j] * h;
        }
    }
    let mut sum = identity();
    let mut term = identity();
    for k in 1..=16 {
        term = mat_mul(&term, &scaled, n);
        for row in term.iter_mut().take(n) {
            for x in row.iter_mut().take(n) {
                *x /= f64::from(k);
            }
        }
        for i in 0..n {
            for j in 0..n {
                sum[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..squarings {
        sum = mat_mul(&sum, &sum, n);
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(name: &str, c: f64, r: f64, to: Option<&str>, heated_by: &[HeatSource]) -> ThermalNodeParams {
        ThermalNodeParams {
            name: name.into(),
            capacitance_j_per_k: c,
            resistance_k_per_w: r,
            to: to.map(String::from),
            heated_by: heated_by.to_vec(),
        }
    }

    fn params(nodes: Vec<ThermalNodeParams>) -> ThermalParams {
        ThermalParams {
            ambient_temperature_c: 20.0,
            resistance_temperature_coefficient_per_k: 3.93e-3,
            resistance_reference_temperature_c: 20.0,
            winding_node: "winding".into(),
            node: nodes,
        }
    }

    fn copper(w: f64) -> MotorLosses {
        MotorLosses { copper_w: w, total_w: w, ..MotorLosses::default() }
    }

    /// One node: `θ(t) = P·R·(1 − e^{−t/(R·C)})`, exactly at any step (the losses constant).
    /// A cooling loss multiplies the resistance to the ambient by 3: a two-node ladder
    /// (winding → housing → ambient) then settles at `T_amb + P·(R_w + 3·R_h)` for the winding
    /// and `T_amb + P·3·R_h` for the housing; healthy again, it returns to `T_amb + P·R_h`.
    #[test]
    fn a_cooling_loss_multiplies_the_resistance_to_the_ambient() {
        let p_net = params(vec![
            node("winding", 1.0, 0.2, Some("housing"), &[HeatSource::Copper]),
            node("housing", 50.0, 0.5, None, &[]),
        ]);
        let mut net = ThermalNetwork::new(&p_net);
        net.set_ambient_resistance_factor(3.0);
        let p = 40.0;
        for _ in 0..20_000 {
            net.step(&copper(p), 0.0, 0.1); // 2000 s: 27 time constants of 75 s
        }
        let t = net.temperatures_c();
        assert!((t[0] - (20.0 + p * (0.2 + 1.5))).abs() < 1e-6, "winding {} °C", t[0]);
        assert!((t[1] - (20.0 + p * 1.5)).abs() < 1e-6, "housing {} °C", t[1]);
        assert!((net.to_ambient_w() - p).abs() < 1e-6, "{} W to the ambient", net.to_ambient_w());
        // Healthy again: back towards the configured steady state.
        net.set_ambient_resistance_factor(1.0);
        for _ in 0..20_000 {
            net.step(&copper(p), 0.0, 0.1);
        }
        assert!((net.temperatures_c()[1] - (20.0 + p * 0.5)).abs() < 1e-6);
    }

    #[test]
    fn one_node_rises_as_its_closed_form() {
        let (c, r, p) = (40.0, 0.5, 100.0);
        let p_net = params(vec![node("winding", c, r, None, &[HeatSource::Copper])]);
        p_net.validate().unwrap();
        for dt in [1e-4f64, 1e-2, 3.0] {
            let mut net = ThermalNetwork::new(&p_net);
            let steps = (60.0 / dt).round() as usize;
            for k in 1..=steps {
                net.step(&copper(p), 0.0, dt);
                let t = k as f64 * dt;
                let expected = p * r * (1.0 - (-t / (r * c)).exp());
                let got = net.winding_temperature_c() - 20.0;
                assert!((got - expected).abs() < 1e-9 * p * r, "dt {dt}, t {t}: {got} K vs {expected} K");
            }
        }
    }

    /// A two-node ladder, winding → housing → ambient: the steady state is `Σ P·R` along the
    /// path (θ_w = P·(R_w + R_h), θ_h = P·R_h), and the response is the sum of the two modes
    /// whose rates are the roots of `s² + (g_w/C_w + (g_w + g_h)/C_h)·s + g_w·g_h/(C_w·C_h)`.
    #[test]
    fn a_ladder_reaches_sum_p_r_with_its_two_time_constants() {
        let (cw, rw, ch, rh, p) = (20.0, 0.4, 500.0, 0.8, 150.0);
        let net_p = params(vec![
            node("winding", cw, rw, Some("housing"), &[HeatSource::Copper]),
            node("housing", ch, rh, None, &[]),
        ]);
        net_p.validate().unwrap();
        let mut net = ThermalNetwork::new(&net_p);
        let (gw, gh) = (1.0 / rw, 1.0 / rh);
        let b = gw / cw + (gw + gh) / ch;
        let k = gw * gh / (cw * ch);
        let disc = (b * b - 4.0 * k).sqrt();
        let (s1, s2) = ((-b + disc) / 2.0, (-b - disc) / 2.0);
        let steady = p * (rw + rh);
        // θ_w = steady + a·e^{s1 t} + b·e^{s2 t}, θ_w(0) = 0, θ̇_w(0) = P/C_w.
        let a2 = (p / cw + s1 * steady) / (s2 - s1);
        let a1 = -steady - a2;
        let dt = 0.05;
        for step in 1..=40_000 {
            net.step(&copper(p), 0.0, dt);
            let t = step as f64 * dt;
            let expected = steady + a1 * (s1 * t).exp() + a2 * (s2 * t).exp();
            let got = net.temperatures_c()[0] - 20.0;
            assert!((got - expected).abs() < 1e-9 * steady, "t {t}: {got} vs {expected}");
        }
        for _ in 0..200 {
            net.step(&copper(p), 0.0, 100.0); // exact at any step: on to the steady state
        }
        let [tw, th, ..] = net.temperatures_c();
        assert!((tw - 20.0 - steady).abs() < 1e-6 * steady && (th - 20.0 - p * rh).abs() < 1e-6 * p * rh);
        // Copper: R(T) = R_ref·(1 + α·ΔT).
        assert!((net.resistance_factor() - (1.0 + 3.93e-3 * steady)).abs() < 1e-6);
    }

    /// Energy: what the losses put in is stored or has gone to the ambient (a branch: the
    /// magnet heats its own node, which sheds to the housing).
    #[test]
    fn the_heat_is_stored_or_shed() {
        let net_p = params(vec![
            node("winding", 15.0, 0.3, Some("housing"), &[HeatSource::Copper]),
            node("magnet", 5.0, 1.5, Some("housing"), &[HeatSource::Magnet]),
            node("housing", 300.0, 0.6, None, &[HeatSource::Core, HeatSource::Friction]),
        ]);
        net_p.validate().unwrap();
        let mut net = ThermalNetwork::new(&net_p);
        let dt = 1e-3;
        let (mut heat_in, mut shed) = (0.0, 0.0);
        for k in 0..200_000 {
            let w = 80.0 + 40.0 * (k as f64 * dt).sin();
            let losses =
                MotorLosses { copper_w: w, core_w: 10.0, friction_w: 5.0, magnet_w: 2.0, ..Default::default() };
            let before = net.to_ambient_w();
            net.step(&losses, 0.0, dt);
            heat_in += net.heating_w() * dt;
            shed += 0.5 * (before + net.to_ambient_w()) * dt; // trapezoid
        }
        let balance = heat_in - net.stored_heat_j() - shed;
        assert!(balance.abs() < 1e-5 * heat_in, "heat in {heat_in} J, stored {}, shed {shed}", net.stored_heat_j());
    }

    #[test]
    fn a_network_that_is_not_a_tree_to_the_ambient_is_refused() {
        let bad = |nodes| params(nodes).validate().unwrap_err().to_string();
        let e = bad(vec![node("winding", 1.0, 1.0, Some("winding"), &[])]);
        assert!(e.contains("node[0].to") && e.contains("after"), "{e}");
        let e = bad(vec![node("winding", 1.0, 1.0, Some("housing"), &[])]);
        assert!(e.contains("no node is named `housing`"), "{e}");
        let e = bad(vec![
            node("winding", 1.0, 1.0, None, &[HeatSource::Copper]),
            node("x", 1.0, 1.0, None, &[HeatSource::Copper]),
        ]);
        assert!(e.contains("Copper loss heats 2 nodes"), "{e}");
        let e = bad(vec![node("housing", 1.0, 1.0, None, &[])]);
        assert!(e.contains("winding_node"), "{e}");
        let e = bad(vec![node("winding", f64::NAN, 1.0, None, &[])]);
        assert!(e.contains("capacitance"), "{e}");
    }
}
