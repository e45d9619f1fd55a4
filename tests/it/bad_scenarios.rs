//! The bad-scenario corpus (`crates/scenario/tests/bad/*.toml`) through the real binaries:
//! `sim-loop FILE` and `feasible check FILE` each exit 2 with one line on stderr that
//! names the file, and nothing ever panics.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::common::*;

const CAP: Duration = Duration::from_secs(60);

fn corpus() -> Vec<PathBuf> {
    let files = tomls_under(&repo().join("crates/scenario/tests/bad"));
    // A corpus of at least 15 files, so that every kind of fault is covered.
    assert!(files.len() >= 15, "only {} bad scenarios", files.len());
    files
}

/// Checks one outcome against the bad-input contract; returns a complaint or `None`.
fn complaint(program: &str, file: &Path, out: &Outcome, one_line: bool) -> Option<String> {
    let name = file.file_name()?.to_string_lossy().into_owned();
    let mut faults = Vec::new();
    if out.stderr.contains("panicked") || out.stdout.contains("panicked") {
        faults.push("panicked".to_owned());
    }
    if out.code != Some(2) {
        faults.push(format!("exit {:?}, want 2", out.code));
    }
    let lines = out.stderr_lines();
    if one_line && lines.len() != 1 {
        faults.push(format!("{} stderr lines, want 1", lines.len()));
    }
    // `feasible check` reports every error of a file, one line each: each names the file.
    if lines.is_empty() || !lines.iter().all(|l| l.contains(&name)) {
        faults.push("not every stderr line names the file".to_owned());
    }
    (!faults.is_empty()).then(|| {
        format!(
            "{program} {name}: {}\n    stderr: {}",
            faults.join("; "),
            out.stderr.trim().replace('\n', "\n            ")
        )
    })
}

fn run_corpus(program: &str, prefix: &[&str], one_line: bool) {
    let files = corpus();
    let mut bad = Vec::new();
    for f in &files {
        let mut args = prefix.to_vec();
        let path = f.to_str().expect("utf-8 path");
        args.push(path);
        let out = run_capped(program, &args, &repo(), CAP);
        if let Some(c) = complaint(program, f, &out, one_line) {
            bad.push(c);
        }
    }
    assert!(
        bad.is_empty(),
        "{} of {} files break the contract:\n{}",
        bad.len(),
        files.len(),
        bad.join("\n")
    );
}

#[test]
fn feasible_check_rejects_every_bad_scenario_naming_the_file_and_exit_2() {
    run_corpus(FEASIBLE, &["check"], false);
}

#[test]
fn sim_loop_rejects_every_bad_scenario_with_one_line_and_exit_2() {
    run_corpus(SIM_LOOP, &[], true);
}

#[test]
fn feasible_check_accepts_every_shipped_scenario() {
    // The other side of the contract: the files `scenarios_e2e` runs are valid (exit 0).
    let files = tomls_under(&repo().join("scenarios"));
    assert!(files.len() >= 8, "{files:?}");
    let mut args = vec!["check"];
    args.extend(files.iter().map(|f| f.to_str().expect("utf-8 path")));
    let out = run_capped(FEASIBLE, &args, &repo(), CAP);
    assert_eq!(out.code, Some(0), "{}", out.describe());
    assert!(!out.stderr.contains("panicked"));
    assert!(
        out.stdout
            .contains(&format!("{} file(s) checked, 0 with errors", files.len())),
        "{}",
        out.stdout
    );
}

#[test]
fn missing_scenario_file_is_bad_input_for_both_binaries() {
    let missing = repo().join("scenarios/no_such_scenario.toml");
    let path = missing.to_str().expect("utf-8 path");
    for (program, args) in [(SIM_LOOP, vec![path]), (FEASIBLE, vec!["check", path])] {
        let out = run_capped(program, &args, &repo(), CAP);
        if let Some(c) = complaint(program, &missing, &out, true) {
            panic!("{c}");
        }
    }
}

/// (bad CSV disturbance file under crates/scenario/tests/bad/csv/, the `file:line`
/// the one stderr line must name; the scenario `csv_<stem>.toml` references it).
const BAD_CSVS: &[(&str, &str)] = &[
    ("wrong_column_count", "wrong_column_count.csv:3:"),
    ("non_numeric", "non_numeric.csv:3:"),
    ("nan_value", "nan_value.csv:2:"),
    ("infinite_time", "infinite_time.csv:2:"),
    ("time_not_increasing", "time_not_increasing.csv:4:"),
    ("duplicate_time", "duplicate_time.csv:2:"),
    ("empty", "empty.csv:1:"),
    ("header_only", "header_only.csv:1:"),
    ("missing_value", "missing_value.csv:3:"),
    ("header_after_data", "header_after_data.csv:2:"),
    ("exceeds_bound", "exceeds_bound.csv:4:"),
    ("not_utf8", "not_utf8.csv: cannot read"),
];

#[test]
fn bad_csv_disturbance_files_exit_2_naming_the_csv_line_through_both_binaries() {
    let dir = repo().join("crates/scenario/tests/bad/csv");
    let mut bad = Vec::new();
    for &(stem, place) in BAD_CSVS {
        let toml = dir.join(format!("csv_{stem}.toml"));
        let path = toml.to_str().expect("utf-8 path");
        for (program, args) in [(SIM_LOOP, vec![path]), (FEASIBLE, vec!["check", path])] {
            let out = run_capped(program, &args, &repo(), CAP);
            let mut faults: Vec<String> =
                complaint(program, &toml, &out, true).into_iter().collect();
            if !out.stderr.contains(place) {
                faults.push(format!("stderr does not name `{place}`"));
            }
            if !faults.is_empty() {
                bad.push(format!(
                    "{stem}: {}\n    {}",
                    faults.join("; "),
                    out.stderr.trim()
                ));
            }
        }
    }
    assert!(bad.is_empty(), "\n{}", bad.join("\n"));
}
