//! Lyapunov exponents, docs/model.md 2 (T2.1 and T2.2): the tracer exponent of the sine flow
//! against the fit lambda T = 1.96 ln(3.35 alpha), and the phase-space contraction of inertial
//! particles, sum of the four exponents = -2/tau.

use sandstir::analysis::lyapunov::{
    LyapunovConfig, inertial_spectrum, inertial_spectrum_with, tracer_exponent,
};
use sandstir::flight::Scheme;
use sandstir::flow::{Amplitude, Cellular, MaxeyRiley, Sine};
use std::time::Instant;

/// Numbers in short scientific notation, for the measured values the tests print.
fn sci(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.1e}")).collect::<Vec<_>>().join(", ")
}

/// The fit quoted by the paper, lambda T = 1.96 ln(3.35 alpha), in the displacement convention.
fn fit(alpha: f64) -> f64 {
    1.96 * (3.35 * alpha).ln()
}

/// 1000 particles x 2000 periods after 100 discarded ones, renormalised once per period, with
/// dt = T/2: each step is exactly one shear of the sine map (docs/model.md 1.3), and EXP1's tracer
/// Jacobian is exactly J1 or J2 of docs/model.md 2.
fn tracer_cfg(period: f64, seed: u64) -> LyapunovConfig {
    LyapunovConfig {
        particles: 1000,
        renormalisations: 2000,
        discard: 100,
        steps_per_renormalisation: 2,
        dt: 0.5 * period,
        scheme: Scheme::Exp1,
        seed,
    }
}

#[test]
fn t2_1_tracer_exponent_follows_the_fit() {
    // Tolerances (docs/model.md 2): the fit itself describes the displacement convention to about
    // 1.5 % for alpha >= 1 and 3.5 % at alpha = 0.5 (regular islands cover several percent of
    // the area there). The statistical error over 1000 particles is far smaller (printed; about
    // 0.1 % for alpha >= 1 and 0.7 % at alpha = 0.5, where the island fraction of 1000 seeds
    // fluctuates). Hence 2 % and 5 %.
    let period = 1.0;
    for (alpha, tol) in [(0.5, 0.05), (1.0, 0.02), (2.0, 0.02), (10.0, 0.02)] {
        let flow = Sine::new(alpha, period, 1.0, Amplitude::Displacement);
        let clock = Instant::now();
        let est = tracer_exponent(&flow, 1.0, &tracer_cfg(period, 1)).expect("valid configuration");
        let (lt, se) = (est.exponent * period, est.stderr * period);
        let rel = lt / fit(alpha) - 1.0;
        eprintln!(
            "alpha = {alpha}: lambda T = {lt:.4} +- {se:.4}, fit {:.4}, deviation {:+.2} %, {:.2} s",
            fit(alpha),
            100.0 * rel,
            clock.elapsed().as_secs_f64()
        );
        assert!(
            rel.abs() < tol,
            "alpha = {alpha}: lambda T = {lt} vs fit {} ({:+.2} %)",
            fit(alpha),
            100.0 * rel
        );
    }
}

#[test]
fn t2_1_paper_amplitude_at_alpha_is_displacement_at_pi_alpha() {
    // Paper convention U = 2 pi alpha L/T gives the shear A = pi alpha per half period, the
    // displacement convention at pi alpha (docs/model.md 2). The two runs use independent seeds, so
    // their difference has the standard error sqrt(se1^2 + se2^2); 3 of those is a 0.3 %
    // false-alarm rate for a Gaussian mean. (For alpha = 0.5 and 1 the two amplitudes are the
    // same double, so only sampling separates the estimates; over 12 seeds their spread, 0.0010
    // at alpha = 1 and 0.0052 at 0.5, matches the reported standard errors, 0.0009 and 0.0046.)
    let period = 1.0;
    for alpha in [0.5, 1.0] {
        let paper = Sine::new(alpha, period, 1.0, Amplitude::Paper);
        let displacement = Sine::new(std::f64::consts::PI * alpha, period, 1.0, Amplitude::Displacement);
        let a = tracer_exponent(&paper, 1.0, &tracer_cfg(period, 2)).expect("valid configuration");
        let b = tracer_exponent(&displacement, 1.0, &tracer_cfg(period, 3)).expect("valid configuration");
        let combined = a.stderr.hypot(b.stderr);
        let z = (a.exponent - b.exponent) / combined;
        eprintln!(
            "paper alpha = {alpha}: lambda T = {:.4} +- {:.4}; displacement pi alpha: {:.4} +- {:.4}; z = {z:+.2}",
            a.exponent * period,
            a.stderr * period,
            b.exponent * period,
            b.stderr * period
        );
        assert!(z.abs() < 3.0, "alpha = {alpha}: {} vs {} ({z:+.2} standard errors)", a.exponent, b.exponent);
    }
}

