//! Free flight: dx/dt = v, dv/dt = -(v - u(x, t))/tau between collision steps (docs/model.md 1).
//!
//! Exponential schemes solve the drag exactly with the fluid velocity frozen ([`Scheme::Exp1`],
//! first order) or corrected by a second stage ([`Scheme::Etd2`], Cox–Matthews ETDRK2, second
//! order, the default), or by four more stages ([`Scheme::Etd4`], Hochbruck–Ostermann's
//! fourth-order exponential Runge–Kutta). All three are L-stable with correct tracer limits, so
//! h/tau may be anything.
//! Explicit Euler and RK4 are kept as reference schemes (stable only for h/tau < 2 and 2.785).
//! Tracers (tau = 0) have their own path without velocity state, and so do particles without
//! drag (tau = inf), which fly ballistically whatever the flow.
//!
//! Steps never straddle a discontinuity of the flow: [`advance`] splits a step at every switch
//! it contains (docs/model.md 1.3); the free flight is an ODE, so composing sub-steps is exact.

mod kernels;
mod schemes;

use kernels::Cols;
use std::ops::Range;

pub use schemes::{Coefficients, Etd4Coefficients, Weight, etd2_one, etd4_one, exp1_one, tracer_etd4_one};

use crate::flow::{Field, Flow};
use crate::particles::Particles;
use serde::{Deserialize, Serialize};

/// Free-flight integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// Explicit Euler (reference only; first order, unstable for h/tau > 2).
    Euler,
    /// Classical Runge–Kutta 4 (reference only; unstable for h/tau > 2.785).
    Rk4,
    /// Exact step with the fluid velocity frozen at the start (exponential Euler, first order).
    Exp1,
    /// Second-order exponential Runge–Kutta (ETDRK2), the default.
    #[default]
    Etd2,
    /// Fourth-order exponential Runge–Kutta (Hochbruck–Ostermann, five stages): stable for any
    /// h/tau like ETD2, exact for a uniform flow, fourth order in h for every tau
    /// (docs/model.md 1.2.1).
    Etd4,
}

impl Scheme {
    /// The scheme's name as scenes spell it (`drag.scheme`).
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Euler => "euler",
            Scheme::Rk4 => "rk4",
            Scheme::Exp1 => "exp1",
            Scheme::Etd2 => "etd2",
            Scheme::Etd4 => "etd4",
        }
    }
}

/// How particles couple to the fluid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drag {
    /// tau = 0: particles move with the fluid; no velocity state.
    Tracer,
    /// Stokes drag with response time tau > 0.
    Stokes(f64),
    /// tau = inf: no coupling to the fluid; ballistic flight.
    Free,
}

impl Drag {
    /// From a response time tau in [0, inf].
    pub fn from_tau(tau: f64) -> Drag {
        if tau == 0.0 {
            Drag::Tracer
        } else if tau.is_infinite() {
            Drag::Free
        } else {
            Drag::Stokes(tau)
        }
    }
}

/// Work run on each block of particles right after the block's free flight, while its new
/// positions are still in the L1 cache: collision models count particles into cells here,
/// which saves a pass over the positions.
pub trait Hook: Sync {
    /// Whether there is any work; the plain loops run when there is none.
    const ACTIVE: bool = true;
    /// Number of contiguous ranges the particles are split into: range q holds the slots
    /// `q * ceil(N / ranges) ..` and is run by one task, which hands its blocks over in order.
    fn ranges(&self) -> usize;
    /// Called once per block with the block's first slot and its new positions.
    fn block(&self, range: usize, first: usize, x: &[f64], y: &[f64]);
}

/// No work after the flight.
#[derive(Clone, Copy, Debug)]
pub struct NoHook;

impl Hook for NoHook {
    const ACTIVE: bool = false;
    fn ranges(&self) -> usize {
        1
    }
    fn block(&self, _: usize, _: usize, _: &[f64], _: &[f64]) {}
}

/// Advances every particle over [t0, t0 + h], splitting the interval at flow switches when
/// `split_at_switches` is set (always, in the engine; the option exists to show the order loss
/// of straddling steps in a test, docs/model.md T1.4).
pub fn advance<F: Flow>(
    p: &mut Particles,
    flow: &F,
    t0: f64,
    h: f64,
    drag: Drag,
    scheme: Scheme,
    split_at_switches: bool,
) {
    advance_with(p, flow, t0, h, drag, scheme, split_at_switches, &NoHook);
}

/// [`advance`], with `hook` run on every block after the last sub-step (the one that ends at
/// t0 + h), so that it sees the final positions.
///
/// Particles with added mass (`flow.added_mass()` = beta != 0) get their velocity kicked by
/// beta (u_after - u_before) at every jump of the flow (docs/model.md 1.7), after the sub-step
/// that ends there; a jump at the very end of the step is kicked at the end of this step, so
/// a record or snapshot at a switch holds the velocity just after it.
#[allow(clippy::too_many_arguments)] // the flight's parameters plus the hook
pub fn advance_with<F: Flow, H: Hook>(
    p: &mut Particles,
    flow: &F,
    t0: f64,
    h: f64,
    drag: Drag,
    scheme: Scheme,
    split_at_switches: bool,
    hook: &H,
) {
    let n = p.len();
    advance_slots(p, 0..n, flow, t0, h, drag, scheme, split_at_switches, hook);
}

