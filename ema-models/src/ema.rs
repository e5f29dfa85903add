//! One actuator: controller → power drive → motor → transmission → load.
//!
//! Each physics step is two calls, because the load is solved elsewhere:
//! [`Ema::drive`] takes the step's one [`EmaInput`] (what drives the actuator, whether
//! its torque is enabled, the injected line faults), runs the controller, drive and
//! motor on the measured load motion and returns the [`LoadPort`]; once the load's
//! solver knows the stroke acceleration and the new motion, [`Ema::complete`] updates
//! the shaft and the actual force. The input has one owner, the caller; the edges that
//! matter (torque re-enabled, a fault switched) are detected here against the last input.

use crate::controller::{CascadeGains, ControllerInput, ControllerOutput, StrokeController};
use crate::dc_bus::{DcBus, DcBusModel, DcBusOutput, DcLink, IdealSource};
use crate::inverter::{Inverter, InverterLosses};
use crate::motor::{MotorModel, Phase};
use crate::params::{EmaParams, ParamError};
use crate::pde::PdeModel;
use crate::ports::{
    Coupling, DriveOutput, LoadPort, Motor, MotorLosses, MotorOutput, PowerDrive, ShaftState, StrokeState, Transmission,
};
use crate::protection::{Protection, TripFlags, Watched};
use crate::thermal::ThermalNetwork;
use crate::transmission::TransmissionModel;

mod means;
use means::StepMeans;

/// What an actuator reports after a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EmaOutputs {
    /// Stroke command, m.
    pub stroke_cmd_m: f64,
    /// Stroke, m.
    pub stroke_m: f64,
    /// Stroke rate, m/s.
    pub stroke_rate_m_s: f64,
    /// Motor angle, rad.
    pub motor_angle_rad: f64,
    /// Motor speed, rad/s.
    pub motor_speed_rad_s: f64,
    /// Controller torque demand, N·m.
    pub torque_demand_n_m: f64,
    /// Electromagnetic motor torque, N·m.
    pub motor_torque_n_m: f64,
    /// Amplitude of the motor's terminal current vector (peak phase current of a balanced
    /// set), A; 0 for motor level 1, a torque source without windings.
    pub motor_current_a: f64,
    /// Phase currents `[a, b, c]`, A (0 for motor level 1).
    pub phase_currents_a: [f64; 3],
    /// Force on the load along the actuator line (positive pushing), N.
    pub force_n: f64,
    /// Electrical power drawn, W.
    pub electrical_power_w: f64,
    /// Power dissipated in the transmission, W.
    pub transmission_loss_w: f64,
    /// Motor losses: copper, at level 3 also core, friction and magnet losses, and in the
    /// step an opening phase interrupts a current, that current's magnetic energy, W
    /// (`motor_losses.total_w`).
    pub motor_loss_w: f64,
    /// The motor's losses by name, W.
    pub motor_losses: MotorLosses,
    /// The inverter's conduction and switching losses, W (0 with ideal switches).
    pub inverter_losses: crate::inverter::InverterLosses,
    /// Nodes of the thermal network (0 without one).
    pub thermal_nodes: usize,
    /// Each thermal node's temperature at the end of the step, °C, in the configured order
    /// (0 beyond `thermal_nodes`).
    pub temperatures_c: [f64; crate::thermal::MAX_THERMAL_NODES],
    /// The winding's temperature, °C (0 without a thermal network).
    pub winding_temperature_c: f64,
    /// The DC bus over the step (PDE 3–4; with no `[actuator.dc_bus]` the ideal source's
    /// figures; all zero for the torque-fed drives).
    pub dc_bus: DcBusOutput,
    /// The protection's latched trips (none without `[actuator.protection]`).
    pub trips: TripFlags,
    /// The factor the thermal derating puts on the drive's current limit (1 without one).
    pub derating_factor: f64,
    /// A controller limit was active.
    pub limited: bool,
}

/// The fastest rate each of an actuator's two steps must resolve, rad/s (0 when none),
/// with what sets it (see [`Ema::step_rates`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRates {
    /// What the electrical step (drive, windings) must resolve.
    pub electrical: (f64, &'static str),
    /// What the physics step (controller, transmission, load) must resolve.
    pub mechanical: (f64, &'static str),
}

/// An electro-mechanical actuator built from its component models.
#[derive(Clone, Copy, Debug)]
pub struct Ema {
    controller: StrokeController,
    pde: PdeModel,
    motor: MotorModel,
    transmission: TransmissionModel,
    shaft: ShaftState,
    coupling: Coupling,
    out: EmaOutputs,
    /// The last input's torque enable: a rising edge restarts the controller.
    torque_enabled: bool,
    /// The last input's line faults: the screw's play and the motor's open phase are
    /// switched only when they change.
    faults: LineFaults,
    /// The load's inertia along the stroke the actuator was built for, kg.
    load_mass_kg: f64,
    /// The thermal network the motor's losses heat.
    thermal: Option<ThermalNetwork>,
    /// The inverter's losses (voltage-fed drives with device figures).
    inverter: Option<Inverter>,
    /// Electrical steps per physics step (the multi-rate split; 1: single rate).
    electrical_substeps: u32,
    /// The load's stroke acceleration over the last physics step, m/s² (the split
    /// extrapolates the load's motion with it).
    stroke_accel_m_s2: f64,
    /// The DC bus the inverter runs on (voltage-fed drives).
    bus: Option<DcBusModel>,
    /// The board's trips and derating.
    protection: Option<Protection>,
    /// The thermal node of the inverter's junction, for the protection.
    junction_node: Option<usize>,
    /// The drive's configured current limit, A (what the derating scales).
    current_limit_a: f64,
}

/// What drives the actuator this step: exactly one source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EmaDemand {
    /// The simulated EMA controller closes its loops on this stroke command, m.
    Stroke {
        /// Stroke command, m.
        stroke_m: f64,
    },
    /// A board's motor torque demand (controller bypassed), N·m.
    MotorTorque {
        /// Torque demand, N·m.
        torque_n_m: f64,
    },
    /// A board's rotor-frame voltages (controller and drive bypassed; dq motors only), V.
    VoltageDq {
        /// `[v_d, v_q]`, V (turned into phase voltages at each step's rotor angle).
        volts_dq: [f64; 2],
    },
    /// A board's phase voltages a, b, c (controller and drive bypassed; dq motors only), V.
    VoltageAbc {
        /// `[v_a, v_b, v_c]`, V, held as given over the step.
        volts_abc: [f64; 3],
    },
}

/// Everything that commands an actuator for one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmaInput {
    /// What drives it.
    pub demand: EmaDemand,
    /// Off: the controller is bypassed and the drive is asked for zero torque (a safe
    /// action, or a board that has disabled its bridge); on again, the controller restarts
    /// with an empty integrator.
    pub torque_enabled: bool,
    /// Injected faults acting in the actuator line.
    pub line_faults: LineFaults,
}

impl EmaInput {
    /// A stroke command to the simulated controller, torque enabled, no faults.
    pub fn stroke(stroke_m: f64) -> Self {
        EmaInput { demand: EmaDemand::Stroke { stroke_m }, torque_enabled: true, line_faults: LineFaults::default() }
    }
}

/// Faults injected in the actuator line (a bench's fault insertion, not wear physics):
/// extra dry friction at the nut, and a seized screw held at a stroke by a spring-damper as
/// stiff as the step resolves (ω·dt = 0.1, ζ = 0.7 on the load's inertia).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LineFaults {
    /// Extra Coulomb friction, N (smoothed over ±1 mm/s).
    pub friction_n: f64,
    /// The screw is seized at this stroke, m.
    pub jammed_at_m: Option<f64>,
    /// The screw's play grown by this much, m (compliant screws, levels 2–6).
    pub extra_backlash_m: f64,
    /// The motor's terminals shorted (bridge off, windings closed on themselves): the
    /// back-EMF drives short-circuit currents that brake (dq motors, levels 2–3).
    pub winding_short: bool,
    /// One motor phase open (its terminal disconnected): the two healthy phases carry the
    /// same current in series, whatever the drive applies (dq motors, levels 2–3; see
    /// [`crate::motor::PmsmDq::set_open_phase`]). With `winding_short` too, the shorted
    /// terminals close the healthy phases' loop on itself.
    pub open_phase: Option<Phase>,
    /// Share of the supply's open-circuit voltage lost, 0..=1 (a sag; 1: a brown-out to
    /// nothing), with `[actuator.dc_bus]`.
    pub supply_sag: f64,
    /// The brake chopper open: its resistor is never switched in (with a chopper).
    pub chopper_open: bool,
    /// A cooling loss: the thermal network's resistances to the ambient multiplied by this
    /// factor (with `[actuator.thermal]`).
    pub cooling_loss: Option<f64>,
}

impl Ema {
    /// Build from validated parameters. `load_mass_at_stroke_kg` is the load's inertia
    /// seen along the stroke (e.g. nozzle inertia / lever arm²), used to tune the loops.
    pub fn new(params: &EmaParams, load_mass_at_stroke_kg: f64) -> Result<Self, ParamError> {
        params.validate()?;
        if !(load_mass_at_stroke_kg.is_finite() && load_mass_at_stroke_kg >= 0.0) {
            return Err(ParamError::new("load_mass_at_stroke_kg", "must be finite and non-negative"));
        }
        let pde = PdeModel::from_params(&params.pde, &params.motor);
        let motor = MotorModel::from_params(&params.motor);
        let transmission = TransmissionModel::from_params(&params.transmission);
        let ratio = transmission.ratio_rad_per_m();
        let moved_mass = load_mass_at_stroke_kg + transmission.load_side_mass_kg();
        let inertia_at_motor = motor.rotor_inertia_kg_m2() + moved_mass / (ratio * ratio);
        let gains = CascadeGains::design(&params.controller, inertia_at_motor);
        let thermal = params.thermal.as_ref().map(ThermalNetwork::new);
        let junction_node = params
            .protection
            .as_ref()
            .and_then(|p| p.junction_node.as_deref())
            .zip(params.thermal.as_ref())
            .and_then(|(name, t)| ThermalNetwork::node_index(t, name));
        Ok(Ema {
            controller: StrokeController::new(gains, ratio, &params.controller),
            pde,
            motor,
            transmission,
            shaft: ShaftState::default(),
            coupling: Coupling::default(),
            out: EmaOutputs { derating_factor: 1.0, ..EmaOutputs::default() },
            torque_enabled: true,
            faults: LineFaults::default(),
            load_mass_kg: load_mass_at_stroke_kg,
            thermal,
            inverter: params
                .inverter
                .as_ref()
                .zip(params.pde.current_loops())
                .map(|(inv, loops)| Inverter::new(inv, loops.dc_bus_voltage_v)),
            electrical_substeps: 1,
            stroke_accel_m_s2: 0.0,
            bus: params.pde.current_loops().map(|loops| match &params.dc_bus {
                Some(bus) => DcBusModel::Link(DcLink::new(bus, loops.dc_bus_voltage_v)),
                None => DcBusModel::Ideal(IdealSource::new(loops.dc_bus_voltage_v)),
            }),
            protection: params.protection.as_ref().map(Protection::new),
            junction_node,
            current_limit_a: params.pde.current_loops().and_then(|l| l.current_limit_a).unwrap_or(f64::INFINITY),
        })
    }

