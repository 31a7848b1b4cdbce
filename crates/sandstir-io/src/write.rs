//! Writing a run file: header, snapshots, and checkpoints (series, final state, P(m)).

use crate::dims::{attach, attach_all, describe_named, dimension_only, growing_scale, make_scale};
use crate::error::{Error, Result, input};
use crate::{FORMAT, SERIES, set_attr, set_str, set_vec, snapshot_name, xdmf};
use hdf5::types::VarLenUnicode;
use hdf5::{Dataset, Extent, File, Group, Location};
use sandstir::particles::Particles;
use sandstir::scene::Scene;
use sandstir::sim::{Series, Simulation};
use std::path::{Path, PathBuf};

/// What the header records about how the run was made.
#[derive(Debug)]
pub struct Meta<'a> {
    /// The SCENE argument (a path or a bundled name).
    pub scene_name: &'a str,
    /// The command line.
    pub command: String,
    /// `--set` overrides as given.
    pub overrides: &'a [String],
}

/// An open run file being written.
#[derive(Debug)]
pub struct Writer {
    file: File,
    path: PathBuf,
    next_snapshot: usize,
    pub(super) snaps: Vec<xdmf::Snap>,
    last_snapshot_step: Option<u64>,
    /// Series recorded before a resume (empty for a fresh run).
    pub prefix: Series,
    compress: bool,
    /// Whether checkpoints rewrite the XDMF sidecar (a [`Staged`] file and the two files of a
    /// [`super::swap::SafeWriter`] leave it to their owner).
    pub(super) sidecar: bool,
    /// Particles in the last checkpoint.
    pub(super) particles: usize,
}

/// File options of a file being written: no raw-data chunk cache, so that every chunk reaches
/// the file inside the write call and a failed write (disk full, file size limit) is reported
/// there. With a cache, chunks are written when their dataset is closed, where HDF5 drops the
/// error and leaves the dataset half-closed, and the next flush of any file then crashes the
/// process (HDF5 2.2, seen on a full tmpfs). Snapshot chunks are written once and in full, so
/// the cache saved nothing.
///
/// Without HDF5's file lock: HDF5 would hold an exclusive lock on the copy that is also the
/// run file, and every reader that locks (h5py, netCDF, ParaView, all by default) would then
/// fail with "unable to lock file" for the whole run. One writer per file is ensured by
/// sandstir's own lock file instead (`swap`), and readers see a file nothing writes to.
///
/// No object records modification times (datasets already do not, by default; the root
/// group and the groups below are created with time tracking off), so the same run gives the
/// same bytes: two files of one scene and seed compare equal with `cmp`.
fn uncached() -> hdf5::FileBuilder {
    let mut b = File::with_options();
    b.with_fapl(|p| p.chunk_cache(521, 0, 1.0).file_locking(false));
    b.with_fcpl(|p| p.obj_track_times(false));
    b
}

/// A new group without time stamps (see [`uncached`]).
fn new_group(parent: &hdf5::Group, name: &str) -> hdf5::Result<hdf5::Group> {
    parent.create_group_builder().obj_track_times(false).create(name)
}

/// Opens `path` for a fresh file: refuses an existing one unless `force`, and turns an
/// unwritable path into an input error with the system's reason.
fn claim(path: &Path, force: bool) -> Result<()> {
    let mut oo = std::fs::OpenOptions::new();
    oo.write(true);
    if force {
        oo.create(true).truncate(true);
    } else {
        oo.create_new(true);
    }
    oo.open(path).map(drop).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            input(format!(
                "output file `{}` already exists; use --force to overwrite it, or --resume to continue it",
                path.display()
            ))
        } else {
            input(format!("cannot write output file `{}`: {e}", path.display()))
        }
    })
}

impl Writer {
    /// Creates a new file at `path`.
    pub fn create(path: &Path, force: bool) -> Result<Writer> {
        claim(path, force)?;
        let file = uncached().create(path).map_err(|e| Error::from(e).context(path.display()))?;
        let series = new_group(&file, "series")?;
        new_group(&file, "snapshots")?;
        // `t` is the dimension scale of every series column (docs/output.md, xarray).
        let t = growing_scale::<f64>(&series, "t")?;
        describe_named(&t, "t")?;
        for name in SERIES.iter().skip(1) {
            let ds = if *name == "collisions" {
                series.new_dataset::<u64>().chunk(1024).shape(Extent::resizable(0)).create(*name)?
            } else {
                series.new_dataset::<f64>().chunk(1024).shape(Extent::resizable(0)).create(*name)?
            };
            attach(&ds, &t, 0)?;
            describe_named(&ds, name)?;
        }
        Ok(Writer {
            file,
            path: path.to_owned(),
            next_snapshot: 0,
            snaps: Vec::new(),
            last_snapshot_step: None,
            prefix: Series::default(),
            compress: hdf5::filters::deflate_available(),
            sidecar: true,
            particles: 0,
        })
    }

