//! Special functions behind the reference distributions of box counting (docs/model.md 7): the log
//! gamma function, the regularized incomplete gamma functions P(a, x) and Q(a, x), the
//! chi-square survival function that turns the index of dispersion into a p-value, and the
//! Poisson and binomial pmfs that P(m) is compared with.
//!
//! All of them are written here rather than taken from a dependency, so that their accuracy is
//! stated and tested in one place:
//! - `ln_gamma` uses a Lanczos sum below 10 and Stirling's series above, a few 1e-15 relative
//!   to max(1, |ln Gamma|);
//! - the pmfs and the prefactor x^a e^-x / Gamma(a) of the incomplete gamma functions are
//!   written in Loader's saddle-point form, -D(k, mu) - ln(2 pi k)/2 - delta(k), with the
//!   deviance D and the Stirling remainder delta evaluated without cancellation. Large
//!   arguments (a binomial with n = 1e5, a chi-square with 2e4 degrees of freedom) keep about
//!   1e-14 relative accuracy instead of losing digits to lgamma(n) ~ 1e6;
//! - Q(a, x) comes from its power series (for x < a + 1, through P = 1 - Q) or from its
//!   continued fraction, both summed in log space, so that it stays accurate down to the
//!   smallest normal double (~2.2e-308) and is 0, never NaN, below.
//!
//! Invalid arguments (a <= 0, x < 0, p outside [0, 1], NaN) give NaN: these are mathematical
//! functions, and the callers in this crate never pass such values.

use std::f64::consts::PI;

/// ln(2 pi) / 2.
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;
/// Below this argument the Stirling remainder is taken from the Lanczos `ln_gamma`; at and
/// above it the asymptotic series below is accurate to better than 1e-16.
const STIRLING_MIN: f64 = 10.0;
/// Upper bound on series and continued-fraction iterations. Both converge in O(sqrt(a))
/// steps near x = a (a few thousand at a = 1e5); this only guards against a caller passing
/// an absurd argument, in which case the partial result is returned.
const MAX_ITER: usize = 1_000_000;

/// Lanczos coefficients for g = 7, nine terms (Godfrey's set): Gamma(x + 1) =
/// sqrt(2 pi) (x + g + 1/2)^(x + 1/2) e^-(x + g + 1/2) A(x), A(x) = c0 + sum_i c_i / (x + i).
const LANCZOS_G: f64 = 7.0;
const LANCZOS: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// Stirling remainder delta(x) = ln Gamma(x + 1) - (x + 1/2) ln x + x - ln(2 pi)/2 for
/// x >= 10, from the asymptotic series 1/(12x) - 1/(360x^3) + ... (the first omitted term is
/// below 3e-17 at x = 10).
fn stirling_series(x: f64) -> f64 {
    let z = 1.0 / (x * x);
    (1.0 / 12.0
        - z * (1.0 / 360.0
            - z * (1.0 / 1260.0
                - z * (1.0 / 1680.0 - z * (1.0 / 1188.0 - z * (691.0 / 360_360.0 - z * (1.0 / 156.0)))))))
        / x
}

/// Stirling remainder delta(x) (see [`stirling_series`]) for any x > 0.
fn stirling_remainder(x: f64) -> f64 {
    if x >= STIRLING_MIN {
        stirling_series(x)
    } else {
        // Small arguments: every term is O(10) here, so the direct difference loses nothing.
        ln_gamma(x + 1.0) - (x + 0.5) * x.ln() + x - HALF_LN_2PI
    }
}

/// Natural logarithm of |Gamma(x)|.
///
/// For x > 0 the error is a few 1e-15 relative to max(1, |ln Gamma(x)|): relative where
/// |ln Gamma| > 1, absolute around the zeros at x = 1 and x = 2 (where no relative bound holds
/// for a sum-based method). Negative non-integers use the reflection formula;
/// the poles x = 0, -1, -2, ... give +inf; NaN gives NaN.
pub fn ln_gamma(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.5 {
        if x == x.floor() {
            return f64::INFINITY; // pole
        }
        // Gamma(x) Gamma(1 - x) = pi / sin(pi x).
        return (PI / (PI * x).sin().abs()).ln() - ln_gamma(1.0 - x);
    }
    if x == f64::INFINITY {
        return f64::INFINITY;
    }
    if x >= STIRLING_MIN {
        return (x - 0.5) * x.ln() - x + HALF_LN_2PI + stirling_series(x);
    }
    let z = x - 1.0;
    let mut sum = LANCZOS[0];
    for (i, c) in LANCZOS.iter().enumerate().skip(1) {
        sum += c / (z + i as f64);
    }
    let t = z + LANCZOS_G + 0.5;
    HALF_LN_2PI + (z + 0.5) * t.ln() - t + sum.ln()
}

