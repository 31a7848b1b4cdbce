//! The free flight alone, for A/B timing of the Maxey–Riley forces (BENCHMARKS.md):
//! `cargo run --release -p sandstir --example flight_cost -- FLOW KIND N STEPS` with FLOW
//! `sine` (the paper's, alpha = 10, T = 10) or `cellular` (U = 1, n = 2, b = 0.1, omega = 2)
//! and KIND `heavy` (the bare flow) or `bubbles` (beta = 3, g = (0, -1)); tau = 0.1, ETD2,
//! dt = 5e-4, uniform positions with the fluid's velocity. Prints particle-steps per second.
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::{Amplitude, Cellular, Field, Flow, MaxeyRiley, Sine};
use sandstir::particles::Particles;
use sandstir::rng::{Purpose, stream};
use std::time::Instant;

fn particles<F: Flow>(flow: &F, n: usize) -> Particles {
    let mut r = stream(1, Purpose::Analysis, 0, 0);
    let mut p = Particles { length: 1.0, id: (0..n as u32).collect(), ..Default::default() };
    let f = flow.field(0.0, 0.0);
    for _ in 0..n {
        let (x, y) = (r.uniform(), r.uniform());
        let u = f.fluid_velocity(x, y);
        p.x.push(x);
        p.y.push(y);
        p.vx.push(u[0]);
        p.vy.push(u[1]);
    }
    p
}

fn fly<F: Flow>(flow: F, n: usize, steps: usize) -> f64 {
    let mut p = particles(&flow, n);
    let dt = 5e-4;
    let start = Instant::now();
    for k in 0..steps {
        advance(&mut p, &flow, k as f64 * dt, dt, Drag::Stokes(0.1), Scheme::Etd2, true);
    }
    let rate = (n * steps) as f64 / start.elapsed().as_secs_f64();
    // Keep the state observable so the work is not optimised away.
    std::hint::black_box(&p);
    rate
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_owned());
    let (flow, kind) = (get(0, "sine"), get(1, "heavy"));
    let n: usize = get(2, "1000000").parse().expect("N is a whole number");
    let steps: usize = get(3, "200").parse().expect("STEPS is a whole number");
    let sine = Sine::new(10.0, 10.0, 1.0, Amplitude::Paper);
    let cell = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
    let mr = |f| MaxeyRiley::new(f, 0.1, 3.0, [0.0, -1.0]);
    let rate = match (flow.as_str(), kind.as_str()) {
        ("sine", "heavy") => fly(sine, n, steps),
        ("sine", "bubbles") => fly(mr(sine), n, steps),
        ("cellular", "heavy") => fly(cell, n, steps),
        ("cellular", "bubbles") => fly(MaxeyRiley::new(cell, 0.1, 3.0, [0.0, -1.0]), n, steps),
        _ => {
            eprintln!("usage: flight_cost sine|cellular heavy|bubbles N STEPS");
            std::process::exit(2);
        }
    };
    println!("{flow} {kind}: N = {n}, {steps} steps: {rate:.3e} particle-steps/s");
}
