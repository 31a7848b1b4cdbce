//! Binary inelastic collisions (docs/model.md 3.1, 3.2) and the collision models built on them:
//! the paper's fixed-rate neighbourhood scheme ([`fixed_rate`], docs/model.md 3.4) and Bird's
//! No-Time-Counter scheme for hard disks or Maxwell molecules ([`ntc`], 3.5 and 3.6).

pub mod fixed_rate;
pub mod mixture;
pub mod ntc;

use crate::fastmath::{cos_2pi, sin_2pi};
use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// How the collision normal is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Normal {
    /// The hard-disk law: the impact parameter is uniform, sin(theta) ~ U(-1, 1) with theta
    /// the angle between n and g (docs/model.md 3.2; Decisions 4). Default. In scenes
    /// `normal = "hard-disk"` (the name of the law) or `"uniform-impact"`, which does not
    /// read like the collision model of that name.
    #[default]
    #[serde(rename = "hard-disk", alias = "uniform-impact")]
    UniformImpact,
    /// n uniform on the unit circle, independent of g (the standard inelastic Maxwell model).
    Isotropic,
}

/// Draws the collision normal for relative velocity `g`.
#[inline]
pub fn sample_normal(rng: &mut Stream, g: [f64; 2], law: Normal) -> [f64; 2] {
    let norm = if law == Normal::UniformImpact { g[0].hypot(g[1]) } else { 0.0 };
    sample_normal_with_norm(rng, g, norm, law)
}

/// [`sample_normal`] for a caller that already knows `norm` = |g| (only the hard-disk law
/// reads it).
#[inline]
pub fn sample_normal_with_norm(rng: &mut Stream, g: [f64; 2], norm: f64, law: Normal) -> [f64; 2] {
    match law {
        Normal::UniformImpact => {
            if norm == 0.0 {
                return [1.0, 0.0]; // g = 0: the collision changes nothing whatever n is
            }
            let (gx, gy) = (g[0] / norm, g[1] / norm);
            let s = rng.symmetric();
            let c = (1.0 - s * s).sqrt();
            // n = cos(theta) g^ + sin(theta) g^perp, g^perp = (-gy, gx).
            [c * gx - s * gy, c * gy + s * gx]
        }
        Normal::Isotropic => {
            let phi = rng.uniform();
            [cos_2pi(phi), sin_2pi(phi)]
        }
    }
}

/// A hint to bring the cache line holding `ptr` closer; never faults, whatever the address.
#[inline(always)]
pub(crate) fn prefetch<T>(ptr: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetching is only a hint: it never faults and changes no state.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(ptr.cast::<i8>())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = ptr;
}

/// Applies the collision rule v_i' = v_i - (1+r)/2 (g.n) n, v_j' = v_j + (1+r)/2 (g.n) n with
/// g = v_i - v_j (docs/model.md 3.1). Returns the kinetic energy lost, (1 - r^2)/4 (g.n)^2 (m = 1).
#[inline(always)]
pub fn collide(vi: &mut [f64; 2], vj: &mut [f64; 2], n: [f64; 2], r: f64) -> f64 {
    let gn = (vi[0] - vj[0]) * n[0] + (vi[1] - vj[1]) * n[1];
    let k = 0.5 * (1.0 + r) * gn;
    vi[0] -= k * n[0];
    vi[1] -= k * n[1];
    vj[0] += k * n[0];
    vj[1] += k * n[1];
    0.25 * (1.0 - r * r) * gn * gn
}

/// Restitution law, with the optional TC guard against inelastic collapse (docs/model.md 8.3:
/// a collision is elastic if either partner collided less than `tc` ago).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Restitution {
    /// Coefficient of normal restitution r in [0, 1].
    pub r: f64,
    /// TC-model time; `None` switches the guard off.
    pub tc: Option<f64>,
}

impl Restitution {
    /// The restitution of a collision at time `t` between partners whose last collisions were
    /// at `last_i` and `last_j`, which both become `t`: `r`, or 1 (elastic) when the TC guard is
    /// on and either partner collided less than `tc` ago. The second value says whether the
    /// guard made it elastic. Both collision models call this, so the guard is written once.
    #[inline(always)]
    pub fn tc_guarded(&self, t: f64, last_i: &mut f64, last_j: &mut f64) -> (f64, bool) {
        self.tc_guarded_pair(self.r, t, last_i, last_j)
    }
    /// [`Restitution::tc_guarded`] for a pair whose restitution is `r` (a mixture's r_ab).
    #[inline(always)]
    pub fn tc_guarded_pair(&self, r: f64, t: f64, last_i: &mut f64, last_j: &mut f64) -> (f64, bool) {
        let elastic = self.tc.is_some_and(|tc| t - *last_i < tc || t - *last_j < tc);
        *last_i = t;
        *last_j = t;
        if elastic { (1.0, true) } else { (r, false) }
    }
}

