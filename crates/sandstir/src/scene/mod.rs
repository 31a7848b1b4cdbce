//! The scene: everything a run needs, as one serde structure (the schema of scene TOML
//! files, Python dicts and `--set key=value` overrides).
//!
//! Every field has a default from docs/model.md's Decisions, so a scene file says only what
//! differs. Unknown keys are errors. Units: box side L (default 1), particle mass 1, time in
//! the same unit as the flow period.

mod bundled;
pub mod describe;
mod load;
mod overrides;
pub mod phases;
mod plan;
mod validate;

pub use bundled::{BUNDLED, benchmark_scene, bundled, bundled_text};
pub use load::{SceneSource, anchor_paths, anchor_text, find, not_found};
pub use overrides::{apply_override, parse_toml};
pub use plan::{CollisionPlan, Plan, REPEAT_INDEX_MAX, TimeScales, repeat_index, steps_per, steps_to};

use crate::collide::Normal;
use crate::flight::Scheme;
use crate::flow::Amplitude;
use crate::flow::gridded::{Interpolation, TimeInterpolation};
use serde::{Deserialize, Serialize};

/// The keyword `"auto"`, for fields the engine can derive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutoKeyword {
    /// Let the engine choose.
    Auto,
}

/// A value, or `"auto"`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Auto<T> {
    /// Engine-derived.
    Auto(AutoKeyword),
    /// Given by the user.
    Value(T),
}

impl<T> Default for Auto<T> {
    fn default() -> Self {
        Auto::Auto(AutoKeyword::Auto)
    }
}

impl<T: Copy> Auto<T> {
    /// The user's value, if any.
    pub fn value(&self) -> Option<T> {
        match self {
            Auto::Auto(_) => None,
            Auto::Value(v) => Some(*v),
        }
    }
}

/// A complete scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Free text shown by tools (e.g. which paper figure this is).
    pub description: String,
    /// The periodic box.
    #[serde(rename = "box")]
    pub domain: BoxSpec,
    /// Number and initial state of the particles.
    pub particles: ParticlesSpec,
    /// The prescribed fluid flow.
    pub flow: FlowSpec,
    /// Coupling of the particles to the fluid.
    pub drag: DragSpec,
    /// Body forces (gravity). Left out of a written scene when there are none.
    #[serde(skip_serializing_if = "ForcesSpec::is_none")]
    pub forces: ForcesSpec,
    /// Collision model.
    pub collisions: CollisionSpec,
    /// Run length, time step and seed.
    pub run: RunSpec,
    /// What is recorded.
    pub output: OutputSpec,
    /// Box-counting settings.
    pub analysis: AnalysisSpec,
    /// `[[species]]`: the kinds of particle of a mixture (docs/model.md 3.8), two or more; none
    /// (the default) for a scene of one kind, set by `[particles]` and `[drag]`. Left out of a
    /// written scene when empty. Last, so that TOML writes its array of tables after the
    /// plain tables.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub species: Vec<SpeciesSpec>,
}

/// One `[[species]]` table: a kind of particle in a mixture (docs/model.md 3.8). Particles are
/// numbered species by species in the order of the tables: the first `count` ids are the
/// first species, and so on. What a species leaves out it takes from the scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeciesSpec {
    /// Its name, unique in the scene, used in series columns (`energy.NAME`).
    pub name: String,
    /// Number of particles (>= 1). `particles.count` is their sum.
    pub count: usize,
    /// Stokes time tau (time), in (0, inf]. Default `drag.tau`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    /// Added-mass coefficient beta in [0, 3]. Default: `drag.beta` or `drag.density_ratio`'s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beta: Option<f64>,
    /// Density ratio rho_p / rho_f, the other way to give beta.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_ratio: Option<f64>,
    /// Mass (mass unit: the same for every species), > 0. Default 1.
    #[serde(default = "one")]
    pub mass: f64,
    /// Disk diameter (length) for the hard-disk model: pairs collide at distance
    /// (d_i + d_j)/2. Default: the model's diameter. Only the hard-disk model reads it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diameter: Option<f64>,
    /// Temperature of the "maxwell" initial state, m <v_x^2> (energy). Default
    /// `particles.temperature`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
    /// Restitution with each species, in the order of the tables (one row of the symmetric
    /// matrix r_ij). Default `collisions.restitution` for every pair.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restitution: Option<Vec<f64>>,
}

