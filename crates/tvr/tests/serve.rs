//! `tvr serve` ends within 2 s of SIGTERM even while a long frame is being
//! rendered (it used to finish the frame first: minutes at the largest
//! settings the page accepts).

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn sigterm_ends_the_server_within_2_s_mid_frame() {
    // The settings the issue found: the start frame takes minutes (8192
    // slices, a 4096² light buffer blurred by scattering 10 each slice).
    let mut child = Command::new(env!("CARGO_BIN_EXE_tvr"))
        .args([
            "serve",
            "synthetic:41x41x41",
            "--port",
            "0",
            "--slices",
            "8192",
            "--shadow-res",
            "4096",
            "--scattering",
            "10",
            "--backend",
            "cpu",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.starts_with("http://"), "no URL: {line:?}");
    // The start view's frame is now being rendered.
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the server ended early"
    );
    let t = Instant::now();
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("still running 10 s after SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let took = t.elapsed();
    assert!(
        took < Duration::from_secs(2),
        "ended {took:?} after SIGTERM"
    );
    assert_eq!(status.code(), Some(0));
}
