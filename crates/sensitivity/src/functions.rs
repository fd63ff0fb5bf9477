//! Test functions of sensitivity analysis with known indices, on the unit hypercube: the
//! estimators are checked against them (and SALib against the same outputs).

use std::f64::consts::PI;

/// The Ishigami function's constants (Ishigami and Homma 1990), as SALib and most papers use.
pub const ISHIGAMI_A: f64 = 7.0;
/// See [`ISHIGAMI_A`].
pub const ISHIGAMI_B: f64 = 0.1;

/// `sin X1 + a sin^2 X2 + b X3^4 sin X1` with `X_i = -pi + 2 pi x_i`, x in [0, 1)^3.
pub fn ishigami(x: &[f64]) -> f64 {
    let [x1, x2, x3] = [0, 1, 2].map(|i| -PI + 2.0 * PI * x[i]);
    x1.sin() + ISHIGAMI_A * x2.sin().powi(2) + ISHIGAMI_B * x3.powi(4) * x1.sin()
}

/// The Ishigami function's analytic indices: `(S1, ST, S13)`, from its variance
/// decomposition `V1 = (1 + b pi^4 / 5)^2 / 2`, `V2 = a^2 / 8`, `V3 = 0`,
/// `V13 = 8 b^2 pi^8 / 225` (the only interaction).
pub fn ishigami_indices() -> ([f64; 3], [f64; 3], f64) {
    let (a, b) = (ISHIGAMI_A, ISHIGAMI_B);
    let v1 = 0.5 * (1.0 + b * PI.powi(4) / 5.0).powi(2);
    let v2 = a * a / 8.0;
    let v13 = 8.0 * b * b * PI.powi(8) / 225.0;
    let v = v1 + v2 + v13;
    ([v1 / v, v2 / v, 0.0], [(v1 + v13) / v, v2 / v, v13 / v], v13 / v)
}

/// Sobol's G-function `prod_i (|4 x_i - 2| + a_i) / (1 + a_i)` on [0, 1)^d.
pub fn g_function(a: &[f64], x: &[f64]) -> f64 {
    a.iter().zip(x).map(|(a, x)| ((4.0 * x - 2.0).abs() + a) / (1.0 + a)).product()
}

/// The G-function's analytic indices `(S1, ST)`: with `V_i = 1 / (3 (1 + a_i)^2)` and
/// `V = prod (1 + V_i) - 1`, `S1_i = V_i / V` and `ST_i = V_i prod_{j != i} (1 + V_j) / V`.
pub fn g_function_indices(a: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let vi: Vec<f64> = a.iter().map(|a| 1.0 / (3.0 * (1.0 + a).powi(2))).collect();
    let all: f64 = vi.iter().map(|v| 1.0 + v).product();
    let v = all - 1.0;
    let s1 = vi.iter().map(|x| x / v).collect();
    let st = vi.iter().map(|x| x * all / (1.0 + x) / v).collect();
    (s1, st)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The analytic values as the literature prints them (Saltelli et al. 2008, "Global
    /// Sensitivity Analysis: The Primer", for a = 7, b = 0.1).
    #[test]
    fn analytic_values_are_the_published_ones() {
        let (s1, st, s13) = ishigami_indices();
        for (got, want) in [(s1[0], 0.3139), (s1[1], 0.4424), (st[0], 0.5576), (st[2], 0.2437)] {
            assert!((got - want).abs() < 1e-4, "{got} vs {want}");
        }
        assert!((s13 - 0.2437).abs() < 1e-4 && s1[2] == 0.0);
        // The G-function's indices add up with their one interaction-free decomposition.
        let (s1, st) = g_function_indices(&[0.0, 1.0]);
        let (v1, v2) = (1.0 / 3.0, 1.0 / 12.0);
        let v = (1.0 + v1) * (1.0 + v2) - 1.0;
        assert!((s1[0] - v1 / v).abs() < 1e-15 && (st[1] - (v2 + v1 * v2) / v).abs() < 1e-15);
    }
}
