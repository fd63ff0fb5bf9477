//! Test 6 of issue 3: features computed here are recomputed independently with numpy/scipy by
//! `tests/python/crosscheck_features.py`, on the same signal files.
//!
//! The test writes little-endian f64 signal files, the Rust spectrum and TSAs, and a JSON of the
//! Rust features into a temporary directory, then runs the script on it. Without numpy/scipy
//! (or python3) it passes with a "skipped" message, unless `GEARSIM_REQUIRE_PY=1` (set by CI),
//! when it fails.

use std::f64::consts::PI;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use gearsim_core::features::synthetic::SyntheticCase;
use gearsim_core::features::{
    CaseSignals, FeatureSettings, SignalRef, SpectrumAnalyzer, TachoRef, extract, gear,
};
use gearsim_core::rng::GaussianRng;

/// Exit status of the script when numpy or scipy cannot be imported.
const SKIP_STATUS: i32 = 3;

fn write_f64(path: &Path, data: &[f64]) {
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    fs::write(path, bytes).expect("write signal file");
}

/// A fresh scratch directory under the system temp dir (no tempfile dependency).
fn scratch_dir() -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("gearsim-features-crosscheck-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

#[test]
fn features_crosscheck_with_numpy_scipy() {
    let fs_hz = 50_000.0;
    // 2 s plus 3 samples: not a 2^a 3^b 5^c length, so the script must apply the documented
    // spectrum-length rule (the last 98,415 = 3^9 5 samples) to agree.
    let n = 100_003;
    let syn = SyntheticCase::gearbox(fs_hz, n as f64 / fs_hz, 0.4, 0.02, 21);
    let mut g = GaussianRng::new(77);
    let two_tones: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs_hz;
            1.7 * (2.0 * PI * 1234.37 * t).sin()
                + 0.6 * (2.0 * PI * 3456.78 * t + 1.0).sin()
                + 0.25 * (2.0 * PI * 3481.3 * t).sin()
                + 0.05 * g.next_gaussian()
        })
        .collect();
    let noise: Vec<f64> = (0..n).map(|_| 3.0 + 0.8 * g.next_gaussian()).collect();
    let gear1 = syn.signal("gear1_alpha").to_vec();
    let force = syn.signal("mesh1_force").to_vec();
    // (name, unit, samples, peaks that are true tones, content synchronous with gear 1).
    // Only true tones have a DTFT maximum to compare the interpolated peak with, and only
    // synchronous content survives the TSA above its noise floor.
    let named: [(&str, &str, &[f64], usize, bool); 4] = [
        ("two_tones", "V", &two_tones, 3, false),
        ("noise", "V", &noise, 0, false),
        ("gear1_alpha", "rad/s^2", &gear1, 5, true),
        ("mesh1_force", "N", &force, 5, true),
    ];
    let signals: Vec<SignalRef> = named
        .iter()
        .map(|&(name, unit, samples, _, _)| SignalRef { name, unit, samples })
        .collect();
    let tachos =
        [TachoRef { name: "gear1", angle_rad: &syn.gear1_angle, teeth: 30, indexed: true }];
    let settings = FeatureSettings { signals: vec!["*".into()], ..Default::default() };
    let case = CaseSignals {
        sample_rate_hz: fs_hz,
        signals: &signals,
        meshes: &syn.meshes,
        tachos: &tachos,
    };
    let features = extract(&case, &settings).expect("features");

    let dir = scratch_dir();
    write_f64(&dir.join("gear1_angle.f64"), &syn.gear1_angle);
    let mut entries = Vec::new();
    let mut analyzer = SpectrumAnalyzer::new();
    let mut spec = Default::default();
    for &(name, _, x, tonal_peaks, synchronous) in &named {
        write_f64(&dir.join(format!("{name}.f64")), x);
        let pick = |suffix: &str| {
            let full = format!("{name}__{suffix}");
            features.iter().find(|f| f.name == full).expect("feature present").value
        };
        let mut feats = serde_json::Map::new();
        let mut keys = vec!["mean", "std", "rms", "peak", "kurtosis", "skewness", "crest_factor"]
            .into_iter()
            .map(String::from)
            .collect::<Vec<_>>();
        for k in 1..=settings.peaks {
            keys.push(format!("peak{k}_hz"));
            keys.push(format!("peak{k}_amp"));
        }
        keys.extend(["tsa_revolutions", "tsa_rms", "fm0", "fm4", "na4", "er"].map(String::from));
        for k in &keys {
            feats.insert(k.clone(), serde_json::json!(pick(k)));
        }
        analyzer
            .amplitude_spectrum(x, fs_hz, settings.window, None, 0.5, &mut spec)
            .expect("spectrum");
        write_f64(&dir.join(format!("{name}__spectrum.f64")), &spec.amplitude);
        // The TSA exactly as the extractor builds it: automatic length, all revolutions.
        let m = gear::auto_samples_per_rev(&syn.gear1_angle, 3 * 30 + 1).expect("turning");
        let mut tsa = Vec::new();
        let revs = gear::tsa(x, &syn.gear1_angle, m, None, &mut tsa).expect("tsa");
        write_f64(&dir.join(format!("{name}__tsa.f64")), &tsa);
        entries.push(serde_json::json!({
            "name": name,
            "file": format!("{name}.f64"),
            "spectrum_file": format!("{name}__spectrum.f64"),
            "tsa_file": format!("{name}__tsa.f64"),
            "tsa_samples_per_rev": m,
            "tsa_revolutions": revs,
            "tonal_peaks": tonal_peaks,
            "synchronous": synchronous,
            "features": feats,
        }));
    }
    let manifest = serde_json::json!({
        "sample_rate_hz": fs_hz,
        "samples": n,
        "window": "hann",
        "peaks": settings.peaks,
        "peak_min_separation_hz": settings.peak_min_separation_hz,
        "angle_file": "gear1_angle.f64",
        "teeth": 30,
        "mesh_harmonics": settings.mesh_harmonics,
        "tsa_shaft_orders": settings.tsa_shaft_orders,
        "tsa_sidebands": settings.tsa_sidebands,
        "tsa_regular_harmonics": settings.tsa_regular_harmonics,
        "meshes": syn.meshes.iter().map(|m| serde_json::json!({
            "driving_teeth": m.driving_teeth,
            "driving_shaft_hz": m.driving_shaft_hz,
        })).collect::<Vec<_>>(),
        "signals": entries,
    });
    fs::write(dir.join("manifest.json"), serde_json::to_string_pretty(&manifest).unwrap())
        .expect("write manifest");

    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/crosscheck_features.py");
    let require = std::env::var("GEARSIM_REQUIRE_PY").is_ok_and(|v| v == "1");
    let output = match Command::new("python3").arg(&script).arg(&dir).output() {
        Ok(o) => o,
        Err(e) => {
            let _ = fs::remove_dir_all(&dir);
            assert!(!require, "GEARSIM_REQUIRE_PY=1 but python3 could not be run: {e}");
            eprintln!("skipped: python3 not found ({e})");
            return;
        }
    };
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    eprintln!("{stdout}{stderr}");
    if output.status.code() == Some(SKIP_STATUS) {
        let _ = fs::remove_dir_all(&dir);
        assert!(!require, "GEARSIM_REQUIRE_PY=1 but numpy/scipy are not installed");
        eprintln!("skipped: numpy/scipy not installed");
        return;
    }
    assert!(
        output.status.success(),
        "python cross-check failed ({}); files kept in {}",
        output.status,
        dir.display()
    );
    let _ = fs::remove_dir_all(&dir);
}
