//! The web viewer of translucentvr (`tvr serve`): an HTTP + WebSocket
//! server on rank 0 that serves the page (built into the binary), takes
//! the page's input (camera, light, settings, the four transfer curves),
//! has a [`Backend`] render the latest of it on the calling thread, and
//! streams the frames back, encoded (JPEG previews while input goes on,
//! a lossless PNG once it stops).
//!
//! Each page is a viewer with its own view and frames; the curves are
//! shared (an edit is pushed to every page). Latest wins: input is
//! coalesced (the render loop always takes each viewer's newest request and
//! skips the ones it missed), and each page is sent only its newest frame
//! when its socket is ready (stale frames are dropped). No frame runs past
//! the work bound ([`budget`]).
//! Every request needs the random token the server prints in its URL;
//! without it, HTTP and WebSocket requests get 403.

pub mod budget;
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

/// The renderer's frame-cancel switch: `cancel` asks the frame in
/// progress to stop at its next check (between slice blocks), `clear`
/// arms it for the next frame. The server clears it itself, under the
/// lock that tells it which frame runs, so that a cancel between two
/// frames can never be lost.
#[derive(Clone)]
pub struct CancelHook {
    /// Abandon the frame in progress.
    pub cancel: Arc<dyn Fn() + Send + Sync>,
    /// The next frame is to be finished.
    pub clear: Arc<dyn Fn() + Send + Sync>,
}

/// A frame of another viewer in progress is abandoned for newer input once
/// it has run this long (it is rendered again after): a slow view delays
/// another viewer by at most this, plus one slice block.
pub const SHARE_MS: u64 = 500;

/// One viewer's newest input.
#[derive(Debug, Clone)]
pub(crate) struct Pending {
    /// Server-side number of this input (increasing over all viewers).
    pub id: u64,
    /// The page's number of this input.
    pub input: u64,
    pub preview: bool,
    pub view: View,
    pub received: Instant,
    /// Its place in the queue of viewers (the earliest goes first): when
    /// the input came, or when its frame was last abandoned.
    pub queued: Instant,
}

/// One connected page: its own view, the last frame rendered for it, and
/// where its frames go.
pub(crate) struct Viewer {
    pub pending: Pending,
    /// The input id and quality of its last frame.
    pub last: Option<(u64, Quality)>,
    pub frames: tokio::sync::watch::Sender<Option<axum::body::Bytes>>,
}

/// The frame being rendered.
#[derive(Debug, Clone, Copy)]
pub(crate) struct InFlight {
    pub viewer: u64,
    pub id: u64,
    pub started: Instant,
}

pub(crate) struct State {
    pub viewers: std::collections::BTreeMap<u64, Viewer>,
    /// The last viewer and input ids given out.
    pub next_viewer: u64,
    pub next_id: u64,
    /// Every viewer's view at its start.
    pub start_view: View,
    /// The curves, shared by every viewer.
    pub curves: TransferFunction,
    pub shutdown: bool,
    pub rendering: Option<InFlight>,
}

impl State {
    fn new_id(&mut self) -> u64 {
        self.next_id += 1;
        self.next_id
    }
}

pub(crate) struct Shared {
    pub state: Mutex<State>,
    pub wake: Condvar,
    pub malformed: AtomicU64,
    pub cancel: Option<CancelHook>,
    /// `(version, viewer that changed them)` of the shared curves.
    pub curves_changed: tokio::sync::watch::Sender<(u64, u64)>,
}

