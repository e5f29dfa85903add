//! The bench wiring around the physics: the configuration ([`config`]), the protocol
//! bindings ([`protocol`]: the reference protocol by name; [`mapping`]: any DBC plus a TOML
//! mapping), the fault scenario ([`faults`]), the flight-computer stand-in ([`standin`]) and
//! the [`hil_core::BenchSystem`] that wires them to the mechanics ([`system`]).
#![deny(missing_docs, missing_debug_implementations)]

pub mod config;
pub mod faults;
pub mod mapping;
pub mod protocol;
pub mod standin;
pub mod system;
