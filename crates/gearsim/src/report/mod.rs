//! `gearsim report DIR [--out F.html]`: the morning-after report of a study, one self-contained
//! HTML file (inline SVG figures drawn here, no scripts, no network, no fonts to install): the
//! spec and the case counts by status; for each axis, the response of the features that follow
//! it most (median and interquartile spread across the other axes); a detectability table
//! (per feature: effect size and ROC AUC of healthy against each defect severity, monotonicity
//! in severity); by fault kind ([`kinds`]: each kind and severity against healthy and the kinds
//! against each other, with n, bootstrap intervals and a grouped cross-validated AUC); the
//! failures with their messages; timings. A partial dataset (a sweep still
//! running, or missing shards) is reported as far as it goes, and says so.
//!
//! The data comes from `sweep::table::CaseTable` (the sweep crate is the one that reads
//! Parquet); [`stats`] holds the statistics, [`svg`] the figures.

mod kinds;
mod sensitivity;
mod stats;
mod svg;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use sweep::table::{CaseTable, FeatureColumn};

/// `gearsim report` arguments.
#[derive(Args)]
pub struct ReportArgs {
    /// The dataset directory (`gearsim sweep --out DIR`).
    pub dir: PathBuf,
    /// Output HTML file (default: DIR/_report.html, which Parquet readers skip).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write every figure as an SVG file into this directory.
    #[arg(long)]
    pub svg_dir: Option<PathBuf>,
    /// Leave out the part files that fail their check (listed at the top of the report)
    /// instead of refusing the dataset.
    #[arg(long)]
    pub skip_damaged: bool,
    /// Features shown per axis.
    #[arg(long, default_value_t = 4)]
    pub top: usize,
}

/// One figure: a file stem and its SVG text.
pub struct Figure {
    /// File stem (for `--svg-dir`).
    pub name: String,
    /// SVG document.
    pub svg: String,
}

