//! Issue 35: the McFadden demodulation and the tooth-resolved statistics computed here are
//! recomputed independently with numpy/scipy by `tests/python/crosscheck_demod.py` (the band
//! by `numpy.fft`, the analytic signal by `scipy.signal.hilbert`, the phase by
//! `numpy.unwrap`, the kurtoses by `scipy.stats.kurtosis`), on the same TSAs.
//!
//! The TSAs: the synthetic gearbox's `mesh1_force` with a tooth defect, averaged on gear 1's
//! angle, and the same signal's average on gear 3's angle (where mesh 1's lines sit inside
//! the band and are excluded), as the extractor computes them; and a TSA of known amplitude
//! and phase modulation. Without numpy/scipy (or python3) the test passes with a "skipped"
//! message, unless `GEARSIM_REQUIRE_PY=1` (CI), when it fails.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use gearsim_core::features::synthetic::SyntheticCase;
use gearsim_core::features::{
    CaseSignals, Demodulator, FeatureSettings, OrderAnalyzer, OrderSets, SignalRef, demod, extract,
    gear, tooth_stats,
};

/// Exit status of the script when numpy or scipy cannot be imported.
const SKIP_STATUS: i32 = 3;

fn write_f64(path: &Path, data: &[f64]) {
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    fs::write(path, bytes).expect("write file");
}

/// A fresh scratch directory under the system temp dir (no tempfile dependency).
fn scratch_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gearsim-demod-crosscheck-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// A TSA to check: name, reference angle, teeth, the other meshes' orders in it, and orders
/// excluded from its demodulation band by hand.
type Averaged<'a> = (&'a str, &'a [f64], u32, Vec<u32>, Vec<usize>);

