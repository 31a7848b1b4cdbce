//! The draw of a partner j with probability |g_ij| / sum_k |g_ik| among the neighbours of
//! an initiator: an exact scan for small stencils, rejection against the stencil's speed
//! bound for crowded ones, with the exact scan as fallback.

use super::stencil::Stencil;
use super::sweep::Ctx;
use crate::particles::min_image;
use crate::rng::Stream;

/// Stencils up to this many particles are scanned exactly.
pub(super) const SCAN_MAX: usize = 64;
/// Rejection attempts before falling back to the exact scan, at least; a stencil of m
/// particles allows m/2 attempts (an attempt costs a random access, a scanned entry a
/// sequential one), so the expected work per initiation is min(1/p_accept, ~1.5 m).
const MAX_ATTEMPTS: usize = 32;

pub(super) enum Skip {
    Lonely,
    Still,
}

impl Ctx<'_> {
    /// Whether j is an admissible partner of i; returns the relative velocity if so.
    #[inline(always)]
    fn admissible(&self, i: usize, j: usize, xi: f64, yi: f64, vi: [f64; 2]) -> Option<[f64; 2]> {
        if j == i {
            return None;
        }
        let dx = min_image(self.x[j] - xi, self.length, self.inv);
        let dy = min_image(self.y[j] - yi, self.length, self.inv);
        if dx * dx + dy * dy >= self.r2 || self.chosen(j) == i as u32 {
            return None;
        }
        let vj = self.v(j);
        Some([vi[0] - vj[0], vi[1] - vj[1]])
    }

    /// Exact draw of a partner with probability proportional to |g| by a two-pass scan.
    /// Returns (partner, |g|), or the reason for skipping.
    fn scan(&self, i: usize, s: &Stencil, rng: &mut Stream, work: &mut u64) -> Result<(usize, f64), Skip> {
        *work += s.total as u64;
        let (xi, yi, vi) = (self.x[i], self.y[i], self.v(i));
        let mut sum = 0.0;
        let mut any = false;
        for r in &s.ranges[..s.nranges] {
            for &j in &self.order[r.clone()] {
                let j = j as usize;
                if let Some(g) = self.admissible(i, j, xi, yi, vi) {
                    any = true;
                    sum += (g[0] * g[0] + g[1] * g[1]).sqrt();
                }
            }
        }
        if !any {
            return Err(Skip::Lonely);
        }
        if sum == 0.0 {
            return Err(Skip::Still);
        }
        let target = rng.uniform() * sum;
        let mut acc = 0.0;
        let mut last = (usize::MAX, 0.0);
        for r in &s.ranges[..s.nranges] {
            for &j in &self.order[r.clone()] {
                let j = j as usize;
                if let Some(g) = self.admissible(i, j, xi, yi, vi) {
                    let w = (g[0] * g[0] + g[1] * g[1]).sqrt();
                    if w > 0.0 {
                        acc += w;
                        last = (j, w);
                        if acc > target {
                            return Ok(last);
                        }
                    }
                }
            }
        }
        Ok(last) // rounding left target at the very end: the last positive weight
    }

    /// [`Ctx::scan`] for stencils of at most SCAN_MAX particles, in one pass: the admissible
    /// neighbours and their weights go to a buffer on the stack, then one is drawn.
    pub(super) fn scan_small(&self, i: usize, s: &Stencil, rng: &mut Stream) -> Result<(usize, f64), Skip> {
        let (xi, yi, vi) = (self.x[i], self.y[i], self.v(i));
        // Left uninitialised: zeroing 1 KiB per initiation cost more than the scan itself.
        let mut buf = [std::mem::MaybeUninit::<(u32, f64)>::uninit(); SCAN_MAX];
        let mut m = 0;
        let mut sum = 0.0;
        for r in &s.ranges[..s.nranges] {
            for &j in &self.order[r.clone()] {
                let j = j as usize;
                if let Some(g) = self.admissible(i, j, xi, yi, vi) {
                    let w = (g[0] * g[0] + g[1] * g[1]).sqrt();
                    buf[m].write((j as u32, w));
                    m += 1;
                    sum += w;
                }
            }
        }
        if m == 0 {
            return Err(Skip::Lonely);
        }
        if sum == 0.0 {
            return Err(Skip::Still);
        }
        // Same draw as the two-pass scan: the first neighbour whose cumulative weight exceeds
        // U * sum, or the last positive weight if rounding leaves U * sum at the very end.
        let target = rng.uniform() * sum;
        let mut acc = 0.0;
        let mut last = (usize::MAX, 0.0);
        for entry in &buf[..m] {
            // SAFETY: entries 0..m were written in the loop above.
            let (j, w) = unsafe { entry.assume_init() };
            if w > 0.0 {
                acc += w;
                last = (j as usize, w);
                if acc > target {
                    break;
                }
            }
        }
        Ok(last)
    }

    /// Rejection draw for crowded stencils; falls back to [`Ctx::scan`].
    pub(super) fn reject(
        &self,
        i: usize,
        s: &Stencil,
        rng: &mut Stream,
        work: &mut u64,
    ) -> Result<(usize, f64), Skip> {
        let (xi, yi, vi) = (self.x[i], self.y[i], self.v(i));
        let bound = self.stencil_bound(vi, s);
        if bound == 0.0 {
            // Every particle of the stencil moves with v_i: no neighbour can be drawn (all
            // weights are 0). Counted as still without the O(m) scan that would tell a lonely
            // initiator apart; either way nothing collides.
            return Err(Skip::Still);
        }
        let total = s.total.min(u32::MAX as usize) as u32;
        for _ in 0..MAX_ATTEMPTS.max(s.total / 2) {
            *work += 1;
            let j = self.order[s.slot(rng.below(total) as usize)] as usize;
            if let Some(g) = self.admissible(i, j, xi, yi, vi) {
                let w = (g[0] * g[0] + g[1] * g[1]).sqrt();
                if rng.uniform() * bound < w {
                    return Ok((j, w));
                }
            }
        }
        self.scan(i, s, rng, work)
    }
}
