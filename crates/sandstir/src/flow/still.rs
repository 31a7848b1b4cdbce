//! Fluid at rest, u = 0 (for closed-form tests, docs/model.md 1.1 and 6.2).

use super::{Field, Flow};

/// Fluid at rest, u = 0.
#[derive(Clone, Copy, Debug, Default)]
pub struct Still;

impl Field for Still {
    #[inline(always)]
    fn velocity(&self, _x: f64, _y: f64) -> [f64; 2] {
        [0.0, 0.0]
    }
    #[inline(always)]
    fn gradient(&self, _x: f64, _y: f64) -> [[f64; 2]; 2] {
        [[0.0; 2]; 2]
    }
    #[inline(always)]
    fn acceleration(&self, _x: f64, _y: f64) -> [f64; 2] {
        [0.0, 0.0]
    }
    #[inline(always)]
    fn acceleration_gradient(&self, _x: f64, _y: f64) -> [[f64; 2]; 2] {
        [[0.0; 2]; 2]
    }
}

impl Flow for Still {
    type Field = Still;
    fn field(&self, _t: f64, _phase_time: f64) -> Still {
        Still
    }
    fn next_switch(&self, _t: f64) -> f64 {
        f64::INFINITY
    }
    fn max_speed(&self) -> f64 {
        0.0
    }
}
