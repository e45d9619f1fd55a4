//! The committed libFuzzer corpus of the `urdf` target (`fuzz/corpus/urdf/`) replayed
//! through the very function the fuzz target calls (`fuzz/fuzz_targets/shared/urdf.rs`,
//! included verbatim): no input panics the loader or the dynamics of what loads, and
//! every rejection is a `UrdfError` whose message names the source and the fault.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

include!("../../../../fuzz/fuzz_targets/shared/urdf.rs");

/// Replay at most this many files (sorted by name), so that the test stays a few
/// seconds in the dev profile however the corpus grows.
const MAX_FILES: usize = 4000;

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

#[test]
fn the_urdf_fuzz_corpus_replays_without_a_panic_and_every_rejection_names_its_source() {
    let files = corpus("../../fuzz/corpus/urdf");
    // The seeds alone are 50 files (robots, test URDFs, the malformed corpus).
    assert!(files.len() >= 50, "only {} corpus files", files.len());
    let (mut loaded, mut rejected, mut with_line, mut not_text) = (0, 0, 0, 0);
    for f in &files {
        let data = std::fs::read(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        match std::panic::catch_unwind(|| check_urdf(&data)) {
            Ok(UrdfVerdict::Loaded(_)) => loaded += 1,
            Ok(UrdfVerdict::Rejected { has_line, .. }) => {
                rejected += 1;
                with_line += usize::from(has_line);
            }
            Ok(UrdfVerdict::NotText) => not_text += 1,
            Err(_) => panic!("{} panicked (see the message above)", f.display()),
        }
    }
    println!(
        "{} files: {loaded} load, {rejected} rejected ({with_line} with a line), {not_text} not UTF-8",
        files.len()
    );
    // The seeds include the three robots and three valid test URDFs, and the 45
    // malformed files: both outcomes must occur, or the replay tests nothing.
    assert!(loaded >= 6, "{loaded} loaded");
    assert!(rejected >= 45, "{rejected} rejected");
}

#[test]
fn the_fuzz_regression_inputs_give_their_specific_error() {
    // Inputs the fuzzer found (kept in tests/malformed/fuzz-*.urdf with their
    // expected error in malformed_urdf.rs) also pass the fuzz target's contract.
    for f in corpus("tests/malformed") {
        let data = std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        match check_urdf(&data) {
            UrdfVerdict::Rejected { .. } => {}
            other => panic!("{}: expected a rejection, got {other:?}", f.display()),
        }
    }
}
