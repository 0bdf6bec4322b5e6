//! Rust enums by the names their serde derive gives them (kebab-case), so the
//! Python strings always match the TOML/JSON spelling of the crates.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Parses `name` as a `T`; `what` and `expected` go into the error message.
pub(crate) fn parse<T: DeserializeOwned>(what: &str, expected: &str, name: &str) -> PyResult<T> {
    serde_json::from_value(serde_json::Value::String(name.to_owned()))
        .map_err(|_| PyValueError::new_err(format!("unknown {what} {name:?}: expected {expected}")))
}

/// The serde name of a unit variant.
pub(crate) fn of<T: Serialize + std::fmt::Debug>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        _ => format!("{value:?}"),
    }
}
