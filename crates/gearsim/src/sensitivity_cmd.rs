//! `gearsim sensitivity DIR [--outputs PATTERN]... [--json | --csv]`: the global sensitivity
//! indices of a `sobol` or `morris` dataset, for every selected feature column: S1 and ST (and
//! S2 with second order) or Morris mu*, mu and sigma, with bootstrap intervals and a "not
//! converged" flag. The numerics are the `sensitivity` crate's; this file maps a dataset's
//! cases onto the design's rows ([`analyze`], which the report's sensitivity section uses too)
//! and prints the result.
//!
//! A case that is not `ok` (failed, diverged, stalled, timed out), not in the dataset yet, or
//! whose feature value is null or NaN is a missing output: its Saltelli block (or Morris
//! trajectory) is dropped for that feature and counted, never filled.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;
use rayon::prelude::*;
use sensitivity::{Estimate, MorrisIndices, Options, SobolIndices};
use sweep::design::{Design, FactorGroup, Study};
use sweep::table::CaseTable;

/// `gearsim sensitivity` arguments.
#[derive(Args)]
pub struct SensitivityArgs {
    /// The dataset directory of a `sobol` or `morris` sweep.
    pub dir: PathBuf,
    /// Feature columns to analyse, by name or `*` pattern (repeatable; default: every feature
    /// column).
    #[arg(long = "outputs", value_name = "PATTERN")]
    pub outputs: Vec<String>,
    /// Print JSON.
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,
    /// Print CSV, one row per output, index and factor.
    #[arg(long)]
    pub csv: bool,
    /// Bootstrap resamples of the intervals.
    #[arg(long, default_value_t = 1000)]
    pub resamples: usize,
    /// Confidence level of the intervals.
    #[arg(long, default_value_t = 0.95)]
    pub confidence: f64,
    /// An index is "not converged" when its interval is wider than this share of
    /// max(|index|, floor).
    #[arg(long, default_value_t = Options::default().max_width_share)]
    pub max_width: f64,
    /// The floor of that rule: a share of variance for Sobol' indices, a share of the output's
    /// largest mu* for Morris.
    #[arg(long, default_value_t = Options::default().floor)]
    pub floor: f64,
    /// Seed of the bootstrap resampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// The indices of one output.
pub enum Indices {
    /// Of a `sobol` design.
    Sobol(SobolIndices),
    /// Of a `morris` design.
    Morris(MorrisIndices),
}

/// One analysed feature column.
pub struct Output {
    /// Column name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Its indices.
    pub indices: Indices,
}

/// The sensitivity analysis of a dataset.
pub struct Analysis {
    /// The design block.
    pub design: Design,
    /// Its factors (groups), in index order.
    pub factors: Vec<FactorGroup>,
    /// Cases of the spec.
    pub cases: u64,
    /// Cases present in the dataset.
    pub present: usize,
    /// Present cases that are not `ok`.
    pub not_ok: usize,
    /// The settings of the intervals.
    pub options: Options,
    /// One entry per analysed feature column.
    pub outputs: Vec<Output>,
}

/// Why a dataset's design is not one the indices can be computed from, if it is not.
pub fn refusal(t: &CaseTable) -> Option<String> {
    let designs = &t.sweep.spec.designs;
    match designs.as_slice() {
        [d] if d.study().is_some() => None,
        [] => Some("its spec has no [[design]] block (one case)".into()),
        ds => {
            let kinds: Vec<&str> = ds.iter().map(Design::kind).collect();
            Some(format!(
                "its design is {} ({}), not one `sobol` or `morris` block: the indices are computed from a Saltelli sample or Morris trajectories, row by row; a grid's one-at-a-time response is in `gearsim report`",
                if ds.len() == 1 {
                    "one block".to_string()
                } else {
                    format!("{} blocks", ds.len())
                },
                kinds.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(" x ")
            ))
        }
    }
}

/// The indices of the feature columns of `t` that `patterns` select (all for none).
pub fn analyze(t: &CaseTable, patterns: &[String], options: Options) -> Result<Analysis> {
    if let Some(why) = refusal(t) {
        bail!("`gearsim sensitivity` cannot analyse this dataset: {why}");
    }
    options.check()?;
    let design = t.sweep.spec.designs[0].clone();
    let (Design::Sobol { groups, .. } | Design::Morris { groups, .. }) = &design else {
        unreachable!("refusal() admits sensitivity designs only");
    };
    let factors = groups.clone();
    let study = design.study().expect("a sensitivity design").map_err(anyhow::Error::msg)?;
    let rows = t.sweep.plan.len();
    let selected: Vec<&sweep::table::FeatureColumn> = t
        .features
        .iter()
        .filter(|f| {
            patterns.is_empty()
                || patterns.iter().any(|p| gearsim_core::signals::glob_match(p, &f.name))
        })
        .collect();
    if selected.is_empty() {
        let names: Vec<&str> = t.features.iter().map(|f| f.name.as_str()).take(12).collect();
        bail!(
            "--outputs {}: no feature column matches; the dataset has {} (e.g. {})",
            patterns.join(", "),
            t.features.len(),
            names.join(", ")
        );
    }
    let ok: Vec<bool> = t.status.iter().map(|s| s == "ok").collect();
    let outputs = selected
        .par_iter()
        .map(|f| {
            // One output per design row, NaN where the case is missing or not ok.
            let mut y = vec![f64::NAN; rows as usize];
            for ((&i, &v), &good) in t.index.iter().zip(&f.values).zip(&ok) {
                if good && i < rows {
                    y[i as usize] = v;
                }
            }
            let indices = match &study {
                Study::Sobol(s) => {
                    Indices::Sobol(sensitivity::sobol_indices(&s.layout, &y, &options)?)
                }
                Study::Morris(m) => Indices::Morris(sensitivity::morris_indices(m, &y, &options)?),
            };
            Ok(Output { name: f.name.clone(), unit: f.unit.clone(), indices })
        })
        .collect::<Result<Vec<_>, sensitivity::SensitivityError>>()?;
    Ok(Analysis {
        design,
        factors,
        cases: rows,
        present: t.len(),
        not_ok: ok.iter().filter(|o| !**o).count(),
        options,
        outputs,
    })
}

impl Analysis {
    /// One line: the design, its size and the cases present.
    pub fn summary(&self) -> String {
        let k = self.factors.len();
        let size = match &self.design {
            Design::Sobol { n, second_order: true, .. } => {
                format!("N = {n} base points x (2k + 2 = {})", 2 * k + 2)
            }
            Design::Sobol { n, .. } => format!("N = {n} base points x (k + 2 = {})", k + 2),
            Design::Morris { r, levels, .. } => {
                format!("r = {r} trajectories x (k + 1 = {}) on {levels} levels", k + 1)
            }
            _ => String::new(),
        };
        format!(
            "`{}` design, k = {k} factors, {size} = {} cases; {} present, {} not ok",
            self.design.kind(),
            self.cases,
            self.present,
            self.not_ok
        )
    }

