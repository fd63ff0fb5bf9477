//! `[features]`: the feature settings (`gearsim_core`'s, docs/features.md), checked against
//! the base model: a `signals` pattern that matches no signal of the base model is an error (a
//! typo would silently drop a column family). The columns they give are the dataset schema's
//! (`crate::plan::DatasetSchema`).

use gearsim_core::Model;
use gearsim_core::signals::glob_match;

use super::raw::{self, Cx, Node};
use crate::error::SpecError;
use crate::exec::FeatureConfig;

/// The settings.
pub(crate) fn resolve(
    cx: &Cx<'_>,
    node: Option<&Node<'_>>,
    model: &Model,
) -> Result<FeatureConfig, SpecError> {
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
    Ok(features)
}
