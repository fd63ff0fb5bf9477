//! Saltelli's sample for Sobol' indices (Saltelli 2002; Saltelli et al. 2010): two independent
//! matrices A and B of N base points (the first and last D coordinates of a 2D-dimensional
//! scrambled Sobol' sequence), and for each factor group g the matrix AB_g (A with the
//! group's columns from B) and, for second-order indices, BA_g (B with the group's columns
//! from A).
//!
//! The rows are laid out point by point, as SALib lays them out: for base point j the block
//! `A_j, AB_j^1, ..., AB_j^k, [BA_j^1, ..., BA_j^k,] B_j` of `k + 2` (or `2k + 2`) rows, so a
//! row's role and base point follow from its number, and a block is the unit that a missing
//! case removes from the estimators.

use crate::SensitivityError;
use crate::sequence::SobolSequence;

/// What a row of a Saltelli sample is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The row of matrix A.
    A,
    /// A with group `g`'s columns from B.
    AB(usize),
    /// B with group `g`'s columns from A (second order only).
    BA(usize),
    /// The row of matrix B.
    B,
}

/// The layout of a Saltelli sample: `n` base points, `groups` factors (groups), first or
/// second order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Base points N.
    pub n: u64,
    /// Factor groups k (the indices are per group).
    pub groups: usize,
    /// Whether the BA rows for second-order indices are there.
    pub second_order: bool,
}

impl Layout {
    /// Rows per base point: `k + 2`, or `2k + 2` with second order.
    pub fn rows_per_point(&self) -> usize {
        if self.second_order { 2 * self.groups + 2 } else { self.groups + 2 }
    }

    /// Number of rows, `N (k + 2)` or `N (2k + 2)`.
    pub fn len(&self) -> u64 {
        self.n * self.rows_per_point() as u64
    }

    /// Whether the sample has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The base point and role of row `row`.
    pub fn role(&self, row: u64) -> (u64, Role) {
        let per = self.rows_per_point() as u64;
        let (j, r) = (row / per, (row % per) as usize);
        let k = self.groups;
        let role = match r {
            0 => Role::A,
            r if r <= k => Role::AB(r - 1),
            r if r + 1 < self.rows_per_point() => Role::BA(r - 1 - k),
            _ => Role::B,
        };
        (j, role)
    }

    /// The row of base point `j` with role `role`.
    pub fn row(&self, j: u64, role: Role) -> u64 {
        let r = match role {
            Role::A => 0,
            Role::AB(g) => 1 + g,
            Role::BA(g) => 1 + self.groups + g,
            Role::B => self.rows_per_point() - 1,
        };
        j * self.rows_per_point() as u64 + r as u64
    }
}

/// A Saltelli sample in the unit hypercube, any row computed from its number.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The layout.
    pub layout: Layout,
    /// The group of each factor (column).
    group_of: Vec<usize>,
    /// The 2D-dimensional scrambled Sobol' sequence: A is its first D coordinates, B the rest.
    seq: SobolSequence,
}

impl Sample {
    /// The sample of `n` base points (a power of two, at least 2) for factors whose groups are
    /// `group_of` (every group in `0..k` used), scrambled from `seed`.
    pub fn new(
        n: u64,
        group_of: Vec<usize>,
        second_order: bool,
        seed: u64,
    ) -> Result<Self, SensitivityError> {
        if n < 2 || !n.is_power_of_two() || n > 1 << crate::sequence::BITS {
            return Err(SensitivityError::BasePoints { n });
        }
        let groups = check_groups(&group_of)?;
        let seq = SobolSequence::scrambled(2 * group_of.len(), seed)?;
        Ok(Sample { layout: Layout { n, groups, second_order }, group_of, seq })
    }

    /// Number of factors D (columns).
    pub fn factors(&self) -> usize {
        self.group_of.len()
    }

    /// Row `row` (< `layout.len()`) in [0, 1)^D, into `out` (D long).
    pub fn unit_row_into(&self, row: u64, out: &mut [f64]) {
        let (j, role) = self.layout.role(row);
        let d = self.group_of.len();
        for (i, o) in out.iter_mut().enumerate() {
            let from_b = match role {
                Role::A => false,
                Role::B => true,
                Role::AB(g) => self.group_of[i] == g,
                Role::BA(g) => self.group_of[i] != g,
            };
            *o = self.seq.coord(j, if from_b { d + i } else { i });
        }
    }
}

/// Checks that `group_of` is not empty and uses every group of `0..k`; returns k.
pub(crate) fn check_groups(group_of: &[usize]) -> Result<usize, SensitivityError> {
    let k = group_of.iter().max().map_or(0, |g| g + 1);
    if group_of.is_empty() {
        return Err(SensitivityError::NoFactors);
    }
    if let Some(g) = (0..k).find(|g| !group_of.contains(g)) {
        return Err(SensitivityError::EmptyGroup { group: g });
    }
    Ok(k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_follow_salib_layout() {
        let l = Layout { n: 4, groups: 3, second_order: true };
        assert_eq!(l.len(), 32);
        let roles: Vec<Role> = (0..8).map(|r| l.role(r).1).collect();
        use Role::*;
        assert_eq!(roles, vec![A, AB(0), AB(1), AB(2), BA(0), BA(1), BA(2), B]);
        for r in 0..l.len() {
            let (j, role) = l.role(r);
            assert_eq!(l.row(j, role), r);
        }
        let first = Layout { n: 4, groups: 3, second_order: false };
        assert_eq!((first.len(), first.role(6)), (20, (1, AB(0))));
        assert_eq!(first.role(14), (2, B));
    }

    /// AB_g takes exactly its group's columns from B; BA_g exactly the others.
    #[test]
    fn cross_matrices_swap_the_group_columns() {
        let s = Sample::new(8, vec![0, 1, 1, 2], true, 3).unwrap();
        let mut a = [0.0; 4];
        let mut b = [0.0; 4];
        let mut x = [0.0; 4];
        for j in 0..8 {
            s.unit_row_into(s.layout.row(j, Role::A), &mut a);
            s.unit_row_into(s.layout.row(j, Role::B), &mut b);
            assert!(a.iter().zip(&b).all(|(p, q)| p != q));
            for g in 0..3 {
                s.unit_row_into(s.layout.row(j, Role::AB(g)), &mut x);
                for i in 0..4 {
                    assert_eq!(x[i], if [0, 1, 1, 2][i] == g { b[i] } else { a[i] });
                }
                s.unit_row_into(s.layout.row(j, Role::BA(g)), &mut x);
                for i in 0..4 {
                    assert_eq!(x[i], if [0, 1, 1, 2][i] == g { a[i] } else { b[i] });
                }
            }
        }
    }

    #[test]
    fn bad_parameters_are_errors() {
        assert!(Sample::new(100, vec![0], false, 0).unwrap_err().to_string().contains("100"));
        assert!(Sample::new(1, vec![0], false, 0).is_err());
        let e = Sample::new(8, vec![0, 2], false, 0).unwrap_err().to_string();
        assert!(e.contains("group 1"), "{e}");
        assert!(Sample::new(8, vec![], false, 0).is_err());
    }
}
