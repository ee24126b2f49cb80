//! `llpm certs`: a CA and one certificate per role for `[transport.zenoh] tls`, whose common
//! names are the identities the sessions' access control knows (`llpm-learner`,
//! `llpm-actor-<ID>` for each remote actor, `llpm-router`, `llpm-operator`, `llpm-car-<ID>`).
//!
//! Keys are ECDSA P-256 from the OS's entropy (the one place llpm does not derive randomness
//! from the run's seed), written with mode 0600 by [`write_atomic_private`]. The CA's key goes
//! to a directory of its own (`<DIR>-ca` by default), never into the directory that is
//! handed to the hosts, and every certificate expires (`--days`).

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use llpm_transport::net::{ActorIds, Role, TlsConfig};
use rcgen::{
    date_time_ymd, BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose,
};

use crate::files::{write_atomic, write_atomic_private};

/// Subject alternative names every certificate carries (loopback use).
pub const DEFAULT_SANS: [&str; 2] = ["localhost", "127.0.0.1"];

/// The actors `llpm certs` issues certificates for when not told: `0-15`.
pub const DEFAULT_ACTORS: &str = "0-15";

/// How long certificates are valid when not told, in days.
pub const DEFAULT_DAYS: u32 = 365;

/// The longest validity `--days` may ask for (10 years).
pub const MAX_DAYS: u32 = 3650;

/// Common name of the CA certificate.
const CA_CN: &str = "llpm-ca";

/// What `llpm certs` writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CertsOptions {
    /// Directory to write into (created if missing): `ca.pem` and the role certificates,
    /// the files the hosts get.
    pub dir: PathBuf,
    /// Directory of the CA's key (`ca.key`, beside a copy of `ca.pem`), which no host needs;
    /// `None`: `<DIR>-ca` beside `dir`. It may not be `dir` nor inside it.
    pub ca_dir: Option<PathBuf>,
    /// A certificate `llpm-actor-<ID>` (`actor-<ID>.pem`) for each.
    pub actors: ActorIds,
    /// A certificate `llpm-car-<ID>` for each.
    pub cars: Vec<u32>,
    /// Host names or IP addresses to add to [`DEFAULT_SANS`] (the hosts other processes
    /// connect to by name).
    pub sans: Vec<String>,
    /// Days every certificate is valid after the day it is written (until the midnight UTC
    /// that ends the last of them), 1 to [`MAX_DAYS`].
    pub days: u32,
    /// The day (since 1970-01-01, UTC) the certificates become valid, the day before the
    /// first of `days`; `None`: yesterday (so that a host whose clock is a little behind
    /// accepts them).
    pub valid_from_day: Option<i64>,
    /// Replace an existing CA (every certificate it signed stops being trusted).
    pub force: bool,
}

