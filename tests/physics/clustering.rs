//! docs/model.md 7.2: the clustering suite (box counting at every scale, g(r) and D2, Voronoi
//! areas) against exact null laws and known structures, in the periodic box.
//!
//! Every configuration is drawn from a fixed seed, so each verdict is deterministic; the
//! tolerances are the bounds a correct implementation exceeds with the small probability
//! written next to each assertion.

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sandstir::analysis::clustering::voronoi::{POISSON_VORONOI_VARIANCE, VoronoiAreas};
use sandstir::analysis::clustering::{
    Binning, CorrelationDimension, PairCorrelation, PairRequest, ScaleRequest, Scales,
};
use sandstir::analysis::special;
use std::f64::consts::PI;

fn uniform(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let x = (0..n).map(|_| rng.random::<f64>()).collect();
    let y = (0..n).map(|_| rng.random::<f64>()).collect();
    (x, y)
}

/// Positions on the dyadic grid k / 2^30, so that shifts by multiples of 2^-30 are exact.
fn dyadic(v: f64) -> f64 {
    (v * (1u64 << 30) as f64).floor() / (1u64 << 30) as f64
}

/// A uniform disk of `nc` points, radius `r`, centre (cx, cy), wrapped into the box, plus
/// `nb` uniform background points; all on the dyadic grid.
fn planted(nb: usize, nc: usize, r: f64, (cx, cy): (f64, f64), seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for _ in 0..nb {
        x.push(dyadic(rng.random::<f64>()));
        y.push(dyadic(rng.random::<f64>()));
    }
    while x.len() < nb + nc {
        let (u, v) = (2.0 * rng.random::<f64>() - 1.0, 2.0 * rng.random::<f64>() - 1.0);
        if u * u + v * v < 1.0 {
            x.push(dyadic((cx + r * u).rem_euclid(1.0)));
            y.push(dyadic((cy + r * v).rem_euclid(1.0)));
        }
    }
    (x, y)
}

/// Sum of z^2 over bins and the largest |z|, z = (g - 1) / error.
fn z_scores(g: &PairCorrelation, expected: &[f64]) -> (f64, f64, usize) {
    let mut chi2 = 0.0;
    let mut zmax: f64 = 0.0;
    for k in 0..g.g.len() {
        let z = (g.g[k] - expected[k]) / g.error[k];
        chi2 += z * z;
        zmax = zmax.max(z.abs());
    }
    (chi2, zmax, g.g.len())
}

#[test]
fn uniform_points_have_g_equal_one_at_every_r() {
    // N = 4e4 uniform points, default request (100 bins out to 10 mean spacings).
    let n = 40_000;
    let (x, y) = uniform(n, 1);
    let g = PairCorrelation::measure(&x, &y, 1.0, &PairRequest::default_for(n, 1.0)).unwrap();
    assert_eq!(g.blocks, 16);
    // Against the exact null sd (pair indicators uncorrelated on the torus, so the count's
    // variance is P p (1 - p)): z is standard normal per bin; |z| > 4.5 has probability 7e-6,
    // 7e-4 over 100 bins. Sum z^2 is chi-square with 100 dof (nearly: the bins share points
    // but not pairs): mean 100, sd 14.1; [40, 175] is more than 4 sd either side.
    let (mut chi2, mut zmax): (f64, f64) = (0.0, 0.0);
    for k in 0..g.g.len() {
        let z = (g.g[k] - 1.0) / g.null_sd[k];
        chi2 += z * z;
        zmax = zmax.max(z.abs());
    }
    assert!(zmax < 4.5, "largest |g - 1| / null sd = {zmax}");
    assert!(chi2 > 40.0 && chi2 < 175.0, "sum of z^2 = {chi2} over 100 bins");
    // The jackknife error is within its own sampling: 100 t_15 z-scores, mean z^2 15/13,
    // bounded by 6 each (probability 2e-5 per bin). It is also never far below the null sd
    // (it adds the block densities' spread, about 1/N per bin): on average at least 0.9 of it.
    let (chi2_jk, zmax_jk, _) = z_scores(&g, &vec![1.0; g.g.len()]);
    assert!(zmax_jk < 6.0 && chi2_jk < 200.0, "jackknife: max |z| {zmax_jk}, sum z^2 {chi2_jk}");
    let ratio: f64 = g.error.iter().zip(&g.null_sd).map(|(e, s)| e / s).sum::<f64>() / 100.0;
    assert!(ratio > 0.9, "jackknife error / null sd = {ratio} on average");
    // Pairs below r_max: every pair counted once. The total is a sum of N(N-1)/2 pairwise
    // uncorrelated Bernoulli(p) indicators, p = pi r_max^2 (as for each bin), so its sd is
    // sqrt(expected (1 - p)) < sqrt(expected): 4 sd fails with probability 6e-5.
    let total: u64 = g.pairs.iter().sum();
    let expect: f64 = g.expected.iter().sum();
    assert!((total as f64 - expect).abs() < 4.0 * expect.sqrt(), "{total} vs {expect}");
}

