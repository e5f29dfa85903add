//! The bench's read path against hostile and malformed input, without any bus:
//! frames go straight into the system, as the loop would hand them over.

mod common;

use bench::config::BenchConfig;
use bench::system::TvcBench;
use can_protocol::{CanId, Database, E2eSender, Frame, TVC_BENCH_DBC};
use hil_core::{BenchSystem, FrameKind, LoopStatus, RxFrame, TxQueue};
use proptest::prelude::*;

/// The embedded default as `edit` changes it.
fn bench_with(edit: impl FnOnce(&mut BenchConfig)) -> TvcBench {
    let mut c = BenchConfig::embedded().unwrap();
    edit(&mut c);
    common::build(&c)
}

fn bench() -> TvcBench {
    bench_with(|_| {})
}

struct Fc {
    db: Database,
    sender: E2eSender,
}

impl Fc {
    fn new() -> Self {
        Fc { db: Database::from_dbc_str(TVC_BENCH_DBC).unwrap(), sender: E2eSender::default() }
    }
    fn command(&mut self, pitch: f64, yaw: f64) -> Frame {
        let m = self.db.message("TVC_CMD").unwrap();
        let mut f = m.new_frame();
        m.signal("PitchCmd").unwrap().encode(f.data_mut(), pitch);
        m.signal("YawCmd").unwrap().encode(f.data_mut(), yaw);
        self.sender.seal(m, &mut f);
        f
    }
}

fn rx(frame: Frame) -> RxFrame {
    RxFrame { frame, timestamp_ns: None }
}

fn run_cycles(bench: &mut TvcBench, cycles: u64) {
    let mut tx = TxQueue::with_capacity(16);
    for k in 0..cycles {
        bench.update(k);
        tx.clear();
        bench.write(k, &LoopStatus::default(), &mut tx);
    }
}

#[test]
fn bad_crc_and_stale_counters_are_rejected_and_the_last_good_command_holds() {
    let mut b = bench();
    let mut fc = Fc::new();
    assert_eq!(b.on_frame(&rx(fc.command(1.0, 0.0))), FrameKind::Command);
    // Held back now, replayed at the end: a stale counter.
    let stale = fc.command(3.0, 0.0);
    // The next good frame: its counter moves by 2 (allowed), then it comes again (repeated).
    let good = fc.command(1.0, 0.0);
    b.on_frame(&rx(good));
    b.on_frame(&rx(good));
    // Bad CRC, commanding 3 deg.
    let mut bad = fc.command(3.0, 0.0);
    bad.data_mut()[7] ^= 0x5A;
    b.on_frame(&rx(bad));
    b.on_frame(&rx(stale));
    run_cycles(&mut b, 600);
    let c = b.protocol().counters();
    assert_eq!(c.cmd_accepted, 2, "{c:?}");
    assert_eq!(c.bad_crc, 1, "{c:?}");
    assert_eq!(c.bad_counter, 2, "{c:?}");
    assert!((b.measured_deg()[0] - 1.0).abs() < 0.02, "pitch {}", b.measured_deg()[0]);
}

#[test]
fn unknown_ids_and_wrong_lengths_are_counted_and_ignored() {
    let mut b = bench();
    let mut fc = Fc::new();
    b.on_frame(&rx(fc.command(0.5, 0.0)));
    b.on_frame(&rx(Frame::new(CanId::Standard(0x555), &[1, 2, 3]).unwrap()));
    b.on_frame(&rx(Frame::new(CanId::Extended(0x100), &[0; 8]).unwrap()));
    let short_cmd = Frame::new(CanId::Standard(0x100), &fc.command(4.0, 0.0).data()[..5]).unwrap();
    b.on_frame(&rx(short_cmd));
    // A SYNC of the wrong length is not a SYNC.
    assert_eq!(b.on_frame(&rx(Frame::new(CanId::Standard(0x080), &[]).unwrap())), FrameKind::Other);
    assert_eq!(b.on_frame(&rx(Frame::new(CanId::Standard(0x080), &[7]).unwrap())), FrameKind::Sync);
    let c = b.protocol().counters();
    assert_eq!((c.unknown_id, c.bad_dlc, c.sync, c.cmd_accepted), (2, 2, 1, 1), "{c:?}");
}

