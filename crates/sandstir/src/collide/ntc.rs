//! Bird's No-Time-Counter scheme in 2D, for hard disks or Maxwell molecules (docs/model.md 3.5,
//! 3.6).
//!
//! Per cell of area A_c holding N_c particles and per step dt, the scheme examines
//! N_cand = 1/2 N_c (N_c - 1) W dt / A_c candidate pairs drawn uniformly from the cell and
//! accepts each with probability w(g)/W, where w(g) = sigma_T |g| (hard disks, sigma_T = 2
//! sigma) or w = K (Maxwell molecules, always accepted) and W >= w for every pair of the cell.
//!
//! Two departures from Bird's recipe, both exact in expectation:
//! - W is not a running maximum but an upper bound recomputed each step from the cell's
//!   velocity bounding box, sigma_T * diag. It can never be exceeded, so no "raise and accept"
//!   bias, and it shrinks when the gas cools.
//! - The fractional part of N_cand is resolved by stochastic rounding (floor(N_cand + U))
//!   instead of a remainder carried in each cell: the same expected count, and no cell state.
//!
//! **Index, not sort.** The particles are not moved into cell order every step: the step
//! builds an index (`order[start(c)..start(c + 1)]` lists the slots of cell c, stable), with
//! the cell keys counted inside the free flight when the engine runs it, and physically
//! reorders the state only every [`REORDER_EVERY`] steps (a schedule fixed by the step
//! number, so a resumed run reorders when the uninterrupted one would). Particles move a
//! fraction of a cell per step in a DSMC run, so between reorders the slots of one cell stay
//! within a few rows of cells in memory, and the indirect reads hit the cache. A full sort
//! every step gathered all six columns through a scratch column: 40 % of the step. The
//! periodic reorder needs no scratch column either: that permutation is local, and
//! `permute_local` rewrites the columns through a ring that holds the window around each
//! block of slots (a few per cent of a column).
//!
//! Cells are independent: blocks of CELL_BLOCK cells run in parallel, each block with its own
//! stream (seed, step, block), so the result is the same for any thread count.

use super::mixture::Mix;
use super::{CollisionStats, Normal, Restitution, collide, prefetch, sample_normal_with_norm};
use crate::cells::{CellGrid, Counter, SharedMut, permute_local};
use crate::particles::Particles;
use crate::rng::{Purpose, stream};

/// Pair weight of the NTC scheme.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kernel {
    /// Hard disks: w = sigma_T |g| with sigma_T = 2 sigma (the total cross-section, a length).
    HardDisk {
        /// Disk diameter sigma.
        diameter: f64,
    },
    /// Maxwell molecules: w = K, independent of g.
    Maxwell {
        /// Pair rate constant K (area per time): each particle collides at nu = K n'.
        k: f64,
    },
}

/// Parameters of an NTC model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NtcParams {
    /// Pair weight.
    pub kernel: Kernel,
    /// Restitution law.
    pub restitution: Restitution,
    /// Normal law.
    pub normal: Normal,
    /// Cells per side.
    pub cells: usize,
}

/// Cells per rayon task and per random stream (fixed, so the draws and the merged stats do
/// not depend on the thread count).
const CELL_BLOCK: usize = 256;
/// How many cells ahead the sweep asks for the velocities it will read. Between reorders the
/// slots of a cell are spread over a few rows of cells, a pattern the hardware prefetcher
/// does not follow: the first read of each line was 14 % of the step's samples. The hint
/// gains a few per cent in A/B runs (within this VM's noise; 4 and 12 cells ahead alike).
const AHEAD: usize = 4;
/// Steps between two physical reorderings of the particles by cell.
pub const REORDER_EVERY: u64 = 8;

/// The NTC collision model with its grid and work buffers.
#[derive(Clone, Debug)]
pub struct Ntc {
    params: NtcParams,
    grid: CellGrid,
    /// `order[start(c)..start(c + 1)]`: the slots of cell c.
    order: Vec<u32>,
    /// The cell key of each slot while indexing.
    keys: Vec<u32>,
    /// A mixture's species (docs/model.md 3.8); `None` for one species.
    mix: Option<Box<Mix>>,
}

