//! Flows from data: a velocity field given on a regular grid of the periodic box, steady or as
//! a sequence of frames (docs/model.md 1.8).
//!
//! **Space.** A streamfunction psi is interpolated by the periodic bicubic B-spline
//! (module `spline`), and the velocity is its derivative, u = d psi/dy, v = -d psi/dx: the
//! interpolated flow is then exactly divergence-free everywhere (d u/dx and -d v/dy are the
//! same sum of the same products, so they cancel to the last bit), and its velocity is C1.
//! Velocity components are interpolated by the same spline each (C2, but only divergence-free
//! up to the interpolation error), or bilinearly (C0 velocity, a gradient that jumps at every
//! cell edge: cheap, and unfit for Lyapunov exponents or Du/Dt). Periodicity is index
//! wrapping; no halo is copied. Every derivative (the gradient, Du/Dt and its gradient) comes
//! from the interpolant itself.
//!
//! **Time.** Frames are blended linearly or by cubic Hermite ([`TimeInterpolation`]); frame
//! times are switches of the flow ([`Flow::next_switch`]), so no step straddles one and every
//! scheme keeps its order. The field at a step takes its frame interval from the step's
//! midpoint, like the sine flow's phase.

mod data;
mod lanes;
mod source;
mod spline;
mod time;

pub use data::{Components, FieldData, UNIFORM_TOLERANCE, uniform_axis};
pub use source::{FileReader, KEEP, Request, grid, register, set_file_reader};
pub use time::TimeInterpolation;

use super::{Field, Flow};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use time::{Blend, Frames};

/// How the field is interpolated in space.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// Periodic bicubic B-spline (C2; the velocity of a streamfunction is C1).
    #[default]
    Spline,
    /// Bilinear in each velocity component (C0; velocity input only).
    Linear,
}

/// Numbers per cell per frame of [`Grid`]'s cell polynomials: u's 3 x 4 and v's 4 x 3.
const CELL_WIDTH: usize = 24;
const _: () = assert!(CELL_WIDTH.is_multiple_of(8), "a cell block is whole cache lines");
/// Largest size of the cell polynomials (192 bytes per cell per frame); a field that would
/// need more, or whose polynomials cannot be allocated, evaluates its velocity from the spline
/// coefficients alone (the same values to rounding, about 1.6 times slower).
const CELL_BUDGET: usize = 1 << 28;

/// One cache line of cell-polynomial numbers: a cell block is three of them, so that a
/// block never straddles more lines than it fills (a plain `Vec<f64>` is only 16-byte aligned).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Line([f64; 8]);

/// How the nodal values become a field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Spline coefficients of psi, one array per frame.
    PsiSpline,
    /// Spline coefficients of u and v.
    VelocitySpline,
    /// Nodal u and v.
    VelocityLinear,
}

/// A prepared gridded field: coefficients per frame, the grid and the frame times.
#[derive(Debug)]
pub struct Grid {
    nx: usize,
    ny: usize,
    /// The first node, moved into [0, h) along each axis (the arrays are rotated to match).
    origin: [f64; 2],
    h: [f64; 2],
    inv_h: [f64; 2],
    kind: Kind,
    /// Every frame's coefficient arrays in one block: array `frame * components + component`
    /// starts at `(frame * components + component) * nx * ny`; each is row-major, y slowest.
    coef: Vec<f64>,
    /// Arrays per frame (1 for psi, 2 for velocity).
    components: usize,
    /// For a streamfunction, when they fit [`CELL_BUDGET`]: the velocity of every cell as two
    /// local polynomials ([`CELL_WIDTH`] numbers per cell per frame, frame-major, cells
    /// row-major like the nodes; each block three aligned [`Line`]s), so that a velocity-only
    /// evaluation reads one contiguous block
    /// and does a few Horner steps instead of the B-spline sums. Empty otherwise.
    cells: Vec<Line>,
    /// Whether [`Field::velocities`] evaluates `cells` eight points at a time with AVX-512
    /// (there are cells and the CPU has the instructions).
    lanes: bool,
    frames: Frames,
    /// Largest |u| and largest |d u_i/d x_j| over the nodes of every frame.
    max_speed: f64,
    max_gradient: f64,
    checksum: String,
    source: String,
}

