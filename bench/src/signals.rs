//! The signal catalogue: every quantity the bench can log or send, once, by one name.
//!
//! A name is hierarchical (`gimbal.`, `ema1.`/`ema2.`, `vehicle.`, `loop.`), ends with its
//! unit (`_deg`, `_mm`, `_rad_s`, none for a count or a quaternion component), and says
//! `_true` (the model's state) or `_meas` (what a sensor reads: the stroke transducer, a
//! board's resolver, speed, current and load sensors, with their models and faults) wherever
//! both exist; `_cmd` is the command in force. A few quantities are offered in two units
//! (the stroke in mm for `signals.csv`, in m for a user protocol): each name still means one
//! thing. The vehicle's GNC sensors read `vehicle.imu_*_meas` and `vehicle.altimeter_*_meas`;
//! the IMU's truth keeps its names `vehicle.rate_*` and `vehicle.specific_force_*`.
//! `signals.csv` ([`CSV_COLUMNS`], [`VEHICLE_CSV_COLUMNS`], [`IMU_CSV_COLUMNS`],
//! [`ALTIMETER_CSV_COLUMNS`]), the user protocols'
//! `from` names and the reference protocol's frames all read [`Snapshot`] through this one
//! table; names are resolved to getters once, at start ([`SignalRef`]).

use ema_models::EmaOutputs;
use hil_core::LoopStatus;
use vehicle_loop::legs::MAX_LEGS;
use vehicle_loop::rcs::MAX_RCS;
use vehicle_loop::sensors::{AltimeterReading, ImuReading};
use vehicle_loop::vehicle::{LegTelemetry, VehicleCommand, VehicleOutputs};

/// What each actuator's sensors read this cycle (the stroke transducer; a board's resolver,
/// speed, phase-current and load sensors), SI units.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EmaMeasurements {
    /// Stroke (LVDT, after its model and any sensor fault), m.
    pub stroke_m: f64,
    /// Rotor angle, unwrapped, rad.
    pub motor_angle_rad: f64,
    /// Motor speed, rad/s.
    pub motor_speed_rad_s: f64,
    /// Phase currents a, b, c, A.
    pub phase_currents_a: [f64; 3],
    /// Force along the actuator line (load cell), N.
    pub force_n: f64,
}

/// What the vehicle's GNC sensors read this cycle (with a `[vehicle]`; see
/// [`crate::sensors::VehicleSensors`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GncMeasurements {
    /// The IMU's reading, body axes (0 where not valid).
    pub imu: ImuReading,
    /// A dropout fault acts on the gyros: no reading, VEH_IMU_RATE is not sent.
    pub gyro_dropout: bool,
    /// A dropout fault acts on the accelerometers: VEH_IMU_ACCEL is not sent.
    pub accel_dropout: bool,
    /// The IMU is modelled (`[vehicle.imu]`, or a fault on it): its truth frames are sent.
    pub imu_modelled: bool,
    /// The altimeter's reading (with `[vehicle.altimeter]`).
    pub altimeter: AltimeterReading,
    /// The true height above ground the altimeter measures, m.
    pub altimeter_true_m: f64,
    /// An altimeter is fitted (`[vehicle.altimeter]`): VEH_ALTIMETER is sent.
    pub altimeter_fitted: bool,
}

/// Everything the bench knows at the end of a cycle: what every consumer reads.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// The cycle just run.
    pub cycle: u64,
    /// Model time at the end of the cycle, s.
    pub time_s: f64,
    /// Gimbal command in force (pitch, yaw), deg.
    pub gimbal_cmd_deg: [f64; 2],
    /// Gimbal deflection recovered from the measured strokes (as the EMA controllers do), deg.
    pub gimbal_meas_deg: [f64; 2],
    /// True gimbal deflection, rad.
    pub gimbal_true_rad: [f64; 2],
    /// Stroke commands of the two actuators, m.
    pub stroke_cmd_m: [f64; 2],
    /// The actuators' true outputs.
    pub ema: [EmaOutputs; 2],
    /// What their sensors read.
    pub meas: [EmaMeasurements; 2],
    /// Whether each actuator is at a board cut point (its board gets feedback frames).
    pub at_board: [bool; 2],
    /// The command watchdog has tripped.
    pub watchdog_tripped: bool,
    /// The vehicle's state, when the mechanics is a vehicle.
    pub vehicle: Option<VehicleOutputs>,
    /// What the vehicle's GNC sensors read (zero without a vehicle).
    pub gnc: GncMeasurements,
    /// The flight computer's vehicle command in force (engine, legs, RCS: `TVC_VEHICLE_CMD`),
    /// as received (a non-finite throttle as 0); what the vehicle made of it is in
    /// `vehicle.landing`.
    pub vehicle_cmd: VehicleCommand,
    /// The loop's health (realtime runs only; absent when stepped, so frames stay identical).
    pub loop_status: Option<LoopStatus>,
}

