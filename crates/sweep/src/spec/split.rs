//! `[split]`: the `split` columns (train / val / test), assigned so that no simulation, and
//! where units vary no unit, sits on two sides of a split.
//!
//! ```toml
//! [split]
//! scheme = "condition"           # random (default), unit, condition or severity
//! fractions = [0.7, 0.15, 0.15]  # train, val, test (of the groups), summing to 1
//! # or: by = ["load_torque"]     # grouping columns of one's own (axis names, `seed`, `repeat`)
//! ```
//!
//! What an axis is follows from the config paths it sets: an axis that sets nothing but
//! `sensor.*` / `features.*` (post-processing) or nothing at all (a label) is not physical, and
//! cases that differ only in those share one simulation (one `sim_id`); the unit is the
//! `scatter.seed` axis or a trajectory's `unit`; the operating condition the load and speed
//! axes ([`CONDITION_PATHS`]). Each scheme groups cases, orders the groups (by a hash of their
//! values and the master seed, or by value for `condition`), gives the first `round(n train)`
//! to train, up to `round(n (train + val))` to val, the rest to test (at least one group to
//! each side whose fraction is not 0, when there are enough groups), then enforces the two
//! invariants: a group never splits a simulation, and where units vary a case whose unit sits
//! on another side than its group is left out (null). A pure function of the spec, whatever
//! the threads or the sharding.

use std::collections::HashMap;

use gearsim_core::config::DefectConfig;
use gearsim_core::model::faults::FaultLabels;
use serde::{Deserialize, Serialize};

use super::POST_KEYS;
use super::axes::Axis;
use super::raw::{self, Cx, Node};
use crate::design::{CaseParams, Plan, UNIT_AXIS};
use crate::error::SpecError;
use crate::hash::{canonical_json, sha256_hex};

/// The split names, in order, as stored in the `split` columns.
pub const SPLITS: [&str; 3] = ["train", "val", "test"];

/// Default fractions of train, val, test.
pub const DEFAULT_FRACTIONS: [f64; 3] = [0.7, 0.15, 0.15];

/// Grouping columns that are not axes.
pub const SPLIT_LEAD_COLUMNS: [&str; 2] = ["seed", "repeat"];

/// Config paths that make an axis an operating condition (`condition` scheme).
pub const CONDITION_PATHS: [&str; 4] = [
    "load.torque_n_m",
    "load.random.rms_n_m",
    "motor.supply_omega_rad_s",
    "motor.synchronous_omega_rad_s",
];

/// The config path that makes an axis the unit (besides a trajectory's `unit` axis).
pub const UNIT_PATH: &str = "scatter.seed";

/// A named split scheme: the shift its test side measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// Groups are simulations (where units vary: units): unseen runs of seen conditions.
    Random,
    /// Groups are units: unseen gearboxes.
    Unit,
    /// Groups are operating conditions, ordered by value: test holds the highest loads/speeds.
    Condition,
    /// Faulty cases grouped by fault kind and severity (healthy ones as `random`): unseen
    /// severities.
    Severity,
}

impl Scheme {
    /// Every scheme, in column order.
    pub const ALL: [Scheme; 4] =
        [Scheme::Random, Scheme::Unit, Scheme::Condition, Scheme::Severity];

    /// The name in a spec.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Random => "random",
            Scheme::Unit => "unit",
            Scheme::Condition => "condition",
            Scheme::Severity => "severity",
        }
    }

    /// The dataset column holding this scheme's split.
    pub fn column(self) -> String {
        format!("split_{}", self.name())
    }

    /// What the scheme holds out, for column descriptions.
    pub fn what(self) -> &'static str {
        match self {
            Scheme::Random => "simulations (units, where units vary) drawn at random",
            Scheme::Unit => "whole units (gearboxes)",
            Scheme::Condition => "the highest operating conditions (load, speed)",
            Scheme::Severity => "fault kind and severity points (healthy cases as `random`)",
        }
    }
}

