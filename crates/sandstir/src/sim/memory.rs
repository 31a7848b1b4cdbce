//! What a scene's state and engine buffers take in memory, and the refusal of a scene that
//! does not fit, before anything is allocated (an allocation beyond the machine's memory would
//! otherwise be overcommitted and end with the kernel's OOM killer, or abort an interpreter).

use crate::error::{Error, Result};
use crate::scene::{CollisionSpec, Scene};

/// Upper estimate of the engine's bytes per particle for `scene`, from the measured footprints
/// (README, "Performance and memory"): positions and identity (20), velocities (16, not for
/// tracers), the TC model's collision times (8), the paper's cell index and reorder key (20)
/// or NTC's (12); plus 8 of slack for per-cell tables and the initial state's transients.
pub fn bytes_per_particle(scene: &Scene) -> u64 {
    let mut b = 20 + 8;
    if !scene.tracers() {
        b += 16;
    }
    if scene.collisions.inelastic().is_some_and(|c| c.tc.is_some()) {
        b += 8;
    }
    b += match scene.collisions {
        CollisionSpec::None {} => 0,
        CollisionSpec::FixedRate { .. } => 20,
        CollisionSpec::HardDisk { .. } | CollisionSpec::Maxwell { .. } => 12,
    };
    if scene.is_mixture() && scene.has_collisions() {
        // The species of each slot (1) and the reorder's permutation and its inverse (8).
        b += 9;
    }
    b
}

/// Bytes the scene needs: particles times [`bytes_per_particle`].
pub fn bytes_needed(scene: &Scene) -> u64 {
    (scene.particles.count as u64).saturating_mul(bytes_per_particle(scene))
}

/// `MemAvailable` from /proc/meminfo (Linux), in bytes; `None` where it cannot be read.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// Refuses a scene whose state and buffers exceed the memory available now, with both numbers.
pub fn check(scene: &Scene) -> Result<()> {
    let need = bytes_needed(scene);
    match available_memory() {
        Some(avail) if need > avail => Err(Error::param(
            "particles.count",
            scene.particles.count,
            format!(
                "the state and engine buffers need about {} ({} bytes per particle), but only {} \
                 of memory are available",
                gib(need),
                bytes_per_particle(scene),
                gib(avail)
            ),
        )),
        _ => Ok(()),
    }
}

fn gib(b: u64) -> String {
    format!("{:.1} GiB", b as f64 / (1u64 << 30) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scene_beyond_any_memory_is_refused_before_allocating() {
        // 4e9 particles (close to the u32 id limit) need some 256 GB: more than this project's
        // machines have (24 GiB). The refusal comes from the estimate alone; Simulation::new
        // would otherwise reserve the columns.
        let mut scene = crate::scene::bundled("paper/fig1c").expect("bundled");
        scene.particles.count = 4_000_000_000;
        match available_memory() {
            None => return eprintln!("no /proc/meminfo here: the allocator refuses instead"),
            Some(a) if a >= bytes_needed(&scene) => return eprintln!("this machine has {a} bytes free"),
            Some(_) => {}
        }
        let e = crate::sim::Simulation::new(scene).expect_err("refused");
        let msg = e.to_string();
        assert!(msg.starts_with("particles.count = 4000000000") && msg.contains("GiB"), "{msg}");
    }

    #[test]
    fn the_estimate_follows_what_the_scene_models() {
        let base = crate::scene::bundled("paper/fig1a").expect("bundled");
        let mut tracer = base.clone();
        tracer.drag.tau = 0.0;
        let paper = crate::scene::bundled("paper/fig1c").expect("bundled");
        assert!(bytes_per_particle(&tracer) < bytes_per_particle(&base));
        assert!(bytes_per_particle(&base) < bytes_per_particle(&paper));
    }
}
