//! Per-particle free-flight kernels (docs/model.md 1.1, 1.2) and the loop driver that runs them
//! serially or over fixed-size chunks with rayon (the result is the same either way: every
//! particle's update depends on that particle alone).

use super::Hook;
use crate::flow::Field;
use crate::state::{Particles, wrap};

/// Particle chunk per rayon task.
#[cfg(feature = "parallel")]
const CHUNK: usize = 4096;
/// Particles per block handed to a [`Hook`]: small enough that the block's positions are
/// still in the L1 cache when the hook reads them.
pub(super) const BLOCK: usize = 1024;
/// Below this many particles the loop runs on the calling thread (rayon's fork-join costs
/// microseconds, a whole step of 500 particles costs less).
#[cfg(feature = "parallel")]
const PAR_MIN: usize = 32 * 1024;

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

/// A per-particle update of (x, y, vx, vy). A trait with an always-inlined method rather than
/// a closure, so that the body is inlined into the AVX2 copy of the loop as well.
pub(crate) trait Kernel4: Sync + Send {
    /// Updates one particle in place.
    fn apply(&self, x: &mut f64, y: &mut f64, vx: &mut f64, vy: &mut f64);
}

/// A per-particle update of (x, y), for tracers.
pub(crate) trait Kernel2: Sync + Send {
    /// Updates one particle in place.
    fn apply(&self, x: &mut f64, y: &mut f64);
}

/// Wraps a closure as a kernel (forwarding with `#[inline(always)]`).
struct K4<C>(C);
impl<C: Fn(&mut f64, &mut f64, &mut f64, &mut f64) + Sync + Send> Kernel4 for K4<C> {
    #[inline(always)]
    fn apply(&self, x: &mut f64, y: &mut f64, vx: &mut f64, vy: &mut f64) {
        (self.0)(x, y, vx, vy)
    }
}
#[inline(always)]
fn k4<C: Fn(&mut f64, &mut f64, &mut f64, &mut f64) + Sync + Send>(c: C) -> K4<C> {
    K4(c)
}

/// The plain loop over four columns.
#[inline(always)]
fn loop4<K: Kernel4>(x: &mut [f64], y: &mut [f64], vx: &mut [f64], vy: &mut [f64], f: &K) {
    for (((x, y), vx), vy) in x.iter_mut().zip(y.iter_mut()).zip(vx.iter_mut()).zip(vy.iter_mut()) {
        f.apply(x, y, vx, vy);
    }
}

/// The same loop compiled for AVX2 and FMA: four lanes instead of two, and hardware fused
/// multiply-adds for the explicit `mul_add`s (the sine polynomial). Rust never contracts
/// `a * b + c` into an FMA by itself, and an explicit FMA is correctly rounded on every path,
/// so every lane computes the same IEEE operations as the baseline loop and the results are
/// bit-identical (checked by `vector_paths_are_bit_identical` below).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn loop4_avx2<K: Kernel4>(x: &mut [f64], y: &mut [f64], vx: &mut [f64], vy: &mut [f64], f: &K) {
    loop4(x, y, vx, vy, f)
}

/// The same loop for AVX-512: eight lanes and 32 vector registers (the flight kernels spill
/// with 16). Same operations, same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn loop4_avx512<K: Kernel4>(x: &mut [f64], y: &mut [f64], vx: &mut [f64], vy: &mut [f64], f: &K) {
    loop4(x, y, vx, vy, f)
}

/// Which vector build of the flight loops this CPU runs (`is_x86_feature_detected!` caches the answer).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512dq")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && avx2()
}
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[inline(always)]
fn dispatch4<K: Kernel4>(x: &mut [f64], y: &mut [f64], vx: &mut [f64], vy: &mut [f64], f: &K) {
    #[cfg(target_arch = "x86_64")]
    if avx512() {
        // SAFETY: the CPU supports these features (checked just above).
        return unsafe { loop4_avx512(x, y, vx, vy, f) };
    }
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        // SAFETY: the CPU supports AVX2 and FMA (checked just above).
        return unsafe { loop4_avx2(x, y, vx, vy, f) };
    }
    loop4(x, y, vx, vy, f)
}

#[inline(always)]
fn loop2<K: Kernel2>(x: &mut [f64], y: &mut [f64], f: &K) {
    for (x, y) in x.iter_mut().zip(y.iter_mut()) {
        f.apply(x, y);
    }
}