/// The `[split]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitSpec {
    /// The scheme of the `split` column; `None` with `by`: groups of one's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scheme: Option<Scheme>,
    /// Grouping columns (axis names, `seed`, `repeat`) when `scheme` is `None`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub by: Vec<String>,
    /// Fractions of the groups in train, val and test; they sum to 1.
    pub fractions: [f64; 3],
}

impl Default for SplitSpec {
    fn default() -> Self {
        SplitSpec { scheme: Some(Scheme::Random), by: Vec::new(), fractions: DEFAULT_FRACTIONS }
    }
}

/// What each axis is, from the paths it sets.
#[derive(Debug, Clone, Default)]
pub struct AxisRoles {
    /// Axes that change the simulation (not post-processing, not a label).
    pub physical: Vec<usize>,
    /// Axes that name the unit.
    pub unit: Vec<usize>,
    /// Axes of the operating condition.
    pub condition: Vec<usize>,
    /// Axes that set a defect (`defects.*`).
    pub fault: Vec<usize>,
}

impl AxisRoles {
    /// The roles of `axes`.
    pub fn of(axes: &[Axis]) -> AxisRoles {
        let mut r = AxisRoles::default();
        for (k, a) in axes.iter().enumerate() {
            let post = |p: &String| POST_KEYS.iter().any(|k| p.split('.').next() == Some(*k));
            if !a.paths.is_empty() && !a.paths.iter().all(post) {
                r.physical.push(k);
            }
            if a.name == UNIT_AXIS || a.paths.iter().any(|p| p == UNIT_PATH) {
                r.unit.push(k);
            }
            if a.paths.iter().any(|p| CONDITION_PATHS.contains(&p.as_str())) {
                r.condition.push(k);
            }
            if a.paths.iter().any(|p| p.starts_with("defects.")) {
                r.fault.push(k);
            }
        }
        r
    }

    /// Whether `scheme` distinguishes anything here (`random` always does).
    pub fn applies(&self, scheme: Scheme) -> bool {
        match scheme {
            Scheme::Random => true,
            Scheme::Unit => !self.unit.is_empty(),
            Scheme::Condition => !self.condition.is_empty(),
            Scheme::Severity => !self.fault.is_empty(),
        }
    }
}

/// What the assignment reads: the case list, the axes, the base the axes apply to.
pub struct SplitInput<'a> {
    /// The cases.
    pub plan: &'a Plan,
    /// The axes, in column order.
    pub axes: &'a [Axis],
    /// The base JSON the axes set paths in (a `None` value is the base's).
    pub base_json: &'a serde_json::Value,
    /// The spec's master seed.
    pub master_seed: u64,
}

/// The side of every case (an index into [`SPLITS`]; `None`: left out), in case order.
pub type Sides = Vec<Option<u8>>;

/// Per case: the keys every scheme groups by.
struct CaseKeys {
    sim: Vec<String>,
    unit: Vec<String>,
    condition: Vec<Vec<serde_json::Value>>,
    /// `None` when healthy, else (kind, severity) as a key.
    fault: Vec<Option<String>>,
    custom: Vec<String>,
}

impl SplitSpec {
    /// The sides of every case under this spec's scheme (the `split` column).
    pub fn assign(&self, input: &SplitInput<'_>) -> Sides {
        let roles = AxisRoles::of(input.axes);
        let keys = keys(input, &roles, &self.by, self.scheme == Some(Scheme::Severity));
        match self.scheme {
            Some(s) => sides(s, &keys, &roles, self.fractions, input.master_seed),
            None => custom_sides(&keys, &roles, self.fractions, input.master_seed),
        }
    }

    /// The sides under every scheme that applies (the `split_<scheme>` columns), with this
    /// spec's fractions.
    pub fn assign_all(&self, input: &SplitInput<'_>) -> Vec<(Scheme, Sides)> {
        let roles = AxisRoles::of(input.axes);
        let keys = keys(input, &roles, &self.by, roles.applies(Scheme::Severity));
        Scheme::ALL
            .into_iter()
            .filter(|s| roles.applies(*s))
            .map(|s| (s, sides(s, &keys, &roles, self.fractions, input.master_seed)))
            .collect()
    }