#[test]
fn pair_counts_equal_a_direct_count_over_all_pairs() {
    // Every pair found once at its minimum image: the cell search (small r_max), the
    // all-pairs path (r_max = L/2) and a direct O(N^2) count agree exactly, integer for integer.
    let (x, y) = uniform(3000, 2);
    let length = 1.0;
    let direct = |r_max: f64, bins: usize| {
        let mut h = vec![0u64; bins];
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let mut dx = (x[j] - x[i]).abs();
                let mut dy = (y[j] - y[i]).abs();
                dx = dx.min(length - dx);
                dy = dy.min(length - dy);
                let d2 = dx * dx + dy * dy;
                if d2 < r_max * r_max {
                    // The bin definition of the fine-slot path: slot floor(d2 / w), w = (r_max/bins)^2.
                    let t = (d2 * (bins * bins) as f64 / (r_max * r_max)) as usize;
                    h[((t as f64).sqrt() as usize).min(bins - 1)] += 1;
                }
            }
        }
        h
    };
    for (r_max, bins) in [(0.05, 20), (0.2, 37), (0.5, 50)] {
        let req = PairRequest { r_max, bins, binning: Binning::Linear };
        let g = PairCorrelation::measure(&x, &y, length, &req).unwrap();
        let want = direct(r_max, bins);
        // Bin edges are decided in d2 here and in sqrt(t) there: a pair within an ulp of an
        // edge could fall either side, so the totals must match exactly and each bin within 2.
        assert_eq!(g.pairs.iter().sum::<u64>(), want.iter().sum::<u64>(), "r_max {r_max}");
        for k in 0..bins {
            assert!(
                g.pairs[k].abs_diff(want[k]) <= 2,
                "r_max {r_max} bin {k}: {} vs {}",
                g.pairs[k],
                want[k]
            );
        }
    }
}

#[test]
fn g_of_points_on_a_periodic_line_is_l_over_pi_r_and_d2_is_one() {
    // N points uniform on the line y = 1/2 (a circle of length L on the torus): the separation
    // of a pair is uniform on [0, L/2], so E pairs(r1, r2) = P 2 (r2 - r1) / L and
    // E g = 2 L / (pi (r1 + r2)) exactly.
    let n = 20_000;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
    let y = vec![0.5; n];
    let req = PairRequest { r_max: 0.05, bins: 50, binning: Binning::Linear };
    let g = PairCorrelation::measure(&x, &y, 1.0, &req).unwrap();
    let exact: Vec<f64> = g.edges.windows(2).map(|e| 2.0 / (PI * (e[0] + e[1]))).collect();
    // Only the four blocks the line crosses hold particles: 3 degrees of freedom, so the
    // jackknife errors are themselves noisy; compare with the Poisson error of each count
    // instead, sqrt(expected pairs) / expected (the pairs of a Poisson line process), and
    // allow 5 sd per bin (probability 6e-7 each, 3e-5 over 50 bins).
    for k in 0..g.g.len() {
        let expected_pairs = exact[k] * g.expected[k];
        let sd = expected_pairs.sqrt() / g.expected[k];
        assert!((g.g[k] - exact[k]).abs() < 5.0 * sd, "bin {k}: g {} vs {} (sd {sd})", g.g[k], exact[k]);
    }
    let d2 = CorrelationDimension::measure(&x, &y, 1.0, None).unwrap();
    let fit = d2.fit.as_ref().unwrap_or_else(|| panic!("refused: {:?}", d2.refusal));
    // 1 exactly in expectation; 4 errors (t with 3 dof: p ~ 0.03 two-sided, so also a
    // generous absolute bound of 0.05, about 10 times the error seen).
    assert!((fit.d2 - 1.0).abs() < (4.0 * fit.error).max(0.05), "D2 = {} +- {}", fit.d2, fit.error);
}

