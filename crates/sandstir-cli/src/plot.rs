//! `sandstir plot`: PNG pictures of a run file with plotters (pure Rust, font embedded).
//!
//! - `positions.png`: particle positions at chosen snapshot times, one square panel each (like
//!   the paper's figures 1 and 3);
//! - `pm.png`: the box-occupation histogram P(m) against the Poisson and binomial references
//!   (like figure 2), at the final time and averaged over the snapshots of the steady state (the
//!   rule of `sandstir::analysis::stats`; the second half of the run when it finds none);
//! - `series.png`: E(t) and the index of dispersion D(t), with D = 1 marked;
//! - `phase_profile.png` (a periodic flow): E and D over the phase of the flow period in the steady
//!   state, with error bars, their phase-uniform averages and the stroboscopic values at
//!   phase 0 (`sandstir::analysis::phases`, docs/model.md 7.1);
//! - `clustering.png`: the clustering suite of the final positions (docs/model.md 7.2): D(l) at
//!   every box size with the uniform band, g(r) with its errors (and D2, or why there is
//!   none), and the PDF of the Voronoi areas against the random-point law.

use crate::cli::PlotArgs;
use crate::error::{CliResult, input, runtime};
use crate::output::read::{RunFile, SnapMeta};
use crate::report::num;
use plotters::prelude::*;
use plotters::style::FontStyle;
use sandstir::analysis::boxcount::BoxGrid;
use sandstir::analysis::phases::{PhaseProfile, phase_profile};
use sandstir::analysis::stats::{self, SteadyRule};
use sandstir::sim::Series;
use std::path::{Path, PathBuf};

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";
const BLUE: RGBColor = RGBColor(31, 90, 170);
const ORANGE: RGBColor = RGBColor(220, 110, 20);
const GREY: RGBColor = RGBColor(120, 120, 120);
/// Colours of a mixture's species, in table order (matplotlib's first ten, as
/// `sandstir.plot` draws them).
pub(crate) const SPECIES: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colours of [`SPECIES`] in words, for a film's caption.
pub(crate) const SPECIES_NAMES: [&str; 10] =
    ["blue", "orange", "green", "red", "purple", "brown", "pink", "grey", "olive", "cyan"];

/// A mixture's species in the file: name and the ids (= snapshot rows, which are in id
/// order) of each, in table order; empty for a scene of one kind.
pub(crate) fn species_of(rf: &RunFile) -> Vec<(String, std::ops::Range<usize>)> {
    let Some(scene) = rf.str_attr("scene_toml").ok().and_then(|t| sandstir::scene::Scene::from_toml(&t).ok())
    else {
        return Vec::new();
    };
    let mut first = 0;
    scene
        .species
        .iter()
        .map(|s| {
            let r = first..first + s.count;
            first = r.end;
            (s.name.clone(), r)
        })
        .collect()
}

fn pe<E: std::fmt::Display>(e: E) -> crate::error::Fail {
    runtime(format!("drawing failed: {e}"))
}

/// Draws every picture; returns the list of files written.
pub fn plot(args: &PlotArgs) -> CliResult<String> {
    let rf = RunFile::open(&args.file)?;
    let dir = args.out.clone().unwrap_or_else(|| default_dir(&args.file));
    std::fs::create_dir_all(&dir)
        .map_err(|e| input(format!("cannot create folder `{}`: {e}", dir.display())))?;
    plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
        .map_err(|_| runtime("the embedded font is unreadable"))?;
    let title = title(&rf);
    let mut written = Vec::new();
    let snaps: Vec<SnapMeta> = rf.snapshots()?.into_iter().filter(|s| s.positions).collect();
    if !snaps.is_empty() {
        let chosen = choose(&snaps, &args.times);
        let p = dir.join("positions.png");
        positions(&rf, &chosen, &title, &p)?;
        written.push(p);
    }
    if let Some(p) = pm(&rf, &snaps, &title, &dir)? {
        written.push(p);
    }
    let p = dir.join("series.png");
    series(&rf, &title, &p)?;
    written.push(p);
    if let Some(p) = phase(&rf, &title, &dir)? {
        written.push(p);
    }
    if let Some(p) = clustering(&rf, &title, &dir)? {
        written.push(p);
    }
    Ok(written.iter().map(|p| format!("wrote {}\n", p.display())).collect())
}

