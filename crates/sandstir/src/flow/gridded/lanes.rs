//! The velocity of a streamfunction field at eight points at once, from the cell polynomials
//! ([`Grid::cell_velocity`]), with AVX-512.
//!
//! The compiler does not vectorise the scalar evaluation: each point reads its own cell's
//! block, a load whose address depends on the data, so the flight loop ran one particle at a
//! time. Here each point's block (24 numbers, three 512-bit loads) is blended over the frames,
//! the eight blocks are transposed so that one register holds one number of every block, and
//! the Horner steps run on eight lanes. Hardware gathers would skip the transpose, but on
//! the Skylake server this was measured on (its microcode mitigates the gather data-sampling
//! flaw) a gather of eight numbers took about 37 cycles against about 5 before: 48 of them per
//! eight ETD2 steps cost more than the scalar loop. Every lane does the IEEE operations of the
//! scalar path in the same order (separate multiplies and adds, never fused; the same floor,
//! the same index arithmetic; the shuffles move bits), so the results are the scalar path's to
//! the bit; `velocities_give_the_scalar_bits` in the tests checks it.

use super::{CELL_WIDTH, Grid, Terms};
/// Points per register.
const LANES: usize = 8;

impl Grid {
    /// Whether this CPU runs [`Grid::cell_velocities`] (AVX-512 F and DQ: 64-bit lane
    /// conversions).
    pub(super) fn has_lanes() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// [`Grid::cell_velocity`] at every point `(x[k], y[k])`, into `(u[k], v[k])`: eight
    /// points at a time, the rest one by one.
    ///
    /// # Safety
    /// The CPU must support AVX-512 F and DQ ([`Grid::has_lanes`]), and the grid must have its
    /// cell polynomials.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq")]
    pub(super) unsafe fn cell_velocities<const K: usize>(
        &self,
        terms: &Terms<K>,
        x: &[f64],
        y: &[f64],
        u: &mut [f64],
        v: &mut [f64],
    ) {
        use std::arch::x86_64::*;
        let n = x.len().min(y.len()).min(u.len()).min(v.len());
        let whole = n - n % LANES;
        for k in (0..whole).step_by(LANES) {
            // SAFETY: k + 8 <= n, within every slice: unaligned 512-bit loads and stores.
            unsafe {
                let (px, py) = (_mm512_loadu_pd(x.as_ptr().add(k)), _mm512_loadu_pd(y.as_ptr().add(k)));
                let (pu, pv) = self.cell_velocity8(terms, px, py);
                _mm512_storeu_pd(u.as_mut_ptr().add(k), pu);
                _mm512_storeu_pd(v.as_mut_ptr().add(k), pv);
            }
        }
        for k in whole..n {
            [u[k], v[k]] = self.cell_velocity(terms, x[k], y[k]);
        }
    }

