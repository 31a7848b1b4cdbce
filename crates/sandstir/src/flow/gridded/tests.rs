//! The gridded flow against the analytic flows it samples (docs/model.md 1.8, T1.8.x).

use super::*;
use crate::flow::Cellular;
use crate::rng::{Purpose, stream};
use std::f64::consts::PI;

/// The cellular flow with n = 2 cells on the unit box: psi = (U/k) sin(k (x + s(t))) sin(k y).
const CELL: Cellular = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };

fn psi_cell(x: f64, y: f64, t: f64) -> f64 {
    let k = CELL.cells as f64 * PI / CELL.length;
    let s = CELL.oscillation * (CELL.omega * t).cos();
    CELL.speed / k * (k * (x + s)).sin() * (k * y).sin()
}

/// Frames of the cellular flow at `times`, on an n x n grid whose first node is `origin`, as a
/// streamfunction or as velocity components.
fn sampled(n: usize, times: &[f64], origin: [f64; 2], psi: bool) -> FieldData {
    let h = CELL.length / n as f64;
    let (mut p, mut u, mut v) = (Vec::new(), Vec::new(), Vec::new());
    for &t in times {
        let f = CELL.field(t, t);
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (origin[0] + i as f64 * h, origin[1] + j as f64 * h);
                p.push(psi_cell(x, y, t));
                let w = f.velocity(x.rem_euclid(1.0), y.rem_euclid(1.0));
                u.push(w[0]);
                v.push(w[1]);
            }
        }
    }
    let values = if psi { Components::Psi(p) } else { Components::Velocity { u, v } };
    FieldData::new("cellular samples", (n, n), origin, [h, h], times.to_vec(), values).unwrap()
}

fn grid(data: &FieldData, interp: Interpolation, time: TimeInterpolation, period: Option<f64>) -> Gridded {
    Gridded::new(Arc::new(Grid::new(data, 1.0, interp, time, period).unwrap()))
}

/// Largest error of the velocity and of its gradient against the analytic flow at time t, over
/// 2000 random points.
fn errors(flow: &Gridded, t: f64) -> (f64, f64) {
    let f = flow.field(t, t);
    let exact = CELL.field(t, t);
    let mut r = stream(11, Purpose::Analysis, 0, 0);
    let (mut eu, mut eg) = (0.0f64, 0.0f64);
    for _ in 0..2000 {
        let (x, y) = (r.uniform(), r.uniform());
        let (a, b) = (f.velocity(x, y), exact.velocity(x, y));
        eu = eu.max((a[0] - b[0]).abs()).max((a[1] - b[1]).abs());
        let (a, b) = (f.gradient(x, y), exact.gradient(x, y));
        for i in 0..2 {
            for j in 0..2 {
                eg = eg.max((a[i][j] - b[i][j]).abs());
            }
        }
    }
    (eu, eg)
}