    /// What the `split` column holds, for its description.
    pub fn describe(&self) -> String {
        match self.scheme {
            Some(s) => format!(
                "scheme `{}`: holds out {}, fractions {:?}",
                s.name(),
                s.what(),
                self.fractions
            ),
            None => format!(
                "groups of ({}) joined so no simulation or unit spans two sides, fractions {:?}",
                self.by.join(", "),
                self.fractions
            ),
        }
    }
}

/// The value of `path` in `root` (array elements by index), `Null` if absent.
fn value_at<'a>(root: &'a serde_json::Value, path: &str) -> &'a serde_json::Value {
    let mut v = root;
    for seg in path.split('.') {
        v = match v {
            serde_json::Value::Object(m) => m.get(seg),
            serde_json::Value::Array(a) => seg.parse::<usize>().ok().and_then(|i| a.get(i)),
            _ => None,
        }
        .unwrap_or(&serde_json::Value::Null);
    }
    v
}

/// Each axis's base value (at its first path): a case that keeps the base value and one that
/// sets it explicitly are one simulation.
pub(crate) fn base_values(input: &SplitInput<'_>) -> Vec<serde_json::Value> {
    input
        .axes
        .iter()
        .map(|a| {
            a.paths
                .first()
                .map_or(serde_json::Value::Null, |p| value_at(input.base_json, p).clone())
        })
        .collect()
}

/// The simulations that cases `indices` need (cases equal in every physical axis share one),
/// counted by a 64-bit digest of each case's physical values: no case is planned and the
/// memory is 8 bytes per simulation.
pub fn count_simulations(input: &SplitInput<'_>, indices: impl Iterator<Item = u64>) -> u64 {
    use std::hash::{Hash, Hasher};
    let roles = AxisRoles::of(input.axes);
    let base_of = base_values(input);
    let mut seen = std::collections::HashSet::new();
    for i in indices {
        let c = input.plan.case(i);
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for &a in &roles.physical {
            let v = c.values[a].as_ref().map_or_else(|| base_of[a].clone(), |v| v.to_json());
            canonical_json(&v).hash(&mut h);
        }
        seen.insert(h.finish());
    }
    seen.len() as u64
}

/// A warning when every unit repeats the same random draws: the unit's axis in a block that
/// does not draw (a `grid` of scatter seeds), times a `random` or `lhs` block. Each unit then
/// has a case at each drawn point, so a model validated on held-out units can recognise a
/// held-out case by its drawn values (its load, its fault) among the other units' cases of
/// that draw, and learn the label from them: on `sweeps/rig-baseline-units.toml`'s 8 units this
/// read AUC 0.81 where draws of each unit's own give 0.67.
pub(crate) fn shared_draws(
    blocks: &[crate::design::Design],
    axes: &[Axis],
) -> Option<super::SpecWarning> {
    let roles = AxisRoles::of(axes);
    let unit_names: Vec<&str> = roles.unit.iter().map(|&k| axes[k].name.as_str()).collect();
    let draws = |kind: &str| matches!(kind, "random" | "lhs");
    let unit_block = blocks
        .iter()
        .position(|b| b.axis_names().iter().any(|n| unit_names.contains(&n.as_str())))?;
    if draws(blocks[unit_block].kind()) {
        return None;
    }
    let (k, b) = blocks.iter().enumerate().find(|(k, b)| *k != unit_block && draws(b.kind()))?;
    Some(super::SpecWarning::new(
        "draws-shared-by-units",
        format!(
            "`design.{k}` ({}) is drawn once and every unit of `design.{unit_block}` repeats its \
             draws ({}): a model validated on held-out units can recognise a held-out case by \
             those values among the other units' cases of the same draw; draw the unit in the \
             same block (for example `{} = {{ int = [1, N] }}` in an `lhs` block) so that each \
             unit has draws of its own",
            b.kind(),
            b.axis_names().join(", "),
            unit_names[0],
        ),
    ))
}

