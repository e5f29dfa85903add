//! The FMU's model in safe Rust: parameters and inputs by value reference, the bench built
//! from the configuration by `bench::build` (the very code `tvc-hil run` uses), and
//! `doStep` as whole bench cycles, each the bench's own `substeps` physics steps
//! ([`hil_core::BenchSystem::update`]). The C ABI ([`crate::abi`]) is a thin shell over
//! this; the tests drive it directly too.

use std::path::{Path, PathBuf};

use bench::build::{build_bench, BuildInputs};
use bench::config::{BenchConfig, CutPoint};
use bench::protocol::{Inbound, TvcCommand};
use bench::signals::SignalRef;
use bench::system::TvcBench;
use can_protocol::{Database, TVC_BENCH_DBC};
use hil_core::BenchSystem;

use crate::variables::{variables, Causality, Target, Type, Var, Variant};

/// The FMI state the model is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// After instantiation or reset: parameters and inputs may be set.
    Instantiated,
    /// Between EnterInitializationMode and ExitInitializationMode.
    Initialization,
    /// Stepping.
    Step,
    /// After Terminate, or after an error that left no model.
    Terminated,
}

/// A value a parameter was set to (overrides the configuration's key).
#[derive(Clone, Debug, PartialEq)]
enum Override {
    Float(f64),
    Int(i32),
}

/// The built bench and what reads it.
struct Built {
    bench: TvcBench,
    /// The effective configuration (after the parameters), for reading parameters back.
    table: toml::Table,
    /// One resolved signal per output variable, in value-reference order.
    outputs: Vec<SignalRef>,
    period_s: f64,
    /// Each actuator's cut point: which inputs drive it.
    cut_points: [CutPoint; 2],
}

/// One FMU instance's model.
pub struct Model {
    variant: Variant,
    vars: Vec<Var>,
    mode: Mode,
    config_file: String,
    config_toml: String,
    /// Per variable: the value a parameter was set to, or the input's value.
    overrides: Vec<Option<Override>>,
    inputs: Vec<f64>,
    /// The inputs of the cycle in progress (see [`Model::do_step`]).
    latched: Vec<f64>,
    /// The default configuration of the variant, for the parameters' start values.
    default_table: toml::Table,
    built: Option<Built>,
    /// Parameters set in initialization mode: rebuild at ExitInitializationMode.
    dirty: bool,
    start_time_s: f64,
    cycles: u64,
    /// A communication step that was not a whole number of cycles was seen (warned once).
    pub fractional_step_seen: bool,
}

/// The first value reference of the inputs (they are contiguous: 100..).
const FIRST_INPUT_VR: u32 = 100;

impl Model {
    /// A model of `variant` with every variable at its start value.
    pub fn new(variant: Variant) -> Model {
        let vars = variables(variant);
        let (text, _) = variant.default_config();
        let default_table = text.parse::<toml::Table>().expect("the embedded configuration parses");
        Model {
            variant,
            overrides: vec![None; vars.len()],
            inputs: vec![0.0; vars.iter().filter(|v| v.causality == Causality::Input).count()],
            latched: vec![0.0; vars.iter().filter(|v| v.causality == Causality::Input).count()],
            vars,
            mode: Mode::Instantiated,
            config_file: String::new(),
            config_toml: String::new(),
            default_table,
            built: None,
            dirty: false,
            start_time_s: 0.0,
            cycles: 0,
            fractional_step_seen: false,
        }
    }

    /// The variant.
    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Bench cycles run since initialization.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// The variable `vr` names.
    fn var(&self, vr: u32) -> Result<(usize, Var), String> {
        match self.vars.binary_search_by_key(&vr, |v| v.vr) {
            Ok(i) => Ok((i, self.vars[i])),
            Err(_) => Err(format!("unknown value reference {vr}")),
        }
    }