/// The checks of a field against its box, with the key each message names.
fn fit_axis(source: &str, axis: &str, n: usize, spacing: f64, length: f64) -> Result<f64> {
    let span = n as f64 * spacing;
    if (span - length).abs() <= UNIFORM_TOLERANCE * spacing {
        return Ok(length / n as f64);
    }
    let closed = ((n - 1) as f64 * spacing - length).abs() <= UNIFORM_TOLERANCE * spacing;
    let hint = if closed {
        format!(
            "; its last node repeats the first one a period later ({axis}[{}] = {axis}[0] + L): \
             a periodic grid lists each node once, so drop the last {}",
            n - 1,
            if axis == "x" { "column" } else { "row" }
        )
    } else {
        String::new()
    };
    Err(Error::Field(format!(
        "{source}: the grid does not fit the box: {n} nodes along {axis} at spacing {spacing} span \
         {span}, but box.length = {length}{hint}"
    )))
}

/// Bytes a field of `frames` frames of `components` arrays on `nx` x `ny` nodes takes once
/// read and prepared: its values (as [`FieldData`]), the prepared coefficients ([`Grid`]) and,
/// for a streamfunction (one component) within the budget, the cell polynomials. A reader can
/// refuse a field that cannot fit before allocating any of it.
pub fn field_bytes(nx: usize, ny: usize, frames: usize, components: usize) -> u128 {
    let nodes = nx as u128 * ny as u128 * frames as u128;
    let values = nodes * components as u128 * 8;
    values * 2 + if components == 1 { polynomial_bytes(nx, ny, frames).unwrap_or(0) } else { 0 }
}

/// Bytes of the cell polynomials of a streamfunction field, `None` when they would pass
/// [`CELL_BUDGET`] (and the field goes without them).
fn polynomial_bytes(nx: usize, ny: usize, frames: usize) -> Option<u128> {
    let bytes = nx as u128 * ny as u128 * frames as u128 * (CELL_WIDTH * 8) as u128;
    (bytes <= CELL_BUDGET as u128).then_some(bytes)
}

impl Grid {
    /// Prepares `data` on a box of side `length`: the grid must span the box exactly (n
    /// spacings per side, the end point not repeated), frames past the first must lie within
    /// `period` when one is given.
    pub fn new(
        data: &FieldData,
        length: f64,
        interpolation: Interpolation,
        time: TimeInterpolation,
        period: Option<f64>,
    ) -> Result<Grid> {
        let src = data.source.as_str();
        let (nx, ny) = (data.nx, data.ny);
        let hx = fit_axis(src, "x", nx, data.spacing[0], length)?;
        let hy = fit_axis(src, "y", ny, data.spacing[1], length)?;
        let kind = match (&data.values, interpolation) {
            (Components::Psi(_), Interpolation::Spline) => Kind::PsiSpline,
            (Components::Psi(_), Interpolation::Linear) => {
                return Err(Error::Inconsistent(format!(
                    "flow.interpolation = \"linear\" needs velocity components, but {src} gives a \
                     streamfunction: its bilinear interpolant has no continuous velocity. Use \
                     \"spline\" (the default), which keeps the flow exactly divergence-free"
                )));
            }
            (Components::Velocity { .. }, Interpolation::Spline) => Kind::VelocitySpline,
            (Components::Velocity { .. }, Interpolation::Linear) => Kind::VelocityLinear,
        };
        let least = if kind == Kind::VelocityLinear { 2 } else { 4 };
        if nx < least || ny < least {
            return Err(Error::Field(format!(
                "{src}: the grid is {nx} x {ny}; the {} needs at least {least} nodes along each axis",
                if least == 4 { "cubic spline" } else { "bilinear interpolant" }
            )));
        }
        data.check_period("flow.period", period)?;
        let t0 = data.times[0];
        let times: Vec<f64> = data.times.iter().map(|t| t - t0).collect();
        // Rotate so that the first stored node lies in [0, h): node i of the store is node
        // (i - shift) mod n of the data.
        let shift = |o: f64, h: f64, n: usize| {
            let o = o.rem_euclid(length);
            let m = (o / h).floor() as usize;
            (m % n, o - m as f64 * h)
        };
        let (sx, ox) = shift(data.origin[0], hx, nx);
        let (sy, oy) = shift(data.origin[1], hy, ny);
        let per_frame = nx * ny;
        let components = data.values.arrays().len();
        let mut coef = Vec::with_capacity(data.frames() * components * per_frame);
        for k in 0..data.frames() {
            for (_, a) in data.values.arrays() {
                let src_frame = &a[k * per_frame..(k + 1) * per_frame];
                let mut c = vec![0.0; per_frame];
                for j in 0..ny {
                    for i in 0..nx {
                        c[((j + sy) % ny) * nx + (i + sx) % nx] = src_frame[j * nx + i];
                    }
                }
                if kind != Kind::VelocityLinear {
                    spline::prefilter(&mut c, nx, ny);
                }
                coef.extend_from_slice(&c);
            }
        }
        let mut grid = Grid {
            nx,
            ny,
            origin: [ox.min(hx * (1.0 - 1e-15)), oy.min(hy * (1.0 - 1e-15))],
            h: [hx, hy],
            inv_h: [1.0 / hx, 1.0 / hy],
            kind,
            coef,
            components,
            cells: Vec::new(),
            lanes: false,
            frames: Frames { times, period, interpolation: time },
            max_speed: 0.0,
            max_gradient: 0.0,
            checksum: data.checksum(),
            source: data.source.clone(),
        };
        grid.scan();
        if kind == Kind::PsiSpline && polynomial_bytes(nx, ny, grid.frames.count()).is_some() {
            grid.cells = grid.cell_polynomials();
            grid.lanes = !grid.cells.is_empty() && Grid::has_lanes();
        }
        Ok(grid)
    }

