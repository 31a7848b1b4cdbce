//! docs/model.md 3: collision frequencies of the hard-disk NTC, the fixed-rate scheme and the
//! Maxwell model (T3.3-T3.5; T3.1 and T3.2 are unit and property tests in `collide`).

#[path = "common/mod.rs"]
mod common;

use common::*;
use sandstir::collide::fixed_rate::{FixedRate, FixedRateParams};
use sandstir::collide::ntc::Kernel;
use sandstir::collide::{Normal, Restitution};
use sandstir::rng::{Purpose, stream};
use std::f64::consts::PI;

/// T3.3: elastic hard disks at equilibrium collide at nu = 2 n' sigma sqrt(pi T).
/// N = 20000, nu dt = 0.01, 5 collision times: about 5e4 collisions, Poisson sd 0.45 %; the
/// tolerance of 2 % (docs/model.md) is over 4 sd.
#[test]
fn hard_disk_equilibrium_frequency() {
    for cells in [1usize, 16] {
        let n = 20_000;
        let mut p = maxwellian(n, 1.0, 11);
        let t = p.temperature();
        let sigma = diameter_for(1.0, 1.0, n);
        let mut model = ntc(Kernel::HardDisk { diameter: sigma }, 1.0, Normal::UniformImpact, cells);
        let dt: f64 = 0.01;
        let steps = 500;
        let mut collisions = 0u64;
        for k in 0..steps {
            collisions += model.step(&mut p, dt, k as f64 * dt, k, 5).collisions;
        }
        // Elastic: T is conserved exactly (checked below), so nu is constant.
        assert!((p.temperature() / t - 1.0).abs() < 1e-12);
        let measured = 2.0 * collisions as f64 / (n as f64 * steps as f64 * dt);
        let nu = 2.0 * (n as f64 - 1.0) * sigma * (PI * t).sqrt();
        let ratio = measured / nu;
        assert!((ratio - 1.0).abs() < 0.02, "cells {cells}: nu measured / theory = {ratio}");
    }
}

/// Runs the fixed-rate scheme on fresh uniform positions each step (a homogeneous system)
/// and returns collisions per particle per unit time.
fn fixed_rate_rate(n: usize, radius: f64, temperature: f64, steps: u64, seed: u64) -> f64 {
    let tau_c = 1.0;
    let dt = 0.05; // p = dt/(2 tau_c) = 0.025
    let mut p = maxwellian(n, temperature, seed);
    let params = FixedRateParams {
        tau_c,
        radius,
        restitution: Restitution { r: 1.0, tc: None },
        normal: Normal::UniformImpact,
    };
    let mut model = FixedRate::new(params, 1.0, n);
    let mut collisions = 0u64;
    for k in 0..steps {
        let mut r = stream(seed, Purpose::Analysis, k + 100, 0);
        for i in 0..n {
            p.x[i] = r.uniform();
            p.y[i] = r.uniform();
        }
        collisions += model.step(&mut p, dt, k as f64 * dt, k, seed).collisions;
    }
    // Each collision involves two particles.
    2.0 * collisions as f64 / (n as f64 * steps as f64 * dt)
}

/// T3.4: participation rate 1/tau_c, independent of T, when every particle has many
/// neighbours. N = 2000 for t = 50 gives about 5e4 collisions (sd 0.45 %): 2 % is over 4 sd.
#[test]
fn fixed_rate_collision_rate_is_one_over_tau_c_at_any_temperature() {
    for temperature in [1.0, 4.0] {
        let rate = fixed_rate_rate(2000, 0.3, temperature, 1000, 3);
        assert!((rate - 1.0).abs() < 0.02, "T = {temperature}: rate {rate}");
    }
    // The tolerance bites: a radius with few neighbours gives a visibly lower rate.
    let low = fixed_rate_rate(2000, 0.01, 1.0, 200, 3);
    assert!(low < 0.9, "R = 0.01 should lose half the collisions, got {low}");
}