/// Counters of one or more collision steps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CollisionStats {
    /// Collisions performed (each involves two particles).
    pub collisions: u64,
    /// Fixed-rate scheme: particles that tried to initiate a collision.
    pub initiations: u64,
    /// Initiators with no admissible neighbour within R.
    pub lonely: u64,
    /// Initiators whose neighbours all share their velocity (sum |g| = 0): skipped, not 0/0.
    pub still: u64,
    /// Collisions made elastic by the TC guard.
    pub tc_elastic: u64,
    /// Candidate partners examined: NTC pairs drawn; fixed-rate, the stencil entries scanned
    /// plus the rejection draws (the collision step's work, whatever the density).
    pub candidates: u64,
    /// Kinetic energy removed by collisions, sum of (1 - r^2)/4 (g.n)^2.
    pub dissipated: f64,
    /// Largest number of particles in one neighbourhood stencil (fixed-rate) or cell (NTC).
    pub max_crowd: u64,
    /// Largest relative speed |g| of the pairs that collided in the step.
    pub max_g: f64,
}

impl CollisionStats {
    /// Adds `o` into `self` (sums for counters, maxima for the extremes).
    pub fn merge(&mut self, o: &CollisionStats) {
        self.collisions += o.collisions;
        self.initiations += o.initiations;
        self.lonely += o.lonely;
        self.still += o.still;
        self.tc_elastic += o.tc_elastic;
        self.candidates += o.candidates;
        self.dissipated += o.dissipated;
        self.max_crowd = self.max_crowd.max(o.max_crowd);
        self.max_g = self.max_g.max(o.max_g);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Purpose, stream};
    use proptest::prelude::*;

    proptest! {
        // docs/model.md T3.1 as a property: momentum exact to rounding, energy change equal to
        // -(1-r^2)/4 (g.n)^2, normal relative velocity reversed and scaled by r, tangential
        // part unchanged. Velocities are O(10), so 1e-12 absolute is ~100 ulp of the terms.
        #[test]
        fn collision_rule(ax in -10.0..10.0f64, ay in -10.0..10.0f64, bx in -10.0..10.0f64,
                          by in -10.0..10.0f64, phi in 0.0..1.0f64, r in 0.0..=1.0f64) {
            let n = [cos_2pi(phi), sin_2pi(phi)];
            let (mut vi, mut vj) = ([ax, ay], [bx, by]);
            let g = [ax - bx, ay - by];
            let gn = g[0] * n[0] + g[1] * n[1];
            let gt = -g[0] * n[1] + g[1] * n[0];
            let ke0 = 0.5 * (ax * ax + ay * ay + bx * bx + by * by);
            let lost = collide(&mut vi, &mut vj, n, r);
            let ke1 = 0.5 * (vi[0] * vi[0] + vi[1] * vi[1] + vj[0] * vj[0] + vj[1] * vj[1]);
            prop_assert!((vi[0] + vj[0] - (ax + bx)).abs() < 1e-12);
            prop_assert!((vi[1] + vj[1] - (ay + by)).abs() < 1e-12);
            prop_assert!((ke0 - ke1 - lost).abs() < 1e-11);
            prop_assert!((lost - 0.25 * (1.0 - r * r) * gn * gn).abs() < 1e-12);
            let g1 = [vi[0] - vj[0], vi[1] - vj[1]];
            prop_assert!((g1[0] * n[0] + g1[1] * n[1] + r * gn).abs() < 1e-12);
            prop_assert!((-g1[0] * n[1] + g1[1] * n[0] - gt).abs() < 1e-12);
        }
    }

    #[test]
    fn hard_disk_normal_moments() {
        // docs/model.md T3.2: 1e6 samples, <cos^2 theta> = 2/3 and <cos theta> = pi/4, each
        // within 0.002. The sd of cos^2 is sqrt(<c^4> - <c^2>^2) = sqrt(8/15 - 4/9) = 0.30,
        // of cos is sqrt(2/3 - pi^2/16) = 0.22, so 0.002 is more than 6 standard errors.
        let mut rng = stream(3, Purpose::Analysis, 0, 0);
        let (mut c1, mut c2) = (0.0, 0.0);
        let n = 1_000_000;
        for k in 0..n {
            let phi = k as f64 / n as f64;
            let g = [3.0 * cos_2pi(phi), 3.0 * sin_2pi(phi)];
            let nn = sample_normal(&mut rng, g, Normal::UniformImpact);
            let c = (nn[0] * g[0] + nn[1] * g[1]) / 3.0;
            assert!((nn[0].hypot(nn[1]) - 1.0).abs() < 1e-15);
            c1 += c;
            c2 += c * c;
        }
        assert!((c2 / n as f64 - 2.0 / 3.0).abs() < 0.002);
        assert!((c1 / n as f64 - std::f64::consts::FRAC_PI_4).abs() < 0.002);
        // The isotropic law has <cos^2> = 1/2: the same test must reject it.
        let mut iso = 0.0;
        for _ in 0..100_000 {
            let nn = sample_normal(&mut rng, [1.0, 0.0], Normal::Isotropic);
            iso += nn[0] * nn[0];
        }
        assert!((iso / 1e5 - 2.0 / 3.0).abs() > 0.1);
    }
}
