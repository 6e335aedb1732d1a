//! A field client's way to a ground station on another host: with
//! `--bridge-connect quic/ADDR:PORT` a client (fortune-inject,
//! fortune-monitor) starts `fortune-bridge connect` for a deployment of its
//! own on this host and then works on that deployment as it would on the
//! station. The bridge is a process of its own, so the clients do not link
//! zenoh; each client has its own bridge and deployment, so two clients on
//! one host never carry a message twice.

use crate::service::{bad, bin_dir, die_with_parent, terminate};
use anyhow::{Context, Result};
use std::ffi::OsString;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Bad bridge input: what is wrong and where.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BridgeInputError {
    #[error(
        "{flag} {got}: zenoh 1.10's TLS link is unsound under two-way traffic (eclipse-zenoh/zenoh#2557: it reads and writes one rustls stream from two tasks); here it aborted the bridge within 15 s at 100 alerts/s. Use quic/ADDR:PORT: TLS 1.3 with the same certificates, on UDP"
    )]
    TlsLink { flag: &'static str, got: String },
    #[error(
        "{flag} {got}: a bridge endpoint is quic/ADDR:PORT (an IP address and a UDP port, e.g. quic/127.0.0.1:7447); there is no unauthenticated transport"
    )]
    Endpoint { flag: &'static str, got: String },
    #[error("{flag} needs --bridge-ca, --bridge-cert and --bridge-key")]
    MissingFiles { flag: &'static str },
    #[error("{flag} {}: {why}", path.display())]
    File {
        flag: &'static str,
        path: PathBuf,
        why: String,
    },
}

/// A checked `quic/ADDR:PORT`: QUIC carries TLS 1.3, so both ends prove
/// themselves with the operator's certificates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Endpoint(pub SocketAddr);

impl Endpoint {
    pub fn parse(flag: &'static str, s: &str) -> Result<Self, BridgeInputError> {
        let got = || s.to_string();
        if s.starts_with("tls/") {
            return Err(BridgeInputError::TlsLink { flag, got: got() });
        }
        let bad = || BridgeInputError::Endpoint { flag, got: got() };
        let addr = s.strip_prefix("quic/").ok_or_else(bad)?;
        addr.parse::<SocketAddr>().map(Endpoint).map_err(|_| bad())
    }

    pub fn locator(&self) -> String {
        format!("quic/{}", self.0)
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.locator())
    }
}

/// The operator's CA and one end's certificate and key (PEM files).
#[derive(Clone, Debug, PartialEq)]
pub struct TlsFiles {
    pub ca: PathBuf,
    pub cert: PathBuf,
    pub key: PathBuf,
}

impl TlsFiles {
    /// Every file can be read and looks like PEM: zenoh's own errors for a
    /// bad file come late and name no file.
    pub fn check(&self) -> Result<(), BridgeInputError> {
        for (flag, path, tag) in [
            ("--bridge-ca", &self.ca, "CERTIFICATE"),
            ("--bridge-cert", &self.cert, "CERTIFICATE"),
            ("--bridge-key", &self.key, "PRIVATE KEY"),
        ] {
            let text = std::fs::read_to_string(path).map_err(|e| BridgeInputError::File {
                flag,
                path: path.clone(),
                why: format!("cannot read it: {e}"),
            })?;
            if !text.contains("-----BEGIN") || !text.contains(tag) {
                return Err(BridgeInputError::File {
                    flag,
                    path: path.clone(),
                    why: format!("not a PEM file with a {tag}"),
                });
            }
        }
        Ok(())
    }
}

/// One end's bridge flags, checked: the endpoint and the operator's
/// files, each a readable PEM file.
#[derive(Clone, Debug, PartialEq)]
pub struct BridgeEnd {
    pub endpoint: Endpoint,
    pub tls: TlsFiles,
}