/// Whether a signal is the model's state, a sensor's reading, a command, or neither.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The model's state (`_true` where a measured one exists too).
    True,
    /// What a sensor reads (`_meas`).
    Measured,
    /// A command in force (`_cmd`).
    Command,
    /// Bookkeeping: cycle, time, the loop's health, the watchdog.
    Bench,
}

type Global = fn(&Snapshot) -> f64;
type PerEma = fn(&Snapshot, usize) -> f64;

/// Signals that belong to neither actuator.
const GLOBAL: [(&str, Kind, Global); 12] = [
    ("cycle", Kind::Bench, |s| s.cycle as f64),
    ("time_s", Kind::Bench, |s| s.time_s),
    ("watchdog_tripped", Kind::Bench, |s| f64::from(u8::from(s.watchdog_tripped))),
    ("gimbal.pitch_cmd_deg", Kind::Command, |s| s.gimbal_cmd_deg[0]),
    ("gimbal.yaw_cmd_deg", Kind::Command, |s| s.gimbal_cmd_deg[1]),
    ("gimbal.pitch_meas_deg", Kind::Measured, |s| s.gimbal_meas_deg[0]),
    ("gimbal.yaw_meas_deg", Kind::Measured, |s| s.gimbal_meas_deg[1]),
    ("gimbal.pitch_true_deg", Kind::True, |s| s.gimbal_true_rad[0].to_degrees()),
    ("gimbal.yaw_true_deg", Kind::True, |s| s.gimbal_true_rad[1].to_degrees()),
    ("loop.overruns", Kind::Bench, |s| s.loop_status.map_or(0.0, |l| l.overruns as f64)),
    ("loop.compute_time_s", Kind::Bench, |s| s.loop_status.map_or(0.0, |l| l.last_compute_ns as f64 * 1e-9)),
    ("loop.wake_latency_s", Kind::Bench, |s| s.loop_status.map_or(0.0, |l| l.wake_latency_ns as f64 * 1e-9)),
];

/// Each actuator's signals, named `ema1.<name>` and `ema2.<name>`.
const PER_EMA: [(&str, Kind, PerEma); 33] = [
    ("stroke_cmd_m", Kind::Command, |s, k| s.stroke_cmd_m[k]),
    ("stroke_cmd_mm", Kind::Command, |s, k| s.stroke_cmd_m[k] * 1e3),
    ("stroke_true_m", Kind::True, |s, k| s.ema[k].stroke_m),
    ("stroke_true_mm", Kind::True, |s, k| s.ema[k].stroke_m * 1e3),
    ("stroke_meas_m", Kind::Measured, |s, k| s.meas[k].stroke_m),
    ("stroke_meas_mm", Kind::Measured, |s, k| s.meas[k].stroke_m * 1e3),
    ("stroke_rate_m_s", Kind::True, |s, k| s.ema[k].stroke_rate_m_s),
    ("stroke_rate_mm_s", Kind::True, |s, k| s.ema[k].stroke_rate_m_s * 1e3),
    ("motor_angle_true_rad", Kind::True, |s, k| s.ema[k].motor_angle_rad),
    ("motor_angle_meas_rad", Kind::Measured, |s, k| s.meas[k].motor_angle_rad),
    // The resolver reads the rotor angle modulo one turn.
    ("resolver_meas_rad", Kind::Measured, |s, k| s.meas[k].motor_angle_rad.rem_euclid(std::f64::consts::TAU)),
    ("motor_speed_true_rad_s", Kind::True, |s, k| s.ema[k].motor_speed_rad_s),
    ("motor_speed_meas_rad_s", Kind::Measured, |s, k| s.meas[k].motor_speed_rad_s),
    ("motor_torque_n_m", Kind::True, |s, k| s.ema[k].motor_torque_n_m),
    ("force_true_n", Kind::True, |s, k| s.ema[k].force_n),
    ("force_meas_n", Kind::Measured, |s, k| s.meas[k].force_n),
    ("current_a", Kind::True, |s, k| s.ema[k].motor_current_a),
    ("phase_a_current_true_a", Kind::True, |s, k| s.ema[k].phase_currents_a[0]),
    ("phase_b_current_true_a", Kind::True, |s, k| s.ema[k].phase_currents_a[1]),
    ("phase_c_current_true_a", Kind::True, |s, k| s.ema[k].phase_currents_a[2]),
    ("phase_a_current_meas_a", Kind::Measured, |s, k| s.meas[k].phase_currents_a[0]),
    ("phase_b_current_meas_a", Kind::Measured, |s, k| s.meas[k].phase_currents_a[1]),
    ("phase_c_current_meas_a", Kind::Measured, |s, k| s.meas[k].phase_currents_a[2]),
    // Losses and heat (the inverter's with `[actuator.inverter]`, the temperature with
    // `[actuator.thermal]`; 0 without).
    ("motor_loss_w", Kind::True, |s, k| s.ema[k].motor_loss_w),
    ("inverter_loss_w", Kind::True, |s, k| s.ema[k].inverter_losses.total_w),
    ("winding_temperature_c", Kind::True, |s, k| s.ema[k].winding_temperature_c),
    // The DC bus (PDE 3–4: the modelled link with `[actuator.dc_bus]`, else the ideal source;
    // 0 for the torque-fed drives) and the board's protection (`[actuator.protection]`).
    ("dc_bus_voltage_v", Kind::True, |s, k| s.ema[k].dc_bus.voltage_v),
    ("dc_current_a", Kind::True, |s, k| s.ema[k].dc_bus.dc_current_a),
    ("supply_current_a", Kind::True, |s, k| s.ema[k].dc_bus.supply_current_a),
    ("chopper_power_w", Kind::True, |s, k| s.ema[k].dc_bus.chopper_power_w),
    // Bits: over-current 1, over-voltage 2, under-voltage 4, over-temperature 8.
    ("trip_flags", Kind::True, |s, k| f64::from(s.ema[k].trips.bits())),
    ("tripped", Kind::True, |s, k| f64::from(u8::from(s.ema[k].trips.any()))),
    ("derating_factor", Kind::True, |s, k| s.ema[k].derating_factor),
];

