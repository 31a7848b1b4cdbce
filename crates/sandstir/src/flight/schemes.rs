//! The free-flight schemes (docs/model.md 1.1, 1.2): the step coefficients of the exponential
//! schemes, the one-particle EXP1 and ETD2 steps, and each scheme's per-particle update as a
//! kernel for the loops of [`super::kernels`].

use super::Hook;
use super::kernels::{Cols, Kernel2, Kernel4, each2, each4, k4};
use crate::flow::{Field, GROUP};
use crate::particles::wrap;

/// Step coefficients of the exponential schemes for z = h/tau (docs/model.md 1.1 and 1.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coefficients {
    /// Step h.
    pub h: f64,
    /// e = exp(-z).
    pub e: f64,
    /// f = tau (1 - e), evaluated as -tau expm1(-z).
    pub f: f64,
    /// h - f, the weight of the frozen fluid velocity in the EXP1 position update.
    pub hmf: f64,
    /// c_v = 1 - phi1(z): ETD2's velocity correction weight.
    pub cv: f64,
    /// c_x = h (1/2 - phi2(z)): ETD2's position correction weight.
    pub cx: f64,
}

impl Coefficients {
    /// Coefficients for step `h` and response time `tau` (0 < tau < inf).
    pub fn new(h: f64, tau: f64) -> Self {
        let z = h / tau;
        let em1 = (-z).exp_m1(); // e - 1, accurate for small z
        let e = 1.0 + em1;
        let f = -tau * em1;
        // h - f = tau (z - 1 + e) = tau (z + expm1(-z)): no cancellation through expm1.
        let zpe = z + em1;
        let (cv, half_minus_phi2) = if z < 1e-2 {
            // Series: 1 - phi1 = z/2 - z^2/6 + z^3/24 - ...,
            // 1/2 - phi2 = z/6 - z^2/24 + z^3/120 - ...; truncation below z^7/5040 < 2e-18.
            let cv = z
                * (0.5
                    - z * (1.0 / 6.0
                        - z * (1.0 / 24.0 - z * (1.0 / 120.0 - z * (1.0 / 720.0 - z / 5040.0)))));
            let hp = z
                * (1.0 / 6.0
                    - z * (1.0 / 24.0
                        - z * (1.0 / 120.0 - z * (1.0 / 720.0 - z * (1.0 / 5040.0 - z / 40320.0)))));
            (cv, hp)
        } else {
            let phi1 = -em1 / z;
            let phi2 = zpe / (z * z);
            (1.0 - phi1, 0.5 - phi2)
        };
        let hmf = if z < 1e-2 {
            // tau (z + expm1(-z)) = h (z/2 - z^2/6 + ...), reusing the c_v series.
            h * cv
        } else {
            tau * zpe
        };
        Coefficients { h, e, f, hmf, cv, cx: h * half_minus_phi2 }
    }
}

/// Defines a kernel struct with the given fields and an always-inlined per-particle body,
/// so that the body is compiled into both the baseline and the AVX2 loop.
macro_rules! kernel4 {
    ($name:ident<$f:ident> { $($field:ident: $ty:ty),* } |$s:ident, $x:ident, $y:ident, $vx:ident, $vy:ident| $body:block) => {
        pub(super) struct $name<'a, $f> { $(pub(super) $field: $ty,)* pub(super) _f: std::marker::PhantomData<&'a $f> }
        impl<$f: Field> Kernel4 for $name<'_, $f> {
            #[inline(always)]
            fn apply(&self, $x: &mut f64, $y: &mut f64, $vx: &mut f64, $vy: &mut f64) {
                let $s = self;
                $body
            }
        }
    };
}
macro_rules! kernel2 {
    ($name:ident<$f:ident> { $($field:ident: $ty:ty),* } |$s:ident, $x:ident, $y:ident| $body:block) => {
        pub(super) struct $name<'a, $f> { $(pub(super) $field: $ty,)* pub(super) _f: std::marker::PhantomData<&'a $f> }
        impl<$f: Field> Kernel2 for $name<'_, $f> {
            #[inline(always)]
            fn apply(&self, $x: &mut f64, $y: &mut f64) {
                let $s = self;
                $body
            }
        }
    };
}

/// No drag: x += h v.
pub(super) fn ballistic<H: Hook>(p: &mut Cols<'_>, h: f64, l: f64, inv: f64, hook: &H) {
    each4(
        p,
        k4(move |x, y, vx, vy| {
            *x = wrap(*x + h * *vx, l, inv);
            *y = wrap(*y + h * *vy, l, inv);
        }),
        hook,
    );
}

