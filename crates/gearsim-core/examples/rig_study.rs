//! The `rig` preset as a vibration engineer would look at it: a loaded case at D = 0, 0.2,
//! 0.5, 0.8 on a tooth of gear 1 and of gear 2, its power balance, its condition indicators
//! (TSA on the faulty gear's own angle) for the transmission error, the hub accelerations and
//! the mesh force, and the same healthy case at dt / 2. Prints the tables quoted in
//! docs/model.md.
//!
//! ```text
//! cargo run --release -p gearsim-core --example rig_study [-- LOAD_N_M T_END_S]
//! ```

use gearsim_core::features::{CaseSignals, FeatureExtractor, FeatureSettings, SignalRef, TachoRef};
use gearsim_core::signals::SignalBuffer;
use gearsim_core::{ModelConfig, presets, solver};

struct Run {
    buf: SignalBuffer,
    from: usize,
    power: solver::PowerBalance,
    fs: f64,
}

fn run(cfg: &ModelConfig) -> Run {
    let (model, _) = gearsim_core::validate(cfg).expect("valid");
    let mut buf = SignalBuffer::default();
    let stats = solver::simulate(&model, &mut buf).expect("runs");
    let from = buf.index_at(cfg.sim.steady_start_s);
    Run {
        buf,
        from,
        power: stats.power.expect("exact-split keeps a ledger"),
        fs: cfg.sim.output_rate_hz,
    }
}

/// Features of `signals` with the TSA on gear `gear`'s angle.
fn features(r: &Run, gear: &str, teeth: u32, signals: &[&str]) -> Vec<(String, f64)> {
    let refs: Vec<SignalRef> = signals
        .iter()
        .map(|n| SignalRef { name: n, unit: "", samples: &r.buf.get(n).unwrap()[r.from..] })
        .collect();
    let angle = &r.buf.get(&format!("{gear}_phi")).unwrap()[r.from..];
    let tachos = [TachoRef { name: "faulty", angle_rad: angle, teeth, indexed: true }];
    let mean = |n: &str| {
        let w = &r.buf.get(n).unwrap()[r.from..];
        w.iter().sum::<f64>() / w.len() as f64 / (2.0 * std::f64::consts::PI)
    };
    let meshes = [gearsim_core::features::MeshRef {
        name: "mesh1".into(),
        driving_teeth: 30,
        driven_teeth: 20,
        driving_shaft_hz: mean("gear1_omega"),
        driven_shaft_hz: mean("gear2_omega"),
        driving_gear: "gear1".into(),
        driven_gear: "gear2".into(),
    }];
    let case =
        CaseSignals { sample_rate_hz: r.fs, signals: &refs, meshes: &meshes, tachos: &tachos };
    let mut ex =
        FeatureExtractor::new(FeatureSettings { signals: vec!["*".into()], ..Default::default() })
            .unwrap();
    ex.extract(&case).unwrap().into_iter().map(|f| (f.name, f.value)).collect()
}

