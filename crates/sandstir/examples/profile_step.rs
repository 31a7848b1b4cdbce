//! Runs one benchmark scene's step at a given N for profiling (`perf record`, callgrind) and
//! prints the throughput:
//! `cargo run --profile profiling -p sandstir --example profile_step -- 1000000 200 [paper|ntc]`.
//! The scenes are [`sandstir::scene::benchmark_scene`]'s: `paper` (default), the paper scene
//! of the performance issue, and `ntc`, elastic hard disks at rest in a standard DSMC setting.
//! Two reductions of `ntc` time the parts of its step that do not depend on the collisions:
//! `ntc-floor` shrinks the disks 1e12-fold (tau_c x 1e12), so the step does everything but
//! draw candidates (flight, cell index, reorder, per-cell velocity bounds); `ntc-flight` has
//! no collisions at all (the flight alone). `paper-mix` and `ntc-mix` split the scene into two
//! identical species (the cost of a mixture's machinery); `paper-bidisperse` gives the second
//! half tau x 4 and mass x 8. `paper-cellular` stirs the paper scene with the oscillating
//! cellular flow (U = 1, two cells, b = 0.1, omega = 2) instead of the sine flow, and
//! `paper-grid256`, `paper-grid1024` with that flow sampled as a streamfunction on 256^2 or
//! 1024^2 nodes at t = 0 (steady); `paper-grid256t`, `paper-grid1024t` with 16 frames per
//! period, blended linearly (docs/gridded.md). A fourth argument names the free-flight scheme
//! (`etd2`, `etd4`, `rk4`, `exp1`, `euler`; default the scene's, `auto`).
use sandstir::flow::gridded::{Components, FieldData, register};
use sandstir::scene::{CollisionSpec, FlowSpec, SchemeChoice, SpeciesSpec, benchmark_scene};
use std::f64::consts::PI;
use std::sync::Arc;

/// The cellular flow's streamfunction on an n x n grid of the unit box, `frames` frames over
/// its period pi (one: steady, at t = 0).
fn cellular_field(n: usize, frames: usize) -> FieldData {
    let (k, h) = (2.0 * PI, 1.0 / n as f64);
    let times: Vec<f64> = (0..frames).map(|f| f as f64 * PI / frames as f64).collect();
    let mut psi = Vec::with_capacity(frames * n * n);
    for &t in &times {
        let s = 0.1 * (2.0 * t).cos();
        for j in 0..n {
            for i in 0..n {
                psi.push((k * (i as f64 * h + s)).sin() * (k * j as f64 * h).sin() / k);
            }
        }
    }
    FieldData::new("cellular samples", (n, n), [0.0; 2], [h, h], times, Components::Psi(psi)).expect("valid")
}
use sandstir::sim::Simulation;

fn main() -> sandstir::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let steps: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(100);
    let kind = args.get(3).map(String::as_str).unwrap_or("paper");
    let (base, variant) = kind.split_once('-').unwrap_or((kind, ""));
    let mut scene = benchmark_scene(base, n)?;
    // A mixture of two species (docs/model.md 3.8): `mix`, two halves identical to the scene
    // (the cost of the mixture's machinery alone), or `bidisperse`, the second half with
    // tau x 4 and mass x 8 (as `mixture/bidisperse`).
    let half = |name: &str, tau: Option<f64>, mass: f64| SpeciesSpec {
        name: name.into(),
        count: n / 2,
        tau,
        beta: None,
        density_ratio: None,
        mass,
        diameter: None,
        temperature: None,
        restitution: None,
    };
    let tau = scene.drag.tau;
    // Fields handed over in memory stay alive for the run.
    let mut held = Vec::new();
    match (variant, &mut scene.collisions) {
        ("", _) => {}
        ("floor", CollisionSpec::HardDisk { tau_c: Some(tau_c), .. }) => *tau_c *= 1e12,
        ("flight", _) => scene.collisions = CollisionSpec::None {},
        ("mix", _) => scene.species = vec![half("a", None, 1.0), half("b", None, 1.0)],
        ("bidisperse", _) => {
            scene.species = vec![half("fine", None, 1.0), half("coarse", Some(4.0 * tau), 8.0)]
        }
        ("cellular", _) => {
            scene.flow = FlowSpec::Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0 }
        }
        (grid, _) if grid.starts_with("grid") => {
            let steady = !grid.ends_with('t');
            let nodes: usize = grid.trim_start_matches("grid").trim_end_matches('t').parse().unwrap_or(256);
            let field = Arc::new(cellular_field(nodes, if steady { 1 } else { 16 }));
            let checksum = register(&field);
            held.push(field);
            scene.flow = FlowSpec::Gridded {
                file: String::new(),
                interpolation: Default::default(),
                time_interpolation: Default::default(),
                period: (!steady).then_some(PI),
                checksum: Some(checksum),
            };
        }
        _ => {
            eprintln!(
                "unknown kind {kind:?}: give paper, ntc, ntc-floor, ntc-flight, paper-mix, paper-bidisperse, \
                 paper-cellular or paper-gridN[t]"
            );
            std::process::exit(2);
        }
    }
    if let Some(name) = args.get(4) {
        scene.drag.scheme = match name.as_str() {
            "etd2" => SchemeChoice::Etd2,
            "etd4" => SchemeChoice::Etd4,
            "rk4" => SchemeChoice::Rk4,
            "exp1" => SchemeChoice::Exp1,
            "euler" => SchemeChoice::Euler,
            "auto" => SchemeChoice::Auto,
            other => {
                eprintln!("unknown scheme {other:?}: give etd2, etd4, rk4, exp1, euler or auto");
                std::process::exit(2);
            }
        };
    }
    if !scene.species.is_empty() {
        scene.particles.count = 2 * (n / 2);
    }
    scene.validate()?;
    let n = scene.particles.count;
    let mut sim = Simulation::new(scene)?;
    let field_bytes = sim.scene().flow_grid()?.map_or(0, |g| g.bytes());
    for _ in 0..10 {
        sim.step()?; // warm-up: the first sort starts from the unsorted initial state
    }
    let start = std::time::Instant::now();
    let (mut coll, mut cand) = (0, 0);
    for _ in 0..steps {
        let s = sim.step()?;
        coll += s.collisions;
        cand += s.candidates;
    }
    let secs = start.elapsed().as_secs_f64();
    let ps = n as f64 * steps as f64;
    println!(
        "{kind} ({}): N = {n}, {steps} steps: {:.3e} particle-steps/s, {:.4} collisions and {:.4} candidates per particle-step, {} bytes/particle{}",
        sim.plan().scheme.name(),
        ps / secs,
        2.0 * coll as f64 / ps,
        cand as f64 / ps,
        sim.bytes() / n,
        if field_bytes > 0 { format!(", field {field_bytes} bytes") } else { String::new() }
    );
    drop(held);
    Ok(())
}
