//! The checks every record uses, and the error they give: the field and why.

use thiserror::Error;

/// A parameter that cannot be used, with the dotted path of its field.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{field}: {reason}")]
pub struct ParamError {
    /// Dotted field path, e.g. `motor.rotor_inertia_kg_m2`.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl ParamError {
    /// An error on `field`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        ParamError { field: field.into(), reason: reason.into() }
    }
    /// The same error with `prefix.` in front of its field path.
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = format!("{prefix}.{}", self.field);
        self
    }
}

/// The declared ranges of a record (its `#[garde(range(..))]` attributes, which are also the
/// minimum and maximum of the config's JSON Schema): the first value outside its range, by
/// its dotted path (`a[1].b`) and with the bound it broke.
pub fn ranges<T: garde::Validate<Context = ()>>(record: &T) -> Result<(), ParamError> {
    match record.validate() {
        Ok(()) => Ok(()),
        Err(report) => {
            let (path, error) = report.iter().next().expect("a garde report holds at least one error");
            let message = error.message();
            let reason = if let Some(min) = message.strip_prefix("lower than ") {
                format!("must be at least {}", bound(min))
            } else if let Some(max) = message.strip_prefix("greater than ") {
                format!("must be at most {}", bound(max))
            } else if let Some(min) = message.strip_prefix("length is lower than ") {
                format!("must hold at least {min} items")
            } else if let Some(max) = message.strip_prefix("length is greater than ") {
                format!("must hold at most {max} items")
            } else {
                message.to_string()
            };
            Err(ParamError::new(path.to_string(), reason))
        }
    }
}

/// A bound as garde writes it (`0.0000001`, `100000`), in the notation of the configs
/// (`1e-7`, `1e5`) where that is shorter.
fn bound(text: &str) -> String {
    match text.parse::<f64>() {
        Ok(v) if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) => format!("{v:e}"),
        _ => text.to_string(),
    }
}

pub(crate) fn positive(field: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("must be a positive finite number, got {value}")))
    }
}

pub(crate) fn only_level(field: &str, level: u8, implemented: &[u8]) -> Result<(), ParamError> {
    if implemented.contains(&level) {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("level {level} is not available; implemented levels: {implemented:?}")))
    }
}

/// A parameter that a level needs.
pub(crate) fn required<T>(field: &str, value: Option<T>, level: u8) -> Result<T, ParamError> {
    value.ok_or_else(|| ParamError::new(field, format!("is required by level {level}")))
}

pub(crate) fn share(field: &str, value: f64) -> Result<(), ParamError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("must be in [0, 1], got {value}")))
    }
}

/// A finite value: the declared ranges let a NaN through (it compares false with both bounds).
pub(crate) fn finite(field: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("must be a finite number, got {value}")))
    }
}

pub(crate) fn non_negative(field: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(field, format!("must be a finite number >= 0, got {value}")))
    }
}
