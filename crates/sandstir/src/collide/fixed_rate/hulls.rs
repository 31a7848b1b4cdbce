//! Per-cell velocity disks: a bound on the relative speeds in a stencil that the rejection
//! draw of [`super::sampler`] compares against, computed lazily in the steps that meet crowded
//! stencils and widened by every collision in them.

use super::FixedRate;
use super::stencil::Stencil;
use super::sweep::Ctx;

/// A disk in velocity space, centre `c` and radius `rad`, that contains the velocity of every
/// particle of one cell; `stamp` says in which step it was computed (0: never). 16 bytes per
/// cell, so the bounds cost at most 16/MIN_OCCUPANCY = 5.3 bytes per particle.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub(super) struct Hull {
    c: [f32; 2],
    rad: f32,
    stamp: u32,
}

impl FixedRate {
    /// The step's stamp for the hulls, `step` folded into 1..=u32::MAX; sizes the hulls to
    /// the grid and clears stale stamps.
    pub(super) fn hull_tag(&mut self, step: u64) -> u32 {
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
        tag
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

impl Ctx<'_> {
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
    pub(super) fn stencil_bound(&self, vi: [f64; 2], s: &Stencil) -> f64 {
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
    pub(super) fn raise_hull(&self, c: usize, v: [f64; 2]) {
        // SAFETY: cell c belongs to the running task's stencil.
        let h = unsafe { &mut *self.hulls.get().add(c) };
        if h.stamp == self.tag {
            let d = ((v[0] - h.c[0] as f64).powi(2) + (v[1] - h.c[1] as f64).powi(2)).sqrt();
            if d > h.rad as f64 {
                h.rad = round_up(d);
            }
        }
    }
}

/// The smallest f32 at least x (x >= 0 finite).
#[inline]
fn round_up(x: f64) -> f32 {
    let r = x as f32;
    if (r as f64) < x { r.next_up() } else { r }
}
