//! Reading a run file back: for `info`, `plot` and `--resume`.

use crate::error::{Error, Result, input};
use crate::{FORMAT, xdmf};
use hdf5::types::VarLenUnicode;
use hdf5::{File, Location};
use sandstir::particles::Particles;
use sandstir::sim::Series;
use sandstir::sim::Totals;
use std::path::{Path, PathBuf};

/// One snapshot's place in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct SnapMeta {
    /// Group name under `/snapshots`.
    pub name: String,
    /// Time.
    pub t: f64,
    /// Step.
    pub step: u64,
    /// Whether it holds positions.
    pub positions: bool,
    /// Whether it holds velocities.
    pub velocities: bool,
}

impl SnapMeta {
    pub(super) fn to_xdmf(&self) -> xdmf::Snap {
        xdmf::Snap {
            name: self.name.clone(),
            t: self.t,
            positions: self.positions,
            velocities: self.velocities,
        }
    }
}

/// The state stored in `/final`.
#[derive(Debug)]
pub struct FinalState {
    /// Particles in slot order, with ids.
    pub particles: Particles,
    /// Steps done.
    pub step: u64,
    /// Time reached.
    pub t: f64,
    /// Time step used.
    pub dt: f64,
    /// Counters since t = 0.
    pub totals: Totals,
    /// Whether the run reached t_end.
    pub complete: bool,
}

/// P(m) as stored in `/pm`.
#[derive(Debug)]
pub struct Pm {
    /// Empirical P(m), m = 0, 1, ...
    pub fraction: Vec<f64>,
    /// Poisson reference.
    pub poisson: Vec<f64>,
    /// Binomial reference.
    pub binomial: Vec<f64>,
    /// Time of the histogram.
    pub t: f64,
    /// Index of dispersion at that time.
    pub dispersion: f64,
    /// Boxes per side.
    pub kx: u64,
    /// Boxes per side.
    pub ky: u64,
}

/// A root attribute's value, of one of the types sandstir writes.
#[derive(Debug, Clone, PartialEq)]
pub enum AttrValue {
    /// A string.
    Text(String),
    /// A float.
    Float(f64),
    /// An unsigned integer (u8, u32 or u64 in the file).
    Int(u64),
}

/// An open run file.
#[derive(Debug)]
pub struct RunFile {
    file: File,
    path: PathBuf,
    format: u32,
}

/// The oldest file layout this sandstir reads (layout 1 lacks the dimension scales, units and
/// snapshot index of layout 2, docs/output.md; everything else reads the same).
pub const OLDEST_FORMAT: u32 = 1;

/// Whether `name`, a member of `/snapshots`, is a snapshot's group (`0000`, `0001`, ...) and
/// not one of the index datasets beside them (layout 2).
pub fn is_snapshot_group(name: &str) -> bool {
    !name.is_empty() && name.bytes().all(|b| b.is_ascii_digit())
}