    /// The velocity of every cell of every frame as local polynomials in (tx, ty) in [0, 1)^2.
    ///
    /// On cell (i, j) the spline is psi = sum_{b,a} c[b][a] w_a(tx) w_b(ty) with the B-spline
    /// weights w_a(t) = sum_k M[a][k] t^k ([`spline::weights`]), so psi = sum_{l,k} A[l][k]
    /// ty^l tx^k with A[l][k] = sum_{b,a} M[b][l] M[a][k] c[b][a]. Then u = d psi/dy has
    /// U[l][k] = (l + 1) A[l + 1][k] / h_y (l < 3) and v = -d psi/dx has V[l][k] = -(k + 1)
    /// A[l][k + 1] / h_x (k < 3): the 12 + 12 numbers stored per cell, U first.
    fn cell_polynomials(&self) -> Vec<Line> {
        // M[a][k]: the coefficient of t^k in w_a (spline::weights, times 6).
        const M: [[f64; 4]; 4] =
            [[1.0, -3.0, 3.0, -1.0], [4.0, 0.0, -6.0, 3.0], [1.0, 3.0, 3.0, -3.0], [0.0, 0.0, 0.0, 1.0]];
        let (nx, ny) = (self.nx, self.ny);
        let per = nx * ny;
        let mut out = Vec::new();
        if out.try_reserve_exact(self.frames.count() * per * CELL_WIDTH / 8).is_err() {
            // No room: the velocity comes from the spline sums (the same values, slower).
            return out;
        }
        for k in 0..self.frames.count() {
            let b = Terms::<1> { frames: [k as u32], w: [1.0], dw: [0.0] };
            for j in 0..ny {
                for i in 0..nx {
                    let (ix, iy) = (Self::stencil4(i, nx), Self::stencil4(j, ny));
                    let (c, _) = self.patch4::<1, false>(&b, 0, &ix, &iy);
                    let mut a = [[0.0; 4]; 4];
                    for (l, al) in a.iter_mut().enumerate() {
                        for (kk, alk) in al.iter_mut().enumerate() {
                            let mut sum = 0.0;
                            for (bb, cb) in c.iter().enumerate() {
                                for (aa, cba) in cb.iter().enumerate() {
                                    sum += M[bb][l] * M[aa][kk] * cba;
                                }
                            }
                            *alk = sum / 36.0;
                        }
                    }
                    let mut block = [0.0; CELL_WIDTH];
                    let mut m = 0;
                    for l in 0..3 {
                        for kk in 0..4 {
                            block[m] = (l + 1) as f64 * a[l + 1][kk] * self.inv_h[1];
                            m += 1;
                        }
                    }
                    for al in &a {
                        for kk in 0..3 {
                            block[m] = -((kk + 1) as f64) * al[kk + 1] * self.inv_h[0];
                            m += 1;
                        }
                    }
                    for line in block.chunks_exact(8) {
                        out.push(Line(line.try_into().expect("8 numbers")));
                    }
                }
            }
        }
        out
    }