/// The vehicle's signals (with `[vehicle]` only; 0 without one): body axes B, world W.
const VEHICLE: [(&str, Global); 31] = [
    ("vehicle.rate_x_rad_s", |s| vehicle(s, |v| v.rate_b_rad_s[0])),
    ("vehicle.rate_y_rad_s", |s| vehicle(s, |v| v.rate_b_rad_s[1])),
    ("vehicle.rate_z_rad_s", |s| vehicle(s, |v| v.rate_b_rad_s[2])),
    ("vehicle.rate_x_deg_s", |s| vehicle(s, |v| v.rate_b_rad_s[0].to_degrees())),
    ("vehicle.rate_y_deg_s", |s| vehicle(s, |v| v.rate_b_rad_s[1].to_degrees())),
    ("vehicle.rate_z_deg_s", |s| vehicle(s, |v| v.rate_b_rad_s[2].to_degrees())),
    ("vehicle.specific_force_x_m_s2", |s| vehicle(s, |v| v.specific_force_b_m_s2[0])),
    ("vehicle.specific_force_y_m_s2", |s| vehicle(s, |v| v.specific_force_b_m_s2[1])),
    ("vehicle.specific_force_z_m_s2", |s| vehicle(s, |v| v.specific_force_b_m_s2[2])),
    // q and −q are the same rotation: the one with w >= 0 (as the frames carry it).
    ("vehicle.quat_w", |s| vehicle(s, |v| positive_w(v)[0])),
    ("vehicle.quat_x", |s| vehicle(s, |v| positive_w(v)[1])),
    ("vehicle.quat_y", |s| vehicle(s, |v| positive_w(v)[2])),
    ("vehicle.quat_z", |s| vehicle(s, |v| positive_w(v)[3])),
    ("vehicle.position_x_m", |s| vehicle(s, |v| v.position_w_m[0])),
    ("vehicle.position_y_m", |s| vehicle(s, |v| v.position_w_m[1])),
    ("vehicle.position_z_m", |s| vehicle(s, |v| v.position_w_m[2])),
    ("vehicle.velocity_x_m_s", |s| vehicle(s, |v| v.velocity_w_m_s[0])),
    ("vehicle.velocity_y_m_s", |s| vehicle(s, |v| v.velocity_w_m_s[1])),
    ("vehicle.velocity_z_m_s", |s| vehicle(s, |v| v.velocity_w_m_s[2])),
    ("vehicle.thrust_n", |s| vehicle(s, |v| v.thrust_n)),
    ("vehicle.propellant_kg", |s| vehicle(s, |v| v.propellant_kg)),
    ("vehicle.slosh1_y_deg", |s| vehicle(s, |v| v.slosh_rad[0][0].to_degrees())),
    ("vehicle.slosh1_z_deg", |s| vehicle(s, |v| v.slosh_rad[0][1].to_degrees())),
    ("vehicle.slosh2_y_deg", |s| vehicle(s, |v| v.slosh_rad[1][0].to_degrees())),
    ("vehicle.slosh2_z_deg", |s| vehicle(s, |v| v.slosh_rad[1][1].to_degrees())),
    ("vehicle.stand_force_x_n", |s| vehicle(s, |v| v.stand_force_b_n[0])),
    ("vehicle.stand_force_y_n", |s| vehicle(s, |v| v.stand_force_b_n[1])),
    ("vehicle.stand_force_z_n", |s| vehicle(s, |v| v.stand_force_b_n[2])),
    ("vehicle.stand_moment_x_n_m", |s| vehicle(s, |v| v.stand_moment_b_n_m[0])),
    ("vehicle.stand_moment_y_n_m", |s| vehicle(s, |v| v.stand_moment_b_n_m[1])),
    ("vehicle.stand_moment_z_n_m", |s| vehicle(s, |v| v.stand_moment_b_n_m[2])),
];

