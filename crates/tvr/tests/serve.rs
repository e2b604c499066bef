//! `tvr serve` ends within 2 s of SIGTERM even while a long frame is being
//! rendered (it used to finish the frame first: minutes at the largest
//! settings the page accepts), in one process and under `mpirun`.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The settings the issue found: a viewer's first frame takes minutes
/// (8192 slices, a 4096² light buffer blurred by scattering 10 each slice).
const HUGE: [&str; 10] = [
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
];

/// Reads the server's URL, then opens a viewer (a WebSocket handshake with
/// the token), which queues its first frame; returns the open socket.
fn open_viewer(child: &mut Child) -> TcpStream {
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.starts_with("http://"), "no URL: {line:?}");
    let rest = line.trim().strip_prefix("http://").unwrap();
    let (host, query) = rest.split_once('/').unwrap();
    let token = query.split("token=").nth(1).unwrap();
    let mut ws = TcpStream::connect(host).unwrap();
    write!(
        ws,
        "GET /ws?token={token} HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
    )
    .unwrap();
    let mut head = [0u8; 12];
    ws.read_exact(&mut head).unwrap();
    assert_eq!(&head, b"HTTP/1.1 101", "the upgrade was refused");
    ws
}

/// Runs `cmd` (a `tvr` or `mpirun` command line so far) as `tvr serve
/// VOLUME` at the huge settings, opens a viewer and waits until its first
/// frame is being rendered; returns the process and the viewer's socket.
fn serving(mut cmd: Command, volume: &str) -> (Child, TcpStream) {
    let mut child = cmd
        .args(["serve", volume])
        .args(HUGE)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let viewer = open_viewer(&mut child);
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the server ended early"
    );
    (child, viewer)
}

/// Sends `signal` (`TERM`, `INT`) to `child` and waits for it to end: how
/// long it took and its exit code.
fn terminate(child: &mut Child, signal: &str) -> (Duration, Option<i32>) {
    let t = Instant::now();
    let st = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return (t.elapsed(), s.code());
        }
        if t.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("still running 10 s after SIG{signal}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn sigterm_and_sigint_end_the_server_within_2_s_mid_frame() {
    for signal in ["TERM", "INT"] {
        let tvr = Command::new(env!("CARGO_BIN_EXE_tvr"));
        let (mut child, _viewer) = serving(tvr, "synthetic:41x41x41");
        let (took, code) = terminate(&mut child, signal);
        assert!(
            took < Duration::from_secs(2),
            "ended {took:?} after SIG{signal}"
        );
        assert_eq!(code, Some(0), "SIG{signal}");
    }
}

/// The ranks of the mpirun test still running: processes whose command
/// line names the test's own volume, but for mpirun (`launcher`).
fn ranks_left(launcher: u32) -> usize {
    let o = Command::new("pgrep")
        .args(["-f", "tvr serve synthetic:40x41x42 --port"])
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter(|p| p.trim() != launcher.to_string())
        .count()
}

/// Under `mpirun -np 2`, SIGTERM to the launcher ends every rank within
/// 2 s, mid-frame (mpirun passes the signal on, then kills after its
/// `odls_base_sigkill_timeout`, 1 s); mpirun itself then takes its own
/// time to tear down (1.7 s here on a loaded host), bounded at 5 s.
#[test]
fn sigterm_ends_the_server_under_mpirun_within_2_s_mid_frame() {
    // Whatever fails below, no rank outlives the test.
    struct Reap;
    impl Drop for Reap {
        fn drop(&mut self) {
            let _ = Command::new("pkill")
                .args(["-KILL", "-f", "synthetic:40x41x42 --port"])
                .status();
        }
    }
    let _reap = Reap;
    let mut mpirun = Command::new("mpirun");
    mpirun
        .args(["-np", "2", "--oversubscribe"])
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .arg(env!("CARGO_BIN_EXE_tvr"));
    // (A volume of its own, for the check that no rank is left.)
    let (mut child, _viewer) = serving(mpirun, "synthetic:40x41x42");
    let pid = child.id();
    assert_eq!(ranks_left(pid), 2, "the two ranks are not running");
    let t = Instant::now();
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    while ranks_left(pid) > 0 {
        assert!(
            t.elapsed() < Duration::from_secs(2),
            "{} rank(s) still running 2 s after SIGTERM",
            ranks_left(pid)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t.elapsed() > Duration::from_secs(5) {
            let _ = child.kill();
            panic!("mpirun still running 5 s after SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
