//! [`Mutator`]: input number `i` of a run is its seed input with a few structural mutations,
//! drawn from `ChaCha8(seed)` on stream `i`, so that any input can be made again from
//! `(seed, i)` alone (the driver does, for an input whose process died).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::target::Shape;

/// Integers worth writing into a size or count field.
const INTERESTING_U32: [u32; 20] = [
    0,
    1,
    2,
    3,
    4,
    7,
    8,
    16,
    255,
    256,
    0x7fff,
    0x8000,
    0xffff,
    0x1_0000,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_fffe,
    u32::MAX,
    2_454_267_026, // with 2^31 envs, wraps a rollout body length to 0
    1 << 20,
];

/// 64-bit integers worth writing into a length or id field.
const INTERESTING_U64: [u64; 10] = [
    0,
    1,
    u64::MAX,
    i64::MIN as u64,
    i64::MAX as u64,
    1 << 32,
    (1 << 32) + 1,
    1 << 40,
    u32::MAX as u64,
    0x8000_0000,
];

/// Floats worth writing into a body: non-finite, huge, signed zero, bounds and just past
/// them, fractions and action indices.
const INTERESTING_F32: [f32; 24] = [
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    3e38,
    -3e38,
    f32::MAX,
    f32::MIN,
    -0.0,
    0.0,
    1.0,
    -1.0,
    0.5,
    2.0,
    3.0,
    1e9,
    1.000_001e9,
    -1e6,
    -1.000_001e6,
    1e3,
    1e15,
    f32::MIN_POSITIVE,
    1e-45,
    16_777_217.0,
    501.0,
];

/// Makes the inputs of a run from a target's seeds and shape.
#[derive(Debug, Clone)]
pub struct Mutator {
    seeds: Vec<Vec<u8>>,
    shape: Shape,
    seed: u64,
    max_len: usize,
}

impl Mutator {
    /// A mutator over `seeds` (at least one) for run seed `seed`.
    ///
    /// # Panics
    /// If `seeds` is empty.
    pub fn new(seeds: Vec<Vec<u8>>, shape: Shape, seed: u64) -> Self {
        assert!(!seeds.is_empty(), "a target needs at least one seed input");
        let longest = seeds.iter().map(Vec::len).max().unwrap_or(0);
        Self {
            seeds,
            shape,
            seed,
            max_len: 2 * longest + 4096,
        }
    }

