//! `[transport.zenoh]`: the config table, its translation into a zenoh config, and the checks
//! of its endpoints before zenoh sees them.

use zenoh::config::{EndPoint, WhatAmI};

use super::acl::access_control;
use super::{ActorIds, NetError, Role, TlsConfig};

/// Link protocols compiled into this build's zenoh (`features = ["transport_tcp",
/// "transport_tls"]`).
const SUPPORTED_PROTOCOLS: &[&str] = &["tcp", "tls"];

/// Room for zenoh's framing of one message beyond its payload, added to
/// [`ZenohConfig::max_message_bytes`] for zenoh's own bound.
const ZENOH_FRAMING_BYTES: usize = 64 << 10;

/// `[transport.zenoh]` config table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohConfig {
    /// "peer" (default) or "client" (connect to a router) or "router".
    pub mode: String,
    /// Endpoints to listen on, e.g. ["tls/0.0.0.0:7447"] or ["tcp/127.0.0.1:7447"]; empty:
    /// none.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting (default false).
    pub multicast_scouting: bool,
    /// Mutual TLS and access control by certificate common name; required by `tls/`
    /// endpoints, and then every endpoint must be `tls/`. Absent: plain TCP, unauthenticated.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tls: Option<TlsConfig>,
    /// Largest message payload zenoh reassembles, in bytes (zenoh's own default: 1 GiB, its
    /// framing included; llpm adds 64 KiB for the framing). llpm sets
    /// it for its sessions from what the role receives: the run's rollout batch for a
    /// learner, 64 MiB of weights for an actor; set it here to lower it further.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_message_bytes: Option<usize>,
    /// Accept plain `tcp/` endpoints beyond loopback, and multicast scouting, without `tls`:
    /// unauthenticated and unencrypted links that anyone who reaches them can join (logged
    /// as a warning). Off (the default), such a config is refused before any traffic; plain
    /// `tcp/` to loopback (127.0.0.0/8, `::1`, `localhost`) is always allowed. Set by
    /// `--insecure` or, in a run config, `[transport] insecure = true` (a car's:
    /// `[car.zenoh] insecure = true`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub insecure: bool,
    /// With `tls`, on a learner or a router: the remote actor ids admitted, each bound to its
    /// certificate (`llpm-actor-<ID>` may put rollouts on `llpm/<run>/rollouts/<ID>` only),
    /// e.g. "0-15" or "3,5,8-10"; absent: [`DEFAULT_ACTOR_IDS`](super::DEFAULT_ACTOR_IDS).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actor_ids: Option<ActorIds>,
}

impl Default for ZenohConfig {
    fn default() -> Self {
        Self {
            mode: "peer".to_owned(),
            listen: Vec::new(),
            connect: Vec::new(),
            multicast_scouting: false,
            tls: None,
            max_message_bytes: None,
            insecure: false,
            actor_ids: None,
        }
    }
}

impl ZenohConfig {
    /// This config with `max_message_bytes` at most `bytes` (a smaller value set by the
    /// user stays).
    pub fn with_max_message_bytes(mut self, bytes: Option<usize>) -> Self {
        self.max_message_bytes = match (self.max_message_bytes, bytes) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        self
    }
}

impl ZenohConfig {
    /// Checks the table without reading any file: the mode, every endpoint
    /// (`<protocol>/<host>:<port>`, `tls/` exactly when `tls` is set, plain `tcp/` beyond
    /// loopback only with `insecure`), multicast scouting, a client's router. The same
    /// checks open every session, so a run can refuse a bad table before it starts.
    ///
    /// # Errors
    /// A [`NetError`] naming the field and endpoint at fault.
    pub fn validate(&self) -> Result<(), NetError> {
        check(self).map(|_| ())
    }
}

/// Translates our config into zenoh's, with nothing zenoh would add by default; with `tls`, the
/// access control of a session of `role`.
pub(super) fn zenoh_config(
    config: &ZenohConfig,
    role: Role,
) -> Result<(WhatAmI, zenoh::Config), NetError> {
    let mode = check(config)?;
    if let Some(tls) = &config.tls {
        tls.check_files()?;
    }
    Ok((mode, build(config, role)?))
}

