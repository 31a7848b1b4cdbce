//! The paper's collision scheme: fixed-rate neighbourhood DSMC (MODEL.md 3.4, Decisions 2-3).
//!
//! Per step dt each particle initiates a collision with probability p = dt/(2 tau_c)
//! (participation convention: a particle takes part in 1/tau_c collisions per unit time on
//! average, so tau_c is its mean time between collisions). The initiator i picks a partner j
//! among the particles within distance R (minimum image) with probability |g_ij| / sum_k |g_ik|
//! and the pair collides with a normal from [`Normal`]. An initiator with no neighbour, or whose
//! neighbours all move with its velocity, is skipped and counted: there is no 0/0.
//!
//! **Order and parallelism.** Particles are sorted into cells of side >= R, so every neighbour
//! of a particle lies in its 3 x 3 cell stencil. Cells are grouped into tiles of about 8 x 8
//! cells and tiles are coloured in four colours (tile parity in x and y) so that tiles of one
//! colour share no stencil cell. Colours run one after the other; the tiles of a colour run in
//! parallel; inside a tile, initiators are taken in slot order (row-major cells). Each tile
//! draws from its own stream `(seed, step, tile)`, so the result is the same for any thread
//! count. A pair never collides twice in one step: an initiator ignores a neighbour that has
//! already initiated a collision with it in this step.
//!
//! **Cost in clusters.** For a small stencil (<= 64 particles) the partner is drawn by an exact
//! scan. For a crowded stencil it is drawn by rejection: a uniform slot of the stencil is
//! accepted with probability 1[|x_ij| < R] |g_ij| / B with B = |v_i| + max_stencil |v| >= |g_ij|,
//! which samples exactly the same law at O(1) expected cost per initiation whatever the
//! density; after 32 rejections the exact scan takes over (the mixture is still exact, since
//! each branch samples the target law).

use super::{CollisionStats, Normal, Restitution, collide, sample_normal};
use crate::cells::{CellGrid, SharedMut};
use crate::rng::{Purpose, Stream, stream};
use crate::state::{Particles, min_image};
use std::ops::Range;

/// Stencils up to this many particles are scanned exactly.
const SCAN_MAX: usize = 64;
/// Rejection attempts before falling back to the exact scan.
const MAX_ATTEMPTS: usize = 32;
/// Target width of a tile, in cells.
const TILE_CELLS: usize = 8;
/// Smallest mean cell occupancy: caps the number of cells (and so the memory per particle)
/// when R is small compared with the interparticle distance.
const MIN_OCCUPANCY: f64 = 3.0;
/// Steps between two physical reorderings of the particles by cell. In between, the step
/// only rebuilds an index (slots listed by cell), which moves a fraction of the data;
/// particles drift a few cells per step, so the slots of one stencil stay close in memory.
const REORDER_EVERY: u64 = 8;

/// Parameters of the fixed-rate scheme.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixedRateParams {
    /// Mean time between two collisions of one particle, tau_c > 0.
    pub tau_c: f64,
    /// Neighbourhood radius R > 0.
    pub radius: f64,
    /// Restitution law.
    pub restitution: Restitution,
    /// Normal law.
    pub normal: Normal,
}

#[derive(Clone, Copy, Debug)]
struct Tile {
    index: u64,
    cx: (usize, usize),
    cy: (usize, usize),
}

/// The fixed-rate collision model with its cell grid and work buffers.
#[derive(Clone, Debug)]
pub struct FixedRate {
    params: FixedRateParams,
    grid: CellGrid,
    /// Tiles grouped by colour: `tiles[colour]`.
    tiles: Vec<Vec<Tile>>,
    /// `order[start(c)..start(c+1)]`: the slots of cell c.
    order: Vec<u32>,
    /// Cell keys while indexing, then the partner each slot chose as an initiator.
    chosen: Vec<u32>,
    scratch: Vec<f64>,
    vmax: Vec<f64>,
    stamp: Vec<u64>,
}

