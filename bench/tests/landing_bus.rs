//! The landing over the bus, in process (issue 14): the flight computer's `TVC_VEHICLE_CMD`
//! deploys the legs, a throttle outside the engine's range is clamped and counted, a frame
//! with a bad CRC or a stale counter is counted and changes nothing, and the landing
//! telemetry (`VEH_LEG1..4`, `VEH_LANDING`) decodes with the DBC to what the vehicle reports.
//! User protocols drive the same command through `vehicle.*_cmd` inputs.

mod common;

use std::path::Path;

use bench::build::{check_signal_count, BuildError};
use bench::config::BenchConfig;
use bench::mapping::{MappedProtocol, MappingContext, MappingFile};
use bench::protocol::{Inbound, Protocol};
use bench::system::TvcBench;
use can_protocol::{Database, E2eSender, Frame, TVC_BENCH_DBC};
use hil_core::{BenchSystem, LoopStatus, RxFrame, TxQueue};
use vehicle_loop::vehicle::{VehicleOutputs, MAX_RCS};

const LANDING: &str = "callisto-landing.toml";

fn config_text(name: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs").join(name)).unwrap()
}

fn landing_config() -> BenchConfig {
    BenchConfig::from_toml(&config_text(LANDING), LANDING).expect("the landing config loads")
}

fn db() -> Database {
    Database::from_dbc_str(TVC_BENCH_DBC).unwrap()
}

/// The flight computer's side of `TVC_VEHICLE_CMD`: encoded with the DBC, sealed with the
/// next alive counter.
struct Fc {
    db: Database,
    sender: E2eSender,
}

/// One vehicle command.
#[derive(Clone, Copy)]
struct Cmd {
    throttle: f64,
    engine_on: bool,
    legs_deploy: bool,
    rcs: [bool; 4],
}

/// TVC_VEHICLE_CMD.Throttle's factor (the DBC).
const THROTTLE_LSB: f64 = 1e-4;

const HOVER: Cmd = Cmd { throttle: 0.599, engine_on: true, legs_deploy: false, rcs: [false; 4] };

impl Fc {
    fn new() -> Self {
        Fc { db: db(), sender: E2eSender::default() }
    }
    fn frame(&mut self, c: Cmd) -> Frame {
        let m = self.db.message("TVC_VEHICLE_CMD").unwrap();
        let mut f = m.new_frame();
        let set = |f: &mut Frame, name: &str, v: f64| {
            m.signal(name).unwrap().encode(f.data_mut(), v);
        };
        set(&mut f, "Throttle", c.throttle);
        set(&mut f, "EngineOn", f64::from(u8::from(c.engine_on)));
        set(&mut f, "LegsDeploy", f64::from(u8::from(c.legs_deploy)));
        for (n, on) in c.rcs.iter().enumerate() {
            set(&mut f, &format!("Rcs{}", n + 1), f64::from(u8::from(*on)));
        }
        self.sender.seal(m, &mut f);
        f
    }
}

/// One cycle: `frames` received, then update and write; the frames sent.
fn cycle(b: &mut TvcBench, k: u64, frames: &[Frame]) -> Vec<Frame> {
    for f in frames {
        b.on_frame(&RxFrame { frame: *f, timestamp_ns: None });
    }
    b.update(k);
    let mut tx = TxQueue::with_capacity(64);
    b.write(k, &LoopStatus::default(), &mut tx);
    tx.frames().to_vec()
}

fn outputs(b: &TvcBench) -> VehicleOutputs {
    b.mechanics().vehicle().expect("a vehicle").outputs()
}

/// `message.signal` of the frame of that message in `frames`, decoded with the DBC.
fn decoded(db: &Database, frames: &[Frame], message: &str, signal: &str) -> Option<f64> {
    let m = db.message(message).unwrap();
    let f = frames.iter().find(|f| f.id() == m.id)?;
    Some(m.signal(signal).unwrap().decode(f.data()))
}

fn throttle_range(c: &BenchConfig) -> [f64; 2] {
    c.vehicle.as_ref().unwrap().engine.as_ref().expect("a commanded engine").throttle_range
}

