//! Where a time falls among a field's frames, and the weights that blend the frames there
//! (docs/model.md 1.8).
//!
//! Frames sit at times t_0 < t_1 < ... < t_{n-1}; the simulation's t = 0 is the first frame.
//! A periodic sequence of period P continues with t_n = t_0 + P (frame 0 again). Between two
//! frames the field is a linear blend, or a cubic Hermite blend whose slopes at the frames are
//! three-point differences of the neighbouring frames (one-sided at the ends of a sequence that
//! is not periodic). Either way the field at a time is sum_e w_e F_{k_e} over at most four
//! frames, and its time derivative is sum_e w'_e F_{k_e}.

use serde::{Deserialize, Serialize};

/// How the field is blended between two frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TimeInterpolation {
    /// Linear between neighbouring frames (exact for fields linear in time; C0 in time).
    #[default]
    Linear,
    /// Cubic Hermite with three-point slopes (C1 in time; third order in the frame interval).
    Hermite,
}

/// The most frames one blend reads.
pub(super) const MAX_TERMS: usize = 4;

/// A blend: frame indices, weights and time-derivative weights (per unit time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Blend {
    pub(super) frames: [u32; MAX_TERMS],
    pub(super) w: [f64; MAX_TERMS],
    pub(super) dw: [f64; MAX_TERMS],
    pub(super) len: usize,
}

impl Blend {
    fn add(&mut self, frame: usize, w: f64, dw: f64) {
        let frame = frame as u32;
        if let Some(e) = (0..self.len).find(|&e| self.frames[e] == frame) {
            self.w[e] += w;
            self.dw[e] += dw;
        } else {
            debug_assert!(self.len < MAX_TERMS, "a blend reads at most four frames");
            self.frames[self.len] = frame;
            self.w[self.len] = w;
            self.dw[self.len] = dw;
            self.len += 1;
        }
    }
    /// The one frame of a steady field.
    pub(super) fn steady() -> Blend {
        Blend { frames: [0; MAX_TERMS], w: [1.0, 0.0, 0.0, 0.0], dw: [0.0; MAX_TERMS], len: 1 }
    }
}

/// The frame times, in simulation time (the first frame at 0), and the period if any.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Frames {
    /// t_k - t_0.
    pub(super) times: Vec<f64>,
    /// P, when the sequence repeats.
    pub(super) period: Option<f64>,
    pub(super) interpolation: TimeInterpolation,
}

