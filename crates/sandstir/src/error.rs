//! One error type for the whole engine.
//!
//! Every variant says which invariant broke and carries the numbers, so that a message such as
//! "collisions.restitution = 1.3 is outside [0, 1]" reaches the user unchanged through the CLI
//! and the Python bindings.

use std::fmt;

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in sandstir's core.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scene parameter is outside its valid range.
    #[error("{field} = {value} is invalid: {expected}")]
    Parameter {
        /// Dotted scene key, e.g. `collisions.restitution`.
        field: String,
        /// The offending value as the user wrote it.
        value: String,
        /// What would be valid, e.g. "must lie in [0, 1]".
        expected: String,
    },
    /// Two parameters are individually valid but cannot be used together.
    #[error("{0}")]
    Inconsistent(String),
    /// The scene text could not be parsed (TOML syntax, wrong type, unknown key).
    #[error("scene: {0}")]
    Scene(String),
    /// The time step breaks a hard limit of the scheme.
    #[error("run.dt = {dt} breaks a limit: {limit}")]
    TimeStep {
        /// The time step that was asked for.
        dt: f64,
        /// Which limit, by how much, and what to do.
        limit: String,
    },
    /// A gridded flow's data is unusable (shapes, values, grid, frame times), or its file
    /// cannot be read; the message names the source and what is wrong where.
    #[error("flow field {0}")]
    Field(String),
    /// The state handed to the engine is unusable (wrong length, NaN, outside the box).
    #[error("state: {0}")]
    State(String),
    /// The simulation stopped on a collapse diagnostic (docs/model.md 8.3) instead of continuing
    /// with meaningless numbers.
    #[error("inelastic collapse at t = {t}: {detail}")]
    Collapse {
        /// Simulated time at which the diagnostic fired.
        t: f64,
        /// What was observed and what to change.
        detail: String,
    },
}

impl Error {
    /// Shorthand for [`Error::Parameter`].
    pub fn param(field: &str, value: impl fmt::Display, expected: impl Into<String>) -> Self {
        Error::Parameter { field: field.to_owned(), value: value.to_string(), expected: expected.into() }
    }
}
