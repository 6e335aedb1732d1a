//! The zenoh session of a bridge: QUIC only (TLS 1.3), both ends
//! authenticated by certificates of one CA the operator provides (mTLS),
//! no scouting (a bridge talks only to the endpoint it is given, never to
//! what it finds by multicast), no other transport compiled in.

use crate::Side;
use fortune_wire::bridge::{BridgeInputError, Endpoint, TlsFiles};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The user's input (exit code 2).
    #[error(transparent)]
    Input(#[from] BridgeInputError),
    #[error("zenoh refused the configuration at {key}: {why}")]
    Zenoh { key: &'static str, why: String },
}

fn abs(p: &Path) -> String {
    std::path::absolute(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

/// A JSON string literal of `s`.
fn quoted(s: &str) -> String {
    let mut out = String::from('"');
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// The zenoh configuration of one side.
pub fn zenoh_config(
    side: Side,
    ep: Endpoint,
    tls: &TlsFiles,
) -> Result<zenoh::Config, ConfigError> {
    tls.check()?;
    let mut c = zenoh::Config::default();
    let mut set = |key: &'static str, value: String| {
        c.insert_json5(key, &value).map_err(|e| ConfigError::Zenoh {
            key,
            why: e.to_string(),
        })
    };
    let locator = format!("[{}]", quoted(&ep.locator()));
    match side {
        Side::Station => {
            // A router forwards between field hosts too (one host's alerts
            // reach another host's monitor).
            set("mode", quoted("router"))?;
            set("listen/endpoints", locator)?;
            set("connect/endpoints", "[]".into())?;
        }
        Side::Field => {
            set("mode", quoted("client"))?;
            set("listen/endpoints", "[]".into())?;
            set("connect/endpoints", locator)?;
            // One try of 2 s per open; the caller retries on top. Once
            // connected, a client re-connects on its own when the link
            // drops (a restarted station bridge).
            set("connect/timeout_ms", "{ client: 2000 }".into())?;
        }
    }
    set("scouting/multicast/enabled", "false".into())?;
    set("scouting/gossip/enabled", "false".into())?;
    // QUIC takes its certificates from the TLS section.
    set(
        "transport/link/tls/root_ca_certificate",
        quoted(&abs(&tls.ca)),
    )?;
    set("transport/link/tls/enable_mtls", "true".into())?;
    set("transport/link/tls/verify_name_on_connect", "true".into())?;
    let (cert_key, key_key) = match side {
        Side::Station => (
            "transport/link/tls/listen_certificate",
            "transport/link/tls/listen_private_key",
        ),
        Side::Field => (
            "transport/link/tls/connect_certificate",
            "transport/link/tls/connect_private_key",
        ),
    };
    set(cert_key, quoted(&abs(&tls.cert)))?;
    set(key_key, quoted(&abs(&tls.key)))?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_strings_are_escaped() {
        assert_eq!(quoted(r#"a"b\c"#), r#""a\"b\\c""#);
    }

    #[test]
    fn a_configuration_names_the_certificates_of_its_side() {
        let dir = std::env::temp_dir().join(format!("bridge-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let pem = dir.join("c.pem");
        let key = dir.join("k.key");
        std::fs::write(
            &pem,
            "-----BEGIN CERTIFICATE-----\nx\n-----END CERTIFICATE-----\n",
        )
        .unwrap();
        std::fs::write(
            &key,
            "-----BEGIN PRIVATE KEY-----\nx\n-----END PRIVATE KEY-----\n",
        )
        .unwrap();
        let files = TlsFiles {
            ca: pem.clone(),
            cert: pem.clone(),
            key: key.clone(),
        };
        let ep = Endpoint::parse("--x", "quic/127.0.0.1:7447").unwrap();
        let station = zenoh_config(Side::Station, ep, &files).unwrap().to_string();
        let field = zenoh_config(Side::Field, ep, &files).unwrap().to_string();
        assert!(
            station.contains("listen_private_key") && station.contains("k.key"),
            "{station}"
        );
        assert!(
            field.contains("connect_private_key") && field.contains("k.key"),
            "{field}"
        );
        for c in [&station, &field] {
            assert!(c.contains("quic/127.0.0.1:7447"));
            assert!(c.contains(r#""enable_mtls":true"#), "{c}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