#[test]
fn d2_of_uniform_points_is_two_and_of_a_circle_is_one() {
    let n = 50_000;
    let (x, y) = uniform(n, 4);
    let d = CorrelationDimension::measure(&x, &y, 1.0, None).unwrap();
    let fit = d.fit.as_ref().unwrap_or_else(|| panic!("refused: {:?}", d.refusal));
    // D2 = 2 exactly (g = 1): the jackknife t has 15 dof, |t| > 4.5 has probability 4e-4.
    assert!((fit.d2 - 2.0).abs() < 4.5 * fit.error, "D2 = {} +- {}", fit.d2, fit.error);
    assert!(fit.error < 0.05, "error {}", fit.error);
    // A circle of radius 0.3: chord pdf (2/pi) / sqrt(4R^2 - d^2), so g ~ 1/r at r << R, with
    // a relative correction r^2 / (8 R^2) < 1e-3 over the fitted range r < L/sqrt(N) = 0.0045.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let (mut cx, mut cy) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let t = 2.0 * PI * rng.random::<f64>();
        cx.push(0.5 + 0.3 * t.cos());
        cy.push(0.5 + 0.3 * t.sin());
    }
    let d = CorrelationDimension::measure(&cx, &cy, 1.0, None).unwrap();
    let fit = d.fit.as_ref().unwrap_or_else(|| panic!("refused: {:?}", d.refusal));
    assert!((fit.d2 - 1.0).abs() < (4.5 * fit.error).max(0.03), "circle D2 = {} +- {}", fit.d2, fit.error);
}

