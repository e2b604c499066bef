//! The web viewer of translucentvr (`tvr serve`): an HTTP + WebSocket
//! server on rank 0 that serves the page (built into the binary), takes
//! the page's input (camera, light, settings, the four transfer curves),
//! has a [`Backend`] render the latest of it on the calling thread, and
//! streams the frames back, encoded (JPEG previews while input goes on,
//! a lossless PNG once it stops).
//!
//! Latest wins: input is coalesced (the render loop always takes the newest
//! request and skips the ones it missed), and each page is sent only the
//! newest frame when its socket is ready (stale frames are dropped).
//! Every request needs the random token the server prints in its URL;
//! without it, HTTP and WebSocket requests get 403.

mod curves;
mod encode;
mod http;
pub mod protocol;

pub use curves::{names as file_names, CurveStore};
pub use encode::{encode, Format};
pub use protocol::{FrameHeader, Info, PreviewPolicy, View};

use std::net::{IpAddr, SocketAddr};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use tvr_transfer::TransferFunction;

/// What the server is started with.
pub struct Config {
    /// Address to listen on (`127.0.0.1` unless told otherwise).
    pub bind: IpAddr,
    /// Port; 0 picks a free one.
    pub port: u16,
    /// The access token; `None`: 32 random hex digits.
    pub token: Option<String>,
    /// Facts about the scene for the page.
    pub info: Info,
    /// The view at the start.
    pub view: View,
    /// The curves at the start.
    pub curves: TransferFunction,
    /// 256-bin density histogram over `[0, 1]`.
    pub histogram: Vec<u64>,
    /// The scene's curve files.
    pub store: CurveStore,
    /// How previews are reduced.
    pub preview: PreviewPolicy,
    /// End [`Server::run`] on SIGINT or SIGTERM (one process; under a
    /// launcher the launcher handles signals).
    pub handle_signals: bool,
    /// How to abandon the frame in progress when newer input arrives
    /// (`None`: every frame is finished).
    pub cancel: Option<CancelHook>,
}

/// Render quality of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quality {
    /// Reduced (while input goes on).
    Preview,
    /// Full.
    Full,
}

impl Quality {
    /// `preview` or `full`.
    pub fn name(self) -> &'static str {
        match self {
            Quality::Preview => "preview",
            Quality::Full => "full",
        }
    }
}

/// One frame to render, with the quality reductions already applied.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    /// Quality.
    pub quality: Quality,
    /// Image size.
    pub width: usize,
    /// Image size.
    pub height: usize,
    /// Camera, light and settings (`slices` and `shadow_res` as rendered).
    pub view: View,
    /// The transfer curves.
    pub curves: TransferFunction,
}

/// A rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    /// 8-bit RGB over the background, row 0 the top.
    pub rgb: Vec<u8>,
    /// Passes 1 and 2, milliseconds (slowest rank).
    pub render_ms: f64,
    /// Pass 3, milliseconds (slowest rank).
    pub composite_ms: f64,
    /// Ranks that rendered.
    pub ranks: usize,
}

/// What renders frames: the distributed frame on rank 0.
pub trait Backend {
    /// Renders `request` (`width × height` RGB bytes), or says why not;
    /// `None` when the frame was abandoned for newer input (see
    /// [`Config::cancel`]).
    fn render(&mut self, request: &Request) -> Result<Option<Rendered>, String>;
}

/// Called when newer input arrives while a frame is being rendered, so
/// that the backend can abandon it (the newest input is rendered next).
pub type CancelHook = std::sync::Arc<dyn Fn() + Send + Sync>;

/// The newest input, shared between the connections and the render loop.
#[derive(Debug, Clone)]
pub(crate) struct Pending {
    /// Server-side number of this input (increasing).
    pub id: u64,
    /// The page's number of this input.
    pub input: u64,
    pub preview: bool,
    pub view: View,
    pub curves: TransferFunction,
    pub received: Instant,
}

pub(crate) struct State {
    pub pending: Pending,
    pub shutdown: bool,
    /// The id of the input whose frame is being rendered, if one is.
    pub rendering: Option<u64>,
}

