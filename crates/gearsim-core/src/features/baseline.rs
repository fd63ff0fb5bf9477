//! Baseline-aware indicators: a case's features judged against its own unit's healthy
//! history, as condition monitoring judges a machine against its own past rather than against
//! other machines. Two kinds, both pure functions of the case's feature values and the
//! history's statistics, so a sweep (or `gearsim features`) can compute them once the history
//! is complete, deterministically:
//!
//! * **NA4\* and FM4\*** (Zakrajsek, Townsend and Decker 1993, with an ensemble of M' > 1
//!   records; Decker 2002): NA4's and FM4's fourth moments over the *healthy history's* mean
//!   variance of the residual and difference signals instead of the case's own, so a fault that
//!   raises the variance raises the indicator instead of cancelling in its own denominator.
//!   From the per-case columns: `na4* = na4 (var_r / mean healthy var_r)^2`, as `na4 = m4 /
//!   var_r^2` (likewise FM4 with the difference signal).
//! * **Unit-normalised columns**: every feature as a z-score against the same unit's healthy
//!   records, `(x - mean) / std`, which removes what makes units differ when healthy (their
//!   manufacturing scatter, their transfer path) and keeps what the fault changes.
//!
//! In order of use: [`BaselinePlan::new`] from the feature columns (names and units, the
//! extractor's), [`BaselineAccumulator`] fed the unit's healthy records one at a time and
//! [`BaselineAccumulator::finish`] into [`BaselineStats`], then [`BaselinePlan::normalise`] of
//! each case of the unit. `docs/features.md` ("Baseline-aware indicators") says what the
//! history must be.

use thiserror::Error;

/// Why a healthy history cannot normalise.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BaselineError {
    /// A record with another number of values than the columns.
    #[error("baseline record {record} has {len} values, the feature columns are {expected}")]
    RecordLength {
        /// 0-based index of the record in the history.
        record: usize,
        /// Its length.
        len: usize,
        /// The number of feature columns.
        expected: usize,
    },
    /// A case record with another number of values than the history's columns.
    #[error("the case has {len} feature values, the healthy history's columns are {expected}")]
    CaseLength {
        /// Its length.
        len: usize,
        /// The number of columns of the history.
        expected: usize,
    },
    /// Too few records for a spread.
    #[error("a healthy history of {records} records: at least {min} are needed for a spread")]
    TooFew {
        /// Records given.
        records: usize,
        /// Records needed.
        min: usize,
    },
}

/// Fewest healthy records a history must have: a standard deviation needs two.
pub const MIN_RECORDS: usize = 2;

/// Per feature column: the healthy history's count of finite values, mean and sample standard
/// deviation (`n - 1` in the denominator).
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineStats {
    /// Records with a finite value, per column.
    pub count: Vec<u64>,
    /// Mean of the finite values, per column (NaN with none).
    pub mean: Vec<f64>,
    /// Sample standard deviation of the finite values, per column (NaN with fewer than 2).
    pub std: Vec<f64>,
}

