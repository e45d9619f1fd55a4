//! The `urdf` target: see `shared/urdf.rs` (also replayed by
//! crates/model/tests/fuzz_corpus.rs over the committed corpus).
#![no_main]

include!("shared/urdf.rs");

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = check_urdf(data);
});
