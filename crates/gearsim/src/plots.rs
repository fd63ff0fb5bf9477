//! Figures as PNG and SVG (plotters, no external program): a small figure model of panels
//! and line series, and the paper's Fig. 3-6 built from a case's signals.

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use gearsim_core::features::spectrum::{Spectrum, SpectrumAnalyzer, WindowKind};
use gearsim_core::signals::SignalBuffer;

/// DejaVu Sans, embedded so rendering needs no system fonts (licence in assets/).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Most points drawn per series; longer series are reduced to their min/max envelope.
const MAX_POINTS: usize = 3000;

/// One line.
pub struct Series {
    /// Legend label (empty: no legend).
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
}

/// One panel: axes with labels and units.
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// X axis label with unit.
    pub x_label: String,
    /// Y axis label with unit.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
}

/// A figure: panels on a grid.
pub struct Figure {
    /// Panels, row by row.
    pub panels: Vec<Panel>,
    /// Panels per row.
    pub cols: usize,
}

const COLORS: [RGBColor; 4] =
    [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font: registration cannot fail at run time.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Reduces a series to at most `MAX_POINTS` points, keeping each bucket's min and max so peaks
/// survive.
pub fn envelope(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    if n <= MAX_POINTS {
        return x.iter().zip(y).map(|(&a, &b)| (a, b)).collect();
    }
    let buckets = MAX_POINTS / 2;
    let mut out = Vec::with_capacity(2 * buckets);
    for b in 0..buckets {
        let (lo, hi) = (b * n / buckets, ((b + 1) * n / buckets).max(b * n / buckets + 1));
        let (mut imin, mut imax) = (lo, lo);
        for i in lo..hi {
            if y[i] < y[imin] {
                imin = i;
            }
            if y[i] > y[imax] {
                imax = i;
            }
        }
        let (a, c) = if imin < imax { (imin, imax) } else { (imax, imin) };
        out.push((x[a], y[a]));
        out.push((x[c], y[c]));
    }
    out
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(1e-300) {
        let pad = if hi == 0.0 { 1.0 } else { 0.05 * hi.abs() };
        return (lo - pad, hi + pad);
    }
    let pad = 0.04 * (hi - lo);
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e:?}");
    root.fill(&WHITE).map_err(err)?;
    let rows = fig.panels.len().div_ceil(fig.cols);
    let areas = root.split_evenly((rows, fig.cols));
    for (panel, area) in fig.panels.iter().zip(areas) {
        let (x0, x1) = range(panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
        let (y0, y1) = range(panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(78)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(&panel.x_label)
            .y_desc(&panel.y_label)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 14))
            .y_label_formatter(&|v| format_tick(*v))
            .x_label_formatter(&|v| format_tick(*v))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        let mut legend = false;
        for (i, s) in panel.series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let drawn = chart
                .draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(1)))
                .map_err(err)?;
            if !s.label.is_empty() {
                legend = true;
                drawn.label(&s.label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
            }
        }
        if legend {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-2..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        format!("{v:.3}").trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Writes `stem.png` and `stem.svg`, each under a hidden temporary name then renamed, so an
/// interrupted run never leaves a figure that looks complete. (The bitmap encoder picks the
/// format from the extension, hence `.NAME.tmp.png`.)
pub fn write(fig: &Figure, stem: &Path, width: u32, height: u32) -> Result<Vec<PathBuf>> {
    register_font();
    let name = stem.file_name().and_then(|n| n.to_str()).context("figure name")?;
    let mut written = Vec::new();
    for ext in ["png", "svg"] {
        let path = stem.with_extension(ext);
        let tmp = stem.with_file_name(format!(".{name}.tmp.{ext}"));
        // Whatever is at the temporary name goes first: the encoder never writes through a link.
        drop(sweep::safe_io::create_tmp(&tmp)?);
        if ext == "png" {
            draw(BitMapBackend::new(&tmp, (width, height)).into_drawing_area(), fig)?;
        } else {
            draw(SVGBackend::new(&tmp, (width, height)).into_drawing_area(), fig)?;
        }
        sweep::safe_io::sync_and_publish(&tmp, &path)?;
        written.push(path);
    }
    Ok(written)
}

/// One-sided amplitude spectrum of a steady-state slice, Hann window.
pub fn spectrum(x: &[f64], fs_hz: f64) -> Result<Spectrum> {
    let mut analyzer = SpectrumAnalyzer::new();
    let mut out = Spectrum::default();
    analyzer
        .amplitude_spectrum(x, fs_hz, WindowKind::Hann, None, 0.0, &mut out)
        .context("spectrum")?;
    Ok(out)
}

fn spectrum_series(label: &str, x: &[f64], fs_hz: f64, f_max_hz: f64) -> Result<Series> {
    let s = spectrum(x, fs_hz)?;
    let kmax = ((f_max_hz / s.df_hz) as usize).min(s.amplitude.len());
    let f: Vec<f64> = (0..kmax).map(|k| s.freq(k)).collect();
    Ok(Series { label: label.into(), points: envelope(&f, &s.amplitude[..kmax]) })
}

/// Time derivative by central differences [unit/s].
pub fn derivative(t: &[f64], x: &[f64]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            if b > a { (x[b] - x[a]) / (t[b] - t[a]) } else { 0.0 }
        })
        .collect()
}

