//! Fuzz target: a TOML scene loaded as a scene.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = tvr_scene::Scene::load(&tvr_fuzz::as_file("x.toml", data));
});