/// The landing telemetry of the next 10 cycles (every message once: 10 ms cycle time at 1 ms).
fn telemetry_round(b: &mut TvcBench, start: u64) -> (Vec<Frame>, VehicleOutputs) {
    let mut frames = Vec::new();
    for k in start..start + 10 {
        frames.extend(cycle(b, k, &[]));
    }
    (frames, outputs(b))
}

#[test]
fn a_command_frame_deploys_the_legs_and_without_it_they_stay_stowed() {
    let c = landing_config();
    let legs = &c.vehicle.as_ref().unwrap().legs.as_ref().unwrap().leg;
    let latch_rad: Vec<f64> = legs.iter().map(|l| l.latch_angle_deg.to_radians()).collect();
    let db = db();
    let (mut fc_deploy, mut fc_hover) = (Fc::new(), Fc::new());
    let mut deployed = common::build(&c);
    let mut stowed = common::build(&c);
    // 2 s: the config's deployment takes about 0.9 s (its helium vessel's comment).
    let cycles = 2000;
    for k in 0..cycles {
        cycle(&mut deployed, k, &[fc_deploy.frame(Cmd { legs_deploy: k >= 10, ..HOVER })]);
        cycle(&mut stowed, k, &[fc_hover.frame(HOVER)]);
    }
    assert_eq!(deployed.protocol().counters().vehicle_cmd_accepted, cycles);
    assert_eq!(deployed.protocol().counters().vehicle_cmd_e2e_errors, 0);
    let (frames, _) = telemetry_round(&mut deployed, cycles);
    let (still, _) = telemetry_round(&mut stowed, cycles);
    for (n, latch) in latch_rad.iter().enumerate() {
        let name = format!("VEH_LEG{}", n + 1);
        assert_eq!(decoded(&db, &frames, &name, "Latched"), Some(1.0), "{name} not latched");
        let lambda = decoded(&db, &frames, &name, "Lambda").unwrap();
        // Latched at the configured angle, within the signal's LSB (and the latch's rebound).
        assert!((lambda - latch).abs() <= 2e-3, "{name}: λ {lambda} rad, latch {latch} rad");
        assert_eq!(decoded(&db, &still, &name, "Latched"), Some(0.0), "{name} latched without a command");
        assert!(decoded(&db, &still, &name, "Lambda").unwrap().abs() <= 1e-4, "{name} opened without a command");
    }
}

#[test]
fn a_throttle_outside_the_range_is_clamped_and_counted() {
    let c = landing_config();
    let [min, max] = throttle_range(&c);
    let db = db();
    assert_eq!(db.message("TVC_VEHICLE_CMD").unwrap().signal("Throttle").unwrap().factor, THROTTLE_LSB);
    let mut fc = Fc::new();
    let mut b = common::build(&c);
    // (throttle sent, target the engine must be driven to, clamped?)
    let cases = [(2.5, max, true), (-0.5, min, true), (0.7, 0.7, false), (3.2767, max, true), (min, min, false)];
    let column = |b: &TvcBench, name: &str| b.signal_names().iter().position(|n| n == name).unwrap();
    let mut k = 0;
    let mut clamped = 0;
    for (throttle, target, is_clamped) in cases {
        cycle(&mut b, k, &[fc.frame(Cmd { throttle, ..HOVER })]);
        k += 1;
        clamped += u64::from(is_clamped);
        assert_eq!(b.landing().throttle_clamped, clamped, "after {throttle}");
        let (frames, v) = telemetry_round(&mut b, k);
        k += 10;
        // Clamped: the range's end exactly; otherwise what was sent, within the Throttle LSB.
        assert!((v.landing.throttle_target - target).abs() <= THROTTLE_LSB / 2.0, "sent {throttle}: {v:?}");
        let lsb = db.message("VEH_LANDING").unwrap().signal("ThrottleTarget").unwrap().factor;
        let got = decoded(&db, &frames, "VEH_LANDING", "ThrottleTarget").unwrap();
        assert!((got - target).abs() <= 0.5 * lsb + 1e-12, "VEH_LANDING.ThrottleTarget {got} for {target}");
        let mut signals = vec![0.0; b.signal_names().len()];
        b.signals(&mut signals);
        // The command in force is what was sent (within the DBC's LSB); the target is clamped.
        assert!((signals[column(&b, "vehicle.throttle_cmd")] - throttle).abs() <= THROTTLE_LSB / 2.0);
        assert!((signals[column(&b, "vehicle.throttle_target")] - target).abs() <= THROTTLE_LSB / 2.0);
        assert!(signals.iter().all(|v| v.is_finite()));
    }
    // The engine off: a throttle outside the range asks nothing of it and is not a clamp.
    cycle(&mut b, k, &[fc.frame(Cmd { throttle: 2.0, engine_on: false, ..HOVER })]);
    assert_eq!(b.landing().throttle_clamped, clamped);
    assert!(!outputs(&b).landing.engine_on);
    assert_eq!(b.protocol().counters().vehicle_cmd_accepted, cases.len() as u64 + 1);
}

