//! Turning `can-dbc`'s parse tree into a validated [`Database`].
//!
//! Everything that the codec relies on without re-checking at run time is
//! checked here, once: identifiers and lengths that a [`Frame`](crate::Frame)
//! can have, signal sizes and positions inside the payload, no overlapping
//! signals, and well-formed E2E signals. A message that fails a check makes
//! the whole load fail with [`DbcLoadError::Invalid`] naming the message,
//! rather than being dropped or half-supported.

use std::borrow::Cow;
use std::collections::{HashMap, HashSet};

use can_dbc::{AttributeValue, Dbc, DbcError, MessageId, MultiplexIndicator, NumericValue};

use super::{ByteOrder, Database, DbcLoadError, MessageDef, SignalDef, SkippedMessage, ValueType};
use crate::bits;
use crate::frame::{check_id, check_len};
use crate::{CanId, Crc8, DataIdMode, E2eDef, E2eLayout, MAX_DATA_LEN};

/// Name of the message attribute that gives the send period in milliseconds.
const CYCLE_TIME_ATTRIBUTE: &str = "GenMsgCycleTime";
/// Vector's message attributes for the frame format and CAN FD bit-rate switching.
const FRAME_FORMAT_ATTRIBUTE: &str = "VFrameFormat";
const BRS_ATTRIBUTE: &str = "CANFD_BRS";
/// Signal names that make a message E2E-protected.
const COUNTER_NAME: &str = "Counter";
const CRC_NAME: &str = "CRC";
/// Bit 31 of a DBC message id marks an extended (29-bit) identifier.
const DBC_EXTENDED_FLAG: u64 = 1 << 31;

/// The text of a DBC file: UTF-8, or else Windows-1252 (what CANdb++ writes).
pub(super) fn decode_text(bytes: &[u8]) -> Result<Cow<'_, str>, DbcLoadError> {
    if let Ok(text) = std::str::from_utf8(bytes) {
        return Ok(Cow::Borrowed(text));
    }
    can_dbc::decode_cp1252(bytes)
        .ok_or_else(|| DbcLoadError::Syntax("file is neither UTF-8 nor Windows-1252 text".into()))
}

/// Parse and validate DBC text.
pub(super) fn database_from_str(text: &str) -> Result<Database, DbcLoadError> {
    check_message_id_literals(text)?;
    let dbc = parse(text)?;
    let mut messages = Vec::with_capacity(dbc.messages.len());
    let mut skipped = Vec::new();
    for m in &dbc.messages {
        if let Some(reason) = unsupported(m) {
            skipped.push(SkippedMessage { name: m.name.clone(), id: convert_id(m.id), reason });
            continue;
        }
        messages.push(convert_message(&dbc, m)?);
    }
    check_unique(&messages)?;
    Ok(Database { messages, skipped })
}

/// Run the `can-dbc` parser, turning every failure into [`DbcLoadError::Syntax`].
///
/// `can-dbc` 10 has `expect(..)` / `unreachable!()` calls in its non-test code
/// (e.g. `parser::inner_str`, `parse_min_max_numeric`) on conditions it believes
/// the grammar rules out. We have not found an input that reaches them (the
/// proptests try), but a malformed file must never bring the bench down, so the
/// call is wrapped in `catch_unwind` and a panic becomes a syntax error. The
/// default panic hook still prints the panic message to stderr.
fn parse(text: &str) -> Result<Dbc, DbcLoadError> {
    match std::panic::catch_unwind(|| Dbc::try_from(text)) {
        Ok(Ok(dbc)) => Ok(dbc),
        Ok(Err(e)) => Err(DbcLoadError::Syntax(describe_parse_error(&e))),
        Err(payload) => {
            let detail = payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Err(DbcLoadError::Syntax(format!("the DBC parser (can-dbc) panicked on this input: {detail}")))
        }
    }
}

/// A one-line description of a parse error, with line and column when pest gives them.
fn describe_parse_error(error: &DbcError) -> String {
    let DbcError::Pest(pest_error) = error else {
        return error.to_string();
    };
    let (line, column) = match pest_error.line_col {
        pest::error::LineColLocation::Pos(pos) | pest::error::LineColLocation::Span(pos, _) => pos,
    };
    let excerpt: String = pest_error.line().trim_end().chars().take(80).collect();
    let expected = match &pest_error.variant {
        // At the start of a statement pest lists every statement rule; that list
        // says less than a plain sentence.
        pest::error::ErrorVariant::ParsingError { positives, .. } if positives.len() > 4 => {
            "expected a DBC statement (BO_, SG_, CM_, BA_, VAL_, ...)".into()
        }
        variant => variant.message(),
    };
    format!("line {line}, column {column}: {expected} (at `{excerpt}`)")
}

