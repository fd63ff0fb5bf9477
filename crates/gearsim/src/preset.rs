//! `gearsim preset NAME`: a built-in model as a TOML file with a comment on every field.

use std::process::ExitCode;

use anyhow::{Context, Result};

use gearsim_core::config::field_doc;

/// Prints the preset.
pub fn run(name: &str) -> Result<ExitCode> {
    let cfg = gearsim_core::presets::by_name(name).with_context(|| {
        format!(
            "unknown preset `{name}`; presets are: {}",
            gearsim_core::presets::PRESETS.join(", ")
        )
    })?;
    use std::io::Write as _;
    std::io::stdout().lock().write_all(commented_toml(&cfg.to_toml_string(), name).as_bytes())?;
    Ok(ExitCode::SUCCESS)
}

/// Puts each field's documentation above it.
pub fn commented_toml(toml: &str, name: &str) -> String {
    let mut out = format!(
        "# gearsim model: preset `{name}`. Edit and run with `gearsim simulate --config FILE`.\n\
         # Units are in the names (_m, _kg, _s, _hz, _pa ...); see docs/model.md for each choice.\n"
    );
    let mut table = String::new();
    for line in toml.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            table = t.trim_matches(|c| c == '[' || c == ']').to_string();
            out.push('\n');
        } else if let Some(doc) =
            t.split_once(" = ").and_then(|(key, _)| field_doc(&format!("{table}.{key}")))
        {
            out.push_str(&format!("# {doc}\n"));
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}
