//! Loading a DBC file (with `can-dbc`) into message and signal definitions, and
//! encoding/decoding signals: Intel (little-endian) and Motorola (big-endian) byte
//! order with DBC start-bit conventions, signed and unsigned, factor/offset,
//! clamping to [min|max], standard and extended identifiers, payloads up to 64 bytes.

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::{bits, CanId, E2eDef, Frame};

mod load;

/// Bit order of a signal, as the DBC's `@1` (Intel) / `@0` (Motorola) says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ByteOrder {
    /// Little-endian; the start bit is the least significant bit.
    Intel,
    /// Big-endian; the start bit is the most significant bit (DBC "sawtooth" numbering).
    Motorola,
}

/// How a signal's raw bits hold its value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ValueType {
    /// A (signed or unsigned) integer.
    #[default]
    Integer,
    /// An IEEE 754 single (`SIG_VALTYPE_ … : 1`, 32 bits).
    Float32,
    /// An IEEE 754 double (`SIG_VALTYPE_ … : 2`, 64 bits).
    Float64,
}

/// One signal of a message.
#[derive(Clone, Debug, PartialEq)]
pub struct SignalDef {
    /// Signal name.
    pub name: String,
    /// DBC start bit.
    pub start_bit: u16,
    /// Length in bits (1..=64).
    pub size: u8,
    /// Byte order.
    pub byte_order: ByteOrder,
    /// Two's-complement signed raw value (integer signals).
    pub signed: bool,
    /// How the raw bits hold the value: an integer, or an IEEE 754 float (`SIG_VALTYPE_`).
    pub value_type: ValueType,
    /// physical = raw * factor + offset.
    pub factor: f64,
    /// physical = raw * factor + offset.
    pub offset: f64,
    /// Lower limit of the physical value (the DBC's min; when min == max == 0 the raw range applies).
    pub min: f64,
    /// Upper limit of the physical value.
    pub max: f64,
    /// Unit string from the DBC.
    pub unit: String,
}

impl SignalDef {
    /// The raw bits of the signal in `data` (zero-extended).
    pub fn decode_raw(&self, data: &[u8]) -> u64 {
        bits::extract(data, self.byte_order, self.start_bit, self.size)
    }
    /// The physical value in `data`: raw (sign-extended when signed) * factor + offset.
    pub fn decode(&self, data: &[u8]) -> f64 {
        self.raw_to_physical(self.decode_raw(data))
    }
    /// Write raw bits (only the low `size` bits are used) into `data`, leaving other bits untouched.
    pub fn encode_raw(&self, data: &mut [u8], raw: u64) {
        bits::insert(data, self.byte_order, self.start_bit, self.size, raw);
    }
    /// Write a physical value: clamped to [min, max] (when the DBC gives a range) and to what
    /// the raw bits can hold, then rounded to the nearest raw step. Returns true when clamped.
    /// A NaN is written as the offset's raw value (0) and counts as clamped.
    pub fn encode(&self, data: &mut [u8], value: f64) -> bool {
        let (raw, clamped) = self.physical_to_raw(value);
        self.encode_raw(data, raw);
        clamped
    }
    /// The physical value a frame carries after `encode(value)`, i.e. what `decode` returns.
    pub fn quantize(&self, value: f64) -> f64 {
        self.raw_to_physical(self.physical_to_raw(value).0)
    }

    /// Mask of the signal's `size` low bits.
    fn raw_mask(&self) -> u64 {
        match self.size {
            0 => 0,
            s if s >= 64 => u64::MAX,
            s => (1u64 << s) - 1,
        }
    }

    /// Smallest and largest raw value the bits can hold. i128 holds both exactly
    /// for every size up to 64 bits (f64 cannot: 2^55 - 1 rounds to 2^55).
    fn raw_limits(&self) -> (i128, i128) {
        let size = u32::from(self.size.clamp(1, 64));
        if self.signed {
            (-(1i128 << (size - 1)), (1i128 << (size - 1)) - 1)
        } else {
            (0, (1i128 << size) - 1)
        }
    }