#[test]
fn commands_beyond_the_gimbal_range_are_clamped() {
    let mut b = bench();
    let mut fc = Fc::new();
    b.on_frame(&rx(fc.command(7.9, -7.9)));
    run_cycles(&mut b, 1500);
    let limit = BenchConfig::embedded().unwrap().stand.gimbal_limit_deg;
    assert!((b.measured_deg()[0] - limit).abs() < 0.05, "{}", b.measured_deg());
    assert!((b.measured_deg()[1] + limit).abs() < 0.05, "{}", b.measured_deg());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
    /// No sequence of frames can make the bench panic or produce a non-finite state.
    #[test]
    fn arbitrary_frames_never_break_the_bench(frames in proptest::collection::vec(
        (any::<bool>(), 0u32..0x800, proptest::collection::vec(any::<u8>(), 0..=8)), 1..60)) {
        let mut b = bench();
        for (k, (extended, id, data)) in frames.iter().enumerate() {
            let id = if *extended { CanId::Extended(*id) } else { CanId::Standard(*id as u16) };
            let frame = Frame::new(id, data).unwrap();
            b.on_frame(&rx(frame));
            run_cycles(&mut b, 1 + (k as u64 % 3));
        }
        let q = b.measured_deg();
        prop_assert!(q.iter().all(|v| v.is_finite()));
        let limit = BenchConfig::embedded().unwrap().stand.gimbal_limit_deg;
        prop_assert!(q.amax() < limit + 1.0, "{}", q);
    }
}

/// TVC_LOOP carries the loop status every 100 ms (DBC cycle time 100 at a 1 ms period),
/// sealed like every telemetry frame, and only when asked (realtime clock): figures in µs,
/// saturated at the 16-bit field, the cause as its DBC value table says.
#[test]
fn the_loop_status_goes_out_every_hundred_cycles_when_asked() {
    use hil_core::OverrunCause;
    let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
    let m = db.message("TVC_LOOP").unwrap().clone();
    let frames_of = |b: &mut TvcBench, cycle: u64, status: &LoopStatus| {
        let mut tx = TxQueue::with_capacity(16);
        b.write(cycle, status, &mut tx);
        tx.frames().iter().filter(|f| f.id() == m.id).copied().collect::<Vec<Frame>>()
    };
    let status = LoopStatus {
        overruns: 3,
        last_overrun_cause: Some(OverrunCause::Compute),
        last_compute_ns: 123_456,
        wake_latency_ns: 90_000_000,
    };
    let mut b = bench();
    assert!(frames_of(&mut b, 0, &status).is_empty(), "sent without being asked");
    let mut b = common::build_reporting_loop_status(&BenchConfig::embedded().unwrap());
    let mut receiver = can_protocol::E2eReceiver::new(1);
    let mut sent = Vec::new();
    for cycle in 0..250 {
        for f in frames_of(&mut b, cycle, &status) {
            receiver.check(&m, &f).expect("sealed with a fresh counter and a good CRC");
            sent.push((cycle, f));
        }
    }
    assert_eq!(sent.iter().map(|(c, _)| *c).collect::<Vec<_>>(), vec![0, 100, 200]);
    let value = |name: &str| m.signal(name).unwrap().decode(sent[0].1.data());
    assert_eq!(value("OverrunCount"), 3.0);
    assert_eq!(value("ComputeTime"), 123.0);
    assert_eq!(value("WakeLatency"), 65535.0);
    assert_eq!(value("LastOverrunCause"), 2.0);
}

