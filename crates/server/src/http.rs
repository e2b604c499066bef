//! HTTP routes and the WebSocket connection of one page.
//!
//! Every request, the WebSocket upgrade included, must carry the token as
//! `?token=…`; otherwise the answer is 403. Pages are built into the
//! binary.

use crate::curves::names;
use crate::protocol::{self, curves_json, Command, ServerMessage, MAX_MESSAGE_BYTES};
use crate::{CurveStore, Info, PreviewPolicy, Shared};
use axum::body::Body;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use futures_util::{SinkExt, StreamExt};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use tokio::sync::mpsc;

const INDEX_HTML: &str = include_str!("../static/index.html");
const APP_JS: &str = include_str!("../static/app.js");
const STYLE_CSS: &str = include_str!("../static/style.css");

/// Pages connected at once, at most.
const MAX_CONNECTIONS: usize = 16;

static CONNECTIONS: AtomicUsize = AtomicUsize::new(0);

/// What every route shares.
#[derive(Clone)]
pub(crate) struct App {
    pub token: String,
    pub shared: Arc<Shared>,
    pub info: Arc<Info>,
    pub histogram: Arc<Vec<u64>>,
    pub store: Arc<CurveStore>,
    pub preview: PreviewPolicy,
}

pub(crate) async fn serve(listener: tokio::net::TcpListener, app: App) {
    let index = Arc::new(INDEX_HTML.replace("__TOKEN__", &app.token));
    let router = Router::new()
        .route(
            "/",
            get(move || {
                let index = index.clone();
                async move { page(index.as_str().to_owned(), "text/html; charset=utf-8") }
            }),
        )
        .route(
            "/app.js",
            get(|| async { page(APP_JS.into(), "text/javascript; charset=utf-8") }),
        )
        .route(
            "/style.css",
            get(|| async { page(STYLE_CSS.into(), "text/css; charset=utf-8") }),
        )
        .route("/ws", get(upgrade))
        .fallback(|| async { (StatusCode::NOT_FOUND, "not found\n") })
        .layer(middleware::from_fn_with_state(app.clone(), require_token))
        .with_state(app);
    if let Err(e) = axum::serve(listener, router).await {
        eprintln!("tvr serve: the server stopped: {e}");
    }
}

fn page(body: String, kind: &'static str) -> Response {
    let mut r = Response::new(Body::from(body));
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(kind));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'self'; img-src 'self' blob: data:; connect-src 'self'; frame-ancestors 'none'",
        ),
    );
    r
}

/// Equal strings in time independent of where they differ.
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

/// The `token` query parameter of a request, if any.
fn token_of(req: &Request) -> Option<&str> {
    req.uri()
        .query()?
        .split('&')
        .find_map(|kv| kv.strip_prefix("token="))
}

async fn require_token(State(app): State<App>, req: Request, next: Next) -> Response {
    match token_of(&req) {
        Some(t) if same(t, &app.token) => next.run(req).await,
        _ => (
            StatusCode::FORBIDDEN,
            "403 forbidden: this page needs its token\n",
        )
            .into_response(),
    }
}

async fn upgrade(State(app): State<App>, ws: WebSocketUpgrade) -> Response {
    if CONNECTIONS.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
        CONNECTIONS.fetch_sub(1, Ordering::SeqCst);
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            "too many pages connected\n",
        )
            .into_response();
    }
    ws.max_message_size(MAX_MESSAGE_BYTES)
        .max_frame_size(MAX_MESSAGE_BYTES)
        .on_failed_upgrade(|e| {
            CONNECTIONS.fetch_sub(1, Ordering::SeqCst);
            eprintln!("tvr serve: WebSocket upgrade failed: {e}");
        })
        .on_upgrade(move |socket| async move {
            connection(socket, app).await;
            CONNECTIONS.fetch_sub(1, Ordering::SeqCst);
        })
}

fn json(m: &ServerMessage) -> Message {
    Message::Text(
        serde_json::to_string(m)
            .expect("JSON of plain values")
            .into(),
    )
}

