//! Fuzz target: a `x.vti` file read as `tvr render` reads it.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    tvr_fuzz::read_volume_file("x.vti", data);
});
