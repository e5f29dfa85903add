//! The bench's CAN protocol: a runtime codec for any DBC file, plus the E2E
//! protection (alive counter and CRC-8 SAE J1850) used by the reference protocol
//! in `dbc/tvc_bench.dbc`.
//!
//! The DBC is parsed once, at start-up, with the `can-dbc` crate into [`Database`];
//! encoding and decoding then work on fixed-size [`Frame`]s and caller-provided
//! slices, so they never allocate and can run on the real-time thread.
#![deny(missing_docs, missing_debug_implementations)]

mod bits;
pub mod crc;
pub mod dbc;
pub mod e2e;
pub mod frame;

pub use crc::{crc8_sae_j1850, Crc8, Crc8Params};
pub use dbc::{ByteOrder, Database, DbcLoadError, MessageDef, SignalDef, SkippedMessage, ValueType};
pub use e2e::{DataIdMode, E2eDef, E2eError, E2eLayout, E2eReceiver, E2eSender};
pub use frame::{CanId, Frame, FrameError, MAX_DATA_LEN};

/// The reference protocol's DBC, embedded so the binary runs without any file.
pub const TVC_BENCH_DBC: &str = include_str!("../dbc/tvc_bench.dbc");