    /// Whether the motor has windings to take voltages (levels 2–3).
    pub fn takes_voltages(&self) -> bool {
        self.motor.pole_pairs().is_some()
    }

    /// The line faults of the last input.
    pub fn line_faults(&self) -> LineFaults {
        self.faults
    }

    /// Act on what changed since the last input: a torque re-enabled restarts the
    /// controller with an empty integrator; a changed play or open phase is switched.
    #[inline]
    fn take_switches(&mut self, input: &EmaInput) {
        if input.torque_enabled != self.torque_enabled {
            if input.torque_enabled {
                self.controller.reset();
                // A board's fault reset: the latch clears (a condition still present trips it again).
                if let Some(p) = &mut self.protection {
                    p.reset();
                    self.out.trips = p.trips();
                }
            }
            self.torque_enabled = input.torque_enabled;
        }
        let faults = input.line_faults;
        if faults != self.faults {
            if faults.extra_backlash_m != self.faults.extra_backlash_m {
                self.transmission.set_extra_backlash(faults.extra_backlash_m);
            }
            if faults.open_phase != self.faults.open_phase {
                self.motor.set_open_phase(faults.open_phase);
            }
            if faults.cooling_loss != self.faults.cooling_loss {
                if let Some(net) = &mut self.thermal {
                    net.set_ambient_resistance_factor(faults.cooling_loss.unwrap_or(1.0));
                }
            }
            if let Some(link) = self.bus.as_mut().and_then(DcBusModel::link_mut) {
                link.set_supply_factor(1.0 - faults.supply_sag);
                link.set_chopper_open(faults.chopper_open);
            }
            self.faults = faults;
        }
    }

    /// Whether the last input enabled the torque.
    pub fn torque_enabled(&self) -> bool {
        self.torque_enabled
    }

    /// The controller gains in use.
    pub fn gains(&self) -> CascadeGains {
        self.controller.gains()
    }

    /// The winding resistance the motor uses in the next step, Ω (its configured value
    /// scaled by the thermal network's winding temperature; `None` for a torque source).
    pub fn winding_resistance_ohm(&self) -> Option<f64> {
        self.motor.resistance_ohm()
    }

    /// Rotor inertia, kg·m².
    pub fn rotor_inertia_kg_m2(&self) -> f64 {
        self.motor.rotor_inertia_kg_m2()
    }

    /// Motor rad per m of stroke.
    pub fn ratio_rad_per_m(&self) -> f64 {
        self.transmission.ratio_rad_per_m()
    }

    /// Start at rest at the given load position.
    pub fn reset_to(&mut self, load: StrokeState) {
        // At rest, any compliance unloaded: the nut sits where the load is.
        let ratio = self.transmission.ratio_rad_per_m();
        self.shaft = ShaftState { angle_rad: ratio * load.stroke_m, speed_rad_s: ratio * load.stroke_rate_m_s };
        self.out.stroke_m = load.stroke_m;
        self.out.stroke_rate_m_s = load.stroke_rate_m_s;
        self.out.motor_angle_rad = self.shaft.angle_rad;
        self.out.motor_speed_rad_s = self.shaft.speed_rad_s;
    }

    /// First half of a step: control, drive and motor on the measured load motion, driven
    /// by `input`. A voltage demand on a torque-source motor (no windings to take it, which
    /// configurations refuse) asks the drive for zero torque. While the controller is
    /// bypassed, `stroke_cmd_m` keeps reporting the last stroke command.
    pub fn drive(&mut self, input: &EmaInput, load: StrokeState, dt: f64) -> LoadPort {
        self.take_switches(input);
        // A latched trip disables the drive as the torque enable does.
        let enabled = self.torque_enabled && !self.out.trips.any();
        if let Some(p) = self.protection.as_ref().filter(|p| p.derates()) {
            let factor = p.derating_factor(&self.watched());
            self.out.derating_factor = factor;
            if let Some(loops) = self.pde.current_loops_mut() {
                loops.set_current_limit_a(self.current_limit_a * factor);
            }
        }
        if let EmaDemand::Stroke { stroke_m } = input.demand {
            self.out.stroke_cmd_m = stroke_m;
        }
        let (control, motor, inverter_losses, bus) = self.actuate(input, enabled, load, dt);
        self.out.torque_demand_n_m = control.torque_demand_n_m;
        self.out.motor_torque_n_m = motor.torque_n_m;
        // Amplitude-invariant: a balanced set of amplitude A has Σ i² = 1.5·A².
        let i = motor.phase_currents_a;
        self.out.phase_currents_a = i;
        self.out.motor_current_a = ((i[0] * i[0] + i[1] * i[1] + i[2] * i[2]) / 1.5).sqrt();
        self.out.electrical_power_w = motor.electrical_power_w;
        self.out.motor_losses = motor.losses;
        self.out.motor_loss_w = motor.losses.total_w;
        self.out.inverter_losses = inverter_losses;
        if let Some(bus) = bus {
            self.out.dc_bus = bus;
        }
        if let Some(net) = &mut self.thermal {
            // The step's losses heat the network; the winding's new temperature sets the
            // resistance of the next step.
            net.step(&motor.losses, self.out.inverter_losses.total_w, dt);
            self.motor.set_resistance_factor(net.resistance_factor());
            self.out.thermal_nodes = net.nodes();
            self.out.temperatures_c = net.temperatures_c();
            self.out.temperatures_c[net.nodes()..].fill(0.0);
            self.out.winding_temperature_c = net.winding_temperature_c();
        }
        if let Some(mut p) = self.protection {
            self.out.trips = p.check(&self.watched());
            self.protection = Some(p);
        }
        self.out.limited = control.limited;
        self.out.transmission_loss_w = self.coupling.loss_power_w;
        self.apply_line_faults(load, dt);
        self.coupling.port
    }

    /// What the protection watches in the latest outputs.
    fn watched(&self) -> Watched {
        Watched {
            current_a: self.out.motor_current_a,
            bus_v: self.bus.as_ref().map(|_| self.out.dc_bus.voltage_v),
            winding_c: self.thermal.as_ref().map(|_| self.out.winding_temperature_c),
            junction_c: self.junction_node.map(|i| self.out.temperatures_c[i]),
        }
    }

    /// Clear the protection's latch (a fault reset outside the torque enable's edge).
    pub fn reset_protection(&mut self) {
        if let Some(p) = &mut self.protection {
            p.reset();
            self.out.trips = p.trips();
        }
    }

    /// Add the injected faults' forces to the port the load sees.
    fn apply_line_faults(&mut self, load: StrokeState, dt: f64) {
        let f = self.faults;
        let port = &mut self.coupling.port;
        if f.friction_n > 0.0 {
            port.force_n -= f.friction_n * (load.stroke_rate_m_s / 1e-3).tanh();
        }
        if let Some(at) = f.jammed_at_m {
            let mass = (self.load_mass_kg + port.rigid_mass_kg).max(1e-6);
            let omega = 0.1 / dt;
            port.force_n -= mass * omega * (omega * (load.stroke_m - at) + 1.4 * load.stroke_rate_m_s);
        }
    }

    /// The actuator over the physics step `dt`, up to the force it puts on the load: in one
    /// step, or in `electrical_substeps` equal steps (the multi-rate split). Split, each
    /// step runs the controller, the drive, the windings, the screw's coupling and (through a
    /// compliant screw) the rotor on the load's motion extrapolated from the physics step's
    /// start (its stroke advancing at the start's rate: the load moves at the physics step);
    /// a rigid screw's rotor, which moves with the load, follows the same extrapolation. The
    /// load gets the steps' mean force; the power and losses are means over the step too,
    /// the currents and the torque demand those at its end; a limit in any step counts.
    fn actuate(
        &mut self,
        input: &EmaInput,
        enabled: bool,
        load: StrokeState,
        dt: f64,
    ) -> (ControllerOutput, MotorOutput, InverterLosses, Option<DcBusOutput>) {
        let n = self.electrical_substeps;
        let rotor_inertia = self.motor.rotor_inertia_kg_m2();
        if n == 1 {
            let control = self.control(input.demand, enabled, load, self.shaft, dt);
            let (motor, inverter, bus) =
                self.electrical_step(input.demand, enabled, control.torque_demand_n_m, self.shaft, dt);
            self.coupling = self.transmission.couple(motor.torque_n_m, rotor_inertia, self.shaft, load);
            return (control, motor, inverter, bus);
        }
        let h = dt / f64::from(n);
        let rigid = matches!(self.transmission, TransmissionModel::Rigid(_));
        let mut means = StepMeans::default();
        let mut control = ControllerOutput::default();
        let (mut limited, mut stick_loss_j) = (false, 0.0);
        let start = self.shaft;
        for j in 0..n {
            let tau = f64::from(j) * h;
            let at = self.extrapolate(load, tau);
            if rigid {
                self.shaft = ShaftState { angle_rad: start.angle_rad + start.speed_rad_s * tau, ..start };
            }
            let shaft = self.shaft;
            control = self.control(input.demand, enabled, at, shaft, h);
            limited |= control.limited;
            let (m, i, b) = self.electrical_step(input.demand, enabled, control.torque_demand_n_m, shaft, h);
            let c = self.transmission.couple(m.torque_n_m, rotor_inertia, shaft, at);
            if !rigid {
                let next = self.extrapolate(load, tau + h);
                self.shaft = self.transmission.advance(&c, m.torque_n_m, rotor_inertia, shaft, next, h);
                stick_loss_j += self.transmission.last_step_extra_loss_j();
            }
            means.add(&m, &i, b, &c);
        }
        if rigid {
            self.shaft = start;
        }
        let (motor, inverter, bus, mut coupling) = means.finish(n);
        coupling.loss_power_w += stick_loss_j / dt;
        self.coupling = coupling;
        control.limited = limited;
        (control, motor, inverter, bus)
    }

    /// The load's motion `tau` into a physics step that starts at `load`, at the
    /// acceleration of the step before.
    #[inline]
    fn extrapolate(&self, load: StrokeState, tau: f64) -> StrokeState {
        let a = self.stroke_accel_m_s2;
        StrokeState {
            stroke_m: load.stroke_m + (load.stroke_rate_m_s + 0.5 * a * tau) * tau,
            stroke_rate_m_s: load.stroke_rate_m_s + a * tau,
        }
    }