/// The observed order between grids n and 2n: log2 of the error ratio.
fn slopes(errs: &[f64]) -> Vec<f64> {
    errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// T1.8.1. The interpolants converge at their orders on grids 16^2 .. 256^2: a spline of psi
/// gives the velocity to O(h^3) and its gradient to O(h^2); a spline of the velocity gives
/// O(h^4) and O(h^3); bilinear velocity O(h^2) and O(h). The error's next term is smaller by
/// (k h)^2 = (2 pi/n)^2, 0.04 at n = 32, which moves a slope by log2(1 + 0.04 c) with c of
/// order 1: the slopes from 32 to 256 must sit within 0.25 of the order.
#[test]
fn spatial_orders() {
    let sizes = [16usize, 32, 64, 128, 256];
    let cases = [
        (true, Interpolation::Spline, 3.0, 2.0),
        (false, Interpolation::Spline, 4.0, 3.0),
        (false, Interpolation::Linear, 2.0, 1.0),
    ];
    for (psi, interp, ou, og) in cases {
        let (mut eu, mut eg) = (Vec::new(), Vec::new());
        for &n in &sizes {
            let flow = grid(&sampled(n, &[0.0], [0.0; 2], psi), interp, TimeInterpolation::Linear, None);
            let (u, g) = errors(&flow, 0.0);
            eu.push(u);
            eg.push(g);
        }
        let (su, sg) = (slopes(&eu), slopes(&eg));
        eprintln!("{interp:?} psi={psi}: velocity errors {eu:?} slopes {su:.3?}; gradient slopes {sg:.3?}");
        for k in 1..su.len() {
            assert!(
                (su[k] - ou).abs() < 0.25,
                "{interp:?} psi={psi}: velocity slopes {su:?} (errors {eu:?})"
            );
            assert!(
                (sg[k] - og).abs() < 0.25,
                "{interp:?} psi={psi}: gradient slopes {sg:?} (errors {eg:?})"
            );
        }
    }
}

/// T1.8.2. A streamfunction's interpolant is divergence-free: the trace of its gradient is
/// zero to the last bit, and so is a central difference of its velocity up to the
/// difference's own truncation e^2/6 |u'''| (|u'''| <= U k^3 ~ 250 times the spline's
/// amplification, so below 1e-7 at e = 1e-5) and rounding (1e-16 |u| / e = 1e-11). The same
/// flow interpolated from its velocity has a divergence of the size of its interpolation
/// error, which on a 16^2 grid is far above that bound: the test tells the two apart.
#[test]
fn streamfunction_fields_are_divergence_free() {
    let data = sampled(16, &[0.0], [0.0; 2], true);
    let flow = grid(&data, Interpolation::Spline, TimeInterpolation::Linear, None);
    let vel =
        grid(&sampled(16, &[0.0], [0.0; 2], false), Interpolation::Spline, TimeInterpolation::Linear, None);
    let (f, fv) = (flow.field(0.0, 0.0), vel.field(0.0, 0.0));
    let mut r = stream(12, Purpose::Analysis, 0, 0);
    let e = 1e-5;
    let div = |f: &GriddedField<4>, x: f64, y: f64| {
        (f.velocity(x + e, y)[0] - f.velocity(x - e, y)[0]) / (2.0 * e)
            + (f.velocity(x, y + e)[1] - f.velocity(x, y - e)[1]) / (2.0 * e)
    };
    let (mut worst, mut worst_vel) = (0.0f64, 0.0f64);
    for _ in 0..2000 {
        let (x, y) = (0.1 + 0.8 * r.uniform(), 0.1 + 0.8 * r.uniform());
        let g = f.gradient(x, y);
        assert_eq!(g[0][0] + g[1][1], 0.0, "trace of grad u at ({x}, {y})");
        worst = worst.max(div(&f, x, y).abs());
        worst_vel = worst_vel.max(div(&fv, x, y).abs());
    }
    assert!(worst < 1e-7, "finite-difference divergence {worst:e}");
    assert!(worst_vel > 1e-4, "velocity interpolation should not be divergence-free: {worst_vel:e}");
}

/// A grid whose first node is not at the origin (cell-centred, or on [-L/2, L/2)) is the same
/// field: the errors against the analytic flow are those of the grid at the origin, to
/// rounding (the nodes sample the same function, shifted).
#[test]
fn grids_may_start_anywhere() {
    let n = 32;
    let h = 1.0 / n as f64;
    let base = errors(
        &grid(&sampled(n, &[0.0], [0.0; 2], true), Interpolation::Spline, TimeInterpolation::Linear, None),
        0.0,
    );
    for origin in [[0.5 * h, 0.5 * h], [-0.5, -0.5], [0.25 + 0.5 * h, 3.0]] {
        let g =
            grid(&sampled(n, &[0.0], origin, true), Interpolation::Spline, TimeInterpolation::Linear, None);
        let e = errors(&g, 0.0);
        // Shifted grids sample different points, so their errors differ, but by less than the
        // errors' own size (same order, same constant).
        assert!(e.0 < 2.0 * base.0 && e.1 < 2.0 * base.1, "origin {origin:?}: {e:?} against {base:?}");
    }
}

/// T1.8.3. A field linear in time is reproduced exactly by linear blending: at any time, the
/// blend of two frames equals a steady grid built from the nodal values at that time (the
/// prefilter is linear, so blended coefficients are the coefficients of the blend), to
/// rounding of values of order 1 (1e-14). Du/Dt's time part is the frames' difference.
#[test]
fn linear_in_time_is_exact() {
    let n = 16;
    let a = sampled(n, &[0.0], [0.0; 2], true);
    let Components::Psi(p0) = &a.values else { unreachable!() };
    let p1: Vec<f64> = p0.iter().enumerate().map(|(i, v)| 0.3 * v + ((i % 7) as f64) * 1e-3).collect();
    let both: Vec<f64> = p0.iter().chain(&p1).copied().collect();
    let data =
        FieldData::new("two", (n, n), [0.0; 2], [1.0 / 16.0; 2], vec![0.0, 2.0], Components::Psi(both))
            .unwrap();
    let flow = grid(&data, Interpolation::Spline, TimeInterpolation::Linear, None);
    let mut r = stream(13, Purpose::Analysis, 0, 0);
    for t in [0.0, 0.5, 1.3, 2.0] {
        let s = t / 2.0;
        let mid: Vec<f64> = p0.iter().zip(&p1).map(|(a, b)| (1.0 - s) * a + s * b).collect();
        let one = FieldData::new("one", (n, n), [0.0; 2], [1.0 / 16.0; 2], vec![0.0], Components::Psi(mid))
            .unwrap();
        let steady = grid(&one, Interpolation::Spline, TimeInterpolation::Linear, None);
        let dpsi: Vec<f64> = p0.iter().zip(&p1).map(|(a, b)| (b - a) / 2.0).collect();
        let rate =
            FieldData::new("d", (n, n), [0.0; 2], [1.0 / 16.0; 2], vec![0.0], Components::Psi(dpsi)).unwrap();
        let rate = grid(&rate, Interpolation::Spline, TimeInterpolation::Linear, None);
        let (f, g, d) =
            (flow.field(t, t.clamp(1e-9, 2.0 - 1e-9)), steady.field(0.0, 0.0), rate.field(0.0, 0.0));
        for _ in 0..200 {
            let (x, y) = (r.uniform(), r.uniform());
            let (u, w) = (f.velocity(x, y), g.velocity(x, y));
            assert!((u[0] - w[0]).abs() < 1e-14 && (u[1] - w[1]).abs() < 1e-14, "t = {t}");
            // Du/Dt = du/dt + (u . grad) u, with du/dt the velocity of the frames' difference.
            let (acc, ud, gr) = (f.acceleration(x, y), d.velocity(x, y), g.gradient(x, y));
            for i in 0..2 {
                let want = ud[i] + w[0] * gr[i][0] + w[1] * gr[i][1];
                assert!((acc[i] - want).abs() < 1e-12, "Du/Dt at t = {t}: {} against {want}", acc[i]);
            }
        }
    }
}

/// T1.8.4. Time orders: the oscillating cellular flow sampled every dt_f and blended, against
/// the analytic flow a quarter of the way between frames. Linear blending errs by
/// s (1 - s) dt_f^2/2 |u_tt| (order 2); the Hermite blend with three-point slopes, whose
/// slopes are off by dt_f^2 |u'''|/6, errs by dt_f^3 |u'''|/6 |s (2s - 1)(s - 1)| (order 3;
/// the factor vanishes half way, where the error is fourth order, so the test samples s = 1/4).
/// A 128^2 grid keeps the spatial error (about 1e-7) below the time errors measured (1e-5 and
/// above), and the slopes from dt_f = T/16 to T/64 must sit within 0.25 of 2 and of 3 (the
/// next term is smaller by omega dt_f ~ 0.2 for Hermite, whose error series has every power).
#[test]
fn time_orders() {
    let period = 2.0 * PI / CELL.omega;
    for (interp, order) in [(TimeInterpolation::Linear, 2.0), (TimeInterpolation::Hermite, 3.0)] {
        let mut errs = Vec::new();
        for m in [16usize, 32, 64] {
            let times: Vec<f64> = (0..m).map(|k| k as f64 * period / m as f64).collect();
            let flow =
                grid(&sampled(128, &times, [0.0; 2], true), Interpolation::Spline, interp, Some(period));
            let mut worst = 0.0f64;
            for k in 0..m {
                let t = (k as f64 + 0.25) * period / m as f64;
                let (f, ex) = (flow.field(t, t), CELL.field(t, t));
                for (x, y) in [(0.1, 0.2), (0.37, 0.81), (0.66, 0.05)] {
                    let (a, b) = (f.velocity(x, y), ex.velocity(x, y));
                    worst = worst.max((a[0] - b[0]).abs()).max((a[1] - b[1]).abs());
                }
            }
            errs.push(worst);
        }
        let s = slopes(&errs);
        eprintln!("{interp:?} in time: errors {errs:?}, slopes {s:.3?}");
        assert!(s.iter().all(|v| (v - order).abs() < 0.25), "{interp:?}: slopes {s:?}, errors {errs:?}");
    }
}

/// Du/Dt and its gradient against central differences of the interpolated field itself (time
/// and space), for the time-dependent spline of psi: the differences' truncation (e^2/6 times
/// third derivatives of order U k^3 ~ 250) and rounding (1e-16/e) stay below 1e-6 at e = 1e-5.
#[test]
fn acceleration_is_the_material_derivative_of_the_interpolant() {
    let period = 2.0 * PI / CELL.omega;
    let times: Vec<f64> = (0..32).map(|k| k as f64 * period / 32.0).collect();
    for (psi, interp) in [(true, Interpolation::Spline), (false, Interpolation::Spline)] {
        let flow =
            grid(&sampled(32, &times, [0.0; 2], psi), interp, TimeInterpolation::Hermite, Some(period));
        let e = 1e-5;
        let mut r = stream(14, Purpose::Analysis, 0, 0);
        let (mut worst, mut worst_grad) = (0.0f64, 0.0f64);
        for _ in 0..200 {
            // A time inside a frame interval, so t +- e is in the same one.
            let k = (r.uniform() * 32.0).floor();
            let t = (k + 0.2 + 0.6 * r.uniform()) * period / 32.0;
            let (x, y) = (0.1 + 0.8 * r.uniform(), 0.1 + 0.8 * r.uniform());
            let f = flow.field(t, t);
            let (up, um) = (flow.field(t + e, t).velocity(x, y), flow.field(t - e, t).velocity(x, y));
            let u = f.velocity(x, y);
            let g = f.gradient(x, y);
            let a = f.acceleration(x, y);
            for i in 0..2 {
                let fd = (up[i] - um[i]) / (2.0 * e) + u[0] * g[i][0] + u[1] * g[i][1];
                worst = worst.max((a[i] - fd).abs());
            }
            let ag = f.acceleration_gradient(x, y);
            for j in 0..2 {
                let (xp, yp, xm, ym) = if j == 0 { (x + e, y, x - e, y) } else { (x, y + e, x, y - e) };
                let (ap, am) = (f.acceleration(xp, yp), f.acceleration(xm, ym));
                for i in 0..2 {
                    worst_grad = worst_grad.max((ag[i][j] - (ap[i] - am[i]) / (2.0 * e)).abs());
                }
            }
            let (v, a2) = f.velocity_and_acceleration(x, y);
            assert_eq!((v, a2), (u, a), "the fused evaluation gives the same bits");
        }
        assert!(worst < 1e-6, "psi={psi}: Du/Dt off by {worst:e}");
        // The psi spline's third derivatives jump at cell edges, where a difference straddling
        // one is off by the jump times e; the points are random, so an edge lies within e of
        // one of 200 points with probability 200 * 2 e n ~ 0.1: allow that straddle (jump of
        // order U k^3 h ~ 10, times e).
        assert!(worst_grad < 1e-3, "psi={psi}: grad Du/Dt off by {worst_grad:e}");
    }
}

/// The message of a grid that `Grid::new` refuses (linear in time).
fn refusal(data: &FieldData, length: f64, interp: Interpolation, period: Option<f64>) -> String {
    Grid::new(data, length, interp, TimeInterpolation::Linear, period).unwrap_err().to_string()
}

#[test]
fn bad_grids_are_named() {
    let n = 16;
    let h = 1.0 / n as f64;
    // A closed grid: 17 nodes from 0 to 1 inclusive.
    let mut p = vec![0.0; (n + 1) * (n + 1)];
    p[3] = 1.0;
    let closed =
        FieldData::new("f.h5", (n + 1, n + 1), [0.0; 2], [h, h], vec![0.0], Components::Psi(p)).unwrap();
    let m = refusal(&closed, 1.0, Interpolation::Spline, None);
    assert!(m.contains("does not fit the box") && m.contains("drop the last column"), "{m}");
    let m = refusal(&sampled(n, &[0.0], [0.0; 2], true), 2.0, Interpolation::Spline, None);
    assert!(m.contains("box.length = 2"), "{m}");
    let m = refusal(&sampled(n, &[0.0], [0.0; 2], true), 1.0, Interpolation::Linear, None);
    assert!(m.contains("needs velocity components"), "{m}");
    let m = refusal(&sampled(n, &[0.0, 1.0, 2.0], [0.0; 2], true), 1.0, Interpolation::Spline, Some(2.0));
    assert!(m.contains("flow.period = 2") && m.contains("must exceed"), "{m}");
    let m = refusal(&sampled(n, &[0.0], [0.0; 2], true), 1.0, Interpolation::Spline, Some(2.0));
    assert!(m.contains("flow.period = 2") && m.contains("one frame (a steady field)"), "{m}");
    let small = sampled(3, &[0.0], [0.0; 2], true);
    let m = refusal(&small, 1.0, Interpolation::Spline, None);
    assert!(m.contains("at least 4 nodes"), "{m}");
}

/// The scales the plan reads: the nodes' largest speed and gradient entry are the analytic
/// U = 1 and U k = 2 pi to the interpolation error at the nodes; frame interval and span.
#[test]
fn scales_of_the_grid() {
    let g = Grid::new(
        &sampled(64, &[0.0, 0.5, 1.0], [0.0; 2], true),
        1.0,
        Interpolation::Spline,
        TimeInterpolation::Linear,
        None,
    )
    .unwrap();
    assert!((g.max_speed() - 1.0).abs() < 1e-3, "{}", g.max_speed());
    assert!((g.max_gradient() - 2.0 * PI).abs() < 1e-2, "{}", g.max_gradient());
    assert_eq!(g.frame_interval(), Some(0.5));
    assert_eq!(g.time_span(), 1.0);
    // Spline coefficients (8 bytes per node) and cell polynomials (CELL_WIDTH numbers per cell).
    assert_eq!(g.bytes(), 3 * 64 * 64 * (1 + CELL_WIDTH) * 8);
}

/// The cell polynomials give the velocity of the B-spline sums: on a field of unequal sides
/// (24 x 16, origin off the nodes), steady, blended linearly and by Hermite over a period,
/// at random points, on cell edges and an ulp below L. Both are the same polynomial in two
/// bases, so they differ by rounding only. Bound: the monomial coefficients are A[l][k] =
/// sum_{b,a} M[b][l] M[a][k] c[b][a] / 36, and sum |M| over a matrix is 32, so sum |A| <=
/// (32/6)^2 max|c| = 28.4 max|c|; u's and v's coefficients carry at most 3/h more, 170
/// max|c|/h over both. The B-spline sums' terms are smaller (their weights sum to at most 2
/// in absolute value). Each path takes at most 64 rounded operations on such terms, so
/// |difference| <= 64 eps 170 max|c| / h < 1.1e4 eps max|c| / h. A wrong index or formula
/// gives a difference of the size of the velocity itself.
#[test]
fn cell_polynomials_give_the_spline_velocity() {
    let (nx, ny) = (24usize, 16usize);
    let (hx, hy) = (1.0 / nx as f64, 1.0 / ny as f64);
    let origin = [0.3 * hx, -0.7 * hy];
    let times = [0.0, 0.4, 0.9, 1.3];
    let mut psi = Vec::new();
    for (f, _) in times.iter().enumerate() {
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = (origin[0] + i as f64 * hx, origin[1] + j as f64 * hy);
                let w = 2.0 * PI;
                psi.push(
                    (w * x + f as f64).sin() * (2.0 * w * y).cos() / w + 0.05 * (3.0 * w * (x + y)).sin(),
                );
            }
        }
    }
    for (frames, time, period) in FRAME_CASES {
        let g = psi_grid((nx, ny), origin, &times[..frames], &psi, time, period);
        assert_eq!(8 * g.cells.len(), frames * nx * ny * CELL_WIDTH, "the polynomials are built");
        assert_eq!(g.bytes(), frames * nx * ny * (1 + CELL_WIDTH) * 8);
        let max_c = g.coef.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let tol = 1.1e4 * f64::EPSILON * max_c / hx.min(hy);
        let g = Arc::new(g);
        let flow = Gridded::new(g.clone());
        let mut r = stream(3, Purpose::Analysis, 0, 0);
        let mut points: Vec<(f64, f64)> = (0..500).map(|_| (r.uniform(), r.uniform())).collect();
        points.extend((0..nx).map(|i| (origin[0] + i as f64 * hx, 0.5)));
        points.extend((0..ny).map(|j| (0.25, (origin[1] + j as f64 * hy).rem_euclid(1.0))));
        points.push((1.0 - f64::EPSILON / 2.0, 1.0 - f64::EPSILON / 2.0));
        for &t in &[0.0, 0.2, 0.45, 1.0, 1.5] {
            let field = flow.field(t, t);
            for &(x, y) in &points {
                let fast = field.velocity(x, y);
                let spline = g.local::<4, 0, false>(&field.terms, x, y).u;
                for c in 0..2 {
                    assert!(
                        (fast[c] - spline[c]).abs() <= tol,
                        "{frames} frames, t = {t}, ({x}, {y}), component {c}: {} against {} (tol {tol:.2e})",
                        fast[c],
                        spline[c]
                    );
                }
            }
        }
    }
}

