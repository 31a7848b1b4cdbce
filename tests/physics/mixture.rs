//! Mixtures of species, docs/model.md 3.8: unequal masses in both DSMC models, the species'
//! own flights, the temperature relaxation of an elastic binary gas and the temperature ratio
//! of an inelastic one against the rates derived there.

mod common;
use sandstir::scene::Scene;
use sandstir::sim::Simulation;
use std::ops::ControlFlow;

/// A gas without a flow or drag (tau = inf, still fluid): only collisions change velocities.
fn gas(collisions: &str, species: &str, t_end: f64) -> Scene {
    Scene::from_toml(&format!(
        "[particles]\ninit = \"maxwell\"\n[flow]\nkind = \"still\"\n[drag]\ntau = inf\n\
         [collisions]\n{collisions}\n[run]\nt_end = {t_end}\n{species}"
    ))
    .expect("a valid mixture scene")
}

fn species_table(name: &str, count: usize, extra: &str) -> String {
    format!("[[species]]\nname = \"{name}\"\ncount = {count}\n{extra}\n")
}

fn run(sim: &mut Simulation) {
    sim.run(&mut |_, _| ControlFlow::Continue(())).expect("the run completes");
}

fn column<'a>(sim: &'a Simulation, name: &str) -> &'a [f64] {
    &sim.series().species.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("column {name}")).1
}

/// Masses of the slots of a simulation (species by species).
fn slot_masses(sim: &Simulation) -> Vec<f64> {
    let mut m = vec![0.0; sim.particles().len()];
    for (_, r, mass) in sim.species_slots() {
        m[r].fill(mass);
    }
    m
}

fn momentum_and_energy(sim: &Simulation) -> ([f64; 2], f64, f64) {
    let p = sim.particles();
    let m = slot_masses(sim);
    let (mut px, mut py, mut e, mut scale) = (0.0, 0.0, 0.0, 0.0f64);
    for i in 0..p.len() {
        px += m[i] * p.vx[i];
        py += m[i] * p.vy[i];
        let k = 0.5 * m[i] * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i]);
        e += k;
        scale = scale.max(m[i] * p.vx[i].abs().max(p.vy[i].abs()));
    }
    ([px, py], e, scale)
}

#[test]
fn collisions_conserve_momentum_and_account_for_energy_with_unequal_masses() {
    // docs/model.md T3.7: three species of masses 1, 3 and 0.5, pair restitutions between 0.6
    // and 1, in each collision model at its automatic dt and cells. Every collision conserves
    // sum m v exactly in real arithmetic and removes (1 - r^2)/2 mu (g.n)^2 of kinetic energy,
    // which the model adds to `dissipated`. Rounding: each collision changes two momenta by
    // terms of at most the largest |m v|, each rounded once (2 ulp), so after C collisions the
    // momentum is off by at most 4 C eps max|m v| (a worst case: the errors do not all add up
    // with one sign) and the energy balance by 8 C eps max(E) per particle summed, bounded
    // likewise by 8 C eps times the total energy.
    let eps = f64::EPSILON;
    let species = species_table("a", 3000, "mass = 1.0\nrestitution = [0.9, 0.8, 1.0]")
        + &species_table("b", 2000, "mass = 3.0\nrestitution = [0.8, 0.6, 0.7]\ntemperature = 3.0")
        + &species_table("c", 1000, "mass = 0.5\nrestitution = [1.0, 0.7, 0.95]");
    let models = [
        "model = \"paper\"\ntau_c = 0.05",
        "model = \"hard-disk\"\ntau_c = 0.05",
        "model = \"maxwell\"\ntau_c = 0.05",
    ];
    for model in models {
        let mut sim = Simulation::new(gas(model, &species, 0.5)).expect("builds");
        let (p0, e0, s0) = momentum_and_energy(&sim);
        run(&mut sim);
        let (p1, e1, s1) = momentum_and_energy(&sim);
        let c = sim.totals().collisions as f64;
        assert!(c > 10_000.0, "{model}: the gas collides ({c} collisions)");
        let bound = 4.0 * c * eps * s0.max(s1);
        for d in 0..2 {
            assert!(
                (p1[d] - p0[d]).abs() <= bound,
                "{model}: momentum {} -> {} (bound {bound:e})",
                p0[d],
                p1[d]
            );
        }
        let lost = sim.totals().dissipated;
        assert!(lost > 0.0, "{model}: the inelastic pairs dissipate");
        let bound = 8.0 * c * eps * e0;
        assert!(
            (e0 - e1 - lost).abs() <= bound,
            "{model}: E {e0} -> {e1}, dissipated {lost} (bound {bound:e})"
        );
    }
}

