//! The clustering measures a scene stores with every snapshot (`analysis.snapshots`,
//! docs/model.md 7.2, docs/output.md): one group per measure under
//! `/snapshots/NNNN/clustering/`, its arrays as 1-D datasets, its numbers as attributes.

use sandstir::analysis::clustering::voronoi::POISSON_VORONOI_VARIANCE;
use sandstir::analysis::clustering::{
    CorrelationDimension, PairCorrelation, ScaleRequest, Scales, VoronoiAreas, pair_request, positions_by_id,
};
use sandstir::scene::SnapshotMeasure;
use sandstir::sim::Simulation;

/// Owned names for a measure's (name, value) list.
fn named<T>(v: Vec<(&str, T)>) -> Vec<(String, T)> {
    v.into_iter().map(|(k, x)| (k.to_owned(), x)).collect()
}

/// The measures `asked` of the simulation's current positions (in particle-id order, so that
/// they do not depend on the slot order).
pub fn measure(sim: &Simulation, asked: &[SnapshotMeasure]) -> Vec<Stored> {
    let p = sim.particles();
    let spec = &sim.scene().analysis;
    let (x, y) = positions_by_id(p);
    let mut out = measure_points(&x, &y, p.length, spec, asked, "");
    if sim.scene().is_mixture() {
        // Each species' own measures, `NAME.SPECIES` (docs/output.md): ids, and so the rows of
        // the id-ordered positions, run species by species.
        for (name, r, _) in sim.species_slots() {
            out.extend(measure_points(&x[r.clone()], &y[r], p.length, spec, asked, &format!(".{name}")));
        }
    }
    out
}

/// The measures `asked` of the points (x, y) in the box of side `l`, each stored under its
/// name followed by `suffix`.
fn measure_points(
    x: &[f64],
    y: &[f64],
    l: f64,
    spec: &sandstir::scene::AnalysisSpec,
    asked: &[SnapshotMeasure],
    suffix: &str,
) -> Vec<Stored> {
    asked
        .iter()
        .map(|&m| {
            let mut out = Stored { name: format!("{}{suffix}", m.name()), ..Stored::default() };
            let fail = |out: &mut Stored, e: sandstir::Error| out.note = Some(e.to_string());
            match m {
                SnapshotMeasure::Scales => {
                    let req = ScaleRequest { per_octave: spec.scales_per_octave, histograms: false };
                    match Scales::measure(x, y, l, &req) {
                        Ok(s) => {
                            let col = |f: &dyn Fn(&sandstir::analysis::clustering::Scale) -> f64| {
                                s.scales.iter().map(f).collect::<Vec<f64>>()
                            };
                            out.columns = named(vec![
                                ("side", col(&|c| c.side)),
                                ("d", col(&|c| c.dispersion.d)),
                                ("d_null_sd", col(&|c| c.dispersion.sd_null)),
                                ("excess", col(&|c| c.excess)),
                                ("excess_null_sd", col(&|c| c.excess_sd_null)),
                            ]);
                        }
                        Err(e) => fail(&mut out, e),
                    }
                }
                SnapshotMeasure::PairCorrelation => {
                    match PairCorrelation::measure(x, y, l, &pair_request(spec, x.len(), l)) {
                        Ok(g) => {
                            out.columns = named(vec![
                                ("r", g.centres()),
                                ("g", g.g.clone()),
                                ("error", g.error.clone()),
                                ("null_sd", g.null_sd.clone()),
                            ]);
                        }
                        Err(e) => fail(&mut out, e),
                    }
                }
                SnapshotMeasure::CorrelationDimension => match CorrelationDimension::measure(x, y, l, None) {
                    Ok(c) => {
                        let fit = c.fit.as_ref();
                        let nan = f64::NAN;
                        out.scalars = named(vec![
                            ("d2", fit.map_or(nan, |f| f.d2)),
                            ("d2_error", fit.map_or(nan, |f| f.error)),
                            ("fit_r_min", fit.map_or(nan, |f| f.r_lo)),
                            ("fit_r_max", fit.map_or(nan, |f| f.r_hi)),
                            ("fit_p_value", fit.map_or(nan, |f| f.p_value)),
                        ]);
                        out.columns =
                            named(vec![("r", c.correlation.centres()), ("g", c.correlation.g.clone())]);
                        out.note = c.refusal;
                    }
                    Err(e) => fail(&mut out, e),
                },
                SnapshotMeasure::Voronoi => match VoronoiAreas::measure(x, y, l) {
                    Ok(v) => {
                        out.scalars = named(vec![
                            ("sd", v.normalised_sd()),
                            ("sd_error", v.normalised_sd_error(x, y)),
                            ("sd_random", POISSON_VORONOI_VARIANCE.sqrt()),
                            ("coincident", v.coincident as f64),
                        ]);
                        out.columns = named(vec![("areas", v.areas)]);
                    }
                    Err(e) => fail(&mut out, e),
                },
            }
            out
        })
        .collect()
}

/// A measure read back from a snapshot: its arrays, numbers and note, by name.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Stored {
    /// Group name (`scales`, `pair_correlation`, `correlation_dimension`, `voronoi`).
    pub name: String,
    /// 1-D arrays.
    pub columns: Vec<(String, Vec<f64>)>,
    /// Numbers.
    pub scalars: Vec<(String, f64)>,
    /// The refusal or error text, if any.
    pub note: Option<String>,
}

/// Reads `/snapshots/NAME/clustering` (empty when the snapshot has none).
pub fn read(snapshot: &hdf5::Group) -> hdf5::Result<Vec<Stored>> {
    let Ok(c) = snapshot.group("clustering") else { return Ok(Vec::new()) };
    let mut out = Vec::new();
    for name in c.member_names()? {
        let g = c.group(&name)?;
        let mut m = Stored { name, ..Stored::default() };
        for key in g.member_names()? {
            m.columns.push((key.clone(), g.dataset(&key)?.read_raw::<f64>()?));
        }
        for key in g.attr_names()? {
            if key == "note" {
                m.note = crate::read::str_attr(&g, "note");
            } else {
                m.scalars.push((key.clone(), g.attr(&key)?.read_scalar::<f64>()?));
            }
        }
        out.push(m);
    }
    Ok(out)
}

/// Writes measures read by [`read`] into `snapshot` (copying a snapshot between files).
pub fn write(snapshot: &hdf5::Group, stored: &[Stored]) -> hdf5::Result<()> {
    if stored.is_empty() {
        return Ok(());
    }
    let c = snapshot.create_group_builder().obj_track_times(false).create("clustering")?;
    for m in stored {
        let g = c.create_group_builder().obj_track_times(false).create(m.name.as_str())?;
        for (key, data) in &m.columns {
            let ds = g.new_dataset::<f64>().shape(data.len()).create(key.as_str())?;
            ds.write_raw(data.as_slice())?;
            crate::dims::describe_named(&ds, key)?;
        }
        for (key, v) in &m.scalars {
            crate::set_attr(&g, key, v)?;
        }
        if let Some(note) = &m.note {
            crate::set_str(&g, "note", note)?;
        }
    }
    Ok(())
}
