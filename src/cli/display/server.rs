//! A small HTTP/1.1 server for the driver display: the embedded page, the latest frame
//! as JSON, and a server-sent-events stream of frames.
//!
//! It runs on its own thread with its own single-threaded tokio runtime, so that it never
//! shares a thread or an executor with the advisor. Frames go through a
//! [`tokio::sync::watch`] channel: [`DisplayHandle::publish`] replaces the latest frame
//! and returns at once; one task serializes each new frame to JSON once, and every viewer
//! sends the latest JSON when it can. A slow viewer skips frames; it never holds up the
//! advisor or the other viewers.
//!
//! Routes: `GET /` (the page), `GET /events` (`text/event-stream`: each frame as a
//! `data:` event, and an `event: ping` every 2 s so the page can tell a live connection
//! from a dead one), `GET /frame.json` (the latest frame, `null` before the first).

use super::DisplayFrame;
use anyhow::{Context as _, Result};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;

/// The page: HTML, CSS and JS in one file, embedded in the binary.
pub const PAGE_HTML: &str = include_str!("page.html");

/// How often an idle event stream sends a ping.
const PING_PERIOD: Duration = Duration::from_secs(2);
/// A viewer that cannot take an event for this long is disconnected.
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);
/// A request head must arrive within this time.
const READ_TIMEOUT: Duration = Duration::from_secs(5);
/// Largest request head accepted, bytes.
const MAX_HEAD: usize = 8192;

/// Starts the display's HTTP server.
#[derive(Debug)]
pub struct DisplayServer;

impl DisplayServer {
    /// Binds `addr` (port 0 picks a free port) and serves on a new thread. Returns once
    /// the socket is bound; bind errors are returned here.
    pub fn start(addr: SocketAddr) -> Result<DisplayHandle> {
        let listener = std::net::TcpListener::bind(addr)
            .with_context(|| format!("display: binding {addr}"))?;
        listener.set_nonblocking(true)?;
        let local = listener.local_addr()?;
        let (frames_tx, frames_rx) = watch::channel::<Option<Arc<DisplayFrame>>>(None);
        let viewers = Arc::new(AtomicUsize::new(0));
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let v = viewers.clone();
        std::thread::Builder::new()
            .name("display".into())
            .spawn(move || runtime.block_on(run(listener, frames_rx, v)))
            .context("display: starting its thread")?;
        Ok(DisplayHandle {
            frames: frames_tx,
            addr: local,
            viewers,
        })
    }
}

/// The advisor's side of a running display: publish frames, read the address. Dropping
/// it stops the server.
#[derive(Debug)]
pub struct DisplayHandle {
    frames: watch::Sender<Option<Arc<DisplayFrame>>>,
    addr: SocketAddr,
    viewers: Arc<AtomicUsize>,
}

impl DisplayHandle {
    /// Makes `frame` the latest frame. Never blocks on the viewers (it replaces a value
    /// behind a lock that readers hold only to clone a pointer); callable from sync code.
    pub fn publish(&self, frame: DisplayFrame) {
        self.frames.send_replace(Some(Arc::new(frame)));
    }

    /// The address the server is bound to (the actual port when 0 was asked for).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The number of connected event-stream viewers.
    pub fn viewers(&self) -> usize {
        self.viewers.load(Ordering::Relaxed)
    }
}

