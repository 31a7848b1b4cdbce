//! Homogeneous cooling of inelastic hard disks that move (ballistic flight, no fluid) with NTC
//! collisions on a grid of cells: how the cooling rate depends on the cell size
//! (docs/model.md 3.5, "Automatic cells"; issue 17).
//!
//! `cargo run --release -p sandstir --example haff_cells -- [N] [R] [CELLS...] [--seeds K]
//! [--shuffle]` prints, per cell count, the slope of T^-1/2 against t over 0.15 < t < 0.6
//! divided by the Sonine-corrected Haff rate of docs/model.md 4.1 (mean and standard error
//! over the seeds), the collisions per particle, and the repeat index
//! rho = L c / (N l) (c cells per side, l the mean free path): the expected number of
//! collisions of one given pair while both cross one cell. `--shuffle` redraws every
//! position uniformly after each flight (the control: nobody keeps a cell, so no pair meets
//! again more often than chance says). The gas has tau_c = 0.01 at T0 = 1 in the unit box,
//! dt = 1e-4 (nu dt = 0.01 at the start), about 20 collisions per particle in all.

use sandstir::collide::ntc::{Kernel, Ntc, NtcParams};
use sandstir::collide::{Normal, Restitution};
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::Still;
use sandstir::particles::Particles;
use sandstir::rng::{Purpose, stream};
use std::f64::consts::PI;

const TAU_C: f64 = 0.01;
const DT: f64 = 1e-4;

/// N particles, uniform positions, Gaussian velocities of zero mean and temperature 1.
fn gas(n: usize, seed: u64) -> Particles {
    let mut r = stream(seed, Purpose::Analysis, 1, 0);
    let mut p = Particles { length: 1.0, ..Default::default() };
    for i in 0..n {
        p.x.push(r.uniform());
        p.y.push(r.uniform());
        p.vx.push(r.normal());
        p.vy.push(r.normal());
        p.id.push(i as u32);
    }
    let (mx, my) = (p.vx.iter().sum::<f64>() / n as f64, p.vy.iter().sum::<f64>() / n as f64);
    let s = {
        let q: f64 = p.vx.iter().zip(&p.vy).map(|(a, b)| (a - mx).powi(2) + (b - my).powi(2)).sum();
        (0.5 * q / n as f64).sqrt()
    };
    p.vx.iter_mut().for_each(|v| *v = (*v - mx) / s);
    p.vy.iter_mut().for_each(|v| *v = (*v - my) / s);
    p
}

/// (slope / theory, collisions per particle) of one run.
fn run(n: usize, r: f64, a2: f64, cells: usize, shuffle: bool, seed: u64) -> (f64, f64) {
    let mut p = gas(n, seed);
    let np = n as f64 - 1.0;
    // nu = 2 n' sigma sqrt(pi T) = 1/tau_c at T = 1 (docs/model.md 3.3).
    let sigma = 1.0 / (2.0 * np * TAU_C * PI.sqrt());
    let params = NtcParams {
        kernel: Kernel::HardDisk { diameter: sigma },
        restitution: Restitution { r, tc: None },
        normal: Normal::UniformImpact,
        cells,
    };
    let mut model = Ntc::new(params, 1.0);
    let (mut ts, mut ys, mut coll) = (Vec::new(), Vec::new(), 0u64);
    for step in 0..6000u64 {
        let t = step as f64 * DT;
        advance(&mut p, &Still, t, DT, Drag::Free, Scheme::Etd2, true);
        if shuffle {
            let mut u = stream(seed, Purpose::Analysis, 1000 + step, 0);
            for k in 0..n {
                p.x[k] = u.uniform();
                p.y[k] = u.uniform();
            }
        }
        coll += model.step(&mut p, DT, t + DT, step, seed).collisions;
        let t1 = t + DT;
        if t1 > 0.15 && (step + 1).is_multiple_of(10) {
            ts.push(t1);
            ys.push(p.temperature().powf(-0.5));
        }
    }
    let m = ts.len() as f64;
    let (mx, my) = (ts.iter().sum::<f64>() / m, ys.iter().sum::<f64>() / m);
    let sxy: f64 = ts.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = ts.iter().map(|x| (x - mx).powi(2)).sum();
    let theory = (1.0 - r * r) * np * sigma * PI.sqrt() * (1.0 + 3.0 * a2 / 16.0) / 2.0;
    (sxy / sxx / theory, 2.0 * coll as f64 / n as f64)
}

fn main() {
    let (mut seeds, mut shuffle, mut pos) = (1u64, false, Vec::new());
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seeds" => seeds = args.next().and_then(|s| s.parse().ok()).expect("--seeds K"),
            "--shuffle" => shuffle = true,
            _ => pos.push(a),
        }
    }
    let n: usize = pos.first().map(|s| s.parse().expect("N")).unwrap_or(20_000);
    let r: f64 = pos.get(1).map(|s| s.parse().expect("R")).unwrap_or(0.8);
    // a2 of 2D hard disks, docs/model.md 4.1: the DSMC values for 0.9 and 0.6, else the
    // first Sonine estimate.
    let a2 = match r {
        0.9 => -0.0317,
        0.6 => 0.0319,
        0.8 => -0.0219,
        _ => 0.0,
    };
    let cells: Vec<usize> = pos.iter().skip(2).map(|s| s.parse().expect("cells")).collect();
    let cells = if cells.is_empty() { vec![1, 10, 20, 60, 239] } else { cells };
    // The mean free path l = 1/(2 sqrt 2 n' sigma) = sqrt(pi/2) tau_c at T = 1 (2D).
    let mfp = (PI / 2.0).sqrt() * TAU_C;
    println!("# N = {n}, r = {r}, a2 = {a2}, seeds = {seeds}, shuffled positions: {shuffle}");
    println!("cells\tper_cell\tside/mfp\trho\tslope/theory\tse\tcoll/particle");
    for &c in &cells {
        let runs: Vec<(f64, f64)> = (1..=seeds).map(|s| run(n, r, a2, c, shuffle, s)).collect();
        let k = runs.len() as f64;
        let mean = runs.iter().map(|r| r.0).sum::<f64>() / k;
        let se = if k > 1.0 {
            (runs.iter().map(|r| (r.0 - mean).powi(2)).sum::<f64>() / (k - 1.0) / k).sqrt()
        } else {
            f64::NAN
        };
        let coll = runs.iter().map(|r| r.1).sum::<f64>() / k;
        let rho = c as f64 / (n as f64 * mfp);
        println!(
            "{c}\t{:.2}\t{:.3}\t{rho:.4}\t{mean:.4}\t{se:.4}\t{coll:.2}",
            n as f64 / (c * c) as f64,
            1.0 / (c as f64 * mfp),
        );
    }
}
