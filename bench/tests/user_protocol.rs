//! User protocols: a DBC plus a TOML mapping, here the shipped example board
//! (configs/boards/acme-ema-fd.*: CAN FD, 29-bit identifiers, Motorola signals, AUTOSAR E2E
//! profile 1), driven frame by frame without a bus.
//!
//! The received frames are the independent vectors of can-protocol's profile-1 test:
//! cantools encoded them and the `autosar-e2e` package protected them.

mod common;

use std::path::{Path, PathBuf};

use bench::config::{BenchConfig, ConfigError};
use bench::mapping::{MappedProtocol, MappingContext, MappingFile};
use bench::protocol::Protocol;
use bench::signals::Snapshot;
use bench::system::TvcBench;
use can_protocol::{CanId, DataIdMode, Database, Frame};
use hil_core::{BenchSystem, FrameKind, LoopStatus, RxFrame, TxQueue};
use proptest::prelude::*;

include!("../../can-protocol/tests/data/e2e_p1_vectors.rs");

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn acme_config() -> BenchConfig {
    BenchConfig::from_file(&root().join("configs/callisto-acme-fd.toml")).expect("the example config loads")
}

fn acme_db() -> Database {
    Database::from_file(&root().join("configs/boards/acme-ema-fd.dbc")).expect("the example DBC loads")
}

fn acme_mapping_text() -> String {
    std::fs::read_to_string(root().join("configs/boards/acme-ema-fd.toml")).unwrap()
}

fn context(c: &BenchConfig) -> MappingContext<'static> {
    MappingContext {
        period_s: c.loop_.period_s,
        max_counter_jump: c.bus.max_counter_jump,
        has_vehicle: false,
        torque_constants_n_m_per_a: [None, None],
        file: "acme-ema-fd.toml",
    }
}