/// `[box]`: the periodic square [0, L)^2.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoxSpec {
    /// Side L (length unit). Default 1.
    pub length: f64,
}
impl Default for BoxSpec {
    fn default() -> Self {
        BoxSpec { length: 1.0 }
    }
}

/// Initial velocities (docs/model.md Decisions 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// Each particle starts with the fluid velocity at its position (default).
    #[default]
    Fluid,
    /// At rest.
    Rest,
    /// Gaussian with temperature `particles.temperature` per component, zero mean.
    Maxwell,
    /// On the slow manifold of the Maxey–Riley equation, to first order in tau:
    /// v = u + tau ((beta - 1) Du/Dt + (1 - beta) g) (docs/model.md 1.7).
    #[serde(rename = "slow-manifold", alias = "slow_manifold")]
    SlowManifold,
}

/// `[particles]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParticlesSpec {
    /// Number of particles N. Default 500.
    pub count: usize,
    /// Initial velocities: "fluid" (default), "rest", "maxwell" or "slow-manifold".
    pub init: Init,
    /// Temperature of the "maxwell" initial state (velocity variance per component). Default 1.
    pub temperature: f64,
}
impl Default for ParticlesSpec {
    fn default() -> Self {
        ParticlesSpec { count: 500, init: Init::Fluid, temperature: 1.0 }
    }
}

/// `[flow]`, chosen by `kind`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum FlowSpec {
    /// The paper's alternating sine flow (docs/model.md Decisions 1).
    Sine {
        /// Shear strength alpha (dimensionless). Default 10.
        #[serde(default = "ten")]
        alpha: f64,
        /// Period T (time). Default 10.
        #[serde(default = "ten")]
        period: f64,
        /// "paper" (U = 2 pi alpha L/T, default) or "displacement" (U = 2 alpha L/T).
        #[serde(default)]
        amplitude: Amplitude,
    },
    /// Solomon–Gollub cellular flow (docs/model.md 1.6).
    Cellular {
        /// Largest fluid speed U (length/time). Default 1.
        #[serde(default = "one")]
        speed: f64,
        /// Cells n per side; must be even for a periodic box. Default 2.
        #[serde(default = "two")]
        cells: u32,
        /// Lateral oscillation b of the cells (length). Default 0.1.
        #[serde(default = "tenth")]
        oscillation: f64,
        /// Angular frequency omega of the oscillation (1/time). Default 2.
        #[serde(default = "two_f")]
        omega: f64,
    },
    /// A field from data on a regular grid of the box, steady or in frames (docs/model.md 1.8,
    /// docs/gridded.md).
    Gridded {
        /// The field file: HDF5 or NetCDF-4 with variables `psi` or `u` and `v` of dimensions
        /// (time, y, x) or (y, x) and coordinate variables. A relative path is relative to
        /// the scene file's folder. Empty for a field handed over from Python.
        #[serde(default)]
        file: String,
        /// In space: "spline" (periodic bicubic B-spline, default) or "linear" (bilinear
        /// velocity).
        #[serde(default)]
        interpolation: Interpolation,
        /// Between frames: "linear" (default) or "hermite" (cubic, three-point slopes).
        #[serde(default)]
        time_interpolation: TimeInterpolation,
        /// The period of the frame sequence (time), when it repeats: the frame after the last
        /// is the first, a period after it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        period: Option<f64>,
        /// The field's checksum (16 hex digits of `sandstir info`); the data must match when
        /// given. It names a field handed over in memory when `file` is empty.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        checksum: Option<String>,
    },
    /// Fluid at rest.
    Still {},
    /// Spatially uniform flow (tests).
    Uniform {
        /// Fluid velocity (length/time). Default (0, 0).
        #[serde(default)]
        velocity: [f64; 2],
    },
}
fn ten() -> f64 {
    10.0
}
fn one() -> f64 {
    1.0
}
fn two() -> u32 {
    2
}
fn two_f() -> f64 {
    2.0
}
fn tenth() -> f64 {
    0.1
}
impl Default for FlowSpec {
    fn default() -> Self {
        FlowSpec::Sine { alpha: 10.0, period: 10.0, amplitude: Amplitude::Paper }
    }
}

/// `drag.scheme`: a free-flight scheme, or `auto`, which the plan resolves to the cheapest
/// scheme for the accuracy of the automatic time step (docs/model.md 1.2.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SchemeChoice {
    /// The plan chooses ETD4 or ETD2 ([`crate::scene::Plan::scheme`]).
    #[default]
    Auto,
    /// Explicit Euler (reference only).
    Euler,
    /// Classical RK4 (reference only; unstable for dt/tau > 2.785).
    Rk4,
    /// Exponential Euler.
    Exp1,
    /// ETDRK2.
    Etd2,
    /// Fourth-order exponential Runge–Kutta.
    Etd4,
}

