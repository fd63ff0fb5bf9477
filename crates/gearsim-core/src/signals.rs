//! Where samples go: the solver pushes one row of signal values per output sample into an
//! [`Observer`]; [`SignalBuffer`] keeps them in memory, column by column.

use crate::model::SignalSpec;

/// Receives output samples. `values` follows the order of the signals given to
/// [`Observer::start`]: [`crate::Model::signals`], or those a [`crate::solver::Recording`] keeps.
pub trait Observer {
    /// Called once before the first sample with the signal list and the number of samples.
    fn start(&mut self, _signals: &[SignalSpec], _samples: usize) {}
    /// One sample at time `t_s`.
    fn sample(&mut self, t_s: f64, values: &[f64]);
    /// Polled between samples: return `true` to stop the run (time limit, Ctrl-C).
    fn cancelled(&self) -> bool {
        false
    }
}

/// All samples of a run, one column per signal.
#[derive(Debug, Clone, Default)]
pub struct SignalBuffer {
    /// Signal names and units.
    pub signals: Vec<SignalSpec>,
    /// Sample times \[s\].
    pub t_s: Vec<f64>,
    /// One column per signal.
    pub columns: Vec<Vec<f64>>,
}

impl SignalBuffer {
    /// The column of a named signal.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        index_of(&self.signals, name).map(|i| self.columns[i].as_slice())
    }

    /// Index of the first sample at or after `t_s`.
    pub fn index_at(&self, t_s: f64) -> usize {
        first_at(&self.t_s, t_s)
    }

    /// The buffer as a [`SignalView`].
    pub fn view(&self) -> SignalView<'_> {
        SignalView {
            signals: &self.signals,
            t_s: &self.t_s,
            columns: self.columns.iter().map(Vec::as_slice).collect(),
        }
    }
}

/// Index of the signal named `name` in `signals`.
fn index_of(signals: &[SignalSpec], name: &str) -> Option<usize> {
    signals.iter().position(|s| s.name == name)
}

/// Index of the first of the sample times `times_s` at or after `t_s`.
fn first_at(times_s: &[f64], t_s: f64) -> usize {
    times_s.partition_point(|&t| t < t_s - 1e-12)
}

/// A [`SignalBuffer`] read in place: its signals, times and columns borrowed, the columns
/// possibly from another buffer (a sensor record whose columns are the simulation's own,
/// [`crate::case::SensorRecord`]).
#[derive(Debug, Clone)]
pub struct SignalView<'a> {
    /// Signal names and units.
    pub signals: &'a [SignalSpec],
    /// Sample times \[s\].
    pub t_s: &'a [f64],
    /// One column per signal.
    pub columns: Vec<&'a [f64]>,
}

impl<'a> SignalView<'a> {
    /// The column of a named signal.
    pub fn get(&self, name: &str) -> Option<&'a [f64]> {
        index_of(self.signals, name).map(|i| self.columns[i])
    }

    /// Index of the first sample at or after `t_s`.
    pub fn index_at(&self, t_s: f64) -> usize {
        first_at(self.t_s, t_s)
    }
}

impl Observer for SignalBuffer {
    /// Keeps the buffer's allocations: a buffer reused from case to case does not fault its
    /// pages in again (at 100 kHz a 5 s case holds 84 MB).
    fn start(&mut self, signals: &[SignalSpec], samples: usize) {
        self.signals.clear();
        self.signals.extend_from_slice(signals);
        self.columns.resize_with(signals.len(), Vec::new);
        for c in std::iter::once(&mut self.t_s).chain(&mut self.columns) {
            c.clear();
            c.reserve(samples);
        }
    }

    fn sample(&mut self, t_s: f64, values: &[f64]) {
        self.t_s.push(t_s);
        for (c, &v) in self.columns.iter_mut().zip(values) {
            c.push(v);
        }
    }
}

