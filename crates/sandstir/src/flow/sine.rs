//! The alternating sine flow of López & Puglisi (docs/model.md Decisions 1, sections 1.3 and 2).
//!
//! For `t mod T < T/2`: u = (U sin(2 pi y / L), 0); otherwise u = (0, -U sin(2 pi x / L)).
//! The amplitude is U = 2 pi alpha L / T as the paper writes it ([`Amplitude::Paper`]) or
//! U = 2 alpha L / T, a shear of alpha L per half period, the convention the paper's Lyapunov
//! fit describes ([`Amplitude::Displacement`]).

use super::{Field, Flow};
use crate::fastmath::{cos_2pi, sin_2pi};
use serde::{Deserialize, Serialize};

/// Which formula turns alpha into a velocity amplitude (docs/model.md Decisions 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Amplitude {
    /// U = 2 pi alpha L / T, the paper's written formula (default).
    #[default]
    Paper,
    /// U = 2 alpha L / T: the fluid is sheared by alpha L in each half period.
    Displacement,
}

impl Amplitude {
    /// Velocity amplitude U for shear strength `alpha`, period `period` and box side `length`.
    pub fn speed(self, alpha: f64, period: f64, length: f64) -> f64 {
        match self {
            Amplitude::Paper => std::f64::consts::TAU * alpha * length / period,
            Amplitude::Displacement => 2.0 * alpha * length / period,
        }
    }
}

/// The alternating sine flow.
#[derive(Clone, Copy, Debug)]
pub struct Sine {
    /// Velocity amplitude U.
    pub speed: f64,
    /// Period T of the alternation.
    pub period: f64,
    /// Box side L.
    pub length: f64,
}

impl Sine {
    /// Sine flow with amplitude convention `amp`.
    pub fn new(alpha: f64, period: f64, length: f64, amp: Amplitude) -> Self {
        Sine { speed: amp.speed(alpha, period, length), period, length }
    }
    /// Shear displacement per half period in units of L, A = U T / (2 L) (docs/model.md 2).
    pub fn shear(&self) -> f64 {
        self.speed * self.period / (2.0 * self.length)
    }
}

/// One half period of the sine flow: a steady shear along x (first half) or along y.
#[derive(Clone, Copy, Debug)]
pub struct SineField {
    speed: f64,
    inv_length: f64,
    along_x: bool,
}

impl SineField {
    /// Whether this is the first half period (u along x).
    pub fn along_x(&self) -> bool {
        self.along_x
    }
}

impl Field for SineField {
    #[inline(always)]
    fn velocity(&self, x: f64, y: f64) -> [f64; 2] {
        // One sine per call: the argument and the output slot are selects, not branches.
        let arg = if self.along_x { y } else { x };
        let s = self.speed * sin_2pi(arg * self.inv_length);
        if self.along_x { [s, 0.0] } else { [0.0, -s] }
    }
    #[inline(always)]
    fn gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let k = std::f64::consts::TAU * self.inv_length;
        if self.along_x {
            [[0.0, self.speed * k * cos_2pi(y * self.inv_length)], [0.0, 0.0]]
        } else {
            [[0.0, 0.0], [-self.speed * k * cos_2pi(x * self.inv_length), 0.0]]
        }
    }
    /// Inside a half period the fluid is steady and each parcel keeps its velocity (u_x(y)
    /// moves x only): Du/Dt = 0. The switch's jump is an impulse, handled by [`Flow::jump`].
    #[inline(always)]
    fn acceleration(&self, _x: f64, _y: f64) -> [f64; 2] {
        [0.0, 0.0]
    }
    #[inline(always)]
    fn acceleration_gradient(&self, _x: f64, _y: f64) -> [[f64; 2]; 2] {
        [[0.0; 2]; 2]
    }
    /// Each half period is a steady shear: u_x(y) moves x only, u_y(x) moves y only.
    fn tracer_velocity_constant(&self, later: &Self) -> bool {
        self.along_x == later.along_x && self.speed == later.speed && self.inv_length == later.inv_length
    }
}

impl Flow for Sine {
    type Field = SineField;
    fn field(&self, _t: f64, phase_time: f64) -> SineField {
        let frac = (phase_time / self.period).rem_euclid(1.0);
        SineField { speed: self.speed, inv_length: 1.0 / self.length, along_x: frac < 0.5 }
    }
    fn next_switch(&self, t: f64) -> f64 {
        let half = 0.5 * self.period;
        let k = (t / half).floor() + 1.0;
        let s = k * half;
        // A t that sits on a switch up to rounding has that switch behind it.
        if s - t <= 1e-12 * half { s + half } else { s }
    }
    fn max_speed(&self) -> f64 {
        self.speed.abs()
    }
    /// The phases on either side of the switch at `s`, a quarter period away.
    fn jump(&self, s: f64) -> Option<(SineField, SineField)> {
        let quarter = 0.25 * self.period;
        Some((self.field(s, s - quarter), self.field(s, s + quarter)))
    }
}
