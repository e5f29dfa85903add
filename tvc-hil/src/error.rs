//! Why a command could not start or finish.

use bench::config::ConfigError;
use thiserror::Error;

/// Why a run could not start or finish.
#[derive(Debug, Error)]
pub enum AppError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bad command-line value.
    #[error("{0}")]
    Usage(String),
    /// Bad DBC.
    #[error("{path}: {source}")]
    Dbc {
        /// File.
        path: String,
        /// Why.
        source: can_protocol::DbcLoadError,
    },
    /// The configuration makes no bench.
    #[error(transparent)]
    Build(#[from] bench::build::BuildError),
    /// The bus could not be opened.
    #[error(transparent)]
    Bus(#[from] hil_core::BusError),
    /// Writing outputs failed.
    #[error("{0}")]
    Output(String),
    /// The report could not be made.
    #[error(transparent)]
    Report(#[from] report::ReportError),
}
