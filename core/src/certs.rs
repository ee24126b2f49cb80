//! `llpm certs`: a CA and one certificate per role for `[transport.zenoh] tls`, whose common
//! names are the roles the sessions' access control knows (`llpm-learner`, `llpm-actor`,
//! `llpm-router`, `llpm-car-<ID>`).
//!
//! Keys are ECDSA P-256 from the OS's entropy (the one place llpm does not derive randomness
//! from the run's seed), written with mode 0600 by [`write_atomic_private`].

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use llpm_transport::net::{Role, TlsConfig};
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

use crate::files::{write_atomic, write_atomic_private};

/// Subject alternative names every certificate carries (loopback use).
pub const DEFAULT_SANS: [&str; 2] = ["localhost", "127.0.0.1"];

/// Common name of the CA certificate.
const CA_CN: &str = "llpm-ca";

/// What `llpm certs` writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CertsOptions {
    /// Directory to write into (created if missing).
    pub dir: PathBuf,
    /// A certificate `llpm-car-<ID>` for each.
    pub cars: Vec<u32>,
    /// Host names or IP addresses to add to [`DEFAULT_SANS`] (the hosts other processes
    /// connect to by name).
    pub sans: Vec<String>,
    /// Replace an existing CA (every certificate it signed stops being trusted).
    pub force: bool,
}

/// What was written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CertsReport {
    /// The directory.
    pub dir: PathBuf,
    /// (common name, certificate, key) per role, the CA first.
    pub written: Vec<(String, PathBuf, PathBuf)>,
}

/// The file stem of `role`'s certificate and key in a certs directory: `learner`, `actor`,
/// `router`, `car-<ID>`; a car's operator uses the learner's (so `DIR/actor.pem`, `DIR/actor.key`).
pub fn file_stem(role: Role) -> String {
    match role {
        // An operator of a car holds the learner's certificate.
        Role::Learner | Role::CarOperator(_) => "learner".to_owned(),
        Role::Actor => "actor".to_owned(),
        Role::Router => "router".to_owned(),
        Role::Car(id) => format!("car-{id}"),
    }
}

/// The `tls` table for `role` with the files of a certs directory.
pub fn tls_in_dir(dir: &Path, role: Role) -> TlsConfig {
    TlsConfig::in_dir(dir, &file_stem(role))
}

/// Writes `ca.pem`, `ca.key` and, signed by that CA, `<stem>.pem`, `<stem>.key` for the
/// learner, the actors, the router and each car, into `opts.dir`.
///
/// # Errors
/// If the CA exists and `force` is not set, a SAN is not a valid name, or a file cannot be
/// written.
///
/// # Examples
/// ```
/// let dir = tempfile::tempdir()?;
/// let opts = llpm_core::certs::CertsOptions {
///     dir: dir.path().to_path_buf(),
///     cars: vec![1],
///     sans: vec![],
///     force: false,
/// };
/// let report = llpm_core::certs::write(&opts)?;
/// assert!(dir.path().join("car-1.key").exists());
/// assert!(report.to_string().contains("actor.pem"));
/// assert!(llpm_core::certs::write(&opts).is_err(), "the CA is not overwritten");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn write(opts: &CertsOptions) -> Result<CertsReport> {
    let dir = &opts.dir;
    let (ca_pem, ca_key) = (dir.join("ca.pem"), dir.join("ca.key"));
    for existing in [&ca_pem, &ca_key] {
        if existing.exists() && !opts.force {
            bail!(
                "{existing:?} exists: refusing to replace the CA (certificates it signed would \
                 stop being trusted); pass --force to replace it, or choose another directory"
            );
        }
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {dir:?}"))?;
    let mut sans: Vec<String> = DEFAULT_SANS.iter().map(|s| (*s).to_owned()).collect();
    sans.extend(opts.sans.iter().cloned());

    let ca_key_pair = KeyPair::generate().context("generating the CA key")?;
    let mut ca_params = CertificateParams::new(Vec::<String>::new())?;
    ca_params.distinguished_name.push(DnType::CommonName, CA_CN);
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca_params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_cert = ca_params.self_signed(&ca_key_pair)?;
    write_pair(&ca_pem, &ca_cert.pem(), &ca_key, &ca_key_pair)?;
    let issuer = Issuer::new(ca_params, ca_key_pair);

    let mut written = vec![(CA_CN.to_owned(), ca_pem, ca_key)];
    let roles = [Role::Learner, Role::Actor, Role::Router]
        .into_iter()
        .chain(opts.cars.iter().map(|&id| Role::Car(id)));
    for role in roles {
        let cn = role.common_name();
        let mut params = CertificateParams::new(sans.clone())
            .with_context(|| format!("subject alternative names {sans:?}"))?;
        params.distinguished_name.push(DnType::CommonName, &cn);
        params.is_ca = IsCa::ExplicitNoCa;
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        params.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        params.use_authority_key_identifier_extension = true;
        let key = KeyPair::generate().with_context(|| format!("generating the key of {cn}"))?;
        let cert = params.signed_by(&key, &issuer)?;
        let tls = tls_in_dir(dir, role);
        write_pair(&tls.certificate, &cert.pem(), &tls.key, &key)?;
        written.push((cn, tls.certificate, tls.key));
    }
    Ok(CertsReport {
        dir: dir.clone(),
        written,
    })
}