    /// The name of factor `g`, with its axes when it is a group.
    pub fn factor_label(&self, g: usize) -> String {
        let f = &self.factors[g];
        if f.axes.len() == 1 && f.axes[0] == f.name {
            f.name.clone()
        } else {
            format!("{} ({})", f.name, f.axes.join(", "))
        }
    }
}

/// The blocks used and dropped of an output, as "254 of 256 base points (2 dropped)".
pub fn usage(indices: &Indices) -> String {
    let (used, dropped, what) = match indices {
        Indices::Sobol(s) => (s.points_used, s.points_dropped, "base points"),
        Indices::Morris(m) => (m.trajectories_used, m.trajectories_dropped, "trajectories"),
    };
    let mut s = format!("{used} of {} {what}", used + dropped);
    if dropped > 0 {
        let _ = write!(s, " ({dropped} dropped: a case missing or not ok)");
    }
    s
}

fn cell(e: &Estimate) -> String {
    if e.value.is_nan() {
        return "-".into();
    }
    format!("{:.4} [{:.4}, {:.4}]{}", e.value, e.lo, e.hi, if e.converged { "" } else { " *" })
}

fn text(a: &Analysis, dir: &str) -> String {
    let mut s = format!("sensitivity of {dir}: {}\n", a.summary());
    let pct = 100.0 * a.options.confidence;
    let _ = writeln!(
        s,
        "intervals: {pct} % percentile bootstrap, {} resamples; * = not converged (wider than {} of max(|index|, {}{}))",
        a.options.resamples,
        a.options.max_width_share,
        a.options.floor,
        if matches!(a.design, Design::Morris { .. }) { " x the largest mu*" } else { "" }
    );
    let width = (0..a.factors.len()).map(|g| a.factor_label(g).len()).max().unwrap_or(6).max(6);
    for o in &a.outputs {
        let _ = writeln!(s, "\n{} [{}]: {}", o.name, o.unit, usage(&o.indices));
        match &o.indices {
            Indices::Sobol(r) if r.constant => s.push_str("  constant output: no indices\n"),
            Indices::Sobol(r) => {
                let _ = writeln!(s, "  {:width$}  {:32}  {:32}", "factor", "S1", "ST");
                for g in 0..a.factors.len() {
                    let _ = writeln!(
                        s,
                        "  {:width$}  {:32}  {:32}",
                        a.factor_label(g),
                        cell(&r.s1[g]),
                        cell(&r.st[g])
                    );
                }
                for ((g, h), e) in &r.s2 {
                    let pair = format!("{} x {}", a.factors[*g].name, a.factors[*h].name);
                    let _ = writeln!(s, "  S2 {pair}: {}", cell(e));
                }
            }
            Indices::Morris(r) => {
                let _ = writeln!(
                    s,
                    "  {:width$}  {:40}  {:>12}  {:>12}",
                    "factor", "mu*", "mu", "sigma"
                );
                for g in 0..a.factors.len() {
                    let _ = writeln!(
                        s,
                        "  {:width$}  {:40}  {:>12.5e}  {:>12.5e}",
                        a.factor_label(g),
                        format!(
                            "{:.5e} [{:.5e}, {:.5e}]{}",
                            r.mu_star[g].value,
                            r.mu_star[g].lo,
                            r.mu_star[g].hi,
                            if r.mu_star[g].converged { "" } else { " *" }
                        ),
                        r.mu[g],
                        r.sigma[g]
                    );
                }
            }
        }
    }
    s
}

/// A CSV field: quoted when it holds a comma, quote or newline.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn csv_num(x: f64) -> String {
    if x.is_finite() { format!("{x:?}") } else { String::new() }
}

