//! The codec against cantools (a third-party DBC implementation).
//!
//! Every expected byte and value below was produced by cantools 45.1
//! (`db.encode_message(...)` / `db.decode_message(...)`) by
//! `tests/data/gen_cantools_vectors.py`, which writes `tests/data/cantools_vectors.rs`.

use can_protocol::{CanId, Database, Frame, MessageDef, SignalDef};

/// Physical values, cantools' encoding of them, and cantools' decoding of that.
struct EncodeVector {
    message: &'static str,
    values: &'static [(&'static str, f64)],
    data: &'static [u8],
    decoded: &'static [(&'static str, f64)],
}

/// Physical values outside the DBC range and cantools' encoding of them clipped to it.
struct SaturateVector {
    message: &'static str,
    values: &'static [(&'static str, f64)],
    data: &'static [u8],
    /// The signals whose value lies outside [min, max].
    clamped: &'static [&'static str],
}

/// Raw (unscaled) values and cantools' encoding of them.
struct RawVector {
    message: &'static str,
    raw: &'static [(&'static str, i128)],
    data: &'static [u8],
}

/// An arbitrary payload and cantools' decoding of it (physical and raw).
struct DecodeVector {
    message: &'static str,
    data: &'static [u8],
    values: &'static [(&'static str, f64)],
    raw: &'static [(&'static str, i128)],
}

/// (name, start bit, size, big endian, signed, factor, offset, min, max)
type BenchSignal = (&'static str, u16, u8, bool, bool, f64, f64, f64, f64);

/// A message of the shipped DBC as cantools reports it.
struct BenchMessage {
    name: &'static str,
    id: u32,
    extended: bool,
    len: usize,
    cycle_time_ms: Option<u32>,
    sender: &'static str,
    signals: &'static [BenchSignal],
}

#[allow(clippy::approx_constant)] // generated values such as 0.7071067811865476 are test data, not constants
mod vectors {
    use super::{BenchMessage, DecodeVector, EncodeVector, RawVector, SaturateVector};
    include!("data/cantools_vectors.rs");
}

const CODEC_DBC: &str = include_str!("data/codec_test.dbc");

fn codec_db() -> Database {
    Database::from_dbc_str(CODEC_DBC).expect("codec_test.dbc loads")
}

fn bench_db() -> Database {
    Database::from_dbc_str(can_protocol::TVC_BENCH_DBC).expect("tvc_bench.dbc loads")
}

/// The message `name` from whichever database has it.
fn message<'d>(codec: &'d Database, bench: &'d Database, name: &str) -> &'d MessageDef {
    codec.message(name).or_else(|| bench.message(name)).unwrap_or_else(|| panic!("no message {name}"))
}

fn signal<'m>(message: &'m MessageDef, name: &str) -> &'m SignalDef {
    message.signal(name).unwrap_or_else(|| panic!("no signal {name} in {}", message.name))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// A raw value as the bits it occupies (two's complement for negative values).
fn raw_bits(raw: i128, size: u8) -> u64 {
    let mask = if size >= 64 { u64::MAX } else { (1u64 << size) - 1 };
    (raw as u64) & mask
}

#[test]
fn encode_matches_cantools() {
    let (codec, bench) = (codec_db(), bench_db());
    for v in vectors::ENCODE {
        let m = message(&codec, &bench, v.message);
        let mut data = vec![0u8; m.len];
        for &(name, value) in v.values {
            let clamped = signal(m, name).encode(&mut data, value);
            assert!(!clamped, "{}.{name} = {value} is in range", v.message);
        }
        assert_eq!(data, v.data, "{} {:?}", v.message, v.values);
    }
}

