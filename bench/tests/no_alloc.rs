//! The real-time cycle never allocates: a counting global allocator (per thread) counts
//! every allocation the loop thread makes while the whole bench runs (read → update →
//! write with the richest shipped models, the log ring fed, statistics recorded), once
//! for a short run and once for a run ten times longer. Start-up and the end-of-run
//! report allocate the same in both; any per-cycle allocation would show as a difference
//! of at least the extra cycles.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::time::Duration;

use bench::config::BenchConfig;
use can_protocol::{Database, TVC_BENCH_DBC};
use hil_core::log::{LogLayout, LogWriter};
use hil_core::{ClockMode, LoopbackBus, OverrunPolicy, RunLimits, Runner, RunnerOptions, StopReason};

struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count_one() {
    // try_with: the counter may already be gone while a thread is being torn down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: defers every operation to the system allocator; only counts.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// Allocations made by this thread inside `runner.run` for `cycles` realtime cycles of the
/// given shipped configuration, with a realtime stand-in on the other end and a log writer.
fn allocations_in_run(config: &str, cycles: u64) -> u64 {
    allocations_in_run_with(config, "", cycles)
}

/// As [`allocations_in_run`], with `extra` TOML appended to the configuration (a watchdog,
/// a fault scenario); its watchdog and faults are armed as `tvc-hil run` arms them.
fn allocations_in_run_with(config: &str, extra: &str, cycles: u64) -> u64 {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs").join(config);
    let text = std::fs::read_to_string(&path).expect("shipped config") + extra;
    let c = BenchConfig::from_toml(&text, config).expect("shipped config plus the extras");
    // A 200 µs period keeps the test quick; the physics step stays the config's.
    let substep_s = c.loop_.period_s / f64::from(c.loop_.substeps);
    let substeps = (200e-6 / substep_s).round().max(1.0) as u32;
    let period_s = substep_s * f64::from(substeps);
    let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
    let mut c = c;
    (c.loop_.period_s, c.loop_.substeps) = (period_s, substeps);
    // Built as `tvc-hil run` builds it, its watchdog and faults armed.
    let mut bench = common::build_on(&c, &db);
    let dir = std::env::temp_dir().join(format!("tvc-hil-no-alloc-{}-{cycles}", std::process::id()));
    let layout = LogLayout {
        dir: dir.clone(),
        signal_names: hil_core::BenchSystem::signal_names(&bench),
        database: db.clone(),
        period_s,
        interface: "loopback".into(),
    };
    let (log, writer) = LogWriter::start(layout, 1 << 16).unwrap();
    let (sim, peer) = LoopbackBus::pair(4096);
    let standin = bench::standin::spawn(
        peer,
        db.clone(),
        bench::standin::Profile::from_steps(&c.standin.steps),
        period_s,
        false,
        cycles,
    )
    .unwrap();
    let options = RunnerOptions {
        overrun_policy: OverrunPolicy::Skip,
        periodic_rx: vec![(db.message("TVC_CMD").unwrap().id, "TVC_CMD".into())],
        ..RunnerOptions::default()
    };
    let period = Duration::from_secs_f64(period_s);
    let mut runner = Runner::with_options(sim, ClockMode::Realtime, period, Some(log), options);
    let limits = RunLimits { max_cycles: Some(cycles), stop: None };
    let before = allocations();
    let report = runner.run(&mut bench, limits);
    let during = allocations() - before;
    assert_eq!(report.stop_reason, StopReason::Duration);
    assert!(report.bus.rx_frames > cycles / 2, "the stand-in sent too little: {:?}", report.bus);
    drop(runner);
    writer.finish().unwrap();
    standin.join().unwrap();
    std::fs::remove_dir_all(&dir).ok();
    during
}

#[test]
fn the_cycle_allocates_nothing_with_the_default_models() {
    let short = allocations_in_run("callisto.toml", 300);
    let long = allocations_in_run("callisto.toml", 3000);
    assert_eq!(long, short, "{} allocations more in 2700 more cycles", long.saturating_sub(short));
}

#[test]
fn the_cycle_allocates_nothing_with_the_switched_drive_chain() {
    let short = allocations_in_run("callisto-pwm.toml", 300);
    let long = allocations_in_run("callisto-pwm.toml", 3000);
    assert_eq!(long, short, "{} allocations more in 2700 more cycles", long.saturating_sub(short));
}

#[test]
fn the_cycle_allocates_nothing_with_the_flying_vehicle() {
    let short = allocations_in_run("callisto-flight.toml", 300);
    let long = allocations_in_run("callisto-flight.toml", 3000);
    assert_eq!(long, short, "{} allocations more in 2700 more cycles", long.saturating_sub(short));
}

/// The multi-rate split (the switched drives at 1.5625 µs inside the flying vehicle's 50 µs
/// physics step) allocates nothing per cycle either.
#[test]
fn the_cycle_allocates_nothing_with_the_split_switched_drives_on_the_vehicle() {
    let short = allocations_in_run("callisto-flight-pwm.toml", 100);
    let long = allocations_in_run("callisto-flight-pwm.toml", 1000);
    assert_eq!(long, short, "{} allocations more in 900 more cycles", long.saturating_sub(short));
}

/// The landing vehicle (legs deploying, contacts, the commanded engine, RCS, the landing
/// frames and columns) allocates nothing per cycle either.
#[test]
fn the_cycle_allocates_nothing_with_the_landing_vehicle() {
    let short = allocations_in_run("callisto-landing.toml", 300);
    let long = allocations_in_run("callisto-landing.toml", 3000);
    assert_eq!(long, short, "{} allocations more in 2700 more cycles", long.saturating_sub(short));
}

/// The vehicle's GNC sensors, a noisy IMU with bias instability and latency and an
/// altimeter with dropouts, under GNC sensor faults, allocate nothing per cycle either.
#[test]
fn the_cycle_allocates_nothing_with_the_gnc_sensors() {
    let extra = r#"
[vehicle.imu]
[vehicle.imu.gyro]
noise_density_rad_s_sqrt_hz = 1e-4
bias_instability_rad_s = 1e-5
latency_samples = 3
[vehicle.imu.accelerometer]
noise_density_m_s2_sqrt_hz = 1e-3
resolution_m_s2 = 1e-3
[vehicle.altimeter]
noise_std_m = 0.1
dropout_probability = 0.1
latency_samples = 2

[[fault]]
name = "gyro noise"
kind = "sensor_noise"
target = "imu.gyro"
at_s = 0.01
value = 0.01

[[fault]]
name = "altimeter stuck"
kind = "sensor_stuck"
target = "altimeter"
at_s = 0.02
"#;
    let short = allocations_in_run_with("callisto-flight.toml", extra, 300);
    let long = allocations_in_run_with("callisto-flight.toml", extra, 3000);
    assert_eq!(long, short, "{} allocations more in 2700 more cycles", long.saturating_sub(short));
}

/// The watchdog and a fault of every family acting (sensor, actuator, each bus fault but
/// stop_sending, which would starve the stand-in) allocate nothing per cycle either.
#[test]
fn the_cycle_allocates_nothing_with_faults_acting() {
    let extra = r#"
[watchdog]
command_timeout_s = 0.5
safe_action = "hold"

[[fault]]
name = "noise"
kind = "sensor_noise"
target = "EMA1"
at_s = 0.0
value = 1e-5

[[fault]]
name = "friction"
kind = "friction"
target = "EMA2"
at_s = 0.0
value = 50.0

[[fault]]
name = "drop"
kind = "drop"
target = "EMA2_STATUS"
at_s = 0.0

[[fault]]
name = "corrupt"
kind = "corrupt"
target = "EMA1_STATUS"
at_s = 0.0

[[fault]]
name = "delay"
kind = "delay"
target = "TVC_STATE"
at_s = 0.0
value = 3

[[fault]]
name = "babble"
kind = "babble"
target = "VEH_SLOSH"
at_s = 0.0
value = 2
"#;
    let short = allocations_in_run_with("callisto.toml", extra, 300);
    let long = allocations_in_run_with("callisto.toml", extra, 3000);
    assert_eq!(long, short, "{} allocations more in 2700 more cycles", long.saturating_sub(short));
}

/// An open phase on a dq motor (the high-fidelity config: PDE 3 / motor 3 with losses), the
/// phase-frame loop model running in every physics step, allocates nothing per cycle either.
#[test]
fn the_cycle_allocates_nothing_with_a_phase_open() {
    let extra = r#"
[[fault]]
name = "open phase"
kind = "open_phase"
target = "EMA1"
phase = "b"
at_s = 0.0
"#;
    let short = allocations_in_run_with("callisto-hifi.toml", extra, 300);
    let long = allocations_in_run_with("callisto-hifi.toml", extra, 3000);
    assert_eq!(long, short, "{} allocations more in 2700 more cycles", long.saturating_sub(short));
}

/// The power bench (each board's DC link, protection, inverter losses, thermal network) with a
/// sagging supply, an open chopper and a cooling loss switching on after the short run's 0.3 s,
/// allocates nothing per cycle either.
#[test]
fn the_cycle_allocates_nothing_with_the_dc_link_and_its_faults() {
    let extra = r#"
[[fault]]
name = "sag"
kind = "supply_sag"
target = "EMA1"
value = 0.3
at_s = 0.5
[[fault]]
name = "chopper"
kind = "chopper_open"
target = "EMA2"
at_s = 1.0
[[fault]]
name = "cooling"
kind = "cooling_loss"
target = "EMA1"
value = 5.0
at_s = 1.5
"#;
    let short = allocations_in_run_with("callisto-power.toml", extra, 300);
    let long = allocations_in_run_with("callisto-power.toml", extra, 3000);
    assert_eq!(long, short, "{} allocations more in 2700 more cycles", long.saturating_sub(short));
}

include!("../../can-protocol/tests/data/e2e_p1_vectors.rs");
use can_protocol::DataIdMode;

/// A user protocol (the example ACME board: a DBC plus a mapping, CAN FD, profile-1 E2E): its
/// peer sends a valid ACT_DEMAND about every period (the autosar-e2e vectors, counters
/// 0..=14 over and over) and takes the feedback; the mapped receive and transmit allocate
/// nothing per cycle.
fn allocations_in_mapped_run(cycles: u64) -> u64 {
    use bench::mapping::{MappedProtocol, MappingContext, MappingFile};
    use std::sync::atomic::{AtomicBool, Ordering};
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let c = BenchConfig::from_file(&root.join("configs/callisto-acme-fd.toml")).unwrap();
    let period_s = 200e-6;
    let substeps = 2;
    let db = Database::from_file(&root.join("configs/boards/acme-ema-fd.dbc")).unwrap();
    let mapping = MappingFile::from_file(&root.join("configs/boards/acme-ema-fd.toml")).unwrap();
    let ctx = MappingContext {
        period_s,
        max_counter_jump: 2,
        has_vehicle: false,
        torque_constants_n_m_per_a: [None, None],
        file: "acme-ema-fd.toml",
    };
    // Rates are checked against the period: the 10 ms message is 50 periods of 200 µs.
    MappedProtocol::new(db.clone(), &mapping, ctx).expect("the mapping resolves at this period");
    let mut c = c;
    (c.loop_.period_s, c.loop_.substeps) = (period_s, substeps);
    let mut bench = common::build_on(&c, &db);
    let frames: Vec<can_protocol::Frame> = P1_VECTORS
        .iter()
        .find(|v| v.0 == "ACT_DEMAND" && v.2 == DataIdMode::Nibble)
        .unwrap()
        .4
        .iter()
        .map(|d| can_protocol::Frame::new(can_protocol::CanId::Extended(0x18FF_1010), d).unwrap().with_fd(true, true))
        .collect();
    let (sim, mut peer) = LoopbackBus::pair(4096);
    let done = AtomicBool::new(false);
    let period = Duration::from_secs_f64(period_s);
    let report = std::thread::scope(|scope| {
        scope.spawn(|| {
            use hil_core::Bus;
            let mut k = 0usize;
            while !done.load(Ordering::Relaxed) {
                let _ = peer.send(&frames[k % frames.len()]);
                k += 1;
                while let Ok(Some(_)) = peer.try_recv() {}
                std::thread::sleep(period);
            }
        });
        let options = RunnerOptions { overrun_policy: OverrunPolicy::Skip, ..RunnerOptions::default() };
        let mut runner = Runner::with_options(sim, ClockMode::Realtime, period, None, options);
        let limits = RunLimits { max_cycles: Some(cycles), stop: None };
        let before = allocations();
        let report = runner.run(&mut bench, limits);
        let during = allocations() - before;
        done.store(true, Ordering::Relaxed);
        (report, during)
    });
    let (report, during) = report;
    assert_eq!(report.stop_reason, StopReason::Duration);
    let c = bench.protocol().counters();
    assert!(c.demand_accepted > cycles / 4, "the peer's demands were served: {c:?}");
    assert_eq!((c.bad_crc, c.bad_dlc, c.unknown_id), (0, 0, 0), "{c:?}");
    during
}

#[test]
fn the_cycle_allocates_nothing_with_a_user_protocol() {
    let short = allocations_in_mapped_run(300);
    let long = allocations_in_mapped_run(3000);
    assert_eq!(long, short, "{} allocations more in 2700 more cycles", long.saturating_sub(short));
}
