//! The learner's weights-signing key on disk and on the command line: `llpm keygen` writes a
//! key pair, `[transport] signing_key` names the secret half, and actors take the public half
//! with `--trust-key` (64 hex digits, or a file holding them).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use llpm_transport::signing::{parse_hex32, PublicKey, Trust, WeightsSigner};

use crate::files::{write_atomic, write_atomic_private};

/// The first line of a secret key file.
const SECRET_TAG: &str = "llpm weights signing key (ed25519 seed, keep secret)";

/// The public key file beside a secret key file `path`: `path` + `.pub`.
pub fn public_key_path(secret: &Path) -> PathBuf {
    let mut name = secret.as_os_str().to_owned();
    name.push(".pub");
    PathBuf::from(name)
}

/// Writes a new key pair: the secret at `path` (mode 0600) and the public key at
/// `path.pub`. Refuses to replace an existing secret unless `force`.
///
/// # Errors
/// If `path` exists (without `force`) or a file cannot be written.
pub fn write_new_key_pair(path: &Path, force: bool) -> Result<PublicKey> {
    if path.exists() && !force {
        bail!(
            "{} exists: a new key would lock out every actor and car that trusts the old one (pass --force to replace it)",
            path.display()
        );
    }
    let signer = WeightsSigner::generate().context("reading the system's randomness")?;
    let seed = hex(&signer.seed());
    write_atomic_private(path, |w| writeln!(w, "{SECRET_TAG}\n{seed}"))?;
    let public = signer.public();
    write_atomic(public_key_path(path), |w| writeln!(w, "{public}"))?;
    Ok(public)
}

/// Reads a secret key file written by [`write_new_key_pair`].
///
/// # Errors
/// If the file cannot be read, is readable by other users, or does not hold a key.
pub fn read_signing_key(path: &Path) -> Result<WeightsSigner> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the signing key {}", path.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path)?.permissions().mode();
        if mode & 0o077 != 0 {
            bail!(
                "signing key {}: mode {:o} lets other users read it (expected 600: chmod 600 {})",
                path.display(),
                mode & 0o777,
                path.display()
            );
        }
    }
    let mut lines = text.lines();
    if lines.next() != Some(SECRET_TAG) {
        bail!(
            "signing key {}: line 1 is not {SECRET_TAG:?} (expected a file written by `llpm keygen`)",
            path.display()
        );
    }
    let seed = parse_hex32(lines.next().unwrap_or(""), "signing key seed")
        .with_context(|| format!("signing key {}: line 2", path.display()))?;
    Ok(WeightsSigner::from_seed(seed))
}

/// The learner's signer: the key file `[transport] signing_key` names, or else a new key for
/// this run only (whose public half the learner passes to its own actors and writes into the
/// run directory for remote ones).
///
/// # Errors
/// If the key file is unusable.
pub fn learner_signer(signing_key: Option<&Path>) -> Result<WeightsSigner> {
    match signing_key {
        Some(path) => read_signing_key(path).context("[transport] signing_key"),
        None => WeightsSigner::generate().context("making the run's signing key"),
    }
}

/// Parses `--trust-key`: 64 hex digits, or the path of a file holding them (a `.pub` file).
///
/// # Errors
/// If it is neither.
pub fn parse_trust_key(arg: &str) -> Result<PublicKey> {
    if let Ok(key) = arg.parse::<PublicKey>() {
        return Ok(key);
    }
    let path = Path::new(arg);
    if !path.is_file() {
        bail!("--trust-key {arg:?}: neither 64 hex digits nor a readable public key file");
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--trust-key: reading {}", path.display()))?;
    text.parse::<PublicKey>()
        .with_context(|| format!("--trust-key: {}", path.display()))
}

/// What an actor trusts, given its `--trust-key` arguments: those keys, or (none given)
/// anyone, which it logs as unauthenticated.
///
/// # Errors
/// If an argument is not a key.
pub fn trust_of(args: &[String]) -> Result<Trust> {
    if args.is_empty() {
        return Ok(Trust::Anyone);
    }
    Ok(Trust::Keys(
        args.iter()
            .map(|a| parse_trust_key(a))
            .collect::<Result<_>>()?,
    ))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_key_pair_reads_back_and_is_not_replaced_by_accident() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("learner.key");
        let public = write_new_key_pair(&path, false).unwrap();
        assert_eq!(read_signing_key(&path).unwrap().public(), public);
        let pub_path = public_key_path(&path);
        assert_eq!(pub_path, dir.path().join("learner.key.pub"));
        assert_eq!(parse_trust_key(pub_path.to_str().unwrap()).unwrap(), public);
        assert_eq!(parse_trust_key(&public.to_string()).unwrap(), public);
        let err = write_new_key_pair(&path, false).unwrap_err().to_string();
        assert!(err.contains("--force"), "{err}");
        assert_eq!(read_signing_key(&path).unwrap().public(), public);
        assert_ne!(write_new_key_pair(&path, true).unwrap(), public);
    }

    #[test]
    fn unusable_key_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("k");
        write_new_key_pair(&path, false).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
            let err = format!("{:#}", read_signing_key(&path).unwrap_err());
            assert!(err.contains("mode 644"), "{err}");
        }
        let other = dir.path().join("other");
        write_atomic_private(&other, |w| writeln!(w, "{SECRET_TAG}\nabc")).unwrap();
        let err = format!("{:#}", read_signing_key(&other).unwrap_err());
        assert!(
            err.contains("line 2") && err.contains("3 characters"),
            "{err}"
        );
        let err = format!("{:#}", parse_trust_key("no-such-file").unwrap_err());
        assert!(err.contains("no-such-file"), "{err}");
        assert_eq!(trust_of(&[]).unwrap(), Trust::Anyone);
    }
}
