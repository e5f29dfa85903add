//! Property tests of the signal codec on random layouts.

use can_protocol::{ByteOrder, SignalDef};
use proptest::prelude::*;

/// Payload lengths a frame can have.
const LENGTHS: [usize; 15] = [1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// DBC bit index of each raw bit, LSB first, by walking the DBC numbering one bit
/// at a time (written independently of the crate's byte-wise code).
fn positions(order: ByteOrder, start: u16, size: u8) -> Vec<usize> {
    let start = usize::from(start);
    let mut out: Vec<usize> = match order {
        ByteOrder::Intel => (0..usize::from(size)).map(|k| start + k).collect(),
        ByteOrder::Motorola => {
            let mut p = start;
            let mut msb_first = Vec::new();
            for _ in 0..size {
                msb_first.push(p);
                p = if p % 8 == 0 { p + 15 } else { p - 1 };
            }
            msb_first
        }
    };
    if order == ByteOrder::Motorola {
        out.reverse();
    }
    out
}

/// A random signal that fits in a random payload length.
fn layout() -> impl Strategy<Value = (SignalDef, usize)> {
    (
        prop_oneof![Just(ByteOrder::Intel), Just(ByteOrder::Motorola)],
        1u8..=64,
        prop::sample::select(LENGTHS.to_vec()),
        any::<prop::sample::Index>(),
        any::<bool>(),
        prop_oneof![
            Just(1.0),
            Just(0.001),
            Just(0.25),
            Just(-0.5),
            Just(50.0),
            Just(1e-6),
            (-1000.0f64..1000.0).prop_filter("non-zero", |f| f.abs() > 1e-3),
        ],
        prop_oneof![Just(0.0), -1e4f64..1e4],
    )
        .prop_filter_map("signal must fit", |(order, size, len, index, signed, factor, offset)| {
            // Candidate start bits whose whole walk stays inside the payload.
            let starts: Vec<u16> =
                (0..(8 * len) as u16).filter(|&s| positions(order, s, size).iter().all(|&b| b < 8 * len)).collect();
            if starts.is_empty() {
                return None;
            }
            let start_bit = starts[index.index(starts.len())];
            let signal = SignalDef {
                name: "S".into(),
                start_bit,
                size,
                byte_order: order,
                signed,
                value_type: can_protocol::ValueType::Integer,
                factor,
                offset,
                min: 0.0,
                max: 0.0,
                unit: String::new(),
            };
            Some((signal, len))
        })
}

/// The raw integer range of a signal, as i128.
fn raw_range(s: &SignalDef) -> (i128, i128) {
    let size = u32::from(s.size);
    if s.signed {
        (-(1i128 << (size - 1)), (1i128 << (size - 1)) - 1)
    } else {
        (0, (1i128 << size) - 1)
    }
}

fn bit(data: &[u8], p: usize) -> u8 {
    (data[p / 8] >> (p % 8)) & 1
}

/// `default` cases, or `PROPTEST_CASES` when set (for longer runs); an explicit
/// `cases` in the config would otherwise override the variable.
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

proptest! {
    // No failure persistence: proptest cannot locate a source root for an
    // integration test; found regressions are kept as unit tests instead.
    #![proptest_config(ProptestConfig {
        cases: cases(2000),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Raw bits land exactly where the DBC walk says, and nothing else changes.
    #[test]
    fn raw_round_trip_and_placement(
        (s, len) in layout(),
        raw in any::<u64>(),
        background in prop::collection::vec(any::<u8>(), 64),
    ) {
        let mut data = background[..len].to_vec();
        s.encode_raw(&mut data, raw);
        let mask = if s.size == 64 { u64::MAX } else { (1u64 << s.size) - 1 };
        prop_assert_eq!(s.decode_raw(&data), raw & mask);
        let mine = positions(s.byte_order, s.start_bit, s.size);
        for (k, &p) in mine.iter().enumerate() {
            prop_assert_eq!(u64::from(bit(&data, p)), (raw >> k) & 1, "raw bit {}", k);
        }
        for p in (0..8 * len).filter(|p| !mine.contains(p)) {
            prop_assert_eq!(bit(&data, p), bit(&background, p), "foreign bit {} changed", p);
        }
    }

    /// Physical values within range come back as `quantize` says, within half a step.
    #[test]
    fn physical_round_trip(
        (s, len) in layout(),
        fraction in 0.0f64..1.0,
        noise in -0.49f64..0.49,
        background in prop::collection::vec(any::<u8>(), 64),
    ) {
        let (lo, hi) = raw_range(&s);
        // A raw value in range (as f64; exact below 2^53) plus sub-step noise.
        let raw = (lo as f64 + fraction * (hi - lo) as f64).round().clamp(lo as f64, hi as f64);
        let value = (raw + noise) * s.factor + s.offset;
        let mut data = background[..len].to_vec();
        let clamped = s.encode(&mut data, value);
        let decoded = s.decode(&data);
        let quantized = s.quantize(value);
        prop_assert!((decoded - quantized).abs() <= 1e-12 * quantized.abs().max(1.0),
            "decoded {} quantized {}", decoded, quantized);
        if s.size <= 52 {
            // Exact integers in f64: the value is representable, so no clamp and
            // the error is at most half a step (plus float rounding).
            prop_assert!(!clamped, "value {} raw {} clamped", value, raw);
            let step = s.factor.abs();
            prop_assert!((decoded - value).abs() <= 0.5 * step + 1e-9 * value.abs().max(1.0),
                "value {} decoded {} step {}", value, decoded, step);
        }
        // Bits outside the signal are untouched.
        let mine = positions(s.byte_order, s.start_bit, s.size);
        for p in (0..8 * len).filter(|p| !mine.contains(p)) {
            prop_assert_eq!(bit(&data, p), bit(&background, p));
        }
    }

    /// Out-of-range and non-finite values are clamped, never wrap around.
    #[test]
    fn out_of_range_clamps_to_the_ends(
        (s, len) in layout(),
        value in prop_oneof![
            Just(f64::INFINITY), Just(f64::NEG_INFINITY), Just(f64::MAX), Just(f64::MIN),
            -1e300f64..1e300,
        ],
    ) {
        let mut data = vec![0u8; len];
        let clamped = s.encode(&mut data, value);
        let raw = s.decode_raw(&data);
        let (lo, hi) = raw_range(&s);
        let signed_raw = if s.signed && s.size < 64 && raw >> (s.size - 1) & 1 == 1 {
            raw as i128 - (1i128 << s.size)
        } else if s.signed {
            i128::from(raw as i64)
        } else {
            i128::from(raw)
        };
        let ideal = (value - s.offset) / s.factor;
        if ideal > hi as f64 + 0.5 {
            prop_assert!(clamped);
            prop_assert_eq!(signed_raw, hi);
        } else if ideal < lo as f64 - 0.5 {
            prop_assert!(clamped);
            prop_assert_eq!(signed_raw, lo);
        }
        prop_assert_eq!(s.decode(&data), s.quantize(value));
    }

    /// A physical [min, max] range bounds the result (up to half a raw step of rounding).
    #[test]
    fn physical_range_bounds(
        (mut s, len) in layout(),
        a in -1e6f64..1e6,
        b in -1e6f64..1e6,
        value in -1e7f64..1e7,
    ) {
        s.min = a.min(b);
        s.max = a.max(b);
        prop_assume!(s.min < s.max);
        let mut data = vec![0u8; len];
        let clamped = s.encode(&mut data, value);
        if value < s.min || value > s.max {
            prop_assert!(clamped);
        }
        let decoded = s.decode(&data);
        let (lo, hi) = raw_range(&s);
        let (plo, phi) = {
            let x = lo as f64 * s.factor + s.offset;
            let y = hi as f64 * s.factor + s.offset;
            (x.min(y), x.max(y))
        };
        // Where [min, max] and what the bits can carry overlap, the result lies in
        // the overlap, widened by half a step of rounding.
        let (low, high) = (s.min.max(plo), s.max.min(phi));
        prop_assume!(low <= high);
        let half = 0.5 * s.factor.abs() * (1.0 + 1e-9) + 1e-9 * decoded.abs();
        prop_assert!(decoded >= low - half && decoded <= high + half,
            "decoded {} outside [{}, {}]", decoded, s.min, s.max);
    }
}
