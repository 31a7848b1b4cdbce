//! One-step maps of the free-flight schemes together with their Jacobians (docs/model.md 1.1, 1.2, 2).
//!
//! The Lyapunov exponents are those of the *numerical* map, so each Jacobian here is the exact
//! derivative of the floating-point formula that `flight` evaluates, obtained by the chain rule
//! through the scheme's stages. The tracer maps repeat the arithmetic of the flight kernels
//! operation for operation (a test checks bit-equality with `flight::advance`); the inertial maps
//! call the kernels' own per-particle functions.

use crate::error::{Error, Result};
use crate::flight::{Coefficients, Scheme, etd2_one, exp1_one, tracer_etd4_one};
use crate::flow::{Field, Flow};
use nalgebra::{Matrix2, Matrix4};

/// Velocity gradient of `f` at (x, y) as a matrix, `G[(i, j)] = d u_i / d x_j`.
#[inline(always)]
fn grad<Fd: Field>(f: &Fd, x: f64, y: f64) -> Matrix2<f64> {
    let g = f.gradient(x, y);
    Matrix2::new(g[0][0], g[0][1], g[1][0], g[1][1])
}

/// One tracer step (tau = 0) of `scheme` over [t, t + h], an interval containing no flow switch.
///
/// Returns the new position, not wrapped, and the Jacobian d x_{n+1} / d x_n:
/// - Euler and EXP1 (whose tracer limit is forward Euler): I + h G(x_n);
/// - ETD2 (Heun in the tracer limit, docs/model.md 1.2): with x~ = x_n + h u0,
///   I + (h/2) [G0(x_n) + G1(x~) (I + h G0(x_n))];
/// - RK4: the derivative of each stage k_i with respect to x_n, D_i = G(a_i) (I + c_i h D_{i-1}),
///   then I + (h/6)(D1 + 2 D2 + 2 D3 + D4);
/// - ETD4 (its five-stage tracer limit, docs/model.md 1.2.1): the same chain rule through its
///   stages, I + (h/6)(D1 + D4) + (2h/3) D5; where every stage sees the same velocity (a
///   shear of the sine flow) the flight takes x + h u0, and so does this map, whose Jacobian is
///   then I + h G0 exactly (G0 is nilpotent and every D_i = G0).
///
/// The stage fields are built exactly as the flight step builds them: phase from the interval's
/// midpoint, times t, t + h/2 and t + h (docs/model.md 1.3, item 2).
pub(crate) fn tracer_step<F: Flow>(
    flow: &F,
    scheme: Scheme,
    t: f64,
    h: f64,
    pos: [f64; 2],
) -> ([f64; 2], Matrix2<f64>) {
    let mid = t + 0.5 * h;
    let f0 = flow.field(t, mid);
    let [x, y] = pos;
    let id = Matrix2::identity();
    match scheme {
        Scheme::Euler | Scheme::Exp1 => {
            let u = f0.velocity(x, y);
            ([x + h * u[0], y + h * u[1]], id + grad(&f0, x, y) * h)
        }
        Scheme::Etd2 => {
            let f1 = flow.field(t + h, mid);
            let u0 = f0.velocity(x, y);
            let (px, py) = (x + h * u0[0], y + h * u0[1]);
            let u1 = f1.velocity(px, py);
            let g0 = grad(&f0, x, y);
            let g1 = grad(&f1, px, py);
            let jac = id + (g0 + g1 * (id + g0 * h)) * (0.5 * h);
            ([x + 0.5 * h * (u0[0] + u1[0]), y + 0.5 * h * (u0[1] + u1[1])], jac)
        }
        Scheme::Rk4 => {
            let fm = flow.field(mid, mid);
            let f1 = flow.field(t + h, mid);
            let k1 = f0.velocity(x, y);
            let a2 = (x + 0.5 * h * k1[0], y + 0.5 * h * k1[1]);
            let k2 = fm.velocity(a2.0, a2.1);
            let a3 = (x + 0.5 * h * k2[0], y + 0.5 * h * k2[1]);
            let k3 = fm.velocity(a3.0, a3.1);
            let a4 = (x + h * k3[0], y + h * k3[1]);
            let k4 = f1.velocity(a4.0, a4.1);
            let d1 = grad(&f0, x, y);
            let d2 = grad(&fm, a2.0, a2.1) * (id + d1 * (0.5 * h));
            let d3 = grad(&fm, a3.0, a3.1) * (id + d2 * (0.5 * h));
            let d4 = grad(&f1, a4.0, a4.1) * (id + d3 * h);
            let jac = id + (d1 + d2 * 2.0 + d3 * 2.0 + d4) * (h / 6.0);
            let w = h / 6.0;
            (
                [
                    x + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                    y + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
                ],
                jac,
            )
        }
        Scheme::Etd4 => {
            let f1 = flow.field(t + h, mid);
            if f0.tracer_velocity_constant(&f1) {
                let u = f0.velocity(x, y);
                return ([x + h * u[0], y + h * u[1]], id + grad(&f0, x, y) * h);
            }
            let fm = flow.field(mid, mid);
            let end = tracer_etd4_one(&f0, &fm, &f1, h, x, y);
            // The stage points, as tracer_etd4_one forms them.
            let (h2, h4, h8) = (0.5 * h, 0.25 * h, 0.125 * h);
            let k1 = f0.velocity(x, y);
            let a2 = (x + h2 * k1[0], y + h2 * k1[1]);
            let k2 = fm.velocity(a2.0, a2.1);
            let a3 = (x + h2 * k2[0], y + h2 * k2[1]);
            let k3 = fm.velocity(a3.0, a3.1);
            let s = [k2[0] + k3[0], k2[1] + k3[1]];
            let a4 = (x + h2 * s[0], y + h2 * s[1]);
            let a5 = (x + h4 * k1[0] + h8 * s[0], y + h4 * k1[1] + h8 * s[1]);
            let d1 = grad(&f0, x, y);
            let d2 = grad(&fm, a2.0, a2.1) * (id + d1 * h2);
            let d3 = grad(&fm, a3.0, a3.1) * (id + d2 * h2);
            let d4 = grad(&f1, a4.0, a4.1) * (id + (d2 + d3) * h2);
            let d5 = grad(&fm, a5.0, a5.1) * (id + d1 * h4 + (d2 + d3) * h8);
            (end, id + (d1 + d4) * (h / 6.0) + d5 * (2.0 * h / 3.0))
        }
    }
}

