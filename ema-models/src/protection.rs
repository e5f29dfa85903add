//! A controller board's protection (issue 16): latched trips on over-current, over- and
//! under-voltage of the DC bus and over-temperature of the winding or the inverter's junction,
//! and a linear derating of the current limit with temperature.
//!
//! The checks run on each step's outputs (the current vector's amplitude, the bus voltage at
//! the step's end, the thermal network's temperatures); a trip latches and disables the drive
//! from the next step on (one sample of latency, as a board's fault handler): the controller
//! is bypassed, the drive asked for zero torque, and a board's voltage demands ignored, so the
//! current loops bring the current to zero (the pulses of a real bridge are blocked and its
//! free-wheeling diodes stay off while the back-EMF is below the bus; the model's loops reach
//! the same zero current). The latch clears at a rising edge of the torque enable (a board's
//! fault reset) or by [`Protection::reset`]; a condition still present trips it again.

pub use crate::params::ProtectionParams;

/// Which trips are latched.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TripFlags {
    /// The current vector exceeded `over_current_a`.
    pub over_current: bool,
    /// The bus exceeded `over_voltage_v`.
    pub over_voltage: bool,
    /// The bus fell below `under_voltage_v`.
    pub under_voltage: bool,
    /// The winding or the junction exceeded its temperature.
    pub over_temperature: bool,
}

impl TripFlags {
    /// Any trip latched.
    pub fn any(&self) -> bool {
        self.over_current || self.over_voltage || self.under_voltage || self.over_temperature
    }

    /// The flags as bits: over-current 1, over-voltage 2, under-voltage 4, over-temperature 8.
    pub fn bits(&self) -> u8 {
        u8::from(self.over_current)
            | u8::from(self.over_voltage) << 1
            | u8::from(self.under_voltage) << 2
            | u8::from(self.over_temperature) << 3
    }
}

/// What the protection sees in a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Watched {
    /// The current vector's amplitude, A.
    pub current_a: f64,
    /// The DC bus voltage, V (None: not modelled).
    pub bus_v: Option<f64>,
    /// The winding's temperature, °C (None without a thermal network).
    pub winding_c: Option<f64>,
    /// The junction node's temperature, °C (None without one).
    pub junction_c: Option<f64>,
}

/// The protection's state: its thresholds and the latch.
#[derive(Clone, Copy, Debug)]
pub struct Protection {
    over_current_a: f64,
    over_voltage_v: f64,
    under_voltage_v: f64,
    winding_c: f64,
    junction_c: f64,
    /// `(start, end)` of the derating, °C.
    derating: Option<(f64, f64)>,
    latched: TripFlags,
}

impl Protection {
    /// From a validated record; nothing latched.
    pub fn new(p: &ProtectionParams) -> Self {
        Protection {
            over_current_a: p.over_current_a.unwrap_or(f64::INFINITY),
            over_voltage_v: p.over_voltage_v.unwrap_or(f64::INFINITY),
            under_voltage_v: p.under_voltage_v.unwrap_or(f64::NEG_INFINITY),
            winding_c: p.winding_over_temperature_c.unwrap_or(f64::INFINITY),
            junction_c: p.junction_over_temperature_c.unwrap_or(f64::INFINITY),
            derating: p.derating.map(|d| (d.start_temperature_c, d.end_temperature_c)),
            latched: TripFlags::default(),
        }
    }

    /// Check a step's values; returns the latched trips.
    pub fn check(&mut self, w: &Watched) -> TripFlags {
        let l = &mut self.latched;
        l.over_current |= w.current_a > self.over_current_a;
        if let Some(v) = w.bus_v {
            l.over_voltage |= v > self.over_voltage_v;
            l.under_voltage |= v < self.under_voltage_v;
        }
        l.over_temperature |= w.winding_c.is_some_and(|t| t > self.winding_c);
        l.over_temperature |= w.junction_c.is_some_and(|t| t > self.junction_c);
        self.latched
    }

    /// The latched trips.
    pub fn trips(&self) -> TripFlags {
        self.latched
    }

    /// Clear the latch (a fault reset).
    pub fn reset(&mut self) {
        self.latched = TripFlags::default();
    }

    /// The current limit's factor for these temperatures: 1 up to the derating's start, 0 from
    /// its end, linear between, of the hotter one (1 without a derating).
    pub fn derating_factor(&self, w: &Watched) -> f64 {
        let Some((start, end)) = self.derating else { return 1.0 };
        let hottest = w.winding_c.into_iter().chain(w.junction_c).fold(f64::NEG_INFINITY, f64::max);
        ((end - hottest) / (end - start)).clamp(0.0, 1.0)
    }