/// 16 particles, 1000 renormalisations of `steps` steps of `dt` after 10 discarded ones.
fn spectrum_cfg(dt: f64, steps: usize, scheme: Scheme) -> LyapunovConfig {
    LyapunovConfig {
        particles: 16,
        renormalisations: 1000,
        discard: 10,
        steps_per_renormalisation: steps,
        dt,
        scheme,
        seed: 4,
    }
}

#[test]
fn t2_2_sine_flow_contracts_phase_space_at_exactly_two_over_tau() {
    // For the sine shears both one-step Jacobians have determinant e^2 = exp(-2h/tau) in exact
    // arithmetic (docs/model.md 2), so the QR growth rates must add up to -2/tau up to rounding:
    // about 1e-16 relative per entry of each step's Jacobian and a few 1e-16 per QR of vectors
    // that contract by at most e^{-1} between renormalisations (dt = T/100, 10 steps,
    // tau >= 0.1), i.e. below 1e-14 per interval; random over 1000 intervals that is 3e-13 in
    // ln-growth, over a time of 100. Relative 1e-9 is therefore loose for rounding, yet far
    // below any error of a Jacobian entry (next test).
    let flow = Sine::new(1.0, 1.0, 1.0, Amplitude::Displacement);
    for tau in [0.1, 1.0] {
        for scheme in [Scheme::Exp1, Scheme::Etd2] {
            let est = inertial_spectrum(&flow, 1.0, tau, &spectrum_cfg(0.01, 10, scheme)).expect("valid");
            let rel = (est.sum * tau / -2.0 - 1.0).abs();
            eprintln!(
                "sine tau = {tau} {scheme:?}: exponents {:.4?} (se {}), sum {:.12} (-2/tau = {}), rel {rel:.1e}",
                est.exponents,
                sci(&est.stderr),
                est.sum,
                -2.0 / tau
            );
            assert!(rel < 1e-9, "tau = {tau}, {scheme:?}: sum {} vs {}", est.sum, -2.0 / tau);
        }
    }
    // The same with dt = 1/130, which does not divide T/2: steps are split at the switches
    // and the sub-steps' determinants still multiply to exp(-2 dt/tau).
    let est =
        inertial_spectrum(&flow, 1.0, 0.1, &spectrum_cfg(1.0 / 130.0, 13, Scheme::Etd2)).expect("valid");
    assert!((est.sum / -20.0 - 1.0).abs() < 1e-9, "off-grid dt: sum {}", est.sum);
}

