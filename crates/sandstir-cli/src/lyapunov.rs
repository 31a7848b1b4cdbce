//! `sandstir lyapunov`: the largest Lyapunov exponent of a scene's free flight, measured by the
//! core's driver (`sandstir::analysis::lyapunov::scene`), the one `sandstir.lyapunov` calls.

use crate::cli::LyapunovArgs;
use crate::error::CliResult;
use crate::report::num;
use crate::scene_arg;
use sandstir::analysis::lyapunov::scene::{Request, scene_exponent};

/// Runs the measurement and words the result.
pub fn lyapunov(a: &LyapunovArgs) -> CliResult<String> {
    let (text, _) = scene_arg::scene_text(&a.scene.scene)?;
    // The free flight alone: the collision section is dropped before validation (a tracer
    // scene with collisions would otherwise be refused).
    let scene = scene_arg::build_edited(&text, &a.scene.set, a.scene.seed, |t| {
        t.remove("collisions");
    })
    .map_err(|e| e.context(&a.scene.scene))?;
    let req = Request {
        particles: a.particles,
        periods: a.periods,
        discard: a.discard,
        seed: a.scene.seed,
        dt: a.dt,
    };
    let e = scene_exponent(&scene, &req)?;
    let kind = if scene.drag.tau == 0.0 { "tracers" } else { "inertial particles (largest of 4)" };
    Ok(format!(
        "lambda     = {} +- {} per unit time ({kind}, {} initial conditions, {} periods after {})\n\
         lambda T   = {} +- {} (T = {})\n\
         1/lambda   = {}\n\
         dt         = {}\n",
        num(e.exponent),
        num(e.stderr),
        a.particles,
        a.periods,
        a.discard,
        num(e.exponent * e.period),
        num(e.stderr * e.period),
        num(e.period),
        num(1.0 / e.exponent),
        num(e.dt),
    ))
}
