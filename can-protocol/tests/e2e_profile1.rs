//! E2E in the style of AUTOSAR profile 1 against an independent implementation.
//!
//! Every expected frame below was protected by the `autosar-e2e` Python package
//! (`e2e.p01.e2e_p01_protect`) over payloads cantools encoded from the example board's DBC
//! (`configs/boards/acme-ema-fd.dbc`); `tests/data/gen_e2e_p1_vectors.py` writes them.

use can_protocol::{Crc8, DataIdMode, Database, E2eError, E2eLayout, E2eReceiver, E2eSender, Frame, MessageDef};

include!("data/e2e_p1_vectors.rs");

fn board_dbc() -> Database {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/boards/acme-ema-fd.dbc");
    Database::from_file(&path).expect("the example board's DBC loads")
}

/// `message` protected as profile 1 with this data ID and mode.
fn profile1(db: &Database, message: &str, data_id: u16, mode: DataIdMode) -> MessageDef {
    let mut m = db.message(message).expect("message").clone();
    let layout = E2eLayout {
        counter: "AliveCnt",
        crc: "Chk",
        data_id,
        data_id_mode: mode,
        data_id_nibble: (mode == DataIdMode::Nibble).then_some("DataIdNib"),
        counter_modulus: Some(15),
        crc_algorithm: Crc8::AUTOSAR_P1,
    };
    m.e2e = Some(layout.resolve(&m).expect("a valid profile-1 layout"));
    m
}

#[test]
fn sealed_frames_equal_autosar_e2e_for_every_data_id_mode() {
    let db = board_dbc();
    assert_eq!(P1_VECTORS.len(), 7);
    for (name, data_id, mode, payload, expected) in P1_VECTORS {
        let m = profile1(&db, name, *data_id, *mode);
        let mut sender = E2eSender::default();
        let mut receiver = E2eReceiver::new(1);
        for (k, want) in expected.iter().enumerate() {
            let mut frame = Frame::new(m.id, payload).expect("frame");
            sender.seal(&m, &mut frame);
            assert_eq!(frame.data(), *want, "{name} {mode:?} counter {k}");
            assert_eq!(receiver.check(&m, &frame), Ok(()), "{name} {mode:?} counter {k}");
        }
        // ... and the counter wraps 14 -> 0 (15 values), accepted as one step.
        let mut frame = Frame::new(m.id, payload).expect("frame");
        sender.seal(&m, &mut frame);
        assert_eq!(frame.data(), expected[0], "{name} {mode:?} after the wrap");
        assert_eq!(receiver.check(&m, &frame), Ok(()));
    }
}

#[test]
fn frames_of_another_data_id_or_mode_are_refused() {
    let db = board_dbc();
    for (name, data_id, mode, payload, expected) in P1_VECTORS {
        let ours = profile1(&db, name, *data_id, *mode);
        let frame = Frame::new(ours.id, expected[3]).expect("frame");
        // Another data ID: in nibble mode a different high nibble only shows in the nibble
        // signal (the CRC covers the low byte), so it is refused as a wrong data ID.
        let other_high = profile1(&db, name, data_id ^ 0x100, *mode);
        let got = E2eReceiver::new(1).check(&other_high, &frame);
        match mode {
            DataIdMode::Nibble => {
                assert_eq!(got, Err(E2eError::WrongDataId { expected: 0x0, found: 0x1 }), "{name} {mode:?}")
            }
            // The low byte alone: the high byte is not covered.
            DataIdMode::Low => assert_eq!(got, Ok(()), "{name} {mode:?}"),
            // Counter 3 is odd: the alternating mode covers the high byte for it.
            DataIdMode::Both | DataIdMode::Alternating => {
                assert!(matches!(got, Err(E2eError::BadCrc { .. })), "{name} {mode:?}: {got:?}")
            }
        }
        let other_low = profile1(&db, name, data_id ^ 0x001, *mode);
        let got = E2eReceiver::new(1).check(&other_low, &frame);
        if *mode == DataIdMode::Alternating {
            assert_eq!(got, Ok(()), "{name}: an odd counter covers the high byte only");
        } else {
            assert!(matches!(got, Err(E2eError::BadCrc { .. })), "{name} {mode:?}: {got:?}");
        }
        // The reference protocol's CRC (init and final XOR 0xFF) does not accept it either.
        let mut j1850 = ours.clone();
        j1850.e2e = j1850.e2e.map(|e| can_protocol::E2eDef { crc: Crc8::SAE_J1850, ..e });
        assert!(matches!(E2eReceiver::new(1).check(&j1850, &frame), Err(E2eError::BadCrc { .. })));
        let _ = payload;
    }
}