#[test]
fn message_encode_matches_cantools_outside_e2e_signals() {
    let (codec, bench) = (codec_db(), bench_db());
    for v in vectors::ENCODE {
        let m = message(&codec, &bench, v.message);
        let values: Vec<f64> =
            m.signals.iter().map(|s| v.values.iter().find(|(n, _)| *n == s.name).map_or(0.0, |p| p.1)).collect();
        let mut frame = m.new_frame();
        assert_eq!(m.encode(&values, &mut frame), 0);
        // MessageDef::encode leaves the E2E counter and CRC alone (zero here).
        let mut expected = v.data.to_vec();
        if let Some(e2e) = m.e2e {
            for index in [e2e.counter_signal, e2e.crc_signal] {
                m.signals[index].encode_raw(&mut expected, 0);
            }
        }
        assert_eq!(frame.data(), &expected[..], "{}", v.message);
    }
}

#[test]
fn decode_and_quantize_match_cantools() {
    let (codec, bench) = (codec_db(), bench_db());
    for v in vectors::ENCODE {
        let m = message(&codec, &bench, v.message);
        for &(name, expected) in v.decoded {
            let s = signal(m, name);
            let got = s.decode(v.data);
            assert!(close(got, expected), "{}.{name}: {got} vs cantools {expected}", v.message);
            let input = v.values.iter().find(|(n, _)| *n == name).map(|p| p.1);
            if let Some(input) = input {
                assert!(close(s.quantize(input), expected), "quantize {}.{name}", v.message);
            }
        }
    }
}

#[test]
fn out_of_range_values_saturate_like_cantools_of_the_limit() {
    let (codec, bench) = (codec_db(), bench_db());
    assert!(!vectors::SATURATE.is_empty());
    for v in vectors::SATURATE {
        let m = message(&codec, &bench, v.message);
        let mut data = vec![0u8; m.len];
        for &(name, value) in v.values {
            let clamped = signal(m, name).encode(&mut data, value);
            assert_eq!(clamped, v.clamped.contains(&name), "{}.{name} = {value}", v.message);
        }
        assert_eq!(data, v.data, "{} {:?}", v.message, v.values);
    }
}

#[test]
fn raw_encode_matches_cantools() {
    let codec = codec_db();
    for v in vectors::RAW {
        let m = codec.message(v.message).expect("message");
        let mut data = vec![0u8; m.len];
        for &(name, raw) in v.raw {
            let s = signal(m, name);
            s.encode_raw(&mut data, raw_bits(raw, s.size));
        }
        assert_eq!(data, v.data, "{} {:?}", v.message, v.raw);
        for &(name, raw) in v.raw {
            let s = signal(m, name);
            assert_eq!(s.decode_raw(&data), raw_bits(raw, s.size), "{}.{name}", v.message);
        }
    }
}

#[test]
fn decode_arbitrary_payloads_like_cantools() {
    let (codec, bench) = (codec_db(), bench_db());
    for v in vectors::DECODE {
        let m = message(&codec, &bench, v.message);
        let frame = Frame::new(m.id, v.data).expect("valid frame");
        let mut values = vec![f64::NAN; m.signals.len()];
        m.decode(&frame, &mut values);
        for (&(name, expected), got) in v.values.iter().zip(&values) {
            assert!(close(*got, expected), "{}.{name}: {got} vs cantools {expected}", v.message);
        }
        for &(name, raw) in v.raw {
            let s = signal(m, name);
            assert_eq!(s.decode_raw(v.data), raw_bits(raw, s.size), "{}.{name}", v.message);
        }
    }
}

#[test]
fn codec_test_dbc_layout_and_ids() {
    let db = codec_db();
    let ext = db.message("EXT_MIX").expect("EXT_MIX");
    assert_eq!(ext.id, CanId::Extended(0x18FF_1234));
    assert_eq!(ext.cycle_time_ms, Some(100));
    assert_eq!(db.index_of_id(CanId::Extended(0x18FF_1234)), db.message_index("EXT_MIX"));
    assert_eq!(db.index_of_id(CanId::Standard(0x1234)), None);
    let fd = db.message("BIG_FD").expect("BIG_FD");
    assert_eq!(fd.len, 64);
    assert!(fd.new_frame().is_fd());
    assert_eq!(db.message("INTEL_MIX").map(|m| m.cycle_time_ms), Some(Some(10)));
    // The BA_DEF_DEF_ default is 0: not cyclic.
    assert_eq!(db.message("MOTO_MIX").map(|m| m.cycle_time_ms), Some(None));
    assert!(db.messages.iter().all(|m| m.e2e.is_none()));
}

