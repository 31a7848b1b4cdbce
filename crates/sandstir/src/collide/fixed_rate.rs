//! The paper's collision scheme: fixed-rate neighbourhood DSMC (docs/model.md 3.4, Decisions 2-3).
//!
//! Per step dt each particle initiates a collision with probability p = dt/(2 tau_c)
//! (participation convention: a particle takes part in 1/tau_c collisions per unit time on
//! average, so tau_c is its mean time between collisions). The initiator i picks a partner j
//! among the particles within distance R (minimum image) with probability |g_ij| / sum_k |g_ik|
//! and the pair collides with a normal from [`Normal`]. An initiator with no neighbour, or whose
//! neighbours all move with its velocity, is skipped and counted: there is no 0/0.
//!
//! **Order and parallelism.** Particles are indexed by cells of side >= R, so every neighbour
//! of a particle lies in its 3 x 3 cell stencil. Rows of cells are grouped into bands of about
//! eight rows spanning the whole box, coloured alternately (an even number of bands), so that
//! two bands of one colour share no stencil cell. The two colours run one after the other; the
//! bands of a colour run in parallel; inside a band, initiators are taken in slot order
//! (row-major cells). Each band draws from its own stream `(seed, step, band)`, so the result
//! is the same for any thread count. A pair never collides twice in one step: an initiator
//! ignores a neighbour that has already initiated a collision with it in this step.
//!
//! Bands rather than square tiles because of the memory traffic: only a few per cent of the
//! particles initiate per step, so the step is bound by fetching stencils. Walking a band row
//! by row moves each of the three stencil rows forward through memory, a pattern the hardware
//! prefetcher follows; square tiles jump between rows and missed the cache on most stencils.
//!
//! **Cost in clusters.** For a small stencil (<= 64 particles) the partner is drawn by an exact
//! scan. For a crowded stencil it is drawn by rejection: a uniform slot of the stencil is
//! accepted with probability 1[|x_ij| < R] |g_ij| / B, where B >= |g_ij| bounds the relative
//! speeds in the stencil through each cell's velocity disk (centre and radius, computed once per
//! step for the cells that need them). The bound is Galilean invariant: in a dense cluster
//! carried by the flow, the particles' speeds are much larger than their relative speeds, and a
//! bound on |v| (the first version) made nearly every draw fail. This samples exactly the same
//! law at O(1) expected cost per initiation whatever the density; after max(32, m/2) rejections
//! (m particles in the stencil) the exact scan takes over (the mixture is still exact, since each branch samples the target law).

use super::{CollisionStats, Normal, Restitution, collide, prefetch, sample_normal};
use crate::cells::{CellGrid, Counter, SharedMut};
use crate::rng::{Purpose, Stream, stream};
use crate::state::{Particles, min_image};
use std::ops::Range;

/// How many initiations ahead the sweep prefetches a stencil (and twice that, the initiator).
const AHEAD: usize = 2;
/// Stencils up to this many particles are scanned exactly.
const SCAN_MAX: usize = 64;
/// Rejection attempts before falling back to the exact scan, at least; a stencil of m
/// particles allows m/2 attempts (an attempt costs a random access, a scanned entry a
/// sequential one), so the expected work per initiation is min(1/p_accept, ~1.5 m).
const MAX_ATTEMPTS: usize = 32;
/// Target height of a band, in rows of cells.
const BAND_ROWS: usize = 8;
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

/// Rows `rows.0..rows.1` of cells, swept by one task with stream `index`.
#[derive(Clone, Copy, Debug)]
struct Band {
    index: u64,
    rows: (usize, usize),
}