impl BridgeEnd {
    /// The end given by the endpoint flag `flag` and the `[ca, cert, key]`
    /// flags; `None` when `flag` was not given.
    pub fn from_flags(
        flag: &'static str,
        endpoint: Option<&str>,
        [ca, cert, key]: [&Option<PathBuf>; 3],
    ) -> Result<Option<Self>, BridgeInputError> {
        let Some(ep) = endpoint else {
            return Ok(None);
        };
        let endpoint = Endpoint::parse(flag, ep)?;
        let (Some(ca), Some(cert), Some(key)) = (ca, cert, key) else {
            return Err(BridgeInputError::MissingFiles { flag });
        };
        let tls = TlsFiles {
            ca: ca.clone(),
            cert: cert.clone(),
            key: key.clone(),
        };
        tls.check()?;
        Ok(Some(Self { endpoint, tls }))
    }

    /// fortune-bridge's arguments for this end: `side` (`listen` or
    /// `connect`), the endpoint and the three files.
    pub fn bridge_args(&self, side: &str) -> Vec<OsString> {
        vec![
            side.into(),
            self.endpoint.locator().into(),
            "--bridge-ca".into(),
            self.tls.ca.clone().into(),
            "--bridge-cert".into(),
            self.tls.cert.clone().into(),
            "--bridge-key".into(),
            self.tls.key.clone().into(),
        ]
    }
}

#[derive(clap::Args, Clone, Debug, Default, PartialEq)]
pub struct BridgeArgs {
    /// Reach a ground station on another host through its bridge
    /// (`fortune up --bridge-listen`): quic/ADDR:PORT. Starts
    /// fortune-bridge for a deployment of this process's own; needs
    /// --bridge-ca, --bridge-cert and --bridge-key (see docs/security.md).
    #[arg(long, value_name = "quic/ADDR:PORT", requires_all = ["bridge_ca", "bridge_cert", "bridge_key"])]
    pub bridge_connect: Option<String>,
    /// The operator's CA certificate (PEM).
    #[arg(long, value_name = "FILE", requires = "bridge_connect")]
    pub bridge_ca: Option<PathBuf>,
    /// This host's certificate (PEM), signed by the CA.
    #[arg(long, value_name = "FILE", requires = "bridge_connect")]
    pub bridge_cert: Option<PathBuf>,
    /// This host's private key (PEM).
    #[arg(long, value_name = "FILE", requires = "bridge_connect")]
    pub bridge_key: Option<PathBuf>,
}

/// A running field bridge; stopped (SIGTERM, then SIGKILL) when dropped.
pub struct FieldBridge {
    child: Child,
    /// The deployment the client must use.
    pub deployment: String,
}

impl BridgeArgs {
    /// Start the bridge if asked; wait until it is connected to the
    /// station and subscribed (at most `timeout`).
    pub fn start(&self, deployment: &str, timeout: Duration) -> Result<Option<FieldBridge>> {
        let Some(end) = BridgeEnd::from_flags(
            "--bridge-connect",
            self.bridge_connect.as_deref(),
            [&self.bridge_ca, &self.bridge_cert, &self.bridge_key],
        )
        .map_err(|e| bad(e.to_string()))?
        else {
            return Ok(None);
        };
        let ep = end.endpoint;
        // A deployment of this process's own (at most 48 characters).
        let own: String = format!("{}-f{}", deployment, std::process::id());
        let own = if own.len() > 48 {
            format!("field-{}", std::process::id())
        } else {
            own
        };
        let exe = bin_dir().join("fortune-bridge");
        if !exe.exists() {
            return Err(bad(format!(
                "--bridge-connect needs fortune-bridge next to this program (in {}); build the workspace",
                exe.parent().unwrap_or(Path::new(".")).display()
            )));
        }
        let mut cmd = Command::new(&exe);
        // The bridge goes with its client.
        let mut child = die_with_parent(&mut cmd)
            .args(end.bridge_args("connect"))
            .arg("--deployment")
            .arg(&own)
            .arg("--connect-s")
            .arg(timeout.as_secs_f64().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        let stdout = child.stdout.take().context("the bridge's stdout")?;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if line.contains(r#""ready":true"#) {
                    let _ = tx.send(());
                }
            }
        });
        let t = Instant::now();
        let mut bridge = FieldBridge {
            child,
            deployment: own,
        };
        loop {
            if rx.recv_timeout(Duration::from_millis(50)).is_ok() {
                return Ok(Some(bridge));
            }
            if let Some(st) = bridge.child.try_wait()? {
                return Err(if st.code() == Some(2) {
                    bad(format!(
                        "fortune-bridge refused its input ({st}); see its message above"
                    ))
                } else {
                    anyhow::anyhow!("fortune-bridge ended ({st}) before it reached {ep}")
                });
            }
            // The bridge keeps trying for `timeout` itself; a little more
            // for its start.
            if t.elapsed() > timeout + Duration::from_secs(10) {
                return Err(anyhow::anyhow!(
                    "fortune-bridge did not reach {ep} within {:.0} s",
                    t.elapsed().as_secs_f64()
                ));
            }
        }
    }
}

