//! The report's sensitivity section, for a dataset of a `sobol` or `morris` design: the
//! indices of every feature column as `gearsim sensitivity` computes them
//! ([`crate::sensitivity_cmd::analyze`]), shown as a heat map (features x factors) of ST or of
//! mu* (relative to the output's largest), S1 against ST (the distance above the diagonal is
//! the factor's share in interactions), a table of the indices with their intervals and
//! convergence flags, and the sample size with the blocks dropped for missing cases. For a
//! `sobol` design it replaces the response per axis, whose 2N values per axis are no grid.

use std::fmt::Write as _;

use sensitivity::{Estimate, Options};
use sweep::design::Design;
use sweep::table::CaseTable;

use super::{Figure, esc, num};
use crate::sensitivity_cmd::{Analysis, Indices, Output, analyze, usage};

/// Rows of the heat map and the table at most.
const MAX_ROWS: usize = 40;

/// Bootstrap resamples in the report (the command's default is 1000): the intervals of a
/// night's study of hundreds of columns in seconds.
const RESAMPLES: usize = 300;

/// Factor colours of the S1-ST figure.
const COLOURS: [&str; 8] =
    ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"];

/// Whether the dataset's design is a Sobol' sample, whose axes are no grid to show the response
/// per axis over.
pub fn replaces_response(t: &CaseTable) -> bool {
    matches!(t.sweep.spec.designs.as_slice(), [Design::Sobol { .. }])
}

/// Appends the section (nothing for other designs).
pub fn section(t: &CaseTable, h: &mut String, figs: &mut Vec<Figure>) {
    if crate::sensitivity_cmd::refusal(t).is_some() {
        return;
    }
    h.push_str("<h2 id=\"sensitivity\">Sensitivity indices</h2>\n");
    let a = match analyze(t, &[], Options { resamples: RESAMPLES, ..Options::default() }) {
        Ok(a) => a,
        Err(e) => {
            let _ = writeln!(h, "<p class=\"warn\">No indices: {}</p>", esc(&format!("{e:#}")));
            return;
        }
    };
    let sobol = matches!(a.design, Design::Sobol { .. });
    let _ = writeln!(
        h,
        "<p>{} (<code>gearsim sensitivity</code> prints every column). Intervals: {} % percentile bootstrap over the {}, {RESAMPLES} resamples; \
         <b>*</b> marks an index whose interval is wider than {} of max(|index|, {}{}): not converged, a larger sample is needed. \
         A {} with a case missing or not ok is dropped for that output, never filled.</p>",
        esc(&a.summary()),
        100.0 * a.options.confidence,
        if sobol { "base points" } else { "trajectories" },
        a.options.max_width_share,
        a.options.floor,
        if sobol { "" } else { " x the output's largest mu*" },
        if sobol { "base point's block" } else { "trajectory" }
    );
    let mut shown: Vec<&Output> = a.outputs.iter().filter(|o| has_indices(o)).collect();
    if shown.is_empty() {
        h.push_str("<p>No output has indices: every column is constant or lacks cases.</p>\n");
        return;
    }
    // Rows grouped by their strongest factor, strongest first: a block per factor.
    shown.sort_by(|x, y| {
        let (gx, vx) = strongest(x);
        let (gy, vy) = strongest(y);
        gx.cmp(&gy).then(vy.total_cmp(&vx)).then(x.name.cmp(&y.name))
    });
    let (lo, hi) = usage_range(&a);
    let _ = writeln!(
        h,
        "<p>Sample used per output: {lo} to {hi}. {} of {} columns have indices{}.</p>",
        shown.len(),
        a.outputs.len(),
        if shown.len() > MAX_ROWS {
            format!("; the {MAX_ROWS} shown are the first by strongest factor")
        } else {
            String::new()
        }
    );
    shown.truncate(MAX_ROWS);
    let fig = Figure { name: "sensitivity-heatmap".into(), svg: heatmap(&a, &shown) };
    let _ = writeln!(h, "<div class=\"figs\">{}", fig.svg);
    figs.push(fig);
    if sobol {
        let fig = Figure { name: "sensitivity-s1-st".into(), svg: s1_st(&a, &shown) };
        h.push_str(&fig.svg);
        figs.push(fig);
    }
    h.push_str("</div>\n");
    table(&a, &shown, h);
}

fn has_indices(o: &Output) -> bool {
    match &o.indices {
        Indices::Sobol(r) => r.st.iter().any(|e| e.value.is_finite()),
        Indices::Morris(r) => r.mu_star.iter().any(|e| e.value.is_finite()),
    }
}