/// The fixed-rate collision model with its cell grid and work buffers.
#[derive(Clone, Debug)]
pub struct FixedRate {
    params: FixedRateParams,
    grid: CellGrid,
    /// Bands grouped by colour: `bands[colour]`.
    bands: Vec<Vec<Band>>,
    /// `order[start(c)..start(c+1)]`: the slots of cell c.
    order: Vec<u32>,
    /// Cell keys while indexing, then the partner each slot chose as an initiator
    /// (`u32::MAX`: none; the index build leaves it all `u32::MAX`).
    chosen: Vec<u32>,
    /// Per cell, a disk of velocity space holding every velocity in the cell (computed lazily
    /// in the steps that meet crowded stencils).
    hulls: Vec<Hull>,
    /// Step tag of the last step that used `hulls` (their stamps are relative to it).
    last_tag: u32,
    /// Sub-cells per cell side for the second index level (1: none; see [`SubIndex`]).
    sub_k: usize,
    sub: SubIndex,
}

/// Second index level for crowded cells. Cells are capped at MIN_OCCUPANCY particles on
/// average, so with the paper's R (one neighbour on average) a cell is about 3 R wide and a
/// 3 x 3 stencil covers ~9 times the area of the disk of radius R. In a dense cluster that
/// makes most of a stencil's thousands of particles non-neighbours, and the rejection draw
/// (and, for an initiator with no neighbour at all, a scan of the whole stencil) pays for
/// them. So each cell holding more than SUB_MIN particles has its slots sorted by k x k
/// sub-cells of side > R, and a crowded initiator looks only at the 3 x 3 sub-cells around it:
/// the candidates are then within a few R, whatever the density. Built at every index step from
/// the positions alone (a pure function of the state, as the resume contract needs).
#[derive(Clone, Debug, Default)]
struct SubIndex {
    /// The sub-indexed cells, ascending.
    cells: Vec<u32>,
    /// For the m-th sub-indexed cell, k*k + 1 slot offsets (absolute positions in `order`)
    /// at `starts[m * (k*k + 1)..]`.
    starts: Vec<u32>,
    /// Work buffers of the build, kept between steps (sized by the most crowded cell).
    counts: Vec<u32>,
    keys: Vec<u16>,
    sorted: Vec<u32>,
}

/// Cells with more particles than this get a second index level.
const SUB_MIN: usize = 16;
/// At most this many sub-cells per cell side.
const SUB_K_MAX: usize = 16;

/// A disk in velocity space, centre `c` and radius `rad`, that contains the velocity of every
/// particle of one cell; `stamp` says in which step it was computed (0: never). 16 bytes per
/// cell, so the bounds cost at most 16/MIN_OCCUPANCY = 5.3 bytes per particle.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
struct Hull {
    c: [f32; 2],
    rad: f32,
    stamp: u32,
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
        let bands = make_bands(n);
        // Sub-cells strictly wider than R (by 1e-9, far above rounding), so that two particles
        // within R of each other are never two sub-cells apart, however their coordinates
        // round; and at least 3 sub-cells around the box, so a 3 x 3 block never repeats one.
        let side = length / n as f64;
        let mut sub_k = ((side / (params.radius * (1.0 + 1e-9))).floor() as usize).clamp(1, SUB_K_MAX);
        if n * sub_k < 3 {
            sub_k = 1;
        }
        FixedRate {
            params,
            grid,
            bands,
            order: Vec::new(),
            chosen: Vec::new(),
            hulls: Vec::new(),
            last_tag: 0,
            sub_k,
            sub: SubIndex::default(),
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
            + std::mem::size_of::<Hull>() * self.hulls.capacity()
            + 4 * (self.sub.cells.capacity() + self.sub.starts.capacity())
            + 4 * (self.sub.counts.capacity() + self.sub.sorted.capacity())
            + 2 * self.sub.keys.capacity()
    }

    /// Whether a step of length `dt` does nothing (fewer than two particles or no rate).
    pub fn idle(&self, np: usize, dt: f64) -> bool {
        np < 2 || (dt / (2.0 * self.params.tau_c)).partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
    }

