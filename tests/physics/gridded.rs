//! Gridded flows against the analytic flows they sample (docs/model.md 1.8, T1.8.5 to T1.8.8):
//! trajectories converge at the interpolant's order, the Lyapunov exponent of the sampled
//! cellular flow is the analytic one, a streamfunction's flow keeps areas where a velocity
//! field's does not, and scenes run with every scheme and collision model, the same bits on any
//! number of threads.

mod common;
use sandstir::analysis::lyapunov::{LyapunovConfig, tracer_exponent};
use sandstir::flight::{self, Drag, Scheme};
use sandstir::flow::gridded::{Components, FieldData, Grid, Interpolation, TimeInterpolation, register};
use sandstir::flow::{Cellular, Field, Flow, Gridded};
use sandstir::particles::Particles;
use sandstir::scene::Scene;
use sandstir::sim::Simulation;
use std::f64::consts::PI;
use std::ops::ControlFlow;
use std::sync::Arc;

/// The oscillating cellular flow of the scenes' `cellular` kind with U = 1, two cells, b and
/// omega given, on the unit box.
fn cell(b: f64, omega: f64) -> Cellular {
    Cellular { speed: 1.0, cells: 2, oscillation: b, omega, length: 1.0 }
}

/// Its streamfunction, psi = (U/k) sin(k (x + b cos(omega t))) sin(k y).
fn psi(c: &Cellular, x: f64, y: f64, t: f64) -> f64 {
    let k = c.cells as f64 * PI / c.length;
    c.speed / k * (k * (x + c.oscillation * (c.omega * t).cos())).sin() * (k * y).sin()
}

/// `frames` frames over one period (one frame if steady) on an n x n grid, as psi or velocity.
fn sample(c: &Cellular, n: usize, frames: usize, as_psi: bool) -> FieldData {
    let h = 1.0 / n as f64;
    let period = if c.omega > 0.0 { 2.0 * PI / c.omega } else { 1.0 };
    let times: Vec<f64> = (0..frames).map(|f| f as f64 * period / frames as f64).collect();
    let (mut p, mut u, mut v) = (Vec::new(), Vec::new(), Vec::new());
    for &t in &times {
        let f = c.field(t, t);
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (i as f64 * h, j as f64 * h);
                p.push(psi(c, x, y, t));
                let w = f.velocity(x, y);
                u.push(w[0]);
                v.push(w[1]);
            }
        }
    }
    let values = if as_psi { Components::Psi(p) } else { Components::Velocity { u, v } };
    FieldData::new("samples", (n, n), [0.0; 2], [h, h], times, values).unwrap()
}

fn gridded(data: &FieldData, time: TimeInterpolation, period: Option<f64>) -> Gridded {
    Gridded::new(Arc::new(Grid::new(data, 1.0, Interpolation::Spline, time, period).unwrap()))
}

/// `n` particles on a small circle (a closed material curve) or spread over the box.
fn particles(n: usize, tau: f64, circle: bool) -> Particles {
    let mut p = Particles { length: 1.0, ..Default::default() };
    for i in 0..n {
        let a = 2.0 * PI * i as f64 / n as f64;
        let (x, y) = if circle {
            (0.3 + 0.1 * a.cos(), 0.4 + 0.1 * a.sin())
        } else {
            ((i as f64 * 0.618_033_988_749_895).fract(), (i as f64 * 0.754_877_666_246_693).fract())
        };
        p.x.push(x);
        p.y.push(y);
        if tau > 0.0 {
            p.vx.push(0.0);
            p.vy.push(0.0);
        }
        p.id.push(i as u32);
    }
    p
}

fn fly<F: Flow>(flow: &F, p: &mut Particles, t_end: f64, dt: f64, tau: f64, scheme: Scheme) {
    let steps = (t_end / dt).round() as usize;
    for s in 0..steps {
        flight::advance(p, flow, s as f64 * dt, dt, Drag::from_tau(tau), scheme, true);
    }
}

/// Largest distance (minimum image) between the same particles of two states.
fn distance(a: &Particles, b: &Particles) -> f64 {
    let d = |u: f64, v: f64| {
        let e = (u - v).rem_euclid(1.0);
        e.min(1.0 - e)
    };
    (0..a.len()).map(|i| d(a.x[i], b.x[i]).hypot(d(a.y[i], b.y[i]))).fold(0.0, f64::max)
}

