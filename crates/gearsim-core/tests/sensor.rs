//! What a sensor sees on the `rig` preset (issue 10): the housing accelerometers, with the
//! TSA on the angle rebuilt from the once-per-rev tachometer, follow a tooth defect. Run
//! through the same pipeline as `gearsim simulate` and every sweep worker (`case::run_case`
//! with the default feature settings: measurable signals only).

use gearsim_core::case::{CaseOutput, run_case};
use gearsim_core::features::{
    CaseSignals, FeatureExtractor, FeatureSettings, SignalRef, TachoRef, angle_from_pulses,
};
use gearsim_core::presets;

/// The rig at 50 N m, 3 s, a defect of size `d` on tooth 1 of `gear`, with ideal gears: the
/// numbers of docs/model.md ("Housing and sensors") are the ideal rig's (the manufacturing
/// scatter has its own tests, `tests/scatter.rs`).
fn rig(gear: &str, d: f64) -> gearsim_core::ModelConfig {
    let mut c = presets::rig();
    c.scatter = None;
    c.load.torque_n_m = 50.0;
    c.defects[0].gear = gear.into();
    c.defects[0].size = Some(d);
    c.sim.t_end_s = 3.0;
    c
}

fn value(out: &CaseOutput, ex: &FeatureExtractor, name: &str) -> f64 {
    out.named_features(ex)
        .into_iter()
        .find(|f| f.name == name)
        .unwrap_or_else(|| panic!("no feature {name}"))
        .value
}

/// The TSA indicators of the housing signals with gear 2's angle as the reference: the
/// tachometer on gear 1 times the nominal ratio 30/20, as an analyst without a tachometer on
/// the intermediate shaft does.
fn housing_on_gear2(out: &CaseOutput) -> Vec<(String, f64)> {
    let from = out.signals.index_at(out.model.config.sim.steady_start_s);
    let names = ["housing_accel_top", "housing_accel_side"];
    let refs: Vec<SignalRef> = names
        .iter()
        .map(|n| SignalRef {
            name: n,
            unit: "m/s^2",
            samples: &out.signals.get(n).unwrap()[from..],
        })
        .collect();
    let mut angle = Vec::new();
    assert!(angle_from_pulses(&out.signals.get("tacho_gear1").unwrap()[from..], 1, &mut angle));
    angle.iter_mut().for_each(|a| *a *= 30.0 / 20.0);
    let tachos = [TachoRef { name: "gear2", angle_rad: &angle, teeth: 20, indexed: false }];
    let meshes = gearsim_core::case::mesh_refs_of(out);
    let case = CaseSignals {
        sample_rate_hz: 1.0 / out.model.sample_interval_s(),
        signals: &refs,
        meshes: &meshes,
        tachos: &tachos,
    };
    let settings =
        FeatureSettings { signals: vec!["housing_accel_*".into()], ..Default::default() };
    let mut ex = FeatureExtractor::new(settings).unwrap();
    ex.extract(&case).unwrap().into_iter().map(|f| (f.name, f.value)).collect()
}

#[test]
fn housing_er_and_fm0_rise_with_the_defect_on_the_tacho_referenced_tsa() {
    let settings = FeatureSettings::default();
    let ex = FeatureExtractor::new(settings.clone()).unwrap();
    let sizes = [0.0, 0.2, 0.5, 0.8];
    for gear in ["gear1", "gear2"] {
        let outs: Vec<CaseOutput> = sizes
            .iter()
            .map(|&d| run_case(&rig(gear, d), &settings, 1, &|| false).unwrap())
            .collect();
        for sensor in ["top", "side"] {
            let mut table = Vec::new();
            for ind in ["er", "fm0", "fm4", "na4", "tsa_rms", "rms", "kurtosis"] {
                let name = format!("housing_accel_{sensor}__{ind}");
                let v: Vec<f64> = if gear == "gear1" {
                    outs.iter().map(|o| value(o, &ex, &name)).collect()
                } else {
                    outs.iter()
                        .map(|o| {
                            housing_on_gear2(o)
                                .into_iter()
                                .find(|f| f.0 == name)
                                .map_or(f64::NAN, |f| f.1)
                        })
                        .collect()
                };
                println!(
                    "defect on {gear}, TSA on {gear} (tacho): {name} for D = 0, .2, .5, .8: {v:.4?}"
                );
                table.push((ind, v));
            }
            for (ind, v) in &table {
                if matches!(*ind, "er" | "fm0") {
                    assert!(v.windows(2).all(|w| w[1] > w[0]), "{gear} {sensor} {ind}: {v:?}");
                }
            }
        }
    }
}

/// Power of the part of `x` (sampled at `fs`) below `f_hi` that `y` does not have, over the
/// variance of `x`: Hann-windowed periodograms of `x - y` and of `x` over the middle 80 % of
/// the record (the ends of an FFT low-pass ring).
fn in_band_error_ratio(x: &[f64], y: &[f64], fs: f64, f_hi: f64) -> f64 {
    let n = x.len();
    let (a, b) = (n / 10, n - n / 10);
    let m = b - a;
    let mean = x[a..b].iter().sum::<f64>() / m as f64;
    let hann = |k: usize| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / m as f64).cos();
    let mut planner = realfft::RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(m);
    let power = |v: Vec<f64>, band: bool| {
        let mut v = v;
        let mut spec = fft.make_output_vec();
        fft.process(&mut v, &mut spec).unwrap();
        spec.iter()
            .enumerate()
            .filter(|(k, _)| !band || (*k as f64) * fs / (m as f64) < f_hi)
            .map(|(_, c)| c.norm_sqr())
            .sum::<f64>()
    };
    let err: Vec<f64> = (a..b).map(|i| (x[i] - y[i]) * hann(i - a)).collect();
    let sig: Vec<f64> = (a..b).map(|i| (x[i] - mean) * hann(i - a)).collect();
    power(err, true) / power(sig, false)
}