/// `*`-pattern match, the one used for signal selection everywhere (features, waveforms,
/// sweep specs): `*` matches any run of characters, including none; every other character
/// matches itself. Linear-time backtracking on the last `*`.
pub fn glob_match(pattern: &str, name: &str) -> bool {
    let (p, n) = (pattern.as_bytes(), name.as_bytes());
    let (mut i, mut j, mut star, mut mark) = (0, 0, None, 0);
    while j < n.len() {
        if i < p.len() && p[i] != b'*' && p[i] == n[j] {
            i += 1;
            j += 1;
        } else if i < p.len() && p[i] == b'*' {
            star = Some(i);
            mark = j;
            i += 1;
        } else if let Some(s) = star {
            i = s + 1;
            mark += 1;
            j = mark;
        } else {
            return false;
        }
    }
    p[i..].iter().all(|&c| c == b'*')
}

/// Mean, RMS, minimum and maximum of a slice (the `simulate` summary).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Mean.
    pub mean: f64,
    /// Root mean square.
    pub rms: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

impl Summary {
    /// Summary of `x` (NaN everywhere for an empty slice).
    pub fn of(x: &[f64]) -> Self {
        if x.is_empty() {
            return Self { mean: f64::NAN, rms: f64::NAN, min: f64::NAN, max: f64::NAN };
        }
        let n = x.len() as f64;
        let (mut s, mut s2) = (0.0, 0.0);
        for &v in x {
            s += v;
            s2 += v * v;
        }
        // The extremes in four lanes: their order does not matter (the sums' does, so those
        // stay in one), and four short chains run side by side where one long one waited.
        let (mut lo, mut hi) = ([f64::INFINITY; 4], [f64::NEG_INFINITY; 4]);
        let mut quads = x.chunks_exact(4);
        for q in &mut quads {
            for l in 0..4 {
                lo[l] = lo[l].min(q[l]);
                hi[l] = hi[l].max(q[l]);
            }
        }
        for &v in quads.remainder() {
            lo[0] = lo[0].min(v);
            hi[0] = hi[0].max(v);
        }
        let min = lo.into_iter().fold(f64::INFINITY, f64::min);
        let max = hi.into_iter().fold(f64::NEG_INFINITY, f64::max);
        Self { mean: s / n, rms: (s2 / n).sqrt(), min, max }
    }
}

#[cfg(test)]
mod tests {
    use super::glob_match;

    #[test]
    fn summary_matches_one_pass_in_order() {
        // Against the plain one-pass loop: the same sums to the bit, the same extremes, for
        // every remainder of the four lanes and a NaN among the samples (min and max skip it).
        let x: Vec<f64> = (0..41).map(|i| ((i * 37 % 23) as f64 - 11.0) * 0.37).collect();
        for len in [1, 2, 3, 4, 5, 7, 8, 9, 40, 41] {
            let mut v = x[..len].to_vec();
            if len > 5 {
                v[5] = f64::NAN;
            }
            let got = super::Summary::of(&v);
            let (mut s, mut s2, mut lo, mut hi) = (0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
            for &a in &v {
                s += a;
                s2 += a * a;
                lo = lo.min(a);
                hi = hi.max(a);
            }
            let n = len as f64;
            assert_eq!(got.mean.to_bits(), (s / n).to_bits(), "{len}");
            assert_eq!(got.rms.to_bits(), (s2 / n).sqrt().to_bits(), "{len}");
            assert_eq!((got.min, got.max), (lo, hi), "{len}");
        }
        assert!(super::Summary::of(&[]).mean.is_nan());
    }

    #[test]
    fn glob() {
        assert!(glob_match("gear*_alpha", "gear1_alpha"));
        assert!(glob_match("gear*_alpha", "gear12_alpha"));
        assert!(!glob_match("gear*_alpha", "gear1_omega"));
        assert!(glob_match("*", "anything") && glob_match("*", ""));
        assert!(glob_match("mesh*_force", "mesh2_force"));
        assert!(!glob_match("a*a", "a"));
        assert!(glob_match("a*b*c", "axxbyyc") && glob_match("a*b*c", "aXbYbc"));
        assert!(!glob_match("a*b*c", "axxcyyb"));
        assert!(!glob_match("abc", "abcd") && !glob_match("abcd", "abc"));
    }
}