/// ln(1 + u) - u for u >= -1, without the cancellation of the direct difference at small u.
fn log1pmx(u: f64) -> f64 {
    if u.abs() > 0.5 {
        return u.ln_1p() - u;
    }
    // ln(1 + u) = 2 atanh(s) with s = u / (2 + u), and 2s - u = -u s, so
    // ln(1 + u) - u = -u s + 2 (s^3/3 + s^5/5 + ...); |s| <= 1/3 here, terms fall by 9x.
    let s = u / (2.0 + u);
    let s2 = s * s;
    let mut term = s * s2;
    let mut sum = 0.0f64;
    let mut k = 3.0;
    while term.abs() > 1e-18 * sum.abs().max(1e-300) {
        sum += term / k;
        term *= s2;
        k += 2.0;
    }
    -u * s + 2.0 * sum
}

/// Deviance D(k, mu) = k ln(k/mu) + mu - k >= 0 for k > 0, mu > 0: the exponent of the
/// saddle-point form of the Poisson pmf. Near k = mu it is k (u - ln(1 + u)) with
/// u = (mu - k)/k, evaluated through `log1pmx`; far from it the direct form has no
/// cancellation. ln(k/mu) rounds once where ln k - ln mu would lose the digits of ln k; the
/// difference of logs is only the fallback for ratios outside the double range.
fn deviance(k: f64, mu: f64) -> f64 {
    let u = (mu - k) / k;
    if u.abs() <= 0.5 {
        return -k * log1pmx(u);
    }
    let ratio = k / mu;
    let ln_ratio =
        if ratio.is_finite() && ratio >= f64::MIN_POSITIVE { ratio.ln() } else { k.ln() - mu.ln() };
    k * ln_ratio + mu - k
}

/// ln(x^a e^-x / Gamma(a + 1)) for real a >= 0, x >= 0: the log of the Poisson pmf extended
/// to real a. For a >= 1 it is evaluated as -D(a, x) - ln(2 pi a)/2 - delta(a) (Loader 2000),
/// which keeps full relative accuracy when a and x are both large.
fn ln_poisson_term(a: f64, x: f64) -> f64 {
    if a == 0.0 {
        return -x;
    }
    if x == 0.0 {
        return f64::NEG_INFINITY;
    }
    if a < 1.0 {
        return a * x.ln() - x - ln_gamma(a + 1.0);
    }
    -deviance(a, x) - 0.5 * (2.0 * PI * a).ln() - stirling_remainder(a)
}

/// Keeps a probability computed from its logarithm in the normal range: 0 below the smallest
/// normal double (subnormal results would carry only a few significant bits).
fn exp_prob(ln_p: f64) -> f64 {
    let p = ln_p.exp();
    if p < f64::MIN_POSITIVE { 0.0 } else { p.min(1.0) }
}

/// The two regularized incomplete gamma functions, as (P, ln Q).
fn incomplete_gamma(a: f64, x: f64) -> (f64, f64) {
    if x == 0.0 {
        return (0.0, 0.0);
    }
    if x == f64::INFINITY {
        return (1.0, f64::NEG_INFINITY);
    }
    // x^a e^-x / Gamma(a) = a x^a e^-x / Gamma(a + 1).
    let ln_prefactor = a.ln() + ln_poisson_term(a, x);
    if x < a + 1.0 {
        // P(a, x) = x^a e^-x / Gamma(a) * sum_n x^n / (a (a + 1) ... (a + n)).
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut denom = a;
        for _ in 0..MAX_ITER {
            denom += 1.0;
            term *= x / denom;
            sum += term;
            if term < sum * f64::EPSILON {
                break;
            }
        }
        let p = exp_prob(ln_prefactor + sum.ln());
        (p, (-p).ln_1p())
    } else {
        // Q(a, x) = x^a e^-x / Gamma(a) * 1/(x + 1 - a - 1 (1 - a)/(x + 3 - a - 2 (2 - a)/...)),
        // evaluated by the modified Lentz method.
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..MAX_ITER {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < f64::EPSILON {
                break;
            }
        }
        let ln_q = ln_prefactor + h.ln();
        ((-ln_q.exp_m1()).max(0.0), ln_q)
    }
}