    fn check_settable(&self, var: &Var) -> Result<(), String> {
        let ok = match var.causality {
            Causality::Input => self.mode != Mode::Terminated,
            Causality::StructuralParameter => self.mode == Mode::Instantiated,
            Causality::Parameter => matches!(self.mode, Mode::Instantiated | Mode::Initialization),
            Causality::Independent | Causality::Output => false,
        };
        if ok {
            Ok(())
        } else {
            Err(format!("variable {} ({:?}) cannot be set in {:?} mode", var.name, var.causality, self.mode))
        }
    }

    fn check_type(var: &Var, ty: Type) -> Result<(), String> {
        if var.ty == ty {
            Ok(())
        } else {
            Err(format!("variable {} is {:?}, not {ty:?}", var.name, var.ty))
        }
    }

    /// Set a Float64 variable.
    pub fn set_f64(&mut self, vr: u32, value: f64) -> Result<(), String> {
        // The inputs first, without the table lookup: what an importer sets every step.
        if let (Some(k), false) = (vr.checked_sub(FIRST_INPUT_VR), self.mode == Mode::Terminated) {
            if let Some(slot) = self.inputs.get_mut(k as usize) {
                *slot = value;
                return Ok(());
            }
        }
        let (i, var) = self.var(vr)?;
        Self::check_type(&var, Type::Float64)?;
        self.check_settable(&var)?;
        if var.causality == Causality::Input {
            self.inputs[(vr - FIRST_INPUT_VR) as usize] = value;
            return Ok(());
        }
        if !value.is_finite() {
            return Err(format!("parameter {} must be finite, got {value}", var.name));
        }
        self.overrides[i] = Some(Override::Float(value));
        self.dirty |= self.mode == Mode::Initialization;
        Ok(())
    }

    /// Set an Int32 variable.
    pub fn set_i32(&mut self, vr: u32, value: i32) -> Result<(), String> {
        let (i, var) = self.var(vr)?;
        Self::check_type(&var, Type::Int32)?;
        self.check_settable(&var)?;
        self.overrides[i] = Some(Override::Int(value));
        Ok(())
    }

    /// Set a String variable.
    pub fn set_string(&mut self, vr: u32, value: &str) -> Result<(), String> {
        let (_, var) = self.var(vr)?;
        Self::check_type(&var, Type::String)?;
        self.check_settable(&var)?;
        match var.target {
            Target::ConfigFile => self.config_file = value.to_string(),
            Target::ConfigToml => self.config_toml = value.to_string(),
            _ => return Err(format!("variable {} cannot be set", var.name)),
        }
        self.dirty |= self.mode == Mode::Initialization;
        Ok(())
    }

    /// A Float64 variable's value.
    pub fn get_f64(&self, vr: u32) -> Result<f64, String> {
        // The outputs first, without the table lookup: what an importer reads every step.
        if let (Some(b), Some(k)) = (&self.built, vr.checked_sub(crate::variables::FIRST_OUTPUT_VR)) {
            if let Some(signal) = b.outputs.get(k as usize) {
                return Ok(signal.value(b.bench.snapshot()));
            }
        }
        let (i, var) = self.var(vr)?;
        Self::check_type(&var, Type::Float64)?;
        Ok(match var.target {
            Target::None => self.time_s(),
            Target::Key(path) => match &self.overrides[i] {
                Some(Override::Float(v)) => *v,
                _ => key_f64(self.table(), path).ok_or_else(|| format!("{}: not in the configuration", var.name))?,
            },
            Target::GimbalCmd(_) | Target::TorqueDemand(_) | Target::VoltageDq(..) => {
                self.inputs[(vr - FIRST_INPUT_VR) as usize]
            }
            Target::Signal(_) => match &self.built {
                Some(b) => b.outputs[(vr - crate::variables::FIRST_OUTPUT_VR) as usize].value(b.bench.snapshot()),
                None => 0.0,
            },
            Target::ConfigFile | Target::ConfigToml => unreachable!("String variables"),
        })
    }

    /// An Int32 variable's value.
    pub fn get_i32(&self, vr: u32) -> Result<i32, String> {
        let (i, var) = self.var(vr)?;
        Self::check_type(&var, Type::Int32)?;
        match (&self.overrides[i], var.target) {
            (Some(Override::Int(v)), _) => Ok(*v),
            (_, Target::Key(path)) => key_f64(self.table(), path)
                .map(|v| v as i32)
                .ok_or_else(|| format!("{}: not in the configuration", var.name)),
            _ => Err(format!("variable {} has no value", var.name)),
        }
    }

