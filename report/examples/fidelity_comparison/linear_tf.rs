//! The linear TVC actuator of the paper's comparison (§8.2, figure 16): each gimbal axis is
//! the designed closed stroke loop alone,
//! `((ω² + 2ζωp)s + ω²p) / ((s² + 2ζωs + ω²)(s + p))`, `p = third_pole_ratio·ω`, applied to the
//! angle (at small angles the stroke is the lever arm times the angle, and the loop is linear).
//! It knows nothing of the stand model: no gimbal, motor, screw or limits.

/// `(b1·s + b0)/(s³ + a2·s² + a1·s + a0)` in controllable canonical form, integrated by
/// classic RK4 with the input held over each step (ω·dt = 0.003 at 100 µs: the error is
/// far below anything plotted).
#[derive(Clone, Copy, Debug)]
pub struct LinearActuator {
    a: [f64; 3],
    b: [f64; 2],
    x: [f64; 3],
}

impl LinearActuator {
    /// The designed loop for the controller's natural frequency (rad/s), damping ratio and
    /// third-pole ratio, at rest.
    pub fn new(w: f64, zeta: f64, third_pole_ratio: f64) -> Self {
        let p = third_pole_ratio * w;
        // (s² + 2ζωs + ω²)(s + p) expanded; numerator from the PI zero.
        let a = [w * w * p, w * w + 2.0 * zeta * w * p, 2.0 * zeta * w + p];
        LinearActuator { a, b: [w * w * p, w * w + 2.0 * zeta * w * p], x: [0.0; 3] }
    }

    fn derivative(&self, x: [f64; 3], u: f64) -> [f64; 3] {
        [x[1], x[2], u - self.a[0] * x[0] - self.a[1] * x[1] - self.a[2] * x[2]]
    }

    /// Advance by `dt` (s) with input `u` held; returns the output at the end of the step.
    pub fn step(&mut self, u: f64, dt: f64) -> f64 {
        let add = |x: [f64; 3], k: [f64; 3], h: f64| [x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2]];
        let k1 = self.derivative(self.x, u);
        let k2 = self.derivative(add(self.x, k1, 0.5 * dt), u);
        let k3 = self.derivative(add(self.x, k2, 0.5 * dt), u);
        let k4 = self.derivative(add(self.x, k3, dt), u);
        for i in 0..3 {
            self.x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        self.output()
    }

    /// Current output.
    pub fn output(&self) -> f64 {
        self.b[0] * self.x[0] + self.b[1] * self.x[1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Complex;

    /// Unit-step response by partial fractions over the poles −p and −ζω ± jω√(1 − ζ²):
    /// `y(t) = 1 + Σ_k N(s_k)/(s_k·Π_{j≠k}(s_k − s_j))·e^{s_k t}`.
    fn closed_form_step(w: f64, zeta: f64, k: f64, t: f64) -> f64 {
        let p = k * w;
        let (b1, b0) = (w * w + 2.0 * zeta * w * p, w * w * p);
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let poles = [Complex::new(-p, 0.0), Complex::new(-zeta * w, wd), Complex::new(-zeta * w, -wd)];
        let mut y = Complex::new(1.0, 0.0);
        for (i, &s) in poles.iter().enumerate() {
            let mut denominator = s;
            for (j, &other) in poles.iter().enumerate() {
                if j != i {
                    denominator *= s - other;
                }
            }
            y += (s * b1 + b0) / denominator * (s * t).exp();
        }
        y.re
    }

    #[test]
    fn step_response_is_the_closed_form() {
        for (w, zeta, k) in [(30.0, 0.7, 1.0), (30.0, 0.5, 2.0), (12.0, 0.9, 0.6)] {
            let mut lin = LinearActuator::new(w, zeta, k);
            let dt = 1e-4;
            let mut worst = 0.0f64;
            for i in 1..=8000 {
                let y = lin.step(1.0, dt);
                worst = worst.max((y - closed_form_step(w, zeta, k, i as f64 * dt)).abs());
            }
            assert!(worst < 1e-9, "ω {w}, ζ {zeta}, k {k}: worst {worst}");
        }
    }
}