impl Shared {
    pub fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A new viewer at the start view (its first frame, full quality, is
    /// queued): its id, its frames, and the view and curves of its hello.
    pub fn join(
        &self,
    ) -> (
        u64,
        tokio::sync::watch::Receiver<Option<axum::body::Bytes>>,
        View,
        TransferFunction,
    ) {
        let mut st = self.lock();
        st.next_viewer += 1;
        let vid = st.next_viewer;
        let id = st.new_id();
        let (frames, rx) = tokio::sync::watch::channel(None);
        let view = st.start_view.clone();
        st.viewers.insert(
            vid,
            Viewer {
                pending: Pending {
                    id,
                    input: 0,
                    preview: false,
                    view: view.clone(),
                    received: Instant::now(),
                    queued: Instant::now(),
                },
                last: None,
                frames,
            },
        );
        let curves = st.curves.clone();
        self.wake.notify_all();
        (vid, rx, view, curves)
    }

    /// The viewer has gone; its frame in progress, if any, is abandoned.
    pub fn leave(&self, viewer: u64) {
        let mut st = self.lock();
        st.viewers.remove(&viewer);
        if st.rendering.is_some_and(|f| f.viewer == viewer) {
            self.cancel_now();
        }
        self.wake.notify_all();
    }

    fn cancel_now(&self) {
        if let Some(c) = &self.cancel {
            (c.cancel)();
        }
    }

    /// Makes `view` the viewer's newest input, and `curves`, when given
    /// and new, everyone's (every other viewer gets a frame with them and
    /// is told). The frame in progress is abandoned at once when it is
    /// this viewer's or its curves have changed; another viewer's frame
    /// only once it has run [`SHARE_MS`]: then this returns its id and
    /// when to call [`Shared::cancel_if_still`].
    pub fn submit(
        &self,
        viewer: u64,
        input: u64,
        preview: bool,
        view: View,
        curves: Option<TransferFunction>,
    ) -> Option<(u64, Instant)> {
        let mut st = self.lock();
        if !st.viewers.contains_key(&viewer) {
            return None;
        }
        let now = Instant::now();
        let mut changed = false;
        if let Some(c) = curves {
            if c != st.curves {
                st.curves = c;
                changed = true;
                let others: Vec<u64> = st
                    .viewers
                    .keys()
                    .copied()
                    .filter(|&v| v != viewer)
                    .collect();
                for v in others {
                    let id = st.new_id();
                    let p = &mut st.viewers.get_mut(&v).expect("listed").pending;
                    (p.id, p.preview, p.received, p.queued) = (id, preview, now, now);
                }
                let version = self.curves_changed.borrow().0 + 1;
                self.curves_changed.send_replace((version, viewer));
            }
        }
        let id = st.new_id();
        st.viewers.get_mut(&viewer).expect("checked").pending = Pending {
            id,
            input,
            preview,
            view,
            received: now,
            queued: now,
        };
        self.wake.notify_all();
        let f = st.rendering?;
        let share = f.started + Duration::from_millis(SHARE_MS);
        if f.viewer == viewer || changed || now >= share {
            self.cancel_now();
            None
        } else {
            Some((f.id, share))
        }
    }

    /// Abandons the frame of input `id` if it is still in progress.
    pub fn cancel_if_still(&self, id: u64) {
        let st = self.lock();
        if st.rendering.is_some_and(|f| f.id == id) {
            self.cancel_now();
        }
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
    /// Binds the address and starts serving on background threads. Each
    /// page that connects is a viewer with its own view, starting at the
    /// start view (its first frame, full quality, is queued).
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
        let (curves_changed, _) = tokio::sync::watch::channel((0, 0));
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                viewers: Default::default(),
                next_viewer: 0,
                next_id: 0,
                start_view: config.view,
                curves: config.curves,
                shutdown: false,
                rendering: None,
            }),
            wake: Condvar::new(),
            malformed: AtomicU64::new(0),
            cancel: config.cancel,
            curves_changed,
        });
        let (width, height) = (config.info.width, config.info.height);
        let app = http::App {
            token: token.clone(),
            shared: shared.clone(),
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
                s.cancel_now();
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

    /// The viewer to render for next and at what quality, or when to look
    /// again (`None`: when woken). Each viewer wants a frame of its newest
    /// input (a preview while its page says input goes on, unless the
    /// renderer keeps up), then a full-quality one once no input came for
    /// the policy's idle time; the viewer waiting longest goes first.
    fn next_job(
        &self,
        st: &State,
        keeps_up: bool,
    ) -> Result<(u64, Pending, Quality), Option<Instant>> {
        let idle = Duration::from_millis(self.policy.idle_ms);
        let now = Instant::now();
        let mut best: Option<(u64, Instant, Quality)> = None;
        let mut wake: Option<Instant> = None;
        for (&vid, v) in &st.viewers {
            let p = &v.pending;
            let want = match v.last {
                Some((id, Quality::Preview)) if id == p.id => {
                    let due = p.received + idle;
                    if now >= due {
                        Some(Quality::Full)
                    } else {
                        wake = Some(wake.map_or(due, |w| w.min(due)));
                        None
                    }
                }
                Some((id, _)) if id == p.id => None,
                _ if p.preview && !keeps_up => Some(Quality::Preview),
                _ => Some(Quality::Full),
            };
            if let Some(q) = want {
                if best.is_none_or(|(_, r, _)| p.queued < r) {
                    best = Some((vid, p.queued, q));
                }
            }
        }
        match best {
            Some((vid, _, q)) => Ok((vid, st.viewers[&vid].pending.clone(), q)),
            None => Err(wake),
        }
    }

    /// Renders on this thread until stopped: for each viewer its newest
    /// input (see [`Server::next_job`]), with the shared curves, within
    /// the work bound ([`budget`]); each frame is encoded and sent to its
    /// viewer's page. A failed frame is logged and skipped; an abandoned
    /// one is rendered again.
    pub fn run(&self, backend: &mut dyn Backend) {
        // How long the last full-quality frame took, in milliseconds.
        let mut full_ms: Option<f64> = None;
        // Milliseconds per work unit of the last frame rendered.
        let mut ms_per_unit: Option<f64> = None;
        let keeps_up = |full_ms: Option<f64>| match (self.policy.full_when_under_ms, full_ms) {
            (Some(bound), Some(ms)) => ms <= bound,
            _ => false,
        };
        let mut frame = 0u64;
        loop {
            let (viewer, job, quality, curves) = {
                let mut st = self.shared.lock();
                loop {
                    if st.shutdown {
                        return;
                    }
                    match self.next_job(&st, keeps_up(full_ms)) {
                        Ok((vid, job, q)) => {
                            let curves = st.curves.clone();
                            st.viewers.get_mut(&vid).expect("picked").last = Some((job.id, q));
                            st.rendering = Some(InFlight {
                                viewer: vid,
                                id: job.id,
                                started: Instant::now(),
                            });
                            if let Some(c) = &self.shared.cancel {
                                (c.clear)();
                            }
                            break (vid, job, q, curves);
                        }
                        Err(Some(at)) => {
                            let wait = at.saturating_duration_since(Instant::now());
                            st = self
                                .shared
                                .wake
                                .wait_timeout(st, wait)
                                .unwrap_or_else(|e| e.into_inner())
                                .0;
                        }
                        Err(None) => {
                            st = self.shared.wake.wait(st).unwrap_or_else(|e| e.into_inner());
                        }
                    }
                }
            };
            let (request, note) = self.request(&job, quality, curves, ms_per_unit);
            let t = Instant::now();
            let rendered = backend.render(&request);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            self.shared.lock().rendering = None;
            match rendered {
                Ok(Some(r)) => {
                    if quality == Quality::Full {
                        full_ms = Some(ms);
                    }
                    let v = &request.view;
                    let u = budget::units(
                        request.width,
                        request.height,
                        v.slices,
                        v.shadow_res,
                        v.scattering,
                    );
                    ms_per_unit = Some(ms.max(0.01) / u);
                    match self.publish(frame, viewer, &job, &request, r, note) {
                        Ok(()) => frame += 1,
                        Err(e) => eprintln!("tvr serve: frame not encoded: {e}"),
                    }
                }
                // Abandoned: rendered again, after the other viewers, unless
                // newer input replaced it.
                Ok(None) => {
                    let mut st = self.shared.lock();
                    if let Some(v) = st.viewers.get_mut(&viewer) {
                        if v.last.is_some_and(|(id, _)| id == job.id) {
                            v.last = None;
                            v.pending.queued = Instant::now();
                        }
                    }
                }
                Err(e) => eprintln!("tvr serve: frame not rendered: {e}"),
            }
        }
    }

    /// The request of a job: the preview's reductions, then the work bound.
    fn request(
        &self,
        job: &Pending,
        quality: Quality,
        curves: TransferFunction,
        ms_per_unit: Option<f64>,
    ) -> (Request, String) {
        let mut view = job.view.clone();
        let (mut width, mut height) = (self.width, self.height);
        if quality == Quality::Preview {
            let (w, h, s, r) = self
                .policy
                .reduce(width, height, view.slices, view.shadow_res);
            (width, height, view.slices, view.shadow_res) = (w, h, s, r);
        }
        let mut note = String::new();
        if let Some(c) = ms_per_unit {
            let f = budget::fit(
                width,
                height,
                view.slices,
                view.shadow_res,
                view.scattering,
                c,
                self.policy.max_frame_ms,
            );
            (view.slices, view.shadow_res, note) = (f.slices, f.shadow_res, f.note);
        }
        let request = Request {
            quality,
            width,
            height,
            view,
            curves,
        };
        (request, note)
    }

    fn publish(
        &self,
        frame: u64,
        viewer: u64,
        job: &Pending,
        req: &Request,
        r: Rendered,
        note: String,
    ) -> Result<(), String> {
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
            note,
        };
        let msg = protocol::frame_message(&header, &image);
        if let Some(v) = self.shared.lock().viewers.get(&viewer) {
            v.frames.send_replace(Some(msg.into()));
        }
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
