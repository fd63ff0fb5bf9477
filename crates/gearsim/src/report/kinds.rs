//! The report's fault-kind section: every fault point (kind and severity, from the typed labels)
//! and every kind against the healthy cases, and the kinds against each other. Each contrast
//! names the feature that separates it best and says how far to trust that: the sample sizes,
//! a bootstrap interval of that feature's AUC, and a grouped cross-validated AUC, where the
//! feature is chosen and standardised on the other units (or simulations, without a unit axis)
//! and scored on the held-out ones, so neither the choice among hundreds of features nor a unit
//! seen in training inflates it.

use std::fmt::Write as _;

use sweep::table::{CaseTable, FeatureColumn};

use super::{esc, num, stats};

/// Bootstrap resamples per interval.
const BOOTSTRAP: usize = 400;

/// Most folds of the grouped cross-validation (groups are dealt into this many; fewer groups,
/// one fold each).
const MAX_FOLDS: usize = 10;

/// What the cross-validation holds out: each row's group and what a group is.
pub struct Grouping {
    /// `unit` (an axis name) or `simulation`.
    pub what: String,
    /// Each row's group, numbered from 0.
    pub of_row: Vec<usize>,
}

impl Grouping {
    /// Units where a unit axis varies (`scatter_seed`, a trajectory's `unit`), else simulations
    /// (`sim_id`): the rows that share either are not independent.
    pub fn of(t: &CaseTable) -> Grouping {
        let roles = sweep::spec::split::AxisRoles::of(&t.sweep.spec.axes);
        let unit = roles.unit.iter().copied().find(|&k| {
            let l = &t.axes[k].labels;
            l.iter().any(|x| x != &l[0])
        });
        let (what, keys): (String, Vec<String>) = match unit {
            Some(k) => (
                t.axes[k].name.clone(),
                t.axes[k].labels.iter().map(|l| l.clone().unwrap_or_default()).collect(),
            ),
            None => ("simulation".into(), t.sim_id.clone()),
        };
        let mut names: Vec<&String> = keys.iter().collect();
        names.sort();
        names.dedup();
        let of_row = keys.iter().map(|k| names.binary_search(&k).unwrap_or(0)).collect();
        Grouping { what, of_row }
    }
}

/// One contrast: negatives (healthy, or a first kind) against positives.
pub struct Contrast {
    /// What the positives are.
    pub label: String,
    /// Severity of the positives (`None`: every severity of the kind).
    pub severity: Option<f64>,
    /// Negatives (ok cases).
    pub n_neg: usize,
    /// Positives (ok cases).
    pub n_pos: usize,
    /// The feature of largest |AUC - 0.5| over all cases of the contrast.
    pub feature: String,
    /// Its AUC (positives larger) and 95 % bootstrap interval.
    pub auc: (f64, f64, f64),
    /// Its Cohen's d.
    pub d: f64,
    /// Grouped cross-validated AUC and its 95 % interval (groups resampled), NaN when fewer
    /// than two groups hold both classes.
    pub cv_auc: (f64, f64, f64),
    /// The held-out cases the cross-validation scored.
    pub cv_n: usize,
}

/// Picks the feature of largest |AUC - 0.5| over the rows a filter keeps: (feature, AUC).
type Pick<'a> = dyn Fn(&dyn Fn(usize) -> bool) -> Option<(usize, f64)> + 'a;

/// A tiny deterministic generator for the bootstrap (the report is the same on every run).
struct Draw(u64);

impl Draw {
    fn below(&mut self, n: usize) -> usize {
        (gearsim_core::rng::splitmix64(&mut self.0) % n as u64) as usize
    }
}

