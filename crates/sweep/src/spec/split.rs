//! `[split]`: the `split` column (train / val / test), assigned by group so that near-identical
//! cases (the noise repeats of one parameter point, the cases of one unit seed or operating
//! condition) never sit on both sides of a split.
//!
//! ```toml
//! [split]
//! by = ["load_torque"]           # grouping columns: axis names, `seed` or `repeat`
//! fractions = [0.7, 0.15, 0.15]  # train, val, test (of the groups), summing to 1
//! ```
//!
//! Without `[split]`, the groups are the parameter points (every axis: the repeats of a point
//! stay together) and the fractions 0.7 / 0.15 / 0.15. The groups of the whole case list are
//! ordered by a hash of their values and the spec's master seed, then the first
//! `round(n * train)` are train, up to `round(n * (train + val))` val, the rest test: a pure
//! function of the spec, whatever the threads or the sharding.

use serde::{Deserialize, Serialize};

use super::raw::{self, Cx, Node};
use crate::design::Plan;
use crate::error::SpecError;
use crate::hash::{canonical_json, sha256_hex};

/// The split names, in order, as stored in the `split` column.
pub const SPLITS: [&str; 3] = ["train", "val", "test"];

/// Default fractions of train, val, test.
pub const DEFAULT_FRACTIONS: [f64; 3] = [0.7, 0.15, 0.15];

/// Grouping columns that are not axes.
pub const SPLIT_LEAD_COLUMNS: [&str; 2] = ["seed", "repeat"];

/// The `[split]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitSpec {
    /// Grouping columns (axis names, `seed`, `repeat`); cases with equal values share a split.
    pub by: Vec<String>,
    /// Fractions of the groups in train, val and test; they sum to 1.
    pub fractions: [f64; 3],
}

impl SplitSpec {
    /// The default: group by every axis (a parameter point), 0.7 / 0.15 / 0.15.
    pub fn default_for(axes: &[String]) -> SplitSpec {
        SplitSpec { by: axes.to_vec(), fractions: DEFAULT_FRACTIONS }
    }

    /// The split of every case (an index into [`SPLITS`]), in case order.
    pub fn assign(&self, plan: &Plan, axes: &[String], master_seed: u64) -> Vec<u8> {
        enum Col {
            Axis(usize),
            Seed,
            Repeat,
        }
        let cols: Vec<Col> = self
            .by
            .iter()
            .map(|b| match axes.iter().position(|a| a == b) {
                Some(k) => Col::Axis(k),
                None if b == "seed" => Col::Seed,
                None => Col::Repeat,
            })
            .collect();
        let n = plan.len();
        let mut groups: std::collections::HashMap<String, usize> = Default::default();
        let mut of_case = Vec::with_capacity(n as usize);
        let mut keys: Vec<String> = Vec::new();
        for i in 0..n {
            let c = plan.case(i);
            let key: Vec<serde_json::Value> = cols
                .iter()
                .map(|col| match col {
                    Col::Axis(k) => {
                        c.values[*k].as_ref().map_or(serde_json::Value::Null, |v| v.to_json())
                    }
                    Col::Seed => c.seed.into(),
                    Col::Repeat => c.repeat.into(),
                })
                .collect();
            let key = canonical_json(&serde_json::Value::Array(key));
            let next = groups.len();
            let g = *groups.entry(key.clone()).or_insert_with(|| {
                keys.push(key);
                next
            });
            of_case.push(g);
        }
        let mut order: Vec<(String, usize)> = keys
            .iter()
            .enumerate()
            .map(|(g, k)| (sha256_hex(format!("{master_seed}:{k}").as_bytes()), g))
            .collect();
        order.sort();
        let m = order.len() as f64;
        let train = (m * self.fractions[0]).round() as usize;
        let val = (m * (self.fractions[0] + self.fractions[1])).round() as usize;
        let mut split_of_group = vec![2u8; order.len()];
        for (rank, (_, g)) in order.iter().enumerate() {
            split_of_group[*g] = if rank < train {
                0
            } else if rank < val {
                1
            } else {
                2
            };
        }
        of_case.into_iter().map(|g| split_of_group[g]).collect()
    }
}