#[test]
fn counter_fifteen_is_invalid_in_profile_1() {
    let db = board_dbc();
    let m = profile1(&db, "ACT_DEMAND", 0x1A5, DataIdMode::Nibble);
    let e2e = m.e2e.expect("protected");
    let mut receiver = E2eReceiver::new(2);
    let (_, _, _, payload, expected) = P1_VECTORS[3];
    assert_eq!(receiver.check(&m, &Frame::new(m.id, expected[14]).unwrap()), Ok(()));
    // Counter 15 with a CRC that is right for it: refused as a counter no sender sends.
    let mut frame = Frame::new(m.id, payload).unwrap();
    let counter = &m.signals[e2e.counter_signal];
    counter.encode_raw(frame.data_mut(), 15);
    m.signals[e2e.data_id_nibble_signal.unwrap()].encode_raw(frame.data_mut(), 0x1);
    let crc = e2e.compute_crc(&frame, 15);
    m.signals[e2e.crc_signal].encode_raw(frame.data_mut(), u64::from(crc));
    assert_eq!(receiver.check(&m, &frame), Err(E2eError::InvalidCounter(15)));
    // The state is untouched: 14 -> 0 is still one step.
    assert_eq!(receiver.check(&m, &Frame::new(m.id, expected[0]).unwrap()), Ok(()));
}

#[test]
fn layouts_that_cannot_work_are_refused_with_a_reason() {
    let db = board_dbc();
    let m = db.message("ACT_DEMAND").unwrap();
    let base = E2eLayout {
        counter: "AliveCnt",
        crc: "Chk",
        data_id: 0x1A5,
        data_id_mode: DataIdMode::Both,
        data_id_nibble: None,
        counter_modulus: Some(15),
        crc_algorithm: Crc8::AUTOSAR_P1,
    };
    let refused = |layout: E2eLayout, needle: &str| {
        let err = layout.resolve(m).expect_err(needle);
        assert!(err.contains(needle), "{err:?} should mention {needle:?}");
    };
    refused(E2eLayout { counter: "Nope", ..base }, "Nope is not a signal");
    refused(E2eLayout { crc: "TqDemAxisA", ..base }, "unsigned 8-bit");
    refused(E2eLayout { counter: "TqDemAxisA", ..base }, "must be unsigned");
    refused(E2eLayout { counter_modulus: Some(17), ..base }, "does not fit");
    refused(E2eLayout { counter_modulus: Some(1), ..base }, "does not fit");
    refused(E2eLayout { crc: "AliveCnt", ..base }, "same signal");
    refused(E2eLayout { data_id_mode: DataIdMode::Nibble, ..base }, "needs the data ID nibble");
    refused(E2eLayout { data_id_nibble: Some("DataIdNib"), ..base }, "needs data ID mode");
    refused(E2eLayout { data_id_mode: DataIdMode::Nibble, data_id_nibble: Some("BoardMode"), ..base }, "4-bit signal");
    refused(
        E2eLayout { data_id_mode: DataIdMode::Nibble, data_id_nibble: Some("DataIdNib"), data_id: 0x31A5, ..base },
        "does not fit nibble mode",
    );
}

#[test]
fn the_board_dbc_is_fd_with_extended_ids() {
    let db = board_dbc();
    for (name, fd, len) in [("ACT_DEMAND", true, 12), ("ACT_FEEDBACK", true, 64), ("ACT_STATUS_SLOW", false, 8)] {
        let m = db.message(name).unwrap();
        assert!(matches!(m.id, can_protocol::CanId::Extended(_)), "{name}");
        assert_eq!((m.fd, m.len), (fd, len), "{name}");
        let frame = m.new_frame();
        assert_eq!((frame.is_fd(), frame.is_brs()), (fd, fd), "{name}: FD frames switch bit rate by default");
        // Without a mapping no message is protected: the signals are not named Counter/CRC.
        assert!(m.e2e.is_none(), "{name}");
    }
}
