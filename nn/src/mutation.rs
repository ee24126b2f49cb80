//! [`Mutator`]: seeded mutations of a valid encoding — bit flips, truncations, interesting
//! integers and floats in headers, metadata and tensors — for the robustness tests that
//! require every decoder to return `Ok` or `Err`, never to panic or to allocate absurdly.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::tensor_file::TensorFile;

/// Numbers that break naive decoders: zero, negatives, NaN and infinities, values just past
/// the widths of integer types and the limits of [`crate::limits`], huge and tiny floats.
pub const INTERESTING_NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "-0",
    "NaN",
    "inf",
    "-inf",
    "1e39",
    "-1e39",
    "1e-45",
    "3.4e38",
    "1e308",
    "2",
    "4097",
    "65536",
    "2147483648",
    "4294967296",
    "9223372036854775807",
    "18446744073709551615",
    "18446744073709551616",
    "340282366920938463463374607431768211455",
    "99999999999999999999999999999",
    "0.5",
    "x",
    "",
];

const INTERESTING_FLOATS: [f32; 10] = [
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::MAX,
    -f32::MAX,
    1e30,
    -1e30,
    -1.0,
    0.0,
    f32::MIN_POSITIVE,
];

const INTERESTING_WORDS: [u64; 9] = [
    0,
    1,
    u64::MAX,
    u64::MAX / 2,
    1 << 32,
    1 << 40,
    (1 << 31) - 1,
    4097,
    100_000_001,
];

/// Seeded mutations of valid encodings (the same seed gives the same mutations).
///
/// # Examples
/// ```
/// use llpm_nn::mutation::Mutator;
/// let mut m = Mutator::new(7);
/// let valid = b"{\"shape\": [3, 4]}";
/// let mutated = m.bytes(valid);
/// assert_eq!(Mutator::new(7).bytes(valid), mutated);
/// let text = m.text("[3, 64, 1]");
/// assert_ne!(text, "[3, 64, 1]");
/// ```
#[derive(Debug, Clone)]
pub struct Mutator {
    rng: ChaCha8Rng,
}

