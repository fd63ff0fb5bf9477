//! Properties of the sweep crate, checked on generated inputs (proptest):
//!
//! * design expansion: the case count is the product of the block lengths times `repeats`,
//!   case `i` is the mixed-radix point an independent decoder gives, and no two indices map to
//!   the same point;
//! * canonical JSON: the same value gives the same bytes whatever the key order, and parses back
//!   to itself; a spec rebuilt from its canonical JSON has the same hash and case ids;
//! * value, range and distribution parsing never panics, and every error names the axis key.

use std::collections::HashSet;
use std::path::Path;

use proptest::prelude::*;
use sweep::Sweep;
use sweep::design::{AxisValues, Design, Plan, case_seed};
use sweep::hash::canonical_json;
use sweep::value::Value;

/// A block of `kind` 0 (grid), 1 (zip) or 2 (list) whose values are all distinct across blocks.
fn block(b: usize, kind: u8, shape: &[usize]) -> Design {
    let v = |a: usize, k: usize| Value::Float((b * 1000 + a * 100 + k) as f64);
    let name = |a: usize| format!("b{b}a{a}");
    match kind {
        0 => Design::Grid {
            axes: shape
                .iter()
                .enumerate()
                .map(|(a, &n)| AxisValues {
                    name: name(a),
                    values: (0..n).map(|k| v(a, k)).collect(),
                })
                .collect(),
        },
        1 => Design::Zip {
            axes: (0..shape.len())
                .map(|a| AxisValues {
                    name: name(a),
                    values: (0..shape[0]).map(|k| v(a, k)).collect(),
                })
                .collect(),
        },
        _ => Design::List {
            axes: (0..shape.len()).map(name).collect(),
            // Row k leaves axis a out when (k + a) % 3 == 2: lists may keep base values.
            cases: (0..shape[0])
                .map(|k| {
                    (0..shape.len())
                        .map(|a| ((k + a) % 3 != 2 || a == 0).then(|| v(a, k)))
                        .collect()
                })
                .collect(),
        },
    }
}

/// The values case `i` must have, decoded independently of `Plan`: repeats fastest, then the
/// last block, the first block slowest; a grid's first axis slowest within its block.
fn expected(designs: &[Design], repeats: u64, i: u64) -> (u32, Vec<Option<Value>>) {
    let repeat = (i % repeats) as u32;
    let mut p = i / repeats;
    let mut rows: Vec<Vec<Option<Value>>> = vec![Vec::new(); designs.len()];
    for (b, d) in designs.iter().enumerate().rev() {
        let n = d.len() as u64;
        let mut r = (p % n) as usize;
        p /= n;
        rows[b] = match d {
            Design::Grid { axes } => {
                let mut out = vec![None; axes.len()];
                for (a, ax) in axes.iter().enumerate().rev() {
                    out[a] = Some(ax.values[r % ax.values.len()].clone());
                    r /= ax.values.len();
                }
                out
            }
            Design::Zip { axes } => axes.iter().map(|ax| Some(ax.values[r].clone())).collect(),
            Design::List { cases, .. } => cases[r].clone(),
            _ => unreachable!(),
        };
    }
    (repeat, rows.concat())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn case_count_is_the_product_and_every_index_is_a_distinct_point(
        blocks in prop::collection::vec((0u8..3, prop::collection::vec(1usize..5, 1..4)), 1..4),
        repeats in 1u32..4,
        master in any::<u64>(),
    ) {
        let designs: Vec<Design> =
            blocks.iter().enumerate().map(|(b, (k, shape))| block(b, *k, shape)).collect();
        let names: Vec<String> = designs.iter().flat_map(Design::axis_names).collect();
        let plan = Plan::new(&designs, &names, repeats, master);
        let product: u64 = designs.iter().map(|d| d.len() as u64).product();
        prop_assert_eq!(plan.len(), product * u64::from(repeats));
        let mut seen = HashSet::new();
        for i in 0..plan.len() {
            let c = plan.case(i);
            let (repeat, values) = expected(&designs, u64::from(repeats), i);
            prop_assert_eq!(c.index, i);
            prop_assert_eq!(c.repeat, repeat);
            prop_assert_eq!(&c.values, &values, "case {}", i);
            prop_assert_eq!(c.seed, case_seed(master, i));
            prop_assert!(seen.insert(format!("{:?}/{}", c.values, c.repeat)), "case {} repeats a point", i);
        }
    }
}

/// Arbitrary JSON: finite numbers, strings, nested arrays and objects.
fn json() -> impl Strategy<Value = serde_json::Value> {
    let leaf = prop_oneof![
        Just(serde_json::Value::Null),
        any::<bool>().prop_map(serde_json::Value::Bool),
        any::<i64>().prop_map(serde_json::Value::from),
        any::<f64>().prop_filter("finite", |x| x.is_finite()).prop_map(serde_json::Value::from),
        "[a-z\u{e9}\"\\\\ ]{0,8}".prop_map(serde_json::Value::String),
    ];
    leaf.prop_recursive(4, 64, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(serde_json::Value::Array),
            prop::collection::vec(("[a-z]{1,4}", inner), 0..6)
                .prop_map(|kv| serde_json::Value::Object(kv.into_iter().collect())),
        ]
    })
}