/// The checks of [`ZenohConfig::validate`]; returns the mode.
fn check(config: &ZenohConfig) -> Result<WhatAmI, NetError> {
    let mode = match config.mode.as_str() {
        "peer" => WhatAmI::Peer,
        "client" => WhatAmI::Client,
        "router" => WhatAmI::Router,
        other => {
            return Err(NetError::Config {
                field: "mode".to_owned(),
                reason: format!(
                    "unknown mode {other:?} (expected \"peer\", \"client\" or \"router\")"
                ),
            })
        }
    };
    let endpoints = (config.listen.iter().map(|e| ("listen", e)))
        .chain(config.connect.iter().map(|e| ("connect", e)));
    for (field, endpoint) in endpoints {
        let (protocol, host) = check_endpoint(field, endpoint)?;
        let refuse = |reason: &str| NetError::Endpoint {
            field,
            endpoint: endpoint.clone(),
            reason: reason.to_owned(),
        };
        match (protocol.as_str(), &config.tls) {
            ("tls", None) => {
                return Err(refuse(
                    "a tls/ endpoint needs the transport.zenoh.tls table \
                     (root_ca, certificate, key; see `llpm certs`)",
                ))
            }
            // A plain listener next to TLS would let anyone in, unauthenticated.
            ("tcp", Some(_)) => {
                return Err(refuse(
                    "with transport.zenoh.tls set, every endpoint must be tls/ \
                     (a tcp/ one would be unauthenticated)",
                ))
            }
            ("tcp", None) if !config.insecure && !is_loopback(&host) => {
                return Err(NetError::Insecure {
                    field,
                    endpoint: endpoint.clone(),
                })
            }
            _ => {}
        }
    }
    if config.multicast_scouting && config.tls.is_none() && !config.insecure {
        return Err(NetError::Config {
            field: "multicast_scouting".to_owned(),
            reason: "multicast scouting without transport.zenoh.tls joins any plain peer on \
                     the local network; set the tls table, or pass --insecure \
                     ([transport] insecure = true) to accept that"
                .to_owned(),
        });
    }
    if mode == WhatAmI::Client && config.connect.is_empty() && !config.multicast_scouting {
        return Err(NetError::Config {
            field: "connect".to_owned(),
            reason: "client mode needs a router endpoint to connect to (or multicast_scouting)"
                .to_owned(),
        });
    }
    Ok(mode)
}

/// The body of [`zenoh_config`] after the checks.
fn build(config: &ZenohConfig, role: Role) -> Result<zenoh::Config, NetError> {
    let mut zconfig = zenoh::Config::default();
    let mut set = |key: &str, value: serde_json::Value| {
        zconfig
            .insert_json5(key, &value.to_string())
            .map_err(|e| NetError::Config {
                field: format!("{} (zenoh key {key})", field_of(key)),
                reason: e.to_string(),
            })
    };
    set("mode", serde_json::json!(config.mode))?;
    // An explicit list (possibly empty) replaces zenoh's mode-dependent default listeners
    // (`tcp/[::]:0` for peers, `tcp/[::]:7447` for routers).
    set("listen/endpoints", serde_json::json!(config.listen))?;
    set("connect/endpoints", serde_json::json!(config.connect))?;
    set(
        "scouting/multicast/enabled",
        serde_json::json!(config.multicast_scouting),
    )?;
    if let Some(bytes) = config.max_message_bytes {
        // Zenoh's bound covers its own framing (key expression, encoding, headers) too.
        let zenoh_bytes = bytes.saturating_add(ZENOH_FRAMING_BYTES);
        set(
            "transport/link/rx/max_message_size",
            serde_json::json!(zenoh_bytes),
        )?;
    }
    if !config.multicast_scouting {
        // No discovery beyond the configured endpoints: peers connected to the same node do not
        // learn about (and auto-connect to) each other.
        set("scouting/gossip/enabled", serde_json::json!(false))?;
    }
    if let Some(tls) = &config.tls {
        for (key, value) in tls.zenoh_keys()? {
            set(key, value)?;
        }
        let actors = config.actor_ids.clone().unwrap_or_default();
        set("access_control", access_control(role, &actors))?;
    }
    Ok(zconfig)
}

