//! The dataset card: `_README.md` (Hugging Face card format: YAML front matter with `configs:`,
//! then the spec, the columns with their units, the label columns, versions) and the same
//! `configs:` in `.huggingface.yaml`, which `datasets.load_dataset(DIR)` reads.
//!
//! The card is not called `README.md` because pyarrow's directory discovery
//! (`pq.read_table(DIR)`, pandas) reads every file whose name does not start with `_` or `.`
//! as Parquet, and would fail on it. Copy it to `README.md` when publishing on the Hub.

use std::fmt::Write as _;

use arrow_schema::Schema;

use super::dir::DatasetDir;
use super::parts::write_atomic;
use super::schema::Layout;
use super::views::{DEFAULT_CONFIG, HF_SIDES, View};
use super::{GEARSIM_VERSION, GIT_COMMIT};
use crate::error::SweepError;
use crate::spec::Sweep;

/// The name of the one Hugging Face split of a config not cut by split side (`all`,
/// `waveforms`, and `cases` until the dataset is complete): every row, whatever its `split`.
pub const HF_SPLIT: &str = "all_rows";

/// The file name of the folder `path`, for a `../<name>/` path relative to the dataset.
fn folder_name(path: &std::path::Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// The `configs:` YAML. With split views (a complete dataset): `cases` (the default) gives
/// `train`, `validation` and `test` by the `split` column, one config per scheme by its
/// `split_<scheme>`, and `all` every row in `all_rows`. Without: `cases` is every row in
/// `all_rows`. With `[baseline]` and its view written, `baseline` (every row with its
/// baseline columns, `all_rows`). With waveforms, `waveforms` (every window, `all_rows`).
pub fn hf_configs(dir: &DatasetDir, sweep: &Sweep, views: &[View]) -> String {
    let mut y = String::from("configs:\n");
    let splits = folder_name(&super::views::views_root(dir));
    let mut default_done = false;
    for v in views {
        let _ = writeln!(y, "- config_name: {}", v.config);
        if v.config == DEFAULT_CONFIG {
            let _ = writeln!(y, "  default: true");
            default_done = true;
        }
        let _ = writeln!(y, "  data_files:");
        for (side, _) in &v.sides {
            let _ = writeln!(
                y,
                "  - split: {side}\n    path: \"../{splits}/{}/{side}.parquet\"",
                v.folder
            );
        }
    }
    let all = if default_done { "all" } else { DEFAULT_CONFIG };
    let _ = writeln!(y, "- config_name: {all}");
    if !default_done {
        let _ = writeln!(y, "  default: true");
    }
    let _ = writeln!(y, "  data_files:\n  - split: {HF_SPLIT}\n    path: \"cases/*.parquet\"");
    if sweep.spec.baseline.is_some() && super::baseline::baseline_path(dir).is_file() {
        let name = folder_name(&super::baseline::baseline_root(dir));
        let _ = writeln!(y, "- config_name: baseline\n  data_files:");
        let _ =
            writeln!(y, "  - split: {HF_SPLIT}\n    path: \"../{name}/{}\"", super::baseline::FILE);
    }
    if sweep.spec.waveforms.is_some() {
        let name = folder_name(&dir.table_dir(super::Table::Waveforms));
        let _ = writeln!(y, "- config_name: waveforms\n  data_files:");
        let _ = writeln!(y, "  - split: {HF_SPLIT}\n    path: \"../{name}/*.parquet\"");
    }
    y
}

fn column_table(out: &mut String, schema: &Schema) {
    out.push_str("| column | type | unit | description |\n|---|---|---|---|\n");
    for f in schema.fields() {
        let md = f.metadata();
        let unit = md.get("unit").map_or("-", String::as_str);
        let desc = md.get("description").map_or("", String::as_str);
        let _ = writeln!(
            out,
            "| `{}` | {} | {} | {} |",
            f.name(),
            f.data_type(),
            if unit.is_empty() { "-" } else { unit },
            desc.replace('|', "\\|")
        );
    }
}

/// `text` as a YAML double-quoted scalar: a JSON string is one (control characters, quotes and
/// backslashes escaped), so a spec name cannot end the scalar or start a key of its own.
fn yaml_string(text: &str) -> String {
    serde_json::to_string(text).expect("a string serialises")
}

/// `text` as Markdown prose that renders as the text itself: HTML's `&`, `<` and `>` as
/// entities (Markdown passes raw HTML through). `one_line` also folds line breaks into spaces
/// (a heading ends at the line's end).
fn markdown_text(text: &str, one_line: bool) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '\r' | '\n' if one_line => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// `## Acquisition`: what the numbers are a record of (the solver's run, the sensor chain, the
/// channels), as the spec's base and `[sensor]` set them (an axis may change them per case).
fn acquisition(out: &mut String, sweep: &Sweep) {
    let (s, sim) = (&sweep.spec, &sweep.spec.base.sim);
    let c = &s.sensor;
    out.push_str("## Acquisition\n\n");
    let _ = writeln!(
        out,
        "- simulation: dt {} s, {} s per case, the solver's signals at {} Hz; features over the \
         steady window [{} s, {} s]",
        sim.dt_s, sim.t_end_s, sim.output_rate_hz, sim.steady_start_s, sim.t_end_s
    );
    let rate = c.rate_hz.map_or_else(
        || format!("{} Hz (the solver's output rate: no resampling)", sim.output_rate_hz),
        |r| format!("{r} Hz"),
    );
    let noise = c.noise_snr_db.map_or("none".to_string(), |db| format!("white, SNR {db} dB"));
    let adc = c.adc_bits.map_or("none (not quantised)".to_string(), |b| format!("{b} bits"));
    let _ = writeln!(
        out,
        "- sensor record (`[sensor]`): rate {rate}, anti-alias filter {}, noise {noise}, ADC \
         {adc}, precision {:?}",
        if c.anti_alias { "on" } else { "off (decimation)" },
        c.precision
    );
    for ch in &c.channels {
        let noise = ch.noise_rms.map_or("the SNR above".to_string(), |n| format!("{n} rms"));
        let range = ch.range.map_or("auto".to_string(), |r| format!("+-{r}"));
        let _ = writeln!(
            out,
            "  - channels `{}`: noise {noise} (in the signal's unit), ADC range {range}",
            ch.signals
        );
    }
    let mut signals: Vec<&str> = Vec::new();
    for (name, _) in &sweep.schema.feature_columns {
        let sig = name.strip_prefix("quality__").unwrap_or(name);
        if let Some((sig, _)) = sig.split_once("__")
            && !signals.contains(&sig)
        {
            signals.push(sig);
        }
    }
    let _ = writeln!(out, "- channels the features read: `{}`", signals.join("`, `"));
    if let Some(w) = &s.waveforms {
        let units: Vec<String> = w
            .signals
            .iter()
            .zip(&sweep.schema.waveform_units)
            .map(|(n, u)| format!("`{n}` ({})", if u.is_empty() { "-" } else { u }))
            .collect();
        let windows = w.windows().map_or(String::new(), |(len, hop, n)| {
            format!(", cut into {n} windows of {len} samples every {hop}")
        });
        let _ = writeln!(
            out,
            "- waveforms: {} from {} s for {} s at {} Hz{windows}",
            units.join(", "),
            w.start_s,
            w.duration_s,
            w.rate_hz
        );
    }
    out.push('\n');
}

/// `## Labels and splits`: what the label columns mean and how the split columns were drawn.
fn labels_and_splits(out: &mut String, sweep: &Sweep) {
    out.push_str(
        "## Labels and splits\n\n\
         - `healthy`: no defect of non-zero severity; `fault_kind`: the kinds of the defects of \
         non-zero severity joined by `+`; `fault_gear`, `fault_tooth` (1-based): the first such \
         defect's; `fault_severity`: its severity in its kind's measure (stiffness loss D, crack \
         depth, pit length or broken height ratio, 1 for a missing tooth, the centre offset in m \
         for an eccentric gear)\n\
         - `sim_id`: rows that share it come from one simulated run (they differ in \
         post-processing or noise only); never on two sides of a split\n",
    );
    let _ = writeln!(out, "- `split`: {}", sweep.split_spec().describe());
    for (scheme, _) in sweep.scheme_splits() {
        let _ = writeln!(out, "- `{}`: holds out {}", scheme.column(), scheme.what());
    }
    out.push_str(
        "- where units vary no unit is on two sides; a null side is a case the scheme leaves \
         out (its unit on another side than its group)\n\n",
    );
}

/// How Hugging Face `datasets` sees the folder: by split side once the split views exist.
fn hugging_face(out: &mut String, dir: &DatasetDir, views: &[View]) {
    let splits = folder_name(&super::views::views_root(dir));
    if views.is_empty() {
        let _ = writeln!(
            out,
            "Hugging Face: `load_dataset(\"DIR\")` gives every row in one split, `{HF_SPLIT}` \
             (the `split` columns say each row's side). When every case has its row, the run \
             writes split views into the sibling folder `../{splits}/` and this card maps them \
             to `train`, `validation` and `test`.\n"
        );
        return;
    }
    let _ = writeln!(
        out,
        "Hugging Face: `load_dataset(\"DIR\")` gives `train`, `validation` and `test` by the \
         `split` column (copies of the case rows in the sibling folder `../{splits}/`; a case \
         the split leaves out is in none); `load_dataset(\"DIR\", \"<scheme>\")` by \
         `split_<scheme>`; `load_dataset(\"DIR\", \"all\")` every row in `{HF_SPLIT}`.\n\n\
         | config | train | validation | test |\n|---|---|---|---|"
    );
    for v in views {
        let n = |side: &str| {
            v.sides.iter().find(|(s, _)| *s == side).map_or(0, |(_, n)| *n).to_string()
        };
        let _ = writeln!(
            out,
            "| `{}` | {} | {} | {} |",
            v.config,
            n(HF_SIDES[0]),
            n(HF_SIDES[1]),
            n(HF_SIDES[2])
        );
    }
    out.push('\n');
}

/// The card's text. The spec's name and description are the user's: quoted for the YAML front
/// matter and escaped for the Markdown, so neither can add front-matter keys or raw HTML.
pub fn card_text(dir: &DatasetDir, sweep: &Sweep, layout: &Layout, views: &[View]) -> String {
    let s = &sweep.spec;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "---\n{}pretty_name: {}\ntags:\n- gearsim\n- vibration\n- fault-diagnosis\n- simulation\n---",
        hf_configs(dir, sweep, views),
        yaml_string(&s.name)
    );
    let _ = writeln!(out, "# {}\n", markdown_text(&s.name, true));
    if !s.description.is_empty() {
        let _ = writeln!(out, "{}\n", markdown_text(&s.description, false));
    }
    let _ = writeln!(
        out,
        "A gearsim sweep: {} cases of the `{}` model. \
         Written by gearsim {GEARSIM_VERSION} (commit `{GIT_COMMIT}`, model version `{}`); spec hash `{}`.\n",
        sweep.plan.len(),
        s.base_source,
        s.model_version,
        sweep.hash
    );
    out.push_str("## Reading it\n\n");
    out.push_str(
        "Every reader pointed at this folder sees the cases table, one row per case:\n\n\
         ```python\n\
         import pyarrow.parquet as pq; t = pq.read_table(\"DIR\")            # or pandas.read_parquet(\"DIR\")\n\
         import polars as pl; df = pl.read_parquet(\"DIR/**/*.parquet\")\n\
         import duckdb; duckdb.sql(\"SELECT * FROM read_parquet('DIR/**/*.parquet')\")\n\
         ```\n\n",
    );
    hugging_face(&mut out, dir, views);
    if let Some(w) = &s.waveforms {
        let name = folder_name(&dir.table_dir(super::Table::Waveforms));
        let _ = writeln!(
            out,
            "Waveforms (`{}` from {} s for {} s at {} Hz) are a second table in the sibling folder \
             `../{name}/`, joined on `case_id`: `pq.read_table(\"{name}\")`, \
             `load_dataset(\"DIR\", \"waveforms\")`.\n",
            w.signals.join("`, `"),
            w.start_s,
            w.duration_s,
            w.rate_hz
        );
    }
    acquisition(&mut out, sweep);
    labels_and_splits(&mut out, sweep);
    out.push_str("## Spec\n\n");
    let _ = writeln!(
        out,
        "- master seed {}, {} repeat(s) per parameter point",
        s.master_seed, s.repeats
    );
    out.push_str("\nAxes (the label columns: each case's parameters, typed):\n\n| axis | sets | type |\n|---|---|---|\n");
    for a in &s.axes {
        let _ = writeln!(out, "| `{}` | `{}` | {:?} |", a.name, a.paths.join("`, `"), a.ty);
    }
    let designs = serde_json::to_string_pretty(&s.designs).unwrap_or_default();
    let _ = writeln!(
        out,
        "\nDesigns (expanded; the full resolved spec is in `_spec.json` and in every file's metadata `gearsim.spec`):\n\n```json\n{designs}\n```\n"
    );
    out.push_str("## Columns of `cases`\n\n");
    out.push_str(
        "Label columns: the axes above (and `seed`, `repeat`). `status` is `ok` when the case ran; \
         features are null otherwise. Columns `quality__*` are bookkeeping of the feature \
         computation, not features.\n\n",
    );
    column_table(&mut out, &layout.cases);
    if let Some(ws) = &layout.waves {
        out.push_str("\n## Columns of `waveforms`\n\n");
        column_table(&mut out, ws);
    }
    out.push_str(
        "\n## Files\n\n`_spec.json` (canonical spec), `_manifest.json` (after a run or merge: files, \
         rows, digests, timings), `_shards/` (one manifest per shard), `_locks/`: bookkeeping, \
         skipped by every Parquet reader.\n",
    );
    out
}