impl SchemeChoice {
    /// The scheme the scene names, or `None` for `auto`.
    pub fn given(self) -> Option<Scheme> {
        match self {
            SchemeChoice::Auto => None,
            SchemeChoice::Euler => Some(Scheme::Euler),
            SchemeChoice::Rk4 => Some(Scheme::Rk4),
            SchemeChoice::Exp1 => Some(Scheme::Exp1),
            SchemeChoice::Etd2 => Some(Scheme::Etd2),
            SchemeChoice::Etd4 => Some(Scheme::Etd4),
        }
    }
}

impl From<Scheme> for SchemeChoice {
    fn from(s: Scheme) -> Self {
        match s {
            Scheme::Euler => SchemeChoice::Euler,
            Scheme::Rk4 => SchemeChoice::Rk4,
            Scheme::Exp1 => SchemeChoice::Exp1,
            Scheme::Etd2 => SchemeChoice::Etd2,
            Scheme::Etd4 => SchemeChoice::Etd4,
        }
    }
}

/// `[drag]`: the particles' response to the fluid (docs/model.md 1 and 1.7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DragSpec {
    /// Stokes time tau (time): 0 gives tracers, `inf` no drag. Default 0.1.
    pub tau: f64,
    /// Free-flight scheme: "auto" (default: ETD4 where the flow sets the step, ETD2 where
    /// collisions or drag relaxation do; the plan says which and why), "etd2", "etd4",
    /// "exp1", "rk4", "euler".
    pub scheme: SchemeChoice,
    /// Added-mass coefficient beta = 3 rho_f / (rho_f + 2 rho_p) in [0, 3] (dimensionless):
    /// 0 heavy grains (default), 1 neutrally buoyant, 3 bubbles. Or give `density_ratio`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beta: Option<f64>,
    /// Particle to fluid density ratio rho_p / rho_f in [0, inf] (dimensionless), the other way
    /// to give beta = 3 / (1 + 2 rho_p / rho_f).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_ratio: Option<f64>,
}
impl Default for DragSpec {
    fn default() -> Self {
        DragSpec { tau: 0.1, scheme: SchemeChoice::Auto, beta: None, density_ratio: None }
    }
}

impl DragSpec {
    /// The added-mass coefficient beta: `beta`, or the one `density_ratio` gives, or 0.
    pub fn added_mass(&self) -> f64 {
        match (self.beta, self.density_ratio) {
            (Some(b), _) => b,
            (None, Some(r)) if r.is_infinite() => 0.0,
            (None, Some(r)) => 3.0 / (1.0 + 2.0 * r),
            (None, None) => 0.0,
        }
    }
}

/// `[forces]`: body forces on the particles (docs/model.md 1.7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ForcesSpec {
    /// Gravity g (length/time^2), a constant vector in the plane of the box. Default none.
    /// Particles feel (1 - beta) g: buoyancy included.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gravity: Option<[f64; 2]>,
}

impl ForcesSpec {
    /// Whether no body force is given (the section is then left out of written scenes).
    pub fn is_none(&self) -> bool {
        self.gravity.is_none()
    }
    /// Gravity, zero when none is given.
    pub fn gravity(&self) -> [f64; 2] {
        self.gravity.unwrap_or([0.0; 2])
    }
}

impl SpeciesSpec {
    /// The added-mass coefficient beta of this species: its own, or the scene's `drag`.
    pub fn added_mass(&self, drag: &DragSpec) -> f64 {
        DragSpec { beta: self.beta, density_ratio: self.density_ratio, ..drag.clone() }.added_mass_or(drag)
    }
}

impl DragSpec {
    /// beta from this spec's own keys, or from `fallback` when it gives neither.
    fn added_mass_or(&self, fallback: &DragSpec) -> f64 {
        if self.beta.is_none() && self.density_ratio.is_none() {
            fallback.added_mass()
        } else {
            self.added_mass()
        }
    }
}

impl Scene {
    /// The prepared grid of a gridded flow (read, or found in memory, once and then shared by
    /// the plan and the engine); `None` for the analytic flows.
    pub fn flow_grid(&self) -> crate::Result<Option<std::sync::Arc<crate::flow::gridded::Grid>>> {
        match &self.flow {
            FlowSpec::Gridded { file, interpolation, time_interpolation, period, checksum } => {
                crate::flow::gridded::grid(&crate::flow::gridded::Request {
                    file,
                    checksum: checksum.as_deref(),
                    length: self.domain.length,
                    interpolation: *interpolation,
                    time: *time_interpolation,
                    period: *period,
                })
                .map(Some)
            }
            _ => Ok(None),
        }
    }