/// The values of axes `which` for case `index`, `base_of` (from [`base_values`]) where the
/// case keeps the base's.
pub(crate) fn resolved_values(
    input: &SplitInput<'_>,
    base_of: &[serde_json::Value],
    index: u64,
    which: &[usize],
) -> Vec<serde_json::Value> {
    let c = input.plan.case(index);
    which.iter().map(|&a| resolved_value(&c, base_of, a)).collect()
}

/// The value of axis `a` for case `c`: its own, or `base_of[a]` where it keeps the base's.
fn resolved_value(c: &CaseParams, base_of: &[serde_json::Value], a: usize) -> serde_json::Value {
    c.values[a].as_ref().map_or_else(|| base_of[a].clone(), |v| v.to_json())
}

fn keys(input: &SplitInput<'_>, roles: &AxisRoles, by: &[String], faults: bool) -> CaseKeys {
    let n = input.plan.len() as usize;
    let mut k = CaseKeys {
        sim: Vec::with_capacity(n),
        unit: Vec::with_capacity(n),
        condition: Vec::with_capacity(n),
        fault: Vec::with_capacity(n),
        custom: Vec::with_capacity(if by.is_empty() { 0 } else { n }),
    };
    let base_of = base_values(input);
    let by_cols: Vec<Option<usize>> =
        by.iter().map(|b| input.axes.iter().position(|a| &a.name == b)).collect();
    let base_defects = input.base_json.get("defects").cloned().unwrap_or_default();
    for i in 0..input.plan.len() {
        let c = input.plan.case(i);
        let resolved = |a: usize| resolved_value(&c, &base_of, a);
        let key = |axes: &[usize]| {
            canonical_json(&serde_json::Value::Array(axes.iter().map(|&a| resolved(a)).collect()))
        };
        k.sim.push(key(&roles.physical));
        k.unit.push(key(&roles.unit));
        k.condition.push(roles.condition.iter().map(|&a| resolved(a)).collect());
        if !by.is_empty() {
            let v: Vec<serde_json::Value> = by_cols
                .iter()
                .zip(by)
                .map(|(col, b)| match col {
                    Some(a) => resolved(*a),
                    None if b == "seed" => c.seed.into(),
                    None => c.repeat.into(),
                })
                .collect();
            k.custom.push(canonical_json(&serde_json::Value::Array(v)));
        }
        k.fault.push(if faults {
            fault_key(&base_defects, input.axes, &roles.fault, &c.values)
        } else {
            None
        });
    }
    k
}

/// The (kind, severity) of a case's first fault as a key, `None` when healthy: the labels of
/// the base's defects with the case's `defects.*` axis values.
fn fault_key(
    base_defects: &serde_json::Value,
    axes: &[Axis],
    fault_axes: &[usize],
    values: &[Option<crate::value::Value>],
) -> Option<String> {
    let mut root = serde_json::json!({ "defects": base_defects });
    for &a in fault_axes {
        if let Some(v) = &values[a] {
            for p in axes[a].paths.iter().filter(|p| p.starts_with("defects.")) {
                // A value the case cannot take fails the case itself, not its split.
                let _ = gearsim_core::config::set_path(&mut root, p, v.to_json());
            }
        }
    }
    let defects: Vec<DefectConfig> = serde_json::from_value(root["defects"].take()).ok()?;
    let l = FaultLabels::of_defects(&defects);
    l.kind.as_ref()?;
    Some(canonical_json(&serde_json::json!([l.kind, l.severity])))
}

/// Groups of equal keys, in order of first appearance: the group of every case, and each
/// group's first case.
fn group(keys: &[String]) -> (Vec<usize>, Vec<usize>) {
    let mut ids: HashMap<&str, usize> = HashMap::new();
    let mut first = Vec::new();
    let of = keys
        .iter()
        .enumerate()
        .map(|(i, k)| {
            let next = ids.len();
            *ids.entry(k.as_str()).or_insert_with(|| {
                first.push(i);
                next
            })
        })
        .collect();
    (of, first)
}

