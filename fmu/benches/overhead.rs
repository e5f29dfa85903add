//! The FMU's `doStep` overhead against the native substep loop (docs/performance.md):
//! `cargo bench -p tvc-fmu --bench overhead`. Both run the default configuration (1 ms
//! period, 10 physics substeps) for the same cycles with the same pitch command:
//! - native: per cycle the command request and `BenchSystem::update`, as `tvc-hil run`
//!   does per cycle (frame decoding left out, in the native's favour);
//! - FMU: per 1 ms communication step, through the C ABI, `fmi3SetFloat64` of the 8
//!   inputs, `fmi3DoStep` and `fmi3GetFloat64` of all 28 outputs.
//!
//! Each is timed over many short rounds, native and FMU back to back (in alternating order):
//! the best round of each (the least disturbed by the machine's other users) and the median
//! of the per-round ratios.

use std::ffi::c_char;
use std::hint::black_box;
use std::time::Instant;

use bench::build::{build_bench, BuildInputs};
use bench::config::BenchConfig;
use bench::protocol::{Inbound, TvcCommand};
use can_protocol::{Database, TVC_BENCH_DBC};
use hil_core::BenchSystem;
use tvc_fmu::abi::*;
use tvc_fmu::variables::{variables, Causality, Variant};

const CYCLES: u64 = 1000;
const ROUNDS: usize = 31;

fn native_round() -> f64 {
    let config = BenchConfig::embedded().expect("default configuration");
    let db = Database::from_dbc_str(TVC_BENCH_DBC).expect("embedded DBC");
    let inputs = BuildInputs { config_name: "default", database: &db, dbc_name: "embedded", send_loop_status: false };
    let mut bench = build_bench(&config, inputs).expect("bench");
    let t0 = Instant::now();
    for k in 0..CYCLES {
        let pitch = if k >= 100 { 1.0 } else { 0.0 };
        bench.request(Inbound::Command(TvcCommand { pitch_deg: pitch, yaw_deg: 0.0 }));
        bench.update(k);
    }
    black_box(bench.snapshot());
    t0.elapsed().as_secs_f64()
}

fn fmu_round() -> f64 {
    let vars = variables(Variant::Stand);
    let inputs: Vec<u32> = vars.iter().filter(|v| v.causality == Causality::Input).map(|v| v.vr).collect();
    let outputs: Vec<u32> = vars.iter().filter(|v| v.causality == Causality::Output).map(|v| v.vr).collect();
    let token = std::ffi::CString::new(Variant::Stand.token()).expect("token");
    // SAFETY: the FMI calling sequence with valid pointers and lengths.
    unsafe {
        let inst = fmi3InstantiateCoSimulation(
            c"bench".as_ptr(),
            token.as_ptr(),
            std::ptr::null::<c_char>(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
            std::ptr::null_mut(),
        );
        assert!(!inst.is_null());
        assert_eq!(fmi3EnterInitializationMode(inst, false, 0.0, 0.0, false, 0.0), OK);
        assert_eq!(fmi3ExitInitializationMode(inst), OK);
        let mut input_values = vec![0.0; inputs.len()];
        let mut out = vec![0.0; outputs.len()];
        let (mut a, mut b, mut c, mut last) = (false, false, false, 0.0);
        let t0 = Instant::now();
        for k in 0..CYCLES {
            input_values[0] = if k >= 100 { 1.0 } else { 0.0 };
            fmi3SetFloat64(inst, inputs.as_ptr(), inputs.len(), input_values.as_ptr(), input_values.len());
            let status = fmi3DoStep(inst, k as f64 * 1e-3, 1e-3, true, &mut a, &mut b, &mut c, &mut last);
            debug_assert_eq!(status, OK);
            fmi3GetFloat64(inst, outputs.as_ptr(), outputs.len(), out.as_mut_ptr(), out.len());
        }
        let elapsed = t0.elapsed().as_secs_f64();
        black_box(&out);
        fmi3FreeInstance(inst);
        elapsed
    }
}

fn main() {
    let (mut native, mut fmu, mut ratios) = (f64::INFINITY, f64::INFINITY, Vec::with_capacity(ROUNDS));
    for round in 0..ROUNDS {
        let (n, f) = if round % 2 == 0 {
            let n = native_round();
            (n, fmu_round())
        } else {
            let f = fmu_round();
            (native_round(), f)
        };
        native = native.min(n);
        fmu = fmu.min(f);
        ratios.push(f / n);
    }
    ratios.sort_by(f64::total_cmp);
    let per = |t: f64| t / CYCLES as f64 * 1e6;
    println!("cycles per round: {CYCLES} (1 ms period, 10 substeps), {ROUNDS} rounds");
    println!("native  request + update:            {:8.3} us per 1 ms cycle (best round)", per(native));
    println!("FMU     SetFloat64 + DoStep + Get:   {:8.3} us per 1 ms communication step (best round)", per(fmu));
    println!(
        "overhead (median of the per-round ratios): {:+.2} %, quartiles {:+.2} % .. {:+.2} %",
        (ratios[ROUNDS / 2] - 1.0) * 100.0,
        (ratios[ROUNDS / 4] - 1.0) * 100.0,
        (ratios[3 * ROUNDS / 4] - 1.0) * 100.0
    );
}