#[test]
fn a_bad_crc_or_a_stale_counter_is_counted_and_ignored() {
    let c = landing_config();
    let mut fc = Fc::new();
    let mut b = common::build(&c);
    cycle(&mut b, 0, &[fc.frame(Cmd { throttle: 0.7, ..HOVER })]);
    let mut bad = fc.frame(Cmd { throttle: 1.0, legs_deploy: true, rcs: [true; 4], ..HOVER });
    bad.data_mut()[7] ^= 0x01; // the CRC byte
    cycle(&mut b, 1, &[bad]);
    let r = b.protocol().counters();
    assert_eq!((r.vehicle_cmd_accepted, r.vehicle_cmd_e2e_errors, r.bad_crc), (1, 1, 1));
    // A replay of the accepted frame's counter: rejected as a repeated counter.
    let mut replay = Fc::new();
    cycle(&mut b, 2, &[replay.frame(Cmd { throttle: 1.0, ..HOVER })]);
    let r = b.protocol().counters();
    assert_eq!((r.vehicle_cmd_accepted, r.vehicle_cmd_e2e_errors, r.bad_counter), (1, 2, 1));
    // Nothing of the rejected frames acted: the throttle, the legs and the RCS hold.
    for k in 3..20 {
        cycle(&mut b, k, &[]);
    }
    let l = outputs(&b).landing;
    assert!((l.throttle_target - 0.7).abs() <= THROTTLE_LSB / 2.0);
    assert!(l.legs[..l.leg_count].iter().all(|g| !g.commanded && g.lambda_rad.abs() < 1e-9));
    assert!(l.rcs_firing.iter().all(|f| !f));
    assert_eq!(b.landing().throttle_clamped, 0);
    // The next good frame (counter + 2 from the last accepted: one frame lost) is accepted.
    cycle(&mut b, 20, &[fc.frame(Cmd { throttle: 0.5, ..HOVER })]);
    assert_eq!(b.protocol().counters().vehicle_cmd_accepted, 2);
    assert!((outputs(&b).landing.throttle_target - 0.5).abs() <= THROTTLE_LSB / 2.0);
    // The TVC command has an E2E state of its own: untouched.
    assert_eq!((b.protocol().counters().cmd_accepted, b.protocol().counters().frames), (0, 4));
}

