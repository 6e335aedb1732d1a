//! fortune-bridge: carries a deployment's field-client topics between a
//! ground station and field hosts over zenoh with mutual TLS.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use fortune_bridge::config::{ConfigError, zenoh_config};
use fortune_bridge::{Side, forward};
use fortune_wire::bridge::{Endpoint, TlsFiles};
use fortune_wire::service::{self as common, bad};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// FORTUNE bridge. On the ground station, `listen` carries the alerts,
/// boundary closes and counts of field hosts into the station's
/// deployment, and its decisions, fleet state, plans, windows, path
/// updates and heartbeats out to them. On a field host, `connect` does
/// the reverse for the host's own deployment, where fortune-inject and
/// fortune-monitor run as on the station (they start one themselves with
/// --bridge-connect). Both ends prove themselves with certificates of the
/// operator's CA (mutual TLS); a peer without one is refused. The control
/// topic never crosses: a field host cannot stop the station.
#[derive(Parser)]
#[command(name = "fortune-bridge", version)]
struct Args {
    #[command(subcommand)]
    side: SideCmd,
}

#[derive(Subcommand)]
enum SideCmd {
    /// Ground station: listen for field hosts on quic/ADDR:PORT.
    Listen(End),
    /// Field host: connect to the station at quic/ADDR:PORT.
    Connect {
        #[command(flatten)]
        end: End,
        /// Keep trying to reach the station for this long at start.
        #[arg(long, default_value_t = 30.0, value_name = "S")]
        connect_s: f64,
    },
}

#[derive(clap::Args)]
struct End {
    /// quic/ADDR:PORT (an IP address and a UDP port; the station's
    /// certificate must name the address).
    endpoint: String,
    /// This host's deployment.
    #[arg(long, env = fortune_interfaces::DEPLOYMENT_ENV, default_value = "default")]
    deployment: String,
    /// The operator's CA certificate (PEM): a peer's certificate must be
    /// signed by it.
    #[arg(long = "bridge-ca", value_name = "FILE")]
    ca: PathBuf,
    /// This end's certificate (PEM), signed by the CA.
    #[arg(long = "bridge-cert", value_name = "FILE")]
    cert: PathBuf,
    /// This end's private key (PEM).
    #[arg(long = "bridge-key", value_name = "FILE")]
    key: PathBuf,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let _log = common::init_logging("bridge");
    common::exit(run(a))
}

fn run(a: Args) -> Result<()> {
    let (side, end, connect_s) = match a.side {
        SideCmd::Listen(e) => (Side::Station, e, None),
        SideCmd::Connect { end, connect_s } => (Side::Field, end, Some(connect_s)),
    };
    let flag = match side {
        Side::Station => "listen",
        Side::Field => "connect",
    };
    let ep = Endpoint::parse(flag, &end.endpoint).map_err(|e| bad(e.to_string()))?;
    let tls = TlsFiles {
        ca: end.ca,
        cert: end.cert,
        key: end.key,
    };
    let cfg = zenoh_config(side, ep, &tls).map_err(|e| match e {
        ConfigError::Input(e) => bad(e.to_string()),
        e => anyhow::anyhow!(e),
    })?;
    let dep = common::deployment(&end.deployment)?;
    let session = match connect_s {
        None => zenoh::open(cfg)
            .wait()
            .map_err(|e| anyhow::anyhow!("cannot listen on {ep}: {e}"))?,
        Some(s) => {
            let limit = common::seconds("--connect-s", s, common::MAX_WAIT_S)?;
            let t = Instant::now();
            loop {
                match zenoh::open(cfg.clone()).wait() {
                    Ok(s) => break s,
                    Err(e) if t.elapsed() >= limit => {
                        return Err(anyhow::anyhow!(
                            "cannot reach the station at {ep} after {:.0} s: {e} (is its bridge listening, and are both certificates signed by the CA of --bridge-ca?)",
                            t.elapsed().as_secs_f64()
                        ));
                    }
                    Err(e) => {
                        tracing::info!("station not reached yet ({e}); retrying");
                        std::thread::sleep(Duration::from_millis(200));
                    }
                }
            }
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    let counts = Arc::new(forward::Counts::default());
    let side_name = match side {
        Side::Station => "station",
        Side::Field => "field",
    };
    let r = forward::run(side, &dep, &session, stop, counts.clone(), || {
        // One line for whoever started it: both loops are subscribed.
        println!(
            r#"{{"ready":true,"side":"{side_name}","endpoint":"{ep}","deployment":"{}"}}"#,
            dep.name()
        );
        let _ = std::io::stdout().flush();
        tracing::info!(%ep, side = side_name, "bridge ready");
    });
    let _ = session.close().wait();
    println!(r#"{{"counts":{}}}"#, counts.json());
    tracing::info!(counts = %counts.json(), "bridge stopped");
    let _ = dep.remove_files();
    r.context("bridge")
}
