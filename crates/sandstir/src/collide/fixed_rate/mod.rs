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
//!
//! **Files.** This file holds the public entry ([`FixedRate`]: the grid, the index build and
//! the two colours of bands); `bands.rs` the bands and their colours; `subindex.rs` the second
//! index level of crowded cells; `stencil.rs` the candidate slots of an initiator; `hulls.rs`
//! the per-cell velocity disks that bound relative speeds; `sampler.rs` the partner draws
//! (exact scans and rejection); `sweep.rs` the sweep of one band (initiators, prefetching, the
//! collision).

mod bands;
mod hulls;
mod sampler;
mod stencil;
mod subindex;
mod sweep;

use super::mixture::Mix;
use super::{CollisionStats, Normal, Restitution};
use crate::cells::{CellGrid, Counter, SharedMut};
use crate::particles::Particles;
use bands::{Band, make_bands};
use hulls::Hull;
use sampler::SCAN_MAX;
use subindex::{SubIndex, sub_cells_per_side};
use sweep::Ctx;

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
    /// A mixture's species (docs/model.md 3.8); `None` for one species.
    mix: Option<Box<Mix>>,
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
        let sub_k = sub_cells_per_side(length, n, params.radius);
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
            mix: None,
        }
    }

    /// The same scheme for a mixture of species (masses and pair restitution in `mix`).
    pub fn with_mixture(mut self, mix: Mix) -> Self {
        self.mix = Some(Box::new(mix));
        self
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
            + self.sub.bytes()
            + self.mix.as_ref().map_or(0, |m| m.bytes())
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
            if let Some(mix) = &mut self.mix {
                // By cell within each species (collide::mixture); `chosen` is the work column.
                self.grid.finish(&mut self.order, &mut self.chosen);
                mix.reorder(p, &mut self.order, &mut self.chosen);
                self.chosen.fill(u32::MAX);
            } else {
                self.grid.sort_counted(p, &mut self.order, &mut self.chosen);
                for (k, o) in self.order.iter_mut().enumerate() {
                    *o = k as u32;
                }
            }
        } else {
            self.grid.finish(&mut self.order, &mut self.chosen);
        }
        self.build_sub_index(&p.x, &p.y);
        let tag = self.hull_tag(step);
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
            mix: self.mix.as_deref(),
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
