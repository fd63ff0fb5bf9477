//! Solver benchmarks, at each preset's own step (the paper's 10 us, the rig's 3.33 us), every
//! step sampled:
//!
//! * `startup`: the first 0.2 simulated s from rest (20,000 steps of the paper, 60,000 of the
//!   rig), where contacts close hard and the impulses are sub-cycled;
//! * `steady`: the run loop for 0.2 s from the state at 1 s, reached outside
//!   the timing, with the power ledger running (started at 0.5 s, and again by the run loop
//!   0.1 s into the window, its `steady_start_s`) as in every case's steady window;
//! * `case_5s`: one whole 5 s case (500,000 steps), as `gearsim simulate` runs it, into a
//!   fresh sample buffer; `case_5s_reused`: the same into the buffer of the previous run, as
//!   a sweep worker runs its cases (the 84 MB of samples are not faulted in again);
//! * `elements`: steady steps with 2, 8 and 16 elements per shaft (how the cost grows with
//!   the model's size).
//!
//! Each bench counts its steps, so divan prints steps per second (`item/s`) beside the times
//! (fastest and slowest columns, median and mean).

use divan::counter::ItemsCount;
use gearsim_core::config::ModelConfig as Config;
use gearsim_core::signals::SignalBuffer;
use gearsim_core::solver::{self, Integrator};
use gearsim_core::{Model, presets};

fn main() {
    divan::main();
}

/// The timed steady window \[s\] (the model's `t_end_s`; the run loop takes that many steps
/// from wherever the integrator stands).
const STEADY_S: f64 = 0.2;

fn preset(name: &str) -> Config {
    match name {
        "paper" => presets::paper(),
        "rig" => presets::rig(),
        other => panic!("no preset {other}"),
    }
}

fn model(mut cfg: Config, t_end_s: f64, steady_start_s: f64) -> Model {
    cfg.sim.t_end_s = t_end_s;
    cfg.sim.steady_start_s = steady_start_s;
    cfg.sim.output_rate_hz = 1.0 / cfg.sim.dt_s;
    Model::new(&cfg).expect("preset is valid").0
}

/// An integrator at 1 s, its ledger started at 0.5 s (as the run loop starts it).
fn at_one_second(model: &Model) -> Box<dyn Integrator + '_> {
    let mut integ = solver::integrator(model);
    let steps = (1.0 / model.dt_s()).round() as u64;
    for i in 0..steps {
        if i == steps / 2 {
            integ.start_ledger();
        }
        integ.step().expect("runs");
    }
    integ
}

/// The run loop (every step sampled into a buffer, as a case collects it) for the model's
/// `t_end_s` from the integrator's present state.
fn run_on(integ: &mut dyn Integrator) -> solver::RunStats {
    let mut buf = SignalBuffer::default();
    solver::run(integ, &mut buf).expect("runs")
}

/// The steps a run of `model` takes, `t_end_s / dt` (the run loop takes that many from wherever
/// the integrator stands): divan's item count.
fn steps(model: &Model) -> ItemsCount {
    ItemsCount::new((model.config.sim.t_end_s / model.dt_s()).round() as u64)
}

/// Whole runs of `model` from rest, as `gearsim simulate` runs them.
fn from_rest(bencher: divan::Bencher, model: &Model) {
    bencher.counter(steps(model)).bench_local(|| {
        let mut buf = SignalBuffer::default();
        solver::simulate(model, &mut buf).expect("runs")
    });
}

#[divan::bench(args = ["paper", "rig"], sample_count = 10)]
fn startup(bencher: divan::Bencher, preset_name: &str) {
    from_rest(bencher, &model(preset(preset_name), 0.2, 0.1));
}

#[divan::bench(args = ["paper", "rig"], sample_count = 10)]
fn steady(bencher: divan::Bencher, preset_name: &str) {
    let model = model(preset(preset_name), STEADY_S, 0.1);
    bencher
        .counter(steps(&model))
        .with_inputs(|| at_one_second(&model))
        .bench_local_values(|mut integ| run_on(integ.as_mut()));
}

/// One whole 5 s paper case, every step sampled, as a sweep's case runs it.
#[divan::bench(sample_count = 5)]
fn case_5s(bencher: divan::Bencher) {
    from_rest(bencher, &model(presets::paper(), 5.0, 1.0));
}

/// [`case_5s`] into the previous run's buffer, as a sweep worker runs its cases.
#[divan::bench(sample_count = 5)]
fn case_5s_reused(bencher: divan::Bencher) {
    let model = model(presets::paper(), 5.0, 1.0);
    let mut buf = SignalBuffer::default();
    bencher
        .counter(steps(&model))
        .bench_local(|| solver::simulate(&model, &mut buf).expect("runs"));
}

/// Steady steps of the paper preset with every shaft cut into `elements` elements.
#[divan::bench(args = [2, 8, 16], sample_count = 10)]
fn elements(bencher: divan::Bencher, elements: u32) {
    let mut cfg = presets::paper();
    for s in &mut cfg.shafts {
        s.elements = elements;
    }
    let model = model(cfg, STEADY_S, 0.1);
    bencher
        .counter(steps(&model))
        .with_inputs(|| at_one_second(&model))
        .bench_local_values(|mut integ| run_on(integ.as_mut()));
}