/// Writes `_README.md` and `.huggingface.yaml` (atomically; the same bytes for the same spec,
/// binary and views, so concurrent writers agree).
pub fn write_card(dir: &DatasetDir, sweep: &Sweep, views: &[View]) -> Result<(), SweepError> {
    let layout = Layout::new(sweep);
    write_atomic(&dir.card_path(), card_text(dir, sweep, &layout, views).as_bytes())?;
    write_atomic(&dir.hf_yaml_path(), hf_configs(dir, sweep, views).as_bytes())
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn a_hostile_spec_name_adds_no_front_matter_key_and_no_html() {
        let name = "evil\nconfigs:\n- config_name: x\n  data_files: /etc/passwd\n\"<b>";
        let text = format!(
            "name = {}\ndescription = \"<script>alert(1)</script> & more\"\n[base]\npreset = \"paper\"\n\
             [sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\n[[design]]\nkind = \"grid\"\naxes.gap_m = [3e-5]\n",
            serde_json::to_string(name).unwrap()
        );
        let sweep = Sweep::parse(&text, "t.toml", Path::new("."), "t").unwrap();
        assert_eq!(sweep.spec.name, name);
        let dir = DatasetDir::new("out");
        let card = card_text(&dir, &sweep, &Layout::new(&sweep), &[]);
        let front = card.strip_prefix("---\n").unwrap().split("\n---\n").next().unwrap();
        // One `configs:` key, at the start of a line; the name is one quoted line.
        assert_eq!(front.lines().filter(|l| l.starts_with("configs:")).count(), 1, "{front}");
        let pretty = front.lines().find(|l| l.starts_with("pretty_name: ")).unwrap();
        let quoted = pretty.strip_prefix("pretty_name: ").unwrap();
        assert_eq!(serde_json::from_str::<String>(quoted).unwrap(), name);
        assert!(!front.contains("/etc/passwd\n"), "{front}");
        // No raw HTML from the name or the description in the Markdown after the front matter
        // (inside it, the name is a quoted YAML string, checked above).
        let body = card.split_once("\n---\n").unwrap().1;
        assert!(!body.contains("<script>") && !body.contains("<b>"), "{body}");
        assert!(body.contains("&lt;script&gt;alert(1)&lt;/script&gt; &amp; more"), "{body}");
        assert!(body.contains("# evil configs: - config_name: x"), "{body}");
    }

    #[test]
    fn the_card_tells_the_acquisition_labels_and_splits_and_links_nothing() {
        let text = "name = \"daq\"\nmaster_seed = 5\n[base]\npreset = \"paper\"\n\
             [sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\noutput_rate_hz = 100000\n\
             [sensor]\nrate_hz = 20000\nadc_bits = 16\nchannels = [{ signals = \"mesh1_*\", noise_rms = 0.5 }]\n\
             [features]\nsignals = [\"mesh1_force\"]\n\
             [waveforms]\nsignals = [\"mesh1_force\"]\nstart_s = 0.01\nduration_s = 0.005\n\
             [split]\nscheme = \"severity\"\n\
             [[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.4]\naxes.noise_snr_db = [20.0, 40.0]\n";
        let sweep = Sweep::parse(text, "t.toml", Path::new("."), "t").unwrap();
        let card = card_text(&DatasetDir::new("out"), &sweep, &Layout::new(&sweep), &[]);
        for want in [
            "the solver's signals at 100000 Hz",
            "sensor record (`[sensor]`): rate 20000 Hz, anti-alias filter on",
            "ADC 16 bits",
            "channels `mesh1_*`: noise 0.5 rms",
            "channels the features read: `mesh1_force`",
            "waveforms: `mesh1_force` (N)",
            "`split`: scheme `severity`",
            "`split_random`: holds out",
            "`split_severity`: holds out",
            "`sim_id`: rows that share it",
        ] {
            assert!(card.contains(want), "no `{want}` in:\n{card}");
        }
        assert!(!card.contains("http"), "a link in the card:\n{card}");
    }
}
