//! A cell list of bare positions: a counting sort of the points by square cell, for the pair
//! search of g(r) and the nearest-point search of the Voronoi construction.

/// An n x n grid of square cells over [0, L)^2 with the points sorted by cell (row-major,
/// `cy * n + cx`; stable, so the order is unique).
#[derive(Debug)]
pub(crate) struct PointGrid {
    pub n: usize,
    pub start: Vec<u32>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Input index of each sorted point.
    pub index: Vec<u32>,
}

impl PointGrid {
    /// Sorts the points (already checked to lie in [0, L), at most u32::MAX of them) into
    /// `n` x `n` cells, `1 <= n <= 65536`.
    ///
    /// Two stable counting passes, by row of cells and then by cell within each row, give the
    /// order of one stable pass by cell. One pass would scatter every point to a cursor among
    /// n^2 spread over the whole output, a cache miss per store at large N; by rows, the n
    /// cursors of each pass stay in cache.
    pub fn new(x: &[f64], y: &[f64], length: f64, n: usize) -> Self {
        debug_assert!((1..=65_536).contains(&n));
        let len = x.len();
        let scale = n as f64 / length;
        let last = n as i32 - 1;
        // SAFETY: a checked coordinate in [0, L) gives x n / L in [0, n] with n <= 2^16, which
        // an i32 holds, and the truncation is a floor (the saturating `as` would not
        // vectorise); the clamp takes an ulp below L to the last cell, and the cell fits u16.
        let cell = |v: f64| unsafe { (v * scale).to_int_unchecked::<i32>() }.min(last) as u16;
        let cx: Vec<u16> = x.iter().map(|&v| cell(v)).collect();
        let cy: Vec<u16> = y.iter().map(|&v| cell(v)).collect();
        let mut start = vec![0u32; n * n + 1];
        for (&a, &b) in cx.iter().zip(&cy) {
            start[b as usize * n + a as usize + 1] += 1;
        }
        for c in 0..n * n {
            start[c + 1] += start[c];
        }
        // By row, stable.
        let mut row_cursor: Vec<u32> = (0..n).map(|r| start[r * n]).collect();
        let (mut rx, mut ry, mut rc, mut ri) =
            (vec![0.0; len], vec![0.0; len], vec![0u16; len], vec![0u32; len]);
        for i in 0..len {
            let r = cy[i] as usize;
            let slot = row_cursor[r] as usize;
            row_cursor[r] += 1;
            rx[slot] = x[i];
            ry[slot] = y[i];
            rc[slot] = cx[i];
            ri[slot] = i as u32;
        }
        drop((cx, cy));
        // By cell within each row, stable.
        let mut cursor = start.clone();
        let (mut sx, mut sy, mut index) = (vec![0.0; len], vec![0.0; len], vec![0u32; len]);
        for r in 0..n {
            let cursor = &mut cursor[r * n..(r + 1) * n];
            for k in start[r * n] as usize..start[(r + 1) * n] as usize {
                let c = &mut cursor[rc[k] as usize];
                let slot = *c as usize;
                *c += 1;
                sx[slot] = rx[k];
                sy[slot] = ry[k];
                index[slot] = ri[k];
            }
        }
        PointGrid { n, start, x: sx, y: sy, index }
    }

    /// Slot range of cell (cx, cy).
    #[inline]
    pub fn range(&self, cx: usize, cy: usize) -> std::ops::Range<usize> {
        let c = cy * self.n + cx;
        self.start[c] as usize..self.start[c + 1] as usize
    }
}

/// The minimum-image form of a coordinate difference `d` in (-L, L): shifted by L into
/// [-L/2, L/2].
#[inline(always)]
pub(crate) fn min_image(d: f64, length: f64) -> f64 {
    if d > 0.5 * length {
        d - length
    } else if d < -0.5 * length {
        d + length
    } else {
        d
    }
}
