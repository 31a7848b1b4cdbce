//! TEMPORARY shim until the box-counting module lands (replaced at merge).
#![allow(missing_docs)]
use crate::error::Result;
#[derive(Clone, Copy, Debug)]
pub struct BoxGrid { pub kx: usize, pub ky: usize }
#[derive(Clone, Copy, Debug)]
pub struct Dispersion { pub d: f64 }
impl BoxGrid {
    pub fn for_particles(n: usize, per_box: f64) -> Result<BoxGrid> {
        let m = ((n as f64 / per_box).round() as usize).max(1);
        let mut ky = (m as f64).sqrt() as usize;
        while ky > 1 && m % ky != 0 { ky -= 1; }
        Ok(BoxGrid { kx: m / ky.max(1), ky: ky.max(1) })
    }
    pub fn counts(&self, x: &[f64], y: &[f64], l: f64) -> Vec<u32> {
        let mut c = vec![0u32; self.kx * self.ky];
        for (a, b) in x.iter().zip(y) {
            let i = ((a / l * self.kx as f64) as usize).min(self.kx - 1);
            let j = ((b / l * self.ky as f64) as usize).min(self.ky - 1);
            c[j * self.kx + i] += 1;
        }
        c
    }
    pub fn dispersion(&self, c: &[u32]) -> Result<Dispersion> {
        let m = c.len() as f64;
        let n: f64 = c.iter().map(|&v| v as f64).sum();
        let mb = n / m;
        let s: f64 = c.iter().map(|&v| (v as f64 - mb).powi(2)).sum();
        Ok(Dispersion { d: s / ((m - 1.0) * mb) })
    }
}
