//! The driver display: a web page served by the binary itself (HTML, CSS and JS embedded,
//! nothing from the network), updated live by server-sent events.
//!
//! A shell (the node now; the replay and the simulator) owns a [`DisplayFeed`]: it tells it
//! the stop targets and vehicle states it hands to the advisor and every advice the advisor
//! returns; the feed builds a [`DisplayFrame`] ([`FrameBuilder`]) and publishes it to the
//! [`DisplayServer`]'s thread without waiting ([`DisplayHandle::publish`]).
//!
//! The server binds 127.0.0.1 unless told otherwise; a non-loopback address needs
//! `--display-allow-remote` (the page has no authentication) and is announced at
//! start-up.

pub mod frame;
pub mod server;

pub use frame::{DisplayFrame, FrameBuilder};
pub use server::{DisplayHandle, DisplayServer};

use anyhow::{bail, Result};
use clap::Args;
use speed_advisor::advisor::{Advice, StopTarget, VehicleState};
use std::net::{IpAddr, Ipv4Addr, SocketAddr};

/// The default display address of a bare `--display`.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8080";

/// Parses a display address: `HOST:PORT` (an IP address), `localhost:PORT`, or a bare
/// `PORT` on 127.0.0.1.
pub fn parse_addr(s: &str) -> Result<SocketAddr, String> {
    let s = s.trim();
    if s.starts_with("--") {
        return Err(format!(
            "`--display` took `{s}` as its address: before `{s}`, write the address \
             (`--display {DEFAULT_ADDR} {s} …`)"
        ));
    }
    if let Ok(port) = s.parse::<u16>() {
        return Ok(SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port));
    }
    if let Some(port) = s.strip_prefix("localhost:") {
        let port: u16 = port.parse().map_err(|e| format!("port `{port}`: {e}"))?;
        return Ok(SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port));
    }
    s.parse()
        .map_err(|e| format!("`{s}` is not HOST:PORT, localhost:PORT or PORT: {e}"))
}

/// The display options shared by `node`, `replay` and `simulate`.
#[derive(Debug, Clone, Args)]
pub struct DisplayArgs {
    /// Serve the driver display at ADDR (`HOST:PORT`, `localhost:PORT` or `PORT`;
    /// `--display` alone: 127.0.0.1:8080; give the address when `--ros-args` follows).
    /// Open http://ADDR/ in a browser.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = DEFAULT_ADDR,
        value_parser = parse_addr
    )]
    pub display: Option<SocketAddr>,
    /// Allow a `--display` address other than loopback (anyone on that network can then
    /// see the page; it has no authentication).
    #[arg(long)]
    pub display_allow_remote: bool,
}

impl DisplayArgs {
    /// Starts the server if `--display` was given, checking the address and saying on
    /// stderr where the page is.
    pub fn start(&self) -> Result<Option<DisplayHandle>> {
        let Some(addr) = self.display else {
            return Ok(None);
        };
        let remote = !addr.ip().is_loopback();
        if remote && !self.display_allow_remote {
            bail!(
                "--display {addr} is not a loopback address: add --display-allow-remote to \
                 serve the display to other machines"
            );
        }
        let handle = DisplayServer::start(addr)?;
        let bound = handle.local_addr();
        eprintln!("display: http://{bound}/");
        if remote {
            eprintln!(
                "display: WARNING: serving on {bound}, reachable from other machines \
                 (no authentication)"
            );
        }
        Ok(Some(handle))
    }
}

/// A shell's connection to the display: feed it what the advisor is fed and what it
/// returns; it publishes one frame per advice.
#[derive(Debug)]
pub struct DisplayFeed {
    handle: DisplayHandle,
    builder: FrameBuilder,
    state: Option<VehicleState>,
}

impl DisplayFeed {
    /// A feed publishing to `handle`, building frames with `builder`.
    pub fn new(handle: DisplayHandle, builder: FrameBuilder) -> Self {
        Self {
            handle,
            builder,
            state: None,
        }
    }

    /// A stop target handed to the advisor at `now_s`.
    pub fn on_stop_target(&mut self, now_s: f64, target: &StopTarget) {
        self.builder.on_stop_target(now_s, target);
    }

    /// A vehicle state handed to the advisor.
    pub fn on_vehicle_state(&mut self, state: &VehicleState) {
        self.state = Some(*state);
    }

    /// An advice computed at `now_s`: builds its frame and publishes it (never blocks).
    pub fn on_advice(&mut self, now_s: f64, advice: &Advice) {
        let frame = self.builder.frame(now_s, advice, self.state.as_ref());
        self.handle.publish(frame);
    }

    /// The server.
    pub fn handle(&self) -> &DisplayHandle {
        &self.handle
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses() {
        assert_eq!(parse_addr("8081").unwrap().to_string(), "127.0.0.1:8081");
        assert_eq!(
            parse_addr("localhost:9000").unwrap().to_string(),
            "127.0.0.1:9000"
        );
        assert_eq!(parse_addr("0.0.0.0:80").unwrap().to_string(), "0.0.0.0:80");
        assert!(parse_addr("example.org:80").is_err());
        let a = DisplayArgs {
            display: Some(parse_addr("0.0.0.0:0").unwrap()),
            display_allow_remote: false,
        };
        assert!(a
            .start()
            .unwrap_err()
            .to_string()
            .contains("--display-allow-remote"));
    }
}
