//! Measurements on the state: box counting P(m) and the index of dispersion (docs/model.md 7),
//! special functions for their reference distributions, and Lyapunov exponents (docs/model.md 2).

pub mod boxcount;
pub mod lyapunov;
pub mod special;

pub use boxcount::{BoxGrid, Dispersion, Histogram};