#[test]
fn t2_2_maxey_riley_particles_contract_phase_space_at_two_over_tau_too() {
    // docs/model.md 1.7: the target w = u + tau beta Du/Dt + tau (1 - beta) g does not depend on
    // v, so the flow's phase-space contraction stays -2/tau; in the sine flow Du/Dt = 0 inside
    // each half period (the Jacobians are those of T2.2, determinant e^2 exactly) and each kick
    // at a switch is unit lower triangular (determinant 1). So bubbles with gravity keep the
    // sum at -2/tau to the rounding budget of the test above, with switches at step ends
    // (dt = 0.01) and inside steps (dt = 1/130).
    let sine = Sine::new(1.0, 1.0, 1.0, Amplitude::Displacement);
    for (dt, spr) in [(0.01, 10), (1.0 / 130.0, 13)] {
        let flow = MaxeyRiley::new(sine, 0.1, 3.0, [0.0, -1.0]);
        let est = inertial_spectrum(&flow, 1.0, 0.1, &spectrum_cfg(dt, spr, Scheme::Etd2)).expect("valid");
        let rel = (est.sum / -20.0 - 1.0).abs();
        eprintln!(
            "bubbles, dt = {dt:.4}: exponents {:.4?}, sum {:.12}, rel {rel:.1e}",
            est.exponents, est.sum
        );
        assert!(rel < 1e-9, "dt = {dt}: sum {} vs -20", est.sum);
    }
}

#[test]
fn t2_2_a_wrong_jacobian_fails_the_sum_check() {
    // Scaling dvx'/dvx (= e) by 1 + 1e-6 multiplies each step's determinant by about
    // 1 + 1e-6, i.e. shifts the sum by about 1e-6/dt = 1e-4, a relative 5e-6 of 20:
    // four thousand times the tolerance of the check above.
    let flow = Sine::new(1.0, 1.0, 1.0, Amplitude::Displacement);
    let cfg = spectrum_cfg(0.01, 10, Scheme::Etd2);
    let est = inertial_spectrum_with(&flow, 1.0, 0.1, &cfg, |step| {
        let mut j = step.jacobian();
        j[(2, 2)] *= 1.0 + 1e-6;
        j
    })
    .expect("valid");
    let rel = (est.sum / -20.0 - 1.0).abs();
    eprintln!("perturbed Jacobian: sum {:.9}, rel {rel:.1e}", est.sum);
    assert!(rel > 1e-9, "the perturbed Jacobian passed: sum {}", est.sum);
}

#[test]
fn t2_2_cellular_flow_contracts_phase_space_at_two_over_tau() {
    // U = 1, n = 2, b = 0.1, omega = 2, T = 2 pi/omega, h = T/200 (docs/model.md 9). Here grad u is
    // not nilpotent and EXP1's determinant is e^2 + (e h - f)^2 det(grad u) (docs/model.md 2), with
    // e h - f = -h^2/(2 tau) + O(h^3) and |det grad u| <= (U k)^2 = (2 pi)^2: a relative change
    // of at most (h^2/(2 tau))^2 (U k)^2 = 6e-6 per step at tau = pi/10 (h/tau = 0.05; docs/model.md 2
    // quotes 6e-6) against ln det = -2h/tau = -0.1 per step, so the sum can move by up to 6e-5
    // relative if det(grad u) kept one sign along the orbits; it alternates, since it is
    // (U k)^2 (sin^2 a sin^2 b - cos^2 a cos^2 b). At tau = 1 the bound is 2e-5. ETD2's
    // determinant differs from e^2 at the same order. Hence the 1e-4 of docs/model.md 9.
    let flow = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
    let period = std::f64::consts::TAU / flow.omega;
    let dt = period / 200.0;
    for tau in [std::f64::consts::PI / 10.0, 1.0] {
        for scheme in [Scheme::Exp1, Scheme::Etd2] {
            let cfg = LyapunovConfig { renormalisations: 500, ..spectrum_cfg(dt, 20, scheme) };
            let est = inertial_spectrum(&flow, 1.0, tau, &cfg).expect("valid");
            let rel = (est.sum * tau / -2.0 - 1.0).abs();
            eprintln!(
                "cellular tau = {tau:.4} {scheme:?}: exponents {:.4?} (se {}), sum {:.9}, rel {rel:.1e}",
                est.exponents,
                sci(&est.stderr),
                est.sum
            );
            assert!(rel < 1e-4, "tau = {tau}, {scheme:?}: sum {} vs {}", est.sum, -2.0 / tau);
        }
    }
}
