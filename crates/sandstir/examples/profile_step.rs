//! Runs the paper scene's step at a given N for profiling (`perf record`, callgrind):
//! `cargo run --profile profiling -p sandstir --example profile_step -- 1000000 200`.
use sandstir::scene::{Scene, apply_override, parse_toml};
use sandstir::sim::Simulation;

fn main() -> sandstir::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let steps: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(100);
    let mut t = parse_toml(
        "[flow]\nkind = \"sine\"\nalpha = 10.0\nperiod = 10.0\n[drag]\ntau = 0.1\n\
         [collisions]\nmodel = \"paper\"\ntau_c = 0.01\nrestitution = 0.6\n[run]\nt_end = 1.0\ndt = 0.0005\n",
    )?;
    apply_override(&mut t, "particles.count", &n.to_string())?;
    let mut sim = Simulation::new(Scene::from_table(t)?)?;
    for _ in 0..10 {
        sim.step()?; // warm-up: the first sort starts from the unsorted initial state
    }
    let start = std::time::Instant::now();
    let mut coll = 0;
    for _ in 0..steps {
        coll += sim.step()?.collisions;
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "N = {n}, {steps} steps: {:.3e} particle-steps/s, {coll} collisions, {} bytes/particle",
        (n as f64) * steps as f64 / secs,
        sim.bytes() / n
    );
    Ok(())
}