    /// A String variable's value.
    pub fn get_string(&self, vr: u32) -> Result<&str, String> {
        let (_, var) = self.var(vr)?;
        Self::check_type(&var, Type::String)?;
        match var.target {
            Target::ConfigFile => Ok(&self.config_file),
            Target::ConfigToml => Ok(&self.config_toml),
            _ => Err(format!("variable {} has no value", var.name)),
        }
    }

    /// The configuration parameters are read from: the built one, else the default.
    fn table(&self) -> &toml::Table {
        self.built.as_ref().map_or(&self.default_table, |b| &b.table)
    }

    /// Model time, s: the start time plus the cycles run.
    pub fn time_s(&self) -> f64 {
        match &self.built {
            Some(b) => self.start_time_s + self.cycles as f64 * b.period_s,
            None => self.start_time_s,
        }
    }

    /// EnterInitializationMode: build the bench from the configuration and the parameters.
    pub fn enter_initialization(&mut self, start_time_s: f64) -> Result<(), String> {
        if self.mode != Mode::Instantiated {
            return Err(format!("EnterInitializationMode in {:?} mode", self.mode));
        }
        if !start_time_s.is_finite() {
            return Err(format!("start time must be finite, got {start_time_s}"));
        }
        self.start_time_s = start_time_s;
        self.built = Some(self.build()?);
        self.dirty = false;
        self.mode = Mode::Initialization;
        Ok(())
    }

    /// ExitInitializationMode: rebuild when a parameter changed meanwhile.
    pub fn exit_initialization(&mut self) -> Result<(), String> {
        if self.mode != Mode::Initialization {
            return Err(format!("ExitInitializationMode in {:?} mode", self.mode));
        }
        if self.dirty {
            self.built = Some(self.build()?);
            self.dirty = false;
        }
        self.mode = Mode::Step;
        Ok(())
    }

    /// DoStep from `current_s` by `step_s`: the whole bench cycles that end at or before
    /// `current_s + step_s` are run (a remainder of less than one cycle is carried to the
    /// next step: see docs/fmu.md), each with the inputs in force at its start.
    pub fn do_step(&mut self, current_s: f64, step_s: f64) -> Result<(), String> {
        if self.mode != Mode::Step {
            return Err(format!("DoStep in {:?} mode", self.mode));
        }
        if !(step_s.is_finite() && step_s >= 0.0 && current_s.is_finite()) {
            return Err(format!("DoStep: step size {step_s} s at {current_s} s: must be finite and >= 0"));
        }
        let Some(built) = self.built.as_mut() else { return Err("DoStep without a model".into()) };
        let target = (current_s + step_s - self.start_time_s) / built.period_s;
        // A step within a millionth of a cycle of a cycle boundary ends on it (floating-point
        // communication points).
        let end = (target + 1e-6).floor().max(0.0) as u64;
        if (target - end as f64).abs() > 1e-6 {
            self.fractional_step_seen = true;
        }
        // A cycle takes the inputs in force at its start (as the bench takes the frames that
        // came before it): a step that begins inside the cycle the previous step began keeps
        // that cycle's inputs; the cycles that begin within this step take this step's.
        let next_start = self.cycles as f64;
        let begins_mid_cycle = (current_s - self.start_time_s) / built.period_s > next_start + 1e-6;
        if !begins_mid_cycle {
            self.latched.copy_from_slice(&self.inputs);
        }
        while self.cycles < end {
            apply_inputs(&mut built.bench, &built.cut_points, &self.latched);
            built.bench.update(self.cycles);
            self.cycles += 1;
            self.latched.copy_from_slice(&self.inputs);
        }
        Ok(())
    }

    /// Terminate.
    pub fn terminate(&mut self) {
        self.mode = Mode::Terminated;
    }