/// The schemes whose inertial one-step Jacobian is available: the exponential ones, which are
/// stable for any h/tau (docs/model.md 1.4), so the tangent dynamics is that of a usable map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InertialScheme {
    /// Exact frozen-flow step (docs/model.md 1.1).
    Exp1,
    /// Cox–Matthews ETDRK2 (docs/model.md 1.2).
    Etd2,
}

impl TryFrom<Scheme> for InertialScheme {
    type Error = Error;
    fn try_from(s: Scheme) -> Result<Self> {
        match s {
            Scheme::Exp1 => Ok(InertialScheme::Exp1),
            Scheme::Etd2 => Ok(InertialScheme::Etd2),
            other => Err(Error::param(
                "lyapunov.scheme",
                format!("{other:?}").to_lowercase(),
                "the inertial Lyapunov spectrum needs exp1 or etd2 (the schemes with a tangent map; \
                 etd4 has one for tracers only)",
            )),
        }
    }
}

/// One inertial sub-step (0 < tau < inf) over an interval that contains no flow switch: what
/// the one-step map and its Jacobian depend on. The state is ordered (x, y, vx, vy).
#[derive(Clone, Copy, Debug)]
pub struct InertialStep<Fd> {
    /// The scheme.
    pub scheme: InertialScheme,
    /// Fluid field at the start of the step (time t_n, phase of the interval).
    pub start: Fd,
    /// Fluid field at the end of the step (time t_n + h, same phase; used by ETD2 only).
    pub end: Fd,
    /// Step coefficients for this sub-step's h and the particles' tau.
    pub coefficients: Coefficients,
    /// State (x, y, vx, vy) at the start of the step.
    pub state: [f64; 4],
}

