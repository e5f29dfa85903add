//! The FMU's variables, once: value references, names, types, causality, units and
//! descriptions. The model description ([`crate::description`]) and the C ABI
//! ([`crate::abi`]) both read this table, so they cannot disagree.

/// Which of the two FMUs: the same library serves both, told apart by the instantiation
/// token.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// The two actuators on the rigid test stand (default configuration
    /// `configs/callisto.toml`).
    Stand,
    /// The two actuators on the flying vehicle (default configuration
    /// `configs/callisto-flight.toml`).
    Vehicle,
}

impl Variant {
    /// Both variants.
    pub const ALL: [Variant; 2] = [Variant::Stand, Variant::Vehicle];

    /// The FMU's model name and model identifier (its binary's file name).
    pub fn model_identifier(self) -> &'static str {
        match self {
            Variant::Stand => "tvc_stand",
            Variant::Vehicle => "tvc_vehicle",
        }
    }

    /// The instantiation token: it names the variant and the variable table's version.
    pub fn token(self) -> &'static str {
        match self {
            Variant::Stand => "{7c3a1e52-tvc-hil-stand-fmu-v1}",
            Variant::Vehicle => "{7c3a1e52-tvc-hil-vehicle-fmu-v1}",
        }
    }

    /// The variant an instantiation token names.
    pub fn from_token(token: &str) -> Option<Variant> {
        Variant::ALL.into_iter().find(|v| v.token() == token)
    }

    /// The configuration used when the `config_file` and `config_toml` parameters are
    /// empty, and its name for messages.
    pub fn default_config(self) -> (&'static str, &'static str) {
        match self {
            Variant::Stand => (bench::config::DEFAULT_CONFIG_TOML, "<embedded configs/callisto.toml>"),
            Variant::Vehicle => {
                (include_str!("../../configs/callisto-flight.toml"), "<embedded configs/callisto-flight.toml>")
            }
        }
    }

    /// One line on what the FMU is.
    pub fn description(self) -> &'static str {
        match self {
            Variant::Stand => "tvc-hil: two thrust-vector-control EMAs on the rigid engine test stand",
            Variant::Vehicle => "tvc-hil: two thrust-vector-control EMAs on the flying vehicle (multibody, slosh)",
        }
    }
}

/// A variable's data type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type {
    /// fmi3Float64.
    Float64,
    /// fmi3Int32.
    Int32,
    /// fmi3String.
    String,
}

/// A variable's causality (FMI 3.0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// The independent variable (time).
    Independent,
    /// Settable before initialization only (variability fixed).
    Parameter,
    /// A parameter that changes the model's structure (the fidelity levels).
    StructuralParameter,
    /// Set by the importer before each `doStep`.
    Input,
    /// Read by the importer.
    Output,
}

/// What a parameter overrides: a key of the TOML configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// Not a configuration key (time, inputs, outputs, the configuration itself).
    None,
    /// `config_file`: the path of a TOML configuration.
    ConfigFile,
    /// `config_toml`: the configuration's text.
    ConfigToml,
    /// A key of the configuration: table names and array indices (`"1"` is index 1).
    Key(&'static [&'static str]),
    /// An input: the gimbal command, pitch (0) or yaw (1), deg.
    GimbalCmd(usize),
    /// An input: actuator k's motor torque demand (its cut point `ema_controller`), N·m.
    TorqueDemand(usize),
    /// An input: actuator k's rotor-frame voltage, d (0) or q (1) (cut point
    /// `drive_voltage`), V.
    VoltageDq(usize, usize),
    /// An output: a name of the signal catalogue (`bench::signals`).
    Signal(&'static str),
}

/// One variable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Var {
    /// Its value reference.
    pub vr: u32,
    /// Its name.
    pub name: &'static str,
    /// Its type.
    pub ty: Type,
    /// Its causality.
    pub causality: Causality,
    /// Its unit (a name of [`UNITS`]), or none.
    pub unit: Option<&'static str>,
    /// What it is.
    pub description: &'static str,
    /// What it reads or writes.
    pub target: Target,
}

