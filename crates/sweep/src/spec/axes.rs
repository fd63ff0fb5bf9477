//! Axis names: the well-known names, dotted config paths with `*` wildcards resolved against
//! the base model, and applying values at those paths.

use gearsim_core::{ConfigError, ModelConfig};
use serde::{Deserialize, Serialize};

use crate::value::ColumnType;

/// Well-known axes: name, config path (`*`: every element), column type, meaning.
pub const WELL_KNOWN_AXES: &[(&str, &str, ColumnType, &str)] = &[
    (
        "defect_size",
        "defects.0.size",
        ColumnType::Float64,
        "defect size D of the first defect (-), in [0, 1)",
    ),
    ("defect_tooth", "defects.0.tooth", ColumnType::Int64, "tooth of the first defect, 1-based"),
    ("defect_gear", "defects.0.gear", ColumnType::Utf8, "gear of the first defect (a gear name)"),
    (
        "defect_kind",
        "defects.0.kind",
        ColumnType::Utf8,
        "kind of the first defect: stiffness, crack, pitting, broken, missing, eccentric",
    ),
    (
        "crack_depth",
        "defects.0.crack_depth_ratio",
        ColumnType::Float64,
        "crack depth ratio of the first defect (kind crack), (-)",
    ),
    (
        "pit_length",
        "defects.0.pit_length_ratio",
        ColumnType::Float64,
        "pit length along the path of contact of the first defect (kind pitting), (-)",
    ),
    (
        "broken_height",
        "defects.0.broken_height_ratio",
        ColumnType::Float64,
        "broken-off share of the tooth height of the first defect (kind broken), (-)",
    ),
    (
        "eccentricity",
        "defects.0.eccentricity_m",
        ColumnType::Float64,
        "centre offset of the first defect's gear (kind eccentric), (m)",
    ),
    ("gap_m", "meshes.*.gap_m", ColumnType::Float64, "drive-flank backlash of every mesh (m)"),
    (
        "supply_omega_rad_s",
        "motor.supply_omega_rad_s,motor.synchronous_omega_rad_s",
        ColumnType::Float64,
        "supply angular frequency of the motor and, with it, its synchronous speed (a 2-pole motor), rad/s",
    ),
    (
        "load_random_rms",
        "load.random.rms_n_m",
        ColumnType::Float64,
        "rms of the random load torque (N m; needs `load.random` in the base)",
    ),
    ("load_seed", "load.random.seed", ColumnType::Int64, "seed of the random load's history"),
    (
        "coast_gap_m",
        "meshes.*.coast_gap_m",
        ColumnType::Float64,
        "coast-flank gap of every mesh (m)",
    ),
    (
        "tooth_damping",
        "gears.*.tooth_damping_n_s_m",
        ColumnType::Float64,
        "tooth damping of every gear (N s/m)",
    ),
    (
        "restitution",
        "meshes.*.restitution",
        ColumnType::Float64,
        "coefficient of restitution of every mesh (-)",
    ),
    ("hertz_k", "meshes.*.hertz_k", ColumnType::Float64, "Hertz stiffness of every mesh (N/m^n)"),
    ("load_torque", "load.torque_n_m", ColumnType::Float64, "constant resisting torque (N m)"),
    (
        "noise_snr_db",
        "sensor.noise_snr_db",
        ColumnType::Float64,
        "sensor noise SNR (dB): post-processing, one simulation serves every value",
    ),
    (
        "sensor_rate_hz",
        "sensor.rate_hz",
        ColumnType::Float64,
        "sensor sample rate (Hz): post-processing, one simulation serves every value",
    ),
    (
        "shaft_beta",
        "shafts.*.rayleigh_beta",
        ColumnType::Float64,
        "Rayleigh beta of every shaft (s)",
    ),
    (
        "scatter_seed",
        "scatter.seed",
        ColumnType::Int64,
        "manufacturing-scatter unit number (a physical axis: each value is another gearbox)",
    ),
];

fn well_known_list() -> String {
    WELL_KNOWN_AXES.iter().map(|a| a.0).collect::<Vec<_>>().join(", ")
}

/// One axis: a name as written in the spec, the concrete config paths it sets and its column
/// type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// Name as in the spec (and the Parquet column name).
    pub name: String,
    /// Concrete dotted config paths (wildcards expanded against the base).
    pub paths: Vec<String>,
    /// Column type.
    #[serde(rename = "type")]
    pub ty: ColumnType,
}

