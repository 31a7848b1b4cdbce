//! Fuzz target: any text as a scene (the property is in check.rs).
#![no_main]

#[path = "check.rs"]
mod check;

libfuzzer_sys::fuzz_target!(|data: &[u8]| check::check(data));
