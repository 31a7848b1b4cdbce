//! A spatially uniform, steady flow (for closed-form tests, docs/model.md 1.1 and 6.2).

use super::{Field, Flow};

/// Spatially uniform, steady flow u = (ux, uy).
#[derive(Clone, Copy, Debug, Default)]
pub struct Uniform {
    /// The fluid velocity.
    pub velocity: [f64; 2],
}

impl Field for Uniform {
    #[inline(always)]
    fn velocity(&self, _x: f64, _y: f64) -> [f64; 2] {
        self.velocity
    }
    #[inline(always)]
    fn gradient(&self, _x: f64, _y: f64) -> [[f64; 2]; 2] {
        [[0.0; 2]; 2]
    }
    /// Steady and uniform: Du/Dt = 0.
    #[inline(always)]
    fn acceleration(&self, _x: f64, _y: f64) -> [f64; 2] {
        [0.0, 0.0]
    }
    #[inline(always)]
    fn acceleration_gradient(&self, _x: f64, _y: f64) -> [[f64; 2]; 2] {
        [[0.0; 2]; 2]
    }
}

impl Flow for Uniform {
    type Field = Uniform;
    fn field(&self, _t: f64, _phase_time: f64) -> Uniform {
        *self
    }
    fn next_switch(&self, _t: f64) -> f64 {
        f64::INFINITY
    }
    fn max_speed(&self) -> f64 {
        self.velocity[0].hypot(self.velocity[1])
    }
}
