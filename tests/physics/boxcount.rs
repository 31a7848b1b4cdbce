//! docs/model.md 7, tests T7.x: box counting of uniform configurations reproduces the exact null
//! law of the index of dispersion and the binomial occupation histogram, a planted cluster is
//! detected with the analytically expected D, and each check fails on a deliberately wrong
//! input.
//!
//! The null ensemble is 2e4 configurations of N = 500 uniform particles in the unit box,
//! counted in 10 x 10 boxes (the Decision 8 grid for N = 500). It is drawn once and shared.

use std::sync::OnceLock;

use sandstir::analysis::boxcount::{BoxGrid, Dispersion, Histogram};
use sandstir::analysis::special;
use sandstir::rng::{Purpose, stream};

const N: usize = 500;
const M: usize = 100;
const CONFIGS: usize = 20_000;
const SEED: u64 = 2024;
/// Stream `step` labels, one per kind of configuration, so the ensembles never share numbers.
const STEP_NULL: u64 = 1;
const STEP_PLANTED: u64 = 2;
const STEP_STRATIFIED: u64 = 3;

/// Exact null sd of D, sqrt(2 (1 - 1/N) / (M - 1)) = 0.14199 (docs/model.md 7).
fn sd_exact() -> f64 {
    (2.0 * (1.0 - 1.0 / N as f64) / (M as f64 - 1.0)).sqrt()
}

/// One configuration of `n` positions drawn by `place` from the stream of configuration
/// `index`, counted on the 10 x 10 grid.
fn counts_of(step: u64, index: u64, place: impl Fn(usize, f64, f64) -> (f64, f64)) -> Vec<u32> {
    let mut s = stream(SEED, Purpose::Analysis, step, index);
    let (mut x, mut y) = (Vec::with_capacity(N), Vec::with_capacity(N));
    for i in 0..N {
        let (u, v) = (s.uniform(), s.uniform());
        let (px, py) = place(i, u, v);
        x.push(px);
        y.push(py);
    }
    grid().counts(&x, &y, 1.0).expect("positions lie in the unit box")
}

fn grid() -> BoxGrid {
    BoxGrid::for_particles(N, 5.0).expect("N = 500 with 5 per box is a valid grid")
}

/// The shared null ensemble: D of every configuration and the summed histogram.
struct NullEnsemble {
    d: Vec<f64>,
    p: Vec<f64>,
    kl: Vec<f64>,
    /// Over all configurations, the number of boxes holding m particles.
    boxes_with: Vec<u64>,
}

fn null_ensemble() -> &'static NullEnsemble {
    static ENSEMBLE: OnceLock<NullEnsemble> = OnceLock::new();
    ENSEMBLE.get_or_init(|| {
        let mut e = NullEnsemble { d: vec![], p: vec![], kl: vec![], boxes_with: vec![] };
        for c in 0..CONFIGS as u64 {
            let counts = counts_of(STEP_NULL, c, |_, u, v| (u, v));
            let disp = Dispersion::from_counts(&counts).expect("500 particles in 100 boxes");
            let hist = Histogram::from_counts(&counts).expect("100 boxes");
            e.d.push(disp.d);
            e.p.push(disp.p_value);
            e.kl.push(hist.kl_poisson);
            if e.boxes_with.len() < hist.boxes_with.len() {
                e.boxes_with.resize(hist.boxes_with.len(), 0);
            }
            for (total, b) in e.boxes_with.iter_mut().zip(&hist.boxes_with) {
                *total += b;
            }
        }
        e
    })
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// The T7.1 criterion on an ensemble of D values: mean 1 +- 0.003, sd within 2 % of the exact
/// null sd.
fn null_d_check(d: &[f64]) -> Result<(), String> {
    let (mean, sd) = mean_sd(d);
    // Standard error of the mean: sd / sqrt(n) = 0.1420 / sqrt(2e4) = 0.0010, so 0.003 is 3 se.
    if (mean - 1.0).abs() > 0.003 {
        return Err(format!("mean D = {mean:.5}, want 1 +- 0.003"));
    }
    // Standard error of a sample sd: sd sqrt((kurtosis - 1) / (4n)). D is close to
    // chi2_99 / 99 (kurtosis 3 + 12/99 = 3.12; 3.17 measured, the Poisson-like counts add a
    // little), so se = 0.1420 * sqrt(2.17 / 8e4) = 0.00074, 0.52 % of sd: the 2 % band is
    // 3.8 se wide on each side.
    let exact = sd_exact();
    if (sd / exact - 1.0).abs() > 0.02 {
        return Err(format!("sd D = {sd:.5}, want {exact:.5} within 2 %"));
    }
    Ok(())
}