/// The frame counts and time blends T1.8.9 and T1.8.10 run: steady, four frames linear, four
/// periodic Hermite frames.
const FRAME_CASES: [(usize, TimeInterpolation, Option<f64>); 3] = [
    (1, TimeInterpolation::Linear, None),
    (4, TimeInterpolation::Linear, None),
    (4, TimeInterpolation::Hermite, Some(1.7)),
];

/// A streamfunction grid on the unit box from the first `times.len()` frames of `psi` (nodes
/// row-major per frame, spacing 1/n, first node at `origin`).
fn psi_grid(
    (nx, ny): (usize, usize),
    origin: [f64; 2],
    times: &[f64],
    psi: &[f64],
    time: TimeInterpolation,
    period: Option<f64>,
) -> Grid {
    let values = Components::Psi(psi[..times.len() * nx * ny].to_vec());
    let spacing = [1.0 / nx as f64, 1.0 / ny as f64];
    let data = FieldData::new("test", (nx, ny), origin, spacing, times.to_vec(), values).unwrap();
    Grid::new(&data, 1.0, Interpolation::Spline, time, period).unwrap()
}

/// T1.8.9 (lanes): the batched velocity (eight points per AVX-512 register where the CPU has
/// it) gives each point `velocity`'s bits, for one, two and four blended frames, at points
/// inside the box, on cell edges and outside it by up to half a box (the predictor of a step
/// is not wrapped), where the cell index wraps, and at non-finite points. Batches start at
/// every offset mod 8 and have lengths that leave a remainder. Without AVX-512 the default
/// runs one call per point, and the test still holds.
#[test]
fn velocities_give_the_scalar_bits() {
    let (nx, ny) = (24usize, 16usize);
    let (hx, hy) = (1.0 / nx as f64, 1.0 / ny as f64);
    let origin = [0.3 * hx, -0.7 * hy];
    let times = [0.0, 0.4, 0.9, 1.3];
    let psi: Vec<f64> = (0..times.len() * nx * ny)
        .map(|k| {
            let (f, j, i) = ((k / (nx * ny)) as f64, ((k / nx) % ny) as f64, (k % nx) as f64);
            (0.26 * i + f).sin() * (0.39 * j).cos() + 0.05 * (0.8 * (i + j)).sin()
        })
        .collect();
    let mut r = stream(5, Purpose::Analysis, 0, 0);
    let mut points: Vec<(f64, f64)> =
        (0..800).map(|_| (2.0 * r.uniform() - 0.5, 2.0 * r.uniform() - 0.5)).collect();
    points.extend((0..nx).map(|i| (origin[0] + i as f64 * hx, 0.5)));
    points.extend((0..ny).map(|j| (0.25, origin[1] + j as f64 * hy)));
    let ulp_below = 1.0 - f64::EPSILON / 2.0;
    points.extend([
        (0.0, 0.0),
        (-0.0, -0.0),
        (ulp_below, ulp_below),
        (1.0, 1.0),
        (-3.0, 7.5),
        (1e300, -1e300),
    ]);
    let (nan, inf) = (f64::NAN, f64::INFINITY);
    let odd = [(nan, 0.5), (0.5, nan), (inf, 0.5), (0.5, -inf)];
    fn check<const K: usize>(grid: &Arc<Grid>, points: &[(f64, f64)], odd: &[(f64, f64)], label: &str) {
        let flow = GriddedK::<K>::new(grid.clone());
        let (x, y): (Vec<f64>, Vec<f64>) = points.iter().chain(odd).copied().unzip();
        let finite = points.len();
        for &t in &[0.0, 0.2, 0.45, 1.0, 1.5] {
            let field = flow.field(t, t);
            for start in 0..8 {
                for end in [x.len(), x.len() - 3, start + 5] {
                    let (mut u, mut v) = (vec![0.0; end - start], vec![0.0; end - start]);
                    field.velocities(&x[start..end], &y[start..end], &mut u, &mut v);
                    for k in start..end {
                        let one = field.velocity(x[k], y[k]);
                        let got = [u[k - start], v[k - start]];
                        for c in 0..2 {
                            // A non-finite point gives NaN either way (its payload may differ).
                            let same = if k < finite {
                                got[c].to_bits() == one[c].to_bits()
                            } else {
                                got[c].is_nan() && one[c].is_nan()
                            };
                            assert!(
                                same,
                                "{label}, t = {t}, ({}, {}), component {c}: {} against {}",
                                x[k], y[k], got[c], one[c]
                            );
                        }
                    }
                }
            }
        }
    }
    for (frames, time, period) in FRAME_CASES {
        let grid = Arc::new(psi_grid((nx, ny), origin, &times[..frames], &psi, time, period));
        assert!(!grid.cells.is_empty(), "the polynomials are built");
        assert_eq!(grid.lanes, Grid::has_lanes(), "the lanes run exactly where the CPU can");
        let label = format!("{frames} frames, {time:?}");
        match grid.terms() {
            1 => check::<1>(&grid, &points, &odd, &label),
            2 => check::<2>(&grid, &points, &odd, &label),
            _ => check::<4>(&grid, &points, &odd, &label),
        }
        if grid.terms() < 4 {
            // A flow of more terms than the grid needs pads its blend with zero weights.
            check::<4>(&grid, &points, &odd, &label);
        }
    }
}