    /// Whether the scene is a mixture of two or more species (`[[species]]` tables).
    pub fn is_mixture(&self) -> bool {
        !self.species.is_empty()
    }

    /// Whether the particles are tracers (tau = 0, no velocity state). Never for a mixture,
    /// whose species all have tau > 0.
    pub fn tracers(&self) -> bool {
        self.drag.tau == 0.0 && !self.is_mixture()
    }

    /// The Stokes time, or for a mixture the smallest of its species' (the one that limits dt
    /// and sets the record cadence).
    pub fn smallest_tau(&self) -> f64 {
        if self.is_mixture() {
            self.species.iter().map(|s| s.tau.unwrap_or(self.drag.tau)).fold(f64::INFINITY, f64::min)
        } else {
            self.drag.tau
        }
    }

    /// The scene seen by one species of a mixture: its count, tau, beta and initial
    /// temperature in `[particles]` and `[drag]`, and no species. The flight, the initial
    /// state and the limits on dt of each species are those of this scene.
    pub fn species_scene(&self, k: usize) -> Scene {
        let sp = &self.species[k];
        let mut s = self.clone();
        s.species = Vec::new();
        s.particles.count = sp.count;
        s.particles.temperature = sp.temperature.unwrap_or(self.particles.temperature);
        s.drag.tau = sp.tau.unwrap_or(self.drag.tau);
        s.drag.beta = Some(sp.added_mass(&self.drag));
        s.drag.density_ratio = None;
        s
    }

    /// Whether the particles feel forces beyond Stokes drag: added mass (beta != 0) or
    /// gravity. Only then does the engine fly them with the Maxey–Riley target
    /// ([`crate::flow::MaxeyRiley`]); otherwise the bare flow, as before these forces existed.
    pub fn maxey_riley(&self) -> bool {
        let tau = self.drag.tau;
        tau > 0.0 && (self.drag.added_mass() != 0.0 || self.forces.gravity() != [0.0; 2])
    }
}

/// `[collisions]`, chosen by `model`.
///
/// The fields every model shares (restitution, normal, tc, on_collapse) are declared in each
/// variant and read in one place, [`CollisionSpec::inelastic`]. They cannot be declared once
/// in a shared struct: serde's `flatten` does not work together with `deny_unknown_fields`,
/// and a misspelt key must stay an error that names it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum CollisionSpec {
    /// No collisions (default): the collision step costs nothing.
    None {},
    /// The paper's fixed-rate neighbourhood scheme (docs/model.md 3.4): `model = "paper"`,
    /// or `"fixed-rate"`, the name of the scheme (the code's `collide::fixed_rate`).
    #[serde(rename = "paper", alias = "fixed-rate")]
    FixedRate {
        /// Mean time between two collisions of one particle (time).
        tau_c: f64,
        /// Coefficient of restitution r in [0, 1]. Default 1.
        #[serde(default = "one")]
        restitution: f64,
        /// Neighbourhood radius R (length), or "auto" = L / sqrt(pi N) (Decisions 3).
        #[serde(default)]
        radius: Auto<f64>,
        /// "hard-disk" (default) or "isotropic".
        #[serde(default)]
        normal: Normal,
        /// TC-model time (docs/model.md 8.3): collisions within this time of a particle's last one
        /// are elastic. Default: off.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tc: Option<f64>,
        /// What to do on a collapse diagnostic: "continue" (default, reported) or "stop".
        #[serde(default)]
        on_collapse: OnCollapse,
    },
    /// Bird's NTC scheme for hard disks (docs/model.md 3.5).
    HardDisk {
        /// Mean free time at the reference temperature (time); or give `diameter`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tau_c: Option<f64>,
        /// Disk diameter sigma (length); or give `tau_c`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        diameter: Option<f64>,
        /// Temperature at which tau_c = 1/nu holds. Default: the initial temperature.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        reference_temperature: Option<f64>,
        /// Coefficient of restitution r in [0, 1]. Default 1.
        #[serde(default = "one")]
        restitution: f64,
        /// "hard-disk" (default) or "isotropic".
        #[serde(default)]
        normal: Normal,
        /// Cells per side, or "auto" (side <= mean free path / 3 and <= L/50).
        #[serde(default)]
        cells: Auto<usize>,
        /// TC-model time; default off.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tc: Option<f64>,
        /// "continue" (default) or "stop" on a collapse diagnostic.
        #[serde(default)]
        on_collapse: OnCollapse,
    },
    /// Inelastic Maxwell molecules (docs/model.md 3.6): rate independent of |g|.
    Maxwell {
        /// Mean time between two collisions of one particle, 1/nu (time).
        tau_c: f64,
        /// Coefficient of restitution r in [0, 1]. Default 1.
        #[serde(default = "one")]
        restitution: f64,
        /// "hard-disk" (default) or "isotropic" (the standard inelastic Maxwell model).
        #[serde(default)]
        normal: Normal,
        /// Cells per side, or "auto".
        #[serde(default)]
        cells: Auto<usize>,
        /// TC-model time; default off.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tc: Option<f64>,
        /// "continue" (default) or "stop" on a collapse diagnostic.
        #[serde(default)]
        on_collapse: OnCollapse,
    },
}

