// The body of the `scenario` fuzz target, shared verbatim (via `include!`) with
// crates/scenario/tests/fuzz_corpus.rs, which replays the committed corpus through it.

/// What one input did.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioVerdict {
    /// Not UTF-8: never reaches the loader.
    NotText,
    /// Parsed and validated.
    Accepted,
    /// Rejected with this message.
    Rejected(String),
}

/// The scenario file name the input is loaded as: `scenarios/arm7/fuzz.toml` of this
/// repository, so that `../../robots/*.urdf` and `../../fuzz/csv/*.csv` resolve.
pub fn scenario_file() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(SCENARIO_REPO_ROOT)
        .join("scenarios/arm7/fuzz.toml")
}

/// bytes -> UTF-8 -> `feasible_scenario::load_str` (parse and validate). Panics only
/// when a contract is broken: a panic in the library, or a rejection whose message
/// does not name the file with a `line:column` (or the file, for a referenced file
/// that cannot be read).
pub fn check_scenario(data: &[u8]) -> ScenarioVerdict {
    let Ok(text) = std::str::from_utf8(data) else {
        return ScenarioVerdict::NotText;
    };
    match feasible_scenario::load_str(text, scenario_file()) {
        Ok(_) => ScenarioVerdict::Accepted,
        Err(e) => {
            let message = e.to_string();
            assert!(
                message.contains("fuzz.toml:"),
                "a rejection must name the file and the place: {message:?}"
            );
            for inner in e.errors() {
                assert!(
                    inner.location().is_some(),
                    "every error must carry its line:column: {inner}"
                );
            }
            ScenarioVerdict::Rejected(message)
        }
    }
}
