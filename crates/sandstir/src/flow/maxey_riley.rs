//! The reduced Maxey–Riley–Gatignol forces as a shifted target velocity (docs/model.md 1.7).
//!
//! dv/dt = (u - v)/tau + beta Du/Dt + (1 - beta) g is the Stokes law dv/dt = (w - v)/tau
//! towards w = u + tau (beta Du/Dt + (1 - beta) g). [`MaxeyRiley`] wraps a flow so that every
//! free-flight scheme, written for the Stokes law, integrates the whole equation: its
//! [`Target`] field answers `velocity` with w and `gradient` with grad w, and keeps the
//! fluid's own velocity for the kick at a jump of the flow (beta (u_after - u_before), applied
//! by the flight at the switch) and for the diagnostics. Heavy grains without gravity
//! (beta = 0, g = 0) never see this wrapper: the engine flies them with the bare flow.

use super::{Field, Flow};

/// A flow driving Maxey–Riley particles with response time tau, added-mass coefficient beta and
/// gravity g (0 < tau < inf for the target; for tau = inf only [`Flow::free_acceleration`]).
#[derive(Clone, Copy, Debug)]
pub struct MaxeyRiley<F> {
    /// The fluid's flow.
    pub flow: F,
    /// beta = 3 rho_f / (rho_f + 2 rho_p), in [0, 3].
    pub beta: f64,
    /// tau beta: the weight of Du/Dt in the target (0 for tau = inf, whose particles have none).
    pub tau_beta: f64,
    /// tau (1 - beta) g: the settling velocity in still fluid (0 for tau = inf).
    pub settling: [f64; 2],
    /// (1 - beta) g: the acceleration of drag-free particles.
    pub free: [f64; 2],
}

impl<F> MaxeyRiley<F> {
    /// Wraps `flow` for particles with response time `tau` (0 < tau <= inf), added-mass
    /// coefficient `beta` and gravity `g`.
    pub fn new(flow: F, tau: f64, beta: f64, g: [f64; 2]) -> Self {
        let free = [(1.0 - beta) * g[0], (1.0 - beta) * g[1]];
        let (tau_beta, settling) =
            if tau.is_finite() { (tau * beta, [tau * free[0], tau * free[1]]) } else { (0.0, [0.0; 2]) };
        MaxeyRiley { flow, beta, tau_beta, settling, free }
    }
}

/// The velocity that Maxey–Riley particles relax to, w = u + tau beta Du/Dt + tau (1 - beta) g,
/// over one frozen fluid field.
#[derive(Clone, Copy, Debug)]
pub struct Target<Fd> {
    fluid: Fd,
    tau_beta: f64,
    settling: [f64; 2],
}

impl<Fd: Field> Field for Target<Fd> {
    #[inline(always)]
    fn velocity(&self, x: f64, y: f64) -> [f64; 2] {
        let (u, a) = self.fluid.velocity_and_acceleration(x, y);
        [u[0] + (self.tau_beta * a[0] + self.settling[0]), u[1] + (self.tau_beta * a[1] + self.settling[1])]
    }
    #[inline(always)]
    fn gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let g = self.fluid.gradient(x, y);
        let a = self.fluid.acceleration_gradient(x, y);
        let k = self.tau_beta;
        [[g[0][0] + k * a[0][0], g[0][1] + k * a[0][1]], [g[1][0] + k * a[1][0], g[1][1] + k * a[1][1]]]
    }
    /// The fluid's, not the target's.
    #[inline(always)]
    fn acceleration(&self, x: f64, y: f64) -> [f64; 2] {
        self.fluid.acceleration(x, y)
    }
    /// The fluid's, not the target's.
    #[inline(always)]
    fn acceleration_gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        self.fluid.acceleration_gradient(x, y)
    }
    #[inline(always)]
    fn velocity_and_acceleration(&self, x: f64, y: f64) -> ([f64; 2], [f64; 2]) {
        self.fluid.velocity_and_acceleration(x, y)
    }
    #[inline(always)]
    fn fluid_velocity(&self, x: f64, y: f64) -> [f64; 2] {
        self.fluid.velocity(x, y)
    }
    #[inline(always)]
    fn fluid_gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        self.fluid.gradient(x, y)
    }
}