impl<Fd: Field> InertialStep<Fd> {
    /// The flight kernel's one-step map: the state at the end of the step, position not wrapped.
    #[inline]
    pub fn map(&self) -> [f64; 4] {
        let [x, y, vx, vy] = self.state;
        let c = &self.coefficients;
        match self.scheme {
            InertialScheme::Exp1 => exp1_one(&self.start, c, x, y, vx, vy),
            InertialScheme::Etd2 => etd2_one(&self.start, &self.end, c, x, y, vx, vy),
        }
    }

    /// Jacobian d(x, v)_{n+1} / d(x, v)_n of [`map`](Self::map), by the chain rule.
    ///
    /// EXP1 (docs/model.md 1.1), x' = x + (h - f) u(x) + f v, v' = u(x) + (v - u(x)) e, with
    /// G0 = grad u(x_n):
    ///
    /// ```text
    /// [ I + (h - f) G0   f I ]
    /// [ (1 - e) G0       e I ]
    /// ```
    ///
    /// ETD2 (docs/model.md 1.2) adds (u1 - u0) c_x to the EXP1 predictor p and (u1 - u0) c_v to its
    /// velocity, u1 = u(p). With A = I + (h - f) G0 = dp/dx, G1 = grad u(p) and
    /// D = G1 A - G0 = d(u1 - u0)/dx (and d(u1 - u0)/dv = f G1):
    ///
    /// ```text
    /// [ A + c_x D              f (I + c_x G1)  ]
    /// [ (1 - e) G0 + c_v D     e I + c_v f G1  ]
    /// ```
    ///
    /// For a sine-flow shear every G is nilpotent with the same null direction, so both
    /// determinants are e^2 = exp(-2h/tau) exactly (docs/model.md 2).
    pub fn jacobian(&self) -> Matrix4<f64> {
        let [x, y, vx, vy] = self.state;
        let c = &self.coefficients;
        let id = Matrix2::identity();
        let g0 = grad(&self.start, x, y);
        let a = id + g0 * c.hmf;
        let one_minus_e = 1.0 - c.e;
        match self.scheme {
            InertialScheme::Exp1 => blocks(a, id * c.f, g0 * one_minus_e, id * c.e),
            InertialScheme::Etd2 => {
                let u0 = self.start.velocity(x, y);
                let px = x + u0[0] * c.hmf + vx * c.f;
                let py = y + u0[1] * c.hmf + vy * c.f;
                let g1 = grad(&self.end, px, py);
                let d = g1 * a - g0;
                blocks(
                    a + d * c.cx,
                    (id + g1 * c.cx) * c.f,
                    g0 * one_minus_e + d * c.cv,
                    id * c.e + g1 * (c.cv * c.f),
                )
            }
        }
    }
}

/// The added-mass kick at a jump of the flow (docs/model.md 1.7), v += beta (u_a(x) - u_b(x)),
/// as `flight` applies it, and its Jacobian: the identity plus beta (G_a - G_b) in the
/// velocity-position block.
pub(crate) fn kick<Fd: Field>(
    before: &Fd,
    after: &Fd,
    beta: f64,
    state: [f64; 4],
) -> ([f64; 4], Matrix4<f64>) {
    let [x, y, vx, vy] = state;
    let (ub, ua) = (before.fluid_velocity(x, y), after.fluid_velocity(x, y));
    let gb = before.fluid_gradient(x, y);
    let ga = after.fluid_gradient(x, y);
    let d = Matrix2::new(ga[0][0] - gb[0][0], ga[0][1] - gb[0][1], ga[1][0] - gb[1][0], ga[1][1] - gb[1][1]);
    let id = Matrix2::identity();
    let jac = blocks(id, Matrix2::zeros(), d * beta, id);
    ([x, y, vx + beta * (ua[0] - ub[0]), vy + beta * (ua[1] - ub[1])], jac)
}