impl Default for CollisionSpec {
    fn default() -> Self {
        CollisionSpec::None {}
    }
}

/// What every collision model shares: the restitution law (r and the TC guard), the law of the
/// collision normal, and what to do on a collapse diagnostic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inelastic {
    /// Coefficient of restitution r in [0, 1].
    pub restitution: f64,
    /// Law of the collision normal.
    pub normal: Normal,
    /// TC-model time (docs/model.md 8.3), if on.
    pub tc: Option<f64>,
    /// Policy on a collapse diagnostic.
    pub on_collapse: OnCollapse,
}

impl CollisionSpec {
    /// The fields every collision model shares, or `None` without collisions. The one place
    /// that reads them out of the variants.
    pub fn inelastic(&self) -> Option<Inelastic> {
        match self {
            CollisionSpec::None {} => None,
            CollisionSpec::FixedRate { restitution, normal, tc, on_collapse, .. }
            | CollisionSpec::HardDisk { restitution, normal, tc, on_collapse, .. }
            | CollisionSpec::Maxwell { restitution, normal, tc, on_collapse, .. } => Some(Inelastic {
                restitution: *restitution,
                normal: *normal,
                tc: *tc,
                on_collapse: *on_collapse,
            }),
        }
    }
}

/// Policy on a collapse diagnostic (docs/model.md 8.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum OnCollapse {
    /// Record the diagnostic and keep going (skips are counted; nothing divides by zero).
    #[default]
    Continue,
    /// Stop the run with an error that carries the diagnostic.
    Stop,
}

/// `[run]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSpec {
    /// Simulated time to reach. Default 500 (the paper's runs).
    pub t_end: f64,
    /// Time step, or "auto" (see [`Plan`] for the rule).
    pub dt: Auto<f64>,
    /// Random seed. Default 1.
    pub seed: u64,
}
impl Default for RunSpec {
    fn default() -> Self {
        RunSpec { t_end: 500.0, dt: Auto::default(), seed: 1 }
    }
}

/// `[output]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Time between two records of the time series (E, D, collisions), or "auto"
    /// (t_end / 500, on the step grid; for a periodic flow at least 10 per period, at fixed
    /// phases: scene::phases).
    pub every: Auto<f64>,
    /// Time between two position snapshots, or "auto" (t_end / 10).
    pub snapshot_every: Auto<f64>,
    /// For a periodic flow: records and snapshots at fixed phases of the period, with dt
    /// chosen so that they fit (docs/model.md Decision 9). Default true; false rounds the
    /// intervals to the nearest step as for a steady flow.
    pub phase_align: bool,
    /// Whether snapshots hold positions. Default true.
    pub positions: bool,
    /// Whether snapshots hold velocities. Default false.
    pub velocities: bool,
}
impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            every: Auto::default(),
            snapshot_every: Auto::default(),
            phase_align: true,
            positions: true,
            velocities: false,
        }
    }
}

