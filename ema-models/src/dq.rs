//! Clarke and Park transforms, amplitude-invariant (a balanced set of phase amplitude A
//! maps to a dq vector of length A), so that power is `1.5·(v_d·i_d + v_q·i_q)` and the
//! PMSM torque `1.5·p·(ψ_m·i_q + (L_d − L_q)·i_d·i_q)`.

const SQRT3_2: f64 = 0.866_025_403_784_438_6;

/// Phase quantities (a, b, c) to the rotor frame at electrical angle `theta_e`.
pub fn abc_to_dq(abc: [f64; 3], theta_e: f64) -> [f64; 2] {
    abc_to_dq_at(abc, theta_e.sin_cos())
}

/// [`abc_to_dq`] with `(sin θ_e, cos θ_e)` already computed (a model that turns several
/// quantities at one angle pays for the trigonometry once).
pub fn abc_to_dq_at(abc: [f64; 3], (s, c): (f64, f64)) -> [f64; 2] {
    // Clarke (2/3 scaling), then Park.
    let alpha = (2.0 * abc[0] - abc[1] - abc[2]) / 3.0;
    let beta = (abc[1] - abc[2]) / (2.0 * SQRT3_2);
    [alpha * c + beta * s, -alpha * s + beta * c]
}

/// Rotor-frame quantities at electrical angle `theta_e` to phase quantities.
pub fn dq_to_abc(dq: [f64; 2], theta_e: f64) -> [f64; 3] {
    dq_to_abc_at(dq, theta_e.sin_cos())
}

/// [`dq_to_abc`] with `(sin θ_e, cos θ_e)` already computed.
pub fn dq_to_abc_at(dq: [f64; 2], (s, c): (f64, f64)) -> [f64; 3] {
    let alpha = dq[0] * c - dq[1] * s;
    let beta = dq[0] * s + dq[1] * c;
    [alpha, -0.5 * alpha + SQRT3_2 * beta, -0.5 * alpha - SQRT3_2 * beta]
}

/// Largest dq voltage magnitude a two-level inverter on `dc_bus_v` makes without
/// over-modulation (space-vector limit, `V_dc/√3`).
pub fn linear_voltage_limit(dc_bus_v: f64) -> f64 {
    // 2·SQRT3_2 = √3.
    dc_bus_v / (2.0 * SQRT3_2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_balanced_set_maps_to_a_constant_vector_of_its_amplitude() {
        let (amp, phase) = (3.0, 0.4);
        for k in 0..50 {
            let theta = k as f64 * 0.37;
            let abc = [0.0, 1.0, 2.0].map(|i: f64| amp * (theta + phase - i * 2.0 * std::f64::consts::PI / 3.0).cos());
            let dq = abc_to_dq(abc, theta);
            assert!((dq[0] - amp * phase.cos()).abs() < 1e-12 && (dq[1] - amp * phase.sin()).abs() < 1e-12, "{dq:?}");
            let back = dq_to_abc(dq, theta);
            for i in 0..3 {
                assert!((back[i] - abc[i]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_linear_limit_is_vdc_over_root_three() {
        assert!((linear_voltage_limit(270.0) - 270.0 / 3f64.sqrt()).abs() < 1e-12);
    }
}
