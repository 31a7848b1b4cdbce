//! The cell grid that collision models search: a stable counting sort of the particles by
//! cell, which physically reorders the state so that each cell is one contiguous slot range.
//!
//! Cells are numbered row-major (`cy * n + cx`), so the cells `cx - 1 ..= cx + 1` of one row
//! are adjacent in memory unless the row wraps. The sort is stable, hence its result is unique
//! and does not depend on how the counting is split over threads.

use crate::particles::Particles;

mod reorder;
pub(crate) use reorder::permute_local;

/// Below this many particles the sort runs on the calling thread.
#[cfg(feature = "parallel")]
const PAR_MIN: usize = 32 * 1024;

/// An n x n grid of square cells over the box, with the slot range of every cell.
#[derive(Clone, Debug)]
pub struct CellGrid {
    n: usize,
    length: f64,
    cells_per_length: f64,
    /// start[c]..start[c + 1] are the slots of cell c after an index build. While one runs,
    /// `start[..cells]` is the first range's histogram and then its write cursors, so that the
    /// build needs one row of `cells` counters less (1.3 bytes per particle at the paper's
    /// three particles per cell).
    start: Vec<u32>,
    /// The other ranges' counts, then their write cursors ((chunks - 1) x cells).
    counts: Vec<u32>,
    /// Ranges of the current index build (set by [`CellGrid::counter`]).
    chunks: usize,
}