impl Frames {
    pub(super) fn count(&self) -> usize {
        self.times.len()
    }
    /// The time of frame k of the continued sequence (k may run past either end when periodic).
    fn time(&self, k: i64) -> f64 {
        let n = self.count() as i64;
        match self.period {
            Some(p) => {
                let (q, r) = (k.div_euclid(n), k.rem_euclid(n));
                self.times[r as usize] + q as f64 * p
            }
            None => self.times[k.clamp(0, n - 1) as usize],
        }
    }
    /// The storage index of frame k of the continued sequence.
    fn index(&self, k: i64) -> usize {
        let n = self.count() as i64;
        if self.period.is_some() { k.rem_euclid(n) as usize } else { k.clamp(0, n - 1) as usize }
    }
    /// The interval k (t_k <= t < t_{k+1}) that contains `t`: the last one for t past the end
    /// of a sequence that does not repeat (the plan refuses such runs), the first for t < 0.
    pub(super) fn interval(&self, t: f64) -> i64 {
        let n = self.count();
        match self.period {
            Some(p) => {
                let q = (t / p).floor();
                let r = t - q * p;
                let k = self.times.partition_point(|&s| s <= r).max(1) - 1;
                q as i64 * n as i64 + k as i64
            }
            None => (self.times.partition_point(|&s| s <= t).max(1) - 1).min(n.saturating_sub(2)) as i64,
        }
    }
    /// The first frame time strictly after `t` (`INFINITY` past the last frame of a sequence
    /// that does not repeat). A `t` within rounding of a frame time counts as past it, as at the
    /// sine flow's switches.
    pub(super) fn next_after(&self, t: f64) -> f64 {
        if self.count() < 2 && self.period.is_none() {
            return f64::INFINITY;
        }
        let k = self.interval(t);
        let mut next = self.time(k + 1);
        let gap = next - self.time(k);
        if next - t <= 1e-12 * gap {
            next = self.time(k + 2);
        }
        // Past the last frame of a sequence that does not repeat (time() clamps there).
        if self.period.is_none() && next - t <= 1e-12 * gap { f64::INFINITY } else { next }
    }
    /// The blend at time `t`, on the interval that contains `phase_time` (a time strictly
    /// inside the current step, so that a step that ends on a frame time still reads the
    /// frames of its own interval).
    pub(super) fn blend(&self, t: f64, phase_time: f64) -> Blend {
        if self.count() == 1 {
            return Blend::steady();
        }
        let k = self.interval(phase_time);
        let (t0, t1) = (self.time(k), self.time(k + 1));
        let d = t1 - t0;
        let s = (t - t0) / d;
        let mut b = Blend { frames: [0; MAX_TERMS], w: [0.0; MAX_TERMS], dw: [0.0; MAX_TERMS], len: 0 };
        match self.interpolation {
            TimeInterpolation::Linear => {
                b.add(self.index(k), 1.0 - s, -1.0 / d);
                b.add(self.index(k + 1), s, 1.0 / d);
            }
            TimeInterpolation::Hermite => {
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                // d/dt of each, per unit time.
                let (g00, g10) = ((6.0 * s2 - 6.0 * s) / d, 3.0 * s2 - 4.0 * s + 1.0);
                let (g01, g11) = ((-6.0 * s2 + 6.0 * s) / d, 3.0 * s2 - 2.0 * s);
                b.add(self.index(k), h00, g00);
                b.add(self.index(k + 1), h01, g01);
                // The slope terms: d h10 m_k and d h11 m_{k+1}; their time derivatives are
                // h10' m_k and h11' m_{k+1} (the d cancels).
                for (j, c) in self.slope(k) {
                    b.add(j, d * h10 * c, g10 * c);
                }
                for (j, c) in self.slope(k + 1) {
                    b.add(j, d * h11 * c, g11 * c);
                }
            }
        }
        b
    }
    /// The slope at frame k as a combination of frames: the three-point difference, centred
    /// inside the sequence and one-sided at the ends of one that does not repeat; with two
    /// frames, the secant.
    fn slope(&self, k: i64) -> Vec<(usize, f64)> {
        let n = self.count() as i64;
        if n == 2 && self.period.is_none() {
            let d = self.times[1] - self.times[0];
            return vec![(0, -1.0 / d), (1, 1.0 / d)];
        }
        let (left, right) = if self.period.is_some() {
            (k - 1, k + 1)
        } else {
            let kk = k.clamp(0, n - 1);
            if kk == 0 {
                (-1, 1) // marks the one-sided start
            } else if kk == n - 1 {
                (n - 2, n) // marks the one-sided end
            } else {
                (kk - 1, kk + 1)
            }
        };
        if self.period.is_none() && left < 0 {
            // f'(t_0) from t_0, t_1, t_2.
            let (b, c) = (self.times[1] - self.times[0], self.times[2] - self.times[1]);
            return vec![
                (0, -(2.0 * b + c) / (b * (b + c))),
                (1, (b + c) / (b * c)),
                (2, -b / (c * (b + c))),
            ];
        }
        if self.period.is_none() && right >= n {
            // f'(t_{n-1}) from t_{n-3}, t_{n-2}, t_{n-1}.
            let m = (n - 1) as usize;
            let (a, a2) = (self.times[m] - self.times[m - 1], self.times[m - 1] - self.times[m - 2]);
            return vec![
                (m - 2, a / (a2 * (a + a2))),
                (m - 1, -(a + a2) / (a * a2)),
                (m, (2.0 * a + a2) / (a * (a + a2))),
            ];
        }
        let (tl, tk, tr) = (self.time(left), self.time(left + 1), self.time(right));
        let (a, b) = (tk - tl, tr - tk);
        vec![
            (self.index(left), -b / (a * (a + b))),
            (self.index(left + 1), (b - a) / (a * b)),
            (self.index(right), a / (b * (a + b))),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(times: &[f64], period: Option<f64>, interpolation: TimeInterpolation) -> Frames {
        Frames { times: times.to_vec(), period, interpolation }
    }
    fn apply(b: &Blend, f: impl Fn(usize) -> f64) -> (f64, f64) {
        (0..b.len).fold((0.0, 0.0), |(v, d), e| {
            let x = f(b.frames[e] as usize);
            (v + b.w[e] * x, d + b.dw[e] * x)
        })
    }

    /// Linear blending reproduces a field linear in time exactly (to rounding) with its slope;
    /// the Hermite blend reproduces quadratics in time exactly, at uneven frame times and at
    /// both ends of the sequence (its three-point slopes are exact for quadratics).
    #[test]
    fn blends_are_exact_for_their_polynomials() {
        let times = [0.0, 0.3, 0.5, 1.1, 1.4, 2.0];
        let lin = frames(&times, None, TimeInterpolation::Linear);
        let her = frames(&times, None, TimeInterpolation::Hermite);
        let p1 = |t: f64| 0.7 - 2.0 * t;
        let p2 = |t: f64| 0.7 - 2.0 * t + 1.5 * t * t;
        for k in 0..200 {
            let t = 2.0 * k as f64 / 199.0;
            let mid = t.clamp(1e-9, 2.0 - 1e-9);
            let (v, d) = apply(&lin.blend(t, mid), |j| p1(times[j]));
            assert!((v - p1(t)).abs() < 1e-14 && (d + 2.0).abs() < 1e-12, "linear at t = {t}");
            let (v, d) = apply(&her.blend(t, mid), |j| p2(times[j]));
            assert!((v - p2(t)).abs() < 1e-13, "hermite value at t = {t}: {v} against {}", p2(t));
            assert!((d - (-2.0 + 3.0 * t)).abs() < 1e-12, "hermite slope at t = {t}");
        }
    }

    /// A periodic sequence wraps: the interval after the last frame blends it with frame 0,
    /// and frame times repeat every period.
    #[test]
    fn periodic_sequences_wrap() {
        let f = frames(&[0.0, 1.0, 2.5], Some(4.0), TimeInterpolation::Linear);
        let b = f.blend(3.25, 3.25);
        assert_eq!(&b.frames[..2], &[2, 0]);
        assert!((b.w[0] - 0.5).abs() < 1e-15 && (b.w[1] - 0.5).abs() < 1e-15);
        assert_eq!(f.next_after(3.0), 4.0);
        assert_eq!(f.next_after(4.0), 5.0);
        assert_eq!(f.next_after(-0.5), 0.0);
        let g = frames(&[0.0, 1.0, 2.5], None, TimeInterpolation::Linear);
        assert_eq!(g.next_after(1.0), 2.5);
        assert_eq!(g.next_after(2.5), f64::INFINITY);
        assert_eq!(frames(&[0.0], None, TimeInterpolation::Linear).next_after(0.0), f64::INFINITY);
    }
}