#[test]
fn t7_1_null_mean_and_sd_of_d() {
    let e = null_ensemble();
    let one = Dispersion::from_counts(&counts_of(STEP_NULL, 0, |_, u, v| (u, v))).unwrap();
    assert_eq!((one.boxes, one.mean_per_box, one.mean_null), (M, 5.0, 1.0));
    assert!((one.sd_null - 0.1420).abs() < 5e-5, "sd_null = {}", one.sd_null);
    assert!((sd_exact() - one.sd_null).abs() < 1e-15);

    let (mean, sd) = mean_sd(&e.d);
    eprintln!("null D: mean {mean:.5}, sd {sd:.5} (exact {:.5})", sd_exact());
    null_d_check(&e.d).unwrap();

    // The chi-square p-value is calibrated: the fraction of null configurations with
    // p < 0.05 is 0.05 within 3 binomial se (sqrt(0.05 * 0.95 / 2e4) = 0.0015) plus 0.002
    // for the chi-square approximation to the discrete law of X^2 at mbar = 5. (Its 95 %
    // point is 1.2447 in units of D against 1.244 measured in docs/model.md 7; over 60 seeds this
    // fraction averaged 0.0490, a bias of -0.001.)
    let frac = e.p.iter().filter(|&&p| p < 0.05).count() as f64 / CONFIGS as f64;
    eprintln!("null Pr[p < 0.05] = {frac:.4}");
    let tol = 3.0 * (0.05f64 * 0.95 / CONFIGS as f64).sqrt() + 0.002;
    assert!((frac - 0.05).abs() < tol, "Pr[p < 0.05] = {frac:.4}, want 0.05 +- {tol:.4}");
}

#[test]
fn t7_1_null_check_bites() {
    let e = null_ensemble();
    // Normalising by M instead of M - 1 (docs/model.md 7: "divide by M: E = 1 - 1/M") shifts the
    // mean to 0.99, 10 se away: the mean check must catch it.
    let by_m: Vec<f64> = e.d.iter().map(|d| d * (M as f64 - 1.0) / M as f64).collect();
    let err = null_d_check(&by_m).unwrap_err();
    assert!(err.contains("mean"), "{err}");
    // Too regular: one particle uniform in each of 5 slots of every box gives equal counts,
    // D = 0 in every configuration.
    let stratified: Vec<f64> = (0..2000u64)
        .map(|c| {
            let counts = counts_of(STEP_STRATIFIED, c, |i, u, v| {
                let (b, slot) = (i / 5, i % 5);
                let (bx, by) = ((b % 10) as f64, (b / 10) as f64);
                ((bx + (slot as f64 + u) / 5.0) / 10.0, (by + v) / 10.0)
            });
            Dispersion::from_counts(&counts).unwrap().d
        })
        .collect();
    assert!(stratified.iter().all(|&d| d == 0.0));
    assert!(null_d_check(&stratified).is_err());
    // A perfect 25 x 20 lattice: columns fall 2 or 3 per box width and rows 2 per box height,
    // so every box holds 4 or 6 particles, D = 100 * 1 / (99 * 5) = 0.202, far below 1.
    let (mut x, mut y) = (vec![], vec![]);
    for i in 0..25 {
        for j in 0..20 {
            x.push((i as f64 + 0.5) / 25.0);
            y.push((j as f64 + 0.5) / 20.0);
        }
    }
    let lattice = grid().dispersion(&x, &y, 1.0).unwrap();
    assert!((lattice.d - 100.0 / 495.0).abs() < 1e-12, "lattice D = {}", lattice.d);
}

