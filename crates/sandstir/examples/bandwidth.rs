//! Free flight against the machine's memory bandwidth, measured in the same run (the
//! performance issue's third target: the flight alone at >= 60 % of a STREAM-style triad).
//!
//! `cargo run --release -p sandstir --example bandwidth -- [N] [THREADS...]`
//! (default N = 1e7, threads 1 and 2). For each thread count it times, best of several
//! repetitions each:
//! - the triad a[i] = b[i] + s c[i] over three arrays of N f64, counted as STREAM counts it:
//!   24 bytes per element (two reads, one write; the write-allocate read is not counted);
//! - one free-flight step of the paper scene (sine flow, tau = 0.1) with ETD2 and EXP1, and
//!   of tracers (tau = 0), counted as the bytes the step must move: an inertial particle reads
//!   and writes x, y, vx, vy (64 bytes), a tracer x and y (32 bytes);
//!
//! and prints the bandwidths and their ratio. N = 1e7 puts every array far beyond the caches
//! (80 MB per column).
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::{Amplitude, Sine};
use sandstir::particles::Particles;
use sandstir::rng::{Purpose, stream};
use std::time::Instant;

/// Repetitions of each measurement; the best is kept (the least disturbed by other work).
const REPS: usize = 7;

fn best_of(mut f: impl FnMut()) -> f64 {
    f(); // first touch of the pages
    (0..REPS)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn triad(a: &mut [f64], b: &[f64], c: &[f64], s: f64) {
    use rayon::prelude::*;
    const CHUNK: usize = 1 << 16;
    a.par_chunks_mut(CHUNK).zip(b.par_chunks(CHUNK)).zip(c.par_chunks(CHUNK)).for_each(|((a, b), c)| {
        for ((a, &b), &c) in a.iter_mut().zip(b).zip(c) {
            *a = b + s * c;
        }
    });
}

fn particles(n: usize, inertial: bool) -> Particles {
    let mut r = stream(1, Purpose::Analysis, 0, 0);
    let mut p = Particles { length: 1.0, ..Default::default() };
    for i in 0..n {
        p.x.push(r.uniform());
        p.y.push(r.uniform());
        if inertial {
            p.vx.push(r.normal());
            p.vy.push(r.normal());
        }
        p.id.push(i as u32);
    }
    p
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10_000_000);
    let threads: Vec<usize> =
        if args.len() > 2 { args[2..].iter().filter_map(|s| s.parse().ok()).collect() } else { vec![1, 2] };
    let flow = Sine::new(10.0, 10.0, 1.0, Amplitude::Paper);
    let h = 5e-4;
    println!("N = {n}, best of {REPS}; GB/s = 1e9 bytes per second");
    println!("threads | triad GB/s | flight                | GB/s  | particle-steps/s | flight / triad");
    for &t in &threads {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().expect("a thread pool");
        pool.install(|| {
            let (mut a, b, c) = (vec![0.0f64; n], vec![1.0f64; n], vec![2.0f64; n]);
            let secs = best_of(|| triad(&mut a, &b, &c, 3.0));
            std::hint::black_box(&a);
            let triad_gbs = 24.0 * n as f64 / secs / 1e9;
            drop((a, b, c));
            let cases = [
                ("ETD2, tau = 0.1", Drag::Stokes(0.1), Scheme::Etd2, true),
                ("EXP1, tau = 0.1", Drag::Stokes(0.1), Scheme::Exp1, true),
                ("tracers, tau = 0", Drag::Tracer, Scheme::Etd2, false),
            ];
            for (name, drag, scheme, inertial) in cases {
                let mut p = particles(n, inertial);
                let mut t0 = 0.0;
                let secs = best_of(|| {
                    advance(&mut p, &flow, t0, h, drag, scheme, true);
                    t0 += h;
                });
                let bytes = if inertial { 64.0 } else { 32.0 };
                let gbs = bytes * n as f64 / secs / 1e9;
                println!(
                    "{t:7} | {triad_gbs:10.2} | {name:21} | {gbs:5.2} | {:16.3e} | {:5.0} %",
                    n as f64 / secs,
                    100.0 * gbs / triad_gbs
                );
            }
        });
    }
}
