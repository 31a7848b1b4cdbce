//! The monomorphised step: `Engine<F>` for each flow type, behind one object-safe trait so
//! that [`super::Simulation`] holds any of them.

use crate::collide::fixed_rate::{FixedRate, FixedRateParams};
use crate::collide::mixture::Mix;
use crate::collide::ntc::{Kernel, Ntc, NtcParams};
use crate::collide::{CollisionStats, Restitution};
use crate::error::Result;
use crate::flight::{self, Drag, Scheme};
use crate::flow::{Cellular, Field, Flow, GriddedK, MaxeyRiley, Sine, Still, Uniform};
use crate::particles::Particles;
use crate::scene::{CollisionPlan, FlowSpec, Plan, Scene};

/// One engine step, whatever the flow.
pub(crate) trait Stepper: Send + Sync + std::fmt::Debug {
    /// Free flight over [t0, t0 + dt], then the collision step.
    fn step(&mut self, p: &mut Particles, t0: f64, dt: f64, step: u64, seed: u64) -> CollisionStats;
    /// Fluid velocity at (x, y) and time t, in the phase of a switching flow that holds at
    /// `phase_time` (t itself, or a time just before t for the phase that ends at t).
    fn fluid_velocity(&self, x: f64, y: f64, t: f64, phase_time: f64) -> [f64; 2];
    /// The slot ranges of `n` particles and whether their velocities jump at the flow's
    /// switches (added mass in a switching flow): then a state at a switch holds the velocity
    /// just after it. One range for a scene of one kind, one per species of a mixture.
    fn kicks(&self, n: usize) -> Vec<(std::ops::Range<usize>, bool)>;
    /// Whether the collision model resolves neighbourhoods finer than the box (for the
    /// crowding diagnostic).
    fn resolves_neighbourhoods(&self) -> bool;
    /// Work-buffer memory, in bytes.
    fn bytes(&self) -> usize;
    /// A deep copy.
    fn clone_box(&self) -> Box<dyn Stepper>;
    /// [`Stepper::step`] without the cell counting fused into the flight (the reference the
    /// fused path is tested against).
    #[cfg(test)]
    fn step_unfused(&mut self, p: &mut Particles, t0: f64, dt: f64, step: u64, seed: u64) -> CollisionStats;
}

#[derive(Clone, Debug)]
enum Collider {
    None,
    FixedRate(Box<FixedRate>),
    Ntc(Box<Ntc>),
}

impl Collider {
    /// Whether the model resolves neighbourhoods finer than the box.
    fn resolves_neighbourhoods(&self) -> bool {
        match self {
            Collider::None => false,
            Collider::FixedRate(c) => c.grid().n() >= 3,
            Collider::Ntc(c) => c.grid().n() > 1,
        }
    }
    /// Work-buffer memory, in bytes.
    fn bytes(&self) -> usize {
        match self {
            Collider::None => 0,
            Collider::FixedRate(c) => c.bytes(),
            Collider::Ntc(c) => c.bytes(),
        }
    }
}

#[derive(Clone, Debug)]
struct Engine<F: Flow + Clone + std::fmt::Debug> {
    flow: F,
    drag: Drag,
    scheme: Scheme,
    collider: Collider,
}