/// No drag, constant acceleration g (free fall): x += h v + h^2/2 g, v += h g, exact.
pub(super) fn free_fall<H: Hook>(p: &mut Cols<'_>, g: [f64; 2], h: f64, l: f64, inv: f64, hook: &H) {
    let hh = 0.5 * h * h;
    each4(
        p,
        k4(move |x, y, vx, vy| {
            *x = wrap(*x + (h * *vx + hh * g[0]), l, inv);
            *y = wrap(*y + (h * *vy + hh * g[1]), l, inv);
            *vx += h * g[0];
            *vy += h * g[1];
        }),
        hook,
    );
}

kernel4!(Kick<F> { before: &'a F, after: &'a F, beta: f64 } |s, x, y, vx, vy| {
    let ub = s.before.fluid_velocity(*x, *y);
    let ua = s.after.fluid_velocity(*x, *y);
    *vx += s.beta * (ua[0] - ub[0]);
    *vy += s.beta * (ua[1] - ub[1]);
});

/// The added-mass impulse at a jump of the fluid velocity (docs/model.md 1.7): integrating
/// beta Du/Dt over the instant of the jump gives v += beta (u_after - u_before) at fixed x.
pub(super) fn kick<F: Field>(p: &mut Cols<'_>, before: &F, after: &F, beta: f64) {
    each4(p, Kick { before, after, beta, _f: Default::default() }, &super::NoHook);
}

kernel2!(TracerEuler<F> { f0: &'a F, h: f64, l: f64, inv: f64 } |k, x, y| {
    let u = k.f0.velocity(*x, *y);
    *x = wrap(*x + k.h * u[0], k.l, k.inv);
    *y = wrap(*y + k.h * u[1], k.l, k.inv);
});

/// Tracers, EXP1 limit: x += h u(x, t_n) (forward Euler).
pub(super) fn tracer_euler<F: Field, H: Hook>(p: &mut Cols<'_>, f0: &F, h: f64, l: f64, inv: f64, hook: &H) {
    each2(p, TracerEuler { f0, h, l, inv, _f: Default::default() }, hook);
}

pub(super) struct TracerHeun<'a, F> {
    pub(super) f0: &'a F,
    pub(super) f1: &'a F,
    pub(super) h: f64,
    pub(super) l: f64,
    pub(super) inv: f64,
}
impl<F: Field> Kernel2 for TracerHeun<'_, F> {
    #[inline(always)]
    fn apply(&self, x: &mut f64, y: &mut f64) {
        let h = self.h;
        let u0 = self.f0.velocity(*x, *y);
        let u1 = self.f1.velocity(*x + h * u0[0], *y + h * u0[1]);
        *x = wrap(*x + 0.5 * h * (u0[0] + u1[0]), self.l, self.inv);
        *y = wrap(*y + 0.5 * h * (u0[1] + u1[1]), self.l, self.inv);
    }
    const BATCH: bool = F::BATCHED;
    /// `apply` staged over a group: both evaluations of the field take the whole group at
    /// once, and each particle gets `apply`'s operations.
    #[inline(always)]
    fn apply_group(&self, x: &mut [f64; GROUP], y: &mut [f64; GROUP]) {
        let h = self.h;
        let (mut u0, mut v0, mut u1, mut v1) = ([0.0; GROUP], [0.0; GROUP], [0.0; GROUP], [0.0; GROUP]);
        self.f0.velocities(x, y, &mut u0, &mut v0);
        let (mut px, mut py) = ([0.0; GROUP], [0.0; GROUP]);
        for l in 0..GROUP {
            (px[l], py[l]) = (x[l] + h * u0[l], y[l] + h * v0[l]);
        }
        self.f1.velocities(&px, &py, &mut u1, &mut v1);
        for l in 0..GROUP {
            x[l] = wrap(x[l] + 0.5 * h * (u0[l] + u1[l]), self.l, self.inv);
            y[l] = wrap(y[l] + 0.5 * h * (v0[l] + v1[l]), self.l, self.inv);
        }
    }
}

/// Tracers, ETD2 limit (c_v = 1, c_x = h/2): Heun's method.
pub(super) fn tracer_heun<F: Field, H: Hook>(
    p: &mut Cols<'_>,
    f0: &F,
    f1: &F,
    h: f64,
    l: f64,
    inv: f64,
    hook: &H,
) {
    each2(p, TracerHeun { f0, f1, h, l, inv }, hook);
}

