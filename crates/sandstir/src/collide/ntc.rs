//! Bird's No-Time-Counter scheme in 2D, for hard disks or Maxwell molecules (MODEL.md 3.5,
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
//! Cells are independent: they run in parallel, each with its own stream (seed, step, cell).

use super::{CollisionStats, Normal, Restitution, collide, sample_normal};
use crate::cells::{CellGrid, SharedMut};
use crate::rng::{Purpose, stream};
use crate::state::Particles;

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

/// Cells per rayon task (fixed, so stats are merged in the same order for any thread count).
const CELL_BLOCK: usize = 256;

/// The NTC collision model with its grid and work buffers.
#[derive(Clone, Debug)]
pub struct Ntc {
    params: NtcParams,
    grid: CellGrid,
    perm: Vec<u32>,
    scratch: Vec<f64>,
}

impl Ntc {
    /// NTC on a box of side `length`.
    pub fn new(params: NtcParams, length: f64) -> Self {
        Ntc { params, grid: CellGrid::new(params.cells, length), perm: Vec::new(), scratch: Vec::new() }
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
        self.grid.bytes() + 4 * self.perm.capacity() + 8 * self.scratch.capacity()
    }

    /// Sorts the particles into cells and runs one collision step.
    pub fn step(&mut self, p: &mut Particles, dt: f64, t: f64, step: u64, seed: u64) -> CollisionStats {
        if p.len() < 2 {
            return CollisionStats::default();
        }
        if self.grid.n() > 1 {
            self.grid.sort(p, &mut self.perm, &mut self.scratch);
        } else if self.grid.start(1) != p.len() {
            // One cell: no reordering needed, only its extent.
            self.grid.sort(p, &mut self.perm, &mut self.scratch);
        }
        self.collide_sorted(p, dt, t, step, seed)
    }

    /// The collision step on particles already sorted by [`Ntc::grid`] (positions frozen
    /// since the sort). Exposed for homogeneous tests that never move the particles.
    pub fn collide_sorted(&self, p: &mut Particles, dt: f64, t: f64, step: u64, seed: u64) -> CollisionStats {
        let cells = self.grid.cells();
        let side = self.grid.side();
        let dt_over_area = dt / (side * side);
        let ctx = CellCtx {
            vx: SharedMut(p.vx.as_mut_ptr()),
            vy: SharedMut(p.vy.as_mut_ptr()),
            last: if p.last_collision.is_empty() {
                None
            } else {
                Some(SharedMut(p.last_collision.as_mut_ptr()))
            },
            grid: &self.grid,
            params: self.params,
            dt_over_area,
            t,
            seed,
            step,
        };
        let blocks = cells.div_ceil(CELL_BLOCK);
        let run = |b: usize| {
            let mut st = CollisionStats::default();
            for c in b * CELL_BLOCK..((b + 1) * CELL_BLOCK).min(cells) {
                ctx.cell(c, &mut st);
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
    grid: &'a CellGrid,
    params: NtcParams,
    dt_over_area: f64,
    t: f64,
    seed: u64,
    step: u64,
}

impl CellCtx<'_> {
    fn cell(&self, c: usize, st: &mut CollisionStats) {
        let lo = self.grid.start(c);
        let nc = self.grid.count(c);
        st.max_crowd = st.max_crowd.max(nc as u64);
        if nc < 2 {
            return;
        }
        // SAFETY: the slots lo..lo + nc belong to cell c, and each cell is handled by
        // exactly one task.
        let (vx, vy) = unsafe {
            (
                std::slice::from_raw_parts_mut(self.vx.get().add(lo), nc),
                std::slice::from_raw_parts_mut(self.vy.get().add(lo), nc),
            )
        };
        // SAFETY: as above.
        let mut last = self.last.map(|p| unsafe { std::slice::from_raw_parts_mut(p.get().add(lo), nc) });
        let (w_bound, sigma_t) = match self.params.kernel {
            Kernel::HardDisk { diameter } => {
                let (mut x0, mut x1, mut y0, mut y1) = (vx[0], vx[0], vy[0], vy[0]);
                for k in 1..nc {
                    x0 = x0.min(vx[k]);
                    x1 = x1.max(vx[k]);
                    y0 = y0.min(vy[k]);
                    y1 = y1.max(vy[k]);
                }
                // |v_i - v_j| never exceeds the diagonal of the velocities' bounding box.
                let diag = (x1 - x0).hypot(y1 - y0);
                (2.0 * diameter * diag, 2.0 * diameter)
            }
            Kernel::Maxwell { k } => (k, 0.0),
        };
        if w_bound <= 0.0 {
            return;
        }
        let mut rng = stream(self.seed, Purpose::Ntc, self.step, c as u64);
        let expected = 0.5 * (nc * (nc - 1)) as f64 * w_bound * self.dt_over_area;
        let ncand = (expected + rng.uniform()).floor() as u64;
        st.candidates += ncand;
        let ncu = nc as u32;
        let r0 = self.params.restitution.r;
        for _ in 0..ncand {
            let i = rng.below(ncu) as usize;
            let mut j = rng.below(ncu - 1) as usize;
            if j >= i {
                j += 1;
            }
            let g = [vx[i] - vx[j], vy[i] - vy[j]];
            let gn = (g[0] * g[0] + g[1] * g[1]).sqrt();
            if let Kernel::HardDisk { .. } = self.params.kernel
                && rng.uniform() * w_bound >= sigma_t * gn
            {
                continue;
            }
            st.max_g = st.max_g.max(gn);
            let nrm = sample_normal(&mut rng, g, self.params.normal);
            let mut r = r0;
            if let Some(last) = last.as_deref_mut() {
                if let Some(tc) = self.params.restitution.tc
                    && (self.t - last[i] < tc || self.t - last[j] < tc)
                {
                    r = 1.0;
                    st.tc_elastic += 1;
                }
                last[i] = self.t;
                last[j] = self.t;
            }
            let (mut vi, mut vj) = ([vx[i], vy[i]], [vx[j], vy[j]]);
            st.dissipated += collide(&mut vi, &mut vj, nrm, r);
            st.collisions += 1;
            (vx[i], vy[i], vx[j], vy[j]) = (vi[0], vi[1], vj[0], vj[1]);
        }
    }
}
