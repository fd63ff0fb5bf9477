//! `[features]`: the feature settings (`gearsim_core`'s, docs/features.md) and the feature
//! columns they give on the base model. A `signals` pattern that matches no signal of the base
//! model is an error (a typo would silently drop a column family).

use gearsim_core::Model;
use gearsim_core::signals::glob_match;

use super::SpecWarning;
use super::raw::{self, Cx, Node};
use crate::error::SpecError;
use crate::exec::{FeatureConfig, feature_columns};

/// The settings, their columns, and warnings.
pub(crate) fn resolve(
    cx: &Cx<'_>,
    node: Option<&Node<'_>>,
    model: &Model,
    warnings: &mut Vec<SpecWarning>,
) -> Result<(FeatureConfig, Vec<(String, String)>), SpecError> {
    let features: FeatureConfig = match node {
        None => FeatureConfig::default(),
        Some(n) => {
            let t = raw::table(cx, n, "features", "a table: [features]")?;
            for (key, msg) in gearsim_core::features::settings::MOVED_TO_SENSOR {
                if let Some((_, v)) = raw::get(t, key) {
                    return Err(cx.at(v, &format!("features.{key}"), msg));
                }
            }
            raw::deserialize(cx, n, "features")?
        }
    };
    if let Some(n) = node {
        let t = raw::table(cx, n, "features", "a table")?;
        if let Some((_, sig)) = raw::get(t, "signals") {
            for (i, (pat, item)) in
                features.signals.iter().zip(raw::array(cx, sig, "features.signals")?).enumerate()
            {
                if !model.signals.iter().any(|s| glob_match(pat, &s.name)) {
                    let names: Vec<&str> = model.signals.iter().map(|s| s.name.as_str()).collect();
                    return Err(cx.at(
                        item,
                        &format!("features.signals.{i}"),
                        format!(
                            "`{pat}` matches no signal of the base model; signals are: {}",
                            names.join(", ")
                        ),
                    ));
                }
            }
        }
    }
    let cols = feature_columns(model, &features)
        .map_err(|e| cx.err(node.map(|n| n.span()), "features", e.to_string()))?;
    if cols.is_empty() {
        warnings.push(SpecWarning::new(
            "no-feature-columns",
            "no signal of the base model matches `features.signals`: the dataset has no feature columns",
        ));
    }
    Ok((features, cols))
}