/// The units the variables use: name, SI base-unit exponents (kg, m, s, A, K, rad), factor
/// and offset to SI.
pub const UNITS: [(&str, [i8; 6], f64, f64); 19] = [
    ("s", [0, 0, 1, 0, 0, 0], 1.0, 0.0),
    ("m", [0, 1, 0, 0, 0, 0], 1.0, 0.0),
    ("mm", [0, 1, 0, 0, 0, 0], 1e-3, 0.0),
    ("mm/s", [0, 1, -1, 0, 0, 0], 1e-3, 0.0),
    ("m/s", [0, 1, -1, 0, 0, 0], 1.0, 0.0),
    ("m/s2", [0, 1, -2, 0, 0, 0], 1.0, 0.0),
    ("rad", [0, 0, 0, 0, 0, 1], 1.0, 0.0),
    ("deg", [0, 0, 0, 0, 0, 1], std::f64::consts::PI / 180.0, 0.0),
    ("rad/s", [0, 0, -1, 0, 0, 1], 1.0, 0.0),
    ("deg/s", [0, 0, -1, 0, 0, 1], std::f64::consts::PI / 180.0, 0.0),
    ("N", [1, 1, -2, 0, 0, 0], 1.0, 0.0),
    ("N.m", [1, 2, -2, 0, 0, 0], 1.0, 0.0),
    ("A", [0, 0, 0, 1, 0, 0], 1.0, 0.0),
    ("V", [1, 2, -3, -1, 0, 0], 1.0, 0.0),
    ("W", [1, 2, -3, 0, 0, 0], 1.0, 0.0),
    ("degC", [0, 0, 0, 0, 1, 0], 1.0, 273.15),
    ("kg", [1, 0, 0, 0, 0, 0], 1.0, 0.0),
    ("kg.m2", [1, 2, 0, 0, 0, 0], 1.0, 0.0),
    ("1", [0, 0, 0, 0, 0, 0], 1.0, 0.0),
];

/// The unit of a signal-catalogue name, from its suffix (`bench::signals` names end with
/// their unit); none for counts, flags and quaternion components.
pub fn signal_unit(name: &str) -> Option<&'static str> {
    const SUFFIXES: [(&str, &str); 15] = [
        ("_mm_s", "mm/s"),
        ("_rad_s", "rad/s"),
        ("_deg_s", "deg/s"),
        ("_m_s2", "m/s2"),
        ("_m_s", "m/s"),
        ("_n_m", "N.m"),
        ("_mm", "mm"),
        ("_deg", "deg"),
        ("_rad", "rad"),
        ("_kg", "kg"),
        ("_n", "N"),
        ("_a", "A"),
        ("_w", "W"),
        ("_c", "degC"),
        ("_m", "m"),
    ];
    SUFFIXES.iter().find(|(suffix, _)| name.ends_with(suffix)).map(|(_, unit)| *unit)
}

const fn var(
    vr: u32,
    name: &'static str,
    ty: Type,
    causality: Causality,
    unit: Option<&'static str>,
    description: &'static str,
    target: Target,
) -> Var {
    Var { vr, name, ty, causality, unit, description, target }
}

use Causality::{Independent, Input, Parameter, StructuralParameter};
use Type::{Float64, Int32};