/// A stroke sensor with a 1 mm bias on EMA1 (ideal EMA2): EMA1_STATUS carries the true
/// stroke plus 1 mm (to the DBC's 0.01 mm), EMA2_STATUS the true stroke; and two benches
/// with the same seeded noise send the same frames.
#[test]
fn stroke_sensors_shape_what_the_telemetry_reports() {
    use ema_models::sensor::SensorParams;
    let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
    let status = [db.message("EMA1_STATUS").unwrap().clone(), db.message("EMA2_STATUS").unwrap().clone()];
    let biased = SensorParams { bias: Some(1e-3), ..Default::default() };
    let mut b = bench_with(|c| c.actuator[0].stroke_sensor = Some(biased));
    let mut fc = Fc::new();
    b.on_frame(&rx(fc.command(2.0, -1.0)));
    let mut tx = TxQueue::with_capacity(16);
    for k in 0..=45 {
        b.update(k);
        tx.clear();
        b.write(k, &LoopStatus::default(), &mut tx);
    }
    let truth = b.mechanics().strokes_m();
    for (i, (m, offset)) in status.iter().zip([1e-3, 0.0]).enumerate() {
        let frame = tx.frames().iter().find(|f| f.id() == m.id).expect("a status frame in cycle 45");
        let stroke_mm = m.signal("Stroke").unwrap().decode(frame.data());
        let expected_mm = (truth[i] + offset) * 1e3;
        assert!((stroke_mm - expected_mm).abs() <= 0.005 + 1e-9, "EMA{}: {stroke_mm} vs {expected_mm}", i + 1);
    }
    let noisy = SensorParams { noise_std: Some(1e-4), seed: Some(42), ..Default::default() };
    let frames = || {
        let mut b = bench_with(|c| c.actuator[0].stroke_sensor = Some(noisy.clone()));
        let mut out = Vec::new();
        let mut tx = TxQueue::with_capacity(16);
        for k in 0..20 {
            b.update(k);
            tx.clear();
            b.write(k, &LoopStatus::default(), &mut tx);
            out.extend(tx.frames().iter().map(|f| f.data().to_vec()));
        }
        out
    };
    assert_eq!(frames(), frames());
}

/// One cycle as the loop runs it: the frames of the cycle, then update and write; returns
/// the TVC_STATE of the cycle's end as (pitch, yaw, watchdog flag).
fn cycle(b: &mut TvcBench, k: u64, frames: &[Frame]) -> (f64, f64, u64) {
    for f in frames {
        b.on_frame(&rx(*f));
    }
    b.update(k);
    let mut tx = TxQueue::with_capacity(16);
    b.write(k, &LoopStatus::default(), &mut tx);
    let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
    let m = db.message("TVC_STATE").unwrap();
    let f = tx.frames().iter().find(|f| f.id() == m.id).expect("TVC_STATE every cycle");
    let s = |n: &str| m.signal(n).unwrap();
    (s("Pitch").decode(f.data()), s("Yaw").decode(f.data()), s("Watchdog").decode_raw(f.data()))
}

/// The watchdog is armed by the first command and trips exactly `timeout` cycles after the
/// last one; each safe action then does what it says, TVC_STATE carries the flag, and the
/// next valid command ends it.
#[test]
fn the_watchdog_trips_after_its_timeout_and_the_next_command_ends_it() {
    use bench::config::{SafeAction, WatchdogConfig};
    for action in [SafeAction::Neutral, SafeAction::Hold, SafeAction::ZeroTorque] {
        let mut b = bench_with(|c| c.watchdog = Some(WatchdogConfig { command_timeout_s: 0.05, safe_action: action }));
        let mut fc = Fc::new();
        // No command yet: not armed, however long.
        for k in 0..100 {
            assert_eq!(cycle(&mut b, k, &[]).2, 0);
        }
        for k in 100..400 {
            cycle(&mut b, k, &[fc.command(2.0, -1.0)]);
        }
        // The last command came in cycle 399: still quiet through cycle 448, tripped at 449.
        let mut at_trip = (0.0, 0.0);
        for k in 400..449 {
            let (_, _, flag) = cycle(&mut b, k, &[]);
            assert_eq!(flag, 0, "{action:?}: tripped early, cycle {k}");
        }
        let (p, y, flag) = cycle(&mut b, 449, &[]);
        assert_eq!(flag, 1, "{action:?}: not tripped at cycle 449");
        at_trip = (at_trip.0 + p, at_trip.1 + y);
        let w = b.watchdog().unwrap();
        assert_eq!((w.trips, w.first_trip_cycle, w.timeout_cycles), (1, Some(449), 50), "{w:?}");
        let mut last = (0.0, 0.0);
        for k in 450..1450 {
            let (p, y, flag) = cycle(&mut b, k, &[]);
            assert_eq!(flag, 1);
            last = (p, y);
        }
        match action {
            // Back to zero, as the closed loop settles.
            SafeAction::Neutral => assert!(last.0.abs() < 0.01 && last.1.abs() < 0.01, "{last:?}"),
            // Where it was when the watchdog tripped (it had settled at the command).
            SafeAction::Hold => {
                assert!((last.0 - at_trip.0).abs() < 0.01 && (last.1 - at_trip.1).abs() < 0.01, "{last:?}");
                assert!((last.0 - 2.0).abs() < 0.02, "{last:?}");
            }
            // No torque: the nozzle hangs in gravity (stand gravity along its axis, so it
            // stays near where it was, but nothing holds it: the actuators report no torque).
            SafeAction::ZeroTorque => {
                assert!(b.mechanics().emas().iter().all(|e| e.outputs().motor_torque_n_m == 0.0));
            }
        }
        // A valid command ends it (the counter jumped: the first frame resynchronises, the
        // next is accepted).
        cycle(&mut b, 1450, &[fc.command(0.5, 0.5)]);
        let (_, _, flag) = cycle(&mut b, 1451, &[fc.command(0.5, 0.5)]);
        assert_eq!(flag, 0, "{action:?}");
        let w = b.watchdog().unwrap();
        assert_eq!((w.trips, w.recoveries, w.tripped), (1, 1, false), "{w:?}");
        if action == SafeAction::ZeroTorque {
            cycle(&mut b, 1452, &[fc.command(0.5, 0.5)]);
            assert!(b.mechanics().emas().iter().any(|e| e.outputs().torque_demand_n_m != 0.0));
        }
    }
}