fn csv(a: &Analysis) -> String {
    let mut s =
        String::from("output,unit,index,factor,value,lo,hi,converged,blocks_used,blocks_dropped\n");
    for o in &a.outputs {
        let (used, dropped) = match &o.indices {
            Indices::Sobol(r) => (r.points_used, r.points_dropped),
            Indices::Morris(r) => (r.trajectories_used, r.trajectories_dropped),
        };
        let mut row = |index: &str, factor: &str, e: Estimate, flag: bool| {
            let _ = writeln!(
                s,
                "{},{},{index},{},{},{},{},{},{used},{dropped}",
                csv_field(&o.name),
                csv_field(&o.unit),
                csv_field(factor),
                csv_num(e.value),
                csv_num(e.lo),
                csv_num(e.hi),
                if flag { e.converged.to_string() } else { String::new() }
            );
        };
        let plain = |v: f64| Estimate { value: v, ..Estimate::UNDEFINED };
        match &o.indices {
            Indices::Sobol(r) => {
                for (g, f) in a.factors.iter().enumerate() {
                    row("S1", &f.name, r.s1[g], true);
                    row("ST", &f.name, r.st[g], true);
                }
                for ((g, h), e) in &r.s2 {
                    row("S2", &format!("{}:{}", a.factors[*g].name, a.factors[*h].name), *e, true);
                }
            }
            Indices::Morris(r) => {
                for (g, f) in a.factors.iter().enumerate() {
                    row("mu_star", &f.name, r.mu_star[g], true);
                    row("mu", &f.name, plain(r.mu[g]), false);
                    row("sigma", &f.name, plain(r.sigma[g]), false);
                }
            }
        }
    }
    s
}