/// Time, the configuration, the structural and the physical parameters, the inputs: the
/// same in both variants.
const COMMON: [Var; 30] = [
    var(0, "time", Float64, Independent, Some("s"), "Simulation time", Target::None),
    var(
        1,
        "config_file",
        Type::String,
        Parameter,
        None,
        "Path of a tvc-hil TOML configuration (docs/config-reference.md); empty: the FMU's default",
        Target::ConfigFile,
    ),
    var(
        2,
        "config_toml",
        Type::String,
        Parameter,
        None,
        "The text of a tvc-hil TOML configuration; when not empty it replaces config_file",
        Target::ConfigToml,
    ),
    var(
        10,
        "ema1.pde_level",
        Int32,
        StructuralParameter,
        None,
        "EMA1 power electronics fidelity level (1-4)",
        key(&["actuator", "0", "pde", "level"]),
    ),
    var(
        11,
        "ema1.motor_level",
        Int32,
        StructuralParameter,
        None,
        "EMA1 motor fidelity level (1-3)",
        key(&["actuator", "0", "motor", "level"]),
    ),
    var(
        12,
        "ema1.transmission_level",
        Int32,
        StructuralParameter,
        None,
        "EMA1 transmission fidelity level (1-6)",
        key(&["actuator", "0", "transmission", "level"]),
    ),
    var(
        13,
        "ema2.pde_level",
        Int32,
        StructuralParameter,
        None,
        "EMA2 power electronics fidelity level (1-4)",
        key(&["actuator", "1", "pde", "level"]),
    ),
    var(
        14,
        "ema2.motor_level",
        Int32,
        StructuralParameter,
        None,
        "EMA2 motor fidelity level (1-3)",
        key(&["actuator", "1", "motor", "level"]),
    ),
    var(
        15,
        "ema2.transmission_level",
        Int32,
        StructuralParameter,
        None,
        "EMA2 transmission fidelity level (1-6)",
        key(&["actuator", "1", "transmission", "level"]),
    ),
    var(
        20,
        "stand.gimbal_limit_deg",
        Float64,
        Parameter,
        Some("deg"),
        "Gimbal commands are clamped to +-this",
        key(&["stand", "gimbal_limit_deg"]),
    ),
    var(
        21,
        "stand.nozzle.mass_kg",
        Float64,
        Parameter,
        Some("kg"),
        "Mass of the gimballed nozzle",
        key(&["stand", "nozzle", "mass_kg"]),
    ),
    var(
        22,
        "stand.nozzle.com_offset_m",
        Float64,
        Parameter,
        Some("m"),
        "Nozzle centre of mass aft of the gimbal point",
        key(&["stand", "nozzle", "com_offset_m"]),
    ),
    var(
        30,
        "ema1.controller.natural_frequency_rad_s",
        Float64,
        Parameter,
        Some("rad/s"),
        "EMA1 stroke loop natural frequency",
        key(&["actuator", "0", "controller", "natural_frequency_rad_s"]),
    ),
    var(
        31,
        "ema1.controller.damping_ratio",
        Float64,
        Parameter,
        Some("1"),
        "EMA1 stroke loop damping ratio",
        key(&["actuator", "0", "controller", "damping_ratio"]),
    ),
    var(
        32,
        "ema1.controller.torque_limit_n_m",
        Float64,
        Parameter,
        Some("N.m"),
        "EMA1 motor torque limit",
        key(&["actuator", "0", "controller", "torque_limit_n_m"]),
    ),
    var(
        33,
        "ema1.motor.rotor_inertia_kg_m2",
        Float64,
        Parameter,
        Some("kg.m2"),
        "EMA1 rotor inertia",
        key(&["actuator", "0", "motor", "rotor_inertia_kg_m2"]),
    ),
    var(
        34,
        "ema1.transmission.lead_m",
        Float64,
        Parameter,
        Some("m"),
        "EMA1 roller screw lead (stroke per motor turn)",
        key(&["actuator", "0", "transmission", "lead_m"]),
    ),
    var(
        40,
        "ema2.controller.natural_frequency_rad_s",
        Float64,
        Parameter,
        Some("rad/s"),
        "EMA2 stroke loop natural frequency",
        key(&["actuator", "1", "controller", "natural_frequency_rad_s"]),
    ),
    var(
        41,
        "ema2.controller.damping_ratio",
        Float64,
        Parameter,
        Some("1"),
        "EMA2 stroke loop damping ratio",
        key(&["actuator", "1", "controller", "damping_ratio"]),
    ),
    var(
        42,
        "ema2.controller.torque_limit_n_m",
        Float64,
        Parameter,
        Some("N.m"),
        "EMA2 motor torque limit",
        key(&["actuator", "1", "controller", "torque_limit_n_m"]),
    ),
    var(
        43,
        "ema2.motor.rotor_inertia_kg_m2",
        Float64,
        Parameter,
        Some("kg.m2"),
        "EMA2 rotor inertia",
        key(&["actuator", "1", "motor", "rotor_inertia_kg_m2"]),
    ),
    var(
        44,
        "ema2.transmission.lead_m",
        Float64,
        Parameter,
        Some("m"),
        "EMA2 roller screw lead (stroke per motor turn)",
        key(&["actuator", "1", "transmission", "lead_m"]),
    ),
    var(
        100,
        "pitch_cmd_deg",
        Float64,
        Input,
        Some("deg"),
        "Gimbal pitch command (actuators at the flight_computer cut point)",
        Target::GimbalCmd(0),
    ),
    var(
        101,
        "yaw_cmd_deg",
        Float64,
        Input,
        Some("deg"),
        "Gimbal yaw command (actuators at the flight_computer cut point)",
        Target::GimbalCmd(1),
    ),
    var(
        102,
        "ema1.torque_demand_n_m",
        Float64,
        Input,
        Some("N.m"),
        "EMA1 motor torque demand (cut point ema_controller)",
        Target::TorqueDemand(0),
    ),
    var(
        103,
        "ema2.torque_demand_n_m",
        Float64,
        Input,
        Some("N.m"),
        "EMA2 motor torque demand (cut point ema_controller)",
        Target::TorqueDemand(1),
    ),
    var(
        104,
        "ema1.voltage_d_v",
        Float64,
        Input,
        Some("V"),
        "EMA1 rotor-frame d voltage (cut point drive_voltage)",
        Target::VoltageDq(0, 0),
    ),
    var(
        105,
        "ema1.voltage_q_v",
        Float64,
        Input,
        Some("V"),
        "EMA1 rotor-frame q voltage (cut point drive_voltage)",
        Target::VoltageDq(0, 1),
    ),
    var(
        106,
        "ema2.voltage_d_v",
        Float64,
        Input,
        Some("V"),
        "EMA2 rotor-frame d voltage (cut point drive_voltage)",
        Target::VoltageDq(1, 0),
    ),
    var(
        107,
        "ema2.voltage_q_v",
        Float64,
        Input,
        Some("V"),
        "EMA2 rotor-frame q voltage (cut point drive_voltage)",
        Target::VoltageDq(1, 1),
    ),
];

