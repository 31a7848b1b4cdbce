//! The property the scene fuzz target checks, shared with the corpus replay test
//! (tests/physics/fuzz_corpus.rs): any text either fails to parse or validate with a message,
//! or builds a simulation of bounded memory that takes a few steps and leaves a valid state.

use sandstir::scene::Scene;
use sandstir::sim::Simulation;

/// Largest particle count the target simulates (larger scenes are parsed and validated only,
/// so that one input cannot take seconds or gigabytes).
const MAX_PARTICLES: usize = 2000;
/// Steps taken per accepted scene.
const STEPS: usize = 3;
/// Engine memory allowed per particle, plus a fixed allowance (cell grids of small scenes).
const BYTES_PER_PARTICLE: usize = 4096;
const BYTES_FIXED: usize = 64 << 20;

/// The whole check on one input (panics on a finding).
pub fn check(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let scene = match Scene::from_toml(text) {
        Ok(s) => s,
        Err(e) => {
            assert!(!e.to_string().is_empty(), "an error without a message");
            return;
        }
    };
    // A validated scene round-trips through its TOML form.
    let again = Scene::from_toml(&scene.to_toml()).expect("a valid scene's TOML parses again");
    assert_eq!(again.to_toml(), scene.to_toml(), "to_toml is not a fixed point");
    if scene.particles.count > MAX_PARTICLES {
        return;
    }
    let mut sim = match Simulation::new(scene) {
        Ok(s) => s,
        Err(e) => {
            assert!(!e.to_string().is_empty(), "an error without a message");
            return;
        }
    };
    let n = sim.particles().len();
    let bytes = sim.bytes();
    assert!(bytes <= BYTES_FIXED + BYTES_PER_PARTICLE * n, "engine holds {bytes} bytes for {n} particles");
    for _ in 0..STEPS {
        if sim.step().is_err() {
            return; // a typed stop (collapse diagnostic with on_collapse = "stop")
        }
    }
    let p = sim.particles();
    let l = p.length;
    for (&x, &y) in p.x.iter().zip(&p.y) {
        assert!(
            x.is_finite() && y.is_finite() && (0.0..l).contains(&x) && (0.0..l).contains(&y),
            "position ({x}, {y}) outside [0, {l})"
        );
    }
    for v in p.vx.iter().chain(&p.vy) {
        assert!(v.is_finite(), "velocity {v}");
    }
}
