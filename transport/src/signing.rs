//! Who may send weights: the learner signs every [`WeightsHeader`] with an ed25519 key
//! ([`WeightsSigner`]), and a receiver checks the signature against the public keys it trusts
//! ([`Trust`]) before it reads anything the header describes.
//!
//! The signature covers a context string and the header without its signature field; the
//! header holds the SHA-256 of the body, so the signature covers the body too, and checking it
//! costs the same for a 10 MB policy as for an empty one. The SHA-256 is checked after.

use std::fmt;
use std::str::FromStr;

use ed25519_dalek::{Signature, Signer, SigningKey, Verifier, VerifyingKey};

use crate::weights::{WeightsHeader, WEIGHTS_SIGNED_BYTES};
use crate::WireError;

/// Bytes of an ed25519 signature.
pub const SIGNATURE_BYTES: usize = 64;

/// Prepended to what is signed, so that a weights signature is never valid for anything else
/// the same key might sign.
const CONTEXT: &[u8] = b"llpm weights v2\0";

const MESSAGE: &str = "WeightsMsg";

/// A hex string that is not a key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what}: {reason} (expected {expected} hex digits)")]
pub struct KeyParseError {
    /// What was being read, e.g. `public key`.
    pub what: &'static str,
    /// What is wrong.
    pub reason: String,
    /// Hex digits expected.
    pub expected: usize,
}

/// The learner's signing key. Its secret half never leaves the learner's process (or the key
/// file `llpm keygen` writes).
pub struct WeightsSigner {
    key: SigningKey,
}

impl fmt::Debug for WeightsSigner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "WeightsSigner({})", self.public())
    }
}

impl WeightsSigner {
    /// The key of a 32-byte secret seed.
    pub fn from_seed(seed: [u8; 32]) -> Self {
        Self {
            key: SigningKey::from_bytes(&seed),
        }
    }

    /// A new key from the operating system's randomness (never from a run's seed: a key
    /// must not be guessable from the config).
    ///
    /// # Errors
    /// If the operating system gives no randomness.
    pub fn generate() -> Result<Self, getrandom::Error> {
        let mut seed = [0u8; 32];
        getrandom::fill(&mut seed)?;
        Ok(Self::from_seed(seed))
    }

    /// The secret seed, for writing to a key file.
    pub fn seed(&self) -> [u8; 32] {
        self.key.to_bytes()
    }

    /// The public half, which receivers trust.
    pub fn public(&self) -> PublicKey {
        PublicKey(self.key.verifying_key())
    }

    /// Fills `header.signature` (the rest of the header must be final).
    pub fn sign(&self, header: &mut WeightsHeader) {
        let signed = signed_bytes(header);
        header.signature = self.key.sign(&signed).to_bytes();
    }

    /// The signature of a small record other than a weights header (a car's control word):
    /// over `context` (naming the record kind and its version, so that no signature is
    /// valid for another kind) followed by `record`.
    pub fn sign_record(&self, context: &[u8], record: &[u8]) -> [u8; SIGNATURE_BYTES] {
        let mut signed = Vec::with_capacity(context.len() + record.len());
        signed.extend_from_slice(context);
        signed.extend_from_slice(record);
        self.key.sign(&signed).to_bytes()
    }
}

/// An ed25519 public key; written as 64 hex digits.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct PublicKey(VerifyingKey);

impl PublicKey {
    /// The 32 bytes of the key.
    pub fn to_bytes(&self) -> [u8; 32] {
        self.0.to_bytes()
    }
}

impl fmt::Display for PublicKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for b in self.0.as_bytes() {
            write!(f, "{b:02x}")?;
        }
        Ok(())
    }
}

impl fmt::Debug for PublicKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "PublicKey({self})")
    }
}

impl FromStr for PublicKey {
    type Err = KeyParseError;

    /// Parses 64 hex digits (surrounding white space ignored).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bytes = parse_hex32(s, "public key")?;
        VerifyingKey::from_bytes(&bytes)
            .map(PublicKey)
            .map_err(|_| KeyParseError {
                what: "public key",
                reason: "not a point of the ed25519 curve".to_owned(),
                expected: 64,
            })
    }
}

/// Parses 64 hex digits into 32 bytes.
///
/// # Errors
/// A [`KeyParseError`] naming `what` for a wrong length or a non-hex character.
pub fn parse_hex32(s: &str, what: &'static str) -> Result<[u8; 32], KeyParseError> {
    let s = s.trim();
    let err = |reason: String| KeyParseError {
        what,
        reason,
        expected: 64,
    };
    if s.len() != 64 || !s.is_ascii() {
        return Err(err(format!("{} characters", s.chars().count())));
    }
    let mut out = [0u8; 32];
    for (i, byte) in out.iter_mut().enumerate() {
        let pair = &s[2 * i..2 * i + 2];
        *byte = u8::from_str_radix(pair, 16)
            .map_err(|_| err(format!("{pair:?} at offset {} is not hex", 2 * i)))?;
    }
    Ok(out)
}

/// Whose weights a receiver accepts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Trust {
    /// Only messages signed by one of these keys.
    Keys(Vec<PublicKey>),
    /// Any message with a valid SHA-256 (a remote actor started without `--trust-key`: it
    /// cannot tell the learner from anyone else who reaches it, and says so).
    Anyone,
}