/// Writes a certificate (mode 0644) and its key (mode 0600).
fn write_pair(cert_path: &Path, cert: &str, key_path: &Path, key: &KeyPair) -> Result<()> {
    write_atomic(cert_path, |w| w.write_all(cert.as_bytes()))?;
    let key = key.serialize_pem();
    write_atomic_private(key_path, |w| w.write_all(key.as_bytes()))?;
    Ok(())
}

impl fmt::Display for CertsReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "wrote into {}:", self.dir.display())?;
        for (cn, cert, key) in &self.written {
            writeln!(f, "  {cn:<14} {}  {} (0600)", cert.display(), key.display())?;
        }
        let tls = tls_in_dir(&self.dir, Role::Learner);
        writeln!(
            f,
            "\nlearner config (every endpoint tls/):\n[transport.zenoh]"
        )?;
        writeln!(f, "listen = [\"tls/0.0.0.0:7447\"]")?;
        writeln!(
            f,
            "tls = {{ root_ca = {:?}, certificate = {:?}, key = {:?} }}",
            tls.root_ca.display().to_string(),
            tls.certificate.display().to_string(),
            tls.key.display().to_string()
        )?;
        writeln!(
            f,
            "\nremote actor (copy ca.pem, actor.pem, actor.key to its host):\n  llpm actor --run RUN \
             --zenoh tls/LEARNER:7447 --tls-dir {} --id N",
            self.dir.display()
        )?;
        write!(
            f,
            "\nA host reached by name needs it among the certificates' names: --san NAME."
        )
    }
}

/// `--tls-dir DIR` or `--tls-ca/--tls-cert/--tls-key`: the `tls` table of a process started
/// from the command line (`llpm actor`, `llpm router`, `llpm car`, `push`, `car-control`),
/// and `--insecure`, its way out.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct TlsArgs {
    /// Mutual TLS with the files of `llpm certs DIR`: DIR/ca.pem and this role's
    /// DIR/<role>.pem, DIR/<role>.key (actor.pem, router.pem, ...). Endpoints must be tls/.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["tls_ca", "tls_cert", "tls_key"])]
    pub tls_dir: Option<PathBuf>,
    /// Mutual TLS: the CA certificate (PEM) to trust; with --tls-cert and --tls-key.
    #[arg(long, value_name = "PATH", requires_all = ["tls_cert", "tls_key"])]
    pub tls_ca: Option<PathBuf>,
    /// This process's certificate (PEM), signed by --tls-ca.
    #[arg(long, value_name = "PATH", requires_all = ["tls_ca", "tls_key"])]
    pub tls_cert: Option<PathBuf>,
    /// The private key (PEM) of --tls-cert.
    #[arg(long, value_name = "PATH", requires_all = ["tls_ca", "tls_cert"])]
    pub tls_key: Option<PathBuf>,
    /// Without TLS: accept plain tcp/ endpoints beyond loopback (unauthenticated and
    /// unencrypted: anyone who reaches them takes part). Refused otherwise.
    #[arg(long)]
    pub insecure: bool,
}

impl TlsArgs {
    /// The `tls` table these flags ask for, with `role`'s file names under `--tls-dir`;
    /// `None` without any flag (plain TCP).
    pub fn config(&self, role: Role) -> Option<TlsConfig> {
        if let Some(dir) = &self.tls_dir {
            return Some(tls_in_dir(dir, role));
        }
        match (&self.tls_ca, &self.tls_cert, &self.tls_key) {
            (Some(ca), Some(cert), Some(key)) => Some(TlsConfig {
                root_ca: ca.clone(),
                certificate: cert.clone(),
                key: key.clone(),
            }),
            _ => None,
        }
    }
}
