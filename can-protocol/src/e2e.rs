//! End-to-end protection of a message in the style of AUTOSAR E2E profile 1: an alive
//! counter and an 8-bit CRC over the data ID and the payload.
//!
//! The CRC covers, in this order: the data ID bytes the [`DataIdMode`] selects (by default
//! both, low byte first; the reference protocol's data ID is the CAN identifier's low 16
//! bits), then every payload byte except the CRC's own byte, in increasing byte index. The
//! CRC's polynomial, initial value and final XOR are configurable ([`Crc8`]); the reference
//! protocol uses CRC-8 SAE J1850 (0x1D, 0xFF, 0xFF) and a counter that uses all its bits, and
//! AUTOSAR profile 1 uses the J1850 polynomial with 0x00/0x00 and a 4-bit counter 0..=14.
//! A message of a DBC loaded alone is E2E-protected when it has an unsigned signal named
//! `Counter` and an 8-bit, byte-aligned unsigned signal named `CRC` (the reference
//! protocol's convention); [`E2eLayout`] builds any other definition.
//!
//! Receiving: a frame is accepted when its CRC is right (and, in nibble mode, the data ID
//! nibble it carries is ours), its counter is a valid value, and the counter has moved
//! forward by 1..=`max_delta` (modulo the counter range) since the last frame whose CRC was
//! right. A repeated counter is rejected and leaves the state as it was; a jump beyond
//! `max_delta` is rejected but resynchronises on the new value, so that a peer that
//! restarted is accepted again from its next frame on. The first frame after start (or after
//! [`E2eReceiver::reset`]) is accepted with any counter.

use thiserror::Error;

use crate::crc::Crc8;
use crate::dbc::ByteOrder;
use crate::{Frame, MessageDef, SignalDef};

/// Which bytes of the 16-bit data ID the CRC covers (AUTOSAR E2E profile 1's `DataIDMode`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DataIdMode {
    /// Both bytes, low byte first (profile 1 variant 1A; the reference protocol).
    #[default]
    Both,
    /// The low byte for an even counter, the high byte for an odd one (variant 1B).
    Alternating,
    /// The low byte only (8-bit data IDs).
    Low,
    /// The low byte and a zero byte in the CRC; the high byte's low nibble travels in a
    /// 4-bit signal of the frame (variant 1C: 12-bit data IDs).
    Nibble,
}

/// Where a message's counter and CRC live (indices into [`MessageDef::signals`]) and how
/// the CRC is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct E2eDef {
    /// Index of the alive-counter signal.
    pub counter_signal: usize,
    /// Index of the CRC signal (8 bits, byte-aligned).
    pub crc_signal: usize,
    /// Byte index of the CRC within the payload.
    pub crc_byte: usize,
    /// The 16-bit data ID fed to the CRC first.
    pub data_id: u16,
    /// Which data ID bytes the CRC covers.
    pub data_id_mode: DataIdMode,
    /// In [`DataIdMode::Nibble`]: index of the 4-bit signal carrying the data ID's bits 8..12.
    pub data_id_nibble_signal: Option<usize>,
    /// Number of counter values: the counter runs 0..counter_modulus and wraps; a received
    /// value at or above it is invalid (profile 1: 15, so that 0xF is never sent).
    pub counter_modulus: u16,
    /// The CRC.
    pub crc: Crc8,
}

/// Why a protected frame was rejected.
#[derive(Debug, Error, Clone, Copy, PartialEq, Eq)]
pub enum E2eError {
    /// The CRC in the frame is not the CRC of its contents.
    #[error("bad CRC: frame carries {found:#04x}, contents give {expected:#04x}")]
    BadCrc {
        /// CRC computed from the frame.
        expected: u8,
        /// CRC carried by the frame.
        found: u8,
    },
    /// The data ID nibble in the frame is not ours (a frame meant for another receiver).
    #[error("data ID nibble {found:#x} where {expected:#x} is expected")]
    WrongDataId {
        /// Our data ID's bits 8..12.
        expected: u8,
        /// What the frame carries.
        found: u8,
    },
    /// A counter value the sender never sends (profile 1: 15).
    #[error("alive counter {0} is outside the counter range")]
    InvalidCounter(u16),
    /// Same counter as the previous accepted frame (a repeated or frozen sender).
    #[error("repeated alive counter {0}")]
    RepeatedCounter(u16),
    /// The counter jumped further than allowed (stale, replayed or lost frames).
    #[error("alive counter jumped by {delta} (at most {max_delta} allowed)")]
    CounterJump {
        /// Forward distance from the previous counter, modulo the counter range.
        delta: u16,
        /// The configured limit.
        max_delta: u16,
    },
}