impl<F: Flow> Flow for MaxeyRiley<F> {
    type Field = Target<F::Field>;
    #[inline]
    fn field(&self, t: f64, phase_time: f64) -> Self::Field {
        Target { fluid: self.flow.field(t, phase_time), tau_beta: self.tau_beta, settling: self.settling }
    }
    fn next_switch(&self, t: f64) -> f64 {
        self.flow.next_switch(t)
    }
    fn max_speed(&self) -> f64 {
        self.flow.max_speed()
    }
    fn jump(&self, s: f64) -> Option<(Self::Field, Self::Field)> {
        let wrap = |fluid| Target { fluid, tau_beta: self.tau_beta, settling: self.settling };
        self.flow.jump(s).map(|(a, b)| (wrap(a), wrap(b)))
    }
    fn added_mass(&self) -> f64 {
        self.beta
    }
    fn free_acceleration(&self) -> [f64; 2] {
        self.free
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::{Amplitude, Cellular, Sine};
    use crate::rng::{Purpose, stream};

    /// Du/Dt of the cellular flow against central differences of its velocity in time and
    /// space: Du/Dt = (u(x, t + e) - u(x, t - e))/2e + G(x) u with G by differences too. The
    /// differences' truncation error is e^2/6 |u'''| <= e^2/6 U k^3 (k = n pi/L = 2 pi here,
    /// U = 1.3: 3.3e-9 at e = 1e-5 for the space part, and omega^3 b U k scale for time, smaller),
    /// and their rounding about 1e-16 / 1e-5 = 1e-11, times |u| k; 1e-7 is far above both and
    /// far below the size of the terms a wrong sign would leave (of order U^2 k = 10).
    #[test]
    fn cellular_acceleration_is_the_material_derivative() {
        let flow = Cellular { speed: 1.3, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
        let e = 1e-5;
        let mut r = stream(4, Purpose::Analysis, 0, 0);
        let mut worst: f64 = 0.0;
        let mut worst_grad: f64 = 0.0;
        for _ in 0..200 {
            let (t, x, y) = (3.0 * r.uniform(), r.uniform(), r.uniform());
            let f = flow.field(t, t);
            let (up, um) = (flow.field(t + e, t).velocity(x, y), flow.field(t - e, t).velocity(x, y));
            let u = f.velocity(x, y);
            let (uxp, uxm) = (f.velocity(x + e, y), f.velocity(x - e, y));
            let (uyp, uym) = (f.velocity(x, y + e), f.velocity(x, y - e));
            let a = f.acceleration(x, y);
            for i in 0..2 {
                let fd = (up[i] - um[i]) / (2.0 * e)
                    + u[0] * (uxp[i] - uxm[i]) / (2.0 * e)
                    + u[1] * (uyp[i] - uym[i]) / (2.0 * e);
                worst = worst.max((a[i] - fd).abs());
            }
            let (v, a2) = f.velocity_and_acceleration(x, y);
            assert_eq!((v, a2), (u, a), "the fused evaluation gives the same bits");
            // The gradient of Du/Dt against differences of `acceleration` itself.
            let g = f.acceleration_gradient(x, y);
            let cols = [
                (f.acceleration(x + e, y), f.acceleration(x - e, y)),
                (f.acceleration(x, y + e), f.acceleration(x, y - e)),
            ];
            for (j, (p, m)) in cols.iter().enumerate() {
                for i in 0..2 {
                    worst_grad = worst_grad.max((g[i][j] - (p[i] - m[i]) / (2.0 * e)).abs());
                }
            }
        }
        assert!(worst < 1e-7, "Du/Dt off by {worst:e}");
        assert!(worst_grad < 1e-6, "grad Du/Dt off by {worst_grad:e} (entries of order U^2 k^2 = 67)");
    }

    #[test]
    fn the_target_adds_the_shift_and_keeps_the_fluid() {
        let cell = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
        let mr = MaxeyRiley::new(cell, 0.2, 3.0, [0.0, -1.0]);
        let (f, t) = (cell.field(0.4, 0.4), mr.field(0.4, 0.4));
        let (x, y) = (0.3, 0.7);
        let (u, a) = (f.velocity(x, y), f.acceleration(x, y));
        let w = t.velocity(x, y);
        // w = u + tau beta a + tau (1 - beta) g, with g = (0, -1): tau (1 - beta) g_y = 0.4.
        assert!((w[0] - (u[0] + 0.6 * a[0])).abs() < 1e-15);
        assert!((w[1] - (u[1] + 0.6 * a[1] + 0.4)).abs() < 1e-15);
        assert_eq!(t.fluid_velocity(x, y), u);
        assert_eq!(mr.added_mass(), 3.0);
        assert_eq!(mr.free_acceleration(), [0.0, 2.0]);
        // Drag-free particles have no target and fall with (1 - beta) g.
        let free =
            MaxeyRiley::new(Sine::new(1.0, 1.0, 1.0, Amplitude::Paper), f64::INFINITY, 0.0, [0.0, -1.0]);
        assert_eq!((free.tau_beta, free.settling, free.free), (0.0, [0.0; 2], [0.0, -1.0]));
    }
}