/// [`advance_with`] for the slots `range` only: one species of a mixture, whose slots are
/// contiguous (docs/model.md 3.8). The hook sees slots counted from `range.start`.
#[allow(clippy::too_many_arguments)] // the flight's parameters plus the slots and the hook
pub(crate) fn advance_slots<F: Flow, H: Hook>(
    p: &mut Particles,
    range: Range<usize>,
    flow: &F,
    t0: f64,
    h: f64,
    drag: Drag,
    scheme: Scheme,
    split_at_switches: bool,
    hook: &H,
) {
    let length = p.length;
    let mut cols = Cols::of(p, range);
    let beta = flow.added_mass();
    let kicks = beta != 0.0 && matches!(drag, Drag::Stokes(_)) && !cols.is_empty();
    pieces(flow, t0, h, split_at_switches, |piece| match piece {
        Piece::Fly { t, h, last: false } => substep(&mut cols, length, flow, t, h, drag, scheme, &NoHook),
        Piece::Fly { t, h, last: true } => substep(&mut cols, length, flow, t, h, drag, scheme, hook),
        Piece::Rest if H::ACTIVE => hook_only(&cols, hook),
        Piece::Rest => {}
        Piece::Switch(s) if kicks => {
            if let Some((before, after)) = flow.jump(s) {
                schemes::kick(&mut cols, &before, &after, beta);
            }
        }
        Piece::Switch(_) => {}
    });
}

/// A piece of a step, in the order [`pieces`] hands them out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Piece {
    /// Free flight over [t, t + h], an interval without a switch; `last` for the piece that
    /// ends the step.
    Fly {
        /// Start of the piece.
        t: f64,
        /// Its length.
        h: f64,
        /// Whether it ends the step.
        last: bool,
    },
    /// Nothing to fly: a zero-length step (a hook still sees every position).
    Rest,
    /// The flow switches at this time, which the particles have just reached.
    Switch(f64),
}

/// Cuts [t0, t0 + h] at the flow's switches (when `split`) and calls `each` for every piece in
/// time order. Pieces shorter than 1e-9 h are rounding noise of a step that ends on a switch;
/// a switch that close to the end of the step is handed out last (after the last flight or
/// [`Piece::Rest`]) exactly when `flow.next_switch` counts it as behind the step's end, so that
/// consecutive steps hand out every switch exactly once. `flight::advance` and the Lyapunov
/// driver share this one rule.
#[inline]
pub(crate) fn pieces<F: Flow>(flow: &F, t0: f64, h: f64, split: bool, mut each: impl FnMut(Piece)) {
    let end = t0 + h;
    let mut t = t0;
    let mut ahead = f64::INFINITY;
    if split {
        loop {
            let s = flow.next_switch(t);
            if s < end - 1e-9 * h {
                each(Piece::Fly { t, h: s - t, last: false });
                each(Piece::Switch(s));
                t = s;
            } else {
                ahead = s;
                break;
            }
        }
    }
    if end - t > 0.0 {
        each(Piece::Fly { t, h: end - t, last: true });
    } else {
        each(Piece::Rest);
    }
    if ahead.is_finite() && flow.next_switch(end) != ahead {
        each(Piece::Switch(ahead));
    }
}

/// Hands every block to `hook` without moving the particles.
fn hook_only<H: Hook>(p: &Cols<'_>, hook: &H) {
    let ranges = hook.ranges().max(1);
    let len = p.len().div_ceil(ranges).max(1);
    for (q, (x, y)) in p.x.chunks(len).zip(p.y.chunks(len)).enumerate() {
        for (b, (x, y)) in x.chunks(kernels::BLOCK).zip(y.chunks(kernels::BLOCK)).enumerate() {
            hook.block(q, q * len + b * kernels::BLOCK, x, y);
        }
    }
}

