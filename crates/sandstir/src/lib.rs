//! # sandstir
//!
//! Heavy grains in a two-dimensional periodic box, dragged by a prescribed chaotic flow and
//! colliding inelastically, simulated by Direct Simulation Monte Carlo: a free-flight step of
//! the Stokes-drag equations, then a collision step (Lie splitting). The model is that of
//! López & Puglisi, "Sand stirred by chaotic advection"; `docs/model.md` (shipped with the project)
//! fixes every equation and open choice, and the module docs cite its sections.
//!
//! Layout, following the physics:
//! - [`particles`]: the particles' positions, velocities and collision times, as columns;
//! - [`flow`]: prescribed fluid velocities (sine flow, cellular flow, still, uniform);
//! - [`flight`]: free-flight integrators (EXP1, ETD2, tracer and ballistic paths, references);
//! - [`cells`]: the counting-sort cell grid that collisions search;
//! - [`collide`]: the binary collision rule and the three collision models;
//! - [`analysis`]: box counting P(m), the index of dispersion, Lyapunov exponents;
//! - [`scene`]: the serde scene description, its defaults and validation;
//! - [`sim`]: the simulation of a scene: its particles, plan and engine, the bookkeeping and
//!   the run loop.
#![warn(missing_docs)]

pub mod analysis;
pub mod cells;
pub mod collide;
pub mod error;
pub mod fastmath;
pub mod flight;
pub mod flow;
pub mod particles;
pub mod rng;
pub mod scene;
pub mod sim;

pub use error::{Error, Result};