    /// A counter that indexes the particles by cell as it sees them; give it to the free
    /// flight ([`crate::flight::advance_with`]) and then call [`FixedRate::step_counted`].
    pub fn counter(&mut self, np: usize) -> Counter<'_> {
        self.chosen.resize(np, 0); // overwritten with the cell keys
        self.grid.counter(&mut self.chosen)
    }

    /// One collision step of length `dt` at time `t` (the end of the flight), step number
    /// `step`. Reorders the particles by cell every few steps (a fixed schedule, so the result
    /// stays independent of threads).
    pub fn step(&mut self, p: &mut Particles, dt: f64, t: f64, step: u64, seed: u64) -> CollisionStats {
        if self.idle(p.len(), dt) {
            return CollisionStats::default();
        }
        self.counter(p.len()).count_all(&p.x, &p.y);
        self.step_counted(p, dt, t, step, seed)
    }

    /// [`FixedRate::step`] after a [`FixedRate::counter`] saw the current positions of every
    /// particle.
    pub fn step_counted(
        &mut self,
        p: &mut Particles,
        dt: f64,
        t: f64,
        step: u64,
        seed: u64,
    ) -> CollisionStats {
        if self.idle(p.len(), dt) {
            return CollisionStats::default();
        }
        let prob = (dt / (2.0 * self.params.tau_c)).min(1.0);
        assert_eq!(self.chosen.len(), p.len(), "step_counted without a counter over the particles");
        // The schedule depends on the step number alone, so a resumed run reorders exactly
        // when the uninterrupted one would. Both paths leave `chosen` all u32::MAX: per slot,
        // the partner the particle chose as an initiator in this step (MAX: none).
        if step.is_multiple_of(REORDER_EVERY) {
            self.grid.sort_counted(p, &mut self.order, &mut self.chosen);
            for (k, o) in self.order.iter_mut().enumerate() {
                *o = k as u32;
            }
        } else {
            self.grid.finish(&mut self.order, &mut self.chosen);
        }
        self.build_sub_index(&p.x, &p.y);
        let cells = self.grid.cells();
        // Stamps are the step number folded into 1..=u32::MAX; when the fold wraps (every
        // 4e9 steps, or after a jump), old stamps are cleared so none can pass for current.
        let tag = (step % u32::MAX as u64) as u32 + 1;
        if self.hulls.len() != cells {
            self.hulls = zeroed_hulls(cells);
        } else if tag <= self.last_tag {
            self.hulls.iter_mut().for_each(|h| h.stamp = 0);
        }
        self.last_tag = tag;
        let l = p.length;
        let mut ctx = Ctx {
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
            hulls: SharedMut(self.hulls.as_mut_ptr()),
            grid: &self.grid,
            sub_k: self.sub_k,
            sub: &self.sub,
            r2: self.params.radius * self.params.radius,
            length: l,
            inv: 1.0 / l,
            t,
            tag,
            params: self.params,
            ln_1mp: (-prob).ln_1p(),
            seed,
            step,
            crowded_before: false,
        };
        let mut total = CollisionStats::default();
        for colour in &self.bands {
            ctx.crowded_before = total.max_crowd > SCAN_MAX as u64;
            #[cfg(feature = "parallel")]
            let parts: Vec<CollisionStats> = if colour.len() > 1 && p.len() >= 16 * 1024 {
                use rayon::prelude::*;
                colour.par_iter().map(|band| ctx.band(band)).collect()
            } else {
                colour.iter().map(|band| ctx.band(band)).collect()
            };
            #[cfg(not(feature = "parallel"))]
            let parts: Vec<CollisionStats> = colour.iter().map(|band| ctx.band(band)).collect();
            for s in &parts {
                total.merge(s);
            }
        }
        total
    }
}