impl<F: Flow + Clone + std::fmt::Debug + 'static> Stepper for Engine<F> {
    fn step(&mut self, p: &mut Particles, t0: f64, dt: f64, step: u64, seed: u64) -> CollisionStats {
        let t1 = t0 + dt;
        if let Collider::FixedRate(c) = &mut self.collider
            && !c.idle(p.len(), dt)
        {
            // The cell index is counted inside the flight, block by block while the new
            // positions are in cache.
            {
                let counter = c.counter(p.len());
                flight::advance_with(p, &self.flow, t0, dt, self.drag, self.scheme, true, &counter);
            }
            return c.step_counted(p, dt, t1, step, seed);
        }
        if let Collider::Ntc(c) = &mut self.collider {
            {
                let counter = c.counter(p.len());
                flight::advance_with(p, &self.flow, t0, dt, self.drag, self.scheme, true, &counter);
            }
            return c.step_counted(p, dt, t1, step, seed);
        }
        flight::advance(p, &self.flow, t0, dt, self.drag, self.scheme, true);
        match &mut self.collider {
            Collider::None => CollisionStats::default(),
            Collider::FixedRate(c) => c.step(p, dt, t1, step, seed),
            Collider::Ntc(c) => c.step(p, dt, t1, step, seed),
        }
    }
    fn fluid_velocity(&self, x: f64, y: f64, t: f64, phase_time: f64) -> [f64; 2] {
        self.flow.field(t, phase_time).fluid_velocity(x, y)
    }
    fn kicks(&self, n: usize) -> Vec<(std::ops::Range<usize>, bool)> {
        let kicks = self.flow.added_mass() != 0.0
            && matches!(self.drag, Drag::Stokes(_))
            && self.flow.jump(0.0).is_some();
        vec![(0..n, kicks)]
    }
    fn resolves_neighbourhoods(&self) -> bool {
        self.collider.resolves_neighbourhoods()
    }
    fn bytes(&self) -> usize {
        self.collider.bytes()
    }
    fn clone_box(&self) -> Box<dyn Stepper> {
        Box::new(self.clone())
    }
    #[cfg(test)]
    fn step_unfused(&mut self, p: &mut Particles, t0: f64, dt: f64, step: u64, seed: u64) -> CollisionStats {
        flight::advance(p, &self.flow, t0, dt, self.drag, self.scheme, true);
        match &mut self.collider {
            Collider::None => CollisionStats::default(),
            Collider::FixedRate(c) => c.step(p, dt, t0 + dt, step, seed),
            Collider::Ntc(c) => c.step(p, dt, t0 + dt, step, seed),
        }
    }
}

/// One species' free flight in a mixture, monomorphised for its flow: the bare flow, or the
/// Maxey–Riley target of that species' tau and beta.
trait SpeciesFlight: Send + Sync + std::fmt::Debug {
    /// Flies the slots `range` over [t0, t0 + dt].
    fn fly(&self, p: &mut Particles, range: std::ops::Range<usize>, t0: f64, dt: f64);
    /// The fluid velocity, as [`Stepper::fluid_velocity`].
    fn fluid_velocity(&self, x: f64, y: f64, t: f64, phase_time: f64) -> [f64; 2];
    /// Whether this species' velocities jump at the flow's switches.
    fn kicks(&self) -> bool;
    /// A deep copy.
    fn clone_box(&self) -> Box<dyn SpeciesFlight>;
}

#[derive(Clone, Debug)]
struct Flyer<F: Flow + Clone + std::fmt::Debug> {
    flow: F,
    drag: Drag,
    scheme: Scheme,
}

impl<F: Flow + Clone + std::fmt::Debug + 'static> SpeciesFlight for Flyer<F> {
    fn fly(&self, p: &mut Particles, range: std::ops::Range<usize>, t0: f64, dt: f64) {
        flight::advance_slots(p, range, &self.flow, t0, dt, self.drag, self.scheme, true, &flight::NoHook);
    }
    fn fluid_velocity(&self, x: f64, y: f64, t: f64, phase_time: f64) -> [f64; 2] {
        self.flow.field(t, phase_time).fluid_velocity(x, y)
    }
    fn kicks(&self) -> bool {
        self.flow.added_mass() != 0.0 && matches!(self.drag, Drag::Stokes(_)) && self.flow.jump(0.0).is_some()
    }
    fn clone_box(&self) -> Box<dyn SpeciesFlight> {
        Box::new(self.clone())
    }
}

/// The step of a mixture (docs/model.md 3.8): each species flies its own contiguous slots with
/// its own tau and beta, then one collision step over all particles. The cell index is built
/// in a pass of its own (the fused counting of [`Engine`] assumes one flight over all slots).
#[derive(Debug)]
struct Mixture {
    flights: Vec<(std::ops::Range<usize>, Box<dyn SpeciesFlight>)>,
    collider: Collider,
}