#[test]
fn shipped_dbc_matches_cantools() {
    let db = bench_db();
    assert_eq!(db.messages.len(), vectors::BENCH_MESSAGES.len());
    for (m, c) in db.messages.iter().zip(vectors::BENCH_MESSAGES) {
        assert_eq!(m.name, c.name);
        let id = if c.extended { CanId::Extended(c.id) } else { CanId::Standard(c.id as u16) };
        assert_eq!(m.id, id, "{}", c.name);
        assert_eq!(m.len, c.len, "{}", c.name);
        assert_eq!(m.cycle_time_ms, c.cycle_time_ms, "{}", c.name);
        assert_eq!(m.transmitter.as_deref(), Some(c.sender), "{}", c.name);
        assert_eq!(m.signals.len(), c.signals.len(), "{}", c.name);
        for (s, &(name, start, size, big_endian, signed, factor, offset, min, max)) in m.signals.iter().zip(c.signals) {
            assert_eq!(s.name, name);
            assert_eq!((s.start_bit, s.size, s.signed), (start, size, signed), "{name}");
            assert_eq!(s.byte_order == can_protocol::ByteOrder::Motorola, big_endian, "{name}");
            assert_eq!((s.factor, s.offset, s.min, s.max), (factor, offset, min, max), "{name}");
        }
        // E2E: exactly the messages with a Counter/CRC pair, data ID = CAN ID.
        let has_pair = m.signal("Counter").is_some() && m.signal("CRC").is_some();
        assert_eq!(m.e2e.is_some(), has_pair, "{}", c.name);
        if let Some(e2e) = m.e2e {
            assert_eq!(m.signals[e2e.counter_signal].name, "Counter");
            assert_eq!(m.signals[e2e.crc_signal].name, "CRC");
            assert_eq!(u32::from(e2e.data_id), c.id & 0xFFFF);
            let counter_bits = m.signals[e2e.counter_signal].size;
            assert_eq!(u32::from(e2e.counter_modulus), 1 << counter_bits);
            assert_eq!(e2e.crc_byte, usize::from(m.signals[e2e.crc_signal].start_bit / 8));
        }
    }
}