/// Widest alive counter: its values must fit [`E2eDef::counter_modulus`] (a u16).
const MAX_COUNTER_BITS: u8 = 15;

/// How a message is protected, by signal name: what a mapping file or the reference
/// protocol's naming convention says, before it is checked against the message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct E2eLayout<'a> {
    /// Name of the alive-counter signal.
    pub counter: &'a str,
    /// Name of the CRC signal.
    pub crc: &'a str,
    /// The data ID.
    pub data_id: u16,
    /// Which data ID bytes the CRC covers.
    pub data_id_mode: DataIdMode,
    /// Name of the nibble signal ([`DataIdMode::Nibble`] only).
    pub data_id_nibble: Option<&'a str>,
    /// Counter values; None: every value the counter signal can hold.
    pub counter_modulus: Option<u16>,
    /// The CRC.
    pub crc_algorithm: Crc8,
}

impl E2eLayout<'_> {
    /// Check the layout against `message` and resolve its signals; the error says what is wrong.
    pub fn resolve(&self, message: &MessageDef) -> Result<E2eDef, String> {
        let find = |name: &str| {
            message.signal_index(name).ok_or_else(|| format!("E2E signal {name} is not a signal of the message"))
        };
        let (counter_signal, crc_signal) = (find(self.counter)?, find(self.crc)?);
        let (counter, crc) = (&message.signals[counter_signal], &message.signals[crc_signal]);
        if [counter, crc].iter().any(|s| s.value_type != crate::ValueType::Integer) {
            return Err(format!(
                "E2E signals {} and {} must be integer signals, not IEEE floats",
                self.counter, self.crc
            ));
        }
        if counter_signal == crc_signal {
            return Err(format!("E2E counter and CRC are the same signal {}", self.counter));
        }
        if counter.signed {
            return Err(format!("E2E signal {} (the counter) must be unsigned", self.counter));
        }
        if counter.size > MAX_COUNTER_BITS {
            return Err(format!(
                "E2E signal {} (the counter) has {} bits; at most {MAX_COUNTER_BITS} are supported",
                self.counter, counter.size
            ));
        }
        let counter_values = 1u16 << counter.size;
        let counter_modulus = self.counter_modulus.unwrap_or(counter_values);
        if !(2..=counter_values).contains(&counter_modulus) {
            return Err(format!(
                "E2E counter range of {counter_modulus} values does not fit signal {} ({} bits: 2..={counter_values})",
                self.counter, counter.size
            ));
        }
        if crc.signed || crc.size != 8 {
            return Err(format!("E2E signal {} (the CRC) must be an unsigned 8-bit signal", self.crc));
        }
        let aligned_bit = match crc.byte_order {
            ByteOrder::Intel => 0,    // start bit = LSB = bit 0 of its byte
            ByteOrder::Motorola => 7, // start bit = MSB = bit 7 of its byte
        };
        if crc.start_bit % 8 != aligned_bit {
            return Err(format!(
                "E2E signal {} (the CRC, start bit {}) must fill exactly one byte",
                self.crc, crc.start_bit
            ));
        }
        let data_id_nibble_signal = match (self.data_id_mode, self.data_id_nibble) {
            (DataIdMode::Nibble, Some(name)) => {
                let index = find(name)?;
                let s = &message.signals[index];
                if s.signed || s.size != 4 || index == counter_signal || index == crc_signal {
                    return Err(format!("E2E data ID nibble {name} must be its own unsigned 4-bit signal"));
                }
                if self.data_id >> 12 != 0 {
                    return Err(format!(
                        "data ID {:#06x} does not fit nibble mode (12 bits: the low byte and one nibble)",
                        self.data_id
                    ));
                }
                Some(index)
            }
            (DataIdMode::Nibble, None) => return Err("nibble mode needs the data ID nibble's signal".into()),
            (_, Some(name)) => return Err(format!("a data ID nibble signal ({name}) needs data ID mode \"nibble\"")),
            (_, None) => None,
        };
        Ok(E2eDef {
            counter_signal,
            crc_signal,
            crc_byte: usize::from(crc.start_bit / 8),
            data_id: self.data_id,
            data_id_mode: self.data_id_mode,
            data_id_nibble_signal,
            counter_modulus,
            crc: self.crc_algorithm,
        })
    }
}

