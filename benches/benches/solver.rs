//! Solver benchmarks: the paper preset (100 teeth, 8 elements per shaft), 1 simulated second
//! at the paper's dt = 10 us, sampled at 100 kHz (every step) and at 1 kHz; the same for the
//! `rig` preset.

use gearsim_core::signals::SignalBuffer;
use gearsim_core::{Model, presets, solver};

fn main() {
    divan::main();
}

fn paper_one_second(output_rate_hz: f64) -> Model {
    let mut cfg = presets::paper();
    cfg.sim.t_end_s = 1.0;
    cfg.sim.steady_start_s = 0.5;
    cfg.sim.output_rate_hz = output_rate_hz;
    Model::new(&cfg).expect("preset is valid").0
}

/// 100,000 steps; steps per second = 1e5 / the reported time.
#[divan::bench(args = [100_000.0, 1_000.0], sample_count = 10)]
fn paper_1s(bencher: divan::Bencher, output_rate_hz: f64) {
    let model = paper_one_second(output_rate_hz);
    bencher.bench_local(|| {
        let mut buf = SignalBuffer::default();
        solver::simulate(&model, &mut buf).expect("runs")
    });
}

fn rig_one_second(output_rate_hz: f64) -> Model {
    let mut cfg = presets::rig();
    cfg.sim.t_end_s = 1.0;
    cfg.sim.steady_start_s = 0.5;
    cfg.sim.output_rate_hz = output_rate_hz;
    Model::new(&cfg).expect("preset is valid").0
}

/// The `rig` preset (loaded, relief, friction, mesh damper, brake): 100,000 steps from its
/// operating point.
#[divan::bench(args = [100_000.0, 1_000.0], sample_count = 10)]
fn rig_1s(bencher: divan::Bencher, output_rate_hz: f64) {
    let model = rig_one_second(output_rate_hz);
    bencher.bench_local(|| {
        let mut buf = SignalBuffer::default();
        solver::simulate(&model, &mut buf).expect("runs")
    });
}
