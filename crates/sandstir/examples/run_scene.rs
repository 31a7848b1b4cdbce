//! Runs a bundled scene (or a TOML file) and prints a summary: a dependency-free way to use
//! the engine before the CLI. `cargo run --release -p sandstir --example run_scene -- paper/fig1c
//! run.t_end=50`
use sandstir::scene::{Scene, apply_override, bundled_text, parse_toml};
use sandstir::sim::{Event, Simulation};
use std::ops::ControlFlow;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(2);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map(String::as_str).unwrap_or("paper/fig1c");
    let text = match bundled_text(name) {
        Ok(t) => t.to_owned(),
        Err(_) => std::fs::read_to_string(name).map_err(|e| format!("cannot read scene `{name}`: {e}"))?,
    };
    let mut table = parse_toml(&text)?;
    for kv in &args[1.min(args.len())..] {
        let (k, v) = kv.split_once('=').ok_or_else(|| format!("override `{kv}` is not key=value"))?;
        apply_override(&mut table, k, v)?;
    }
    let scene = Scene::from_table(table)?;
    let mut sim = Simulation::new(scene)?;
    let plan = sim.plan().clone();
    let ts = &plan.timescales;
    println!("{name}: {}", sim.scene().description);
    println!(
        "  N = {}, dt = {:.3e} ({}), {} steps, tau = {}, tau_c = {:?}, 1/lambda (fit) = {:?}",
        sim.particles().len(),
        plan.dt,
        plan.dt_reason,
        plan.steps,
        ts.tau,
        ts.tau_c,
        ts.tau_f()
    );
    for w in &plan.warnings {
        println!("  warning: {w}");
    }
    let start = std::time::Instant::now();
    let mut next = 0.1;
    sim.run(&mut |s, ev| {
        let f = s.step_index() as f64 / plan.steps as f64;
        if ev == Event::Record && f >= next {
            next += 0.1;
            println!(
                "  t = {:8.2}  E = {:.4e}  D = {:.3}",
                s.time(),
                s.energy(),
                s.dispersion().map(|d| d.d).unwrap_or(f64::NAN)
            );
        }
        ControlFlow::Continue(())
    })?;
    let wall = start.elapsed().as_secs_f64();
    let d = sim.dispersion()?;
    let tot = sim.totals();
    let n = sim.particles().len() as f64;
    println!(
        "  final: E = {:.4e}, D = {:.3} (null 1 +- {:.3}, p = {:.2e}), {} collisions",
        sim.energy(),
        d.d,
        d.sd_null,
        d.p_value,
        tot.collisions
    );
    if tot.collisions > 0 {
        println!(
            "  measured mean time between collisions of a particle: {:.4e}",
            n * sim.time() / (2.0 * tot.collisions as f64)
        );
    }
    for diag in sim.diagnostics() {
        println!("  diagnostic at t = {:.3}: {}", diag.t, diag.detail);
    }
    println!(
        "  wall {:.2} s, {:.3e} particle-steps/s, {} bytes of engine state",
        wall,
        n * plan.steps as f64 / wall,
        sim.bytes()
    );
    Ok(())
}