impl E2eDef {
    /// The CRC of the frame's contents for a frame carrying `counter` (the alternating data
    /// ID mode depends on it).
    pub fn compute_crc(&self, frame: &Frame, counter: u16) -> u8 {
        let data = frame.data();
        let [low, high] = self.data_id.to_le_bytes();
        let mut crc = self.crc.start();
        match self.data_id_mode {
            DataIdMode::Both => crc.update(&[low, high]),
            DataIdMode::Alternating if counter % 2 == 1 => crc.update(&[high]),
            DataIdMode::Alternating | DataIdMode::Low => crc.update(&[low]),
            // The high byte's nibble is in the payload; its place in the CRC is a zero byte.
            DataIdMode::Nibble => crc.update(&[low, 0]),
        }
        match (data.get(..self.crc_byte), data.get(self.crc_byte.saturating_add(1)..)) {
            (Some(before), Some(after)) => {
                crc.update(before);
                crc.update(after);
            }
            // A frame too short to hold the CRC byte: cover what there is.
            _ => crc.update(data),
        }
        crc.finish()
    }

    /// The data ID bits a nibble-mode frame carries (bits 8..12).
    fn nibble(&self) -> u8 {
        ((self.data_id >> 8) & 0xF) as u8
    }

    /// The counter and CRC signal definitions, or None when the indices do not
    /// fit `message` (only possible with a hand-built definition).
    fn signals<'m>(&self, message: &'m MessageDef) -> Option<(&'m SignalDef, &'m SignalDef)> {
        Some((message.signals.get(self.counter_signal)?, message.signals.get(self.crc_signal)?))
    }

    /// Counter values, never 0 (a hand-built definition with modulus 0 counts as 1).
    fn modulus(&self) -> u32 {
        u32::from(self.counter_modulus.max(1))
    }
}

/// Receive-side state of one protected message.
#[derive(Clone, Copy, Debug)]
pub struct E2eReceiver {
    last_counter: Option<u16>,
    max_delta: u16,
}

impl E2eReceiver {
    /// A receiver that accepts counter steps of 1..=`max_delta` (at least 1).
    pub fn new(max_delta: u16) -> Self {
        Self { last_counter: None, max_delta: max_delta.max(1) }
    }
    /// Forget the last counter (the next frame is accepted with any counter).
    pub fn reset(&mut self) {
        self.last_counter = None;
    }
    /// Check one received frame of `message` (which must have an E2E definition;
    /// a message without one is always accepted).
    pub fn check(&mut self, message: &MessageDef, frame: &Frame) -> Result<(), E2eError> {
        let Some(e2e) = message.e2e else {
            return Ok(());
        };
        let Some((counter_signal, crc_signal)) = e2e.signals(message) else {
            return Ok(());
        };
        let data = frame.data();
        // At most 15 bits (checked at load), so it fits.
        let raw_counter = counter_signal.decode_raw(data) as u16;
        let expected = e2e.compute_crc(frame, raw_counter);
        // An 8-bit signal, so the raw value fits.
        let found = crc_signal.decode_raw(data) as u8;
        if found != expected {
            return Err(E2eError::BadCrc { expected, found });
        }
        if let Some(nibble) = e2e.data_id_nibble_signal.and_then(|i| message.signals.get(i)) {
            // A 4-bit signal, so the raw value fits.
            let found = nibble.decode_raw(data) as u8;
            if found != e2e.nibble() {
                return Err(E2eError::WrongDataId { expected: e2e.nibble(), found });
            }
        }
        let modulus = e2e.modulus();
        if u32::from(raw_counter) >= modulus {
            return Err(E2eError::InvalidCounter(raw_counter));
        }
        self.step(raw_counter, modulus)
    }