impl Drop for FieldBridge {
    fn drop(&mut self) {
        terminate(&mut self.child, Duration::from_secs(3));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_quic_endpoints_with_an_address_and_a_port_are_taken() {
        assert_eq!(
            Endpoint::parse("--x", "quic/127.0.0.1:7447")
                .unwrap()
                .locator(),
            "quic/127.0.0.1:7447"
        );
        assert_eq!(
            Endpoint::parse("--x", "quic/[::1]:9").unwrap().locator(),
            "quic/[::1]:9"
        );
        for bad in [
            "tcp/127.0.0.1:7447",
            "127.0.0.1:7447",
            "quic/127.0.0.1",
            "quic/host:1",
            "",
        ] {
            let e = Endpoint::parse("--bridge-listen", bad).unwrap_err();
            assert!(
                matches!(e, BridgeInputError::Endpoint { .. })
                    && e.to_string().starts_with("--bridge-listen "),
                "{e}"
            );
        }
        let e = Endpoint::parse("--bridge-listen", "tls/127.0.0.1:7447").unwrap_err();
        assert!(e.to_string().contains("zenoh#2557"), "{e}");
    }

    #[test]
    fn missing_or_wrong_files_are_named() {
        let dir = std::env::temp_dir().join(format!("bridge-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let pem = dir.join("c.pem");
        std::fs::write(
            &pem,
            "-----BEGIN CERTIFICATE-----\nx\n-----END CERTIFICATE-----\n",
        )
        .unwrap();
        let files = TlsFiles {
            ca: pem.clone(),
            cert: pem.clone(),
            key: dir.join("nope.key"),
        };
        let e = files.check().unwrap_err();
        assert!(
            matches!(
                e,
                BridgeInputError::File {
                    flag: "--bridge-key",
                    ..
                }
            ),
            "{e}"
        );
        let files = TlsFiles {
            key: pem.clone(),
            ..files
        };
        let e = files.check().unwrap_err();
        assert!(e.to_string().contains("PRIVATE KEY"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bridge_end_needs_its_endpoint_and_all_three_files() {
        let dir = std::env::temp_dir().join(format!("bridge-end-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cert = dir.join("c.pem");
        let key = dir.join("k.pem");
        std::fs::write(&cert, "-----BEGIN CERTIFICATE-----\nx\n").unwrap();
        std::fs::write(&key, "-----BEGIN PRIVATE KEY-----\nx\n").unwrap();
        let (ca, cert, key) = (Some(cert.clone()), Some(cert), Some(key));
        let none = BridgeEnd::from_flags("--bridge-listen", None, [&ca, &cert, &key]).unwrap();
        assert_eq!(none, None);
        let e = BridgeEnd::from_flags(
            "--bridge-listen",
            Some("quic/127.0.0.1:7"),
            [&ca, &None, &key],
        )
        .unwrap_err();
        assert_eq!(
            e,
            BridgeInputError::MissingFiles {
                flag: "--bridge-listen"
            }
        );
        let end = BridgeEnd::from_flags(
            "--bridge-listen",
            Some("quic/127.0.0.1:7"),
            [&ca, &cert, &key],
        )
        .unwrap()
        .unwrap();
        let args: Vec<String> = end
            .bridge_args("listen")
            .into_iter()
            .map(|a| a.into_string().unwrap())
            .collect();
        let p = |o: &Option<PathBuf>| o.as_ref().unwrap().display().to_string();
        assert_eq!(
            args,
            [
                "listen".to_string(),
                "quic/127.0.0.1:7".into(),
                "--bridge-ca".into(),
                p(&ca),
                "--bridge-cert".into(),
                p(&cert),
                "--bridge-key".into(),
                p(&key),
            ]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