impl Trust {
    /// Trusts one key.
    pub fn key(key: PublicKey) -> Self {
        Self::Keys(vec![key])
    }

    /// Checks the header's signature against the trusted keys.
    ///
    /// # Errors
    /// [`WireError::Signature`] if no trusted key made it.
    pub fn verify(&self, header: &WeightsHeader) -> Result<(), WireError> {
        let keys = match self {
            Trust::Anyone => return Ok(()),
            Trust::Keys(keys) => keys,
        };
        let signed = signed_bytes(header);
        let signature = Signature::from_bytes(&header.signature);
        if keys.iter().any(|k| k.0.verify(&signed, &signature).is_ok()) {
            return Ok(());
        }
        Err(WireError::Signature {
            message: MESSAGE,
            trusted: keys.len(),
        })
    }
}

impl Trust {
    /// Checks the signature of a record signed by [`WeightsSigner::sign_record`] with the
    /// same `context`; `message` names the record in the error. [`Trust::Anyone`] accepts
    /// any signature.
    ///
    /// # Errors
    /// [`WireError::Signature`] if no trusted key made it.
    pub fn verify_record(
        &self,
        message: &'static str,
        context: &[u8],
        record: &[u8],
        signature: &[u8; SIGNATURE_BYTES],
    ) -> Result<(), WireError> {
        let keys = match self {
            Trust::Anyone => return Ok(()),
            Trust::Keys(keys) => keys,
        };
        let mut signed = Vec::with_capacity(context.len() + record.len());
        signed.extend_from_slice(context);
        signed.extend_from_slice(record);
        let signature = Signature::from_bytes(signature);
        if keys.iter().any(|k| k.0.verify(&signed, &signature).is_ok()) {
            return Ok(());
        }
        Err(WireError::Signature {
            message,
            trusted: keys.len(),
        })
    }
}

/// The context string and the header without its signature.
fn signed_bytes(header: &WeightsHeader) -> [u8; CONTEXT.len() + WEIGHTS_SIGNED_BYTES] {
    let mut out = [0u8; CONTEXT.len() + WEIGHTS_SIGNED_BYTES];
    out[..CONTEXT.len()].copy_from_slice(CONTEXT);
    out[CONTEXT.len()..].copy_from_slice(&header.to_bytes()[..WEIGHTS_SIGNED_BYTES]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::weights::{encode, WeightsKind, WeightsMsg, WEIGHTS_HEADER_BYTES};

    fn signer(n: u8) -> WeightsSigner {
        WeightsSigner::from_seed([n; 32])
    }

    fn signed_message(by: &WeightsSigner) -> (WeightsHeader, Vec<u8>) {
        let parts: [&[u8]; 3] = [b"seed = 3\n", &[1, 2, 3], &[4; 9]];
        let mut header = WeightsHeader::new(0xab, 7, 2, WeightsKind::Weights, parts);
        by.sign(&mut header);
        (header, parts.concat())
    }

    #[test]
    fn a_signature_verifies_with_its_key_only() {
        let (header, _) = signed_message(&signer(1));
        assert_eq!(Trust::key(signer(1).public()).verify(&header), Ok(()));
        let err = Trust::key(signer(2).public()).verify(&header).unwrap_err();
        assert!(err.to_string().contains("signature"), "{err}");
        // Any of several trusted keys will do; none at all trusts nobody.
        let both = Trust::Keys(vec![signer(2).public(), signer(1).public()]);
        assert_eq!(both.verify(&header), Ok(()));
        assert!(Trust::Keys(Vec::new()).verify(&header).is_err());
        assert_eq!(Trust::Anyone.verify(&header), Ok(()));
    }

    #[test]
    fn every_flipped_header_bit_breaks_the_signature() {
        let (header, body) = signed_message(&signer(1));
        let trust = Trust::key(signer(1).public());
        let mut bytes = Vec::new();
        encode(&header, [&body[..9], &body[9..12], &body[12..]], &mut bytes);
        assert!(WeightsMsg::decode(&bytes, Some(0xab)).is_ok());
        for i in 0..WEIGHTS_HEADER_BYTES * 8 {
            let mut bad = bytes.clone();
            bad[i / 8] ^= 1 << (i % 8);
            let h = WeightsHeader::from_bytes(&bad).unwrap();
            assert!(trust.verify(&h).is_err(), "bit {i} of the header");
        }
    }

    #[test]
    fn public_keys_round_trip_through_hex_and_bad_hex_is_named() {
        let key = signer(9).public();
        let hex = key.to_string();
        assert_eq!(hex.len(), 64);
        assert_eq!(format!(" {hex}\n").parse::<PublicKey>(), Ok(key));
        let short = hex[..62].parse::<PublicKey>().unwrap_err();
        assert!(short.to_string().contains("62 characters"), "{short}");
        let bad = format!("zz{}", &hex[2..]).parse::<PublicKey>().unwrap_err();
        assert!(bad.to_string().contains("\"zz\" at offset 0"), "{bad}");
    }

    #[test]
    fn generated_keys_differ() {
        let (a, b) = (
            WeightsSigner::generate().unwrap(),
            WeightsSigner::generate().unwrap(),
        );
        assert_ne!(a.public(), b.public());
        assert_eq!(WeightsSigner::from_seed(a.seed()).public(), a.public());
    }
}