    /// Counter bookkeeping for a frame whose CRC was right.
    fn step(&mut self, counter: u16, modulus: u32) -> Result<(), E2eError> {
        let Some(last) = self.last_counter else {
            self.last_counter = Some(counter);
            return Ok(());
        };
        // Forward distance modulo the counter range; < modulus <= 2^16.
        let delta = ((u32::from(counter) + modulus - u32::from(last) % modulus) % modulus) as u16;
        if delta == 0 {
            return Err(E2eError::RepeatedCounter(counter));
        }
        // Both an accepted step and a jump move the reference to this frame: a jump
        // resynchronises so that a restarted peer is accepted from its next frame.
        self.last_counter = Some(counter);
        if delta <= self.max_delta {
            Ok(())
        } else {
            Err(E2eError::CounterJump { delta, max_delta: self.max_delta })
        }
    }
}

/// Send-side state of one protected message: the next counter value.
#[derive(Clone, Copy, Debug, Default)]
pub struct E2eSender {
    next_counter: u16,
}

impl E2eSender {
    /// Write the counter, the data ID nibble (nibble mode) and the CRC into `frame` (after
    /// all other signals were encoded), then advance the counter. No-op for a message
    /// without E2E.
    pub fn seal(&mut self, message: &MessageDef, frame: &mut Frame) {
        let Some(e2e) = message.e2e else {
            return;
        };
        let Some((counter_signal, crc_signal)) = e2e.signals(message) else {
            return;
        };
        let modulus = e2e.modulus();
        let counter = u32::from(self.next_counter) % modulus;
        counter_signal.encode_raw(frame.data_mut(), u64::from(counter));
        if let Some(nibble) = e2e.data_id_nibble_signal.and_then(|i| message.signals.get(i)) {
            nibble.encode_raw(frame.data_mut(), u64::from(e2e.nibble()));
        }
        // counter < modulus <= 2^16.
        let crc = e2e.compute_crc(frame, counter as u16);
        crc_signal.encode_raw(frame.data_mut(), u64::from(crc));
        // counter + 1 <= modulus <= 2^16, reduced below 2^16.
        self.next_counter = ((counter + 1) % modulus) as u16;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CanId, Database, TVC_BENCH_DBC};

    // Produced by tests/data/gen_crc_vectors.py: cantools 45.1 encodes TVC_CMD with
    // PitchCmd 1.234, YawCmd -0.5, Counter 3, and crccheck 1.3.1 (cross-checked with
    // a bit-serial Python CRC) computes the CRC over 0x00, 0x01 (data ID 0x100, low
    // byte first) and bytes 0..=6. With the data ID high byte first it would be 0xBE.
    const TVC_CMD_SEALED: [u8; 8] = [0xD2, 0x04, 0x0C, 0xFE, 0x00, 0x00, 0x03, 0x84];

    fn bench() -> Database {
        Database::from_dbc_str(TVC_BENCH_DBC).expect("shipped DBC loads")
    }

    fn cmd(db: &Database) -> &MessageDef {
        db.message("TVC_CMD").expect("TVC_CMD")
    }

    /// A TVC_CMD frame sealed by `sender`.
    fn sealed(message: &MessageDef, sender: &mut E2eSender, pitch: f64) -> Frame {
        let mut frame = message.new_frame();
        message.encode(&[pitch, -0.5], &mut frame);
        sender.seal(message, &mut frame);
        frame
    }

    /// A TVC_CMD frame carrying `counter`, with a correct CRC.
    fn with_counter(message: &MessageDef, counter: u16) -> Frame {
        let mut sender = E2eSender { next_counter: counter };
        sealed(message, &mut sender, 1.0)
    }

    #[test]
    fn sealed_frame_matches_independent_reference() {
        let db = bench();
        let mut sender = E2eSender::default();
        for _ in 0..3 {
            sealed(cmd(&db), &mut sender, 0.0);
        }
        let frame = sealed(cmd(&db), &mut sender, 1.234);
        assert_eq!(frame.data(), &TVC_CMD_SEALED);
        assert_eq!(sender.next_counter, 4);
        let e2e = cmd(&db).e2e.expect("protected");
        assert_eq!(e2e.compute_crc(&frame, 3), 0x84);
        // The CRC covers the data ID: the same payload under another ID differs.
        let other = E2eDef { data_id: 0x0001, ..e2e };
        assert_ne!(other.compute_crc(&frame, 3), 0x84);
    }