/// Whether `host` (as written in an endpoint, IPv6 in brackets) is this machine's loopback:
/// 127.0.0.0/8, `::1` or `localhost`.
fn is_loopback(host: &str) -> bool {
    let host = host.trim_start_matches('[').trim_end_matches(']');
    host.eq_ignore_ascii_case("localhost")
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// The endpoints of a config without `tls` that reach beyond loopback (allowed only with
/// `insecure`), and whether multicast scouting is on without `tls`: what a session warns of.
pub(super) fn exposed(config: &ZenohConfig) -> Vec<String> {
    if config.tls.is_some() {
        return Vec::new();
    }
    let mut out: Vec<String> = (config.listen.iter().chain(&config.connect))
        .filter(|e| {
            check_endpoint("listen", e)
                .is_ok_and(|(protocol, host)| protocol == "tcp" && !is_loopback(&host))
        })
        .cloned()
        .collect();
    if config.multicast_scouting {
        out.push("multicast scouting".to_owned());
    }
    out
}

/// Our config field name for a zenoh config key.
fn field_of(zenoh_key: &str) -> &'static str {
    if zenoh_key.starts_with("listen") {
        "listen"
    } else if zenoh_key.starts_with("connect") {
        "connect"
    } else if zenoh_key.starts_with("transport/link/rx") {
        "max_message_bytes"
    } else if zenoh_key.starts_with("scouting") {
        "multicast_scouting"
    } else if zenoh_key.starts_with("transport/link/tls") || zenoh_key == "access_control" {
        "tls"
    } else {
        "mode"
    }
}

/// Checks `<protocol>/<host>:<port>[?metadata][#config]` with a compiled-in protocol, without
/// resolving the host; returns the protocol and the host.
fn check_endpoint(field: &'static str, endpoint: &str) -> Result<(String, String), NetError> {
    let bad = |reason: String| NetError::Endpoint {
        field,
        endpoint: endpoint.to_owned(),
        reason,
    };
    let parsed: EndPoint = endpoint.parse().map_err(|e| bad(format!("{e}")))?;
    let protocol = parsed.protocol().as_str();
    if !SUPPORTED_PROTOCOLS.contains(&protocol) {
        return Err(bad(format!(
            "unsupported protocol {protocol:?} (this build supports: {})",
            SUPPORTED_PROTOCOLS.join(", ")
        )));
    }
    let address = parsed.address().as_str();
    let expect = || bad(format!("address {address:?} is not <host>:<port>"));
    let (host, port) = address.rsplit_once(':').ok_or_else(expect)?;
    port.parse::<u16>()
        .map_err(|_| bad(format!("port {port:?} is not a number in 0..=65535")))?;
    let host_ok = if let Some(inner) = host.strip_prefix('[') {
        inner
            .strip_suffix(']')
            .is_some_and(|ip| ip.parse::<std::net::Ipv6Addr>().is_ok())
    } else {
        !host.is_empty()
            && host
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_'))
    };
    if !host_ok {
        return Err(expect());
    }
    Ok((protocol.to_owned(), host.to_owned()))
}

