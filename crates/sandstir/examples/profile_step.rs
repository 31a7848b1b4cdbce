//! Runs one benchmark scene's step at a given N for profiling (`perf record`, callgrind) and
//! prints the throughput:
//! `cargo run --profile profiling -p sandstir --example profile_step -- 1000000 200 [paper|ntc]`.
//! The scenes are [`sandstir::scene::benchmark_scene`]'s: `paper` (default), the paper scene
//! of the performance issue, and `ntc`, elastic hard disks at rest in a standard DSMC setting.
use sandstir::scene::benchmark_scene;
use sandstir::sim::Simulation;

fn main() -> sandstir::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let steps: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(100);
    let kind = args.get(3).map(String::as_str).unwrap_or("paper");
    let mut sim = Simulation::new(benchmark_scene(kind, n)?)?;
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
        "{kind}: N = {n}, {steps} steps: {:.3e} particle-steps/s, {:.4} collisions and {:.4} candidates per particle-step, {} bytes/particle",
        ps / secs,
        2.0 * coll as f64 / ps,
        cand as f64 / ps,
        sim.bytes() / n
    );
    Ok(())
}