/// One page, one viewer: a hello, then its frames as they come (newest
/// only), the curves when another viewer changes them, and answers to its
/// messages; its messages are read until it goes.
async fn connection(socket: WebSocket, app: App) {
    let (mut sink, mut stream) = socket.split();
    let (viewer, mut frames, view, curves) = app.shared.join();
    let hello = json(&ServerMessage::Hello {
        info: &app.info,
        view: &view,
        curves: curves_json(&curves),
        histogram: &app.histogram,
        preview: app.preview,
    });
    let (reply, mut replies) = mpsc::channel::<Message>(16);
    let mut curves_changed = app.shared.curves_changed.subscribe();
    curves_changed.mark_unchanged();
    let shared = app.shared.clone();
    let writer = tokio::spawn(async move {
        if sink.send(hello).await.is_err() {
            return;
        }
        loop {
            tokio::select! {
                biased;
                m = replies.recv() => match m {
                    Some(m) => if sink.send(m).await.is_err() { return },
                    None => return,
                },
                r = curves_changed.changed() => {
                    if r.is_err() {
                        return;
                    }
                    let (_, by) = *curves_changed.borrow_and_update();
                    if by != viewer {
                        let curves = curves_json(&shared.lock().curves);
                        let m = json(&ServerMessage::CurvesChanged {
                            curves,
                            message: "the curves were changed in another viewer".into(),
                        });
                        if sink.send(m).await.is_err() {
                            return;
                        }
                    }
                }
                r = frames.changed() => {
                    if r.is_err() {
                        return;
                    }
                    let f = frames.borrow_and_update().clone();
                    if let Some(f) = f {
                        if sink.send(Message::Binary(f)).await.is_err() {
                            return;
                        }
                    }
                }
            }
        }
    });
    while let Some(msg) = stream.next().await {
        match msg {
            Ok(Message::Text(t)) => handle(t.as_str(), viewer, &app, &reply).await,
            Ok(Message::Binary(b)) => app
                .shared
                .log_malformed(&format!("a binary message of {} bytes", b.len())),
            Ok(Message::Close(_)) => break,
            Ok(_) => {}
            Err(e) => {
                app.shared.log_malformed(&format!("connection closed: {e}"));
                break;
            }
        }
    }
    app.shared.leave(viewer);
    writer.abort();
}

async fn handle(text: &str, viewer: u64, app: &App, reply: &mpsc::Sender<Message>) {
    let cmd = match protocol::parse_command(text) {
        Ok(c) => c,
        Err(e) => {
            app.shared.log_malformed(&e);
            let _ = reply.try_send(json(&ServerMessage::Error {
                message: format!("ignored a malformed message: {e}"),
            }));
            return;
        }
    };
    match cmd {
        Command::Render {
            seq,
            preview,
            view,
            curves,
        } => {
            // Another viewer's frame in progress gives way after a while.
            if let Some((id, at)) = app.shared.submit(viewer, seq, preview, view, curves) {
                let shared = app.shared.clone();
                tokio::spawn(async move {
                    tokio::time::sleep_until(at.into()).await;
                    shared.cancel_if_still(id);
                });
            }
        }
        Command::Save(tf) => {
            let store = app.store.clone();
            let done = tokio::task::spawn_blocking(move || store.save(&tf)).await;
            let m = match done {
                Ok(Ok(files)) => {
                    eprintln!(
                        "tvr serve: saved the curves to {}",
                        files
                            .iter()
                            .map(|f| f.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                    ServerMessage::Saved {
                        files: names(&files),
                    }
                }
                Ok(Err(e)) => {
                    eprintln!("tvr serve: curves not saved: {e}");
                    ServerMessage::Error {
                        message: format!("curves not saved: {e}"),
                    }
                }
                Err(e) => ServerMessage::Error {
                    message: format!("curves not saved: {e}"),
                },
            };
            let _ = reply.send(json(&m)).await;
        }
        Command::Load => {
            let store = app.store.clone();
            let done = tokio::task::spawn_blocking(move || store.load()).await;
            let m = match done {
                Ok(Ok((tf, from))) => ServerMessage::Curves {
                    curves: curves_json(&tf),
                    message: format!("loaded {from}"),
                },
                Ok(Err(e)) => ServerMessage::Error {
                    message: format!("curves not loaded: {e}"),
                },
                Err(e) => ServerMessage::Error {
                    message: format!("curves not loaded: {e}"),
                },
            };
            let _ = reply.send(json(&m)).await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_whole() {
        assert!(same("abc", "abc"));
        assert!(!same("abc", "abd"));
        assert!(!same("abc", "abcd"));
        assert!(!same("", "a"));
    }
}
