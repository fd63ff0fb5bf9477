//! Tests of the feature contract: names and order, NaN policy, the gear pipeline end to end on
//! the synthetic gearbox.

use super::synthetic::SyntheticCase;
use super::*;

fn case_of<'a>(
    syn: &'a SyntheticCase,
    sigs: &'a [SignalRef<'a>],
    tachos: &'a [TachoRef<'a>],
) -> CaseSignals<'a> {
    CaseSignals { sample_rate_hz: syn.sample_rate_hz, signals: sigs, meshes: &syn.meshes, tachos }
}

/// The synthetic gearbox's internal signals, the selection these tests were written for (the
/// default selection is the measurable signals, which the synthetic case does not have).
fn internal() -> FeatureSettings {
    let signals = ["motor_torque", "gear*_alpha", "mesh*_force", "defect_tooth_accel"];
    FeatureSettings { signals: signals.map(String::from).to_vec(), ..Default::default() }
}

fn value(features: &[Feature], name: &str) -> f64 {
    features.iter().find(|f| f.name == name).unwrap_or_else(|| panic!("no feature {name}")).value
}

#[test]
fn features_names_depend_only_on_settings_signals_and_meshes() {
    let a = SyntheticCase::gearbox(20_000.0, 1.0, 0.0, 0.01, 1);
    let b = SyntheticCase::gearbox(20_000.0, 1.5, 0.7, 0.2, 2);
    let (sa, sb) = (a.signals(), b.signals());
    let ta = a.tachos();
    let mut ex = FeatureExtractor::new(internal()).unwrap();
    let fa = ex.extract(&case_of(&a, &sa, &ta)).unwrap();
    // No tachos at all: same names, TSA values NaN.
    let fb = ex.extract(&case_of(&b, &sb, &[])).unwrap();
    let na: Vec<(&str, &str)> = fa.iter().map(|f| (f.name.as_str(), f.unit.as_str())).collect();
    let nb: Vec<(&str, &str)> = fb.iter().map(|f| (f.name.as_str(), f.unit.as_str())).collect();
    assert_eq!(na, nb);
    let su: Vec<(&str, &str)> = sa.iter().map(|s| (s.name, s.unit)).collect();
    let names = ex.feature_names(&su, &a.meshes);
    assert_eq!(names.len(), fa.len());
    // Default selection: 8 of the 10 synthetic signals (not mesh*_te).
    assert_eq!(names.len(), 8 * ex.features_per_signal(&a.meshes));
    let unique: std::collections::HashSet<_> = names.iter().map(|n| &n.0).collect();
    assert_eq!(unique.len(), names.len());
    // The documented leading names and units.
    assert_eq!(names[0], ("motor_torque__mean".into(), "N m".into()));
    assert_eq!(names[6], ("motor_torque__kurtosis".into(), "-".into()));
    assert_eq!(names[10], ("motor_torque__peak1_hz".into(), "Hz".into()));
    assert!(names.contains(&("gear1_alpha__band_1_5khz".into(), "(rad/s^2)^2".into())));
    assert!(names.contains(&("mesh1_force__band_0_1khz".into(), "N^2".into())));
    assert!(names.contains(&("defect_tooth_accel__mesh2_h3_usb_driven".into(), "m/s^2".into())));
    assert!(names.contains(&("gear1_alpha__fm4".into(), "-".into())));
    assert!(names.contains(&("gear1_alpha__tsa_residual_var".into(), "(rad/s^2)^2".into())));
    // Then each gear of the meshes, in mesh order: its tooth-resolved indicators, then its
    // meshes' demodulation.
    let tail: Vec<&str> = names[names.len() - 24..].iter().map(|n| n.0.as_str()).collect();
    let gear_part = |g: &str, m: &str| {
        [
            format!("defect_tooth_accel__{g}_tooth_energy_ratio"),
            format!("defect_tooth_accel__{g}_tooth_z"),
            format!("defect_tooth_accel__{g}_worst_tooth"),
            format!("defect_tooth_accel__{g}_{m}_am_kurtosis"),
            format!("defect_tooth_accel__{g}_{m}_pm_kurtosis"),
            format!("defect_tooth_accel__{g}_{m}_pm_peak"),
        ]
    };
    let expected: Vec<String> = [("gear1", "mesh1"), ("gear2", "mesh1"), ("gear3", "mesh2")]
        .iter()
        .chain(&[("gear4", "mesh2")])
        .flat_map(|&(g, m)| gear_part(g, m))
        .collect();
    assert_eq!(tail, expected);
    assert_eq!(names[names.len() - 25].0, "defect_tooth_accel__tsa_difference_var");
    assert_eq!(names.last().unwrap().1, "rad");
    assert!(
        value(&fb, "gear1_alpha__fm4").is_nan()
            && value(&fb, "gear1_alpha__tsa_revolutions").is_nan()
    );
    assert!(value(&fa, "gear1_alpha__tsa_revolutions") >= 23.0);
}

