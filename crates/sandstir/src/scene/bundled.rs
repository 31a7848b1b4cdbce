//! Scenes shipped with sandstir, usable by name (`paper/fig1b`): the eight panels of López &
//! Puglisi's figures 1 and 3 with the parameters of their captions (docs/model.md 8), and
//! Maxey–Riley particles beyond the paper (docs/model.md 1.7): bubbles and sand in the
//! cellular flow, sand settling through the sine flow; and a mixture of two grain sizes
//! (docs/model.md 3.8). The files
//! live in `crates/sandstir/scenes/` and are compiled into the library.

use super::{Scene, apply_override, parse_toml};
use crate::error::{Error, Result};

/// (name, TOML text) of every bundled scene, in name order (the CLI and Python list them so).
pub const BUNDLED: [(&str, &str); 12] = [
    ("maxey-riley/bubbles", include_str!("../../scenes/maxey-riley/bubbles.toml")),
    ("maxey-riley/sand", include_str!("../../scenes/maxey-riley/sand.toml")),
    ("maxey-riley/settling", include_str!("../../scenes/maxey-riley/settling.toml")),
    ("mixture/bidisperse", include_str!("../../scenes/mixture/bidisperse.toml")),
    ("paper/fig1a", include_str!("../../scenes/paper/fig1a.toml")),
    ("paper/fig1b", include_str!("../../scenes/paper/fig1b.toml")),
    ("paper/fig1c", include_str!("../../scenes/paper/fig1c.toml")),
    ("paper/fig1d", include_str!("../../scenes/paper/fig1d.toml")),
    ("paper/fig3a", include_str!("../../scenes/paper/fig3a.toml")),
    ("paper/fig3b", include_str!("../../scenes/paper/fig3b.toml")),
    ("paper/fig3c", include_str!("../../scenes/paper/fig3c.toml")),
    ("paper/fig3d", include_str!("../../scenes/paper/fig3d.toml")),
];

/// The TOML text of a bundled scene, or an error listing the names.
pub fn bundled_text(name: &str) -> Result<&'static str> {
    BUNDLED.iter().find(|(n, _)| *n == name).map(|(_, t)| *t).ok_or_else(|| {
        let names: Vec<&str> = BUNDLED.iter().map(|(n, _)| *n).collect();
        Error::Scene(format!("no bundled scene `{name}`; bundled scenes are: {}", names.join(", ")))
    })
}

/// A bundled scene, parsed and validated.
pub fn bundled(name: &str) -> Result<Scene> {
    Scene::from_toml(bundled_text(name)?)
}

/// The two scenes of the performance benchmarks (`BENCHMARKS.md`) at `n` particles, so that
/// `cargo bench`, the profiling example and the bench scripts time the same physics.
/// - `"paper"`: sine flow (alpha = 10, T = 10), tau = 0.1, ETD2, the paper's fixed-rate
///   collisions with tau_c = 20 dt (dt = 5e-4), r = 0.6.
/// - `"ntc"`: the setting of a standard DSMC benchmark. Elastic hard disks (Bird's NTC) at
///   rest: no flow, no drag, Maxwellian velocities at T = 1; about 15 particles per cell;
///   each particle colliding about once every 10 steps (nu dt = 0.1); and, as in a DSMC run,
///   cells about a third of the mean free path, so that a particle crosses about 0.3 of a
///   cell per step: dt = 0.3 s / v_mean, with s the cell side and v_mean = sqrt(pi T / 2).
pub fn benchmark_scene(kind: &str, n: usize) -> Result<Scene> {
    let mut t = match kind {
        "paper" => parse_toml(
            "[flow]\nkind = \"sine\"\nalpha = 10.0\nperiod = 10.0\n[drag]\ntau = 0.1\n\
             [collisions]\nmodel = \"paper\"\ntau_c = 0.01\nrestitution = 0.6\n\
             [run]\nt_end = 1.0\ndt = 0.0005\n",
        )?,
        "ntc" => {
            let cells = ((n as f64 / 15.0).sqrt().round() as usize).max(1);
            let dt = 0.3 / (cells as f64 * (std::f64::consts::PI / 2.0).sqrt());
            parse_toml(&format!(
                "[particles]\ninit = \"maxwell\"\n[flow]\nkind = \"still\"\n[drag]\ntau = inf\n\
                 [collisions]\nmodel = \"hard-disk\"\ntau_c = {tau_c:e}\ncells = {cells}\n\
                 [run]\nt_end = {t_end:e}\ndt = {dt:e}\n",
                tau_c = 10.0 * dt,
                t_end = 1e6 * dt,
            ))?
        }
        other => return Err(Error::Scene(format!("no benchmark scene `{other}`; there are: paper, ntc"))),
    };
    apply_override(&mut t, "particles.count", &n.to_string())?;
    Scene::from_table(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::CollisionSpec;

    #[test]
    fn every_bundled_scene_is_valid_and_plans() {
        for (name, _) in BUNDLED {
            let scene = bundled(name).expect("valid bundled scene");
            let sim = crate::sim::Simulation::new(scene).expect("plans");
            assert!(sim.plan().steps > 0, "{name}");
        }
        assert!(bundled("paper/fig9").expect_err("unknown").to_string().contains("paper/fig1a"));
    }

    /// The NTC benchmark scene is the setting it claims: 15 particles per cell, nu dt = 0.1
    /// and 0.3 cells per step at the mean speed (to the rounding of the cell count).
    #[test]
    fn benchmark_scenes_are_what_they_say() {
        let sc = benchmark_scene("ntc", 1_000_000).expect("scene");
        let sim = crate::sim::Simulation::new(sc.clone()).expect("plans");
        let cells = sim.plan().cells().expect("cells");
        assert_eq!(cells, 258);
        let per_cell = 1e6 / (cells * cells) as f64;
        assert!((per_cell - 15.0).abs() < 0.1, "{per_cell}");
        let dt = sim.plan().dt;
        let crossing = dt * (std::f64::consts::PI / 2.0).sqrt() * cells as f64;
        assert!((crossing - 0.3).abs() < 1e-9, "{crossing}");
        let CollisionSpec::HardDisk { tau_c: Some(tau_c), .. } = sc.collisions else { panic!("hard disks") };
        assert!((dt / tau_c - 0.1).abs() < 1e-12);
        assert!(benchmark_scene("paper", 1000).is_ok());
        assert!(benchmark_scene("bogus", 1000).expect_err("unknown").to_string().contains("paper, ntc"));
    }
}
