//! Free flight: dx/dt = v, dv/dt = -(v - u(x, t))/tau between collision steps (docs/model.md 1).
//!
//! Exponential schemes solve the drag exactly with the fluid velocity frozen ([`Scheme::Exp1`],
//! first order) or corrected by a second stage ([`Scheme::Etd2`], Cox–Matthews ETDRK2, second
//! order, the default). Both are L-stable with correct tracer limits, so h/tau may be anything.
//! Explicit Euler and RK4 are kept as reference schemes (stable only for h/tau < 2 and 2.785).
//! Tracers (tau = 0) have their own path without velocity state, and so do particles without
//! drag (tau = inf), which fly ballistically whatever the flow.
//!
//! Steps never straddle a discontinuity of the flow: [`advance`] splits a step at every switch
//! it contains (docs/model.md 1.3); the free flight is an ODE, so composing sub-steps is exact.

mod kernels;
mod schemes;

pub use schemes::{Coefficients, etd2_one, exp1_one};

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
    let end = t0 + h;
    let mut t = t0;
    if split_at_switches {
        loop {
            let s = flow.next_switch(t);
            // A sub-step shorter than 1e-9 h is rounding noise of a step that ends on a switch.
            if s < end - 1e-9 * h {
                substep(p, flow, t, s - t, drag, scheme, &NoHook);
                t = s;
            } else {
                break;
            }
        }
    }
    if end - t > 0.0 {
        substep(p, flow, t, end - t, drag, scheme, hook);
    } else if H::ACTIVE {
        // Nothing left to fly (a zero-length step): the hook still sees every position.
        hook_only(p, hook);
    }
}

/// Hands every block to `hook` without moving the particles.
fn hook_only<H: Hook>(p: &Particles, hook: &H) {
    let ranges = hook.ranges().max(1);
    let len = p.len().div_ceil(ranges).max(1);
    for (q, (x, y)) in p.x.chunks(len).zip(p.y.chunks(len)).enumerate() {
        for (b, (x, y)) in x.chunks(kernels::BLOCK).zip(y.chunks(kernels::BLOCK)).enumerate() {
            hook.block(q, q * len + b * kernels::BLOCK, x, y);
        }
    }
}

/// One sub-step that does not contain a switch. The phase comes from its midpoint.
fn substep<F: Flow, H: Hook>(
    p: &mut Particles,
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
    let (l, inv) = (p.length, 1.0 / p.length);
    match drag {
        Drag::Free => schemes::ballistic(p, h, l, inv, hook),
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
                    &mut heun,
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