/// How many of `m` groups go to each side: `round` of the cumulative shares, then at least
/// one group for every side with a non-zero fraction while there are groups to move.
fn counts(m: usize, f: [f64; 3]) -> [usize; 3] {
    let train = (m as f64 * f[0]).round() as usize;
    let val = ((m as f64 * (f[0] + f[1])).round() as usize).max(train);
    let mut c = [train, val - train, m.saturating_sub(val)];
    for k in 0..3 {
        if c[k] == 0 && f[k] > 0.0 {
            let (big, &n) =
                c.iter().enumerate().max_by_key(|(j, n)| (**n, usize::MAX - *j)).unwrap();
            if n > 1 {
                c[big] -= 1;
                c[k] = 1;
            }
        }
    }
    c
}

/// Sides of groups given in rank order.
fn sides_of_ranks(order: &[usize], m: usize, f: [f64; 3]) -> Vec<u8> {
    let c = counts(m, f);
    let mut side = vec![2u8; m];
    for (rank, &g) in order.iter().enumerate() {
        side[g] = if rank < c[0] {
            0
        } else if rank < c[0] + c[1] {
            1
        } else {
            2
        };
    }
    side
}

/// The side of each group of `keys` (groups ordered by a hash of their key and the seed).
fn hashed_sides(keys: &[String], f: [f64; 3], seed: u64, salt: &str) -> Vec<u8> {
    let (of, first) = group(keys);
    let mut order: Vec<(String, usize)> = first
        .iter()
        .enumerate()
        .map(|(g, &i)| (sha256_hex(format!("{seed}:{salt}{}", keys[i]).as_bytes()), g))
        .collect();
    order.sort();
    let ranks: Vec<usize> = order.into_iter().map(|(_, g)| g).collect();
    let side = sides_of_ranks(&ranks, first.len(), f);
    of.into_iter().map(|g| side[g]).collect()
}

/// Compares two condition values: numbers by value, anything else by its JSON text.
fn cmp_values(a: &[serde_json::Value], b: &[serde_json::Value]) -> std::cmp::Ordering {
    for (x, y) in a.iter().zip(b) {
        let o = match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => x.total_cmp(&y),
            _ => x.to_string().cmp(&y.to_string()),
        };
        if o.is_ne() {
            return o;
        }
    }
    a.len().cmp(&b.len())
}

/// The side of each case under `scheme`.
fn sides(s: Scheme, k: &CaseKeys, roles: &AxisRoles, f: [f64; 3], seed: u64) -> Sides {
    let units_vary = roles.applies(Scheme::Unit);
    let unit = || hashed_sides(&k.unit, f, seed, "unit:");
    let random = || if units_vary { unit() } else { hashed_sides(&k.sim, f, seed, "") };
    let primary: Vec<u8> = match s {
        Scheme::Random => return random().into_iter().map(Some).collect(),
        Scheme::Unit => return unit().into_iter().map(Some).collect(),
        Scheme::Condition => {
            let texts: Vec<String> = k
                .condition
                .iter()
                .map(|v| canonical_json(&serde_json::Value::Array(v.clone())))
                .collect();
            let (of, first) = group(&texts);
            let mut ranks: Vec<usize> = (0..first.len()).collect();
            ranks.sort_by(|&a, &b| cmp_values(&k.condition[first[a]], &k.condition[first[b]]));
            let side = sides_of_ranks(&ranks, first.len(), f);
            of.into_iter().map(|g| side[g]).collect()
        }
        Scheme::Severity => {
            // Faulty cases by fault point, healthy ones by simulation (by unit, where units
            // vary), each set split among itself.
            let (faulty, healthy): (Vec<usize>, Vec<usize>) =
                (0..k.fault.len()).partition(|&i| k.fault[i].is_some());
            let fault_keys: Vec<String> =
                faulty.iter().map(|&i| k.fault[i].clone().unwrap_or_default()).collect();
            let healthy_of = if units_vary { &k.unit } else { &k.sim };
            let healthy_keys: Vec<String> =
                healthy.iter().map(|&i| healthy_of[i].clone()).collect();
            let salt = if units_vary { "unit:" } else { "" };
            let mut side = vec![0u8; k.fault.len()];
            for (set, keys, salt) in
                [(&faulty, fault_keys, "severity:"), (&healthy, healthy_keys, salt)]
            {
                for (&i, s) in set.iter().zip(hashed_sides(&keys, f, seed, salt)) {
                    side[i] = s;
                }
            }
            side
        }
    };
    keep_units_whole(primary, units_vary.then(unit))
}