    /// Reopens an existing run file to continue it in place; `keep` lists the snapshots that
    /// stay (those not after the resumed state), the others are removed.
    pub fn reopen(path: &Path, keep: &[crate::read::SnapMeta], prefix: Series) -> Result<Writer> {
        let file = uncached().open_rw(path).map_err(|e| Error::from(e).context(path.display()))?;
        let snaps_group = file.group("snapshots")?;
        for name in snaps_group.member_names()? {
            // Only the snapshot groups (numbered); the index datasets beside them are rebuilt.
            if crate::read::is_snapshot_group(&name) && !keep.iter().any(|k| k.name == name) {
                snaps_group.unlink(&name)?;
            }
        }
        let next = keep.iter().filter_map(|k| k.name.parse::<usize>().ok()).max().map_or(0, |m| m + 1);
        let w = Writer {
            file,
            path: path.to_owned(),
            next_snapshot: next,
            snaps: keep.iter().map(|k| k.to_xdmf()).collect(),
            last_snapshot_step: keep.last().map(|k| k.step),
            prefix,
            compress: hdf5::filters::deflate_available(),
            sidecar: true,
            particles: 0,
        };
        // A file of layout 1 becomes layout 2 here (a copy of it: the file being resumed is
        // never written); for layout 2 this drops the index rows of the snapshots removed.
        w.migrate()?;
        w.write_index()?;
        Ok(w)
    }

    /// Opens `path`, a byte copy of the file `like` writes (made while `like` was flushed and
    /// idle), to go on writing it in `like`'s place (see `swap::SafeWriter`).
    pub(super) fn open_copy(path: &Path, like: &Writer) -> Result<Writer> {
        let file = uncached().open_rw(path).map_err(|e| Error::from(e).context(path.display()))?;
        Ok(Writer {
            file,
            path: path.to_owned(),
            next_snapshot: like.next_snapshot,
            snaps: like.snaps.clone(),
            last_snapshot_step: like.last_snapshot_step,
            prefix: like.prefix.clone(),
            compress: like.compress,
            sidecar: like.sidecar,
            particles: like.particles,
        })
    }

