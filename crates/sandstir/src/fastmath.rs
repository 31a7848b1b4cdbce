//! sin(2 pi s) and cos(2 pi s) without a libm call, so that the flight loops vectorise.
//!
//! Range reduction is exact: s - round(s) lies in [-1/2, 1/2] and the fold to [-1/4, 1/4] uses
//! sin(2 pi (1/2 - a)) = sin(2 pi a). The Taylor series of sin to t^21 on |t| <= pi/2 has a
//! truncation error below (pi/2)^23/23! = 1.2e-18, so the result is accurate to a few ulp
//! (checked against `f64::sin` in the tests below). Branches are written as selects.
//!
//! The polynomial is evaluated with fused multiply-adds (`mul_add`): one rounding per term
//! instead of two, and half the instructions in the flight's AVX2+FMA loops. An FMA is
//! correctly rounded wherever it runs (hardware or libm), so every code path gets the same
//! bits.

const TWO_PI: f64 = std::f64::consts::TAU;
/// 1.5 * 2^52: adding and subtracting it rounds to the nearest integer for |s| < 2^51.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

#[inline(always)]
fn sin_poly(t: f64) -> f64 {
    // Horner in t^2 for t - t^3/3! + ... - t^19/19! + t^21/21!.
    const C: [f64; 10] = [
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 1_307_674_368_000.0,
        1.0 / 355_687_428_096_000.0,
        -1.0 / 121_645_100_408_832_000.0,
        1.0 / 51_090_942_171_709_440_000.0,
    ];
    let t2 = t * t;
    let mut p = C[9];
    p = p.mul_add(t2, C[8]);
    p = p.mul_add(t2, C[7]);
    p = p.mul_add(t2, C[6]);
    p = p.mul_add(t2, C[5]);
    p = p.mul_add(t2, C[4]);
    p = p.mul_add(t2, C[3]);
    p = p.mul_add(t2, C[2]);
    p = p.mul_add(t2, C[1]);
    p = p.mul_add(t2, C[0]);
    (t * t2).mul_add(p, t)
}

/// sin(2 pi s) for |s| < 2^51.
#[inline(always)]
pub fn sin_2pi(s: f64) -> f64 {
    let r = s - ((s + ROUNDER) - ROUNDER); // in [-1/2, 1/2]
    let a = r.abs();
    let folded = if a > 0.25 { 0.5 - a } else { a };
    sin_poly(TWO_PI * folded).copysign(r)
}

/// cos(2 pi s) for |s| < 2^51.
#[inline(always)]
pub fn cos_2pi(s: f64) -> f64 {
    // cos(2 pi s) = sin(2 pi (1/4 - |r|)) with r = s - round(s); 1/4 - |r| lies in [-1/4, 1/4].
    let r = s - ((s + ROUNDER) - ROUNDER);
    sin_poly(TWO_PI * (0.25 - r.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_libm_to_a_few_ulp() {
        // On |s| <= 1/2 libm's argument TAU * s carries at most pi * 1.1e-16 = 3.5e-16 of
        // rounding plus 1.2e-16 from TAU's own rounding; the two results are each rounded
        // once more (2 * 1.1e-16): 7e-16 in all bounds an accurate implementation.
        let mut worst: f64 = 0.0;
        for k in 0..=200_000 {
            let s = -0.5 + k as f64 / 200_000.0;
            worst = worst.max((sin_2pi(s) - (TWO_PI * s).sin()).abs());
            worst = worst.max((cos_2pi(s) - (TWO_PI * s).cos()).abs());
        }
        assert!(worst < 7e-16, "worst deviation {worst}");
    }

    #[test]
    fn reduction_is_exact() {
        // Shifting by whole turns must not change the result at all (dyadic s keeps s + k exact).
        for k in 0..=4096 {
            let s = -0.5 + k as f64 / 4096.0;
            for turns in [-7.0, -1.0, 1.0, 3.0, 1024.0] {
                assert_eq!(sin_2pi(s + turns), sin_2pi(s));
                assert_eq!(cos_2pi(s + turns), cos_2pi(s));
            }
        }
    }

    #[test]
    fn exact_at_special_points() {
        assert_eq!(sin_2pi(0.0), 0.0);
        assert_eq!(sin_2pi(0.25), 1.0);
        assert_eq!(sin_2pi(-0.25), -1.0);
        assert_eq!(cos_2pi(0.0), 1.0);
        assert!(sin_2pi(0.5).abs() < 1e-300 || sin_2pi(0.5) == 0.0);
    }
}
