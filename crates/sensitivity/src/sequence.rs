//! The Sobol' sequence (Sobol' 1967; Bratley and Fox 1988) on Joe and Kuo's direction numbers,
//! in Gray-code order (Antonov and Saleev 1979, the order scipy and SALib give), optionally
//! scrambled by a random linear matrix scramble and a digital shift (Matousek 1998), which
//! keep every (t, m, s)-net property of the points while making their errors estimable.
//!
//! Point `i` is computed from its number alone (`O(dims x 32)`), so a design built on the
//! sequence gives any row without the rows before it and holds only the direction numbers.

use gearsim_core::rng::{SplitMix64, mix64};

use crate::SensitivityError;
use crate::directions::JOE_KUO;

/// Binary digits of every coordinate: points are multiples of 2^-32.
pub const BITS: usize = 32;

/// Most dimensions the direction-number table holds.
pub const MAX_DIMS: usize = JOE_KUO.len() + 1;

/// The Sobol' sequence in `dims` dimensions, plain or scrambled.
#[derive(Debug, Clone, PartialEq)]
pub struct SobolSequence {
    /// `v[j][b]`: direction number `b` of dimension `j`, its first binary digit in bit 31.
    v: Vec<[u32; BITS]>,
    /// The digital shift of each dimension (0 for the plain sequence).
    shift: Vec<u32>,
}

impl SobolSequence {
    /// The plain (unscrambled) sequence: point 0 is the origin.
    pub fn new(dims: usize) -> Result<Self, SensitivityError> {
        if dims == 0 || dims > MAX_DIMS {
            return Err(SensitivityError::Dimensions { dims, max: MAX_DIMS });
        }
        let mut v = Vec::with_capacity(dims);
        v.push(std::array::from_fn(|b| 1u32 << (BITS - 1 - b)));
        for &(s, a, m) in &JOE_KUO[..dims - 1] {
            let s = s as usize;
            let mut d = [0u32; BITS];
            for b in 0..BITS {
                d[b] = if b < s {
                    m[b] << (BITS - 1 - b)
                } else {
                    // Bratley and Fox's recurrence: v_b = v_{b-s} ^ (v_{b-s} >> s) ^ the inner
                    // coefficients' terms.
                    let mut x = d[b - s] ^ (d[b - s] >> s);
                    for k in 1..s {
                        if (a >> (s - 1 - k)) & 1 == 1 {
                            x ^= d[b - k];
                        }
                    }
                    x
                };
            }
            v.push(d);
        }
        Ok(SobolSequence { v, shift: vec![0; dims] })
    }

    /// The sequence scrambled from `seed`: each dimension's direction numbers multiplied by its
    /// own random lower-triangular binary matrix with a unit diagonal, then a random digital
    /// shift. The same seed gives the same points.
    pub fn scrambled(dims: usize, seed: u64) -> Result<Self, SensitivityError> {
        let mut seq = Self::new(dims)?;
        let mut rng = SplitMix64(mix64(seed ^ 0x5C4A_3B1E_D000_0000));
        for j in 0..dims {
            // Row r of the matrix, as a mask over digits 0..=r (digit c in bit 31 - c).
            let rows: [u32; BITS] = std::array::from_fn(|r| {
                let above = if r == 0 { 0 } else { !((1u32 << (BITS - r)) - 1) };
                let random = (rng.next_u64() >> 32) as u32 & above;
                random | (1 << (BITS - 1 - r))
            });
            for d in seq.v[j].iter_mut() {
                let x = *d;
                *d = rows
                    .iter()
                    .enumerate()
                    .fold(0, |acc, (r, m)| acc | (((m & x).count_ones() & 1) << (BITS - 1 - r)));
            }
            seq.shift[j] = (rng.next_u64() >> 32) as u32;
        }
        Ok(seq)
    }

    /// Number of dimensions.
    pub fn dims(&self) -> usize {
        self.v.len()
    }

