//! The `scenario` target: see `shared/scenario.rs` (also replayed by
//! crates/scenario/tests/fuzz_corpus.rs over the committed corpus).
#![no_main]

/// The repository root, relative to this package's manifest directory.
const SCENARIO_REPO_ROOT: &str = "..";

include!("shared/scenario.rs");

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = check_scenario(data);
});