/// `n` never-computed hulls (all bits zero: centre 0, radius 0, stamp 0) from zeroed memory.
/// `vec![Hull::default(); n]` would write every element, mapping all the pages: 5.3 bytes per
/// particle of resident memory in homogeneous states that never read a hull. Zeroed pages
/// stay unmapped until a crowded stencil first touches them.
fn zeroed_hulls(n: usize) -> Vec<Hull> {
    if n == 0 {
        return Vec::new();
    }
    let layout = std::alloc::Layout::array::<Hull>(n).expect("hull array fits the address space");
    // SAFETY: the layout has non-zero size; all-zero bits are a valid Hull (two f32 zeros, an
    // f32 zero and a u32 zero; repr(C), no padding), so the n elements are initialised; the
    // pointer comes from the global allocator with Vec's layout for n Hulls.
    unsafe {
        let ptr = std::alloc::alloc_zeroed(layout).cast::<Hull>();
        if ptr.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Vec::from_raw_parts(ptr, n, n)
    }
}

impl FixedRate {
    /// Sorts the slots of every cell with more than SUB_MIN particles by sub-cell (stable
    /// counting sort, so the order is a function of the positions and the previous order) and
    /// records the sub-cell offsets. O(cells) to find them, O(members) for each.
    fn build_sub_index(&mut self, x: &[f64], y: &[f64]) {
        self.sub.cells.clear();
        self.sub.starts.clear();
        let k = self.sub_k;
        if k < 2 {
            return;
        }
        let kk = k * k;
        let n = self.grid.n();
        let SubIndex { cells: crowded, starts, counts, keys, sorted } = &mut self.sub;
        counts.resize(kk + 1, 0);
        for c in 0..self.grid.cells() {
            let (a, b) = (self.grid.start(c), self.grid.start(c + 1));
            if b - a <= SUB_MIN {
                continue;
            }
            // Every member lies in cell c (the index says so): its sub-cell is measured from
            // the cell's corner without locating the cell again.
            let (cx, cy) = (c % n, c / n);
            keys.clear();
            keys.extend(self.order[a..b].iter().map(|&j| {
                let (sx, sy) = sub_local(&self.grid, k, cx, cy, x[j as usize], y[j as usize]);
                (sy * k + sx) as u16
            }));
            counts.iter_mut().for_each(|v| *v = 0);
            for &key in keys.iter() {
                counts[key as usize + 1] += 1;
            }
            for q in 0..kk {
                counts[q + 1] += counts[q];
            }
            crowded.push(c as u32);
            starts.extend(counts.iter().map(|&v| a as u32 + v));
            sorted.clear();
            sorted.resize(b - a, 0);
            for (m, &key) in keys.iter().enumerate() {
                let at = &mut counts[key as usize];
                sorted[*at as usize] = self.order[a + m];
                *at += 1;
            }
            self.order[a..b].copy_from_slice(sorted);
        }
    }
}

/// Sub-cell column and row of (x, y) within its cell (cx, cy), each in 0..k: measured from
/// the cell's own corner, so that it agrees with [`CellGrid::coords`] exactly.
#[inline(always)]
fn sub_local(grid: &CellGrid, k: usize, cx: usize, cy: usize, x: f64, y: f64) -> (usize, usize) {
    let side = grid.side();
    let per = k as f64 / side;
    let top = k as i64 - 1;
    let sx = (((x - cx as f64 * side) * per) as i64).clamp(0, top) as usize;
    let sy = (((y - cy as f64 * side) * per) as i64).clamp(0, top) as usize;
    (sx, sy)
}

