//! The time-periodic cellular flow of Solomon & Gollub (docs/model.md 1.6).
//!
//! Stream function Psi = (U/k) sin(k (x + b cos(omega t))) sin(k y), k = n pi / L, so that U is
//! the largest fluid speed and b is the lateral oscillation of the cells (a length). The paper
//! writes U sin((n pi x + B cos(omega t))/L) sin(n pi y/L): that is this flow with
//! U_paper = U/k and B = n pi b. u_x = dPsi/dy, u_y = -dPsi/dx, so div u = 0 identically.
//! The field is L-periodic only for even n (for odd n it is anti-periodic), which the scene
//! validation enforces.

use super::{Field, Flow};
use crate::fastmath::{cos_2pi, sin_2pi};

/// The cellular flow.
#[derive(Clone, Copy, Debug)]
pub struct Cellular {
    /// Largest fluid speed U.
    pub speed: f64,
    /// Number of cells n along each side (even).
    pub cells: u32,
    /// Oscillation amplitude b (length).
    pub oscillation: f64,
    /// Angular frequency omega of the oscillation.
    pub omega: f64,
    /// Box side L.
    pub length: f64,
}

/// The cellular flow frozen at one time.
#[derive(Clone, Copy, Debug)]
pub struct CellularField {
    speed: f64,
    /// (n/2)/L: the field is a function of (n/2) x / L in units of full turns.
    turns: f64,
    shift: f64,
    /// d shift / dt = -b omega sin(omega t): the cells' lateral speed.
    shift_rate: f64,
    k: f64,
}

impl CellularField {
    /// sin and cos of k (x + shift) and of k y.
    #[inline(always)]
    fn phases(&self, x: f64, y: f64) -> [f64; 4] {
        let sx = (x + self.shift) * self.turns;
        let sy = y * self.turns;
        [sin_2pi(sx), cos_2pi(sx), sin_2pi(sy), cos_2pi(sy)]
    }
    /// Du/Dt from the phases (docs/model.md 1.7): with a = k (x + s), b = k y and s' the
    /// cells' speed, Du/Dt = (U^2 k sin a cos a + U k s' cos a cos b,
    /// U^2 k sin b cos b + U k s' sin a sin b).
    #[inline(always)]
    fn acceleration_of(&self, [sa, ca, sb, cb]: [f64; 4]) -> [f64; 2] {
        let uk = self.speed * self.k;
        let (uuk, uks) = (self.speed * uk, uk * self.shift_rate);
        [uuk * sa * ca + uks * ca * cb, uuk * sb * cb + uks * sa * sb]
    }
}

impl Field for CellularField {
    #[inline(always)]
    fn velocity(&self, x: f64, y: f64) -> [f64; 2] {
        let sx = (x + self.shift) * self.turns;
        let sy = y * self.turns;
        let (sa, ca) = (sin_2pi(sx), cos_2pi(sx));
        let (sb, cb) = (sin_2pi(sy), cos_2pi(sy));
        [self.speed * sa * cb, -self.speed * ca * sb]
    }
    #[inline(always)]
    fn gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let sx = (x + self.shift) * self.turns;
        let sy = y * self.turns;
        let (sa, ca) = (sin_2pi(sx), cos_2pi(sx));
        let (sb, cb) = (sin_2pi(sy), cos_2pi(sy));
        let uk = self.speed * self.k;
        [[uk * ca * cb, -uk * sa * sb], [uk * sa * sb, -uk * ca * cb]]
    }
    #[inline(always)]
    fn acceleration(&self, x: f64, y: f64) -> [f64; 2] {
        self.acceleration_of(self.phases(x, y))
    }
    /// d(Du/Dt)/dx of [`CellularField::acceleration_of`]: U^2 k^2 (cos 2a, 0; 0, cos 2b) plus
    /// U k^2 s' (-sin a cos b, -cos a sin b; cos a sin b, sin a cos b).
    #[inline(always)]
    fn acceleration_gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let [sa, ca, sb, cb] = self.phases(x, y);
        let uk2 = self.speed * self.k * self.k;
        let (uuk2, uks) = (self.speed * uk2, uk2 * self.shift_rate);
        [
            [uuk2 * (ca * ca - sa * sa) - uks * sa * cb, -uks * ca * sb],
            [uks * ca * sb, uuk2 * (cb * cb - sb * sb) + uks * sa * cb],
        ]
    }
    /// One set of sines for both.
    #[inline(always)]
    fn velocity_and_acceleration(&self, x: f64, y: f64) -> ([f64; 2], [f64; 2]) {
        let ph = self.phases(x, y);
        let [sa, ca, sb, cb] = ph;
        ([self.speed * sa * cb, -self.speed * ca * sb], self.acceleration_of(ph))
    }
}

impl Flow for Cellular {
    type Field = CellularField;
    fn field(&self, t: f64, _phase_time: f64) -> CellularField {
        let k = self.cells as f64 * std::f64::consts::PI / self.length;
        CellularField {
            speed: self.speed,
            turns: 0.5 * self.cells as f64 / self.length,
            shift: self.oscillation * (self.omega * t).cos(),
            shift_rate: -self.oscillation * self.omega * (self.omega * t).sin(),
            k,
        }
    }
    fn next_switch(&self, _t: f64) -> f64 {
        f64::INFINITY
    }
    fn max_speed(&self) -> f64 {
        self.speed.abs()
    }
}
