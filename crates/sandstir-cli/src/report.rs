//! Text reports: `sandstir scenes` and `sandstir check`.

use crate::error::CliResult;
use crate::scene_arg::Loaded;
use sandstir::analysis::regime;
pub use sandstir::scene::describe::{collisions_line, flow_line, num};
use sandstir::scene::{self, Plan, Scene};
use std::fmt::Write as _;

/// A byte count in KiB/MiB/GiB.
pub fn bytes(b: f64) -> String {
    const UNITS: [&str; 4] = ["B", "KiB", "MiB", "GiB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 { format!("{b:.0} B") } else { format!("{v:.1} {}", UNITS[u]) }
}

/// `head` followed by `text` wrapped at 100 columns, continuation lines indented like `head`.
pub fn wrap(head: &str, text: &str) -> String {
    let indent = " ".repeat(head.len());
    let mut out = String::new();
    let mut line = head.to_owned();
    for word in text.split_whitespace() {
        if line.len() + word.len() + 1 > 100 && line.len() > indent.len() {
            out.push_str(line.trim_end());
            out.push('\n');
            line = indent.clone();
        }
        if line.len() > indent.len() {
            line.push(' ');
        }
        line.push_str(word);
    }
    out.push_str(line.trim_end());
    out.push('\n');
    out
}

/// `sandstir scenes`.
pub fn scenes() -> CliResult<String> {
    let mut out = String::new();
    let width = scene::BUNDLED.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    for (name, _) in scene::BUNDLED {
        let s = scene::bundled(name)?;
        let _ = writeln!(out, "{name:width$}  {}", s.description);
    }
    out.push_str(
        "\nRun one with `sandstir run NAME`; print one with its time scales with `sandstir check NAME`.\n",
    );
    Ok(out)
}

/// Bytes the output file takes before compression.
pub fn output_bytes(scene: &Scene, plan: &Plan) -> f64 {
    let n = scene.particles.count as f64;
    let snaps = (plan.steps / plan.snapshot_every + 1) as f64;
    let per = 8.0
        * n
        * (2.0 * f64::from(u8::from(scene.output.positions))
            + 2.0 * f64::from(u8::from(scene.output.velocities)));
    let records = (plan.steps / plan.record_every + 2) as f64;
    snaps * per + records * 6.0 * 8.0 + n * 36.0
}

/// `sandstir check`: the scene, its plan and its memory, without building any particle (a
/// plan for 2e7 particles prints at once; a scene that does not fit is refused at once).
pub fn check(name: &str, loaded: &Loaded) -> CliResult<String> {
    let scene = &loaded.scene;
    sandstir::sim::memory::check(scene)?;
    let plan = &sandstir::sim::plan_of(scene)?;
    let engine_bytes = sandstir::sim::memory::bytes_needed(scene);
    let ts = &plan.timescales;
    let mut o = String::new();
    let opt = |v: Option<f64>| v.map(num).unwrap_or_else(|| "-".into());
    let _ = writeln!(o, "scene        {name}: valid");
    if !scene.description.is_empty() {
        let _ = writeln!(o, "             {}", scene.description);
    }
    let p = &scene.particles;
    let _ = writeln!(
        o,
        "particles    N = {} in a periodic box of side L = {}, initial velocities {}",
        p.count,
        num(scene.domain.length),
        match p.init {
            sandstir::scene::Init::Fluid => "\"fluid\"".to_owned(),
            sandstir::scene::Init::Rest => "\"rest\"".to_owned(),
            sandstir::scene::Init::Maxwell => format!("\"maxwell\" at T = {}", num(p.temperature)),
            sandstir::scene::Init::SlowManifold =>
                "\"slow-manifold\" (v = u + tau ((beta - 1) Du/Dt + (1 - beta) g))".to_owned(),
        }
    );
    let _ = writeln!(o, "flow         {}", flow_line(scene, plan));
    let scheme = plan.scheme.name();
    if scene.is_mixture() {
        let _ = writeln!(o, "drag         per species (below), free-flight scheme \"{scheme}\"");
        for line in sandstir::scene::describe::species_lines(scene, plan) {
            let _ = writeln!(o, "species      {line}");
        }
    } else {
        let _ = writeln!(o, "drag         tau = {}, free-flight scheme \"{scheme}\"", num(scene.drag.tau));
    }
    if let Some(forces) = sandstir::scene::describe::forces_line(scene) {
        let _ = writeln!(o, "forces       {forces}");
    }
    let _ = writeln!(o, "collisions   {}", collisions_line(scene, plan));
    let _ = writeln!(o, "seed         {}", scene.run.seed);
    o.push_str("\ntime scales\n");
    let _ = writeln!(o, "  tau        {:<12} Stokes (drag) time", num(ts.tau));
    let _ =
        writeln!(o, "  tau_c      {:<12} mean time between two collisions of one particle", opt(ts.tau_c));
    let _ = writeln!(o, "  T          {:<12} flow period", opt(ts.period));
    if let Some(d) = ts.frame_interval {
        let _ = writeln!(o, "  frames     {:<12} shortest interval between the field's frames", num(d));
    }
    if matches!(scene.flow, sandstir::scene::FlowSpec::Gridded { .. }) {
        let strain = if ts.max_gradient > 0.0 { num(1.0 / ts.max_gradient) } else { "-".into() };
        let _ = writeln!(
            o,
            "  1/|grad u| {strain:<12} strain time of the field (largest gradient entry at the nodes)"
        );
    }
    let _ = writeln!(
        o,
        "  1/lambda   {:<12} {}",
        opt(ts.tau_f()),
        if ts.tau_f().is_some() {
            "Lyapunov time of the flow (fit lambda T = 1.96 ln(3.35 alpha'))"
        } else {
            "Lyapunov time: no fit for this flow (`sandstir lyapunov SCENE` measures it)"
        }
    );
    let _ = writeln!(o, "  St         {:<12} Stokes number tau lambda", opt(ts.stokes()));
    let _ = writeln!(o, "  tau/tau_c  {:<12} collisions per drag time", opt(ts.tau_over_tau_c()));
    o.push_str("\ntime step\n");
    let _ = writeln!(o, "  dt         {:<12} {}", num(plan.dt), plan.dt_reason);
    let _ = writeln!(o, "  scheme     {:<12} {}", scheme, plan.scheme_reason);
    let _ = writeln!(o, "  steps      {:<12} to t_end = {}", plan.steps, num(scene.run.t_end));
    if let Some(p) = plan.collision_probability {
        let _ = writeln!(o, "  p/step     {:<12} collision probability per particle and step", num(p));
    }
    let _ = writeln!(
        o,
        "  records    every {} steps (t = {}), snapshots every {} steps (t = {})",
        plan.record_every,
        num(plan.record_every as f64 * plan.dt),
        plan.snapshot_every,
        num(plan.snapshot_every as f64 * plan.dt)
    );
    match (plan.steps_per_period, plan.record_phases()) {
        (Some(p), Some(m)) => {
            let _ = writeln!(
                o,
                "  phases     T = {p} steps; records at {m} fixed phase{} of the period",
                if m == 1 { "" } else { "s" }
            );
        }
        _ if plan.timescales.period.is_some() => {
            let _ = writeln!(o, "  phases     records drift against the flow period (not at fixed phases)");
        }
        _ => {}
    }
    // A gridded flow's field is held once beside the engine (docs/gridded.md).
    let field = match scene.flow_grid() {
        Ok(Some(g)) => format!(
            ", plus {} for the field (spline coefficients and cell polynomials)",
            bytes(g.bytes() as f64)
        ),
        _ => String::new(),
    };
    let _ = writeln!(
        o,
        "\nmemory       about {} for the engine (an upper estimate){field}; output file about {} \
         before compression",
        bytes(engine_bytes as f64),
        bytes(output_bytes(scene, plan))
    );
    o.push_str(&wrap("regime       ", &regime::describe(scene, plan)));
    if plan.warnings.is_empty() {
        o.push_str("warnings     none\n");
    } else {
        for w in &plan.warnings {
            o.push_str(&wrap("warning      ", w));
        }
    }
    Ok(o)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_well() {
        assert_eq!(num(0.1), "0.1");
        assert_eq!(num(10.0), "10");
        assert_eq!(num(1.0 / 3.0), "0.3333");
        assert_eq!(num(std::f64::consts::TAU), "6.283");
        assert_eq!(num(1e-5), "1.000e-5");
        assert_eq!(num(f64::INFINITY), "inf");
        assert_eq!(bytes(2048.0), "2.0 KiB");
        assert_eq!(num(5e-4), "0.0005");
        assert_eq!(wrap("ab ", "one two"), "ab one two\n");
        let long = wrap("x  ", &"word ".repeat(40));
        assert!(
            long.lines().all(|l| l.len() <= 100 && (l.starts_with("x  ") || l.starts_with("   "))),
            "{long}"
        );
    }
}
