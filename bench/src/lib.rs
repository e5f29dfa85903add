//! The bench wiring around the physics: the configuration ([`config`]) and the one builder
//! call that turns it into a bench ([`build`]); the protocol bindings behind one trait
//! ([`protocol`]: the reference protocol by name; [`mapping`]: any DBC plus a TOML
//! mapping); the one signal catalogue every consumer reads ([`signals`]); the sensors
//! ([`sensors`]), the command watchdog ([`watchdog`]), the fault scenario ([`faults`]), the
//! flight-computer stand-in ([`standin`]) and the [`hil_core::BenchSystem`] that wires them
//! to the mechanics ([`system`]).
#![deny(missing_docs, missing_debug_implementations)]

pub mod build;
pub mod config;
pub mod faults;
pub mod mapping;
pub mod metrics;
pub mod profile_file;
pub mod protocol;
pub mod run_limits;
pub mod schema;
pub mod sensors;
pub mod signals;
pub mod standin;
pub mod system;
pub mod watchdog;
