//! Reordering the particle columns by a permutation that moves each slot only a short way,
//! with a small ring buffer instead of a scratch column.
//!
//! Between two reorders a particle moves a fraction of a cell per step, so the permutation
//! that sorts the slots by cell again sends most slots at most a few rows of cells away (some
//! thousand slots). The columns are rewritten block by block, front to back. A ring of R
//! slots holds the old values of a window around the block being written, from a little
//! ahead of it (copied from the column, still old there) back to R slots before that; every
//! new value of the block is one read from the ring. The few sources outside the window
//! (particles that crossed the periodic boundary in y jump a whole box of slots) are read
//! before anything is overwritten. A permutation with too many of those (the first sort of
//! a random initial state) is applied instead through a u32 work column the caller lends,
//! half of each value at a time (`shuffle_f64`).
//!
//! Per column the buffers hold R values plus the far sources: at most an eighth of a column,
//! and in the benchmark scenes 65 536 slots at N = 1e6 and 131 072 at 1e7 (NTC), 8 192 and
//! 16 384 (paper scene), with 0.35-0.7 % of the sources far. The gather through a scratch
//! column it replaces took a whole column (8 bytes per particle, 17 % of the NTC engine's
//! memory), and the cycle walk a dependent cache miss per slot; both ran no faster.

use crate::particles::Particles;

/// Slots per block: the unit of the front-to-back rewrite.
const BLOCK: usize = 4096;

/// The sources of a permutation sorted into the near ones (read from the ring) and the far
/// ones (read before the rewrite starts).
struct Plan {
    /// Ring length, a power of two.
    ring: usize,
    /// How far past the end of the block being written the ring holds old values.
    ahead: usize,
    /// Destination slots whose source lies outside the ring's window, in increasing order.
    far: Vec<u32>,
}

impl Plan {
    /// `None` when too many sources are far for the ring to pay (then the planes move).
    fn new(perm: &[u32]) -> Option<Plan> {
        let np = perm.len();
        // Where a source lies against the end of its destination's block, behind it or
        // ahead; the window of a ring of 2 h slots holds offsets -h < o < h.
        let distance = |k: usize, src: u32| (src as i64 - (((k | (BLOCK - 1)) + 1) as i64)).unsigned_abs();
        // The ring: the smallest power of two whose window holds all but about 1/64 of the
        // sources, from every SAMPLE-th slot's bit length of the distance (deterministic, and
        // a sixteenth of a pass). The slots of a cell spread over more rows of cells when a
        // row is longer or the particles faster, so the window scales with the scene.
        const SAMPLE: usize = 16;
        let mut bits = [0usize; 65];
        for k in (0..np).step_by(SAMPLE) {
            bits[(64 - distance(k, perm[k]).leading_zeros()) as usize] += 1;
        }
        let samples: usize = bits.iter().sum();
        let (mut half_bits, mut outside) = (64, 0);
        while half_bits > 0 && outside + bits[half_bits] <= samples / 64 {
            outside += bits[half_bits];
            half_bits -= 1;
        }
        // Distances below 2^half_bits are near.
        let half = 1u64 << half_bits;
        // At most an eighth of a column (one byte per particle for each column being
        // rewritten); a permutation that needs more has too many far sources anyway.
        let cap = if np / 8 >= BLOCK { 1 << (usize::BITS - 1 - (np / 8).leading_zeros()) } else { BLOCK };
        let ring = (half as usize).saturating_mul(2).clamp(BLOCK, cap);
        let half = (ring / 2) as u64;
        let mut far = Vec::new();
        for (k, &src) in perm.iter().enumerate() {
            if distance(k, src) >= half {
                if far.len() == np / 16 {
                    return None;
                }
                far.push(k as u32);
            }
        }
        Some(Plan { ring, ahead: half as usize, far })
    }