pub(crate) struct Shared {
    pub state: Mutex<State>,
    pub wake: Condvar,
    pub malformed: AtomicU64,
    pub cancel: Option<CancelHook>,
}

impl Shared {
    pub fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Makes `(view, curves)` the newest input.
    pub fn submit(&self, input: u64, preview: bool, view: View, curves: TransferFunction) {
        let mut st = self.lock();
        let id = st.pending.id + 1;
        st.pending = Pending {
            id,
            input,
            preview,
            view,
            curves,
            received: Instant::now(),
        };
        // A frame of older input in progress is abandoned.
        if let (Some(_), Some(cancel)) = (st.rendering, &self.cancel) {
            cancel();
        }
        self.wake.notify_all();
    }

    pub fn stop(&self) {
        self.lock().shutdown = true;
        self.wake.notify_all();
    }

    /// Logs a rejected message, at most the first 20 and then every 1000th.
    pub fn log_malformed(&self, why: &str) {
        let n = self.malformed.fetch_add(1, Ordering::Relaxed);
        // (`is_multiple_of` is newer than the project's Rust 1.85.)
        #[allow(clippy::manual_is_multiple_of)]
        let log = n < 20 || n % 1000 == 0;
        if log {
            eprintln!(
                "tvr serve: ignored a malformed message ({} so far): {why}",
                n + 1
            );
        }
    }
}

/// A running server. Drop it (or call [`Server::stop`]) to end it.
pub struct Server {
    url: String,
    addr: SocketAddr,
    shared: Arc<Shared>,
    frames: tokio::sync::watch::Sender<Option<axum::body::Bytes>>,
    width: usize,
    height: usize,
    policy: PreviewPolicy,
    runtime: Option<tokio::runtime::Runtime>,
}

/// 32 random hex digits from the system's random source.
pub fn random_token() -> std::io::Result<String> {
    use std::io::Read;
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut b)?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