#[test]
fn features_gearbox_defaults_are_finite_and_physical() {
    let syn = SyntheticCase::gearbox(50_000.0, 2.0, 0.0, 0.02, 3);
    let sigs = syn.signals();
    let tachos = syn.tachos();
    let f = extract(&case_of(&syn, &sigs, &tachos), &internal()).unwrap();
    for feat in &f {
        // 5_20khz is within the 25 kHz Nyquist: every default feature is defined here, but
        // those of gears 2 and 4, which have no tacho.
        let no_tacho = feat.name.contains("__gear2_") || feat.name.contains("__gear4_");
        assert_eq!(feat.value.is_finite(), !no_tacho, "{} = {}", feat.name, feat.value);
    }
    let gmf1 = 30.0 * synthetic::GEAR1_HZ;
    // gear1_alpha: strongest line at the mesh-1 fundamental with amplitude 800.
    assert!((value(&f, "gear1_alpha__peak1_hz") - gmf1).abs() < 0.05);
    assert!((value(&f, "gear1_alpha__mesh1_h1_amp") / 800.0 - 1.0).abs() < 0.02);
    assert!((value(&f, "gear1_alpha__mesh1_h2_amp") / 320.0 - 1.0).abs() < 0.02);
    // 5 % once-per-rev modulation of gear 1: sidebands of 0.025 x 800 = 20 either side.
    assert!((value(&f, "gear1_alpha__mesh1_h1_lsb_driving") / 20.0 - 1.0).abs() < 0.1);
    assert!((value(&f, "gear1_alpha__mesh1_h1_usb_driving") / 20.0 - 1.0).abs() < 0.1);
    // TSA of gear 1: the mesh-1 harmonics survive; so FM0 is p2p over their sum (~1.55 x 800).
    assert!(value(&f, "gear1_alpha__fm0") > 1.0 && value(&f, "gear1_alpha__fm0") < 2.5);
    assert!((value(&f, "mesh1_force__mean") / 2000.0 - 1.0).abs() < 1e-3);
}

#[test]
fn features_fm4_fm0_er_rise_with_a_tooth_defect_end_to_end() {
    // Test 5 of issue 3 through the whole pipeline: mesh1_force carries only mesh-1 content
    // (plus noise and the defect), analysed with gear 1's tacho (the first, as no tacho is
    // called `mesh1`).
    let settings = FeatureSettings { signals: vec!["mesh1_force".into()], ..Default::default() };
    let mut ex = FeatureExtractor::new(settings).unwrap();
    let mut get = |defect: f64| {
        let syn = SyntheticCase::gearbox(50_000.0, 2.0, defect, 0.02, 5);
        let sigs = syn.signals();
        let tachos = syn.tachos();
        let f = ex.extract(&case_of(&syn, &sigs, &tachos)).unwrap();
        ["fm4", "fm0", "er", "na4"].map(|k| value(&f, &format!("mesh1_force__{k}")))
    };
    let healthy = get(0.0);
    let small = get(0.5);
    let large = get(4.0);
    eprintln!(
        "mesh1_force [fm4, fm0, er, na4]: healthy {healthy:?}\n  defect 0.5 {small:?}\n  defect 4 {large:?}"
    );
    // Healthy: the difference signal is the averaged noise: Gaussian. 4 standard errors of a
    // kurtosis of M = 2048 points. (gear1_alpha would not do: its mesh-2 content is
    // asynchronous with gear 1 and leaves a sinusoidal residue in a 2 s TSA, see the docs.)
    assert!(
        (healthy[0] - 3.0).abs() < 4.0 * (24.0f64 / 2048.0).sqrt(),
        "healthy fm4 {}",
        healthy[0]
    );
    assert!(small[0] > 6.0, "fm4 {}", small[0]);
    assert!(small[2] > 2.0 * healthy[2]);
    assert!(small[3] > healthy[3]);
    assert!(large[1] > 1.3 * healthy[1], "fm0 {} vs {}", large[1], healthy[1]);
}

