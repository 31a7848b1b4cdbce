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