impl Ntc {
    /// NTC on a box of side `length`.
    pub fn new(params: NtcParams, length: f64) -> Self {
        Ntc {
            params,
            grid: CellGrid::new(params.cells, length),
            order: Vec::new(),
            keys: Vec::new(),
            mix: None,
        }
    }
    /// The same model for a mixture of species (masses, pair restitution and, for hard
    /// disks, the pair cross-sections in `mix`).
    pub fn with_mixture(mut self, mix: Mix) -> Self {
        self.mix = Some(Box::new(mix));
        self
    }
    /// The parameters.
    pub fn params(&self) -> &NtcParams {
        &self.params
    }
    /// The cell grid.
    pub fn grid(&self) -> &CellGrid {
        &self.grid
    }
    /// Memory held by the buffers, in bytes.
    pub fn bytes(&self) -> usize {
        self.grid.bytes()
            + 4 * (self.order.capacity() + self.keys.capacity())
            + self.mix.as_ref().map_or(0, |m| m.bytes())
    }

    /// A counter that indexes the particles by cell as it sees them; give it to the free
    /// flight ([`crate::flight::advance_with`]) and then call [`Ntc::step_counted`].
    pub fn counter(&mut self, np: usize) -> Counter<'_> {
        self.keys.resize(np, 0);
        self.grid.counter(&mut self.keys)
    }

    /// Indexes the particles by cell and runs one collision step of length `dt` ending at
    /// time `t`, step number `step`.
    pub fn step(&mut self, p: &mut Particles, dt: f64, t: f64, step: u64, seed: u64) -> CollisionStats {
        self.counter(p.len()).count_all(&p.x, &p.y);
        self.step_counted(p, dt, t, step, seed)
    }

    /// [`Ntc::step`] after a [`Ntc::counter`] saw the current positions of every particle.
    pub fn step_counted(
        &mut self,
        p: &mut Particles,
        dt: f64,
        t: f64,
        step: u64,
        seed: u64,
    ) -> CollisionStats {
        assert_eq!(self.keys.len(), p.len(), "step_counted without a counter over the particles");
        self.grid.finish_unmarked(&mut self.order, &mut self.keys);
        if step.is_multiple_of(REORDER_EVERY) && self.grid.n() > 1 {
            if let Some(mix) = &mut self.mix {
                mix.reorder(p, &mut self.order, &mut self.keys);
            } else {
                permute_local(p, &self.order, &mut self.keys);
                for (k, o) in self.order.iter_mut().enumerate() {
                    *o = k as u32;
                }
            }
        }
        if p.len() < 2 {
            return CollisionStats::default();
        }
        let cells = self.grid.cells();
        let side = self.grid.side();
        let ctx = CellCtx {
            vx: SharedMut(p.vx.as_mut_ptr()),
            vy: SharedMut(p.vy.as_mut_ptr()),
            last: if p.last_collision.is_empty() {
                None
            } else {
                Some(SharedMut(p.last_collision.as_mut_ptr()))
            },
            order: &self.order,
            grid: &self.grid,
            mix: self.mix.as_deref(),
            params: self.params,
            dt_over_area: dt / (side * side),
            t,
        };
        let blocks = cells.div_ceil(CELL_BLOCK);
        let run = |b: usize| {
            let mut st = CollisionStats::default();
            let mut rng = stream(seed, Purpose::Ntc, step, b as u64);
            for c in b * CELL_BLOCK..((b + 1) * CELL_BLOCK).min(cells) {
                if c + AHEAD < cells {
                    ctx.prefetch_cell(c + AHEAD);
                }
                ctx.cell(c, &mut rng, &mut st);
            }
            st
        };
        #[cfg(feature = "parallel")]
        let parts: Vec<CollisionStats> = if blocks > 1 && p.len() >= 16 * 1024 {
            use rayon::prelude::*;
            (0..blocks).into_par_iter().map(run).collect()
        } else {
            (0..blocks).map(run).collect()
        };
        #[cfg(not(feature = "parallel"))]
        let parts: Vec<CollisionStats> = (0..blocks).map(run).collect();
        let mut total = CollisionStats::default();
        for s in &parts {
            total.merge(s);
        }
        total
    }
}

struct CellCtx<'a> {
    vx: SharedMut<f64>,
    vy: SharedMut<f64>,
    last: Option<SharedMut<f64>>,
    order: &'a [u32],
    grid: &'a CellGrid,
    mix: Option<&'a Mix>,
    params: NtcParams,
    dt_over_area: f64,
    t: f64,
}