    /// Whether it derates at all.
    pub fn derates(&self) -> bool {
        self.derating.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::DeratingParams;

    fn record() -> ProtectionParams {
        ProtectionParams {
            over_current_a: Some(40.0),
            over_voltage_v: Some(320.0),
            under_voltage_v: Some(200.0),
            winding_over_temperature_c: Some(150.0),
            junction_node: Some("inverter".into()),
            junction_over_temperature_c: Some(125.0),
            derating: Some(DeratingParams { start_temperature_c: 100.0, end_temperature_c: 140.0 }),
        }
    }

    const CALM: Watched =
        Watched { current_a: 10.0, bus_v: Some(270.0), winding_c: Some(60.0), junction_c: Some(50.0) };

    /// Each threshold trips its own flag just above (below) it and not at it, and the trip
    /// stays latched once the condition is gone, until a reset.
    #[test]
    fn each_trip_latches_at_its_threshold_until_reset() {
        let cases: [(Watched, Watched, TripFlags); 5] = [
            (
                Watched { current_a: 40.0, ..CALM },
                Watched { current_a: 40.001, ..CALM },
                TripFlags { over_current: true, ..TripFlags::default() },
            ),
            (
                Watched { bus_v: Some(320.0), ..CALM },
                Watched { bus_v: Some(320.001), ..CALM },
                TripFlags { over_voltage: true, ..TripFlags::default() },
            ),
            (
                Watched { bus_v: Some(200.0), ..CALM },
                Watched { bus_v: Some(199.999), ..CALM },
                TripFlags { under_voltage: true, ..TripFlags::default() },
            ),
            (
                Watched { winding_c: Some(150.0), ..CALM },
                Watched { winding_c: Some(150.001), ..CALM },
                TripFlags { over_temperature: true, ..TripFlags::default() },
            ),
            (
                Watched { junction_c: Some(125.0), ..CALM },
                Watched { junction_c: Some(125.001), ..CALM },
                TripFlags { over_temperature: true, ..TripFlags::default() },
            ),
        ];
        for (at, beyond, flags) in cases {
            let mut p = Protection::new(&record());
            assert!(!p.check(&at).any(), "tripped at the threshold: {at:?}");
            assert_eq!(p.check(&beyond), flags, "{beyond:?}");
            assert_eq!(p.check(&CALM), flags, "the latch let go: {beyond:?}");
            p.reset();
            assert!(!p.check(&CALM).any());
        }
        assert_eq!(TripFlags { over_voltage: true, over_temperature: true, ..TripFlags::default() }.bits(), 0b1010);
    }

    /// The derating: 1 to 100 °C, 0.5 at 120 °C, 0 from 140 °C, on the hotter of winding and
    /// junction.
    #[test]
    fn the_derating_is_linear_between_its_temperatures() {
        let p = Protection::new(&record());
        let at = |winding: f64, junction: f64| {
            p.derating_factor(&Watched { winding_c: Some(winding), junction_c: Some(junction), ..CALM })
        };
        assert_eq!(at(90.0, 100.0), 1.0);
        assert!((at(120.0, 60.0) - 0.5).abs() < 1e-12);
        assert!((at(60.0, 130.0) - 0.25).abs() < 1e-12);
        assert_eq!(at(141.0, 20.0), 0.0);
        let unarmed = Protection::new(&ProtectionParams::default());
        assert_eq!(unarmed.derating_factor(&CALM), 1.0);
        assert!(!Protection::new(&ProtectionParams::default())
            .clone()
            .check(&Watched { current_a: 1e9, ..CALM })
            .any());
    }

    #[test]
    fn bad_records_are_refused_with_their_field() {
        assert!(record().validate().is_ok());
        let cases = [
            (ProtectionParams { over_current_a: Some(f64::NAN), ..record() }, "over_current_a"),
            (ProtectionParams { under_voltage_v: Some(330.0), ..record() }, "under_voltage_v"),
            (ProtectionParams { junction_node: None, ..record() }, "junction_over_temperature_c"),
            (
                ProtectionParams {
                    derating: Some(DeratingParams { start_temperature_c: 100.0, end_temperature_c: 90.0 }),
                    ..record()
                },
                "derating.end_temperature_c",
            ),
            (
                ProtectionParams {
                    derating: Some(DeratingParams { start_temperature_c: f64::NAN, end_temperature_c: 90.0 }),
                    ..record()
                },
                "derating.start_temperature_c",
            ),
        ];
        for (p, field) in cases {
            let msg = p.validate().unwrap_err().to_string();
            assert!(msg.starts_with(field), "{field}: {msg}");
        }
    }
}