    /// col <- col[perm], with the ring and the far values as the only buffers.
    fn apply<T: Copy + Default>(&self, col: &mut [T], perm: &[u32]) {
        let np = col.len();
        if np == 0 {
            return; // a column the scene does not carry
        }
        assert_eq!(np, perm.len(), "one source per slot");
        let mask = self.ring - 1;
        // Read while the whole column is still old.
        let far_vals: Vec<T> = self.far.iter().map(|&k| col[perm[k as usize] as usize]).collect();
        let mut far = self.far.iter().zip(&far_vals).peekable();
        let mut ring = vec![T::default(); self.ring];
        let mut filled = 0; // old slots 0..filled have been copied into the ring
        for s in (0..np).step_by(BLOCK) {
            let e = (s + BLOCK).min(np);
            // Old values up to e + ahead into the ring (slots from s on are still old in the
            // column), overwriting slots a whole ring behind, which no block from here on
            // reads.
            let hi = (e + self.ahead).min(np);
            while filled < hi {
                let r = filled & mask;
                let len = (hi - filled).min(self.ring - r);
                ring[r..r + len].copy_from_slice(&col[filled..filled + len]);
                filled += len;
            }
            // Every near source of this block is in the window; a far one reads some slot of
            // the ring and is replaced below.
            for (c, &src) in col[s..e].iter_mut().zip(&perm[s..e]) {
                *c = ring[src as usize & mask];
            }
            while let Some((&k, &v)) = far.next_if(|(k, _)| (**k as usize) < e) {
                col[k as usize] = v;
            }
        }
    }
}

/// Permutes every per-particle column so that slot k receives old slot `perm[k]`. Fast and
/// with small buffers when the permutation is local (see the module docs); otherwise (a
/// shuffle, such as the first sort of a random initial state) through `work`, a u32 column
/// the caller has no use for at this point (its contents are lost).
pub(crate) fn permute_local(p: &mut Particles, perm: &[u32], work: &mut [u32]) {
    assert_eq!(perm.len(), p.len(), "permutation of the wrong size");
    let Particles { x, y, vx, vy, id, last_collision, .. } = p;
    let columns: [&mut [f64]; 5] = [x, y, vx, vy, last_collision];
    let Some(plan) = Plan::new(perm) else {
        for c in columns {
            shuffle_f64(c, perm, work);
        }
        return shuffle_u32(id, perm, work);
    };
    #[cfg(feature = "parallel")]
    if perm.len() >= super::PAR_MIN {
        use rayon::prelude::*;
        rayon::join(
            || columns.into_par_iter().for_each(|c| plan.apply(c, perm)),
            || plan.apply(id.as_mut_slice(), perm),
        );
        return;
    }
    for c in columns {
        plan.apply(c, perm);
    }
    plan.apply(id.as_mut_slice(), perm);
}

/// col <- col[perm] for any permutation, with one u32 work column: the two 32-bit halves of
/// every value are moved as two planes. With A and B the halves of the old values:
/// `work = A[perm]`; then `A = B` slot by slot; then `B = A[perm]`, which reads only plane A
/// and writes only plane B, so no read sees a value written by this pass; then `A = work`.
/// Every pass is either sequential or a gather of independent reads, where walking the
/// cycles in place chained one cache miss per slot (4-5 s for a shuffle of 1e7 particles).
fn shuffle_f64(col: &mut [f64], perm: &[u32], work: &mut [u32]) {
    if col.is_empty() {
        return;
    }
    let n = col.len();
    assert!(perm.len() == n && work.len() >= n, "one source and one work word per slot");
    // SAFETY: an f64 slice of n elements is 2 n properly aligned u32 values, and `col` stays
    // mutably borrowed while `w` lives. Slot j's halves are w[2 j] and w[2 j + 1] (in memory
    // order: which half is which does not matter, both move the same way).
    let w = unsafe { std::slice::from_raw_parts_mut(col.as_mut_ptr().cast::<u32>(), 2 * n) };
    for (t, &src) in work.iter_mut().zip(perm) {
        *t = w[2 * src as usize];
    }
    for j in 0..n {
        w[2 * j] = w[2 * j + 1];
    }
    for (k, &src) in perm.iter().enumerate() {
        w[2 * k + 1] = w[2 * src as usize];
    }
    for (k, &t) in work[..n].iter().enumerate() {
        w[2 * k] = t;
    }
}

