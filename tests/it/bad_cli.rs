//! Bad command lines for every binary and subcommand (bad input everywhere):
//! each exits 2 with exactly one line on stderr that names the fault (the flag, the
//! value or the file), and nothing panics. Table-driven: one row per case.

use std::time::Duration;

use crate::common::*;

/// Generous: every case fails while parsing its input, before any run starts.
const CAP: Duration = Duration::from_secs(60);

/// (program, arguments, a substring the one stderr line must contain).
/// `{tmp}` is replaced by a scratch directory for output paths.
const CASES: &[(&str, &[&str], &str)] = &[
    // sim-loop
    ("sim-loop", &["--bogus"], "--bogus"),
    ("sim-loop", &["--duration", "-1"], "--duration"),
    ("sim-loop", &["--lock", "x="], "--lock"),
    (
        "sim-loop",
        &["scenarios/planar2-reach.toml", "scenarios/arm3/reach.toml"],
        "arm3/reach.toml",
    ),
    (
        "sim-loop",
        &["no-such-scenario.toml"],
        "no-such-scenario.toml",
    ),
    ("sim-loop", &["scenarios"], "scenarios"),
    ("sim-loop", &["robots/arm7.urdf"], "arm7.urdf"),
    (
        "sim-loop",
        &["scenarios/planar2-reach.toml", "--record"],
        "--record",
    ),
    ("sim-loop", &["--role", "plant"], "--run-id"),
    ("sim-loop", &["--role", "bogus", "--run-id", "x"], "bogus"),
    // feasible (top level)
    ("feasible", &[], "subcommand"),
    ("feasible", &["bogus"], "bogus"),
    ("feasible", &["--bogus"], "--bogus"),
    // feasible inspect
    ("feasible", &["inspect"], "URDF"),
    ("feasible", &["inspect", "missing.urdf"], "missing.urdf"),
    (
        "feasible",
        &["inspect", "scenarios/planar2-reach.toml"],
        "planar2-reach.toml",
    ),
    (
        "feasible",
        &["inspect", "robots/planar2.urdf", "--lock", "x="],
        "--lock",
    ),
    (
        "feasible",
        &["inspect", "robots/planar2.urdf", "--lock", "=1"],
        "--lock",
    ),
    (
        "feasible",
        &["inspect", "robots/planar2.urdf", "--lock", "shoulder"],
        "NAME=VALUE",
    ),
    (
        "feasible",
        &["inspect", "robots/planar2.urdf", "--lock", "shoulder=nan"],
        "not finite",
    ),
    (
        "feasible",
        &[
            "inspect",
            "robots/planar2.urdf",
            "--lock",
            "no_such_joint=0.1",
        ],
        "no_such_joint",
    ),
    (
        "feasible",
        &["inspect", "robots/planar2.urdf", "--q", "1,abc"],
        "--q",
    ),
    (
        "feasible",
        &["inspect", "robots/planar2.urdf", "--q", "1,2,3"],
        "q",
    ),
    (
        "feasible",
        &["inspect", "robots/planar2.urdf", "--qd", "inf,0"],
        "--qd",
    ),
    (
        "feasible",
        &["inspect", "robots/planar2.urdf", "--linearize"],
        "--dt",
    ),
    (
        "feasible",
        &["inspect", "robots/planar2.urdf", "--linearize", "--dt", "0"],
        "--dt",
    ),
    // clap reads `-1` as a flag here (inspect's --dt does not allow hyphen values).
    (
        "feasible",
        &[
            "inspect",
            "robots/planar2.urdf",
            "--linearize",
            "--dt",
            "-1",
        ],
        "'-1'",
    ),
    // feasible check
    ("feasible", &["check"], "FILES"),
    ("feasible", &["check", "no-such.toml"], "no-such.toml"),
    (
        "feasible",
        &["check", "--bogus", "scenarios/planar2-reach.toml"],
        "--bogus",
    ),
    // feasible qp (bad instances: tests/qp_cli.rs)
    ("feasible", &["qp"], "INSTANCE"),
    ("feasible", &["qp", "no-such.json"], "no-such.json"),
    (
        "feasible",
        &["qp", "no-such.json", "--solver", "bogus"],
        "bogus",
    ),
    // feasible terminal-set
    ("feasible", &["terminal-set"], "--paper"),
    (
        "feasible",
        &["terminal-set", "--paper", "example9"],
        "example9",
    ),
    (
        "feasible",
        &["terminal-set", "no-such.toml"],
        "no-such.toml",
    ),
    (
        "feasible",
        &["terminal-set", "robots/arm7.urdf"],
        "arm7.urdf",
    ),
    // feasible plot
    (
        "feasible",
        &["plot", "README.md", "-o", "{tmp}/fig.png"],
        "README.md",
    ),
    (
        "feasible",
        &["plot", "robots/arm7.urdf", "-o", "{tmp}/fig.png"],
        "arm7.urdf",
    ),
    (
        "feasible",
        &["plot", "no-such.jsonl", "-o", "{tmp}/fig.png"],
        "no-such.jsonl",
    ),
    (
        "feasible",
        &["plot", "no-such.rrd", "-o", "{tmp}/fig.png"],
        "no-such.rrd",
    ),
    ("feasible", &["plot", "no-such.jsonl"], "--output"),
    ("feasible", &["plot", "-o", "{tmp}/fig.png"], "TRACE"),
    (
        "feasible",
        &["plot", "x.jsonl", "-o", "{tmp}/f.png", "--x-bound", "abc"],
        "--x-bound",
    ),
    (
        "feasible",
        &[
            "plot",
            "x.jsonl",
            "-o",
            "{tmp}/f.png",
            "--terminal-marks",
            "bogus",
        ],
        "--terminal-marks",
    ),
    (
        "feasible",
        &["plot", "x.jsonl", "-o", "{tmp}/f.png", "--width", "abc"],
        "--width",
    ),
    (
        "feasible",
        &["plot", "--campaign", "no-such.json", "-o", "{tmp}/f.png"],
        "no-such.json",
    ),
    (
        "feasible",
        &["plot", "--campaign", "README.md", "-o", "{tmp}/f.png"],
        "README.md",
    ),
    (
        "feasible",
        &[
            "plot",
            "x.jsonl",
            "--campaign",
            "y.json",
            "-o",
            "{tmp}/f.png",
        ],
        "--campaign",
    ),
    // feasible bench
    (
        "feasible",
        &["bench", "--robots", "no-such-dir"],
        "no-such-dir",
    ),
    ("feasible", &["bench", "--bogus"], "--bogus"),
];