impl Stepper for Mixture {
    fn step(&mut self, p: &mut Particles, t0: f64, dt: f64, step: u64, seed: u64) -> CollisionStats {
        for (range, f) in &self.flights {
            f.fly(p, range.clone(), t0, dt);
        }
        let t1 = t0 + dt;
        match &mut self.collider {
            Collider::None => CollisionStats::default(),
            Collider::FixedRate(c) => c.step(p, dt, t1, step, seed),
            Collider::Ntc(c) => c.step(p, dt, t1, step, seed),
        }
    }
    fn fluid_velocity(&self, x: f64, y: f64, t: f64, phase_time: f64) -> [f64; 2] {
        self.flights[0].1.fluid_velocity(x, y, t, phase_time)
    }
    fn kicks(&self, _n: usize) -> Vec<(std::ops::Range<usize>, bool)> {
        self.flights.iter().map(|(r, f)| (r.clone(), f.kicks())).collect()
    }
    fn resolves_neighbourhoods(&self) -> bool {
        self.collider.resolves_neighbourhoods()
    }
    fn bytes(&self) -> usize {
        self.collider.bytes()
    }
    fn clone_box(&self) -> Box<dyn Stepper> {
        Box::new(Mixture {
            flights: self.flights.iter().map(|(r, f)| (r.clone(), f.clone_box())).collect(),
            collider: self.collider.clone(),
        })
    }
    #[cfg(test)]
    fn step_unfused(&mut self, p: &mut Particles, t0: f64, dt: f64, step: u64, seed: u64) -> CollisionStats {
        self.step(p, t0, dt, step, seed)
    }
}

/// The pair tables of a mixture's collisions: masses, the restitution r_ab (the species'
/// rows, else `collisions.restitution`) and, for hard disks, each species' diameter (its own,
/// else the model's).
fn mixture_tables(scene: &Scene, plan: &Plan, r: f64) -> Mix {
    let sp = &scene.species;
    let counts: Vec<usize> = sp.iter().map(|s| s.count).collect();
    let masses: Vec<f64> = sp.iter().map(|s| s.mass).collect();
    let pair = |a: usize, b: usize| {
        let row = |i: usize, j: usize| sp[i].restitution.as_ref().map(|v| v[j]);
        row(a, b).or(row(b, a)).unwrap_or(r)
    };
    let restitution: Vec<Vec<f64>> =
        (0..sp.len()).map(|a| (0..sp.len()).map(|b| pair(a, b)).collect()).collect();
    let diameters: Option<Vec<f64>> =
        plan.diameter().map(|d| sp.iter().map(|s| s.diameter.unwrap_or(d)).collect());
    Mix::new(&counts, &masses, &restitution, diameters.as_deref())
}

/// The scene's flow as its concrete type (for drivers generic over the flow).
pub(crate) fn make_flow(scene: &Scene) -> Result<AnyFlow> {
    let l = scene.domain.length;
    if let Some(grid) = scene.flow_grid()? {
        // The fewest frames per evaluation that the grid's blends need.
        return Ok(match grid.terms() {
            1 => AnyFlow::Gridded1(GriddedK::new(grid)),
            2 => AnyFlow::Gridded2(GriddedK::new(grid)),
            _ => AnyFlow::Gridded4(GriddedK::new(grid)),
        });
    }
    Ok(match &scene.flow {
        FlowSpec::Sine { alpha, period, amplitude } => {
            AnyFlow::Sine(Sine::new(*alpha, *period, l, *amplitude))
        }
        FlowSpec::Cellular { speed, cells, oscillation, omega } => AnyFlow::Cellular(Cellular {
            speed: *speed,
            cells: *cells,
            oscillation: *oscillation,
            omega: *omega,
            length: l,
        }),
        FlowSpec::Still {} => AnyFlow::Still(Still),
        FlowSpec::Uniform { velocity } => AnyFlow::Uniform(Uniform { velocity: *velocity }),
        FlowSpec::Gridded { .. } => unreachable!("a gridded flow has a grid (returned above)"),
    })
}