kernel2!(TracerRk4<F> { f0: &'a F, fm: &'a F, f1: &'a F, h: f64, l: f64, inv: f64 } |k, x, y| {
    let h = k.h;
    let (x0, y0) = (*x, *y);
    let k1 = k.f0.velocity(x0, y0);
    let k2 = k.fm.velocity(x0 + 0.5 * h * k1[0], y0 + 0.5 * h * k1[1]);
    let k3 = k.fm.velocity(x0 + 0.5 * h * k2[0], y0 + 0.5 * h * k2[1]);
    let k4 = k.f1.velocity(x0 + h * k3[0], y0 + h * k3[1]);
    *x = wrap(x0 + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]), k.l, k.inv);
    *y = wrap(y0 + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]), k.l, k.inv);
});

/// Tracers, classical RK4 on dx/dt = u(x, t).
pub(super) fn tracer_rk4<F: Field, H: Hook>(
    p: &mut Cols<'_>,
    f0: &F,
    fm: &F,
    f1: &F,
    h: f64,
    l: f64,
    inv: f64,
    hook: &H,
) {
    each2(p, TracerRk4 { f0, fm, f1, h, l, inv, _f: Default::default() }, hook);
}

kernel4!(Euler<F> { f0: &'a F, h: f64, k: f64, l: f64, inv: f64 } |s, x, y, vx, vy| {
    let u = s.f0.velocity(*x, *y);
    let (nx, ny) = (*x + s.h * *vx, *y + s.h * *vy);
    *vx += s.k * (u[0] - *vx);
    *vy += s.k * (u[1] - *vy);
    *x = wrap(nx, s.l, s.inv);
    *y = wrap(ny, s.l, s.inv);
});

/// Explicit Euler on the inertial system.
pub(super) fn euler<F: Field, H: Hook>(
    p: &mut Cols<'_>,
    f0: &F,
    h: f64,
    tau: f64,
    l: f64,
    inv: f64,
    hook: &H,
) {
    each4(p, Euler { f0, h, k: h / tau, l, inv, _f: Default::default() }, hook);
}

/// The exact frozen-flow step, one particle: returns (x, y, vx, vy) unwrapped.
#[inline(always)]
pub fn exp1_one<F: Field>(f0: &F, c: &Coefficients, x: f64, y: f64, vx: f64, vy: f64) -> [f64; 4] {
    let u = f0.velocity(x, y);
    [
        x + u[0] * c.hmf + vx * c.f,
        y + u[1] * c.hmf + vy * c.f,
        u[0] + (vx - u[0]) * c.e,
        u[1] + (vy - u[1]) * c.e,
    ]
}

kernel4!(Exp1<F> { f0: &'a F, c: Coefficients, l: f64, inv: f64 } |s, x, y, vx, vy| {
    let [nx, ny, nvx, nvy] = exp1_one(s.f0, &s.c, *x, *y, *vx, *vy);
    *x = wrap(nx, s.l, s.inv);
    *y = wrap(ny, s.l, s.inv);
    *vx = nvx;
    *vy = nvy;
});

/// EXP1: v = u0 + (v - u0) e, x += u0 h + (v - u0) f, with u0 = u(x_n, t_n).
pub(super) fn exp1<F: Field, H: Hook>(
    p: &mut Cols<'_>,
    f0: &F,
    c: &Coefficients,
    l: f64,
    inv: f64,
    hook: &H,
) {
    each4(p, Exp1 { f0, c: *c, l, inv, _f: Default::default() }, hook);
}

/// ETD2, one particle: EXP1 predictor, then the correction with u1 = u(x~, t_n + h).
#[inline(always)]
pub fn etd2_one<F: Field>(f0: &F, f1: &F, c: &Coefficients, x: f64, y: f64, vx: f64, vy: f64) -> [f64; 4] {
    let u0 = f0.velocity(x, y);
    let p = etd2_predict(c, u0, [x, y, vx, vy]);
    etd2_correct(c, u0, f1.velocity(p[0], p[1]), p)
}

/// ETD2's predictor (the EXP1 step) from the state s = (x, y, vx, vy) and u0 = u(x, t_n).
#[inline(always)]
fn etd2_predict(c: &Coefficients, u0: [f64; 2], s: [f64; 4]) -> [f64; 4] {
    [
        s[0] + u0[0] * c.hmf + s[2] * c.f,
        s[1] + u0[1] * c.hmf + s[3] * c.f,
        u0[0] + (s[2] - u0[0]) * c.e,
        u0[1] + (s[3] - u0[1]) * c.e,
    ]
}