mod faults {
    use super::*;
    use bench::faults::{FaultConfig, FaultKind, FaultSet};

    fn fault(kind: FaultKind, target: &str, at_s: Option<f64>, until_s: Option<f64>, value: f64) -> FaultConfig {
        FaultConfig {
            name: format!("{kind:?}"),
            kind,
            target: Some(target.into()),
            at_s,
            until_s,
            value,
            seed: 7,
            phase: None,
        }
    }

    fn with_faults(configs: &[FaultConfig]) -> TvcBench {
        bench_with(|c| c.fault = configs.to_vec())
    }

    /// Run `cycles` cycles from `start` holding a command; returns every frame sent per cycle.
    fn hold(b: &mut TvcBench, fc: &mut Fc, start: u64, cycles: u64, pitch: f64) -> Vec<Vec<Frame>> {
        let mut sent = Vec::new();
        for k in start..start + cycles {
            b.on_frame(&rx(fc.command(pitch, 0.0)));
            b.update(k);
            let mut tx = TxQueue::with_capacity(64);
            b.write(k, &LoopStatus::default(), &mut tx);
            sent.push(tx.frames().to_vec());
        }
        sent
    }

    fn stroke_of(frames: &[Frame], id: u16) -> Option<f64> {
        let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
        let m = db.messages.iter().find(|m| m.id == CanId::Standard(id)).unwrap();
        frames.iter().find(|f| f.id() == m.id).map(|f| m.signal("Stroke").unwrap().decode(f.data()))
    }

    /// A biased transducer fools the EMA controller: the reading holds the command while the
    /// true stroke sits `bias` short of it; the telemetry shows the reading.
    #[test]
    fn a_sensor_bias_moves_the_true_stroke_by_the_bias_while_the_reading_holds() {
        let bias = 1e-3;
        let mut b = with_faults(&[fault(FaultKind::SensorBias, "EMA1", Some(0.5), None, bias)]);
        let mut fc = Fc::new();
        let sent = hold(&mut b, &mut fc, 0, 1500, 1.0);
        let cmd_m = vehicle_loop::gimbal::strokes_from_angles(
            b.mechanics().geometry(),
            nalgebra::Vector2::new(1f64.to_radians(), 0.0),
        )[0];
        let truth = b.mechanics().strokes_m()[0];
        assert!((truth - (cmd_m - bias)).abs() < 2e-6, "true {truth} vs {}", cmd_m - bias);
        let reported = sent.iter().rev().find_map(|f| stroke_of(f, 0x201)).unwrap() * 1e-3;
        assert!((reported - cmd_m).abs() < 1e-5, "reported {reported} vs command {cmd_m}");
        // Before the fault: truth at the command.
        let r = b.faults().unwrap().reports();
        assert_eq!((r[0].activations, r[0].first_active_cycle, r[0].active_cycles), (1, Some(500), 1000));
    }