    /// The velocity at (x, y) from the cell polynomials, blended over the frames of `terms`.
    #[inline(always)]
    fn cell_velocity<const K: usize>(&self, terms: &Terms<K>, x: f64, y: f64) -> [f64; 2] {
        let (i, tx) = self.locate(x, 0);
        let (j, ty) = self.locate(y, 1);
        let per = self.nx * self.ny;
        let mut p = [0.0; CELL_WIDTH];
        for e in 0..K {
            let start = (terms.frames[e] as usize * per + j * self.nx + i) * CELL_WIDTH;
            let w = terms.w[e];
            for (m, q) in p.iter_mut().enumerate() {
                // SAFETY: frames[e] < frames, j < ny and i < nx (Terms, locate), so start + m
                // lies in `cells` (frames * nx * ny blocks of CELL_WIDTH). Unchecked: a check
                // would add a compare and branch to each of the 24 loads.
                let v = unsafe { *self.cell_numbers().add(start + m) };
                *q = if K == 1 { v } else { *q + w * v };
            }
        }
        let cubic = |r: &[f64]| ((r[3] * tx + r[2]) * tx + r[1]) * tx + r[0];
        let quadratic = |r: &[f64]| (r[2] * tx + r[1]) * tx + r[0];
        let u = (cubic(&p[8..12]) * ty + cubic(&p[4..8])) * ty + cubic(&p[0..4]);
        let v = ((quadratic(&p[21..24]) * ty + quadratic(&p[18..21])) * ty + quadratic(&p[15..18])) * ty
            + quadratic(&p[12..15]);
        [u, v]
    }

    /// The largest speed and velocity-gradient entry over every node of every frame.
    fn scan(&mut self) {
        let (mut s, mut g) = (0.0f64, 0.0f64);
        for k in 0..self.frames.count() {
            let b = Terms::<1> { frames: [k as u32], w: [1.0], dw: [0.0] };
            for j in 0..self.ny {
                for i in 0..self.nx {
                    let (x, y) =
                        (self.origin[0] + i as f64 * self.h[0], self.origin[1] + j as f64 * self.h[1]);
                    let l = self.local::<1, 1, false>(&b, x, y);
                    s = s.max(l.u[0].hypot(l.u[1]));
                    g = l.g.iter().flatten().fold(g, |m, v| m.max(v.abs()));
                }
            }
        }
        self.max_speed = s;
        self.max_gradient = g;
    }

