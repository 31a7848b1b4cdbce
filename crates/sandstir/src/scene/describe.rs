//! One description of a scene, in words and numbers: the lines that `sandstir check` and
//! `sandstir info` print, that run files store as attributes, and that `repr(Simulation)` shows.
//! Collision models and flows are described here and nowhere else.

use super::{Auto, CollisionSpec, FlowSpec, Plan, Scene};
use crate::flow::Amplitude;
use crate::flow::gridded::{Interpolation, TimeInterpolation};

/// A number with about four significant digits, without trailing noise.
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-4..1e6).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_owned() } else { s }
    } else {
        format!("{x:.3e}")
    }
}

/// One line describing the flow.
pub fn flow_line(scene: &Scene, plan: &Plan) -> String {
    match &scene.flow {
        FlowSpec::Sine { alpha, period, amplitude } => format!(
            "sine, alpha = {}, period T = {}, amplitude = \"{}\" (U = {})",
            num(*alpha),
            num(*period),
            match amplitude {
                Amplitude::Paper => "paper",
                Amplitude::Displacement => "displacement",
            },
            num(plan.timescales.max_speed)
        ),
        FlowSpec::Cellular { speed, cells, oscillation, omega } => format!(
            "cellular, U = {}, {cells} x {cells} cells, oscillation b = {}, omega = {}",
            num(*speed),
            num(*oscillation),
            num(*omega)
        ),
        FlowSpec::Still {} => "still (fluid at rest)".into(),
        FlowSpec::Uniform { velocity } => {
            format!("uniform, u = ({}, {})", num(velocity[0]), num(velocity[1]))
        }
        FlowSpec::Gridded { .. } => gridded_line(scene, plan),
    }
}

/// A gridded flow: its source, grid, frames and interpolation, and the scales the plan took
/// from it.
fn gridded_line(scene: &Scene, plan: &Plan) -> String {
    let FlowSpec::Gridded { file, interpolation, time_interpolation, period, .. } = &scene.flow else {
        return String::new();
    };
    let Ok(Some(g)) = scene.flow_grid() else {
        return format!("gridded, {file} (not readable)");
    };
    let (nx, ny) = g.shape();
    let what = match (g.from_streamfunction(), interpolation) {
        (true, _) => "streamfunction, bicubic spline (divergence-free)",
        (false, Interpolation::Spline) => "velocity, bicubic spline",
        (false, Interpolation::Linear) => "velocity, bilinear (C0)",
    };
    let frames = match (g.frames(), plan.timescales.frame_interval, period) {
        (1, _, _) => "steady".to_owned(),
        (n, Some(d), Some(p)) => format!(
            "{n} frames, shortest interval {}, periodic with period {}, {} in time",
            num(d),
            num(*p),
            time_name(*time_interpolation)
        ),
        (n, d, None) => format!(
            "{n} frames to t = {}, shortest interval {}, {} in time",
            num(g.time_span()),
            d.map(num).unwrap_or_default(),
            time_name(*time_interpolation)
        ),
        (n, None, Some(_)) => format!("{n} frames"),
    };
    format!(
        "gridded, {} ({nx} x {ny} nodes, {what}; {frames}), max |u| = {}, max |grad u| = {}, checksum {}",
        g.source(),
        num(plan.timescales.max_speed),
        num(plan.timescales.max_gradient),
        g.checksum()
    )
}

fn time_name(t: TimeInterpolation) -> &'static str {
    match t {
        TimeInterpolation::Linear => "linear",
        TimeInterpolation::Hermite => "cubic Hermite",
    }
}

/// One line per species of a mixture (docs/model.md 3.8): its name, count, tau, beta, mass,
/// and where the scene gives them its diameter and restitution row; empty for one species.
pub fn species_lines(scene: &Scene, plan: &Plan) -> Vec<String> {
    let mut first = 0;
    scene
        .species
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let view = scene.species_scene(k);
            let ids = format!("ids {}..{}", first, first + s.count - 1);
            first += s.count;
            let mut line = format!(
                "{}: N = {} ({ids}), tau = {}, beta = {}, m = {}",
                s.name,
                s.count,
                num(view.drag.tau),
                num(view.drag.added_mass()),
                num(s.mass)
            );
            if let Some(d) = s.diameter.or(plan.diameter()) {
                line.push_str(&format!(", d = {}", num(d)));
            }
            if let Some(row) = &s.restitution {
                let r: Vec<String> = row.iter().map(|r| num(*r)).collect();
                line.push_str(&format!(", r = [{}]", r.join(", ")));
            }
            line
        })
        .collect()
}

/// One line on the forces beyond Stokes drag (added mass, gravity), or `None` for heavy
/// grains without gravity, the paper's model.
pub fn forces_line(scene: &Scene) -> Option<String> {
    let d = &scene.drag;
    let beta = d.added_mass();
    let g = scene.forces.gravity();
    if beta == 0.0 && g == [0.0; 2] {
        return None;
    }
    let mut parts = Vec::new();
    if beta != 0.0 || d.beta.is_some() || d.density_ratio.is_some() {
        let kind = if beta == 0.0 {
            "heavy grains"
        } else if beta < 1.0 {
            "heavier than the fluid"
        } else if beta == 1.0 {
            "neutrally buoyant"
        } else {
            "lighter than the fluid"
        };
        let ratio = match d.density_ratio {
            Some(r) => format!(" from rho_p/rho_f = {}", num(r)),
            None => String::new(),
        };
        parts.push(format!("added mass beta = {}{ratio} ({kind})", num(beta)));
    }
    if g != [0.0; 2] {
        let settle = if d.tau.is_finite() {
            let v = d.tau * (1.0 - beta) * g[0].hypot(g[1]);
            format!(", settling speed tau |1 - beta| |g| = {}", num(v.abs()))
        } else {
            ", free fall".to_owned()
        };
        parts.push(format!("gravity g = ({}, {}){settle}", num(g[0]), num(g[1])));
    }
    Some(parts.join("; "))
}