/// T3.4: with a finite R the rate is multiplied by the probability that the initiator has a
/// neighbour, 1 - (1 - pi R^2)^(N-1) (Poisson limit 1 - exp(-n pi R^2)).
/// Error budget at R = 0.01 (the worst case): t = 200 gives about 9e4 collisions, sd 0.33 %.
/// The pair-exclusion rule (an initiator ignores a neighbour that already chose it in this
/// step) loses the initiations whose only neighbour chose them first: a fraction of about
/// p/2 * P(no other neighbour) = 0.0125 * e^{-0.63} = 0.7 % (0.8 % measured by switching the
/// rule off). 0.7 % + 3 sd = 1.7 % is inside the 2 % of docs/model.md.
#[test]
fn fixed_rate_neighbour_probability_law() {
    let n = 2000;
    for radius in [0.01, 0.02, 0.04] {
        let rate = fixed_rate_rate(n, radius, 1.0, 4000, 17);
        let expected = 1.0 - (1.0 - PI * radius * radius).powi(n as i32 - 1);
        assert!((rate / expected - 1.0).abs() < 0.02, "R = {radius}: {rate} vs {expected}");
    }
}

/// T3.5: inelastic Maxwell molecules with an isotropic normal cool as
/// d<|v|^2>/dt = -(1 - r^2) nu/4 <|v|^2> (r = 0.9: T/T0 = exp(-0.0475 t)). nu = 1, dt = 0.01.
/// Tolerance 1 % (docs/model.md). Sample size: ln(T/T0) is a sum over collisions of losses
/// (1-r^2)/4 (g.n)^2 whose coefficient of variation is about sqrt(2), so its sd is
/// |ln(T/T0)| sqrt(2)/sqrt(collisions). Both runs lose ln(T/T0) = 1.9; at N = 2e4 the r = 0.6
/// run has 1.2e5 collisions and an sd of 0.8 %, too close to 1 %. N = 1e5 gives 0.35 %
/// (r = 0.6) and 0.27 % (r = 0.9): the 1 % tolerance is then 3 sd or more. The kurtosis follows
/// K(t) = K* + (K0 - K*) exp(-lambda_K nu t); its tolerance is 0.05 because the model's
/// power-law tails make the estimator noisy at N = 2e4 (docs/model.md 3.7).
#[test]
fn maxwell_model_cooling_and_kurtosis() {
    for (r, t_end, window) in [(0.9, 40.0, (20.0, 40.0)), (0.6, 12.0, (6.0, 12.0))] {
        let n = 100_000;
        let mut p = maxwellian(n, 1.0, 23);
        let t0 = p.temperature();
        let k = 1.0 / (n as f64 - 1.0); // nu = K n' = 1 in the unit box
        let mut model = ntc(Kernel::Maxwell { k }, r, Normal::Isotropic, 1);
        let dt: f64 = 0.01;
        let steps = (t_end / dt).round() as u64;
        let k_star = 2.0 * (3.0 * r * r - 6.0 * r + 7.0) / (1.0 + 6.0 * r - 3.0 * r * r);
        let lam_k =
            (33.0 / 64.0 + r / 8.0 - 11.0 * r * r / 32.0 - 3.0 * r.powi(4) / 64.0) - (1.0 - r * r) / 2.0;
        let (mut sum_k, mut sum_exact, mut count) = (0.0, 0.0, 0.0);
        for s in 0..steps {
            model.step(&mut p, dt, s as f64 * dt, s, 9);
            let t = (s + 1) as f64 * dt;
            if t > window.0 && (s + 1) % 10 == 0 {
                sum_k += kurtosis(&p);
                sum_exact += k_star + (2.0 - k_star) * (-lam_k * t).exp();
                count += 1.0;
            }
        }
        let ratio = p.temperature() / t0 / (-(1.0 - r * r) / 4.0 * t_end).exp();
        assert!((ratio - 1.0).abs() < 0.01, "r = {r}: T/T_theory = {ratio}");
        let (km, ke) = (sum_k / count, sum_exact / count);
        assert!((km - ke).abs() < 0.05, "r = {r}: kurtosis {km} vs exact {ke}");
    }
}
