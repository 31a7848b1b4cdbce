#[path = "common/mod.rs"]
mod common;
use common::*;
use sandstir::collide::ntc::Kernel;
use sandstir::collide::Normal;
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::Still;
#[test]
fn probe() {
    let n = 100_000;
    let (r, tau) = (0.6f64, 2.0f64);
    for seed in 0..6u64 {
        let mut p = maxwellian(n, 1.0, 5 + seed);
        let t0 = p.temperature();
        let mut model = ntc(Kernel::Maxwell { k: 1.0 / (n as f64 - 1.0) }, r, Normal::Isotropic, 1);
        let dt = 0.01;
        let mut no_drag = p.clone();
        let mut m2 = ntc(Kernel::Maxwell { k: 1.0 / (n as f64 - 1.0) }, r, Normal::Isotropic, 1);
        let t0b = no_drag.temperature();
        for s in 0..600u64 {
            let t = s as f64 * dt;
            advance(&mut p, &Still, t, dt, Drag::Stokes(tau), Scheme::Exp1, true);
            model.step(&mut p, dt, t + dt, s, 31 + seed);
            m2.step(&mut no_drag, dt, t + dt, s, 31 + seed);
        }
        let th = (-(2.0 / tau + (1.0 - r * r) / 4.0) * 6.0f64).exp();
        let th2 = (-((1.0 - r * r) / 4.0) * 6.0f64).exp();
        eprintln!("seed {seed}: drag {:.5}  nodrag {:.5}", p.temperature() / t0 / th, no_drag.temperature() / t0b / th2);
    }
}
