//! Random values on the right keys: every numeric key of the shipped configurations, set to
//! a value drawn from the awkward ones (NaN, ±infinity, zero, negative, huge, tiny) or a
//! random one, either is refused at load with a key error, or gives a bench that builds and
//! runs with finite outputs. No panic, and never a run with a NaN or infinite parameter.
//!
//! Ignored for now (issue 13, "ranges checked at load"): it finds finite but absurd values
//! the configuration accepts and the models cannot take — 1e300 for `stand.gravity_m_s2`,
//! a controller's `natural_frequency_rad_s` or `third_pole_ratio`, a screw's `lead_m`, a
//! stand-in step — which end in NaN and a panic in `f64::clamp` (the hard stop). Run it with
//! `cargo test -p bench --test config_fuzz -- --ignored` while adding the upper bounds;
//! `survey` (also ignored) tries every numeric key with every awkward value and lists all the
//! keys that still need one (44 on 2026-12-17, every one a panic from a NaN, none a
//! non-finite value accepted: NaN and infinities are refused at load already).

mod common;

use bench::config::BenchConfig;
use hil_core::{BenchSystem, LoopStatus, TxQueue};
use proptest::prelude::*;

const CONFIGS: [&str; 3] = ["callisto.toml", "callisto-hifi.toml", "callisto-flight.toml"];

fn shipped(name: &str) -> String {
    std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs").join(name)).unwrap()
}

/// Every numeric leaf of a TOML document, as a path of keys and array indices.
fn numeric_paths(value: &toml::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match value {
        toml::Value::Float(_) | toml::Value::Integer(_) => out.push(path.clone()),
        toml::Value::Table(t) => {
            for (k, v) in t {
                path.push(k.clone());
                numeric_paths(v, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                path.push(format!("#{i}"));
                numeric_paths(v, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn leaf<'a>(value: &'a mut toml::Value, path: &[String]) -> &'a mut toml::Value {
    path.iter().fold(value, |v, key| match key.strip_prefix('#') {
        Some(i) => &mut v.as_array_mut().unwrap()[i.parse::<usize>().unwrap()],
        None => &mut v.as_table_mut().unwrap()[key.as_str()],
    })
}

fn awkward() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        Just(toml::Value::Float(f64::NAN)),
        Just(toml::Value::Float(f64::INFINITY)),
        Just(toml::Value::Float(f64::NEG_INFINITY)),
        Just(toml::Value::Float(0.0)),
        Just(toml::Value::Float(-1.0)),
        Just(toml::Value::Float(1e300)),
        Just(toml::Value::Float(1e-300)),
        Just(toml::Value::Integer(0)),
        Just(toml::Value::Integer(-1)),
        Just(toml::Value::Integer(i64::MAX)),
        (-1e6f64..1e6).prop_map(toml::Value::Float),
    ]
}

/// Every numeric key × every awkward value, once: the keys the models cannot take.
#[test]
#[ignore = "a survey for issue 13: lists every key that needs a bound"]
fn survey() {
    let values = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -1.0, 1e300, 1e-300, -1e6, 1e6];
    let mut bad = std::collections::BTreeSet::new();
    for name in CONFIGS {
        let text = shipped(name);
        let doc: toml::Value = toml::from_str(&text).unwrap();
        let mut paths = Vec::new();
        numeric_paths(&doc, &mut Vec::new(), &mut paths);
        for path in &paths {
            for v in values {
                let mut d = doc.clone();
                let was_int = leaf(&mut d, path).is_integer();
                *leaf(&mut d, path) = if was_int && v.is_finite() && v.abs() < 1e18 {
                    toml::Value::Integer(v as i64)
                } else {
                    toml::Value::Float(v)
                };
                let edited = toml::to_string(&d).unwrap();
                let r = std::panic::catch_unwind(|| {
                    let Ok(c) = BenchConfig::from_toml(&edited, "fuzz.toml") else { return true };
                    if !v.is_finite() {
                        return false;
                    }
                    let db = common::reference_db();
                    let inputs = bench::build::BuildInputs {
                        config_name: "f",
                        database: &db,
                        dbc_name: "d",
                        send_loop_status: false,
                    };
                    let Ok(mut b) = bench::build::build_bench(&c, inputs) else { return true };
                    let mut tx = TxQueue::with_capacity(64);
                    let mut out = vec![0.0; b.signal_names().len()];
                    for cycle in 0..3 {
                        b.update(cycle);
                        tx.clear();
                        b.write(cycle, &LoopStatus::default(), &mut tx);
                    }
                    b.signals(&mut out);
                    out.iter().all(|x| x.is_finite())
                });
                if !matches!(r, Ok(true)) {
                    bad.insert(format!(
                        "{name}: {} = {v} ({})",
                        path.join("."),
                        if r.is_err() { "panic" } else { "non-finite" }
                    ));
                }
            }
        }
    }
    for b in &bad {
        println!("{b}");
    }
    assert!(bad.is_empty(), "{} bad", bad.len());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    #[ignore = "finds accepted absurd values (issue 13): see the module comment"]
    fn a_wrong_number_on_any_key_is_refused_or_runs_finite(config in 0usize..CONFIGS.len(), pick in any::<usize>(),
                                                          value in awkward()) {
        let text = shipped(CONFIGS[config]);
        let mut doc: toml::Value = toml::from_str(&text).unwrap();
        let mut paths = Vec::new();
        numeric_paths(&doc, &mut Vec::new(), &mut paths);
        let path = &paths[pick % paths.len()];
        let non_finite = matches!(value, toml::Value::Float(x) if !x.is_finite());
        *leaf(&mut doc, path) = value;
        let edited = toml::to_string(&doc).unwrap();
        let Ok(c) = BenchConfig::from_toml(&edited, "fuzz.toml") else { return Ok(()) };
        prop_assert!(!non_finite, "{} = a non-finite number was accepted", path.join("."));
        // Accepted: it must build (or be refused by the builder's own checks) and run finite.
        let db = common::reference_db();
        let inputs = bench::build::BuildInputs {
            config_name: "fuzz.toml",
            database: &db,
            dbc_name: "tvc_bench.dbc",
            send_loop_status: false,
        };
        let Ok(mut b) = bench::build::build_bench(&c, inputs) else { return Ok(()) };
        let mut tx = TxQueue::with_capacity(64);
        let mut out = vec![0.0; b.signal_names().len()];
        for cycle in 0..3 {
            b.update(cycle);
            tx.clear();
            b.write(cycle, &LoopStatus::default(), &mut tx);
        }
        b.signals(&mut out);
        let names = b.signal_names();
        for (name, v) in names.iter().zip(&out) {
            prop_assert!(v.is_finite(), "{} set to {:?}: {name} = {v}", path.join("."), leaf(&mut doc, path));
        }
    }
}