#[test]
fn species_keep_their_slots_and_fly_with_their_own_tau() {
    // Without collisions a mixture is its species side by side: each species' slots, flown
    // from the same state as a scene of that species alone, give the same bits. With
    // collisions, the periodic reorder sorts by cell within each species: after many reorders
    // every slot still holds a particle of its own species (ids are numbered species by
    // species).
    let flow = "[flow]\nkind = \"cellular\"\n";
    let text = |collisions: &str| {
        format!(
            "[particles]\ninit = \"fluid\"\n{flow}[collisions]\n{collisions}\n[run]\nt_end = 2.0\n{}{}",
            species_table("fast", 1500, "tau = 0.02"),
            species_table("slow", 2500, "tau = 0.5\nbeta = 0.4")
        )
    };
    let mixture = Scene::from_toml(&text("model = \"none\"")).expect("scene");
    let mut mix = Simulation::new(mixture.clone()).expect("builds");
    let start = mix.particles().clone();
    run(&mut mix);
    let mut first = 0;
    for k in 0..2 {
        let view = mixture.species_scene(k);
        let n = view.particles.count;
        let part = sandstir::particles::Particles {
            length: 1.0,
            x: start.x[first..first + n].to_vec(),
            y: start.y[first..first + n].to_vec(),
            vx: start.vx[first..first + n].to_vec(),
            vy: start.vy[first..first + n].to_vec(),
            id: (0..n as u32).collect(),
            last_collision: Vec::new(),
        };
        part.validate().expect("a valid state");
        // The same dt (the mixture's is the smallest of its species' limits) and the same
        // scheme (what "auto" chose for the mixture; with a given dt it would choose ETD2).
        let mut view = view;
        view.run.dt = sandstir::scene::Auto::Value(mix.plan().dt);
        view.drag.scheme = mix.plan().scheme.into();
        let mut alone = Simulation::with_state(view, part, 0).expect("builds");
        run(&mut alone);
        let p = mix.particles();
        let q = alone.particles();
        for (a, b) in [(&p.x, &q.x), (&p.y, &q.y), (&p.vx, &q.vx), (&p.vy, &q.vy)] {
            assert!(
                a[first..first + n].iter().zip(b.iter()).all(|(u, v)| u.to_bits() == v.to_bits()),
                "species {k} differs from its scene alone"
            );
        }
        first += n;
    }

    let mut sim = Simulation::new(
        Scene::from_toml(&text("model = \"paper\"\ntau_c = 0.05\nrestitution = 0.8")).unwrap(),
    )
    .expect("builds");
    run(&mut sim);
    assert!(sim.totals().collisions > 0);
    let ids = &sim.particles().id;
    assert!(ids[..1500].iter().all(|&i| i < 1500) && ids[1500..].iter().all(|&i| i >= 1500));
}

/// 4 c mu_1 mu_2 N/((N - 1) tau_c): the rate at which T_1 - T_2 relaxes in an elastic binary gas
/// of Maxwell molecules (docs/model.md 3.8), c = <cos^2 theta> of the normal law.
fn relaxation_rate(c: f64, m: [f64; 2], n: usize, tau_c: f64) -> f64 {
    let (mu1, mu2) = (m[0] / (m[0] + m[1]), m[1] / (m[0] + m[1]));
    4.0 * c * mu1 * mu2 * n as f64 / ((n - 1) as f64 * tau_c)
}