/// Expands `*` segments of a dotted path over the arrays of `root`.
pub(crate) fn expand_path(root: &serde_json::Value, path: &str) -> Result<Vec<String>, String> {
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("`{path}`: empty path segment"));
    }
    let mut out = Vec::new();
    walk(Some(root), &parts, String::new(), &mut out)?;
    Ok(out)
}

fn walk(
    v: Option<&serde_json::Value>,
    parts: &[&str],
    prefix: String,
    out: &mut Vec<String>,
) -> Result<(), String> {
    let Some((head, rest)) = parts.split_first() else {
        out.push(prefix);
        return Ok(());
    };
    let join = |p: &str| if prefix.is_empty() { p.to_string() } else { format!("{prefix}.{p}") };
    if *head == "*" {
        return match v {
            Some(serde_json::Value::Array(items)) if !items.is_empty() => {
                for (i, item) in items.iter().enumerate() {
                    walk(Some(item), rest, join(&i.to_string()), out)?;
                }
                Ok(())
            }
            Some(serde_json::Value::Array(_)) => {
                Err(format!("`{prefix}` is empty in the base config: `*` matches nothing"))
            }
            _ => Err(format!("`*` after `{prefix}`: not an array in the base config")),
        };
    }
    let next = match v {
        Some(serde_json::Value::Object(m)) => m.get(*head),
        Some(serde_json::Value::Array(a)) => head.parse::<usize>().ok().and_then(|i| a.get(i)),
        _ => None,
    };
    walk(next, rest, join(head), out)
}

/// The value at a concrete dotted path, if present.
pub(crate) fn json_at<'a>(
    root: &'a serde_json::Value,
    path: &str,
) -> Option<&'a serde_json::Value> {
    let mut cur = root;
    for p in path.split('.') {
        cur = match cur {
            serde_json::Value::Object(m) => m.get(p)?,
            serde_json::Value::Array(a) => a.get(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// Resolves an axis name to concrete paths and, when known, its column type.
pub(crate) fn resolve_axis_name(
    base: &serde_json::Value,
    name: &str,
) -> Result<(Vec<String>, Option<ColumnType>), String> {
    if let Some(&(_, paths, ty, _)) = WELL_KNOWN_AXES.iter().find(|a| a.0 == name) {
        // A well-known axis may set several fields (comma-separated paths).
        let mut out = Vec::new();
        for path in paths.split(',') {
            out.extend(
                expand_path(base, path).map_err(|e| format!("axis `{name}` ({path}): {e}"))?,
            );
        }
        return Ok((out, Some(ty)));
    }
    if !name.contains('.') {
        return Err(format!(
            "unknown axis `{name}`; well-known axes are: {}; or give a dotted config path such as `meshes.0.gap_m`",
            well_known_list()
        ));
    }
    let paths = expand_path(base, name)?;
    // Every segment but the last must exist; the last may be an optional field not yet set.
    for p in &paths {
        let (parent, _) = p.rsplit_once('.').unwrap_or(("", p));
        if !parent.is_empty() && json_at(base, parent).is_none() {
            return Err(format!(
                "`{p}` does not resolve to a config field: `{parent}` is not in the base config"
            ));
        }
        if let Some(v) = json_at(base, parent)
            && !(v.is_object() || v.is_array())
        {
            return Err(format!(
                "`{p}` does not resolve to a config field: `{parent}` is a value, not a table"
            ));
        }
    }
    let ty = paths.first().and_then(|p| json_at(base, p)).and_then(ColumnType::of_json);
    Ok((paths, ty))
}

/// Applies `value` at every path.
pub(crate) fn apply(
    json: &mut serde_json::Value,
    paths: &[String],
    value: &serde_json::Value,
) -> Result<(), String> {
    for p in paths {
        gearsim_core::config::set_path(json, p, value.clone()).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The typed config of a JSON form.
pub(crate) fn to_config(json: &serde_json::Value) -> Result<ModelConfig, String> {
    ModelConfig::deserialize(json).map_err(|e| e.to_string())
}

/// The dotted field a config error names.
pub(crate) fn config_error_field(e: &ConfigError) -> Option<&str> {
    match e {
        ConfigError::OutOfRange { field, .. } | ConfigError::BadReference { field, .. } => {
            Some(field)
        }
        ConfigError::Override { path, .. } => Some(path),
        ConfigError::Parse(_) => None,
    }
}

/// Whether setting `path` touches `field` (one contains the other).
pub(crate) fn path_covers(path: &str, field: &str) -> bool {
    field == path
        || field.strip_prefix(path).is_some_and(|r| r.starts_with('.'))
        || path.strip_prefix(field).is_some_and(|r| r.starts_with('.'))
}