/// The T7.2 criterion: the pooled histogram of `total_boxes` boxes equals `reference` within 3
/// se in every bin whose expected count is at least 100, and in the pooled tail beyond.
/// Returns the largest |z| found.
///
/// With about 18 bins tested, a correct histogram still fails "3 se in every bin" for about
/// 1 - 0.9973^18 = 5 % of seeds (1 in 60 seeds did in a scan): the seed here is fixed, and a
/// change of seed or RNG that trips this check should be judged by its z value.
fn histogram_check(boxes_with: &[u64], reference: &dyn Fn(u64) -> f64) -> Result<f64, String> {
    let total = (CONFIGS * M) as f64;
    // Each box count is Binomial(N, 1/M); over 2e6 boxes the number holding m particles is,
    // to within the small correlation of boxes of the same configuration (counts sum to N),
    // Binomial(2e6, pi_m): se of the fraction = sqrt(pi_m (1 - pi_m) / 2e6). That normal
    // approximation is only good when the expected count 2e6 pi_m is large: bins below 100
    // expected boxes (m >= 17 here, pi_17 = 1.6e-5) are pooled into a single tail bin.
    let mut worst = 0.0f64;
    let mut m = 0u64;
    let mut tested = 0;
    loop {
        let pi = reference(m);
        let is_tail = pi * total < 100.0;
        let (pi, observed) = if is_tail {
            let tail: f64 = 1.0 - (0..m).map(reference).sum::<f64>();
            let obs: u64 = boxes_with.iter().skip(m as usize).sum();
            (tail, obs)
        } else {
            (pi, boxes_with.get(m as usize).copied().unwrap_or(0))
        };
        let se = (pi * (1.0 - pi) / total).sqrt();
        let z = (observed as f64 / total - pi) / se;
        worst = worst.max(z.abs());
        if z.abs() > 3.0 {
            let what = if is_tail { format!("m >= {m}") } else { format!("m = {m}") };
            return Err(format!("P({what}) is {z:.2} se from the reference"));
        }
        tested += 1;
        if is_tail {
            break;
        }
        m += 1;
    }
    assert!(tested >= 15, "only {tested} bins were tested");
    Ok(worst)
}

#[test]
fn t7_2_histogram_is_binomial() {
    let e = null_ensemble();
    assert_eq!(e.boxes_with.iter().sum::<u64>(), (CONFIGS * M) as u64);
    let exact = |m| special::binomial_pmf(m, N as u64, 1.0 / M as f64);
    let worst = histogram_check(&e.boxes_with, &exact).unwrap();
    eprintln!("histogram vs Binomial(500, 0.01): largest |z| = {worst:.2}");

    // The same check against a grid off by one box, Binomial(500, 1/99) (mbar = 5.05), fails:
    // the shift 0.05 dP/dmbar is 6 se at m = 0 and 9 se at m = 10.
    let wrong = |m| special::binomial_pmf(m, N as u64, 1.0 / 99.0);
    assert!(histogram_check(&e.boxes_with, &wrong).is_err());
}

#[test]
fn t7_2_kl_null_bias() {
    // docs/model.md 7 quotes the null mean of KL(P_emp || Poisson) as 0.063 for N = 500 in 10 x 10
    // boxes: the plug-in bias that makes KL a poor test statistic at small M. The ensemble
    // mean has se = sd / sqrt(2e4) ~ 0.0002 (0.00017 here, 0.00022 across 60 seeds); the
    // quoted value is rounded to +- 0.0005 and comes from an independent Monte Carlo, so
    // allow 0.001 (about 5 se) beyond the rounding.
    let kl = &null_ensemble().kl;
    let (mean, sd) = mean_sd(kl);
    eprintln!("null KL: mean {mean:.5}, se {:.5}", sd / (kl.len() as f64).sqrt());
    assert!((mean - 0.063).abs() < 0.0005 + 0.001, "mean KL = {mean:.4}");
}

/// Configuration `index` of the planted cluster: particles 0..250 uniform in the unit box,
/// 250..500 uniform in the patch [0.3, 0.6)^2, which is exactly the 3 x 3 boxes 3..6 of the
/// 10 x 10 grid.
fn planted(index: u64) -> Dispersion {
    let counts = counts_of(STEP_PLANTED, index, |i, u, v| {
        if i < N / 2 { (u, v) } else { ((3.0 + 3.0 * u) / 10.0, (3.0 + 3.0 * v) / 10.0) }
    });
    Dispersion::from_counts(&counts).unwrap()
}

