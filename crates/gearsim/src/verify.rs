//! `gearsim verify DIR`: checks a dataset without changing it (`sweep::verify`) and prints what
//! it found. Exit code 0: intact and complete; 1: incomplete or damaged (listed); 2: not a
//! dataset or unreadable.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;

/// Arguments of `gearsim verify`.
#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// Dataset directory.
    pub dir: PathBuf,
}

/// Prints up to 20 lines of a list under a heading.
fn list(what: &str, items: &[String]) -> std::io::Result<()> {
    if items.is_empty() {
        return Ok(());
    }
    outln!("{what}: {}", items.len())?;
    for l in items.iter().take(20) {
        outln!("  {l}")?;
    }
    if items.len() > 20 {
        outln!("  ... {} more", items.len() - 20)?;
    }
    Ok(())
}

/// Runs the command.
pub fn run(args: &VerifyArgs) -> Result<ExitCode> {
    let r = sweep::verify::verify(&args.dir)?;
    let c = &r.census;
    outln!("verify {}: {} of {} cases present", args.dir.display(), c.present, c.total)?;
    let counts: Vec<String> = c.status_counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
    if !counts.is_empty() {
        outln!("status: {}", counts.join(", "))?;
    }
    if let Some(state) = &r.pending_compaction {
        outln!(
            "pending compaction (state {state}): the next `gearsim merge` finishes or rolls it back"
        )?;
    }
    list("manifest problems (unreadable, or not matching the spec or the data)", &r.bad_manifests)?;
    list("not checked", &r.notes)?;
    list(
        "damaged parts",
        &c.damaged.iter().map(|(p, why)| format!("{}: {why}", p.display())).collect::<Vec<_>>(),
    )?;
    let journals: Vec<String> = r
        .journals
        .iter()
        .map(|j| {
            let mut s = format!("{}: {} records", j.path.display(), j.records);
            if j.damaged_bytes > 0 {
                s.push_str(&format!(
                    ", {} damaged bytes (their cases will run again)",
                    j.damaged_bytes
                ));
            }
            if j.torn {
                s.push_str(", a torn last record");
            }
            s.push_str(if j.live {
                " (its shard is running)"
            } else {
                " (recovered by the next merge or --resume)"
            });
            s
        })
        .collect();
    list("journals", &journals)?;
    list(
        "running shards",
        &c.running.iter().map(|(l, h)| format!("{l}: {h}")).collect::<Vec<_>>(),
    )?;
    outln!("missing cases: {}", c.missing.len())?;
    list(
        "duplicate cases",
        &c.duplicates
            .iter()
            .map(|(i, ps)| format!("case {i}: {} rows", ps.len()))
            .collect::<Vec<_>>(),
    )?;
    list(
        "unexpected rows",
        &c.unexpected.iter().map(|(i, id)| format!("case {i}: id {id}")).collect::<Vec<_>>(),
    )?;
    let w = &c.waveforms;
    if !w.clean() {
        let head = format!(
            "waveform problems ({} orphans, {} missing, {} duplicated)",
            w.orphans, w.missing, w.duplicates
        );
        list(&head, &w.examples)?;
    }
    let verdict = if r.complete() {
        "intact and complete"
    } else if r.intact() {
        "intact, incomplete"
    } else {
        "DAMAGED or inconsistent: see above"
    };
    outln!("verdict: {verdict}")?;
    Ok(if r.complete() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