/// AUC of `feature` over the rows of `order` (sorted by the feature, finite values only) that
/// `keep` accepts: the Mann-Whitney U of positives over negatives, ties counted half.
fn auc_sorted(values: &[f64], order: &[usize], pos: &[bool], keep: &dyn Fn(usize) -> bool) -> f64 {
    let (mut u, mut neg_below, mut n_pos, mut n_neg) = (0.0, 0.0, 0.0, 0.0);
    let mut i = 0;
    while i < order.len() {
        let v = values[order[i]];
        let (mut bp, mut bn) = (0.0, 0.0);
        while i < order.len() && values[order[i]] == v {
            let r = order[i];
            if keep(r) {
                if pos[r] {
                    bp += 1.0;
                } else {
                    bn += 1.0;
                }
            }
            i += 1;
        }
        u += bp * (neg_below + 0.5 * bn);
        neg_below += bn;
        n_pos += bp;
        n_neg += bn;
    }
    if n_pos == 0.0 || n_neg == 0.0 { f64::NAN } else { u / (n_pos * n_neg) }
}

/// The 2.5 % and 97.5 % quantiles of `samples` (NaN when empty).
fn interval(mut samples: Vec<f64>) -> (f64, f64) {
    samples.retain(|x| x.is_finite());
    samples.sort_by(f64::total_cmp);
    (stats::quantile(&samples, 0.025), stats::quantile(&samples, 0.975))
}

/// The contrast of `pos` rows against `neg` rows (ok cases), or `None` when a side is empty.
pub fn contrast(
    features: &[FeatureColumn],
    neg: &[usize],
    pos: &[usize],
    groups: &Grouping,
    label: String,
    severity: Option<f64>,
) -> Option<Contrast> {
    if neg.is_empty() || pos.is_empty() || features.is_empty() {
        return None;
    }
    let rows: Vec<usize> = neg.iter().chain(pos).copied().collect();
    let n = features[0].values.len();
    let mut is_pos = vec![false; n];
    pos.iter().for_each(|&r| is_pos[r] = true);
    // Each feature's rows sorted once; every fold's AUC is then one pass over them.
    let orders: Vec<Vec<usize>> = features
        .iter()
        .map(|f| {
            let mut o: Vec<usize> =
                rows.iter().copied().filter(|&r| f.values[r].is_finite()).collect();
            o.sort_by(|&a, &b| f.values[a].total_cmp(&f.values[b]));
            o
        })
        .collect();
    let best = |keep: &dyn Fn(usize) -> bool| -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (k, f) in features.iter().enumerate() {
            let a = auc_sorted(&f.values, &orders[k], &is_pos, keep);
            if a.is_finite() && best.is_none_or(|(_, b)| (a - 0.5).abs() > (b - 0.5).abs()) {
                best = Some((k, a));
            }
        }
        best
    };
    let (k, auc) = best(&|_| true)?;
    let f = &features[k].values;
    let side =
        |rs: &[usize]| -> Vec<f64> { rs.iter().map(|&r| f[r]).filter(|x| x.is_finite()).collect() };
    let (fneg, fpos) = (side(neg), side(pos));
    let mut draw = Draw(0x005e_ed0f_fa17);
    let boot: Vec<f64> = (0..BOOTSTRAP)
        .map(|_| {
            let rn: Vec<f64> = (0..fneg.len()).map(|_| fneg[draw.below(fneg.len())]).collect();
            let rp: Vec<f64> = (0..fpos.len()).map(|_| fpos[draw.below(fpos.len())]).collect();
            stats::auc(&rn, &rp)
        })
        .collect();
    let (lo, hi) = interval(boot);
    let (cv_auc, cv_n) = grouped_cv(features, &rows, &is_pos, groups, &best, &mut draw);
    Some(Contrast {
        label,
        severity,
        n_neg: neg.len(),
        n_pos: pos.len(),
        feature: features[k].name.clone(),
        auc: (auc, lo, hi),
        d: stats::cohens_d(&fneg, &fpos),
        cv_auc,
        cv_n,
    })
}

