//! The server end to end over real sockets, with a stand-in renderer: the
//! token rule, the hello, frames at both qualities, latest-wins coalescing,
//! the full-quality frame after input stops, save and load, and malformed
//! input ignored.

use futures_util::{SinkExt, StreamExt};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;
use tvr_server::protocol::split_frame_message;
use tvr_server::{
    Backend, CancelHook, Config, CurveStore, FrameHeader, Info, PreviewPolicy, Quality, Rendered,
    Request, Server, View,
};
use tvr_transfer::{Curve, TransferFunction};

/// Renders a flat colour from the azimuth, after `delay`; records requests.
struct Fake {
    delay: Duration,
    log: Arc<Mutex<Vec<Request>>>,
    /// Its cancel switch, which the server's hook sets.
    cancelled: Arc<AtomicBool>,
}

impl Backend for Fake {
    fn render(&mut self, r: &Request) -> Result<Option<Rendered>, String> {
        // The delay, in steps that look at the cancel switch as a
        // renderer does between blocks; an azimuth of 123 takes 60 s.
        let delay = if r.view.azimuth == 123.0 {
            Duration::from_secs(60)
        } else {
            self.delay
        };
        // (The server clears the switch before each frame.)
        let t = Instant::now();
        while t.elapsed() < delay {
            if self.cancelled.load(Ordering::SeqCst) {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(5).min(delay));
        }
        self.log.lock().unwrap().push(r.clone());
        let c = (r.view.azimuth as usize % 256) as u8;
        Ok(Some(Rendered {
            rgb: vec![c; r.width * r.height * 3],
            render_ms: self.delay.as_secs_f64() * 1e3,
            composite_ms: 0.0,
            ranks: 1,
        }))
    }
}

fn view() -> View {
    View {
        azimuth: 0.0,
        elevation: 0.0,
        distance: 2.5,
        slices: 100,
        shadow_res: 256,
        light: [-0.4, 0.6, 1.0],
        ambient: 0.0,
        diffuse: 1.0,
        scattering: 0.0,
        background: [0.0; 3],
        up: "+y".into(),
    }
}

fn curves(y: f64) -> TransferFunction {
    TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::constant(0.5),
            Curve::constant(0.25),
            Curve::new(vec![(0.0, 0.0), (1.0, y)]).unwrap(),
        ],
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvr-server-it-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A server on a free port with the fake renderer on its own thread.
fn start(name: &str, delay_ms: u64) -> (Arc<Server>, Arc<Mutex<Vec<Request>>>, PathBuf) {
    start_with(name, delay_ms, None)
}

/// [`start`] with the policy's `full_when_under_ms`.
fn start_with(
    name: &str,
    delay_ms: u64,
    full_when_under_ms: Option<f64>,
) -> (Arc<Server>, Arc<Mutex<Vec<Request>>>, PathBuf) {
    let dir = temp_dir(name);
    let cancelled = Arc::new(AtomicBool::new(false));
    let hook = cancelled.clone();
    let clear = cancelled.clone();
    let config = Config {
        bind: "127.0.0.1".parse().unwrap(),
        port: 0,
        token: None,
        info: Info {
            scene: "x.toml".into(),
            dims: [4, 4, 4],
            ranks: 1,
            width: 64,
            height: 32,
            curve_files: vec![],
            backend: "cpu".into(),
            orientation: "up +y".into(),
        },
        view: view(),
        curves: curves(0.5),
        histogram: vec![1; 256],
        store: CurveStore::for_scene(&dir.join("x.toml"), None, curves(0.5)),
        preview: PreviewPolicy {
            max_side: 16,
            idle_ms: 100,
            full_when_under_ms,
            ..PreviewPolicy::default()
        },
        handle_signals: false,
        cancel: Some(CancelHook {
            cancel: Arc::new(move || hook.store(true, Ordering::SeqCst)),
            clear: Arc::new(move || clear.store(false, Ordering::SeqCst)),
        }),
    };
    let server = Arc::new(Server::start(config).unwrap());
    let log = Arc::new(Mutex::new(Vec::new()));
    let (s, l) = (server.clone(), log.clone());
    std::thread::spawn(move || {
        let mut fake = Fake {
            delay: Duration::from_millis(delay_ms),
            log: l,
            cancelled,
        };
        s.run(&mut fake);
    });
    (server, log, dir)
}

fn token(s: &Server) -> String {
    s.url().split("token=").nth(1).unwrap().to_string()
}