    /// A stuck transducer reads the value it had; a dropped-out one reads zero; with a stuck
    /// reading, a new command drives the true stroke away (the loop never sees it move).
    #[test]
    fn stuck_and_dropout_readings() {
        let mut b = with_faults(&[
            fault(FaultKind::SensorStuck, "EMA1", Some(0.6), None, 0.0),
            fault(FaultKind::SensorDropout, "EMA2", Some(0.6), Some(0.8), 0.0),
        ]);
        let mut fc = Fc::new();
        let before = hold(&mut b, &mut fc, 0, 600, 1.0);
        let stuck_at = b.mechanics().strokes_m()[0];
        let during = hold(&mut b, &mut fc, 600, 100, 2.0);
        for frames in during.iter().filter(|f| stroke_of(f, 0x201).is_some()) {
            assert!((stroke_of(frames, 0x201).unwrap() * 1e-3 - stuck_at).abs() < 1e-5);
            assert_eq!(stroke_of(frames, 0x202).unwrap(), 0.0, "dropout reads zero");
        }
        assert!(b.mechanics().strokes_m()[0] > stuck_at + 5e-3, "the loop chases a reading that never moves");
        let after = hold(&mut b, &mut fc, 700, 200, 2.0);
        assert_ne!(after.iter().rev().find_map(|f| stroke_of(f, 0x202)).unwrap(), 0.0, "the dropout ended at 0.8 s");
        assert!(before.len() == 600);
    }

    /// A jammed screw holds its stroke whatever the command; a drive switched off gives no
    /// torque; both are actuator-line faults of one actuator only.
    #[test]
    fn jam_and_drive_off() {
        let mut b = with_faults(&[
            fault(FaultKind::Jam, "EMA1", Some(0.5), None, 0.0),
            fault(FaultKind::DriveOff, "EMA2", Some(0.5), None, 0.0),
        ]);
        let mut fc = Fc::new();
        hold(&mut b, &mut fc, 0, 500, 1.0);
        let at = b.mechanics().strokes_m()[0];
        hold(&mut b, &mut fc, 500, 500, -2.0);
        assert!(
            (b.mechanics().strokes_m()[0] - at).abs() < 1e-4,
            "jammed at {at}, now {}",
            b.mechanics().strokes_m()[0]
        );
        assert_eq!(b.mechanics().emas()[1].outputs().motor_torque_n_m, 0.0);
        // The controller pushes against the seized screw in vain, its speed demand saturated.
        let t = b.mechanics().emas()[0].outputs();
        assert!(t.limited && t.motor_torque_n_m < -10.0 && t.stroke_rate_m_s.abs() < 1e-9, "{t:?}");
    }

    /// Bus faults on the simulator's side: drop, corrupt, delay, babble, stop sending.
    #[test]
    fn bus_faults_act_on_the_frames_of_their_target() {
        let mut b = with_faults(&[
            fault(FaultKind::Drop, "EMA2_STATUS", Some(0.0), Some(0.1), 0.0),
            fault(FaultKind::Corrupt, "TVC_STATE", Some(0.1), Some(0.2), 0.0),
            fault(FaultKind::Delay, "EMA1_STATUS", Some(0.2), Some(0.3), 3.0),
            fault(FaultKind::Babble, "VEH_SLOSH", Some(0.3), Some(0.31), 4.0),
            fault(FaultKind::StopSending, "EMA1", Some(0.4), Some(0.41), 0.0),
        ]);
        let mut fc = Fc::new();
        let sent = hold(&mut b, &mut fc, 0, 500, 0.5);
        let ids = |k: usize| sent[k].iter().map(|f| f.id()).collect::<Vec<_>>();
        let st = |id: u16| CanId::Standard(id);
        for k in 0..100 {
            assert!(!ids(k).contains(&st(0x202)), "cycle {k}: EMA2_STATUS dropped");
        }
        assert!(ids(100).contains(&st(0x202)));
        let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
        let state = db.message("TVC_STATE").unwrap();
        let mut checker = can_protocol::E2eReceiver::new(2);
        let mut bad = 0;
        for frames in &sent[100..200] {
            let f = frames.iter().find(|f| f.id() == state.id).unwrap();
            bad += usize::from(checker.check(state, f).is_err());
        }
        assert_eq!(bad, 100, "every corrupted TVC_STATE fails its CRC");
        // EMA1_STATUS is due every 5 cycles; from cycle 200 each goes out 3 cycles late.
        for k in (200..300).step_by(5) {
            assert!(!ids(k).contains(&st(0x201)), "cycle {k}");
            assert!(ids(k + 3).contains(&st(0x201)), "cycle {}", k + 3);
        }
        for k in 300..310 {
            assert_eq!(ids(k).iter().filter(|i| **i == st(0x226)).count(), 4, "cycle {k}: babble");
        }
        for (k, frames) in sent.iter().enumerate().take(410).skip(400) {
            assert!(frames.is_empty(), "cycle {k}: stop sending");
        }
        assert!(!sent[410].is_empty());
        let r = b.faults().unwrap().reports();
        assert_eq!(r[0].frames_affected, 20);
        assert_eq!(r[1].frames_affected, 100);
        assert_eq!(r[2].frames_affected, 20);
        assert_eq!(r[3].frames_affected, 40);
    }

