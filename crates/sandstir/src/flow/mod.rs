//! Prescribed fluid velocity fields u(x, t) on the periodic box (docs/model.md 1.3, 1.6, 2).
//!
//! A [`Flow`] hands out, for one time step, a frozen [`Field`]: the velocity at a fixed time
//! and flow phase. Piecewise-in-time flows (the sine flow) take their phase from the *interval*
//! of the step, never from an instant at its end (docs/model.md 1.3, item 2), so every stage of a
//! multi-stage scheme sees the same phase.

mod cellular;
pub mod gridded;
mod maxey_riley;
mod sine;
mod still;
mod uniform;

pub use cellular::Cellular;
pub use gridded::{Gridded, GriddedField, GriddedK};
pub use maxey_riley::{MaxeyRiley, Target};
pub use sine::{Amplitude, Sine, SineField};
pub use still::Still;
pub use uniform::Uniform;

/// A velocity field frozen at one time and phase.
pub trait Field: Clone + Send + Sync {
    /// Fluid velocity at (x, y).
    fn velocity(&self, x: f64, y: f64) -> [f64; 2];
    /// Velocity gradient `g[i][j] = d u_i / d x_j` at (x, y).
    fn gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2];
    /// The fluid's acceleration along its own path, Du/Dt = du/dt + (u . grad) u at (x, y),
    /// exact from the flow's formula (docs/model.md 1.7).
    fn acceleration(&self, x: f64, y: f64) -> [f64; 2];
    /// Its gradient, `g[i][j] = d (Du/Dt)_i / d x_j` (for the Lyapunov tangent map).
    fn acceleration_gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2];
    /// The fluid velocity and Du/Dt together; flows whose two share work (the cellular flow's
    /// sines) compute them at once.
    #[inline(always)]
    fn velocity_and_acceleration(&self, x: f64, y: f64) -> ([f64; 2], [f64; 2]) {
        (self.fluid_velocity(x, y), self.acceleration(x, y))
    }
    /// The fluid's own velocity. It is [`Field::velocity`] for a flow's field; a
    /// [`Target`] answers `velocity` with the velocity its particles relax to, and this with
    /// the fluid's.
    #[inline(always)]
    fn fluid_velocity(&self, x: f64, y: f64) -> [f64; 2] {
        self.velocity(x, y)
    }
    /// The fluid's own velocity gradient (see [`Field::fluid_velocity`]).
    #[inline(always)]
    fn fluid_gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        self.gradient(x, y)
    }
    /// Whether a tracer keeps its velocity along its path while this field and `later` (the
    /// field at a later time of the same step) apply: true for a steady shear, whose
    /// velocity depends only on the coordinate it does not move along. Then every scheme's
    /// tracer step is x + h u(x), exactly, and the flight evaluates the field once.
    fn tracer_velocity_constant(&self, later: &Self) -> bool {
        let _ = later;
        false
    }
    /// Whether [`Field::velocities`] is faster than one [`Field::velocity`] call per point:
    /// the flight loops then stage their kernels over groups of [`GROUP`] particles. False
    /// for the analytic flows, whose per-particle loops the compiler already vectorises.
    const BATCHED: bool = false;
    /// The velocities `(u[k], v[k])` at the points `(x[k], y[k])` (all four slices of one
    /// length), each [`Field::velocity`]'s result to the bit (the default makes the calls).
    #[inline(always)]
    fn velocities(&self, x: &[f64], y: &[f64], u: &mut [f64], v: &mut [f64]) {
        for (((x, y), u), v) in x.iter().zip(y).zip(u.iter_mut()).zip(v.iter_mut()) {
            [*u, *v] = self.velocity(*x, *y);
        }
    }
}

/// Particles per stage of a batched flight kernel ([`Field::BATCHED`]): enough independent
/// evaluations in one [`Field::velocities`] call to hide their latency, few enough that a
/// stage's columns stay in the L1 cache (8 columns of 64 f64 are 4 KiB).
pub const GROUP: usize = 64;

/// A time-dependent velocity field.
pub trait Flow: Send + Sync {
    /// The frozen field type, monomorphised into the flight kernels.
    type Field: Field;
    /// Field at time `t`; `phase_time` is a time strictly inside the current step's interval
    /// (its midpoint) and decides the phase of flows that switch discontinuously.
    fn field(&self, t: f64, phase_time: f64) -> Self::Field;
    /// The first discontinuity of the flow strictly after `t` (`f64::INFINITY` if smooth).
    fn next_switch(&self, t: f64) -> f64;
    /// Largest fluid speed anywhere, at any time.
    fn max_speed(&self) -> f64;
    /// The fields just before and just after the switch at `s`, for flows whose velocity jumps
    /// there (`None`, the default, for continuous flows).
    fn jump(&self, s: f64) -> Option<(Self::Field, Self::Field)> {
        let _ = s;
        None
    }
    /// The added-mass coefficient beta of the particles this flow drives: at a jump of the
    /// fluid velocity their velocity jumps by beta (u_after - u_before) (docs/model.md 1.7).
    /// 0, the default, for the bare flows: heavy grains feel no kick.
    fn added_mass(&self) -> f64 {
        0.0
    }
    /// The acceleration of particles without drag (tau = inf): (1 - beta) g under gravity
    /// (docs/model.md 1.7); zero, the default, for the bare flows.
    fn free_acceleration(&self) -> [f64; 2] {
        [0.0; 2]
    }
}