    /// The controller's step of `dt` on the measured load and shaft motion (bypassed by a
    /// board's torque or voltage demand, idle while the drive is disabled: torque off or a
    /// trip latched).
    #[inline]
    fn control(
        &mut self,
        demand: EmaDemand,
        enabled: bool,
        load: StrokeState,
        shaft: ShaftState,
        dt: f64,
    ) -> ControllerOutput {
        let idle = ControllerOutput { torque_demand_n_m: 0.0, speed_ref_rad_s: 0.0, limited: false };
        match demand {
            _ if !enabled => idle,
            EmaDemand::Stroke { stroke_m } => self.controller.step(
                ControllerInput {
                    stroke_cmd_m: stroke_m,
                    stroke_m: load.stroke_m,
                    motor_speed_rad_s: shaft.speed_rad_s,
                },
                dt,
            ),
            EmaDemand::MotorTorque { torque_n_m } => {
                ControllerOutput { torque_demand_n_m: torque_n_m, speed_ref_rad_s: 0.0, limited: false }
            }
            EmaDemand::VoltageDq { .. } | EmaDemand::VoltageAbc { .. } => idle,
        }
    }

    /// One electrical step of `dt` at the shaft motion `shaft`: the drive's (or the
    /// board's) feed on the bus it measures, the motor's windings, the inverter's losses,
    /// and the bus that feeds them (`None` for the torque-fed drives).
    #[inline]
    fn electrical_step(
        &mut self,
        demand: EmaDemand,
        enabled: bool,
        torque_demand_n_m: f64,
        shaft: ShaftState,
        dt: f64,
    ) -> (MotorOutput, InverterLosses, Option<DcBusOutput>) {
        if let Some(DcBusModel::Link(link)) = &self.bus {
            // The drive measures its bus: its modulator, voltage limit and losses follow it.
            let v = link.voltage_v().max(1e-6);
            self.pde.set_dc_bus_voltage(v);
            if let Some(inv) = &mut self.inverter {
                inv.set_dc_bus_voltage(v);
            }
        }
        let pole_pairs = self.motor.pole_pairs();
        let feed = match (enabled, demand, pole_pairs) {
            _ if self.faults.winding_short && pole_pairs.is_some() => DriveOutput::PhaseVoltages { volts: [0.0; 3] },
            (true, EmaDemand::VoltageDq { volts_dq }, Some(pole_pairs)) => DriveOutput::PhaseVoltages {
                volts: crate::dq::dq_to_abc_at(volts_dq, (pole_pairs * shaft.angle_rad).sin_cos()),
            },
            (true, EmaDemand::VoltageAbc { volts_abc }, Some(_)) => DriveOutput::PhaseVoltages { volts: volts_abc },
            _ => self.pde.step(torque_demand_n_m, self.motor.feedback(shaft), dt),
        };
        let motor = self.motor.step(feed, shaft, dt);
        let inverter = match (&self.inverter, feed) {
            (Some(inv), DriveOutput::PhaseVoltages { volts }) => inv.losses(motor.phase_currents_a, volts),
            _ => InverterLosses::default(),
        };
        // The inverter draws the motor's terminal power and its own losses from the bus.
        let bus = self.bus.as_mut().map(|b| b.step(motor.electrical_power_w + inverter.total_w, dt));
        (motor, inverter, bus)
    }

    /// Electrical steps per physics step (1: single rate). The controller, the drive, the
    /// windings, the inverter, the screw's coupling and a compliant screw's rotor take that
    /// many equal steps in each [`Ema::drive`] (see `actuate`); the load, a rigid screw's
    /// rotor and the thermal network one.
    pub fn electrical_substeps(&self) -> u32 {
        self.electrical_substeps
    }

    /// Set the electrical steps per physics step (at least 1).
    pub fn set_electrical_substeps(&mut self, n: u32) {
        self.electrical_substeps = n.max(1);
    }

    /// Second half: the load's stroke acceleration during the step and its motion at the end.
    pub fn complete(&mut self, stroke_accel_m_s2: f64, load_after: StrokeState, dt: f64) {
        let rotor_inertia = self.motor.rotor_inertia_kg_m2();
        let torque = self.out.motor_torque_n_m;
        let split = self.electrical_substeps > 1;
        // Split, a compliant screw's rotor has taken its steps in `actuate` (and its stick
        // losses are in the coupling's); a rigid screw's follows the load here.
        let mut extra_loss_j = 0.0;
        if !split || matches!(self.transmission, TransmissionModel::Rigid(_)) {
            self.shaft = self.transmission.advance(&self.coupling, torque, rotor_inertia, self.shaft, load_after, dt);
            extra_loss_j = self.transmission.last_step_extra_loss_j();
        }
        self.out.force_n = self.coupling.port.force_at(stroke_accel_m_s2);
        self.stroke_accel_m_s2 = stroke_accel_m_s2;
        self.out.transmission_loss_w = self.coupling.loss_power_w + extra_loss_j / dt;
        self.out.stroke_m = load_after.stroke_m;
        self.out.stroke_rate_m_s = load_after.stroke_rate_m_s;
        self.out.motor_angle_rad = self.shaft.angle_rad;
        self.out.motor_speed_rad_s = self.shaft.speed_rad_s;
    }

    /// Kinetic energy of the rotor, J (for a rigid screw it is also counted by the load's
    /// solver through the reflected mass).
    pub fn rotor_kinetic_energy_j(&self) -> f64 {
        0.5 * self.motor.rotor_inertia_kg_m2() * self.shaft.speed_rad_s * self.shaft.speed_rad_s
    }

    /// Elastic energy stored in the transmission for the given load motion, J.
    pub fn stored_energy_j(&self, load: StrokeState) -> f64 {
        self.transmission.stored_energy_j(self.shaft, load)
    }

    /// Fastest rate the step size must resolve against a load of mass `load_mass_kg` along
    /// the stroke when the drive runs at the physics step (single rate), rad/s (0 when
    /// none), and what sets it: the faster of [`Ema::step_rates`]'s two.
    pub fn fastest_rate_rad_s(&self, load_mass_kg: f64) -> (f64, &'static str) {
        let r = self.step_rates(load_mass_kg);
        if r.electrical.0 > r.mechanical.0 {
            r.electrical
        } else {
            r.mechanical
        }
    }

    /// The fastest rates each step must resolve against a load of mass `load_mass_kg` along
    /// the stroke, rad/s (0 when none), with what sets them. The electrical step: the
    /// drive's sampled current loop or PWM carrier. The physics step: the transmission's
    /// highest natural frequency and the controller's speed loop (its gain over the inertia
    /// the rotor moves at once: the whole reflected load through a rigid screw, the rotor
    /// alone on a compliant one), sampled at the physics step.
    pub fn step_rates(&self, load_mass_kg: f64) -> StepRates {
        let rotor = self.motor.rotor_inertia_kg_m2();
        let mode = (self.transmission.highest_frequency_rad_s(rotor, load_mass_kg), "transmission mode");
        let moved = match self.transmission {
            TransmissionModel::Rigid(_) => {
                let n = self.transmission.ratio_rad_per_m();
                rotor + (load_mass_kg + self.transmission.load_side_mass_kg()) / (n * n)
            }
            TransmissionModel::Compliant(_) => rotor,
        };
        let speed_loop = (self.controller.gains().speed_p / moved, "speed loop sampled at the step");
        StepRates {
            electrical: self.pde.fastest_rate_rad_s(),
            mechanical: if speed_loop.0 > mode.0 { speed_loop } else { mode },
        }
    }

    /// Energy stored in the DC link's capacitor, J (0 for an ideal source).
    pub fn dc_bus_stored_energy_j(&self) -> f64 {
        self.bus.as_ref().map_or(0.0, DcBus::stored_energy_j)
    }

    /// Energy stored in the motor (windings' magnetic energy, cogging potential), J.
    pub fn motor_stored_energy_j(&self) -> f64 {
        self.motor.stored_energy_j(self.shaft)
    }