/// AVX2+FMA build of [`loop2`] (see [`loop4_avx2`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn loop2_avx2<K: Kernel2>(x: &mut [f64], y: &mut [f64], f: &K) {
    loop2(x, y, f)
}

/// AVX-512 build of [`loop2`] (see [`loop4_avx512`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn loop2_avx512<K: Kernel2>(x: &mut [f64], y: &mut [f64], f: &K) {
    loop2(x, y, f)
}

#[inline(always)]
fn dispatch2<K: Kernel2>(x: &mut [f64], y: &mut [f64], f: &K) {
    #[cfg(target_arch = "x86_64")]
    if avx512() {
        // SAFETY: the CPU supports these features (checked just above).
        return unsafe { loop2_avx512(x, y, f) };
    }
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        // SAFETY: the CPU supports AVX2 and FMA (checked just above).
        return unsafe { loop2_avx2(x, y, f) };
    }
    loop2(x, y, f)
}

/// Runs `f(x, y, vx, vy)` on every particle, then `hook` on each block.
#[inline(always)]
fn each4<K: Kernel4, H: Hook>(p: &mut Particles, f: K, hook: &H) {
    if H::ACTIVE {
        return hooked4(p, &f, hook);
    }
    #[cfg(feature = "parallel")]
    if p.len() >= PAR_MIN {
        use rayon::prelude::*;
        p.x.par_chunks_mut(CHUNK)
            .zip(p.y.par_chunks_mut(CHUNK))
            .zip(p.vx.par_chunks_mut(CHUNK))
            .zip(p.vy.par_chunks_mut(CHUNK))
            .for_each(|(((x, y), vx), vy)| dispatch4(x, y, vx, vy, &f));
        return;
    }
    dispatch4(&mut p.x, &mut p.y, &mut p.vx, &mut p.vy, &f);
}

/// [`each4`] with a hook: the particles are split into `hook.ranges()` contiguous ranges, one
/// task each, and every block of a range is flown and then handed to the hook.
fn hooked4<K: Kernel4, H: Hook>(p: &mut Particles, f: &K, hook: &H) {
    let ranges = hook.ranges().max(1);
    let len = p.len().div_ceil(ranges).max(1);
    let run = |q: usize, x: &mut [f64], y: &mut [f64], vx: &mut [f64], vy: &mut [f64]| {
        let blocks =
            x.chunks_mut(BLOCK).zip(y.chunks_mut(BLOCK)).zip(vx.chunks_mut(BLOCK)).zip(vy.chunks_mut(BLOCK));
        for (b, (((x, y), vx), vy)) in blocks.enumerate() {
            dispatch4(x, y, vx, vy, f);
            hook.block(q, q * len + b * BLOCK, x, y);
        }
    };
    #[cfg(feature = "parallel")]
    if ranges > 1 {
        use rayon::prelude::*;
        p.x.par_chunks_mut(len)
            .zip(p.y.par_chunks_mut(len))
            .zip(p.vx.par_chunks_mut(len))
            .zip(p.vy.par_chunks_mut(len))
            .enumerate()
            .for_each(|(q, (((x, y), vx), vy))| run(q, x, y, vx, vy));
        return;
    }
    let ranges =
        p.x.chunks_mut(len).zip(p.y.chunks_mut(len)).zip(p.vx.chunks_mut(len)).zip(p.vy.chunks_mut(len));
    for (q, (((x, y), vx), vy)) in ranges.enumerate() {
        run(q, x, y, vx, vy);
    }
}

/// Runs `f(x, y)` on every particle (tracers and ballistic flight), then `hook` on each block.
#[inline(always)]
fn each2<K: Kernel2, H: Hook>(p: &mut Particles, f: K, hook: &H) {
    if H::ACTIVE {
        return hooked2(p, &f, hook);
    }
    #[cfg(feature = "parallel")]
    if p.len() >= PAR_MIN {
        use rayon::prelude::*;
        p.x.par_chunks_mut(CHUNK).zip(p.y.par_chunks_mut(CHUNK)).for_each(|(x, y)| dispatch2(x, y, &f));
        return;
    }
    dispatch2(&mut p.x, &mut p.y, &f);
}