fn get(f: &[(String, f64)], name: &str) -> f64 {
    f.iter().find(|(n, _)| n == name).map(|(_, v)| *v).unwrap_or(f64::NAN)
}

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let load = args.first().copied().unwrap_or(50.0);
    let t_end = args.get(1).copied().unwrap_or(3.0);
    let base = |gear: &str, d: f64, dt: f64| {
        let mut c = presets::rig();
        // Ideal gears: the numbers of docs/model.md's rig section were measured without
        // the preset's manufacturing scatter.
        c.scatter = None;
        c.load.torque_n_m = load;
        c.defects[0].gear = gear.into();
        c.defects[0].size = Some(d);
        c.sim.t_end_s = t_end;
        c.sim.dt_s = dt;
        c.sim.output_rate_hz = 100_000.0;
        c
    };
    let sigs = ["mesh1_te", "gear1_alpha", "gear2_alpha", "mesh1_force"];
    println!("rig, load {load} N m, {t_end} s, steady from 0.5 s");
    for (gear, teeth) in [("gear1", 30), ("gear2", 20)] {
        println!("\ndefect on tooth 1 of {gear}; TSA on {gear}");
        println!(
            "{:<6} {:>10} {:>10} | {:<12} {:>8} {:>8} {:>8} {:>8} {:>10}",
            "D", "residual", "eff %", "signal", "ER", "FM0", "FM4", "NA4", "GMF-f_g"
        );
        for d in [0.0, 0.2, 0.5, 0.8] {
            let r = run(&base(gear, d, 10e-6));
            let f = features(&r, gear, teeth, &sigs);
            for (i, s) in sigs.iter().enumerate() {
                let side = if gear == "gear1" { "lsb_driving" } else { "lsb_driven" };
                let lead = if i == 0 {
                    format!(
                        "{d:<6} {:>10.3} {:>10.3}",
                        r.power.residual_w,
                        100.0 * r.power.efficiency()
                    )
                } else {
                    format!("{:<6} {:>10} {:>10}", "", "", "")
                };
                println!(
                    "{lead} | {s:<12} {:>8.4} {:>8.3} {:>8.3} {:>8.3} {:>10.4e}",
                    get(&f, &format!("{s}__er")),
                    get(&f, &format!("{s}__fm0")),
                    get(&f, &format!("{s}__fm4")),
                    get(&f, &format!("{s}__na4")),
                    get(&f, &format!("{s}__mesh1_h1_{side}")),
                );
            }
        }
    }
    println!("\nhealthy, dt 10 us vs 5 us");
    let (a, b) = (run(&base("gear1", 0.0, 10e-6)), run(&base("gear1", 0.0, 5e-6)));
    let (fa, fb) = (features(&a, "gear1", 30, &sigs), features(&b, "gear1", 30, &sigs));
    for name in [
        "mesh1_te__std",
        "mesh1_te__mesh1_h1_amp",
        "mesh1_te__mesh1_h1_lsb_driving",
        "mesh1_te__mesh1_h1_usb_driving",
        "mesh1_te__mesh1_h1_lsb_driven",
        "mesh1_te__mesh1_h1_usb_driven",
        "mesh1_force__fm4",
        "mesh1_force__kurtosis",
        "mesh1_te__fm4",
        "gear1_alpha__rms",
    ] {
        let (x, y) = (get(&fa, name), get(&fb, name));
        println!("{name:<34} {x:>12.5e} {y:>12.5e} {:>+8.2} %", 100.0 * (x - y) / y);
    }
    // Lines of the healthy TE spectrum above 1 % of the GMF line that are neither a shaft
    // order of a gear nor a mesh harmonic.
    let fs = a.fs;
    let te = &a.buf.get("mesh1_te").unwrap()[a.from..];
    let spec =
        gearsim_core::features::amplitude_spectrum(te, fs, &FeatureSettings::default()).unwrap();
    let mean_hz = |n: &str| {
        let w = &a.buf.get(n).unwrap()[a.from..];
        w.iter().sum::<f64>() / w.len() as f64 / (2.0 * std::f64::consts::PI)
    };
    let shafts = [mean_hz("gear1_omega"), mean_hz("gear2_omega"), mean_hz("gear4_omega")];
    let gmfs = [30.0 * shafts[0], 30.0 * shafts[1]];
    let gmf_amp = get(&fa, "mesh1_te__mesh1_h1_amp");
    let (mut cand, mut peaks) = (Vec::new(), Vec::new());
    gearsim_core::features::find_peaks(&spec, 64, 5.0, &mut cand, &mut peaks);
    let tol = 3.0 * spec.df_hz;
    let explained = |f: f64| {
        shafts.iter().any(|&s| ((f / s).round() * s - f).abs() < tol)
            || gmfs.iter().any(|&g| ((f / g).round() * g - f).abs() < tol)
    };
    let mut worst = (0.0, 0.0);
    for p in &peaks {
        if p.amplitude > 0.01 * gmf_amp && !explained(p.freq_hz) && p.amplitude > worst.1 {
            worst = (p.freq_hz, p.amplitude);
        }
    }
    let largest_other = peaks
        .iter()
        .filter(|p| !explained(p.freq_hz) && p.freq_hz > 1.0)
        .map(|p| (p.freq_hz, p.amplitude))
        .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    println!(
        "healthy TE: GMF line {gmf_amp:.3e} m; lines above 1 % of it that are no shaft order or mesh harmonic: {}; largest such line {:.1} Hz at {:.2e} of the GMF line",
        if worst.1 > 0.0 {
            format!("{:.1} Hz ({:.2e})", worst.0, worst.1 / gmf_amp)
        } else {
            "none".into()
        },
        largest_other.0,
        largest_other.1 / gmf_amp
    );
    let p = a.power;
    println!(
        "\npower at dt 10 us: input {:.1} W, output {:.1} W, kinetic rate {:.2} W, residual {:.3} W ({:.2e} of input), efficiency {:.3} %",
        p.input_w,
        p.output_w,
        p.kinetic_rate_w,
        p.residual_w,
        p.residual_w / p.input_w,
        100.0 * p.efficiency()
    );
    println!("dissipated: {:?}", p.dissipated_w);
}