impl CellCtx<'_> {
    /// Asks for the cache lines holding the velocities of cell c's particles.
    #[inline(always)]
    fn prefetch_cell(&self, c: usize) {
        let (lo, hi) = (self.grid.start(c), self.grid.start(c + 1));
        for &j in &self.order[lo..hi] {
            prefetch(self.vx.get().wrapping_add(j as usize).cast_const());
            prefetch(self.vy.get().wrapping_add(j as usize).cast_const());
        }
    }

    fn cell(&self, c: usize, rng: &mut crate::rng::Stream, st: &mut CollisionStats) {
        let lo = self.grid.start(c);
        let nc = self.grid.count(c);
        st.max_crowd = st.max_crowd.max(nc as u64);
        if nc < 2 {
            return;
        }
        let slots = &self.order[lo..lo + nc];
        let (vx, vy) = (self.vx.get(), self.vy.get());
        // SAFETY (every access through `vx`, `vy` and `last` below): `order` is a permutation
        // of the slots, so the slots of cell c belong to this cell alone, and each cell is
        // handled by exactly one task.
        let v = |k: usize| unsafe {
            let j = *slots.get_unchecked(k) as usize;
            [*vx.add(j), *vy.add(j)]
        };
        let (w_bound, sigma_t) = match self.params.kernel {
            Kernel::HardDisk { diameter } => {
                // SAFETY: as above; `slots` holds at least two slots.
                let extent = unsafe { velocity_extent(slots, vx, vy) };
                // |v_i - v_j| never exceeds the diagonal of the velocities' bounding box; in a
                // mixture, no pair's cross-section exceeds the largest.
                let sigma_t = self.mix.map_or(2.0 * diameter, |m| m.max_cross());
                (sigma_t * norm(extent), 2.0 * diameter)
            }
            Kernel::Maxwell { k } => (k, 0.0),
        };
        if w_bound <= 0.0 {
            return;
        }
        let expected = 0.5 * (nc * (nc - 1)) as f64 * w_bound * self.dt_over_area;
        // Truncation is floor for the non-negative sum (and saturates as floor then `as` would).
        let ncand = (expected + rng.uniform()) as u64;
        st.candidates += ncand;
        let ncu = nc as u32;
        let r0 = self.params.restitution.r;
        for _ in 0..ncand {
            let (i, j) = rng.pair_below(ncu);
            let (i, j) = (i as usize, j as usize);
            let (mut vi, mut vj) = (v(i), v(j));
            let g = [vi[0] - vj[0], vi[1] - vj[1]];
            let gn = norm(g);
            let (si, sj) = (slots[i] as usize, slots[j] as usize);
            let pair = self.mix.map(|m| (m, m.pair(si, sj)));
            if let Kernel::HardDisk { .. } = self.params.kernel {
                let sigma = pair.map_or(sigma_t, |(m, (ij, _))| m.cross(ij));
                if rng.uniform() * w_bound >= sigma * gn {
                    continue;
                }
            }
            st.max_g = st.max_g.max(gn);
            let nrm = sample_normal_with_norm(rng, g, gn, self.params.normal);
            let mut r = pair.map_or(r0, |(m, (ij, _))| m.restitution(ij));
            if let Some(last) = self.last {
                let last = last.get();
                // SAFETY: see above.
                let (li, lj) = unsafe { (&mut *last.add(si), &mut *last.add(sj)) };
                let elastic;
                (r, elastic) = self.params.restitution.tc_guarded_pair(r, self.t, li, lj);
                st.tc_elastic += u64::from(elastic);
            }
            st.dissipated += match pair {
                Some((m, pair)) => m.collide(pair, &mut vi, &mut vj, nrm, r),
                None => collide(&mut vi, &mut vj, nrm, r),
            };
            st.collisions += 1;
            // SAFETY: see above.
            unsafe {
                (*vx.add(si), *vy.add(si)) = (vi[0], vi[1]);
                (*vx.add(sj), *vy.add(sj)) = (vj[0], vj[1]);
            }
        }
    }
}