/// Reject `BO_` identifiers that `can-dbc` would silently mangle.
///
/// `can-dbc` 10 truncates a standard (bit 31 clear) identifier to 16 bits
/// (`BO_ 65792` becomes 0x100) and masks an extended one to 29 bits, so the
/// numbers are checked here on the text itself. Only lines that start with
/// `BO_` are looked at, which is where every DBC writer puts message
/// definitions; whatever is malformed there is left for the parser to report.
fn check_message_id_literals(text: &str) -> Result<(), DbcLoadError> {
    for line in text.lines() {
        let mut tokens = line.split_whitespace();
        if tokens.next() != Some("BO_") {
            continue;
        }
        let (Some(id), name) = (tokens.next(), tokens.next().unwrap_or("")) else {
            continue;
        };
        let Ok(raw) = id.parse::<u64>() else {
            continue;
        };
        let name = name.split(':').next().unwrap_or(name);
        let reason = if raw > u64::from(u32::MAX) {
            format!("identifier {raw} does not fit in 32 bits")
        } else if raw & DBC_EXTENDED_FLAG == 0 && raw > 0x7FF {
            format!(
                "standard identifier {raw} ({raw:#x}) is above 0x7FF \
                 (an extended identifier is written as 0x80000000 + id)"
            )
        } else if raw & DBC_EXTENDED_FLAG != 0 && raw & !DBC_EXTENDED_FLAG > 0x1FFF_FFFF {
            format!("extended identifier {raw} ({raw:#x}) has bits set above the 29-bit range")
        } else {
            continue;
        };
        return Err(invalid(name, reason));
    }
    Ok(())
}

/// Why a well-formed message cannot be used (a DBC feature the codec does not have): such a
/// message is left out of the database and listed, instead of failing the whole load, so that
/// a board's DBC loads when only its other messages are needed.
fn unsupported(message: &can_dbc::Message) -> Option<String> {
    let multiplexed = message.signals.iter().find(|s| s.multiplexer_indicator != MultiplexIndicator::Plain)?;
    Some(format!("signal {} is multiplexed; multiplexed messages are not supported", multiplexed.name))
}

fn invalid(message: &str, reason: impl Into<String>) -> DbcLoadError {
    DbcLoadError::Invalid { message: message.to_string(), reason: reason.into() }
}

fn convert_message(dbc: &Dbc, message: &can_dbc::Message) -> Result<MessageDef, DbcLoadError> {
    let name = message.name.as_str();
    let id = convert_id(message.id);
    check_id(id).map_err(|e| invalid(name, e.to_string()))?;
    // A length beyond usize is certainly too long; check_len says so.
    let len = usize::try_from(message.size).unwrap_or(usize::MAX);
    check_len(len).map_err(|e| invalid(name, e.to_string()))?;
    let cycle_time_ms = cycle_time_ms(dbc, message.id).map_err(|reason| invalid(name, reason))?;
    let signals = message
        .signals
        .iter()
        .map(|s| convert_signal(dbc, message, s, len).map_err(|reason| invalid(name, reason)))
        .collect::<Result<Vec<_>, _>>()?;
    check_unique_signal_names(&signals).map_err(|reason| invalid(name, reason))?;
    check_signals_disjoint(&signals, len).map_err(|reason| invalid(name, reason))?;
    let (fd, brs) = frame_format(dbc, message.id, len).map_err(|reason| invalid(name, reason))?;
    let mut def = MessageDef {
        name: name.to_string(),
        id,
        len,
        fd,
        brs,
        transmitter: message.transmitter.clone(),
        cycle_time_ms,
        signals,
        e2e: None,
    };
    def.e2e = detect_e2e(&def).map_err(|reason| invalid(name, reason))?;
    Ok(def)
}

fn convert_id(id: MessageId) -> CanId {
    match id {
        MessageId::Standard(raw) => CanId::Standard(raw),
        MessageId::Extended(raw) => CanId::Extended(raw),
    }
}

/// `GenMsgCycleTime` of a message, falling back to the attribute's `BA_DEF_DEF_`
/// default as DBC semantics say; 0 means "not cyclic".
fn cycle_time_ms(dbc: &Dbc, id: MessageId) -> Result<Option<u32>, String> {
    let Some(value) = dbc.resolved_message_attribute(id, CYCLE_TIME_ATTRIBUTE) else {
        return Ok(None);
    };
    let ms = match *value {
        AttributeValue::Uint(v) => u32::try_from(v).ok(),
        AttributeValue::Int(v) => u32::try_from(v).ok(),
        AttributeValue::Double(v) if v.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&v) => {
            // Whole and in range, so the cast is exact.
            Some(v as u32)
        }
        AttributeValue::Double(_) | AttributeValue::String(_) => None,
    };
    match ms {
        Some(0) => Ok(None),
        Some(ms) => Ok(Some(ms)),
        None => Err(format!("{CYCLE_TIME_ATTRIBUTE} {} is not a whole number of milliseconds", attribute_text(value))),
    }
}

