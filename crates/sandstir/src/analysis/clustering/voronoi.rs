//! The area of every particle's Voronoi cell in the periodic box (docs/model.md 7.2).
//!
//! Construction: the Delaunay triangulation (the `delaunator` crate, robust orientation tests)
//! of the particles and of their periodic images within a margin m around the box. The cell of
//! particle p is the union, over the triangles at p, of the "kite" p - midpoint(pq) -
//! circumcentre - midpoint(pr); with signed areas this holds for obtuse triangles too, and the
//! three kites of a triangle add up to the triangle, so the cells tile the torus: the areas sum
//! to L^2 up to rounding.
//!
//! The margin is checked, not guessed: a triangle at an original particle is a triangle of the
//! periodic Delaunay triangulation if its circumcircle holds no periodic image, which the
//! construction guarantees when the circumcircle lies inside the padded box [-m, L + m]^2 (all
//! images there were included). If one does not, m doubles and the construction is repeated, up
//! to m = 2L (5 x 5 copies, enough for any N >= 1 since no empty circle on the torus is wider
//! than the box's diagonal).
//!
//! Coincident particles: exact duplicates (and points closer than about 4e-16, which the
//! triangulation merges) have one cell between them. Each member of such a group gets an equal
//! share of it, and the number of particles that share is reported, so no cell goes missing
//! and the areas still sum to L^2. A particle left out of the triangulation with no coincident
//! partner would be a failure of the construction and is an error, never a silent gap.

use super::grid::PointGrid;
use super::{BLOCKS_PER_SIDE, block_of, jackknife_sd};
use crate::error::{Error, Result};
use delaunator::{Point, triangulate};

/// Variance of the area of a Poisson-Voronoi cell in the plane, in units of the mean area
/// squared: 0.280 (Gilbert 1962; Brakke's numerical evaluation of the exact integral gives
/// 0.2802). Its square root, 0.529, is the random-point reference of the normalised sd.
pub const POISSON_VORONOI_VARIANCE: f64 = 0.2802;

/// Two particles closer than this fraction of L are treated as coincident when the
/// triangulation merged them; a particle it dropped with no partner this close is an error.
const COINCIDENT: f64 = 1e-12;

/// Voronoi cell areas of one set of positions.
#[derive(Clone, Debug, PartialEq)]
pub struct VoronoiAreas {
    /// Area of each particle's cell, in input order; they sum to L^2.
    pub areas: Vec<f64>,
    /// Particles whose cell is shared with coincident ones (0 for distinct positions).
    pub coincident: usize,
    /// Margin of periodic images the construction needed.
    pub margin: f64,
    /// Box side L.
    pub length: f64,
}

impl VoronoiAreas {
    /// Builds the periodic Voronoi cells of the positions (in [0, L)^2, at least one).
    pub fn measure(x: &[f64], y: &[f64], length: f64) -> Result<Self> {
        crate::analysis::boxcount::check_positions(x, y, length)?;
        let n = x.len();
        if n == 0 {
            return Err(Error::State("Voronoi cells need at least one particle".to_owned()));
        }
        let order = hilbert_order(x, y, length);
        // Four mean spacings covers every cell of a homogeneous set; voids make it grow.
        let mut margin = (4.0 * length / (n as f64).sqrt()).min(2.0 * length);
        // A pass fails (None) when a circumcircle leaves the padded box or a particle has no
        // triangle and no coincident partner (all points collinear within the margin, or
        // delaunator's inexact in-circle test giving up on long collinear rows): the margin
        // grows to 2L, then spade's exact predicates get the last word.
        let mut exact = false;
        loop {
            if let Some((areas, coincident)) = attempt(x, y, length, &order, margin, exact)? {
                return Ok(VoronoiAreas { areas, coincident, margin, length });
            }
            if margin < 2.0 * length {
                margin = (2.0 * margin).min(2.0 * length);
            } else if !exact {
                exact = true;
            } else {
                return Err(Error::State(
                    "the periodic Voronoi construction did not close with images out to 2L, even \
                     with exact predicates; please report this set of positions"
                        .to_owned(),
                ));
            }
        }
    }

