//! The committed libFuzzer corpora of the `scenario` and `disturbance_csv` targets
//! (`fuzz/corpus/{scenario,disturbance_csv}/`) replayed through the very functions
//! the fuzz targets call (`fuzz/fuzz_targets/shared/*.rs`, included verbatim): no
//! input panics, and every rejection is a typed error whose message names the file
//! and the `line:column` of the fault.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The repository root, relative to this crate's manifest directory.
const SCENARIO_REPO_ROOT: &str = "../..";

include!("../../../../fuzz/fuzz_targets/shared/scenario.rs");
include!("../../../../fuzz/fuzz_targets/shared/disturbance_csv.rs");

/// Replay at most this many files per corpus (sorted by name): scenario validation
/// loads URDFs, and the test must stay a few seconds in the dev profile.
const MAX_FILES: usize = 3000;

fn corpus(dir: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files.truncate(MAX_FILES);
    files
}

fn read(f: &Path) -> Vec<u8> {
    std::fs::read(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()))
}

#[test]
fn the_scenario_fuzz_corpus_replays_without_a_panic_and_every_rejection_is_located() {
    let files = corpus("../../fuzz/corpus/scenario");
    // The seeds alone: 16 shipped scenarios and 42 bad ones.
    assert!(files.len() >= 50, "only {} corpus files", files.len());
    let (mut accepted, mut rejected, mut not_text) = (0, 0, 0);
    for f in &files {
        let data = read(f);
        match std::panic::catch_unwind(|| check_scenario(&data)) {
            Ok(ScenarioVerdict::Accepted) => accepted += 1,
            Ok(ScenarioVerdict::Rejected(_)) => rejected += 1,
            Ok(ScenarioVerdict::NotText) => not_text += 1,
            Err(_) => panic!("{} panicked (see the message above)", f.display()),
        }
    }
    println!(
        "{} files: {accepted} accepted, {rejected} rejected, {not_text} not UTF-8",
        files.len()
    );
    // Both outcomes occur (the shipped scenarios are valid, the bad ones are not).
    assert!(accepted >= 10, "{accepted} accepted");
    assert!(rejected >= 40, "{rejected} rejected");
}

#[test]
fn the_csv_fuzz_corpus_replays_without_a_panic_and_every_rejection_is_located() {
    let files = corpus("../../fuzz/corpus/disturbance_csv");
    assert!(files.len() >= 5, "only {} corpus files", files.len());
    let (mut accepted, mut rejected, mut not_text) = (0, 0, 0);
    for f in &files {
        let data = read(f);
        match std::panic::catch_unwind(|| check_csv(&data)) {
            Ok(CsvVerdict::Accepted(_)) => accepted += 1,
            Ok(CsvVerdict::Rejected(_)) => rejected += 1,
            Ok(CsvVerdict::NotText) => not_text += 1,
            Err(_) => panic!("{} panicked (see the message above)", f.display()),
        }
    }
    println!(
        "{} files: {accepted} accepted, {rejected} rejected, {not_text} not UTF-8",
        files.len()
    );
    assert!(
        accepted >= 2 && rejected >= 3,
        "{accepted} accepted, {rejected} rejected"
    );
}

#[test]
fn the_bad_csv_files_are_rejected_by_the_fuzz_contract_too() {
    // tests/bad/csv/*.csv all break the format except exceeds_bound.csv (a
    // well-formed sequence above its scenario's declared bound) and not_utf8.csv.
    for f in corpus("tests/bad/csv") {
        if f.extension().is_none_or(|e| e != "csv") {
            continue;
        }
        let name = f.file_name().map(|n| n.to_string_lossy().into_owned());
        let verdict = check_csv(&read(&f));
        match name.as_deref() {
            Some("exceeds_bound.csv") => assert_eq!(verdict, CsvVerdict::Accepted(4)),
            Some("not_utf8.csv") => assert_eq!(verdict, CsvVerdict::NotText),
            _ => assert!(
                matches!(verdict, CsvVerdict::Rejected(_)),
                "{}: {verdict:?}",
                f.display()
            ),
        }
    }
}