/// Whether a message is a CAN FD frame, and whether it switches bit rate: FD when the
/// `VFrameFormat` attribute (Vector's convention) names a `..._FD` format or the payload
/// is longer than 8 bytes; bit-rate switch as `CANFD_BRS` says (default on, as Vector's).
fn frame_format(dbc: &Dbc, id: MessageId, len: usize) -> Result<(bool, bool), String> {
    let fd_format = match dbc.resolved_message_attribute(id, FRAME_FORMAT_ATTRIBUTE) {
        None => false,
        Some(value) => enum_attribute(dbc, FRAME_FORMAT_ATTRIBUTE, value)?.ends_with("_FD"),
    };
    if !fd_format && len > 8 && dbc.resolved_message_attribute(id, FRAME_FORMAT_ATTRIBUTE).is_some() {
        return Err(format!("{len} bytes need a CAN FD frame, but {FRAME_FORMAT_ATTRIBUTE} says classic CAN"));
    }
    let brs = match dbc.resolved_message_attribute(id, BRS_ATTRIBUTE) {
        None => true,
        Some(value) => enum_attribute(dbc, BRS_ATTRIBUTE, value)? != "0",
    };
    Ok((fd_format || len > 8, brs))
}

/// The text of an enumeration attribute's value: a `BA_` gives the value's index into
/// the `BA_DEF_` list, a `BA_DEF_DEF_` gives the text itself.
fn enum_attribute(dbc: &Dbc, name: &str, value: &AttributeValue) -> Result<String, String> {
    let values = dbc.attribute_definitions.iter().find_map(|d| match d {
        can_dbc::AttributeDefinition::Message(n, can_dbc::AttributeValueType::Enum(values)) if n == name => {
            Some(values)
        }
        _ => None,
    });
    let index = match *value {
        AttributeValue::Uint(v) => usize::try_from(v).ok(),
        AttributeValue::Int(v) => usize::try_from(v).ok(),
        AttributeValue::Double(v) if v.fract() == 0.0 && v >= 0.0 => Some(v as usize),
        AttributeValue::Double(_) => None,
        AttributeValue::String(ref text) => return Ok(text.clone()),
    };
    match (values, index) {
        (Some(values), Some(i)) if i < values.len() => Ok(values[i].clone()),
        _ => Err(format!("{name} {} is not one of its BA_DEF_ values", attribute_text(value))),
    }
}

/// An attribute value as the DBC writes it.
fn attribute_text(value: &AttributeValue) -> String {
    match value {
        AttributeValue::Uint(v) => v.to_string(),
        AttributeValue::Int(v) => v.to_string(),
        AttributeValue::Double(v) => v.to_string(),
        AttributeValue::String(v) => format!("{v:?}"),
    }
}

fn numeric_to_f64(value: NumericValue) -> f64 {
    match value {
        NumericValue::Uint(v) => v as f64,
        NumericValue::Int(v) => v as f64,
        NumericValue::Double(v) => v,
    }
}

fn convert_signal(
    dbc: &Dbc,
    message: &can_dbc::Message,
    signal: &can_dbc::Signal,
    len: usize,
) -> Result<SignalDef, String> {
    let name = &signal.name;
    let value_type = match dbc.extended_value_type_for_signal(message.id, name) {
        None | Some(can_dbc::SignalExtendedValueType::SignedOrUnsignedInteger) => ValueType::Integer,
        Some(can_dbc::SignalExtendedValueType::IEEEfloat32Bit) if signal.size == 32 => ValueType::Float32,
        Some(can_dbc::SignalExtendedValueType::IEEEdouble64bit) if signal.size == 64 => ValueType::Float64,
        Some(t) => {
            return Err(format!(
                "signal {name} is an IEEE float ({t:?}) of {} bits; a float is 32 bits, a double 64",
                signal.size
            ))
        }
    };
    let size = u8::try_from(signal.size)
        .ok()
        .filter(|size| (1..=64).contains(size))
        .ok_or_else(|| format!("signal {name} has {} bits; 1..=64 are allowed", signal.size))?;
    let byte_order = match signal.byte_order {
        can_dbc::ByteOrder::LittleEndian => ByteOrder::Intel,
        can_dbc::ByteOrder::BigEndian => ByteOrder::Motorola,
    };
    if bits::end_bit(byte_order, signal.start_bit, signal.size) > 8 * len as u64 {
        return Err(format!(
            "signal {name} (start bit {}, {size} bits, {byte_order:?}) does not fit in {len} bytes",
            signal.start_bit
        ));
    }
    // It fits in at most 64 bytes, so the start bit is below 512.
    let start_bit = u16::try_from(signal.start_bit).map_err(|_| "start bit out of range")?;
    if !(signal.factor.is_finite() && signal.factor != 0.0 && signal.offset.is_finite()) {
        return Err(format!(
            "signal {name} has factor {} and offset {}; a finite, non-zero factor and a finite offset are needed",
            signal.factor, signal.offset
        ));
    }
    Ok(SignalDef {
        name: name.clone(),
        start_bit,
        size,
        byte_order,
        signed: signal.value_type == can_dbc::ValueType::Signed,
        value_type,
        factor: signal.factor,
        offset: signal.offset,
        min: numeric_to_f64(signal.min),
        max: numeric_to_f64(signal.max),
        unit: signal.unit.clone(),
    })
}