/// `x` (sampled at `fs`) with every line at or above `f_cut` removed: the ideal low-pass an
/// analyst applies offline to a 100 kHz export before looking at 0-10 kHz.
fn brick_wall(x: &[f64], fs: f64, f_cut: f64) -> Vec<f64> {
    let n = x.len();
    let mut planner = realfft::RealFftPlanner::<f64>::new();
    let (fwd, inv) = (planner.plan_fft_forward(n), planner.plan_fft_inverse(n));
    let mut v = x.to_vec();
    let mut spec = fwd.make_output_vec();
    fwd.process(&mut v, &mut spec).unwrap();
    for (k, c) in spec.iter_mut().enumerate() {
        if k as f64 * fs / n as f64 >= f_cut {
            *c = realfft::num_complex::Complex::new(0.0, 0.0);
        }
    }
    // A real inverse needs real DC and Nyquist bins; both are already real (or zeroed).
    let mut out = inv.make_output_vec();
    inv.process(&mut spec, &mut out).unwrap();
    out.iter_mut().for_each(|v| *v /= n as f64);
    out
}

/// Issue 10: a record at 20 kHz through the sensor chain's anti-alias filter holds (almost) no
/// power folded in from above its 10 kHz Nyquist frequency, measured against the 100 kHz record
/// of the same simulation low-passed offline at 10 kHz and read at the same instants; plain
/// decimation (`anti_alias = false`) folds the housing modes and mesh harmonics above 10 kHz
/// into the band. The in-band comparison stops at 8 kHz, the filter's pass-band edge (between 8
/// and 10 kHz the filter rolls off by design; what folds there is 80 dB down).
#[test]
fn a_20_khz_record_holds_no_aliased_power() {
    use gearsim_core::acquisition::SensorChain;
    use gearsim_core::case::{PostProcessor, simulate_case};
    let mut cfg = rig("gear1", 0.5);
    cfg.sim.t_end_s = 1.5;
    let sim = simulate_case(&cfg, &|| false).unwrap();
    let names = ["housing_accel_top".to_string(), "gear4_alpha".to_string()];
    let features = FeatureSettings { signals: names.to_vec(), ..Default::default() };
    let record = |chain: SensorChain| {
        let mut post = PostProcessor::new(chain, features.clone()).unwrap();
        post.process(&sim, 1, &names).unwrap().0
    };
    let full = record(SensorChain::default());
    let fs_in = 1.0 / (full.t_s[1] - full.t_s[0]);
    let mut results = Vec::new();
    for anti_alias in [true, false] {
        let chain = SensorChain { rate_hz: Some(20_000.0), anti_alias, ..Default::default() };
        let low = record(chain);
        for name in &names {
            let x = low.get(name).unwrap();
            let reference = brick_wall(full.get(name).unwrap(), fs_in, 10_000.0);
            // The 20 kHz samples sit on 100 kHz samples (whole-ratio positions).
            let y: Vec<f64> =
                low.t_s.iter().map(|t| reference[(t * fs_in).round() as usize]).collect();
            let ratio = in_band_error_ratio(x, &y, 20_000.0, 8_000.0);
            println!(
                "{name} at 20 kHz, anti_alias = {anti_alias}: aliased power in 0-8 kHz = {:.3e} % of the record's",
                100.0 * ratio
            );
            results.push((anti_alias, name.as_str(), ratio));
        }
    }
    for (anti_alias, name, ratio) in results {
        if anti_alias {
            assert!(ratio < 1e-3, "{name}: {ratio}");
        } else if name == "housing_accel_top" {
            // The control: the same measure sees decimation fail the 0.1 % requirement.
            assert!(ratio > 1e-3, "{name}: decimation should fold power in, got {ratio}");
        }
    }
}

/// A remount (`housing.remount_seed`) changes the transfer path from the bearings to the
/// accelerometers and nothing else: the housing is one-way coupled, so every gear, shaft and
/// mesh signal of the run is the same to the bit, while each accelerometer reads the same
/// bearing forces through modes drawn about their values (their RMS within the spread that
/// factors of 1 +- 3 x 10 % on the shapes and 1 +- 3 % on the frequencies allow).
#[test]
fn a_remount_changes_what_the_accelerometers_read_and_nothing_the_gears_do() {
    let mut cfg = presets::rig();
    cfg.sim.t_end_s = 0.6;
    let settings = FeatureSettings::default();
    let plain = run_case(&cfg, &settings, 1, &|| false).unwrap();
    let housing = cfg.housing.as_mut().expect("rig has a housing");
    housing.remount_seed = Some(5);
    let remounted = run_case(&cfg, &settings, 1, &|| false).unwrap();
    let (a, b) = (&plain.signals, &remounted.signals);
    assert_eq!(a.signals, b.signals);
    let mut accelerometers = 0;
    for (spec, (x, y)) in a.signals.iter().zip(a.columns.iter().zip(&b.columns)) {
        if spec.name.starts_with("housing_accel_") {
            accelerometers += 1;
            let from = a.index_at(cfg.sim.steady_start_s);
            let rms = |v: &[f64]| {
                (v[from..].iter().map(|s| s * s).sum::<f64>() / (v.len() - from) as f64).sqrt()
            };
            let ratio = rms(y) / rms(x);
            assert!(x != y && (0.6..1.4).contains(&ratio), "{}: rms ratio {ratio}", spec.name);
        } else {
            let same = x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
            assert!(same, "{} moved with the remount", spec.name);
        }
    }
    assert_eq!(accelerometers, 2);
}