fn col<'a>(buf: &'a SignalBuffer, name: &str) -> Result<&'a [f64]> {
    buf.get(name).with_context(|| format!("signal `{name}` not in the case"))
}

/// A figure of one panel per case, two per row.
fn per_case(
    cases: &[(String, &SignalBuffer)],
    panel: impl Fn(&str, &SignalBuffer) -> Result<Panel>,
) -> Result<Figure> {
    let panels = cases.iter().map(|(label, b)| panel(label, b)).collect::<Result<Vec<_>>>()?;
    Ok(Figure { cols: if panels.len() > 1 { 2 } else { 1 }, panels })
}

fn per_case_height(cases: &[(String, &SignalBuffer)]) -> u32 {
    450 * cases.len().div_ceil(2).max(1) as u32
}

/// The four case figures of the paper (Fig. 3-6) for one or more cases side by side.
/// `cases` pairs a legend label with the case's signals; spectra use `[steady_start_s, end]`.
pub fn paper_figures(
    cases: &[(String, &SignalBuffer)],
    steady_start_s: f64,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = Vec::new();
    let t_of = |b: &SignalBuffer| b.t_s.clone();
    let fs = |b: &SignalBuffer| 1.0 / (b.t_s[1] - b.t_s[0]);
    // Fig. 3: motor torque, its derivative, gear 1 and gear 2 speed.
    let mut fig3 = Vec::new();
    for (name, title, unit) in [
        ("motor_torque", "Motor torque", "M [N m]"),
        ("motor_torque_rate", "Motor torque derivative", "dM/dt [N m/s]"),
        ("gear1_omega", "Gear 1 angular velocity", "omega [rad/s]"),
        ("gear2_omega", "Gear 2 angular velocity", "omega [rad/s]"),
    ] {
        let mut series = Vec::new();
        for (label, b) in cases {
            let t = t_of(b);
            let y = if name == "motor_torque_rate" {
                derivative(&t, col(b, "motor_torque")?)
            } else {
                col(b, name)?.to_vec()
            };
            series.push(Series { label: label.clone(), points: envelope(&t, &y) });
        }
        fig3.push(Panel {
            title: title.into(),
            x_label: "t [s]".into(),
            y_label: unit.into(),
            series,
        });
    }
    written.extend(write(
        &Figure { panels: fig3, cols: 2 },
        &dir.join("fig3-motor-and-speeds"),
        1400,
        900,
    )?);

    // Fig. 4: defective-tooth acceleration in time, one panel per case.
    let fig4 = per_case(cases, |label, b| {
        Ok(Panel {
            title: format!("Defective tooth acceleration, {label}"),
            x_label: "t [s]".into(),
            y_label: "q'' [m/s^2]".into(),
            series: vec![Series {
                label: String::new(),
                points: envelope(&t_of(b), col(b, "defect_tooth_accel")?),
            }],
        })
    })?;
    written.extend(write(
        &fig4,
        &dir.join("fig4-tooth-acceleration"),
        1400,
        per_case_height(cases),
    )?);

    // Fig. 5: spectra of the four gears' angular acceleration.
    let mut fig5 = Vec::new();
    for g in 1..=4 {
        let name = format!("gear{g}_alpha");
        let mut series = Vec::new();
        for (label, b) in cases {
            let from = b.index_at(steady_start_s);
            series.push(spectrum_series(label, &col(b, &name)?[from..], fs(b), 0.5 * fs(b))?);
        }
        fig5.push(Panel {
            title: format!("Gear {g} angular acceleration spectrum"),
            x_label: "f [Hz]".into(),
            y_label: "amplitude [rad/s^2]".into(),
            series,
        });
    }
    written.extend(write(
        &Figure { panels: fig5, cols: 2 },
        &dir.join("fig5-gear-spectra"),
        1400,
        900,
    )?);

    // Fig. 6: defective-tooth acceleration spectrum, one panel per case.
    let fig6 = per_case(cases, |label, b| {
        let from = b.index_at(steady_start_s);
        Ok(Panel {
            title: format!("Defective tooth acceleration spectrum, {label}"),
            x_label: "f [Hz]".into(),
            y_label: "amplitude [m/s^2]".into(),
            series: vec![spectrum_series(
                "",
                &col(b, "defect_tooth_accel")?[from..],
                fs(b),
                0.5 * fs(b),
            )?],
        })
    })?;
    written.extend(write(&fig6, &dir.join("fig6-tooth-spectrum"), 1400, per_case_height(cases))?);
    Ok(written)
}
