//! A gridded field as it arrives, from a file or from arrays: its grid, frame times and nodal
//! values, checked once with errors that name what is wrong and where (docs/scenes.md
//! `kind = "gridded"`). The core reads no files; sandstir-io turns an HDF5 or NetCDF-4 file
//! into a [`FieldData`], and the Python bindings turn NumPy arrays into one.

use crate::error::{Error, Result};

/// The nodal values of every frame, each `frames * ny * nx` long in (time, y, x) order.
#[derive(Clone, Debug, PartialEq)]
pub enum Components {
    /// A streamfunction psi: u = d psi/dy, v = -d psi/dx.
    Psi(Vec<f64>),
    /// Velocity components.
    Velocity {
        /// u_x.
        u: Vec<f64>,
        /// u_y.
        v: Vec<f64>,
    },
}

impl Components {
    /// "psi" or "velocity".
    pub fn name(&self) -> &'static str {
        match self {
            Components::Psi(_) => "psi",
            Components::Velocity { .. } => "velocity",
        }
    }
    /// The arrays with their variable names.
    pub fn arrays(&self) -> Vec<(&'static str, &[f64])> {
        match self {
            Components::Psi(p) => vec![("psi", p)],
            Components::Velocity { u, v } => vec![("u", u), ("v", v)],
        }
    }
}

/// A field on a regular periodic grid: node (i, j) of frame k sits at
/// (x0 + i dx, y0 + j dy) and time `times[k]`.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldData {
    /// Where it came from, for messages: a path, or "arrays".
    pub source: String,
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// The first node (x0, y0).
    pub origin: [f64; 2],
    /// Node spacing (dx, dy).
    pub spacing: [f64; 2],
    /// Frame times, strictly increasing.
    pub times: Vec<f64>,
    /// The values.
    pub values: Components,
}

/// Two coordinates differ from a uniform axis by at most this fraction of the spacing (single
/// precision coordinates of a 4096-point axis are uniform to about 1e-4 of a spacing).
pub const UNIFORM_TOLERANCE: f64 = 1e-3;

/// The origin and spacing of a uniform coordinate axis, or an error naming the first node that
/// is off the uniform grid.
pub fn uniform_axis(source: &str, name: &str, c: &[f64]) -> Result<(f64, f64)> {
    let n = c.len();
    if let Some(i) = c.iter().position(|v| !v.is_finite()) {
        return Err(Error::Field(format!("{source}: coordinate {name}[{i}] = {} is not finite", c[i])));
    }
    if n < 2 {
        return Err(Error::Field(format!(
            "{source}: coordinate {name} has {n} value(s); a grid needs at least 2 (4 for the spline)"
        )));
    }
    let d = (c[n - 1] - c[0]) / (n - 1) as f64;
    if d <= 0.0 {
        return Err(Error::Field(format!(
            "{source}: coordinate {name} must increase ({name}[0] = {}, {name}[{}] = {})",
            c[0],
            n - 1,
            c[n - 1]
        )));
    }
    for (i, v) in c.iter().enumerate() {
        let off = (v - (c[0] + i as f64 * d)).abs();
        if off > UNIFORM_TOLERANCE * d {
            return Err(Error::Field(format!(
                "{source}: coordinate {name} is not uniform: {name}[{i}] = {v} is {:.3} spacings off \
                 the uniform grid from {name}[0] = {} with spacing {d}; sandstir interpolates only on \
                 regular grids (resample the field onto one)",
                off / d,
                c[0]
            )));
        }
    }
    Ok((c[0], d))
}

