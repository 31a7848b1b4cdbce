//! Periodic cubic B-splines on a uniform grid (docs/model.md 1.8).
//!
//! The interpolant of nodal values f_i (i = 0 .. n-1, period n) is s(x) = sum_i c_i B(x/h - i)
//! with B the centred cubic B-spline. At the nodes it equals (c_{i-1} + 4 c_i + c_{i+1})/6, so
//! the coefficients solve a circulant tridiagonal system. [`prefilter`] solves it exactly by the
//! factorisation z + 4 + 1/z = -(1 - z1/z)(1 - z1 z)/z1, z1 = sqrt(3) - 2: one causal and one
//! anticausal first-order recursion, each started from its exact periodic sum (a geometric
//! series over one period, summed in closed form), so no boundary is truncated and no halo is
//! copied. In two dimensions the filter runs along every row, then along every column.
//!
//! On the cell [x_i, x_{i+1}) with t = x/h - i the four coefficients c_{i-1} .. c_{i+2}
//! contribute with the weights of [`weights`] and their derivatives in t.

/// The pole z1 = sqrt(3) - 2 of the cubic B-spline's inverse filter.
const POLE: f64 = -0.267_949_192_431_122_7;

/// Replaces the nodal values `f` of one periodic sequence, read with stride `stride` from
/// `f[start]`, by their cubic B-spline coefficients. `n` is the period (at least 1). `work`
/// is scratch of length n.
pub(super) fn prefilter_strided(f: &mut [f64], start: usize, stride: usize, n: usize, work: &mut [f64]) {
    let z = POLE;
    // z^n for the closed sums: 1/(1 - z^n) over the whole period.
    let zn = z.powi(n as i32);
    let scale = 1.0 / (1.0 - zn);
    let at = |k: usize| start + k * stride;
    // Causal: y_i = f_i + z y_{i-1}, with y_0 = sum_{k=0}^{n-1} z^k f_{-k mod n} / (1 - z^n).
    let mut acc = 0.0;
    let mut zk = 1.0;
    for k in 0..n {
        acc += zk * f[at((n - k) % n)];
        zk *= z;
    }
    work[0] = acc * scale;
    for i in 1..n {
        work[i] = f[at(i)] + z * work[i - 1];
    }
    // Anticausal: w_i = y_i + z w_{i+1}, with w_{n-1} = sum_{k=0}^{n-1} z^k y_{(n-1+k) mod n}
    // / (1 - z^n); the coefficients are c = -6 z w.
    let mut acc = 0.0;
    let mut zk = 1.0;
    for k in 0..n {
        acc += zk * work[(n - 1 + k) % n];
        zk *= z;
    }
    let gain = -6.0 * z;
    let mut w = acc * scale;
    f[at(n - 1)] = gain * w;
    for i in (0..n - 1).rev() {
        w = work[i] + z * w;
        f[at(i)] = gain * w;
    }
}

/// Turns an `nx` by `ny` array of nodal values (row-major, y slowest) into the coefficients of
/// the periodic bicubic B-spline that interpolates them.
pub(super) fn prefilter(values: &mut [f64], nx: usize, ny: usize) {
    let mut work = vec![0.0; nx.max(ny)];
    for j in 0..ny {
        prefilter_strided(values, j * nx, 1, nx, &mut work);
    }
    for i in 0..nx {
        prefilter_strided(values, i, nx, ny, &mut work);
    }
}

/// The weights of c_{i-1}, c_i, c_{i+1}, c_{i+2} at t in [0, 1) and their first, second and
/// third derivatives in t: `w[d][a]`.
#[inline(always)]
pub(super) fn weights(t: f64) -> [[f64; 4]; 4] {
    let (t2, s) = (t * t, 1.0 - t);
    let t3 = t2 * t;
    let sixth = 1.0 / 6.0;
    [
        [
            s * s * s * sixth,
            (3.0 * t3 - 6.0 * t2 + 4.0) * sixth,
            (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) * sixth,
            t3 * sixth,
        ],
        [-0.5 * s * s, 0.5 * (3.0 * t2 - 4.0 * t), 0.5 * (-3.0 * t2 + 2.0 * t + 1.0), 0.5 * t2],
        [s, 3.0 * t - 2.0, 1.0 - 3.0 * t, t],
        [-1.0, 3.0, -3.0, 1.0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The coefficients reproduce the nodal values, (c_{i-1} + 4 c_i + c_{i+1})/6 = f_i, for
    /// every period from 1 (where all three are the same coefficient) to 37. The filter is a
    /// contraction of gain 1/(1 - |z1|)^2 ~ 1.9 on values of order 1, so the residual is a few
    /// ulp of the values: 1e-14 leaves room for the sums and fails on any wrong sign or index.
    #[test]
    fn coefficients_interpolate_the_nodes() {
        for n in 1..=37usize {
            let f: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 / 13.0 - 0.4).collect();
            let mut c = f.clone();
            let mut work = vec![0.0; n];
            prefilter_strided(&mut c, 0, 1, n, &mut work);
            for i in 0..n {
                let s = (c[(i + n - 1) % n] + 4.0 * c[i] + c[(i + 1) % n]) / 6.0;
                assert!((s - f[i]).abs() < 1e-14, "n = {n}, node {i}: {s} against {}", f[i]);
            }
        }
    }

    /// The weights form a partition of unity (sum 1, derivatives sum 0) and reproduce x: the
    /// B-spline basis is exact for polynomials up to degree 3.
    #[test]
    fn weights_reproduce_cubics() {
        for k in 0..=10 {
            let t = k as f64 / 10.0;
            let w = weights(t);
            // Nodes at -1, 0, 1, 2 relative to the cell: sum_a c_a w_a for c_a = p(a - 1) with
            // the B-spline coefficients of p(x) = x^3, which are x^3 - x (the filter of x^3).
            let nodes = [-1.0f64, 0.0, 1.0, 2.0];
            let p = |d: usize| -> f64 { (0..4).map(|a| w[d][a] * (nodes[a].powi(3) - nodes[a])).sum() };
            assert!((p(0) - t.powi(3)).abs() < 1e-14, "value at t = {t}");
            assert!((p(1) - 3.0 * t * t).abs() < 1e-14, "slope at t = {t}");
            assert!((p(2) - 6.0 * t).abs() < 1e-14, "curvature at t = {t}");
            assert!((p(3) - 6.0).abs() < 1e-14, "third derivative at t = {t}");
            assert!((w[0].iter().sum::<f64>() - 1.0).abs() < 1e-15);
            for d in 1..4 {
                assert!(w[d].iter().sum::<f64>().abs() < 1e-15);
            }
        }
    }
}