    /// Brings a file of layout 1 to layout 2: dimension scales on the series, units on every
    /// dataset, the scene's booleans as u8 (the index of the snapshots is [`Self::write_index`]).
    fn migrate(&self) -> Result<()> {
        let root: &Location = &self.file;
        let format = root.attr("sandstir_format").and_then(|a| a.read_scalar::<u32>()).unwrap_or(FORMAT);
        if format >= FORMAT {
            return Ok(());
        }
        let series = self.file.group("series")?;
        let t = series.dataset("t")?;
        make_scale(&t, "t")?;
        describe_named(&t, "t")?;
        for name in series.member_names()? {
            if name != "t" {
                let ds = series.dataset(&name)?;
                attach(&ds, &t, 0)?;
                describe_named(&ds, &name)?;
            }
        }
        let snaps = self.file.group("snapshots")?;
        for name in snaps.member_names()?.into_iter().filter(|n| crate::read::is_snapshot_group(n)) {
            let g = snaps.group(&name)?;
            for what in ["positions", "velocities"] {
                if let Ok(ds) = g.dataset(what) {
                    describe_named(&ds, what)?;
                }
            }
        }
        if let Ok(fin) = self.file.group("final")
            && !fin.link_exists("slot")
        {
            let n = fin.dataset("ids")?.size();
            dimension_only(&fin, "slot", n)?;
            component_scale(&fin)?;
        }
        if let Ok(scene) = self.file.group("scene") {
            for key in scene.attr_names()? {
                let a = scene.attr(&key)?;
                if let Ok(hdf5::types::TypeDescriptor::Boolean) = a.dtype().and_then(|d| d.to_descriptor()) {
                    let b: bool = a.read_scalar()?;
                    drop(a);
                    set_attr(&scene, &key, &u8::from(b))?;
                }
            }
        }
        set_attr(root, "sandstir_format", &FORMAT)?;
        Ok(())
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of snapshots in the file.
    pub fn snapshots(&self) -> usize {
        self.snaps.len()
    }

    /// Root attributes: provenance, the scene (text and typed), and every resolved decision.
    pub fn header(&self, sim: &Simulation, meta: &Meta) -> Result<()> {
        let root: &Location = &self.file;
        let scene = sim.scene();
        let plan = sim.plan();
        let ts = &plan.timescales;
        set_attr(root, "sandstir_format", &FORMAT)?;
        set_str(root, "engine_version", env!("CARGO_PKG_VERSION"))?;
        set_str(root, "engine", "sandstir (DSMC, Lie splitting: free flight then collisions)")?;
        set_str(root, "command", &meta.command)?;
        set_str(root, "scene_name", meta.scene_name)?;
        set_str(root, "overrides", &meta.overrides.join("\n"))?;
        set_str(root, "scene_toml", &scene.to_toml())?;
        set_str(root, "description", &scene.description)?;
        set_attr(root, "seed", &scene.run.seed)?;
        // Resolved decisions (docs/model.md Decisions) and the plan.
        set_attr(root, "dt", &plan.dt)?;
        set_str(root, "dt_reason", &plan.dt_reason)?;
        set_str(root, "scheme", plan.scheme.name())?;
        set_str(root, "scheme_reason", &plan.scheme_reason)?;
        set_attr(root, "steps", &plan.steps)?;
        set_attr(root, "record_every", &plan.record_every)?;
        set_attr(root, "snapshot_every", &plan.snapshot_every)?;
        // 0 when the outputs are not at fixed phases of a periodic flow (docs/output.md).
        set_attr(root, "steps_per_period", &plan.steps_per_period.unwrap_or(0))?;
        set_attr(root, "t_end", &scene.run.t_end)?;
        set_attr(root, "particles", &(scene.particles.count as u64))?;
        set_attr(root, "box_length", &scene.domain.length)?;
        set_str(root, "flow", &sandstir::scene::describe::flow_line(scene, plan))?;
        set_str(root, "collisions", &sandstir::scene::describe::collisions_line(scene, plan))?;
        if let Some(forces) = sandstir::scene::describe::forces_line(scene) {
            set_str(root, "forces", &forces)?;
        }
        if scene.is_mixture() {
            // One line per species, and the names in order (ids are numbered species by
            // species, docs/output.md).
            set_str(root, "species", &sandstir::scene::describe::species_lines(scene, plan).join("\n"))?;
            let names: Vec<&str> = scene.species.iter().map(|s| s.name.as_str()).collect();
            set_str(root, "species_names", &names.join(","))?;
            let counts: Vec<String> = scene.species.iter().map(|s| s.count.to_string()).collect();
            set_str(root, "species_counts", &counts.join(","))?;
        }
        let amplitude = match &scene.flow {
            sandstir::scene::FlowSpec::Sine { amplitude, .. } => match amplitude {
                sandstir::flow::Amplitude::Paper => "paper",
                sandstir::flow::Amplitude::Displacement => "displacement",
            },
            _ => "",
        };
        set_str(root, "amplitude", amplitude)?;
        if let Ok(Some(grid)) = scene.flow_grid() {
            // Which field stirred this run: the file (empty for arrays from Python) and the data's checksum,
            // which a continuation checks (docs/output.md).
            let file = match &scene.flow {
                sandstir::scene::FlowSpec::Gridded { file, .. } => file.as_str(),
                _ => "",
            };
            set_str(root, "flow_file", file)?;
            set_str(root, "flow_checksum", grid.checksum())?;
        }
        set_attr(root, "fluid_speed", &ts.max_speed)?;
        let nan = f64::NAN;
        set_attr(root, "radius", &plan.radius().unwrap_or(nan))?;
        set_attr(root, "cells", &(plan.cells().unwrap_or(0) as u64))?;
        set_attr(root, "diameter", &plan.diameter().unwrap_or(nan))?;
        set_attr(root, "maxwell_k", &plan.maxwell_k().unwrap_or(nan))?;
        set_attr(root, "reference_temperature", &plan.reference_temperature().unwrap_or(nan))?;
        set_attr(root, "collision_probability", &plan.collision_probability.unwrap_or(nan))?;
        set_attr(root, "tau", &ts.tau)?;
        set_attr(root, "tau_c", &ts.tau_c.unwrap_or(nan))?;
        set_attr(root, "period", &ts.period.unwrap_or(nan))?;
        set_attr(root, "lyapunov", &ts.lyapunov.unwrap_or(nan))?;
        set_attr(root, "stokes", &ts.stokes().unwrap_or(nan))?;
        set_attr(root, "initial_temperature", &ts.initial_temperature)?;
        set_attr(root, "box_kx", &(sim.box_grid().kx() as u64))?;
        set_attr(root, "box_ky", &(sim.box_grid().ky() as u64))?;
        set_str(root, "regime", &sandstir::analysis::regime::describe(scene, plan))?;
        set_str(root, "warnings", &plan.warnings.join("\n"))?;
        set_attr(root, "complete", &0u8)?;
        self.typed_scene(scene)?;
        self.file.flush()?;
        Ok(())
    }

    /// `/scene`: one attribute per scene field, named by its dotted key, with its TOML type.
    fn typed_scene(&self, scene: &Scene) -> Result<()> {
        if self.file.link_exists("scene") {
            self.file.unlink("scene")?;
        }
        let g = new_group(&self.file, "scene")?;
        let value = toml::Value::try_from(scene).map_err(|e| Error::Runtime(format!("scene: {e}")))?;
        let mut leaves = Vec::new();
        flatten("", &value, &mut leaves);
        for (key, v) in leaves {
            match v {
                toml::Value::String(s) => set_str(&g, &key, s)?,
                toml::Value::Integer(i) => set_attr(&g, &key, i)?,
                toml::Value::Float(f) => set_attr(&g, &key, f)?,
                // As u8 (0 or 1): netCDF drops HDF5's enum type, in which h5py stores bool.
                toml::Value::Boolean(b) => set_attr(&g, &key, &u8::from(*b))?,
                toml::Value::Array(a) => {
                    let nums: Vec<f64> =
                        a.iter().filter_map(|x| x.as_float().or(x.as_integer().map(|i| i as f64))).collect();
                    set_vec(&g, &key, &nums)?
                }
                other => set_str(&g, &key, &other.to_string())?,
            }
        }
        Ok(())
    }

    /// Writes `/snapshots/NNNN` for the current state (positions and, if asked, velocities, in
    /// particle-id order) unless one was written at this step already.
    pub fn snapshot(&mut self, sim: &Simulation) -> Result<()> {
        let step = sim.step_index();
        if self.last_snapshot_step == Some(step) {
            return Ok(());
        }
        let out = &sim.scene().output;
        let p = sim.particles();
        let with_vel = out.velocities && !p.vx.is_empty();
        if !out.positions && !with_vel {
            return Ok(());
        }
        let name = snapshot_name(self.next_snapshot);
        let g = new_group(&self.file, &format!("snapshots/{name}"))?;
        set_attr(&g, "t", &sim.time())?;
        set_attr(&g, "step", &step)?;
        let n = p.len();
        if out.positions {
            self.pairs(&g, "positions", &by_id(p, &p.x, &p.y)?, n)?;
        }
        if with_vel {
            self.pairs(&g, "velocities", &by_id(p, &p.vx, &p.vy)?, n)?;
            velocity_xyz(&g, &name, n)?;
        }
        let asked = &sim.scene().analysis.snapshots;
        if !asked.is_empty() {
            crate::clustering::write(&g, &crate::clustering::measure(sim, asked))?;
        }
        self.snaps.push(xdmf::Snap { name, t: sim.time(), positions: out.positions, velocities: with_vel });
        self.next_snapshot += 1;
        self.last_snapshot_step = Some(step);
        Ok(())
    }

    /// The index of the snapshots beside their groups, rebuilt from them at every checkpoint
    /// (docs/output.md, "Layout"): `t` and `step` (one entry per snapshot, `t` the dimension
    /// scale), `particle` (the ids 0..N-1, a scale, and the XDMF connectivity), `component`
    /// ("x", "y"), and `positions` and `velocities` as (snapshot, particle, component) virtual
    /// datasets over the snapshot groups: one array to xarray and netCDF, stored once.
    fn write_index(&self) -> Result<()> {
        let g = self.file.group("snapshots")?;
        let t = match g.dataset("t") {
            Ok(d) => d,
            Err(_) => {
                let d = growing_scale::<f64>(&g, "t")?;
                describe_named(&d, "t")?;
                d
            }
        };
        let step = match g.dataset("step") {
            Ok(d) => d,
            Err(_) => {
                let d = g.new_dataset::<u64>().chunk(1024).shape(Extent::resizable(0)).create("step")?;
                attach(&d, &t, 0)?;
                describe_named(&d, "step")?;
                d
            }
        };
        let mut times = Vec::with_capacity(self.snaps.len());
        let mut steps = Vec::with_capacity(self.snaps.len());
        for snap in &self.snaps {
            let sg = g.group(&snap.name)?;
            times.push(sg.attr("t")?.read_scalar::<f64>()?);
            steps.push(sg.attr("step")?.read_scalar::<u64>()?);
        }
        t.resize(times.len())?;
        t.write_raw(times.as_slice())?;
        step.resize(steps.len())?;
        step.write_raw(steps.as_slice())?;
        for what in ["positions", "velocities"] {
            if let Ok(old) = g.dataset(what) {
                crate::dims::detach_all(&old)?;
                drop(old);
                g.unlink(what)?;
            }
        }
        // N from the first stored array (every snapshot of a run has the same N).
        let n = self.snaps.iter().find_map(|s| {
            ["positions", "velocities"]
                .iter()
                .find_map(|w| g.dataset(&format!("{}/{w}", s.name)).ok())
                .and_then(|d| d.shape().first().copied())
        });
        let Some(n) = n else { return Ok(()) };
        let particle = match g.dataset("particle") {
            Ok(d) => d,
            Err(_) => {
                let ids: Vec<u32> = (0..n as u32).collect();
                let d = g.new_dataset::<u32>().chunk(n.clamp(1, 1 << 16)).shuffle().deflate(4).shape(n);
                let d = d.create("particle")?;
                d.write_raw(ids.as_slice())?;
                make_scale(&d, "particle")?;
                describe_named(&d, "particle")?;
                d
            }
        };
        let component = component_scale(&g)?;
        let rows = self.snaps.len();
        for what in ["positions", "velocities"] {
            let mapped: Vec<(usize, &xdmf::Snap)> = self
                .snaps
                .iter()
                .enumerate()
                .filter(|(_, s)| if what == "positions" { s.positions } else { s.velocities })
                .collect();
            if mapped.is_empty() {
                continue;
            }
            let mut b = g.new_dataset_builder().obj_track_times(false).fill_value(f64::NAN);
            for (row, snap) in mapped {
                let to = hdf5::Selection::try_from(ndarray::s![row..row + 1, .., ..])?;
                b = b.virtual_map(
                    ".",
                    format!("/snapshots/{}/{what}", snap.name),
                    (n, 2),
                    ..,
                    (rows, n, 2),
                    to,
                );
            }
            let ds = b.empty::<f64>().shape((rows, n, 2)).create(what)?;
            attach_all(&ds, &[&t, &particle, &component])?;
            describe_named(&ds, what)?;
        }
        Ok(())
    }

    fn pairs(&self, g: &Group, name: &str, data: &[f64], n: usize) -> Result<()> {
        let chunk = n.clamp(1, 32_768);
        let mut b = g.new_dataset::<f64>().chunk((chunk, 2));
        if self.compress {
            b = b.shuffle().deflate(4);
        }
        let ds = b.shape((n, 2)).create(name)?;
        ds.write_raw(data)?;
        describe_named(&ds, name)?;
        Ok(())
    }

    /// Copies snapshot `snap` from `from` (another run file of the same run, which already
    /// holds it) into this file as its next snapshot: the same group name, attributes and data.
    pub(super) fn copy_snapshot(&mut self, from: &Writer, snap: &xdmf::Snap) -> Result<()> {
        let name = snapshot_name(self.next_snapshot);
        if name != snap.name {
            return Err(Error::Runtime(format!(
                "snapshot {} copied out of order (next is {name})",
                snap.name
            )));
        }
        let src = from.file.group(&format!("snapshots/{name}"))?;
        let t: f64 = src.attr("t")?.read_scalar()?;
        let step: u64 = src.attr("step")?.read_scalar()?;
        let g = new_group(&self.file, &format!("snapshots/{name}"))?;
        set_attr(&g, "t", &t)?;
        set_attr(&g, "step", &step)?;
        for (what, stored) in [("positions", snap.positions), ("velocities", snap.velocities)] {
            if stored {
                let ds = src.dataset(what)?;
                let n = ds.shape().first().copied().unwrap_or(0);
                self.pairs(&g, what, &ds.read_raw::<f64>()?, n)?;
                if what == "velocities" {
                    velocity_xyz(&g, &name, n)?;
                }
            }
        }
        crate::clustering::write(&g, &crate::clustering::read(&src)?)?;
        self.snaps.push(snap.clone());
        self.next_snapshot += 1;
        self.last_snapshot_step = Some(step);
        Ok(())
    }

    /// Series, final state, P(m), diagnostics and the sidecar; then flushes. After this the
    /// file is complete up to the simulation's current time and can be resumed from it.
    pub fn checkpoint(&mut self, sim: &Simulation, complete: bool) -> Result<()> {
        let mut series = self.prefix.clone();
        series.extend_from(sim.series());
        self.write_series(&series)?;
        self.write_final(sim, complete)?;
        self.write_pm(sim)?;
        let root: &Location = &self.file;
        set_attr(root, "complete", &u8::from(complete))?;
        set_attr(root, "t_reached", &sim.time())?;
        let diag: Vec<String> = sim
            .diagnostics()
            .iter()
            .map(|d| format!("t = {} (step {}): {:?}: {}", d.t, d.step, d.kind, d.detail))
            .collect();
        set_str(root, "diagnostics", &diag.join("\n"))?;
        self.write_index()?;
        self.file.flush()?;
        self.particles = sim.particles().len();
        if self.sidecar {
            xdmf::write(&self.path, &self.snaps, self.particles)
                .map_err(|e| Error::Runtime(format!("cannot write the XDMF sidecar: {e}")))?;
        }
        Ok(())
    }

    fn write_series(&self, s: &Series) -> Result<()> {
        let g = self.file.group("series")?;
        let n = s.len();
        if n == 0 {
            return Ok(());
        }
        for (name, data) in [
            ("t", &s.t),
            ("energy", &s.energy),
            ("temperature", &s.temperature),
            ("dispersion", &s.dispersion),
            ("dissipated", &s.dissipated),
        ] {
            let ds = g.dataset(name)?;
            ds.resize(n)?;
            ds.write_raw(data.as_slice())?;
        }
        let ds = g.dataset("collisions")?;
        ds.resize(n)?;
        ds.write_raw(s.collisions.as_slice())?;
        // The clustering columns the scene asks for (analysis.record) and a mixture's
        // per-species columns, made on first use.
        for (name, data) in s.clustering.iter().chain(&s.species) {
            let ds = match g.dataset(name) {
                Ok(ds) => ds,
                Err(_) => {
                    let ds = g
                        .new_dataset::<f64>()
                        .chunk(1024)
                        .shape(Extent::resizable(0))
                        .create(name.as_str())?;
                    attach(&ds, &g.dataset("t")?, 0)?;
                    describe_named(&ds, name)?;
                    ds
                }
            };
            ds.resize(data.len())?;
            ds.write_raw(data.as_slice())?;
        }
        Ok(())
    }

    fn write_final(&self, sim: &Simulation, complete: bool) -> Result<()> {
        let p = sim.particles();
        let n = p.len();
        let g = if self.file.link_exists("final") {
            self.file.group("final")?
        } else {
            let g = new_group(&self.file, "final")?;
            dimension_only(&g, "slot", n)?;
            component_scale(&g)?;
            g
        };
        let dims = |ds: &Dataset, name: &str| -> Result<()> {
            if ds.attr_names()?.iter().any(|a| a == "DIMENSION_LIST") {
                return Ok(());
            }
            describe_named(ds, name)?;
            if let (Ok(slot), Ok(comp)) = (g.dataset("slot"), g.dataset("component")) {
                if ds.ndim() == 2 { attach_all(ds, &[&slot, &comp])? } else { attach(ds, &slot, 0)? }
            }
            Ok(())
        };
        let put_pairs = |name: &str, a: &[f64], b: &[f64]| -> Result<()> {
            let data: Vec<f64> = a.iter().zip(b).flat_map(|(x, y)| [*x, *y]).collect();
            let ds = if g.link_exists(name) {
                g.dataset(name)?
            } else {
                g.new_dataset::<f64>().shape((n, 2)).create(name)?
            };
            ds.write_raw(data.as_slice())?;
            dims(&ds, name)
        };
        put_pairs("positions", &p.x, &p.y)?;
        if !p.vx.is_empty() {
            put_pairs("velocities", &p.vx, &p.vy)?;
        }
        let ids = if g.link_exists("ids") {
            g.dataset("ids")?
        } else {
            g.new_dataset::<u32>().shape(n).create("ids")?
        };
        ids.write_raw(p.id.as_slice())?;
        dims(&ids, "ids")?;
        if !p.last_collision.is_empty() {
            let lc = if g.link_exists("last_collision") {
                g.dataset("last_collision")?
            } else {
                g.new_dataset::<f64>().shape(n).create("last_collision")?
            };
            lc.write_raw(p.last_collision.as_slice())?;
            dims(&lc, "last_collision")?;
        }
        let tot = sim.totals();
        set_attr(&g, "step", &sim.step_index())?;
        set_attr(&g, "t", &sim.time())?;
        set_attr(&g, "dt", &sim.plan().dt)?;
        set_attr(&g, "complete", &u8::from(complete))?;
        set_attr(&g, "collisions", &tot.collisions)?;
        set_attr(&g, "initiations", &tot.initiations)?;
        set_attr(&g, "lonely", &tot.lonely)?;
        set_attr(&g, "still", &tot.still)?;
        set_attr(&g, "tc_elastic", &tot.tc_elastic)?;
        set_attr(&g, "dissipated", &tot.dissipated)?;
        Ok(())
    }

    fn write_pm(&self, sim: &Simulation) -> Result<()> {
        let p = sim.particles();
        let grid = sim.box_grid();
        let h = grid.histogram(&p.x, &p.y, p.length)?;
        let d = sim.dispersion()?;
        if self.file.link_exists("pm") {
            self.file.unlink("pm")?;
        }
        let g = new_group(&self.file, "pm")?;
        let m: Vec<u64> = (0..h.boxes_with.len() as u64).collect();
        let m_ds = g.new_dataset::<u64>().shape(m.len()).create("m")?;
        m_ds.write_raw(m.as_slice())?;
        make_scale(&m_ds, "m")?;
        describe_named(&m_ds, "m")?;
        let with = g.new_dataset::<u64>().shape(m.len()).create("boxes_with")?;
        with.write_raw(h.boxes_with.as_slice())?;
        attach(&with, &m_ds, 0)?;
        describe_named(&with, "boxes_with")?;
        for (name, col) in [("fraction", &h.fraction), ("poisson", &h.poisson), ("binomial", &h.binomial)] {
            let ds = g.new_dataset::<f64>().shape(m.len()).create(name)?;
            ds.write_raw(col.as_slice())?;
            attach(&ds, &m_ds, 0)?;
            describe_named(&ds, name)?;
        }
        set_attr(&g, "t", &sim.time())?;
        set_attr(&g, "step", &sim.step_index())?;
        set_attr(&g, "kx", &(grid.kx() as u64))?;
        set_attr(&g, "ky", &(grid.ky() as u64))?;
        set_attr(&g, "boxes", &(h.boxes as u64))?;
        set_attr(&g, "mean_per_box", &h.mean_per_box)?;
        set_attr(&g, "kl_poisson", &h.kl_poisson)?;
        set_attr(&g, "dispersion", &d.d)?;
        set_attr(&g, "dispersion_sd_null", &d.sd_null)?;
        set_attr(&g, "p_value", &d.p_value)?;
        set_attr(&g, "ln_p_value", &d.ln_p_value)?;
        Ok(())
    }

    /// Closes the file.
    pub fn close(self) -> Result<()> {
        self.file.close()?;
        Ok(())
    }
}

/// A whole file written at once (the Python package's `Simulation.save`), so that the target
/// path never holds a half-written file: it is built under a temporary name in the target's
/// folder and moved into place by [`Staged::commit`]. Dropped without a commit, it removes
/// the temporary file.
#[derive(Debug)]
pub struct Staged {
    // Field order matters: the writer closes the file before the guard removes it.
    writer: Writer,
    target: PathBuf,
    force: bool,
    _guard: RemoveOnDrop,
}

/// Removes a temporary file when dropped (after a commit, there is nothing left to remove).
#[derive(Debug)]
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

impl Staged {
    /// Starts a file that will become `path`; an existing `path` is refused unless `force`
    /// (checked now and again at the commit, which never replaces a file without `force`).
    pub fn create(path: &Path, force: bool) -> Result<Staged> {
        if !force && path.exists() {
            return Err(exists(path));
        }
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let nonce = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let tmp = path.with_file_name(format!(".{name}.{}-{nonce}.tmp", std::process::id()));
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| input(format!("cannot write output file `{}`: {e}", path.display())))?;
        let guard = RemoveOnDrop(tmp.clone());
        let mut writer = Writer::create(&tmp, true)?;
        writer.sidecar = false;
        Ok(Staged { writer, target: path.to_owned(), force, _guard: guard })
    }