/// Any of the core's flows.
pub(crate) enum AnyFlow {
    Sine(Sine),
    Cellular(Cellular),
    Still(Still),
    Uniform(Uniform),
    Gridded1(GriddedK<1>),
    Gridded2(GriddedK<2>),
    Gridded4(GriddedK<4>),
}

/// Runs `$body` with `$f` bound to the scene's flow as its concrete type: the bare flow, or,
/// when the particles feel added mass or gravity ([`Scene::maxey_riley`]), the flow wrapped in
/// [`MaxeyRiley`]. One arm per flow type, monomorphised.
macro_rules! with_flow {
    ($scene:expr, |$f:ident| $body:expr) => {{
        let scene: &Scene = $scene;
        let (tau, beta, g) = (scene.drag.tau, scene.drag.added_mass(), scene.forces.gravity());
        macro_rules! arm {
            ($flow:expr) => {
                if scene.maxey_riley() {
                    let $f = MaxeyRiley::new($flow, tau, beta, g);
                    $body
                } else {
                    let $f = $flow;
                    $body
                }
            };
        }
        match make_flow(scene)? {
            AnyFlow::Sine(flow) => arm!(flow),
            AnyFlow::Cellular(flow) => arm!(flow),
            AnyFlow::Still(flow) => arm!(flow),
            AnyFlow::Uniform(flow) => arm!(flow),
            AnyFlow::Gridded1(flow) => arm!(flow),
            AnyFlow::Gridded2(flow) => arm!(flow),
            AnyFlow::Gridded4(flow) => arm!(flow),
        }
    }};
}
pub(crate) use with_flow;

/// The fluid velocity and Du/Dt at a point.
pub(crate) type FluidState = Box<dyn Fn(f64, f64) -> ([f64; 2], [f64; 2])>;

/// The fluid velocity and Du/Dt at t = 0 (in the first step's phase), for initial states.
pub(crate) fn fluid_state_fn(scene: &Scene) -> Result<FluidState> {
    Ok(match make_flow(scene)? {
        AnyFlow::Sine(f) => Box::new(move |x, y| f.field(0.0, 0.0).velocity_and_acceleration(x, y)),
        AnyFlow::Cellular(f) => Box::new(move |x, y| f.field(0.0, 0.0).velocity_and_acceleration(x, y)),
        AnyFlow::Still(_) => Box::new(|_, _| ([0.0, 0.0], [0.0, 0.0])),
        AnyFlow::Uniform(f) => Box::new(move |_, _| (f.velocity, [0.0, 0.0])),
        AnyFlow::Gridded1(f) => {
            let field = f.field(0.0, 0.0);
            Box::new(move |x, y| field.velocity_and_acceleration(x, y))
        }
        AnyFlow::Gridded2(f) => {
            let field = f.field(0.0, 0.0);
            Box::new(move |x, y| field.velocity_and_acceleration(x, y))
        }
        AnyFlow::Gridded4(f) => {
            let field = f.field(0.0, 0.0);
            Box::new(move |x, y| field.velocity_and_acceleration(x, y))
        }
    })
}