impl CellGrid {
    /// Grid of `n` x `n` cells (`n >= 1`) over a box of side `length`.
    /// `n` is at most 65536, so that cell indices fit in u32 (callers validate it).
    pub fn new(n: usize, length: f64) -> Self {
        assert!(n <= 65_536, "cell grid of {n} cells per side");
        let n = n.max(1);
        CellGrid {
            n,
            length,
            cells_per_length: n as f64 / length,
            start: vec![0; n * n + 1],
            counts: Vec::new(),
            chunks: 1,
        }
    }
    /// Cells per side.
    pub fn n(&self) -> usize {
        self.n
    }
    /// Cell side.
    pub fn side(&self) -> f64 {
        self.length / self.n as f64
    }
    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.n * self.n
    }
    /// Column and row of the cell holding (x, y), for x, y in [0, L).
    #[inline(always)]
    pub fn coords(&self, x: f64, y: f64) -> (usize, usize) {
        // Through i64: f64 -> i64 is one instruction on x86-64, f64 -> usize is several.
        let top = self.n as i64 - 1;
        let cx = ((x * self.cells_per_length) as i64).clamp(0, top) as usize;
        let cy = ((y * self.cells_per_length) as i64).clamp(0, top) as usize;
        (cx, cy)
    }
    /// Index of the cell holding (x, y).
    #[inline(always)]
    pub fn cell_of(&self, x: f64, y: f64) -> usize {
        let (cx, cy) = self.coords(x, y);
        cy * self.n + cx
    }
    /// First slot of cell `c`; `start(cells())` is N.
    #[inline(always)]
    pub fn start(&self, c: usize) -> usize {
        self.start[c] as usize
    }
    /// Number of particles in cell `c`.
    #[inline(always)]
    pub fn count(&self, c: usize) -> usize {
        (self.start[c + 1] - self.start[c]) as usize
    }
    /// Memory held by the grid, in bytes.
    pub fn bytes(&self) -> usize {
        4 * (self.start.capacity() + self.counts.capacity())
    }

    /// Builds the cell index without moving particles: afterwards `order[start(c)..start(c+1)]`
    /// lists the slots of the particles in cell c, in slot order (a stable counting sort).
    /// `keys` is a work buffer; on return it holds `u32::MAX` everywhere (the fixed-rate
    /// scheme reuses it as its per-slot "no partner yet" marks without another pass).
    pub fn index(&mut self, p: &Particles, order: &mut Vec<u32>, keys: &mut Vec<u32>) {
        keys.resize(p.len(), 0);
        self.build(p, order, keys);
    }

    /// Sorts the particles by cell (stable), permuting every per-particle column, so that
    /// cell c holds slots `start(c)..start(c+1)`. `perm` and `scratch` are work buffers; on
    /// return `perm[k]` is the old slot of the particle now in slot k.
    pub fn sort(&mut self, p: &mut Particles, perm: &mut Vec<u32>, scratch: &mut Vec<f64>) {
        let np = p.len();
        scratch.resize(np, 0.0);
        {
            // The scratch column is idle until the gather: its first half, viewed as u32,
            // holds the cell keys, so the sort needs no key buffer of its own.
            // SAFETY: an f64 buffer of np elements spans 2 np properly aligned u32 values, and
            // nothing else touches `scratch` while `keys` lives.
            let keys = unsafe { std::slice::from_raw_parts_mut(scratch.as_mut_ptr().cast::<u32>(), np) };
            self.build(p, perm, keys);
        }
        gather_all(p, perm, scratch);
    }

    /// Stable counting sort of slots by cell into `order`, filling `start`.
    fn build(&mut self, p: &Particles, order: &mut Vec<u32>, keys: &mut [u32]) {
        debug_assert_eq!(keys.len(), p.len());
        self.counter(keys).count_all(&p.x, &p.y);
        self.finish(order, keys);
    }

    /// Starts an index build over `np` particles whose cell keys go to `keys`: the returned
    /// [`Counter`] must see every particle once (through [`Counter::block`], e.g. fused into
    /// the free flight as a [`crate::flight::Hook`]) before [`CellGrid::finish`] runs.
    /// `keys` holds one entry per particle.
    pub fn counter<'a>(&'a mut self, keys: &'a mut [u32]) -> Counter<'a> {
        let np = keys.len();
        let cells = self.cells();
        #[cfg(feature = "parallel")]
        let chunks = if np >= PAR_MIN { rayon::current_num_threads().max(1) } else { 1 };
        #[cfg(not(feature = "parallel"))]
        let chunks = 1;
        self.chunks = chunks;
        self.start[..cells].fill(0);
        self.counts.clear();
        self.counts.resize((chunks - 1) * cells, 0);
        Counter {
            first_row: SharedMut(self.start.as_mut_ptr()),
            n: self.n,
            cells,
            cells_per_length: self.cells_per_length,
            chunks,
            chunk_len: np.div_ceil(chunks).max(1),
            np,
            counts: SharedMut(self.counts.as_mut_ptr()),
            keys: SharedMut(keys.as_mut_ptr()),
            _borrow: std::marker::PhantomData,
        }
    }

    /// Completes an index build started by [`CellGrid::counter`]: prefix sums, then the slots
    /// scattered into `order` (stable). `keys` must be the buffer given to the counter; on
    /// return it holds `u32::MAX` everywhere.
    pub fn finish(&mut self, order: &mut Vec<u32>, keys: &mut [u32]) {
        self.finish_impl::<true>(order, keys);
    }

    /// [`CellGrid::finish`] for a caller that does not need the keys afterwards: they are
    /// left as they are (garbage to the caller), which saves writing every line of them back.
    pub fn finish_unmarked(&mut self, order: &mut Vec<u32>, keys: &mut [u32]) {
        self.finish_impl::<false>(order, keys);
    }

    fn finish_impl<const MARK: bool>(&mut self, order: &mut Vec<u32>, keys: &mut [u32]) {
        let np = keys.len();
        let cells = self.cells();
        let chunks = self.chunks.max(1);
        debug_assert_eq!(self.counts.len(), (chunks - 1) * cells);
        let chunk_len = np.div_ceil(chunks).max(1);
        order.resize(np, 0);
        let mut counts = std::mem::take(&mut self.counts);
        // 2. Exclusive prefix over (cell, chunk): the cursor of chunk q in cell c, chunk 0's
        //    in start[c] (which held its count), the others' in their rows of `counts`.
        let mut running = 0u32;
        for c in 0..cells {
            let m = self.start[c];
            self.start[c] = running;
            running += m;
            for q in 1..chunks {
                let k = (q - 1) * cells + c;
                let m = counts[k];
                counts[k] = running;
                running += m;
            }
        }
        self.start[cells] = running;
        debug_assert_eq!(running as usize, np, "the counter saw every particle once");
        // 3. Scatter slot numbers to their places. Chunks write disjoint places: each
        //    (cell, chunk) pair owns the range its cursor walks through.
        //    With MARK, each key is overwritten with u32::MAX once read (its cache line is at
        //    hand).
        {
            let keys = SharedMut(keys.as_mut_ptr());
            let dst = SharedMut(order.as_mut_ptr());
            let scatter_chunk = |q: usize, cursor: &mut [u32]| {
                let lo = (q * chunk_len).min(np);
                let hi = ((q + 1) * chunk_len).min(np);
                // The raw pointers in locals: read through the captured wrappers, the compiler
                // reloaded both from the stack at every particle (the stores below might have
                // aliased them): 11 instructions per particle, now 8.
                let (keys, dst, cursor) = (keys.get(), dst.get(), cursor.as_mut_ptr());
                for i in lo..hi {
                    // SAFETY: i < np, and chunks cover disjoint particle ranges.
                    let c = unsafe {
                        if MARK { std::mem::replace(&mut *keys.add(i), u32::MAX) } else { *keys.add(i) }
                    } as usize;
                    debug_assert!(c < cells, "cell_keys clamps every key below the cell count");
                    // SAFETY: c < cells, the length of every cursor row; k < np, and no other
                    // chunk writes place k (see above).
                    unsafe {
                        let k = *cursor.add(c) as usize;
                        *cursor.add(c) += 1;
                        *dst.add(k) = i as u32;
                    }
                }
            };
            let mut rows: Vec<&mut [u32]> =
                std::iter::once(&mut self.start[..cells]).chain(counts.chunks_mut(cells)).collect();
            #[cfg(feature = "parallel")]
            if rows.len() > 1 {
                use rayon::prelude::*;
                rows.par_iter_mut().enumerate().for_each(|(q, row)| scatter_chunk(q, row));
            } else {
                scatter_chunk(0, rows[0]);
            }
            #[cfg(not(feature = "parallel"))]
            for (q, row) in rows.iter_mut().enumerate() {
                scatter_chunk(q, row);
            }
        }
        // 4. The cursors of the last chunk end where each cell ends, which is where the next
        //    one starts: the cell starts, back in `start`.
        if chunks == 1 {
            self.start.copy_within(0..cells, 1);
        } else {
            let last = &counts[(chunks - 2) * cells..];
            self.start[1..].copy_from_slice(last);
        }
        self.start[0] = 0;
        debug_assert_eq!(self.start[cells] as usize, np);
        self.counts = counts;
    }

    /// Sorts the particles by cell after an index build fed through [`CellGrid::counter`],
    /// without a scratch column (8 bytes per particle less than [`CellGrid::sort`]): block by
    /// block through a small ring when the particles moved little since the last sort,
    /// otherwise through `keys` as a work column (see `reorder`). `keys` as in
    /// [`CellGrid::finish`]: on return it holds `u32::MAX` everywhere; `perm` as there.
    pub fn sort_counted(&mut self, p: &mut Particles, perm: &mut Vec<u32>, keys: &mut [u32]) {
        self.finish(perm, keys);
        permute_local(p, perm, keys);
        keys.fill(u32::MAX);
    }
}