/// Names the endpoint(s) behind a failed `zenoh::open`.
pub(super) fn open_error(config: &ZenohConfig, mode: WhatAmI, message: &str) -> NetError {
    let reason = message.to_owned();
    if message.contains("listener") {
        let endpoint = config
            .listen
            .iter()
            .find(|ep| message.contains(ep.as_str()))
            .cloned()
            .unwrap_or_else(|| config.listen.join(", "));
        return NetError::Listen { endpoint, reason };
    }
    if message.contains("connect") && !config.connect.is_empty() {
        return NetError::Connect {
            endpoints: config.connect.join(", "),
            reason,
        };
    }
    NetError::Open {
        mode: mode.to_string(),
        reason,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn net_config_defaults_and_toml_shape() {
        let c: ZenohConfig = serde_json::from_str("{}").unwrap();
        assert_eq!(c, ZenohConfig::default());
        assert_eq!(c.mode, "peer");
        assert!(!c.multicast_scouting);
        assert!(serde_json::from_str::<ZenohConfig>(r#"{"lisen": []}"#).is_err());
    }

    #[test]
    fn net_endpoint_checks() {
        for good in [
            "tcp/127.0.0.1:7447",
            "tcp/[::1]:7447",
            "tcp/learner.local:7447",
            "tcp/0.0.0.0:0",
        ] {
            check_endpoint("listen", good).unwrap_or_else(|e| panic!("{good}: {e}"));
        }
        for bad in [
            "tcp/not-an-endpoint",
            "tcp/127.0.0.1",
            "tcp/127.0.0.1:99999",
            "tcp/:7447",
            "udp/127.0.0.1:7447",
            "127.0.0.1:7447",
            "tcp/[::1:7447",
        ] {
            let e = check_endpoint("connect", bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
            assert!(e.contains("transport.zenoh.connect"), "{e}");
        }
    }

    #[test]
    fn net_bad_mode() {
        let c = ZenohConfig {
            mode: "server".into(),
            ..ZenohConfig::default()
        };
        let e = zenoh_config(&c, Role::Learner).unwrap_err().to_string();
        assert!(
            e.contains("transport.zenoh.mode") && e.contains("server"),
            "{e}"
        );
    }

    #[test]
    fn net_plain_tcp_beyond_loopback_is_refused_unless_insecure() {
        for loopback in [
            "tcp/127.0.0.1:7447",
            "tcp/127.3.4.5:7447",
            "tcp/[::1]:7447",
            "tcp/localhost:7447",
            "tcp/LOCALHOST:7447",
        ] {
            let c = ZenohConfig {
                listen: vec![loopback.into()],
                ..ZenohConfig::default()
            };
            zenoh_config(&c, Role::Learner).unwrap_or_else(|e| panic!("{loopback}: {e}"));
            assert!(exposed(&c).is_empty(), "{loopback}");
        }
        for (field, exposed_endpoint) in [
            ("listen", "tcp/0.0.0.0:7447"),
            ("listen", "tcp/[::]:7447"),
            ("connect", "tcp/10.0.0.5:7447"),
            ("connect", "tcp/learner.example:7447"),
            ("connect", "tcp/128.0.0.1:7447"),
        ] {
            let mut c = ZenohConfig::default();
            let list = if field == "listen" {
                &mut c.listen
            } else {
                &mut c.connect
            };
            list.extend(["tcp/127.0.0.1:7000".to_owned(), exposed_endpoint.to_owned()]);
            let e = zenoh_config(&c, Role::Actor(0)).unwrap_err().to_string();
            assert!(
                e.contains(exposed_endpoint)
                    && e.contains(&format!("transport.zenoh.{field}"))
                    && e.contains("--insecure")
                    && e.contains("tls/"),
                "{e}"
            );
            c.insecure = true;
            zenoh_config(&c, Role::Actor(0)).unwrap_or_else(|e| panic!("{exposed_endpoint}: {e}"));
            assert_eq!(exposed(&c), [exposed_endpoint.to_owned()]);
        }
        let scouting = ZenohConfig {
            multicast_scouting: true,
            ..ZenohConfig::default()
        };
        let e = zenoh_config(&scouting, Role::Actor(0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("multicast_scouting") && e.contains("--insecure"),
            "{e}"
        );
        let scouting = ZenohConfig {
            insecure: true,
            ..scouting
        };
        zenoh_config(&scouting, Role::Actor(0)).unwrap();
        assert_eq!(exposed(&scouting), ["multicast scouting".to_owned()]);
        // The flag is a key of the table, written only when set.
        let text = serde_json::to_string(&ZenohConfig::default()).unwrap();
        assert!(!text.contains("insecure"), "{text}");
        let c: ZenohConfig = serde_json::from_str(r#"{"insecure": true}"#).unwrap();
        assert!(c.insecure);
    }

    /// A `tls` table whose files exist (`llpm certs`' names), in a temp dir.
    fn tls_files() -> (tempfile::TempDir, TlsConfig) {
        let dir = tempfile::tempdir().unwrap();
        let tls = TlsConfig::in_dir(dir.path(), "learner");
        let cert = "-----BEGIN CERTIFICATE-----\nAA==\n-----END CERTIFICATE-----\n";
        std::fs::write(&tls.root_ca, cert).unwrap();
        std::fs::write(&tls.certificate, cert).unwrap();
        std::fs::write(&tls.key, "-----BEGIN PRIVATE KEY-----\nAA==\n").unwrap();
        crate::net::tls::tests::private(&tls.key);
        (dir, tls)
    }

    #[test]
    fn net_tls_endpoint_without_the_tls_table_is_refused() {
        let c = ZenohConfig {
            listen: vec!["tls/127.0.0.1:7447".into()],
            ..ZenohConfig::default()
        };
        let e = zenoh_config(&c, Role::Learner).unwrap_err().to_string();
        assert!(e.contains("tls/127.0.0.1:7447"), "{e}");
        assert!(e.contains("needs the transport.zenoh.tls table"), "{e}");
    }

    #[test]
    fn net_tcp_endpoint_next_to_tls_is_refused() {
        let (_dir, tls) = tls_files();
        let c = ZenohConfig {
            listen: vec!["tls/127.0.0.1:7447".into()],
            connect: vec!["tcp/127.0.0.1:7448".into()],
            tls: Some(tls),
            ..ZenohConfig::default()
        };
        let e = zenoh_config(&c, Role::Learner).unwrap_err().to_string();
        assert!(
            e.contains("tcp/127.0.0.1:7448") && e.contains("every endpoint must be tls/"),
            "{e}"
        );
    }

    #[test]
    fn net_tls_missing_file_names_the_field() {
        let (_dir, mut tls) = tls_files();
        tls.key = tls.key.with_file_name("nobody.key");
        let c = ZenohConfig {
            listen: vec!["tls/127.0.0.1:7447".into()],
            tls: Some(tls),
            ..ZenohConfig::default()
        };
        let e = zenoh_config(&c, Role::Learner).unwrap_err().to_string();
        assert!(
            e.contains("transport.zenoh.tls.key") && e.contains("nobody.key"),
            "{e}"
        );
    }

    #[test]
    fn net_tls_table_maps_to_mtls_and_deny_by_default() {
        let (_dir, tls) = tls_files();
        let c: ZenohConfig = toml_like(&tls);
        let (_, z) = zenoh_config(&c, Role::Actor(0)).unwrap();
        let get = |key: &str| z.get_json(key).unwrap_or_else(|e| panic!("{key}: {e}"));
        assert_eq!(get("transport/link/tls/enable_mtls"), "true");
        assert_eq!(
            get("transport/link/tls/root_ca_certificate"),
            serde_json::json!(tls.root_ca.to_str().unwrap()).to_string()
        );
        assert_eq!(
            get("transport/link/tls/listen_private_key"),
            serde_json::json!(tls.key.to_str().unwrap()).to_string()
        );
        assert_eq!(get("access_control/enabled"), "true");
        assert_eq!(get("access_control/default_permission"), "\"deny\"");
        // Without the table: no TLS keys, no access control.
        let (_, plain) = zenoh_config(&ZenohConfig::default(), Role::Actor(0)).unwrap();
        assert_eq!(plain.get_json("access_control/enabled").unwrap(), "false");
    }

    /// The table as a user writes it: `tls = { root_ca = ..., certificate = ..., key = ... }`.
    fn toml_like(tls: &TlsConfig) -> ZenohConfig {
        let text = serde_json::json!({
            "connect": ["tls/127.0.0.1:7447"],
            "tls": {
                "root_ca": tls.root_ca,
                "certificate": tls.certificate,
                "key": tls.key,
            },
        });
        let c: ZenohConfig = serde_json::from_value(text).unwrap();
        assert!(
            serde_json::from_str::<TlsConfig>(r#"{"root_ca": "a", "cert": "b", "key": "c"}"#)
                .is_err()
        );
        c
    }
}
