//! Torsion finite elements (eq. 2-7): 2-node linear elements with shape functions
//! `\[1 - zeta, zeta\]`, consistent mass, and Rayleigh damping.

/// Polar second moment of area of a solid round section \[m^4\].
pub fn polar_moment_m4(diameter_m: f64) -> f64 {
    std::f64::consts::PI * diameter_m.powi(4) / 32.0
}

/// One element's matrices, 2x2, row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementMatrices {
    /// Consistent mass `rho Ip Le [\[1/3, 1/6\], \[1/6, 1/3\]]` \[kg m^2\] (eq. 5 integrated).
    pub mass: [[f64; 2]; 2],
    /// Stiffness `G Ip / Le [\[1, -1\], \[-1, 1\]]` \[N m/rad\] (eq. 6 integrated).
    pub stiffness: [[f64; 2]; 2],
}

/// Matrices of one element of length `le_m`.
pub fn element(
    le_m: f64,
    diameter_m: f64,
    shear_modulus_pa: f64,
    density_kg_m3: f64,
) -> ElementMatrices {
    let ip = polar_moment_m4(diameter_m);
    let m = density_kg_m3 * ip * le_m;
    let k = shear_modulus_pa * ip / le_m;
    ElementMatrices {
        mass: [[m / 3.0, m / 6.0], [m / 6.0, m / 3.0]],
        stiffness: [[k, -k], [-k, k]],
    }
}

/// Assembles `elements` equal elements of a shaft into global matrices (dense, `n x n`),
/// between global DOF `from` and `to`; `next_dof` hands out the interior nodes' indices.
/// Damping is `alpha M + beta K` of this shaft alone (eq. 7).
pub struct ShaftAssembly<'a> {
    /// Global mass matrix.
    pub mass: &'a mut nalgebra::DMatrix<f64>,
    /// Global stiffness matrix.
    pub stiffness: &'a mut nalgebra::DMatrix<f64>,
    /// Global damping matrix.
    pub damping: &'a mut nalgebra::DMatrix<f64>,
}

impl ShaftAssembly<'_> {
    /// Adds one element between global DOFs `a` and `b`.
    pub fn add_element(&mut self, a: usize, b: usize, e: &ElementMatrices, alpha: f64, beta: f64) {
        let idx = [a, b];
        for i in 0..2 {
            for j in 0..2 {
                let (m, k) = (e.mass[i][j], e.stiffness[i][j]);
                self.mass[(idx[i], idx[j])] += m;
                self.stiffness[(idx[i], idx[j])] += k;
                self.damping[(idx[i], idx[j])] += alpha * m + beta * k;
            }
        }
    }
}

/// Natural frequencies \[rad/s\] of the undamped system `M x'' + K x = 0`, ascending, via the
/// Cholesky factor of M (symmetric positive definite). Zero (rigid) modes come out as ~0.
pub fn natural_frequencies(
    mass: &nalgebra::DMatrix<f64>,
    stiffness: &nalgebra::DMatrix<f64>,
) -> Vec<f64> {
    let l = mass.clone().cholesky().expect("mass matrix is positive definite").l();
    let linv = l.clone().try_inverse().expect("Cholesky factor is invertible");
    let a = &linv * stiffness * linv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let mut w: Vec<f64> = a.symmetric_eigenvalues().iter().map(|&l| l.max(0.0).sqrt()).collect();
    w.sort_by(f64::total_cmp);
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// Fixed-free shaft of `n` elements: first torsional frequency against the closed form
    /// `(pi / 2) sqrt(G / rho) / L`.
    fn first_frequency_fixed_free(n: usize) -> f64 {
        let (l, d, g, rho) = (0.3, 0.05, 79.3e9, 7820.0);
        let dofs = n + 1;
        let mut m = DMatrix::zeros(dofs, dofs);
        let mut k = DMatrix::zeros(dofs, dofs);
        let mut c = DMatrix::zeros(dofs, dofs);
        let e = element(l / n as f64, d, g, rho);
        let mut asm = ShaftAssembly { mass: &mut m, stiffness: &mut k, damping: &mut c };
        for i in 0..n {
            asm.add_element(i, i + 1, &e, 0.0, 0.0);
        }
        // Fixed at node 0: drop its row and column.
        let m = m.remove_row(0).remove_column(0);
        let k = k.remove_row(0).remove_column(0);
        natural_frequencies(&m, &k)[0]
    }

    #[test]
    fn fixed_free_shaft_converges_at_second_order() {
        let exact = std::f64::consts::FRAC_PI_2 * (79.3e9_f64 / 7820.0).sqrt() / 0.3;
        let errs: Vec<f64> = [2, 4, 8, 16, 32]
            .iter()
            .map(|&n| (first_frequency_fixed_free(n) - exact) / exact)
            .collect();
        // Consistent mass overestimates the frequency (upper bound, Rayleigh-Ritz).
        assert!(errs.iter().all(|&e| e > 0.0), "{errs:?}");
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!((order - 2.0).abs() < 0.05, "observed order {order}, errors {errs:?}");
        }
        assert!(errs[4] < 1e-3, "{errs:?}");
    }
}