    /// The latest outputs.
    pub fn outputs(&self) -> EmaOutputs {
        self.out
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::params::{
        ControllerParams, FieldOrientedDriveParams, MotorParams, PdeParams, PwmDriveParams, RawMotorParams,
        RawPdeParams, RawTransmissionParams, TorqueSourceParams, TransmissionParams,
    };

    /// Level 3 of a dq motor record: the same machine with the test losses.
    fn with_losses(motor: &MotorParams) -> MotorParams {
        MotorParams::L3 { machine: *motor.machine().unwrap(), losses: crate::motor::tests::losses() }
    }

    /// PDE level 4 on a level-3 record's loops: 20 kHz, 1 µs dead time, compensated.
    fn switched(pde: &PdeParams) -> PdeParams {
        PdeParams::L4(PwmDriveParams {
            current_loops: *pde.current_loops().unwrap(),
            carrier_frequency_hz: 20e3,
            dead_time_s: 1e-6,
            dead_time_compensation: true,
        })
    }

    fn params() -> EmaParams {
        EmaParams {
            controller: ControllerParams {
                natural_frequency_rad_s: 30.0,
                damping_ratio: 0.7,
                third_pole_ratio: 1.0,
                speed_limit_rad_s: 600.0,
                torque_limit_n_m: 15.0,
            },
            pde: PdeParams::L1,
            motor: MotorParams::L1(TorqueSourceParams { rotor_inertia_kg_m2: 1.5e-4 }),
            transmission: TransmissionParams::L1 { lead_m: 0.005 },
            thermal: None,
            inverter: None,
            dc_bus: None,
            protection: None,
        }
    }

    /// Disabled, the actuator produces no torque whatever the error (the load is free: here
    /// a free mass keeps its speed); enabled again, it resumes from an empty integrator and
    /// pulls toward the command.
    #[test]
    fn a_disabled_actuator_produces_no_torque_and_restarts_cleanly() {
        let mut ema = Ema::new(&params(), 100.0).unwrap();
        let load = StrokeState { stroke_m: 0.0, stroke_rate_m_s: 0.01 };
        ema.reset_to(load);
        let disabled = EmaInput { torque_enabled: false, ..EmaInput::stroke(0.02) };
        for _ in 0..100 {
            let port = ema.drive(&disabled, load, 1e-4);
            assert_eq!(ema.outputs().torque_demand_n_m, 0.0);
            assert_eq!(ema.outputs().motor_torque_n_m, 0.0);
            // The rigid screw passes only the rotor's inertia (no motor torque).
            assert_eq!(port.force_n, 0.0, "{port:?}");
            ema.complete(0.0, load, 1e-4);
        }
        assert!(!ema.torque_enabled());
        ema.drive(&EmaInput::stroke(0.02), load, 1e-4);
        let demand = ema.outputs().torque_demand_n_m;
        assert!(demand > 0.0, "enabled again, it pushes toward the command: {demand}");
    }

    /// Shorted terminals on a dq motor turning at a held speed: the steady short-circuit
    /// currents of `0 = R·i_d − ω_e·L_q·i_q`, `0 = R·i_q + ω_e·(L_d·i_d + ψ)` give the braking
    /// torque `1.5·p·(ψ·i_q + (L_d − L_q)·i_d·i_q)`.
    #[test]
    fn a_winding_short_brakes_with_the_short_circuit_torque() {
        let mut p = params();
        p.motor = RawMotorParams {
            level: 2,
            rotor_inertia_kg_m2: 1.5e-4,
            pole_pairs: Some(3),
            stator_resistance_ohm: Some(0.2),
            d_inductance_h: Some(0.8e-3),
            q_inductance_h: Some(1.0e-3),
            flux_linkage_wb: Some(0.06),
            ..Default::default()
        }
        .typed();
        p.pde = RawPdeParams {
            level: 3,
            current_loop_bandwidth_rad_s: Some(1800.0),
            dc_bus_voltage_v: Some(270.0),
            ..Default::default()
        }
        .typed();
        let mut ema = Ema::new(&p, 100.0).unwrap();
        let rate = 0.02; // m/s: 2π/0.005·0.02 = 25 rad/s at the motor
        let mut load = StrokeState { stroke_m: 0.0, stroke_rate_m_s: rate };
        ema.reset_to(load);
        let shorted = EmaInput {
            torque_enabled: false,
            line_faults: LineFaults { winding_short: true, ..LineFaults::default() },
            ..EmaInput::stroke(0.0)
        };
        let dt = 1e-5;
        for _ in 0..10_000 {
            ema.drive(&shorted, load, dt);
            let after = StrokeState { stroke_m: load.stroke_m + rate * dt, stroke_rate_m_s: rate };
            ema.complete(0.0, after, dt);
            load = after;
        }
        let (r, ld, lq, psi, pp) = (0.2, 0.8e-3, 1.0e-3, 0.06, 3.0);
        let w_e = pp * rate * std::f64::consts::TAU / 0.005;
        let den = r * r + w_e * w_e * ld * lq;
        let iq = -w_e * psi * r / den;
        let id = -w_e * w_e * lq * psi / den;
        let torque = 1.5 * pp * (psi * iq + (ld - lq) * id * iq);
        let got = ema.outputs().motor_torque_n_m;
        assert!(torque < -0.1, "a real brake: {torque}");
        assert!((got / torque - 1.0).abs() < 0.01, "{got} vs {torque}");
    }

    /// Minimal complex arithmetic for the closed-form step response.
    #[derive(Clone, Copy)]
    struct C(f64, f64);
    impl C {
        fn mul(self, o: C) -> C {
            C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
        }
        fn div(self, o: C) -> C {
            let d = o.0 * o.0 + o.1 * o.1;
            C((self.0 * o.0 + self.1 * o.1) / d, (self.1 * o.0 - self.0 * o.1) / d)
        }
        fn add(self, o: C) -> C {
            C(self.0 + o.0, self.1 + o.1)
        }
        fn exp(self) -> C {
            let m = self.0.exp();
            C(m * self.1.cos(), m * self.1.sin())
        }
    }

    /// Unit-step response of ((ω²+2ζωp)s + ω²p)/((s+p)(s²+2ζωs+ω²)) by partial fractions.
    fn closed_form_step(w: f64, z: f64, p: f64, t: f64) -> f64 {
        let b1 = w * w + 2.0 * z * w * p;
        let b0 = w * w * p;
        let wd = w * (1.0 - z * z).sqrt();
        let poles = [C(-p, 0.0), C(-z * w, wd), C(-z * w, -wd)];
        let mut y = C(1.0, 0.0);
        for (k, &sk) in poles.iter().enumerate() {
            let mut denom = sk; // the 1/s of the step
            for (j, &sj) in poles.iter().enumerate() {
                if j != k {
                    denom = denom.mul(C(sk.0 - sj.0, sk.1 - sj.1));
                }
            }
            let residue = C(b1 * sk.0 + b0, b1 * sk.1).div(denom);
            y = y.add(residue.mul(C(sk.0 * t, sk.1 * t).exp()));
        }
        y.0
    }

    /// One step of an actuator pushing a free mass along its stroke (semi-implicit Euler,
    /// as the stand does), the port's rigid mass (reflected rotor or screw) included.
    fn step_on_mass(ema: &mut Ema, load: &mut StrokeState, load_mass: f64, cmd: f64, dt: f64) {
        step_input_on_mass(ema, load, load_mass, &EmaInput::stroke(cmd), dt);
    }

    /// [`step_on_mass`] with any input.
    fn step_input_on_mass(ema: &mut Ema, load: &mut StrokeState, load_mass: f64, input: &EmaInput, dt: f64) {
        let port = ema.drive(input, *load, dt);
        let accel = port.force_n / (load_mass + port.rigid_mass_kg);
        load.stroke_rate_m_s += accel * dt;
        load.stroke_m += load.stroke_rate_m_s * dt;
        ema.complete(accel, *load, dt);
    }

    /// Drive a pure mass on the stroke (rigid screw, semi-implicit Euler).
    fn simulate(load_mass: f64, step_m: f64, dt: f64, t_end: f64, mut each: impl FnMut(f64, EmaOutputs)) {
        let mut ema = Ema::new(&params(), load_mass).unwrap();
        let mut load = StrokeState::default();
        ema.reset_to(load);
        let steps = (t_end / dt).round() as usize;
        for i in 0..steps {
            step_on_mass(&mut ema, &mut load, load_mass, step_m, dt);
            each((i + 1) as f64 * dt, ema.outputs());
        }
    }

    #[test]
    fn small_step_follows_the_imposed_third_order_response() {
        // 1 mm: far from the speed and torque limits.
        let step = 0.001;
        let mut worst = 0.0f64;
        simulate(150.0, step, 1e-5, 0.6, |t, out| {
            let expected = step * closed_form_step(30.0, 0.7, 30.0, t);
            worst = worst.max((out.stroke_m - expected).abs());
            assert!(!out.limited);
        });
        assert!(worst < 0.002 * step, "worst deviation {worst} m");
    }

    #[test]
    fn large_step_is_rate_limited_by_the_speed_limit() {
        let ratio = 2.0 * std::f64::consts::PI / 0.005;
        let mut peak_rate = 0.0f64;
        simulate(150.0, 0.04, 1e-5, 0.5, |_, out| peak_rate = peak_rate.max(out.stroke_rate_m_s));
        let limit = 600.0 / ratio;
        assert!((peak_rate - limit).abs() < 0.01 * limit, "peak {peak_rate} m/s, limit {limit} m/s");
    }

    #[test]
    fn force_balances_motor_torque_less_rotor_acceleration() {
        let ratio = 2.0 * std::f64::consts::PI / 0.005;
        simulate(150.0, 0.001, 1e-5, 0.05, |_, out| {
            // Rigid screw: F = N·τ − J·N²·a and a = F/m_load, so F = N·τ·m/(m + J N²).
            let m = 150.0;
            let jn2 = 1.5e-4 * ratio * ratio;
            let expected = ratio * out.motor_torque_n_m * m / (m + jn2);
            assert!((out.force_n - expected).abs() < 1e-9 * expected.abs().max(1.0));
            assert!((out.motor_speed_rad_s - ratio * out.stroke_rate_m_s).abs() < 1e-9);
        });
    }

    #[test]
    fn incompatible_levels_are_refused() {
        let mut p = params();
        p.pde = PdeParams::L3(FieldOrientedDriveParams {
            current_loop_bandwidth_rad_s: 1.0,
            dc_bus_voltage_v: 1.0,
            current_limit_a: None,
            field_weakening: false,
        });
        let err = Ema::new(&p, 1.0).unwrap_err();
        assert!(err.field.starts_with("pde"), "{err}");
    }

    fn compliant(level: u8) -> EmaParams {
        let mut p = params();
        p.transmission = RawTransmissionParams {
            level,
            lead_m: 0.005,
            efficiency: (level == 2).then_some(0.85),
            stiffness_n_per_m: Some(5.0e7),
            damping_n_s_per_m: Some(2.0e3),
            viscous_friction_n_s_per_m: (level >= 3).then_some(500.0),
            screw_mass_kg: (level >= 3).then_some(2.0),
            coulomb_friction_n: (level >= 4).then_some(200.0),
            breakaway_friction_n: (level >= 4).then_some(300.0),
            stribeck_velocity_m_s: (level >= 4).then_some(0.002),
            efficiency_direct: (level >= 5).then_some(0.9),
            efficiency_back: (level >= 5).then_some(0.8),
            backlash_m: (level >= 6).then_some(30e-6),
            preload_stiffness_n_per_m: (level >= 6).then_some(1.0e6),
        }
        .typed();
        p
    }

    /// The step must resolve the speed loop (its gain over the inertia it moves at once) and
    /// the chain's dampers, not only the springs: a fast, heavily damped tuning or a damper far
    /// stiffer than its spring sets the fastest rate, by name.
    #[test]
    fn the_fastest_rate_counts_the_speed_loop_and_the_dampers() {
        let load = 150.0;
        let (rate, what) = Ema::new(&params(), load).unwrap().fastest_rate_rad_s(load);
        // Rigid screw: the loop moves rotor and load together, 2ζω + kω = 72 rad/s.
        assert!((rate - 72.0).abs() < 1e-9 && what.contains("speed loop"), "{rate} {what}");
        let mut fast = params();
        fast.controller = ControllerParams {
            natural_frequency_rad_s: 1e3,
            damping_ratio: 10.0,
            third_pole_ratio: 10.0,
            ..fast.controller
        };
        let (rate, what) = Ema::new(&fast, load).unwrap().fastest_rate_rad_s(load);
        assert!((rate - 3e4).abs() < 1e-6 && what.contains("speed loop"), "{rate} {what}");
        let mut damped = compliant(3);
        if let TransmissionParams::L3 { compliance, .. } = &mut damped.transmission {
            compliance.damping_n_s_per_m = 1e7;
        }
        let ema = Ema::new(&damped, load).unwrap();
        let (rate, what) = ema.fastest_rate_rad_s(load);
        let rotor_mass = 1.5e-4 * ema.ratio_rad_per_m().powi(2);
        let expected = 1e7 * (1.0 / rotor_mass + 1.0 / (load + 2.0));
        assert!((rate / expected - 1.0).abs() < 1e-12 && what == "transmission mode", "{rate} {what}");
    }

    /// A compliant actuator on a free mass (semi-implicit Euler, like the stand), with an
    /// energy ledger: motor work in = kinetic + elastic energy change + losses.
    fn energy_ledger(p: &EmaParams, load_mass: f64, dt: f64, t_end: f64) -> (f64, f64, f64) {
        let mut ema = Ema::new(p, load_mass).unwrap();
        let mut load = StrokeState::default();
        ema.reset_to(load);
        let moved =
            load_mass + p.transmission.compliant_screw().and_then(|s| s.viscous).map_or(0.0, |v| v.screw_mass_kg);
        let mut work_in = 0.0;
        let mut losses = 0.0;
        let steps = (t_end / dt).round() as usize;
        for i in 0..steps {
            // A doublet: out 5 mm, back to -3 mm.
            let cmd = if (i as f64) * dt < t_end / 2.0 { 0.005 } else { -0.003 };
            let speed_before = ema.shaft.speed_rad_s;
            step_on_mass(&mut ema, &mut load, load_mass, cmd, dt);
            let out = ema.outputs();
            work_in += out.motor_torque_n_m * 0.5 * (speed_before + ema.shaft.speed_rad_s) * dt;
            losses += out.transmission_loss_w * dt;
        }
        let kinetic = ema.rotor_kinetic_energy_j() + 0.5 * moved * load.stroke_rate_m_s.powi(2);
        let stored = ema.stored_energy_j(load);
        (work_in, kinetic + stored, losses)
    }

    #[test]
    fn compliant_levels_close_their_energy_balance() {
        for level in [2u8, 3, 4, 5, 6] {
            let (work_in, stored, losses) = energy_ledger(&compliant(level), 150.0, 1e-6, 0.4);
            let throughput = work_in.abs().max(losses);
            let residual = work_in - stored - losses;
            assert!(losses > 0.0, "level {level}: no loss accounted");
            assert!(
                residual.abs() < 0.005 * throughput,
                "level {level}: in {work_in} J, stored {stored} J, losses {losses} J"
            );
        }
    }

    /// A 1 mm step on a 150 kg load for 0.6 s: the worst deviation from the designed
    /// closed-form response, and the final stroke.
    fn small_step_against_the_design(p: &EmaParams, dt: f64) -> (f64, f64) {
        let mut ema = Ema::new(p, 150.0).unwrap();
        let mut load = StrokeState::default();
        ema.reset_to(load);
        let mut worst = 0.0f64;
        for i in 0..(0.6 / dt).round() as usize {
            step_on_mass(&mut ema, &mut load, 150.0, 0.001, dt);
            let expected = 0.001 * closed_form_step(30.0, 0.7, 30.0, (i + 1) as f64 * dt);
            worst = worst.max((load.stroke_m - expected).abs());
        }
        (worst, load.stroke_m)
    }

    #[test]
    fn compliant_levels_still_follow_the_designed_response_at_small_amplitude() {
        for level in [2u8, 3] {
            let (worst, final_stroke) = small_step_against_the_design(&compliant(level), 1e-5);
            // The 740 rad/s transmission mode is 25x the loop: a few % of the step at most,
            // more for level 2, whose efficiency loss lowers the loop gain while driving.
            assert!(worst < 0.08 * 0.001, "level {level}: worst deviation {worst} m");
            assert!((final_stroke - 0.001).abs() < 0.01 * 0.001, "level {level}: final {final_stroke}");
        }
    }

    /// Level 2 against a wall (the load held), torque ramped slowly: loading, the screw
    /// drives and passes η·N·τ into the spring (deflection η·N·τ/k); unloading, the spring
    /// drives the rotor back and holds N·τ/η (deflection N·τ/(η·k)).
    #[test]
    fn level_2_efficiency_acts_one_way_when_driving_and_the_other_when_driven() {
        let p = compliant(2);
        let mut t = TransmissionModel::from_params(&p.transmission);
        let n = t.ratio_rad_per_m();
        let (j, dt, eta, k) = (1.5e-4, 1e-6, 0.85, 5.0e7);
        let wall = StrokeState::default();
        let mut shaft = ShaftState::default();
        let mut torque_at = |tau: f64, shaft: &mut ShaftState| {
            let c = t.couple(tau, j, *shaft, wall);
            *shaft = t.advance(&c, tau, j, *shaft, wall, dt);
        };
        let ramp = 500_000;
        for i in 0..=ramp {
            torque_at(0.5 * i as f64 / ramp as f64, &mut shaft);
        }
        let loaded = shaft.angle_rad / n;
        assert!((loaded / (eta * n * 0.5 / k) - 1.0).abs() < 0.02, "loading: {loaded}");
        for i in 0..=ramp {
            torque_at(0.5 - 0.25 * i as f64 / ramp as f64, &mut shaft);
        }
        let unloaded = shaft.angle_rad / n;
        assert!((unloaded / (n * 0.25 / (eta * k)) - 1.0).abs() < 0.02, "unloading: {unloaded}");
    }

    /// Level 4 on a free 150 kg load, motor torque ramped from zero: the nut does not move
    /// at all (no creep) until N·τ reaches the breakaway force, then it slides.
    #[test]
    fn level_4_sticks_exactly_until_the_breakaway_force() {
        let p = compliant(4);
        let mut t = TransmissionModel::from_params(&p.transmission);
        let n = t.ratio_rad_per_m();
        let (j, dt) = (1.5e-4, 1e-6);
        let mut shaft = ShaftState::default();
        let load = StrokeState::default();
        let ramp_rate = 1.0; // N·m/s: slow against every time constant here
        let mut breakaway_torque = None;
        for i in 0..1_000_000 {
            let tau = ramp_rate * i as f64 * dt;
            let c = t.couple(tau, j, shaft, load);
            shaft = t.advance(&c, tau, j, shaft, load, dt);
            if shaft.speed_rad_s != 0.0 {
                breakaway_torque = Some(tau);
                break;
            }
            assert_eq!(shaft.angle_rad, 0.0, "crept at τ = {tau}");
        }
        let expected = 300.0 / n;
        let got = breakaway_torque.expect("never broke away");
        assert!((got / expected - 1.0).abs() < 0.001, "{got} vs {expected} N·m");
    }

    #[test]
    fn level_4_holds_a_load_below_breakaway_for_good() {
        let p = compliant(4);
        let mut t = TransmissionModel::from_params(&p.transmission);
        let n = t.ratio_rad_per_m();
        let tau = 0.95 * 300.0 / n;
        let mut shaft = ShaftState::default();
        for _ in 0..200_000 {
            let c = t.couple(tau, 1.5e-4, shaft, StrokeState::default());
            shaft = t.advance(&c, tau, 1.5e-4, shaft, StrokeState::default(), 1e-5);
        }
        assert_eq!(shaft, ShaftState::default());
    }

    /// Level 5 without dry friction, slow ramps against a wall: the spring carries η_d·N·τ
    /// while the motor drives and N·τ/η_b while the load drives it back.
    #[test]
    fn level_5_has_distinct_direct_and_back_driving_efficiencies() {
        let mut p = compliant(5);
        if let TransmissionParams::L5 { dry_friction, .. } = &mut p.transmission {
            dry_friction.coulomb_friction_n = 0.0;
            dry_friction.breakaway_friction_n = 0.0;
        }
        let mut t = TransmissionModel::from_params(&p.transmission);
        let n = t.ratio_rad_per_m();
        let (j, dt, k) = (1.5e-4, 1e-6, 5.0e7);
        let wall = StrokeState::default();
        let mut shaft = ShaftState::default();
        let ramp = 500_000;
        for i in 0..=ramp {
            let tau = 0.5 * i as f64 / ramp as f64;
            let c = t.couple(tau, j, shaft, wall);
            shaft = t.advance(&c, tau, j, shaft, wall, dt);
        }
        let loaded = shaft.angle_rad / n;
        assert!((loaded / (0.9 * n * 0.5 / k) - 1.0).abs() < 0.02, "loading: {loaded}");
        for i in 0..=ramp {
            let tau = 0.5 - 0.25 * i as f64 / ramp as f64;
            let c = t.couple(tau, j, shaft, wall);
            shaft = t.advance(&c, tau, j, shaft, wall, dt);
        }
        let unloaded = shaft.angle_rad / n;
        assert!((unloaded / (n * 0.25 / (0.8 * k)) - 1.0).abs() < 0.02, "unloading: {unloaded}");
    }

    /// Level 6 with free play (no preload spring): moving the nut against a held load, the
    /// force stays exactly zero over a travel equal to the backlash, then rises at k.
    #[test]
    fn level_6_dead_band_equals_the_backlash() {
        let mut p = compliant(6);
        if let TransmissionParams::L6 { backlash, .. } = &mut p.transmission {
            backlash.preload_stiffness_n_per_m = 0.0;
        }
        let t = TransmissionModel::from_params(&p.transmission);
        let n = t.ratio_rad_per_m();
        let backlash = 30e-6;
        let step = 1e-8;
        let mut zero_band = 0.0;
        let mut x = -60e-6;
        while x <= 60e-6 {
            let shaft = ShaftState { angle_rad: x * n, speed_rad_s: 0.0 };
            let force = t.couple(0.0, 1.5e-4, shaft, StrokeState::default()).port.force_n;
            if force == 0.0 {
                zero_band += step;
            }
            if x > backlash {
                // Beyond the play: the contact spring, k·(x − b/2).
                assert!((force - 5.0e7 * (x - backlash / 2.0)).abs() < 1e-6, "{x}: {force}");
            }
            x += step;
        }
        assert!((zero_band - backlash).abs() <= 2.0 * step, "dead band {zero_band} m vs backlash {backlash} m");
    }

    pub(crate) fn electric_for(transmission_level: u8) -> EmaParams {
        electric(transmission_level)
    }

    fn electric(transmission_level: u8) -> EmaParams {
        let mut p = if transmission_level == 1 { params() } else { compliant(transmission_level) };
        p.pde = RawPdeParams {
            level: 3,
            current_loop_bandwidth_rad_s: Some(2000.0),
            dc_bus_voltage_v: Some(270.0),
            ..RawPdeParams::default()
        }
        .typed();
        p.motor = RawMotorParams { flux_linkage_wb: Some(0.06), ..crate::motor::tests::salient() }.typed();
        p
    }

    /// A board's phase voltages are the motor's terminal voltages: feeding each step the
    /// inverse Park transform of a dq demand at that step's rotor angle (the transform's
    /// definition: v_a = v_d·cos θ_e − v_q·sin θ_e, and b, c at ∓120°) moves the actuator
    /// exactly as the dq demand does.
    #[test]
    fn phase_voltage_demands_are_the_terminal_voltages() {
        let p = electric(1);
        let pole_pairs = f64::from(p.motor.pole_pairs().unwrap());
        let (mut by_dq, mut by_phase) = (Ema::new(&p, 150.0).unwrap(), Ema::new(&p, 150.0).unwrap());
        let (mut load_dq, mut load_phase) = (StrokeState::default(), StrokeState::default());
        by_dq.reset_to(load_dq);
        by_phase.reset_to(load_phase);
        let v_dq = [2.0, 30.0];
        let by_dq_input = EmaInput { demand: EmaDemand::VoltageDq { volts_dq: v_dq }, ..EmaInput::stroke(0.0) };
        let mut moved = 0.0f64;
        for k in 0..20_000 {
            let theta_e = pole_pairs * by_phase.outputs().motor_angle_rad;
            let third = std::f64::consts::TAU / 3.0;
            let phase = |shift: f64| v_dq[0] * (theta_e - shift).cos() - v_dq[1] * (theta_e - shift).sin();
            let volts_abc = [phase(0.0), phase(third), phase(-third)];
            let by_phase_input = EmaInput { demand: EmaDemand::VoltageAbc { volts_abc }, ..EmaInput::stroke(0.0) };
            step_input_on_mass(&mut by_dq, &mut load_dq, 150.0, &by_dq_input, 1e-5);
            step_input_on_mass(&mut by_phase, &mut load_phase, 150.0, &by_phase_input, 1e-5);
            let (a, b) = (by_dq.outputs(), by_phase.outputs());
            let scale = 1.0 + a.stroke_m.abs() * 1e3 + a.motor_speed_rad_s.abs();
            assert!((a.stroke_m - b.stroke_m).abs() * 1e3 < 1e-9 * scale, "step {k}");
            assert!((a.motor_speed_rad_s - b.motor_speed_rad_s).abs() < 1e-9 * scale, "step {k}");
            for j in 0..3 {
                assert!((a.phase_currents_a[j] - b.phase_currents_a[j]).abs() < 1e-9 * (1.0 + a.motor_current_a));
            }
            moved = moved.max(a.stroke_m.abs());
        }
        assert!(moved > 1e-3, "the demand moved the actuator ({moved} m)");
    }

    /// PDE 3 / motor 2 / rigid screw: the current loop (2000 rad/s) is far faster than the
    /// stroke loop (30 rad/s), so the stroke still follows the designed response closely.
    #[test]
    fn the_dq_chain_follows_the_designed_stroke_response() {
        let (worst, _) = small_step_against_the_design(&electric(1), 1e-5);
        assert!(worst < 0.03 * 0.001, "worst deviation {worst} m");
    }

    /// PDE 3 / motor 2 / transmission 6: electrical energy in = kinetic + elastic + magnetic
    /// energy + copper and transmission losses, within 0.5%.
    #[test]
    fn the_dq_chain_closes_its_energy_balance() {
        let mut with_losses = electric(6);
        with_losses.motor = self::with_losses(&with_losses.motor);
        for p in [electric(6), with_losses] {
            dq_chain_energy_balance(&p);
        }
    }

    /// The same balance with PDE 4: the switched leg voltages feed the motor through their
    /// step means, and the (ideal) inverter loses nothing, so the motor terminals' energy is
    /// the DC bus's.
    #[test]
    fn the_pwm_chain_closes_its_energy_balance() {
        let mut p = electric(6);
        p.motor = with_losses(&p.motor);
        p.pde = switched(&p.pde);
        dq_chain_energy_balance(&p);
    }

    /// PDE 4 / motor 2 / rigid screw follows the designed stroke response as closely as PDE 3:
    /// the switching ripple averages out in the mechanics.
    #[test]
    fn the_pwm_chain_follows_the_designed_stroke_response() {
        let mut p = electric(1);
        p.pde = switched(&p.pde);
        let (worst, _) = small_step_against_the_design(&p, 1e-6);
        assert!(worst < 0.03 * 0.001, "worst deviation {worst} m");
    }

    fn dq_chain_energy_balance(p: &EmaParams) {
        dq_chain_energy_balance_with_faults(p, |_| LineFaults::default());
    }

    /// [`dq_chain_energy_balance`] with the line faults of step `i` given by `faults(i)`.
    fn dq_chain_energy_balance_with_faults(p: &EmaParams, faults: impl Fn(usize) -> LineFaults) {
        let load_mass = 150.0;
        let moved = load_mass + 2.0;
        let mut ema = Ema::new(p, load_mass).unwrap();
        let mut load = StrokeState::default();
        ema.reset_to(load);
        let initial_stored = ema.motor_stored_energy_j();
        let dt = 1e-6;
        let (mut electrical_in, mut losses) = (0.0, 0.0);
        for i in 0..400_000 {
            let cmd = if i < 200_000 { 0.005 } else { -0.003 };
            let input = EmaInput { line_faults: faults(i), ..EmaInput::stroke(cmd) };
            step_input_on_mass(&mut ema, &mut load, load_mass, &input, dt);
            let out = ema.outputs();
            electrical_in += out.electrical_power_w * dt;
            losses += (out.motor_loss_w + out.transmission_loss_w) * dt;
        }
        let stored = ema.rotor_kinetic_energy_j()
            + 0.5 * moved * load.stroke_rate_m_s.powi(2)
            + ema.stored_energy_j(load)
            + ema.motor_stored_energy_j()
            - initial_stored;
        let residual = electrical_in - stored - losses;
        assert!(losses > 0.0);
        assert!(
            residual.abs() < 0.005 * electrical_in.abs().max(losses),
            "in {electrical_in} J, stored {stored} J, losses {losses} J"
        );
    }

    /// Phase b open from 50 ms to 150 ms of a doublet: the open phase carries exactly no
    /// current and the other two exactly opposite ones in every step, at each drive level
    /// that feeds phase voltages (PDE 3 on motor 2 and 3, PDE 4 switching at 20 kHz, and the
    /// ideal dq→abc path a `drive_voltage` board uses), the loop still carries current and
    /// the motor torque; once reconnected, phase b carries current again.
    #[test]
    fn an_open_phase_carries_no_current_at_every_voltage_fed_drive_level() {
        let mut level_3 = electric(1);
        level_3.motor = with_losses(&level_3.motor);
        let mut pwm = level_3.clone();
        pwm.pde = switched(&pwm.pde);
        let cases = [
            ("PDE 3 / motor 2", electric(1), false),
            ("PDE 3 / motor 3", level_3, false),
            ("PDE 4", pwm, false),
            ("dq voltage demand", electric(1), true),
        ];
        for (name, p, voltage_fed) in cases {
            let dt = 1e-6;
            let mut ema = Ema::new(&p, 150.0).unwrap();
            let mut load = StrokeState::default();
            ema.reset_to(load);
            let (open_from, open_to, end) = (50_000, 150_000, 200_000);
            let (mut loop_peak, mut torque_peak, mut b_after) = (0.0f64, 0.0f64, 0.0f64);
            for k in 0..end {
                let open = (open_from..open_to).contains(&k);
                let line_faults = LineFaults { open_phase: open.then_some(Phase::B), ..LineFaults::default() };
                let cmd = if k < 100_000 { 0.003 } else { -0.002 };
                let demand = if voltage_fed {
                    // The board's q voltage steps, so the rotor never settles at its no-load speed.
                    EmaDemand::VoltageDq { volts_dq: [0.0, [20.0, 40.0, -10.0][k * 3 / end]] }
                } else {
                    EmaDemand::Stroke { stroke_m: cmd }
                };
                let input = EmaInput { demand, torque_enabled: true, line_faults };
                step_input_on_mass(&mut ema, &mut load, 150.0, &input, dt);
                let out = ema.outputs();
                let i = out.phase_currents_a;
                if open {
                    assert_eq!(i[1], 0.0, "{name}, step {k}: {i:?}");
                    assert_eq!(i[0], -i[2], "{name}, step {k}: {i:?}");
                    loop_peak = loop_peak.max(i[0].abs());
                    torque_peak = torque_peak.max(out.motor_torque_n_m.abs());
                } else if k >= open_to {
                    b_after = b_after.max(i[1].abs());
                }
            }
            assert!(loop_peak > 1.0 && torque_peak > 0.2, "{name}: loop {loop_peak} A, torque {torque_peak} N·m");
            assert!(b_after > 1.0, "{name}: phase b after reconnecting {b_after} A");
        }
    }

    /// The energy balance of `the_dq_chain_closes_its_energy_balance` and of the PWM chain
    /// (motor 3, transmission 6) with phase a open from 0.1 s to 0.3 s of the doublet: the
    /// loop's terminal energy, copper and core loss, the magnetic energy of the loop and the
    /// current interrupted at the opening (booked as the fault's loss) still balance within 0.5%.
    #[test]
    fn the_dq_and_pwm_chains_close_their_energy_balance_with_a_phase_open() {
        let mut p = electric(6);
        p.motor = with_losses(&p.motor);
        let mut pwm = p.clone();
        pwm.pde = switched(&pwm.pde);
        for p in [p, pwm] {
            dq_chain_energy_balance_with_faults(&p, |i| LineFaults {
                open_phase: (100_000..300_000).contains(&i).then_some(Phase::A),
                ..LineFaults::default()
            });
        }
    }

    /// With i_d held at zero by the drive, the torque is 1.5·p·ψ_m·|i|: the reported current
    /// amplitude follows the torque through that constant (here p = 4, ψ_m = 0.06 Wb).
    #[test]
    fn the_current_amplitude_is_the_torque_over_the_torque_constant() {
        let mut ema = Ema::new(&electric(1), 150.0).unwrap();
        let mut load = StrokeState::default();
        ema.reset_to(load);
        let kt = 1.5 * 4.0 * 0.06;
        let mut checked = 0;
        for _ in 0..20_000 {
            step_on_mass(&mut ema, &mut load, 150.0, 0.002, 1e-5);
            let out = ema.outputs();
            if out.motor_torque_n_m.abs() > 0.5 {
                let expected = out.motor_torque_n_m.abs() / kt;
                assert!(
                    (out.motor_current_a - expected).abs() < 0.02 * expected,
                    "{} A vs {expected} A",
                    out.motor_current_a
                );
                checked += 1;
            }
        }
        assert!(checked > 100, "only {checked} steps above 0.5 N·m");
        let mut level_1 = Ema::new(&params(), 150.0).unwrap();
        let mut load = StrokeState::default();
        level_1.reset_to(load);
        step_on_mass(&mut level_1, &mut load, 150.0, 0.002, 1e-5);
        assert!(level_1.outputs().motor_torque_n_m.abs() > 0.5);
        assert_eq!(level_1.outputs().motor_current_a, 0.0, "a torque source has no windings");
    }

    /// With a thermal network the winding heats under a held torque and its resistance
    /// follows: after each step the motor's resistance is `R_ref·(1 + α·(T − T_ref))` at the
    /// winding's new temperature, and the copper loss (which the motor forms from it) moves
    /// with it; the temperature climbs to `T_amb + P·R_th` of the loss it carries.
    #[test]
    fn the_winding_resistance_follows_its_temperature() {
        use crate::params::{HeatSource, ThermalNodeParams, ThermalParams};
        let mut p = electric(1);
        let r_ref = match p.motor {
            MotorParams::L2(m) | MotorParams::L3 { machine: m, .. } => m.stator_resistance_ohm,
            MotorParams::L1(_) => unreachable!("electric() has windings"),
        };
        let (alpha, r_th) = (3.93e-3, 2.0);
        p.thermal = Some(ThermalParams {
            ambient_temperature_c: 40.0,
            resistance_temperature_coefficient_per_k: alpha,
            resistance_reference_temperature_c: 20.0,
            winding_node: "winding".into(),
            node: vec![ThermalNodeParams {
                name: "winding".into(),
                capacitance_j_per_k: 0.05, // a fast node (τ = 0.1 s), so the test sees it heat
                resistance_k_per_w: r_th,
                to: None,
                heated_by: vec![HeatSource::Copper],
            }],
        });
        let mut ema = Ema::new(&p, 1e9).unwrap(); // a load too heavy to move
        assert_eq!(ema.winding_resistance_ohm(), Some(r_ref), "before any step: as configured");
        let mut load = StrokeState::default();
        let input = EmaInput { demand: EmaDemand::MotorTorque { torque_n_m: 2.0 }, ..EmaInput::stroke(0.0) };
        let dt = 1e-5;
        let mut before = 40.0; // every node starts at the ambient
        let mut settled = (0.0, 0.0); // the copper loss and winding temperature once the current is on
        for k in 0..100_000 {
            if k == 10_000 {
                settled = (ema.out.motor_losses.copper_w, ema.out.winding_temperature_c);
            }
            step_input_on_mass(&mut ema, &mut load, 1e9, &input, dt);
            let t = ema.out.winding_temperature_c;
            let r = ema.winding_resistance_ohm().unwrap();
            let expected = r_ref * (1.0 + alpha * (t - 20.0));
            assert!((r - expected).abs() < 1e-12 * expected, "step {k}: R {r} Ω vs {expected} Ω at {t} °C");
            assert!(t >= before - 1e-12, "the winding cooled under a held torque: {t} after {before} °C");
            before = t;
        }
        let out = ema.out;
        let steady = 40.0 + r_th * out.motor_losses.copper_w;
        assert!(
            (out.winding_temperature_c - steady).abs() < 1e-3 * (steady - 40.0),
            "{} °C vs {steady}",
            out.winding_temperature_c
        );
        // The same current through a hotter winding: the loss grew by the resistance's ratio.
        let ratio = out.motor_losses.copper_w / settled.0;
        let r_ratio = (1.0 + alpha * (out.winding_temperature_c - 20.0)) / (1.0 + alpha * (settled.1 - 20.0));
        assert!(
            out.winding_temperature_c > 45.0 && (ratio / r_ratio - 1.0).abs() < 1e-3,
            "loss ×{ratio}, R ×{r_ratio}"
        );
        assert_eq!((out.thermal_nodes, out.temperatures_c[0]), (1, out.winding_temperature_c));
    }

    /// An inverter node heated by the inverter's losses: at standstill under a held torque
    /// the phase currents are constant and the legs sit near half duty (`v = R·i` is a few
    /// volts of 270), so each leg's loss is `½(V_T + V_D)|i| + ½(r_T + r_D)i²` plus
    /// `f_sw·E·(|i|/I_ref)·(V_dc/V_ref)`, the sum to within the duty's offset; the node
    /// follows at `T_amb + R_th·P`.
    #[test]
    fn the_inverter_heats_its_node() {
        use crate::params::{HeatSource, ThermalNodeParams, ThermalParams};
        let mut p = electric(1);
        let inv = crate::inverter::tests::figures();
        p.inverter = Some(inv);
        p.thermal = Some(ThermalParams {
            ambient_temperature_c: 40.0,
            resistance_temperature_coefficient_per_k: 0.0,
            resistance_reference_temperature_c: 20.0,
            winding_node: "winding".into(),
            node: vec![
                ThermalNodeParams {
                    name: "winding".into(),
                    capacitance_j_per_k: 1.0,
                    resistance_k_per_w: 1.0,
                    to: None,
                    heated_by: vec![HeatSource::Copper],
                },
                ThermalNodeParams {
                    name: "inverter".into(),
                    capacitance_j_per_k: 0.02,
                    resistance_k_per_w: 0.5,
                    to: None,
                    heated_by: vec![HeatSource::Inverter],
                },
            ],
        });
        let mut ema = Ema::new(&p, 1e9).unwrap();
        let mut load = StrokeState::default();
        let input = EmaInput { demand: EmaDemand::MotorTorque { torque_n_m: 3.0 }, ..EmaInput::stroke(0.0) };
        let mut spread = (f64::MAX, f64::MIN);
        for k in 0..200_000 {
            step_input_on_mass(&mut ema, &mut load, 1e9, &input, 1e-5);
            if k >= 190_000 {
                let w = ema.out.inverter_losses.total_w;
                spread = (spread.0.min(w), spread.1.max(w));
            }
        }
        let out = ema.out;
        let i = out.phase_currents_a;
        let per_amp_sw = inv.switching_frequency_hz * (inv.switching_energy_j + inv.recovery_energy_j)
            / inv.reference_current_a
            * (270.0 / inv.reference_voltage_v);
        let by_hand: f64 = i
            .iter()
            .map(|&x| {
                let threshold = 0.5 * (inv.igbt_threshold_v + inv.diode_threshold_v);
                let slope = 0.5 * (inv.igbt_resistance_ohm + inv.diode_resistance_ohm);
                threshold * x.abs() + slope * x * x + per_amp_sw * x.abs()
            })
            .sum();
        let p_inv = out.inverter_losses.total_w;
        // The legs are off half duty by v/V_dc ≈ R·i/270: ~1% of the conduction difference.
        assert!((p_inv / by_hand - 1.0).abs() < 2e-3, "{p_inv} W vs {by_hand} W by hand");
        // The node (τ = 10 ms) follows the loss of the last 0.1 s, which still drifts by 0.2%.
        let t_inv = out.temperatures_c[1];
        assert!(
            40.0 + 0.5 * spread.0 - 1e-9 <= t_inv && t_inv <= 40.0 + 0.5 * spread.1 + 1e-9,
            "{t_inv} °C outside T_amb + R·P for P in {spread:?} W"
        );
        // An inverter needs a voltage-fed drive, and with PDE 4 the carrier's frequency.
        let mut torque_fed = params();
        torque_fed.inverter = Some(inv);
        assert!(torque_fed.validate().unwrap_err().to_string().contains("voltage-fed"));
    }
}

#[cfg(test)]
mod dc_bus_tests {
    use super::*;
    use crate::params::{ChopperParams, DcBusParams, MotorParams};