impl RunFile {
    /// Opens `path` read-only; anything but a sandstir output file is an input error.
    pub fn open(path: &Path) -> Result<RunFile> {
        if !path.exists() {
            return Err(input(format!("`{}`: no such file", path.display())));
        }
        if path.is_dir() {
            return Err(input(format!("`{}` is a directory, not an HDF5 file", path.display())));
        }
        // With HDF5's shared lock, so that a run writing the file knows not to reuse the copy
        // we read (`swap::SafeWriter::claim`); without it if another program holds the file
        // locked for writing (we then read what it last flushed).
        let file = File::open(path)
            .or_else(|_| File::with_options().with_fapl(|p| p.file_locking(false)).open(path))
            .map_err(|_| input(format!("`{}` is not a readable HDF5 file", path.display())))?;
        let mut rf = RunFile { file, path: path.to_owned(), format: 0 };
        match rf.u64_attr_opt("sandstir_format") {
            Some(v) if (u64::from(OLDEST_FORMAT)..=u64::from(FORMAT)).contains(&v) => {
                rf.format = v as u32;
                Ok(rf)
            }
            Some(v) => Err(input(format!(
                "`{}` has file layout {v}, but this sandstir reads layouts {OLDEST_FORMAT} to {FORMAT} \
                 (a newer sandstir wrote it)",
                path.display()
            ))),
            None => {
                Err(input(format!("`{}` is an HDF5 file but not a sandstir output file", path.display())))
            }
        }
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every root attribute that has one of the types sandstir writes (strings, unsigned
    /// integers, floats), by name.
    pub fn root_attributes(&self) -> Vec<(String, AttrValue)> {
        let Ok(names) = self.file.attr_names() else { return Vec::new() };
        names
            .into_iter()
            .filter_map(|name| {
                use hdf5::types::TypeDescriptor as T;
                let a = self.file.attr(&name).ok()?;
                // By the stored type: HDF5 would convert a float to an integer when asked.
                let v = match a.dtype().ok()?.to_descriptor().ok()? {
                    T::VarLenUnicode | T::VarLenAscii | T::FixedAscii(_) | T::FixedUnicode(_) => {
                        AttrValue::Text(a.read_scalar::<VarLenUnicode>().ok()?.as_str().to_owned())
                    }
                    T::Unsigned(_) | T::Boolean => AttrValue::Int(a.read_scalar::<u64>().ok()?),
                    T::Float(_) => AttrValue::Float(a.read_scalar::<f64>().ok()?),
                    _ => return None,
                };
                Some((name, v))
            })
            .collect()
    }

    /// The file's layout version (`sandstir_format`).
    pub fn format(&self) -> u32 {
        self.format
    }

    /// Whether a live `sandstir run` is writing this file now (it holds the file's lock,
    /// `swap`); the file then holds the run's last checkpoint.
    pub fn being_written(&self) -> bool {
        crate::swap::being_written(&self.path)
    }

    /// The underlying file.
    pub fn file(&self) -> &File {
        &self.file
    }

    fn missing(&self, what: &str) -> Error {
        input(format!(
            "`{}` has no {what} (the file is damaged or was not written by sandstir)",
            self.path.display()
        ))
    }

    /// A string attribute of the root.
    pub fn str_attr(&self, name: &str) -> Result<String> {
        str_attr(&self.file, name).ok_or_else(|| self.missing(&format!("attribute `{name}`")))
    }
    /// A float attribute of the root.
    pub fn f64_attr(&self, name: &str) -> Result<f64> {
        num_attr(&self.file, name).ok_or_else(|| self.missing(&format!("attribute `{name}`")))
    }
    /// An unsigned attribute of the root, if present.
    pub fn u64_attr_opt(&self, name: &str) -> Option<u64> {
        let a = self.file.attr(name).ok()?;
        a.read_scalar::<u64>().ok().or_else(|| a.read_scalar::<u32>().ok().map(u64::from))
    }

    /// The flow period when the file's flow is periodic in time (the sine flow, the oscillating
    /// cellular flow: `scene::phases::forcing_period` of the stored scene), else `None`; also
    /// `None` when the stored scene does not parse.
    pub fn forcing_period(&self) -> Option<f64> {
        let scene = sandstir::scene::Scene::from_toml(&self.str_attr("scene_toml").ok()?).ok()?;
        sandstir::scene::phases::forcing_period(&scene)
    }

    /// `/series`.
    pub fn series(&self) -> Result<Series> {
        let g = self.file.group("series").map_err(|_| self.missing("/series"))?;
        for name in super::SERIES {
            if let Ok(d) = g.dataset(name) {
                self.fits(&d, &format!("/series/{name}"), d.size(), 8)?;
            }
        }
        let f = |name: &str| -> Result<Vec<f64>> {
            g.dataset(name)
                .and_then(|d| d.read_raw::<f64>())
                .map_err(|_| self.missing(&format!("/series/{name}")))
        };
        let collisions = g
            .dataset("collisions")
            .and_then(|d| d.read_raw::<u64>())
            .map_err(|_| self.missing("/series/collisions"))?;
        let s = Series {
            t: f("t")?,
            energy: f("energy")?,
            temperature: f("temperature")?,
            dispersion: f("dispersion")?,
            collisions,
            dissipated: f("dissipated")?,
            clustering: sandstir::scene::RecordMeasure::ALL
                .iter()
                .filter(|m| g.link_exists(m.column()))
                .map(|m| Ok((m.column().to_owned(), f(m.column())?)))
                .collect::<Result<Vec<_>>>()?,
            species: {
                // A mixture's columns, in the order of its species (the stored scene's).
                let scene =
                    self.str_attr("scene_toml").ok().and_then(|t| sandstir::scene::Scene::from_toml(&t).ok());
                let names: Vec<&str> = scene
                    .as_ref()
                    .map_or(Vec::new(), |s| s.species.iter().map(|s| s.name.as_str()).collect());
                sandstir::sim::species_columns(&names)
                    .into_iter()
                    .filter(|c| g.link_exists(c))
                    .map(|c| Ok((c.clone(), f(&c)?)))
                    .collect::<Result<Vec<_>>>()?
            },
        };
        let n = s.t.len();
        if s.clustering.iter().chain(&s.species).any(|(_, c)| c.len() != n) {
            return Err(self.missing("consistent /series columns"));
        }
        if [s.energy.len(), s.temperature.len(), s.dispersion.len(), s.collisions.len(), s.dissipated.len()]
            .iter()
            .any(|&l| l != n)
        {
            return Err(self.missing("consistent /series columns"));
        }
        Ok(s)
    }

    /// The snapshots, in time order.
    pub fn snapshots(&self) -> Result<Vec<SnapMeta>> {
        let Ok(g) = self.file.group("snapshots") else { return Ok(Vec::new()) };
        let mut out = Vec::new();
        for name in g.member_names()?.into_iter().filter(|n| is_snapshot_group(n)) {
            let s = g.group(&name)?;
            let (Some(t), Some(step)) =
                (num_attr(&s, "t"), s.attr("step").and_then(|a| a.read_scalar::<u64>()).ok())
            else {
                continue;
            };
            out.push(SnapMeta {
                positions: s.link_exists("positions"),
                velocities: s.link_exists("velocities"),
                name,
                t,
                step,
            });
        }
        out.sort_by_key(|s| s.step);
        Ok(out)
    }

    /// The clustering measures stored with snapshot `snapshot` (a group name).
    pub fn clustering(&self, snapshot: &str) -> Result<Vec<crate::clustering::Stored>> {
        let path = format!("snapshots/{snapshot}");
        let g = self.file.group(&path).map_err(|_| self.missing(&path))?;
        Ok(crate::clustering::read(&g)?)
    }

    /// An (N, 2) dataset as a flat vector, with N.
    pub fn pairs(&self, path: &str) -> Result<(Vec<f64>, usize)> {
        let ds = self.file.dataset(path).map_err(|_| self.missing(path))?;
        let shape = ds.shape();
        if shape.len() != 2 || shape[1] != 2 {
            return Err(self.missing(&format!("{path} of shape (N, 2)")));
        }
        self.fits(&ds, path, shape[0], 2 * 8)?;
        Ok((ds.read_raw::<f64>()?, shape[0]))
    }

    /// Refuses to read `rows` rows of `bytes` each from dataset `ds` (at `path`) when they
    /// could not have been written by sandstir, or would not fit in the memory available: a
    /// damaged or hostile file can declare a dataset of 2^60 rows that HDF5 stores in a few
    /// bytes (chunks never written read as zeros), and allocating for it would abort the
    /// process. sandstir writes every chunk of every dataset, deflate compresses by at most
    /// about 1000:1, so more than 1100 bytes of data per stored byte means a damaged file.
    fn fits(&self, ds: &hdf5::Dataset, path: &str, rows: usize, bytes: usize) -> Result<()> {
        let need = (rows as u128) * (bytes as u128);
        let stored = u128::from(ds.storage_size()).saturating_mul(1100).max(1 << 20);
        let avail = available_memory().map_or(u128::MAX, u128::from);
        if need <= stored.min(avail) {
            return Ok(());
        }
        let gib = |b: u128| b as f64 / f64::from(1u32 << 30);
        let why = if need > stored {
            format!("but stores only {} bytes", ds.storage_size())
        } else {
            format!("more than the {:.1} GiB of memory available", gib(avail))
        };
        Err(input(format!(
            "`{}`: {path} declares {rows} rows ({:.1} GiB), {why} (the file is damaged or was not \
             written by sandstir)",
            self.path.display(),
            gib(need)
        )))
    }

    /// `/final`.
    pub fn final_state(&self) -> Result<FinalState> {
        let g = self.file.group("final").map_err(|_| self.missing("/final state"))?;
        // The engine that continues the state needs its own buffers too: check the memory
        // for both before reading anything.
        if let Ok(ds) = self.file.dataset("final/positions") {
            let n = ds.shape().first().copied().unwrap_or(0);
            self.fits(&ds, "/final/positions", n, 16)?;
            let avail = available_memory().map_or(u128::MAX, u128::from);
            if (n as u128) * (ENGINE_BYTES_PER_PARTICLE as u128) > avail {
                return Err(input(format!(
                    "`{}`: continuing its {n} particles needs more than the {:.1} GiB of memory available",
                    self.path.display(),
                    avail as f64 / f64::from(1u32 << 30)
                )));
            }
        }
        let (pos, n) = self.pairs("final/positions")?;
        let (vx, vy) = if g.link_exists("velocities") {
            let (v, nv) = self.pairs("final/velocities")?;
            if nv != n {
                return Err(self.missing("/final/velocities with one row per particle"));
            }
            unzip(&v)
        } else {
            (Vec::new(), Vec::new())
        };
        let (x, y) = unzip(&pos);
        for name in ["ids", "last_collision"] {
            if let Ok(d) = g.dataset(name) {
                self.fits(&d, &format!("/final/{name}"), d.size(), 8)?;
            }
        }
        let id =
            g.dataset("ids").and_then(|d| d.read_raw::<u32>()).map_err(|_| self.missing("/final/ids"))?;
        let last_collision = if g.link_exists("last_collision") {
            g.dataset("last_collision")?.read_raw::<f64>()?
        } else {
            Vec::new()
        };
        let u = |name: &str| -> Result<u64> {
            g.attr(name)
                .and_then(|a| a.read_scalar::<u64>())
                .map_err(|_| self.missing(&format!("/final attribute `{name}`")))
        };
        let f = |name: &str| -> Result<f64> {
            num_attr(&g, name).ok_or_else(|| self.missing(&format!("/final attribute `{name}`")))
        };
        let totals = Totals {
            collisions: u("collisions")?,
            initiations: u("initiations")?,
            lonely: u("lonely")?,
            still: u("still")?,
            tc_elastic: u("tc_elastic")?,
            dissipated: f("dissipated")?,
        };
        let complete =
            g.attr("complete").and_then(|a| a.read_scalar::<u8>()).map(|c| c != 0).unwrap_or(false);
        Ok(FinalState {
            particles: Particles { length: self.f64_attr("box_length")?, x, y, vx, vy, id, last_collision },
            step: u("step")?,
            t: f("t")?,
            dt: f("dt")?,
            totals,
            complete,
        })
    }

    /// `/pm`, if present.
    pub fn pm(&self) -> Result<Option<Pm>> {
        let Ok(g) = self.file.group("pm") else { return Ok(None) };
        let col = |name: &str| g.dataset(name).and_then(|d| d.read_raw::<f64>());
        let u = |name: &str| g.attr(name).and_then(|a| a.read_scalar::<u64>()).unwrap_or(0);
        Ok(Some(Pm {
            fraction: col("fraction")?,
            poisson: col("poisson")?,
            binomial: col("binomial")?,
            t: num_attr(&g, "t").unwrap_or(f64::NAN),
            dispersion: num_attr(&g, "dispersion").unwrap_or(f64::NAN),
            kx: u("kx"),
            ky: u("ky"),
        }))
    }
}

/// Bytes per particle of a continued state: its columns as read (48) and the engine's own
/// buffers (80, above every model's estimate in `sandstir::sim::memory`).
const ENGINE_BYTES_PER_PARTICLE: usize = 128;

use sandstir::sim::memory::available_memory;

fn unzip(v: &[f64]) -> (Vec<f64>, Vec<f64>) {
    v.chunks_exact(2).map(|c| (c[0], c[1])).unzip()
}

/// A string attribute, if present.
pub fn str_attr(loc: &Location, name: &str) -> Option<String> {
    loc.attr(name).ok()?.read_scalar::<VarLenUnicode>().ok().map(|s| s.as_str().to_owned())
}

/// A float attribute, if present.
pub fn num_attr(loc: &Location, name: &str) -> Option<f64> {
    loc.attr(name).ok()?.read_scalar::<f64>().ok()
}