fn incomplete_gamma_args_ok(a: f64, x: f64) -> bool {
    a > 0.0 && a.is_finite() && x >= 0.0
}

/// Regularized lower incomplete gamma function P(a, x) = gamma(a, x) / Gamma(a), for a > 0
/// and x >= 0 (NaN otherwise).
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if !incomplete_gamma_args_ok(a, x) {
        return f64::NAN;
    }
    incomplete_gamma(a, x).0
}

/// Regularized upper incomplete gamma function Q(a, x) = Gamma(a, x) / Gamma(a) = 1 - P(a, x),
/// for a > 0 and x >= 0 (NaN otherwise).
///
/// Accurate to about 1e-13 relative (the logarithm carries an absolute error of a few ulp of
/// x, the conditioning of e^-x itself) down to the smallest normal double; smaller values are
/// returned as 0. Use [`ln_gamma_q`] when the tail itself is wanted below that.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if !incomplete_gamma_args_ok(a, x) {
        return f64::NAN;
    }
    exp_prob(incomplete_gamma(a, x).1)
}

/// ln Q(a, x), finite wherever Q underflows: -inf only for x = inf. NaN for a <= 0 or x < 0.
pub fn ln_gamma_q(a: f64, x: f64) -> f64 {
    if !incomplete_gamma_args_ok(a, x) {
        return f64::NAN;
    }
    incomplete_gamma(a, x).1
}

/// Survival function of the chi-square distribution with `dof` degrees of freedom,
/// Pr(X > x) = Q(dof/2, x/2). NaN for dof <= 0; 1 for x <= 0.
pub fn chi2_sf(x: f64, dof: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    gamma_q(0.5 * dof, 0.5 * x.max(0.0))
}

/// ln of [`chi2_sf`], finite far into the tail where the survival function itself is 0.
pub fn ln_chi2_sf(x: f64, dof: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    ln_gamma_q(0.5 * dof, 0.5 * x.max(0.0))
}

/// ln of the Poisson pmf, ln(mean^k e^-mean / k!), for mean >= 0 (NaN otherwise).
/// -inf where the pmf is exactly 0 (k > 0 with mean = 0).
pub fn ln_poisson_pmf(k: u64, mean: f64) -> f64 {
    if mean.is_nan() || mean < 0.0 {
        return f64::NAN;
    }
    ln_poisson_term(k as f64, mean)
}

/// Poisson pmf mean^k e^-mean / k! for mean >= 0 (NaN otherwise). Relative error about 1e-14
/// where the pmf is not tiny; in far tails the error of its logarithm is a few ulp of
/// |ln pmf|, which is how sensitive the pmf is to the rounding of `mean` itself.
pub fn poisson_pmf(k: u64, mean: f64) -> f64 {
    ln_poisson_pmf(k, mean).exp()
}

/// ln of the binomial pmf C(n, k) p^k (1 - p)^(n - k), for p in [0, 1] (NaN otherwise);
/// -inf where the pmf is exactly 0 (k > n, or p in {0, 1} away from k = 0 or k = n).
pub fn ln_binomial_pmf(k: u64, n: u64, p: f64) -> f64 {
    if !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if k > n {
        return f64::NEG_INFINITY;
    }
    let q = 1.0 - p;
    let (kf, nf) = (k as f64, n as f64);
    if k == 0 {
        return if p == 1.0 && n > 0 { f64::NEG_INFINITY } else { nf * (-p).ln_1p() };
    }
    if k == n {
        return if p == 0.0 { f64::NEG_INFINITY } else { nf * p.ln() };
    }
    if p == 0.0 || p == 1.0 {
        return f64::NEG_INFINITY;
    }
    // Loader's form: ln b = delta(n) - delta(k) - delta(n - k) - D(k, np) - D(n - k, nq)
    //                      + ln(n / (2 pi k (n - k))) / 2,
    // with the deviance D(x, mu) = x ln(x/mu) + mu - x.
    let nk = nf - kf;
    stirling_remainder(nf)
        - stirling_remainder(kf)
        - stirling_remainder(nk)
        - deviance(kf, nf * p)
        - deviance(nk, nf * q)
        + 0.5 * (nf / (2.0 * PI * kf * nk)).ln()
}