/// Status code and body of a raw HTTP request.
fn http(s: &Server, target: &str, extra: &str) -> (u16, String) {
    let mut c = TcpStream::connect(s.addr()).unwrap();
    write!(
        c,
        "GET {target} HTTP/1.1\r\nHost: 127.0.0.1\r\n{extra}Connection: close\r\n\r\n"
    )
    .unwrap();
    let mut out = String::new();
    c.read_to_string(&mut out).unwrap();
    let code = out[9..12].parse().unwrap();
    (code, out)
}

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(s: &Server) -> (Ws, serde_json::Value) {
    let url = format!("ws://{}/ws?token={}", s.addr(), token(s));
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    let hello = match ws.next().await.unwrap().unwrap() {
        Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
        m => panic!("first message {m:?}"),
    };
    (ws, hello)
}

/// The next frame, skipping text messages.
async fn frame(ws: &mut Ws) -> (FrameHeader, Vec<u8>) {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(10), ws.next())
            .await
            .expect("a frame within 10 s")
            .unwrap()
            .unwrap();
        if let Message::Binary(b) = m {
            let (h, img) = split_frame_message(&b).unwrap();
            return (h, img.to_vec());
        }
    }
}

/// The next text message.
async fn reply(ws: &mut Ws) -> serde_json::Value {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(10), ws.next())
            .await
            .expect("a reply within 10 s")
            .unwrap()
            .unwrap();
        if let Message::Text(t) = m {
            return serde_json::from_str(t.as_str()).unwrap();
        }
    }
}

fn view_msg(seq: u64, preview: bool, azimuth: f64, alpha_top: f64) -> Message {
    let mut v = view();
    v.azimuth = azimuth;
    Message::Text(
        serde_json::json!({
            "type": "view", "seq": seq, "preview": preview, "view": v,
            "curves": [[[0.0, 1.0]], [[0.0, 0.5]], [[0.0, 0.25]], [[0.0, 0.0], [1.0, alpha_top]]],
        })
        .to_string()
        .into(),
    )
}

#[test]
fn without_the_token_every_request_is_forbidden() {
    let (s, _, _) = start("token", 0);
    let t = token(&s);
    let upgrade = "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
    for target in [
        "/".to_string(),
        "/?token=".into(),
        format!("/?token={}", &t[1..]),
        format!("/?token={t}0"),
        "/app.js".into(),
        "/style.css?tok=".into(),
        "/missing".into(),
    ] {
        assert_eq!(http(&s, &target, "").0, 403, "{target}");
    }
    assert_eq!(http(&s, "/ws", upgrade).0, 403);
    assert_eq!(http(&s, "/ws?token=nope", upgrade).0, 403);
    let (code, body) = http(&s, &format!("/?token={t}"), "");
    assert_eq!(code, 200);
    assert!(body.contains(&format!("app.js?token={t}")));
    assert!(
        body.contains("id=\"view\"")
            && body.contains("id=\"curves\"")
            && body.contains("id=\"status\"")
    );
    assert_eq!(http(&s, &format!("/app.js?token={t}"), "").0, 200);
    assert_eq!(http(&s, &format!("/missing?token={t}"), "").0, 404);
    assert_eq!(t.len(), 32);
    assert!(t.chars().all(|c| c.is_ascii_hexdigit()));
    assert!(s
        .url()
        .starts_with(&format!("http://127.0.0.1:{}/?token=", s.addr().port())));
}

#[test]
fn hello_then_frames_preview_while_input_goes_on_then_full() {
    let (s, log, _) = start("frames", 5);
    rt().block_on(async {
        let (mut ws, hello) = connect(&s).await;
        assert_eq!(hello["type"], "hello");
        assert_eq!(hello["histogram"].as_array().unwrap().len(), 256);
        assert_eq!(hello["info"]["width"], 64);
        assert_eq!(hello["view"]["slices"], 100);
        // The start view's frame, at full quality, PNG.
        let (h, img) = frame(&mut ws).await;
        assert_eq!((h.quality.as_str(), h.format.as_str()), ("full", "png"));
        assert_eq!(
            (h.width, h.height, h.slices, h.shadow_res),
            (64, 32, 100, 256)
        );
        assert_eq!(&img[1..4], b"PNG");
        // A preview: reduced, JPEG; then, with no more input, full quality.
        let t = Instant::now();
        ws.send(view_msg(1, true, 40.0, 0.5)).await.unwrap();
        let (p, img) = frame(&mut ws).await;
        assert_eq!(
            (p.quality.as_str(), p.format.as_str(), p.input),
            ("preview", "jpeg", 1)
        );
        assert_eq!(
            (p.width, p.height, p.slices, p.shadow_res),
            (32, 16, 25, 64)
        );
        assert_eq!(&img[..2], &[0xFF, 0xD8]);
        let (f, _) = frame(&mut ws).await;
        assert_eq!(
            (f.quality.as_str(), f.input, f.width, f.slices),
            ("full", 1, 64, 100)
        );
        assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
        assert_eq!(f.azimuth, 40.0);
        // A final input (preview false) is rendered at full quality at once.
        ws.send(view_msg(2, false, 50.0, 0.5)).await.unwrap();
        let (f, _) = frame(&mut ws).await;
        assert_eq!((f.quality.as_str(), f.input), ("full", 2));
        // Then nothing more is rendered.
        let n = log.lock().unwrap().len();
        tokio::time::sleep(Duration::from_millis(400)).await;
        assert_eq!(log.lock().unwrap().len(), n);
        let last = log.lock().unwrap().last().unwrap().clone();
        assert_eq!(last.quality, Quality::Full);
        assert_eq!(last.curves.curves[3].eval(1.0), 0.5);
    });
}

