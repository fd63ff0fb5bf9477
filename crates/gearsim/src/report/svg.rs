//! The report's figures as SVG text, drawn by hand: no fonts are embedded (the viewer's
//! sans-serif is used), nothing is fetched.

use std::fmt::Write as _;

use super::num;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn short(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        format!("{}...", s.chars().take(n.saturating_sub(3)).collect::<String>())
    }
}

/// Horizontal bars of values in [0, 1].
pub fn bars(title: &str, items: &[(String, f64)]) -> String {
    let (w, row, left, top) = (760.0, 20.0, 300.0, 30.0);
    let h = top + row * items.len() as f64 + 30.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"figure\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"11\">\n<title>{}</title><rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"6\" y=\"16\" font-size=\"13\">{}</text>\n",
        esc(title),
        esc(title)
    );
    let span = w - left - 60.0;
    for (i, (name, v)) in items.iter().enumerate() {
        let y = top + row * i as f64;
        let len = v.clamp(0.0, 1.0) * span;
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text><rect x=\"{left}\" y=\"{}\" width=\"{len:.1}\" height=\"{}\" fill=\"#4a7fb5\"/><text x=\"{}\" y=\"{}\">{}</text>",
            left - 6.0,
            y + 13.0,
            esc(&short(name, 46)),
            y + 3.0,
            row - 6.0,
            left + len + 4.0,
            y + 13.0,
            num(*v)
        );
    }
    let y = top + row * items.len() as f64 + 4.0;
    let _ = writeln!(
        s,
        "<line x1=\"{left}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"#444\"/><text x=\"{left}\" y=\"{}\">0</text><text x=\"{}\" y=\"{}\" text-anchor=\"end\">1</text></svg>",
        left + span,
        y + 14.0,
        left + span,
        y + 14.0
    );
    s
}

/// A feature's median (line) and interquartile band over the values of an axis, placed at their
/// numeric positions `xs` when the axis is numeric (else evenly).
pub fn response(
    feature: &str,
    unit: &str,
    axis: &str,
    labels: &[String],
    xs: Option<&[f64]>,
    med: &[f64],
    lo: &[f64],
    hi: &[f64],
    eta2: f64,
) -> String {
    let (w, h) = (290.0, 200.0);
    let (l, r, t, b) = (58.0, 10.0, 34.0, 40.0);
    let finite: Vec<f64> =
        med.iter().chain(lo).chain(hi).copied().filter(|x| x.is_finite()).collect();
    let (mut y0, mut y1) =
        finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if !y0.is_finite() {
        (y0, y1) = (0.0, 1.0);
    }
    if y1 - y0 <= f64::EPSILON * y0.abs().max(1e-300) {
        let pad = if y0 == 0.0 { 1.0 } else { y0.abs() * 0.05 };
        (y0, y1) = (y0 - pad, y1 + pad);
    }
    let n = labels.len().max(2) as f64;
    let frac = |i: usize| -> f64 {
        match xs {
            Some(x) if x.len() == labels.len() && x[x.len() - 1] > x[0] => {
                (x[i] - x[0]) / (x[x.len() - 1] - x[0])
            }
            Some(_) => i as f64 / (n - 1.0),
            // Categories sit in the middle of equal slots, so the end labels stay inside.
            None => (i as f64 + 0.5) / labels.len().max(1) as f64,
        }
    };
    let px = |i: usize| l + (w - l - r) * frac(i);
    let py = |v: f64| t + (h - t - b) * (1.0 - (v - y0) / (y1 - y0));
    let title = format!("{feature} vs {axis}");
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"figure\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"10\">\n<title>{}</title><rect width=\"100%\" height=\"100%\" fill=\"white\" stroke=\"#ddd\"/>\n<text x=\"4\" y=\"13\" font-size=\"11\">{}</text><text x=\"4\" y=\"26\" fill=\"#666\">[{}] eta&#178; = {}</text>\n",
        esc(&title),
        esc(&short(feature, 44)),
        esc(if unit.is_empty() { "-" } else { unit }),
        num(eta2)
    );
    // Band: the upper edge left to right, then the lower edge back. Categories (no numeric
    // values: units, kinds) are not a continuum: each gets its own bar and no line joins them.
    let categorical = xs.is_none();
    let pts: Vec<usize> =
        (0..labels.len()).filter(|&i| lo[i].is_finite() && hi[i].is_finite()).collect();
    if categorical {
        for &i in &pts {
            let _ = write!(
                s,
                "<line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#4a7fb5\" stroke-width=\"5\" stroke-opacity=\"0.4\"/>",
                py(hi[i]),
                py(lo[i]),
                x = px(i)
            );
        }
    } else if pts.len() >= 2 {
        let mut poly = String::new();
        for &i in &pts {
            let _ = write!(poly, "{:.1},{:.1} ", px(i), py(hi[i]));
        }
        for &i in pts.iter().rev() {
            let _ = write!(poly, "{:.1},{:.1} ", px(i), py(lo[i]));
        }
        let _ = writeln!(
            s,
            "<polygon points=\"{}\" fill=\"#4a7fb5\" fill-opacity=\"0.25\" stroke=\"none\"/>",
            poly.trim()
        );
    }
    let line: Vec<String> = (0..labels.len())
        .filter(|&i| med[i].is_finite())
        .map(|i| format!("{:.1},{:.1}", px(i), py(med[i])))
        .collect();
    if !categorical {
        let _ = writeln!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"#1f4e79\" stroke-width=\"1.8\"/>",
            line.join(" ")
        );
    }
    for i in (0..labels.len()).filter(|&i| med[i].is_finite()) {
        let _ = write!(
            s,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.5\" fill=\"#1f4e79\"/>",
            px(i),
            py(med[i])
        );
    }
    // Axes and ticks.
    let _ = writeln!(
        s,
        "\n<line x1=\"{l}\" y1=\"{t}\" x2=\"{l}\" y2=\"{}\" stroke=\"#444\"/><line x1=\"{l}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#444\"/>",
        h - b,
        h - b,
        w - r,
        h - b
    );
    for v in [y0, (y0 + y1) / 2.0, y1] {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            l - 3.0,
            py(v) + 3.0,
            num(v)
        );
    }
    let step = labels.len().div_ceil(6).max(1);
    for (i, lab) in labels.iter().enumerate().step_by(step) {
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            px(i),
            h - b + 13.0,
            esc(&short(lab, 9))
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\" fill=\"#666\">{}</text></svg>",
        (l + w - r) / 2.0,
        h - 8.0,
        esc(&short(axis, 40))
    );
    s
}