/// col <- col[perm] for a u32 column, through `work`.
fn shuffle_u32(col: &mut [u32], perm: &[u32], work: &mut [u32]) {
    let n = col.len();
    assert!(perm.len() == n && work.len() >= n, "one source and one work word per slot");
    for (t, &src) in work.iter_mut().zip(perm) {
        *t = col[src as usize];
    }
    col.copy_from_slice(&work[..n]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Purpose, stream};

    fn particles(n: usize) -> Particles {
        // Square roots: every bit of both 32-bit halves varies from slot to slot.
        let col =
            |o: f64| (0..n).map(|k| ((k as f64 + o) * std::f64::consts::PI).sqrt()).collect::<Vec<f64>>();
        Particles {
            length: 1.0,
            x: col(0.0),
            y: col(0.25),
            vx: col(0.5),
            vy: col(0.75),
            id: (0..n as u32).map(|k| k ^ 0x5555).collect(),
            last_collision: col(0.125),
        }
    }

    /// The plain gather every column must equal.
    fn gathered(p: &Particles, perm: &[u32]) -> Particles {
        let g = |c: &[f64]| {
            if c.is_empty() { Vec::new() } else { perm.iter().map(|&s| c[s as usize]).collect::<Vec<f64>>() }
        };
        Particles {
            length: p.length,
            x: g(&p.x),
            y: g(&p.y),
            vx: g(&p.vx),
            vy: g(&p.vy),
            id: perm.iter().map(|&s| p.id[s as usize]).collect(),
            last_collision: g(&p.last_collision),
        }
    }

    /// A permutation that moves slots by up to `reach` (sorting jittered keys), with `far`
    /// slots swapped across the whole range, like particles crossing the periodic boundary.
    fn local_perm(n: usize, reach: f64, far: usize, seed: u64) -> Vec<u32> {
        let mut rng = stream(seed, Purpose::Analysis, 0, 0);
        let mut keyed: Vec<(f64, u32)> =
            (0..n).map(|k| (k as f64 + reach * rng.uniform(), k as u32)).collect();
        keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut perm: Vec<u32> = keyed.into_iter().map(|(_, k)| k).collect();
        for _ in 0..far {
            let (a, b) = (rng.below(n as u32 / 8) as usize, n - 1 - rng.below(n as u32 / 8) as usize);
            perm.swap(a, b);
        }
        perm
    }

    fn check(n: usize, reach: f64, far: usize, seed: u64) {
        let perm = local_perm(n, reach, far, seed);
        let mut p = particles(n);
        let want = gathered(&p, &perm);
        permute_local(&mut p, &perm, &mut vec![0; n]);
        assert!(p == want, "n = {n}, reach = {reach}, far = {far}");
    }

    #[test]
    fn local_permutations_equal_the_gather() {
        // Sizes around the block and ring lengths (partial last blocks, a ring longer than
        // the column), reaches from none to several rings, with and without far slots.
        for &n in &[1, 2, 1000, 4095, 4096, 4097, 9000, 70_000, 300_001] {
            for &reach in &[0.0, 3.0, 900.0, 5000.0, 100_000.0] {
                for &far in &[0, 7] {
                    if far == 0 || n >= 64 {
                        check(n, reach, far, n as u64 ^ far as u64);
                    }
                }
            }
        }
    }

    #[test]
    fn far_sources_are_read_ahead_not_sent_to_the_cycles() {
        // Seven pairs of slots swapped across a long column: the ring path runs, and the
        // seven sources far behind and seven far ahead are among the far ones read before the
        // rewrite (with at most about 1/64 of the others, which the sampled ring size may
        // leave outside).
        let n = 1 << 18;
        let perm = local_perm(n, 3.0, 7, 1);
        let plan = Plan::new(&perm).expect("a local permutation");
        let far: Vec<usize> = (0..n).filter(|&k| (k as i64 - perm[k] as i64).abs() > n as i64 / 2).collect();
        assert!((2..=14).contains(&far.len()), "{} swapped slots", far.len());
        assert!(far.iter().all(|&k| plan.far.contains(&(k as u32))), "a swapped slot is not far");
        assert!(plan.far.len() <= far.len() + n / 32, "{} far sources", plan.far.len());
        check(1 << 18, 3.0, 7, 1);
    }

    #[test]
    fn a_shuffle_moves_through_the_work_column_and_still_permutes() {
        // Most sources of a shuffle lie further than the largest ring (an eighth of the
        // column) reaches.
        let n = 1 << 18;
        let mut rng = stream(3, Purpose::Analysis, 0, 0);
        let mut perm: Vec<u32> = (0..n as u32).collect();
        for k in (1..n).rev() {
            perm.swap(k, rng.below(k as u32 + 1) as usize);
        }
        assert!(Plan::new(&perm).is_none(), "a shuffle is not local");
        let mut p = particles(n);
        let want = gathered(&p, &perm);
        permute_local(&mut p, &perm, &mut vec![0; n]);
        assert!(p == want);
    }

    #[test]
    fn tracer_columns_stay_empty() {
        let n = 3000;
        let perm = local_perm(n, 50.0, 3, 9);
        let mut p = particles(n);
        p.vx.clear();
        p.vy.clear();
        p.last_collision.clear();
        let want = gathered(&p, &perm);
        permute_local(&mut p, &perm, &mut vec![0; n]);
        assert!(p.vx.is_empty() && p.vy.is_empty() && p.last_collision.is_empty());
        assert!(p == want);
    }
}