/// Out-of-fold scores: for each fold of groups, the best feature on the other folds, its sign
/// and its mean and standard deviation there; the held-out cases scored by that standardised,
/// signed feature; the AUC of all scores pooled, with a bootstrap over groups.
fn grouped_cv(
    features: &[FeatureColumn],
    rows: &[usize],
    is_pos: &[bool],
    groups: &Grouping,
    best: &Pick<'_>,
    draw: &mut Draw,
) -> ((f64, f64, f64), usize) {
    let nan = ((f64::NAN, f64::NAN, f64::NAN), 0);
    let mut ids: Vec<usize> = rows.iter().map(|&r| groups.of_row[r]).collect();
    ids.sort_unstable();
    ids.dedup();
    if ids.len() < 2 {
        return nan;
    }
    let folds = ids.len().min(MAX_FOLDS);
    let fold_of = |r: usize| ids.binary_search(&groups.of_row[r]).unwrap_or(0) % folds;
    // (score, positive, group) of every held-out case scored.
    let mut scored: Vec<(f64, bool, usize)> = Vec::new();
    for fold in 0..folds {
        let train = |r: usize| fold_of(r) != fold;
        let Some((k, a)) = best(&train) else { continue };
        let f = &features[k].values;
        let tr: Vec<f64> =
            rows.iter().filter(|&&r| train(r)).map(|&r| f[r]).filter(|x| x.is_finite()).collect();
        let (mean, sd) = stats::mean_sd(&tr);
        let sd = if sd > 0.0 && sd.is_finite() { sd } else { 1.0 };
        let sign = if a >= 0.5 { 1.0 } else { -1.0 };
        for &r in rows.iter().filter(|&&r| !train(r)) {
            if f[r].is_finite() {
                scored.push((sign * (f[r] - mean) / sd, is_pos[r], groups.of_row[r]));
            }
        }
    }
    let pooled = |s: &[(f64, bool, usize)]| {
        let neg: Vec<f64> = s.iter().filter(|x| !x.1).map(|x| x.0).collect();
        let pos: Vec<f64> = s.iter().filter(|x| x.1).map(|x| x.0).collect();
        if neg.is_empty() || pos.is_empty() { f64::NAN } else { stats::auc(&neg, &pos) }
    };
    let auc = pooled(&scored);
    if !auc.is_finite() {
        return nan;
    }
    let mut scored_ids: Vec<usize> = scored.iter().map(|s| s.2).collect();
    scored_ids.sort_unstable();
    scored_ids.dedup();
    let boot: Vec<f64> = (0..BOOTSTRAP)
        .map(|_| {
            let mut s = Vec::with_capacity(scored.len());
            for _ in 0..scored_ids.len() {
                let g = scored_ids[draw.below(scored_ids.len())];
                s.extend(scored.iter().filter(|x| x.2 == g));
            }
            pooled(&s)
        })
        .collect();
    let (lo, hi) = interval(boot);
    ((auc, lo, hi), scored.len())
}

