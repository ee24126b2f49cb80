//! `[transport.zenoh]`: the config table, its translation into a zenoh config, and the checks
//! of its endpoints before zenoh sees them.

use zenoh::config::{EndPoint, WhatAmI};

use super::NetError;

/// Link protocols compiled into this build's zenoh (`features = ["transport_tcp"]`).
const SUPPORTED_PROTOCOLS: &[&str] = &["tcp"];

/// `[transport.zenoh]` config table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohConfig {
    /// "peer" (default) or "client" (connect to a router) or "router".
    pub mode: String,
    /// Endpoints to listen on, e.g. ["tcp/127.0.0.1:7447"]; empty: none.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting (default false).
    pub multicast_scouting: bool,
}

impl Default for ZenohConfig {
    fn default() -> Self {
        Self {
            mode: "peer".to_owned(),
            listen: Vec::new(),
            connect: Vec::new(),
            multicast_scouting: false,
        }
    }
}

/// Translates our config into zenoh's, with nothing zenoh would add by default.
pub(super) fn zenoh_config(config: &ZenohConfig) -> Result<(WhatAmI, zenoh::Config), NetError> {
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
    for endpoint in &config.listen {
        check_endpoint("listen", endpoint)?;
    }
    for endpoint in &config.connect {
        check_endpoint("connect", endpoint)?;
    }
    if mode == WhatAmI::Client && config.connect.is_empty() && !config.multicast_scouting {
        return Err(NetError::Config {
            field: "connect".to_owned(),
            reason: "client mode needs a router endpoint to connect to (or multicast_scouting)"
                .to_owned(),
        });
    }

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
    if !config.multicast_scouting {
        // No discovery beyond the configured endpoints: peers connected to the same node do not
        // learn about (and auto-connect to) each other.
        set("scouting/gossip/enabled", serde_json::json!(false))?;
    }
    Ok((mode, zconfig))
}

/// Our config field name for a zenoh config key.
fn field_of(zenoh_key: &str) -> &'static str {
    if zenoh_key.starts_with("listen") {
        "listen"
    } else if zenoh_key.starts_with("connect") {
        "connect"
    } else if zenoh_key.starts_with("scouting") {
        "multicast_scouting"
    } else {
        "mode"
    }
}

/// Checks `<protocol>/<host>:<port>[?metadata][#config]` with a compiled-in protocol, without
/// resolving the host.
fn check_endpoint(field: &'static str, endpoint: &str) -> Result<(), NetError> {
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
    Ok(())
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
        let e = zenoh_config(&c).unwrap_err().to_string();
        assert!(
            e.contains("transport.zenoh.mode") && e.contains("server"),
            "{e}"
        );
    }
}
