//! The sweep of one band: its initiators drawn in slot order, the data of the next ones
//! prefetched, and each initiator's partner drawn and collided.

use super::FixedRateParams;
use super::bands::Band;
use super::hulls::Hull;
use super::sampler::{SCAN_MAX, Skip};
use super::subindex::SubIndex;
use crate::cells::{CellGrid, SharedMut};
use crate::collide::mixture::Mix;
use crate::collide::{CollisionStats, collide, prefetch, sample_normal};
use crate::rng::{Purpose, Stream, stream};

/// How many initiations ahead the sweep prefetches a stencil (and twice that, the initiator).
const AHEAD: usize = 2;

/// Everything a band task needs. Velocities and the per-slot and per-cell buffers are shared
/// through raw pointers: tasks running at the same time own disjoint stencils (see
/// [`make_bands`](super::bands::make_bands)), so no slot or cell is touched by two of them.
pub(super) struct Ctx<'a> {
    pub(super) order: &'a [u32],
    pub(super) x: &'a [f64],
    pub(super) y: &'a [f64],
    pub(super) vx: SharedMut<f64>,
    pub(super) vy: SharedMut<f64>,
    pub(super) last: Option<SharedMut<f64>>,
    pub(super) chosen: SharedMut<u32>,
    pub(super) hulls: SharedMut<Hull>,
    pub(super) grid: &'a CellGrid,
    pub(super) sub_k: usize,
    pub(super) sub: &'a SubIndex,
    pub(super) mix: Option<&'a Mix>,
    pub(super) r2: f64,
    pub(super) length: f64,
    pub(super) inv: f64,
    pub(super) t: f64,
    pub(super) tag: u32,
    pub(super) params: FixedRateParams,
    pub(super) ln_1mp: f64,
    pub(super) seed: u64,
    pub(super) step: u64,
    /// Whether a band of an earlier colour met a crowded stencil in this step (and so may
    /// have cached speed bounds that collisions must keep up to date).
    pub(super) crowded_before: bool,
}

