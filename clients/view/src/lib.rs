//! fortune-view: the operator's web page. One page serves two sources: a
//! running deployment (`fortune-monitor --http`, pushed live as server-sent
//! events) and a finished mission record (`fortune replay`, the whole
//! timeline at once, played with a slider). Both describe the mission with
//! the same JSON documents ([`page`]), so what an operator sees live and in
//! a replay is drawn by the same code.
//!
//! Every script and style is compiled into the binary: the page works on a
//! ground station without internet.

pub mod page;
pub mod progress;
mod server;

pub use server::{Hub, Server, Source, parse_addr, serve};

use std::net::SocketAddr;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ViewError {
    #[error("--http {given}: {msg}")]
    BadAddress { given: String, msg: String },
    #[error("--http {addr}: cannot listen: {source}")]
    Bind {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("starting the web server: {0}")]
    Runtime(#[source] std::io::Error),
}