#[test]
fn every_bad_command_line_exits_2_with_one_line_naming_the_fault() {
    let tmp = scratch("bad-cli");
    let tmp = tmp.to_str().expect("utf-8 scratch path");
    let mut bad = Vec::new();
    for &(program, args, needle) in CASES {
        let exe = match program {
            "sim-loop" => SIM_LOOP,
            _ => FEASIBLE,
        };
        let args: Vec<String> = args.iter().map(|a| a.replace("{tmp}", tmp)).collect();
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = run_capped(exe, &argv, &repo(), CAP);
        let lines = out.stderr_lines();
        let mut faults = Vec::new();
        if out.stderr.contains("panicked") || out.stdout.contains("panicked") {
            faults.push("panicked".to_owned());
        }
        if out.code != Some(2) {
            faults.push(format!("exit {:?}, want 2", out.code));
        }
        if lines.len() != 1 {
            faults.push(format!("{} stderr lines, want 1", lines.len()));
        }
        if !lines.iter().any(|l| l.contains(needle)) {
            faults.push(format!("stderr does not mention `{needle}`"));
        }
        // `feasible check FILE...` reports one `error  FILE: ...` line per file instead.
        let per_file = argv.first() == Some(&"check");
        let prefixed = |l: &str| {
            l.starts_with(&format!("{program}: ")) || (per_file && l.starts_with("error "))
        };
        if !lines.iter().all(|l| prefixed(l)) {
            faults.push(format!("stderr line not prefixed `{program}: `"));
        }
        if !faults.is_empty() {
            bad.push(format!(
                "{program} {}: {}\n    stderr: {}",
                argv.join(" "),
                faults.join("; "),
                out.stderr.trim().replace('\n', "\n            ")
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "{} of {} bad command lines break the contract:\n{}",
        bad.len(),
        CASES.len(),
        bad.join("\n")
    );
    // No case may have written its figure.
    assert!(!std::path::Path::new(tmp).join("fig.png").exists());
}

#[test]
fn help_and_version_are_not_errors() {
    // The other side: --help and --version print to stdout and exit 0.
    for (exe, args) in [
        (SIM_LOOP, &["--help"][..]),
        (SIM_LOOP, &["--version"][..]),
        (FEASIBLE, &["--help"][..]),
        (FEASIBLE, &["inspect", "--help"][..]),
        (FEASIBLE, &["plot", "--help"][..]),
    ] {
        let out = run_capped(exe, args, &repo(), CAP);
        assert_eq!(out.code, Some(0), "{exe} {args:?}: {}", out.describe());
        assert!(
            !out.stdout.trim().is_empty(),
            "{exe} {args:?}: empty stdout"
        );
    }
}