/// Accumulates a healthy history one record at a time (Welford's update, so a long history
/// with a large mean loses no precision), in the order given: the same records in the same
/// order give the same bits.
#[derive(Debug, Clone)]
pub struct BaselineAccumulator {
    records: usize,
    count: Vec<u64>,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl BaselineAccumulator {
    /// An empty history of `columns` feature columns.
    pub fn new(columns: usize) -> Self {
        Self {
            records: 0,
            count: vec![0; columns],
            mean: vec![0.0; columns],
            m2: vec![0.0; columns],
        }
    }

    /// Adds one healthy record (its feature values in column order). A non-finite value (a
    /// feature the record could not have) is left out of its column only.
    pub fn push(&mut self, record: &[f64]) -> Result<(), BaselineError> {
        if record.len() != self.mean.len() {
            return Err(BaselineError::RecordLength {
                record: self.records,
                len: record.len(),
                expected: self.mean.len(),
            });
        }
        self.records += 1;
        for (((&x, n), mean), m2) in
            record.iter().zip(&mut self.count).zip(&mut self.mean).zip(&mut self.m2)
        {
            if x.is_finite() {
                *n += 1;
                let d = x - *mean;
                *mean += d / *n as f64;
                *m2 += d * (x - *mean);
            }
        }
        Ok(())
    }

    /// Records pushed.
    pub fn records(&self) -> usize {
        self.records
    }

    /// The mean of each column's finite values (NaN where there is none): the level of a
    /// history too short for a spread (the nearest records of a condition).
    pub fn means(&self) -> Vec<f64> {
        self.count.iter().zip(&self.mean).map(|(&n, &m)| if n > 0 { m } else { f64::NAN }).collect()
    }

    /// The history without one of its records (`record`, as it was pushed): the reverse of
    /// Welford's update, `mean' = (n mean - x) / (n - 1)`, `m2' = m2 - (x - mean') (x - mean)`.
    /// A healthy record is judged against the others of its unit, never itself; this gives
    /// that history without summing the others again for each record.
    pub fn without(&self, record: &[f64]) -> Result<BaselineAccumulator, BaselineError> {
        if record.len() != self.mean.len() {
            return Err(BaselineError::RecordLength {
                record: self.records,
                len: record.len(),
                expected: self.mean.len(),
            });
        }
        let mut out = self.clone();
        out.records = self.records.saturating_sub(1);
        for (((&x, n), mean), m2) in
            record.iter().zip(&mut out.count).zip(&mut out.mean).zip(&mut out.m2)
        {
            if !x.is_finite() || *n == 0 {
                continue;
            }
            *n -= 1;
            if *n == 0 {
                (*mean, *m2) = (0.0, 0.0);
                continue;
            }
            let rest = ((*n + 1) as f64 * *mean - x) / *n as f64;
            *m2 = (*m2 - (x - rest) * (x - *mean)).max(0.0);
            *mean = rest;
        }
        Ok(out)
    }

    /// The statistics of the history.
    pub fn finish(&self) -> Result<BaselineStats, BaselineError> {
        if self.records < MIN_RECORDS {
            return Err(BaselineError::TooFew { records: self.records, min: MIN_RECORDS });
        }
        let nan_unless = |ok: bool, v: f64| if ok { v } else { f64::NAN };
        Ok(BaselineStats {
            count: self.count.clone(),
            mean: self.count.iter().zip(&self.mean).map(|(&n, &m)| nan_unless(n > 0, m)).collect(),
            std: self
                .count
                .iter()
                .zip(&self.m2)
                .map(|(&n, &m2)| nan_unless(n >= 2, (m2 / (n - 1).max(1) as f64).sqrt()))
                .collect(),
        })
    }
}

/// Which per-case columns a baseline normalises, and the names of the columns it gives.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselinePlan {
    /// Per signal with NA4 or FM4: `(name of the starred column, column of the indicator,
    /// column of its signal's variance)`.
    starred: Vec<(String, usize, usize)>,
    /// Columns given a z-score, with the z-score's name.
    scored: Vec<(String, usize)>,
}

/// Per-case indicators with a starred form: (indicator, the variance it is normalised by).
const STARRED: [(&str, &str); 2] = [("na4", "tsa_residual_var"), ("fm4", "tsa_difference_var")];

/// Whether a column is an index or a count, not a measurement: no z-score (the worst tooth's
/// number, the revolutions averaged).
fn is_index(feature: &str) -> bool {
    super::is_bookkeeping(feature) || feature.ends_with("worst_tooth")
}

impl BaselinePlan {
    /// The plan for per-case feature columns `names` (`<signal>__<feature>`, as
    /// [`super::FeatureExtractor::feature_names`] gives them, with their units).
    pub fn new(names: &[(String, String)]) -> Self {
        let column = |name: &str| names.iter().position(|(n, _)| n == name);
        let mut starred = Vec::new();
        let mut scored = Vec::new();
        for (i, (name, _)) in names.iter().enumerate() {
            let Some((signal, feature)) = name.split_once("__") else { continue };
            for (indicator, variance) in STARRED {
                if feature == indicator
                    && let Some(v) = column(&format!("{signal}__{variance}"))
                {
                    starred.push((format!("{signal}__{indicator}_star"), i, v));
                }
            }
            if !is_index(feature) {
                scored.push((format!("{name}_base_z"), i));
            }
        }
        Self { starred, scored }
    }