const fn key(path: &'static [&'static str]) -> Target {
    Target::Key(path)
}

/// The outputs of both variants: signal-catalogue names (`bench::signals`, the names of
/// `signals.csv`) and what they are, in this order.
pub const STAND_OUTPUTS: [(&str, &str); 28] = [
    ("gimbal.pitch_cmd_deg", "Gimbal pitch command in force (clamped to the gimbal limit)"),
    ("gimbal.yaw_cmd_deg", "Gimbal yaw command in force (clamped to the gimbal limit)"),
    ("gimbal.pitch_meas_deg", "Gimbal pitch from the measured strokes"),
    ("gimbal.yaw_meas_deg", "Gimbal yaw from the measured strokes"),
    ("gimbal.pitch_true_deg", "True gimbal pitch"),
    ("gimbal.yaw_true_deg", "True gimbal yaw"),
    ("ema1.stroke_cmd_mm", "EMA1 stroke command"),
    ("ema2.stroke_cmd_mm", "EMA2 stroke command"),
    ("ema1.stroke_true_mm", "EMA1 true stroke"),
    ("ema2.stroke_true_mm", "EMA2 true stroke"),
    ("ema1.stroke_rate_mm_s", "EMA1 stroke rate"),
    ("ema2.stroke_rate_mm_s", "EMA2 stroke rate"),
    ("ema1.motor_speed_true_rad_s", "EMA1 motor speed"),
    ("ema2.motor_speed_true_rad_s", "EMA2 motor speed"),
    ("ema1.motor_torque_n_m", "EMA1 motor electromagnetic torque"),
    ("ema2.motor_torque_n_m", "EMA2 motor electromagnetic torque"),
    ("ema1.force_true_n", "EMA1 force along the actuator line"),
    ("ema2.force_true_n", "EMA2 force along the actuator line"),
    ("ema1.current_a", "EMA1 torque-producing (q) current"),
    ("ema2.current_a", "EMA2 torque-producing (q) current"),
    ("ema1.phase_a_current_true_a", "EMA1 phase a current (0 below motor level 2)"),
    ("ema2.phase_a_current_true_a", "EMA2 phase a current (0 below motor level 2)"),
    ("ema1.motor_loss_w", "EMA1 motor losses"),
    ("ema2.motor_loss_w", "EMA2 motor losses"),
    ("ema1.inverter_loss_w", "EMA1 inverter losses (0 without actuator.inverter)"),
    ("ema2.inverter_loss_w", "EMA2 inverter losses (0 without actuator.inverter)"),
    ("ema1.winding_temperature_c", "EMA1 winding temperature (0 without actuator.thermal)"),
    ("ema2.winding_temperature_c", "EMA2 winding temperature (0 without actuator.thermal)"),
];