/// A frame in flight is abandoned when newer input arrives: a view that
/// would take 60 s is followed by a normal one, answered within 2 s.
#[test]
fn a_huge_frame_in_flight_gives_way_to_a_newer_view() {
    let (s, log, _) = start("cancel", 5);
    rt().block_on(async {
        let (mut ws, _) = connect(&s).await;
        let _ = frame(&mut ws).await;
        ws.send(view_msg(1, false, 123.0, 0.5)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(300)).await;
        let t = Instant::now();
        ws.send(view_msg(2, false, 40.0, 0.5)).await.unwrap();
        let (f, _) = frame(&mut ws).await;
        assert_eq!((f.input, f.azimuth), (2, 40.0));
        assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
        // The huge frame was never finished.
        assert!(log.lock().unwrap().iter().all(|r| r.view.azimuth != 123.0));
    });
    s.stop();
}

/// A renderer that keeps up (full frames within the policy's bound, as
/// the GPU backend's) answers input at full quality; a slow one previews.
#[test]
fn input_is_answered_at_full_quality_while_the_renderer_keeps_up() {
    for (delay, bound, want) in [(5, 60.0, "full"), (120, 60.0, "preview")] {
        let (s, _, _) = start_with(&format!("keeps-up-{delay}"), delay, Some(bound));
        rt().block_on(async {
            let (mut ws, _) = connect(&s).await;
            let (h, _) = frame(&mut ws).await;
            assert_eq!(h.quality, "full");
            ws.send(view_msg(1, true, 40.0, 0.5)).await.unwrap();
            let (p, _) = frame(&mut ws).await;
            assert_eq!((p.quality.as_str(), p.input), (want, 1), "delay {delay} ms");
        });
        s.stop();
    }
}