/// The 3 x 3 sub-cells around (x, y) (sub-cells wider than R: every neighbour is in them).
/// Sub-cells of a cell without a sub-index stand for the whole cell, taken once.
fn near(grid: &CellGrid, k: usize, sub: &SubIndex, x: f64, y: f64) -> Stencil {
    let n = grid.n();
    let (cx, cy) = grid.coords(x, y);
    let (sx, sy) = sub_local(grid, k, cx, cy, x, y);
    // (cell, sub-cell) coordinates one sub-cell before, at and after, wrapping around the box:
    // no integer division (the first version's `%` and `/` were a tenth of a clustered step).
    let around = |c: usize, s: usize| -> [(usize, usize); 3] {
        let before = if s > 0 { (c, s - 1) } else { (if c > 0 { c - 1 } else { n - 1 }, k - 1) };
        let after = if s + 1 < k { (c, s + 1) } else { (if c + 1 < n { c + 1 } else { 0 }, 0) };
        [before, (c, s), after]
    };
    let mut s =
        Stencil { ranges: std::array::from_fn(|_| 0..0), nranges: 0, cells: [0; 9], ncells: 0, total: 0 };
    let kk1 = k * k + 1;
    // The block spans at most 2 x 2 cells: each is looked up in the sub-index once.
    let mut seen: [(usize, Option<usize>); 4] = [(usize::MAX, None); 4];
    let mut nseen = 0;
    let cols = around(cx, sx);
    for (row, ry) in around(cy, sy) {
        for &(col, rx) in &cols {
            let c = row * n + col;
            let found = match seen[..nseen].iter().find(|e| e.0 == c) {
                Some(e) => e.1,
                None => {
                    let m = sub.cells.binary_search(&(c as u32)).ok();
                    if nseen < 4 {
                        seen[nseen] = (c, m);
                        nseen += 1;
                    }
                    m
                }
            };
            let r = match found {
                Some(m) => {
                    let q = ry * k + rx;
                    let st = &sub.starts[m * kk1..(m + 1) * kk1];
                    st[q] as usize..st[q + 1] as usize
                }
                None => {
                    if s.cells[..s.ncells].contains(&c) {
                        continue;
                    }
                    grid.start(c)..grid.start(c + 1)
                }
            };
            if !s.cells[..s.ncells].contains(&c) {
                s.cells[s.ncells] = c;
                s.ncells += 1;
            }
            s.total += r.end - r.start;
            s.ranges[s.nranges] = r;
            s.nranges += 1;
        }
    }
    s
}

/// Bands of about BAND_ROWS full rows, grouped by colour. With an even number of bands (>= 2)
/// and every band at least two rows high, two bands of one colour are separated by a whole
/// band, so their stencils (band plus a one-row ring) are disjoint. Fewer than four rows: one
/// band, swept serially.
fn make_bands(n: usize) -> Vec<Vec<Band>> {
    if n < 4 {
        return vec![vec![Band { index: 0, rows: (0, n) }]];
    }
    let nb = (2 * (n / (2 * BAND_ROWS))).max(2);
    let edge = |k: usize| k * n / nb;
    let mut colours = vec![Vec::new(); 2];
    for b in 0..nb {
        colours[b % 2].push(Band { index: b as u64, rows: (edge(b), edge(b + 1)) });
    }
    colours
}

/// Everything a band task needs. Velocities and the per-slot and per-cell buffers are shared
/// through raw pointers: tasks running at the same time own disjoint stencils (see
/// [`make_bands`]), so no slot or cell is touched by two of them.
struct Ctx<'a> {
    order: &'a [u32],
    x: &'a [f64],
    y: &'a [f64],
    vx: SharedMut<f64>,
    vy: SharedMut<f64>,
    last: Option<SharedMut<f64>>,
    chosen: SharedMut<u32>,
    hulls: SharedMut<Hull>,
    grid: &'a CellGrid,
    sub_k: usize,
    sub: &'a SubIndex,
    r2: f64,
    length: f64,
    inv: f64,
    t: f64,
    tag: u32,
    params: FixedRateParams,
    ln_1mp: f64,
    seed: u64,
    step: u64,
    /// Whether a band of an earlier colour met a crowded stencil in this step (and so may
    /// have cached speed bounds that collisions must keep up to date).
    crowded_before: bool,
}

/// The ranges of `order` positions of a 3 x 3 stencil (at most six: a row splits in two
/// where it wraps), or of the 3 x 3 sub-cells around a crowded initiator (at most nine, plus
/// at most four whole cells that have no sub-index); `cells` are the cells they lie in.
struct Stencil {
    ranges: [Range<usize>; 13],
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