    /// A delay line holds 256 frames: babble of 32 frames a cycle delayed by 100 cycles fills
    /// it in 8 cycles, and the rest is lost and counted, not silently dropped.
    #[test]
    fn frames_a_full_delay_line_cannot_hold_are_counted_lost() {
        let mut b = with_faults(&[
            fault(FaultKind::Babble, "VEH_SLOSH", Some(0.0), None, 32.0),
            fault(FaultKind::Delay, "VEH_SLOSH", Some(0.0), None, 100.0),
        ]);
        let mut fc = Fc::new();
        let sent = hold(&mut b, &mut fc, 0, 10, 0.0);
        assert!(sent.iter().flatten().all(|f| f.id() != CanId::Standard(0x226)), "all held back or lost");
        let r = b.faults().unwrap().reports();
        assert_eq!((r[0].frames_affected, r[1].frames_affected, r[1].frames_lost), (320, 256, 64), "{r:?}");
    }

    /// A fault without a schedule is switched on and off over CAN (FAULT_CMD), by its index.
    #[test]
    fn a_fault_switched_over_can() {
        let mut b = with_faults(&[
            fault(FaultKind::SensorBias, "EMA1", Some(5.0), None, 1e-3),
            fault(FaultKind::Drop, "TVC_STATE", None, None, 0.0),
        ]);
        let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
        let m = db.message("FAULT_CMD").unwrap();
        let switch = |index: f64, on: f64| {
            let mut f = m.new_frame();
            m.signal("FaultIndex").unwrap().encode(f.data_mut(), index);
            m.signal("Active").unwrap().encode(f.data_mut(), on);
            f
        };
        let mut fc = Fc::new();
        let has_state = |frames: &Vec<Frame>| frames.iter().any(|f| f.id() == CanId::Standard(0x180));
        assert!(hold(&mut b, &mut fc, 0, 10, 0.0).iter().all(has_state));
        b.on_frame(&rx(switch(1.0, 1.0)));
        assert!(hold(&mut b, &mut fc, 10, 10, 0.0).iter().all(|f| !has_state(f)));
        b.on_frame(&rx(switch(1.0, 0.0)));
        b.on_frame(&rx(switch(9.0, 1.0))); // beyond the scenario: ignored
        assert!(hold(&mut b, &mut fc, 20, 10, 0.0).iter().all(has_state));
        assert_eq!(b.protocol().counters().fault_cmds, 3);
        let r = b.faults().unwrap().reports();
        assert_eq!((r[1].activations, r[1].active_cycles), (1, 10));
    }

    #[test]
    fn bad_scenarios_name_their_key() {
        let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
        let names = vec!["EMA1".to_string(), "EMA2".to_string()];
        let cases = [
            (fault(FaultKind::SensorBias, "EMA9", Some(0.0), None, 0.0), "fault[0].target"),
            (fault(FaultKind::Drop, "NOPE", Some(0.0), None, 0.0), "fault[0].target"),
            (fault(FaultKind::Delay, "TVC_STATE", Some(0.0), None, 0.0), "fault[0].value"),
            (fault(FaultKind::Babble, "TVC_STATE", Some(0.0), None, 1000.0), "fault[0].value"),
            (fault(FaultKind::Jam, "EMA1", Some(2.0), Some(1.0), 0.0), "fault[0].until_s"),
            (fault(FaultKind::Friction, "EMA1", Some(-1.0), None, 10.0), "fault[0].at_s"),
        ];
        for (c, key) in cases {
            let err = FaultSet::new(std::slice::from_ref(&c), &names, &db, 1e-3).unwrap_err();
            assert_eq!(err.field, key, "{c:?}: {err:?}");
        }
    }
}
