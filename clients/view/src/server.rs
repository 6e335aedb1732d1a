//! The HTTP side: static assets, the map, the replay document and the live
//! event stream, on a single-threaded tokio runtime of its own thread, so
//! the caller's loop (the monitor's iceoryx2 WaitSet) stays as it is.

use crate::ViewError;
use crate::page::{Event, MapView, ReplayView};
use axum::Router;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::sse::{self, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use std::collections::VecDeque;
use std::convert::Infallible;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::{Arc, Mutex};
use tokio::sync::broadcast;

const INDEX: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE: &str = include_str!("../assets/style.css");

/// Frames kept for a page that connects late (trails and the altitude
/// strip start from them); alerts, decisions and the rest are all kept.
const FRAMES_KEPT: usize = 4_096;

/// The live events of a mission: every page gets what happened before it
/// connected, then what happens next, without a gap or a repeat.
pub struct Hub {
    state: Mutex<History>,
    tx: broadcast::Sender<Arc<str>>,
}

#[derive(Default)]
struct History {
    events: VecDeque<(bool, Arc<str>)>,
    frames: usize,
}

impl Default for Hub {
    fn default() -> Self {
        Self::new()
    }
}

impl Hub {
    pub fn new() -> Self {
        // A page that falls this far behind is told to reconnect.
        let (tx, _) = broadcast::channel(1_024);
        Self {
            state: Mutex::new(History::default()),
            tx,
        }
    }

    pub fn send(&self, ev: &Event) {
        let text: Arc<str> = serde_json::to_string(ev)
            .expect("view events serialize")
            .into();
        let frame = matches!(ev, Event::Frame(_));
        let mut h = self.state.lock().unwrap_or_else(|e| e.into_inner());
        h.events.push_back((frame, text.clone()));
        if frame {
            h.frames += 1;
            if h.frames > FRAMES_KEPT
                && let Some(i) = h.events.iter().position(|(f, _)| *f)
            {
                h.events.remove(i);
                h.frames -= 1;
            }
        }
        // No receiver is no error: nobody is watching yet.
        let _ = self.tx.send(text);
    }

    /// The history and a receiver of what follows it, taken under the lock
    /// `send` holds, so nothing falls between them.
    fn subscribe(&self) -> (Vec<Arc<str>>, broadcast::Receiver<Arc<str>>) {
        let h = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let rx = self.tx.subscribe();
        (h.events.iter().map(|(_, t)| t.clone()).collect(), rx)
    }
}

/// What the page shows.
pub enum Source {
    Live(Arc<Hub>),
    Replay(Box<ReplayView>),
}

struct App {
    map: String,
    live: Option<Arc<Hub>>,
    replay: Option<String>,
}

/// A running server; it stops with the process.
pub struct Server {
    pub addr: SocketAddr,
}

/// `PORT` (loopback) or `ADDR:PORT`. Addresses other than loopback are
/// refused unless `allow_remote`: the page has no authentication.
pub fn parse_addr(given: &str, allow_remote: bool) -> Result<SocketAddr, ViewError> {
    let bad = |msg: &str| ViewError::BadAddress {
        given: given.into(),
        msg: msg.into(),
    };
    let addr = if let Ok(port) = given.parse::<u16>() {
        SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port)
    } else {
        given
            .parse::<SocketAddr>()
            .map_err(|_| bad("expected PORT or ADDR:PORT, e.g. 127.0.0.1:8080"))?
    };
    if !addr.ip().is_loopback() && !allow_remote {
        return Err(bad(
            "not a loopback address; the page has no authentication (pass --http-allow-remote to serve it anyway)",
        ));
    }
    Ok(addr)
}

/// Listen on `addr` (port 0: any free port, see [`Server::addr`]) and serve
/// the page for `source` on the scenario's `map`.
pub fn serve(addr: SocketAddr, map: &MapView, source: Source) -> Result<Server, ViewError> {
    let listener =
        std::net::TcpListener::bind(addr).map_err(|source| ViewError::Bind { addr, source })?;
    listener
        .set_nonblocking(true)
        .map_err(|source| ViewError::Bind { addr, source })?;
    let local = listener
        .local_addr()
        .map_err(|source| ViewError::Bind { addr, source })?;
    let app = Arc::new(App {
        map: serde_json::to_string(map).expect("the map serializes"),
        live: match &source {
            Source::Live(h) => Some(h.clone()),
            Source::Replay(_) => None,
        },
        replay: match &source {
            Source::Replay(r) => Some(serde_json::to_string(r).expect("a replay serializes")),
            Source::Live(_) => None,
        },
    });
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(ViewError::Runtime)?;
    let router = Router::new()
        .route("/", get(index))
        .route("/app.js", get(app_js))
        .route("/style.css", get(style))
        .route("/api/map", get(map_doc))
        .route("/api/replay", get(replay_doc))
        .route("/api/events", get(events))
        .with_state(app);
    std::thread::Builder::new()
        .name("fortune-view".into())
        .spawn(move || {
            rt.block_on(async move {
                match tokio::net::TcpListener::from_std(listener) {
                    Ok(l) => {
                        if let Err(e) = axum::serve(l, router).await {
                            eprintln!("error: web view on {local}: {e}");
                        }
                    }
                    Err(e) => eprintln!("error: web view on {local}: {e}"),
                }
            })
        })
        .map_err(ViewError::Runtime)?;
    Ok(Server { addr: local })
}

