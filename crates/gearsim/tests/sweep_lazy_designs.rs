//! Every design kind in bounded memory (issue 33, item 2), on the real binary: a 1e8-case
//! trajectory dry run under a 200 MB address-space limit, and a 1e14-case trajectory refused
//! under the same limit with the message a grid of 1e14 cases gets. Its time is printed, not
//! asserted (a busy machine doubles it); benches/ is where speed is measured.

mod sweep_common;

use std::path::Path;
use std::process::{Command, Output};
use std::time::Instant;

use sweep_common::*;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// 200 MB, as `ulimit -v` counts (KiB).
const LIMIT_KIB: u64 = 200_000_000 / 1024;

/// Runs `gearsim ARGS` with its address space limited to 200 MB (`ulimit -v` in a shell, so no
/// extra tool is needed).
fn limited(args: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {LIMIT_KIB} && exec \"$0\" \"$@\""))
        .arg(bin())
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .expect("run gearsim under ulimit")
}

/// A trajectory of `units` units through `steps` steps on the paper box (its unit number is the
/// random load's seed, which the paper preset has once `load.random` is set).
fn trajectory_spec(units: u64, steps: u64) -> String {
    format!(
        "{}[[design]]\nkind = \"trajectory\"\nunits = {{ range = [1, {units}] }}\nunit_path = \"load.random.seed\"\naxes.defect_size = {{ linspace = [0.0, 0.9, {steps}] }}\n",
        head(0.02).replace(
            "preset = \"paper\"\n",
            "preset = \"paper\"\nset = { \"load.random\" = { rms_n_m = 2.0, band_hz = [1.0, 20.0] } }\n"
        )
    )
}

#[test]
fn trajectory_dry_runs_hold_in_200_mb_and_1e14_cases_are_refused_like_a_grid() {
    let d = scratch("traj-huge");
    let spec = write_spec(&d, "t8.toml", &trajectory_spec(10_000, 10_000));
    let t0 = Instant::now();
    let o = limited(&["sweep", s(&spec), "--dry-run", "--threads", "2"]);
    let secs = t0.elapsed().as_secs_f64();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}\n{out}", String::from_utf8_lossy(&o.stderr));
    for w in [": 100000000 cases", "case      0", "estimate:", "nothing written"] {
        assert!(out.contains(w), "`{w}` missing in:\n{out}");
    }
    eprintln!("1e8-case trajectory dry run under ulimit -v {LIMIT_KIB}: {secs:.1} s\n{out}");
    let peak = out.split("peak memory of this process: ").nth(1).expect("peak memory line");
    let mb: f64 = peak.split(' ').next().unwrap().parse().expect(peak);
    assert!(peak.contains(" MB") && mb < 200.0, "peak memory {peak}");

    // 1e14 cases: refused from the counts, before a value is made, as a grid is.
    let t14 = write_spec(&d, "t14.toml", &trajectory_spec(10_000_000, 10_000_000));
    let g14 = write_spec(
        &d,
        "g14.toml",
        &format!(
            "{}[[design]]\nkind = \"grid\"\naxes.defect_tooth = {{ range = [1, 10000000] }}\naxes.defect_size = {{ linspace = [0.0, 0.9, 10000000] }}\n",
            head(0.02)
        ),
    );
    let mut messages = Vec::new();
    for spec in [&t14, &g14] {
        let o = limited(&["sweep", s(spec), "--dry-run"]);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("the spec expands to more than 100000000 cases"), "{err}");
        // The same message but for the file name and the block's position.
        messages.push(err.split("`design`").nth(1).unwrap_or("").to_string());
    }
    assert_eq!(messages[0], messages[1]);
    let _ = std::fs::remove_dir_all(&d);
}
