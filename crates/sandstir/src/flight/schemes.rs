//! The free-flight schemes (docs/model.md 1.1, 1.2): the step coefficients of the exponential
//! schemes, the one-particle EXP1 and ETD2 steps, and each scheme's per-particle update as a
//! kernel for the loops of [`super::kernels`].

use super::Hook;
use super::kernels::{Cols, Kernel2, Kernel4, each2, each4, k4};
use crate::flow::Field;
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

kernel2!(TracerHeun<F> { f0: &'a F, f1: &'a F, h: f64, l: f64, inv: f64 } |k, x, y| {
    let h = k.h;
    let u0 = k.f0.velocity(*x, *y);
    let u1 = k.f1.velocity(*x + h * u0[0], *y + h * u0[1]);
    *x = wrap(*x + 0.5 * h * (u0[0] + u1[0]), k.l, k.inv);
    *y = wrap(*y + 0.5 * h * (u0[1] + u1[1]), k.l, k.inv);
});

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
    each2(p, TracerHeun { f0, f1, h, l, inv, _f: Default::default() }, hook);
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
    let px = x + u0[0] * c.hmf + vx * c.f;
    let py = y + u0[1] * c.hmf + vy * c.f;
    let pvx = u0[0] + (vx - u0[0]) * c.e;
    let pvy = u0[1] + (vy - u0[1]) * c.e;
    let u1 = f1.velocity(px, py);
    let (dx, dy) = (u1[0] - u0[0], u1[1] - u0[1]);
    [px + dx * c.cx, py + dy * c.cx, pvx + dx * c.cv, pvy + dy * c.cv]
}

kernel4!(Etd2<F> { f0: &'a F, f1: &'a F, c: Coefficients, l: f64, inv: f64 } |s, x, y, vx, vy| {
    let [nx, ny, nvx, nvy] = etd2_one(s.f0, s.f1, &s.c, *x, *y, *vx, *vy);
    *x = wrap(nx, s.l, s.inv);
    *y = wrap(ny, s.l, s.inv);
    *vx = nvx;
    *vy = nvy;
});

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
    each4(p, Etd2 { f0, f1, c: *c, l, inv, _f: Default::default() }, hook);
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
