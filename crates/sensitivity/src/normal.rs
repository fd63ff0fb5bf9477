//! The normal distribution to full double precision: `erfc`, the CDF, the quantile (Acklam's
//! rational approximation polished by one Halley step on the exact CDF) and the truncated
//! normal's quantile, which design factors drawn from `truncnormal` use.

use std::f64::consts::{FRAC_2_SQRT_PI, PI, SQRT_2};

/// The complementary error function, relative error a few 1e-15.
///
/// Below 0.75 it is `1 - erf(x)` from erf's series of positive terms,
/// `erf(x) = 2/sqrt(pi) exp(-x^2) sum_n 2^n x^(2n+1) / (1 3 5 ... (2n+1))` (no cancellation,
/// and `erfc > 0.28` there so the subtraction keeps the digits); from 0.75 on, the continued
/// fraction `erfc(x) = exp(-x^2)/sqrt(pi) / (x + (1/2)/(x + 1/(x + (3/2)/(x + ...))))` by
/// the modified Lentz method (at most about 350 terms, at 0.75; 57 at 2).
pub fn erfc(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 0.75 {
        let x2 = x * x;
        let (mut term, mut sum) = (x, x);
        let mut n = 0.0;
        while term > sum * 1e-17 {
            n += 1.0;
            term *= 2.0 * x2 / (2.0 * n + 1.0);
            sum += term;
        }
        return 1.0 - FRAC_2_SQRT_PI * exp_minus_square(x) * sum;
    }
    if x > 27.3 {
        return 0.0;
    }
    // Lentz: f = b0 + a1/(b1 + a2/(b2 + ...)) with b = x, a_n = n/2.
    let tiny = 1e-300;
    let (mut f, mut c, mut d) = (x, x, 0.0);
    for n in 1..1000 {
        let a = f64::from(n) / 2.0;
        d = x + a * d;
        d = if d.abs() < tiny { tiny } else { d };
        c = x + a / c;
        c = if c.abs() < tiny { tiny } else { c };
        d = 1.0 / d;
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    exp_minus_square(x) / (PI.sqrt() * f)
}

/// `exp(-x^2)` without the rounding of `x^2` (which would cost `x^2` ulps of relative error
/// far in the tail): `x = h + l` with `h` on a grid of 1/16, whose square is exact.
fn exp_minus_square(x: f64) -> f64 {
    let h = (x * 16.0).floor() / 16.0;
    (-h * h).exp() * (-(x - h) * (x + h)).exp()
}

/// The standard normal CDF.
pub fn cdf(z: f64) -> f64 {
    0.5 * erfc(-z / SQRT_2)
}

/// The standard normal density.
pub fn pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * PI).sqrt()
}

/// Acklam's rational approximation of the standard normal quantile (relative error below
/// 1.2e-9 over (0, 1)), unrefined: what `sweep`'s `normal` axis draws have always used, so
/// that their values stay as they were; [`quantile`] refines it.
pub fn acklam(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let plow = 0.02425;
    if p < plow {
        tail((-2.0 * p.ln()).sqrt())
    } else if p <= 1.0 - plow {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    }
}

/// The standard normal quantile: `-inf` at 0, `inf` at 1, NaN outside [0, 1].
pub fn quantile(p: f64) -> f64 {
    if !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    // In the upper half the lower tail's probability 1 - p carries the digits.
    if p > 0.5 {
        return -lower_quantile(1.0 - p);
    }
    lower_quantile(p)
}

/// The quantile of `p` in (0, 0.5]: Acklam's value and one Halley step on `cdf`.
fn lower_quantile(p: f64) -> f64 {
    let z = acklam(p);
    let e = cdf(z) - p;
    let u = e / pdf(z);
    z - u / (1.0 + z * u / 2.0)
}