/// The vehicle's GNC sensors (with `[vehicle]` only): what the IMU and the altimeter read,
/// and the altimeter's truth. The IMU's truth is `vehicle.rate_*` and
/// `vehicle.specific_force_*` above.
const GNC: [(&str, Kind, Global); 14] = [
    ("vehicle.imu_rate_x_meas_rad_s", Kind::Measured, |s| s.gnc.imu.rate_rad_s[0]),
    ("vehicle.imu_rate_y_meas_rad_s", Kind::Measured, |s| s.gnc.imu.rate_rad_s[1]),
    ("vehicle.imu_rate_z_meas_rad_s", Kind::Measured, |s| s.gnc.imu.rate_rad_s[2]),
    ("vehicle.imu_rate_x_meas_deg_s", Kind::Measured, |s| s.gnc.imu.rate_rad_s[0].to_degrees()),
    ("vehicle.imu_rate_y_meas_deg_s", Kind::Measured, |s| s.gnc.imu.rate_rad_s[1].to_degrees()),
    ("vehicle.imu_rate_z_meas_deg_s", Kind::Measured, |s| s.gnc.imu.rate_rad_s[2].to_degrees()),
    ("vehicle.imu_specific_force_x_meas_m_s2", Kind::Measured, |s| s.gnc.imu.specific_force_m_s2[0]),
    ("vehicle.imu_specific_force_y_meas_m_s2", Kind::Measured, |s| s.gnc.imu.specific_force_m_s2[1]),
    ("vehicle.imu_specific_force_z_meas_m_s2", Kind::Measured, |s| s.gnc.imu.specific_force_m_s2[2]),
    ("vehicle.imu_rate_meas_valid", Kind::Measured, |s| f64::from(u8::from(!s.gnc.gyro_dropout))),
    ("vehicle.imu_accel_meas_valid", Kind::Measured, |s| f64::from(u8::from(!s.gnc.accel_dropout))),
    ("vehicle.altimeter_height_true_m", Kind::True, |s| s.gnc.altimeter_true_m),
    ("vehicle.altimeter_height_meas_m", Kind::Measured, |s| s.gnc.altimeter.height_m),
    ("vehicle.altimeter_meas_valid", Kind::Measured, |s| f64::from(u8::from(s.gnc.altimeter.valid))),
];

/// The landing part of the vehicle (legs, ground, commanded engine, RCS; 0 without them) and
/// the vehicle command in force.
const LANDING: [(&str, Kind, Global); 12] = [
    ("vehicle.height_above_ground_m", Kind::True, |s| vehicle(s, |v| v.landing.height_above_ground_m)),
    ("vehicle.clearance_m", Kind::True, |s| vehicle(s, |v| v.landing.clearance_m)),
    ("vehicle.contacts_touching", Kind::True, |s| vehicle(s, |v| v.landing.contacts_touching as f64)),
    ("vehicle.touchdown", Kind::True, |s| vehicle(s, |v| flag(v.landing.touchdown))),
    ("vehicle.touchdown_time_s", Kind::True, |s| vehicle(s, |v| v.landing.touchdown_time_s)),
    ("vehicle.engine_on", Kind::True, |s| vehicle(s, |v| flag(v.landing.engine_on))),
    ("vehicle.throttle_target", Kind::True, |s| vehicle(s, |v| v.landing.throttle_target)),
    // Bit n-1 is thruster n.
    ("vehicle.rcs_firing_bits", Kind::True, |s| vehicle(s, |v| bits(&v.landing.rcs_firing))),
    ("vehicle.rcs_propellant_kg", Kind::True, |s| vehicle(s, |v| v.landing.rcs_propellant_kg)),
    ("vehicle.throttle_cmd", Kind::Command, |s| s.vehicle_cmd.throttle),
    ("vehicle.engine_on_cmd", Kind::Command, |s| flag(s.vehicle_cmd.engine_on)),
    ("vehicle.legs_deploy_cmd", Kind::Command, |s| flag(s.vehicle_cmd.legs_deploy)),
];

/// Each leg's signals, named `vehicle.leg<N>_<name>` for N = 1 ..= [`MAX_LEGS`] (0 for a leg
/// the vehicle does not have).
const PER_LEG: [(&str, PerEma); 7] = [
    ("lambda_rad", |s, k| leg(s, k, |l| l.lambda_rad)),
    ("lambda_deg", |s, k| leg(s, k, |l| l.lambda_rad.to_degrees())),
    ("lambda_rate_rad_s", |s, k| leg(s, k, |l| l.lambda_rate_rad_s)),
    ("latched", |s, k| leg(s, k, |l| flag(l.latched))),
    ("contact", |s, k| leg(s, k, |l| flag(l.contact))),
    ("tip_height_m", |s, k| leg(s, k, |l| l.tip_height_m)),
    ("load_n", |s, k| leg(s, k, |l| l.load_n)),
];

