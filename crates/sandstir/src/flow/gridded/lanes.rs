//! The velocity of a streamfunction field at eight points at once, from the cell polynomials
//! ([`Grid::cell_velocity`]), with AVX-512 gathers.
//!
//! The compiler does not vectorise the scalar evaluation: each point reads its own cell's
//! block, a load whose address depends on the data, and without an explicit gather the flight
//! loop runs one particle at a time. Here each of the 24 numbers of a cell block is gathered
//! for eight points into one register, and the blend over the frames and the Horner steps run
//! on the eight lanes. Every lane does the IEEE operations of the scalar path in the same
//! order (separate multiplies and adds, never fused; the same floor, the same index
//! arithmetic), so the results are the scalar path's to the bit; `lanes_give_the_scalar_bits`
//! in the tests checks it.

use super::{CELL_WIDTH, Grid, Terms};
use crate::flow::LANES;

impl Grid {
    /// Whether this CPU runs [`Grid::cell_velocity8`] (AVX-512 F and DQ: 64-bit lane
    /// conversions and multiplies).
    pub(super) fn gathers() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// [`Grid::cell_velocity`] at eight points.
    ///
    /// # Safety
    /// The CPU must support AVX-512 F and DQ ([`Grid::gathers`]), and the grid must have its
    /// cell polynomials.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq")]
    #[inline]
    pub(super) unsafe fn cell_velocity8<const K: usize>(
        &self,
        terms: &Terms<K>,
        x: &[f64; LANES],
        y: &[f64; LANES],
    ) -> [[f64; LANES]; 2] {
        use std::arch::x86_64::*;
        debug_assert!(!self.cells.is_empty());
        // The cell and the position inside it, as Grid::locate: s = (x - o) / h, t = s -
        // floor(s), and the index wrapped once each way, then clamped.
        let locate = |p: &[f64; LANES], axis: usize, n: usize| {
            // SAFETY: `p` holds LANES = 8 f64, one unaligned 512-bit load.
            let p = unsafe { _mm512_loadu_pd(p.as_ptr()) };
            let s = _mm512_mul_pd(_mm512_sub_pd(p, _mm512_set1_pd(self.origin[axis])), _mm512_set1_pd(self.inv_h[axis]));
            let f = _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(s);
            let t = _mm512_sub_pd(s, f);
            let n = _mm512_set1_epi64(n as i64);
            let zero = _mm512_setzero_si512();
            let i = _mm512_cvttpd_epi64(f);
            let i = _mm512_mask_add_epi64(i, _mm512_cmplt_epi64_mask(i, zero), i, n);
            let i = _mm512_mask_sub_epi64(i, _mm512_cmpge_epi64_mask(i, n), i, n);
            let i = _mm512_min_epi64(_mm512_max_epi64(i, zero), _mm512_sub_epi64(n, _mm512_set1_epi64(1)));
            (i, t)
        };
        let (i, tx) = locate(x, 0, self.nx);
        let (j, ty) = locate(y, 1, self.ny);
        // First number of each lane's block in frame 0, in f64 units.
        let cell = _mm512_add_epi64(_mm512_mullo_epi64(j, _mm512_set1_epi64(self.nx as i64)), i);
        let width = _mm512_set1_epi64(CELL_WIDTH as i64);
        let per = self.nx * self.ny;
        let base = self.cells.as_ptr();
        let mut p = [_mm512_setzero_pd(); CELL_WIDTH];
        for e in 0..K {
            let start = _mm512_mullo_epi64(
                _mm512_add_epi64(cell, _mm512_set1_epi64((terms.frames[e] as usize * per) as i64)),
                width,
            );
            let w = _mm512_set1_pd(terms.w[e]);
            for (m, q) in p.iter_mut().enumerate() {
                // SAFETY: every lane's block start is (frame * nx * ny + j * nx + i) * CELL_WIDTH
                // with frame < frames (Terms), j < ny and i < nx (clamped above), so start + m
                // lies in `cells`, which holds frames * nx * ny blocks.
                let v = unsafe { _mm512_i64gather_pd::<8>(start, base.add(m)) };
                *q = if K == 1 { v } else { _mm512_add_pd(*q, _mm512_mul_pd(w, v)) };
            }
        }
        let (add, mul) = (_mm512_add_pd, _mm512_mul_pd);
        let cubic = |r: &[__m512d]| add(mul(add(mul(add(mul(r[3], tx), r[2]), tx), r[1]), tx), r[0]);
        let quadratic = |r: &[__m512d]| add(mul(add(mul(r[2], tx), r[1]), tx), r[0]);
        let u = add(mul(add(mul(cubic(&p[8..12]), ty), cubic(&p[4..8])), ty), cubic(&p[0..4]));
        let v = add(
            mul(add(mul(add(mul(quadratic(&p[21..24]), ty), quadratic(&p[18..21])), ty), quadratic(&p[15..18])), ty),
            quadratic(&p[12..15]),
        );
        let mut out = [[0.0; LANES]; 2];
        // SAFETY: each row of `out` holds 8 f64, one unaligned 512-bit store.
        unsafe {
            _mm512_storeu_pd(out[0].as_mut_ptr(), u);
            _mm512_storeu_pd(out[1].as_mut_ptr(), v);
        }
        out
    }
}
