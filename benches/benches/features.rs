//! Feature benchmarks (issue 3): all features of the ten synthetic gearbox signals, 5 s at
//! 100 kHz each (500,000 samples per signal), on one thread with a reused
//! `FeatureExtractor`, as a sweep worker runs it. Target: median under 100 ms.

use std::sync::LazyLock;

use gearsim_core::features::synthetic::SyntheticCase;
use gearsim_core::features::{CaseSignals, FeatureExtractor, FeatureSettings, extract};

fn main() {
    divan::main();
}

static CASE: LazyLock<SyntheticCase> =
    LazyLock::new(|| SyntheticCase::gearbox(100_000.0, 5.0, 0.3, 0.02, 1));

fn all_signals(settings: FeatureSettings) -> FeatureSettings {
    FeatureSettings { signals: vec!["*".into()], ..settings }
}

fn run(bencher: divan::Bencher, settings: FeatureSettings) {
    let syn = &*CASE;
    let signals = syn.signals();
    let tachos = syn.tachos();
    let case = CaseSignals {
        sample_rate_hz: syn.sample_rate_hz,
        signals: &signals,
        meshes: &syn.meshes,
        tachos: &tachos,
    };
    let mut ex = FeatureExtractor::new(settings).expect("valid settings");
    let mut values = Vec::new();
    // Warm-up outside the timing: FFT plans, filter tables and buffers are built once per
    // worker, not per case.
    ex.extract_values(&case, &mut values).expect("features");
    assert_eq!(values.len(), 10 * ex.features_per_signal(&syn.meshes));
    bencher.bench_local(|| {
        ex.extract_values(&case, &mut values).expect("features");
        values.len()
    });
}

/// Default settings (full-length 500,000-point spectrum, TSA of two tachos) on all 10 signals.
#[divan::bench(sample_count = 25)]
fn ten_signals_5s_100khz_default(bencher: divan::Bencher) {
    run(bencher, all_signals(FeatureSettings::default()));
}

/// Welch spectrum, 65,536-sample segments with 50 % overlap.
#[divan::bench(sample_count = 25)]
fn ten_signals_5s_100khz_welch_65536(bencher: divan::Bencher) {
    run(
        bencher,
        all_signals(FeatureSettings { welch_segment: Some(65_536), ..Default::default() }),
    );
}

/// The one-shot `extract`: plans built and names formatted on every call.
#[divan::bench(sample_count = 10)]
fn ten_signals_5s_100khz_one_shot(bencher: divan::Bencher) {
    let syn = &*CASE;
    let signals = syn.signals();
    let tachos = syn.tachos();
    let case = CaseSignals {
        sample_rate_hz: syn.sample_rate_hz,
        signals: &signals,
        meshes: &syn.meshes,
        tachos: &tachos,
    };
    let settings = all_signals(FeatureSettings::default());
    bencher.bench_local(|| extract(&case, &settings).expect("features").len());
}
