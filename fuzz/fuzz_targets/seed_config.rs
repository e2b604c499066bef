//! Fuzz target: a seed config (9 lines) loaded as a scene.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = tvr_scene::Scene::load(&tvr_fuzz::as_file("x.cfg", data));
});