#[test]
fn features_case_errors_name_the_problem() {
    let syn = SyntheticCase::gearbox(10_000.0, 0.2, 0.0, 0.0, 1);
    let mut sigs = syn.signals();
    let short = [0.0; 100];
    sigs[3].samples = &short;
    let e = extract(&case_of(&syn, &sigs, &[]), &internal()).unwrap_err();
    assert!(matches!(e, FeatureError::LengthMismatch { len: 100, expected: 2000, .. }), "{e}");
    let sigs = syn.signals();
    let settings = FeatureSettings { skip_s: 0.199, ..internal() };
    let e = extract(&case_of(&syn, &sigs, &[]), &settings).unwrap_err();
    assert!(matches!(e, FeatureError::TooShort { len: 10, .. }), "{e}");
    let mut meshes = syn.meshes.clone();
    meshes[1].driven_shaft_hz = -1.0;
    let case =
        CaseSignals { sample_rate_hz: 10_000.0, signals: &sigs, meshes: &meshes, tachos: &[] };
    let e = extract(&case, &internal()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "`meshes.1.driven_shaft_hz` = -1: a finite frequency > 0 Hz (or NaN: unknown)"
    );
}

#[test]
fn features_welch_and_fixed_tsa_settings() {
    let syn = SyntheticCase::gearbox(50_000.0, 1.0, 0.0, 0.02, 4);
    let sigs = syn.signals();
    let tachos = syn.tachos();
    let settings = FeatureSettings {
        welch_segment: Some(8192),
        tsa_revolutions: Some(20),
        tsa_samples_per_rev: Some(1024),
        ..internal()
    };
    let f = extract(&case_of(&syn, &sigs, &tachos), &settings).unwrap();
    assert_eq!(value(&f, "gear1_alpha__tsa_revolutions"), 20.0);
    // Welch bins are 6.1 Hz: the 24.7 Hz shaft is 4 bins, still resolved; the 4.9 Hz gear-4
    // shaft is under 3 bins and is not (NaN), as documented.
    assert!(value(&f, "gear1_alpha__mesh1_h1_lsb_driving").is_finite());
    assert!(value(&f, "gear4_alpha__mesh2_h1_lsb_driven").is_nan());
    assert!((value(&f, "gear1_alpha__mesh1_h1_amp") / 800.0 - 1.0).abs() < 0.02);
    // More revolutions than the case has: NaN indicators, same names.
    let too_many = FeatureSettings { tsa_revolutions: Some(1000), ..internal() };
    let g = extract(&case_of(&syn, &sigs, &tachos), &too_many).unwrap();
    assert_eq!(g.len(), extract(&case_of(&syn, &sigs, &tachos), &internal()).unwrap().len());
    assert!(value(&g, "gear1_alpha__fm4").is_nan());
}