/// One sub-step that does not contain a switch. The phase comes from its midpoint.
#[allow(clippy::too_many_arguments)] // the flight's parameters plus the box side and the hook
fn substep<F: Flow, H: Hook>(
    p: &mut Cols<'_>,
    length: f64,
    flow: &F,
    t: f64,
    h: f64,
    drag: Drag,
    scheme: Scheme,
    hook: &H,
) {
    if p.is_empty() {
        return;
    }
    let mid = t + 0.5 * h;
    let (l, inv) = (length, 1.0 / length);
    match drag {
        Drag::Free => match flow.free_acceleration() {
            [0.0, 0.0] => schemes::ballistic(p, h, l, inv, hook),
            g => schemes::free_fall(p, g, h, l, inv, hook),
        },
        Drag::Tracer => {
            let f0 = flow.field(t, mid);
            match scheme {
                Scheme::Euler | Scheme::Exp1 => schemes::tracer_euler(p, &f0, h, l, inv, hook),
                Scheme::Etd2 => {
                    let f1 = flow.field(t + h, mid);
                    if f0.tracer_velocity_constant(&f1) {
                        // Heun's x + h/2 (u0 + u1) with u1 = u0: the same bits as x + h u0
                        // (halving and doubling are exact), at one field evaluation.
                        schemes::tracer_euler(p, &f0, h, l, inv, hook)
                    } else {
                        schemes::tracer_heun(p, &f0, &f1, h, l, inv, hook)
                    }
                }
                Scheme::Rk4 => {
                    let fm = flow.field(mid, mid);
                    schemes::tracer_rk4(p, &f0, &fm, &flow.field(t + h, mid), h, l, inv, hook)
                }
                Scheme::Etd4 => {
                    let f1 = flow.field(t + h, mid);
                    if f0.tracer_velocity_constant(&f1) {
                        // Every stage sees the same velocity: x + h u0 is the scheme's exact
                        // result (its weights sum to h), at one evaluation instead of five.
                        schemes::tracer_euler(p, &f0, h, l, inv, hook)
                    } else {
                        schemes::tracer_etd4(p, &f0, &flow.field(mid, mid), &f1, h, l, inv, hook)
                    }
                }
            }
        }
        Drag::Stokes(tau) => {
            let f0 = flow.field(t, mid);
            match scheme {
                Scheme::Euler => schemes::euler(p, &f0, h, tau, l, inv, hook),
                Scheme::Exp1 => schemes::exp1(p, &f0, &Coefficients::new(h, tau), l, inv, hook),
                Scheme::Etd2 => {
                    let f1 = flow.field(t + h, mid);
                    schemes::etd2(p, &f0, &f1, &Coefficients::new(h, tau), l, inv, hook)
                }
                Scheme::Rk4 => {
                    let fm = flow.field(mid, mid);
                    schemes::rk4(p, &f0, &fm, &flow.field(t + h, mid), h, tau, l, inv, hook)
                }
                Scheme::Etd4 => {
                    let (fm, f1) = (flow.field(mid, mid), flow.field(t + h, mid));
                    schemes::etd4(p, &f0, &fm, &f1, &schemes::Etd4Coefficients::new(h, tau), l, inv, hook)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::{Amplitude, Cellular, Sine};
    use crate::rng::{Purpose, stream};

    fn tracers(n: usize) -> Particles {
        let mut r = stream(2, Purpose::Analysis, 0, 0);
        let mut p = Particles { length: 1.0, ..Default::default() };
        for i in 0..n {
            p.x.push(r.uniform());
            p.y.push(r.uniform());
            p.id.push(i as u32);
        }
        p
    }

    /// Tracers in the sine flow take the one-evaluation path under ETD2, which must give
    /// Heun's bits; in both halves of the period and across a switch (where the step is split
    /// and the two sub-steps see different fields). The cellular flow is not a shear: it keeps
    /// Heun, and Euler's result differs from it (so the comparison can fail).
    #[test]
    fn one_evaluation_tracer_path_gives_heuns_bits() {
        let flow = Sine::new(1.3, 2.0, 1.0, Amplitude::Paper);
        let h = 0.037;
        for t0 in [0.1, 0.98, 1.5, 1.99] {
            let mut fast = tracers(1000);
            advance(&mut fast, &flow, t0, h, Drag::Tracer, Scheme::Etd2, true);
            let mut heun = tracers(1000);
            let mut t = t0;
            let end = t0 + h;
            while t < end {
                let s = flow.next_switch(t).min(end);
                let (l, inv) = (heun.length, 1.0 / heun.length);
                let mid = t + 0.5 * (s - t);
                schemes::tracer_heun(
                    &mut Cols::of(&mut heun, 0..1000),
                    &flow.field(t, mid),
                    &flow.field(s, mid),
                    s - t,
                    l,
                    inv,
                    &NoHook,
                );
                t = s;
            }
            assert!(fast.x.iter().zip(&heun.x).all(|(a, b)| a.to_bits() == b.to_bits()), "t0 = {t0}");
            assert!(fast.y.iter().zip(&heun.y).all(|(a, b)| a.to_bits() == b.to_bits()), "t0 = {t0}");
        }
        let cell = Cellular { speed: 1.0, cells: 2, oscillation: 0.0, omega: 0.0, length: 1.0 };
        let (mut a, mut b) = (tracers(1000), tracers(1000));
        advance(&mut a, &cell, 0.0, 0.05, Drag::Tracer, Scheme::Etd2, true);
        advance(&mut b, &cell, 0.0, 0.05, Drag::Tracer, Scheme::Exp1, true);
        assert_ne!(a.x, b.x);
    }
}