impl Server {
    /// Binds the address and starts serving on background threads; the
    /// first frame (full quality, the start view) is queued.
    pub fn start(config: Config) -> std::io::Result<Server> {
        let token = match config.token {
            Some(t) => t,
            None => random_token()?,
        };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("tvr-serve")
            .enable_all()
            .build()?;
        let listener =
            runtime.block_on(tokio::net::TcpListener::bind((config.bind, config.port)))?;
        let addr = listener.local_addr()?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                pending: Pending {
                    id: 0,
                    input: 0,
                    preview: false,
                    view: config.view,
                    curves: config.curves,
                    received: Instant::now(),
                },
                shutdown: false,
                rendering: None,
            }),
            wake: Condvar::new(),
            malformed: AtomicU64::new(0),
            cancel: config.cancel,
        });
        let (frames, _) = tokio::sync::watch::channel(None);
        let (width, height) = (config.info.width, config.info.height);
        let app = http::App {
            token: token.clone(),
            shared: shared.clone(),
            frames: frames.clone(),
            info: Arc::new(config.info),
            histogram: Arc::new(config.histogram),
            store: Arc::new(config.store),
            preview: config.preview,
        };
        runtime.spawn(http::serve(listener, app));
        if config.handle_signals {
            let s = shared.clone();
            runtime.spawn(async move {
                wait_for_signal().await;
                eprintln!("tvr serve: stopping");
                s.stop();
                // A frame in progress is not waited for past this: the
                // process ends within 2 s of the signal, mid-frame too.
                tokio::time::sleep(Duration::from_millis(1500)).await;
                eprintln!("tvr serve: a frame is still in progress; exiting now");
                std::process::exit(0);
            });
        }
        let host = match addr.ip() {
            ip if ip.is_unspecified() && ip.is_ipv4() => "127.0.0.1".to_string(),
            ip if ip.is_unspecified() => "[::1]".to_string(),
            IpAddr::V6(ip) => format!("[{ip}]"),
            ip => ip.to_string(),
        };
        Ok(Server {
            url: format!("http://{host}:{}/?token={token}", addr.port()),
            addr,
            shared,
            frames,
            width,
            height,
            policy: config.preview,
            runtime: Some(runtime),
        })
    }

    /// The page's address, token included.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The address listened on (the real port when 0 was asked).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Ends [`Server::run`] after its current frame.
    pub fn stop(&self) {
        self.shared.stop();
    }

    /// Renders on this thread until stopped: always the newest input, at
    /// preview quality while the page says input goes on (unless the last
    /// full-quality frame was within the policy's `full_when_under_ms`),
    /// and at full quality once no input came for the policy's idle time; each frame is
    /// encoded and handed to every connected page. A failed frame is logged
    /// and skipped.
    pub fn run(&self, backend: &mut dyn Backend) {
        let idle = Duration::from_millis(self.policy.idle_ms);
        // The id and quality of the last frame rendered.
        let mut last: Option<(u64, Quality)> = None;
        // How long the last full-quality frame took, in milliseconds.
        let mut full_ms: Option<f64> = None;
        let keeps_up = |full_ms: Option<f64>| match (self.policy.full_when_under_ms, full_ms) {
            (Some(bound), Some(ms)) => ms <= bound,
            _ => false,
        };
        let mut frame = 0u64;
        loop {
            let (job, quality) = {
                let mut st = self.shared.lock();
                loop {
                    if st.shutdown {
                        return;
                    }
                    let p = &st.pending;
                    let q = if p.preview && !keeps_up(full_ms) {
                        Quality::Preview
                    } else {
                        Quality::Full
                    };
                    match last {
                        Some((id, Quality::Preview)) if id == p.id => {
                            let due = p.received + idle;
                            let now = Instant::now();
                            if now >= due {
                                break (p.clone(), Quality::Full);
                            }
                            st = self
                                .shared
                                .wake
                                .wait_timeout(st, due - now)
                                .unwrap_or_else(|e| e.into_inner())
                                .0;
                        }
                        Some((id, _)) if id == p.id => {
                            st = self.shared.wake.wait(st).unwrap_or_else(|e| e.into_inner());
                        }
                        _ => break (p.clone(), q),
                    }
                }
            };
            last = Some((job.id, quality));
            let request = self.request(&job, quality);
            let t = Instant::now();
            self.shared.lock().rendering = Some(job.id);
            let rendered = backend.render(&request);
            self.shared.lock().rendering = None;
            match rendered {
                Ok(Some(r)) => {
                    if quality == Quality::Full {
                        full_ms = Some(t.elapsed().as_secs_f64() * 1e3);
                    }
                    match self.publish(frame, &job, &request, r) {
                        Ok(()) => frame += 1,
                        Err(e) => eprintln!("tvr serve: frame not encoded: {e}"),
                    }
                }
                // Abandoned for newer input, which is rendered next.
                Ok(None) => last = None,
                Err(e) => eprintln!("tvr serve: frame not rendered: {e}"),
            }
        }
    }

    fn request(&self, job: &Pending, quality: Quality) -> Request {
        let mut view = job.view.clone();
        let (mut width, mut height) = (self.width, self.height);
        if quality == Quality::Preview {
            let (w, h, s, r) = self
                .policy
                .reduce(width, height, view.slices, view.shadow_res);
            (width, height, view.slices, view.shadow_res) = (w, h, s, r);
        }
        Request {
            quality,
            width,
            height,
            view,
            curves: job.curves.clone(),
        }
    }

    fn publish(&self, frame: u64, job: &Pending, req: &Request, r: Rendered) -> Result<(), String> {
        let t = Instant::now();
        let format = match req.quality {
            Quality::Preview => Format::Jpeg,
            Quality::Full => Format::Png,
        };
        let image = encode(&r.rgb, req.width, req.height, format)?;
        let header = FrameHeader {
            frame,
            input: job.input,
            quality: req.quality.name().into(),
            format: format.name().into(),
            width: req.width,
            height: req.height,
            slices: req.view.slices,
            shadow_res: req.view.shadow_res,
            azimuth: req.view.azimuth,
            elevation: req.view.elevation,
            distance: req.view.distance,
            render_ms: r.render_ms,
            composite_ms: r.composite_ms,
            encode_ms: t.elapsed().as_secs_f64() * 1e3,
            ranks: r.ranks,
        };
        let msg = protocol::frame_message(&header, &image);
        self.frames.send_replace(Some(msg.into()));
        Ok(())
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shared.stop();
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}

async fn wait_for_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}