    /// [`Grid::cell_velocity`] at eight points, one per lane.
    ///
    /// # Safety
    /// As [`Grid::cell_velocities`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq")]
    #[inline]
    unsafe fn cell_velocity8<const K: usize>(
        &self,
        terms: &Terms<K>,
        x: std::arch::x86_64::__m512d,
        y: std::arch::x86_64::__m512d,
    ) -> (std::arch::x86_64::__m512d, std::arch::x86_64::__m512d) {
        use std::arch::x86_64::*;
        debug_assert!(!self.cells.is_empty());
        // The cell and the position inside it, as Grid::locate: s = (x - o) / h and t = s -
        // floor(s). The index is wrapped once each way and clamped in f64, where every
        // integer involved is exact (|floor(s)| < 2^53 or it is clamped), so it is the
        // scalar path's integer arithmetic without the slow 64-bit lane multiply; NaN and
        // infinities clamp to the same cells as there (max returns 0 for NaN).
        let locate = |p: __m512d, axis: usize, n: usize| {
            let s = _mm512_mul_pd(
                _mm512_sub_pd(p, _mm512_set1_pd(self.origin[axis])),
                _mm512_set1_pd(self.inv_h[axis]),
            );
            let f = _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(s);
            let t = _mm512_sub_pd(s, f);
            let (zero, n) = (_mm512_setzero_pd(), _mm512_set1_pd(n as f64));
            let i = _mm512_mask_add_pd(f, _mm512_cmp_pd_mask::<_CMP_LT_OQ>(f, zero), f, n);
            let i = _mm512_mask_sub_pd(i, _mm512_cmp_pd_mask::<_CMP_GE_OQ>(i, n), i, n);
            let i = _mm512_min_pd(_mm512_max_pd(i, zero), _mm512_sub_pd(n, _mm512_set1_pd(1.0)));
            (i, t)
        };
        let (i, tx) = locate(x, 0, self.nx);
        let (j, ty) = locate(y, 1, self.ny);
        let mut cell = [0u64; LANES];
        let c = _mm512_add_pd(_mm512_mul_pd(j, _mm512_set1_pd(self.nx as f64)), i);
        // SAFETY: `cell` holds 8 u64, one unaligned 512-bit store.
        unsafe { _mm512_storeu_si512(cell.as_mut_ptr().cast(), _mm512_cvttpd_epu64(c)) };
        let per = self.nx * self.ny;
        // Each lane's block, blended over the frames lane by lane (the scalar path's multiply
        // and add per number, in the same frame order), as three registers of 8 numbers.
        let mut rows = [[_mm512_setzero_pd(); 3]; LANES];
        for (l, row) in rows.iter_mut().enumerate() {
            for e in 0..K {
                let start = (terms.frames[e] as usize * per + cell[l] as usize) * CELL_WIDTH;
                debug_assert!(start + CELL_WIDTH <= 8 * self.cells.len());
                let w = _mm512_set1_pd(terms.w[e]);
                for (r, q) in row.iter_mut().enumerate() {
                    // SAFETY: frame < frames (Terms) and the cell is below nx * ny (j < ny and
                    // i < nx, clamped above), so the block start + 24 numbers lie in `cells`,
                    // which holds frames * nx * ny blocks; this reads numbers 8 r .. 8 r + 8,
                    // one whole 64-byte line (blocks are 3 lines, the vector is 64-aligned).
                    let v = unsafe { _mm512_load_pd(self.cell_numbers().add(start + 8 * r)) };
                    *q = if K == 1 { v } else { _mm512_add_pd(*q, _mm512_mul_pd(w, v)) };
                }
            }
        }
        // Transpose: p[m] holds number m of every lane's block (shuffles move bits only).
        let mut p = [_mm512_setzero_pd(); CELL_WIDTH];
        for r in 0..3 {
            let t: [__m512d; 8] = std::array::from_fn(|k| {
                let (a, b) = (rows[k & !1][r], rows[k | 1][r]);
                if k % 2 == 0 { _mm512_unpacklo_pd(a, b) } else { _mm512_unpackhi_pd(a, b) }
            });
            // t[2q] = (lane 2q, 2q+1) pairs of numbers 0, 2, 4, 6; t[2q+1] of numbers 1, 3, 5, 7.
            let even = |a, b| _mm512_shuffle_f64x2::<0x88>(a, b);
            let odd = |a, b| _mm512_shuffle_f64x2::<0xDD>(a, b);
            // Lanes 0-3 and 4-7: numbers (0, 4), (2, 6), (1, 5), (3, 7) in 128-bit pieces.
            let lo = [even(t[0], t[2]), odd(t[0], t[2]), even(t[1], t[3]), odd(t[1], t[3])];
            let hi = [even(t[4], t[6]), odd(t[4], t[6]), even(t[5], t[7]), odd(t[5], t[7])];
            for (q, m) in [(0, 0), (1, 2), (2, 1), (3, 3)] {
                p[8 * r + m] = even(lo[q], hi[q]);
                p[8 * r + m + 4] = odd(lo[q], hi[q]);
            }
        }
        let (add, mul) = (_mm512_add_pd, _mm512_mul_pd);
        let cubic = |r: &[__m512d]| add(mul(add(mul(add(mul(r[3], tx), r[2]), tx), r[1]), tx), r[0]);
        let quadratic = |r: &[__m512d]| add(mul(add(mul(r[2], tx), r[1]), tx), r[0]);
        let u = add(mul(add(mul(cubic(&p[8..12]), ty), cubic(&p[4..8])), ty), cubic(&p[0..4]));
        let v = add(
            mul(
                add(
                    mul(add(mul(quadratic(&p[21..24]), ty), quadratic(&p[18..21])), ty),
                    quadratic(&p[15..18]),
                ),
                ty,
            ),
            quadratic(&p[12..15]),
        );
        (u, v)
    }
}