/// Leaves out (None) a case whose unit's side differs from its own.
fn keep_units_whole(primary: Vec<u8>, unit: Option<Vec<u8>>) -> Sides {
    match unit {
        None => primary.into_iter().map(Some).collect(),
        Some(u) => primary.into_iter().zip(u).map(|(p, u)| (p == u).then_some(p)).collect(),
    }
}

/// The sides of groups of one's own (`by`): groups that share a simulation are joined, and
/// where units vary a case whose unit sits on another side is left out.
fn custom_sides(k: &CaseKeys, roles: &AxisRoles, f: [f64; 3], seed: u64) -> Sides {
    let n = k.custom.len();
    let (by_group, by_first) = group(&k.custom);
    let (sim_group, _) = group(&k.sim);
    // Union-find over the `by` groups, joined through the simulations they share.
    let mut parent: Vec<usize> = (0..by_first.len()).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut by_of_sim: HashMap<usize, usize> = HashMap::new();
    for i in 0..n {
        let b = by_group[i];
        if let Some(&other) = by_of_sim.get(&sim_group[i]) {
            let (ra, rb) = (find(&mut parent, b), find(&mut parent, other));
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        } else {
            by_of_sim.insert(sim_group[i], b);
        }
    }
    // A joined group is named by the key of its first `by` group.
    let joined: Vec<String> =
        (0..n).map(|i| k.custom[by_first[find(&mut parent, by_group[i])]].clone()).collect();
    let primary = hashed_sides(&joined, f, seed, "");
    let units_vary = roles.applies(Scheme::Unit);
    keep_units_whole(primary, units_vary.then(|| hashed_sides(&k.unit, f, seed, "unit:")))
}