    /// Largest fluid speed over the nodes (the spline may exceed it slightly between them).
    pub fn max_speed(&self) -> f64 {
        self.max_speed
    }
    /// Largest |d u_i / d x_j| over the nodes.
    pub fn max_gradient(&self) -> f64 {
        self.max_gradient
    }
    /// The shortest interval between frames (`None` for a steady field).
    pub fn frame_interval(&self) -> Option<f64> {
        let t = &self.frames.times;
        let mut d = t.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
        if let Some(p) = self.frames.period {
            d = d.min(p - t[t.len() - 1]);
        }
        d.is_finite().then_some(d)
    }
    /// Whether every frame interval (the periodic wrap included) is `d` to 1e-9 relative.
    pub fn evenly_spaced(&self, d: f64) -> bool {
        let t = &self.frames.times;
        let close = |x: f64| (x - d).abs() <= 1e-9 * d;
        t.windows(2).all(|w| close(w[1] - w[0]))
            && self.frames.period.is_none_or(|p| close(p - t[t.len() - 1]))
    }
    /// Time covered by the frames from the first: the last frame's time, or infinite for a
    /// steady or periodic field.
    pub fn time_span(&self) -> f64 {
        let t = &self.frames.times;
        if t.len() == 1 || self.frames.period.is_some() { f64::INFINITY } else { t[t.len() - 1] }
    }
    /// Nodes (nx, ny).
    pub fn shape(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.frames.count()
    }
    /// The data's checksum ([`FieldData::checksum`]).
    pub fn checksum(&self) -> &str {
        &self.checksum
    }
    /// Where the data came from.
    pub fn source(&self) -> &str {
        &self.source
    }
    /// Bytes held: the spline coefficients and the cell polynomials.
    pub fn bytes(&self) -> usize {
        self.coef.len() * 8 + self.cells.len() * std::mem::size_of::<Line>()
    }
    /// The cell polynomials as one run of f64, block b at 24 b (64-byte aligned).
    #[inline(always)]
    fn cell_numbers(&self) -> *const f64 {
        self.cells.as_ptr().cast()
    }
    /// The most frames one time's blend reads: 1 for a steady field, 2 for linear blending,
    /// 4 for Hermite (2 when there are only two frames and they do not repeat).
    pub fn terms(&self) -> usize {
        match (self.frames.count(), self.frames.interpolation, self.frames.period) {
            (1, _, _) => 1,
            (_, TimeInterpolation::Linear, _) | (2, _, None) => 2,
            _ => 4,
        }
    }
    /// Whether the velocity comes from a streamfunction (exactly divergence-free).
    pub fn from_streamfunction(&self) -> bool {
        self.kind == Kind::PsiSpline
    }
    /// Whether the velocity gradient is continuous (false for bilinear interpolation).
    pub fn smooth(&self) -> bool {
        self.kind != Kind::VelocityLinear
    }

    /// The cell of `x` along `axis` and the position t in [0, 1) inside it. Branch-free, so
    /// that the flight loops stay vector loops; the cell is always a valid index (positions
    /// lie in [0, L) and the origin in [0, h), so the cell is -1 .. n before wrapping, and a
    /// non-finite coordinate lands in a valid cell by the clamp).
    #[inline(always)]
    fn locate(&self, x: f64, axis: usize) -> (usize, f64) {
        let n = if axis == 0 { self.nx } else { self.ny } as i64;
        let s = (x - self.origin[axis]) * self.inv_h[axis];
        let f = s.floor();
        let t = s - f;
        let i = f as i64;
        let i = if i < 0 { i + n } else { i };
        let i = if i >= n { i - n } else { i };
        (i.clamp(0, n - 1) as usize, t)
    }

    /// The four stencil indices i-1 .. i+2, wrapped.
    #[inline(always)]
    fn stencil4(i: usize, n: usize) -> [usize; 4] {
        let m = if i == 0 { n - 1 } else { i - 1 };
        let p = if i + 1 >= n { i + 1 - n } else { i + 1 };
        let q = if p + 1 >= n { p + 1 - n } else { p + 1 };
        [m, i, p, q]
    }

    /// The blended 4 x 4 patch of component `comp` (and of its time derivative when `DOT`):
    /// `c[b][a]` at stencil row b, column a.
    #[inline(always)]
    fn patch4<const K: usize, const DOT: bool>(
        &self,
        terms: &Terms<K>,
        comp: usize,
        ix: &[usize; 4],
        iy: &[usize; 4],
    ) -> ([[f64; 4]; 4], [[f64; 4]; 4]) {
        let per = self.nx * self.ny;
        let mut c = [[0.0; 4]; 4];
        let mut d = [[0.0; 4]; 4];
        for e in 0..K {
            let start = (terms.frames[e] as usize * self.components + comp) * per;
            let (w, dw) = (terms.w[e], terms.dw[e]);
            for b in 0..4 {
                let row = start + iy[b] * self.nx;
                for a in 0..4 {
                    // SAFETY: frames[e] < frames and comp < components (Terms and the callers),
                    // iy[b] < ny and ix[a] < nx (locate and stencil4), so the index is below
                    // frames * components * nx * ny = coef.len().
                    let v = unsafe { *self.coef.get_unchecked(row + ix[a]) };
                    c[b][a] += w * v;
                    if DOT {
                        d[b][a] += dw * v;
                    }
                }
            }
        }
        (c, d)
    }