/// One line describing the collision model and its derived constants.
pub fn collisions_line(scene: &Scene, plan: &Plan) -> String {
    let auto = |a: bool| if a { " (auto)" } else { "" };
    match &scene.collisions {
        CollisionSpec::None {} => "none".into(),
        CollisionSpec::FixedRate { tau_c, restitution, radius, .. } => format!(
            "paper (fixed-rate neighbourhood), tau_c = {}, r = {}, R = {}{}",
            num(*tau_c),
            num(*restitution),
            num(plan.radius().unwrap_or(f64::NAN)),
            auto(matches!(radius, Auto::Auto(_)))
        ),
        CollisionSpec::HardDisk { restitution, cells, .. } => format!(
            "hard-disk (Bird NTC), diameter = {}, r = {}, {} cells per side{}{}{}",
            num(plan.diameter().unwrap_or(f64::NAN)),
            num(*restitution),
            plan.cells().unwrap_or(0),
            auto(matches!(cells, Auto::Auto(_))),
            repeat(plan),
            plan.reference_temperature().map(|t| format!(", reference T = {}", num(t))).unwrap_or_default()
        ),
        CollisionSpec::Maxwell { tau_c, restitution, cells, .. } => format!(
            "maxwell (NTC, rate independent of |g|), tau_c = {}, r = {}, {} cells per side{}{}",
            num(*tau_c),
            num(*restitution),
            plan.cells().unwrap_or(0),
            auto(matches!(cells, Auto::Auto(_))),
            repeat(plan)
        ),
    }
}

/// ", repeat index 0.01" for NTC cells of a moving gas (docs/model.md 3.5).
fn repeat(plan: &Plan) -> String {
    plan.repeat_index().map(|r| format!(", repeat index {r:.3}")).unwrap_or_default()
}

/// The flow in a few words and its parameters, for one-line summaries such as `repr`.
pub fn flow_brief(scene: &Scene) -> String {
    match &scene.flow {
        FlowSpec::Sine { alpha, period, .. } => format!("sine(alpha={}, T={})", num(*alpha), num(*period)),
        FlowSpec::Cellular { speed, cells, oscillation, omega } => format!(
            "cellular(U={}, cells={cells}, b={}, omega={})",
            num(*speed),
            num(*oscillation),
            num(*omega)
        ),
        FlowSpec::Still {} => "still".into(),
        FlowSpec::Uniform { velocity } => format!("uniform({}, {})", num(velocity[0]), num(velocity[1])),
        FlowSpec::Gridded { file, checksum, .. } if file.is_empty() => {
            format!("gridded(arrays {})", checksum.as_deref().unwrap_or(""))
        }
        FlowSpec::Gridded { file, .. } => {
            let name = std::path::Path::new(file).file_name().map(|f| f.to_string_lossy().into_owned());
            format!("gridded({})", name.unwrap_or_else(|| file.clone()))
        }
    }
}

/// The collision model in a few words with tau_c and r, for one-line summaries.
pub fn collisions_brief(scene: &Scene, plan: &Plan) -> String {
    let tau_c = plan.timescales.tau_c.map(num).unwrap_or_else(|| "-".into());
    match (&scene.collisions, scene.collisions.inelastic()) {
        (CollisionSpec::None {}, _) | (_, None) => "none".into(),
        (spec, Some(c)) => {
            let model = match spec {
                CollisionSpec::FixedRate { .. } => "paper",
                CollisionSpec::HardDisk { .. } => "hard-disk",
                CollisionSpec::Maxwell { .. } => "maxwell",
                CollisionSpec::None {} => unreachable!("handled above"),
            };
            format!("{model}(tau_c={tau_c}, r={})", num(c.restitution))
        }
    }
}

/// One line: N, dt, flow, drag, collisions and the dimensionless numbers (`repr` of a
/// simulation or a resolved scene in Python).
pub fn brief(scene: &Scene, plan: &Plan) -> String {
    let ts = &plan.timescales;
    let opt = |v: Option<f64>| v.map(num).unwrap_or_else(|| "-".into());
    // Added mass and gravity only when the scene has them, so heavy grains read as before.
    let mut forces = String::new();
    let (beta, g) = (scene.drag.added_mass(), scene.forces.gravity());
    if beta != 0.0 {
        forces.push_str(&format!(", beta={}", num(beta)));
    }
    if g != [0.0; 2] {
        forces.push_str(&format!(", g=({}, {})", num(g[0]), num(g[1])));
    }
    if scene.is_mixture() {
        let names: Vec<&str> = scene.species.iter().map(|s| s.name.as_str()).collect();
        forces.push_str(&format!(", species=[{}]", names.join(", ")));
    }
    format!(
        "N={}, dt={}, flow={}, tau={}{forces}, collisions={}; tau_f={}, St={}, tau/tau_c={}",
        scene.particles.count,
        num(plan.dt),
        flow_brief(scene),
        num(ts.tau),
        collisions_brief(scene, plan),
        opt(ts.tau_f()),
        opt(ts.stokes()),
        opt(ts.tau_over_tau_c()),
    )
}