    /// The high-fidelity chain, PDE 3 / motor 3 / transmission 6 (compliant screw with play,
    /// friction and efficiency), with inverter losses, on a DC link of 0.1 Ω, 2 mF and a
    /// chopper at 275/272 V through 20 Ω.
    pub(crate) fn hifi() -> EmaParams {
        let mut p = super::tests::electric_for(6);
        p.motor = MotorParams::L3 { machine: *p.motor.machine().unwrap(), losses: crate::motor::tests::losses() };
        p.inverter = Some(crate::inverter::tests::figures());
        p.dc_bus = Some(DcBusParams {
            supply_resistance_ohm: 0.1,
            supply_current_limit_a: None,
            capacitance_f: 2e-3,
            chopper: Some(ChopperParams { on_voltage_v: 275.0, off_voltage_v: 272.0, resistance_ohm: 20.0 }),
        });
        p
    }

    /// One step on a free mass (semi-implicit Euler), as the stand does.
    fn step(ema: &mut Ema, load: &mut StrokeState, mass: f64, input: &EmaInput, dt: f64) {
        let port = ema.drive(input, *load, dt);
        let accel = port.force_n / (mass + port.rigid_mass_kg);
        load.stroke_rate_m_s += accel * dt;
        load.stroke_m += load.stroke_rate_m_s * dt;
        ema.complete(accel, *load, dt);
    }