/// The payload bits a signal occupies, as a mask over `len` bytes.
fn occupancy(signal: &SignalDef, len: usize) -> [u8; MAX_DATA_LEN] {
    let mut mask = [0u8; MAX_DATA_LEN];
    signal.encode_raw(&mut mask[..len], u64::MAX);
    mask
}

/// Signals of a (non-multiplexed) message must not share bits; cantools' strict
/// mode, its default, rejects overlaps too.
fn check_signals_disjoint(signals: &[SignalDef], len: usize) -> Result<(), String> {
    let masks: Vec<[u8; MAX_DATA_LEN]> = signals.iter().map(|s| occupancy(s, len)).collect();
    for (i, later) in masks.iter().enumerate() {
        for (j, earlier) in masks[..i].iter().enumerate() {
            if later.iter().zip(earlier).any(|(a, b)| a & b != 0) {
                return Err(format!("signals {} and {} overlap", signals[j].name, signals[i].name));
            }
        }
    }
    Ok(())
}

fn check_unique_signal_names(signals: &[SignalDef]) -> Result<(), String> {
    for (index, signal) in signals.iter().enumerate() {
        if signals[..index].iter().any(|s| s.name == signal.name) {
            return Err(format!("signal name {} is used twice", signal.name));
        }
    }
    Ok(())
}

/// The E2E definition of a message with a `Counter` and a `CRC` signal (the reference
/// protocol's convention: CRC-8 SAE J1850, data ID = the identifier's low 16 bits, both
/// bytes, every counter value). A lone `Counter` or `CRC` is an ordinary signal; a pair that
/// breaks the rules is an error, so that protection is never silently dropped.
fn detect_e2e(message: &MessageDef) -> Result<Option<E2eDef>, String> {
    if message.signal_index(COUNTER_NAME).is_none() || message.signal_index(CRC_NAME).is_none() {
        return Ok(None);
    }
    E2eLayout {
        counter: COUNTER_NAME,
        crc: CRC_NAME,
        // The data ID is the identifier's low 16 bits; truncation intended.
        data_id: message.id.raw() as u16,
        data_id_mode: DataIdMode::Both,
        data_id_nibble: None,
        counter_modulus: None,
        crc_algorithm: Crc8::SAE_J1850,
    }
    .resolve(message)
    .map(Some)
}

