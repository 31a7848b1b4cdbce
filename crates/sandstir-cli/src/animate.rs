//! `sandstir animate`: a film of a run file's stored snapshots, one frame per snapshot (or
//! every k-th), the particles coloured by species in a mixture, else by speed when the run stored velocities, with the time
//! and the index of dispersion D of that frame above it.
//!
//! GIF is drawn by plotters (pure Rust); MP4 needs `ffmpeg` on the PATH, which gets the frames
//! as PNG files. The film is written under a temporary name beside the target and moved into
//! place at the end, so the target never holds half a film.

use crate::cli::AnimateArgs;
use crate::error::{CliResult, input, runtime};
use crate::output::read::{RunFile, SnapMeta};
use crate::report::num;
use plotters::prelude::*;
use plotters::style::FontStyle;
use sandstir::analysis::boxcount::BoxGrid;
use std::path::{Path, PathBuf};

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Frames per second, and frame side in pixels: the valid ranges.
const FPS: std::ops::RangeInclusive<u32> = 1..=60;
const SIZE: std::ops::RangeInclusive<u32> = 200..=2000;

fn pe<E: std::fmt::Display>(e: E) -> crate::error::Fail {
    runtime(format!("drawing failed: {e}"))
}

/// What kind of film `out` names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Gif,
    Mp4,
}

/// The film's path: `--out`, or FILE with `.gif`.
fn target(args: &AnimateArgs) -> CliResult<(PathBuf, Kind)> {
    let out = args.out.clone().unwrap_or_else(|| args.file.with_extension("gif"));
    let ext = out.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
    let kind = match ext.as_str() {
        "gif" => Kind::Gif,
        "mp4" => Kind::Mp4,
        _ => {
            return Err(input(format!(
                "--out: `{}` must end in .gif or .mp4 (MP4 needs ffmpeg on the PATH)",
                out.display()
            )));
        }
    };
    Ok((out, kind))
}

/// Draws the film; returns the line that names what was written.
pub fn animate(args: &AnimateArgs) -> CliResult<String> {
    if !FPS.contains(&args.fps) {
        return Err(input(format!("--fps: {} is out of range (1 to 60 frames per second)", args.fps)));
    }
    if !SIZE.contains(&args.size) {
        return Err(input(format!("--size: {} is out of range (200 to 2000 pixels)", args.size)));
    }
    if args.every == 0 {
        return Err(input("--every: 0 is out of range (1 or more: every k-th snapshot)"));
    }
    let (out, kind) = target(args)?;
    let ffmpeg = match kind {
        Kind::Mp4 => Some(find_ffmpeg().ok_or_else(|| {
            input(format!(
                "--out: `{}`: MP4 needs ffmpeg on the PATH (apt-get install ffmpeg), or write a GIF: --out {}",
                out.display(),
                out.with_extension("gif").display()
            ))
        })?),
        Kind::Gif => None,
    };
    let rf = RunFile::open(&args.file)?;
    let snaps: Vec<SnapMeta> =
        rf.snapshots()?.into_iter().filter(|s| s.positions).step_by(args.every).collect();
    if snaps.is_empty() {
        return Err(input(format!(
            "`{}` holds no stored positions to animate (the scene needs output.positions = true; \
             output.snapshot_every sets how many frames a run stores, docs/output.md)",
            args.file.display()
        )));
    }
    plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
        .map_err(|_| runtime("the embedded font is unreadable"))?;
    let film = Film::new(&rf, args.size)?;
    let tmp = temporary(&out, kind);
    let _guard = RemoveOnDrop(tmp.clone());
    match kind {
        Kind::Gif => {
            let delay = 1000 / args.fps;
            let root = BitMapBackend::gif(&tmp, (args.size, args.size + film.header), delay)
                .map_err(pe)?
                .into_drawing_area();
            for snap in &snaps {
                film.frame(&rf, snap, &root)?;
                root.present().map_err(pe)?;
            }
            drop(root);
        }
        Kind::Mp4 => {
            let dir = tmp.with_extension("frames");
            std::fs::create_dir_all(&dir)
                .map_err(|e| runtime(format!("cannot create `{}`: {e}", dir.display())))?;
            let _frames = RemoveDirOnDrop(dir.clone());
            for (i, snap) in snaps.iter().enumerate() {
                let png = dir.join(format!("frame_{i:06}.png"));
                let root = BitMapBackend::new(&png, (args.size, args.size + film.header)).into_drawing_area();
                film.frame(&rf, snap, &root)?;
                root.present().map_err(pe)?;
            }
            encode_mp4(ffmpeg.as_deref().unwrap_or(Path::new("ffmpeg")), &dir, args.fps, &tmp)?;
        }
    }
    std::fs::rename(&tmp, &out).map_err(|e| input(format!("cannot write `{}`: {e}", out.display())))?;
    Ok(format!(
        "wrote {} ({} frames of {} x {} pixels, {} per second, t = {} to {})\n",
        out.display(),
        snaps.len(),
        args.size,
        args.size + film.header,
        args.fps,
        num(snaps[0].t),
        num(snaps[snaps.len() - 1].t)
    ))
}