/// ETD2's correction of the predicted state p with u1 = u(p, t_n + h).
#[inline(always)]
fn etd2_correct(c: &Coefficients, u0: [f64; 2], u1: [f64; 2], p: [f64; 4]) -> [f64; 4] {
    let (dx, dy) = (u1[0] - u0[0], u1[1] - u0[1]);
    [p[0] + dx * c.cx, p[1] + dy * c.cx, p[2] + dx * c.cv, p[3] + dy * c.cv]
}

pub(super) struct Etd2<'a, F> {
    pub(super) f0: &'a F,
    pub(super) f1: &'a F,
    pub(super) c: Coefficients,
    pub(super) l: f64,
    pub(super) inv: f64,
}
impl<F: Field> Kernel4 for Etd2<'_, F> {
    #[inline(always)]
    fn apply(&self, x: &mut f64, y: &mut f64, vx: &mut f64, vy: &mut f64) {
        let [nx, ny, nvx, nvy] = etd2_one(self.f0, self.f1, &self.c, *x, *y, *vx, *vy);
        *x = wrap(nx, self.l, self.inv);
        *y = wrap(ny, self.l, self.inv);
        *vx = nvx;
        *vy = nvy;
    }
    const BATCH: bool = F::BATCHED;
    /// `apply` staged over a group: both evaluations of the field take the whole group at
    /// once, and each particle gets `etd2_one`'s operations (the predictor and correction
    /// formulas are shared).
    #[inline(always)]
    fn apply_group(
        &self,
        x: &mut [f64; GROUP],
        y: &mut [f64; GROUP],
        vx: &mut [f64; GROUP],
        vy: &mut [f64; GROUP],
    ) {
        let c = &self.c;
        let (mut u0, mut v0, mut u1, mut v1) = ([0.0; GROUP], [0.0; GROUP], [0.0; GROUP], [0.0; GROUP]);
        self.f0.velocities(x, y, &mut u0, &mut v0);
        let mut p = [[0.0; GROUP]; 4];
        for l in 0..GROUP {
            let q = etd2_predict(c, [u0[l], v0[l]], [x[l], y[l], vx[l], vy[l]]);
            (p[0][l], p[1][l], p[2][l], p[3][l]) = (q[0], q[1], q[2], q[3]);
        }
        self.f1.velocities(&p[0], &p[1], &mut u1, &mut v1);
        for l in 0..GROUP {
            let q = etd2_correct(c, [u0[l], v0[l]], [u1[l], v1[l]], [p[0][l], p[1][l], p[2][l], p[3][l]]);
            x[l] = wrap(q[0], self.l, self.inv);
            y[l] = wrap(q[1], self.l, self.inv);
            vx[l] = q[2];
            vy[l] = q[3];
        }
    }
}

/// ETD2 over all particles.
pub(super) fn etd2<F: Field, H: Hook>(
    p: &mut Cols<'_>,
    f0: &F,
    f1: &F,
    c: &Coefficients,
    l: f64,
    inv: f64,
    hook: &H,
) {
    each4(p, Etd2 { f0, f1, c: *c, l, inv }, hook);
}

kernel4!(Rk4<F> { f0: &'a F, fm: &'a F, f1: &'a F, h: f64, it: f64, l: f64, inv: f64 } |s, x, y, vx, vy| {
    let (h, it) = (s.h, s.it);
    let (x0, y0, a0, b0) = (*x, *y, *vx, *vy);
    let acc = |f: &F, x: f64, y: f64, a: f64, b: f64| {
        let u = f.velocity(x, y);
        [(u[0] - a) * it, (u[1] - b) * it]
    };
    let k1v = acc(s.f0, x0, y0, a0, b0);
    let k1x = [a0, b0];
    let (x2, y2) = (x0 + 0.5 * h * k1x[0], y0 + 0.5 * h * k1x[1]);
    let k2x = [a0 + 0.5 * h * k1v[0], b0 + 0.5 * h * k1v[1]];
    let k2v = acc(s.fm, x2, y2, k2x[0], k2x[1]);
    let (x3, y3) = (x0 + 0.5 * h * k2x[0], y0 + 0.5 * h * k2x[1]);
    let k3x = [a0 + 0.5 * h * k2v[0], b0 + 0.5 * h * k2v[1]];
    let k3v = acc(s.fm, x3, y3, k3x[0], k3x[1]);
    let (x4, y4) = (x0 + h * k3x[0], y0 + h * k3x[1]);
    let k4x = [a0 + h * k3v[0], b0 + h * k3v[1]];
    let k4v = acc(s.f1, x4, y4, k4x[0], k4x[1]);
    let w = h / 6.0;
    *x = wrap(x0 + w * (k1x[0] + 2.0 * k2x[0] + 2.0 * k3x[0] + k4x[0]), s.l, s.inv);
    *y = wrap(y0 + w * (k1x[1] + 2.0 * k2x[1] + 2.0 * k3x[1] + k4x[1]), s.l, s.inv);
    *vx = a0 + w * (k1v[0] + 2.0 * k2v[0] + 2.0 * k3v[0] + k4v[0]);
    *vy = b0 + w * (k1v[1] + 2.0 * k2v[1] + 2.0 * k3v[1] + k4v[1]);
});