    /// The 3 x 3 sub-cells around (x, y): see [`near`].
    #[inline]
    fn near(&self, x: f64, y: f64) -> Stencil {
        near(self.grid, self.sub_k, self.sub, x, y)
    }

    /// The cell's velocity disk, computed if it is stale: centre the middle of the velocities'
    /// bounding box (rounded to f32), radius the largest distance from that centre, rounded up.
    ///
    /// # Safety
    /// Cell c must belong to the running task's stencil.
    unsafe fn hull(&self, c: usize) -> Hull {
        // SAFETY: the caller's guarantee: no other task touches cell c.
        let h = unsafe { &mut *self.hulls.get().add(c) };
        if h.stamp != self.tag {
            let members = &self.order[self.grid.start(c)..self.grid.start(c + 1)];
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for &j in members {
                let v = self.v(j as usize);
                for k in 0..2 {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
            let c = if members.is_empty() {
                [0.0f32; 2]
            } else {
                [(0.5 * (lo[0] + hi[0])) as f32, (0.5 * (lo[1] + hi[1])) as f32]
            };
            let mut rad: f64 = 0.0;
            for &j in members {
                let v = self.v(j as usize);
                rad = rad.max(((v[0] - c[0] as f64).powi(2) + (v[1] - c[1] as f64).powi(2)).sqrt());
            }
            *h = Hull { c, rad: round_up(rad), stamp: self.tag };
        }
        *h
    }

    /// Upper bound of |v_i - v_j| over the stencil's particles j: for each cell, the distance
    /// from v_i to the cell's velocity disk plus its radius (triangle inequality). Unlike a
    /// bound on |v|, it does not grow with the mean velocity, which in a dense cluster carried
    /// by the flow is much larger than the relative speeds.
    fn stencil_bound(&self, vi: [f64; 2], s: &Stencil) -> f64 {
        let mut m: f64 = 0.0;
        for &c in &s.cells[..s.ncells] {
            // SAFETY: cell c belongs to the running task's stencil.
            let h = unsafe { self.hull(c) };
            let d = ((vi[0] - h.c[0] as f64).powi(2) + (vi[1] - h.c[1] as f64).powi(2)).sqrt();
            m = m.max(d + h.rad as f64);
        }
        // Leaves room for the rounding of |g| and of the sums above (a few ulps).
        m * (1.0 + 1e-12)
    }

    /// Widens cell c's velocity disk, if it is current, to hold v (a collision changed a
    /// velocity in the cell).
    #[inline]
    fn raise_hull(&self, c: usize, v: [f64; 2]) {
        // SAFETY: cell c belongs to the running task's stencil.
        let h = unsafe { &mut *self.hulls.get().add(c) };
        if h.stamp == self.tag {
            let d = ((v[0] - h.c[0] as f64).powi(2) + (v[1] - h.c[1] as f64).powi(2)).sqrt();
            if d > h.rad as f64 {
                h.rad = round_up(d);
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
    fn reject(&self, i: usize, s: &Stencil, rng: &mut Stream, work: &mut u64) -> Result<(usize, f64), Skip> {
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

    fn band(&self, band: &Band) -> CollisionStats {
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
        let mut r = self.params.restitution.r;
        // Collision times are kept only when the TC guard is on.
        if let Some(last) = self.last {
            // SAFETY: i and j are slots of the running task's stencil.
            let (li, lj) = unsafe { (&mut *last.get().add(i), &mut *last.get().add(j)) };
            let elastic;
            (r, elastic) = self.params.restitution.tc_guarded(self.t, li, lj);
            st.tc_elastic += u64::from(elastic);
        }
        st.dissipated += collide(&mut vi, &mut vj, nrm, r);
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

/// The smallest f32 at least x (x >= 0 finite).
#[inline]
fn round_up(x: f64) -> f32 {
    let r = x as f32;
    if (r as f64) < x { r.next_up() } else { r }
}

enum Skip {
    Lonely,
    Still,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The second index level finds every neighbour: for particles packed into dense clusters
    /// (and a few scattered ones), the sub-cell block around each particle contains every
    /// particle within R of it, and lists no slot twice.
    #[test]
    fn sub_index_block_holds_every_neighbour() {
        let n = 4000;
        let mut r = crate::rng::stream(5, crate::rng::Purpose::Analysis, 9, 0);
        let mut p = Particles { length: 1.0, ..Default::default() };
        for i in 0..n {
            // Three tight clusters across cell and box edges, and 5 % scattered.
            let (cx, cy, w) = match i % 20 {
                0 => (r.uniform(), r.uniform(), 0.0),
                k if k < 8 => (0.0, 0.5, 0.02),
                k if k < 14 => (0.37, 0.999, 0.01),
                _ => (0.7, 0.2, 0.005),
            };
            let wrap = |v: f64| v.rem_euclid(1.0).min(1.0 - f64::EPSILON);
            p.x.push(wrap(cx + w * (r.uniform() - 0.5)));
            p.y.push(wrap(cy + w * (r.uniform() - 0.5)));
            p.vx.push(r.normal());
            p.vy.push(r.normal());
            p.id.push(i as u32);
        }
        let radius = 1.0 / (std::f64::consts::PI * n as f64).sqrt();
        let params = FixedRateParams {
            tau_c: 1.0,
            radius,
            restitution: Restitution { r: 1.0, tc: None },
            normal: Normal::HardDisk,
        };
        let mut fr = FixedRate::new(params, 1.0, n);
        assert!(fr.sub_k >= 2, "the test needs sub-cells (k = {})", fr.sub_k);
        fr.counter(n).count_all(&p.x, &p.y);
        fr.grid.finish(&mut fr.order, &mut fr.chosen);
        fr.build_sub_index(&p.x, &p.y);
        assert!(!fr.sub.cells.is_empty(), "clusters make crowded cells");
        for i in 0..n {
            let s = near(&fr.grid, fr.sub_k, &fr.sub, p.x[i], p.y[i]);
            let mut listed = vec![0u8; n];
            for rg in &s.ranges[..s.nranges] {
                for &j in &fr.order[rg.clone()] {
                    listed[j as usize] += 1;
                }
            }
            assert!(listed.iter().all(|&c| c <= 1), "particle {i}: a slot listed twice");
            for j in 0..n {
                let dx = min_image(p.x[j] - p.x[i], 1.0, 1.0);
                let dy = min_image(p.y[j] - p.y[i], 1.0, 1.0);
                if dx * dx + dy * dy < radius * radius {
                    assert_eq!(listed[j], 1, "particle {i}: neighbour {j} missing from its block");
                }
            }
        }
    }

    #[test]
    fn same_colour_bands_have_disjoint_stencils() {
        for n in [1usize, 3, 4, 5, 7, 16, 17, 33, 64, 577] {
            let bands = make_bands(n);
            for colour in &bands {
                let mut owner = vec![usize::MAX; n];
                for (k, b) in colour.iter().enumerate() {
                    if n >= 4 {
                        assert!(b.rows.1 - b.rows.0 >= 2, "band too thin at n = {n}");
                    }
                    // Stencil rows of the band: its rows and one more on each side.
                    let ring = usize::from(n >= 4);
                    for r in b.rows.0 + n - ring..b.rows.1 + n + ring {
                        let r = r % n;
                        assert!(owner[r] == usize::MAX || owner[r] == k, "overlap at n = {n}");
                        owner[r] = k;
                    }
                }
            }
            let mut rows: Vec<usize> = bands.iter().flatten().flat_map(|b| b.rows.0..b.rows.1).collect();
            rows.sort_unstable();
            assert_eq!(rows, (0..n).collect::<Vec<_>>(), "bands cover every row once at n = {n}");
        }
    }
}