/// `.NAME.tmp.EXT` beside `out`, with the film's extension (plotters and ffmpeg pick the format
/// from it).
fn temporary(out: &Path, kind: Kind) -> PathBuf {
    let name = out.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let ext = match kind {
        Kind::Gif => "gif",
        Kind::Mp4 => "mp4",
    };
    out.with_file_name(format!(".{name}.{}.tmp.{ext}", std::process::id()))
}

/// Removes a file when dropped (after the rename there is nothing left to remove).
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Removes a folder when dropped.
struct RemoveDirOnDrop(PathBuf);

impl Drop for RemoveDirOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// `ffmpeg` on the PATH, if any.
fn find_ffmpeg() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join("ffmpeg")).find(|p| p.is_file())
}

/// Encodes `dir/frame_%06d.png` into the H.264 MP4 `out` (yuv420p, which every player
/// plays; the frame side is even).
fn encode_mp4(ffmpeg: &Path, dir: &Path, fps: u32, out: &Path) -> CliResult<()> {
    let r = std::process::Command::new(ffmpeg)
        .args(["-y", "-loglevel", "error", "-framerate", &fps.to_string(), "-i"])
        .arg(dir.join("frame_%06d.png"))
        .args(["-vf", "scale=trunc(iw/2)*2:trunc(ih/2)*2", "-pix_fmt", "yuv420p", "-c:v", "libx264"])
        .arg(out)
        .output()
        .map_err(|e| runtime(format!("cannot run ffmpeg: {e}")))?;
    if !r.status.success() {
        let err = String::from_utf8_lossy(&r.stderr);
        return Err(runtime(format!("ffmpeg failed: {}", err.trim())));
    }
    Ok(())
}

/// What every frame shares: the box, the grid of D, the colour scale and the title.
struct Film {
    length: f64,
    grid: BoxGrid,
    /// The largest speed over all frames (the top of the colour scale), if velocities exist.
    top_speed: Option<f64>,
    title: String,
    header: u32,
    radius: i32,
    /// A mixture's species (name, ids = snapshot rows): the dots are coloured by species
    /// instead of speed. Empty for a scene of one kind.
    species: Vec<(String, std::ops::Range<usize>)>,
}

