//! What a run records: cumulative counters, the time series and diagnostics.

use crate::collide::CollisionStats;

/// Why the observer is called.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// A time-series record was just taken.
    Record,
    /// A snapshot time was reached (positions are worth saving).
    Snapshot,
}

/// Cumulative collision counters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Totals {
    /// Collisions performed.
    pub collisions: u64,
    /// Fixed-rate initiations (attempts).
    pub initiations: u64,
    /// Initiators without an admissible neighbour.
    pub lonely: u64,
    /// Initiators whose neighbours all shared their velocity.
    pub still: u64,
    /// Collisions made elastic by the TC guard.
    pub tc_elastic: u64,
    /// Kinetic energy dissipated by collisions, sum over particles (not per particle).
    pub dissipated: f64,
}

impl Totals {
    pub(crate) fn add(&mut self, s: &CollisionStats) {
        self.collisions += s.collisions;
        self.initiations += s.initiations;
        self.lonely += s.lonely;
        self.still += s.still;
        self.tc_elastic += s.tc_elastic;
        self.dissipated += s.dissipated;
    }
}

/// Time series, one entry per record (column-wise).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Time.
    pub t: Vec<f64>,
    /// E = <|v|^2>.
    pub energy: Vec<f64>,
    /// Granular temperature `<|v - <v>|^2>/2`.
    pub temperature: Vec<f64>,
    /// Index of dispersion D of the positions.
    pub dispersion: Vec<f64>,
    /// Cumulative collisions.
    pub collisions: Vec<u64>,
    /// Cumulative kinetic energy dissipated by collisions (total, not per particle).
    pub dissipated: Vec<f64>,
    /// The clustering columns the scene asks for (`analysis.record`, docs/model.md 7.2), by
    /// column name, in the scene's order; empty when it asks for none.
    pub clustering: Vec<(String, Vec<f64>)>,
    /// Per species of a mixture (docs/model.md 3.8), species by species in the scene's order:
    /// `energy.NAME` (`<|v|^2>` of the species), `temperature.NAME` (`m <|v - <v>|^2>/2` with
    /// the species' mean and mass) and `dispersion.NAME` (D of the species' positions); empty for
    /// a scene of one kind.
    pub species: Vec<(String, Vec<f64>)>,
}

/// Every per-species column a mixture of these species can have, in the order
/// [`Series::species`] holds them: per species, the [`SPECIES_QUANTITIES`] and then the
/// clustering columns (`voronoi_sd.NAME`, `d2.NAME`) that exist when `analysis.record` asks.
pub fn species_columns(names: &[&str]) -> Vec<String> {
    let quantities: Vec<&str> = SPECIES_QUANTITIES
        .iter()
        .copied()
        .chain(crate::scene::RecordMeasure::ALL.iter().map(|m| m.column()))
        .collect();
    names.iter().flat_map(|n| quantities.iter().map(move |q| format!("{q}.{n}"))).collect()
}

/// The quantities recorded per species.
pub const SPECIES_QUANTITIES: [&str; 3] = ["energy", "temperature", "dispersion"];

/// Appends `theirs` to `mine` by column name; a column only one side has is NaN where the other
/// side has no value, so that every column stays `len` long (`before` records preceded).
fn extend_named(
    mine: &mut Vec<(String, Vec<f64>)>,
    theirs: &[(String, Vec<f64>)],
    before: usize,
    len: usize,
) {
    for (name, col) in theirs {
        match mine.iter_mut().find(|(n, _)| n == name) {
            Some((_, m)) => m.extend_from_slice(col),
            None => {
                let mut padded = vec![f64::NAN; before];
                padded.extend_from_slice(col);
                mine.push((name.clone(), padded));
            }
        }
    }
    for (_, col) in mine.iter_mut() {
        col.resize(len, f64::NAN);
    }
}

impl Series {
    pub(crate) fn push(&mut self, t: f64, e: f64, temp: f64, d: f64, totals: &Totals) {
        self.t.push(t);
        self.energy.push(e);
        self.temperature.push(temp);
        self.dispersion.push(d);
        self.collisions.push(totals.collisions);
        self.dissipated.push(totals.dissipated);
    }
    /// Appends one record of the clustering columns (names and values in the same order).
    pub(crate) fn push_clustering(&mut self, values: &[(&'static str, f64)]) {
        if self.clustering.is_empty() {
            self.clustering = values.iter().map(|(name, _)| (name.to_string(), Vec::new())).collect();
        }
        for ((_, col), (_, v)) in self.clustering.iter_mut().zip(values) {
            col.push(*v);
        }
    }
    /// Appends one record of the per-species columns (names and values in the same order).
    pub(crate) fn push_species(&mut self, values: &[(String, f64)]) {
        if self.species.is_empty() {
            self.species = values.iter().map(|(name, _)| (name.clone(), Vec::new())).collect();
        }
        for ((_, col), (_, v)) in self.species.iter_mut().zip(values) {
            col.push(*v);
        }
    }
    /// Appends another series (a continued run's records after a file's).
    pub fn extend_from(&mut self, s: &Series) {
        self.t.extend_from_slice(&s.t);
        self.energy.extend_from_slice(&s.energy);
        self.temperature.extend_from_slice(&s.temperature);
        self.dispersion.extend_from_slice(&s.dispersion);
        self.collisions.extend_from_slice(&s.collisions);
        self.dissipated.extend_from_slice(&s.dissipated);
        // Clustering columns by name; a column only one side has (a resumed run whose
        // overrides changed analysis.record) is NaN where the other side has no value, so
        // every column stays as long as `t`.
        let before = self.t.len() - s.t.len();
        let len = self.t.len();
        extend_named(&mut self.clustering, &s.clustering, before, len);
        extend_named(&mut self.species, &s.species, before, len);
    }
    /// Keeps the first `n` records.
    pub fn truncate(&mut self, n: usize) {
        self.t.truncate(n);
        self.energy.truncate(n);
        self.temperature.truncate(n);
        self.dispersion.truncate(n);
        self.collisions.truncate(n);
        self.dissipated.truncate(n);
        for (_, col) in self.clustering.iter_mut().chain(self.species.iter_mut()) {
            col.truncate(n);
        }
    }
    /// Number of records.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// Kinds of diagnostic (docs/model.md 8.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiagnosticKind {
    /// At least half of the particles share one collision neighbourhood.
    Crowding,
    /// Relative speeds of colliding pairs collapsed below 1e-12 of the velocity scale.
    VelocityCollapse,
}

/// A diagnostic raised during a run (each kind is recorded once, when it first fires).
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// Time.
    pub t: f64,
    /// Step.
    pub step: u64,
    /// Kind.
    pub kind: DiagnosticKind,
    /// What was seen and what to change.
    pub detail: String,
}
