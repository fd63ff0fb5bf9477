//! The statistics of the report: quantiles, ROC AUC, effect size, rank correlation.

/// Finite values of `v`, sorted.
pub fn sorted_finite(v: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut s: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    s
}

/// Quantile `q` in [0, 1] of sorted values (linear interpolation); NaN when empty.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let pos = q * (n - 1) as f64;
            let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
            sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
        }
    }
}

/// Mean and sample standard deviation.
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var =
        if v.len() > 1 { v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    (m, var.sqrt())
}

/// Ranks (1-based, ties averaged) of `v` in the order given.
pub fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for k in i..=j {
            r[idx[k]] = avg;
        }
        i = j + 1;
    }
    r
}

/// ROC AUC of telling `pos` from `neg` by larger values (Mann-Whitney U / (n1 n2); ties count
/// one half). NaN when a group is empty.
pub fn auc(neg: &[f64], pos: &[f64]) -> f64 {
    if neg.is_empty() || pos.is_empty() {
        return f64::NAN;
    }
    let all: Vec<f64> = neg.iter().chain(pos).copied().collect();
    let r = ranks(&all);
    let n1 = pos.len() as f64;
    let r1: f64 = r[neg.len()..].iter().sum();
    (r1 - n1 * (n1 + 1.0) / 2.0) / (n1 * neg.len() as f64)
}

/// Cohen's d of `pos` against `neg` (pooled standard deviation); infinite when both groups are
/// constant and differ, NaN when a group is empty.
pub fn cohens_d(neg: &[f64], pos: &[f64]) -> f64 {
    if neg.is_empty() || pos.is_empty() {
        return f64::NAN;
    }
    let ((m0, s0), (m1, s1)) = (mean_sd(neg), mean_sd(pos));
    let (n0, n1) = (neg.len() as f64, pos.len() as f64);
    let dof = (n0 + n1 - 2.0).max(1.0);
    let pooled = (((n0 - 1.0) * s0 * s0 + (n1 - 1.0) * s1 * s1) / dof).sqrt();
    let diff = m1 - m0;
    if pooled > 0.0 {
        diff / pooled
    } else if diff == 0.0 {
        0.0
    } else {
        diff.signum() * f64::INFINITY
    }
}

/// Spearman rank correlation of `x` and `y` (pairs with a non-finite value left out); NaN when
/// fewer than 3 pairs or a constant side.
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let (xs, ys): (Vec<f64>, Vec<f64>) = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .unzip();
    if xs.len() < 3 {
        return f64::NAN;
    }
    let (rx, ry) = (ranks(&xs), ranks(&ys));
    let ((mx, sx), (my, sy)) = (mean_sd(&rx), mean_sd(&ry));
    if sx == 0.0 || sy == 0.0 {
        return f64::NAN;
    }
    let n = rx.len() as f64;
    rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum::<f64>() / ((n - 1.0) * sx * sy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auc_of_separated_tied_and_mixed_groups() {
        assert_eq!(auc(&[1.0, 2.0], &[3.0, 4.0]), 1.0);
        assert_eq!(auc(&[3.0, 4.0], &[1.0, 2.0]), 0.0);
        assert_eq!(auc(&[1.0, 1.0], &[1.0, 1.0]), 0.5);
        // One of four pairs is won by the negative: 3 / 4.
        assert_eq!(auc(&[1.0, 3.0], &[2.0, 4.0]), 0.75);
        assert!(auc(&[], &[1.0]).is_nan());
    }

    #[test]
    fn effect_size_quantiles_and_rank_correlation() {
        assert!((cohens_d(&[0.0, 2.0], &[2.0, 4.0]) - 2.0_f64.sqrt()).abs() < 1e-12);
        assert_eq!(cohens_d(&[1.0, 1.0], &[2.0, 2.0]), f64::INFINITY);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.5), 2.5);
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 25.0, 100.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
    }
}