/// Each RCS thruster's signals, named `vehicle.rcs<N>_<name>` for N = 1 ..= [`MAX_RCS`].
const PER_RCS: [(&str, Kind, PerEma); 2] = [
    ("firing", Kind::True, |s, k| vehicle(s, |v| flag(v.landing.rcs_firing[k]))),
    ("cmd", Kind::Command, |s, k| flag(s.vehicle_cmd.rcs_on[k])),
];

fn flag(b: bool) -> f64 {
    f64::from(u8::from(b))
}

fn bits(on: &[bool; MAX_RCS]) -> f64 {
    on.iter().enumerate().filter(|(_, b)| **b).map(|(n, _)| f64::from(1u32 << n)).sum()
}

fn leg(s: &Snapshot, k: usize, get: impl Fn(&LegTelemetry) -> f64) -> f64 {
    s.vehicle.as_ref().filter(|v| k < v.landing.leg_count).map_or(0.0, |v| get(&v.landing.legs[k]))
}

fn vehicle(s: &Snapshot, get: impl Fn(&VehicleOutputs) -> f64) -> f64 {
    s.vehicle.as_ref().map_or(0.0, get)
}

fn positive_w(v: &VehicleOutputs) -> [f64; 4] {
    let q = v.attitude_wb;
    if q[0] < 0.0 {
        q.map(|c| -c)
    } else {
        q
    }
}

/// The columns of `signals.csv` after `cycle,t_s`, in order.
pub const CSV_COLUMNS: [&str; 18] = [
    "gimbal.pitch_cmd_deg",
    "gimbal.yaw_cmd_deg",
    "gimbal.pitch_meas_deg",
    "gimbal.yaw_meas_deg",
    "ema1.stroke_true_mm",
    "ema2.stroke_true_mm",
    "ema1.stroke_cmd_mm",
    "ema2.stroke_cmd_mm",
    "ema1.stroke_rate_mm_s",
    "ema2.stroke_rate_mm_s",
    "ema1.motor_speed_true_rad_s",
    "ema2.motor_speed_true_rad_s",
    "ema1.motor_torque_n_m",
    "ema2.motor_torque_n_m",
    "ema1.force_true_n",
    "ema2.force_true_n",
    "ema1.current_a",
    "ema2.current_a",
];

/// The columns `signals.csv` adds when the mechanics is a vehicle.
pub const VEHICLE_CSV_COLUMNS: [&str; 26] = [
    "vehicle.rate_x_deg_s",
    "vehicle.rate_y_deg_s",
    "vehicle.rate_z_deg_s",
    "vehicle.specific_force_x_m_s2",
    "vehicle.specific_force_y_m_s2",
    "vehicle.specific_force_z_m_s2",
    "vehicle.quat_w",
    "vehicle.quat_x",
    "vehicle.quat_y",
    "vehicle.quat_z",
    "vehicle.position_x_m",
    "vehicle.position_y_m",
    "vehicle.position_z_m",
    "vehicle.velocity_x_m_s",
    "vehicle.velocity_y_m_s",
    "vehicle.velocity_z_m_s",
    "vehicle.thrust_n",
    "vehicle.propellant_kg",
    "vehicle.slosh1_y_deg",
    "vehicle.slosh1_z_deg",
    "vehicle.slosh2_y_deg",
    "vehicle.slosh2_z_deg",
    "vehicle.stand_force_x_n",
    "vehicle.stand_force_z_n",
    "vehicle.stand_moment_y_n_m",
    "vehicle.stand_moment_z_n_m",
];

/// The columns `signals.csv` adds when the IMU is modelled (its truth is in
/// [`VEHICLE_CSV_COLUMNS`]).
pub const IMU_CSV_COLUMNS: [&str; 8] = [
    "vehicle.imu_rate_x_meas_deg_s",
    "vehicle.imu_rate_y_meas_deg_s",
    "vehicle.imu_rate_z_meas_deg_s",
    "vehicle.imu_specific_force_x_meas_m_s2",
    "vehicle.imu_specific_force_y_meas_m_s2",
    "vehicle.imu_specific_force_z_meas_m_s2",
    "vehicle.imu_rate_meas_valid",
    "vehicle.imu_accel_meas_valid",
];

/// The columns `signals.csv` adds when an altimeter is fitted.
pub const ALTIMETER_CSV_COLUMNS: [&str; 3] =
    ["vehicle.altimeter_height_true_m", "vehicle.altimeter_height_meas_m", "vehicle.altimeter_meas_valid"];

/// The columns `signals.csv` adds when an actuator has a thermal network or inverter losses:
/// each actuator's losses and winding temperature.
pub const THERMAL_CSV_COLUMNS: [&str; 6] = [
    "ema1.motor_loss_w",
    "ema1.inverter_loss_w",
    "ema1.winding_temperature_c",
    "ema2.motor_loss_w",
    "ema2.inverter_loss_w",
    "ema2.winding_temperature_c",
];