fn text(kind: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind)], body).into_response()
}

fn json(body: String) -> Response {
    (
        [
            (header::CONTENT_TYPE, "application/json"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        body,
    )
        .into_response()
}

async fn index() -> Response {
    text("text/html; charset=utf-8", INDEX)
}

async fn app_js() -> Response {
    text("text/javascript; charset=utf-8", APP_JS)
}

async fn style() -> Response {
    text("text/css; charset=utf-8", STYLE)
}

async fn map_doc(State(app): State<Arc<App>>) -> Response {
    json(app.map.clone())
}

async fn replay_doc(State(app): State<Arc<App>>) -> Response {
    match &app.replay {
        Some(r) => json(r.clone()),
        None => (StatusCode::NOT_FOUND, "live view: no replay").into_response(),
    }
}

async fn events(State(app): State<Arc<App>>) -> Response {
    let Some(hub) = &app.live else {
        return (StatusCode::NOT_FOUND, "replay: no live events").into_response();
    };
    let (history, rx) = hub.subscribe();
    // The page starts afresh on `reset` (EventSource reconnects by itself
    // and gets the history again) and reconnects on `lagged`.
    let first: Arc<str> = Arc::from(r#"{"type":"reset"}"#);
    let queued: VecDeque<Arc<str>> = std::iter::once(first).chain(history).collect();
    let stream = futures_util::stream::unfold((queued, rx), |(mut queued, mut rx)| async move {
        let next = match queued.pop_front() {
            Some(t) => Some(t),
            None => match rx.recv().await {
                Ok(t) => Some(t),
                Err(broadcast::error::RecvError::Lagged(_)) => {
                    Some(Arc::from(r#"{"type":"lagged"}"#))
                }
                Err(broadcast::error::RecvError::Closed) => None,
            },
        };
        next.map(|t| {
            (
                Ok::<_, Infallible>(sse::Event::default().data(&*t)),
                (queued, rx),
            )
        })
    });
    Sse::new(stream)
        .keep_alive(KeepAlive::default())
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_default_to_loopback_and_remote_needs_consent() {
        assert_eq!(
            parse_addr("8080", false).unwrap(),
            "127.0.0.1:8080".parse().unwrap()
        );
        assert!(parse_addr("[::1]:9000", false).is_ok());
        let e = parse_addr("0.0.0.0:8080", false).unwrap_err().to_string();
        assert!(e.contains("loopback"), "{e}");
        assert!(parse_addr("0.0.0.0:8080", true).is_ok());
        let e = parse_addr("localhost", false).unwrap_err().to_string();
        assert!(e.contains("ADDR:PORT"), "{e}");
    }

    #[test]
    fn a_late_subscriber_gets_the_history_then_the_rest() {
        let hub = Hub::new();
        let done = |n| Event::Services {
            states: [("n".to_string(), format!("{n}"))].into(),
        };
        hub.send(&done(1));
        let (h, mut rx) = hub.subscribe();
        hub.send(&done(2));
        assert_eq!(h.len(), 1);
        assert!(h[0].contains("\"1\""));
        assert!(rx.try_recv().unwrap().contains("\"2\""));
    }

    #[test]
    fn old_frames_are_dropped_but_nothing_else() {
        let hub = Hub::new();
        hub.send(&Event::Services {
            states: Default::default(),
        });
        for slot in 0..FRAMES_KEPT as u32 + 5 {
            hub.send(&Event::Frame(crate::page::FrameView {
                slot,
                phase: "boundary",
                uavs: vec![],
                metrics: Default::default(),
            }));
        }
        let (h, _) = hub.subscribe();
        assert_eq!(h.len(), FRAMES_KEPT + 1);
        assert!(h[0].contains("services"));
        assert!(h[1].contains("\"slot\":5,"), "{}", h[1]);
    }
}