    /// Writes input number `index` into `out`.
    pub fn input(&self, index: u64, out: &mut Vec<u8>) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(index);
        out.clear();
        out.extend_from_slice(&self.seeds[rng.random_range(0..self.seeds.len())]);
        let rounds = match rng.random_range(0..8) {
            0..=3 => 1,
            4 | 5 => 2,
            6 => 3,
            _ => rng.random_range(4..9),
        };
        for _ in 0..rounds {
            self.mutate(&mut rng, out);
        }
        out.truncate(self.max_len);
    }

    fn mutate(&self, rng: &mut ChaCha8Rng, out: &mut Vec<u8>) {
        if let Some(structured) = self.shape.structured {
            if rng.random_bool(0.5) {
                return structured(rng, out);
            }
        }
        let len = out.len();
        match rng.random_range(0..14) {
            0 if len > 0 => {
                let at = rng.random_range(0..len);
                out[at] ^= 1 << rng.random_range(0..8);
            }
            1 if len > 0 => {
                let at = rng.random_range(0..len);
                out[at] = [0, 0xff, 0x7f, 0x80, 1, rng.random()][rng.random_range(0..6)];
            }
            2..=4 if !self.shape.fields.is_empty() => self.field(rng, out),
            5..=7 if self.shape.f32_body.is_some() => self.value(rng, out),
            8 => {
                let at = rng.random_range(0..=len);
                let width = [4, 8][rng.random_range(0..2)];
                write_integer(rng, out, at, width);
            }
            9 => {
                let cut = match rng.random_range(0..4) {
                    0 => rng.random_range(0..=len),
                    1 => len.saturating_sub(rng.random_range(1..=8)),
                    2 => self.boundary(rng),
                    _ => len / 2,
                };
                out.truncate(cut);
            }
            10 => {
                let n = rng.random_range(1..=256);
                match rng.random_range(0..3) {
                    0 => out.resize(len + n, 0),
                    1 => out.extend((0..n).map(|_| rng.random::<u8>())),
                    _ if len > 0 => {
                        let start = rng.random_range(0..len);
                        let end = (start + n).min(len);
                        out.extend_from_within(start..end);
                    }
                    _ => out.resize(len + n, 0xff),
                }
            }
            11 => {
                let other = &self.seeds[rng.random_range(0..self.seeds.len())];
                let at = rng.random_range(0..=len);
                let from = if rng.random_bool(0.5) {
                    at.min(other.len())
                } else {
                    rng.random_range(0..=other.len())
                };
                out.truncate(at);
                out.extend_from_slice(&other[from..]);
            }
            12 if len > 0 => {
                let start = rng.random_range(0..len);
                let end = rng.random_range(start..=len.min(start + 512));
                if rng.random_bool(0.5) {
                    out.drain(start..end);
                } else if len + (end - start) <= self.max_len {
                    let part = out[start..end].to_vec();
                    let at = rng.random_range(0..=len);
                    out.splice(at..at, part);
                }
            }
            13 if !self.shape.tokens.is_empty() => {
                let token = &self.shape.tokens[rng.random_range(0..self.shape.tokens.len())];
                let at = rng.random_range(0..=len);
                if rng.random_bool(0.5) {
                    let end = (at + token.len()).min(len);
                    out.splice(at..end, token.iter().copied());
                } else {
                    out.splice(at..at, token.iter().copied());
                }
            }
            _ => {
                // The mutation drawn does not apply (an empty input, no such structure):
                // append a random byte instead, so that every round changes something.
                out.push(rng.random());
            }
        }
    }

    /// An interesting value, a small step, or another field's value, into a header field.
    fn field(&self, rng: &mut ChaCha8Rng, out: &mut [u8]) {
        let fields = &self.shape.fields;
        let f = fields[rng.random_range(0..fields.len())];
        if f.offset + f.width > out.len() {
            return;
        }
        let at = f.offset..f.offset + f.width;
        match rng.random_range(0..3) {
            0 => write_integer(rng, out, f.offset, f.width),
            1 => {
                let delta = rng.random_range(-8i64..=8) as u64;
                if f.width == 4 {
                    let v = u32::from_le_bytes(out[at.clone()].try_into().unwrap_or([0; 4]));
                    out[at].copy_from_slice(&v.wrapping_add(delta as u32).to_le_bytes());
                } else {
                    let v = u64::from_le_bytes(out[at.clone()].try_into().unwrap_or([0; 8]));
                    out[at].copy_from_slice(&v.wrapping_add(delta).to_le_bytes());
                }
            }
            _ => {
                let g = fields[rng.random_range(0..fields.len())];
                if g.width == f.width && g.offset + g.width <= out.len() {
                    out.copy_within(g.offset..g.offset + g.width, f.offset);
                }
            }
        }
    }

    /// An interesting `f32` (or a run of them) at a random place of the body.
    fn value(&self, rng: &mut ChaCha8Rng, out: &mut [u8]) {
        let start = self.shape.f32_body.unwrap_or(0);
        let count = out.len().saturating_sub(start) / 4;
        if count == 0 {
            return;
        }
        let v = if rng.random_range(0..8) == 0 {
            f32::from_bits(rng.random())
        } else {
            INTERESTING_F32[rng.random_range(0..INTERESTING_F32.len())]
        };
        let first = rng.random_range(0..count);
        let run = if rng.random_bool(0.8) {
            1
        } else {
            rng.random_range(1..=64)
        };
        for i in first..(first + run).min(count) {
            let at = start + 4 * i;
            out[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
    }

    /// A truncation point worth trying: a field's or the body's edge.
    fn boundary(&self, rng: &mut ChaCha8Rng) -> usize {
        let edges: Vec<usize> = self
            .shape
            .fields
            .iter()
            .map(|f| f.offset)
            .chain(self.shape.f32_body)
            .collect();
        if edges.is_empty() {
            return 0;
        }
        edges[rng.random_range(0..edges.len())]
    }
}

/// An interesting little-endian integer of `width` (4 or 8) bytes at `at`, if it fits.
fn write_integer(rng: &mut ChaCha8Rng, out: &mut [u8], at: usize, width: usize) {
    if at + width > out.len() {
        return;
    }
    if width == 4 {
        let v = INTERESTING_U32[rng.random_range(0..INTERESTING_U32.len())];
        out[at..at + 4].copy_from_slice(&v.to_le_bytes());
    } else {
        let v = INTERESTING_U64[rng.random_range(0..INTERESTING_U64.len())];
        out[at..at + 8].copy_from_slice(&v.to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::target::Field;

    #[test]
    fn an_input_is_made_again_from_its_seed_and_index() {
        let shape = Shape {
            fields: vec![Field::new(0, 4), Field::new(4, 8)],
            f32_body: Some(12),
            tokens: vec![b"key".to_vec()],
            structured: None,
        };
        let m = Mutator::new(vec![vec![7; 40], vec![1; 64]], shape, 3);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut differ = 0;
        for i in 0..500 {
            m.input(i, &mut a);
            m.input(i, &mut b);
            assert_eq!(a, b);
            differ += usize::from(a != vec![7; 40] && a != vec![1; 64]);
        }
        assert!(differ > 450, "{differ} of 500 inputs mutated");
    }
}