/// The columns `signals.csv` adds when an actuator has a DC link or a protection: each
/// actuator's bus voltage, DC and supply currents, chopper power, trips and derating factor.
pub const POWER_CSV_COLUMNS: [&str; 12] = [
    "ema1.dc_bus_voltage_v",
    "ema1.dc_current_a",
    "ema1.supply_current_a",
    "ema1.chopper_power_w",
    "ema1.trip_flags",
    "ema1.derating_factor",
    "ema2.dc_bus_voltage_v",
    "ema2.dc_current_a",
    "ema2.supply_current_a",
    "ema2.chopper_power_w",
    "ema2.trip_flags",
    "ema2.derating_factor",
];

/// The columns `signals.csv` adds when the vehicle has legs or a ground (the landing): per leg
/// the vehicle has, then the landing state, per RCS thruster, and the vehicle command.
pub fn landing_csv_columns(legs: usize, thrusters: usize) -> Vec<String> {
    let mut out = Vec::new();
    for n in 1..=legs.min(MAX_LEGS) {
        for q in ["lambda_deg", "latched", "contact", "tip_height_m", "load_n"] {
            out.push(format!("vehicle.leg{n}_{q}"));
        }
    }
    for name in [
        "vehicle.height_above_ground_m",
        "vehicle.clearance_m",
        "vehicle.contacts_touching",
        "vehicle.touchdown",
        "vehicle.engine_on",
        "vehicle.throttle_target",
        "vehicle.rcs_propellant_kg",
    ] {
        out.push(name.to_string());
    }
    out.extend((1..=thrusters.min(MAX_RCS)).map(|n| format!("vehicle.rcs{n}_firing")));
    out.extend(["vehicle.throttle_cmd", "vehicle.engine_on_cmd", "vehicle.legs_deploy_cmd"].map(String::from));
    out
}

/// `vehicle.leg<N>_<rest>` or `vehicle.rcs<N>_<rest>`: the index N − 1 (N from 1 to `max`)
/// and the rest.
fn indexed<'a>(name: &'a str, prefix: &str, max: usize) -> Option<(usize, &'a str)> {
    let (digits, rest) = name.strip_prefix(prefix)?.split_once('_')?;
    let n: usize = digits.parse().ok()?;
    // One spelling per signal: `leg1`, not `leg01` or `leg+1`.
    ((1..=max).contains(&n) && n.to_string() == digits).then(|| (n - 1, rest))
}

/// A catalogue signal resolved once: reading it is one call, no lookup.
#[derive(Clone, Copy)]
pub struct SignalRef {
    get: Getter,
    kind: Kind,
    vehicle: bool,
}

#[derive(Clone, Copy)]
enum Getter {
    Global(Global),
    /// A signal of one of several like parts: an actuator, a leg, an RCS thruster.
    Ema(PerEma, usize),
}

impl std::fmt::Debug for SignalRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SignalRef").field("kind", &self.kind).field("vehicle", &self.vehicle).finish()
    }
}

impl SignalRef {
    /// The signal called `name`, if the catalogue has one.
    pub fn find(name: &str) -> Option<SignalRef> {
        if let Some((_, kind, get)) = GLOBAL.iter().find(|(n, _, _)| *n == name) {
            return Some(SignalRef { get: Getter::Global(*get), kind: *kind, vehicle: false });
        }
        if let Some((_, get)) = VEHICLE.iter().find(|(n, _)| *n == name) {
            return Some(SignalRef { get: Getter::Global(*get), kind: Kind::True, vehicle: true });
        }
        if let Some((_, kind, get)) = GNC.iter().chain(&LANDING).find(|(n, _, _)| *n == name) {
            return Some(SignalRef { get: Getter::Global(*get), kind: *kind, vehicle: true });
        }
        if let Some((k, q)) = indexed(name, "vehicle.leg", MAX_LEGS) {
            let (_, get) = PER_LEG.iter().find(|(n, _)| *n == q)?;
            return Some(SignalRef { get: Getter::Ema(*get, k), kind: Kind::True, vehicle: true });
        }
        if let Some((k, q)) = indexed(name, "vehicle.rcs", MAX_RCS) {
            let (_, kind, get) = PER_RCS.iter().find(|(n, _, _)| *n == q)?;
            return Some(SignalRef { get: Getter::Ema(*get, k), kind: *kind, vehicle: true });
        }
        let (ema, quantity) = name.split_once('.')?;
        let k = match ema {
            "ema1" => 0,
            "ema2" => 1,
            _ => return None,
        };
        let (_, kind, get) = PER_EMA.iter().find(|(q, _, _)| *q == quantity)?;
        Some(SignalRef { get: Getter::Ema(*get, k), kind: *kind, vehicle: false })
    }

    /// Its value in `snapshot`.
    #[inline]
    pub fn value(&self, snapshot: &Snapshot) -> f64 {
        match self.get {
            Getter::Global(get) => get(snapshot),
            Getter::Ema(get, k) => get(snapshot, k),
        }
    }