    #[test]
    fn seal_then_check_accepts_a_long_run() {
        let db = bench();
        for name in ["TVC_CMD", "TVC_STATE", "EMA1_STATUS", "EMA2_STATUS"] {
            let m = db.message(name).expect("message");
            let mut sender = E2eSender::default();
            let mut receiver = E2eReceiver::new(2);
            for i in 0..100u16 {
                let mut frame = m.new_frame();
                let values: Vec<f64> = (0..m.signals.len()).map(|k| f64::from(i) * 0.01 + k as f64).collect();
                m.encode(&values, &mut frame);
                sender.seal(m, &mut frame);
                let counter = m.signals[m.e2e.expect("protected").counter_signal].decode_raw(frame.data());
                assert_eq!(counter, u64::from(i % 16), "{name}");
                assert_eq!(receiver.check(m, &frame), Ok(()), "{name} frame {i}");
            }
        }
    }

    #[test]
    fn every_flipped_bit_is_a_bad_crc_and_leaves_state_alone() {
        let db = bench();
        let m = cmd(&db);
        let mut receiver = E2eReceiver::new(2);
        assert_eq!(receiver.check(m, &with_counter(m, 5)), Ok(()));
        let good = with_counter(m, 6);
        for bit in 0..64 {
            let mut bad = good;
            bad.data_mut()[bit / 8] ^= 1 << (bit % 8);
            let found = bad.data()[7];
            let expected = m.e2e.expect("protected").compute_crc(&bad, 6);
            assert_eq!(receiver.check(m, &bad), Err(E2eError::BadCrc { expected, found }), "bit {bit}");
        }
        // The bad frames did not move the counter: 6 is still one step on from 5.
        assert_eq!(receiver.check(m, &good), Ok(()));
    }

    #[test]
    fn repeated_counter_is_rejected_without_changing_state() {
        let db = bench();
        let m = cmd(&db);
        let mut receiver = E2eReceiver::new(2);
        assert_eq!(receiver.check(m, &with_counter(m, 7)), Ok(()));
        assert_eq!(receiver.check(m, &with_counter(m, 7)), Err(E2eError::RepeatedCounter(7)));
        assert_eq!(receiver.last_counter, Some(7));
        assert_eq!(receiver.check(m, &with_counter(m, 7)), Err(E2eError::RepeatedCounter(7)));
        assert_eq!(receiver.check(m, &with_counter(m, 8)), Ok(()));
    }

    #[test]
    fn jump_is_rejected_then_resynchronises() {
        let db = bench();
        let m = cmd(&db);
        let mut receiver = E2eReceiver::new(2);
        assert_eq!(receiver.check(m, &with_counter(m, 1)), Ok(()));
        assert_eq!(receiver.check(m, &with_counter(m, 3)), Ok(()), "delta 2 allowed");
        assert_eq!(receiver.check(m, &with_counter(m, 6)), Err(E2eError::CounterJump { delta: 3, max_delta: 2 }));
        assert_eq!(receiver.check(m, &with_counter(m, 7)), Ok(()), "resynchronised on 6");
        // Going backwards is a jump of almost the whole range.
        assert_eq!(receiver.check(m, &with_counter(m, 5)), Err(E2eError::CounterJump { delta: 14, max_delta: 2 }));
        assert_eq!(receiver.check(m, &with_counter(m, 6)), Ok(()));
    }

    #[test]
    fn wraparound_is_a_normal_step() {
        let db = bench();
        let m = cmd(&db);
        let mut receiver = E2eReceiver::new(2);
        assert_eq!(receiver.check(m, &with_counter(m, 15)), Ok(()));
        assert_eq!(receiver.check(m, &with_counter(m, 0)), Ok(()));
        let mut receiver = E2eReceiver::new(2);
        assert_eq!(receiver.check(m, &with_counter(m, 14)), Ok(()));
        assert_eq!(receiver.check(m, &with_counter(m, 0)), Ok(()), "14 -> 0 is delta 2");
        assert_eq!(receiver.check(m, &with_counter(m, 3)), Err(E2eError::CounterJump { delta: 3, max_delta: 2 }));
        // The sender wraps too.
        let mut sender = E2eSender { next_counter: 15 };
        sealed(m, &mut sender, 0.0);
        assert_eq!(sender.next_counter, 0);
    }