    /// Coordinate `j` of point `i` as its 32 binary digits.
    pub fn digits(&self, i: u64, j: usize) -> u32 {
        let mut g = i ^ (i >> 1);
        let mut x = self.shift[j];
        let mut b = 0;
        while g != 0 && b < BITS {
            if g & 1 == 1 {
                x ^= self.v[j][b];
            }
            g >>= 1;
            b += 1;
        }
        x
    }

    /// Coordinate `j` of point `i` in [0, 1).
    pub fn coord(&self, i: u64, j: usize) -> f64 {
        f64::from(self.digits(i, j)) * (1.0 / (1u64 << BITS) as f64)
    }

    /// Point `i` (< 2^32) into `out` (`dims` long).
    pub fn point_into(&self, i: u64, out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.coord(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first points of the 2-d sequence, by hand from the definition.
    #[test]
    fn first_points_are_the_textbook_ones() {
        let s = SobolSequence::new(2).unwrap();
        let pts: Vec<(f64, f64)> = (0..8).map(|i| (s.coord(i, 0), s.coord(i, 1))).collect();
        assert_eq!(
            pts,
            vec![
                (0.0, 0.0),
                (0.5, 0.5),
                (0.75, 0.25),
                (0.25, 0.75),
                (0.375, 0.375),
                (0.875, 0.875),
                (0.625, 0.125),
                (0.125, 0.625)
            ]
        );
    }

    /// Every 2^m first points put exactly one point in each elementary interval of length
    /// 2^-m in each coordinate (the net property), scrambled or not.
    #[test]
    fn each_dimension_is_stratified() {
        for seq in [SobolSequence::new(40).unwrap(), SobolSequence::scrambled(40, 9).unwrap()] {
            for j in 0..40 {
                let mut seen = [false; 256];
                for i in 0..256 {
                    let cell = (seq.digits(i, j) >> 24) as usize;
                    assert!(!seen[cell], "dimension {j}: cell {cell} twice");
                    seen[cell] = true;
                }
            }
        }
    }

    /// Whether the first 2^m points of dimensions `j` and `k` form a (t, m, 2)-net: every
    /// elementary box of 2^-a by 2^-b with a + b = m - t holds exactly 2^t points.
    fn is_net(s: &SobolSequence, j: usize, k: usize, m: u32, t: u32) -> bool {
        (0..=m - t).all(|a| {
            let b = m - t - a;
            let mut cells = vec![0u32; 1 << (m - t)];
            for i in 0..1u64 << m {
                let top = |d: u32, n: u32| if n == 0 { 0 } else { d >> (32 - n) };
                let (x, y) = (top(s.digits(i, j), a), top(s.digits(i, k), b));
                cells[((u64::from(x) << b) | u64::from(y)) as usize] += 1;
            }
            cells.iter().all(|&c| c == 1 << t)
        })
    }

    /// Scrambling keeps the quality parameter t of every two-dimensional projection (the
    /// linear matrix scramble and the digital shift map nets to nets), and the points depend
    /// on the seed.
    #[test]
    fn scrambling_keeps_every_projection_a_net_of_the_same_quality() {
        let plain = SobolSequence::new(12).unwrap();
        let a = SobolSequence::scrambled(12, 1).unwrap();
        let b = SobolSequence::scrambled(12, 2).unwrap();
        assert_ne!(a.coord(5, 3), b.coord(5, 3));
        assert_eq!(a, SobolSequence::scrambled(12, 1).unwrap());
        let m = 10;
        for j in 0..12 {
            for k in j + 1..12 {
                let t = (0..=m).find(|&t| is_net(&plain, j, k, m, t)).unwrap();
                assert!(t <= 4, "({j}, {k}): t = {t}");
                for s in [&a, &b] {
                    assert!(is_net(s, j, k, m, t), "({j}, {k}) lost its t = {t}");
                }
                if t > 0 {
                    assert!(!is_net(&a, j, k, m, t - 1), "({j}, {k}): scrambled better?");
                }
            }
        }
    }

    #[test]
    fn too_many_dimensions_is_an_error() {
        assert!(SobolSequence::new(MAX_DIMS).is_ok());
        let e = SobolSequence::new(MAX_DIMS + 1).unwrap_err().to_string();
        assert!(e.contains("257") && e.contains("256"), "{e}");
    }
}
