//! The command line as a shell user meets it: a closed stdout (`gearsim preset paper | head -1`,
//! `... | true`) ends a command quietly with exit code 0, for every command that prints.

mod sweep_common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use sweep_common::*;

/// Runs `gearsim ARGS` with its stdout read end closed before it writes (`| true`), or after
/// the first line (`| head -1`); returns the exit code and stderr.
fn with_closed_stdout(args: &[&str], read_first_line: bool) -> (Option<i32>, String) {
    let mut child = Command::new(bin())
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn gearsim");
    let stdout = child.stdout.take().expect("piped stdout");
    if read_first_line {
        let mut line = String::new();
        BufReader::new(stdout).read_line(&mut line).expect("first line");
        assert!(!line.is_empty(), "{args:?} printed nothing");
    } else {
        drop(stdout);
    }
    let o = child.wait_with_output().expect("wait");
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn a_closed_stdout_is_not_an_error() {
    let d = scratch("pipes");
    let spec = write_spec(
        &d,
        "p.toml",
        &format!("{}[[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.4]\n", head(0.01)),
    );
    let out = d.join("out");
    let (c, e) = sweep(&spec, &out, &[]);
    assert_eq!(c, 0, "{e}");
    let spec = spec.to_str().unwrap();
    let commands: Vec<Vec<&str>> = vec![
        vec!["preset", "paper"],
        vec!["sweep", spec, "--dry-run"],
        vec!["merge", out.to_str().unwrap()],
        vec!["simulate", "--t-end", "0.01"],
    ];
    for args in &commands {
        for first_line in [false, true] {
            let (code, stderr) = with_closed_stdout(args, first_line);
            let how = if first_line { "| head -1" } else { "| true" };
            assert_eq!(code, Some(0), "gearsim {} {how}: {stderr}", args.join(" "));
            assert!(
                !stderr.contains("panicked") && !stderr.contains("Broken pipe"),
                "gearsim {} {how}: {stderr}",
                args.join(" ")
            );
        }
    }
    // Through a real shell pipeline, as the issue reports it.
    for tail in ["true", "head -1"] {
        let o = Command::new("bash")
            .arg("-c")
            .arg(format!("set -o pipefail; \"{}\" preset paper | {tail}", bin()))
            .output()
            .expect("bash");
        assert!(o.status.success(), "preset | {tail}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(o.stderr.is_empty(), "preset | {tail}: {}", String::from_utf8_lossy(&o.stderr));
    }
    let _ = std::fs::remove_dir_all(&d);
}