/// Message identifiers and names must be unique: frames are routed by identifier
/// and looked up by name.
fn check_unique(messages: &[MessageDef]) -> Result<(), DbcLoadError> {
    let mut ids: HashMap<CanId, &str> = HashMap::new();
    let mut names: HashSet<&str> = HashSet::new();
    for message in messages {
        if let Some(first) = ids.insert(message.id, &message.name) {
            return Err(invalid(&message.name, format!("identifier {:#x} is also used by {first}", message.id.raw())));
        }
        if !names.insert(&message.name) {
            return Err(invalid(&message.name, "message name is used twice"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TVC_BENCH_DBC;

    /// A one-message DBC with the given `BO_` line and signal lines.
    fn dbc(message: &str, signals: &[&str]) -> String {
        let mut text = String::from("VERSION \"\"\n\nBU_: A B\n\n");
        text.push_str(message);
        text.push('\n');
        for s in signals {
            text.push_str(" SG_ ");
            text.push_str(s);
            text.push_str(" B\n");
        }
        text
    }

    fn load(text: &str) -> Result<Database, DbcLoadError> {
        Database::from_dbc_str(text)
    }

    /// The `Invalid` reason, panicking on anything else.
    #[track_caller]
    fn invalid_reason(text: &str) -> (String, String) {
        match load(text) {
            Err(DbcLoadError::Invalid { message, reason }) => (message, reason),
            other => panic!("expected Invalid, got {other:?}\n{text}"),
        }
    }

    #[track_caller]
    fn assert_invalid(text: &str, needle: &str) {
        let (message, reason) = invalid_reason(text);
        assert_eq!(message, "M");
        assert!(reason.contains(needle), "reason {reason:?} lacks {needle:?}");
    }

    #[track_caller]
    fn syntax_message(text: &str) -> String {
        match load(text) {
            Err(DbcLoadError::Syntax(message)) => message,
            other => panic!("expected Syntax, got {other:?}"),
        }
    }

    #[test]
    fn syntax_errors_say_where() {
        let text = TVC_BENCH_DBC.replace("0|16@1- (0.001,0) [-8|8]", "0|16@3- (0.001,0) [-8|8]");
        let message = syntax_message(&text);
        assert!(message.starts_with("line 19, column 22: "), "{message}");
        assert!(message.contains("big_endian or little_endian"), "{message}");
        assert!(message.contains("SG_ PitchCmd"), "{message}");

        let message = syntax_message("VERSION \"\"\nthis is not a DBC\n");
        assert!(message.starts_with("line 2, column 1: expected a DBC statement"), "{message}");
        let error = load("BO_ 1 M: -1 A\n").expect_err("negative length");
        assert!(error.to_string().starts_with("DBC syntax error: "), "{error}");
    }

    #[test]
    fn minimal_and_empty_inputs() {
        assert_eq!(load("").expect("empty text is an empty DBC").messages, vec![]);
        let db = load(&dbc("BO_ 1 M: 0 A", &[])).expect("loads");
        assert_eq!(db.messages[0].len, 0);
        assert_eq!(db.messages[0].transmitter.as_deref(), Some("A"));
        let db = load(&dbc("BO_ 1 M: 8 Vector__XXX", &["S : 0|8@1+ (1,0) [0|0] \"\""])).expect("loads");
        assert_eq!(db.messages[0].transmitter, None);
    }

    #[test]
    fn signal_sizes() {
        assert_invalid(&dbc("BO_ 1 M: 8 A", &["S : 0|0@1+ (1,0) [0|0] \"\""]), "0 bits");
        assert_invalid(&dbc("BO_ 1 M: 64 A", &["S : 0|65@1+ (1,0) [0|0] \"\""]), "65 bits");
        assert_invalid(&dbc("BO_ 1 M: 64 A", &["S : 0|99999999999@1+ (1,0) [0|0] \"\""]), "99999999999 bits");
        assert!(load(&dbc("BO_ 1 M: 8 A", &["S : 0|64@1- (1,0) [0|0] \"\""])).is_ok());
    }

    #[test]
    fn signals_must_fit_the_payload() {
        // Intel: the last bit is start + size - 1.
        assert!(load(&dbc("BO_ 1 M: 2 A", &["S : 4|12@1+ (1,0) [0|0] \"\""])).is_ok());
        assert_invalid(&dbc("BO_ 1 M: 2 A", &["S : 5|12@1+ (1,0) [0|0] \"\""]), "does not fit");
        assert_invalid(&dbc("BO_ 1 M: 2 A", &["S : 700|1@1+ (1,0) [0|0] \"\""]), "does not fit");
        // Motorola: MSB at bit 7 of byte 0 runs through byte 1.
        assert!(load(&dbc("BO_ 1 M: 2 A", &["S : 7|16@0+ (1,0) [0|0] \"\""])).is_ok());
        assert_invalid(&dbc("BO_ 1 M: 1 A", &["S : 7|16@0+ (1,0) [0|0] \"\""]), "does not fit");
        // MSB at bit 0 of byte 1, two bits: bit 0 of byte 1, then bit 7 of byte 2.
        assert!(load(&dbc("BO_ 1 M: 3 A", &["S : 8|2@0+ (1,0) [0|0] \"\""])).is_ok());
        assert_invalid(&dbc("BO_ 1 M: 2 A", &["S : 8|2@0+ (1,0) [0|0] \"\""]), "does not fit");
        // The start bit numbering a Motorola MSB in the last byte is fine...
        assert!(load(&dbc("BO_ 1 M: 8 A", &["S : 63|8@0+ (1,0) [0|0] \"\""])).is_ok());
        // ... but one with an Intel-style start (LSB of the last byte) runs off the end.
        assert_invalid(&dbc("BO_ 1 M: 8 A", &["S : 56|8@0+ (1,0) [0|0] \"\""]), "does not fit");
        assert!(load(&dbc("BO_ 1 M: 64 A", &["S : 504|8@1+ (1,0) [0|0] \"\""])).is_ok());
    }

    #[test]
    fn message_lengths() {
        for len in [0usize, 1, 8, 12, 16, 20, 24, 32, 48, 64] {
            let text = dbc(&format!("BO_ 1 M: {len} A"), &[]);
            assert_eq!(load(&text).expect("valid length").messages[0].len, len);
        }
        assert_invalid(&dbc("BO_ 1 M: 65 A", &[]), "longer than 64");
        assert_invalid(&dbc("BO_ 1 M: 18446744073709551615 A", &[]), "longer than 64");
        assert_invalid(&dbc("BO_ 1 M: 9 A", &[]), "not a valid CAN FD length");
    }

    #[test]
    fn identifiers() {
        let db = load(&dbc("BO_ 2047 M: 8 A", &[])).expect("0x7FF is standard");
        assert_eq!(db.messages[0].id, CanId::Standard(0x7FF));
        let db = load(&dbc("BO_ 2147483648 M: 8 A", &[])).expect("extended 0");
        assert_eq!(db.messages[0].id, CanId::Extended(0));
        let db = load(&dbc("BO_ 2684354559 M: 8 A", &[])).expect("extended max");
        assert_eq!(db.messages[0].id, CanId::Extended(0x1FFF_FFFF));
        assert_invalid(&dbc("BO_ 2048 M: 8 A", &[]), "above 0x7FF");
        // can-dbc would silently truncate this one to 0x100.
        assert_invalid(&dbc("BO_ 65792 M: 8 A", &[]), "above 0x7FF");
        // Bits 29 and 30 would be masked away by can-dbc.
        assert_invalid(&dbc("BO_ 2684354560 M: 8 A", &[]), "29-bit");
        assert_invalid(&dbc("BO_ 4294967296 M: 8 A", &[]), "32 bits");
    }

    #[test]
    fn duplicates() {
        let two = |a: &str, b: &str| format!("{}\n{b}\n", dbc(a, &[]));
        let (message, reason) = invalid_reason(&two("BO_ 1 A1: 8 A", "BO_ 1 A2: 8 A"));
        assert_eq!(message, "A2");
        assert!(reason.contains("0x1") && reason.contains("A1"), "{reason}");
        let (message, reason) = invalid_reason(&two("BO_ 1 A1: 8 A", "BO_ 2 A1: 8 A"));
        assert_eq!(message, "A1");
        assert!(reason.contains("name"), "{reason}");
        // A standard and an extended identifier with the same number are different.
        assert!(load(&two("BO_ 1 A1: 8 A", "BO_ 2147483649 A2: 8 A")).is_ok());
        assert_invalid(
            &dbc("BO_ 1 M: 8 A", &["S : 0|8@1+ (1,0) [0|0] \"\"", "S : 8|8@1+ (1,0) [0|0] \"\""]),
            "used twice",
        );
    }

    #[test]
    fn overlapping_signals() {
        let text = dbc("BO_ 1 M: 8 A", &["S1 : 0|12@1+ (1,0) [0|0] \"\"", "S2 : 11|4@1+ (1,0) [0|0] \"\""]);
        assert_invalid(&text, "S1 and S2 overlap");
        // Intel bits 0..8 and a Motorola byte at byte 1 do not overlap; at byte 0 they do.
        let ok = ["S1 : 0|8@1+ (1,0) [0|0] \"\"", "S2 : 15|8@0+ (1,0) [0|0] \"\""];
        assert!(load(&dbc("BO_ 1 M: 8 A", &ok)).is_ok());
        let bad = ["S1 : 0|1@1+ (1,0) [0|0] \"\"", "S2 : 3|4@0+ (1,0) [0|0] \"\""];
        assert_invalid(&dbc("BO_ 1 M: 8 A", &bad), "overlap");
    }

    #[test]
    fn unsupported_signal_kinds() {
        // A multiplexed message is left out and listed; the others load.
        let mux = ["S M : 0|8@1+ (1,0) [0|0] \"\"", "T m1 : 8|8@1+ (1,0) [0|0] \"\""];
        let text = format!("{}{}", dbc("BO_ 1 M: 8 A", &mux), dbc("BO_ 2 N: 1 A", &["U : 0|8@1+ (1,0) [0|0] \"\""]));
        let db = load(&text).unwrap();
        assert_eq!(db.messages.iter().map(|m| m.name.as_str()).collect::<Vec<_>>(), ["N"]);
        assert_eq!(db.skipped.len(), 1);
        assert_eq!((db.skipped[0].name.as_str(), db.skipped[0].id), ("M", CanId::Standard(1)));
        assert!(db.skipped[0].reason.contains("signal S is multiplexed"), "{:?}", db.skipped);
        assert!(db.message("M").is_none() && db.index_of_id(CanId::Standard(1)).is_none());
        let float = format!("{}SIG_VALTYPE_ 1 S : 1;\n", dbc("BO_ 1 M: 8 A", &["S : 0|16@1- (1,0) [0|0] \"\""]));
        assert_invalid(&float, "a float is 32 bits");
        assert_invalid(&dbc("BO_ 1 M: 8 A", &["S : 0|8@1+ (0,0) [0|0] \"\""]), "factor");
    }

    #[test]
    fn min_max_numbers() {
        let text = dbc(
            "BO_ 1 M: 8 A",
            &[
                "U : 0|32@1+ (1,0) [0|18446744073709551615] \"\"",
                "S : 32|32@1- (1,0) [-9223372036854775808|-1.5e3] \"x\"",
            ],
        );
        let db = load(&text).expect("loads");
        let m = &db.messages[0];
        assert_eq!((m.signals[0].min, m.signals[0].max), (0.0, 18446744073709551615.0));
        assert_eq!((m.signals[1].min, m.signals[1].max), (-9223372036854775808.0, -1500.0));
        assert_eq!(m.signals[1].unit, "x");
    }

    /// CAN FD from Vector's `VFrameFormat` (a `BA_` gives the enumeration index, a
    /// `BA_DEF_DEF_` the text), or from a payload over 8 bytes; bit-rate switch from
    /// `CANFD_BRS`, on by default.
    #[test]
    fn frame_formats() {
        let defs = "BA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN\",\"ExtendedCAN\",\"reserved\",\"J1939PG\",\
                    \"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\
                    \"reserved\",\"reserved\",\"reserved\",\"StandardCAN_FD\",\"ExtendedCAN_FD\";\n\
                    BA_DEF_ BO_ \"CANFD_BRS\" ENUM \"0\",\"1\";\n";
        let text = |len: usize, attrs: &str| format!("{}{defs}{attrs}", dbc(&format!("BO_ 1 M: {len} A"), &[]));
        let format_of = |len: usize, attrs: &str| {
            let m = load(&text(len, attrs)).unwrap().messages.remove(0);
            (m.fd, m.brs)
        };
        assert_eq!(format_of(8, ""), (false, true), "no attribute: classic");
        assert_eq!(format_of(12, ""), (true, true), "12 bytes need FD");
        assert_eq!(format_of(8, "BA_ \"VFrameFormat\" BO_ 1 14;\n"), (true, true), "an 8-byte FD frame");
        assert_eq!(format_of(8, "BA_ \"VFrameFormat\" BO_ 1 14;\nBA_ \"CANFD_BRS\" BO_ 1 0;\n"), (true, false));
        assert_eq!(format_of(8, "BA_DEF_DEF_ \"VFrameFormat\" \"StandardCAN_FD\";\n"), (true, true), "the default");
        assert_eq!(format_of(8, "BA_ \"VFrameFormat\" BO_ 1 1;\n"), (false, true));
        let (_, reason) = invalid_reason(&text(12, "BA_ \"VFrameFormat\" BO_ 1 0;\n"));
        assert!(reason.contains("need a CAN FD frame"), "{reason}");
        let (_, reason) = invalid_reason(&text(8, "BA_ \"VFrameFormat\" BO_ 1 16;\n"));
        assert!(reason.contains("VFrameFormat 16 is not one of its BA_DEF_ values"), "{reason}");
        // The frame a message makes carries its format.
        let m = load(&text(8, "BA_ \"VFrameFormat\" BO_ 1 14;\n")).unwrap().messages.remove(0);
        assert!(m.new_frame().is_fd() && m.new_frame().is_brs());
    }

    #[test]
    fn cycle_times() {
        let with = |def: &str, value: &str| {
            format!(
                "{}BA_DEF_ BO_ \"GenMsgCycleTime\" {def};\nBA_ \"GenMsgCycleTime\" BO_ 1 {value};\n",
                dbc("BO_ 1 M: 8 A", &[])
            )
        };
        let cycle = |text: &str| load(text).expect("loads").messages[0].cycle_time_ms;
        assert_eq!(cycle(&with("INT 0 10000", "20")), Some(20));
        assert_eq!(cycle(&with("INT 0 10000", "0")), None);
        assert_eq!(cycle(&with("FLOAT 0 10000", "20.0")), Some(20));
        assert_eq!(cycle(&dbc("BO_ 1 M: 8 A", &[])), None);
        assert_invalid(&with("FLOAT 0 10000", "2.5"), "GenMsgCycleTime 2.5");
        assert_invalid(&with("INT -10 10000", "-5"), "GenMsgCycleTime -5");
        assert_invalid(&with("STRING", "\"fast\""), "GenMsgCycleTime \"fast\"");
        // The BA_DEF_DEF_ default applies to messages without a value (as in cantools).
        let text = format!(
            "{}BO_ 2 N: 8 A\nBA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 10000;\n\
             BA_DEF_DEF_ \"GenMsgCycleTime\" 50;\nBA_ \"GenMsgCycleTime\" BO_ 1 10;\n",
            dbc("BO_ 1 M: 8 A", &[])
        );
        let db = load(&text).expect("loads");
        assert_eq!(db.messages[0].cycle_time_ms, Some(10));
        assert_eq!(db.messages[1].cycle_time_ms, Some(50));
    }

    const COUNTER: &str = "Counter : 48|4@1+ (1,0) [0|15] \"\"";
    const CRC: &str = "CRC : 56|8@1+ (1,0) [0|255] \"\"";

    fn e2e_of(text: &str) -> Option<E2eDef> {
        load(text).expect("loads").messages[0].e2e
    }

    #[test]
    fn e2e_detection() {
        let e2e =
            e2e_of(&dbc("BO_ 2147484176 M: 8 A", &["X : 0|8@1+ (1,0) [0|0] \"\"", CRC, COUNTER])).expect("protected");
        assert_eq!(
            e2e,
            E2eDef {
                counter_signal: 2,
                crc_signal: 1,
                crc_byte: 7,
                data_id: 0x0210,
                data_id_mode: DataIdMode::Both,
                data_id_nibble_signal: None,
                counter_modulus: 16,
                crc: Crc8::SAE_J1850,
            }
        );
        // The data ID is the low 16 bits of an extended identifier.
        let e2e = e2e_of(&dbc("BO_ 2566853172 M: 8 A", &[COUNTER, CRC])).expect("protected");
        assert_eq!(e2e.data_id, 0x1234);
        // Motorola CRC: start bit 7 of a byte is its MSB.
        let moto_crc = "CRC : 31|8@0+ (1,0) [0|255] \"\"";
        let e2e = e2e_of(&dbc("BO_ 1 M: 8 A", &[COUNTER, moto_crc])).expect("protected");
        assert_eq!(e2e.crc_byte, 3);
        // Names are case-sensitive, and a lone Counter or CRC is an ordinary signal.
        let lower = "crc : 56|8@1+ (1,0) [0|255] \"\"";
        assert_eq!(e2e_of(&dbc("BO_ 1 M: 8 A", &[COUNTER, lower])), None);
        assert_eq!(e2e_of(&dbc("BO_ 1 M: 8 A", &[COUNTER])), None);
        assert_eq!(e2e_of(&dbc("BO_ 1 M: 8 A", &[CRC])), None);
        // Counter widths 1..=15.
        let wide = "Counter : 0|15@1+ (1,0) [0|0] \"\"";
        assert_eq!(e2e_of(&dbc("BO_ 1 M: 8 A", &[wide, CRC])).map(|e| e.counter_modulus), Some(32768));
        let one = "Counter : 0|1@1+ (1,0) [0|0] \"\"";
        assert_eq!(e2e_of(&dbc("BO_ 1 M: 8 A", &[one, CRC])).map(|e| e.counter_modulus), Some(2));
    }

    #[test]
    fn bad_e2e_pairs_are_errors() {
        let cases = [
            ("Counter : 48|4@1- (1,0) [0|0] \"\"", CRC, "unsigned"),
            ("Counter : 0|16@1+ (1,0) [0|0] \"\"", CRC, "at most 15"),
            (COUNTER, "CRC : 56|8@1- (1,0) [0|0] \"\"", "unsigned 8-bit"),
            (COUNTER, "CRC : 56|7@1+ (1,0) [0|0] \"\"", "unsigned 8-bit"),
            (COUNTER, "CRC : 32|16@1+ (1,0) [0|0] \"\"", "unsigned 8-bit"),
            (COUNTER, "CRC : 20|8@1+ (1,0) [0|0] \"\"", "exactly one byte"),
            (COUNTER, "CRC : 56|8@0+ (1,0) [0|0] \"\"", "does not fit"),
            (COUNTER, "CRC : 44|8@0+ (1,0) [0|0] \"\"", "exactly one byte"),
        ];
        for (counter, crc, needle) in cases {
            assert_invalid(&dbc("BO_ 1 M: 8 A", &[counter, crc]), needle);
        }
    }

    #[test]
    fn windows_1252_files() {
        let dir = std::env::temp_dir().join(format!("can-protocol-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("cp1252.dbc");
        let mut bytes =
            dbc("BO_ 1 M: 8 A", &["S : 0|8@1+ (1,0) [0|0] \"\u{b0}C\""]).replace('\u{b0}', "#").into_bytes();
        let at = bytes.iter().position(|&b| b == b'#').expect("marker");
        bytes[at] = 0xB0; // '°' in Windows-1252, invalid as UTF-8
        std::fs::write(&path, &bytes).expect("write");
        let db = Database::from_file(&path).expect("cp1252 loads");
        assert_eq!(db.messages[0].signals[0].unit, "\u{b0}C");
        std::fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn missing_file_is_an_io_error() {
        let path = std::path::Path::new("/nonexistent/dir/x.dbc");
        let error = Database::from_file(path).expect_err("missing");
        assert!(matches!(&error, DbcLoadError::Io { path: p, .. } if p == path));
        assert!(error.to_string().contains("/nonexistent/dir/x.dbc"), "{error}");
    }
}