/// The same value with every object's keys inserted in reverse order.
fn reversed(v: &serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => {
            let mut entries: Vec<_> = m.iter().collect();
            entries.reverse();
            serde_json::Value::Object(
                entries.into_iter().map(|(k, x)| (k.clone(), reversed(x))).collect(),
            )
        }
        serde_json::Value::Array(a) => serde_json::Value::Array(a.iter().map(reversed).collect()),
        other => other.clone(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn canonical_json_is_order_free_and_round_trips(v in json()) {
        let text = canonical_json(&v);
        let back: serde_json::Value = serde_json::from_str(&text).unwrap();
        prop_assert_eq!(&back, &v);
        prop_assert_eq!(canonical_json(&back), text.clone());
        prop_assert_eq!(canonical_json(&reversed(&v)), text);
    }
}

const HEAD: &str = "[base]\npreset = \"paper\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\noutput_rate_hz = 10000\n";

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn a_spec_rebuilt_from_its_canonical_json_has_the_same_hash_and_ids(
        gaps in prop::collection::btree_set(10u32..90, 1..4),
        size in 0.0f64..0.9,
        seed in 0i64..1_000_000,
        repeats in 1u32..3,
        description in "[a-z ]{0,20}",
    ) {
        let gaps: Vec<String> = gaps.iter().map(|g| format!("{}e-6", g)).collect();
        let text = format!(
            "master_seed = {seed}\nrepeats = {repeats}\ndescription = \"{description}\"\n{HEAD}[[design]]\nkind = \"grid\"\naxes.gap_m = [{}]\naxes.defect_size = [{size:?}]\n",
            gaps.join(", ")
        );
        let s = Sweep::parse(&text, "p.toml", Path::new("."), "p").unwrap();
        let back = Sweep::from_canonical_json(&s.canonical_json).unwrap();
        prop_assert_eq!(&back.hash, &s.hash);
        prop_assert_eq!(&back.canonical_json, &s.canonical_json);
        for i in 0..s.plan.len() {
            prop_assert_eq!(back.case_plan(i).unwrap().id, s.case_plan(i).unwrap().id);
        }
        // The free-text description is stored but not hashed: editing it is not another study.
        let other = Sweep::parse(&text.replace(&format!("\"{description}\""), "\"edited\""), "p.toml", Path::new("."), "p").unwrap();
        prop_assert_eq!(other.hash, s.hash);
    }
}

/// A scalar as a spec may write it, including the ones that must be refused.
fn scalar() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e400".to_string()),
        Just("9223372036854775807".to_string()),
        Just("-9223372036854775808".to_string()),
        Just("0".to_string()),
        Just("\"gear1\"".to_string()),
        Just("\"x\"".to_string()),
        Just("true".to_string()),
        Just("1979-05-27".to_string()),
        Just("[]".to_string()),
        Just("{}".to_string()),
        (-40i64..40).prop_map(|i| i.to_string()),
        (-1.0f64..1.0).prop_map(|x| format!("{x:e}")),
        (0u32..200).prop_map(|k| format!("{k}e-6")),
    ]
}

/// An axis value expression: a list, a generator table (sometimes with a stray key), a bare
/// scalar.
fn expression() -> impl Strategy<Value = String> {
    let s = scalar;
    prop_oneof![
        prop::collection::vec(s(), 0..4).prop_map(|v| format!("[{}]", v.join(", "))),
        (s(), s()).prop_map(|(a, b)| format!("{{ range = [{a}, {b}] }}")),
        (s(), s(), s()).prop_map(|(a, b, c)| format!("{{ range = [{a}, {b}, {c}] }}")),
        (s(), s(), s()).prop_map(|(a, b, c)| format!("{{ linspace = [{a}, {b}, {c}] }}")),
        (s(), s(), s()).prop_map(|(a, b, c)| format!("{{ logspace = [{a}, {b}, {c}] }}")),
        (s(), s()).prop_map(|(a, b)| format!("{{ range = [{a}, {b}], stray = 1 }}")),
        s().prop_map(|a| format!("{{ nonsense = [{a}] }}")),
        s(),
    ]
}

/// A distribution expression of a random/lhs axis.
fn distribution() -> impl Strategy<Value = String> {
    let s = scalar;
    prop_oneof![
        (s(), s()).prop_map(|(a, b)| format!("{{ uniform = [{a}, {b}] }}")),
        (s(), s()).prop_map(|(a, b)| format!("{{ loguniform = [{a}, {b}] }}")),
        (s(), s()).prop_map(|(a, b)| format!("{{ normal = [{a}, {b}] }}")),
        (s(), s()).prop_map(|(a, b)| format!("{{ int = [{a}, {b}] }}")),
        prop::collection::vec(s(), 0..3).prop_map(|v| format!("{{ choice = [{}] }}", v.join(", "))),
        (s(), s()).prop_map(|(a, b)| format!("{{ uniform = [{a}, {b}], stray = 2 }}")),
        s(),
    ]
}

const AXES: [&str; 4] = ["gap_m", "defect_tooth", "defect_gear", "\"meshes.0.coast_flank\""];

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn axis_values_never_panic_and_errors_name_the_axis(
        axis in 0usize..4,
        sampled in any::<bool>(),
        grid_expr in expression(),
        dist_expr in distribution(),
    ) {
        let name = AXES[axis];
        let body = if sampled {
            format!("[[design]]\nkind = \"random\"\nn = 3\naxes.{name} = {dist_expr}\n")
        } else {
            format!("[[design]]\nkind = \"grid\"\naxes.{name} = {grid_expr}\n")
        };
        let text = format!("{HEAD}{body}");
        let line = text.lines().position(|l| l.starts_with("axes.")).unwrap() + 1;
        if let Err(e) = Sweep::parse(&text, "f.toml", Path::new("."), "f") {
            let key = format!("design.0.axes.{}", name.trim_matches('"'));
            // A value that does not even parse as TOML is the parser's error, at that line.
            let syntax = e.field.is_empty();
            prop_assert!(
                syntax || e.field.starts_with(&key),
                "{text}\nerror does not name `{key}`: {e}"
            );
            prop_assert_eq!(e.line, line, "{}\n{}", text, e);
        }
    }
}
