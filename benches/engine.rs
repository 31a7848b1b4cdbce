//! Throughput of the engine's phases, in particle-steps per second (criterion reports
//! "elements/s" with `Throughput::Elements(N)` per iteration of one step).
//!
//! `cargo bench -p sandstir --bench engine` runs everything; add `-- --quick` for the CI
//! smoke mode, or a filter such as `-- full_step`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sandstir::analysis::boxcount::BoxGrid;
use sandstir::cells::CellGrid;
use sandstir::collide::fixed_rate::{FixedRate, FixedRateParams};
use sandstir::collide::ntc::{Kernel, Ntc, NtcParams};
use sandstir::collide::{Normal, Restitution};
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::{Amplitude, Cellular, Flow, MaxeyRiley, Sine, Still};
use sandstir::particles::Particles;
use sandstir::scene::{Scene, benchmark_scene};
use sandstir::sim::Simulation;
use std::hint::black_box;

const SIZES: [usize; 3] = [10_000, 100_000, 1_000_000];

/// The paper's scene physics at N particles (`benchmark_scene("paper", n)`): sine flow
/// (alpha = 10, T = 10), tau = 0.1, ETD2, fixed-rate collisions with tau_c = 20 dt, r = 0.6.
fn paper_scene(n: usize) -> Scene {
    benchmark_scene("paper", n).expect("bench scene")
}

fn state(n: usize) -> Particles {
    Simulation::new(paper_scene(n)).expect("sim").particles().clone()
}

fn free_flight(c: &mut Criterion) {
    let mut g = c.benchmark_group("free_flight");
    let flow = Sine::new(10.0, 10.0, 1.0, Amplitude::Paper);
    for n in SIZES {
        g.throughput(Throughput::Elements(n as u64));
        for scheme in [Scheme::Exp1, Scheme::Etd2] {
            let mut p = state(n);
            let mut t = 0.0;
            g.bench_with_input(BenchmarkId::new(format!("{scheme:?}"), n), &n, |b, _| {
                b.iter(|| {
                    advance(&mut p, &flow, t, 5e-4, Drag::Stokes(0.1), scheme, true);
                    t += 5e-4;
                })
            });
        }
    }
    g.finish();
}

/// The cost of the Maxey–Riley forces (docs/model.md 1.7) in the free flight at N = 1e6: the
/// bare flow (heavy grains, as before) against bubbles with gravity (beta = 3, g = (0, -1)),
/// in the paper's sine flow (Du/Dt = 0 inside a half period: the target only adds the settling
/// velocity) and the oscillating cellular flow (Du/Dt shares the velocity's sines). ETD2.
fn maxey_riley_flight(c: &mut Criterion) {
    let mut g = c.benchmark_group("maxey_riley_flight");
    let n = 1_000_000;
    g.throughput(Throughput::Elements(n as u64));
    fn bench<F: Flow>(
        g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
        name: &str,
        flow: F,
        n: usize,
    ) {
        let mut p = state(n);
        let mut t = 0.0;
        g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
            b.iter(|| {
                advance(&mut p, &flow, t, 5e-4, Drag::Stokes(0.1), Scheme::Etd2, true);
                t += 5e-4;
            })
        });
    }
    let sine = Sine::new(10.0, 10.0, 1.0, Amplitude::Paper);
    let cell = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
    bench(&mut g, "sine/heavy", sine, n);
    bench(&mut g, "sine/bubbles", MaxeyRiley::new(sine, 0.1, 3.0, [0.0, -1.0]), n);
    bench(&mut g, "cellular/heavy", cell, n);
    bench(&mut g, "cellular/bubbles", MaxeyRiley::new(cell, 0.1, 3.0, [0.0, -1.0]), n);
    g.finish();
}