#[test]
fn elastic_mixture_relaxes_to_equal_temperatures_at_the_derived_rate() {
    // docs/model.md T3.9. Maxwell molecules, masses 1 and 4, 50000 of each, T = 2 and 0.5 at
    // t = 0, the automatic dt and cells. T_1 - T_2 decays as exp(-lambda t) with lambda from
    // relaxation_rate; the measured rate is ln(D(0)/D(t1))/t1 at t1 = 1/lambda. Its error: each
    // species' temperature is a mean of N_s kinetic energies, exponential in 2D with sd T, so
    // D(t1) carries an sd of at most sqrt(T_1^2 + T_2^2 / N_s) (that of a fresh sample; the
    // collision noise of the run is part of it) and the rate an sd of sd(D)/(D(t1) t1).
    // Allowed: 4 of those. The two normal laws (c = 1/2 and 2/3) differ by a third, far
    // outside it, so the test tells them apart.
    let (m, ns, tau_c) = ([1.0, 4.0], 50_000, 0.1);
    for (normal, c) in [("isotropic", 0.5), ("hard-disk", 2.0 / 3.0)] {
        let lambda = relaxation_rate(c, m, 2 * ns, tau_c);
        let t1 = 1.0 / lambda;
        let species = species_table("light", ns, "mass = 1.0\ntemperature = 2.0")
            + &species_table("heavy", ns, "mass = 4.0\ntemperature = 0.5");
        let model = format!("model = \"maxwell\"\ntau_c = {tau_c}\nnormal = \"{normal}\"");
        let mut sim = Simulation::new(gas(&model, &species, t1)).expect("builds");
        run(&mut sim);
        let (a, b) = (column(&sim, "temperature.light"), column(&sim, "temperature.heavy"));
        let (d0, d1) = (a[0] - b[0], a[a.len() - 1] - b[b.len() - 1]);
        let t_last = *sim.series().t.last().expect("records");
        assert!((t_last - t1).abs() < 1e-9 * t1, "the last record is at t1");
        let measured = (d0 / d1).ln() / t1;
        let (ta, tb) = (a[a.len() - 1], b[b.len() - 1]);
        let sd = ((ta * ta + tb * tb) / ns as f64).sqrt() / (d1 * t1);
        eprintln!("{normal}: lambda measured {measured:.4}, derived {lambda:.4}, sd {sd:.4}");
        assert!((measured - lambda).abs() < 4.0 * sd, "{normal}: {measured} against {lambda} (sd {sd})");
    }
}

/// The matrix A of dT_a/dt = sum_b A_ab T_b for Maxwell molecules with restitution r between
/// every pair (docs/model.md 3.8): a particle of species a meets species b at the rate
/// nu_ab = (N_b - [a = b])/((N - 1) tau_c) and gains c (1 + r) mu_b [-2 T_a + (1 + r)(mu_b T_a +
/// mu_a T_b)] per meeting, mu_b = m_b/(m_a + m_b).
fn cooling_matrix(m: [f64; 2], n: [usize; 2], r: f64, c: f64, tau_c: f64) -> [[f64; 2]; 2] {
    let total = (n[0] + n[1]) as f64;
    let mut a = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            let nu = (n[j] as f64 - if i == j { 1.0 } else { 0.0 }) / ((total - 1.0) * tau_c);
            let (mu_j, mu_i) = (m[j] / (m[i] + m[j]), m[i] / (m[i] + m[j]));
            a[i][i] += nu * c * (1.0 + r) * mu_j * (-2.0 + (1.0 + r) * mu_j);
            a[i][j] += nu * c * (1.0 + r) * (1.0 + r) * mu_j * mu_i;
        }
    }
    a
}

