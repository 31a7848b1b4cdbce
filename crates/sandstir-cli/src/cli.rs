//! Command-line arguments (clap derive).

use clap::{Args, Parser, Subcommand};
use std::ffi::OsString;
use std::path::PathBuf;

/// Heavy inelastic grains stirred by a chaotic flow (DSMC; López & Puglisi).
///
/// A scene (a TOML file, or a bundled name such as `paper/fig1b`) goes in; an HDF5 file with
/// the time series, snapshots, P(m) and the final state comes out, and `plot` turns it into
/// pictures.
#[derive(Debug, Parser)]
#[command(name = "sandstir", version, max_term_width = 100)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// List the bundled scenes.
    Scenes,
    /// Validate a scene and print its time scales, time step, cost and regime.
    Check(CheckArgs),
    /// Run a scene and write an HDF5 file (and an XDMF sidecar for ParaView).
    Run(RunArgs),
    /// Measure the largest Lyapunov exponent of a scene's free flight (collisions ignored).
    Lyapunov(LyapunovArgs),
    /// Run a scene at dt and dt/2 (optionally 2N particles, half and twice the collision
    /// cells), several seeds each, and say whether its statistics agree (docs/model.md 6.1).
    Converge(ConvergeArgs),
    /// Summarise what an output file holds.
    Info(InfoArgs),
    /// Draw PNG pictures from an output file (a sweep directory's phase diagram: the Python
    /// package's `sandstir plot DIR`).
    Plot(PlotArgs),
    /// Make a film (GIF, or MP4 with ffmpeg) of an output file's stored snapshots.
    Animate(AnimateArgs),
    /// Parameter sweeps run on Dask: provided by the Python package's `sandstir` command
    /// (`pip install .[sweep]`, docs/sweeps.md); this binary only says so.
    #[command(disable_help_flag = true)]
    Sweep {
        /// Ignored: the arguments of the Python package's `sandstir sweep`.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
        rest: Vec<OsString>,
    },
}

/// A scene and its overrides.
#[derive(Debug, Args)]
pub struct SceneArgs {
    /// Scene file (TOML) or bundled scene name (see `sandstir scenes`).
    #[arg(value_name = "SCENE")]
    pub scene: String,
    /// Override a scene field, e.g. `--set collisions.restitution=0.8` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Random seed (same as `--set run.seed=N`).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
}

/// `sandstir check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
}

/// `sandstir run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scene file or bundled name. Not needed with --resume, which reads the scene from the file.
    #[arg(value_name = "SCENE", required_unless_present = "resume")]
    pub scene: Option<String>,
    /// Output file [default: the scene's name with .h5, in the current directory].
    #[arg(long, short, value_name = "FILE.h5")]
    pub out: Option<PathBuf>,
    /// Override a scene field, e.g. `--set collisions.restitution=0.8` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Random seed (same as `--set run.seed=N`).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Worker threads (results do not depend on it) [default: all cores].
    #[arg(long, short = 'j', value_name = "N")]
    pub threads: Option<usize>,
    /// No progress bar and no summary.
    #[arg(long, short)]
    pub quiet: bool,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
    /// Continue the run stored in FILE.h5 from its final state, bit for bit as if it had never
    /// stopped. Extend it with `--set run.t_end=...`. Writes into FILE.h5 unless --out is given.
    #[arg(long, value_name = "FILE.h5", conflicts_with = "scene")]
    pub resume: Option<PathBuf>,
}

/// `sandstir lyapunov`.
#[derive(Debug, Args)]
pub struct LyapunovArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Initial conditions (at least 2).
    #[arg(long, value_name = "N", default_value_t = 50)]
    pub particles: usize,
    /// Flow periods measured.
    #[arg(long, value_name = "N", default_value_t = 50)]
    pub periods: usize,
    /// Flow periods discarded before measuring.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub discard: usize,
    /// Time step [default: T/2 for tracers in the sine flow (exact there), else the scene's
    /// automatic dt].
    #[arg(long, value_name = "DT")]
    pub dt: Option<f64>,
}

/// `sandstir converge`.
#[derive(Debug, Args)]
pub struct ConvergeArgs {
    /// Scene file (TOML) or bundled scene name (see `sandstir scenes`).
    #[arg(value_name = "SCENE")]
    pub scene: String,
    /// Override a scene field, e.g. `--set run.t_end=200` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Seeds per resolution: 1, 2, ..., N (the seed spread enters the error bars).
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub seeds: u64,
    /// Also run with twice the particles.
    #[arg(long)]
    pub particles: bool,
    /// Also run with half and twice the collision cells (hard-disk and maxwell).
    #[arg(long)]
    pub cells: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `sandstir info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// An output file of `sandstir run`.
    #[arg(value_name = "FILE.h5")]
    pub file: PathBuf,
}

/// `sandstir animate`.
#[derive(Debug, Args)]
pub struct AnimateArgs {
    /// An output file of `sandstir run`.
    #[arg(value_name = "FILE.h5")]
    pub file: PathBuf,
    /// The film: FILE.gif, or FILE.mp4 (needs ffmpeg on the PATH) [default: FILE with .gif].
    #[arg(long, short, value_name = "FILM")]
    pub out: Option<PathBuf>,
    /// Frames per second, 1 to 60.
    #[arg(long, default_value_t = 10)]
    pub fps: u32,
    /// Side of the square panel in pixels, 200 to 2000.
    #[arg(long, default_value_t = 600)]
    pub size: u32,
    /// Use every k-th stored snapshot.
    #[arg(long, default_value_t = 1, value_name = "K")]
    pub every: usize,
}

/// `sandstir plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// An output file of `sandstir run`.
    #[arg(value_name = "FILE.h5")]
    pub file: PathBuf,
    /// Folder for the PNG files [default: FILE without .h5, plus `_plots`].
    #[arg(long, short, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Times of the position pictures (nearest snapshot each; repeatable or comma-separated)
    /// [default: the first, middle and last snapshot].
    #[arg(long, value_name = "T", value_delimiter = ',')]
    pub times: Vec<f64>,
}