/// The extent (max - min of vx, max - min of vy) of the velocities at `slots`.
///
/// Exact: a minimum or maximum rounds nothing, so the split into two accumulators and the
/// packed form below give the same extent as a plain loop (up to the sign of a zero, which
/// the diagonal squares away). Velocities are finite (the state is validated), so the
/// comparisons need none of f64::min's NaN rules.
///
/// # Safety
/// Every slot indexes both columns.
#[inline(always)]
unsafe fn velocity_extent(slots: &[u32], vx: *const f64, vy: *const f64) -> [f64; 2] {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE2 is part of x86-64; the slots index the columns (the caller's promise).
    unsafe {
        use std::arch::x86_64::{
            __m128d, _mm_load_sd, _mm_loadh_pd, _mm_max_pd, _mm_min_pd, _mm_storeu_pd, _mm_sub_pd,
        };
        // (vx, vy) of one particle in one register: the bounds of both components take one
        // min and one max, and two accumulator pairs halve the chain of dependent
        // comparisons (4 cycles each), which bounded the plain loop at 4 cycles per particle.
        let load = |j: u32| -> __m128d { _mm_loadh_pd(_mm_load_sd(vx.add(j as usize)), vy.add(j as usize)) };
        let first = load(slots[0]);
        let (mut lo0, mut hi0, mut lo1, mut hi1) = (first, first, first, first);
        let mut pairs = slots[1..].chunks_exact(2);
        for pair in &mut pairs {
            let (a, b) = (load(pair[0]), load(pair[1]));
            lo0 = _mm_min_pd(a, lo0);
            hi0 = _mm_max_pd(a, hi0);
            lo1 = _mm_min_pd(b, lo1);
            hi1 = _mm_max_pd(b, hi1);
        }
        if let [j] = *pairs.remainder() {
            let a = load(j);
            lo0 = _mm_min_pd(a, lo0);
            hi0 = _mm_max_pd(a, hi0);
        }
        let mut extent = [0.0; 2];
        _mm_storeu_pd(extent.as_mut_ptr(), _mm_sub_pd(_mm_max_pd(hi0, hi1), _mm_min_pd(lo0, lo1)));
        extent
    }
    #[cfg(not(target_arch = "x86_64"))]
    // SAFETY: the slots index the columns (the caller's promise).
    unsafe {
        let v = |j: u32| [*vx.add(j as usize), *vy.add(j as usize)];
        let [mut x0, mut y0] = v(slots[0]);
        let (mut x1, mut y1) = (x0, y0);
        for &j in &slots[1..] {
            let [a, b] = v(j);
            x0 = if a < x0 { a } else { x0 };
            x1 = if a > x1 { a } else { x1 };
            y0 = if b < y0 { b } else { y0 };
            y1 = if b > y1 { b } else { y1 };
        }
        [x1 - x0, y1 - y0]
    }
}

/// |g|, as `hypot` but without its cost (a libm call, 10 % of an NTC step) when the squares
/// neither overflow nor lose precision to underflow.
#[inline(always)]
fn norm(g: [f64; 2]) -> f64 {
    let s = g[0] * g[0] + g[1] * g[1];
    if s.is_finite() && s > 1e-290 { s.sqrt() } else { g[0].hypot(g[1]) }
}

#[cfg(test)]
mod tests {
    use super::velocity_extent;
    use crate::rng::{Purpose, stream};

    /// The packed two-accumulator extent equals a plain pass over the same slots, for every
    /// cell size from 2 to 40 (both parities of the remainder), slots in scrambled order and
    /// velocities of both signs, including repeated values.
    #[test]
    fn velocity_extent_matches_a_plain_pass() {
        let mut rng = stream(7, Purpose::Analysis, 0, 0);
        let n = 64;
        let vx: Vec<f64> = (0..n).map(|_| 4.0 * rng.uniform() - 2.0).collect();
        let mut vy: Vec<f64> = (0..n).map(|_| 4.0 * rng.uniform() - 2.0).collect();
        vy[5] = vy[9];
        for len in 2..=40 {
            let slots: Vec<u32> = (0..len).map(|_| rng.below(n as u32)).collect();
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for &j in &slots {
                let v = [vx[j as usize], vy[j as usize]];
                for d in 0..2 {
                    lo[d] = lo[d].min(v[d]);
                    hi[d] = hi[d].max(v[d]);
                }
            }
            // SAFETY: every slot is below the columns' length.
            let got = unsafe { velocity_extent(&slots, vx.as_ptr(), vy.as_ptr()) };
            // Exact: min and max round nothing, and so does the one subtraction of each.
            assert_eq!(got, [hi[0] - lo[0], hi[1] - lo[1]], "cell of {len} particles");
        }
    }
}