/// Binomial pmf C(n, k) p^k (1 - p)^(n - k) for p in [0, 1] (NaN otherwise), computed in log
/// space: relative error about 1e-14 in the bulk even for n = 1e5 and beyond; in far tails the
/// error of the logarithm is a few ulp of |ln pmf| (the conditioning on the rounding of p).
pub fn binomial_pmf(k: u64, n: u64, p: f64) -> f64 {
    ln_binomial_pmf(k, n, p).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        if a == b { 0.0 } else { (a - b).abs() / b.abs() }
    }

    #[test]
    fn ln_gamma_at_integers() {
        // ln Gamma(n) = ln (n - 1)!, the factorial summed as logs (each term exact to 1/2 ulp).
        let mut ln_fact = 0.0f64;
        for n in 1..=300u32 {
            let got = ln_gamma(n as f64);
            if n <= 2 {
                assert!(got.abs() < 1e-15, "ln_gamma({n}) = {got}");
            } else {
                assert!(rel(got, ln_fact) < 1e-14, "ln_gamma({n}) = {got}, want {ln_fact}");
            }
            ln_fact += (n as f64).ln();
        }
        // Exact small factorials.
        assert!(rel(ln_gamma(11.0), 3_628_800f64.ln()) < 1e-15);
        assert!(rel(ln_gamma(5.0), 24f64.ln()) < 1e-15);
    }

    #[test]
    fn ln_gamma_at_half_integers() {
        // Gamma(n + 1/2) = (2n)! sqrt(pi) / (4^n n!).
        assert!(rel(ln_gamma(0.5), 0.5 * PI.ln()) < 1e-15);
        assert!(rel(ln_gamma(0.5).exp(), PI.sqrt()) < 1e-15);
        let ln_fact = |m: u32| (1..=m).map(|i| (i as f64).ln()).sum::<f64>();
        for n in 1..=150u32 {
            let want = ln_fact(2 * n) - n as f64 * 4f64.ln() - ln_fact(n) + 0.5 * PI.ln();
            let got = ln_gamma(n as f64 + 0.5);
            let tol = if n == 1 { 2e-15 } else { 1e-14 }; // ln Gamma(1.5) = -0.12: use absolute
            assert!((got - want).abs() < tol * want.abs().max(1.0), "n = {n}: {got} vs {want}");
        }
        // Reflection: Gamma(-1/2) = -2 sqrt(pi).
        assert!(rel(ln_gamma(-0.5), (2.0 * PI.sqrt()).ln()) < 1e-15);
        assert_eq!(ln_gamma(0.0), f64::INFINITY);
        assert_eq!(ln_gamma(-3.0), f64::INFINITY);
        assert!(ln_gamma(f64::NAN).is_nan());
    }

    #[test]
    fn ln_gamma_recurrence_across_the_method_switch() {
        // ln Gamma(x + 1) - ln Gamma(x) = ln x ties the Lanczos and Stirling branches together.
        for i in 0..400 {
            let x = 0.05 + i as f64 * 0.0625;
            let lhs = ln_gamma(x + 1.0) - ln_gamma(x);
            let scale = ln_gamma(x + 1.0).abs().max(1.0);
            assert!((lhs - x.ln()).abs() < 4e-15 * scale, "x = {x}");
        }
    }

    #[test]
    fn q_of_one_is_exponential() {
        for i in 0..=1000 {
            let x = i as f64 * 0.7;
            let want = (-x).exp();
            let got = gamma_q(1.0, x);
            // ln Q carries an absolute error of a few ulp of x.
            let tol = 1e-15 + 4.0 * f64::EPSILON * x;
            assert!(rel(got, want) < tol, "Q(1, {x}) = {got:e}, want {want:e}");
            assert!(rel(gamma_p(1.0, x), -(-x).exp_m1()) < 1e-14 || x == 0.0);
        }
        // Below the normal range the result is 0, never NaN.
        assert_eq!(gamma_q(1.0, 720.0), 0.0);
        assert_eq!(gamma_q(1.0, 1e6), 0.0);
        assert_eq!(gamma_q(1.0, f64::INFINITY), 0.0);
        assert!((ln_gamma_q(1.0, 1e6) + 1e6).abs() < 1e-9);
    }

    #[test]
    fn q_at_integer_a_is_poisson_tail() {
        // Q(a, x) = e^-x sum_{k < a} x^k / k!, summed by the recurrence term_k = term_{k-1} x / k
        // (all terms positive: the reference is good to ~a ulp).
        for &a in &[1u32, 2, 3, 5, 10, 20, 50, 100, 400] {
            for &x in &[1e-3f64, 0.1, 0.5, 1.0, 2.0, 4.5, 5.0, 9.0, 11.0, 30.0, 99.0, 150.0, 400.0, 650.0] {
                let mut term = (-x).exp();
                let mut sum = 0.0;
                for k in 0..a {
                    if k > 0 {
                        term *= x / k as f64;
                    }
                    sum += term;
                }
                let got = gamma_q(a as f64, x);
                let tol = 1e-14 * a as f64 + 4.0 * f64::EPSILON * x + 1e-14;
                assert!(rel(got, sum) < tol, "Q({a}, {x}) = {got:e}, want {sum:e}");
                assert!((gamma_p(a as f64, x) + got - 1.0).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn q_is_continuous_at_the_branch_switch() {
        for &a in &[0.5, 3.0, 49.5, 1e3, 1e4 + 0.5] {
            let x0 = a + 1.0;
            // Series just below a + 1, continued fraction at it: 4 ulp apart in x, so the true
            // values differ by about pdf * 4 ulp, far below the tolerance.
            let below = gamma_q(a, x0 * (1.0 - 4.0 * f64::EPSILON));
            let above = gamma_q(a, x0);
            assert!(rel(below, above) < 1e-13, "a = {a}: {below} vs {above}");
        }
    }

    #[test]
    fn q_against_high_precision_reference() {
        // (a, x, Q, ln Q) from mpmath at 50 digits, evaluated at the same doubles. They cover the chi-square tails of the
        // 10 x 10 grid (a = 49.5), 2e4 degrees of freedom, tiny a, and Q down to 1e-300.
        const REF: [(f64, f64, f64, f64); 13] = [
            (49.5, 679.0, 3.580665635900676e-220, -505.2931717437448),
            (49.5, 60.0, 0.07424385580596679, -2.6004002548112948),
            (49.5, 45.0, 0.7298344102846511, -0.3149376057972068),
            (0.5, 1e-08, 0.9998871620836666, -0.00011284428301004562),
            (0.5, 345.0, 4.4698413781831186e-152, -348.49558121296417),
            (10000.5, 10000.0, 0.5006649113730551, -0.6918182412449854),
            (10000.5, 10500.0, 4.3855965554880005e-07, -14.639769989806327),
            (10000.5, 9000.0, 1.0, -1.9659628493047155e-25),
            (2.5, 700.0, 1.3765875143943704e-300, -690.4559202771591),
            (200.0, 900.0, 3.481098517199665e-176, -404.0076284571157),
            (100000.0, 102000.0, 1.6506061359362835e-10, -22.524708354373438),
            (0.01, 0.5, 0.0056267561939671844, -5.180222167358926),
            (30.0, 29.0, 0.5491708852818761, -0.5993456194544534),
        ];
        for (a, x, q, ln_q) in REF {
            let got = gamma_q(a, x);
            assert!(rel(got, q) < 2e-13, "Q({a}, {x}) = {got:e}, want {q:e}: {:e}", rel(got, q));
            let got_ln = ln_gamma_q(a, x);
            // ln Q: absolute error of a few ulp of x (relative where ln Q is tiny).
            let tol = 4.0 * f64::EPSILON * x + 1e-13 * ln_q.abs();
            assert!((got_ln - ln_q).abs() < tol, "ln Q({a}, {x}) = {got_ln}, want {ln_q}");
        }
    }

    #[test]
    fn ln_gamma_and_binomial_against_high_precision_reference() {
        // ln Gamma from mpmath.
        const LN_GAMMA: [(f64, f64); 9] = [
            (0.1, 2.252712651734206),
            (1.0000001, -5.772155829918507e-08),
            (2.5, 0.2846828704729192),
            (7.3, 7.147892523022248),
            (9.999, 12.799575780077413),
            (10.0, 12.801827480081469),
            (33.3, 82.60372358165495),
            (100000.0, 1051287.7089736569),
            (10000000000.0, 220258509288.81058),
        ];
        for (x, want) in LN_GAMMA {
            let got = ln_gamma(x);
            // The error is relative to max(1, |ln Gamma|): absolute near the zeros at 1 and 2.
            assert!((got - want).abs() < 4e-15 * want.abs().max(1.0), "ln_gamma({x}) = {got}, want {want}");
        }
        // ln Binomial(k; 1e5, 0.3) from mpmath (p the double nearest 0.3): bulk, shoulder and
        // both extreme tails.
        const LN_BINOM: [(u64, f64); 5] = [
            (0, -35667.49439387324),
            (30000, -5.895080526478088),
            (29500, -11.861723111506347),
            (100, -34964.72052539617),
            (99999, -120384.92020926824),
        ];
        for (k, want) in LN_BINOM {
            let got = ln_binomial_pmf(k, 100_000, 0.3);
            // A few ulp of |ln b|, plus 1e-13 for the rounding of q = 1 - p, to which ln b is
            // sensitive as (n - k)/q ~ 1e5 (2.6e-14 at k = 29500).
            assert!(
                (got - want).abs() < 4.0 * f64::EPSILON * want.abs().max(1.0) + 1e-13,
                "ln b({k}) = {got}, want {want}"
            );
        }
        assert!(rel(binomial_pmf(30_000, 100_000, 0.3), 0.002752954648397428) < 1e-14);
    }

    #[test]
    fn chi2_critical_values() {
        // 95 % point of chi-square with 1 dof; Q(1/2, x) = erfc(sqrt(x)).
        assert!((chi2_sf(3.841_458_820_694_124, 1.0) - 0.05).abs() < 1e-12);
        // Two dof: sf = e^{-x/2}.
        assert!(rel(chi2_sf(13.815_510_557_964_274, 2.0), 1e-3) < 1e-13);
        // 99 dof at the mean is a little under 1/2; the median is about dof (1 - 2/(9 dof))^3.
        let s = chi2_sf(99.0, 99.0);
        assert!(s > 0.45 && s < 0.5, "{s}");
        assert_eq!(chi2_sf(-1.0, 3.0), 1.0);
        assert!(chi2_sf(1.0, 0.0).is_nan());
        // Far tail: finite in log, 0 (not NaN) in linear space.
        let ln_p = ln_chi2_sf(5000.0, 99.0);
        assert!(ln_p.is_finite() && ln_p < -2000.0);
        assert_eq!(chi2_sf(5000.0, 99.0), 0.0);
    }

    #[test]
    fn pmfs_sum_to_one() {
        for &mean in &[0.0, 0.3, 5.0, 50.0, 1234.5] {
            let upper = (mean + 40.0 * (mean + 1.0f64).sqrt() + 40.0) as u64;
            let total: f64 = (0..=upper).map(|k| poisson_pmf(k, mean)).sum();
            let first: f64 = (0..=upper).map(|k| k as f64 * poisson_pmf(k, mean)).sum();
            assert!((total - 1.0).abs() < 1e-12, "Poisson({mean}): {total}");
            assert!((first - mean).abs() < 1e-12 * mean.max(1.0), "Poisson({mean}) mean {first}");
        }
        for &(n, p) in &[(0u64, 0.3), (1, 0.5), (500, 0.01), (500, 0.5), (100_000, 0.3), (100_000, 1e-5)] {
            let pmf: Vec<f64> = (0..=n).map(|k| binomial_pmf(k, n, p)).collect();
            let total: f64 = pmf.iter().sum();
            let mean: f64 = pmf.iter().enumerate().map(|(k, w)| k as f64 * w).sum();
            let var: f64 = pmf.iter().enumerate().map(|(k, w)| (k as f64 - mean).powi(2) * w).sum();
            let nf = n as f64;
            assert!((total - 1.0).abs() < 1e-12, "Binomial({n}, {p}): {total}");
            assert!((mean - nf * p).abs() < 1e-12 * nf.max(1.0), "Binomial({n}, {p}) mean");
            assert!((var - nf * p * (1.0 - p)).abs() < 1e-10 * nf.max(1.0), "Binomial var");
        }
    }

    #[test]
    fn binomial_exact_values_and_symmetry() {
        assert!(rel(binomial_pmf(2, 4, 0.5), 6.0 / 16.0) < 1e-14);
        assert!(rel(binomial_pmf(3, 10, 0.2), 120.0 * 0.008 * 0.8f64.powi(7)) < 1e-14);
        assert!(rel(binomial_pmf(0, 500, 0.01), 0.99f64.powi(500)) < 1e-13);
        assert_eq!(binomial_pmf(4, 3, 0.5), 0.0);
        assert_eq!(binomial_pmf(1, 3, 0.0), 0.0);
        assert_eq!(binomial_pmf(3, 3, 1.0), 1.0);
        assert_eq!(binomial_pmf(0, 0, 0.7), 1.0);
        assert!(binomial_pmf(1, 3, 1.5).is_nan());
        for k in [0u64, 1, 7, 30_000, 50_000, 99_999] {
            let a = binomial_pmf(k, 100_000, 0.3);
            let b = binomial_pmf(100_000 - k, 100_000, 0.7);
            assert!(a == b || rel(a, b) < 1e-12, "k = {k}: {a:e} vs {b:e}");
        }
        // Consecutive-term ratio b(k+1)/b(k) = (n - k) p / ((k + 1) q) at n = 1e5, in log space
        // (at k = 100 both terms underflow). Each log is good to a few eps |ln b|, the conditioning
        // of ln b on the rounding of p.
        let (n, p) = (100_000u64, 0.3);
        for k in [100u64, 29_000, 30_000, 31_000, 60_000] {
            let (lo, hi) = (ln_binomial_pmf(k, n, p), ln_binomial_pmf(k + 1, n, p));
            let want = ((n - k) as f64 * p / ((k + 1) as f64 * (1.0 - p))).ln();
            let tol = 2e-15 * lo.abs().max(1.0) + 1e-13;
            assert!((hi - lo - want).abs() < tol, "k = {k}: {} vs {want}", hi - lo);
        }
    }

    #[test]
    fn poisson_exact_values() {
        assert!(rel(poisson_pmf(0, 5.0), (-5.0f64).exp()) < 1e-15);
        assert!(rel(poisson_pmf(3, 2.0), 8.0 / 6.0 * (-2.0f64).exp()) < 1e-14);
        assert!(rel(poisson_pmf(12, 5.0), 5f64.powi(12) / 479_001_600.0 * (-5.0f64).exp()) < 1e-14);
        assert_eq!(poisson_pmf(0, 0.0), 1.0);
        assert_eq!(poisson_pmf(2, 0.0), 0.0);
        assert!(poisson_pmf(2, -1.0).is_nan());
        // Far tail stays finite in log space: ln P(500; 5) = 500 ln 5 - 5 - ln 500!.
        let want = 500.0 * 5f64.ln() - 5.0 - ln_gamma(501.0);
        assert!(rel(ln_poisson_pmf(500, 5.0), want) < 1e-13);
        // Extreme mean: ln P(10; 1e-20) = 10 ln(1e-20) - 1e-20 - ln 10!.
        let want = 10.0 * 1e-20f64.ln() - 1e-20 - 3_628_800f64.ln();
        assert!(rel(ln_poisson_pmf(10, 1e-20), want) < 1e-14);
        assert!(rel(ln_poisson_pmf(10, 1e300), 10.0 * 1e300f64.ln() - 1e300 - 3_628_800f64.ln()) < 1e-14);
    }

    #[test]
    fn binomial_near_poisson_for_the_default_grid() {
        // docs/model.md 7: N = 500 particles in M = 100 boxes, Binomial(500, 1/100) vs Poisson(5).
        let worst = (0..=500u64)
            .map(|m| (binomial_pmf(m, 500, 0.01) - poisson_pmf(m, 5.0)).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-3, "largest per-bin difference {worst}");
        assert!(worst > 5e-4, "the two pmfs should differ visibly at the mode: {worst}");
    }

    #[test]
    fn log1pmx_matches_direct_form_where_that_is_accurate() {
        for i in -99..=100 {
            let u = i as f64 * 0.01;
            let direct = u.ln_1p() - u;
            // The direct form loses |u| / (u^2/2) ulps; compare with that allowance.
            let tol = 4.0 * f64::EPSILON * (u.abs() / direct.abs().max(1e-300) + 1.0);
            assert!(rel(log1pmx(u), direct) < tol, "u = {u}");
        }
        assert!(rel(log1pmx(1e-10), -5e-21) < 1e-9);
    }
}