/// T1.8.5. Tracers and inertial particles (tau = 0.1) in the steady cellular flow: after t = 1
/// with RK4 at dt = 1e-3 (whose own error, about 1e-12, is nearly the same for both flows),
/// the gridded trajectories differ from the analytic ones by the velocity's interpolation error
/// carried along. That error is O(h^3) for a spline of psi (T1.8.1), but its leading term is
/// periodic over each grid cell with mean zero, so along a path that crosses many cells it
/// partly cancels and the trajectory error falls faster, up to O(h^4). Trajectories in a
/// steady cellular flow part at most linearly (no chaos), so the slopes between grids 64, 128
/// and 256 must lie in [2.7, 4.3]: at least the velocity's order (with the 0.3 that the next
/// term, smaller by (k h)^2 < 0.01, and the pre-asymptotic separatrix paths leave) and at most
/// the value's.
#[test]
fn t1_8_5_trajectories_converge_at_the_interpolants_order() {
    let c = cell(0.0, 0.0);
    for tau in [0.0, 0.1] {
        let mut exact = particles(500, tau, false);
        fly(&c, &mut exact, 1.0, 1e-3, tau, Scheme::Rk4);
        let errs: Vec<f64> = [64usize, 128, 256]
            .iter()
            .map(|&n| {
                let g = gridded(&sample(&c, n, 1, true), TimeInterpolation::Linear, None);
                let mut p = particles(500, tau, false);
                fly(&g, &mut p, 1.0, 1e-3, tau, Scheme::Rk4);
                distance(&p, &exact)
            })
            .collect();
        let slopes: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        eprintln!("tau = {tau}: trajectory errors {errs:?}, slopes {slopes:.3?}");
        assert!(slopes.iter().all(|s| (2.7..=4.3).contains(s)), "tau = {tau}: slopes {slopes:?}");
    }
}

/// T1.8.6. The tracer Lyapunov exponent of the oscillating cellular flow (b = 0.15, omega = 2):
/// analytic, against its sampling on 64^2 nodes with 64 Hermite frames per period, both with
/// RK4 at dt = T/128, so that steps end on frame times and the two runs take the same steps
/// (a dt that frames cut in two would compare two time-step errors: at dt = T/40 RK4's own
/// error moves this exponent by 20 %). Their velocities differ by about 1e-5 (spatial O(h^3)
/// and time O(dt_f^3) errors, T1.8.1 and T1.8.4), far below what moves an exponent by its
/// standard error, so the two estimates must agree within three combined standard errors.
#[test]
fn t1_8_6_lyapunov_exponent_of_the_sampled_cellular_flow() {
    let c = cell(0.15, 2.0);
    let period = PI;
    let cfg = LyapunovConfig {
        particles: 200,
        renormalisations: 300,
        discard: 20,
        steps_per_renormalisation: 128,
        dt: period / 128.0,
        scheme: Scheme::Rk4,
        seed: 3,
    };
    let a = tracer_exponent(&c, 1.0, &cfg).unwrap();
    let g = gridded(&sample(&c, 64, 64, true), TimeInterpolation::Hermite, Some(period));
    let b = tracer_exponent(&g, 1.0, &cfg).unwrap();
    let se = a.stderr.hypot(b.stderr);
    eprintln!(
        "lambda: analytic {:.5} +- {:.5}, gridded {:.5} +- {:.5}, difference {:.2} combined se",
        a.exponent,
        a.stderr,
        b.exponent,
        b.stderr,
        (a.exponent - b.exponent) / se
    );
    assert!(a.exponent > 5.0 * a.stderr, "the flow must be chaotic for the test to mean anything");
    assert!((a.exponent - b.exponent).abs() < 3.0 * se, "{} against {}", b.exponent, a.exponent);
}

/// Shoelace area of the polygon through the particles in order (unwrapped from the first).
fn polygon_area(p: &Particles) -> f64 {
    let unwrap = |prev: f64, x: f64| prev + ((x - prev + 0.5).rem_euclid(1.0) - 0.5);
    let (mut xs, mut ys) = (vec![p.x[0]], vec![p.y[0]]);
    for i in 1..p.len() {
        xs.push(unwrap(xs[i - 1], p.x[i]));
        ys.push(unwrap(ys[i - 1], p.y[i]));
    }
    let n = xs.len();
    0.5 * (0..n).map(|i| xs[i] * ys[(i + 1) % n] - xs[(i + 1) % n] * ys[i]).sum::<f64>()
}

/// T1.8.7. A streamfunction's flow keeps areas. A closed curve of 10000 tracers (radius 0.1)
/// in the steady cellular flow sampled on a coarse 16^2 grid, for t = 1 with RK4 at
/// dt = 1e-3, against the same curve in the analytic flow. Both flows keep areas, so the two
/// polygons differ in area only by what their chords and RK4 miss, which is nearly the same
/// for both (the chords miss about (2 pi^2/3)/N^2 = 7e-8 of the area, more as the curve
/// stretches; printed), and where the two differ, by the trajectories' 1e-5 (T1.8.5), the chords'
/// misses differ by about 1e-5 of themselves: the gridded polygon's area must equal the
/// analytic one's to 1e-9 relative. The same flow interpolated from its velocity is divergent at the size of its
/// interpolation error (1e-3 here, T1.8.2, with a mean of nearly zero over each grid cell), so
/// its polygon's area departs by far more: at least ten times the bound (1e-7 measured).
#[test]
fn t1_8_7_a_streamfunction_field_keeps_areas() {
    let c = cell(0.0, 0.0);
    let area = |flow: &dyn Fn(&mut Particles)| {
        let mut p = particles(10000, 0.0, true);
        flow(&mut p);
        polygon_area(&p)
    };
    let a0 = polygon_area(&particles(10000, 0.0, true));
    let exact = area(&|p| fly(&c, p, 1.0, 1e-3, 0.0, Scheme::Rk4));
    let gp = gridded(&sample(&c, 16, 1, true), TimeInterpolation::Linear, None);
    let by_psi = area(&|p| fly(&gp, p, 1.0, 1e-3, 0.0, Scheme::Rk4));
    let gv = gridded(&sample(&c, 16, 1, false), TimeInterpolation::Linear, None);
    let by_velocity = area(&|p| fly(&gv, p, 1.0, 1e-3, 0.0, Scheme::Rk4));
    let (dp, dv) = (by_psi / exact - 1.0, by_velocity / exact - 1.0);
    eprintln!(
        "area: analytic polygon {:.2e} from its start, psi spline {dp:.2e} from the analytic, velocity spline {dv:.2e}",
        exact / a0 - 1.0
    );
    assert!(dp.abs() < 1e-9, "psi: {dp:e}");
    assert!(dv.abs() > 1e-8, "velocity: {dv:e}");
}