    /// Over a doublet that accelerates and brakes the load (the braking regenerates: the bus
    /// rises above the supply's 270 V and the chopper cuts in), the energy the supply's source
    /// gives is what the chain stores and dissipates, within 0.5%: the supply's resistance,
    /// the capacitor's ½CV², the chopper, the inverter's conduction and switching, the motor's
    /// copper, core, friction and magnet losses, its windings' ½Li² and cogging potential,
    /// the screw's losses and spring, the kinetic energies of rotor and load.
    #[test]
    fn the_power_balance_closes_from_the_supply_to_the_load() {
        power_balance(1);
    }

    /// The same with the multi-rate split, 50 electrical steps of 1 µs in each 50 µs
    /// physics step: the bus, windings and screw at the fine step, the load at the coarse.
    #[test]
    fn the_power_balance_closes_with_the_multi_rate_split() {
        power_balance(50);
    }

    fn power_balance(electrical_substeps: u32) {
        let p = hifi();
        let mass = 150.0;
        let moved = mass + 2.0; // the compliant screw's nut-side mass (transmission 6)
        let mut ema = Ema::new(&p, mass).unwrap();
        ema.set_electrical_substeps(electrical_substeps);
        let mut load = StrokeState::default();
        ema.reset_to(load);
        let initial = ema.motor_stored_energy_j() + ema.dc_bus_stored_energy_j();
        let dt = 1e-6 * f64::from(electrical_substeps);
        let steps = 400_000 / electrical_substeps as usize;
        let (mut source, mut dissipated) = (0.0, 0.0);
        let (mut v_min, mut v_max, mut chopped) = (f64::MAX, f64::MIN, 0.0);
        for i in 0..steps {
            let cmd = if i < steps / 2 { 0.005 } else { -0.003 };
            step(&mut ema, &mut load, mass, &EmaInput::stroke(cmd), dt);
            let o = ema.outputs();
            let b = o.dc_bus;
            source += (b.supply_power_w + b.supply_loss_w) * dt;
            dissipated += (b.supply_loss_w
                + b.chopper_power_w
                + o.inverter_losses.total_w
                + o.motor_loss_w
                + o.transmission_loss_w)
                * dt;
            chopped += b.chopper_power_w * dt;
            v_min = v_min.min(b.voltage_v);
            v_max = v_max.max(b.voltage_v);
        }
        let stored = ema.rotor_kinetic_energy_j()
            + 0.5 * moved * load.stroke_rate_m_s.powi(2)
            + ema.stored_energy_j(load)
            + ema.motor_stored_energy_j()
            + ema.dc_bus_stored_energy_j()
            - initial;
        let residual = source - stored - dissipated;
        // The chopper switches in above 275 V only: its energy shows the regeneration even
        // where the bus is sampled at the end of each physics step, after it cut in.
        assert!(
            v_min < 270.0 && v_max > 274.9 && chopped > 0.1,
            "no sag or regeneration: {v_min}..{v_max} V, chopper {chopped} J"
        );
        assert!(
            residual.abs() < 0.005 * source.abs().max(dissipated),
            "source {source} J, stored {stored} J, dissipated {dissipated} J, residual {residual} J"
        );
    }
}

#[cfg(test)]
mod protection_tests {
    use super::*;
    use crate::params::{DcBusParams, DeratingParams, HeatSource, ProtectionParams, ThermalNodeParams, ThermalParams};