/// Pdf of the distance between two uniform points of a disk of radius r (the disk line
/// picking law), integrated over [a, b] numerically (Simpson, 200 panels: error ~ 1e-9).
fn disk_pairs_fraction(r: f64, a: f64, b: f64) -> f64 {
    let f = |s: f64| {
        if s >= 2.0 * r {
            return 0.0;
        }
        let u = s / (2.0 * r);
        4.0 * s / (PI * r * r) * (u.acos() - u * (1.0 - u * u).sqrt())
    };
    let m = 200;
    let h = (b - a) / m as f64;
    let mut sum = f(a) + f(b);
    for k in 1..m {
        sum += f(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    sum * h / 3.0
}

#[test]
fn a_planted_cluster_has_the_exact_g_and_is_measured_the_same_across_the_corner() {
    // 2e4 background points and 2e3 in a disk of radius 0.05. Expected pairs per bin:
    // background-background and background-cluster pairs are uniform on the torus, cluster
    // pairs follow the disk law, so E g = [P_bb + P_bc + P_cc F(bin) / a(bin)] / P, where
    // a(bin) = pi (r2^2 - r1^2) is the uniform fraction and P = N(N - 1)/2.
    let (nb, nc, r) = (20_000usize, 2_000usize, 0.05);
    let (x, y) = planted(nb, nc, r, (0.5, 0.5), 6);
    let req = PairRequest { r_max: 0.15, bins: 60, binning: Binning::Linear };
    let g = PairCorrelation::measure(&x, &y, 1.0, &req).unwrap();
    let (nbf, ncf) = (nb as f64, nc as f64);
    let n = nbf + ncf;
    let p = n * (n - 1.0) / 2.0;
    let exact: Vec<f64> = g
        .edges
        .windows(2)
        .map(|e| {
            let a = PI * (e[1] * e[1] - e[0] * e[0]);
            let uniform = nbf * (nbf - 1.0) / 2.0 + nbf * ncf;
            (uniform + ncf * (ncf - 1.0) / 2.0 * disk_pairs_fraction(r, e[0], e[1]) / a) / p
        })
        .collect();
    // One cluster sits in one or two blocks, so the jackknife sees its fluctuation; chi2 of
    // 60 t_15 (mean 69, sd ~ 14): below 140 fails with probability < 1e-4; |t| < 6 per bin.
    let (chi2, zmax, _) = z_scores(&g, &exact);
    assert!(zmax < 6.0 && chi2 < 140.0, "g against the exact curve: chi2 {chi2}, max |z| {zmax}");
    // Beyond 2R no cluster pairs remain: g = 1 - (its deficit from the cluster's own pairs
    // missing out there) exactly, and the excess at small r is large.
    let beyond = g.centres().iter().position(|&c| c > 2.0 * r + 0.01).unwrap();
    // Inside, the cluster's own pairs add (nc/N)^2 L^2 / (pi R^2) = 1.05 to g: g(0) is about 2.
    assert!(g.g[1] > 1.5, "g at r = {}: {}", g.centres()[1], g.g[1]);
    assert!((g.g[beyond] - exact[beyond]).abs() < 6.0 * g.error[beyond]);

    // The same cluster across the corner (shifted by exactly 1/2 in x and y: dyadic
    // positions, so every separation is bit-identical): identical pair counts.
    let shift = |v: &[f64]| v.iter().map(|a| (a + 0.5) % 1.0).collect::<Vec<f64>>();
    let (xs, ys) = (shift(&x), shift(&y));
    let gs = PairCorrelation::measure(&xs, &ys, 1.0, &req).unwrap();
    assert_eq!(g.pairs, gs.pairs);
    // Voronoi areas of each particle: the same cell, computed from coordinates that differ
    // by 1/2; equal to rounding (1e-9 of the mean area: relative round-off of a cell built
    // from offsets of order the spacing, 1e-3 of the coordinates, is ~1e-13 L^2 / a).
    let (va, vb) =
        (VoronoiAreas::measure(&x, &y, 1.0).unwrap(), VoronoiAreas::measure(&xs, &ys, 1.0).unwrap());
    let mean = 1.0 / x.len() as f64;
    for (i, (a, b)) in va.areas.iter().zip(&vb.areas).enumerate() {
        assert!((a - b).abs() < 1e-9 * mean, "particle {i}: {a} vs {b}");
    }
    // Box counting: a shift by 1/2 is a whole number of boxes on every even grid, so the
    // counts are permuted and D is identical there.
    let sa = Scales::measure(&x, &y, 1.0, &ScaleRequest::default()).unwrap();
    let sb = Scales::measure(&xs, &ys, 1.0, &ScaleRequest::default()).unwrap();
    for (a, b) in sa.scales.iter().zip(&sb.scales) {
        if a.boxes_per_side % 2 == 0 {
            assert_eq!(a.dispersion.d, b.dispersion.d, "k = {}", a.boxes_per_side);
        }
    }
    // The deviation from Poisson peaks at the cluster's size: for boxes much smaller than the
    // disk it grows like l (sigma - sqrt(lambda) ~ l^3 over lambda ~ l^2), for boxes much
    // larger the cluster fills one box and it falls like 1/l; the peak lies between R and
    // 4R (the box that holds the whole disk of diameter 2R, plus one scale either way).
    let peak = sa.scales.iter().max_by(|a, b| a.excess.total_cmp(&b.excess)).unwrap();
    assert!(peak.side > r && peak.side < 4.0 * r, "excess peaks at l = {}", peak.side);
}

#[test]
fn box_counting_of_uniform_points_follows_the_null_at_every_scale() {
    let n = 100_000;
    let (x, y) = uniform(n, 7);
    let s = Scales::measure(&x, &y, 1.0, &ScaleRequest { per_octave: 4, histograms: true }).unwrap();
    assert_eq!(s.scales.first().unwrap().boxes_per_side, 2);
    assert!(s.scales.last().unwrap().side >= 1.0 / (n as f64).sqrt());
    for sc in &s.scales {
        let d = &sc.dispersion;
        let dof = (d.boxes - 1) as f64;
        // (M - 1) D is chi-square with M - 1 dof: both tails above 1e-4 (over the 33 scales a
        // false alarm has probability below 7e-3).
        let upper = d.p_value;
        let lower = 1.0 - special::chi2_sf(dof * d.d, dof);
        assert!(upper > 1e-4 && lower > 1e-4, "k = {}: D = {} (sd {})", sc.boxes_per_side, d.d, d.sd_null);
        let h = sc.histogram.as_ref().unwrap();
        assert_eq!(h.boxes_with.iter().sum::<u64>() as usize, d.boxes);
    }
}

#[test]
fn voronoi_areas_tile_the_box_and_match_the_poisson_voronoi_law() {
    let n = 200_000;
    let (x, y) = uniform(n, 8);
    let v = VoronoiAreas::measure(&x, &y, 1.0).unwrap();
    assert_eq!(v.coincident, 0);
    // The kites of every triangle sum to it, so the cells tile the torus: the sum is L^2 up to
    // the rounding of 2e5 additions and of each kite (well below 1e-10).
    let sum: f64 = v.areas.iter().sum();
    assert!((sum - 1.0).abs() < 1e-10, "sum of areas {sum}");
    assert!(v.areas.iter().all(|&a| a > 0.0));
    // sd of the normalised areas against sqrt(0.2802) = 0.5293: the jackknife error at this N
    // is ~1.3e-3; 5 errors, plus a finite-N bias O(1/N) = 5e-6.
    let sd = v.normalised_sd();
    let err = v.normalised_sd_error(&x, &y);
    let want = POISSON_VORONOI_VARIANCE.sqrt();
    assert!((sd - want).abs() < 5.0 * err, "sd {sd} +- {err} against {want}");
    assert!(err > 2e-4 && err < 5e-3, "jackknife error {err}");
}

#[test]
fn voronoi_cells_of_a_lattice_are_equal_and_duplicates_share_their_cell() {
    // 64 x 64 square lattice: every cell is the square around its point (cocircular quartets,
    // so any diagonal is Delaunay and the kites still give the square).
    let k = 64;
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for i in 0..k {
        for j in 0..k {
            x.push((i as f64 + 0.5) / k as f64);
            y.push((j as f64 + 0.5) / k as f64);
        }
    }
    let v = VoronoiAreas::measure(&x, &y, 1.0).unwrap();
    let cell = 1.0 / (k * k) as f64;
    for a in &v.areas {
        assert!((a - cell).abs() < 1e-12 * cell.max(1e-3), "{a} vs {cell}");
    }
    assert!(v.normalised_sd() < 1e-9);
    // A lattice has no pairs closer than its spacing: no power law at small r, a refusal.
    let d = CorrelationDimension::measure(&x, &y, 1.0, None).unwrap();
    assert!(d.fit.is_none() && d.refusal.is_some(), "{d:?}");

    // Exact duplicates: the first 500 of 4000 uniform points twice more (triples), the next
    // 500 once more (pairs). Each member of a group gets an equal share of the group's cell.
    let (ux, uy) = uniform(4000, 9);
    let single = VoronoiAreas::measure(&ux, &uy, 1.0).unwrap();
    let (mut dx, mut dy) = (ux.clone(), uy.clone());
    for i in 0..500 {
        for _ in 0..2 {
            dx.push(ux[i]);
            dy.push(uy[i]);
        }
    }
    for i in 500..1000 {
        dx.push(ux[i]);
        dy.push(uy[i]);
    }
    let dup = VoronoiAreas::measure(&dx, &dy, 1.0).unwrap();
    assert_eq!(dup.coincident, 500 * 3 + 500 * 2);
    let sum: f64 = dup.areas.iter().sum();
    assert!((sum - 1.0).abs() < 1e-12, "sum {sum}");
    for i in 0..4000 {
        let share = if i < 500 {
            3.0
        } else if i < 1000 {
            2.0
        } else {
            1.0
        };
        let want = single.areas[i] / share;
        assert!((dup.areas[i] - want).abs() < 1e-9 * want, "particle {i}: {} vs {want}", dup.areas[i]);
    }
    // All particles in one place: one cell, the whole box, shared.
    let same = VoronoiAreas::measure(&[0.3; 10], &[0.7; 10], 1.0).unwrap();
    for a in &same.areas {
        assert!((a - 0.1).abs() < 1e-12);
    }
    // Collinear particles (all on y = 0.25): the cells are strips of height L, and the width
    // of each is half the gap to each neighbour along the line.
    let mut xs: Vec<f64> = uniform(300, 10).0;
    xs.sort_by(f64::total_cmp);
    let col = VoronoiAreas::measure(&xs, &vec![0.25; xs.len()], 1.0).unwrap();
    for i in 0..xs.len() {
        let next = if i + 1 < xs.len() { xs[i + 1] } else { xs[0] + 1.0 };
        let prev = if i > 0 { xs[i - 1] } else { xs[xs.len() - 1] - 1.0 };
        let want = (next - prev) / 2.0;
        assert!((col.areas[i] - want).abs() < 1e-9, "strip {i}: {} vs {want}", col.areas[i]);
    }
    // One particle: its cell is the box.
    let one = VoronoiAreas::measure(&[0.9], &[0.1], 1.0).unwrap();
    assert!((one.areas[0] - 1.0).abs() < 1e-12);
}

#[test]
fn d2_is_refused_where_no_power_law_holds() {
    // 400 disks of radius 0.01 with 40 points each, over 2e4 background points: g is flat
    // below the disk size and falls to 1 past its diameter, no power law across 0.004 .. 0.064.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let (mut x, mut y) = uniform(20_000, 15);
    for _ in 0..400 {
        let (cx, cy) = (rng.random::<f64>(), rng.random::<f64>());
        let mut placed = 0;
        while placed < 40 {
            let (u, v) = (2.0 * rng.random::<f64>() - 1.0, 2.0 * rng.random::<f64>() - 1.0);
            if u * u + v * v < 1.0 {
                x.push((cx + 0.01 * u).rem_euclid(1.0));
                y.push((cy + 0.01 * v).rem_euclid(1.0));
                placed += 1;
            }
        }
    }
    let d = CorrelationDimension::measure(&x, &y, 1.0, Some((0.004, 0.064))).unwrap();
    assert!(d.fit.is_none(), "a fit was given: {:?}", d.fit);
    let why = d.refusal.unwrap();
    assert!(why.contains("not linear") && why.contains("p ="), "{why}");
    // Too few particles for any bin to hold 20 pairs at r below the spacing.
    let (x, y) = uniform(30, 12);
    let d = CorrelationDimension::measure(&x, &y, 1.0, None).unwrap();
    assert!(d.fit.is_none() && d.refusal.unwrap().contains("hold at least"));
}

#[test]
fn the_suite_gives_the_same_numbers_on_one_thread_and_on_two() {
    let (x, y) = planted(150_000, 20_000, 0.03, (0.1, 0.95), 13);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let g = PairCorrelation::measure(&x, &y, 1.0, &PairRequest::default_for(x.len(), 1.0)).unwrap();
            let s = Scales::measure(&x, &y, 1.0, &ScaleRequest::default()).unwrap();
            let v = VoronoiAreas::measure(&x, &y, 1.0).unwrap();
            (g, s, v)
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn bad_input_is_an_error_naming_the_field() {
    let (x, y) = uniform(100, 14);
    let e = PairCorrelation::measure(
        &x,
        &y,
        1.0,
        &PairRequest { r_max: 0.6, bins: 10, binning: Binning::Linear },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("pair_r_max") && e.contains("L/2"), "{e}");
    let e =
        PairCorrelation::measure(&x, &y, 1.0, &PairRequest { r_max: 0.1, bins: 0, binning: Binning::Linear })
            .unwrap_err()
            .to_string();
    assert!(e.contains("pair_bins"), "{e}");
    let e = PairCorrelation::measure(
        &x,
        &y,
        1.0,
        &PairRequest { r_max: 0.1, bins: 10, binning: Binning::Log { r_min: 0.2 } },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("pair_r_min"), "{e}");
    let mut bad = x.clone();
    bad[3] = f64::NAN;
    assert!(VoronoiAreas::measure(&bad, &y, 1.0).unwrap_err().to_string().contains("x[3]"));
    assert!(VoronoiAreas::measure(&[], &[], 1.0).is_err());
    assert!(PairCorrelation::measure(&x[..1], &y[..1], 1.0, &PairRequest::default_for(1, 1.0)).is_err());
}

#[test]
fn a_scene_records_the_clustering_columns_it_asks_for_and_no_others() {
    use sandstir::analysis::clustering::{positions_by_id, record_values};
    use sandstir::scene::{RecordMeasure, Scene};
    use sandstir::sim::Simulation;
    use std::ops::ControlFlow;
    let text = r#"
        [particles]
        count = 2000
        [flow]
        kind = "sine"
        alpha = 1.0
        period = 1.0
        [drag]
        tau = 0.1
        [run]
        t_end = 1.0
        seed = 5
        [analysis]
        record = ["voronoi_sd", "d2"]
    "#;
    let scene = Scene::from_toml(text).unwrap();
    let mut sim = Simulation::new(scene.clone()).unwrap();
    sim.run(&mut |_, _| ControlFlow::Continue(())).unwrap();
    let s = sim.series();
    let names: Vec<&str> = s.clustering.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["voronoi_sd", "d2"]);
    assert!(s.clustering.iter().all(|(_, c)| c.len() == s.len()));
    // The last record is the final state: the column holds what the suite gives for it.
    let last = record_values(sim.particles(), &[RecordMeasure::VoronoiSd, RecordMeasure::D2]);
    assert_eq!(s.clustering[0].1.last().copied(), Some(last[0].1));
    let d2_last = s.clustering[1].1.last().copied().unwrap();
    assert!(d2_last.to_bits() == last[1].1.to_bits());
    // Uniform initial positions: the first record's Voronoi sd is the random-point value
    // within 5 of its sampling errors at N = 2000 (about 0.012 each).
    let (x, y) = positions_by_id(sim.particles());
    let v = VoronoiAreas::measure(&x, &y, 1.0).unwrap();
    let err = v.normalised_sd_error(&x, &y);
    assert!((s.clustering[0].1[0] - POISSON_VORONOI_VARIANCE.sqrt()).abs() < 5.0 * err.max(0.01));
    // Without the key nothing is computed or stored.
    let mut plain = scene;
    plain.analysis.record.clear();
    let mut sim = Simulation::new(plain).unwrap();
    sim.run(&mut |_, _| ControlFlow::Continue(())).unwrap();
    assert!(sim.series().clustering.is_empty());
}

#[test]
fn series_joined_across_a_change_of_recorded_columns_keep_one_length() {
    use sandstir::sim::Series;
    let rec = |t: &[f64], cols: &[(&str, &[f64])]| Series {
        t: t.to_vec(),
        energy: t.to_vec(),
        temperature: t.to_vec(),
        dispersion: t.to_vec(),
        collisions: vec![0; t.len()],
        dissipated: t.to_vec(),
        clustering: cols.iter().map(|(n, c)| (n.to_string(), c.to_vec())).collect(),
        species: Vec::new(),
    };
    // A file without the columns, continued by a run that records one.
    let mut s = rec(&[0.0, 1.0], &[]);
    s.extend_from(&rec(&[2.0], &[("d2", &[1.5])]));
    assert_eq!(s.clustering.len(), 1);
    let d2 = &s.clustering[0].1;
    assert!(d2.len() == 3 && d2[0].is_nan() && d2[1].is_nan() && d2[2] == 1.5);
    // And the other way round.
    let mut s = rec(&[0.0], &[("voronoi_sd", &[0.5])]);
    s.extend_from(&rec(&[1.0, 2.0], &[]));
    let v = &s.clustering[0].1;
    assert!(v.len() == 3 && v[0] == 0.5 && v[1].is_nan() && v[2].is_nan());
}