/// [`each2`] with a hook (see [`hooked4`]).
fn hooked2<K: Kernel2, H: Hook>(p: &mut Particles, f: &K, hook: &H) {
    let ranges = hook.ranges().max(1);
    let len = p.len().div_ceil(ranges).max(1);
    let run = |q: usize, x: &mut [f64], y: &mut [f64]| {
        for (b, (x, y)) in x.chunks_mut(BLOCK).zip(y.chunks_mut(BLOCK)).enumerate() {
            dispatch2(x, y, f);
            hook.block(q, q * len + b * BLOCK, x, y);
        }
    };
    #[cfg(feature = "parallel")]
    if ranges > 1 {
        use rayon::prelude::*;
        p.x.par_chunks_mut(len).zip(p.y.par_chunks_mut(len)).enumerate().for_each(|(q, (x, y))| run(q, x, y));
        return;
    }
    for (q, (x, y)) in p.x.chunks_mut(len).zip(p.y.chunks_mut(len)).enumerate() {
        run(q, x, y);
    }
}

/// Defines a kernel struct with the given fields and an always-inlined per-particle body,
/// so that the body is compiled into both the baseline and the AVX2 loop.
macro_rules! kernel4 {
    ($name:ident<$f:ident> { $($field:ident: $ty:ty),* } |$s:ident, $x:ident, $y:ident, $vx:ident, $vy:ident| $body:block) => {
        struct $name<'a, $f> { $($field: $ty,)* _f: std::marker::PhantomData<&'a $f> }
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
        struct $name<'a, $f> { $($field: $ty,)* _f: std::marker::PhantomData<&'a $f> }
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
pub(super) fn ballistic<H: Hook>(p: &mut Particles, h: f64, l: f64, inv: f64, hook: &H) {
    each4(
        p,
        k4(move |x, y, vx, vy| {
            *x = wrap(*x + h * *vx, l, inv);
            *y = wrap(*y + h * *vy, l, inv);
        }),
        hook,
    );
}

kernel2!(TracerEuler<F> { f0: &'a F, h: f64, l: f64, inv: f64 } |k, x, y| {
    let u = k.f0.velocity(*x, *y);
    *x = wrap(*x + k.h * u[0], k.l, k.inv);
    *y = wrap(*y + k.h * u[1], k.l, k.inv);
});

/// Tracers, EXP1 limit: x += h u(x, t_n) (forward Euler).
pub(super) fn tracer_euler<F: Field, H: Hook>(p: &mut Particles, f0: &F, h: f64, l: f64, inv: f64, hook: &H) {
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
    p: &mut Particles,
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
    p: &mut Particles,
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
    p: &mut Particles,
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
    p: &mut Particles,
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
    p: &mut Particles,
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
    p: &mut Particles,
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
    use crate::flow::Flow;
    use crate::flow::{Amplitude, Sine};

    #[test]
    fn vector_paths_are_bit_identical() {
        let flow = Sine::new(10.0, 10.0, 1.0, Amplitude::Paper);
        let (f0, f1) = (flow.field(0.0, 0.1), flow.field(0.2, 0.1));
        let c = Coefficients::new(0.2, 0.1);
        let n = 1003; // not a multiple of any vector width
        let mut r = crate::rng::stream(1, crate::rng::Purpose::Analysis, 0, 0);
        let cols: Vec<Vec<f64>> = (0..4).map(|_| (0..n).map(|_| 3.0 * r.uniform() - 1.0).collect()).collect();
        let kernel = Etd2 { f0: &f0, f1: &f1, c, l: 1.0, inv: 1.0, _f: Default::default() };
        type Path<'a> = &'a dyn Fn(&mut [f64], &mut [f64], &mut [f64], &mut [f64]);
        let run = |path: Path<'_>| {
            let mut a = cols.clone();
            let [x, y, vx, vy] = &mut a[..] else { unreachable!() };
            path(x, y, vx, vy);
            a
        };
        let reference = run(&|x, y, vx, vy| loop4(x, y, vx, vy, &kernel));
        let mut paths: Vec<(&str, Vec<Vec<f64>>)> =
            vec![("dispatch", run(&|x, y, vx, vy| dispatch4(x, y, vx, vy, &kernel)))];
        #[cfg(target_arch = "x86_64")]
        {
            if avx2() {
                // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                paths.push(("avx2", run(&|x, y, vx, vy| unsafe { loop4_avx2(x, y, vx, vy, &kernel) })));
            }
            if avx512() {
                // SAFETY: the CPU supports AVX-512 (checked just above).
                paths.push(("avx512", run(&|x, y, vx, vy| unsafe { loop4_avx512(x, y, vx, vy, &kernel) })));
            }
        }
        for (name, cols) in &paths {
            for (ca, cb) in reference.iter().zip(cols) {
                assert!(
                    ca.iter().zip(cb).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{name} differs from the baseline loop"
                );
            }
        }
    }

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