/// A mesh whose shaft speed is unknown (NaN: a tachometer with too few pulses in the window)
/// gives NaN lines for that mesh and leaves every other feature as it was; a negative speed is
/// an error naming the field.
#[test]
fn an_unknown_shaft_speed_gives_nan_mesh_lines_not_an_error() {
    let syn = SyntheticCase::gearbox(20_000.0, 1.0, 0.3, 0.01, 1);
    let sigs = syn.signals();
    let tachos = syn.tachos();
    let mut ex = FeatureExtractor::new(internal()).unwrap();
    let known = ex.extract(&case_of(&syn, &sigs, &tachos)).unwrap();
    let mut meshes = syn.meshes.clone();
    meshes[1].driven_shaft_hz = f64::NAN;
    let case = CaseSignals { meshes: &meshes, ..case_of(&syn, &sigs, &tachos) };
    let unknown = ex.extract(&case).unwrap();
    for (a, b) in known.iter().zip(&unknown) {
        if a.name.contains("__mesh2_") {
            assert!(b.value.is_nan(), "{}", b.name);
        } else {
            assert_eq!(a.value.to_bits(), b.value.to_bits(), "{}", a.name);
        }
    }
    assert!(value(&known, "gear1_alpha__mesh2_h1_amp").is_finite());
    meshes[1].driven_shaft_hz = -1.0;
    let case = CaseSignals { meshes: &meshes, ..case_of(&syn, &sigs, &tachos) };
    let e = ex.extract(&case).unwrap_err().to_string();
    assert!(e.contains("meshes.1.driven_shaft_hz"), "{e}");
}

/// The gear-wise features end to end on the synthetic gearbox: its defect rings once per
/// revolution of gear 1 from angle 2 rad on, pitch 2 x 30 / 2 pi = 9.55 of its 30 teeth, so
/// in the segment of tooth 10 (pitches 9.5 to 10.5 with the default offset). Expected: gear 1's
/// worst tooth is 10 and stands out of the others, the phase of its demodulated mesh band turns
/// impulsive (the ring, at 4.5 GMF, lies outside the band: it shows only through its short
/// duration, as a phase spike, not in the envelope); healthy, no tooth stands out (the healthy
/// energies vary smoothly over the teeth with gear 2's asynchronous modulation, which the TSA
/// leaves: a ratio near 2, but no outlier). A gear without a tacho (gear 2) has NaN features.
#[test]
fn features_gearwise_indicators_locate_the_synthetic_defect() {
    let settings = FeatureSettings { signals: vec!["mesh1_force".into()], ..Default::default() };
    let mut ex = FeatureExtractor::new(settings).unwrap();
    let mut get = |defect: f64| {
        let syn = SyntheticCase::gearbox(50_000.0, 2.0, defect, 0.02, 5);
        let sigs = syn.signals();
        let tachos = syn.tachos();
        let f = ex.extract(&case_of(&syn, &sigs, &tachos)).unwrap();
        let v = |k: &str| value(&f, &format!("mesh1_force__{k}"));
        let keys = [
            "gear1_worst_tooth",
            "gear1_tooth_z",
            "gear1_tooth_energy_ratio",
            "gear1_mesh1_am_kurtosis",
            "gear1_mesh1_pm_kurtosis",
            "gear1_mesh1_pm_peak",
            "gear2_tooth_z",
        ];
        keys.map(v)
    };
    let healthy = get(0.0);
    let faulty = get(0.5);
    eprintln!(
        "gear1 [worst, z, ratio, am_k, pm_k, pm_peak, gear2 z]:\n  healthy {healthy:?}\n  defect 0.5 {faulty:?}"
    );
    assert_eq!(faulty[0], 10.0);
    assert!(faulty[1] > 5.0 * healthy[1] && faulty[2] > 3.0 * healthy[2], "{faulty:?}");
    // No outlier when healthy: under the z of the worst of 30 noise-only teeth (7, tooth.rs).
    assert!(healthy[1] < 7.0, "{healthy:?}");
    assert!(faulty[4] > 4.0 * healthy[4] && faulty[5] > 10.0 * healthy[5], "{faulty:?}");
    assert!(healthy[3].is_finite() && faulty[3].is_finite());
    assert!(healthy[6].is_nan() && faulty[6].is_nan());
}
