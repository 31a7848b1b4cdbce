//! Scenes shipped with sandstir, usable by name (`paper/fig1b`): the eight panels of López &
//! Puglisi's figures 1 and 3 with the parameters of their captions (MODEL.md 8). The files
//! live in `crates/sandstir/scenes/` and are compiled into the library.

use super::Scene;
use crate::error::{Error, Result};

/// (name, TOML text) of every bundled scene.
pub const BUNDLED: [(&str, &str); 8] = [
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bundled_scene_is_valid_and_plans() {
        for (name, _) in BUNDLED {
            let scene = bundled(name).expect("valid bundled scene");
            let sim = crate::sim::Simulation::new(scene).expect("plans");
            assert!(sim.plan().steps > 0, "{name}");
        }
        assert!(bundled("paper/fig9").expect_err("unknown").to_string().contains("paper/fig1a"));
    }
}