/// The heat map's values of an output: ST, or mu* over the output's largest.
fn shares(o: &Output) -> Vec<Estimate> {
    match &o.indices {
        Indices::Sobol(r) => r.st.clone(),
        Indices::Morris(r) => {
            let top = r.mu_star.iter().map(|e| e.value).fold(0.0, f64::max);
            let s = |x: f64| if top > 0.0 { x / top } else { f64::NAN };
            r.mu_star
                .iter()
                .map(|e| Estimate { value: s(e.value), lo: s(e.lo), hi: s(e.hi), ..*e })
                .collect()
        }
    }
}

fn strongest(o: &Output) -> (usize, f64) {
    shares(o)
        .iter()
        .enumerate()
        .filter(|(_, e)| e.value.is_finite())
        .map(|(g, e)| (g, e.value))
        .max_by(|x, y| x.1.total_cmp(&y.1))
        .unwrap_or((usize::MAX, f64::NAN))
}

fn usage_range(a: &Analysis) -> (String, String) {
    let used = |o: &Output| match &o.indices {
        Indices::Sobol(r) => r.points_used,
        Indices::Morris(r) => r.trajectories_used,
    };
    let lo = a.outputs.iter().min_by_key(|o| used(o)).map_or(String::new(), |o| usage(&o.indices));
    let hi = a.outputs.iter().max_by_key(|o| used(o)).map_or(String::new(), |o| usage(&o.indices));
    (lo, hi)
}

fn short(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        format!("{}...", s.chars().take(n.saturating_sub(3)).collect::<String>())
    }
}