/// The quantile at `u` in [0, 1] of the normal of `mean` and `sd` truncated to `[lo, hi]`:
/// `Phi^-1(Phi(a) + u (Phi(b) - Phi(a)))` on the standardised bounds, computed in the lower
/// tail (a window above the mean is reflected) so that a window far in a tail keeps its
/// digits; the result is clamped to `[lo, hi]`.
pub fn truncated_quantile(mean: f64, sd: f64, lo: f64, hi: f64, u: f64) -> f64 {
    // The ends exactly, not as the quantile of their rounded probabilities.
    if u <= 0.0 {
        return lo;
    }
    if u >= 1.0 {
        return hi;
    }
    let (a, b) = ((lo - mean) / sd, (hi - mean) / sd);
    let z =
        if a >= 0.0 { -standard_truncated(-b, -a, 1.0 - u) } else { standard_truncated(a, b, u) };
    (mean + sd * z).clamp(lo, hi)
}

/// The standard normal truncated to `[a, b]` (a < 0) at `u`.
fn standard_truncated(a: f64, b: f64, u: f64) -> f64 {
    let (pa, pb) = (cdf(a), cdf(b));
    quantile(pa + u * (pb - pa)).clamp(a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values of erfc, from an independent implementation (scipy.special.erfc).
    #[test]
    fn erfc_matches_reference_values() {
        for (x, want) in [
            (0.0, 1.0),
            (0.1, 0.887_537_083_981_715_2),
            (0.5, 0.479_500_122_186_953_5),
            (1.0, 0.157_299_207_050_285_16),
            (1.999, 0.004_698_443_348_629_486_5),
            (2.0, 0.004_677_734_981_047_266),
            (3.0, 2.209_049_699_858_544_5e-5),
            (5.0, 1.537_459_794_428_034_7e-12),
            (10.0, 2.088_487_583_762_544_6e-45),
            (-1.0, 1.842_700_792_949_714_8),
        ] {
            let got = erfc(x);
            assert!((got - want).abs() <= 5e-15 * want, "erfc({x}) = {got}, want {want}");
        }
    }

    #[test]
    fn quantile_inverts_the_cdf_to_full_precision() {
        for p in [1e-300, 1e-20, 1e-9, 0.001, 0.02425, 0.1, 0.3, 0.5, 0.7, 0.975, 0.999_999] {
            let z = quantile(p);
            let back = if p > 0.5 { 1.0 - cdf(-z) } else { cdf(z) };
            let tail = if p > 0.5 { 1.0 - p } else { p };
            let back_tail = if p > 0.5 { 1.0 - back } else { back };
            // One ulp of z moves the tail's probability by about z^2 ulps (d ln Phi / dz ~ |z|).
            let tol = 1e-14 + 2.0 * z * z * f64::EPSILON;
            assert!((back_tail / tail - 1.0).abs() <= tol, "p = {p}: {back}");
        }
        assert!((quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-15);
        assert_eq!(quantile(0.0), f64::NEG_INFINITY);
        assert!(quantile(1.5).is_nan());
    }

    #[test]
    fn truncated_quantiles_stay_inside_and_match_the_closed_form() {
        // Mean 1, sd 2 on [0, 4]: the median solves Phi(z) = (Phi(-0.5) + Phi(1.5)) / 2.
        let m = truncated_quantile(1.0, 2.0, 0.0, 4.0, 0.5);
        let target = 0.5 * (cdf(-0.5) + cdf(1.5));
        assert!((cdf((m - 1.0) / 2.0) - target).abs() < 1e-15);
        assert_eq!(truncated_quantile(1.0, 2.0, 0.0, 4.0, 0.0), 0.0);
        assert_eq!(truncated_quantile(1.0, 2.0, 0.0, 4.0, 1.0), 4.0);
        // A window 8 to 9 sd above the mean: the quantiles are inside it and increasing.
        let xs: Vec<f64> =
            (0..=10).map(|i| truncated_quantile(0.0, 1.0, 8.0, 9.0, f64::from(i) / 10.0)).collect();
        assert!(xs.windows(2).all(|w| w[0] < w[1]) && xs[0] == 8.0 && xs[10] == 9.0, "{xs:?}");
        // Its median: the upper tails' mean, 1 - Phi(x) = (Q(8) + Q(9)) / 2, Q = erfc(z/sqrt2)/2.
        let q = |z: f64| 0.5 * erfc(z / SQRT_2);
        let med = xs[5];
        assert!((q(med) / (0.5 * (q(8.0) + q(9.0))) - 1.0).abs() < 1e-12, "{med}");
    }
}