    /// Raw bits (already masked to `size`) for a physical value, and whether it was clamped.
    ///
    /// The raw-range clamp is applied to the *rounded* raw value, so that float noise
    /// at an exact limit (e.g. 32.767 / 0.001 = 32767.000000000004) neither counts as
    /// clamping nor changes the result.
    fn physical_to_raw(&self, value: f64) -> (u64, bool) {
        if value.is_nan() {
            return (0, true);
        }
        if self.value_type != ValueType::Integer {
            return self.float_raw(value);
        }
        let mut clamped = false;
        let mut v = value;
        if self.min < self.max {
            if v < self.min {
                v = self.min;
                clamped = true;
            } else if v > self.max {
                v = self.max;
                clamped = true;
            }
        }
        let raw = ((v - self.offset) / self.factor).round();
        if raw.is_nan() {
            // Only reachable with a hand-built definition (factor 0 or non-finite);
            // the loader rejects those.
            return (0, true);
        }
        // The cast saturates (infinities included) far outside any 64-bit range, so
        // the integer clamp below sees every overflow.
        let raw = raw as i128;
        let (lo, hi) = self.raw_limits();
        let limited = raw.clamp(lo, hi);
        clamped |= limited != raw;
        // Truncation to the low 64 bits is the two's-complement encoding.
        (limited as u64 & self.raw_mask(), clamped)
    }

    /// An IEEE float signal's bits for a physical value (not NaN), clamped to [min, max]
    /// when the DBC gives a range and to the float's finite range.
    fn float_raw(&self, value: f64) -> (u64, bool) {
        let mut v = value;
        let mut clamped = false;
        if self.min < self.max && !(self.min..=self.max).contains(&v) {
            v = v.clamp(self.min, self.max);
            clamped = true;
        }
        let stored = (v - self.offset) / self.factor;
        match self.value_type {
            ValueType::Float32 => {
                let single = stored.clamp(f64::from(f32::MIN), f64::from(f32::MAX));
                (u64::from((single as f32).to_bits()), clamped || single != stored)
            }
            _ => {
                let double = stored.clamp(f64::MIN, f64::MAX);
                (double.to_bits(), clamped || double != stored)
            }
        }
    }

    /// The physical value of raw bits: sign-extended when signed, then scaled.
    fn raw_to_physical(&self, raw: u64) -> f64 {
        match self.value_type {
            ValueType::Integer => {}
            // A 32-bit signal: the cast keeps its bits.
            ValueType::Float32 => return f64::from(f32::from_bits(raw as u32)) * self.factor + self.offset,
            ValueType::Float64 => return f64::from_bits(raw) * self.factor + self.offset,
        }
        let raw = raw & self.raw_mask();
        let raw = if self.signed && self.size > 0 && self.size < 64 {
            let sign = 1u64 << (self.size - 1);
            // Two's-complement sign extension: (raw ^ sign) - sign, in wrapping arithmetic.
            ((raw ^ sign).wrapping_sub(sign) as i64) as f64
        } else if self.signed {
            (raw as i64) as f64
        } else {
            raw as f64
        };
        raw * self.factor + self.offset
    }
}

/// One message of a DBC.
#[derive(Clone, Debug, PartialEq)]
pub struct MessageDef {
    /// Message name.
    pub name: String,
    /// Identifier.
    pub id: CanId,
    /// Payload length in bytes (DLC as a byte count).
    pub len: usize,
    /// Sent as a CAN FD frame (the DBC's `VFrameFormat` says so, or more than 8 bytes).
    pub fd: bool,
    /// CAN FD with bit-rate switching (the DBC's `CANFD_BRS`, on by default).
    pub brs: bool,
    /// Transmitting node, when the DBC names one.
    pub transmitter: Option<String>,
    /// `GenMsgCycleTime` attribute, when present and non-zero.
    pub cycle_time_ms: Option<u32>,
    /// Signals in DBC order.
    pub signals: Vec<SignalDef>,
    /// E2E protection, when the message has `Counter` and `CRC` signals.
    pub e2e: Option<E2eDef>,
}

