//! Counter-based random streams.
//!
//! Every random number the engine draws comes from a stream named by
//! `(seed, purpose, step, index)`, where `index` is a particle chunk, a cell or a tile. Streams
//! never depend on which thread runs the work, which is what makes results bit-identical for
//! any thread count. A stream is a xoshiro256++ generator whose 64-bit seed is a SplitMix64-style
//! hash of the four counters.

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// What a stream is used for; part of the stream's name so that purposes never share numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Initial positions and velocities.
    Init = 1,
    /// Fixed-rate (paper) collisions, one stream per tile.
    FixedRate = 2,
    /// NTC / Maxwell collisions, one stream per cell.
    Ntc = 3,
    /// Lyapunov exponent seeds.
    Lyapunov = 4,
    /// Test and analysis helpers (random configurations).
    Analysis = 5,
}

#[inline]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The random stream named by `(seed, purpose, step, index)`.
#[inline]
pub fn stream(seed: u64, purpose: Purpose, step: u64, index: u64) -> Stream {
    let mut h = mix(seed ^ 0x9e37_79b9_7f4a_7c15);
    h = mix(h ^ (purpose as u64).wrapping_mul(0xd1b5_4a32_d192_ed03));
    h = mix(h ^ step.wrapping_mul(0x8cb9_2ba7_2f3d_8dd7));
    h = mix(h ^ index.wrapping_mul(0xa24b_aed4_963e_e407));
    Stream(Xoshiro256PlusPlus::seed_from_u64(h))
}

/// A seeded generator with the few draws the engine needs, written out so that the bit
/// pattern of every draw is fixed by this crate and not by a dependency's defaults.
#[derive(Clone, Debug)]
pub struct Stream(Xoshiro256PlusPlus);

impl Stream {
    /// Raw 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform on [0, 1) with 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform on (0, 1]: safe to take the logarithm of.
    #[inline]
    pub fn uniform_open0(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform on [-1, 1).
    #[inline]
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }
    /// Uniform integer in `0..n` (`n > 0`), by Lemire's multiply-shift with rejection.
    #[inline]
    pub fn below(&mut self, n: u32) -> u32 {
        debug_assert!(n > 0);
        let n64 = n as u64;
        loop {
            let m = (self.next_u64() >> 32) * n64;
            let low = m as u32;
            if low >= n || low >= (n.wrapping_neg() % n) {
                return (m >> 32) as u32;
            }
        }
    }
    /// A uniform ordered pair (i, j) of distinct integers in `0..n` (`n >= 2`) from one 64-bit
    /// word: i by Lemire's multiply-shift on its high half, j among the other n - 1 values on
    /// its low half. A word is redrawn whole when either half falls in its rejection zone; the
    /// accepted set is a product of the two halves' sets, so i and j stay independent and
    /// uniform.
    #[inline]
    pub fn pair_below(&mut self, n: u32) -> (u32, u32) {
        debug_assert!(n >= 2);
        let (a, b) = (n as u64, (n - 1) as u64);
        loop {
            let w = self.next_u64();
            let (mi, mj) = ((w >> 32) * a, (w & 0xffff_ffff) * b);
            let (li, lj) = (mi as u32, mj as u32);
            // The thresholds 2^32 mod n are only computed when a low part is small enough to
            // possibly be rejected (as in `below`).
            if (li >= n || li >= n.wrapping_neg() % n)
                && (lj >= n - 1 || lj >= (n - 1).wrapping_neg() % (n - 1))
            {
                let i = (mi >> 32) as u32;
                let j = (mj >> 32) as u32;
                return (i, j + (j >= i) as u32);
            }
        }
    }
    /// Standard normal deviate (rand_distr's ziggurat; its exact bit pattern is pinned by the
    /// lock file).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        use rand::RngExt;
        self.0.sample(rand_distr::StandardNormal)
    }
    /// Number of failures before the first success of a Bernoulli(p) sequence, `0 < p <= 1`.
    /// Used to jump straight from one collision initiator to the next.
    #[inline]
    pub fn geometric(&mut self, ln_1mp: f64) -> u64 {
        if ln_1mp == f64::NEG_INFINITY {
            return 0;
        }
        let k = (self.uniform_open0().ln() / ln_1mp).floor();
        if k >= u64::MAX as f64 { u64::MAX } else { k as u64 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pearson's statistic of `counts` against equal expected counts.
    fn chi2(counts: &[u64]) -> f64 {
        let total: u64 = counts.iter().sum();
        let e = total as f64 / counts.len() as f64;
        counts.iter().map(|&c| (c as f64 - e).powi(2) / e).sum()
    }

    #[test]
    fn pair_below_is_uniform_over_ordered_distinct_pairs() {
        // n = 7: 42 ordered pairs, 41 degrees of freedom. The upper 1e-6 quantile of chi^2(41)
        // is 99.6 (Wilson-Hilferty), so a correct generator fails this once in a million seeds.
        let n = 7u32;
        let mut rng = stream(11, Purpose::Analysis, 0, 0);
        let mut counts = vec![0u64; (n * n) as usize];
        for _ in 0..420_000 {
            let (i, j) = rng.pair_below(n);
            assert!(i < n && j < n && i != j, "pair ({i}, {j}) out of range or equal");
            counts[(i * n + j) as usize] += 1;
        }
        let pairs: Vec<u64> = (0..n * n).filter(|k| k / n != k % n).map(|k| counts[k as usize]).collect();
        assert_eq!(pairs.len(), 42);
        let x = chi2(&pairs);
        assert!(x < 99.6, "chi^2 = {x} over 41 degrees of freedom");
        // The same test must reject a biased law: j drawn over all n values and moved off the
        // diagonal by j = i + 1 gives (i, i + 1) double weight; chi^2 is then ~ 30 000.
        let mut bad = vec![0u64; (n * n) as usize];
        for _ in 0..420_000 {
            let i = rng.below(n);
            let j = rng.below(n);
            let j = if j == i { (i + 1) % n } else { j };
            bad[(i * n + j) as usize] += 1;
        }
        let bad: Vec<u64> = (0..n * n).filter(|k| k / n != k % n).map(|k| bad[k as usize]).collect();
        assert!(chi2(&bad) > 99.6);
    }

    #[test]
    fn pair_below_of_two_gives_both_orders() {
        let mut rng = stream(12, Purpose::Analysis, 0, 0);
        let mut first = 0u64;
        for _ in 0..10_000 {
            let (i, j) = rng.pair_below(2);
            assert_eq!(i + j, 1);
            first += i as u64;
        }
        // Binomial(10^4, 1/2): sd 50, so 6 sd is 300.
        assert!((first as i64 - 5_000).abs() < 300, "{first}");
    }
}