    /// Reset: every variable back to its start value, the model as after instantiation.
    pub fn reset(&mut self) {
        *self = Model::new(self.variant);
    }

    /// The configuration's text and name, and the directory its relative paths are from.
    fn config_source(&self) -> Result<(String, String, Option<PathBuf>), String> {
        if !self.config_toml.is_empty() {
            return Ok((self.config_toml.clone(), "<parameter config_toml>".into(), None));
        }
        if !self.config_file.is_empty() {
            let path = Path::new(&self.config_file);
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("parameter config_file: cannot read {}: {e}", path.display()))?;
            let dir = path.parent().map(Path::to_path_buf);
            return Ok((text, self.config_file.clone(), dir));
        }
        let (text, name) = self.variant.default_config();
        Ok((text.to_string(), name.to_string(), None))
    }

    /// The bench the configuration and the parameters describe.
    fn build(&self) -> Result<Built, String> {
        let (text, name, dir) = self.config_source()?;
        let mut table = text.parse::<toml::Table>().map_err(|e| format!("{name}: {e}"))?;
        let mut overridden = false;
        for (var, value) in self.vars.iter().zip(&self.overrides) {
            if let (Target::Key(path), Some(value)) = (var.target, value) {
                let value = match *value {
                    Override::Float(v) => toml::Value::Float(v),
                    Override::Int(v) => toml::Value::Integer(i64::from(v)),
                };
                set_key(&mut table, path, value).map_err(|why| format!("parameter {}: {why}", var.name))?;
                overridden = true;
            }
        }
        let text = if overridden { table.to_string() } else { text };
        let mut config = BenchConfig::from_toml(&text, &name).map_err(|e| e.to_string())?;
        if let Some(dir) = dir {
            for file in [config.bus.dbc.as_mut(), config.bus.mapping.as_mut()].into_iter().flatten() {
                if file.is_relative() {
                    *file = dir.join(&*file);
                }
            }
        }
        // No bus, so no command watchdog: the importer's inputs are the commands.
        config.watchdog = None;
        let (database, dbc_name) = match &config.bus.dbc {
            Some(path) => {
                let db_name = path.display().to_string();
                (Database::from_file(path).map_err(|e| format!("{db_name}: {e}"))?, db_name)
            }
            None => (Database::from_dbc_str(TVC_BENCH_DBC).map_err(|e| e.to_string())?, "<embedded DBC>".to_string()),
        };
        if self.variant == Variant::Vehicle && config.vehicle.is_none() {
            return Err(format!("{name}: the vehicle FMU needs a configuration with a [vehicle]"));
        }
        if self.variant == Variant::Stand && config.vehicle.is_some() {
            return Err(format!("{name}: the stand FMU takes a configuration without [vehicle] (use the vehicle FMU)"));
        }
        let inputs =
            BuildInputs { config_name: &name, database: &database, dbc_name: &dbc_name, send_loop_status: false };
        let bench = build_bench(&config, inputs).map_err(|e| e.to_string())?;
        let outputs = self
            .vars
            .iter()
            .filter_map(|v| match v.target {
                Target::Signal(s) => Some(SignalRef::find(s).ok_or_else(|| format!("no signal {s}"))),
                _ => None,
            })
            .collect::<Result<Vec<_>, _>>()?;
        let cut_points = [config.actuator[0].cut_point, config.actuator[1].cut_point];
        Ok(Built { bench, table, outputs, period_s: config.loop_.period_s, cut_points })
    }
}

/// Hand the inputs to the bench as the requests a flight computer's or a board's frames
/// make: the gimbal command, and each actuator's demand at its cut point (the bench would
/// ignore the others).
fn apply_inputs(bench: &mut TvcBench, cut_points: &[CutPoint; 2], inputs: &[f64]) {
    bench.request(Inbound::Command(TvcCommand { pitch_deg: inputs[0], yaw_deg: inputs[1] }));
    for (k, cut) in cut_points.iter().enumerate() {
        match cut {
            CutPoint::FlightComputer => {}
            CutPoint::EmaController => bench.request(Inbound::TorqueDemand { actuator: k, torque_n_m: inputs[2 + k] }),
            CutPoint::DriveVoltage => {
                bench.request(Inbound::VoltageDemand { actuator: k, volts_dq: [inputs[4 + 2 * k], inputs[5 + 2 * k]] })
            }
        }
    }
}