    /// True, measured, command or bench bookkeeping.
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// Whether it needs a vehicle (it reads 0 without one).
    pub fn needs_vehicle(&self) -> bool {
        self.vehicle
    }
}

/// Every name in the catalogue, in table order.
pub fn names() -> Vec<String> {
    let mut names: Vec<String> = GLOBAL.iter().map(|(n, _, _)| n.to_string()).collect();
    for k in 1..=2 {
        names.extend(PER_EMA.iter().map(|(q, _, _)| format!("ema{k}.{q}")));
    }
    names.extend(VEHICLE.iter().map(|(n, _)| n.to_string()));
    names.extend(GNC.iter().chain(&LANDING).map(|(n, _, _)| n.to_string()));
    for n in 1..=MAX_LEGS {
        names.extend(PER_LEG.iter().map(|(q, _)| format!("vehicle.leg{n}_{q}")));
    }
    for n in 1..=MAX_RCS {
        names.extend(PER_RCS.iter().map(|(q, _, _)| format!("vehicle.rcs{n}_{q}")));
    }
    names
}

/// Resolve names that must exist (the fixed tables of `signals.csv` and the reference
/// protocol); a missing one is a bug of those tables, caught by the tests.
pub(crate) fn resolve_all<const N: usize>(names: [&str; N]) -> [SignalRef; N] {
    names.map(|name| SignalRef::find(name).unwrap_or_else(|| panic!("`{name}` is not in the signal catalogue")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snapshot() -> Snapshot {
        let mut s = Snapshot { cycle: 7, time_s: 0.008, ..Snapshot::default() };
        s.ema[1].stroke_m = 0.012;
        s.meas[1].stroke_m = 0.0125;
        s.meas[0].motor_angle_rad = 7.0;
        s.gimbal_true_rad = [0.01, -0.02];
        s
    }

    /// Names are unique, end with a unit or are a count, and carry `_true`/`_meas` by kind
    /// wherever the other kind of the same quantity exists too.
    #[test]
    fn every_name_is_unique_and_says_true_or_measured_where_both_exist() {
        let all = names();
        let mut sorted = all.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), all.len(), "duplicate names");
        let quantity = |name: &str| name.replace("_true", "").replace("_meas", "");
        let measured: Vec<String> =
            all.iter().filter(|n| SignalRef::find(n).unwrap().kind() == Kind::Measured).map(|n| quantity(n)).collect();
        for name in &all {
            match SignalRef::find(name).unwrap().kind() {
                Kind::Measured => assert!(name.contains("_meas"), "{name}"),
                // A true quantity says so exactly when a measured one exists too.
                Kind::True => assert_eq!(name.contains("_true"), measured.contains(&quantity(name)), "{name}"),
                Kind::Command => assert!(name.contains("_cmd"), "{name}"),
                Kind::Bench => {}
            }
        }
    }

    #[test]
    fn the_csv_and_its_vehicle_columns_are_catalogue_names() {
        for name in CSV_COLUMNS
            .iter()
            .chain(&VEHICLE_CSV_COLUMNS)
            .chain(&IMU_CSV_COLUMNS)
            .chain(&ALTIMETER_CSV_COLUMNS)
            .chain(&THERMAL_CSV_COLUMNS)
            .chain(&POWER_CSV_COLUMNS)
        {
            assert!(SignalRef::find(name).is_some(), "{name}");
        }
    }

    #[test]
    fn a_signal_reads_its_own_quantity_in_its_unit() {
        let s = snapshot();
        let read = |name: &str| SignalRef::find(name).unwrap().value(&s);
        assert_eq!(read("cycle"), 7.0);
        assert_eq!(read("ema2.stroke_true_mm"), 12.0);
        assert_eq!(read("ema2.stroke_meas_m"), 0.0125);
        assert!((read("ema1.resolver_meas_rad") - (7.0 - std::f64::consts::TAU)).abs() < 1e-12);
        assert!((read("gimbal.yaw_true_deg") + 0.02f64.to_degrees()).abs() < 1e-12);
        // Without a vehicle its quantities read 0.
        assert_eq!(read("vehicle.thrust_n"), 0.0);
        let mut heated = snapshot();
        heated.ema[0].winding_temperature_c = 61.5;
        heated.ema[0].inverter_losses.total_w = 12.25;
        heated.ema[1].motor_loss_w = 3.5;
        let read_heated = |name: &str| SignalRef::find(name).unwrap().value(&heated);
        assert_eq!(read_heated("ema1.winding_temperature_c"), 61.5);
        assert_eq!(read_heated("ema1.inverter_loss_w"), 12.25);
        assert_eq!(read_heated("ema2.motor_loss_w"), 3.5);
        assert_eq!(read_heated("ema2.winding_temperature_c"), 0.0);
        heated.ema[1].dc_bus.voltage_v = 262.5;
        heated.ema[1].dc_bus.chopper_power_w = 40.0;
        heated.ema[1].trips = ema_models::TripFlags { under_voltage: true, ..Default::default() };
        heated.ema[0].derating_factor = 0.75;
        let read_heated = |name: &str| SignalRef::find(name).unwrap().value(&heated);
        assert_eq!(read_heated("ema2.dc_bus_voltage_v"), 262.5);
        assert_eq!(read_heated("ema2.chopper_power_w"), 40.0);
        assert_eq!((read_heated("ema2.trip_flags"), read_heated("ema2.tripped")), (4.0, 1.0));
        assert_eq!((read_heated("ema1.trip_flags"), read_heated("ema1.tripped")), (0.0, 0.0));
        assert_eq!(read_heated("ema1.derating_factor"), 0.75);
        assert!(SignalRef::find("vehicle.thrust_n").unwrap().needs_vehicle());
        assert!(SignalRef::find("ema3.stroke_true_m").is_none());
        // The GNC sensors' readings, and their validity as 0 or 1.
        let mut s = snapshot();
        s.gnc.imu.rate_rad_s[1] = 0.25;
        s.gnc.imu.specific_force_m_s2[2] = -9.5;
        s.gnc.gyro_dropout = true;
        s.gnc.altimeter = AltimeterReading { height_m: 12.5, valid: true };
        s.gnc.altimeter_true_m = 12.25;
        let read = |name: &str| SignalRef::find(name).unwrap().value(&s);
        assert!((read("vehicle.imu_rate_y_meas_deg_s") - 0.25f64.to_degrees()).abs() < 1e-12);
        assert_eq!(read("vehicle.imu_specific_force_z_meas_m_s2"), -9.5);
        assert_eq!((read("vehicle.imu_rate_meas_valid"), read("vehicle.imu_accel_meas_valid")), (0.0, 1.0));
        assert_eq!(read("vehicle.altimeter_height_meas_m"), 12.5);
        assert_eq!(read("vehicle.altimeter_height_true_m"), 12.25);
        assert_eq!(read("vehicle.altimeter_meas_valid"), 1.0);
        assert!(SignalRef::find("vehicle.altimeter_meas_valid").unwrap().needs_vehicle());
    }

    /// Leg and thruster signals by number (1-based, one spelling), 0 for a leg the vehicle does
    /// not have; the command in force and what the vehicle made of it.
    #[test]
    fn landing_signals_read_their_leg_their_thruster_and_the_command() {
        let mut v = VehicleOutputs::default();
        v.landing.leg_count = 3;
        v.landing.legs[2] = LegTelemetry { lambda_rad: 1.5, latched: true, load_n: 123.0, ..LegTelemetry::default() };
        v.landing.legs[3].load_n = 99.0; // beyond leg_count: not a leg of this vehicle
        v.landing.rcs_firing[0] = true;
        v.landing.rcs_firing[7] = true;
        v.landing.throttle_target = 0.4;
        let s = Snapshot {
            vehicle: Some(v),
            vehicle_cmd: VehicleCommand { throttle: 2.5, engine_on: true, ..VehicleCommand::default() },
            ..snapshot()
        };
        let read = |name: &str| SignalRef::find(name).unwrap_or_else(|| panic!("{name}")).value(&s);
        assert_eq!(read("vehicle.leg3_lambda_rad"), 1.5);
        assert!((read("vehicle.leg3_lambda_deg") - 1.5f64.to_degrees()).abs() < 1e-12);
        assert_eq!((read("vehicle.leg3_latched"), read("vehicle.leg3_load_n")), (1.0, 123.0));
        assert_eq!(read("vehicle.leg4_load_n"), 0.0);
        assert_eq!(
            (read("vehicle.rcs1_firing"), read("vehicle.rcs2_firing"), read("vehicle.rcs8_firing")),
            (1.0, 0.0, 1.0)
        );
        assert_eq!(read("vehicle.rcs_firing_bits"), 129.0);
        assert_eq!((read("vehicle.throttle_cmd"), read("vehicle.throttle_target")), (2.5, 0.4));
        assert_eq!((read("vehicle.engine_on_cmd"), read("vehicle.rcs1_cmd")), (1.0, 0.0));
        for bad in [
            "vehicle.leg0_load_n",
            "vehicle.leg9_load_n",
            "vehicle.leg03_load_n",
            "vehicle.leg+3_load_n",
            "vehicle.rcs9_firing",
            "vehicle.leg3_mass_kg",
        ] {
            assert!(SignalRef::find(bad).is_none(), "{bad}");
        }
        assert_eq!(SignalRef::find("vehicle.rcs3_cmd").unwrap().kind(), Kind::Command);
        // The landing columns are catalogue names.
        for name in landing_csv_columns(4, 4) {
            assert!(SignalRef::find(&name).is_some(), "{name}");
        }
        assert_eq!(landing_csv_columns(MAX_LEGS + 3, MAX_RCS + 1).len(), 5 * MAX_LEGS + 7 + MAX_RCS + 3);
    }
}