#[test]
fn t7_3_planted_cluster() {
    // Expectation. Box k holds m_k = U_k + P_k: U ~ Multinomial(250, 1/100) from the uniform
    // half, P ~ Multinomial(250, 1/9 on the 9 patch boxes). With a_k = E m_k - mbar (25.278 on
    // the patch, -2.5 elsewhere) and u, v the centred U, P:
    //   S = sum_k (m_k - 5)^2 = sum a_k^2 + 2 sum a_k u_k + sum (u_k + v_k)^2
    // (sum_patch a_k v_k = 25.278 sum v_k = 0 since P always sums to 250), so
    //   E S = sum a_k^2 + sum Var u_k + sum Var v_k
    //       = 6319.44 + 100 * 2.475 + 9 * 250 (1/9)(8/9) = 6319.44 + 247.5 + 222.22 = 6789.17,
    //   E D = E S / (99 * 5) = 13.7155.
    // docs/model.md 7 says D ~ 13.5, which is one snapshot within 0.4 sd of this (or the divide-by-M
    // convention, 6789.17 / 500 = 13.58); a patch not aligned with the boxes gives less (9.4
    // for a patch offset by half a box).
    let (uni, patch) = ((N / 2) as f64, (N / 2) as f64);
    let p = 1.0 / M as f64;
    let q = 1.0 / 9.0;
    let sum_a2 = 9.0 * (uni * p + patch * q - 5.0).powi(2) + 91.0 * (uni * p - 5.0).powi(2);
    let mean_s = sum_a2 + M as f64 * uni * p * (1.0 - p) + 9.0 * patch * q * (1.0 - q);
    let expected = mean_s / (99.0 * 5.0);
    assert!((expected - 13.7155).abs() < 1e-4);
    // Variance, exactly: the third-moment cross terms between the linear part and the
    // quadratic part vanish because sum_k a_k = 0 and all boxes share the same u moments, and
    // u, v are independent, so
    //   Var S = 4 Var(sum a u) + Var(sum u^2) + Var(sum_patch v^2) + 4 Var(sum_patch u v)
    //   with 4 Var(sum a u)      = 4 * 250 p sum a_k^2              (sum p a_k = 0)  = 63194
    //        Var(sum u^2)        = (250 p)^2 * 2 (M - 1)(1 - 1/250)  (Pearson X^2)   =  1233
    //        Var(sum_patch v^2)  = (250 q)^2 * 2 * 8 (1 - 1/250)                      = 12296
    //        Var(sum_patch u v)  = sum_jk Cov(u_j, u_k) Cov(v_j, v_k)                 =   556
    // giving sd S = 281.0, sd D = 0.5676 per snapshot.
    let cov_u = (uni * p * (1.0 - p), -uni * p * p);
    let cov_v = (patch * q * (1.0 - q), -patch * q * q);
    let var_s = 4.0 * uni * p * sum_a2
        + (uni * p).powi(2) * 2.0 * (M as f64 - 1.0) * (1.0 - 1.0 / uni)
        + (patch * q).powi(2) * 2.0 * 8.0 * (1.0 - 1.0 / patch)
        + 4.0 * (9.0 * cov_u.0 * cov_v.0 + 72.0 * cov_u.1 * cov_v.1);
    let sd = var_s.sqrt() / (99.0 * 5.0);
    assert!((sd - 0.5676).abs() < 1e-3, "sd = {sd}");

    const K: usize = 4000;
    let runs: Vec<Dispersion> = (0..K as u64).map(planted).collect();
    let d: Vec<f64> = runs.iter().map(|r| r.d).collect();
    let (mean, sample_sd) = mean_sd(&d);
    let lowest = d.iter().copied().fold(f64::INFINITY, f64::min);
    eprintln!(
        "planted D: mean {mean:.4} (expect {expected:.4}), sd {sample_sd:.4} (expect {sd:.4}), min {lowest:.3}"
    );
    // Mean of K = 4000 snapshots: se = 0.5676 / sqrt(4000) = 0.0090; allow 3 se.
    let tol = 3.0 * sd / (K as f64).sqrt();
    assert!((mean - expected).abs() < tol, "planted mean D = {mean:.4}, want {expected:.4} +- {tol:.4}");
    // The sd itself: D is nearly normal here (the linear term dominates), so se(sd) =
    // sd sqrt(2 / (4K)) = 1.1 %; allow 4 %.
    assert!((sample_sd / sd - 1.0).abs() < 0.04, "planted sd D = {sample_sd:.4}, want {sd:.4}");
    // Every snapshot is detected far beyond p = 1e-100: the smallest D seen lies about
    // 4 sd below the mean, D ~ 11.4, X^2 = 1130, p ~ 1e-170.
    for (i, r) in runs.iter().enumerate() {
        assert!(r.p_value < 1e-100 && r.p_value > 0.0, "snapshot {i}: D = {}, p = {:e}", r.d, r.p_value);
        assert!((r.ln_p_value - r.p_value.ln()).abs() < 1e-9 * r.ln_p_value.abs());
    }
    // And the null ensemble, for contrast, almost never goes below p = 1e-4.
    let tiny = null_ensemble().p.iter().filter(|&&p| p < 1e-4).count();
    assert!(tiny < 10, "{tiny} null configurations with p < 1e-4 (expect ~2)");
}