impl Ctx<'_> {
    #[inline(always)]
    pub(super) fn v(&self, j: usize) -> [f64; 2] {
        // SAFETY: j < N, and j lies in the stencil owned by the running task.
        unsafe { [*self.vx.get().add(j), *self.vy.get().add(j)] }
    }
    #[inline(always)]
    pub(super) fn set_v(&self, j: usize, v: [f64; 2]) {
        // SAFETY: as in `v`.
        unsafe {
            *self.vx.get().add(j) = v[0];
            *self.vy.get().add(j) = v[1];
        }
    }
    #[inline(always)]
    pub(super) fn chosen(&self, j: usize) -> u32 {
        // SAFETY: as in `v`.
        unsafe { *self.chosen.get().add(j) }
    }

    pub(super) fn band(&self, band: &Band) -> CollisionStats {
        let mut st = CollisionStats::default();
        let mut rng = stream(self.seed, Purpose::FixedRate, self.step, band.index);
        let n = self.grid.n();
        // The band's slots are one range of `order`: rows are whole and cells row-major.
        let (lo, hi) = (self.grid.start(band.rows.0 * n), self.grid.start(band.rows.1 * n));
        // The initiators are drawn first, so that the data of the next ones can be fetched
        // from memory while the current one collides: each initiation needs about a dozen
        // cache lines that the sweep has not touched yet.
        let mut slots = Vec::with_capacity(((hi - lo) as f64 * -self.ln_1mp * 1.2) as usize + 8);
        let mut k = lo.saturating_add(rng.geometric(self.ln_1mp) as usize);
        while k < hi {
            slots.push(k as u32);
            k = k.saturating_add(1).saturating_add(rng.geometric(self.ln_1mp) as usize);
        }
        for (m, &k) in slots.iter().enumerate() {
            if let Some(&far) = slots.get(m + 2 * AHEAD) {
                self.prefetch_particle(self.order[far as usize] as usize);
            }
            if let Some(&near) = slots.get(m + AHEAD) {
                self.prefetch_stencil(self.order[near as usize] as usize);
            }
            self.initiate(self.order[k as usize] as usize, &mut rng, &mut st);
        }
        st
    }

    /// Asks for the cache lines of particle i's position and velocity.
    #[inline(always)]
    fn prefetch_particle(&self, i: usize) {
        prefetch(self.x.as_ptr().wrapping_add(i));
        prefetch(self.y.as_ptr().wrapping_add(i));
        prefetch(self.vx.get().wrapping_add(i).cast_const());
        prefetch(self.vy.get().wrapping_add(i).cast_const());
    }

    /// Asks for the cache lines that the scan of particle i's stencil reads first: the slot
    /// lists of its three rows and the positions of their first and last particles.
    #[inline(always)]
    fn prefetch_stencil(&self, i: usize) {
        let (cx, cy) = self.grid.coords(self.x[i], self.y[i]);
        let n = self.grid.n();
        if n < 3 {
            return;
        }
        for row in [(cy + n - 1) % n, cy, (cy + 1) % n] {
            let a = self.grid.start(row * n + cx.saturating_sub(1));
            let b = self.grid.start(row * n + (cx + 2).min(n)).max(a + 1).min(self.order.len());
            for k in [a, b - 1] {
                if let Some(&j) = self.order.get(k) {
                    prefetch(self.order.as_ptr().wrapping_add(k));
                    prefetch(self.x.as_ptr().wrapping_add(j as usize));
                    prefetch(self.y.as_ptr().wrapping_add(j as usize));
                }
            }
        }
    }

    fn initiate(&self, i: usize, rng: &mut Stream, st: &mut CollisionStats) {
        st.initiations += 1;
        let (cx, cy) = self.grid.coords(self.x[i], self.y[i]);
        let s = self.stencil(cx, cy);
        st.max_crowd = st.max_crowd.max(s.total as u64);
        let pick = if s.total <= SCAN_MAX {
            st.candidates += s.total as u64;
            self.scan_small(i, &s, rng)
        } else if self.sub_k >= 2 {
            let near = self.near(self.x[i], self.y[i]);
            if near.total <= SCAN_MAX {
                st.candidates += near.total as u64;
                self.scan_small(i, &near, rng)
            } else {
                self.reject(i, &near, rng, &mut st.candidates)
            }
        } else {
            self.reject(i, &s, rng, &mut st.candidates)
        };
        let (j, w) = match pick {
            Ok(pair) => pair,
            Err(Skip::Lonely) => {
                st.lonely += 1;
                return;
            }
            Err(Skip::Still) => {
                st.still += 1;
                return;
            }
        };
        st.max_g = st.max_g.max(w);
        let (mut vi, mut vj) = (self.v(i), self.v(j));
        let nrm = sample_normal(rng, [vi[0] - vj[0], vi[1] - vj[1]], self.params.normal);
        let pair = self.mix.map(|m| (m, m.pair(i, j)));
        let mut r = pair.map_or(self.params.restitution.r, |(m, (ij, _))| m.restitution(ij));
        // Collision times are kept only when the TC guard is on.
        if let Some(last) = self.last {
            // SAFETY: i and j are slots of the running task's stencil.
            let (li, lj) = unsafe { (&mut *last.get().add(i), &mut *last.get().add(j)) };
            let elastic;
            (r, elastic) = self.params.restitution.tc_guarded_pair(r, self.t, li, lj);
            st.tc_elastic += u64::from(elastic);
        }
        st.dissipated += match pair {
            Some((m, pair)) => m.collide(pair, &mut vi, &mut vj, nrm, r),
            None => collide(&mut vi, &mut vj, nrm, r),
        };
        st.collisions += 1;
        self.set_v(i, vi);
        self.set_v(j, vj);
        // SAFETY: slot i belongs to the running task.
        unsafe { *self.chosen.get().add(i) = j as u32 };
        // Cached speed bounds exist only where a crowded stencil was met in this step: before
        // this colour, or in this band (stencils of other bands of the colour are disjoint).
        // Skipping the check otherwise saves two cache misses per collision.
        if self.crowded_before || st.max_crowd > SCAN_MAX as u64 {
            self.raise_hull(cy * self.grid.n() + cx, vi);
            self.raise_hull(self.grid.cell_of(self.x[j], self.y[j]), vj);
        }
    }
}