#[test]
fn the_landing_telemetry_decodes_with_the_dbc_to_what_the_vehicle_reports() {
    let c = landing_config();
    let db = db();
    let mut fc = Fc::new();
    let mut b = common::build(&c);
    // Deploy, fire thrusters 1 and 3, and descend a little.
    for k in 0..1500 {
        cycle(
            &mut b,
            k,
            &[fc.frame(Cmd { throttle: 0.55, legs_deploy: true, rcs: [true, false, true, false], ..HOVER })],
        );
    }
    assert_eq!(outputs(&b).landing.leg_count, 4);
    // Each frame against the state of the cycle that sent it.
    let mut per_cycle = Vec::new();
    for k in 1500..1510 {
        let f = cycle(&mut b, k, &[]);
        per_cycle.push((f, outputs(&b)));
    }
    for (frames, v) in &per_cycle {
        let l = v.landing;
        let one = |message: &str, signal: &str, want: f64| {
            let Some(got) = decoded(&db, frames, message, signal) else { return false };
            let s = db.message(message).unwrap().signal(signal).unwrap();
            assert!((got - want).abs() <= 0.5 * s.factor * (1.0 + 1e-9), "{message}.{signal}: {got} for {want}");
            true
        };
        for (n, g) in l.legs[..4].iter().enumerate() {
            let m = format!("VEH_LEG{}", n + 1);
            if one(&m, "Lambda", g.lambda_rad) {
                one(&m, "Latched", f64::from(u8::from(g.latched)));
                one(&m, "Contact", f64::from(u8::from(g.contact)));
                one(&m, "TipHeight", g.tip_height_m);
                one(&m, "Load", g.load_n);
            }
        }
        if one("VEH_LANDING", "HeightAboveGround", l.height_above_ground_m) {
            one("VEH_LANDING", "Clearance", l.clearance_m);
            one("VEH_LANDING", "ContactsTouching", l.contacts_touching as f64);
            one("VEH_LANDING", "Touchdown", f64::from(u8::from(l.touchdown)));
            one("VEH_LANDING", "EngineOn", 1.0);
            one("VEH_LANDING", "ThrottleTarget", 0.55);
            // Thrusters 1 and 3: bits 0 and 2.
            one("VEH_LANDING", "RcsFiring", 5.0);
            one("VEH_LANDING", "RcsPropellant", l.rcs_propellant_kg);
        }
    }
    let sent: Vec<&str> = per_cycle
        .iter()
        .flat_map(|(f, _)| f.iter())
        .filter_map(|f| db.index_of_id(f.id()).map(|i| db.messages[i].name.as_str()))
        .filter(|n| n.starts_with("VEH_LEG") || *n == "VEH_LANDING")
        .collect();
    let mut names = sent.clone();
    names.sort();
    assert_eq!(names, ["VEH_LANDING", "VEH_LEG1", "VEH_LEG2", "VEH_LEG3", "VEH_LEG4"], "each once per 10 ms");
    // The RCS propellant drains while two thrusters fire: below the configured 10 kg.
    assert!(per_cycle[9].1.landing.rcs_propellant_kg < 10.0);
    assert_eq!(b.protocol().tx_clamped(), 0, "no landing value out of the DBC ranges at 20 m");
}

#[test]
fn a_vehicle_without_legs_or_ground_sends_no_landing_frames() {
    let text = config_text("callisto-flight.toml");
    let c = BenchConfig::from_toml(&text, "callisto-flight.toml").unwrap();
    let db = db();
    let mut b = common::build(&c);
    for k in 0..20 {
        for f in cycle(&mut b, k, &[]) {
            let name = &db.messages[db.index_of_id(f.id()).unwrap()].name;
            assert!(!name.starts_with("VEH_LEG") && name != "VEH_LANDING", "{name} sent in cycle {k}");
        }
    }
    assert!(!b.signal_names().iter().any(|n| n.starts_with("vehicle.leg") || n == "vehicle.touchdown"));
}

#[test]
fn the_landing_columns_fit_a_log_record_and_more_are_refused_at_build() {
    let c = landing_config();
    let b = common::build(&c);
    let names = b.signal_names();
    // 55 columns of the flight vehicle with IMU and altimeter, 5 per leg, 7 of the landing,
    // one per thruster, three of the command.
    assert_eq!(names.len(), 18 + 26 + 8 + 3 + 4 * 5 + 7 + 4 + 3, "{names:?}");
    assert!(names.len() <= hil_core::log::MAX_SIGNALS);
    for n in 1..=4 {
        assert!(names.contains(&format!("vehicle.leg{n}_tip_height_m")));
    }
    check_signal_count("x.toml", hil_core::log::MAX_SIGNALS).expect("as many as a record holds");
    let err = check_signal_count("x.toml", hil_core::log::MAX_SIGNALS + 1).unwrap_err();
    assert!(
        matches!(err, BuildError::TooManySignals { count, max, .. } if count == max + 1 && max == hil_core::log::MAX_SIGNALS),
        "{err}"
    );
    assert!(err.to_string().contains("x.toml"), "{err}");
}

const SMALL_DBC: &str = r#"VERSION ""

BU_: FC SIM