    /// The writer of the temporary file.
    pub fn writer(&mut self) -> &mut Writer {
        &mut self.writer
    }

    /// Closes the file and moves it to the target path, then writes the XDMF sidecar.
    pub fn commit(self) -> Result<()> {
        let Staged { writer, target, force, _guard } = self;
        let tmp = writer.path.clone();
        let snaps = writer.snaps.clone();
        let particles = writer.particles;
        writer.close()?;
        let moved = if force {
            std::fs::rename(&tmp, &target)
        } else {
            // A hard link fails if the target exists: no window in which a file that appeared
            // meanwhile could be replaced. Where links are not supported, check, then rename.
            match std::fs::hard_link(&tmp, &target) {
                Ok(()) => Ok(()),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Err(exists(&target)),
                Err(_) if target.exists() => return Err(exists(&target)),
                Err(_) => std::fs::rename(&tmp, &target),
            }
        };
        moved.map_err(|e| input(format!("cannot write output file `{}`: {e}", target.display())))?;
        xdmf::write(&target, &snaps, particles)
            .map_err(|e| Error::Runtime(format!("cannot write the XDMF sidecar: {e}")))
    }
}

fn exists(path: &Path) -> Error {
    input(format!("output file `{}` already exists; it was not overwritten", path.display()))
}

