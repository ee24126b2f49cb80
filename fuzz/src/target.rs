//! [`Target`]: one decoder under test, with the valid inputs its mutations start from and the
//! [`Shape`] of those inputs that the mutator aims at.

use rand_chacha::ChaCha8Rng;

/// Why a target rejected an input: the decoder's own error (counted, never a failure).
pub type Rejection = Box<dyn std::error::Error>;

/// One decoder under test. Implement it in a file of `targets/` and list it in
/// [`crate::targets::NAMES`] and [`crate::targets::by_name`].
///
/// `run` must return `Err` for every input it cannot accept: a panic, an abort (such as an
/// allocation beyond the memory limit) or a hang is a finding.
pub trait Target {
    /// The name on the command line and in crash file names.
    fn name(&self) -> &'static str;

    /// Valid inputs the mutations start from (at least one).
    fn seeds(&self) -> Vec<Vec<u8>>;

    /// Where the inputs hold structure (fixed header fields, a body of values, tokens).
    fn shape(&self) -> Shape {
        Shape::default()
    }

    /// Decodes one input, as the code under test would on receipt, and uses what it decoded.
    ///
    /// # Errors
    /// The decoder's error: the input was rejected.
    fn run(&mut self, input: &[u8]) -> Result<(), Rejection>;
}

/// Where a target's inputs hold structure, for the mutations that aim at it.
#[derive(Debug, Clone, Default)]
pub struct Shape {
    /// Little-endian integer fields at fixed offsets (a header's).
    pub fields: Vec<Field>,
    /// Where a body of `f32` values starts (it runs to the end of the input).
    pub f32_body: Option<usize>,
    /// Byte strings worth inserting or writing over (keys, type names, numbers as text).
    pub tokens: Vec<Vec<u8>>,
    /// A mutation that knows the format (e.g. [`crate::safetensors::mutate`]), drawn as
    /// often as all the byte-level ones together.
    pub structured: Option<fn(&mut ChaCha8Rng, &mut Vec<u8>)>,
}

/// A little-endian integer field of an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Its offset in bytes.
    pub offset: usize,
    /// Its width in bytes: 4 or 8.
    pub width: usize,
}

impl Field {
    /// A field of `width` bytes at `offset`.
    pub const fn new(offset: usize, width: usize) -> Self {
        Self { offset, width }
    }
}