    fn step(ema: &mut Ema, load: &mut StrokeState, mass: f64, input: &EmaInput, dt: f64) {
        let port = ema.drive(input, *load, dt);
        let accel = port.force_n / (mass + port.rigid_mass_kg);
        load.stroke_rate_m_s += accel * dt;
        load.stroke_m += load.stroke_rate_m_s * dt;
        ema.complete(accel, *load, dt);
    }

    fn torque(t: f64) -> EmaInput {
        EmaInput { demand: EmaDemand::MotorTorque { torque_n_m: t }, ..EmaInput::stroke(0.0) }
    }

    /// A demand of 3 N·m asks 8.3 A (K_t = 1.5·4·0.06 N·m/A) of a drive whose board trips at
    /// 5 A: it trips as the current passes 5 A, and the disabled drive brings the current to
    /// zero while the demand stays; the trip holds until the torque enable's rising edge resets
    /// it, and the same demand trips it again.
    #[test]
    fn an_over_current_trips_and_latches_until_reset() {
        let mut p = super::tests::electric_for(1);
        p.protection = Some(ProtectionParams { over_current_a: Some(5.0), ..ProtectionParams::default() });
        let mut ema = Ema::new(&p, 1e9).unwrap();
        let mut load = StrokeState::default();
        let dt = 1e-5;
        let mut tripped_at = None;
        for k in 0..5_000 {
            step(&mut ema, &mut load, 1e9, &torque(3.0), dt);
            let out = ema.outputs();
            match tripped_at {
                None if out.trips.over_current => {
                    assert!(out.motor_current_a > 5.0 && out.motor_current_a < 5.5, "{}", out.motor_current_a);
                    tripped_at = Some(k);
                }
                None => assert!(out.motor_current_a <= 5.0, "no trip at {} A", out.motor_current_a),
                Some(_) => assert!(out.trips.over_current && !out.trips.under_voltage, "the latch let go"),
            }
        }
        assert!(tripped_at.is_some(), "never tripped");
        let out = ema.outputs();
        assert!(out.motor_current_a < 0.05 && out.motor_torque_n_m.abs() < 0.02, "still driving: {out:?}");
        // A fault reset: the enable off for a step, then on.
        step(&mut ema, &mut load, 1e9, &EmaInput { torque_enabled: false, ..torque(3.0) }, dt);
        assert!(ema.outputs().trips.over_current, "reset by the falling edge");
        step(&mut ema, &mut load, 1e9, &torque(3.0), dt);
        assert!(!ema.outputs().trips.any(), "not reset by the rising edge");
        let tripped_again = (0..5_000).any(|_| {
            step(&mut ema, &mut load, 1e9, &torque(3.0), dt);
            ema.outputs().trips.over_current
        });
        assert!(tripped_again);
    }

