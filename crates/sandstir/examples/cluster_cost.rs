//! Cost of a step in a clustered state against a homogeneous one (issue 5: at most 2x).
//!
//! `cargo run --release -p sandstir --example cluster_cost -- N SETTLE [TIMED] [SCENE]`
//! runs one simulation SETTLE steps until clusters have formed, then times TIMED steps
//! (default 300) of it and TIMED steps of a second simulation of the same scene right after
//! its start (homogeneous), interleaved in 10 rounds so that the machine's drift over the
//! settling time does not enter the ratio. SCENE is
//! - `stress` (default): figure 3c's flow and drag (heavy grains) with the paper's collisions
//!   at r = 0.1 and five times the paper's rate, which clusters ever more strongly (D ~ 150 by
//!   t ~ 9, then towards collapse): no steady state, the worst case;
//! - `fig3c`: the bundled figure 3c scene itself (r = 0.75, tau_c = 0.1) at N particles, whose
//!   clustered steady state (D ~ 2-4, docs/model.md's figure 3c) is the target case.
use sandstir::scene::{Scene, apply_override, bundled_text, parse_toml};
use sandstir::sim::Simulation;
use std::time::Instant;

/// (particle-steps per second, candidates per initiation) over `steps` steps.
fn measure(sim: &mut Simulation, steps: u64) -> sandstir::Result<(f64, f64)> {
    let n = sim.particles().len() as f64;
    let (mut cand, mut init) = (0u64, 0u64);
    let start = Instant::now();
    for _ in 0..steps {
        let st = sim.step()?;
        cand += st.candidates;
        init += st.initiations;
    }
    let secs = start.elapsed().as_secs_f64();
    Ok((n * steps as f64 / secs, cand as f64 / init.max(1) as f64))
}

fn main() -> sandstir::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let settle: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let timed: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(300);
    let mut t = match args.get(4).map(String::as_str).unwrap_or("stress") {
        "stress" => parse_toml(
            "[flow]\nkind = \"sine\"\nalpha = 0.5\nperiod = 1.0\n[drag]\ntau = 10.0\n\
             [collisions]\nmodel = \"paper\"\ntau_c = 0.02\nrestitution = 0.1\n[run]\nt_end = 1000.0\n",
        )?,
        "fig3c" => {
            let mut t = parse_toml(bundled_text("paper/fig3c")?)?;
            apply_override(&mut t, "run.t_end", "1e6")?;
            t
        }
        other => {
            eprintln!("unknown scene {other:?}: give stress or fig3c");
            std::process::exit(2);
        }
    };
    apply_override(&mut t, "particles.count", &n.to_string())?;
    let scene = Scene::from_table(t)?;
    let mut clustered = Simulation::new(scene.clone())?;
    for _ in 0..settle {
        clustered.step()?;
    }
    let mut homogeneous = Simulation::new(scene)?;
    for _ in 0..10 {
        homogeneous.step()?; // the first sort starts from the unsorted initial state
    }
    let d0 = homogeneous.dispersion()?.d;
    const ROUNDS: u64 = 10;
    let (mut th, mut tc, mut ch, mut cc) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..ROUNDS {
        let (r, w) = measure(&mut homogeneous, timed.div_ceil(ROUNDS))?;
        (th, ch) = (th + 1.0 / r, ch + w);
        let (r, w) = measure(&mut clustered, timed.div_ceil(ROUNDS))?;
        (tc, cc) = (tc + 1.0 / r, cc + w);
    }
    // Seconds per particle-step summed over equal rounds: the rates of the whole timed spans.
    let (h, c) = (ROUNDS as f64 / th, ROUNDS as f64 / tc);
    let (wh, wc) = (ch / ROUNDS as f64, cc / ROUNDS as f64);
    let d1 = clustered.dispersion()?.d;
    println!("N = {n}, dt = {}, one-thread setting from RAYON_NUM_THREADS", clustered.plan().dt);
    println!(
        "homogeneous (t <= {:.2}, D = {d0:.2}): {h:.3e} particle-steps/s, {wh:.1} candidates per initiation",
        homogeneous.time()
    );
    println!(
        "clustered   (t = {:.1}, D = {d1:.1}): {c:.3e} particle-steps/s, {wc:.1} candidates per initiation",
        clustered.time()
    );
    println!("clustered step costs {:.2}x the homogeneous one", h / c);
    Ok(())
}
