// The body of the `disturbance_csv` fuzz target, shared verbatim (via `include!`)
// with crates/scenario/tests/fuzz_corpus.rs, which replays the committed corpus.

/// What one input did.
#[derive(Debug, Clone, PartialEq)]
pub enum CsvVerdict {
    /// Not UTF-8: never reaches the parser.
    NotText,
    /// Parsed into this many rows.
    Accepted(usize),
    /// Rejected with this message.
    Rejected(String),
}

/// bytes -> UTF-8 -> `feasible_plant::spec::parse_csv_sequence` (the reader of
/// `kind = "csv"` disturbance files). Panics only when a contract is broken: a panic
/// in the parser; an accepted sequence whose times are not strictly increasing and
/// finite, whose values are not finite, or whose row lines are not increasing file
/// lines; a rejection that does not read `fuzz.csv:LINE:COLUMN: fault`.
pub fn check_csv(data: &[u8]) -> CsvVerdict {
    let Ok(text) = std::str::from_utf8(data) else {
        return CsvVerdict::NotText;
    };
    match feasible_plant::spec::parse_csv_sequence(text, std::path::Path::new("fuzz.csv")) {
        Ok(seq) => {
            let n = seq.times_s.len();
            assert!(n > 0 && seq.values.len() == n && seq.lines.len() == n);
            assert!(seq.times_s.windows(2).all(|w| w[0] < w[1]));
            assert!(seq.lines.windows(2).all(|w| w[0] < w[1]));
            assert!(
                seq.lines
                    .iter()
                    .all(|&l| l >= 1 && l <= text.lines().count())
            );
            assert!(seq.times_s.iter().chain(&seq.values).all(|v| v.is_finite()));
            CsvVerdict::Accepted(n)
        }
        Err(e) => {
            let message = e.to_string();
            let mut parts = message.splitn(4, ':');
            let place_ok = parts.next() == Some("fuzz.csv")
                && parts
                    .next()
                    .is_some_and(|l| l.parse::<usize>().is_ok_and(|l| l >= 1))
                && parts
                    .next()
                    .is_some_and(|c| c.parse::<usize>().is_ok_and(|c| c >= 1))
                && parts.next().is_some_and(|f| !f.trim().is_empty());
            assert!(
                place_ok,
                "a rejection must read fuzz.csv:LINE:COLUMN: fault, got {message:?}"
            );
            CsvVerdict::Rejected(message)
        }
    }
}
