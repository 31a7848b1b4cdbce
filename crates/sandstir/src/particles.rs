//! Particle state as a structure of arrays.
//!
//! Positions always; velocities only for particles with inertia (tracers, tau = 0, have the
//! fluid's velocity and store none); the time of each particle's last collision only when the
//! TC model needs it. Collision scenes reorder the particles by cell every step, so `id`
//! records which particle each slot holds.

use crate::error::{Error, Result};

/// N particles in the periodic box [0, L)^2.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    /// Box side L.
    pub length: f64,
    /// x coordinates, in [0, L).
    pub x: Vec<f64>,
    /// y coordinates, in [0, L).
    pub y: Vec<f64>,
    /// x velocities (empty for tracers).
    pub vx: Vec<f64>,
    /// y velocities (empty for tracers).
    pub vy: Vec<f64>,
    /// Identity of the particle in each slot (slots are permuted by the cell sort).
    pub id: Vec<u32>,
    /// Time of the last collision, for the TC model (empty unless it is on).
    pub last_collision: Vec<f64>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// Whether the particles carry a velocity of their own.
    pub fn has_velocity(&self) -> bool {
        !self.vx.is_empty() || self.x.is_empty()
    }

    /// Total momentum (sum of velocities, m = 1), summed in slot order.
    pub fn momentum(&self) -> [f64; 2] {
        [self.vx.iter().sum(), self.vy.iter().sum()]
    }

    /// E = <|v|^2> (the paper's E; equals 2T when the mean velocity is zero).
    pub fn mean_square_speed(&self) -> f64 {
        if self.vx.is_empty() {
            return 0.0;
        }
        let s: f64 = self.vx.iter().zip(&self.vy).map(|(a, b)| a * a + b * b).sum();
        s / self.vx.len() as f64
    }

    /// Granular temperature `T = <|v - <v>|^2>/2` (docs/model.md, units).
    pub fn temperature(&self) -> f64 {
        let n = self.vx.len();
        if n == 0 {
            return 0.0;
        }
        let [px, py] = self.momentum();
        let (mx, my) = (px / n as f64, py / n as f64);
        let s: f64 = self.vx.iter().zip(&self.vy).map(|(a, b)| (a - mx).powi(2) + (b - my).powi(2)).sum();
        0.5 * s / n as f64
    }

    /// Checks lengths, finiteness and that positions lie in [0, L).
    pub fn validate(&self) -> Result<()> {
        let n = self.x.len();
        if self.y.len() != n || self.id.len() != n {
            return Err(Error::State(format!(
                "x, y and id must have one entry per particle (got {}, {}, {})",
                n,
                self.y.len(),
                self.id.len()
            )));
        }
        if !(self.vx.is_empty() && self.vy.is_empty()) && (self.vx.len() != n || self.vy.len() != n) {
            return Err(Error::State(format!(
                "velocities must have {n} entries (got {} and {})",
                self.vx.len(),
                self.vy.len()
            )));
        }
        let l = self.length;
        for (name, col) in [("x", &self.x), ("y", &self.y)] {
            if let Some((i, v)) = col.iter().enumerate().find(|(_, v)| !(**v >= 0.0 && **v < l)) {
                return Err(Error::State(format!("position {name}[{i}] = {v} is outside the box [0, {l})")));
            }
        }
        for (name, col) in [("vx", &self.vx), ("vy", &self.vy)] {
            if let Some((i, v)) = col.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(Error::State(format!("velocity {name}[{i}] = {v} is not finite")));
            }
        }
        Ok(())
    }

    /// Engine memory held by the state, in bytes.
    pub fn bytes(&self) -> usize {
        8 * (self.x.capacity()
            + self.y.capacity()
            + self.vx.capacity()
            + self.vy.capacity()
            + self.last_collision.capacity())
            + 4 * self.id.capacity()
    }
}

/// Wraps a coordinate into [0, L). `inv` is 1/L. Written with the add-and-subtract rounding
/// trick instead of `floor` so that flight loops vectorise on baseline x86-64.
#[inline(always)]
pub fn wrap(x: f64, length: f64, inv: f64) -> f64 {
    const ROUNDER: f64 = 6_755_399_441_055_744.0;
    let q = (x * inv + ROUNDER) - ROUNDER;
    let mut r = x - q * length; // in about [-L/2, L/2]
    r = if r < 0.0 { r + length } else { r };
    if r >= length { r - length } else { r }
}

/// Minimum-image separation of two coordinates.
#[inline(always)]
pub fn min_image(d: f64, length: f64, inv: f64) -> f64 {
    const ROUNDER: f64 = 6_755_399_441_055_744.0;
    d - ((d * inv + ROUNDER) - ROUNDER) * length
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_lands_in_box() {
        for &l in &[1.0, 0.3, 7.0] {
            for &x in &[-1e-17, -0.0, 0.0, 1e-300, l, l * (1.0 - 1e-16), -l, 123.456 * l, -99.5 * l] {
                let w = wrap(x, l, 1.0 / l);
                assert!((0.0..l).contains(&w), "wrap({x}, {l}) = {w}");
            }
        }
        assert!((wrap(2.25, 1.0, 1.0) - 0.25).abs() < 1e-15);
        assert!((wrap(-0.75, 1.0, 1.0) - 0.25).abs() < 1e-15);
    }
}