/// `component` in `g`: the dimension scale ("x", "y") of the last axis of every (.., 2) array.
fn component_scale(g: &Group) -> Result<Dataset> {
    if let Ok(d) = g.dataset("component") {
        return Ok(d);
    }
    let names: Vec<VarLenUnicode> = ["x", "y"]
        .iter()
        .map(|c| c.parse().map_err(|e| Error::Runtime(format!("{e}"))))
        .collect::<Result<_>>()?;
    let d = g.new_dataset::<VarLenUnicode>().shape(2).create("component")?;
    d.write_raw(names.as_slice())?;
    make_scale(&d, "component")?;
    describe_named(&d, "component")?;
    Ok(d)
}

/// `velocity_xyz` in the snapshot group `g` (named `name`): its (N, 2) velocities as an (N, 3)
/// virtual dataset with z = 0, stored nowhere twice, because ParaView offers only
/// 3-component arrays as vectors (to Glyph, say); the XDMF sidecar points to it.
fn velocity_xyz(g: &Group, name: &str, n: usize) -> Result<()> {
    let ds = g
        .new_dataset_builder()
        .obj_track_times(false)
        .fill_value(0.0f64)
        .virtual_map(
            ".",
            format!("/snapshots/{name}/velocities"),
            (n, 2),
            ..,
            (n, 3),
            hdf5::Selection::try_from(ndarray::s![.., 0..2])?,
        )
        .empty::<f64>()
        .shape((n, 3))
        .create("velocity_xyz")?;
    crate::dims::describe(&ds, "L/T", "particle velocity (vx, vy, 0), for ParaView")?;
    Ok(())
}

/// Pairs (a[s], b[s]) reordered so that row i belongs to particle id i.
fn by_id(p: &Particles, a: &[f64], b: &[f64]) -> Result<Vec<f64>> {
    let n = p.len();
    let mut out = vec![f64::NAN; 2 * n];
    for (s, &id) in p.id.iter().enumerate() {
        let i = id as usize;
        if i >= n {
            return Err(Error::Runtime(format!("particle id {id} in slot {s} is not below N = {n}")));
        }
        out[2 * i] = a[s];
        out[2 * i + 1] = b[s];
    }
    Ok(out)
}

fn flatten<'a>(prefix: &str, v: &'a toml::Value, out: &mut Vec<(String, &'a toml::Value)>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, v, out);
            }
        }
        other => out.push((prefix.to_owned(), other)),
    }
}
