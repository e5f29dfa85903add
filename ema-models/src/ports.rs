//! The ports between the actuator's components, after Drake's systems: the values that
//! cross each boundary (controller → drive → motor → transmission → load) and the trait
//! each component implements. Every component module takes these from here, so no
//! component depends on another's implementation.

/// Motion of the actuator's load side: pin-to-pin stroke (relative to its length at
/// zero deflection) and its rate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StrokeState {
    /// Stroke, m (positive = extended).
    pub stroke_m: f64,
    /// Stroke rate, m/s.
    pub stroke_rate_m_s: f64,
}

/// The force an actuator applies to its load along its line (positive pushing),
/// affine in the load's stroke acceleration `a`: `F = force_n - rigid_mass_kg * a`.
/// `rigid_mass_kg` is the inertia rigidly tied to the stroke (for a rigid screw,
/// the rotor inertia reflected through the lead), which the load's solver adds to
/// its mass matrix.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoadPort {
    /// Force at zero stroke acceleration, N.
    pub force_n: f64,
    /// Mass rigidly attached to the stroke, kg.
    pub rigid_mass_kg: f64,
}

impl LoadPort {
    /// The force for a given stroke acceleration.
    pub fn force_at(&self, stroke_accel_m_s2: f64) -> f64 {
        self.force_n - self.rigid_mass_kg * stroke_accel_m_s2
    }
}

/// Rotor motion.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShaftState {
    /// Rotor angle, rad.
    pub angle_rad: f64,
    /// Rotor speed, rad/s.
    pub speed_rad_s: f64,
}

/// What the motor produces in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorOutput {
    /// Electromagnetic torque on the rotor, N·m.
    pub torque_n_m: f64,
    /// Electrical power drawn, W (for level 1, the mechanical power τ·ω).
    pub electrical_power_w: f64,
    /// Each loss by name (all zero for level 1).
    pub losses: MotorLosses,
    /// Phase currents, A (zero for level 1).
    pub phase_currents_a: [f64; 3],
}

/// Each loss of a step by name, as mean powers over the step, W.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorLosses {
    /// Copper loss in the windings' resistance.
    pub copper_w: f64,
    /// Core (iron) loss: hysteresis and eddy currents (level 3).
    pub core_w: f64,
    /// Bearing and windage friction (level 3).
    pub friction_w: f64,
    /// Permanent-magnet loss (level 3).
    pub magnet_w: f64,
    /// Energy a fault dissipated when it switched this step: the magnetic energy of the
    /// current an opening phase interrupts (it goes into the arc of the opening contact).
    /// Zero in every other step.
    pub fault_w: f64,
    /// Their sum, added up as the model forms it: copper, then friction, magnet and core
    /// together, then the fault's.
    pub total_w: f64,
}

/// What the drive's sensors read from the motor: phase currents and rotor position.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorFeedback {
    /// Phase currents, A.
    pub phase_currents_a: [f64; 3],
    /// Rotor (mechanical) angle, rad.
    pub rotor_angle_rad: f64,
    /// Rotor speed, rad/s.
    pub rotor_speed_rad_s: f64,
}

/// A motor: drive feed and shaft motion in, electromagnetic torque out.
pub trait Motor {
    /// One step of length `dt` (s).
    fn step(&mut self, feed: DriveOutput, shaft: ShaftState, dt: f64) -> MotorOutput;
    /// Rotor inertia, kg·m².
    fn rotor_inertia_kg_m2(&self) -> f64;
    /// What current and position sensors read now.
    fn feedback(&self, shaft: ShaftState) -> MotorFeedback {
        MotorFeedback {
            phase_currents_a: [0.0; 3],
            rotor_angle_rad: shaft.angle_rad,
            rotor_speed_rad_s: shaft.speed_rad_s,
        }
    }
    /// Energy stored in the motor: the windings' magnetic energy and the cogging potential, J.
    fn stored_energy_j(&self, _shaft: ShaftState) -> f64 {
        0.0
    }
}

/// What the drive feeds the motor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DriveOutput {
    /// An electromagnetic torque (PDE levels 1–2, for motor level 1).
    Torque {
        /// Torque, N·m.
        torque_n_m: f64,
    },
    /// Three phase voltages (PDE levels 3–4, for motor levels 2–3).
    PhaseVoltages {
        /// Phase a, b, c voltages, V.
        volts: [f64; 3],
    },
}

/// A power drive: torque demand in, motor feed out.
pub trait PowerDrive {
    /// One step of length `dt` (s), with what the sensors read from the motor.
    fn step(&mut self, torque_demand_n_m: f64, feedback: MotorFeedback, dt: f64) -> DriveOutput;
}

/// What the transmission does to both of its sides over one step (from the start-of-step state).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Coupling {
    /// Force on the load.
    pub port: LoadPort,
    /// Torque the screw loads the rotor with (opposing it when it drives), N·m. Zero for a rigid
    /// screw, whose reaction is in the load's reflected mass.
    pub rotor_load_torque_n_m: f64,
    /// Power dissipated in the transmission (efficiency, damping, friction), W.
    pub loss_power_w: f64,
}

/// A transmission between the motor shaft and the load's stroke.
pub trait Transmission {
    /// Forces on both sides for the start-of-step state.
    fn couple(&self, motor_torque_n_m: f64, rotor_inertia_kg_m2: f64, shaft: ShaftState, load: StrokeState)
        -> Coupling;
    /// The rotor's motion at the end of the step, once the load's is known.
    fn advance(
        &mut self,
        coupling: &Coupling,
        motor_torque_n_m: f64,
        rotor_inertia_kg_m2: f64,
        shaft: ShaftState,
        load_after: StrokeState,
        dt: f64,
    ) -> ShaftState;
    /// Motor rad per m of stroke.
    fn ratio_rad_per_m(&self) -> f64;
    /// Elastic energy stored in the transmission, J.
    fn stored_energy_j(&self, _shaft: ShaftState, _load: StrokeState) -> f64 {
        0.0
    }
    /// Energy dissipated by the last [`Transmission::advance`] beyond the coupling's loss
    /// power (a stick event's kinetic energy), J.
    fn last_step_extra_loss_j(&self) -> f64 {
        0.0
    }
    /// Mass that moves rigidly with the stroke besides any reflected rotor inertia, kg.
    fn load_side_mass_kg(&self) -> f64 {
        0.0
    }
    /// Highest natural frequency the transmission adds for a rotor of inertia `j` and a load
    /// of mass `m` along the stroke, rad/s (0 for a rigid screw).
    fn highest_frequency_rad_s(&self, _rotor_inertia_kg_m2: f64, _load_mass_kg: f64) -> f64 {
        0.0
    }
}