impl MessageDef {
    /// Index of a signal by name.
    pub fn signal_index(&self, name: &str) -> Option<usize> {
        self.signals.iter().position(|s| s.name == name)
    }
    /// A signal by name.
    pub fn signal(&self, name: &str) -> Option<&SignalDef> {
        self.signals.iter().find(|s| s.name == name)
    }
    /// An all-zero frame with this message's identifier, length and frame format.
    ///
    /// # Panics
    /// Only for a hand-built definition whose `id` or `len` no frame can have; the
    /// DBC loader rejects such messages.
    pub fn new_frame(&self) -> Frame {
        match Frame::zeroed(self.id, self.len) {
            Ok(frame) => frame.with_fd(self.fd, self.brs),
            Err(e) => panic!("message {}: {e}", self.name),
        }
    }
    /// Encode `values` (one per signal, in signal order) into `frame`, skipping the E2E
    /// counter and CRC signals. Returns how many values were clamped.
    /// Panics never: extra values are ignored, missing ones leave their bits untouched.
    pub fn encode(&self, values: &[f64], frame: &mut Frame) -> usize {
        let data = frame.data_mut();
        let mut clamped = 0;
        for (index, (signal, &value)) in self.signals.iter().zip(values).enumerate() {
            if !self.is_e2e_signal(index) && signal.encode(data, value) {
                clamped += 1;
            }
        }
        clamped
    }
    /// Decode every signal of `frame` into `values` (one per signal, in signal order;
    /// a shorter slice gets the first signals only).
    pub fn decode(&self, frame: &Frame, values: &mut [f64]) {
        let data = frame.data();
        for (signal, value) in self.signals.iter().zip(values) {
            *value = signal.decode(data);
        }
    }

    /// True for the E2E counter and CRC signals, which [`E2eSender::seal`](crate::E2eSender::seal) owns.
    fn is_e2e_signal(&self, index: usize) -> bool {
        self.e2e.is_some_and(|e2e| index == e2e.counter_signal || index == e2e.crc_signal)
    }
}

/// Why a DBC could not be loaded.
#[derive(Debug, Error)]
pub enum DbcLoadError {
    /// The file could not be read.
    #[error("cannot read DBC file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The text is not a valid DBC.
    #[error("DBC syntax error: {0}")]
    Syntax(String),
    /// A message or signal is inconsistent (signal beyond the payload, bad size, duplicate ID...).
    #[error("DBC message {message}: {reason}")]
    Invalid {
        /// Message name.
        message: String,
        /// What is wrong.
        reason: String,
    },
}

/// All messages of one DBC.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Database {
    /// Messages in DBC order.
    pub messages: Vec<MessageDef>,
    /// Messages of the DBC the codec cannot use (multiplexed), left out of `messages`.
    pub skipped: Vec<SkippedMessage>,
}

/// A well-formed DBC message that uses a feature the codec does not have.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SkippedMessage {
    /// Message name.
    pub name: String,
    /// Identifier.
    pub id: CanId,
    /// Why it was left out.
    pub reason: String,
}