/// The fault points and kinds of the ok cases: `(kind, severities)` in name order.
fn kinds(t: &CaseTable, ok: &[bool]) -> Vec<(String, Vec<f64>)> {
    let mut out: Vec<(String, Vec<f64>)> = Vec::new();
    for r in (0..t.len()).filter(|&r| ok[r] && t.healthy[r] == Some(false)) {
        let Some(kind) = &t.fault_kind[r] else { continue };
        let sev = t.fault_severity[r].unwrap_or(f64::NAN);
        match out.iter_mut().find(|(k, _)| k == kind) {
            Some((_, s)) => s.push(sev),
            None => out.push((kind.clone(), vec![sev])),
        }
    }
    for (_, s) in &mut out {
        s.sort_by(f64::total_cmp);
        s.dedup_by(|a, b| a.total_cmp(b).is_eq());
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn interval_text((v, lo, hi): (f64, f64, f64)) -> String {
    if v.is_finite() { format!("{} [{}, {}]", num(v), num(lo), num(hi)) } else { "-".into() }
}

fn contrast_rows(h: &mut String, cs: &[Contrast], first: &str) {
    for c in cs {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td><code>{}</code></td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
            esc(&c.label),
            c.severity.map_or_else(|| first.to_string(), num),
            c.n_neg,
            c.n_pos,
            esc(&c.feature),
            interval_text(c.auc),
            num(c.d),
            interval_text(c.cv_auc),
            c.cv_n
        );
    }
}

/// Writes the section (nothing when no ok case carries a fault label).
pub fn section(t: &CaseTable, ok: &[bool], h: &mut String) {
    if t.healthy.len() != t.len() {
        return;
    }
    let kinds = kinds(t, ok);
    if kinds.is_empty() {
        return;
    }
    let groups = Grouping::of(t);
    let n_groups = {
        let mut g: Vec<usize> = (0..t.len()).filter(|&r| ok[r]).map(|r| groups.of_row[r]).collect();
        g.sort_unstable();
        g.dedup();
        g.len()
    };
    let healthy: Vec<usize> =
        (0..t.len()).filter(|&r| ok[r] && t.healthy[r] == Some(true)).collect();
    let of_kind = |kind: &str, sev: Option<f64>| -> Vec<usize> {
        (0..t.len())
            .filter(|&r| {
                ok[r]
                    && t.healthy[r] == Some(false)
                    && t.fault_kind[r].as_deref() == Some(kind)
                    && sev.is_none_or(|s| {
                        t.fault_severity[r].unwrap_or(f64::NAN).total_cmp(&s).is_eq()
                    })
            })
            .collect()
    };
    let _ = writeln!(
        h,
        "<h2 id=\"fault-kinds\">Fault kinds</h2>\n<p>From the typed labels (<code>healthy</code>, \
         <code>fault_kind</code>, <code>fault_severity</code>) of the ok cases: {} healthy, {} \
         fault kind(s). Each row names the feature of largest |AUC - 0.5| over all its cases \
         (AUC: positives larger; n: cases on each side) with a 95 % bootstrap interval; that \
         choice among {} features is optimistic on few cases. <b>Grouped CV AUC</b> is the honest \
         figure: the feature is chosen, signed and standardised on the other {what}s and scored on \
         the held-out ones ({n_groups} {what}s, at most {MAX_FOLDS} folds), its interval from \
         resampling {what}s; - where fewer than two {what}s hold both sides.</p>",
        healthy.len(),
        kinds.len(),
        t.features.len(),
        what = esc(&groups.what),
    );
    let mut vs_healthy = Vec::new();
    for (kind, sevs) in &kinds {
        for &s in sevs {
            vs_healthy.extend(contrast(
                &t.features,
                &healthy,
                &of_kind(kind, Some(s)),
                &groups,
                kind.clone(),
                Some(s),
            ));
        }
        if sevs.len() > 1 {
            let all = of_kind(kind, None);
            vs_healthy.extend(contrast(&t.features, &healthy, &all, &groups, kind.clone(), None));
        }
    }
    h.push_str(
        "<h3>Each fault against healthy</h3>\n<div class=\"wide\"><table id=\"kinds-vs-healthy\">\
         <tr><th>fault kind</th><th>severity</th><th>n healthy</th><th>n fault</th><th>best feature</th>\
         <th>AUC [95 % CI]</th><th>d</th><th>grouped CV AUC [95 % CI]</th><th>CV n</th></tr>\n",
    );
    contrast_rows(h, &vs_healthy, "all");
    h.push_str("</table></div>\n");
    if healthy.is_empty() {
        h.push_str("<p>No healthy ok case: nothing to compare the faults with.</p>\n");
    }
    if kinds.len() < 2 {
        return;
    }
    let mut pairs = Vec::new();
    for (i, (a, _)) in kinds.iter().enumerate() {
        for (b, _) in &kinds[i + 1..] {
            let label = format!("{a} vs {b}");
            pairs.extend(contrast(
                &t.features,
                &of_kind(a, None),
                &of_kind(b, None),
                &groups,
                label,
                None,
            ));
        }
    }
    h.push_str(
        "<h3>Kinds against each other</h3>\n<p>Every severity of the first kind (negatives) \
         against every severity of the second (positives).</p>\n<div class=\"wide\">\
         <table id=\"kinds-vs-kinds\"><tr><th>kinds</th><th>severity</th><th>n first</th>\
         <th>n second</th><th>best feature</th><th>AUC [95 % CI]</th><th>d</th>\
         <th>grouped CV AUC [95 % CI]</th><th>CV n</th></tr>\n",
    );
    contrast_rows(h, &pairs, "all");
    h.push_str("</table></div>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-pass AUC over a sorted order equals the definition (pairs counted, ties half),
    /// with and without rows left out.
    #[test]
    fn sorted_auc_is_the_mann_whitney_statistic() {
        let values: [f64; 8] = [0.3, 1.0, 1.0, 2.0, 0.1, 1.0, 5.0, -1.0];
        let pos = [false, true, false, true, false, true, true, false];
        let mut order: Vec<usize> = (0..values.len()).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        for skip in [None, Some(1), Some(6)] {
            let keep = |r: usize| Some(r) != skip;
            let (mut u, mut np, mut nn) = (0.0, 0.0, 0.0);
            for p in (0..8).filter(|&p| keep(p) && pos[p]) {
                np += 1.0;
                for q in (0..8).filter(|&q| keep(q) && !pos[q]) {
                    u += if values[p] > values[q] {
                        1.0
                    } else if values[p] == values[q] {
                        0.5
                    } else {
                        0.0
                    };
                }
            }
            for _ in (0..8).filter(|&q| keep(q) && !pos[q]) {
                nn += 1.0;
            }
            let want = u / (np * nn);
            let got = auc_sorted(&values, &order, &pos, &keep);
            assert!((got - want).abs() < 1e-15, "skip {skip:?}: {got} vs {want}");
        }
    }

    fn column(name: &str, values: Vec<f64>) -> FeatureColumn {
        FeatureColumn { name: name.into(), unit: String::new(), values }
    }

    /// A feature that separates the classes within every group but whose level moves from
    /// group to group more than the fault does: the in-sample best feature is a noise column
    /// that happens to track the classes on these few rows, while the grouped CV, which chooses
    /// on other groups, finds the real one. With 8 groups of 4 rows the real feature scores
    /// well out of fold; a pure-noise study scores near 0.5.
    #[test]
    fn grouped_cv_scores_a_real_feature_high_and_noise_near_chance() {
        let mut draw = Draw(7);
        let groups = 8;
        let n = groups * 4;
        let of_row: Vec<usize> = (0..n).map(|r| r / 4).collect();
        let pos: Vec<bool> = (0..n).map(|r| r % 2 == 1).collect();
        let noise = |draw: &mut Draw| (draw.below(1000) as f64) / 1000.0;
        let real: Vec<f64> = (0..n)
            .map(|r| if pos[r] { 1.0 } else { 0.0 } + 0.3 * noise(&mut draw) + 0.1 * of_row[r] as f64)
            .collect();
        let mut features = vec![column("real", real)];
        for k in 0..30 {
            features.push(column(&format!("noise{k}"), (0..n).map(|_| noise(&mut draw)).collect()));
        }
        let g = Grouping { what: "unit".into(), of_row };
        let neg: Vec<usize> = (0..n).filter(|&r| !pos[r]).collect();
        let pos_rows: Vec<usize> = (0..n).filter(|&r| pos[r]).collect();
        let c = contrast(&features, &neg, &pos_rows, &g, "x".into(), None).unwrap();
        assert_eq!((c.n_neg, c.n_pos, c.cv_n), (16, 16, 32));
        assert!(c.cv_auc.0 > 0.9, "real feature out of fold: {:?}", c.cv_auc);
        assert!(c.cv_auc.1 <= c.cv_auc.0 && c.cv_auc.0 <= c.cv_auc.2, "{:?}", c.cv_auc);
        let only_noise = &features[1..];
        let c = contrast(only_noise, &neg, &pos_rows, &g, "x".into(), None).unwrap();
        assert!(
            (c.auc.0 - 0.5).abs() > (c.cv_auc.0 - 0.5).abs(),
            "the in-sample pick ({}) is more extreme than its out-of-fold score ({})",
            c.auc.0,
            c.cv_auc.0
        );
        assert!(c.cv_auc.1 < 0.5 + 0.05, "noise: interval {:?} reaches chance", c.cv_auc);
    }
}