    /// Derivatives d^(p+q)/dx^p dy^q of a spline patch for p + q <= `ORDER`: `j[p][q]`.
    #[inline(always)]
    fn jet4<const ORDER: usize>(
        &self,
        c: &[[f64; 4]; 4],
        wx: &[[f64; 4]; 4],
        wy: &[[f64; 4]; 4],
    ) -> [[f64; 4]; 4] {
        let mut j = [[0.0; 4]; 4];
        let mut sx = 1.0;
        for p in 0..=ORDER {
            // r_b = sum_a wx[p][a] c[b][a]
            let mut r = [0.0; 4];
            for b in 0..4 {
                r[b] = wx[p][0] * c[b][0] + wx[p][1] * c[b][1] + wx[p][2] * c[b][2] + wx[p][3] * c[b][3];
            }
            let mut sy = sx;
            for q in 0..=(ORDER - p) {
                j[p][q] = (wy[q][0] * r[0] + wy[q][1] * r[1] + wy[q][2] * r[2] + wy[q][3] * r[3]) * sy;
                sy *= self.inv_h[1];
            }
            sx *= self.inv_h[0];
        }
        j
    }

    /// The velocity and its derivatives up to `O` (0: u; 1: and grad u; 2: and the second
    /// derivatives), with the time derivatives when `DOT`.
    #[inline(always)]
    fn local<const K: usize, const O: usize, const DOT: bool>(
        &self,
        blend: &Terms<K>,
        x: f64,
        y: f64,
    ) -> Local {
        let (i, tx) = self.locate(x, 0);
        let (j, ty) = self.locate(y, 1);
        let mut l = Local::default();
        match self.kind {
            Kind::PsiSpline => {
                let (ix, iy) = (Self::stencil4(i, self.nx), Self::stencil4(j, self.ny));
                let (wx, wy) = (spline::weights(tx), spline::weights(ty));
                let (c, d) = self.patch4::<K, DOT>(blend, 0, &ix, &iy);
                // psi's jet one order above the velocity's.
                let p = match O {
                    0 => self.jet4::<1>(&c, &wx, &wy),
                    1 => self.jet4::<2>(&c, &wx, &wy),
                    _ => self.jet4::<3>(&c, &wx, &wy),
                };
                l.u = [p[0][1], -p[1][0]];
                if O >= 1 {
                    l.g = [[p[1][1], p[0][2]], [-p[2][0], -p[1][1]]];
                }
                if O >= 2 {
                    // hess[i][k][m] = d^2 u_i / dx_k dx_m
                    l.hess = [
                        [[p[2][1], p[1][2]], [p[1][2], p[0][3]]],
                        [[-p[3][0], -p[2][1]], [-p[2][1], -p[1][2]]],
                    ];
                }
                if DOT {
                    let q = if O >= 2 { self.jet4::<2>(&d, &wx, &wy) } else { self.jet4::<1>(&d, &wx, &wy) };
                    l.ud = [q[0][1], -q[1][0]];
                    if O >= 2 {
                        l.gd = [[q[1][1], q[0][2]], [-q[2][0], -q[1][1]]];
                    }
                }
            }
            Kind::VelocitySpline => {
                let (ix, iy) = (Self::stencil4(i, self.nx), Self::stencil4(j, self.ny));
                let (wx, wy) = (spline::weights(tx), spline::weights(ty));
                for comp in 0..2 {
                    let (c, d) = self.patch4::<K, DOT>(blend, comp, &ix, &iy);
                    let p = match O {
                        0 => self.jet4::<0>(&c, &wx, &wy),
                        1 => self.jet4::<1>(&c, &wx, &wy),
                        _ => self.jet4::<2>(&c, &wx, &wy),
                    };
                    l.u[comp] = p[0][0];
                    if O >= 1 {
                        l.g[comp] = [p[1][0], p[0][1]];
                    }
                    if O >= 2 {
                        l.hess[comp] = [[p[2][0], p[1][1]], [p[1][1], p[0][2]]];
                    }
                    if DOT {
                        let q =
                            if O >= 2 { self.jet4::<1>(&d, &wx, &wy) } else { self.jet4::<0>(&d, &wx, &wy) };
                        l.ud[comp] = q[0][0];
                        if O >= 2 {
                            l.gd[comp] = [q[1][0], q[0][1]];
                        }
                    }
                }
            }
            Kind::VelocityLinear => {
                let i1 = if i + 1 == self.nx { 0 } else { i + 1 };
                let j1 = if j + 1 == self.ny { 0 } else { j + 1 };
                for comp in 0..2 {
                    let (mut c, mut d) = ([[0.0; 2]; 2], [[0.0; 2]; 2]);
                    let per = self.nx * self.ny;
                    for e in 0..K {
                        let start = (blend.frames[e] as usize * 2 + comp) * per;
                        let (w, dw) = (blend.w[e], blend.dw[e]);
                        for (b, jj) in [j, j1].into_iter().enumerate() {
                            for (a, ii) in [i, i1].into_iter().enumerate() {
                                // SAFETY: as in patch4 (ii < nx, jj < ny).
                                let v = unsafe { *self.coef.get_unchecked(start + jj * self.nx + ii) };
                                c[b][a] += w * v;
                                if DOT {
                                    d[b][a] += dw * v;
                                }
                            }
                        }
                    }
                    let bil = |c: &[[f64; 2]; 2]| {
                        let lo = c[0][0] + tx * (c[0][1] - c[0][0]);
                        let hi = c[1][0] + tx * (c[1][1] - c[1][0]);
                        let dx0 = (c[0][1] - c[0][0]) * self.inv_h[0];
                        let dx1 = (c[1][1] - c[1][0]) * self.inv_h[0];
                        let v = lo + ty * (hi - lo);
                        let gx = dx0 + ty * (dx1 - dx0);
                        let gy = (hi - lo) * self.inv_h[1];
                        let gxy = (dx1 - dx0) * self.inv_h[1];
                        (v, [gx, gy], gxy)
                    };
                    let (v, g, gxy) = bil(&c);
                    l.u[comp] = v;
                    l.g[comp] = g;
                    l.hess[comp] = [[0.0, gxy], [gxy, 0.0]];
                    if DOT {
                        let (v, g, _) = bil(&d);
                        l.ud[comp] = v;
                        l.gd[comp] = g;
                    }
                }
            }
        }
        l
    }
}