    /// Normalised areas V = A / `<A>` with `<A>` = L^2 / N exactly.
    pub fn normalised(&self) -> Vec<f64> {
        let mean = self.length * self.length / self.areas.len() as f64;
        self.areas.iter().map(|a| a / mean).collect()
    }

    /// Standard deviation of the normalised areas, sqrt(sum (V - 1)^2 / N) (the mean of V is 1
    /// exactly, so no degree of freedom is spent on it). About 0.529 for uniform random points
    /// ([`POISSON_VORONOI_VARIANCE`]), 0 for a lattice, above the random value for clustering.
    pub fn normalised_sd(&self) -> f64 {
        let v = self.normalised();
        (v.iter().map(|a| (a - 1.0) * (a - 1.0)).sum::<f64>() / v.len() as f64).sqrt()
    }

    /// Jackknife standard error of [`VoronoiAreas::normalised_sd`] over the 4 x 4 blocks of
    /// the box (each particle in the block of its position); `x`, `y` are the positions the
    /// areas were built from. NaN when fewer than two blocks hold particles.
    pub fn normalised_sd_error(&self, x: &[f64], y: &[f64]) -> f64 {
        let v = self.normalised();
        let per = BLOCKS_PER_SIDE as f64 / self.length;
        let nb = BLOCKS_PER_SIDE * BLOCKS_PER_SIDE;
        let (mut count, mut s1, mut s2) = (vec![0f64; nb], vec![0f64; nb], vec![0f64; nb]);
        for i in 0..v.len() {
            let b = block_of(x[i], y[i], per);
            count[b] += 1.0;
            s1[b] += v[i];
            s2[b] += v[i] * v[i];
        }
        let (n, t1, t2): (f64, f64, f64) = (count.iter().sum(), s1.iter().sum(), s2.iter().sum());
        let theta: Vec<f64> = (0..nb)
            .filter(|&b| count[b] > 0.0 && count[b] < n)
            .map(|b| {
                // sd of V about its mean, over the particles outside block b.
                let (m, a, q) = (n - count[b], t1 - s1[b], t2 - s2[b]);
                let mean = a / m;
                (q / m - mean * mean).max(0.0).sqrt() / mean
            })
            .collect();
        jackknife_sd(&theta)
    }

    /// Histogram density of the normalised areas over `bins` equal bins on [0, upper): the
    /// PDF, each bin's fraction of all particles divided by its width (areas at or above
    /// `upper` count in the total but in no bin). Returns the edges and the densities.
    pub fn pdf(&self, bins: usize, upper: f64) -> (Vec<f64>, Vec<f64>) {
        let bins = bins.max(1);
        let v = self.normalised();
        let width = upper / bins as f64;
        let mut hist = vec![0u64; bins];
        for a in v {
            if a >= 0.0 && a < upper {
                hist[((a / width) as usize).min(bins - 1)] += 1;
            }
        }
        let total = self.areas.len() as f64;
        let edges = (0..=bins).map(|k| k as f64 * width).collect();
        (edges, hist.iter().map(|&h| h as f64 / (total * width)).collect())
    }
}

/// The gamma law that fits the Poisson-Voronoi normalised-area PDF in the plane (Ferenc and
/// Neda 2007): f(v) = C v^(5/2) exp(-7 v / 2), variance 2/7 = 0.286 (the exact variance is
/// 0.280): the random-point curve drawn beside a measured PDF.
pub fn poisson_voronoi_pdf(v: f64) -> f64 {
    if v <= 0.0 {
        return 0.0;
    }
    // C = (7/2)^(7/2) / Gamma(7/2), Gamma(7/2) = 15 sqrt(pi) / 8.
    let c = 3.5f64.powf(3.5) / (15.0 * std::f64::consts::PI.sqrt() / 8.0);
    c * v.powf(2.5) * (-3.5 * v).exp()
}