/// Classical RK4 on y = (x, v), f(y, t) = (v, (u(x, t) - v)/tau).
pub(super) fn rk4<F: Field, H: Hook>(
    p: &mut Cols<'_>,
    f0: &F,
    fm: &F,
    f1: &F,
    h: f64,
    tau: f64,
    l: f64,
    inv: f64,
    hook: &H,
) {
    each4(p, Rk4 { f0, fm, f1, h, it: 1.0 / tau, l, inv, _f: Default::default() }, hook);
}

/// phi_k(-w) for k = 0..4, and psi_k(w) = w phi_k(-w) for k = 1..4 (psi[0] is unused), where
/// phi_0(x) = e^x and phi_k(x) = (phi_{k-1}(x) - 1/(k-1)!)/x (docs/model.md 1.2.1).
///
/// Below w = 1 both come from the Taylor series phi_k(-w) = sum_j (-w)^j/(j + k)!, cut after
/// j = 17 (the first term left out is below 1/18! < 2e-16 of the sum's leading term times
/// w^18 <= 1, and smaller than that by the factorials of k); from w = 1 up they come from the
/// recurrence, written as psi_k = 1/(k-1)! - phi_{k-1} and phi_k = psi_k/w. The recurrence
/// loses nothing to cancellation worth having at w >= 1 (at w = 1, psi_4 = 1/6 - 0.132 loses
/// a factor 5 of the last bit), and at w = inf (tracers) it gives the exact limits phi_k = 0,
/// psi_k = 1/(k-1)! without an inf/inf.
pub(crate) fn phi_psi(w: f64) -> ([f64; 5], [f64; 5]) {
    const INV_FACT: [f64; 5] = [1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0];
    let mut phi = [0.0; 5];
    let mut psi = [0.0; 5];
    if w < 1.0 {
        for (k, p) in phi.iter_mut().enumerate() {
            // Horner: sum_j (-w)^j k!/(j + k)! = 1 - w/(k+1) (1 - w/(k+2) (1 - ...)).
            let mut s = 1.0;
            for j in (1..=17).rev() {
                s = 1.0 - w * s / (k + j) as f64;
            }
            *p = s * INV_FACT[k];
        }
        for k in 1..5 {
            psi[k] = w * phi[k];
        }
    } else {
        phi[0] = (-w).exp();
        for k in 1..5 {
            psi[k] = INV_FACT[k - 1] - phi[k - 1];
            phi[k] = psi[k] / w;
        }
    }
    (phi, psi)
}

/// A weight of ETD4's stages and update, split into what multiplies a stage velocity u_i in
/// the position (`x`) and in the velocity (`v`) update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Weight {
    /// Position weight.
    pub x: f64,
    /// Velocity weight.
    pub v: f64,
}

impl Weight {
    fn add(self, c: f64, o: Weight) -> Weight {
        Weight { x: self.x + c * o.x, v: self.v + c * o.v }
    }
}

