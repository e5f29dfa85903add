//! What each actuator's sensors read: the stroke transducer (LVDT) the EMA controller and
//! the telemetry use, and at a board cut point the board's resolver, speed, phase-current
//! and load sensors. Each is a sensor model (`ema_models::sensor`: delay, bias, seeded
//! noise, range, resolution), ideal when not configured, sampled once per loop period.

use ema_models::sensor::{Sensor, SensorParams};
use ema_models::{EmaOutputs, ParamError};

use crate::config::ActuatorConfig;
use crate::signals::EmaMeasurements;

/// The sensor models of one actuator (each ideal when absent).
#[derive(Clone, Debug, Default)]
pub struct ActuatorSensors {
    stroke: Option<Sensor>,
    resolver: Option<Sensor>,
    speed: Option<Sensor>,
    phase_currents: Option<[Sensor; 3]>,
    load: Option<Sensor>,
}

impl ActuatorSensors {
    /// The models of `[actuator] stroke_sensor` and `[actuator.board_sensors]`, sampled every
    /// `period_s`; errors name the key under the actuator's table.
    pub fn new(config: &ActuatorConfig, period_s: f64) -> Result<Self, ParamError> {
        let one = |p: Option<&SensorParams>, name: &str| {
            p.map(|p| Sensor::new(p, period_s, 0.0).map_err(|e| e.within(name))).transpose()
        };
        let mut sensors =
            ActuatorSensors { stroke: one(config.stroke_sensor.as_ref(), "stroke_sensor")?, ..Default::default() };
        let Some(board) = &config.board_sensors else { return Ok(sensors) };
        let within = |e: ParamError| e.within("board_sensors");
        sensors.resolver = one(board.resolver.as_ref(), "resolver").map_err(within)?;
        sensors.speed = one(board.speed.as_ref(), "speed").map_err(within)?;
        sensors.load = one(board.load.as_ref(), "load").map_err(within)?;
        if let Some(p) = &board.phase_current {
            // Three independent noise streams: seeds seed, seed + 1, seed + 2.
            let seed = p.seed.unwrap_or(1);
            let phase = |j: u64| {
                let p = SensorParams { seed: Some(seed.wrapping_add(j)), ..p.clone() };
                Sensor::new(&p, period_s, 0.0).map_err(|e| within(e.within("phase_current")))
            };
            sensors.phase_currents = Some([phase(0)?, phase(1)?, phase(2)?]);
        }
        Ok(sensors)
    }

    /// This period's readings of the actuator's true outputs `truth`; the stroke transducer
    /// reads `transducer_m` (the true stroke, or what a sensor fault makes of it).
    pub fn sample(&mut self, truth: &EmaOutputs, transducer_m: f64) -> EmaMeasurements {
        let read = |s: &mut Option<Sensor>, truth: f64| s.as_mut().map_or(truth, |s| s.sample(truth));
        let mut phase_currents_a = truth.phase_currents_a;
        if let Some(sensors) = self.phase_currents.as_mut() {
            for (i, s) in phase_currents_a.iter_mut().zip(sensors) {
                *i = s.sample(*i);
            }
        }
        EmaMeasurements {
            stroke_m: read(&mut self.stroke, transducer_m),
            motor_angle_rad: read(&mut self.resolver, truth.motor_angle_rad),
            motor_speed_rad_s: read(&mut self.speed, truth.motor_speed_rad_s),
            phase_currents_a,
            force_n: read(&mut self.load, truth.force_n),
        }
    }
}