/// Counts particles into the cells of a [`CellGrid`], block by block; see
/// [`CellGrid::counter`]. Range q of the particles (slots `q * chunk_len ..`) has its own
/// histogram, so ranges may be counted in parallel.
#[derive(Debug)]
pub struct Counter<'a> {
    n: usize,
    cells: usize,
    cells_per_length: f64,
    chunks: usize,
    chunk_len: usize,
    np: usize,
    /// Range 0's histogram (the grid's `start` row) and the other ranges' rows.
    first_row: SharedMut<u32>,
    counts: SharedMut<u32>,
    keys: SharedMut<u32>,
    /// The histograms and keys stay borrowed while the counter lives.
    _borrow: std::marker::PhantomData<&'a mut [u32]>,
}

impl Counter<'_> {
    /// Counts every particle, the ranges in parallel.
    pub fn count_all(&self, x: &[f64], y: &[f64]) {
        assert!(x.len() == self.np && y.len() == self.np, "one position per key");
        let count_range = |q: usize| {
            let (lo, hi) = self.range(q);
            self.block(q, lo, &x[lo..hi], &y[lo..hi]);
        };
        #[cfg(feature = "parallel")]
        if self.chunks > 1 {
            use rayon::prelude::*;
            (0..self.chunks).into_par_iter().for_each(count_range);
            return;
        }
        (0..self.chunks).for_each(count_range);
    }

    /// Slots of range q.
    fn range(&self, q: usize) -> (usize, usize) {
        ((q * self.chunk_len).min(self.np), ((q + 1) * self.chunk_len).min(self.np))
    }
    /// Counts the block of particles starting at slot `first`, which lies in range q.
    #[inline]
    pub fn block(&self, q: usize, first: usize, x: &[f64], y: &[f64]) {
        let (lo, hi) = self.range(q);
        assert!(first >= lo && first + x.len() <= hi && y.len() == x.len(), "block outside its range");
        // SAFETY: range q owns the keys of its slots; no other task writes them.
        let keys = unsafe { std::slice::from_raw_parts_mut(self.keys.get().add(first), x.len()) };
        cell_keys(self.n, self.cells_per_length, x, y, keys);
        let hist =
            if q == 0 { self.first_row.get() } else { self.counts.get().wrapping_add((q - 1) * self.cells) };
        for &c in keys.iter() {
            // SAFETY: c < cells (cell_keys clamps), and range q owns its row of the histograms.
            unsafe { *hist.add(c as usize) += 1 };
        }
    }
}