fn default_dir(file: &Path) -> PathBuf {
    let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    file.with_file_name(format!("{stem}_plots"))
}

fn title(rf: &RunFile) -> String {
    let name = rf.str_attr("scene_name").unwrap_or_default();
    let n = rf.u64_attr_opt("particles").unwrap_or(0);
    let tau = rf.f64_attr("tau").unwrap_or(f64::NAN);
    let tc = rf.f64_attr("tau_c").unwrap_or(f64::NAN);
    let mut s = format!("{name}  N = {n}, tau = {}", num(tau));
    if tc.is_finite() {
        s.push_str(&format!(", tau_c = {}", num(tc)));
    }
    s
}

/// The snapshots nearest to `times`, or the first, middle and last.
fn choose(snaps: &[SnapMeta], times: &[f64]) -> Vec<SnapMeta> {
    let mut out: Vec<SnapMeta> = if times.is_empty() {
        let k = snaps.len();
        let mut idx = vec![0, k / 2, k - 1];
        idx.dedup();
        idx.into_iter().map(|i| snaps[i].clone()).collect()
    } else {
        times
            .iter()
            .filter_map(|&t| snaps.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs())).cloned())
            .collect()
    };
    out.dedup_by_key(|s| s.step);
    out
}

fn positions(rf: &RunFile, chosen: &[SnapMeta], title: &str, path: &Path) -> CliResult<()> {
    let l = rf.f64_attr("box_length")?;
    let side = 420u32;
    let w = side * chosen.len() as u32;
    let root = BitMapBackend::new(path, (w, side + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let (top, body) = root.split_vertically(40);
    top.titled(title, (FAMILY, 20)).map_err(pe)?;
    let panels = body.split_evenly((1, chosen.len()));
    let species = species_of(rf);
    for (snap, panel) in chosen.iter().zip(panels.iter()) {
        let (xy, n) = rf.pairs(&format!("snapshots/{}/positions", snap.name))?;
        let radius = if n > 20_000 {
            0
        } else if n > 2_000 {
            1
        } else {
            2
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("t = {}", num(snap.t)), (FAMILY, 18))
            .margin(8)
            .margin_right(16)
            .x_label_area_size(28)
            .y_label_area_size(36)
            .build_cartesian_2d(0.0..l, 0.0..l)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&|v| num(*v))
            .y_label_formatter(&|v| num(*v))
            .label_style((FAMILY, 13))
            .draw()
            .map_err(pe)?;
        if species.is_empty() {
            chart
                .draw_series(xy.chunks_exact(2).map(|c| Circle::new((c[0], c[1]), radius, BLACK.filled())))
                .map_err(pe)?;
            continue;
        }
        // A mixture: each species in its colour (rows are in id order, ids species by species).
        for (k, (name, rows)) in species.iter().enumerate() {
            let colour = SPECIES[k % SPECIES.len()];
            let rows = rows.start.min(n)..rows.end.min(n);
            chart
                .draw_series(
                    xy[2 * rows.start..2 * rows.end]
                        .chunks_exact(2)
                        .map(move |c| Circle::new((c[0], c[1]), radius, colour.filled())),
                )
                .map_err(pe)?
                .label(format!("{name} ({})", rows.len()))
                .legend(move |(x, y)| Circle::new((x + 8, y), 4, colour.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 12))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(pe)?;
    }
    root.present().map_err(pe)?;
    Ok(())
}

/// Where the steady state of the file's series starts (the core's rule, `analysis::stats`: E's
/// rule and D's drift test, on period means under periodic forcing), and a label for it; the
/// second half of the run when the rule finds none.
fn steady_window(rf: &RunFile, series: Option<&Series>, last_t: f64) -> (f64, String) {
    let period = rf.forcing_period();
    let rule = SteadyRule { period, ..SteadyRule::default() };
    match series.and_then(|s| stats::steady_start(&s.t, &s.energy, Some(&s.dispersion), &rule).ok().flatten())
    {
        Some(i) => {
            let t0 = series.map_or(0.0, |s| s.t[i]);
            (t0, format!("steady state from t = {}", num(t0)))
        }
        None => (0.5 * last_t, "second half (no steady state found)".into()),
    }
}

/// P(m) at the final time, plus the average over the snapshots of the steady state (of the
/// run's second half when it has none).
fn pm(rf: &RunFile, snaps: &[SnapMeta], title: &str, dir: &Path) -> CliResult<Option<PathBuf>> {
    let Some(fin) = rf.pm()? else { return Ok(None) };
    let l = rf.f64_attr("box_length")?;
    let mut avg: Option<(Vec<f64>, usize, String)> = None;
    if let (Ok(grid), Some(last)) = (BoxGrid::new(fin.kx as usize, fin.ky as usize), snaps.last()) {
        let (from, window) = steady_window(rf, rf.series().ok().as_ref(), last.t);
        let late: Vec<&SnapMeta> = snaps.iter().filter(|s| s.t >= from && s.t > 0.0).collect();
        if late.len() >= 2 {
            let mut acc: Vec<f64> = Vec::new();
            for s in &late {
                let (xy, _) = rf.pairs(&format!("snapshots/{}/positions", s.name))?;
                let (x, y): (Vec<f64>, Vec<f64>) = xy.chunks_exact(2).map(|c| (c[0], c[1])).unzip();
                let h = grid.histogram(&x, &y, l)?;
                if acc.len() < h.fraction.len() {
                    acc.resize(h.fraction.len(), 0.0);
                }
                for (a, f) in acc.iter_mut().zip(&h.fraction) {
                    *a += f;
                }
            }
            acc.iter_mut().for_each(|a| *a /= late.len() as f64);
            avg = Some((acc, late.len(), window));
        }
    }
    let mmax = fin.fraction.len().max(avg.as_ref().map_or(0, |a| a.0.len())).max(fin.poisson.len()).max(3);
    let pmax = fin
        .fraction
        .iter()
        .chain(fin.poisson.iter())
        .chain(avg.iter().flat_map(|a| a.0.iter()))
        .fold(0.0f64, |a, &b| a.max(b))
        * 1.15;
    let path = dir.join("pm.png");
    let root = BitMapBackend::new(&path, (720, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{title}: P(m), {} x {} boxes", fin.kx, fin.ky), (FAMILY, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(-0.5..(mmax as f64 - 0.5), 0.0..pmax.max(1e-3))
        .map_err(pe)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(WHITE)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| num(*v))
        .x_desc("m (particles in a box)")
        .y_desc("P(m)")
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .draw()
        .map_err(pe)?;
    let line = |v: &[f64]| v.iter().enumerate().map(|(m, p)| (m as f64, *p)).collect::<Vec<_>>();
    chart
        .draw_series(LineSeries::new(line(&fin.poisson), GREY.stroke_width(2)))
        .map_err(pe)?
        .label(format!(
            "Poisson, mean {}",
            num(fin.poisson.iter().enumerate().map(|(m, p)| m as f64 * p).sum())
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREY.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(line(&fin.binomial), GREY.mix(0.5).stroke_width(1)))
        .map_err(pe)?
        .label("binomial (exact null)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREY.mix(0.5).stroke_width(1)));
    chart
        .draw_series(fin.fraction.iter().enumerate().map(|(m, p)| {
            Rectangle::new([(m as f64 - 0.35, 0.0), (m as f64 + 0.35, *p)], BLUE.mix(0.55).filled())
        }))
        .map_err(pe)?
        .label(format!("t = {}, D = {}", num(fin.t), num(fin.dispersion)))
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], BLUE.mix(0.55).filled()));
    if let Some((a, k, window)) = &avg {
        chart
            .draw_series(PointSeries::of_element(line(a), 4, ORANGE.filled(), &|c, s, st| {
                EmptyElement::at(c) + Circle::new((0, 0), s, st)
            }))
            .map_err(pe)?
            .label(format!("average of {k} snapshots, {window}"))
            .legend(|(x, y)| Circle::new((x + 10, y), 4, ORANGE.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(pe)?;
    root.present().map_err(pe)?;
    drop(chart);
    drop(root);
    Ok(Some(path))
}

fn series(rf: &RunFile, title: &str, path: &Path) -> CliResult<()> {
    let s = rf.series()?;
    if s.len() < 2 {
        return Err(input(format!(
            "`{}` holds fewer than two records: nothing to draw",
            rf.path().display()
        )));
    }
    let t0 = s.t[0];
    let t1 = s.t[s.len() - 1].max(t0 + f64::MIN_POSITIVE);
    let root = BitMapBackend::new(path, (820, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let (top, bottom) = root.split_vertically(320);
    // E(t): logarithmic when it spans more than two decades.
    // A mixture's species' E, drawn beside the total in their colours.
    let species_e: Vec<(String, RGBColor, &Vec<f64>)> = species_of(rf)
        .iter()
        .enumerate()
        .filter_map(|(k, (name, _))| {
            let col = s.species.iter().find(|(c, _)| c == &format!("energy.{name}"))?;
            Some((name.clone(), SPECIES[k % SPECIES.len()], &col.1))
        })
        .collect();
    // The species' E lines and their legend, on either axis (log or linear).
    macro_rules! draw_species_energy {
        ($chart:ident) => {
            for (name, colour, e) in &species_e {
                let points =
                    s.t.iter()
                        .zip(e.iter())
                        .filter(|(_, e)| **e > 0.0 && e.is_finite())
                        .map(|(t, e)| (*t, *e));
                let colour = *colour;
                $chart
                    .draw_series(LineSeries::new(points, colour.stroke_width(1)))
                    .map_err(pe)?
                    .label(name.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
            }
            if !species_e.is_empty() {
                $chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font((FAMILY, 13))
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(pe)?;
            }
        };
    }
    let pos: Vec<f64> = s
        .energy
        .iter()
        .chain(species_e.iter().flat_map(|(_, _, v)| v.iter()))
        .copied()
        .filter(|e| *e > 0.0 && e.is_finite())
        .collect();
    let (emin, emax) = pos.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &e| (a.min(e), b.max(e)));
    let e_points: Vec<(f64, f64)> = s.t.iter().zip(&s.energy).map(|(t, e)| (*t, *e)).collect();
    let caption = format!("{title}: energy E = <|v|^2>");
    if !pos.is_empty() && emax / emin > 100.0 {
        let e_points: Vec<(f64, f64)> = e_points.into_iter().filter(|p| p.1 > 0.0).collect();
        let mut chart = ChartBuilder::on(&top)
            .caption(caption, (FAMILY, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, (emin * 0.8..emax * 1.25).log_scale())
            .map_err(pe)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_label_formatter(&|v| num(*v))
            .x_desc("t")
            .y_desc("E (log scale)")
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 16))
            .draw()
            .map_err(pe)?;
        chart.draw_series(LineSeries::new(e_points, BLUE.stroke_width(2))).map_err(pe)?;
        draw_species_energy!(chart);
    } else {
        let hi = if emax > 0.0 { emax * 1.1 } else { 1.0 };
        let lo = if emin.is_finite() && emin < emax { (emin - 0.1 * (emax - emin)).max(0.0) } else { 0.0 };
        let mut chart = ChartBuilder::on(&top)
            .caption(caption, (FAMILY, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_label_formatter(&|v| num(*v))
            .y_label_formatter(&|v| num(*v))
            .x_desc("t")
            .y_desc("E")
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 16))
            .draw()
            .map_err(pe)?;
        chart.draw_series(LineSeries::new(e_points, BLUE.stroke_width(2))).map_err(pe)?;
        draw_species_energy!(chart);
    }
    let dmax = s
        .dispersion
        .iter()
        .chain(s.species.iter().filter(|(c, _)| c.starts_with("dispersion.")).flat_map(|(_, v)| v))
        .copied()
        .filter(|d| d.is_finite())
        .fold(1.5f64, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(&bottom)
        .caption("index of dispersion D (1 = uniform, larger = clustered)", (FAMILY, 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, 0.0..dmax)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .x_label_formatter(&|v| num(*v))
        .y_label_formatter(&|v| num(*v))
        .x_desc("t")
        .y_desc("D")
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .draw()
        .map_err(pe)?;
    chart.draw_series(LineSeries::new(vec![(t0, 1.0), (t1, 1.0)], GREY.stroke_width(1))).map_err(pe)?;
    let species = species_of(rf);
    let column =
        |q: &str, name: &str| s.species.iter().find(|(c, _)| c == &format!("{q}.{name}")).map(|(_, v)| v);
    chart
        .draw_series(LineSeries::new(
            s.t.iter().zip(&s.dispersion).filter(|(_, d)| d.is_finite()).map(|(t, d)| (*t, *d)),
            if species.is_empty() { ORANGE.stroke_width(2) } else { BLACK.stroke_width(2) },
        ))
        .map_err(pe)?
        .label("all")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    for (k, (name, _)) in species.iter().enumerate() {
        let colour = SPECIES[k % SPECIES.len()];
        if let Some(d) = column("dispersion", name) {
            chart
                .draw_series(LineSeries::new(
                    s.t.iter().zip(d).filter(|(_, d)| d.is_finite() && **d <= dmax).map(|(t, d)| (*t, *d)),
                    colour.stroke_width(1),
                ))
                .map_err(pe)?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
    }
    if !species.is_empty() {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(pe)?;
    }
    root.present().map_err(pe)?;
    Ok(())
}

/// E and D over the phase of a periodic flow in the steady state (none for a steady flow, or
/// when the steady part holds no whole period).
fn phase(rf: &RunFile, title: &str, dir: &Path) -> CliResult<Option<PathBuf>> {
    let Some(period) = rf.forcing_period() else {
        return Ok(None);
    };
    let s = rf.series()?;
    if s.len() < 2 {
        return Ok(None);
    }
    let (from, window) = steady_window(rf, Some(&s), s.t[s.len() - 1]);
    let bins = stats::record_bins(&s.t, period);
    let profile = |x: &[f64]| phase_profile(&s.t, x, period, from, bins, 0.0, stats::BLOCKS).ok();
    let (Some(e), Some(d)) = (profile(&s.energy), profile(&s.dispersion)) else {
        return Ok(None);
    };
    let path = dir.join("phase_profile.png");
    {
        let root = BitMapBackend::new(&path, (820, 640)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (top, bottom) = root.split_vertically(320);
        let head =
            format!("{title}: E over the phase (T = {}), {window}, {} periods", num(period), d.periods);
        panel(&top, &head, "E", &e)?;
        panel(&bottom, "index of dispersion D over the phase", "D", &d)?;
        root.present().map_err(pe)?;
    }
    Ok(Some(path))
}

/// One phase profile: bin means with 1-se bars, the phase-uniform average (grey line) and the
/// stroboscopic value at phase 0 (orange point), both named in the legend.
fn panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    caption: &str,
    y: &str,
    p: &PhaseProfile,
) -> CliResult<()> {
    let pts: Vec<(f64, f64, f64)> = p
        .phase
        .iter()
        .zip(&p.bins)
        .filter(|(_, b)| b.mean.is_finite())
        .map(|(s, b)| (*s, b.mean, b.se))
        .collect();
    let err = |se: f64| if se.is_finite() { se } else { 0.0 };
    let hi = pts.iter().map(|(_, m, se)| m + err(*se)).fold(f64::MIN, f64::max);
    let lo = pts.iter().map(|(_, m, se)| m - err(*se)).fold(f64::MAX, f64::min);
    let pad = 0.08 * (hi - lo).max(1e-12 * hi.abs().max(1.0));
    let (lo, hi) = (if y == "D" { lo.min(1.0) - pad } else { lo - pad }, hi + pad);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.02f64..1.0, lo..hi)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .x_label_formatter(&|v| num(*v))
        .y_label_formatter(&|v| num(*v))
        .x_desc("phase (0: t = 0 mod T, a switch of the sine flow)")
        .y_desc(y)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .draw()
        .map_err(pe)?;
    let u = p.uniform;
    chart
        .draw_series(LineSeries::new(vec![(0.0, u.mean), (1.0, u.mean)], GREY.stroke_width(1)))
        .map_err(pe)?
        .label(format!("phase-uniform average {} +- {}", num(u.mean), num(u.se)))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], GREY.stroke_width(2)));
    chart
        .draw_series(pts.iter().map(|&(s, m, se)| {
            PathElement::new(vec![(s, m - err(se)), (s, m + err(se))], BLUE.stroke_width(1))
        }))
        .map_err(pe)?;
    chart
        .draw_series(LineSeries::new(pts.iter().map(|&(s, m, _)| (s, m)), BLUE.stroke_width(2)))
        .map_err(pe)?
        .label(format!("{y} in {} phase bins (mean +- se over periods)", p.bins.len()))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
    let st = p.strobe;
    chart
        .draw_series(std::iter::once(Circle::new((0.0, st.mean), 5, ORANGE.filled())))
        .map_err(pe)?
        .label(format!("stroboscopic (phase 0) {} +- {}", num(st.mean), num(st.se)))
        .legend(|(x, y)| Circle::new((x + 8, y), 4, ORANGE.filled()));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(GREY)
        .label_font((FAMILY, 13))
        .draw()
        .map_err(pe)?;
    Ok(())
}

/// The clustering suite of the final positions in three panels (none below 4 particles).
fn clustering(rf: &RunFile, title: &str, dir: &Path) -> CliResult<Option<PathBuf>> {
    use sandstir::analysis::clustering::voronoi::{POISSON_VORONOI_VARIANCE, poisson_voronoi_pdf};
    use sandstir::analysis::clustering::{
        CorrelationDimension, PairCorrelation, ScaleRequest, Scales, VoronoiAreas, pair_request,
        positions_by_id,
    };
    let fin = rf.final_state()?;
    let p = &fin.particles;
    if p.len() < 4 {
        return Ok(None);
    }
    // The scene's analysis parameters (g(r) range, scales per octave); defaults if the
    // recorded scene does not parse (a file of another version).
    let spec = rf
        .str_attr("scene_toml")
        .ok()
        .and_then(|t| sandstir::scene::Scene::from_toml(&t).ok())
        .map(|s| s.analysis)
        .unwrap_or_default();
    let spec = &spec;
    let (x, y) = positions_by_id(p);
    let l = p.length;
    let fail = |e: sandstir::Error| runtime(format!("clustering of the final state: {e}"));
    let scales =
        Scales::measure(&x, &y, l, &ScaleRequest { per_octave: spec.scales_per_octave, histograms: false })
            .map_err(fail)?;
    let g = PairCorrelation::measure(&x, &y, l, &pair_request(spec, x.len(), l)).map_err(fail)?;
    let d2 = CorrelationDimension::measure(&x, &y, l, None).map_err(fail)?;
    let vor = VoronoiAreas::measure(&x, &y, l).map_err(fail)?;
    let path = dir.join("clustering.png");
    let root = BitMapBackend::new(&path, (1500, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let panels = root.split_evenly((1, 3));

    // D(l), log-log, with the band 1 +- 2 sd of uniform positions.
    let sides: Vec<f64> = scales.scales.iter().map(|s| s.side).collect();
    let (lmin, lmax) = (sides.last().copied().unwrap_or(l / 2.0), sides[0]);
    let ds: Vec<f64> = scales.scales.iter().map(|s| s.dispersion.d.max(1e-3)).collect();
    let dhi = ds.iter().copied().fold(2.0f64, f64::max) * 1.5;
    let dlo = ds.iter().copied().fold(0.5f64, f64::min) * 0.7;
    let mut chart = ChartBuilder::on(&panels[0])
        .caption(format!("{title}: D(l), t = {}", num(fin.t)), (FAMILY, 14))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d((lmin * 0.8..lmax * 1.25).log_scale(), (dlo..dhi).log_scale())
        .map_err(pe)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .x_label_formatter(&|v| num(*v))
        .y_label_formatter(&|v| num(*v))
        .x_desc("box side l")
        .y_desc("index of dispersion D")
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 15))
        .draw()
        .map_err(pe)?;
    for sign in [-2.0, 2.0] {
        let band = scales.scales.iter().map(|s| (s.side, (1.0 + sign * s.dispersion.sd_null).max(dlo)));
        chart.draw_series(LineSeries::new(band, GREY.stroke_width(1))).map_err(pe)?;
    }
    chart
        .draw_series(LineSeries::new(sides.iter().copied().zip(ds.iter().copied()), ORANGE.stroke_width(2)))
        .map_err(pe)?
        .label("D(l); grey: uniform, +-2 sd")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], ORANGE.stroke_width(2)));
    chart
        .draw_series(sides.iter().zip(&ds).map(|(s, d)| Circle::new((*s, *d), 3, ORANGE.filled())))
        .map_err(pe)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(GREY)
        .label_font((FAMILY, 13))
        .draw()
        .map_err(pe)?;

    // g(r) with its jackknife errors.
    let centres = g.centres();
    let ghi =
        g.g.iter().zip(&g.error).map(|(a, e)| a + e).filter(|v| v.is_finite()).fold(1.5f64, f64::max) * 1.1;
    let caption = match (&d2.fit, &d2.refusal) {
        (Some(f), _) => format!("pair correlation g(r); D2 = {:.3} +- {:.3}", f.d2, f.error),
        _ => "pair correlation g(r); D2: no power law".to_owned(),
    };
    let mut chart = ChartBuilder::on(&panels[1])
        .caption(caption, (FAMILY, 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..g.edges[g.edges.len() - 1], 0.0..ghi)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .x_label_formatter(&|v| num(*v))
        .y_label_formatter(&|v| num(*v))
        .x_desc("r")
        .y_desc("g(r)")
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 15))
        .draw()
        .map_err(pe)?;
    let r_end = g.edges[g.edges.len() - 1];
    chart.draw_series(LineSeries::new(vec![(0.0, 1.0), (r_end, 1.0)], GREY.stroke_width(1))).map_err(pe)?;
    chart
        .draw_series(
            centres
                .iter()
                .zip(g.g.iter().zip(&g.error))
                .filter(|(_, (v, e))| v.is_finite() && e.is_finite())
                .map(|(r, (v, e))| {
                    PathElement::new(vec![(*r, (v - e).max(0.0)), (*r, v + e)], BLUE.stroke_width(1))
                }),
        )
        .map_err(pe)?;
    chart
        .draw_series(centres.iter().zip(&g.g).map(|(r, v)| Circle::new((*r, *v), 2, BLUE.filled())))
        .map_err(pe)?;

    // Voronoi PDF against the random-point law.
    let (edges, pdf) = vor.pdf(50, 4.0);
    let phi = pdf.iter().copied().fold(0.9f64, f64::max) * 1.1;
    let sd = vor.normalised_sd();
    let mut chart = ChartBuilder::on(&panels[2])
        .caption(
            format!(
                "Voronoi areas / mean: sd {:.3} (random points {:.3})",
                sd,
                POISSON_VORONOI_VARIANCE.sqrt()
            ),
            (FAMILY, 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..4.0, 0.0..phi)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .x_label_formatter(&|v| num(*v))
        .y_label_formatter(&|v| num(*v))
        .x_desc("normalised area")
        .y_desc("PDF")
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 15))
        .draw()
        .map_err(pe)?;
    let steps: Vec<(f64, f64)> =
        edges.windows(2).zip(&pdf).flat_map(|(e, &v)| [(e[0], v), (e[1], v)]).collect();
    chart.draw_series(LineSeries::new(steps, ORANGE.stroke_width(2))).map_err(pe)?;
    chart
        .draw_series(LineSeries::new(
            (0..=200).map(|k| {
                let v = 4.0 * k as f64 / 200.0;
                (v, poisson_voronoi_pdf(v))
            }),
            GREY.stroke_width(2),
        ))
        .map_err(pe)?;
    root.present().map_err(pe)?;
    Ok(Some(dir.join("clustering.png")))
}
