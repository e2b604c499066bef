//! Fuzz target: a WebSocket text message as the viewer's server decodes it.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = tvr_server::protocol::parse_command(text);
    }
});