/// The velocity and its derivatives at one point.
#[derive(Clone, Copy, Debug, Default)]
struct Local {
    u: [f64; 2],
    /// g[i][j] = d u_i / d x_j
    g: [[f64; 2]; 2],
    /// hess[i][k][m] = d^2 u_i / dx_k dx_m
    hess: [[[f64; 2]; 2]; 2],
    /// d u / dt
    ud: [f64; 2],
    /// d (grad u) / dt
    gd: [[f64; 2]; 2],
}

impl Local {
    /// Du/Dt = du/dt + (u . grad) u.
    #[inline(always)]
    fn acceleration(&self) -> [f64; 2] {
        let (u, g) = (self.u, self.g);
        [self.ud[0] + u[0] * g[0][0] + u[1] * g[0][1], self.ud[1] + u[0] * g[1][0] + u[1] * g[1][1]]
    }
}

/// The frames one time's field reads, K of them (padded with zero weights on frame 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Terms<const K: usize> {
    frames: [u32; K],
    w: [f64; K],
    dw: [f64; K],
}

impl<const K: usize> Terms<K> {
    fn of(b: &Blend) -> Terms<K> {
        assert!(b.len <= K, "a blend of {} frames in a field of {K} terms", b.len);
        let mut t = Terms { frames: [0; K], w: [0.0; K], dw: [0.0; K] };
        t.frames[..b.len].copy_from_slice(&b.frames[..b.len]);
        t.w[..b.len].copy_from_slice(&b.w[..b.len]);
        t.dw[..b.len].copy_from_slice(&b.dw[..b.len]);
        t
    }
}

