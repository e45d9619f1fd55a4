//! The `disturbance_csv` target: see `shared/disturbance_csv.rs` (also replayed by
//! crates/scenario/tests/fuzz_corpus.rs over the committed corpus).
#![no_main]

include!("shared/disturbance_csv.rs");

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = check_csv(data);
});