fn json_num(x: f64) -> serde_json::Value {
    serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, serde_json::Value::Number)
}

fn json_est(e: &Estimate) -> serde_json::Value {
    serde_json::json!({
        "value": json_num(e.value), "lo": json_num(e.lo), "hi": json_num(e.hi), "converged": e.converged,
    })
}

fn json(a: &Analysis, dir: &str) -> serde_json::Value {
    let factors: Vec<serde_json::Value> =
        a.factors.iter().map(|f| serde_json::json!({ "name": f.name, "axes": f.axes })).collect();
    let mut design = serde_json::json!({ "kind": a.design.kind(), "factors": factors });
    match &a.design {
        Design::Sobol { n, second_order, .. } => {
            design["n"] = (*n).into();
            design["second_order"] = (*second_order).into();
        }
        Design::Morris { r, levels, .. } => {
            design["r"] = (*r).into();
            design["levels"] = (*levels).into();
        }
        _ => {}
    }
    let per_factor = |es: &[Estimate]| -> Vec<serde_json::Value> {
        es.iter()
            .zip(&a.factors)
            .map(|(e, f)| {
                let mut v = json_est(e);
                v["factor"] = f.name.clone().into();
                v
            })
            .collect()
    };
    let outputs: Vec<serde_json::Value> = a
        .outputs
        .iter()
        .map(|o| match &o.indices {
            Indices::Sobol(r) => {
                let s2: Vec<serde_json::Value> = r
                    .s2
                    .iter()
                    .map(|((g, h), e)| {
                        let mut v = json_est(e);
                        v["factors"] = serde_json::json!([a.factors[*g].name, a.factors[*h].name]);
                        v
                    })
                    .collect();
                serde_json::json!({
                    "name": o.name, "unit": o.unit,
                    "points_used": r.points_used, "points_dropped": r.points_dropped,
                    "constant": r.constant,
                    "S1": per_factor(&r.s1), "ST": per_factor(&r.st), "S2": s2,
                })
            }
            Indices::Morris(r) => {
                let mut mu_star = per_factor(&r.mu_star);
                for (v, (mu, sigma)) in mu_star.iter_mut().zip(r.mu.iter().zip(&r.sigma)) {
                    v["mu"] = json_num(*mu);
                    v["sigma"] = json_num(*sigma);
                }
                serde_json::json!({
                    "name": o.name, "unit": o.unit,
                    "trajectories_used": r.trajectories_used,
                    "trajectories_dropped": r.trajectories_dropped,
                    "factors": mu_star,
                })
            }
        })
        .collect();
    serde_json::json!({
        "dataset": dir,
        "design": design,
        "cases": { "spec": a.cases, "present": a.present, "not_ok": a.not_ok },
        "intervals": {
            "method": "percentile bootstrap",
            "resamples": a.options.resamples,
            "confidence": a.options.confidence,
            "seed": a.options.seed,
            "not_converged_when_wider_than": a.options.max_width_share,
            "floor": a.options.floor,
        },
        "outputs": outputs,
    })
}

/// `gearsim sensitivity`.
pub fn run(args: &SensitivityArgs) -> Result<ExitCode> {
    let t = CaseTable::load(&args.dir)
        .with_context(|| format!("reading the dataset {}", args.dir.display()))?;
    let options = Options {
        resamples: args.resamples,
        confidence: args.confidence,
        seed: args.seed,
        max_width_share: args.max_width,
        floor: args.floor,
    };
    let a = analyze(&t, &args.outputs, options)
        .with_context(|| format!("the dataset {}", args.dir.display()))?;
    let dir = args.dir.display().to_string();
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&json(&a, &dir)).expect("JSON of numbers"))?;
    } else if args.csv {
        use std::io::Write as _;
        std::io::stdout().lock().write_all(csv(&a).as_bytes())?;
    } else {
        use std::io::Write as _;
        std::io::stdout().lock().write_all(text(&a, &dir).as_bytes())?;
    }
    Ok(ExitCode::SUCCESS)
}
