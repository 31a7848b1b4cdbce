//! The second index level: the slots of crowded cells sorted by sub-cells of side > R, so that
//! a crowded initiator looks only at the 3 x 3 sub-cells around it.

use super::FixedRate;
use super::stencil::Stencil;
use crate::cells::CellGrid;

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
pub(super) struct SubIndex {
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

/// Sub-cells per cell side for `n` cells per side of a box of side `length` (1: no second
/// level).
pub(super) fn sub_cells_per_side(length: f64, n: usize, radius: f64) -> usize {
    // Sub-cells strictly wider than R (by 1e-9, far above rounding), so that two particles
    // within R of each other are never two sub-cells apart, however their coordinates
    // round; and at least 3 sub-cells around the box, so a 3 x 3 block never repeats one.
    let side = length / n as f64;
    let mut sub_k = ((side / (radius * (1.0 + 1e-9))).floor() as usize).clamp(1, SUB_K_MAX);
    if n * sub_k < 3 {
        sub_k = 1;
    }
    sub_k
}

impl SubIndex {
    /// Memory held by the index and its work buffers, in bytes.
    pub(super) fn bytes(&self) -> usize {
        4 * (self.cells.capacity() + self.starts.capacity())
            + 4 * (self.counts.capacity() + self.sorted.capacity())
            + 2 * self.keys.capacity()
    }
}

impl FixedRate {
    /// Sorts the slots of every cell with more than SUB_MIN particles by sub-cell (stable
    /// counting sort, so the order is a function of the positions and the previous order) and
    /// records the sub-cell offsets. O(cells) to find them, O(members) for each.
    pub(super) fn build_sub_index(&mut self, x: &[f64], y: &[f64]) {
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
pub(super) fn near(grid: &CellGrid, k: usize, sub: &SubIndex, x: f64, y: f64) -> Stencil {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collide::fixed_rate::FixedRateParams;
    use crate::collide::{Normal, Restitution};
    use crate::particles::{Particles, min_image};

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
            normal: Normal::UniformImpact,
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
}
