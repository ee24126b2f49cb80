//! The `tls` table of `[transport.zenoh]`: mutual TLS with certificates of one CA, its files
//! checked before zenoh sees them, and its translation into zenoh's `transport/link/tls` keys.

use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use super::NetError;

/// `tls = { root_ca = "PATH", certificate = "PATH", key = "PATH" }` in `[transport.zenoh]`:
/// mutual TLS. Both ends present a certificate signed by `root_ca`, and the common name of
/// the other end's certificate (`llpm-learner`, `llpm-actor`, `llpm-router`, `llpm-car-<ID>`)
/// decides what it may send and receive. `llpm certs DIR` writes such files. Relative paths
/// are relative to the working directory.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsConfig {
    /// PEM certificate of the CA whose certificates this process trusts (`ca.pem`).
    pub root_ca: PathBuf,
    /// PEM certificate of this process, signed by `root_ca` (e.g. `learner.pem`).
    pub certificate: PathBuf,
    /// PEM private key of `certificate` (e.g. `learner.key`, mode 0600).
    pub key: PathBuf,
}

impl TlsConfig {
    /// The files `llpm certs` writes for `name` in `dir`: `dir/ca.pem`, `dir/<name>.pem`,
    /// `dir/<name>.key` (`name` is `learner`, `actor`, `router` or `car-<ID>`).
    pub fn in_dir(dir: &Path, name: &str) -> Self {
        Self {
            root_ca: dir.join("ca.pem"),
            certificate: dir.join(format!("{name}.pem")),
            key: dir.join(format!("{name}.key")),
        }
    }

    /// Checks that each file can be read and holds PEM; the error names the field and path.
    pub(super) fn check_files(&self) -> Result<(), NetError> {
        check_pem("tls.root_ca", &self.root_ca, "CERTIFICATE")?;
        check_pem("tls.certificate", &self.certificate, "CERTIFICATE")?;
        check_pem("tls.key", &self.key, "PRIVATE KEY")?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            if let Ok(meta) = std::fs::metadata(&self.key) {
                let mode = meta.permissions().mode() & 0o777;
                if mode & 0o077 != 0 {
                    return Err(NetError::Config {
                        field: "tls.key".to_owned(),
                        reason: format!(
                            "{:?}: mode {mode:o} lets other users read the private key \
                             (expected 600: chmod 600 {})",
                            self.key,
                            self.key.display()
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// zenoh config keys and values: the CA, this certificate and key for both listening and
    /// connecting, client certificates required (`enable_mtls`), server names checked.
    pub(super) fn zenoh_keys(&self) -> Result<Vec<(&'static str, Value)>, NetError> {
        let path = |field: &'static str, p: &Path| {
            p.to_str()
                .map(|s| json!(s))
                .ok_or_else(|| NetError::Config {
                    field: field.to_owned(),
                    reason: format!("{p:?} is not valid UTF-8 (zenoh takes paths as strings)"),
                })
        };
        let ca = path("tls.root_ca", &self.root_ca)?;
        let cert = path("tls.certificate", &self.certificate)?;
        let key = path("tls.key", &self.key)?;
        Ok(vec![
            ("transport/link/tls/root_ca_certificate", ca),
            ("transport/link/tls/listen_certificate", cert.clone()),
            ("transport/link/tls/listen_private_key", key.clone()),
            ("transport/link/tls/connect_certificate", cert),
            ("transport/link/tls/connect_private_key", key),
            ("transport/link/tls/enable_mtls", json!(true)),
            ("transport/link/tls/verify_name_on_connect", json!(true)),
        ])
    }
}

/// `path` can be read and holds a PEM block whose label ends in `label`.
fn check_pem(field: &'static str, path: &Path, label: &str) -> Result<(), NetError> {
    let bad = |reason: String| NetError::Config {
        field: field.to_owned(),
        reason,
    };
    let text = std::fs::read(path).map_err(|e| bad(format!("cannot read {path:?}: {e}")))?;
    let text = String::from_utf8_lossy(&text);
    let found = text.lines().any(|line| {
        line.strip_prefix("-----BEGIN ")
            .and_then(|rest| rest.strip_suffix("-----"))
            .is_some_and(|l| l.ends_with(label))
    });
    if !found {
        return Err(bad(format!(
            "{path:?} holds no PEM `{label}` block (expected a file written by `llpm certs`)"
        )));
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn tls_missing_or_wrong_files_name_the_field_and_path() {
        let dir = tempfile::tempdir().unwrap();
        let tls = TlsConfig::in_dir(dir.path(), "actor");
        let e = tls.check_files().unwrap_err().to_string();
        assert!(e.contains("transport.zenoh.tls.root_ca"), "{e}");
        assert!(e.contains("ca.pem"), "{e}");
        let pem = "-----BEGIN CERTIFICATE-----\nAA==\n-----END CERTIFICATE-----\n";
        std::fs::write(&tls.root_ca, pem).unwrap();
        let e = tls.check_files().unwrap_err().to_string();
        assert!(
            e.contains("tls.certificate") && e.contains("actor.pem"),
            "{e}"
        );
        std::fs::write(&tls.certificate, pem).unwrap();
        std::fs::write(&tls.key, pem).unwrap();
        let e = tls.check_files().unwrap_err().to_string();
        assert!(e.contains("tls.key") && e.contains("PRIVATE KEY"), "{e}");
        std::fs::write(&tls.key, "-----BEGIN PRIVATE KEY-----\nAA==\n").unwrap();
        private(&tls.key);
        tls.check_files().unwrap();
    }

    /// Mode 600, as `llpm certs` writes keys.
    pub(crate) fn private(path: &Path) {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).unwrap();
        }
    }

    #[test]
    fn a_key_file_other_users_can_read_is_refused() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let tls = TlsConfig::in_dir(dir.path(), "actor-3");
        let pem = "-----BEGIN CERTIFICATE-----\nAA==\n-----END CERTIFICATE-----\n";
        std::fs::write(&tls.root_ca, pem).unwrap();
        std::fs::write(&tls.certificate, pem).unwrap();
        std::fs::write(&tls.key, "-----BEGIN PRIVATE KEY-----\nAA==\n").unwrap();
        for mode in [0o644, 0o640, 0o604] {
            std::fs::set_permissions(&tls.key, std::fs::Permissions::from_mode(mode)).unwrap();
            let e = tls.check_files().unwrap_err().to_string();
            assert!(
                e.contains("transport.zenoh.tls.key")
                    && e.contains(&format!("mode {mode:o}"))
                    && e.contains("chmod 600")
                    && e.contains("actor-3.key"),
                "{e}"
            );
        }
        private(&tls.key);
        tls.check_files().unwrap();
    }

    #[test]
    fn tls_keys_require_client_certificates() {
        let tls = TlsConfig::in_dir(Path::new("certs"), "learner");
        let keys = tls.zenoh_keys().unwrap();
        let get = |k: &str| {
            keys.iter()
                .find(|(key, _)| *key == k)
                .map(|(_, v)| v.clone())
        };
        assert_eq!(get("transport/link/tls/enable_mtls"), Some(json!(true)));
        assert_eq!(
            get("transport/link/tls/root_ca_certificate"),
            Some(json!("certs/ca.pem"))
        );
        assert_eq!(
            get("transport/link/tls/connect_private_key"),
            Some(json!("certs/learner.key"))
        );
    }
}
