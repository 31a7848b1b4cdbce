//! The candidate partners of an initiator, as ranges of slots in the cell index: its 3 x 3
//! cell stencil, or the 3 x 3 sub-cells around it when its stencil is crowded.

use super::subindex::near;
use super::sweep::Ctx;
use std::ops::Range;

/// The ranges of `order` positions of a 3 x 3 stencil (at most six: a row splits in two
/// where it wraps), or of the 3 x 3 sub-cells around a crowded initiator (at most nine, plus
/// at most four whole cells that have no sub-index); `cells` are the cells they lie in.
pub(super) struct Stencil {
    pub(super) ranges: [Range<usize>; 13],
    pub(super) nranges: usize,
    pub(super) cells: [usize; 9],
    pub(super) ncells: usize,
    pub(super) total: usize,
}

impl Stencil {
    /// Position in `order` of the k-th stencil member.
    #[inline]
    pub(super) fn slot(&self, mut k: usize) -> usize {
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
    pub(super) fn stencil(&self, cx: usize, cy: usize) -> Stencil {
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
    pub(super) fn near(&self, x: f64, y: f64) -> Stencil {
        near(self.grid, self.sub_k, self.sub, x, y)
    }
}