impl Film {
    fn new(rf: &RunFile, size: u32) -> CliResult<Film> {
        let kx = rf.u64_attr_opt("box_kx").unwrap_or(0) as usize;
        let ky = rf.u64_attr_opt("box_ky").unwrap_or(0) as usize;
        let grid =
            BoxGrid::new(kx, ky).map_err(|e| input(format!("`{}`: box grid: {e}", rf.path().display())))?;
        let n = rf.u64_attr_opt("particles").unwrap_or(0);
        let mut top = None::<f64>;
        for s in rf.snapshots()?.iter().filter(|s| s.velocities) {
            let (v, _) = rf.pairs(&format!("snapshots/{}/velocities", s.name))?;
            let m = v.chunks_exact(2).map(|c| c[0].hypot(c[1])).fold(0.0f64, f64::max);
            top = Some(top.map_or(m, |t| t.max(m)));
        }
        let scene = rf.str_attr("scene_name").unwrap_or_default();
        let species = crate::plot::species_of(rf);
        Ok(Film {
            species,
            length: rf.f64_attr("box_length")?,
            grid,
            top_speed: top.filter(|t| *t > 0.0),
            title: if scene.is_empty() { format!("N = {n}") } else { format!("{scene}, N = {n}") },
            header: 56,
            // Dots small enough not to hide the structure at large N.
            radius: match (n, size) {
                (n, _) if n > 50_000 => 0,
                (n, s) if n > 5_000 || s < 400 => 1,
                _ => 2,
            },
        })
    }

    fn frame<DB: DrawingBackend>(
        &self,
        rf: &RunFile,
        snap: &SnapMeta,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> CliResult<()>
    where
        DB::ErrorType: 'static,
    {
        let (xy, _) = rf.pairs(&format!("snapshots/{}/positions", snap.name))?;
        let (x, y): (Vec<f64>, Vec<f64>) = xy.chunks_exact(2).map(|c| (c[0], c[1])).unzip();
        let d = self.grid.dispersion(&x, &y, self.length).map(|d| d.d).unwrap_or(f64::NAN);
        let speeds = match (self.top_speed, snap.velocities) {
            (Some(_), true) if self.species.is_empty() => {
                let (v, _) = rf.pairs(&format!("snapshots/{}/velocities", snap.name))?;
                Some(v.chunks_exact(2).map(|c| c[0].hypot(c[1])).collect::<Vec<f64>>())
            }
            _ => None,
        };
        root.fill(&WHITE).map_err(pe)?;
        let (top, body) = root.split_vertically(self.header);
        let scale = if speeds.is_some() {
            format!("; colour: speed 0 to {}", num(self.top_speed.unwrap_or(0.0)))
        } else if !self.species.is_empty() {
            let names: Vec<String> = self
                .species
                .iter()
                .enumerate()
                .map(|(k, (n, _))| {
                    format!("{n} {}", crate::plot::SPECIES_NAMES[k % crate::plot::SPECIES_NAMES.len()])
                })
                .collect();
            format!("; {}", names.join(", "))
        } else {
            String::new()
        };
        top.draw_text(&self.title, &(FAMILY, 16).into_text_style(&top), (10, 6)).map_err(pe)?;
        top.draw_text(
            &format!("t = {}   D = {}{scale}", num(snap.t), num(d)),
            &(FAMILY, 16).into_text_style(&top),
            (10, 30),
        )
        .map_err(pe)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(6)
            .build_cartesian_2d(0.0..self.length, 0.0..self.length)
            .map_err(pe)?;
        chart.configure_mesh().disable_mesh().disable_axes().draw().map_err(pe)?;
        chart
            .plotting_area()
            .draw(&Rectangle::new([(0.0, 0.0), (self.length, self.length)], BLACK.stroke_width(1)))
            .map_err(pe)?;
        let colour = |i: usize| -> RGBColor {
            if let Some(k) = self.species.iter().position(|(_, r)| r.contains(&i)) {
                return crate::plot::SPECIES[k % crate::plot::SPECIES.len()];
            }
            match (&speeds, self.top_speed) {
                (Some(s), Some(top)) => viridis((s[i] / top).clamp(0.0, 1.0)),
                _ => RGBColor(20, 20, 20),
            }
        };
        chart
            .draw_series(
                x.iter()
                    .zip(&y)
                    .enumerate()
                    .map(|(i, (a, b))| Circle::new((*a, *b), self.radius, colour(i).filled())),
            )
            .map_err(pe)?;
        Ok(())
    }
}

/// The viridis colour map at `f` in [0, 1], linear between five of its stops.
fn viridis(f: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let s = f * (STOPS.len() - 1) as f64;
    let i = (s.floor() as usize).min(STOPS.len() - 2);
    let w = s - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * w).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}