#[test]
fn inelastic_mixture_cools_with_the_derived_temperature_ratio() {
    // docs/model.md T3.10. Maxwell molecules, masses 1 and 4, r = 0.8, isotropic normals, equal
    // temperatures at t = 0. The temperatures follow dT/dt = A T (cooling_matrix), so the ratio
    // T_1/T_2 tends to that of A's eigenvector of the largest eigenvalue, 0.813 here: the light
    // species runs colder, equipartition is broken. Run for 8 times the inverse gap between the
    // eigenvalues (the transient is then below e^-8 of the initial 0.19 offset). Error: each
    // temperature has a relative sd of 1/sqrt(N_s), the ratio sqrt(2/N_s); allowed 4 of those.
    // One collision cell: the theory is that of a well-mixed gas, and an inelastic gas cooled
    // by a factor 10 is unstable to clustering in space (docs/model.md 3.8), which the
    // mean-field cell excludes.
    let (m, ns, tau_c, r, c) = ([1.0, 4.0], 50_000usize, 0.1, 0.8, 0.5);
    let a = cooling_matrix(m, [ns, ns], r, c, tau_c);
    // Eigenvalues of the 2 x 2 matrix and the eigenvector (a01, l - a00) of the largest.
    let (tr, det) = (a[0][0] + a[1][1], a[0][0] * a[1][1] - a[0][1] * a[1][0]);
    let disc = (tr * tr / 4.0 - det).sqrt();
    let (hi, lo) = (tr / 2.0 + disc, tr / 2.0 - disc);
    let ratio = a[0][1] / (hi - a[0][0]);
    let t_end = 8.0 / (hi - lo);
    let species = species_table("light", ns, "mass = 1.0") + &species_table("heavy", ns, "mass = 4.0");
    let model =
        format!("model = \"maxwell\"\ntau_c = {tau_c}\nrestitution = {r}\nnormal = \"isotropic\"\ncells = 1");
    let mut sim = Simulation::new(gas(&model, &species, t_end)).expect("builds");
    run(&mut sim);
    let (ta, tb) = (column(&sim, "temperature.light"), column(&sim, "temperature.heavy"));
    let measured = ta[ta.len() - 1] / tb[tb.len() - 1];
    let sd = ratio * (2.0 / ns as f64).sqrt();
    eprintln!("T_light/T_heavy measured {measured:.4}, derived {ratio:.4}, sd {sd:.4}");
    assert!((ratio - 1.0).abs() > 8.0 * sd, "the derived ratio differs from 1 beyond the error");
    assert!((measured - ratio).abs() < 4.0 * sd, "{measured} against {ratio} (sd {sd})");
    // The mixture's temperature decays at the largest eigenvalue: T(t) ~ exp(hi t), checked on
    // the energy-weighted total over the last half of the run to 4 sd of the two ends.
    let total = |k: usize| (ta[k] + tb[k]) / 2.0;
    let (k0, k1) = (ta.len() / 2, ta.len() - 1);
    let (t0, t1) = (sim.series().t[k0], sim.series().t[k1]);
    let rate = (total(k1) / total(k0)).ln() / (t1 - t0);
    let sd_rate = 2.0 * (1.0 / (2.0 * ns as f64)).sqrt() / (t1 - t0);
    assert!((rate - hi).abs() < 4.0 * sd_rate, "cooling rate {rate} against {hi} (sd {sd_rate})");
}

#[test]
fn the_paper_model_and_hard_disks_drive_a_mixture_to_equipartition() {
    // The fixed-rate scheme and hard disks have rates that depend on |g|, and no closed form
    // for the relaxation; but an elastic mixture must end with equal temperatures. After 30
    // collision times (many relaxation times) T_1/T_2 = 1 within 4 sd, sd = sqrt(2/N_s).
    let ns = 20_000;
    let species = species_table("light", ns, "mass = 1.0\ntemperature = 2.0")
        + &species_table("heavy", ns, "mass = 3.0\ntemperature = 0.5\ndiameter = 0.004");
    for model in ["model = \"paper\"\ntau_c = 0.05", "model = \"hard-disk\"\ndiameter = 0.002"] {
        let species =
            if model.contains("paper") { species.replace("diameter = 0.004\n", "") } else { species.clone() };
        let mut sim = Simulation::new(gas(model, &species, 1.5)).expect("builds");
        run(&mut sim);
        let (a, b) = (column(&sim, "temperature.light"), column(&sim, "temperature.heavy"));
        let ratio = a[a.len() - 1] / b[b.len() - 1];
        let sd = (2.0 / ns as f64).sqrt();
        assert!((a[0] / b[0] - 4.0).abs() < 0.2, "starts far from equipartition");
        assert!((ratio - 1.0).abs() < 4.0 * sd, "{model}: T ratio {ratio} (sd {sd})");
    }
}