/// The particles in the order of a Hilbert curve over a 2^16 grid: nearby particles end up
/// nearby in memory, which makes the triangulation about 1.6 times faster at N = 1e6.
fn hilbert_order(x: &[f64], y: &[f64], length: f64) -> Vec<u32> {
    const ORDER: u32 = 16;
    let side = 1u32 << ORDER;
    let scale = side as f64 / length;
    let mut keyed: Vec<u64> = x
        .iter()
        .zip(y)
        .enumerate()
        .map(|(i, (&a, &b))| {
            let hx = ((a * scale) as u32).min(side - 1);
            let hy = ((b * scale) as u32).min(side - 1);
            (hilbert_index(side, hx, hy) << 32) | i as u64
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|k| k as u32).collect()
}

/// Distance along the Hilbert curve of cell (x, y) of an n x n grid, n a power of two.
fn hilbert_index(n: u32, mut x: u32, mut y: u32) -> u64 {
    let mut d = 0u64;
    let mut s = n / 2;
    while s > 0 {
        let rx = u32::from(x & s > 0);
        let ry = u32::from(y & s > 0);
        d += (s as u64) * (s as u64) * u64::from((3 * rx) ^ ry);
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s /= 2;
    }
    d
}

/// One construction with images out to `margin`: the areas and the number of particles in
/// coincident groups, or None when a circumcircle left the padded box.
fn attempt(
    x: &[f64],
    y: &[f64],
    length: f64,
    order: &[u32],
    margin: f64,
    exact: bool,
) -> Result<Option<(Vec<f64>, usize)>> {
    let n = x.len();
    let reach = (margin / length).ceil() as i32;
    let mut points: Vec<Point> =
        order.iter().map(|&i| Point { x: x[i as usize], y: y[i as usize] }).collect();
    let (lo, hi) = (-margin, length + margin);
    for sy in -reach..=reach {
        for sx in -reach..=reach {
            if sx == 0 && sy == 0 {
                continue;
            }
            let (ox, oy) = (sx as f64 * length, sy as f64 * length);
            for &i in order {
                let (px, py) = (x[i as usize] + ox, y[i as usize] + oy);
                if px >= lo && px <= hi && py >= lo && py <= hi {
                    points.push(Point { x: px, y: py });
                }
            }
        }
    }
    let triangles = if exact { triangulate_exact(&points)? } else { triangulate(&points).triangles };
    // Areas by slot (the Hilbert order); slot s < n is particle order[s].
    let mut area = vec![0.0f64; n];
    let mut seen = vec![false; n];
    for t in triangles.chunks_exact(3) {
        let (a, mut b, mut c) = (t[0], t[1], t[2]);
        if a >= n && b >= n && c >= n {
            continue;
        }
        // Counter-clockwise in x-right, y-up axes (delaunator gives the other orientation).
        let (pa, mut pb, mut pc) = (&points[a], &points[b], &points[c]);
        if (pb.x - pa.x) * (pc.y - pa.y) - (pb.y - pa.y) * (pc.x - pa.x) < 0.0 {
            std::mem::swap(&mut b, &mut c);
            std::mem::swap(&mut pb, &mut pc);
        }
        // Circumcentre relative to a.
        let (bx, by) = (pb.x - pa.x, pb.y - pa.y);
        let (cx, cy) = (pc.x - pa.x, pc.y - pa.y);
        let d = 2.0 * (bx * cy - by * cx);
        let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
        let (ux, uy) = ((cy * b2 - by * c2) / d, (bx * c2 - cx * b2) / d);
        let r = (ux * ux + uy * uy).sqrt();
        let (ccx, ccy) = (pa.x + ux, pa.y + uy);
        if !(ccx - r >= lo && ccx + r <= hi && ccy - r >= lo && ccy + r <= hi) {
            return Ok(None);
        }
        for (v, p, q) in [(a, pb, pc), (b, pc, pa), (c, pa, pb)] {
            if v < n {
                let o = &points[v];
                // Kite o - mid(op) - centre - mid(oq), signed, in coordinates relative to o.
                let (px, py) = (p.x - o.x, p.y - o.y);
                let (qx, qy) = (q.x - o.x, q.y - o.y);
                let (kx, ky) = (ccx - o.x, ccy - o.y);
                area[v] += 0.25 * ((px * ky - py * kx) + (kx * qy - ky * qx));
                seen[v] = true;
            }
        }
    }
    // Particles the triangulation merged into a coincident partner share its cell.
    let dropped: Vec<usize> = (0..n).filter(|&s| !seen[s]).collect();
    let mut by_particle = vec![0.0f64; n];
    if dropped.is_empty() {
        for s in 0..n {
            by_particle[order[s] as usize] = area[s];
        }
        return Ok(Some((by_particle, 0)));
    }
    let Some(owner) = owners(x, y, length, order, &seen, &dropped) else {
        return Ok(None);
    };
    let mut members = vec![1u32; n];
    for &o in &owner {
        members[o] += 1;
    }
    for s in 0..n {
        if seen[s] {
            by_particle[order[s] as usize] = area[s] / members[s] as f64;
        }
    }
    for (&s, &o) in dropped.iter().zip(&owner) {
        by_particle[order[s] as usize] = area[o] / members[o] as f64;
    }
    let coincident = dropped.len() + (0..n).filter(|&s| seen[s] && members[s] > 1).count();
    Ok(Some((by_particle, coincident)))
}

/// A vertex of the exact triangulation: its position and its index in `points`.
#[derive(Clone, Copy, Debug)]
struct Indexed {
    at: spade::Point2<f64>,
    id: u32,
}

impl spade::HasPosition for Indexed {
    type Scalar = f64;
    fn position(&self) -> spade::Point2<f64> {
        self.at
    }
}

/// The Delaunay triangles of `points` (index triples) by spade, whose predicates are exact.
/// Coincident points are merged, so some indices may be missing, like delaunator's.
fn triangulate_exact(points: &[Point]) -> Result<Vec<usize>> {
    use spade::Triangulation;
    let vertices = points
        .iter()
        .enumerate()
        .map(|(i, p)| Indexed { at: spade::Point2::new(p.x, p.y), id: i as u32 })
        .collect();
    let t = spade::DelaunayTriangulation::<Indexed>::bulk_load(vertices)
        .map_err(|e| Error::State(format!("the exact Delaunay triangulation failed: {e:?}")))?;
    let mut out = Vec::with_capacity(3 * t.num_inner_faces());
    for face in t.inner_faces() {
        for v in face.vertices() {
            out.push(v.data().id as usize);
        }
    }
    Ok(out)
}

/// For each dropped slot, the slot of the nearest triangulated particle (periodic distance);
/// None if one has none within [`COINCIDENT`] L.
fn owners(
    x: &[f64],
    y: &[f64],
    length: f64,
    order: &[u32],
    seen: &[bool],
    dropped: &[usize],
) -> Option<Vec<usize>> {
    let n = x.len();
    let cells = ((n as f64).sqrt() as usize).clamp(1, 4096);
    let kept: Vec<usize> = (0..n).filter(|&s| seen[s]).collect();
    let kx: Vec<f64> = kept.iter().map(|&s| x[order[s] as usize]).collect();
    let ky: Vec<f64> = kept.iter().map(|&s| y[order[s] as usize]).collect();
    let grid = PointGrid::new(&kx, &ky, length, cells);
    let wrap = |d: f64| super::grid::min_image(d, length);
    let scale = cells as f64 / length;
    let mut out = Vec::with_capacity(dropped.len());
    for &s in dropped {
        let (px, py) = (x[order[s] as usize], y[order[s] as usize]);
        let cx = ((px * scale) as usize).min(cells - 1) as isize;
        let cy = ((py * scale) as usize).min(cells - 1) as isize;
        let mut best = (f64::INFINITY, usize::MAX);
        for oy in -1..=1isize {
            for ox in -1..=1isize {
                let nx = (cx + ox).rem_euclid(cells as isize) as usize;
                let ny = (cy + oy).rem_euclid(cells as isize) as usize;
                for k in grid.range(nx, ny) {
                    let (dx, dy) = (wrap(grid.x[k] - px), wrap(grid.y[k] - py));
                    let d2 = dx * dx + dy * dy;
                    if d2 < best.0 {
                        best = (d2, kept[grid.index[k] as usize]);
                    }
                }
            }
        }
        if best.0.is_nan() || best.0.sqrt() > COINCIDENT * length {
            return None;
        }
        out.push(best.1);
    }
    Some(out)
}