    #[test]
    fn first_frame_and_reset_accept_any_counter() {
        let db = bench();
        let m = cmd(&db);
        let mut receiver = E2eReceiver::new(2);
        assert_eq!(receiver.check(m, &with_counter(m, 11)), Ok(()));
        receiver.reset();
        assert_eq!(receiver.check(m, &with_counter(m, 11)), Ok(()), "not a repeat after reset");
        receiver.reset();
        assert_eq!(receiver.check(m, &with_counter(m, 2)), Ok(()));
    }

    #[test]
    fn max_delta_zero_behaves_as_one() {
        let db = bench();
        let m = cmd(&db);
        let mut zero = E2eReceiver::new(0);
        assert_eq!(zero.check(m, &with_counter(m, 0)), Ok(()));
        assert_eq!(zero.check(m, &with_counter(m, 1)), Ok(()));
        assert_eq!(zero.check(m, &with_counter(m, 3)), Err(E2eError::CounterJump { delta: 2, max_delta: 1 }));
        // A limit beyond the counter range accepts every step but a repeat.
        let mut wide = E2eReceiver::new(100);
        assert_eq!(wide.check(m, &with_counter(m, 0)), Ok(()));
        assert_eq!(wide.check(m, &with_counter(m, 15)), Ok(()));
        assert_eq!(wide.check(m, &with_counter(m, 15)), Err(E2eError::RepeatedCounter(15)));
    }

    #[test]
    fn unprotected_messages_pass_and_are_not_sealed() {
        let db = bench();
        let sync = db.message("SYNC").expect("SYNC");
        let mut frame = Frame::new(CanId::Standard(0x80), &[42]).expect("frame");
        let mut sender = E2eSender::default();
        sender.seal(sync, &mut frame);
        assert_eq!(frame.data(), &[42]);
        assert_eq!(sender.next_counter, 0);
        let mut receiver = E2eReceiver::new(2);
        for _ in 0..3 {
            assert_eq!(receiver.check(sync, &frame), Ok(()));
        }
    }

    #[test]
    fn short_frames_never_panic() {
        let db = bench();
        let m = cmd(&db);
        let e2e = m.e2e.expect("protected");
        let mut receiver = E2eReceiver::new(2);
        for len in 0..=7 {
            let mut frame = Frame::zeroed(m.id, len).expect("frame");
            E2eSender::default().seal(m, &mut frame);
            let _ = e2e.compute_crc(&frame, 0);
            let _ = receiver.check(m, &frame);
        }
    }

    #[test]
    fn motorola_counter_and_crc() {
        let text = "BO_ 1 M: 4 A\n SG_ X : 7|16@0+ (1,0) [0|0] \"\" B\n SG_ Counter : 19|4@0+ (1,0) [0|15] \"\" B\n SG_ CRC : 31|8@0+ (1,0) [0|255] \"\" B\n";
        let db = Database::from_dbc_str(text).expect("loads");
        let m = &db.messages[0];
        let e2e = m.e2e.expect("protected");
        assert_eq!(e2e.crc_byte, 3);
        let mut frame = m.new_frame();
        m.encode(&[0xABCD as f64], &mut frame);
        let mut sender = E2eSender { next_counter: 9 };
        sender.seal(m, &mut frame);
        let d = frame.data();
        assert_eq!(d[..3], [0xAB, 0xCD, 0x09]);
        assert_eq!(d[3], crate::crc8_sae_j1850(&[0x01, 0x00, 0xAB, 0xCD, 0x09]));
        assert_eq!(E2eReceiver::new(1).check(m, &frame), Ok(()));
    }

    #[test]
    fn error_messages() {
        assert_eq!(
            E2eError::BadCrc { expected: 0x4B, found: 0x04 }.to_string(),
            "bad CRC: frame carries 0x04, contents give 0x4b"
        );
        assert_eq!(E2eError::RepeatedCounter(3).to_string(), "repeated alive counter 3");
        assert_eq!(
            E2eError::CounterJump { delta: 5, max_delta: 2 }.to_string(),
            "alive counter jumped by 5 (at most 2 allowed)"
        );
    }
}
