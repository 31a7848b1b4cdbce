//! The loop driver of the free-flight kernels: a per-particle update (a [`Kernel4`] or
//! [`Kernel2`], whose formulas are in [`super::schemes`]) run over the particle columns in a
//! baseline, an AVX2+FMA and an AVX-512 build chosen at run time, serially or over
//! fixed-size chunks with rayon (the result is the same either way: every particle's update
//! depends on that particle alone), with an optional hook on each block.

use super::Hook;
use crate::flow::GROUP;
use crate::particles::Particles;
use std::ops::Range;

/// The columns a flight kernel updates: every particle's, or one species' slots of a mixture
/// (docs/model.md 3.8). Velocities are empty slices for tracers.
pub(crate) struct Cols<'a> {
    pub(crate) x: &'a mut [f64],
    pub(crate) y: &'a mut [f64],
    pub(crate) vx: &'a mut [f64],
    pub(crate) vy: &'a mut [f64],
}

impl<'a> Cols<'a> {
    /// The slots `range` of `p` (velocities only if the particles have them).
    pub(crate) fn of(p: &'a mut Particles, range: Range<usize>) -> Cols<'a> {
        let v = |c: &'a mut Vec<f64>| if c.is_empty() { &mut c[..] } else { &mut c[range.clone()] };
        Cols { x: &mut p.x[range.clone()], y: &mut p.y[range.clone()], vx: v(&mut p.vx), vy: v(&mut p.vy) }
    }
    /// Number of particles.
    pub(crate) fn len(&self) -> usize {
        self.x.len()
    }
    /// Whether there are none.
    pub(crate) fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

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

/// A per-particle update of (x, y, vx, vy). A trait with an always-inlined method rather than
/// a closure, so that the body is inlined into the AVX2 copy of the loop as well.
pub(crate) trait Kernel4: Sync + Send {
    /// Updates one particle in place.
    fn apply(&self, x: &mut f64, y: &mut f64, vx: &mut f64, vy: &mut f64);
    /// Whether the loops run [`Kernel4::apply_group`] on groups of [`GROUP`] particles (and
    /// `apply` on the rest): true for kernels over a field whose
    /// [`crate::flow::Field::velocities`] beats single evaluations.
    const BATCH: bool = false;
    /// Updates a group of particles, each to `apply`'s bits (the default calls `apply`).
    #[inline(always)]
    fn apply_group(
        &self,
        x: &mut [f64; GROUP],
        y: &mut [f64; GROUP],
        vx: &mut [f64; GROUP],
        vy: &mut [f64; GROUP],
    ) {
        for l in 0..GROUP {
            self.apply(&mut x[l], &mut y[l], &mut vx[l], &mut vy[l]);
        }
    }
}

/// A per-particle update of (x, y), for tracers.
pub(crate) trait Kernel2: Sync + Send {
    /// Updates one particle in place.
    fn apply(&self, x: &mut f64, y: &mut f64);
    /// As [`Kernel4::BATCH`].
    const BATCH: bool = false;
    /// As [`Kernel4::apply_group`].
    #[inline(always)]
    fn apply_group(&self, x: &mut [f64; GROUP], y: &mut [f64; GROUP]) {
        for l in 0..GROUP {
            self.apply(&mut x[l], &mut y[l]);
        }
    }
}

/// Wraps a closure as a kernel (forwarding with `#[inline(always)]`).
pub(super) struct K4<C>(C);
impl<C: Fn(&mut f64, &mut f64, &mut f64, &mut f64) + Sync + Send> Kernel4 for K4<C> {
    #[inline(always)]
    fn apply(&self, x: &mut f64, y: &mut f64, vx: &mut f64, vy: &mut f64) {
        (self.0)(x, y, vx, vy)
    }
}
#[inline(always)]
pub(super) fn k4<C: Fn(&mut f64, &mut f64, &mut f64, &mut f64) + Sync + Send>(c: C) -> K4<C> {
    K4(c)
}

/// The plain loop over four columns; a batched kernel ([`Kernel4::BATCH`]) runs on groups of
/// [`GROUP`] particles first. Either way every particle gets `apply`'s bits.
#[inline(always)]
fn loop4<K: Kernel4>(x: &mut [f64], y: &mut [f64], vx: &mut [f64], vy: &mut [f64], f: &K) {
    let (mut x, mut y, mut vx, mut vy) = (x, y, vx, vy);
    if K::BATCH {
        let (xs, xr) = x.as_chunks_mut::<GROUP>();
        let (ys, yr) = y.as_chunks_mut::<GROUP>();
        let (vxs, vxr) = vx.as_chunks_mut::<GROUP>();
        let (vys, vyr) = vy.as_chunks_mut::<GROUP>();
        for (((x, y), vx), vy) in xs.iter_mut().zip(ys.iter_mut()).zip(vxs.iter_mut()).zip(vys.iter_mut()) {
            f.apply_group(x, y, vx, vy);
        }
        (x, y, vx, vy) = (xr, yr, vxr, vyr);
    }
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

/// The loop over two columns (see [`loop4`]).
#[inline(always)]
fn loop2<K: Kernel2>(x: &mut [f64], y: &mut [f64], f: &K) {
    let (mut x, mut y) = (x, y);
    if K::BATCH {
        let (xs, xr) = x.as_chunks_mut::<GROUP>();
        let (ys, yr) = y.as_chunks_mut::<GROUP>();
        for (x, y) in xs.iter_mut().zip(ys.iter_mut()) {
            f.apply_group(x, y);
        }
        (x, y) = (xr, yr);
    }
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
pub(super) fn each4<K: Kernel4, H: Hook>(p: &mut Cols<'_>, f: K, hook: &H) {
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
    dispatch4(p.x, p.y, p.vx, p.vy, &f);
}

/// [`each4`] with a hook: the particles are split into `hook.ranges()` contiguous ranges, one
/// task each, and every block of a range is flown and then handed to the hook.
fn hooked4<K: Kernel4, H: Hook>(p: &mut Cols<'_>, f: &K, hook: &H) {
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
pub(super) fn each2<K: Kernel2, H: Hook>(p: &mut Cols<'_>, f: K, hook: &H) {
    if H::ACTIVE {
        return hooked2(p, &f, hook);
    }
    #[cfg(feature = "parallel")]
    if p.len() >= PAR_MIN {
        use rayon::prelude::*;
        p.x.par_chunks_mut(CHUNK).zip(p.y.par_chunks_mut(CHUNK)).for_each(|(x, y)| dispatch2(x, y, &f));
        return;
    }
    dispatch2(p.x, p.y, &f);
}

/// [`each2`] with a hook (see [`hooked4`]).
fn hooked2<K: Kernel2, H: Hook>(p: &mut Cols<'_>, f: &K, hook: &H) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::schemes::{Coefficients, Etd2, Etd4, Etd4Coefficients};
    use crate::flow::Flow;
    use crate::flow::{Amplitude, Sine};

    #[test]
    fn vector_paths_are_bit_identical() {
        let flow = Sine::new(10.0, 10.0, 1.0, Amplitude::Paper);
        let (f0, fm, f1) = (flow.field(0.0, 0.1), flow.field(0.1, 0.1), flow.field(0.2, 0.1));
        let c = Coefficients::new(0.2, 0.1);
        bit_identical(&Etd2 { f0: &f0, f1: &f1, c, l: 1.0, inv: 1.0 });
        let c = Etd4Coefficients::new(0.2, 0.1);
        bit_identical(&Etd4 { f0: &f0, fm: &fm, f1: &f1, c, l: 1.0, inv: 1.0, _f: Default::default() });
    }

    /// The staged loops of a batched field (a gridded streamfunction, whose velocities come
    /// eight at a time from the cell polynomials where the CPU can) against one particle at
    /// a time.
    #[test]
    fn batched_kernels_are_bit_identical() {
        use crate::flight::schemes::TracerHeun;
        use crate::flow::gridded::{Components, FieldData, Grid, GriddedK, Interpolation, TimeInterpolation};
        use std::sync::Arc;
        let (nx, ny) = (20, 12);
        let frames = 3;
        let psi: Vec<f64> = (0..frames * nx * ny)
            .map(|k| {
                let (f, j, i) = ((k / (nx * ny)) as f64, ((k / nx) % ny) as f64, (k % nx) as f64);
                (0.3 * i + 0.2 * f).sin() * (0.5 * j).cos() + 0.1 * (0.7 * (i + j)).sin()
            })
            .collect();
        let data = FieldData::new(
            "test",
            (nx, ny),
            [0.01, 0.02],
            [1.0 / nx as f64, 1.0 / ny as f64],
            vec![0.0, 0.5, 1.0],
            Components::Psi(psi),
        )
        .unwrap();
        let grid =
            Arc::new(Grid::new(&data, 1.0, Interpolation::Spline, TimeInterpolation::Linear, None).unwrap());
        let flow = GriddedK::<2>::new(grid);
        let (f0, f1) = (flow.field(0.3, 0.4), flow.field(0.5, 0.4));
        const {
            assert!(
                <Etd2<'_, crate::flow::GriddedField<2>> as Kernel4>::BATCH,
                "the gridded ETD2 kernel is staged"
            )
        };
        bit_identical(&Etd2 { f0: &f0, f1: &f1, c: Coefficients::new(0.2, 0.1), l: 1.0, inv: 1.0 });
        bit_identical2(&TracerHeun { f0: &f0, f1: &f1, h: 0.2, l: 1.0, inv: 1.0 });
    }

    /// [`bit_identical`] for a tracer kernel.
    fn bit_identical2<K: Kernel2>(kernel: &K) {
        let n = 1003;
        let mut r = crate::rng::stream(2, crate::rng::Purpose::Analysis, 0, 0);
        let cols: Vec<Vec<f64>> = (0..2).map(|_| (0..n).map(|_| 3.0 * r.uniform() - 1.0).collect()).collect();
        type Path<'a> = &'a dyn Fn(&mut [f64], &mut [f64]);
        let run = |path: Path<'_>| {
            let mut a = cols.clone();
            let [x, y] = &mut a[..] else { unreachable!() };
            path(x, y);
            a
        };
        let reference = run(&|x, y| x.iter_mut().zip(y.iter_mut()).for_each(|(x, y)| kernel.apply(x, y)));
        let mut paths: Vec<(&str, Vec<Vec<f64>>)> = vec![
            ("loop", run(&|x, y| loop2(x, y, kernel))),
            ("dispatch", run(&|x, y| dispatch2(x, y, kernel))),
        ];
        #[cfg(target_arch = "x86_64")]
        {
            if avx2() {
                // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                paths.push(("avx2", run(&|x, y| unsafe { loop2_avx2(x, y, kernel) })));
            }
            if avx512() {
                // SAFETY: the CPU supports AVX-512 (checked just above).
                paths.push(("avx512", run(&|x, y| unsafe { loop2_avx512(x, y, kernel) })));
            }
        }
        same_bits(&reference, &paths);
    }

    fn same_bits(reference: &[Vec<f64>], paths: &[(&str, Vec<Vec<f64>>)]) {
        for (name, cols) in paths {
            for (ca, cb) in reference.iter().zip(cols) {
                assert!(
                    ca.iter().zip(cb).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{name} differs from one particle at a time"
                );
            }
        }
    }

    /// Runs `kernel` through the baseline loop and every vector build this CPU has, and
    /// checks that they give the same bits.
    fn bit_identical<K: Kernel4>(kernel: &K) {
        let n = 1003; // not a multiple of any vector width
        let mut r = crate::rng::stream(1, crate::rng::Purpose::Analysis, 0, 0);
        let cols: Vec<Vec<f64>> = (0..4).map(|_| (0..n).map(|_| 3.0 * r.uniform() - 1.0).collect()).collect();
        type Path<'a> = &'a dyn Fn(&mut [f64], &mut [f64], &mut [f64], &mut [f64]);
        let run = |path: Path<'_>| {
            let mut a = cols.clone();
            let [x, y, vx, vy] = &mut a[..] else { unreachable!() };
            path(x, y, vx, vy);
            a
        };
        // One particle at a time through `apply`, outside any vector build.
        let one_by_one = |x: &mut [f64], y: &mut [f64], vx: &mut [f64], vy: &mut [f64]| {
            for (((x, y), vx), vy) in x.iter_mut().zip(y.iter_mut()).zip(vx.iter_mut()).zip(vy.iter_mut()) {
                kernel.apply(x, y, vx, vy);
            }
        };
        let reference = run(&one_by_one);
        let mut paths: Vec<(&str, Vec<Vec<f64>>)> = vec![
            ("loop", run(&|x, y, vx, vy| loop4(x, y, vx, vy, kernel))),
            ("dispatch", run(&|x, y, vx, vy| dispatch4(x, y, vx, vy, kernel))),
        ];
        #[cfg(target_arch = "x86_64")]
        {
            if avx2() {
                // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                paths.push(("avx2", run(&|x, y, vx, vy| unsafe { loop4_avx2(x, y, vx, vy, kernel) })));
            }
            if avx512() {
                // SAFETY: the CPU supports AVX-512 (checked just above).
                paths.push(("avx512", run(&|x, y, vx, vy| unsafe { loop4_avx512(x, y, vx, vy, kernel) })));
            }
        }
        same_bits(&reference, &paths);
    }
}