fn cell_index(c: &mut Criterion) {
    let mut g = c.benchmark_group("cell_index");
    for n in SIZES {
        g.throughput(Throughput::Elements(n as u64));
        let mut p = state(n);
        let cells = ((n as f64 / 3.0).sqrt() as usize).max(1);
        let mut grid = CellGrid::new(cells, 1.0);
        let (mut perm, mut scratch) = (Vec::new(), Vec::new());
        grid.sort(&mut p, &mut perm, &mut scratch);
        let flow = Sine::new(10.0, 10.0, 1.0, Amplitude::Paper);
        let (mut order, mut keys) = (Vec::new(), Vec::new());
        let mut t = 0.0;
        // Each iteration: one flight step (so the order is slightly stale, as in a run) and the
        // cell index the collision models build every step (counting pass, prefix sums,
        // scatter; the engine fuses the counting into the flight). The flight cost is measured
        // separately above.
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                advance(&mut p, &flow, t, 5e-4, Drag::Stokes(0.1), Scheme::Exp1, true);
                t += 5e-4;
                grid.index(&p, &mut order, &mut keys);
                black_box(&order);
            })
        });
    }
    g.finish();
}

fn collision_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("collision_step");
    for n in SIZES {
        g.throughput(Throughput::Elements(n as u64));
        let mut p = state(n);
        let params = FixedRateParams {
            tau_c: 0.01,
            radius: 1.0 / (std::f64::consts::PI * n as f64).sqrt(),
            restitution: Restitution { r: 0.6, tc: None },
            normal: Normal::UniformImpact,
        };
        let mut fr = FixedRate::new(params, 1.0, n);
        let mut step = 0;
        g.bench_with_input(BenchmarkId::new("fixed_rate", n), &n, |b, _| {
            b.iter(|| {
                step += 1;
                black_box(fr.step(&mut p, 5e-4, 0.0, step, 1));
            })
        });
        // Bird's NTC in the DSMC benchmark setting (`benchmark_scene("ntc", n)`): elastic
        // hard disks at rest, ~15 particles per cell, nu dt = 0.1, 0.3 cells per step. The
        // flight is a separate pass here (the engine fuses the cell counting into it: see
        // full_step/ntc_dsmc).
        let sim = Simulation::new(benchmark_scene("ntc", n).expect("bench scene")).expect("sim");
        let (mut p, plan) = (sim.particles().clone(), sim.plan().clone());
        let mut ntc = Ntc::new(
            NtcParams {
                kernel: Kernel::HardDisk { diameter: plan.diameter().expect("diameter") },
                restitution: Restitution { r: 1.0, tc: None },
                normal: Normal::UniformImpact,
                cells: plan.cells().expect("cells"),
            },
            1.0,
        );
        // The initial state is in random order: run up to its first physical reorder, as a
        // run would, before timing.
        for _ in 0..=sandstir::collide::ntc::REORDER_EVERY {
            step += 1;
            advance(&mut p, &Still, 0.0, plan.dt, Drag::Free, Scheme::Exp1, true);
            ntc.step(&mut p, plan.dt, 0.0, step, 1);
        }
        g.bench_with_input(BenchmarkId::new("ntc_hard_disk", n), &n, |b, _| {
            b.iter(|| {
                step += 1;
                advance(&mut p, &Still, 0.0, plan.dt, Drag::Free, Scheme::Exp1, true);
                black_box(ntc.step(&mut p, plan.dt, 0.0, step, 1));
            })
        });
    }
    g.finish();
}

fn full_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("full_step");
    for n in SIZES {
        g.throughput(Throughput::Elements(n as u64));
        let mut sim = Simulation::new(paper_scene(n)).expect("sim");
        g.bench_with_input(BenchmarkId::new("paper_scene", n), &n, |b, _| {
            b.iter(|| black_box(sim.step().expect("step")))
        });
        let mut sim = Simulation::new(benchmark_scene("ntc", n).expect("bench scene")).expect("sim");
        g.bench_with_input(BenchmarkId::new("ntc_dsmc", n), &n, |b, _| {
            b.iter(|| black_box(sim.step().expect("step")))
        });
    }
    g.finish();
}

fn box_counting(c: &mut Criterion) {
    let mut g = c.benchmark_group("box_counting");
    for n in SIZES {
        g.throughput(Throughput::Elements(n as u64));
        let p = state(n);
        let grid = BoxGrid::for_particles(n, 5.0).expect("grid");
        g.bench_with_input(BenchmarkId::new("dispersion", n), &n, |b, _| {
            b.iter(|| black_box(grid.dispersion(&p.x, &p.y, 1.0).expect("D")))
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    free_flight,
    maxey_riley_flight,
    cell_index,
    collision_step,
    full_step,
    box_counting
);
criterion_main!(benches);