/// Step coefficients of ETD4, the fourth-order exponential Runge-Kutta scheme of Hochbruck and
/// Ostermann (2005, eq. 5.19) for the drag (docs/model.md 1.2.1), with step h and z = h/tau.
///
/// The scheme's matrix weights sum_j c_j phi_j(c_s h L) act on a forcing (0, u/tau); for
/// L = [[0, 1], [0, -1/tau]] the matrix phi_j(c h L) has velocity entry phi_j(-c z) and
/// position entry c h phi_{j+1}(-c z), so each weight is a pair of scalars built from
/// psi_j(c z), computed once per step. Only the stages' positions are needed (the forcing
/// depends on x alone), so a stage costs one fluid evaluation and a few multiply-adds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Etd4Coefficients {
    /// Step h.
    pub h: f64,
    /// exp(-z): the velocity's decay over the step (the stages need only positions).
    pub e: f64,
    /// (h/2) phi_1(-z/2) = tau (1 - exp(-z/2)): how far the velocity carries in half a step.
    pub f2: f64,
    /// h phi_1(-z) = tau (1 - exp(-z)).
    pub f: f64,
    /// Position weights of u1 in stage 2; of u1 and u2 in stage 3; of u1 and u2 + u3 in stage
    /// 4; of u1, u2 + u3 and u4 in stage 5.
    pub a21: f64,
    /// Stage 3, u1.
    pub a31: f64,
    /// Stage 3, u2.
    pub a32: f64,
    /// Stage 4, u1.
    pub a41: f64,
    /// Stage 4, u2 + u3.
    pub a42: f64,
    /// Stage 5, u1.
    pub a51: f64,
    /// Stage 5, u2 + u3.
    pub a52: f64,
    /// Stage 5, u4.
    pub a54: f64,
    /// Update weights of u1, u4 and u5 (those of u2 and u3 are zero).
    pub b1: Weight,
    /// Of u4.
    pub b4: Weight,
    /// Of u5.
    pub b5: Weight,
}

impl Etd4Coefficients {
    /// Coefficients for step `h` and response time `tau` in (0, inf]; tau = 0 is the tracer
    /// limit (z = inf), whose weights [`tracer_etd4_one`] writes out.
    pub fn new(h: f64, tau: f64) -> Self {
        let z = h / tau;
        let (ph, sh) = phi_psi(0.5 * z);
        let (p1, s1) = phi_psi(z);
        // The weight of phi_j(c h L) applied to (0, u/tau) and multiplied by h: position
        // h psi_{j+1}(c z), velocity psi_j(c z)/c.
        let half = |j: usize| Weight { x: h * sh[j + 1], v: 2.0 * sh[j] };
        let whole = |j: usize| Weight { x: h * s1[j + 1], v: s1[j] };
        let zero = Weight::default();
        let a21 = zero.add(0.5, half(1));
        let a31 = zero.add(0.5, half(1)).add(-1.0, half(2));
        let a32 = half(2);
        let a41 = whole(1).add(-2.0, whole(2));
        let a42 = whole(2);
        let a52 = zero.add(0.5, half(2)).add(-1.0, whole(3)).add(0.25, whole(2)).add(-0.5, half(3));
        let a54 = zero.add(0.25, half(2)).add(-1.0, a52);
        let a51 = zero.add(0.5, half(1)).add(-2.0, a52).add(-1.0, a54);
        let b1 = whole(1).add(-3.0, whole(2)).add(4.0, whole(3));
        let b4 = zero.add(-1.0, whole(2)).add(4.0, whole(3));
        let b5 = zero.add(4.0, whole(2)).add(-8.0, whole(3));
        Etd4Coefficients {
            h,
            e: p1[0],
            f2: 0.5 * h * ph[1],
            f: h * p1[1],
            a21: a21.x,
            a31: a31.x,
            a32: a32.x,
            a41: a41.x,
            a42: a42.x,
            a51: a51.x,
            a52: a52.x,
            a54: a54.x,
            b1,
            b4,
            b5,
        }
    }
}

