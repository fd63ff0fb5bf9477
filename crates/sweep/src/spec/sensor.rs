//! `[sensor]`: the acquisition chain every case's signals go through before the features and
//! the stored waveforms see them (`gearsim_core::acquisition`, docs/sweeps.md).

use gearsim_core::acquisition::SensorChain;

use super::raw::{self, Cx, Node};
use crate::error::SpecError;

/// Reads `[sensor]` (the default chain when absent) and validates it.
pub(crate) fn resolve(cx: &Cx<'_>, node: Option<&Node<'_>>) -> Result<SensorChain, SpecError> {
    let Some(n) = node else { return Ok(SensorChain::default()) };
    raw::table(cx, n, "sensor", "a table: [sensor]")?;
    let chain: SensorChain = raw::deserialize(cx, n, "sensor")?;
    chain.validate().map_err(|e| {
        let field = match &e {
            gearsim_core::features::FeatureError::OutOfRange { field, .. } => field.clone(),
            _ => "sensor".into(),
        };
        // Point at the key's own line when it is written in the table.
        let leaf = field.strip_prefix("sensor.").unwrap_or(&field);
        let at = raw::table(cx, n, "sensor", "a table")
            .ok()
            .and_then(|t| raw::get(t, leaf.split('.').next().unwrap_or(leaf)))
            .map_or(n.span(), |(_, v)| v.span());
        cx.err(Some(at), &field, e.to_string())
    })?;
    Ok(chain)
}