/// `[analysis]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnalysisSpec {
    /// Mean particles per box N/M for box counting (docs/model.md Decisions 8). Default 5.
    pub per_box: f64,
    /// Clustering numbers added to the time series at every record (docs/model.md 7.2).
    /// Default none: nothing is computed that the scene does not ask for.
    pub record: Vec<RecordMeasure>,
    /// Clustering measures stored with every snapshot of a run file (docs/model.md 7.2).
    /// Default none.
    pub snapshots: Vec<SnapshotMeasure>,
    /// r_max of g(r) in mean spacings L/sqrt(N) (at most L/2). Default 10.
    pub pair_spacings: f64,
    /// Bins of g(r). Default 100.
    pub pair_bins: usize,
    /// Box-counting scales per factor two in box side. Default 4.
    pub scales_per_octave: usize,
}
impl Default for AnalysisSpec {
    fn default() -> Self {
        AnalysisSpec {
            per_box: 5.0,
            record: Vec::new(),
            snapshots: Vec::new(),
            pair_spacings: 10.0,
            pair_bins: 100,
            scales_per_octave: 4,
        }
    }
}

/// A clustering number recorded in the series, `analysis.record`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordMeasure {
    /// sd of the Voronoi areas over their mean (0.529 for random points): column `voronoi_sd`.
    VoronoiSd,
    /// Correlation dimension D2 (NaN where no power law holds): column `d2`.
    D2,
}

impl RecordMeasure {
    /// Every recordable measure.
    pub const ALL: [RecordMeasure; 2] = [RecordMeasure::VoronoiSd, RecordMeasure::D2];
    /// The column's name in the series.
    pub fn column(self) -> &'static str {
        match self {
            RecordMeasure::VoronoiSd => "voronoi_sd",
            RecordMeasure::D2 => "d2",
        }
    }
}

/// A clustering measure stored with every snapshot, `analysis.snapshots`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SnapshotMeasure {
    /// D(l) at every scale.
    Scales,
    /// g(r).
    PairCorrelation,
    /// D2 and its log-binned g(r).
    CorrelationDimension,
    /// Voronoi areas.
    Voronoi,
}

impl SnapshotMeasure {
    /// Its group name under `/snapshots/NNNN/clustering`.
    pub fn name(self) -> &'static str {
        match self {
            SnapshotMeasure::Scales => "scales",
            SnapshotMeasure::PairCorrelation => "pair_correlation",
            SnapshotMeasure::CorrelationDimension => "correlation_dimension",
            SnapshotMeasure::Voronoi => "voronoi",
        }
    }
}

impl Scene {
    /// Parses a scene from TOML text (unknown keys and wrong types are errors) and validates it.
    pub fn from_toml(text: &str) -> crate::Result<Scene> {
        let table = parse_toml(text)?;
        Scene::from_table(table)
    }
    /// Builds a scene from a TOML table (after overrides) and validates it.
    pub fn from_table(table: toml::Table) -> crate::Result<Scene> {
        // The table is small; a copy lets a type error name its key (load::name_the_key).
        let scene: Scene = toml::Value::Table(table.clone()).try_into().map_err(|e: toml::de::Error| {
            crate::Error::Scene(load::name_the_key(&table, &overrides::suggest(e.message().trim())))
        })?;
        let mut scene = scene;
        // A mixture's particles.count is the sum of the species' counts: filled in when the
        // scene leaves it out, checked (validate) when it gives it.
        let given = table.get("particles").and_then(|p| p.get("count")).is_some();
        if scene.is_mixture() && !given {
            scene.particles.count = scene.species.iter().map(|s| s.count).fold(0, usize::saturating_add);
        }
        scene.validate()?;
        Ok(scene)
    }
    /// The scene as TOML text, with every default written out.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# scene could not be serialised: {e}\n"))
    }
    /// Whether the scene has collisions.
    pub fn has_collisions(&self) -> bool {
        !matches!(self.collisions, CollisionSpec::None {})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn collisions(model: &str, normal: &str) -> Scene {
        Scene::from_toml(&format!(
            "[collisions]\nmodel = \"{model}\"\ntau_c = 0.1\nrestitution = 0.8\nnormal = \"{normal}\"\n"
        ))
        .expect("scene")
    }

    #[test]
    fn descriptive_names_are_aliases_and_files_keep_the_old_ones() {
        // "fixed-rate" names the paper's scheme, "uniform-impact" the hard-disk normal law; a
        // scene written out still says "paper" and "hard-disk", so every existing file and
        // digest is unchanged.
        let old = collisions("paper", "hard-disk");
        let new = collisions("fixed-rate", "uniform-impact");
        assert_eq!(old, new);
        assert!(matches!(new.collisions, CollisionSpec::FixedRate { normal: Normal::UniformImpact, .. }));
        let text = new.to_toml();
        assert!(text.contains("model = \"paper\"") && text.contains("normal = \"hard-disk\""), "{text}");
        assert!(!text.contains("fixed-rate") && !text.contains("uniform-impact"), "{text}");
    }
}