/// ETD4, one particle: returns (x, y, vx, vy) unwrapped. `f0`, `fm` and `f1` are the fields at
/// the start, the middle and the end of the step, all in the step's phase (docs/model.md 1.3).
#[inline(always)]
#[allow(clippy::too_many_arguments)] // three fields, the coefficients and the state
pub fn etd4_one<F: Field>(
    f0: &F,
    fm: &F,
    f1: &F,
    c: &Etd4Coefficients,
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
) -> [f64; 4] {
    let u1 = f0.velocity(x, y);
    // Where the particle's own velocity carries it in half and in a whole step.
    let (hx, hy) = (x + c.f2 * vx, y + c.f2 * vy);
    let (fx, fy) = (x + c.f * vx, y + c.f * vy);
    let u2 = fm.velocity(hx + c.a21 * u1[0], hy + c.a21 * u1[1]);
    let u3 = fm.velocity(hx + c.a31 * u1[0] + c.a32 * u2[0], hy + c.a31 * u1[1] + c.a32 * u2[1]);
    let s = [u2[0] + u3[0], u2[1] + u3[1]];
    let u4 = f1.velocity(fx + c.a41 * u1[0] + c.a42 * s[0], fy + c.a41 * u1[1] + c.a42 * s[1]);
    let u5 = fm.velocity(
        hx + c.a51 * u1[0] + c.a52 * s[0] + c.a54 * u4[0],
        hy + c.a51 * u1[1] + c.a52 * s[1] + c.a54 * u4[1],
    );
    let (b1, b4, b5) = (c.b1, c.b4, c.b5);
    [
        fx + b1.x * u1[0] + b4.x * u4[0] + b5.x * u5[0],
        fy + b1.x * u1[1] + b4.x * u4[1] + b5.x * u5[1],
        c.e * vx + b1.v * u1[0] + b4.v * u4[0] + b5.v * u5[0],
        c.e * vy + b1.v * u1[1] + b4.v * u4[1] + b5.v * u5[1],
    ]
}

kernel4!(Etd4<F> { f0: &'a F, fm: &'a F, f1: &'a F, c: Etd4Coefficients, l: f64, inv: f64 } |s, x, y, vx, vy| {
    let [nx, ny, nvx, nvy] = etd4_one(s.f0, s.fm, s.f1, &s.c, *x, *y, *vx, *vy);
    *x = wrap(nx, s.l, s.inv);
    *y = wrap(ny, s.l, s.inv);
    *vx = nvx;
    *vy = nvy;
});

/// ETD4 over all particles.
#[allow(clippy::too_many_arguments)] // three fields, the coefficients, the box and the hook
pub(super) fn etd4<F: Field, H: Hook>(
    p: &mut Cols<'_>,
    f0: &F,
    fm: &F,
    f1: &F,
    c: &Etd4Coefficients,
    l: f64,
    inv: f64,
    hook: &H,
) {
    each4(p, Etd4 { f0, fm, f1, c: *c, l, inv, _f: Default::default() }, hook);
}

/// ETD4's tracer limit (z -> inf, docs/model.md 1.2.1), one particle, unwrapped: the explicit
/// five-stage Runge-Kutta method k1 = u(x), k2 = u(x + h/2 k1), k3 = u(x + h/2 k2),
/// k4 = u(x + h/2 (k2 + k3)), k5 = u(x + h/4 k1 + h/8 (k2 + k3)), x' = x + h/6 (k1 + k4) + 2h/3 k5,
/// the first three and the fifth at the step's middle.
#[inline(always)]
pub fn tracer_etd4_one<F: Field>(f0: &F, fm: &F, f1: &F, h: f64, x: f64, y: f64) -> [f64; 2] {
    let (h2, h4, h8, h6, w5) = (0.5 * h, 0.25 * h, 0.125 * h, h / 6.0, 2.0 * h / 3.0);
    let k1 = f0.velocity(x, y);
    let k2 = fm.velocity(x + h2 * k1[0], y + h2 * k1[1]);
    let k3 = fm.velocity(x + h2 * k2[0], y + h2 * k2[1]);
    let s = [k2[0] + k3[0], k2[1] + k3[1]];
    let k4 = f1.velocity(x + h2 * s[0], y + h2 * s[1]);
    let k5 = fm.velocity(x + h4 * k1[0] + h8 * s[0], y + h4 * k1[1] + h8 * s[1]);
    [x + h6 * (k1[0] + k4[0]) + w5 * k5[0], y + h6 * (k1[1] + k4[1]) + w5 * k5[1]]
}

kernel2!(TracerEtd4<F> { f0: &'a F, fm: &'a F, f1: &'a F, h: f64, l: f64, inv: f64 } |k, x, y| {
    let [nx, ny] = tracer_etd4_one(k.f0, k.fm, k.f1, k.h, *x, *y);
    *x = wrap(nx, k.l, k.inv);
    *y = wrap(ny, k.l, k.inv);
});

