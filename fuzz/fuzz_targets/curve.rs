//! Fuzz target: a `.curve` file read as `L` and the configs read it.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = tvr_transfer::Curve::read(&tvr_fuzz::as_file("x.curve", data));
});