impl Database {
    /// Parse DBC text.
    pub fn from_dbc_str(text: &str) -> Result<Database, DbcLoadError> {
        load::database_from_str(text)
    }
    /// Read and parse a DBC file.
    pub fn from_file(path: &Path) -> Result<Database, DbcLoadError> {
        let bytes = std::fs::read(path).map_err(|source| DbcLoadError::Io { path: path.to_path_buf(), source })?;
        Self::from_dbc_str(&load::decode_text(&bytes)?)
    }
    /// Index of a message by name.
    pub fn message_index(&self, name: &str) -> Option<usize> {
        self.messages.iter().position(|m| m.name == name)
    }
    /// A message by name.
    pub fn message(&self, name: &str) -> Option<&MessageDef> {
        self.messages.iter().find(|m| m.name == name)
    }
    /// Index of the message with this identifier (no allocation; usable per frame).
    pub fn index_of_id(&self, id: CanId) -> Option<usize> {
        self.messages.iter().position(|m| m.id == id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{E2eSender, TVC_BENCH_DBC};

    fn signal(start_bit: u16, size: u8, byte_order: ByteOrder, signed: bool) -> SignalDef {
        SignalDef {
            name: "S".into(),
            start_bit,
            size,
            byte_order,
            signed,
            value_type: ValueType::Integer,
            factor: 1.0,
            offset: 0.0,
            min: 0.0,
            max: 0.0,
            unit: String::new(),
        }
    }

    fn scaled(mut s: SignalDef, factor: f64, offset: f64, min: f64, max: f64) -> SignalDef {
        s.factor = factor;
        s.offset = offset;
        s.min = min;
        s.max = max;
        s
    }

    fn bench() -> Database {
        Database::from_dbc_str(TVC_BENCH_DBC).expect("shipped DBC loads")
    }

    #[test]
    fn physical_range_clamps() {
        // PitchCmd-like: 16-bit signed, 0.001 deg, limited to [-8, 8].
        let s = scaled(signal(0, 16, ByteOrder::Intel, true), 0.001, 0.0, -8.0, 8.0);
        let mut d = [0u8; 8];
        assert!(!s.encode(&mut d, 7.9996));
        assert_eq!(s.decode(&d), 8.0);
        assert!(s.encode(&mut d, 9.0));
        assert_eq!(s.decode(&d), 8.0);
        assert!(s.encode(&mut d, -1e9));
        assert_eq!(s.decode(&d), -8.0);
        assert!(!s.encode(&mut d, -8.0));
        assert!(s.encode(&mut d, f64::INFINITY));
        assert_eq!(s.decode(&d), 8.0);
    }

    #[test]
    fn raw_range_clamps_when_min_equals_max() {
        for (min, max) in [(0.0, 0.0), (5.0, 5.0), (10.0, -10.0)] {
            let s = scaled(signal(0, 8, ByteOrder::Intel, true), 0.5, 0.0, min, max);
            let mut d = [0u8; 1];
            assert!(!s.encode(&mut d, 63.5), "min {min} max {max}");
            assert!(s.encode(&mut d, 64.0));
            assert_eq!(s.decode(&d), 63.5);
            assert!(s.encode(&mut d, -1000.0));
            assert_eq!(s.decode(&d), -64.0);
            assert!(s.encode(&mut d, f64::NEG_INFINITY));
            assert_eq!(s.decode(&d), -64.0);
        }
    }

    #[test]
    fn float_noise_at_a_limit_is_not_clamping() {
        // 32.767 / 0.001 = 32767.000000000004 in f64, which is still the raw maximum.
        let db = bench();
        let pitch = db.message("TVC_STATE").and_then(|m| m.signal("Pitch")).expect("Pitch");
        let mut d = [0u8; 8];
        assert!(!pitch.encode(&mut d, 32.767));
        assert_eq!(pitch.decode_raw(&d), 0x7FFF);
        assert!(!pitch.encode(&mut d, -32.768));
        assert_eq!(pitch.decode_raw(&d), 0x8000);
    }

    #[test]
    fn rounds_to_nearest_step() {
        let s = scaled(signal(0, 12, ByteOrder::Intel, false), 0.5, -100.0, 0.0, 0.0);
        let mut d = [0u8; 2];
        for (value, expected) in [(-99.74, -99.5), (-99.76, -100.0), (10.3, 10.5), (10.2, 10.0)] {
            assert!(!s.encode(&mut d, value));
            assert_eq!(s.decode(&d), expected, "{value}");
            assert_eq!(s.quantize(value), expected, "{value}");
        }
    }

    #[test]
    fn nan_writes_raw_zero_and_counts_as_clamped() {
        let s = scaled(signal(4, 8, ByteOrder::Motorola, true), 2.0, 7.0, -10.0, 10.0);
        let mut d = [0xFFu8; 2];
        assert!(s.encode(&mut d, f64::NAN));
        assert_eq!(s.decode_raw(&d), 0);
        assert_eq!(s.decode(&d), 7.0);
        assert_eq!(s.quantize(f64::NAN), 7.0);
    }

    #[test]
    fn negative_factor() {
        // physical = 10 - 0.25 * raw, raw 8-bit signed: physical in [-21.75, 42].
        let s = scaled(signal(0, 8, ByteOrder::Intel, true), -0.25, 10.0, 0.0, 0.0);
        let mut d = [0u8; 1];
        assert!(!s.encode(&mut d, 9.0));
        assert_eq!(s.decode_raw(&d), 4);
        assert_eq!(s.decode(&d), 9.0);
        assert!(!s.encode(&mut d, 42.0));
        assert_eq!(s.decode_raw(&d), 0x80);
        assert!(s.encode(&mut d, 50.0));
        assert_eq!(s.decode(&d), 42.0);
        assert!(s.encode(&mut d, -30.0));
        assert_eq!(s.decode(&d), -21.75);
        // With a physical range too.
        let s = scaled(s, -0.25, 10.0, 0.0, 20.0);
        assert!(s.encode(&mut d, 30.0));
        assert_eq!(s.decode(&d), 20.0);
    }

    #[test]
    fn sixty_four_bit_extremes_saturate() {
        let u = signal(0, 64, ByteOrder::Intel, false);
        let mut d = [0u8; 8];
        assert!(u.encode(&mut d, 1e30));
        assert_eq!(u.decode_raw(&d), u64::MAX);
        assert!(u.encode(&mut d, -1.0));
        assert_eq!(u.decode_raw(&d), 0);
        let s = signal(7, 64, ByteOrder::Motorola, true);
        assert!(s.encode(&mut d, -1e30));
        assert_eq!(s.decode_raw(&d), 1 << 63);
        assert_eq!(s.decode(&d), -(2f64.powi(63)));
        assert!(!s.encode(&mut d, -1.0));
        assert_eq!(d, [0xFF; 8]);
        assert_eq!(s.decode(&d), -1.0);
        // 2^63 is one past i64::MAX: clamped to it.
        assert!(s.encode(&mut d, 2f64.powi(63)));
        assert_eq!(s.decode_raw(&d), i64::MAX as u64);
    }

    #[test]
    fn wide_signals_clamp_to_all_ones_not_to_zero() {
        // Regression (found by proptest): 2^55 - 1 is not an f64, so clamping in
        // floating point rounded up to 2^55, which masked to 0.
        for size in 53..=64 {
            let u = signal(0, size, ByteOrder::Intel, false);
            let mut d = [0u8; 8];
            assert!(u.encode(&mut d, f64::INFINITY), "size {size}");
            assert_eq!(u.decode_raw(&d), u.raw_mask(), "size {size}");
            let s = signal(0, size, ByteOrder::Intel, true);
            assert!(s.encode(&mut d, 1e300), "size {size}");
            assert_eq!(s.decode_raw(&d), u.raw_mask() >> 1, "size {size}");
        }
    }

    #[test]
    fn signed_decoding_sign_extends() {
        let s = signal(1, 3, ByteOrder::Intel, true);
        assert_eq!(s.decode(&[0b0000_1000]), -4.0);
        assert_eq!(s.decode(&[0b0000_0110]), 3.0);
        assert_eq!(s.decode(&[0b1111_0001]), 0.0);
        let one_bit = signal(0, 1, ByteOrder::Intel, true);
        assert_eq!(one_bit.decode(&[1]), -1.0);
    }

    #[test]
    fn raw_encoding_keeps_other_bits() {
        let s = signal(12, 8, ByteOrder::Intel, false);
        let mut d = [0xFFu8; 3];
        s.encode_raw(&mut d, 0x1_00); // only the low 8 bits count
        assert_eq!(d, [0xFF, 0x0F, 0xF0]);
        assert_eq!(s.decode_raw(&d), 0);
    }

    #[test]
    fn message_encode_skips_e2e_signals_and_counts_clamps() {
        let db = bench();
        let cmd = db.message("TVC_CMD").expect("TVC_CMD");
        let mut frame = cmd.new_frame();
        assert_eq!(frame.id(), CanId::Standard(0x100));
        assert_eq!(frame.len(), 8);
        // Counter and CRC values are ignored; one of the two angles is clamped.
        assert_eq!(cmd.encode(&[1.234, -9.0, 7.0, 99.0], &mut frame), 1);
        assert_eq!(frame.data(), &[0xD2, 0x04, 0xC0, 0xE0, 0, 0, 0, 0]);
        // Missing values leave bits alone; extra values are ignored.
        assert_eq!(cmd.encode(&[0.0], &mut frame), 0);
        assert_eq!(frame.data(), &[0, 0, 0xC0, 0xE0, 0, 0, 0, 0]);
        assert_eq!(cmd.encode(&[0.0, 0.0, 0.0, 0.0, 5.0, 6.0], &mut frame), 0);
        assert_eq!(frame.data(), &[0; 8]);
    }

    #[test]
    fn message_decode_fills_what_fits() {
        let db = bench();
        let state = db.message("TVC_STATE").expect("TVC_STATE");
        let mut frame = state.new_frame();
        state.encode(&[-1.5, 2.25, 1234.0], &mut frame);
        E2eSender::default().seal(state, &mut frame);
        // Pitch, Yaw, SimCycle, Counter, Watchdog, CRC.
        let mut all = [f64::NAN; 6];
        state.decode(&frame, &mut all);
        assert_eq!(all[..5], [-1.5, 2.25, 1234.0, 0.0, 0.0]);
        assert_eq!(all[5], f64::from(frame.data()[7]));
        let mut two = [0.0; 2];
        state.decode(&frame, &mut two);
        assert_eq!(two, [-1.5, 2.25]);
        let mut more = [7.0; 8];
        state.decode(&frame, &mut more);
        assert_eq!(more[6..], [7.0; 2]);
    }

    #[test]
    fn lookups() {
        let db = bench();
        // SYNC, TVC_CMD, TVC_VEHICLE_CMD, TVC_STATE, in file order.
        assert_eq!(db.message_index("TVC_STATE"), Some(3));
        assert_eq!(db.index_of_id(CanId::Standard(0x180)), Some(3));
        assert_eq!(db.index_of_id(CanId::Extended(0x180)), None);
        assert!(db.message("NOPE").is_none());
        let m = &db.messages[3];
        assert_eq!(m.signal_index("SimCycle"), Some(2));
        assert_eq!(m.signal("SimCycle").map(|s| s.unit.as_str()), Some(""));
        assert_eq!(m.signal("Pitch").map(|s| s.unit.as_str()), Some("deg"));
    }

    #[test]
    #[should_panic(expected = "message BAD")]
    fn new_frame_panics_only_for_impossible_hand_built_messages() {
        let m = MessageDef {
            name: "BAD".into(),
            id: CanId::Standard(0x100),
            len: 9,
            fd: false,
            brs: false,
            transmitter: None,
            cycle_time_ms: None,
            signals: vec![],
            e2e: None,
        };
        let _ = m.new_frame();
    }
}