    /// A brown-out (the supply's voltage halved, so it blocks) leaves the stalled motor's
    /// 3 N·m to the DC link's 0.1 mF: at the constant power P it draws, the link falls as
    /// `½C(V0² − V²) = P·t` and the board trips as it passes 200 V, at `t = C(270² − 200²)/(2P)`;
    /// the disabled drive then draws nothing and the link holds. The supply healthy again and
    /// the board reset, it runs.
    #[test]
    fn a_brown_out_trips_the_under_voltage() {
        let mut p = super::tests::electric_for(1);
        p.dc_bus = Some(DcBusParams {
            supply_resistance_ohm: 0.1,
            supply_current_limit_a: None,
            capacitance_f: 1e-4,
            chopper: None,
        });
        p.protection = Some(ProtectionParams { under_voltage_v: Some(200.0), ..ProtectionParams::default() });
        let mut ema = Ema::new(&p, 1e9).unwrap();
        let mut load = StrokeState::default();
        let dt = 1e-5;
        for _ in 0..2_000 {
            step(&mut ema, &mut load, 1e9, &torque(3.0), dt);
        }
        let power = ema.outputs().dc_bus.inverter_power_w;
        let v0 = ema.outputs().dc_bus.voltage_v;
        let sagged = EmaInput { line_faults: LineFaults { supply_sag: 0.5, ..LineFaults::default() }, ..torque(3.0) };
        let mut t = 0.0;
        while !ema.outputs().trips.under_voltage {
            step(&mut ema, &mut load, 1e9, &sagged, dt);
            t += dt;
            assert!(t < 1.0, "never tripped: {:?}", ema.outputs());
        }
        let expected = 1e-4 * (v0 * v0 - 200.0 * 200.0) / (2.0 * power);
        assert!((t - expected).abs() < 0.01 * expected, "tripped after {t} s vs {expected} s at {power} W");
        for _ in 0..5_000 {
            step(&mut ema, &mut load, 1e9, &sagged, dt);
        }
        let out = ema.outputs();
        assert!(out.trips.under_voltage && out.motor_current_a < 0.05 && out.dc_bus.voltage_v > 190.0, "{out:?}");
        step(&mut ema, &mut load, 1e9, &EmaInput { torque_enabled: false, ..torque(3.0) }, dt);
        for _ in 0..2_000 {
            step(&mut ema, &mut load, 1e9, &torque(3.0), dt);
        }
        let out = ema.outputs();
        assert!(!out.trips.any() && out.dc_bus.voltage_v > 269.0 && out.motor_current_a > 8.0, "{out:?}");
    }

    /// The braking of the hifi doublet regenerates the link to 275 V, where the chopper holds
    /// it: a 276 V over-voltage trip stays quiet; with the chopper open the link climbs past it
    /// and the board trips.
    #[test]
    fn an_open_chopper_lets_regeneration_trip_the_over_voltage() {
        for open in [false, true] {
            let mut p = super::dc_bus_tests::hifi();
            p.protection = Some(ProtectionParams { over_voltage_v: Some(276.0), ..ProtectionParams::default() });
            let mut ema = Ema::new(&p, 150.0).unwrap();
            let mut load = StrokeState::default();
            let faults = LineFaults { chopper_open: open, ..LineFaults::default() };
            let mut tripped = false;
            for i in 0..300_000 {
                let cmd = if i < 200_000 { 0.005 } else { -0.003 };
                step(&mut ema, &mut load, 150.0, &EmaInput { line_faults: faults, ..EmaInput::stroke(cmd) }, 1e-6);
                let out = ema.outputs();
                assert!(!open || !out.dc_bus.chopper_on);
                tripped |= out.trips.over_voltage;
            }
            assert_eq!(tripped, open, "chopper open {open}");
        }
    }

    /// A stalled motor asked for more than its 10 A limit heats its winding (one node,
    /// R_th = 2 K/W, τ = 0.1 s, ambient 40 °C, α = 0) while the derating (60 → 120 °C) takes
    /// the limit down: the steady state is where `θ = R_th·1.5·R·(I_max·k)²` with
    /// `k = (120 − T)/60`, `T = 40 + θ`: `θ² − 220·θ + 6400 = 0`, θ = 34.5 K, below the 85 °C
    /// trip. A cooling loss (×3 on the resistance to the ambient) moves the root to
    /// `θ² − 180·θ + 6400 = 0`, θ = 48.8 K, past the trip: the board trips and the current goes.
    #[test]
    fn the_derating_holds_the_winding_until_a_cooling_loss_trips_it() {
        let mut p = super::tests::electric_for(1);
        p.pde = crate::params::RawPdeParams {
            level: 3,
            current_loop_bandwidth_rad_s: Some(2000.0),
            dc_bus_voltage_v: Some(270.0),
            current_limit_a: Some(10.0),
            ..crate::params::RawPdeParams::default()
        }
        .typed();
        p.thermal = Some(ThermalParams {
            ambient_temperature_c: 40.0,
            resistance_temperature_coefficient_per_k: 0.0,
            resistance_reference_temperature_c: 20.0,
            winding_node: "winding".into(),
            node: vec![ThermalNodeParams {
                name: "winding".into(),
                capacitance_j_per_k: 0.05,
                resistance_k_per_w: 2.0,
                to: None,
                heated_by: vec![HeatSource::Copper],
            }],
        });
        p.protection = Some(ProtectionParams {
            winding_over_temperature_c: Some(85.0),
            derating: Some(DeratingParams { start_temperature_c: 60.0, end_temperature_c: 120.0 }),
            ..ProtectionParams::default()
        });
        let mut ema = Ema::new(&p, 1e9).unwrap();
        let mut load = StrokeState::default();
        let dt = 1e-5;
        for _ in 0..150_000 {
            step(&mut ema, &mut load, 1e9, &torque(10.0), dt);
        }
        let out = ema.outputs();
        let theta = 0.5 * (220.0 - (220.0f64 * 220.0 - 4.0 * 6400.0).sqrt());
        assert!(!out.trips.any(), "{out:?}");
        assert!(
            (out.winding_temperature_c - 40.0 - theta).abs() < 1e-3 * theta,
            "{} °C vs {}",
            out.winding_temperature_c,
            40.0 + theta
        );
        let k = (80.0 - theta) / 60.0;
        assert!((out.derating_factor - k).abs() < 1e-3, "factor {} vs {k}", out.derating_factor);
        assert!(
            (out.motor_current_a - 10.0 * k).abs() < 1e-2 * k * 10.0,
            "{} A vs {} A",
            out.motor_current_a,
            10.0 * k
        );
        let hot =
            EmaInput { line_faults: LineFaults { cooling_loss: Some(3.0), ..LineFaults::default() }, ..torque(10.0) };
        let tripped_at = (0..150_000).find(|_| {
            step(&mut ema, &mut load, 1e9, &hot, dt);
            ema.outputs().trips.over_temperature
        });
        let tripped_at = tripped_at.expect("the cooling loss never tripped the winding");
        assert!(ema.outputs().winding_temperature_c > 85.0);
        for _ in 0..2_000 {
            step(&mut ema, &mut load, 1e9, &hot, dt);
        }
        assert!(
            ema.outputs().motor_current_a < 0.05,
            "{} A after the trip at step {tripped_at}",
            ema.outputs().motor_current_a
        );
    }

    /// What the protection and the bus need is checked with the field that lacks it.
    #[test]
    fn records_that_lack_what_they_watch_are_refused() {
        let bus = DcBusParams {
            supply_resistance_ohm: 0.1,
            supply_current_limit_a: None,
            capacitance_f: 1e-3,
            chopper: None,
        };
        type Edit = fn(&mut EmaParams);
        let cases: [(Edit, &str); 6] = [
            (
                |p| {
                    p.protection =
                        Some(ProtectionParams { winding_over_temperature_c: Some(100.0), ..Default::default() })
                },
                "protection.winding_over_temperature_c: needs a thermal network",
            ),
            (
                |p| {
                    p.protection = Some(ProtectionParams {
                        derating: Some(DeratingParams { start_temperature_c: 60.0, end_temperature_c: 90.0 }),
                        ..Default::default()
                    })
                },
                "protection.derating",
            ),
            (
                |p| {
                    p.protection = Some(ProtectionParams {
                        under_voltage_v: Some(300.0),
                        over_voltage_v: Some(290.0),
                        ..Default::default()
                    })
                },
                "protection.under_voltage_v",
            ),
            (
                |p| {
                    p.pde = crate::params::RawPdeParams {
                        level: 2,
                        current_loop_natural_frequency_rad_s: Some(4000.0),
                        current_loop_damping_ratio: Some(0.7),
                        ..crate::params::RawPdeParams::default()
                    }
                    .typed()
                },
                "dc_bus: needs a voltage-fed drive",
            ),
            (
                |p| {
                    p.dc_bus = None;
                    p.protection = Some(ProtectionParams { over_voltage_v: Some(300.0), ..Default::default() });
                    p.pde = crate::params::RawPdeParams {
                        level: 2,
                        current_loop_natural_frequency_rad_s: Some(4000.0),
                        current_loop_damping_ratio: Some(0.7),
                        ..crate::params::RawPdeParams::default()
                    }
                    .typed();
                },
                "protection.over_voltage_v",
            ),
            (|p| p.dc_bus.as_mut().unwrap().capacitance_f = f64::NAN, "dc_bus.capacitance_f"),
        ];
        for (edit, expected) in cases {
            let mut p = super::tests::electric_for(1);
            p.dc_bus = Some(bus);
            edit(&mut p);
            let msg = p.validate().unwrap_err().to_string();
            assert!(msg.starts_with(expected), "{expected}: {msg}");
        }
        let mut ok = super::tests::electric_for(1);
        ok.dc_bus = Some(bus);
        assert!(ok.validate().is_ok());
    }
}