/// A 1 ms loop without a vehicle, for the small DBCs and mappings of single tests.
fn test_context(file: &'static str, torque_constants_n_m_per_a: [Option<f64>; 2]) -> MappingContext<'static> {
    MappingContext { period_s: 0.001, max_counter_jump: 2, has_vehicle: false, torque_constants_n_m_per_a, file }
}

fn resolve(text: &str) -> Result<MappedProtocol, ConfigError> {
    let c = acme_config();
    let mapping = MappingFile::from_toml(text, "acme-ema-fd.toml")?;
    MappedProtocol::new(acme_db(), &mapping, context(&c))
}

fn acme_bench() -> TvcBench {
    common::build_on(&acme_config(), &acme_db())
}

/// The 15 ACT_DEMAND frames (TqDemAxisA 1.234 N·m, TqDemAxisB −0.5 N·m) protected in
/// nibble mode with data ID 0x1A5, counters 0..=14.
fn demand_frames() -> Vec<Frame> {
    let (_, data_id, mode, _, frames) =
        P1_VECTORS.iter().find(|v| v.0 == "ACT_DEMAND" && v.2 == DataIdMode::Nibble).expect("vectors");
    assert_eq!((*data_id, *mode), (0x1A5, DataIdMode::Nibble), "the mapping's data ID");
    frames.iter().map(|d| Frame::new(CanId::Extended(0x18FF_1010), d).unwrap().with_fd(true, true)).collect()
}

fn rx(frame: Frame) -> RxFrame {
    RxFrame { frame, timestamp_ns: None }
}

/// One cycle: the frames, then update and write; returns what was sent.
fn cycle(b: &mut TvcBench, k: u64, frames: &[Frame]) -> (Vec<FrameKind>, Vec<Frame>) {
    let kinds = frames.iter().map(|f| b.on_frame(&rx(*f))).collect();
    b.update(k);
    let mut tx = TxQueue::with_capacity(16);
    b.write(k, &LoopStatus::default(), &mut tx);
    (kinds, tx.frames().to_vec())
}

#[test]
fn the_boards_demand_frames_pace_the_bench_and_drive_both_actuators() {
    let mut b = acme_bench();
    for (k, f) in demand_frames().into_iter().enumerate() {
        let (kinds, _) = cycle(&mut b, k as u64, &[f]);
        assert_eq!(kinds, [FrameKind::Sync], "frame {k} is accepted and starts the cycle");
        // The DBC carries 0.001 N·m steps: 1.234 and −0.5 are exact codes.
        let demand = [0, 1].map(|a| b.mechanics().ema_outputs(a).torque_demand_n_m);
        assert!((demand[0] - 1.234).abs() < 1e-9 && (demand[1] + 0.5).abs() < 1e-9, "{demand:?}");
    }
    let c = b.protocol().counters();
    assert_eq!((c.frames, c.sync, c.demand_accepted, c.cmd_accepted), (15, 15, 15, 0));
    assert_eq!((c.bad_crc, c.bad_counter, c.bad_dlc, c.unknown_id), (0, 0, 0, 0));
}

#[test]
fn hostile_frames_are_counted_and_never_start_a_cycle() {
    let mut b = acme_bench();
    let good = demand_frames();
    let (kinds, _) = cycle(&mut b, 0, &[good[0]]);
    assert_eq!(kinds, [FrameKind::Sync]);
    let mut bad_crc = good[1];
    bad_crc.data_mut()[0] ^= 0x01;
    // The frame of counter 1 with the data ID nibble changed: the CRC does not cover the
    // nibble in mode 1C, so only the nibble check can refuse it.
    let mut wrong_nibble = good[1];
    wrong_nibble.data_mut()[1] = (wrong_nibble.data()[1] & 0x0F) | 0x20;
    let classic = Frame::new(CanId::Extended(0x18FF_1010), &good[1].data()[..8]).unwrap();
    let standard = Frame::new(CanId::Standard(0x010), &good[1].data()[..8]).unwrap();
    let own_feedback = Frame::zeroed(CanId::Extended(0x18FF_2010), 64).unwrap();
    let frames = [bad_crc, wrong_nibble, classic, standard, own_feedback, good[0]];
    let (kinds, _) = cycle(&mut b, 1, &frames);
    assert!(kinds.iter().all(|k| *k == FrameKind::Other), "{kinds:?}");
    let c = b.protocol().counters();
    // bad CRC and wrong nibble; the repeated counter 0; a known ID with 8 bytes; an unknown
    // standard ID and our own transmit ID.
    assert_eq!((c.bad_crc, c.bad_counter, c.bad_dlc, c.unknown_id), (2, 1, 1, 2));
    let (kinds, _) = cycle(&mut b, 2, &[good[1]]);
    assert_eq!(kinds, [FrameKind::Sync], "the next valid frame is served");
    assert_eq!(b.protocol().counters().sync, 2);
}

#[test]
fn feedback_frames_carry_the_mapped_quantities_in_the_boards_units() {
    let mut b = acme_bench();
    let db = acme_db();
    let feedback = db.message("ACT_FEEDBACK").unwrap();
    let slow = db.message("ACT_STATUS_SLOW").unwrap();
    let frames = demand_frames();
    let mut slow_cycles = Vec::new();
    for k in 0..60u64 {
        let (_, sent) = cycle(&mut b, k, &[frames[(k % 15) as usize]]);
        let fb: Vec<_> = sent.iter().filter(|f| f.id() == feedback.id).collect();
        assert_eq!(fb.len(), 1, "one ACT_FEEDBACK per cycle");
        let f = fb[0];
        assert!(f.is_fd() && f.is_brs() && f.len() == 64);
        let s = |n: &str| feedback.signal(n).unwrap().decode(f.data());
        assert_eq!(s("SimCycle"), k as f64);
        assert_eq!(s("SimStatus"), 2.0);
        assert_eq!(s("AliveCnt"), (k % 15) as f64, "profile 1 counts 0..=14");
        for (axis, ema) in [("A", 0), ("B", 1)] {
            let o = b.mechanics().ema_outputs(ema);
            let counts = (o.motor_angle_rad.rem_euclid(std::f64::consts::TAU) * 65536.0 / std::f64::consts::TAU)
                .round()
                .rem_euclid(65536.0);
            assert_eq!(s(&format!("Resolver{axis}")), counts, "cycle {k}");
            let rpm = o.motor_speed_rad_s * 60.0 / std::f64::consts::TAU;
            assert!((s(&format!("Speed{axis}")) - rpm).abs() <= 0.05 + 1e-9, "cycle {k}");
            // No stroke sensor model: the measured stroke is the true one.
            assert_eq!(s(&format!("Stroke{axis}")), (o.stroke_m * 1e6).round(), "cycle {k}");
            assert!((s(&format!("Torque{axis}")) - o.motor_torque_n_m).abs() <= 0.0005 + 1e-9);
            assert!((s(&format!("Load{axis}")) - o.force_n).abs() <= 0.05 + 1e-6);
        }
        if let Some(f) = sent.iter().find(|f| f.id() == slow.id) {
            assert!(!f.is_fd() && f.len() == 8);
            let uptime = slow.signal("Uptime").unwrap().decode(f.data());
            assert!((uptime - (k + 1) as f64 * 0.001).abs() < 1e-9, "model time at the end of cycle {k}");
            slow_cycles.push(k);
        }
    }
    assert_eq!(slow_cycles, [0, 10, 20, 30, 40, 50], "every 10 ms");
    // The demands moved the actuators: the feedback is not trivially zero.
    assert!(b.mechanics().ema_outputs(0).stroke_m > 1e-5);
    assert_eq!(b.protocol().tx_clamped(), 0);
}

/// A small DBC and mapping to pin down scaling, offsets, wrapping, constants and rates.
const SMALL_DBC: &str = r#"
BO_ 256 IN: 4 B
 SG_ Cmd : 0|16@1- (0.01,0) [-300|300] "" S
 SG_ CmdYaw : 16|16@1- (0.01,0) [-300|300] "" S
BO_ 512 OUT: 8 S
 SG_ Angle : 0|16@1+ (1,0) [0|65535] "" B
 SG_ Stroke : 16|16@1- (0.01,5) [-100|100] "" B
 SG_ Mode : 32|8@1+ (1,0) [0|255] "" B
 SG_ Time : 40|16@1+ (0.001,0) [0|65.535] "" B
BO_ 513 SLOW1: 1 S
 SG_ X : 0|8@1+ (1,0) [0|255] "" B
BO_ 514 SLOW2: 1 S
 SG_ X : 0|8@1+ (1,0) [0|255] "" B
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_ "GenMsgCycleTime" BO_ 513 4;
"#;

const SMALL_MAPPING: &str = r#"
[[rx]]
message = "IN"
signals = [
    { signal = "Cmd", to = "gimbal.pitch_cmd_deg", scale = 2.0, offset = 1.0 },
    { signal = "CmdYaw", to = "gimbal.yaw_cmd_deg" },
]
[[tx]]
message = "OUT"
signals = [
    { signal = "Angle", from = "ema1.resolver_meas_rad", scale = 10430.378350470453, wrap = true },
    { signal = "Stroke", from = "ema1.stroke_meas_m", scale = 1000.0, offset = 2.0 },
    { signal = "Mode", constant = 7 },
    { signal = "Time", from = "time_s" },
]
[[tx]]
message = "SLOW1"
signals = [{ signal = "X", from = "cycle" }]
[[tx]]
message = "SLOW2"
period_ms = 4
signals = [{ signal = "X", from = "cycle" }]
"#;

fn small(mapping: &str) -> Result<MappedProtocol, ConfigError> {
    let ctx = test_context("small.toml", [None, None]);
    MappedProtocol::new(
        Database::from_dbc_str(SMALL_DBC).unwrap(),
        &MappingFile::from_toml(mapping, "small.toml")?,
        ctx,
    )
}

#[test]
fn scaling_offsets_wrapping_constants_and_rates() {
    let mut p = small(SMALL_MAPPING).unwrap();
    let db = p.database().clone();
    let out = db.message("OUT").unwrap();
    let mut sim = Snapshot { time_s: 1.25, ..Snapshot::default() };
    let tau = std::f64::consts::TAU;
    for (angle, counts) in
        [(tau - 1e-7, 0.0), (tau * 0.5, 32768.0), (3.0 * tau + 0.25 * tau, 16384.0), (-0.25 * tau, 49152.0)]
    {
        sim.meas[0].motor_angle_rad = angle;
        sim.meas[0].stroke_m = 0.0123;
        let mut sent = Vec::new();
        p.transmit(&sim, &mut |f| sent.push(f));
        let f = sent.iter().find(|f| f.id() == out.id).unwrap();
        let s = |n: &str| out.signal(n).unwrap().decode(f.data());
        assert_eq!(s("Angle"), counts, "angle {angle}: wrapped, never clamped");
        // DBC value = 1000 · 0.0123 + 2 = 14.3 (the DBC's own offset of 5 is the codec's).
        assert!((s("Stroke") - 14.3).abs() < 1e-9, "{}", s("Stroke"));
        assert_eq!(s("Mode"), 7.0);
        assert!((s("Time") - 1.25).abs() < 1e-9);
    }
    assert_eq!(p.tx_clamped(), 0);
    sim.meas[0].stroke_m = 1.0; // 1002 > the DBC's 100: clamped and counted
    p.transmit(&sim, &mut |_| {});
    assert_eq!(p.tx_clamped(), 1);

    // Rates: SLOW1 every 4 cycles from its GenMsgCycleTime, SLOW2 every 4 from period_ms;
    // the second slow message is put one cycle later than the first.
    let mut seen: Vec<(u64, &str)> = Vec::new();
    for cycle in 0..12 {
        p.transmit(&Snapshot { cycle, ..sim }, &mut |f| {
            let name = db.messages[db.index_of_id(f.id()).unwrap()].name.as_str();
            if name != "OUT" {
                seen.push((cycle, if name == "SLOW1" { "SLOW1" } else { "SLOW2" }));
            }
        });
    }
    assert_eq!(seen, [(0, "SLOW1"), (1, "SLOW2"), (4, "SLOW1"), (5, "SLOW2"), (8, "SLOW1"), (9, "SLOW2")]);

    // Receiving: simulator value = (DBC value − offset) / scale.
    let m = db.message("IN").unwrap();
    let mut f = m.new_frame();
    m.signal("Cmd").unwrap().encode(f.data_mut(), 7.0);
    m.signal("CmdYaw").unwrap().encode(f.data_mut(), -2.5);
    let (kind, inbounds) = p.receive(&rx(f));
    assert_eq!(kind, FrameKind::Command);
    let got: Vec<_> = inbounds.iter().collect();
    assert_eq!(got, [bench::protocol::Inbound::Command(bench::protocol::TvcCommand { pitch_deg: 3.0, yaw_deg: -2.5 })]);
    assert_eq!(p.counters().cmd_accepted, 1);
}

/// Every mistake in a mapping is refused at start, naming the key and saying why.
#[test]
fn mapping_mistakes_are_refused_with_the_key_and_the_reason() {
    let text = acme_mapping_text();
    let cases: &[(&str, &str, &str, &str)] = &[
        ("message = \"ACT_DEMAND\"", "message = \"ACT_DEMANDS\"", "rx[0].message", "no message `ACT_DEMANDS`"),
        ("signal = \"TqDemAxisA\"", "signal = \"TqDemAxisC\"", "rx[0].signals[0].signal", "no signal `TqDemAxisC`"),
        ("to = \"ema1.torque_demand_n_m\"", "to = \"ema3.torque_demand_n_m\"", "rx[0].signals[0].to", "unknown input"),
        (
            "to = \"ema2.torque_demand_n_m\"",
            "to = \"gimbal.pitch_cmd_deg\"",
            "rx[0].signals",
            "needs `gimbal.yaw_cmd_deg`",
        ),
        ("to = \"ema2.torque_demand_n_m\"", "to = \"ema1.torque_demand_n_m\"", "rx[0].signals[1].to", "driven twice"),
        (
            "from = \"ema1.force_meas_n\"",
            "from = \"ema1.force\"",
            "tx[0].signals[7].from",
            "unknown quantity `ema1.force`",
        ),
        ("from = \"ema1.force_meas_n\"", "from = \"vehicle.thrust_n\"", "tx[0].signals[7].from", "needs a [vehicle]"),
        ("{ signal = \"SimStatus\", constant = 2 }", "{ signal = \"SimStatus\" }", "tx[0].signals[20]", "exactly one"),
        (
            "{ signal = \"SimStatus\", constant = 2 }",
            "{ signal = \"SimStatus\", constant = 2, from = \"cycle\" }",
            "tx[0].signals[20]",
            "exactly one",
        ),
        (
            "{ signal = \"SimStatus\", constant = 2 }",
            "{ signal = \"AliveCnt\", constant = 2 }",
            "tx[0].signals[20].signal",
            "written by the E2E",
        ),
        (
            "{ signal = \"SimStatus\", constant = 2 }",
            "{ signal = \"SimCycle\", constant = 2 }",
            "tx[0].signals[20].signal",
            "mapped twice",
        ),
        ("period_ms = 10", "period_ms = 2.5", "tx[1].period_ms", "not a whole number of loop periods"),
        ("period_ms = 10", "period_ms = 0", "tx[1].period_ms", "not a whole number"),
        ("scale = 1.0e6 }", "scale = 0.0 }", "tx[0].signals[2].scale", "non-zero"),
        ("data_id = 0x1A5", "data_id = 0x31A5", "rx[0].e2e", "does not fit nibble mode"),
        (
            "crc = \"Chk\", counter = \"AliveCnt\", data_id = 0x2B6",
            "crc = \"StrokeA\", counter = \"AliveCnt\", data_id = 0x2B6",
            "tx[0].e2e",
            "unsigned 8-bit",
        ),
        (
            "data_id = 0x2B6 }",
            "data_id = 0x2B6, max_counter_jump = 3 }",
            "tx[0].e2e.max_counter_jump",
            "received messages only",
        ),
        ("message = \"ACT_STATUS_SLOW\"", "message = \"ACT_FEEDBACK\"", "tx[1].message", "already mapped at tx[0]"),
        (
            "profile = \"autosar_p1\", crc = \"Chk\", counter = \"AliveCnt\", data_id = 0x2B6",
            "profile = \"autosar_p2\", crc = \"Chk\", counter = \"AliveCnt\", data_id = 0x2B6",
            "tx[0].e2e.profile",
            "unknown variant",
        ),
        ("sync = true", "sync = true\nsync_count = \"AliveCnt\"", "rx[0].sync_count", "unknown field"),
        ("sync = true", "sync = false\nsync_counter = \"AliveCnt\"", "rx[0].sync_counter", "only a `sync = true`"),
    ];
    for (from, to, key, reason) in cases {
        assert!(text.contains(from), "the example mapping has {from:?}");
        let mutated = text.replacen(from, to, 1);
        match resolve(&mutated) {
            Err(ConfigError::Key { key: got_key, reason: got_reason, .. }) => {
                assert_eq!(&got_key, key, "{to:?}: {got_reason}");
                assert!(got_reason.contains(reason), "{to:?}: {got_reason:?} should say {reason:?}");
            }
            other => panic!("{to:?}: expected an error at {key}, got {other:?}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Arbitrary text never panics the mapping parser; it is a mapping or a clear error.
    #[test]
    fn arbitrary_mapping_text_never_panics(text in "\\PC{0,200}") {
        if let Ok(mapping) = MappingFile::from_toml(&text, "fuzz.toml") {
            let c = acme_config();
            let _ = MappedProtocol::new(acme_db(), &mapping, context(&c));
        }
    }

    /// The example mapping with one stretch of it replaced by arbitrary text: never a panic,
    /// and every rejection names a key.
    #[test]
    fn mutated_mappings_never_panic(start in 0usize..4000, len in 0usize..40, insert in "[a-z_.=\\[\\]{}\" 0-9,-]{0,12}") {
        let text = acme_mapping_text();
        let start = start.min(text.len());
        let end = (start + len).min(text.len());
        if text.is_char_boundary(start) && text.is_char_boundary(end) {
            let mutated = format!("{}{}{}", &text[..start], insert, &text[end..]);
            match resolve(&mutated) {
                Ok(_) => {}
                Err(ConfigError::Key { key, reason, .. }) => prop_assert!(!key.is_empty() && !reason.is_empty()),
                Err(e) => prop_assert!(false, "unexpected error kind {e}"),
            }
        }
    }
}

/// The ACME bench with sensor models on what EMA1's board measures.
fn acme_bench_with_board_sensors() -> TvcBench {
    let path = root().join("configs/callisto-acme-fd.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let second = text.match_indices("[[actuator]]").nth(1).expect("two actuators").0;
    let sensors = r#"
[actuator.board_sensors.resolver]
resolution = 0.006135923151542565   # 2*pi / 1024
bias = 0.01
[actuator.board_sensors.speed]
delay_s = 0.003
[actuator.board_sensors.phase_current]
noise_std = 0.5
seed = 7
[actuator.board_sensors.load]
range = [-20000.0, 20000.0]
adc_bits = 12

"#;
    let text = format!("{}{}{}", &text[..second], sensors, &text[second..]);
    let mut c = BenchConfig::from_toml(&text, "acme-sensors.toml").expect("board sensors parse");
    // Parsed from text, not from its file: the mapping's path is made absolute here.
    c.bus.mapping = Some(root().join("configs/boards/acme-ema-fd.toml"));
    common::build_on(&c, &acme_db())
}

/// Each board sensor does what its definition says to what the board receives: the
/// resolver quantised to 1024 steps per turn after its bias, the speed 3 ms late, independent
/// seeded noise of σ = 0.5 A on each phase current (a level-1 motor has none of its own), the
/// load on a 12-bit ADC over ±20 kN; EMA2 without sensors reads the truth.
#[test]
fn board_sensors_shape_what_the_board_reads() {
    let mut b = acme_bench_with_board_sensors();
    let feedback = acme_db().message("ACT_FEEDBACK").unwrap().clone();
    // Small demands that keep the motor within the DBC's speed range (±3276.7 rpm): 15
    // frames sealed by the mapping's own E2E (what is under test here is the sensors).
    let mapped = resolve(&acme_mapping_text()).unwrap();
    let demand = mapped.database().message("ACT_DEMAND").unwrap().clone();
    let mut sender = can_protocol::E2eSender::default();
    let frames: Vec<Frame> = (0..15)
        .map(|j| {
            let mut f = demand.new_frame();
            let torque = if j < 8 { 0.05 } else { -0.05 };
            demand.signal("TqDemAxisA").unwrap().encode(f.data_mut(), torque);
            sender.seal(&demand, &mut f);
            f
        })
        .collect();
    let tau = std::f64::consts::TAU;
    let mut true_speed = Vec::new();
    let mut currents: [Vec<f64>; 3] = Default::default();
    let mut sent_frames = Vec::new();
    for k in 0..300u64 {
        let (_, sent) = cycle(&mut b, k, &[frames[(k % 15) as usize]]);
        let f = *sent.iter().find(|f| f.id() == feedback.id).unwrap();
        sent_frames.push(f);
        let s = |n: &str| feedback.signal(n).unwrap().decode(f.data());
        let o = b.mechanics().ema_outputs(0);
        true_speed.push(o.motor_speed_rad_s);
        let lsb = tau / 1024.0;
        let reading = ((o.motor_angle_rad + 0.01) / lsb).round() * lsb;
        let counts = (reading.rem_euclid(tau) * 65536.0 / tau).round().rem_euclid(65536.0);
        assert_eq!(s("ResolverA"), counts, "cycle {k}");
        assert_eq!(s("ResolverA") % 64.0, 0.0, "1024 steps per turn are 64 counts each");
        if k >= 3 {
            let rpm = true_speed[k as usize - 3] * 60.0 / tau;
            assert!((s("SpeedA") - rpm).abs() <= 0.05 + 1e-9, "cycle {k}: {} vs {rpm}", s("SpeedA"));
        }
        for (j, name) in ["PhaseCurrentA1", "PhaseCurrentA2", "PhaseCurrentA3"].iter().enumerate() {
            currents[j].push(s(name));
        }
        let adc = 40000.0 / 4096.0;
        let load = (o.force_n.clamp(-20000.0, 20000.0) / adc).round() * adc;
        assert!((s("LoadA") - load).abs() <= 0.05 + 1e-6, "cycle {k}: {} vs {load}", s("LoadA"));
        // EMA2: no sensors, the truth (quantised by the DBC only).
        let o2 = b.mechanics().ema_outputs(1);
        assert_eq!(s("PhaseCurrentB1"), 0.0);
        assert!((s("SpeedB") - o2.motor_speed_rad_s * 60.0 / tau).abs() <= 0.05 + 1e-9);
    }
    let n = currents[0].len() as f64;
    for c in &currents {
        let mean = c.iter().sum::<f64>() / n;
        let std = (c.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        // 300 samples: the sample σ is within ±3 standard errors (σ/√(2n) ≈ 4%) of 0.5.
        assert!((std - 0.5).abs() < 0.5 * 3.0 / (2.0 * n).sqrt(), "σ {std}");
        assert!(mean.abs() < 3.0 * 0.5 / n.sqrt(), "mean {mean}");
    }
    // Independent streams: the three phases' noise is uncorrelated (|r| < 3/√n).
    let corr = |a: &[f64], b: &[f64]| {
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
        let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
        cov / (va * vb).sqrt()
    };
    assert!(corr(&currents[0], &currents[1]).abs() < 3.0 / n.sqrt());
    assert!(corr(&currents[1], &currents[2]).abs() < 3.0 / n.sqrt());
    // Equal seeds, equal frames.
    let mut again = acme_bench_with_board_sensors();
    for (k, f) in sent_frames.iter().enumerate() {
        let (_, sent) = cycle(&mut again, k as u64, &[frames[k % 15]]);
        assert_eq!(sent.iter().find(|g| g.id() == feedback.id).unwrap(), f, "cycle {k}");
    }
}

/// A board that sends a q-axis current demand instead of a torque: the torque demand is the
/// current times the motor's torque constant `1.5·p·ψ_m` (here the high-fidelity motor's, read
/// from its config); a level-1 torque source has no such constant and the mapping is refused.
#[test]
fn a_current_demand_becomes_the_torque_the_drive_tracks() {
    let dbc = "BO_ 272 DEM: 4 B\n SG_ Iq1 : 0|16@1- (0.01,0) [-300|300] \"A\" S\n SG_ Iq2 : 16|16@1- (0.01,0) [-300|300] \"A\" S\n";
    let mapping = r#"
[[rx]]
message = "DEM"
signals = [
    { signal = "Iq1", to = "ema1.current_demand_a" },
    { signal = "Iq2", to = "ema2.current_demand_a", scale = 10.0 },
]
"#;
    let hifi = BenchConfig::from_file(&root().join("configs/callisto-hifi.toml")).unwrap();
    let m = &hifi.actuator[0].motor;
    assert!(m.level() >= 2);
    let kt = 1.5 * f64::from(m.pole_pairs().unwrap()) * m.flux_linkage_wb().unwrap();
    let ctx = |kt: [Option<f64>; 2]| test_context("current.toml", kt);
    let file = MappingFile::from_toml(mapping, "current.toml").unwrap();
    let kts = [hifi.actuator[0].torque_constant_n_m_per_a(), hifi.actuator[1].torque_constant_n_m_per_a()];
    let mut p = MappedProtocol::new(Database::from_dbc_str(dbc).unwrap(), &file, ctx(kts)).unwrap();
    let msg = p.database().message("DEM").unwrap().clone();
    let mut f = msg.new_frame();
    msg.signal("Iq1").unwrap().encode(f.data_mut(), 12.5);
    msg.signal("Iq2").unwrap().encode(f.data_mut(), -40.0); // DBC −40 → −4 A with scale 10
    let (kind, inbounds) = p.receive(&rx(f));
    assert_eq!(kind, FrameKind::Command);
    let got: Vec<_> = inbounds.iter().collect();
    use bench::protocol::Inbound::TorqueDemand;
    assert_eq!(got.len(), 2);
    match (got[0], got[1]) {
        (TorqueDemand { actuator: 0, torque_n_m: t1 }, TorqueDemand { actuator: 1, torque_n_m: t2 }) => {
            assert!((t1 - 12.5 * kt).abs() < 1e-9, "{t1} vs {}", 12.5 * kt);
            assert!((t2 + 4.0 * kt).abs() < 1e-9, "{t2}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(p.counters().demand_accepted, 1);
    // A torque-source motor (the default config's level 1): refused, saying why.
    let default = acme_config();
    assert!(default.actuator[0].torque_constant_n_m_per_a().is_none());
    let err = MappedProtocol::new(Database::from_dbc_str(dbc).unwrap(), &file, ctx([None, kts[1]])).unwrap_err();
    assert!(err.to_string().contains("ema1.current_demand_a needs a motor with windings"), "{err}");
    let both = mapping.replace("ema2.current_demand_a", "ema1.torque_demand_n_m");
    let file = MappingFile::from_toml(&both, "current.toml").unwrap();
    let err = MappedProtocol::new(Database::from_dbc_str(dbc).unwrap(), &file, ctx(kts)).unwrap_err();
    assert!(err.to_string().contains("both a torque and a current demand"), "{err}");
}

/// A `drive_voltage` board that sends phase voltages: the three come as one request; a
/// message with only some of them, or with dq and phase voltages for one actuator, is refused.
#[test]
fn phase_voltage_demands_are_routed_whole() {
    let dbc = "BO_ 288 VOLT: 6 B\n SG_ Va : 0|16@1- (0.01,0) [-300|300] \"V\" S\n SG_ Vb : 16|16@1- (0.01,0) [-300|300] \"V\" S\n SG_ Vc : 32|16@1- (0.01,0) [-300|300] \"V\" S\n";
    let mapping = r#"
[[rx]]
message = "VOLT"
signals = [
    { signal = "Va", to = "ema2.voltage_a_v" },
    { signal = "Vb", to = "ema2.voltage_b_v" },
    { signal = "Vc", to = "ema2.voltage_c_v" },
]
"#;
    let ctx = test_context("volt.toml", [None, None]);
    let load = |text: &str| {
        MappedProtocol::new(Database::from_dbc_str(dbc).unwrap(), &MappingFile::from_toml(text, "volt.toml")?, ctx)
    };
    let mut p = load(mapping).unwrap();
    let msg = p.database().message("VOLT").unwrap().clone();
    let mut f = msg.new_frame();
    for (name, v) in [("Va", 12.0), ("Vb", -7.5), ("Vc", -4.5)] {
        msg.signal(name).unwrap().encode(f.data_mut(), v);
    }
    let (kind, inbounds) = p.receive(&rx(f));
    assert_eq!(kind, FrameKind::Command);
    let got: Vec<_> = inbounds.iter().collect();
    assert_eq!(got, [bench::protocol::Inbound::PhaseVoltageDemand { actuator: 1, volts_abc: [12.0, -7.5, -4.5] }]);
    let partial = mapping.replace("    { signal = \"Vc\", to = \"ema2.voltage_c_v\" },\n", "");
    let err = load(&partial).unwrap_err().to_string();
    assert!(err.contains("`ema2.voltage_a_v` needs `ema2.voltage_c_v`"), "{err}");
    let mixed = mapping.replace(
        "signals = [\n",
        "signals = [\n    { signal = \"Va\", to = \"ema2.voltage_d_v\" },\n    { signal = \"Vb\", to = \"ema2.voltage_q_v\" },\n",
    );
    let err = load(&mixed).unwrap_err().to_string();
    assert!(err.contains("ema2 gets both dq and phase voltages"), "{err}");
}

/// The watchdog watches the boards too: when the ACME board falls silent for the timeout,
/// the hold safe state hands both actuators to the simulated EMA controllers, which hold the
/// strokes of that moment (the feedback says `WatchdogTripped`); the board's next demand ends
/// it and drives again in the same cycle.
#[test]
fn a_silent_board_trips_the_watchdog_and_its_next_demand_recovers() {
    use bench::config::{SafeAction, WatchdogConfig};
    let mut c = acme_config();
    c.watchdog = Some(WatchdogConfig { command_timeout_s: 0.010, safe_action: SafeAction::Hold });
    let mut b = common::build_on(&c, &acme_db());
    let feedback = acme_db().message("ACT_FEEDBACK").unwrap().clone();
    let tripped_flag = |sent: &[Frame]| {
        let f = sent.iter().find(|f| f.id() == feedback.id).unwrap();
        feedback.signal("WatchdogTripped").unwrap().decode(f.data())
    };
    let frames = demand_frames();
    for k in 0..20u64 {
        let (_, sent) = cycle(&mut b, k, &[frames[k as usize % 15]]);
        assert_eq!(tripped_flag(&sent), 0.0);
    }
    // Silent from cycle 20: the last demand came in cycle 19, so cycle 29 trips (10 cycles).
    let mut held_at = None;
    for k in 20..400u64 {
        let (_, sent) = cycle(&mut b, k, &[]);
        let w = b.watchdog().unwrap();
        assert_eq!(w.tripped, k >= 29, "cycle {k}");
        assert_eq!(tripped_flag(&sent), if k >= 29 { 1.0 } else { 0.0 }, "cycle {k}");
        if k == 28 {
            // The trip comes at the start of cycle 29: these are the strokes it holds.
            held_at = Some([0, 1].map(|a| b.mechanics().ema_outputs(a).stroke_m));
            assert!(b.mechanics().ema_outputs(0).stroke_rate_m_s.abs() > 0.01, "EMA1 was moving at the trip");
        }
        if k >= 29 {
            // The simulated controllers have the actuators: not the board's 1.234 / −0.5 N·m.
            let demand = b.mechanics().ema_outputs(0).torque_demand_n_m;
            assert!((demand - 1.234).abs() > 1e-6, "cycle {k}: the board's demand still acts");
        }
    }
    assert_eq!(b.watchdog().unwrap().first_trip_cycle, Some(29));
    // The simulated controllers bring the actuators back to the strokes of the trip and hold
    // them there: 0.37 s after it (eleven periods of the 30 rad/s stroke loop) they are at rest
    // there, though the board's open-loop torque had them running at 0.1 m/s at the trip.
    let held_at = held_at.unwrap();
    for (a, held) in held_at.iter().enumerate() {
        let o = b.mechanics().ema_outputs(a);
        assert!((o.stroke_m - held).abs() < 2e-5, "EMA{}: {} m, held at {held} m", a + 1, o.stroke_m);
        assert!(o.stroke_rate_m_s.abs() < 1e-3, "EMA{} still moving: {} m/s", a + 1, o.stroke_rate_m_s);
    }
    let (_, sent) = cycle(&mut b, 400, &[frames[20 % 15]]);
    let w = b.watchdog().unwrap();
    assert_eq!((w.tripped, w.trips, w.recoveries), (false, 1, 1));
    assert_eq!(tripped_flag(&sent), 0.0);
    let demand = [0, 1].map(|a| b.mechanics().ema_outputs(a).torque_demand_n_m);
    assert!((demand[0] - 1.234).abs() < 1e-9 && (demand[1] + 0.5).abs() < 1e-9, "the board drives again: {demand:?}");
}

/// A board DBC with a multiplexed message (a diagnostics frame, say) still loads: that
/// message is left out and listed, its frames count as unknown IDs, and mapping it is
/// refused with the reason.
#[test]
fn a_multiplexed_message_is_left_out_and_cannot_be_mapped() {
    let dbc = "BO_ 256 CMD: 4 B\n SG_ P : 0|16@1- (0.01,0) [-300|300] \"\" S\n SG_ Y : 16|16@1- (0.01,0) [-300|300] \"\" S\n\n\
               BO_ 1792 DIAG: 8 B\n SG_ Mux M : 0|8@1+ (1,0) [0|0] \"\" S\n SG_ A m1 : 8|8@1+ (1,0) [0|0] \"\" S\n";
    let db = Database::from_dbc_str(dbc).unwrap();
    assert_eq!(db.skipped.len(), 1);
    let ctx = test_context("mux.toml", [None, None]);
    let ok = "[[rx]]\nmessage = \"CMD\"\nsignals = [{ signal = \"P\", to = \"gimbal.pitch_cmd_deg\" }, { signal = \"Y\", to = \"gimbal.yaw_cmd_deg\" }]\n";
    let mut p = MappedProtocol::new(db.clone(), &MappingFile::from_toml(ok, "mux.toml").unwrap(), ctx).unwrap();
    let (kind, _) = p.receive(&rx(Frame::new(CanId::Standard(1792), &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap()));
    assert_eq!((kind, p.counters().unknown_id), (FrameKind::Other, 1));
    let bad = format!("{ok}[[rx]]\nmessage = \"DIAG\"\nsync = true\n");
    let err = MappedProtocol::new(db, &MappingFile::from_toml(&bad, "mux.toml").unwrap(), ctx).unwrap_err().to_string();
    assert!(
        err.contains("rx[1].message") && err.contains("`DIAG` cannot be used") && err.contains("multiplexed"),
        "{err}"
    );
}