/// The detectability of one feature.
pub struct Detect {
    /// Feature column.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Per severity: (AUC, Cohen's d).
    pub per_severity: Vec<(f64, f64)>,
    /// Spearman correlation of the feature with the defect size.
    pub rho: f64,
    /// Medians per level (healthy first) move in one direction.
    pub monotone: bool,
    /// Mean of `2 |AUC - 0.5|` over severities: 0 no separation, 1 perfect.
    pub score: f64,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// A number in 4 significant digits.
pub fn num(x: f64) -> String {
    if x.is_nan() {
        "-".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else if x == 0.0 {
        "0".into()
    } else if (1e-3..1e5).contains(&x.abs()) {
        let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// The groups of an axis: (label, numeric value) in axis order, and each row's group.
fn axis_groups(t: &CaseTable, k: usize) -> (Vec<(String, Option<f64>)>, Vec<usize>) {
    let a = &t.axes[k];
    let mut groups: Vec<(String, Option<f64>)> = Vec::new();
    for (l, n) in a.labels.iter().zip(&a.numbers) {
        let l = l.clone().unwrap_or_else(|| "(base)".into());
        if !groups.iter().any(|g| g.0 == l) {
            groups.push((l, *n));
        }
    }
    // A unit (a gearbox's scatter seed, a trajectory's unit) is a name, not a quantity: its
    // values are categories, drawn apart, not joined by a line.
    let roles = sweep::spec::split::AxisRoles::of(&t.sweep.spec.axes);
    if roles.unit.contains(&k) {
        groups.iter_mut().for_each(|g| g.1 = None);
    }
    if groups.iter().all(|g| g.1.is_some()) {
        groups.sort_by(|a, b| a.1.unwrap_or(0.0).total_cmp(&b.1.unwrap_or(0.0)));
    }
    let of_row = a
        .labels
        .iter()
        .map(|l| {
            let l = l.as_deref().unwrap_or("(base)");
            groups.iter().position(|g| g.0 == l).unwrap_or(0)
        })
        .collect();
    (groups, of_row)
}

/// Eta squared of the feature's ranks over the groups: the share of its rank variance the axis
/// explains (0: none, 1: all).
fn eta_squared(values: &[f64], group: &[usize], ok: &[bool], n_groups: usize) -> f64 {
    let (v, g): (Vec<f64>, Vec<usize>) = values
        .iter()
        .zip(group)
        .zip(ok)
        .filter(|((x, _), o)| **o && x.is_finite())
        .map(|((x, g), _)| (*x, *g))
        .unzip();
    if v.len() < 3 {
        return f64::NAN;
    }
    let r = stats::ranks(&v);
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let total: f64 = r.iter().map(|x| (x - mean).powi(2)).sum();
    if total == 0.0 {
        return 0.0;
    }
    let mut sum = vec![0.0; n_groups];
    let mut cnt = vec![0usize; n_groups];
    for (x, g) in r.iter().zip(&g) {
        sum[*g] += x;
        cnt[*g] += 1;
    }
    let between: f64 = (0..n_groups)
        .filter(|&i| cnt[i] > 0)
        .map(|i| cnt[i] as f64 * (sum[i] / cnt[i] as f64 - mean).powi(2))
        .sum();
    between / total
}

/// The axis that sets the defect size (`defects.0.size`), if any.
pub fn defect_axis(t: &CaseTable) -> Option<usize> {
    t.sweep
        .spec
        .axes
        .iter()
        .position(|a| a.paths.iter().any(|p| p.starts_with("defects.") && p.ends_with(".size")))
}

/// The detectability of every feature: healthy (defect size 0) against each severity.
pub fn detectability(t: &CaseTable, k: usize, ok: &[bool]) -> (Vec<f64>, Vec<Detect>) {
    let sizes = &t.axes[k].numbers;
    let mut severities: Vec<f64> =
        sizes.iter().flatten().copied().filter(|s| *s != 0.0 && s.is_finite()).collect();
    severities.sort_by(f64::total_cmp);
    severities.dedup();
    let pick = |f: &FeatureColumn, level: f64| -> Vec<f64> {
        f.values
            .iter()
            .zip(sizes)
            .zip(ok)
            .filter(|((x, s), o)| **o && x.is_finite() && **s == Some(level))
            .map(|((x, _), _)| *x)
            .collect()
    };
    let size_f: Vec<f64> = sizes
        .iter()
        .zip(ok)
        .map(|(s, o)| if *o { s.unwrap_or(f64::NAN) } else { f64::NAN })
        .collect();
    let mut out: Vec<Detect> = t
        .features
        .iter()
        .map(|f| {
            let healthy = pick(f, 0.0);
            let per_severity: Vec<(f64, f64)> = severities
                .iter()
                .map(|&s| {
                    let d = pick(f, s);
                    (stats::auc(&healthy, &d), stats::cohens_d(&healthy, &d))
                })
                .collect();
            let medians: Vec<f64> = std::iter::once(0.0)
                .chain(severities.iter().copied())
                .map(|s| stats::quantile(&stats::sorted_finite(pick(f, s)), 0.5))
                .collect();
            let diffs: Vec<f64> = medians.windows(2).map(|w| w[1] - w[0]).collect();
            let monotone = !diffs.is_empty()
                && diffs.iter().all(|d| d.is_finite())
                && (diffs.iter().all(|d| *d > 0.0) || diffs.iter().all(|d| *d < 0.0));
            let seps: Vec<f64> = per_severity
                .iter()
                .map(|(a, _)| 2.0 * (a - 0.5).abs())
                .filter(|x| x.is_finite())
                .collect();
            let score = if seps.is_empty() {
                f64::NAN
            } else {
                seps.iter().sum::<f64>() / seps.len() as f64
            };
            Detect {
                name: f.name.clone(),
                unit: f.unit.clone(),
                per_severity,
                rho: stats::spearman(&size_f, &f.values),
                monotone,
                score,
            }
        })
        .collect();
    out.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then(b.rho.abs().total_cmp(&a.rho.abs()))
            .then(a.name.cmp(&b.name))
    });
    out.retain(|d| d.score.is_finite());
    (severities, out)
}

/// Builds the report: the HTML text and its figures.
pub fn build(t: &CaseTable, dir: &Path, top: usize) -> (String, Vec<Figure>) {
    let s = &t.sweep.spec;
    let total = t.sweep.plan.len() as usize;
    let ok: Vec<bool> = t.status.iter().map(|s| s == "ok").collect();
    let n_ok = ok.iter().filter(|o| **o).count();
    let mut h = String::new();
    let mut figs: Vec<Figure> = Vec::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>gearsim report: {name}</title>\n<style>\
         body{{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em;color:#222}}\
         table{{border-collapse:collapse;margin:.5em 0;font-size:90%}}td,th{{border:1px solid #ccc;padding:2px 6px;text-align:left}}\
         th{{background:#f0f0f0}}.warn{{background:#fff3cd;border:1px solid #e0c060;padding:.5em 1em}}\
         .figs{{display:flex;flex-wrap:wrap;gap:8px}}.wide{{overflow-x:auto;max-width:100%}}code{{background:#f6f6f6}}.num{{text-align:right}}\
         </style></head><body>\n<h1>gearsim report: {name}</h1>\n",
        name = esc(&s.name)
    );
    if !s.description.is_empty() {
        let _ = writeln!(h, "<p>{}</p>", esc(&s.description));
    }
    // --- damaged parts left out (`--skip-damaged`)
    if !t.skipped.is_empty() {
        let _ = writeln!(
            h,
            "<div class=\"warn\" id=\"damaged\"><p><b>Damaged dataset:</b> {} part file(s) failed their check and were left out (<code>--skip-damaged</code>); their cases are counted as missing below. <code>gearsim verify</code> lists the damage, <code>gearsim sweep --resume</code> reruns the cases.</p><ul>",
            t.skipped.len()
        );
        for (p, why) in &t.skipped {
            let _ = writeln!(
                h,
                "<li><code>{}</code>: {}</li>",
                esc(&p.display().to_string()),
                esc(why)
            );
        }
        h.push_str("</ul></div>\n");
    }
    // --- completeness
    let missing = total.saturating_sub(t.len());
    if missing > 0 {
        let _ = writeln!(
            h,
            "<p class=\"warn\" id=\"partial\"><b>Partial dataset:</b> {} of {total} cases present ({missing} missing: a sweep still running, a shard not run, or cases lost). Everything below is over the cases present.</p>",
            t.len()
        );
    }
    let journals = sweep::dataset::DatasetDir::new(dir).journals().map(|j| j.len()).unwrap_or(0);
    if journals > 0 {
        let _ = writeln!(
            h,
            "<p class=\"warn\">{journals} journal(s) hold finished cases not yet in a part file (a sweep is running or was killed: `gearsim merge` turns them into parts); they are not in this report.</p>"
        );
    }
    // --- spec and counts
    let _ = writeln!(h, "<h2>Study</h2>\n<table>");
    let row = |h: &mut String, k: &str, v: &str| {
        let _ = writeln!(h, "<tr><th>{k}</th><td>{v}</td></tr>");
    };
    row(&mut h, "dataset", &format!("<code>{}</code>", esc(&dir.display().to_string())));
    row(&mut h, "spec hash", &format!("<code>{}</code>", &t.sweep.hash));
    row(&mut h, "model", &format!("{} ({})", esc(&s.base_source), esc(&s.model_version)));
    row(
        &mut h,
        "simulation",
        &format!(
            "dt {} s, {} s, features over [{} s, {} s]",
            s.base.sim.dt_s, s.base.sim.t_end_s, s.base.sim.steady_start_s, s.base.sim.t_end_s
        ),
    );
    row(&mut h, "cases", &format!("{total} in the spec, {} present", t.len()));
    let counts = t.status_counts();
    let c: Vec<String> = counts.iter().map(|(k, v)| format!("{k}: {v}")).collect();
    row(&mut h, "by status", &esc(&c.join(", ")));
    row(&mut h, "master seed, repeats", &format!("{}, {}", s.master_seed, s.repeats));
    row(&mut h, "features", &format!("{} columns", t.features.len()));
    let _ = writeln!(h, "</table>\n<table><tr><th>axis</th><th>sets</th><th>values</th></tr>");
    for (k, a) in s.axes.iter().enumerate() {
        let (groups, _) = axis_groups(t, k);
        let vals: Vec<String> = groups.iter().map(|g| g.0.clone()).take(12).collect();
        let more = if groups.len() > 12 {
            format!(" ... ({} values)", groups.len())
        } else {
            String::new()
        };
        let _ = writeln!(
            h,
            "<tr><td><code>{}</code></td><td><code>{}</code></td><td>{}{more}</td></tr>",
            esc(&a.name),
            esc(&a.paths.join(", ")),
            esc(&vals.join(", "))
        );
    }
    h.push_str("</table>\n");
    sensitivity::section(t, &mut h, &mut figs);
    // --- detectability
    let dk = defect_axis(t);
    h.push_str("<h2 id=\"detectability\">Detectability</h2>\n");
    match dk {
        None => h.push_str("<p>No axis sets a defect size (<code>defects.N.size</code>): no healthy/defective comparison.</p>\n"),
        Some(k) => {
            let (sev, det) = detectability(t, k, &ok);
            let healthy = t.axes[k].numbers.iter().zip(&ok).filter(|(s, o)| **o && **s == Some(0.0)).count();
            if sev.is_empty() || healthy == 0 || det.is_empty() {
                let _ = writeln!(
                    h,
                    "<p>Axis <code>{}</code>: {healthy} healthy ok cases (size 0) and {} severities: nothing to compare.</p>",
                    esc(&t.axes[k].name),
                    sev.len()
                );
            } else {
                let _ = writeln!(
                    h,
                    "<p>Healthy = <code>{}</code> = 0 ({healthy} ok cases), against each severity, over the ok cases and all other axes. \
                     AUC: ROC area of telling the severity from healthy by larger values (0.5: no information; below 0.5: the feature falls with the defect); \
                     d: Cohen's effect size; rho: Spearman correlation with the defect size; monotone: the medians move one way from healthy to the largest severity. \
                     Ranked by the mean separation 2|AUC - 0.5|.</p>",
                    esc(&t.axes[k].name)
                );
                h.push_str("<table id=\"best-per-severity\"><tr><th>severity</th><th>best feature</th><th>AUC</th><th>d</th></tr>\n");
                for (j, sv) in sev.iter().enumerate() {
                    let best = det
                        .iter()
                        .filter(|d| d.per_severity[j].0.is_finite())
                        .max_by(|a, b| {
                            (a.per_severity[j].0 - 0.5).abs().total_cmp(&(b.per_severity[j].0 - 0.5).abs())
                                .then(a.per_severity[j].1.abs().total_cmp(&b.per_severity[j].1.abs()))
                        });
                    if let Some(b) = best {
                        let _ = writeln!(
                            h,
                            "<tr><td class=\"num\">{}</td><td><code>{}</code></td><td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
                            num(*sv),
                            esc(&b.name),
                            num(b.per_severity[j].0),
                            num(b.per_severity[j].1)
                        );
                    }
                }
                h.push_str("</table>\n<div class=\"wide\"><table id=\"detectability-table\"><tr><th>feature</th><th>unit</th>");
                for sv in &sev {
                    let _ = write!(h, "<th>AUC {}</th><th>d {}</th>", num(*sv), num(*sv));
                }
                h.push_str("<th>rho</th><th>monotone</th></tr>\n");
                for d in det.iter().take(25) {
                    let _ = write!(h, "<tr><td><code>{}</code></td><td>{}</td>", esc(&d.name), esc(&d.unit));
                    for (a, e) in &d.per_severity {
                        let _ = write!(h, "<td class=\"num\">{}</td><td class=\"num\">{}</td>", num(*a), num(*e));
                    }
                    let _ = writeln!(
                        h,
                        "<td class=\"num\">{}</td><td>{}</td></tr>",
                        num(d.rho),
                        if d.monotone { "yes" } else { "no" }
                    );
                }
                let _ = writeln!(h, "</table></div>\n<p>{} of {} features shown.</p>", det.len().min(25), det.len());
                let bars: Vec<(String, f64)> = det.iter().take(12).map(|d| (d.name.clone(), d.score)).collect();
                figs.push(Figure {
                    name: "detectability".into(),
                    svg: svg::bars("Separation of healthy from defective, 2|AUC - 0.5| (mean over severities)", &bars),
                });
                let _ = writeln!(h, "<div class=\"figs\">{}</div>", figs.last().map_or("", |f| f.svg.as_str()));
            }
        }
    }
    kinds::section(t, &ok, &mut h);
    // --- response per axis
    let grid = !sensitivity::replaces_response(t);
    h.push_str(if grid { "<h2 id=\"response\">Response per axis</h2>\n<p>For each axis, the features that follow it most (share of their rank variance the axis explains, eta&sup2;): median over the ok cases at each value (line) and the interquartile range across the other axes (band); for categories (units, kinds, a value left at the base), a dot and a bar each, unjoined.</p>\n" } else { "" });
    for (k, a) in t.axes.iter().enumerate().filter(|_| grid) {
        let (groups, of_row) = axis_groups(t, k);
        if groups.len() < 2 {
            let _ = writeln!(h, "<p><code>{}</code>: one value only.</p>", esc(&a.name));
            continue;
        }
        let mut scored: Vec<(f64, &FeatureColumn)> = t
            .features
            .iter()
            .map(|f| (eta_squared(&f.values, &of_row, &ok, groups.len()), f))
            .filter(|(e, _)| e.is_finite())
            .collect();
        scored.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.name.cmp(&y.1.name)));
        let _ = writeln!(h, "<h3>{}</h3>\n<div class=\"figs\">", esc(&a.name));
        for (e, f) in scored.iter().take(top) {
            let mut med = Vec::new();
            let mut lo = Vec::new();
            let mut hi = Vec::new();
            for g in 0..groups.len() {
                let v = stats::sorted_finite(
                    f.values
                        .iter()
                        .zip(&of_row)
                        .zip(&ok)
                        .filter(|((_, r), o)| **o && **r == g)
                        .map(|((x, _), _)| *x),
                );
                med.push(stats::quantile(&v, 0.5));
                lo.push(stats::quantile(&v, 0.25));
                hi.push(stats::quantile(&v, 0.75));
            }
            let labels: Vec<String> = groups.iter().map(|g| g.0.clone()).collect();
            let xs: Option<Vec<f64>> = groups.iter().map(|g| g.1).collect();
            let fig = Figure {
                name: format!("response-{}-{}", sanitize(&a.name), sanitize(&f.name)),
                svg: svg::response(
                    &f.name,
                    &f.unit,
                    &a.name,
                    &labels,
                    xs.as_deref(),
                    &med,
                    &lo,
                    &hi,
                    *e,
                ),
            };
            h.push_str(&fig.svg);
            figs.push(fig);
        }
        h.push_str("</div>\n");
    }
    // --- failures
    let bad: Vec<usize> = (0..t.len()).filter(|&i| !ok[i]).collect();
    let _ = writeln!(
        h,
        "<h2 id=\"failures\">Failures</h2>\n<p>{} of {} cases present are not ok.</p>",
        bad.len(),
        t.len()
    );
    if !bad.is_empty() {
        h.push_str(
            "<table><tr><th>case</th><th>status</th><th>parameters</th><th>message</th></tr>\n",
        );
        for &i in bad.iter().take(100) {
            let params: Vec<String> = t
                .axes
                .iter()
                .map(|a| format!("{}={}", a.name, a.labels[i].as_deref().unwrap_or("(base)")))
                .collect();
            let msg = t.error[i].as_deref().unwrap_or("");
            let msg: String = msg.chars().take(400).collect();
            let _ = writeln!(
                h,
                "<tr><td class=\"num\">{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                t.index[i],
                esc(&t.status[i]),
                esc(&params.join(", ")),
                esc(&msg)
            );
        }
        if bad.len() > 100 {
            let _ = writeln!(h, "<tr><td colspan=\"4\">... and {} more</td></tr>", bad.len() - 100);
        }
        h.push_str("</table>\n");
    }
    // --- timings
    h.push_str("<h2 id=\"timings\">Timings</h2>\n");
    let w = stats::sorted_finite(t.wall_s.iter().copied());
    if !w.is_empty() {
        let _ = writeln!(
            h,
            "<p>Wall time per case: median {} s, 90 % {} s, max {} s; {} s of worker time in all ({} ok cases).</p>",
            num(stats::quantile(&w, 0.5)),
            num(stats::quantile(&w, 0.9)),
            num(w[w.len() - 1]),
            num(w.iter().sum()),
            n_ok
        );
    }
    if !t.runs.is_empty() {
        h.push_str("<table><tr><th>shard</th><th>wall s</th><th>threads</th><th>cases run</th><th>skipped</th><th>cases/s</th><th>writer share</th><th>interrupted</th></tr>\n");
        for (shard, r) in &t.runs {
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{} %</td><td>{}</td></tr>",
                esc(shard),
                num(r.wall_s),
                r.threads,
                r.cases_run,
                r.cases_skipped,
                num(r.cases_per_s),
                num(100.0 * r.writer_share),
                if r.interrupted { "yes" } else { "no" }
            );
        }
        h.push_str("</table>\n");
    }
    let _ = writeln!(
        h,
        "<p><small>gearsim {} (commit <code>{}</code>)</small></p>\n</body></html>",
        sweep::dataset::GEARSIM_VERSION,
        sweep::dataset::GIT_COMMIT
    );
    (h, figs)
}

fn sanitize(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '-' }).collect()
}

/// `gearsim report`.
pub fn run(args: &ReportArgs) -> Result<ExitCode> {
    let t = CaseTable::load_with(&args.dir, args.skip_damaged)
        .with_context(|| format!("reading the dataset {}", args.dir.display()))?;
    let (html, figs) = build(&t, &args.dir, args.top.max(1));
    let out = args.out.clone().unwrap_or_else(|| args.dir.join("_report.html"));
    // Every file through the one write path: a temporary file, fsync, rename; a link at the
    // output name is refused, so a dataset cannot make the report overwrite a file outside it.
    sweep::safe_io::write_atomic(&out, html.as_bytes())
        .with_context(|| format!("writing the report {}", out.display()))?;
    if let Some(d) = &args.svg_dir {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
        for f in &figs {
            let p = d.join(format!("{}.svg", f.name));
            sweep::safe_io::write_atomic(&p, f.svg.as_bytes())
                .with_context(|| format!("writing the figure {}", p.display()))?;
        }
    }
    let total = t.sweep.plan.len() as usize;
    outln!(
        "report: {} ({} of {total} cases{}; {} figures)",
        out.display(),
        t.len(),
        if t.len() < total { ", partial" } else { "" },
        figs.len()
    )?;
    if !t.skipped.is_empty() {
        outln!(
            "report: {} damaged part(s) left out (--skip-damaged), listed at the top of the report:",
            t.skipped.len()
        )?;
        for (p, why) in &t.skipped {
            outln!("  {}: {why}", p.display())?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