/// A scene over `field` (handed over in memory, by checksum) with the given drag and
/// collision sections.
fn scene_with(field: &Arc<FieldData>, extra: &str, n: usize, t_end: f64) -> Scene {
    let sum = register(field);
    Scene::from_toml(&format!(
        "[flow]\nkind = \"gridded\"\nchecksum = \"{sum}\"\nperiod = {PI:?}\ntime_interpolation = \"hermite\"\n\
         [particles]\ncount = {n}\n[run]\nt_end = {t_end}\n{extra}"
    ))
    .expect("scene")
}

/// T1.8.8. Every free-flight scheme (tracers, Stokes drag, no drag, Maxey-Riley forces) and
/// every collision model run over a gridded flow at the automatic dt: each run completes with
/// finite states inside the box, and with collisions where a model asks for them. (This is a
/// check of the plumbing: the physics of each scheme and model is tested on the analytic
/// flows, and the gridded flow's agreement with those in T1.8.1 to T1.8.7.)
#[test]
fn t1_8_8_every_scheme_and_model_runs_over_a_gridded_flow() {
    let field = Arc::new(sample(&cell(0.15, 2.0), 32, 16, true));
    let drags = [
        "[drag]\ntau = 0.0",
        "[drag]\ntau = 0.2\nscheme = \"etd2\"",
        "[drag]\ntau = 0.2\nscheme = \"exp1\"",
        "[drag]\ntau = 0.2\nscheme = \"rk4\"",
        "[drag]\ntau = 0.2\nscheme = \"euler\"",
        "[drag]\ntau = inf",
        "[drag]\ntau = 0.2\nbeta = 0.5\n[forces]\ngravity = [0.0, -0.5]",
    ];
    let models = [
        "",
        "[collisions]\nmodel = \"paper\"\ntau_c = 0.05\nrestitution = 0.7",
        "[collisions]\nmodel = \"hard-disk\"\ntau_c = 0.05\nrestitution = 0.7",
        "[collisions]\nmodel = \"maxwell\"\ntau_c = 0.05\nrestitution = 0.7",
    ];
    for drag in drags {
        for model in models {
            if drag.contains("tau = 0.0") && !model.is_empty() {
                continue; // tracers do not collide (refused by the scene)
            }
            let scene = scene_with(&field, &format!("{drag}\n{model}"), 2000, 0.5);
            let mut sim = Simulation::new(scene).unwrap_or_else(|e| panic!("{drag} {model}: {e}"));
            sim.run_steps(40, &mut |_, _| ControlFlow::Continue(()))
                .unwrap_or_else(|e| panic!("{drag} {model}: {e}"));
            let p = sim.particles();
            let ok = |v: &[f64]| v.iter().all(|x| x.is_finite());
            assert!(ok(&p.x) && ok(&p.y) && ok(&p.vx) && ok(&p.vy), "{drag} {model}");
            assert!(p.x.iter().chain(&p.y).all(|&x| (0.0..1.0).contains(&x)), "{drag} {model}");
            if !model.is_empty() {
                assert!(sim.totals().collisions > 0, "{drag} {model}: no collisions");
            }
        }
    }
}

/// The same gridded scene and seed give the same bits on 1, 2 and 4 threads (40000 particles,
/// above every parallel threshold), with the paper's collisions and with NTC.
#[test]
fn gridded_scenes_are_bit_identical_for_any_thread_count() {
    let field = Arc::new(sample(&cell(0.15, 2.0), 32, 16, true));
    for model in ["model = \"paper\"", "model = \"hard-disk\""] {
        let scene = scene_with(
            &field,
            &format!("[drag]\ntau = 0.2\n[collisions]\n{model}\ntau_c = 0.05\nrestitution = 0.7"),
            40_000,
            1.0,
        );
        let steps = |threads: usize| common::steps_on_threads(&scene, threads, 30);
        let reference = steps(1);
        for threads in [2, 4] {
            let other = steps(threads);
            assert_eq!(reference.particles(), other.particles(), "{model}: {threads} threads");
            assert_eq!(reference.series(), other.series(), "{model}");
        }
    }
}
