//! The initial state of a scene (docs/model.md Decision 5), and its temperature without the
//! state: the plan depends on the temperature of the state actually drawn, and `sandstir
//! check`, the sweeps and `sandstir.resolve` need that plan without allocating N particles.

use super::{engine, memory};
use crate::error::{Error, Result};
use crate::particles::Particles;
use crate::rng::{Purpose, stream};
use crate::scene::{Init, Plan, Scene};

/// Particles in each initialisation stream (fixed: the initial state never depends on threads).
const INIT_CHUNK: usize = 4096;

/// Calls `each(x, y, v)` for every particle of the initial state in order: uniform positions
/// and velocities from `particles.init` (`v` is unused for tracers, whose streams draw no
/// velocities). Stream (seed, Init, 0, chunk) serves particles chunk*4096 .. +4096.
fn draw(scene: &Scene, mut each: impl FnMut(f64, f64, [f64; 2])) -> Result<()> {
    let n = scene.particles.count;
    let l = scene.domain.length;
    let tracer = scene.tracers();
    let fluid = engine::fluid_state_fn(scene)?;
    let g = scene.forces.gravity();
    // Per species (one for a plain scene): the last slot + 1, tau, beta and the sd of a
    // velocity component in the "maxwell" state, sqrt(T / m). Particles are numbered species
    // by species (docs/model.md 3.8).
    let kinds: Vec<(usize, f64, f64, f64)> = if scene.is_mixture() {
        let mut end = 0;
        (0..scene.species.len())
            .map(|k| {
                let view = scene.species_scene(k);
                end += view.particles.count;
                let sd = (view.particles.temperature / scene.species[k].mass).sqrt();
                (end, view.drag.tau, view.drag.added_mass(), sd)
            })
            .collect()
    } else {
        vec![(n, scene.drag.tau, scene.drag.added_mass(), scene.particles.temperature.sqrt())]
    };
    let mut kind = 0;
    for chunk in 0..n.div_ceil(INIT_CHUNK) {
        let mut r = stream(scene.run.seed, Purpose::Init, 0, chunk as u64);
        for i in chunk * INIT_CHUNK..((chunk + 1) * INIT_CHUNK).min(n) {
            while i >= kinds[kind].0 {
                kind += 1;
            }
            let (_, tau, beta, sd) = kinds[kind];
            let x = l * r.uniform();
            let y = l * r.uniform();
            let v = if tracer {
                [0.0, 0.0]
            } else {
                match scene.particles.init {
                    Init::Fluid => fluid(x, y).0,
                    Init::SlowManifold => {
                        // v = u + tau ((beta - 1) Du/Dt + (1 - beta) g), docs/model.md 1.7.
                        let (u, a) = fluid(x, y);
                        let s = |i: usize| tau * ((beta - 1.0) * a[i] + (1.0 - beta) * g[i]);
                        [u[0] + s(0), u[1] + s(1)]
                    }
                    Init::Rest => [0.0, 0.0],
                    Init::Maxwell => [sd * r.normal(), sd * r.normal()],
                }
            };
            // x = L can come out of l * uniform by rounding: it wraps to 0.
            each(if x < l { x } else { 0.0 }, if y < l { y } else { 0.0 }, v);
        }
    }
    Ok(())
}

/// Draws the scene's initial state (docs/model.md Decision 5). Refuses, before allocating, a
/// scene whose state does not fit in the memory available.
pub fn initial_state(scene: &Scene) -> Result<Particles> {
    memory::check(scene)?;
    let n = scene.particles.count;
    let tracer = scene.tracers();
    let mut p = Particles {
        length: scene.domain.length,
        x: Vec::new(),
        y: Vec::new(),
        vx: Vec::new(),
        vy: Vec::new(),
        id: (0..n as u32).collect(),
        last_collision: Vec::new(),
    };
    let bytes = n.saturating_mul(if tracer { 16 } else { 32 });
    p.x.try_reserve_exact(n).map_err(|_| {
        Error::param(
            "particles.count",
            n,
            format!("needs {bytes} bytes of state, more than can be allocated"),
        )
    })?;
    p.y.try_reserve_exact(n)
        .map_err(|_| Error::param("particles.count", n, "state too large to allocate"))?;
    if !tracer {
        p.vx.try_reserve_exact(n)
            .map_err(|_| Error::param("particles.count", n, "state too large to allocate"))?;
        p.vy.try_reserve_exact(n)
            .map_err(|_| Error::param("particles.count", n, "state too large to allocate"))?;
    }
    draw(scene, |x, y, v| {
        p.x.push(x);
        p.y.push(y);
        if !tracer {
            p.vx.push(v[0]);
            p.vy.push(v[1]);
        }
    })?;
    Ok(p)
}

/// The granular temperature of the initial state, `initial_state(scene)?.temperature()` bit for
/// bit, in O(1) memory: the state is drawn twice, once for the mean velocity and once for the
/// spread about it, with the sums in the same order as [`Particles::temperature`].
pub fn initial_temperature(scene: &Scene) -> Result<f64> {
    let n = scene.particles.count;
    if n == 0 || scene.tracers() || scene.particles.init == Init::Rest {
        // No velocities, or all zero: Particles::temperature gives exactly 0.
        return Ok(0.0);
    }
    let (mut px, mut py) = (0.0, 0.0);
    draw(scene, |_, _, v| {
        px += v[0];
        py += v[1];
    })?;
    let (mx, my) = (px / n as f64, py / n as f64);
    let mut s = 0.0;
    draw(scene, |_, _, v| s += (v[0] - mx).powi(2) + (v[1] - my).powi(2))?;
    Ok(0.5 * s / n as f64)
}

/// The plan that `Simulation::new(scene)` runs with, derived without building the state (the
/// plan depends on the initial temperature, see [`initial_temperature`]).
pub fn plan_of(scene: &Scene) -> Result<Plan> {
    scene.validate()?;
    Plan::new(scene, initial_temperature(scene)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_temperature_without_the_state_is_the_states_bit_for_bit() {
        for name in ["paper/fig1a", "paper/fig1c", "paper/fig3c"] {
            let mut scene = crate::scene::bundled(name).expect("bundled");
            for init in [Init::Fluid, Init::Maxwell, Init::Rest] {
                scene.particles.init = init;
                scene.particles.count = 9000; // more than two init chunks, the last one partial
                let drawn = initial_state(&scene).expect("fits").temperature();
                assert_eq!(
                    initial_temperature(&scene).unwrap().to_bits(),
                    drawn.to_bits(),
                    "{name} {init:?}"
                );
            }
        }
    }

    #[test]
    fn the_plan_without_the_state_is_the_simulations() {
        for (name, _) in crate::scene::BUNDLED {
            let scene = crate::scene::bundled(name).expect("bundled");
            let sim = crate::sim::Simulation::new(scene.clone()).expect("builds");
            assert_eq!(&plan_of(&scene).expect("plans"), sim.plan(), "{name}");
        }
    }
}