BO_ 64 VCMD: 4 FC
 SG_ Thr : 0|16@1+ (0.001,0) [0|65.535] "" SIM
 SG_ Legs : 16|1@1+ (1,0) [0|1] "" SIM
 SG_ R8 : 17|1@1+ (1,0) [0|1] "" SIM
 SG_ Cnt : 24|4@1+ (1,0) [0|15] "" SIM

BO_ 65 RCS: 1 FC
 SG_ R1 : 0|1@1+ (1,0) [0|1] "" SIM
"#;

fn mapped(mapping: &str, has_vehicle: bool) -> Result<MappedProtocol, bench::config::ConfigError> {
    let ctx = MappingContext {
        period_s: 0.001,
        max_counter_jump: 2,
        has_vehicle,
        torque_constants_n_m_per_a: [None, None],
        file: "vehicle.toml",
    };
    MappedProtocol::new(
        Database::from_dbc_str(SMALL_DBC).unwrap(),
        &MappingFile::from_toml(mapping, "vehicle.toml")?,
        ctx,
    )
}

/// A user protocol drives the vehicle command through `vehicle.*_cmd` inputs, any of them
/// in any message (up to `vehicle.rcs8_cmd`); the parts a message does not map are not in
/// its request, so the command in force keeps them.
#[test]
fn user_protocols_drive_the_vehicle_command_part_by_part() {
    let mapping = r#"
[[rx]]
message = "VCMD"
signals = [
    { signal = "Thr", to = "vehicle.throttle_cmd", scale = 100.0 },
    { signal = "Legs", to = "vehicle.legs_deploy_cmd" },
    { signal = "R8", to = "vehicle.rcs8_cmd" },
]
[[rx]]
message = "RCS"
signals = [{ signal = "R1", to = "vehicle.rcs1_cmd" }]
"#;
    let mut p = mapped(mapping, true).expect("the mapping resolves");
    let db = p.database().clone();
    let m = db.message("VCMD").unwrap();
    let mut f = m.new_frame();
    m.signal("Thr").unwrap().encode(f.data_mut(), 62.5);
    m.signal("Legs").unwrap().encode(f.data_mut(), 1.0);
    m.signal("R8").unwrap().encode(f.data_mut(), 1.0);
    let (_, inbounds) = p.receive(&RxFrame { frame: f, timestamp_ns: None });
    let got: Vec<Inbound> = inbounds.iter().collect();
    let [Inbound::Vehicle { command, fields }] = got[..] else { panic!("{got:?}") };
    assert!((command.throttle - 0.625).abs() < 1e-12, "DBC value / scale");
    assert!(command.legs_deploy && command.rcs_on[MAX_RCS - 1]);
    // Merged into a command in force: the engine's on/off and thruster 1 are not this frame's.
    let held = vehicle_loop::vehicle::VehicleCommand { engine_on: true, rcs_on: [true; MAX_RCS], ..Default::default() };
    let merged = fields.merge(&held, &command);
    assert!(merged.engine_on && merged.rcs_on[0] && merged.legs_deploy);
    assert_eq!(merged.throttle, command.throttle);
    assert_eq!(p.counters().vehicle_cmd_accepted, 1);

    let r = db.message("RCS").unwrap();
    let mut f = r.new_frame();
    r.signal("R1").unwrap().encode(f.data_mut(), 0.0);
    let (_, inbounds) = p.receive(&RxFrame { frame: f, timestamp_ns: None });
    let [Inbound::Vehicle { command, fields }] = inbounds.iter().collect::<Vec<_>>()[..] else { panic!() };
    let merged = fields.merge(&held, &command);
    assert!(!merged.rcs_on[0] && merged.rcs_on[1] && merged.engine_on && merged.throttle == 0.0);

    // Without a [vehicle] the inputs do not exist; an unknown thruster number is refused.
    let err = mapped(mapping, false).unwrap_err().to_string();
    assert!(err.contains("rx[0].signals[0].to") && err.contains("needs a [vehicle]"), "{err}");
    let err = mapped(&mapping.replace("vehicle.rcs8_cmd", "vehicle.rcs9_cmd"), true).unwrap_err().to_string();
    assert!(err.contains("unknown input `vehicle.rcs9_cmd`"), "{err}");
}