#[test]
fn demodulation_and_tooth_statistics_crosscheck_with_numpy_scipy() {
    let fs_hz = 50_000.0;
    let syn = SyntheticCase::gearbox(fs_hz, 2.0, 0.5, 0.02, 11);
    let x = syn.signal("mesh1_force");
    let settings = FeatureSettings { signals: vec!["mesh1_force".into()], ..Default::default() };
    let sig = [SignalRef { name: "mesh1_force", unit: "N", samples: x }];
    let tachos = syn.tachos();
    let case =
        CaseSignals { sample_rate_hz: fs_hz, signals: &sig, meshes: &syn.meshes, tachos: &tachos };
    let features = extract(&case, &settings).expect("features");
    let pick = |name: &str| {
        let full = format!("mesh1_force__{name}");
        features.iter().find(|f| f.name == full).expect("feature present").value
    };

    let dir = scratch_dir();
    let mut entries = Vec::new();
    let mut orders = OrderAnalyzer::new();
    let mut demodulator = Demodulator::new();
    let (mut energies, mut sorted) = (Vec::new(), Vec::new());
    // Gear 1 (30 teeth; mesh 2 sits at order 19 x 30 / 47 of it, not whole) and gear 3 (19
    // teeth, on gear 2's shaft, where mesh 1 is order 47: a regular line of its TSA) as the
    // extractor averages them, and gear 3's band with a line excluded by hand (order 25,
    // inside 19 +- 9) to check the exclusion.
    let cases: [Averaged; 3] = [
        ("gear1", &syn.gear1_angle, 30, vec![], vec![]),
        ("gear3", &syn.gear3_angle, 19, vec![47], vec![]),
        ("gear3_excl", &syn.gear3_angle, 19, vec![47], vec![25]),
    ];
    for (name, angle, teeth, other_mesh_orders, excluded) in cases {
        let max_order = 3 * teeth + 1;
        let m = gear::auto_samples_per_rev(angle, max_order).expect("turning");
        let mut tsa = Vec::new();
        gear::tsa(x, angle, m, None, &mut tsa).expect("tsa");
        let sets = OrderSets {
            teeth,
            harmonics: 3,
            shaft_orders: settings.tsa_shaft_orders,
            sidebands: settings.tsa_sidebands,
            regular_harmonics: None,
            other_mesh_orders: other_mesh_orders.clone(),
        };
        orders.analyze(&tsa, &sets);
        let t = tooth_stats(
            &orders.residual,
            teeth,
            settings.tooth_offset_pitches,
            true,
            &mut energies,
            &mut sorted,
        );
        let carrier = teeth as usize;
        let half = demod::band_half_width(teeth);
        let d =
            demodulator.demodulate(orders.spectrum(), m, carrier, half, &|k| excluded.contains(&k));
        // The extractor's values are these, for the gears it averages (the excluded line is
        // this test's own).
        if excluded.is_empty() {
            for (feature, v) in [
                ("tooth_energy_ratio", t.energy_ratio),
                ("tooth_z", t.robust_z),
                ("worst_tooth", t.worst_tooth),
            ] {
                assert_eq!(pick(&format!("{name}_{feature}")).to_bits(), v.to_bits(), "{name}");
            }
            let mesh = if name == "gear1" { "mesh1" } else { "mesh2" };
            assert_eq!(
                pick(&format!("{name}_{mesh}_pm_kurtosis")).to_bits(),
                d.pm_kurtosis.to_bits()
            );
        }
        write_f64(&dir.join(format!("{name}__tsa.f64")), &tsa);
        write_f64(&dir.join(format!("{name}__residual.f64")), &orders.residual);
        write_f64(&dir.join(format!("{name}__amplitude.f64")), &demodulator.amplitude);
        write_f64(&dir.join(format!("{name}__phase.f64")), &demodulator.phase);
        entries.push(serde_json::json!({
            "name": name,
            "teeth": teeth,
            "samples_per_rev": m,
            "shaft_orders": settings.tsa_shaft_orders,
            "other_mesh_orders": other_mesh_orders,
            "carrier": carrier,
            "half_width": half,
            "excluded": excluded,
            "tooth_offset_pitches": settings.tooth_offset_pitches,
            "am_kurtosis": d.am_kurtosis,
            "pm_kurtosis": d.pm_kurtosis,
            "pm_peak_rad": d.pm_peak_rad,
            "tooth_energy_ratio": t.energy_ratio,
            "tooth_z": t.robust_z,
            "worst_tooth": t.worst_tooth,
        }));
    }
    // A TSA of known modulation on a 20-tooth gear, second harmonic: envelope 1 + 0.3 cos th
    // and phase 0.5 sin(3 th) (Jacobi-Anger sidebands J_n(0.5) at 40 +- 3n, each with the
    // envelope's at +-1 beside it: the +-9 band keeps them but for a few 1e-4).
    let m = 1024;
    let known: Vec<f64> = (0..m)
        .map(|j| {
            let th = std::f64::consts::TAU * j as f64 / m as f64;
            (1.0 + 0.3 * th.cos()) * (40.0 * th + 0.5 * (3.0 * th).sin()).cos()
        })
        .collect();
    let d = demodulator.demodulate_tsa(&known, 40, demod::band_half_width(20), &|_| false);
    write_f64(&dir.join("known__tsa.f64"), &known);
    write_f64(&dir.join("known__amplitude.f64"), &demodulator.amplitude);
    write_f64(&dir.join("known__phase.f64"), &demodulator.phase);
    entries.push(serde_json::json!({
        "name": "known",
        "teeth": 20,
        "samples_per_rev": m,
        "carrier": 40,
        "half_width": demod::band_half_width(20),
        "excluded": Vec::<usize>::new(),
        "am_kurtosis": d.am_kurtosis,
        "pm_kurtosis": d.pm_kurtosis,
        "pm_peak_rad": d.pm_peak_rad,
    }));
    let manifest = serde_json::json!({ "tsas": entries });
    fs::write(dir.join("manifest.json"), serde_json::to_string_pretty(&manifest).unwrap())
        .expect("write manifest");

    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/crosscheck_demod.py");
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