#[test]
fn mixtures_refuse_bad_species_by_name() {
    let base = "[collisions]\nmodel = \"paper\"\ntau_c = 0.1\n";
    let cases: [(&str, &str); 8] = [
        ("[[species]]\nname = \"a\"\ncount = 10\n", "single [[species]]"),
        ("[[species]]\nname = \"a\"\ncount = 10\n[[species]]\nname = \"a\"\ncount = 5\n", "species[1].name"),
        (
            "[[species]]\nname = \"a b\"\ncount = 10\n[[species]]\nname = \"c\"\ncount = 5\n",
            "species[0].name",
        ),
        ("[[species]]\nname = \"a\"\ncount = 0\n[[species]]\nname = \"c\"\ncount = 5\n", "species[0].count"),
        (
            "[[species]]\nname = \"a\"\ncount = 10\ntau = 0\n[[species]]\nname = \"c\"\ncount = 5\n",
            "species[0].tau",
        ),
        (
            "[[species]]\nname = \"a\"\ncount = 10\nmass = -1\n[[species]]\nname = \"c\"\ncount = 5\n",
            "species[0].mass",
        ),
        (
            "[[species]]\nname = \"a\"\ncount = 10\nrestitution = [1.0, 0.5]\n[[species]]\nname = \"c\"\ncount = 5\nrestitution = [0.6, 1.0]\n",
            "one number",
        ),
        (
            "[[species]]\nname = \"a\"\ncount = 10\nbeta = 4\n[[species]]\nname = \"c\"\ncount = 5\n",
            "species[0].beta",
        ),
    ];
    for (species, want) in cases {
        let err = Scene::from_toml(&format!("{base}{species}")).expect_err(species).to_string();
        assert!(err.contains(want), "{species}: {err}");
    }
    let err = Scene::from_toml(&format!(
        "[particles]\ncount = 20\n{base}[[species]]\nname = \"a\"\ncount = 10\n[[species]]\nname = \"c\"\ncount = 5\n"
    ))
    .expect_err("counts disagree")
    .to_string();
    assert!(err.contains("particles.count = 20") && err.contains("15"), "{err}");
    let ok = Scene::from_toml(&format!(
        "{base}[[species]]\nname = \"a\"\ncount = 10\n[[species]]\nname = \"c\"\ncount = 5\n"
    ))
    .expect("valid");
    assert_eq!(ok.particles.count, 15, "particles.count is the sum of the species'");
    let again = Scene::from_toml(&ok.to_toml()).expect("the written scene reads back");
    assert_eq!(again, ok);
}

#[test]
fn mixtures_are_bit_identical_for_any_thread_count() {
    // The same mixture and seed give the same bits on 1, 2 and 4 threads, in both collision
    // models: 40000 particles, above every parallel threshold (flight per species, the
    // species-partitioned reorder at steps 0, 8, 16 and 24, the collision sweeps).
    let species = species_table("fine", 24_000, "tau = 0.1")
        + &species_table("coarse", 16_000, "tau = 0.4\nmass = 8.0\nbeta = 0.3\nrestitution = [0.7, 0.5]");
    for model in [
        "model = \"paper\"\ntau_c = 0.01\nrestitution = 0.6",
        "model = \"hard-disk\"\ntau_c = 0.01\nrestitution = 0.6",
    ] {
        let scene = Scene::from_toml(&format!(
            "[flow]\nkind = \"sine\"\nalpha = 10.0\nperiod = 10.0\n[collisions]\n{model}\n[run]\nt_end = 1.0\n{species}"
        ))
        .expect("scene");
        let steps = |threads: usize| common::steps_on_threads(&scene, threads, 30);
        let reference = steps(1);
        assert!(reference.totals().collisions > 0, "{model}");
        for threads in [2, 4] {
            let other = steps(threads);
            assert_eq!(reference.particles(), other.particles(), "{model}: {threads} threads");
            assert_eq!(reference.totals(), other.totals(), "{model}");
            assert_eq!(reference.series(), other.series(), "{model}");
        }
    }
}