/// A gridded flow whose fields blend at most `K` frames: 1 (steady), 2 (linear) or 4
/// (Hermite). The engine picks the smallest that fits ([`Grid::terms`]), so each evaluation
/// reads no frame it does not need; [`Gridded`] (K = 4) fits every grid. Cloning the flow
/// clones a pointer.
#[derive(Clone, Debug)]
pub struct GriddedK<const K: usize> {
    grid: Arc<Grid>,
}

/// A gridded flow for any grid (four terms).
pub type Gridded = GriddedK<4>;

impl<const K: usize> GriddedK<K> {
    /// The flow of a prepared grid; refuses a grid whose blends need more than K frames.
    pub fn new(grid: Arc<Grid>) -> GriddedK<K> {
        assert!(grid.terms() <= K, "a grid of {} terms in a flow of {K}", grid.terms());
        GriddedK { grid }
    }
    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }
}

/// A gridded flow at one time: the grid and the blend of its frames.
#[derive(Clone, Debug)]
pub struct GriddedField<const K: usize> {
    grid: Arc<Grid>,
    terms: Terms<K>,
}

impl<const K: usize> Field for GriddedField<K> {
    #[inline(always)]
    fn velocity(&self, x: f64, y: f64) -> [f64; 2] {
        if !self.grid.cells.is_empty() {
            return self.grid.cell_velocity(&self.terms, x, y);
        }
        self.grid.local::<K, 0, false>(&self.terms, x, y).u
    }
    const BATCHED: bool = true;
    #[inline(always)]
    fn velocities(&self, x: &[f64], y: &[f64], u: &mut [f64], v: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.grid.lanes {
            // SAFETY: `lanes` is set only when the grid has cell polynomials and the CPU
            // has AVX-512 F and DQ (Grid::new).
            return unsafe { self.grid.cell_velocities(&self.terms, x, y, u, v) };
        }
        for (((x, y), u), v) in x.iter().zip(y).zip(u.iter_mut()).zip(v.iter_mut()) {
            [*u, *v] = self.velocity(*x, *y);
        }
    }
    #[inline(always)]
    fn gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        self.grid.local::<K, 1, false>(&self.terms, x, y).g
    }
    #[inline(always)]
    fn acceleration(&self, x: f64, y: f64) -> [f64; 2] {
        self.grid.local::<K, 1, true>(&self.terms, x, y).acceleration()
    }
    /// d/dx_j of du_i/dt + u_k du_i/dx_k: d(du_i/dt)/dx_j + g_kj g_ik + u_k hess_ikj.
    fn acceleration_gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let l = self.grid.local::<K, 2, true>(&self.terms, x, y);
        let mut a = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                a[i][j] = l.gd[i][j]
                    + (l.g[0][j] * l.g[i][0] + l.g[1][j] * l.g[i][1])
                    + (l.u[0] * l.hess[i][0][j] + l.u[1] * l.hess[i][1][j]);
            }
        }
        a
    }
    #[inline(always)]
    fn velocity_and_acceleration(&self, x: f64, y: f64) -> ([f64; 2], [f64; 2]) {
        let l = self.grid.local::<K, 1, true>(&self.terms, x, y);
        // The velocity is `velocity`'s to the bit (the cell polynomials' when there are any),
        // as the trait requires; they and the spline sums differ by rounding only.
        let u = if self.grid.cells.is_empty() { l.u } else { self.grid.cell_velocity(&self.terms, x, y) };
        (u, l.acceleration())
    }
}

impl<const K: usize> Flow for GriddedK<K> {
    type Field = GriddedField<K>;
    fn field(&self, t: f64, phase_time: f64) -> GriddedField<K> {
        GriddedField { grid: self.grid.clone(), terms: Terms::of(&self.grid.frames.blend(t, phase_time)) }
    }
    fn next_switch(&self, t: f64) -> f64 {
        self.grid.frames.next_after(t)
    }
    fn max_speed(&self) -> f64 {
        self.grid.max_speed
    }
}

#[cfg(test)]
mod tests;