/// Reads `[split]`; `axes` are the spec's axis names.
pub(crate) fn resolve(
    cx: &Cx<'_>,
    node: &Node<'_>,
    axes: &[String],
) -> Result<SplitSpec, SpecError> {
    let t = raw::table(cx, node, "split", "a table: [split]")?;
    raw::check_keys(cx, t, "split", &["by", "fractions"])?;
    let by = match raw::get(t, "by") {
        None => axes.to_vec(),
        Some((_, v)) => {
            let by = raw::strings(cx, v, "split.by")?;
            for (i, b) in by.iter().enumerate() {
                if !axes.contains(b) && !SPLIT_LEAD_COLUMNS.contains(&b.as_str()) {
                    return Err(cx.at(
                        v,
                        &format!("split.by.{i}"),
                        format!(
                            "`{b}` is neither an axis ({}) nor one of `seed`, `repeat`",
                            if axes.is_empty() {
                                "the spec has none".to_string()
                            } else {
                                axes.join(", ")
                            }
                        ),
                    ));
                }
                if by[..i].contains(b) {
                    return Err(cx.at(
                        v,
                        &format!("split.by.{i}"),
                        format!("`{b}` is listed twice"),
                    ));
                }
            }
            by
        }
    };
    let fractions = match raw::get(t, "fractions") {
        None => DEFAULT_FRACTIONS,
        Some((_, v)) => {
            let a = raw::array(cx, v, "split.fractions")?;
            if a.len() != 3 {
                return Err(cx.at(
                    v,
                    "split.fractions",
                    format!("expected 3 numbers (train, val, test), got {}", a.len()),
                ));
            }
            let mut f = [0.0; 3];
            for (i, x) in a.iter().enumerate() {
                let field = format!("split.fractions.{i}");
                f[i] = raw::number(cx, x, &field)?;
                if !(0.0..=1.0).contains(&f[i]) {
                    return Err(cx.at(x, &field, format!("{}: must be in [0, 1]", f[i])));
                }
            }
            let sum: f64 = f.iter().sum();
            if (sum - 1.0).abs() > 1e-9 {
                return Err(cx.at(
                    v,
                    "split.fractions",
                    format!("they sum to {sum}: must sum to 1"),
                ));
            }
            f
        }
    };
    Ok(SplitSpec { by, fractions })
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;
    use std::path::Path;

    use crate::spec::Sweep;

    const HEAD: &str = "master_seed = 3\nrepeats = 3\n[base]\npreset = \"paper\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\noutput_rate_hz = 10000\n\
        [[design]]\nkind = \"grid\"\naxes.gap_m = [3e-5, 4e-5, 5e-5, 6e-5]\naxes.defect_size = [0.0, 0.2, 0.4, 0.6, 0.8]\n";

    fn parse(extra: &str) -> Result<Sweep, crate::error::SpecError> {
        Sweep::parse(&format!("{HEAD}{extra}"), "t.toml", Path::new("."), "t")
    }

    #[test]
    fn default_split_keeps_the_repeats_of_a_point_together_in_the_stated_shares() {
        let s = parse("").unwrap();
        let sp = s.splits();
        assert_eq!(sp.len(), 60);
        // Repeats are the fastest-varying: cases 3k, 3k+1, 3k+2 are one parameter point.
        for k in 0..20 {
            assert!(sp[3 * k] == sp[3 * k + 1] && sp[3 * k] == sp[3 * k + 2], "point {k}");
        }
        let count = |x: u8| sp.iter().filter(|&&v| v == x).count() / 3;
        assert_eq!((count(0), count(1), count(2)), (14, 3, 3), "20 groups: 70/15/15 %");
        // A pure function of the spec: the same from the canonical JSON, and without [split]
        // the spec hash does not mention it.
        let back = Sweep::from_canonical_json(&s.canonical_json).unwrap();
        assert_eq!(back.splits(), sp);
        assert!(!s.canonical_json.contains("\"split\""));
    }

    #[test]
    fn split_by_an_axis_puts_each_value_on_one_side() {
        let s = parse("[split]\nby = [\"gap_m\"]\nfractions = [0.5, 0.25, 0.25]\n").unwrap();
        let sp = s.splits();
        let mut of_gap: HashMap<u64, u8> = HashMap::new();
        for i in 0..s.plan.len() {
            let gap = s.plan.case(i).values[0].as_ref().unwrap().as_f64().unwrap().to_bits();
            assert_eq!(*of_gap.entry(gap).or_insert(sp[i as usize]), sp[i as usize], "case {i}");
        }
        let mut sides: Vec<u8> = of_gap.values().copied().collect();
        sides.sort();
        assert_eq!(sides, [0, 0, 1, 2]);
        assert_ne!(parse("").unwrap().hash, s.hash, "[split] is part of the spec hash");
    }

    #[test]
    fn bad_split_settings_name_field_and_value() {
        let e = parse("[split]\nby = [\"gapm\"]\n").unwrap_err().to_string();
        assert!(e.contains("split.by.0") && e.contains("`gapm`") && e.contains("gap_m"), "{e}");
        let e = parse("[split]\nfractions = [0.5, 0.5, 0.5]\n").unwrap_err().to_string();
        assert!(e.contains("split.fractions") && e.contains("sum to 1.5"), "{e}");
        let e = parse("[split]\nfractions = [0.5, 0.5]\n").unwrap_err().to_string();
        assert!(e.contains("expected 3 numbers"), "{e}");
        let e = parse("[split]\nfractions = [1.5, -0.5, 0.0]\n").unwrap_err().to_string();
        assert!(e.contains("split.fractions.0") && e.contains("[0, 1]"), "{e}");
        let e = parse("[split]\nsize = 3\n").unwrap_err().to_string();
        assert!(e.contains("size"), "{e}");
    }
}