/// Assembles a 4x4 matrix from its 2x2 blocks [[xx, xv], [vx, vv]].
fn blocks(xx: Matrix2<f64>, xv: Matrix2<f64>, vx: Matrix2<f64>, vv: Matrix2<f64>) -> Matrix4<f64> {
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<2, 2>(0, 0).copy_from(&xx);
    m.fixed_view_mut::<2, 2>(0, 2).copy_from(&xv);
    m.fixed_view_mut::<2, 2>(2, 0).copy_from(&vx);
    m.fixed_view_mut::<2, 2>(2, 2).copy_from(&vv);
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::{Cellular, MaxeyRiley, Sine};
    use crate::rng::{self, Purpose};

    const CELLULAR: Cellular = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
    const SINE: Sine = Sine { speed: 2.0, period: 1.0, length: 1.0 };

    /// Finite-difference step and tolerance of the Jacobian checks. The maps take values of
    /// order 1 (|x| < 3) with a few roundings each, so one evaluation is off by about
    /// 4 * 2.2e-16 * 3 = 2.7e-15 and a central difference with eps = 1e-6 by 2.7e-15 / 2e-6 =
    /// 1.3e-9; its truncation error eps^2/6 |f'''| is below 1.7e-9 for |f'''| < 1e4 (the maps
    /// are compositions of sin(2 pi n x / L) with weights h U < 1). 1e-7 leaves a factor 30.
    const EPS: f64 = 1e-6;
    const TOL: f64 = 1e-7;

    fn max_abs_diff<const N: usize>(a: &[[f64; N]; N], b: &[[f64; N]; N]) -> f64 {
        let mut m: f64 = 0.0;
        for i in 0..N {
            for j in 0..N {
                m = m.max((a[i][j] - b[i][j]).abs());
            }
        }
        m
    }

    fn tracer_fd<F: Flow>(flow: &F, scheme: Scheme, t: f64, h: f64, p: [f64; 2]) -> [[f64; 2]; 2] {
        let mut j = [[0.0; 2]; 2];
        for col in 0..2 {
            let (mut a, mut b) = (p, p);
            a[col] += EPS;
            b[col] -= EPS;
            let (fa, _) = tracer_step(flow, scheme, t, h, a);
            let (fb, _) = tracer_step(flow, scheme, t, h, b);
            for row in 0..2 {
                j[row][col] = (fa[row] - fb[row]) / (2.0 * EPS);
            }
        }
        j
    }

    fn to_rows2(m: &Matrix2<f64>) -> [[f64; 2]; 2] {
        [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
    }

    fn to_rows4(m: &Matrix4<f64>) -> [[f64; 4]; 4] {
        let mut r = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                r[i][j] = m[(i, j)];
            }
        }
        r
    }

    /// Random test points: (t, x, y, vx, vy) with t in both halves of the sine period.
    fn points(n: u64) -> Vec<[f64; 5]> {
        (0..n)
            .map(|k| {
                let mut s = rng::stream(7, Purpose::Analysis, 0, k);
                [s.uniform() * 0.9, s.uniform(), s.uniform(), s.normal(), s.normal()]
            })
            .collect()
    }

    fn check_tracer<F: Flow>(flow: &F) -> f64 {
        let mut worst: f64 = 0.0;
        for scheme in [Scheme::Euler, Scheme::Exp1, Scheme::Etd2, Scheme::Rk4, Scheme::Etd4] {
            for p in points(40) {
                let (_, jac) = tracer_step(flow, scheme, p[0], 0.1, [p[1], p[2]]);
                let fd = tracer_fd(flow, scheme, p[0], 0.1, [p[1], p[2]]);
                worst = worst.max(max_abs_diff(&to_rows2(&jac), &fd));
            }
        }
        worst
    }

    #[test]
    fn tracer_jacobians_match_finite_differences() {
        // h = 0.1 makes h |G| of order 0.6 (cellular: U k = 2 pi), so the chain-rule terms
        // h^2 G1 G0 that a careless Jacobian drops are of order 0.1, far above TOL.
        let sine = check_tracer(&SINE);
        let cell = check_tracer(&CELLULAR);
        eprintln!("tracer |J - J_fd|max: sine {sine:.1e}, cellular {cell:.1e}");
        assert!(sine < TOL && cell < TOL, "worst |J - J_fd|: sine {sine:e}, cellular {cell:e}");
    }

    #[test]
    fn tolerance_bites_on_a_jacobian_without_the_chain_rule() {
        // Heun's Jacobian written as I + h/2 (G0 + G1), forgetting that u1 is evaluated at the
        // predicted point, misses h^2/2 G1 G0 (about 0.1 here): the check above must see it.
        let mut worst: f64 = 0.0;
        for p in points(40) {
            let (t, h) = (p[0], 0.1);
            let f0 = CELLULAR.field(t, t + 0.5 * h);
            let f1 = CELLULAR.field(t + h, t + 0.5 * h);
            let u0 = f0.velocity(p[1], p[2]);
            let g0 = grad(&f0, p[1], p[2]);
            let g1 = grad(&f1, p[1] + h * u0[0], p[2] + h * u0[1]);
            let naive = Matrix2::identity() + (g0 + g1) * (0.5 * h);
            let fd = tracer_fd(&CELLULAR, Scheme::Etd2, t, h, [p[1], p[2]]);
            worst = worst.max(max_abs_diff(&to_rows2(&naive), &fd));
        }
        eprintln!("naive Heun Jacobian |J - J_fd|max: {worst:.1e}");
        assert!(worst > 1e3 * TOL, "the naive Jacobian was not caught: {worst:e}");
    }

    fn inertial_worst<F: Flow + Copy>(flow: &F, perturb: f64) -> f64 {
        inertial_worst_with(|_| *flow, perturb)
    }

    /// The worst |J - J_fd| over both schemes, tau = 0.05 and 1, and random states, with the
    /// flow that `flow_for(tau)` gives (Maxey–Riley targets depend on tau).
    fn inertial_worst_with<F: Flow>(flow_for: impl Fn(f64) -> F, perturb: f64) -> f64 {
        let mut worst: f64 = 0.0;
        for scheme in [InertialScheme::Exp1, InertialScheme::Etd2] {
            for tau in [0.05, 1.0] {
                let flow = &flow_for(tau);
                for p in points(30) {
                    let (t, h) = (p[0], 0.1);
                    let step = |state: [f64; 4]| InertialStep {
                        scheme,
                        start: flow.field(t, t + 0.5 * h),
                        end: flow.field(t + h, t + 0.5 * h),
                        coefficients: Coefficients::new(h, tau),
                        state,
                    };
                    let s0 = [p[1], p[2], p[3], p[4]];
                    let mut jac = step(s0).jacobian();
                    jac[(2, 2)] *= 1.0 + perturb;
                    let mut fd = [[0.0; 4]; 4];
                    for col in 0..4 {
                        let (mut a, mut b) = (s0, s0);
                        a[col] += EPS;
                        b[col] -= EPS;
                        let (fa, fb) = (step(a).map(), step(b).map());
                        for row in 0..4 {
                            fd[row][col] = (fa[row] - fb[row]) / (2.0 * EPS);
                        }
                    }
                    worst = worst.max(max_abs_diff(&to_rows4(&jac), &fd));
                }
            }
        }
        worst
    }

    #[test]
    fn inertial_jacobians_match_finite_differences() {
        // Same error budget as the tracer check (velocities are Gaussian, |v| < 4, so |x| stays
        // below 3 after h = 0.1). tau = 0.05 gives h/tau = 2 (e = 0.14), tau = 1 gives 0.1.
        let sine = inertial_worst(&SINE, 0.0);
        let cell = inertial_worst(&CELLULAR, 0.0);
        eprintln!("inertial |J - J_fd|max: sine {sine:.1e}, cellular {cell:.1e}");
        assert!(sine < TOL && cell < TOL, "worst |J - J_fd|: sine {sine:e}, cellular {cell:e}");
        // A relative error of 1e-4 in one entry (e in dvx'/dvx, at least 0.14) is caught.
        assert!(inertial_worst(&CELLULAR, 1e-4) > 1e-5);
    }

    #[test]
    fn maxey_riley_jacobians_match_finite_differences() {
        // The target's gradient adds tau beta grad(Du/Dt) (up to tau beta U^2 k^2 = 120 for
        // bubbles at tau = 1): the same budget as above holds, since the maps stay of order 1
        // and their third derivatives below 1e4 (h = 0.1 multiplies the target's).
        let cell = |tau| MaxeyRiley::new(CELLULAR, tau, 3.0, [0.3, -1.0]);
        let worst = inertial_worst_with(cell, 0.0);
        let sine = inertial_worst_with(|tau| MaxeyRiley::new(SINE, tau, 0.5, [0.0, -2.0]), 0.0);
        eprintln!("Maxey-Riley |J - J_fd|max: cellular {worst:.1e}, sine {sine:.1e}");
        assert!(worst < TOL && sine < TOL, "cellular {worst:e}, sine {sine:e}");
        // The kick at a switch: v += beta (u_a - u_b) has the Jacobian [[I, 0], [beta dG, I]].
        let (before, after) = SINE.jump(0.5).expect("the sine flow jumps");
        for p in points(30) {
            let s0 = [p[1], p[2], p[3], p[4]];
            let (_, jac) = kick(&before, &after, 0.7, s0);
            let mut fd = [[0.0; 4]; 4];
            for col in 0..4 {
                let (mut a, mut b) = (s0, s0);
                a[col] += EPS;
                b[col] -= EPS;
                let (fa, fb) = (kick(&before, &after, 0.7, a).0, kick(&before, &after, 0.7, b).0);
                for row in 0..4 {
                    fd[row][col] = (fa[row] - fb[row]) / (2.0 * EPS);
                }
            }
            let d = max_abs_diff(&to_rows4(&jac), &fd);
            assert!(d < TOL, "kick Jacobian off by {d:e}");
        }
    }

    #[test]
    fn sine_shear_determinant_is_exp_minus_two_z() {
        // docs/model.md 2: det = e^2 exactly in exact arithmetic; the computed 4x4 determinant
        // (LU with pivoting of entries of order 10) carries a few 1e-16 relative error.
        for scheme in [InertialScheme::Exp1, InertialScheme::Etd2] {
            for p in points(20) {
                let (h, tau) = (0.05, 0.1);
                let c = Coefficients::new(h, tau);
                let step = InertialStep {
                    scheme,
                    start: SINE.field(p[0], p[0] + 0.5 * h),
                    end: SINE.field(p[0] + h, p[0] + 0.5 * h),
                    coefficients: c,
                    state: [p[1], p[2], p[3], p[4]],
                };
                let det = step.jacobian().determinant();
                assert!((det / (c.e * c.e) - 1.0).abs() < 1e-13, "{scheme:?}: det {det}");
            }
        }
    }

    #[test]
    fn reference_schemes_have_no_inertial_tangent_map() {
        assert!(InertialScheme::try_from(Scheme::Rk4).is_err());
        assert!(InertialScheme::try_from(Scheme::Euler).is_err());
        assert_eq!(InertialScheme::try_from(Scheme::Etd2).ok(), Some(InertialScheme::Etd2));
    }
}
