//! libFuzzer target: the scenario parser and validator never panic, and what they accept validates.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(s) = interfaces::scenario::Scenario::from_toml_str(text, "fuzz.toml") {
            assert!(s.validate().is_ok());
        }
    }
});