#[test]
fn input_is_coalesced_and_the_latest_wins() {
    let (s, log, _) = start("latest", 60);
    rt().block_on(async {
        let (mut ws, _) = connect(&s).await;
        frame(&mut ws).await;
        let n0 = log.lock().unwrap().len();
        for i in 1..=60u64 {
            ws.send(view_msg(i, true, i as f64, 0.5)).await.unwrap();
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        ws.send(view_msg(61, false, 61.0, 0.5)).await.unwrap();
        // Frames until the full one of the last input.
        let mut shown = Vec::new();
        loop {
            let (h, _) = frame(&mut ws).await;
            shown.push(h.input);
            if h.input == 61 && h.quality == "full" {
                break;
            }
        }
        let rendered = log.lock().unwrap().len() - n0;
        assert!(rendered < 20, "{rendered} frames rendered for 61 inputs");
        assert!(shown.windows(2).all(|w| w[0] <= w[1]), "{shown:?}");
        let last = log.lock().unwrap().last().unwrap().clone();
        assert_eq!(last.view.azimuth, 61.0);
    });
}

#[test]
fn save_writes_the_scene_files_and_load_gives_them_back() {
    let (s, log, dir) = start("save", 0);
    rt().block_on(async {
        let (mut ws, _) = connect(&s).await;
        // Before any save, load gives the start curves.
        ws.send(Message::Text(r#"{"type":"load"}"#.into())).await.unwrap();
        let r = reply(&mut ws).await;
        assert_eq!(r["type"], "curves");
        assert_eq!(r["curves"][3][1][1], 0.5);
        let save = serde_json::json!({
            "type": "save",
            "curves": [[[0.0, 1.0]], [[0.0, 0.5]], [[0.0, 0.25]], [[0.0, 0.0], [0.45, 0.95], [1.0, 0.3]]],
        });
        ws.send(Message::Text(save.to_string().into())).await.unwrap();
        let r = reply(&mut ws).await;
        assert_eq!(r["type"], "saved", "{r}");
        assert_eq!(r["files"][3], "xAlpha.curve");
        let alpha = Curve::read(&dir.join("xAlpha.curve")).unwrap();
        assert_eq!(alpha.points(), &[(0.0, 0.0), (0.45, 0.95), (1.0, 0.3)]);
        ws.send(Message::Text(r#"{"type":"load"}"#.into())).await.unwrap();
        let r = reply(&mut ws).await;
        assert_eq!(r["curves"][3][1], serde_json::json!([0.45, 0.95]));
        // Saving does not render.
        let n = log.lock().unwrap().len();
        assert!(n <= 1, "{n}");
    });
}

#[test]
fn malformed_messages_are_ignored_and_the_connection_goes_on() {
    let (s, _, dir) = start("malformed", 0);
    rt().block_on(async {
        let (mut ws, _) = connect(&s).await;
        frame(&mut ws).await;
        for m in [
            "nonsense",
            "{\"type\":\"save\",\"curves\":[],\"path\":\"/tmp/x\"}",
            "{\"type\":\"view\",\"seq\":1}",
            "{\"type\":\"view\",\"seq\":1,\"preview\":false,\"view\":{},\"curves\":[]}",
        ] {
            ws.send(Message::Text(m.into())).await.unwrap();
            let r = reply(&mut ws).await;
            assert_eq!(r["type"], "error", "{m}: {r}");
        }
        ws.send(Message::Binary(vec![0u8; 10].into()))
            .await
            .unwrap();
        ws.send(view_msg(5, false, 77.0, 0.5)).await.unwrap();
        let (h, _) = frame(&mut ws).await;
        assert_eq!((h.input, h.azimuth), (5, 77.0));
        // Nothing was written.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        // An oversized message ends only that connection.
        let big = format!("{{\"type\":\"load\",\"x\":\"{}\"}}", "a".repeat(100_000));
        let _ = ws.send(Message::Text(big.into())).await;
        let end = tokio::time::timeout(Duration::from_secs(5), async {
            loop {
                match ws.next().await {
                    None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return,
                    _ => {}
                }
            }
        })
        .await;
        assert!(
            end.is_ok(),
            "the oversized message did not end the connection"
        );
        // A new viewer starts at the start view, not another's.
        let (mut ws2, hello) = connect(&s).await;
        assert_eq!(hello["view"]["azimuth"], 0.0);
        let (h, _) = frame(&mut ws2).await;
        assert_eq!((h.input, h.azimuth), (0, 0.0));
    });
}

/// A view message without curves: the shared curves stay.
fn view_only(seq: u64, preview: bool, azimuth: f64) -> Message {
    let mut v = view();
    v.azimuth = azimuth;
    Message::Text(
        serde_json::json!({ "type": "view", "seq": seq, "preview": preview, "view": v })
            .to_string()
            .into(),
    )
}

/// The next frame whose input is `input`, skipping older ones.
async fn frame_of(ws: &mut Ws, input: u64) -> FrameHeader {
    loop {
        let (h, _) = frame(ws).await;
        if h.input == input {
            return h;
        }
        assert!(h.input < input, "frame of input {} after {input}", h.input);
    }
}

/// Two pages are two viewers: each its own camera, its own frames, and
/// its own sequence numbers in them; the curves are shared.
#[test]
fn each_viewer_has_its_own_view_and_frames() {
    let (s, log, _) = start("viewers", 5);
    rt().block_on(async {
        let (mut a, _) = connect(&s).await;
        let (mut b, hello_b) = connect(&s).await;
        assert_eq!(hello_b["view"]["azimuth"], 0.0);
        frame_of(&mut a, 0).await;
        frame_of(&mut b, 0).await;
        for i in 1..=5u64 {
            a.send(view_only(i, false, 40.0 + i as f64)).await.unwrap();
            b.send(view_only(100 + i, false, 70.0 + i as f64))
                .await
                .unwrap();
        }
        // Each page sees its own newest view, with its own numbers; no
        // frame of the other's view ever reaches it.
        let mut seen_a = Vec::new();
        loop {
            let (h, _) = frame(&mut a).await;
            seen_a.push((h.input, h.azimuth));
            if h.input == 5 {
                break;
            }
        }
        let mut seen_b = Vec::new();
        loop {
            let (h, _) = frame(&mut b).await;
            seen_b.push((h.input, h.azimuth));
            if h.input == 105 {
                break;
            }
        }
        assert!(
            seen_a
                .iter()
                .all(|&(i, az)| i <= 5 && (i == 0 || az == 40.0 + i as f64)),
            "{seen_a:?}"
        );
        assert!(
            seen_b
                .iter()
                .all(|&(i, az)| i == 0
                    || ((101..=105).contains(&i) && az == 70.0 + (i - 100) as f64)),
            "{seen_b:?}"
        );
        assert_eq!(seen_a.last(), Some(&(5, 45.0)));
        assert_eq!(seen_b.last(), Some(&(105, 75.0)));
        // Both views were rendered, neither replaced the other.
        let l = log.lock().unwrap();
        assert!(l.iter().any(|r| r.view.azimuth == 45.0));
        assert!(l.iter().any(|r| r.view.azimuth == 75.0));
    });
    s.stop();
}

/// A curve edit in one viewer reaches the other: it is told the new
/// curves, and gets a frame of its own view rendered with them.
#[test]
fn curve_edits_are_pushed_to_every_viewer() {
    let (s, log, _) = start("shared-curves", 5);
    rt().block_on(async {
        let (mut a, _) = connect(&s).await;
        let (mut b, _) = connect(&s).await;
        b.send(view_only(1, false, 70.0)).await.unwrap();
        frame_of(&mut b, 1).await;
        frame_of(&mut a, 0).await;
        // A edits the alpha curve (its top to 0.9).
        a.send(view_msg(1, false, 40.0, 0.9)).await.unwrap();
        let m = reply(&mut b).await;
        assert_eq!(m["type"], "curves_changed", "{m}");
        assert_eq!(m["curves"][3][1], serde_json::json!([1.0, 0.9]));
        // B's next frame answers its own input 1, at its own camera.
        let h = frame_of(&mut b, 1).await;
        assert_eq!(h.azimuth, 70.0);
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            let done = log
                .lock()
                .unwrap()
                .iter()
                .any(|r| r.view.azimuth == 70.0 && r.curves.curves[3].eval(1.0) == 0.9);
            if done {
                break;
            }
            assert!(
                Instant::now() < deadline,
                "B was not rendered with A's curves"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        // The editor is not told its own edit.
        a.send(Message::Text(r#"{"type":"load"}"#.into()))
            .await
            .unwrap();
        assert_eq!(reply(&mut a).await["type"], "curves");
        // Views without curves keep the shared ones.
        b.send(view_only(2, false, 71.0)).await.unwrap();
        frame_of(&mut b, 2).await;
        let last = log.lock().unwrap().last().unwrap().clone();
        assert_eq!(last.curves.curves[3].eval(1.0), 0.9);
    });
    s.stop();
}

/// One viewer's huge frame does not hold another's: it gives way within
/// [`tvr_server::SHARE_MS`], and the other view is answered within 2 s.
#[test]
fn another_viewers_huge_frame_gives_way() {
    let (s, _, _) = start("share", 5);
    rt().block_on(async {
        let (mut a, _) = connect(&s).await;
        let (mut b, _) = connect(&s).await;
        frame_of(&mut a, 0).await;
        frame_of(&mut b, 0).await;
        a.send(view_only(1, false, 123.0)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
        let t = Instant::now();
        b.send(view_only(1, false, 40.0)).await.unwrap();
        let h = frame_of(&mut b, 1).await;
        assert_eq!(h.azimuth, 40.0);
        assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
    });
    s.stop();
}

/// A view the page accepts but that would take minutes (8192 slices, a
/// 4096² light buffer, scattering 10) is rendered within the work bound,
/// and its frame says so.
#[test]
fn a_frame_beyond_the_work_bound_is_reduced_and_says_so() {
    let (s, log, _) = start("bound", 5);
    rt().block_on(async {
        let (mut ws, _) = connect(&s).await;
        frame_of(&mut ws, 0).await;
        let mut v = view();
        v.slices = 8192;
        v.shadow_res = 4096;
        v.scattering = 10.0;
        let m = serde_json::json!({ "type": "view", "seq": 1, "preview": false, "view": v });
        ws.send(Message::Text(m.to_string().into())).await.unwrap();
        let h = frame_of(&mut ws, 1).await;
        assert!(h.shadow_res < 4096, "{h:?}");
        assert!(h.note.contains("8192 slices"), "{}", h.note);
        let r = log.lock().unwrap().last().unwrap().clone();
        assert_eq!((r.view.slices, r.view.shadow_res), (h.slices, h.shadow_res));
        // A normal view is rendered as asked, with no note.
        ws.send(view_only(2, false, 10.0)).await.unwrap();
        let h = frame_of(&mut ws, 2).await;
        assert_eq!((h.slices, h.shadow_res, h.note.as_str()), (100, 256, ""));
    });
    s.stop();
}