/// The cell of every (x, y), as `cy * n + cx`, in a loop that vectorises (the AVX-512 build
/// converts eight coordinates per instruction).
#[inline(always)]
fn cell_keys(n: usize, cells_per_length: f64, x: &[f64], y: &[f64], keys: &mut [u32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq") {
        // SAFETY: the CPU supports these features (checked just above).
        return unsafe { cell_keys_avx512(n, cells_per_length, x, y, keys) };
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { cell_keys_avx2(n, cells_per_length, x, y, keys) };
    }
    cell_keys_loop(n, cells_per_length, x, y, keys)
}

#[inline(always)]
fn cell_keys_loop(n: usize, cells_per_length: f64, x: &[f64], y: &[f64], keys: &mut [u32]) {
    // Clamped in floating point (f64::max maps NaN to 0), so the conversion cannot overflow
    // and needs none of the saturation fix-ups of `as`, which kept the loop scalar. Cells per
    // side are at most 65536, so i32 holds every index.
    let top = (n - 1) as f64;
    for ((k, &x), &y) in keys.iter_mut().zip(x).zip(y) {
        let fx = (x * cells_per_length).max(0.0).min(top);
        let fy = (y * cells_per_length).max(0.0).min(top);
        // SAFETY: fx and fy lie in [0, n - 1] with n <= 65536, well inside i32.
        let (cx, cy) = unsafe { (fx.to_int_unchecked::<i32>(), fy.to_int_unchecked::<i32>()) };
        *k = (cy as u32) * n as u32 + cx as u32;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2")]
unsafe fn cell_keys_avx512(n: usize, cells_per_length: f64, x: &[f64], y: &[f64], keys: &mut [u32]) {
    cell_keys_loop(n, cells_per_length, x, y, keys)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn cell_keys_avx2(n: usize, cells_per_length: f64, x: &[f64], y: &[f64], keys: &mut [u32]) {
    cell_keys_loop(n, cells_per_length, x, y, keys)
}

impl crate::flight::Hook for Counter<'_> {
    fn ranges(&self) -> usize {
        self.chunks
    }
    fn block(&self, range: usize, first: usize, x: &[f64], y: &[f64]) {
        Counter::block(self, range, first, x, y);
    }
}

/// Permutes every per-particle column: slot k receives old slot perm[k].
fn gather_all(p: &mut Particles, perm: &[u32], scratch: &mut Vec<f64>) {
    gather(&mut p.x, perm, scratch);
    gather(&mut p.y, perm, scratch);
    gather(&mut p.vx, perm, scratch);
    gather(&mut p.vy, perm, scratch);
    gather(&mut p.last_collision, perm, scratch);
    gather_u32(&mut p.id, perm, scratch);
}

/// col <- col[perm], through `scratch` (which receives the old column).
fn gather(col: &mut Vec<f64>, perm: &[u32], scratch: &mut Vec<f64>) {
    if col.is_empty() {
        return;
    }
    scratch.resize(col.len(), 0.0);
    {
        let src: &[f64] = col;
        let fill = |out: &mut [f64], base: usize| {
            for (o, &from) in out.iter_mut().zip(&perm[base..]) {
                debug_assert!((from as usize) < src.len());
                // SAFETY: `perm` is a permutation of 0..len built by the scatter pass.
                *o = unsafe { *src.get_unchecked(from as usize) };
            }
        };
        #[cfg(feature = "parallel")]
        if src.len() >= PAR_MIN {
            use rayon::prelude::*;
            const C: usize = 16 * 1024;
            scratch.par_chunks_mut(C).enumerate().for_each(|(q, out)| fill(out, q * C));
        } else {
            fill(scratch, 0);
        }
        #[cfg(not(feature = "parallel"))]
        fill(scratch, 0);
    }
    std::mem::swap(col, scratch);
}

/// col <- col[perm] for a u32 column, through the f64 scratch column (no allocation).
fn gather_u32(col: &mut [u32], perm: &[u32], scratch: &mut Vec<f64>) {
    if col.is_empty() {
        return;
    }
    scratch.resize(col.len(), 0.0);
    for (o, &from) in scratch.iter_mut().zip(perm) {
        *o = f64::from_bits(col[from as usize] as u64);
    }
    for (c, s) in col.iter_mut().zip(scratch.iter()) {
        *c = s.to_bits() as u32;
    }
}

/// A raw pointer that may be shared between rayon tasks which write provably disjoint
/// elements. Every use states why the writes are disjoint.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SharedMut<T>(pub(crate) *mut T);
// SAFETY: the pointer is only dereferenced at indices that one task owns exclusively.
unsafe impl<T> Send for SharedMut<T> {}
// SAFETY: as above.
unsafe impl<T> Sync for SharedMut<T> {}
impl<T> SharedMut<T> {
    /// The raw pointer (a method, so closures capture the Sync wrapper, not the field).
    #[inline(always)]
    pub(crate) fn get(self) -> *mut T {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Purpose, stream};
    use proptest::prelude::*;

    proptest! {
        // The cell of a point contains it: cx * side <= x < (cx + 1) * side, up to the
        // rounding of x * n / L at the upper edge (one ulp of the cell index).
        #[test]
        fn cell_lookup_contains_the_point(n in 1usize..500, l in 0.1f64..10.0, fx in 0.0f64..1.0, fy in 0.0f64..1.0) {
            let g = CellGrid::new(n, l);
            let (x, y) = (fx * l, fy * l);
            prop_assume!(x < l && y < l);
            let (cx, cy) = g.coords(x, y);
            prop_assert!(cx < n && cy < n);
            let side = g.side();
            let slack = 1e-12 * l;
            prop_assert!(cx as f64 * side <= x + slack && x < (cx + 1) as f64 * side + slack);
            prop_assert!(cy as f64 * side <= y + slack && y < (cy + 1) as f64 * side + slack);
            prop_assert_eq!(g.cell_of(x, y), cy * n + cx);
        }
    }

    #[test]
    fn index_and_sort_agree() {
        let mut p = random_particles(20_000, 5);
        let mut g = CellGrid::new(30, 2.0);
        let (mut order, mut keys) = (Vec::new(), Vec::new());
        g.index(&p, &mut order, &mut keys);
        let by_index: Vec<u32> = order.iter().map(|&k| p.id[k as usize]).collect();
        let (mut perm, mut scratch) = (Vec::new(), Vec::new());
        g.sort(&mut p, &mut perm, &mut scratch);
        assert_eq!(by_index, p.id, "the index lists the slots in the order the sort puts them");
        assert_eq!(order, perm);
    }

    /// The index is the same whatever the number of counting ranges (threads): one range
    /// keeps its histogram in the `start` row, the others in `counts`, and `start` must come
    /// back as the cell starts in every case.
    #[cfg(feature = "parallel")]
    #[test]
    fn index_is_the_same_for_any_number_of_ranges() {
        let p = random_particles(3 * PAR_MIN, 21);
        let build = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            pool.install(|| {
                let mut g = CellGrid::new(57, 2.0);
                let (mut order, mut keys) = (Vec::new(), Vec::new());
                // Twice, so that the second build starts from the first one's buffers.
                g.index(&p, &mut order, &mut keys);
                g.index(&p, &mut order, &mut keys);
                assert_eq!(g.chunks, threads, "one range per thread above PAR_MIN");
                (order, (0..=g.cells()).map(|c| g.start(c)).collect::<Vec<_>>())
            })
        };
        let one = build(1);
        assert_eq!(one.1[0], 0);
        assert_eq!(*one.1.last().expect("cells"), p.len());
        assert!(one.1.windows(2).all(|w| w[0] <= w[1]));
        for threads in [2, 3, 4] {
            assert_eq!(build(threads), one, "{threads} ranges");
        }
    }

    #[test]
    fn in_place_sort_matches_the_gather() {
        // Every column, with and without the optional ones, and sizes with one cell, many
        // cells and fixed points of the permutation.
        for &(n, cells, tc) in &[(1usize, 1usize, false), (7, 3, true), (5000, 17, false), (40_000, 60, true)]
        {
            let mut a = random_particles(n, 11);
            if tc {
                a.last_collision = (0..n).map(|i| i as f64 * 0.5).collect();
            }
            let mut b = a.clone();
            let mut g = CellGrid::new(cells, 2.0);
            let (mut perm, mut scratch) = (Vec::new(), Vec::new());
            g.sort(&mut a, &mut perm, &mut scratch);
            let mut h = CellGrid::new(cells, 2.0);
            let mut keys = vec![0u32; n];
            h.counter(&mut keys).count_all(&b.x, &b.y);
            let mut perm2 = Vec::new();
            h.sort_counted(&mut b, &mut perm2, &mut keys);
            assert_eq!(a, b, "n = {n}");
            assert!(keys.iter().all(|&k| k == u32::MAX), "keys reset");
            assert_eq!(
                (0..=g.cells()).map(|c| g.start(c)).collect::<Vec<_>>(),
                (0..=h.cells()).map(|c| h.start(c)).collect::<Vec<_>>()
            );
        }
    }

    fn random_particles(n: usize, seed: u64) -> Particles {
        let mut r = stream(seed, Purpose::Analysis, 0, 0);
        let mut p = Particles { length: 2.0, ..Default::default() };
        for i in 0..n {
            p.x.push(2.0 * r.uniform());
            p.y.push(2.0 * r.uniform());
            p.vx.push(r.normal());
            p.vy.push(r.normal());
            p.id.push(i as u32);
        }
        p
    }

    #[test]
    fn sort_groups_cells_and_is_a_stable_permutation() {
        for &(n, cells) in &[(0usize, 3usize), (1, 1), (1000, 7), (50_000, 40)] {
            let mut p = random_particles(n, 7);
            let before = p.clone();
            let mut g = CellGrid::new(cells, 2.0);
            let (mut perm, mut scratch) = (Vec::new(), Vec::new());
            g.sort(&mut p, &mut perm, &mut scratch);
            assert_eq!(g.start(g.cells()), n);
            for c in 0..g.cells() {
                let r = g.start(c)..g.start(c + 1);
                for k in r.clone() {
                    assert_eq!(g.cell_of(p.x[k], p.y[k]), c);
                    let old = p.id[k] as usize;
                    assert_eq!((p.x[k], p.vy[k]), (before.x[old], before.vy[old]));
                }
                // Stable: ids ascend within a cell because they started in slot order.
                assert!(p.id[r.clone()].windows(2).all(|w| w[0] < w[1]));
            }
        }
    }
}