impl Mutator {
    /// A mutator drawing from `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The underlying generator, for a caller's own choices.
    pub fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// One of [`INTERESTING_NUMBERS`].
    pub fn number(&mut self) -> &'static str {
        INTERESTING_NUMBERS[self.rng.random_range(0..INTERESTING_NUMBERS.len())]
    }

    /// An interesting f32: NaN, ±∞, ±`f32::MAX`, ±1e30, −1, 0, the least positive normal.
    pub fn float(&mut self) -> f32 {
        INTERESTING_FLOATS[self.rng.random_range(0..INTERESTING_FLOATS.len())]
    }

    /// `valid` with one to three byte-level edits: a bit flipped, a byte or a
    /// little-endian 8-byte word overwritten with an interesting value, a truncation, a
    /// range deleted or duplicated, or a run of digits replaced by an interesting number.
    pub fn bytes(&mut self, valid: &[u8]) -> Vec<u8> {
        let mut out = valid.to_vec();
        for _ in 0..self.rng.random_range(1..=3) {
            self.edit(&mut out);
        }
        out
    }

    fn edit(&mut self, out: &mut Vec<u8>) {
        if out.is_empty() {
            out.push(self.rng.random());
            return;
        }
        let n = out.len();
        let at = self.rng.random_range(0..n);
        match self.rng.random_range(0..7) {
            0 => out[at] ^= 1 << self.rng.random_range(0..8),
            1 => out[at] = [0, 0xff, 0x7f, 0x80, b'(', b')', b',', b'-', b'9'][at % 9],
            2 => out.truncate(at),
            3 => {
                let word = INTERESTING_WORDS[self.rng.random_range(0..INTERESTING_WORDS.len())];
                let len = 8.min(n - at);
                out[at..at + len].copy_from_slice(&word.to_le_bytes()[..len]);
            }
            4 => {
                let end = self.rng.random_range(at..=n.min(at + 64));
                out.drain(at..end);
            }
            5 => {
                let end = self.rng.random_range(at..=n.min(at + 64));
                let copy = out[at..end].to_vec();
                out.splice(at..at, copy);
            }
            _ => {
                let runs = digit_runs(out);
                if runs.is_empty() {
                    out[at] ^= 0x20;
                } else {
                    let (s, e) = runs[self.rng.random_range(0..runs.len())];
                    let number = self.number().as_bytes().to_vec();
                    out.splice(s..e, number);
                }
            }
        }
    }

    /// `valid` with a run of digits (a number) replaced by an interesting number, or, one
    /// time in four, entirely replaced by one, or byte-mutated (lossily back to text).
    pub fn text(&mut self, valid: &str) -> String {
        let runs = digit_runs(valid.as_bytes());
        match self.rng.random_range(0..4) {
            0 => self.number().to_string(),
            1 => String::from_utf8_lossy(&self.bytes(valid.as_bytes())).into_owned(),
            _ if runs.is_empty() => self.number().to_string(),
            _ => {
                let (s, e) = runs[self.rng.random_range(0..runs.len())];
                format!("{}{}{}", &valid[..s], self.number(), &valid[e..])
            }
        }
    }

    /// A copy of `valid` with one structural edit: a metadata value mutated
    /// ([`Mutator::text`]) or removed, a tensor value set to an interesting float, a tensor
    /// reshaped (one value fewer or more, or flattened), or a tensor removed.
    pub fn tensor_file(&mut self, valid: &TensorFile) -> TensorFile {
        let keys: Vec<&String> = valid.metadata_map().keys().collect();
        let names: Vec<&str> = valid.names().collect();
        let kind = self.rng.random_range(0..6);
        let key = (!keys.is_empty()).then(|| keys[self.rng.random_range(0..keys.len())].clone());
        let name = (!names.is_empty()).then(|| names[self.rng.random_range(0..names.len())]);
        let mut out = TensorFile::with_source_name(valid.source_name());
        for (k, v) in valid.metadata_map() {
            match (kind, &key) {
                (0 | 1, Some(key)) if key == k => {
                    let v = self.text(v);
                    out.set_metadata(k, &v);
                }
                (2, Some(key)) if key == k => {}
                _ => out.set_metadata(k, v),
            }
        }
        for n in valid.names() {
            let t = valid.tensor(n).expect("a listed tensor");
            let (mut shape, mut data) = (t.shape.clone(), t.data.clone());
            if Some(n) == name {
                match kind {
                    3 if !data.is_empty() => {
                        let i = self.rng.random_range(0..data.len());
                        data[i] = self.float();
                    }
                    4 => {
                        if self.rng.random() && !data.is_empty() {
                            data.pop();
                        } else {
                            data.push(0.5);
                        }
                        shape = vec![data.len()];
                    }
                    5 => continue,
                    _ => {}
                }
            }
            out.insert(n, shape, data).expect("names are unique");
        }
        out
    }
}

/// `(start, end)` of every maximal run of ASCII digits in `bytes`.
fn digit_runs(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut runs = Vec::new();
    let mut start = None;
    for (i, b) in bytes.iter().enumerate() {
        match (b.is_ascii_digit(), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                runs.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        runs.push((s, bytes.len()));
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutations_are_seeded_and_change_the_input() {
        let valid = b"{\"a\": [12, 345], \"b\": \"x\"}".to_vec();
        let (mut a, mut b) = (Mutator::new(1), Mutator::new(1));
        let mut changed = 0;
        for _ in 0..200 {
            let (x, y) = (a.bytes(&valid), b.bytes(&valid));
            assert_eq!(x, y);
            changed += usize::from(x != valid);
        }
        assert!(changed > 150, "{changed}");
        assert_eq!(digit_runs(b"a12b3"), [(1, 3), (4, 5)]);
        let mut file = TensorFile::new();
        file.insert("t", vec![2], vec![1.0, 2.0]).unwrap();
        file.set_metadata("k", "[1, 2]");
        let edited = (0..50).filter(|_| a.tensor_file(&file) != file).count();
        assert!(edited > 25, "{edited}");
    }
}