    /// The `(name, unit)` of the columns [`Self::normalise`] gives, in its order: the starred
    /// indicators, then a z-score per measured column. All dimensionless.
    pub fn columns(&self) -> Vec<(String, String)> {
        let names = self.starred.iter().map(|s| &s.0).chain(self.scored.iter().map(|s| &s.0));
        names.map(|n| (n.clone(), "-".to_string())).collect()
    }

    /// The baseline-aware values of one case's `record` (its per-case feature values, in
    /// the columns' order) against its unit's healthy history `stats`, into `out` (cleared
    /// first), in the order of [`Self::columns`]. A value is NaN where the case's value is
    /// not finite, the history has no finite value of that column, or (z-scores) its spread
    /// is zero or unknown.
    pub fn normalise(
        &self,
        stats: &BaselineStats,
        record: &[f64],
        out: &mut Vec<f64>,
    ) -> Result<(), BaselineError> {
        if record.len() != stats.mean.len() {
            return Err(BaselineError::CaseLength {
                len: record.len(),
                expected: stats.mean.len(),
            });
        }
        out.clear();
        for &(_, indicator, variance) in &self.starred {
            let base = stats.mean[variance];
            let v = record[indicator] * (record[variance] / base).powi(2);
            out.push(if base > 0.0 && v.is_finite() { v } else { f64::NAN });
        }
        for &(_, i) in &self.scored {
            let (mean, std) = (stats.mean[i], stats.std[i]);
            let z = (record[i] - mean) / std;
            out.push(if std > 0.0 && z.is_finite() { z } else { f64::NAN });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::time_domain::normalized_even_moment;
    use crate::rng::GaussianRng;

    fn columns(names: &[&str]) -> Vec<(String, String)> {
        names.iter().map(|n| (n.to_string(), "-".to_string())).collect()
    }

    #[test]
    fn features_baseline_statistics_are_the_sample_mean_and_std() {
        // Three records of two columns, one with a missing value: mean and sample std by
        // hand (column 0: 1, 2, 6 -> mean 3, std sqrt(((4 + 1 + 9) / 2)) = sqrt(7)).
        let mut acc = BaselineAccumulator::new(2);
        for r in [[1.0, 1e9 + 1.0], [2.0, f64::NAN], [6.0, 1e9 + 3.0]] {
            acc.push(&r).unwrap();
        }
        let st = acc.finish().unwrap();
        assert_eq!(st.count, vec![3, 2]);
        assert!((st.mean[0] - 3.0).abs() < 1e-15 && (st.std[0] - 7f64.sqrt()).abs() < 1e-15);
        // A large mean with a small spread keeps its precision (Welford).
        assert_eq!(st.mean[1], 1e9 + 2.0);
        assert!((st.std[1] - 2f64.sqrt()).abs() < 1e-6, "{}", st.std[1]);
        let e = acc.push(&[1.0]).unwrap_err();
        assert_eq!(e.to_string(), "baseline record 3 has 1 values, the feature columns are 2");
        let mut one = BaselineAccumulator::new(2);
        one.push(&[1.0, 2.0]).unwrap();
        assert_eq!(one.finish().unwrap_err(), BaselineError::TooFew { records: 1, min: 2 });
    }

    #[test]
    fn features_baseline_leaving_one_record_out_is_the_history_of_the_others() {
        // Five records, one with a gap; leaving each out must give what the other four give
        // when pushed afresh (mean and std to rounding), and the record count drops by one.
        let records = [
            [1.5, 1e6 + 2.0, 3.0],
            [2.5, 1e6 + 1.0, f64::NAN],
            [0.5, 1e6 + 7.0, 4.0],
            [4.0, 1e6 + 3.0, 9.0],
            [3.0, 1e6 + 5.0, 1.0],
        ];
        let mut all = BaselineAccumulator::new(3);
        records.iter().for_each(|r| all.push(r).unwrap());
        for skip in 0..records.len() {
            let mut others = BaselineAccumulator::new(3);
            for (i, r) in records.iter().enumerate() {
                if i != skip {
                    others.push(r).unwrap();
                }
            }
            let want = others.finish().unwrap();
            let got = all.without(&records[skip]).unwrap().finish().unwrap();
            assert_eq!(got.count, want.count, "left out {skip}");
            for c in 0..3 {
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
                assert!(close(got.mean[c], want.mean[c]), "mean {c}, left out {skip}");
                assert!(close(got.std[c], want.std[c]), "std {c}, left out {skip}");
            }
        }
        // Two records minus one: too few for a spread.
        let mut two = BaselineAccumulator::new(1);
        two.push(&[1.0]).unwrap();
        two.push(&[2.0]).unwrap();
        let e = two.without(&[2.0]).unwrap().finish().unwrap_err();
        assert_eq!(e, BaselineError::TooFew { records: 1, min: 2 });
    }

    #[test]
    fn features_baseline_na4_star_is_the_kurtosis_over_the_healthy_variance() {
        // Healthy residuals: unit-variance noise. A faulty residual: the same noise doubled,
        // plus an impulse. NA4 of the faulty record divides by its own (larger) variance;
        // NA4* by the healthy mean variance, computed here straight from the signals: m4 of
        // the faulty residual over (mean of the healthy variances)^2.
        let names = columns(&["acc__na4", "acc__tsa_residual_var", "acc__tsa_revolutions"]);
        let plan = BaselinePlan::new(&names);
        let mut g = GaussianRng::new(9);
        let var = |x: &[f64]| {
            let m = x.iter().sum::<f64>() / x.len() as f64;
            x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64
        };
        let mut acc = BaselineAccumulator::new(3);
        let mut healthy_vars = Vec::new();
        for _ in 0..5 {
            let r: Vec<f64> = (0..2048).map(|_| g.next_gaussian()).collect();
            healthy_vars.push(var(&r));
            acc.push(&[normalized_even_moment(&r, 4, 1.0), var(&r), 40.0]).unwrap();
        }
        let stats = acc.finish().unwrap();
        let mut faulty: Vec<f64> = (0..2048).map(|_| 2.0 * g.next_gaussian()).collect();
        faulty[100] += 40.0;
        let record = [normalized_even_moment(&faulty, 4, 1.0), var(&faulty), 40.0];
        let mut out = Vec::new();
        plan.normalise(&stats, &record, &mut out).unwrap();
        let mean_var = healthy_vars.iter().sum::<f64>() / 5.0;
        let m = faulty.iter().sum::<f64>() / 2048.0;
        let m4 = faulty.iter().map(|v| (v - m).powi(4)).sum::<f64>() / 2048.0;
        let names_out: Vec<String> = plan.columns().into_iter().map(|c| c.0).collect();
        assert_eq!(names_out, ["acc__na4_star", "acc__na4_base_z", "acc__tsa_residual_var_base_z"]);
        assert!((out[0] / (m4 / (mean_var * mean_var)) - 1.0).abs() < 1e-12, "{out:?}");
        // The variance quadrupled: NA4* is about 16 x NA4 (4^2), which the fault's own
        // variance had cancelled.
        assert!(out[0] > 12.0 * record[0], "{} vs {}", out[0], record[0]);
        // z-scores against the history: the variance stands far out, the revolutions get none.
        assert!(out[2] > 50.0, "{out:?}");
    }

    #[test]
    fn features_baseline_z_scores_and_nan_policy() {
        let names = columns(&["a__rms", "a__gear1_worst_tooth", "a__fm4", "b__fm4"]);
        let plan = BaselinePlan::new(&names);
        // No variance columns: no starred FM4; the worst tooth gets no z-score.
        let cols: Vec<String> = plan.columns().into_iter().map(|c| c.0).collect();
        assert_eq!(cols, ["a__rms_base_z", "a__fm4_base_z", "b__fm4_base_z"]);
        let mut acc = BaselineAccumulator::new(4);
        for r in [[1.0, 3.0, 3.0, 5.0], [3.0, 7.0, 3.0, f64::NAN]] {
            acc.push(&r).unwrap();
        }
        let stats = acc.finish().unwrap();
        let mut out = Vec::new();
        plan.normalise(&stats, &[4.0, 1.0, 3.0, 6.0], &mut out).unwrap();
        // rms: mean 2, std sqrt(2): z = 2 / sqrt(2). fm4 of `a`: no spread, NaN; of `b`: one
        // healthy value, no spread, NaN.
        assert!((out[0] - 2f64.sqrt()).abs() < 1e-15);
        assert!(out[1].is_nan() && out[2].is_nan());
        let e = plan.normalise(&stats, &[1.0], &mut out).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the case has 1 feature values, the healthy history's columns are 4"
        );
    }
}