/// Builds the engine for a validated scene and its plan.
pub(crate) fn build(scene: &Scene, plan: &Plan) -> Result<Box<dyn Stepper>> {
    let l = scene.domain.length;
    let n = scene.particles.count;
    // The shared law once; each model adds its own constants.
    let collider = match plan.inelastic.map(|c| (Restitution { r: c.restitution, tc: c.tc }, c.normal)) {
        None => Collider::None,
        Some((restitution, normal)) => match plan.collisions {
            CollisionPlan::None => Collider::None,
            CollisionPlan::FixedRate { tau_c, radius } => {
                let params = FixedRateParams { tau_c, radius, restitution, normal };
                Collider::FixedRate(Box::new(FixedRate::new(params, l, n)))
            }
            CollisionPlan::HardDisk { diameter, cells, .. } => {
                let kernel = Kernel::HardDisk { diameter };
                Collider::Ntc(Box::new(Ntc::new(NtcParams { kernel, restitution, normal, cells }, l)))
            }
            CollisionPlan::Maxwell { k, cells, .. } => {
                let kernel = Kernel::Maxwell { k };
                Collider::Ntc(Box::new(Ntc::new(NtcParams { kernel, restitution, normal, cells }, l)))
            }
        },
    };
    let scheme = plan.scheme;
    if scene.is_mixture() {
        let r = plan.inelastic.map_or(1.0, |c| c.restitution);
        let collider = match collider {
            Collider::None => Collider::None,
            Collider::FixedRate(c) => {
                Collider::FixedRate(Box::new(c.with_mixture(mixture_tables(scene, plan, r))))
            }
            Collider::Ntc(c) => Collider::Ntc(Box::new(c.with_mixture(mixture_tables(scene, plan, r)))),
        };
        let mut start = 0;
        let flights = (0..scene.species.len())
            .map(|k| {
                let view = scene.species_scene(k);
                let range = start..start + view.particles.count;
                start = range.end;
                let drag = Drag::from_tau(view.drag.tau);
                let f = with_flow!(&view, |flow| Box::new(Flyer { flow, drag, scheme })
                    as Box<dyn SpeciesFlight>);
                Ok((range, f))
            })
            .collect::<Result<_>>()?;
        return Ok(Box::new(Mixture { flights, collider }));
    }
    let drag = Drag::from_tau(scene.drag.tau);
    Ok(with_flow!(scene, |flow| Box::new(Engine { flow, drag, scheme, collider }) as Box<dyn Stepper>))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::parse_toml;

    /// The engine counts cells inside the flight (a `flight::Hook`); the plain path flies, then
    /// indexes in a pass of its own. Both must give the same bits, on the steps that only index
    /// and on the steps that also reorder the particles, across a flow switch, for the paper's
    /// model and for NTC. 40000 particles: above the size at which counting splits into one
    /// range per thread.
    #[test]
    fn fused_cell_counting_matches_the_separate_pass() {
        let models = [
            "model = \"paper\"\ntau_c = 0.01\nrestitution = 0.8\n",
            "model = \"hard-disk\"\ntau_c = 0.01\nrestitution = 0.8\ncells = 50\n",
            "model = \"maxwell\"\ntau_c = 0.01\nrestitution = 0.8\ncells = 50\n",
        ];
        for model in models {
            let table = parse_toml(&format!(
                "[particles]\ncount = 40000\n[flow]\nkind = \"sine\"\nalpha = 1.0\nperiod = 0.02\n\
                 [drag]\ntau = 0.1\n[collisions]\n{model}[run]\nt_end = 1.0\ndt = 0.0005\n"
            ))
            .expect("a valid scene");
            let scene = Scene::from_table(table).expect("a valid scene");
            let sim = crate::sim::Simulation::new(scene.clone()).expect("a valid scene");
            let plan = sim.plan().clone();
            let mut fused = build(&scene, &plan).expect("an engine");
            let mut plain = fused.clone_box();
            let (mut a, mut b) = (sim.particles().clone(), sim.particles().clone());
            let dt = plan.dt;
            let (mut ca, mut cb) = (0, 0);
            for step in 0..40u64 {
                let t0 = step as f64 * dt;
                ca += fused.step(&mut a, t0, dt, step, 9).collisions;
                cb += plain.step_unfused(&mut b, t0, dt, step, 9).collisions;
            }
            assert!(ca > 0, "the scene collides: {model}");
            assert_eq!(ca, cb, "{model}");
            for (u, v) in [(&a.x, &b.x), (&a.y, &b.y), (&a.vx, &b.vx), (&a.vy, &b.vy)] {
                assert!(u.iter().zip(v).all(|(p, q)| p.to_bits() == q.to_bits()), "states differ: {model}");
            }
            assert_eq!(a.id, b.id, "{model}");
        }
    }
}
