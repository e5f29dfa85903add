//! Cost of the bus protocol per cycle, without the physics: the reference protocol's receive
//! and telemetry, and the example user protocol's (ACME EMA-FD: a 12-byte CAN FD demand in,
//! a 64-byte CAN FD feedback with 21 signals out, Motorola signals, AUTOSAR E2E profile 1).
//! Run: `cargo bench -p vehicle-loop --bench protocol`. Prints ns per cycle (median and best
//! of 7 runs). Results go in docs/performance.md.

use std::hint::black_box;
use std::time::Instant;

use bench::mapping::{MappedProtocol, MappingContext, MappingFile};
use bench::protocol::{Protocol, ReferenceProtocol};
use bench::signals::Snapshot;
use can_protocol::{Database, E2eSender, Frame, TVC_BENCH_DBC};
use hil_core::RxFrame;

fn report(name: &str, mut per_cycle: Vec<f64>) {
    per_cycle.sort_by(f64::total_cmp);
    println!("{name:<58} median {:>7.0} ns/cycle, best {:>7.0} ns", per_cycle[3] * 1e9, per_cycle[0] * 1e9);
}

fn time(cycles: u64, mut one_cycle: impl FnMut(u64)) -> Vec<f64> {
    (0..7)
        .map(|_| {
            let start = Instant::now();
            for k in 0..cycles {
                one_cycle(k);
            }
            start.elapsed().as_secs_f64() / cycles as f64
        })
        .collect()
}

fn main() {
    let cycles = 200_000;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");

    // Reference protocol: one TVC_CMD in, TVC_STATE every cycle and the EMA statuses when due.
    let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
    let mut p = ReferenceProtocol::new(db.clone(), 0.001, 2).unwrap();
    let cmd = db.message("TVC_CMD").unwrap();
    let mut sender = E2eSender::default();
    let commands: Vec<Frame> = (0..16)
        .map(|k| {
            let mut f = cmd.new_frame();
            cmd.signal("PitchCmd").unwrap().encode(f.data_mut(), 0.1 * k as f64);
            sender.seal(cmd, &mut f);
            f
        })
        .collect();
    let mut snapshot = Snapshot { gimbal_meas_deg: [1.0, -0.5], ..Snapshot::default() };
    for k in 0..2 {
        snapshot.meas[k].stroke_m = 0.0123;
        snapshot.ema[k].stroke_rate_m_s = -0.0045;
    }
    let mut sent = 0u64;
    let mut n = 0usize;
    report(
        "reference: TVC_CMD in, TVC_STATE (+ EMA status) out",
        time(cycles, |k| {
            let rx = RxFrame { frame: commands[n % 16], timestamp_ns: None };
            n += 1;
            black_box(p.receive(black_box(&rx)));
            p.transmit(&Snapshot { cycle: k, ..snapshot }, &mut |f| {
                black_box(f);
                sent += 1;
            });
        }),
    );

    // The example board: ACT_DEMAND in, ACT_FEEDBACK (and the 10 ms status) out.
    let db = Database::from_file(&root.join("configs/boards/acme-ema-fd.dbc")).unwrap();
    let mapping = MappingFile::from_file(&root.join("configs/boards/acme-ema-fd.toml")).unwrap();
    let ctx = MappingContext {
        period_s: 0.001,
        max_counter_jump: 2,
        has_vehicle: false,
        torque_constants_n_m_per_a: [None, None],
        file: "acme-ema-fd.toml",
    };
    let mut p = MappedProtocol::new(db, &mapping, ctx).unwrap();
    let demand = p.database().message("ACT_DEMAND").unwrap().clone();
    let mut sender = E2eSender::default();
    let demands: Vec<Frame> = (0..15)
        .map(|k| {
            let mut f = demand.new_frame();
            demand.signal("TqDemAxisA").unwrap().encode(f.data_mut(), 0.01 * k as f64);
            sender.seal(&demand, &mut f);
            f
        })
        .collect();
    let mut sim = Snapshot::default();
    sim.meas[0].stroke_m = 0.0123;
    sim.meas[0].motor_angle_rad = 17.0;
    sim.meas[1].force_n = -2500.0;
    // The frames' counters run on across the timed runs (each run starts its cycles at 0).
    let mut n = 0usize;
    report(
        "user protocol: 12-byte FD demand in, 64-byte FD feedback out",
        time(cycles, |k| {
            let rx = RxFrame { frame: demands[n % 15], timestamp_ns: None };
            n += 1;
            black_box(p.receive(black_box(&rx)));
            sim.time_s = (k + 1) as f64 * 0.001;
            sim.cycle = k;
            p.transmit(black_box(&sim), &mut |f| {
                black_box(f);
                sent += 1;
            });
        }),
    );
    assert!(sent > 0);
    assert_eq!(p.counters().demand_accepted, 7 * cycles, "every demand accepted");
}