/// Features (rows) x factors (columns), each cell shaded by its value in [0, 1] and labelled
/// with it (an asterisk when not converged).
fn heatmap(a: &Analysis, rows: &[&Output]) -> String {
    let sobol = matches!(a.design, Design::Sobol { .. });
    let title = if sobol {
        "Total index ST per feature and factor"
    } else {
        "mu* per feature and factor, relative to the feature's largest"
    };
    let k = a.factors.len();
    let (left, top, cw, ch) = (330.0, 110.0, 78.0, 18.0);
    let (w, hgt) = (left + cw * k as f64 + 20.0, top + ch * rows.len() as f64 + 20.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"figure\" width=\"{w}\" height=\"{hgt}\" viewBox=\"0 0 {w} {hgt}\" font-family=\"sans-serif\" font-size=\"11\">\n<title>{title}</title><rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"6\" y=\"16\" font-size=\"13\">{title}</text>\n"
    );
    for (g, f) in a.factors.iter().enumerate() {
        let x = left + cw * (g as f64 + 0.5);
        let _ = writeln!(
            s,
            "<text transform=\"translate({x:.1},{}) rotate(-35)\">{}</text>",
            top - 6.0,
            esc(&short(&f.name, 22))
        );
    }
    for (i, o) in rows.iter().enumerate() {
        let y = top + ch * i as f64;
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>",
            left - 6.0,
            y + 13.0,
            esc(&short(&o.name, 50))
        );
        for (g, e) in shares(o).iter().enumerate() {
            let x = left + cw * g as f64;
            let v = e.value.clamp(0.0, 1.0);
            // White to blue; the label turns white on dark cells.
            let shade = |full: f64| (255.0 - v * (255.0 - full)).round() as u8;
            let fill = if e.value.is_finite() {
                format!("rgb({},{},{})", shade(31.0), shade(90.0), shade(170.0))
            } else {
                "#eee".into()
            };
            let ink = if v > 0.55 { "white" } else { "#222" };
            let label = if e.value.is_finite() {
                format!("{}{}", num(e.value), if e.converged { "" } else { "*" })
            } else {
                "-".into()
            };
            let _ = writeln!(
                s,
                "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{}\" height=\"{}\" fill=\"{fill}\" stroke=\"white\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"{ink}\">{}</text>",
                cw - 1.0,
                ch - 1.0,
                x + cw / 2.0,
                y + 13.0,
                esc(&label)
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// S1 (x) against ST (y) of every shown feature and factor, with the diagonal: a point above it
/// is a factor acting through interactions, by the distance.
fn s1_st(a: &Analysis, rows: &[&Output]) -> String {
    let (w, hgt, l, t, size) = (430.0, 430.0, 50.0, 30.0, 340.0);
    let title = "S1 against ST (above the diagonal: interactions)";
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"figure\" width=\"{w}\" height=\"{hgt}\" viewBox=\"0 0 {w} {hgt}\" font-family=\"sans-serif\" font-size=\"11\">\n<title>{title}</title><rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"6\" y=\"16\" font-size=\"13\">{title}</text>\n"
    );
    let px = |v: f64| l + v.clamp(-0.05, 1.05) / 1.1 * size + 0.05 / 1.1 * size;
    let py = |v: f64| t + size - (v.clamp(-0.05, 1.05) / 1.1 * size + 0.05 / 1.1 * size);
    let _ = writeln!(
        s,
        "<rect x=\"{l}\" y=\"{t}\" width=\"{size}\" height=\"{size}\" fill=\"none\" stroke=\"#444\"/><line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#999\" stroke-dasharray=\"4 3\"/>",
        px(0.0),
        py(0.0),
        px(1.0),
        py(1.0)
    );
    for v in [0.0, 0.5, 1.0] {
        let _ = writeln!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{v}</text><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{v}</text>",
            px(v),
            t + size + 14.0,
            l - 4.0,
            py(v) + 4.0
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">S1</text><text x=\"12\" y=\"{:.1}\">ST</text>",
        l + size / 2.0,
        t + size + 28.0,
        t + size / 2.0
    );
    for o in rows {
        let Indices::Sobol(r) = &o.indices else { continue };
        for g in 0..a.factors.len() {
            let (x, y) = (r.s1[g].value, r.st[g].value);
            if x.is_finite() && y.is_finite() {
                let _ = writeln!(
                    s,
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{}\" fill-opacity=\"0.7\"><title>{}: {}: S1 {}, ST {}</title></circle>",
                    px(x),
                    py(y),
                    COLOURS[g % COLOURS.len()],
                    esc(&o.name),
                    esc(&a.factors[g].name),
                    num(x),
                    num(y)
                );
            }
        }
    }
    for (g, f) in a.factors.iter().enumerate() {
        let y = t + 12.0 + 14.0 * g as f64;
        let _ = writeln!(
            s,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{}\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
            l + 12.0,
            y - 4.0,
            COLOURS[g % COLOURS.len()],
            l + 20.0,
            y,
            esc(&short(&f.name, 24))
        );
    }
    s.push_str("</svg>\n");
    s
}

fn est(e: &Estimate) -> String {
    if e.value.is_nan() {
        return "-".into();
    }
    format!(
        "{} [{}, {}]{}",
        num(e.value),
        num(e.lo),
        num(e.hi),
        if e.converged { "" } else { " <b>*</b>" }
    )
}

fn table(a: &Analysis, rows: &[&Output], h: &mut String) {
    let sobol = matches!(a.design, Design::Sobol { .. });
    h.push_str("<table id=\"sensitivity-table\"><tr><th>feature</th><th>sample used</th>");
    for g in 0..a.factors.len() {
        let label = esc(&a.factor_label(g));
        if sobol {
            let _ = write!(h, "<th>S1 {label}</th><th>ST {label}</th>");
        } else {
            let _ = write!(h, "<th>mu* {label}</th><th>sigma {label}</th>");
        }
    }
    h.push_str("</tr>\n");
    for o in rows {
        let _ = write!(
            h,
            "<tr><td><code>{}</code></td><td>{}</td>",
            esc(&o.name),
            esc(&usage(&o.indices))
        );
        for g in 0..a.factors.len() {
            match &o.indices {
                Indices::Sobol(r) => {
                    let _ = write!(
                        h,
                        "<td class=\"num\">{}</td><td class=\"num\">{}</td>",
                        est(&r.s1[g]),
                        est(&r.st[g])
                    );
                }
                Indices::Morris(r) => {
                    let _ = write!(
                        h,
                        "<td class=\"num\">{}</td><td class=\"num\">{}</td>",
                        est(&r.mu_star[g]),
                        num(r.sigma[g])
                    );
                }
            }
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    let s2: Vec<String> = rows
        .iter()
        .filter_map(|o| match &o.indices {
            Indices::Sobol(r) if !r.s2.is_empty() => Some((o, r)),
            _ => None,
        })
        .flat_map(|(o, r)| {
            r.s2.iter()
                .filter(|(_, e)| e.value.abs() >= 0.05)
                .map(|((g, h), e)| {
                    format!(
                        "<code>{}</code>: {} x {} {}",
                        esc(&o.name),
                        esc(&a.factors[*g].name),
                        esc(&a.factors[*h].name),
                        est(e)
                    )
                })
                .collect::<Vec<_>>()
        })
        .collect();
    if !s2.is_empty() {
        let _ = writeln!(h, "<p>Second-order indices of at least 0.05: {}.</p>", s2.join("; "));
    }
}