/// Tracers, ETD4's limit.
#[allow(clippy::too_many_arguments)] // three fields, the step, the box and the hook
pub(super) fn tracer_etd4<F: Field, H: Hook>(
    p: &mut Cols<'_>,
    f0: &F,
    fm: &F,
    f1: &F,
    h: f64,
    l: f64,
    inv: f64,
    hook: &H,
) {
    each2(p, TracerEtd4 { f0, fm, f1, h, l, inv, _f: Default::default() }, hook);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coefficients_are_continuous_across_the_series_switch() {
        // Series and closed forms agree at z = 1e-2 to well below the closed form's own
        // cancellation error (about 1e-16 / z^2 relative = 1e-12).
        let tau = 1.0;
        let below = Coefficients::new(1e-2 * (1.0 - 1e-12), tau);
        let above = Coefficients::new(1e-2 * (1.0 + 1e-12), tau);
        for (a, b) in [(below.cv, above.cv), (below.cx, above.cx), (below.hmf, above.hmf)] {
            assert!((a - b).abs() <= 1e-10 * a.abs(), "{a} vs {b}");
        }
    }

    #[test]
    fn etd4_phi_functions_are_continuous_at_the_series_switch_and_have_their_limits() {
        // Series (w < 1) and recurrence (w >= 1) each carry a relative error of a few 1e-16
        // there (measured against 80-digit arithmetic: at most 1.6e-15 over w in [1e-6, 1e3]),
        // so across w = 1 they agree to well within 1e-14.
        let (pb, sb) = phi_psi(1.0 - 1e-15);
        let (pa, sa) = phi_psi(1.0);
        for k in 0..5 {
            assert!((pb[k] - pa[k]).abs() <= 1e-14 * pa[k], "phi_{k}: {} vs {}", pb[k], pa[k]);
            assert!((sb[k] - sa[k]).abs() <= 1e-14 * sa[k].abs(), "psi_{k}: {} vs {}", sb[k], sa[k]);
        }
        // phi_k(0) = 1/k!; w = inf gives phi_k = 0 and psi_k = 1/(k-1)! exactly (tracers).
        let (p0, _) = phi_psi(0.0);
        assert_eq!(p0, [1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0]);
        let (pi, si) = phi_psi(f64::INFINITY);
        assert_eq!(pi, [0.0; 5]);
        assert_eq!(&si[1..], &[1.0, 1.0, 0.5, 1.0 / 6.0]);
        // The tracer limit of the coefficients is the five-stage tracer method's weights.
        let h = 0.1;
        let c = Etd4Coefficients::new(h, 0.0);
        let expect = [
            (c.a21, h / 2.0),
            (c.a31, 0.0),
            (c.a32, h / 2.0),
            (c.a41, 0.0),
            (c.a42, h / 2.0),
            (c.a51, h / 4.0),
            (c.a52, h / 8.0),
            (c.a54, 0.0),
            (c.b1.x, h / 6.0),
            (c.b4.x, h / 6.0),
            (c.b5.x, 2.0 * h / 3.0),
            (c.b1.v, 0.0),
            (c.b4.v, 1.0),
            (c.b5.v, 0.0),
            (c.e, 0.0),
            (c.f, 0.0),
            (c.f2, 0.0),
        ];
        for (i, (got, want)) in expect.iter().enumerate() {
            assert!((got - want).abs() <= 1e-16, "weight {i}: {got} vs {want}");
        }
        // Uniform-flow exactness needs the update weights to sum to EXP1's (h - f, 1 - e).
        for z in [1e-6, 0.3, 1.0, 7.0, 1e4] {
            let c = Etd4Coefficients::new(1.0, 1.0 / z);
            let e1 = Coefficients::new(1.0, 1.0 / z);
            let (sx, sv) = (c.b1.x + c.b4.x + c.b5.x, c.b1.v + c.b4.v + c.b5.v);
            assert!((sx - e1.hmf).abs() <= 1e-15 * (1.0 + e1.hmf), "z = {z}: {sx} vs {}", e1.hmf);
            assert!((sv - (1.0 - e1.e)).abs() <= 1e-15, "z = {z}: {sv} vs {}", 1.0 - e1.e);
        }
    }

    #[test]
    fn tracer_and_slow_limits() {
        // z -> inf: e -> 0, f -> tau, c_v -> 1, c_x -> h/2 (docs/model.md 1.2).
        let c = Coefficients::new(1.0, 1e-9);
        assert!(c.e == 0.0 && (c.cv - 1.0).abs() < 1e-8 && (c.cx - 0.5).abs() < 1e-8);
        // h << tau: c_v ~ h/(2 tau), c_x ~ h^2/(6 tau).
        let c = Coefficients::new(1e-4, 10.0);
        assert!((c.cv / (1e-4 / 20.0) - 1.0).abs() < 1e-5);
        assert!((c.cx / (1e-8 / 60.0) - 1.0).abs() < 1e-5);
    }
}