impl FieldData {
    /// Checks the shapes, the frame times and every value.
    pub fn new(
        source: impl Into<String>,
        (nx, ny): (usize, usize),
        origin: [f64; 2],
        spacing: [f64; 2],
        times: Vec<f64>,
        values: Components,
    ) -> Result<FieldData> {
        let source = source.into();
        let fail = |m: String| Err(Error::Field(format!("{source}: {m}")));
        if nx < 2 || ny < 2 {
            return fail(format!("the grid is {nx} x {ny} nodes; it needs at least 2 along each axis"));
        }
        if !(spacing[0] > 0.0 && spacing[1] > 0.0 && spacing.iter().all(|s| s.is_finite())) {
            return fail(format!("grid spacing ({}, {}) must be finite and > 0", spacing[0], spacing[1]));
        }
        if !origin.iter().all(|o| o.is_finite()) {
            return fail(format!("grid origin ({}, {}) must be finite", origin[0], origin[1]));
        }
        if times.is_empty() {
            return fail("there are no frames (the time axis is empty)".into());
        }
        if let Some(k) = times.iter().position(|t| !t.is_finite()) {
            return fail(format!("time[{k}] = {} is not finite", times[k]));
        }
        if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
            return fail(format!(
                "frame times must increase strictly: time[{}] = {} follows time[{k}] = {}",
                k + 1,
                times[k + 1],
                times[k]
            ));
        }
        let want = times.len() * nx * ny;
        for (name, a) in values.arrays() {
            if a.len() != want {
                return fail(format!(
                    "{name} has {} values; {} frames of {ny} x {nx} nodes (time, y, x) need {want}",
                    a.len(),
                    times.len()
                ));
            }
            if let Some(p) = a.iter().position(|v| !v.is_finite()) {
                let (k, j, i) = (p / (nx * ny), (p / nx) % ny, p % nx);
                return fail(format!(
                    "{name}[{k}, {j}, {i}] (time, y, x) = {} is not finite; fill or mask the gaps \
                     before handing the field to sandstir",
                    a[p]
                ));
            }
        }
        Ok(FieldData { source, nx, ny, origin, spacing, times, values })
    }

    /// From coordinate axes, which must be uniform ([`uniform_axis`]).
    pub fn from_axes(
        source: impl Into<String>,
        x: &[f64],
        y: &[f64],
        times: Vec<f64>,
        values: Components,
    ) -> Result<FieldData> {
        let source = source.into();
        let (x0, dx) = uniform_axis(&source, "x", x)?;
        let (y0, dy) = uniform_axis(&source, "y", y)?;
        FieldData::new(source, (x.len(), y.len()), [x0, y0], [dx, dy], times, values)
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.times.len()
    }

    /// Checks a period of the frame sequence: none for a steady field (one frame), and one
    /// longer than the span of the frame times otherwise (the frame after the last is the first
    /// one again, a period later). `key` names the parameter in the message (`flow.period` in
    /// a scene, `period` from Python).
    pub fn check_period(&self, key: &str, period: Option<f64>) -> Result<()> {
        let Some(p) = period else { return Ok(()) };
        let t = &self.times;
        let span = t[t.len() - 1] - t[0];
        let valid = if t.len() == 1 {
            format!(
                "repeats a sequence of frames, but {} holds one frame (a steady field): give no period",
                self.source
            )
        } else if !(p.is_finite() && p > span) {
            format!(
                "must exceed the span of the frame times, {span} (time[{}] - time[0] in {}); the frame \
                 after the last is the first one again, a period later",
                t.len() - 1,
                self.source
            )
        } else {
            return Ok(());
        };
        Err(Error::param(key, p, valid))
    }

    /// Bytes of nodal values.
    pub fn bytes(&self) -> usize {
        self.values.arrays().iter().map(|(_, a)| a.len() * 8).sum()
    }

    /// A 64-bit FNV-1a digest, as 16 hex digits, of the grid, the times and every value (their
    /// IEEE bits, little-endian): the same field gives the same digest whatever file layout,
    /// chunking or compression carried it, and a changed value changes it.
    pub fn checksum(&self) -> String {
        let mut h = Fnv::new();
        h.bytes(self.values.name().as_bytes());
        h.u64(self.nx as u64);
        h.u64(self.ny as u64);
        for v in self.origin.iter().chain(&self.spacing).chain(&self.times) {
            h.u64(v.to_bits());
        }
        for (_, a) in self.values.arrays() {
            for v in a {
                h.u64(v.to_bits());
            }
        }
        format!("{:016x}", h.0)
    }
}

/// FNV-1a, 64 bits.
struct Fnv(u64);
impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(values: Components, times: Vec<f64>) -> Result<FieldData> {
        FieldData::new("test", (4, 3), [0.0; 2], [0.25, 1.0 / 3.0], times, values)
    }

    #[test]
    fn bad_fields_are_named() {
        let err = |r: Result<FieldData>| r.unwrap_err().to_string();
        let m = err(data(Components::Psi(vec![0.0; 11]), vec![0.0]));
        assert!(m.contains("psi has 11 values") && m.contains("need 12"), "{m}");
        let mut v = vec![0.0; 24];
        v[12 + 5] = f64::NAN;
        let m = err(data(Components::Velocity { u: vec![0.0; 24], v }, vec![0.0, 1.0]));
        assert!(m.contains("v[1, 1, 1]") && m.contains("not finite"), "{m}");
        let m = err(data(Components::Psi(vec![0.0; 24]), vec![1.0, 1.0]));
        assert!(m.contains("increase strictly") && m.contains("time[1]"), "{m}");
        let m = uniform_axis("f.h5", "x", &[0.0, 0.1, 0.25, 0.3]).unwrap_err().to_string();
        assert!(m.contains("x[2] = 0.25") && m.contains("not uniform"), "{m}");
        let m = uniform_axis("f.h5", "y", &[1.0, 0.5]).unwrap_err().to_string();
        assert!(m.contains("must increase"), "{m}");
        assert_eq!(uniform_axis("f", "x", &[0.0, 0.5, 1.0]).unwrap(), (0.0, 0.5));
    }

    #[test]
    fn the_checksum_sees_every_value() {
        let a = data(Components::Psi(vec![0.5; 12]), vec![0.0]).unwrap();
        let mut v = vec![0.5; 12];
        v[7] = 0.5000000000000001;
        let b = data(Components::Psi(v), vec![0.0]).unwrap();
        assert_ne!(a.checksum(), b.checksum());
        assert_eq!(a.checksum(), a.clone().checksum());
        assert_eq!(a.checksum().len(), 16);
    }
}