async fn run(
    listener: std::net::TcpListener,
    mut frames: watch::Receiver<Option<Arc<DisplayFrame>>>,
    viewers: Arc<AtomicUsize>,
) {
    let Ok(listener) = TcpListener::from_std(listener) else {
        eprintln!("display: the listener could not be registered; display off");
        return;
    };
    let (json_tx, json_rx) = watch::channel::<Option<Arc<str>>>(None);
    // Serialize each new frame once, for every viewer; ends when the handle is dropped.
    let serializer = async move {
        while frames.changed().await.is_ok() {
            let frame = frames.borrow_and_update().clone();
            if let Some(f) = frame {
                match serde_json::to_string(&*f) {
                    Ok(s) => {
                        json_tx.send_replace(Some(Arc::from(s)));
                    }
                    Err(e) => eprintln!("display: frame not serialized: {e}"),
                }
            }
        }
    };
    let accept = async move {
        loop {
            match listener.accept().await {
                Ok((sock, _)) => {
                    let _ = sock.set_nodelay(true);
                    tokio::spawn(connection(sock, json_rx.clone(), viewers.clone()));
                }
                Err(e) => {
                    eprintln!("display: accept: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        }
    };
    tokio::select! {
        _ = serializer => {}
        _ = accept => {}
    }
}

/// Reads a request head; returns its method and path (without the query).
async fn read_head(sock: &mut TcpStream) -> Option<(String, String)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    while !buf.windows(4).any(|w| w == b"\r\n\r\n") {
        if buf.len() > MAX_HEAD {
            return None;
        }
        let n = sock.read(&mut chunk).await.ok()?;
        if n == 0 {
            return None;
        }
        buf.extend_from_slice(&chunk[..n]);
    }
    let head = String::from_utf8_lossy(&buf);
    let mut parts = head.lines().next()?.split_whitespace();
    let method = parts.next()?.to_string();
    let target = parts.next()?;
    let path = target.split('?').next().unwrap_or("/").to_string();
    Some((method, path))
}

async fn respond(sock: &mut TcpStream, status: &str, ctype: &str, body: &[u8], head_only: bool) {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {ctype}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let _ = tokio::time::timeout(WRITE_TIMEOUT, async {
        sock.write_all(head.as_bytes()).await?;
        if !head_only {
            sock.write_all(body).await?;
        }
        sock.shutdown().await
    })
    .await;
}

async fn connection(
    mut sock: TcpStream,
    json: watch::Receiver<Option<Arc<str>>>,
    viewers: Arc<AtomicUsize>,
) {
    let Ok(Some((method, path))) = tokio::time::timeout(READ_TIMEOUT, read_head(&mut sock)).await
    else {
        return;
    };
    let head_only = method == "HEAD";
    if method != "GET" && !head_only {
        respond(
            &mut sock,
            "405 Method Not Allowed",
            "text/plain",
            b"GET only\n",
            false,
        )
        .await;
        return;
    }
    match path.as_str() {
        "/" | "/index.html" => {
            respond(
                &mut sock,
                "200 OK",
                "text/html; charset=utf-8",
                PAGE_HTML.as_bytes(),
                head_only,
            )
            .await
        }
        "/frame.json" => {
            let body = json.borrow().clone();
            let body = body.as_deref().unwrap_or("null");
            respond(
                &mut sock,
                "200 OK",
                "application/json",
                body.as_bytes(),
                head_only,
            )
            .await
        }
        "/events" if !head_only => {
            viewers.fetch_add(1, Ordering::Relaxed);
            let _ = events(&mut sock, json).await;
            viewers.fetch_sub(1, Ordering::Relaxed);
        }
        _ => {
            respond(
                &mut sock,
                "404 Not Found",
                "text/plain",
                b"not found\n",
                head_only,
            )
            .await
        }
    }
}

async fn write_timed(sock: &mut TcpStream, bytes: &[u8]) -> std::io::Result<()> {
    match tokio::time::timeout(WRITE_TIMEOUT, sock.write_all(bytes)).await {
        Ok(r) => r,
        Err(_) => Err(std::io::ErrorKind::TimedOut.into()),
    }
}

/// The event stream: the latest frame at once, then every new one, and pings.
async fn events(
    sock: &mut TcpStream,
    mut json: watch::Receiver<Option<Arc<str>>>,
) -> std::io::Result<()> {
    write_timed(
        sock,
        b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n\
          Connection: keep-alive\r\nX-Accel-Buffering: no\r\n\r\nretry: 1000\n\n",
    )
    .await?;
    let mut ping = tokio::time::interval(PING_PERIOD);
    let mut buf = Vec::new();
    loop {
        let latest = json.borrow_and_update().clone();
        if let Some(s) = latest {
            buf.clear();
            buf.extend_from_slice(b"data: ");
            buf.extend_from_slice(s.as_bytes());
            buf.extend_from_slice(b"\n\n");
            write_timed(sock, &buf).await?;
        }
        loop {
            tokio::select! {
                r = json.changed() => {
                    if r.is_err() {
                        return Ok(());
                    }
                    break;
                }
                _ = ping.tick() => write_timed(sock, b"event: ping\ndata: \n\n").await?,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::display::frame::{AlertLevel, Cue};
    use std::io::{BufRead as _, BufReader, Read as _, Write as _};

    fn frame(seq: u64) -> DisplayFrame {
        DisplayFrame {
            seq,
            time_s: 1.0,
            stop_id: 1,
            status: "OPTIMAL",
            detail: String::new(),
            has_plan: true,
            alert_level: AlertLevel::None,
            alert: "",
            advised_speed_mps: 5.0,
            current_speed_mps: Some(4.0),
            cue: Cue::Hold,
            distance_to_go_m: Some(100.0),
            segment_distance_m: Some(200.0),
            target_arrival_s: Some(30.0),
            time_to_target_s: Some(29.0),
            planned_arrival_s: Some(30.0),
            reachable: true,
            plan: vec![[100.0, 5.0], [0.0, 0.0]],
            typical: vec![],
            used_energy_j: 1.0,
            predicted_energy_j: 2.0,
            segment_energy_j: 3.0,
            typical_energy_j: 4.0,
            saving_pct: 25.0,
            saved_so_far_j: None,
        }
    }

    fn get(addr: SocketAddr, path: &str) -> String {
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        write!(s, "GET {path} HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        let mut out = String::new();
        s.read_to_string(&mut out).unwrap();
        out
    }

    #[test]
    fn serves_the_page_the_frame_and_events() {
        let h = DisplayServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = h.local_addr();
        let page = get(addr, "/");
        assert!(
            page.starts_with("HTTP/1.1 200") && page.contains("<canvas"),
            "{page}"
        );
        assert!(get(addr, "/frame.json").ends_with("null"));
        assert!(get(addr, "/nope").starts_with("HTTP/1.1 404"));
        h.publish(frame(1));
        let t0 = std::time::Instant::now();
        while !get(addr, "/frame.json").contains("\"seq\":1") {
            assert!(t0.elapsed() < Duration::from_secs(5));
            std::thread::sleep(Duration::from_millis(10));
        }
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        write!(s, "GET /events HTTP/1.1\r\n\r\n").unwrap();
        let mut r = BufReader::new(s);
        let mut next_data = || loop {
            let mut line = String::new();
            r.read_line(&mut line).unwrap();
            if let Some(d) = line.strip_prefix("data: {") {
                return d.to_string();
            }
        };
        assert!(next_data().contains("\"seq\":1"));
        assert_eq!(h.viewers(), 1);
        h.publish(frame(2));
        h.publish(frame(3));
        // Only the latest frame matters; 2 may be skipped.
        let d = next_data();
        assert!(d.contains("\"seq\":2") || d.contains("\"seq\":3"), "{d}");
    }
}