/// The number at `path` in `table` (an integer read as a float).
pub fn key_f64(table: &toml::Table, path: &[&str]) -> Option<f64> {
    let (first, rest) = path.split_first()?;
    let mut value = table.get(*first)?;
    for part in rest {
        value = match value {
            toml::Value::Table(t) => t.get(*part)?,
            toml::Value::Array(a) => a.get(part.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    match value {
        toml::Value::Float(v) => Some(*v),
        toml::Value::Integer(v) => Some(*v as f64),
        _ => None,
    }
}

/// Put `value` at `path` in `table`, making the tables on the way; an array index must exist.
fn set_key(table: &mut toml::Table, path: &[&str], value: toml::Value) -> Result<(), String> {
    let new_table = || toml::Value::Table(toml::Table::new());
    let (first, rest) = path.split_first().ok_or("empty key")?;
    let Some((last, middle)) = rest.split_last() else {
        table.insert(first.to_string(), value);
        return Ok(());
    };
    let mut here = table.entry(first.to_string()).or_insert_with(new_table);
    for (depth, part) in middle.iter().enumerate() {
        let key = path[..=depth].join(".");
        here = match here {
            toml::Value::Table(t) => t.entry(part.to_string()).or_insert_with(new_table),
            toml::Value::Array(items) => {
                let n = items.len();
                let index = part.parse::<usize>().map_err(|_| format!("{key} is an array"))?;
                items.get_mut(index).ok_or_else(|| format!("{key} has {n} entries, no [{index}]"))?
            }
            _ => return Err(format!("{key} is not a table")),
        };
    }
    match here {
        toml::Value::Table(t) => {
            t.insert(last.to_string(), value);
            Ok(())
        }
        _ => Err(format!("{} is not a table", path[..path.len() - 1].join("."))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vr(variant: Variant, name: &str) -> u32 {
        variables(variant).iter().find(|v| v.name == name).map(|v| v.vr).expect(name)
    }

    #[test]
    fn set_key_walks_tables_and_array_indices() {
        let mut t: toml::Table = "[[actuator]]\nname = \"a\"\n[[actuator]]\nname = \"b\"\n".parse().unwrap();
        set_key(&mut t, &["actuator", "1", "motor", "level"], toml::Value::Integer(2)).unwrap();
        assert_eq!(key_f64(&t, &["actuator", "1", "motor", "level"]), Some(2.0));
        assert_eq!(key_f64(&t, &["actuator", "0", "motor", "level"]), None);
        let err = set_key(&mut t, &["actuator", "2", "motor", "level"], toml::Value::Integer(2)).unwrap_err();
        assert!(err.contains("no [2]"), "{err}");
    }

    /// A parameter replaces its configuration key: a 2 deg gimbal limit clamps a 5 deg
    /// command to 2 deg, and the parameter reads back as set.
    #[test]
    fn a_parameter_overrides_the_configuration() {
        let v = Variant::Stand;
        let mut m = Model::new(v);
        assert_eq!(m.get_f64(vr(v, "stand.gimbal_limit_deg")).unwrap(), 6.0);
        m.set_f64(vr(v, "stand.gimbal_limit_deg"), 2.0).unwrap();
        m.enter_initialization(0.0).unwrap();
        m.exit_initialization().unwrap();
        m.set_f64(vr(v, "pitch_cmd_deg"), 5.0).unwrap();
        m.do_step(0.0, 1e-3).unwrap();
        assert_eq!(m.get_f64(vr(v, "gimbal.pitch_cmd_deg")).unwrap(), 2.0);
        assert_eq!(m.get_f64(vr(v, "stand.gimbal_limit_deg")).unwrap(), 2.0);
        assert!(m.set_f64(vr(v, "stand.gimbal_limit_deg"), 3.0).is_err(), "fixed after initialization");
    }

    /// Steps of 1.5 periods run whole cycles and carry the half: 1 cycle after the first
    /// step, 3 after the second; the time reads the whole cycles run.
    #[test]
    fn a_fractional_step_carries_the_remainder() {
        let mut m = Model::new(Variant::Stand);
        m.enter_initialization(0.0).unwrap();
        m.exit_initialization().unwrap();
        m.do_step(0.0, 1.5e-3).unwrap();
        assert_eq!(m.cycles(), 1);
        assert!(m.fractional_step_seen);
        m.do_step(1.5e-3, 1.5e-3).unwrap();
        assert_eq!(m.cycles(), 3);
        assert_eq!(m.time_s(), 3e-3);
    }

    #[test]
    fn the_stand_fmu_refuses_a_vehicle_configuration() {
        let mut m = Model::new(Variant::Stand);
        m.set_string(1, "").unwrap();
        m.set_string(2, Variant::Vehicle.default_config().0).unwrap();
        let err = m.enter_initialization(0.0).unwrap_err();
        assert!(err.contains("vehicle FMU"), "{err}");
        assert_eq!(m.mode(), Mode::Instantiated);
    }

    /// The stand with EMA1's cut point moved (a copy of a shipped configuration).
    fn with_cut_point(config: &str, cut: &str) -> Model {
        let text = std::fs::read_to_string(format!("{}/../configs/{config}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let text = text.replacen("name = \"EMA1\"", &format!("name = \"EMA1\"\ncut_point = \"{cut}\""), 1);
        let mut m = Model::new(Variant::Stand);
        m.set_string(2, &text).unwrap();
        m.enter_initialization(0.0).unwrap();
        m.exit_initialization().unwrap();
        m
    }

    /// At the ema_controller cut point the torque demand input drives EMA1: at PDE level 1
    /// the demand passes straight to the motor (configs/callisto.toml), so the motor torque
    /// output is the input, and the motor turns its way from rest; EMA2, at the flight
    /// computer cut point, ignores its torque input (the same run with it at 0 or not).
    #[test]
    fn the_torque_demand_input_drives_an_actuator_at_the_ema_controller_cut_point() {
        let v = Variant::Stand;
        let run = |ema2_torque: f64| {
            let mut m = with_cut_point("callisto.toml", "ema_controller");
            m.set_f64(vr(v, "ema1.torque_demand_n_m"), 0.5).unwrap();
            m.set_f64(vr(v, "ema2.torque_demand_n_m"), ema2_torque).unwrap();
            for k in 0..20 {
                m.do_step(k as f64 * 1e-3, 1e-3).unwrap();
            }
            ["ema1.motor_torque_n_m", "ema1.motor_speed_true_rad_s", "ema2.motor_torque_n_m", "ema2.stroke_true_mm"]
                .map(|name| m.get_f64(vr(v, name)).unwrap())
        };
        let [torque1, speed1, torque2, stroke2] = run(0.5);
        assert_eq!(torque1, 0.5);
        assert!(speed1 > 0.0);
        assert_eq!([torque2, stroke2], run(0.0)[2..]);
    }

    /// At the drive_voltage cut point (3/3/6 configuration) a q voltage drives EMA1's motor:
    /// a positive v_q turns it forward from rest; with 0 V it stays at rest.
    #[test]
    fn the_voltage_inputs_drive_an_actuator_at_the_drive_voltage_cut_point() {
        let v = Variant::Stand;
        let speed_after = |volts_q: f64| {
            let mut m = with_cut_point("callisto-hifi.toml", "drive_voltage");
            m.set_f64(vr(v, "ema1.voltage_q_v"), volts_q).unwrap();
            for k in 0..5 {
                m.do_step(k as f64 * 1e-3, 1e-3).unwrap();
            }
            m.get_f64(vr(v, "ema1.motor_speed_true_rad_s")).unwrap()
        };
        assert!(speed_after(20.0) > 0.0);
        assert!(speed_after(-20.0) < 0.0);
        assert_eq!(speed_after(0.0), 0.0);
    }
}
