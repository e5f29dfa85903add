//! The tvc-hil bench: the gimballed engine on its test stand ([`stand`]) or on the vehicle
//! multibody model ([`vehicle`], with [`slosh`] tables and [`aero`] tables), moved by
//! two EMAs (`ema-models`), wired to the CAN protocol ([`protocol`]) as a
//! [`hil_core::BenchSystem`] ([`bench`]), configured from TOML ([`config`]), and
//! the `tvc-hil` command line that runs it ([`app`]).
#![deny(missing_docs, missing_debug_implementations)]

pub mod aero;
pub mod app;
pub mod bench;
pub mod config;
pub mod cyclictest;
pub mod faults;
pub mod latency;
pub mod machine;
pub mod mapping;
pub mod protocol;
pub mod report;
pub mod slosh;
pub mod stand;
pub mod standin;
pub mod vehicle;