/// Reads `[split]`; `axes` are the spec's axes.
pub(crate) fn resolve(cx: &Cx<'_>, node: &Node<'_>, axes: &[Axis]) -> Result<SplitSpec, SpecError> {
    let names: Vec<String> = axes.iter().map(|a| a.name.clone()).collect();
    let t = raw::table(cx, node, "split", "a table: [split]")?;
    raw::check_keys(cx, t, "split", &["scheme", "by", "fractions"])?;
    let scheme = match raw::get(t, "scheme") {
        None => None,
        Some((_, v)) => {
            let name = raw::string(cx, v, "split.scheme")?;
            let Some(s) = Scheme::ALL.into_iter().find(|s| s.name() == name) else {
                return Err(cx.at(
                    v,
                    "split.scheme",
                    format!("`{name}`: one of random, unit, condition, severity"),
                ));
            };
            let roles = AxisRoles::of(axes);
            if !roles.applies(s) {
                let needs = match s {
                    Scheme::Unit => {
                        format!("an axis that sets `{UNIT_PATH}` or a trajectory's `unit`")
                    }
                    Scheme::Condition => {
                        format!("an axis that sets one of {}", CONDITION_PATHS.join(", "))
                    }
                    _ => "an axis that sets a defect (`defects.*`)".to_string(),
                };
                return Err(cx.at(
                    v,
                    "split.scheme",
                    format!("`{name}` needs {needs}; the spec has none"),
                ));
            }
            Some(s)
        }
    };
    let by = match raw::get(t, "by") {
        None => Vec::new(),
        Some((_, v)) => {
            if scheme.is_some() {
                return Err(cx.at(v, "split.by", "give `scheme` or `by`, not both".to_string()));
            }
            let by = raw::strings(cx, v, "split.by")?;
            for (i, b) in by.iter().enumerate() {
                if !names.contains(b) && !SPLIT_LEAD_COLUMNS.contains(&b.as_str()) {
                    return Err(cx.at(
                        v,
                        &format!("split.by.{i}"),
                        format!(
                            "`{b}` is neither an axis ({}) nor one of `seed`, `repeat`",
                            if names.is_empty() {
                                "the spec has none".to_string()
                            } else {
                                names.join(", ")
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
            if by.is_empty() {
                return Err(cx.at(
                    v,
                    "split.by",
                    "an empty list: name at least one column".to_string(),
                ));
            }
            by
        }
    };
    let scheme = if by.is_empty() { Some(scheme.unwrap_or(Scheme::Random)) } else { None };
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
    Ok(SplitSpec { scheme, by, fractions })
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;
    use std::path::Path;

    use super::{Scheme, counts};
    use crate::spec::Sweep;

    const HEAD: &str = "master_seed = 3\nrepeats = 3\n[base]\npreset = \"paper\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\noutput_rate_hz = 10000\n\
        [[design]]\nkind = \"grid\"\naxes.gap_m = [3e-5, 4e-5, 5e-5, 6e-5]\naxes.defect_size = [0.0, 0.2, 0.4, 0.6, 0.8]\n";

    fn parse(extra: &str) -> Result<Sweep, crate::error::SpecError> {
        Sweep::parse(&format!("{HEAD}{extra}"), "t.toml", Path::new("."), "t")
    }

    /// Every group of `key` sits on one side (a left-out case sides with nobody).
    fn one_side_each<K: std::hash::Hash + Eq + std::fmt::Debug>(
        s: &Sweep,
        sides: &[Option<u8>],
        key: impl Fn(u64) -> K,
    ) {
        let mut of: HashMap<K, Option<u8>> = HashMap::new();
        for i in 0..s.plan.len() {
            let Some(side) = sides[i as usize] else { continue };
            let k = key(i);
            let seen = *of.entry(key(i)).or_insert(Some(side));
            assert_eq!(seen, Some(side), "{k:?} spans two sides (case {i})");
        }
    }

    #[test]
    fn the_group_counts_round_and_give_every_side_a_group() {
        assert_eq!(counts(20, [0.7, 0.15, 0.15]), [14, 3, 3]);
        assert_eq!(counts(3, [0.7, 0.15, 0.15]), [1, 1, 1], "round(2.55) = 3 left test empty");
        assert_eq!(counts(2, [0.7, 0.15, 0.15]), [1, 1, 0], "two groups: test gets none");
        assert_eq!(counts(4, [1.0, 0.0, 0.0]), [4, 0, 0]);
        assert_eq!(counts(10, [0.5, 0.0, 0.5]), [5, 0, 5]);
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
        let count = |x: u8| sp.iter().filter(|&&v| v == Some(x)).count() / 3;
        assert_eq!((count(0), count(1), count(2)), (14, 3, 3), "20 groups: 70/15/15 %");
        // A pure function of the spec: the same from the canonical JSON, and without [split]
        // the spec hash does not mention it.
        let back = Sweep::from_canonical_json(&s.canonical_json).unwrap();
        assert_eq!(back.splits(), sp);
        assert!(!s.canonical_json.contains("\"split\""));
        // The `split_random` column is the same split; no other scheme applies but severity.
        let all = s.scheme_splits();
        let names: Vec<&str> = all.iter().map(|(k, _)| k.name()).collect();
        assert_eq!(names, ["random", "severity"]);
        assert_eq!(all[0].1, sp);
    }

    #[test]
    fn a_noise_axis_never_splits_a_simulation_under_any_scheme() {
        let text =
            format!("{HEAD}[[design]]\nkind = \"grid\"\naxes.noise_snr_db = [20.0, 30.0, 40.0]\n");
        let s = Sweep::parse(&text, "t.toml", Path::new("."), "t").unwrap();
        assert_eq!(s.plan.len(), 180);
        let sim = |i: u64| s.case_plan(i).unwrap().sim_id;
        for by in ["", "[split]\nby = [\"noise_snr_db\"]\n", "[split]\nby = [\"seed\"]\n"] {
            let t = Sweep::parse(&format!("{text}{by}"), "t.toml", Path::new("."), "t").unwrap();
            let sides = t.splits();
            assert!(sides.iter().all(Option::is_some), "{by}: no units: nothing left out");
            one_side_each(&s, &sides, sim);
            let n_test = sides.iter().filter(|&&x| x == Some(2)).count();
            if by.contains("noise") {
                // Every noise level shares every simulation: one joined group, all train.
                assert!(sides.iter().all(|&x| x == Some(0)), "{by}");
            } else {
                assert!(n_test > 0 && n_test < 180, "{by}: {n_test} test cases");
            }
        }
        for (scheme, sides) in s.scheme_splits() {
            one_side_each(&s, &sides, sim);
            assert!(sides.contains(&Some(2)), "{}: a test side", scheme.name());
        }
    }

    #[test]
    fn split_by_an_axis_puts_each_value_on_one_side() {
        let s = parse("[split]\nby = [\"gap_m\"]\nfractions = [0.5, 0.25, 0.25]\n").unwrap();
        let sp = s.splits();
        let mut of_gap: HashMap<u64, Option<u8>> = HashMap::new();
        for i in 0..s.plan.len() {
            let gap = s.plan.case(i).values[0].as_ref().unwrap().as_f64().unwrap().to_bits();
            assert_eq!(*of_gap.entry(gap).or_insert(sp[i as usize]), sp[i as usize], "case {i}");
        }
        let mut sides: Vec<Option<u8>> = of_gap.values().copied().collect();
        sides.sort();
        assert_eq!(sides, [Some(0), Some(0), Some(1), Some(2)]);
        assert_ne!(parse("").unwrap().hash, s.hash, "[split] is part of the spec hash");
    }

    #[test]
    fn the_severity_scheme_holds_out_fault_points_and_spreads_the_healthy() {
        let s = parse("[split]\nscheme = \"severity\"\nfractions = [0.5, 0.25, 0.25]\n").unwrap();
        let sp = s.splits();
        let plan = |i: u64| s.case_plan(i).unwrap();
        // Faulty cases: one side per severity (4 severities: 2 / 1 / 1).
        let mut of_d: HashMap<u64, Option<u8>> = HashMap::new();
        let mut healthy_sides = std::collections::BTreeSet::new();
        for i in 0..s.plan.len() {
            let c = plan(i);
            match c.labels.severity {
                Some(d) => {
                    let seen = *of_d.entry(d.to_bits()).or_insert(sp[i as usize]);
                    assert_eq!(seen, sp[i as usize], "D = {d} spans two sides");
                }
                None => _ = healthy_sides.insert(sp[i as usize]),
            }
        }
        let mut sides: Vec<Option<u8>> = of_d.values().copied().collect();
        sides.sort();
        assert_eq!(sides, [Some(0), Some(0), Some(1), Some(2)]);
        assert_eq!(healthy_sides.len(), 3, "healthy runs on every side: {healthy_sides:?}");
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
        let e = parse("[split]\nscheme = \"units\"\n").unwrap_err().to_string();
        assert!(
            e.contains("split.scheme") && e.contains("`units`") && e.contains("condition"),
            "{e}"
        );
        let e = parse("[split]\nscheme = \"unit\"\n").unwrap_err().to_string();
        assert!(e.contains("split.scheme") && e.contains("scatter.seed"), "{e}");
        let e = parse("[split]\nscheme = \"condition\"\n").unwrap_err().to_string();
        assert!(e.contains("load.torque_n_m") && e.contains("has none"), "{e}");
        let e = parse("[split]\nscheme = \"random\"\nby = [\"gap_m\"]\n").unwrap_err().to_string();
        assert!(e.contains("split.by") && e.contains("not both"), "{e}");
        assert_eq!(Scheme::Condition.column(), "split_condition");
    }
}