impl FixedRate {
    /// Sets up the scheme for `n_particles` particles in a box of side `length`.
    pub fn new(params: FixedRateParams, length: f64, n_particles: usize) -> Self {
        let by_radius = (length / params.radius).floor();
        let by_density = (n_particles as f64 / MIN_OCCUPANCY).sqrt().floor().max(1.0);
        let mut n = by_radius.min(by_density).min(65_536.0) as usize;
        if n < 3 {
            // A 3 x 3 stencil on fewer than 3 cells would visit cells twice: use one cell.
            n = 1;
        }
        let grid = CellGrid::new(n, length);
        let tiles = make_tiles(n);
        FixedRate {
            params,
            grid,
            tiles,
            order: Vec::new(),
            chosen: Vec::new(),
            scratch: Vec::new(),
            vmax: Vec::new(),
            stamp: Vec::new(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &FixedRateParams {
        &self.params
    }
    /// The cell grid (side >= R).
    pub fn grid(&self) -> &CellGrid {
        &self.grid
    }
    /// Memory held by the scheme's buffers, in bytes.
    pub fn bytes(&self) -> usize {
        self.grid.bytes()
            + 4 * (self.order.capacity() + self.chosen.capacity())
            + 8 * (self.scratch.capacity() + self.vmax.capacity() + self.stamp.capacity())
    }

    /// One collision step of length `dt` at time `t` (the end of the flight), step number
    /// `step`. Reorders the particles by cell every few steps (a fixed schedule, so the result
    /// stays independent of threads).
    pub fn step(&mut self, p: &mut Particles, dt: f64, t: f64, step: u64, seed: u64) -> CollisionStats {
        let prob = (dt / (2.0 * self.params.tau_c)).min(1.0);
        if p.len() < 2 || prob <= 0.0 {
            return CollisionStats::default();
        }
        // The schedule depends on the step number alone, so a resumed run reorders exactly
        // when the uninterrupted one would.
        if step.is_multiple_of(REORDER_EVERY) {
            self.grid.sort(p, &mut self.order, &mut self.scratch);
            for (k, o) in self.order.iter_mut().enumerate() {
                *o = k as u32;
            }
        } else {
            self.grid.index(p, &mut self.order, &mut self.chosen);
        }
        // Per slot, the partner the particle chose as an initiator in this step (MAX: none).
        self.chosen.clear();
        self.chosen.resize(p.len(), u32::MAX);
        let cells = self.grid.cells();
        if self.vmax.len() != cells {
            self.vmax = vec![0.0; cells];
            self.stamp = vec![0; cells];
        }
        let l = p.length;
        let ctx = Ctx {
            x: &p.x,
            y: &p.y,
            vx: SharedMut(p.vx.as_mut_ptr()),
            vy: SharedMut(p.vy.as_mut_ptr()),
            last: if p.last_collision.is_empty() {
                None
            } else {
                Some(SharedMut(p.last_collision.as_mut_ptr()))
            },
            chosen: SharedMut(self.chosen.as_mut_ptr()),
            order: &self.order,
            vmax: SharedMut(self.vmax.as_mut_ptr()),
            stamp: SharedMut(self.stamp.as_mut_ptr()),
            grid: &self.grid,
            r2: self.params.radius * self.params.radius,
            length: l,
            inv: 1.0 / l,
            t,
            tag: step + 1,
            params: self.params,
            ln_1mp: (-prob).ln_1p(),
            seed,
            step,
        };
        let mut total = CollisionStats::default();
        for colour in &self.tiles {
            #[cfg(feature = "parallel")]
            let parts: Vec<CollisionStats> = if colour.len() > 1 && p.len() >= 16 * 1024 {
                use rayon::prelude::*;
                colour.par_iter().map(|tile| ctx.tile(tile)).collect()
            } else {
                colour.iter().map(|tile| ctx.tile(tile)).collect()
            };
            #[cfg(not(feature = "parallel"))]
            let parts: Vec<CollisionStats> = colour.iter().map(|tile| ctx.tile(tile)).collect();
            for s in &parts {
                total.merge(s);
            }
        }
        total
    }
}

/// Tiles of about TILE_CELLS x TILE_CELLS cells, grouped by colour. With an even number of
/// tiles per side (>= 2) and every tile at least two cells wide, two tiles of one colour are
/// separated by a whole tile, so their stencils (tile plus a one-cell ring) are disjoint.
fn make_tiles(n: usize) -> Vec<Vec<Tile>> {
    if n < 4 {
        return vec![vec![Tile { index: 0, cx: (0, n), cy: (0, n) }]];
    }
    let nt = (2 * (n / (2 * TILE_CELLS))).max(2);
    let edge = |k: usize| k * n / nt;
    let mut colours = vec![Vec::new(); 4];
    for ty in 0..nt {
        for tx in 0..nt {
            let colour = (tx % 2) + 2 * (ty % 2);
            colours[colour].push(Tile {
                index: (ty * nt + tx) as u64,
                cx: (edge(tx), edge(tx + 1)),
                cy: (edge(ty), edge(ty + 1)),
            });
        }
    }
    colours
}

/// Everything a tile task needs. Velocities and the per-slot and per-cell buffers are shared
/// through raw pointers: tasks running at the same time own disjoint stencils (see
/// [`make_tiles`]), so no slot or cell is touched by two of them.
struct Ctx<'a> {
    order: &'a [u32],
    x: &'a [f64],
    y: &'a [f64],
    vx: SharedMut<f64>,
    vy: SharedMut<f64>,
    last: Option<SharedMut<f64>>,
    chosen: SharedMut<u32>,
    vmax: SharedMut<f64>,
    stamp: SharedMut<u64>,
    grid: &'a CellGrid,
    r2: f64,
    length: f64,
    inv: f64,
    t: f64,
    tag: u64,
    params: FixedRateParams,
    ln_1mp: f64,
    seed: u64,
    step: u64,
}

/// The ranges of `order` positions of a 3 x 3 stencil (at most six: a row splits in two
/// where it wraps).
struct Stencil {
    ranges: [Range<usize>; 6],
    nranges: usize,
    cells: [usize; 9],
    ncells: usize,
    total: usize,
}

impl Stencil {
    /// Position in `order` of the k-th stencil member.
    #[inline]
    fn slot(&self, mut k: usize) -> usize {
        for r in &self.ranges[..self.nranges] {
            let len = r.end - r.start;
            if k < len {
                return r.start + k;
            }
            k -= len;
        }
        unreachable!("stencil slot out of range") // k < total by construction
    }
}

impl Ctx<'_> {
    #[inline(always)]
    fn v(&self, j: usize) -> [f64; 2] {
        // SAFETY: j < N, and j lies in the stencil owned by the running task.
        unsafe { [*self.vx.get().add(j), *self.vy.get().add(j)] }
    }
    #[inline(always)]
    fn set_v(&self, j: usize, v: [f64; 2]) {
        // SAFETY: as in `v`.
        unsafe {
            *self.vx.get().add(j) = v[0];
            *self.vy.get().add(j) = v[1];
        }
    }
    #[inline(always)]
    fn chosen(&self, j: usize) -> u32 {
        // SAFETY: as in `v`.
        unsafe { *self.chosen.get().add(j) }
    }

    fn stencil(&self, cx: usize, cy: usize) -> Stencil {
        let g = self.grid;
        let n = g.n();
        let mut s =
            Stencil { ranges: std::array::from_fn(|_| 0..0), nranges: 0, cells: [0; 9], ncells: 0, total: 0 };
        if n == 1 {
            s.ranges[0] = 0..g.start(1);
            s.nranges = 1;
            s.ncells = 1;
            s.total = g.start(1);
            return s;
        }
        for dy in [n - 1, 0, 1] {
            let row = (cy + dy) % n * n;
            let cols = [(cx + n - 1) % n, cx, (cx + 1) % n];
            for c in cols {
                s.cells[s.ncells] = row + c;
                s.ncells += 1;
            }
            let mut push = |a: usize, b: usize| {
                let r = g.start(row + a)..g.start(row + b + 1);
                s.total += r.end - r.start;
                s.ranges[s.nranges] = r;
                s.nranges += 1;
            };
            if cx >= 1 && cx + 1 < n {
                push(cx - 1, cx + 1);
            } else if cx == 0 {
                push(0, 1);
                push(n - 1, n - 1);
            } else {
                push(n - 2, n - 1);
                push(0, 0);
            }
        }
        s
    }

    /// Upper bound of |v| over the stencil's cells, computing stale cells lazily.
    fn stencil_vmax(&self, s: &Stencil) -> f64 {
        let mut m: f64 = 0.0;
        for &c in &s.cells[..s.ncells] {
            // SAFETY: cell c belongs to the running task's stencil.
            unsafe {
                if *self.stamp.get().add(c) != self.tag {
                    let mut cm: f64 = 0.0;
                    for &j in &self.order[self.grid.start(c)..self.grid.start(c + 1)] {
                        let v = self.v(j as usize);
                        cm = cm.max((v[0] * v[0] + v[1] * v[1]).sqrt());
                    }
                    *self.vmax.get().add(c) = cm;
                    *self.stamp.get().add(c) = self.tag;
                }
                m = m.max(*self.vmax.get().add(c));
            }
        }
        m
    }

    /// Raises the cached speed bound of cell c after a collision changed a velocity in it.
    #[inline]
    fn raise_vmax(&self, c: usize, v: [f64; 2]) {
        // SAFETY: cell c belongs to the running task's stencil.
        unsafe {
            if *self.stamp.get().add(c) == self.tag {
                let s = (v[0] * v[0] + v[1] * v[1]).sqrt();
                let slot = self.vmax.get().add(c);
                if s > *slot {
                    *slot = s;
                }
            }
        }
    }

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
    fn scan(&self, i: usize, s: &Stencil, rng: &mut Stream) -> Result<(usize, f64), Skip> {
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
    fn scan_small(&self, i: usize, s: &Stencil, rng: &mut Stream) -> Result<(usize, f64), Skip> {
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
    fn reject(&self, i: usize, s: &Stencil, rng: &mut Stream) -> Result<(usize, f64), Skip> {
        let (xi, yi, vi) = (self.x[i], self.y[i], self.v(i));
        let bound = (vi[0] * vi[0] + vi[1] * vi[1]).sqrt() + self.stencil_vmax(s);
        if bound > 0.0 {
            let total = s.total.min(u32::MAX as usize) as u32;
            for _ in 0..MAX_ATTEMPTS {
                let j = self.order[s.slot(rng.below(total) as usize)] as usize;
                if let Some(g) = self.admissible(i, j, xi, yi, vi) {
                    let w = (g[0] * g[0] + g[1] * g[1]).sqrt();
                    if rng.uniform() * bound < w {
                        return Ok((j, w));
                    }
                }
            }
        }
        self.scan(i, s, rng)
    }

    fn tile(&self, tile: &Tile) -> CollisionStats {
        let mut st = CollisionStats::default();
        let mut rng = stream(self.seed, Purpose::FixedRate, self.step, tile.index);
        let g = self.grid;
        let n = g.n();
        let mut next = rng.geometric(self.ln_1mp) as usize;
        for cy in tile.cy.0..tile.cy.1 {
            let row = g.start(cy * n + tile.cx.0)..g.start(cy * n + tile.cx.1);
            let len = row.end - row.start;
            while next < len {
                let i = self.order[row.start + next] as usize;
                self.initiate(i, &mut rng, &mut st);
                next = next.saturating_add(1).saturating_add(rng.geometric(self.ln_1mp) as usize);
            }
            next -= len;
        }
        st
    }

    fn initiate(&self, i: usize, rng: &mut Stream, st: &mut CollisionStats) {
        st.initiations += 1;
        let (cx, cy) = self.grid.coords(self.x[i], self.y[i]);
        let s = self.stencil(cx, cy);
        st.max_crowd = st.max_crowd.max(s.total as u64);
        let pick = if s.total <= SCAN_MAX { self.scan_small(i, &s, rng) } else { self.reject(i, &s, rng) };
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
        let mut r = self.params.restitution.r;
        if let (Some(last), Some(tc)) = (self.last, self.params.restitution.tc) {
            // SAFETY: i and j are slots of the running task's stencil.
            unsafe {
                let (li, lj) = (last.get().add(i), last.get().add(j));
                if self.t - *li < tc || self.t - *lj < tc {
                    r = 1.0;
                    st.tc_elastic += 1;
                }
                *li = self.t;
                *lj = self.t;
            }
        }
        st.dissipated += collide(&mut vi, &mut vj, nrm, r);
        st.collisions += 1;
        self.set_v(i, vi);
        self.set_v(j, vj);
        // SAFETY: slot i belongs to the running task.
        unsafe { *self.chosen.get().add(i) = j as u32 };
        self.raise_vmax(cy * self.grid.n() + cx, vi);
        self.raise_vmax(self.grid.cell_of(self.x[j], self.y[j]), vj);
    }
}

enum Skip {
    Lonely,
    Still,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_colour_tiles_have_disjoint_stencils() {
        for n in [4usize, 5, 7, 16, 17, 33, 64] {
            let tiles = make_tiles(n);
            for colour in &tiles {
                let mut owner = vec![usize::MAX; n * n];
                for (k, t) in colour.iter().enumerate() {
                    assert!(t.cx.1 - t.cx.0 >= 2 && t.cy.1 - t.cy.0 >= 2, "tile too thin at n = {n}");
                    for cy in t.cy.0 + n - 1..t.cy.1 + n + 1 {
                        for cx in t.cx.0 + n - 1..t.cx.1 + n + 1 {
                            let c = (cy % n) * n + cx % n;
                            assert!(owner[c] == usize::MAX || owner[c] == k, "overlap at n = {n}");
                            owner[c] = k;
                        }
                    }
                }
            }
            let covered: usize = tiles.iter().flatten().map(|t| (t.cx.1 - t.cx.0) * (t.cy.1 - t.cy.0)).sum();
            assert_eq!(covered, n * n);
        }
    }
}