/// The vehicle variant's further outputs (body axes B: x forward; world W: x up).
pub const VEHICLE_OUTPUTS: [(&str, &str); 21] = [
    ("vehicle.rate_x_rad_s", "Body angular rate about x (roll)"),
    ("vehicle.rate_y_rad_s", "Body angular rate about y"),
    ("vehicle.rate_z_rad_s", "Body angular rate about z"),
    ("vehicle.quat_w", "Attitude quaternion world-to-body, w (w >= 0)"),
    ("vehicle.quat_x", "Attitude quaternion world-to-body, x"),
    ("vehicle.quat_y", "Attitude quaternion world-to-body, y"),
    ("vehicle.quat_z", "Attitude quaternion world-to-body, z"),
    ("vehicle.position_x_m", "Position in the world frame, x (up)"),
    ("vehicle.position_y_m", "Position in the world frame, y"),
    ("vehicle.position_z_m", "Position in the world frame, z"),
    ("vehicle.velocity_x_m_s", "Velocity in the world frame, x (up)"),
    ("vehicle.velocity_y_m_s", "Velocity in the world frame, y"),
    ("vehicle.velocity_z_m_s", "Velocity in the world frame, z"),
    ("vehicle.specific_force_x_m_s2", "Specific force, body x"),
    ("vehicle.specific_force_y_m_s2", "Specific force, body y"),
    ("vehicle.specific_force_z_m_s2", "Specific force, body z"),
    ("vehicle.thrust_n", "Engine thrust"),
    ("vehicle.propellant_kg", "Propellant left"),
    ("vehicle.slosh1_y_deg", "Slosh pendulum 1 angle about y"),
    ("vehicle.slosh1_z_deg", "Slosh pendulum 1 angle about z"),
    ("vehicle.height_above_ground_m", "Height above the ground (0 without a ground)"),
];

/// The value reference of the first output.
pub const FIRST_OUTPUT_VR: u32 = 1000;

/// All variables of `variant`, in value-reference order.
pub fn variables(variant: Variant) -> Vec<Var> {
    let vehicle: &[(&str, &str)] = if variant == Variant::Vehicle { &VEHICLE_OUTPUTS } else { &[] };
    let outputs = STAND_OUTPUTS.iter().chain(vehicle).enumerate().map(|(i, &(name, description))| Var {
        vr: FIRST_OUTPUT_VR + i as u32,
        name,
        ty: Float64,
        causality: Causality::Output,
        unit: signal_unit(name),
        description,
        target: Target::Signal(name),
    });
    COMMON.iter().copied().chain(outputs).collect()
}