impl CertsOptions {
    /// The defaults for `dir`: actors [`DEFAULT_ACTORS`], no car, no extra name,
    /// [`DEFAULT_DAYS`] from yesterday, the CA key in `<DIR>-ca`.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: dir.into(),
            ca_dir: None,
            actors: DEFAULT_ACTORS.parse().expect("the default actors parse"),
            cars: Vec::new(),
            sans: Vec::new(),
            days: DEFAULT_DAYS,
            valid_from_day: None,
            force: false,
        }
    }

    /// Where the CA's key goes: `ca_dir`, or `<DIR>-ca` beside `dir`.
    ///
    /// # Errors
    /// If `dir` has no name to derive it from, or the CA directory is `dir` or inside it.
    pub fn ca_dir(&self) -> Result<PathBuf> {
        let ca_dir = match &self.ca_dir {
            Some(d) => d.clone(),
            None => {
                let Some(name) = self.dir.file_name() else {
                    bail!(
                        "{}: no directory name to put the CA key beside (as NAME-ca): give --ca-dir",
                        self.dir.display()
                    );
                };
                let mut name = name.to_owned();
                name.push("-ca");
                self.dir.with_file_name(name)
            }
        };
        let absolute = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        if absolute(&ca_dir).starts_with(absolute(&self.dir)) {
            bail!(
                "--ca-dir {}: the CA key may not go into {} (or below it), the directory the hosts get",
                ca_dir.display(),
                self.dir.display()
            );
        }
        Ok(ca_dir)
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CertsReport {
    /// The directory.
    pub dir: PathBuf,
    /// The CA key's directory.
    pub ca_dir: PathBuf,
    /// (common name, certificate, key) per role, the CA first.
    pub written: Vec<(String, PathBuf, PathBuf)>,
    /// When the certificates expire: midnight UTC at the start of this day (`YYYY-MM-DD`).
    pub valid_until: String,
}

/// The file stem of `role`'s certificate and key in a certs directory: `learner`,
/// `actor-<ID>`, `router`, `operator`, `car-<ID>` (so `DIR/actor-3.pem`, `DIR/actor-3.key`).
pub fn file_stem(role: Role) -> String {
    match role {
        Role::Learner => "learner".to_owned(),
        Role::Actor(id) => format!("actor-{id}"),
        Role::Router => "router".to_owned(),
        Role::CarOperator(_) => "operator".to_owned(),
        Role::Car(id) => format!("car-{id}"),
    }
}

/// The `tls` table for `role` with the files of a certs directory.
pub fn tls_in_dir(dir: &Path, role: Role) -> TlsConfig {
    TlsConfig::in_dir(dir, &file_stem(role))
}

/// Writes `ca.pem` and, signed by that CA, `<stem>.pem`, `<stem>.key` for the learner, each
/// actor, the router, the operator and each car, into `opts.dir`, and the CA's key (with a
/// copy of `ca.pem`) into the CA directory ([`CertsOptions::ca_dir`]).
///
/// # Errors
/// If the CA exists and `force` is not set, the CA directory is the certs directory, `days`
/// is out of range, a SAN is not a valid name, or a file cannot be written.
///
/// # Examples
/// ```
/// let dir = tempfile::tempdir()?;
/// let opts = llpm_core::certs::CertsOptions {
///     cars: vec![1],
///     actors: "0-1".parse()?,
///     ..llpm_core::certs::CertsOptions::new(dir.path().join("certs"))
/// };
/// let report = llpm_core::certs::write(&opts)?;
/// assert!(dir.path().join("certs/car-1.key").exists());
/// assert!(dir.path().join("certs/actor-1.pem").exists());
/// assert!(dir.path().join("certs-ca/ca.key").exists());
/// assert!(!dir.path().join("certs/ca.key").exists());
/// assert!(report.to_string().contains("operator.pem"));
/// assert!(llpm_core::certs::write(&opts).is_err(), "the CA is not overwritten");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn write(opts: &CertsOptions) -> Result<CertsReport> {
    let dir = &opts.dir;
    let ca_dir = opts.ca_dir()?;
    if !(1..=MAX_DAYS).contains(&opts.days) {
        bail!(
            "--days {}: expected 1 to {MAX_DAYS} days of validity",
            opts.days
        );
    }
    let (ca_pem, ca_key) = (dir.join("ca.pem"), ca_dir.join("ca.key"));
    for existing in [&ca_pem, &ca_key, &dir.join("ca.key")] {
        if existing.exists() && !opts.force {
            bail!(
                "{existing:?} exists: refusing to replace the CA (certificates it signed would \
                 stop being trusted); pass --force to replace it, or choose another directory"
            );
        }
    }
    for d in [dir, &ca_dir] {
        std::fs::create_dir_all(d).with_context(|| format!("creating {d:?}"))?;
    }
    // A CA key an older `llpm certs` left among the hosts' files goes with the old CA.
    let _ = std::fs::remove_file(dir.join("ca.key"));
    let mut sans: Vec<String> = DEFAULT_SANS.iter().map(|s| (*s).to_owned()).collect();
    sans.extend(opts.sans.iter().cloned());
    // From yesterday (the day before the one written on) to the midnight ending the last of
    // `days` days after today.
    let first_day = opts.valid_from_day.unwrap_or_else(|| today() - 1);
    let last_day = first_day + 2 + i64::from(opts.days);
    // Midnight (UTC) of a day since 1970-01-01.
    let midnight = |days: i64| {
        let (y, m, d) = civil_from_days(days);
        date_time_ymd(y as i32, m as u8, d as u8)
    };
    let (not_before, not_after) = (midnight(first_day), midnight(last_day));

    let ca_key_pair = KeyPair::generate().context("generating the CA key")?;
    let mut ca_params = CertificateParams::new(Vec::<String>::new())?;
    ca_params.distinguished_name.push(DnType::CommonName, CA_CN);
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca_params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    ca_params.not_before = not_before;
    ca_params.not_after = not_after;
    let ca_cert = ca_params.self_signed(&ca_key_pair)?;
    write_pair(&ca_pem, &ca_cert.pem(), &ca_key, &ca_key_pair)?;
    write_atomic(ca_dir.join("ca.pem"), |w| {
        w.write_all(ca_cert.pem().as_bytes())
    })?;
    let issuer = Issuer::new(ca_params, ca_key_pair);

    let mut written = vec![(CA_CN.to_owned(), ca_pem, ca_key)];
    let roles = [Role::Learner, Role::Router, Role::CarOperator(0)]
        .into_iter()
        .chain(opts.actors.iter().map(Role::Actor))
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
        params.not_before = not_before;
        params.not_after = not_after;
        let key = KeyPair::generate().with_context(|| format!("generating the key of {cn}"))?;
        let cert = params.signed_by(&key, &issuer)?;
        let tls = tls_in_dir(dir, role);
        write_pair(&tls.certificate, &cert.pem(), &tls.key, &key)?;
        written.push((cn, tls.certificate, tls.key));
    }
    let (y, m, d) = civil_from_days(last_day);
    Ok(CertsReport {
        dir: dir.clone(),
        ca_dir,
        written,
        valid_until: format!("{y:04}-{m:02}-{d:02}"),
    })
}

/// Today, in days since 1970-01-01 (UTC).
fn today() -> i64 {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    (secs / 86_400) as i64
}

/// (year, month, day) of day `days` since 1970-01-01 (Howard Hinnant's algorithm).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(month <= 2), month, day)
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
        writeln!(
            f,
            "wrote into {} (valid until {} 00:00 UTC):",
            self.dir.display(),
            self.valid_until
        )?;
        for (cn, cert, key) in &self.written {
            writeln!(f, "  {cn:<16} {}  {} (0600)", cert.display(), key.display())?;
        }
        writeln!(
            f,
            "\nThe CA key is in {}: keep it there, off every host (it signs new identities).",
            self.ca_dir.display()
        )?;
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
            "\nremote actor N (copy ca.pem, actor-N.pem, actor-N.key to its host only):\n  llpm actor --run RUN \
             --zenoh tls/LEARNER:7447 --tls-dir {} --id N",
            self.dir.display()
        )?;
        writeln!(
            f,
            "\nthe operator (llpm push, car-control, train --push-to): operator.pem/.key, on the operator's machine only"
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
    /// DIR/<role>.pem, DIR/<role>.key (actor-ID.pem, router.pem, operator.pem, car-ID.pem).
    /// Endpoints must be tls/.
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
