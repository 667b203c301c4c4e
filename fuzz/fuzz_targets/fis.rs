//! `.fis` (MATLAB / fuzzylite) engine files, compiled and evaluated once at
//! the middle of every input range, as `itire fuzzy eval` loads them; and
//! the reader's plain-rule scanner gives what the general rule reader gives
//! (the same engine or the same error).
#![no_main]
use itire::estimator::fuzzy::fis;
use itire_fuzz::{Needs, check, text};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.fis");
    if let Ok(t) = text(path, data) {
        // Debug text: NaN defaults compare equal, numbers are exact.
        let fast = fis::parse(&t, path).map(|d| format!("{d:?}")).map_err(|e| e.to_string());
        let reference = fis::parse_reference(&t, path).map(|d| format!("{d:?}")).map_err(|e| e.to_string());
        assert!(
            fast == reference,
            "the plain-rule scanner and the general reader differ: {fast:?} / {reference:?}"
        );
    }
    let parsed = text(path, data).and_then(|t| Ok(fis::parse(&t, path)?));
    if let Some(def) = check(parsed, |f| f == path, Needs::File) {
        itire_fuzz::engine::compile_and_eval(def, path);
    }
});