#[test]
fn shipped_dbc_contract() {
    // What the interface contract (issue 2) promises the test writers.
    let db = bench_db();
    let expect = [
        ("SYNC", 0x080, 1, false),
        ("TVC_CMD", 0x100, 8, true),
        ("TVC_STATE", 0x180, 8, true),
        ("EMA1_STATUS", 0x201, 8, true),
        ("EMA2_STATUS", 0x202, 8, true),
        ("TVC_LOOP", 0x1F0, 8, true),
        ("FAULT_CMD", 0x1E0, 2, false),
        // Vehicle telemetry ([vehicle] configurations): only the IMU frames are protected.
        ("VEH_IMU_RATE", 0x220, 8, true),
        ("VEH_IMU_ACCEL", 0x221, 8, true),
        ("VEH_ATTITUDE", 0x222, 8, false),
        ("VEH_NAV_POS", 0x223, 8, false),
        ("VEH_NAV_VEL", 0x224, 8, false),
        ("VEH_ENGINE", 0x225, 8, false),
        ("VEH_SLOSH", 0x226, 8, false),
        // The IMU's truth, for test equipment (unprotected), and the altimeter (protected).
        ("VEH_TRUTH_RATE", 0x227, 8, false),
        ("VEH_TRUTH_ACCEL", 0x228, 8, false),
        ("VEH_ALTIMETER", 0x229, 8, true),
        // The landing (issue 14): the flight computer's vehicle command (protected like
        // TVC_CMD) and the landing telemetry (unprotected, like the navigation frames).
        ("TVC_VEHICLE_CMD", 0x101, 8, true),
        ("VEH_LEG1", 0x230, 8, false),
        ("VEH_LEG2", 0x231, 8, false),
        ("VEH_LEG3", 0x232, 8, false),
        ("VEH_LEG4", 0x233, 8, false),
        ("VEH_LANDING", 0x234, 8, false),
        // The ema_controller cut point: the board's demand, the board's measurements.
        ("EMA1_DEMAND", 0x110, 8, true),
        ("EMA2_DEMAND", 0x111, 8, true),
        ("EMA1_VOLTAGE", 0x112, 8, true),
        ("EMA2_VOLTAGE", 0x113, 8, true),
        ("EMA1_FEEDBACK", 0x210, 8, true),
        ("EMA2_FEEDBACK", 0x211, 8, true),
        ("EMA1_PHASES", 0x212, 8, true),
        ("EMA2_PHASES", 0x213, 8, true),
    ];
    assert_eq!(db.messages.len(), expect.len(), "a message the contract does not list");
    for (name, id, len, e2e) in expect {
        let m = db.message(name).unwrap_or_else(|| panic!("{name}"));
        assert_eq!(m.id, CanId::Standard(id), "{name}");
        assert_eq!(m.len, len, "{name}");
        assert_eq!(m.e2e.is_some(), e2e, "{name}");
        if let Some(e2e) = m.e2e {
            assert_eq!(e2e.counter_modulus, 16, "{name}: 4-bit counter");
            assert_eq!(e2e.crc_byte, 7, "{name}: CRC in byte 7");
            assert_eq!(e2e.data_id, id, "{name}");
        }
    }
    let from_file = Database::from_file(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc/tvc_bench.dbc"))
        .expect("file loads");
    assert_eq!(from_file, db);
}

/// IEEE float signals (`SIG_VALTYPE_` 1 and 2), Intel and Motorola, with and without scaling:
/// the bytes cantools writes and the values it reads back, exactly (the single rounds).
#[test]
fn float_signals_match_cantools() {
    let db = Database::from_dbc_str(include_str!("data/float_test.dbc")).expect("float_test.dbc loads");
    assert_eq!(vectors::FLOAT.len(), 5);
    for v in vectors::FLOAT {
        let m = db.message(v.message).unwrap();
        let mut data = vec![0u8; m.len];
        for &(name, value) in v.values {
            assert!(!signal(m, name).encode(&mut data, value), "{}.{name} = {value} is in range", v.message);
        }
        assert_eq!(data, v.data, "{} {:?}", v.message, v.values);
        for &(name, want) in v.decoded {
            let got = signal(m, name).decode(v.data);
            assert_eq!(got, want, "{}.{name}", v.message);
            assert_eq!(signal(m, name).quantize(v.values.iter().find(|p| p.0 == name).unwrap().1), want);
        }
    }
    // A double's DBC range clamps; a value beyond a single's range clamps to its largest.
    let m = db.message("DOUBLE_MOTO").unwrap();
    let mut data = vec![0u8; 8];
    assert!(signal(m, "MotoDouble").encode(&mut data, 5000.0));
    assert_eq!(signal(m, "MotoDouble").decode(&data), 1000.0);
    let m = db.message("FLOATS").unwrap();
    let mut data = vec![0u8; 16];
    assert!(signal(m, "Single").encode(&mut data, 1e300));
    assert_eq!(signal(m, "Single").decode(&data), f64::from(f32::MAX));
    assert!(signal(m, "Single").encode(&mut data, f64::NAN), "NaN is written as 0 and counted");
    assert_eq!(signal(m, "Single").decode(&data), 0.0);
}
