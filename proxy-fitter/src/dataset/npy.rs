//! The `.npy` array format (version 1.0–3.0): just what expert datasets need, with every
//! size checked before anything is allocated.

use super::MAX_DATASET_VALUES;

/// Element types read from `.npy` files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Dtype {
    F32,
    F64,
    I32,
    I64,
}

impl Dtype {
    fn from_descr(descr: &str) -> Option<Self> {
        match descr {
            "<f4" | "f4" => Some(Self::F32),
            "<f8" | "f8" => Some(Self::F64),
            "<i4" | "i4" => Some(Self::I32),
            "<i8" | "i8" => Some(Self::I64),
            _ => None,
        }
    }

    fn size(self) -> usize {
        match self {
            Self::F32 | Self::I32 => 4,
            Self::F64 | Self::I64 => 8,
        }
    }
}

/// A decoded `.npy` array: its shape and its elements as f64, in C (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NpyArray {
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

const MAGIC: &[u8] = b"\x93NUMPY";

/// Decodes a `.npy` file's bytes; the error says what is wrong. An array of more than
/// [`MAX_DATASET_VALUES`] values is refused before its data is read.
pub(crate) fn decode(bytes: &[u8]) -> Result<NpyArray, String> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not a .npy array (bad magic)".into());
    }
    let major = bytes[6];
    let (header_len, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated .npy header".into());
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(format!("unsupported .npy format version {v}")),
    };
    let header = bytes
        .get(start..start + header_len)
        .ok_or("truncated .npy header")?;
    let header = std::str::from_utf8(header).map_err(|_| "header is not text")?;
    let descr = dict_value(header, "descr").ok_or("header lacks `descr`")?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    let dtype = Dtype::from_descr(descr).ok_or_else(|| {
        format!("dtype `{descr}` is not supported (expected <f4, <f8, <i4 or <i8)")
    })?;
    let fortran = dict_value(header, "fortran_order").ok_or("header lacks `fortran_order`")?;
    let fortran = match fortran {
        "True" => true,
        "False" => false,
        other => return Err(format!("bad fortran_order `{other}`")),
    };
    let shape = parse_shape(header)?;
    let count = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .filter(|&n| n <= MAX_DATASET_VALUES)
        .ok_or_else(|| {
            format!(
                "shape {shape:?} holds more than 2^28 values (the most a dataset array may hold)"
            )
        })?;
    let body = &bytes[start + header_len..];
    let need = count * dtype.size();
    if body.len() < need {
        return Err(format!(
            "truncated data: {} bytes for shape {shape:?}, expected {need}",
            body.len()
        ));
    }
    let mut data: Vec<f64> = body[..need]
        .chunks_exact(dtype.size())
        .map(|c| match dtype {
            Dtype::F32 => f32::from_le_bytes(c.try_into().unwrap()) as f64,
            Dtype::F64 => f64::from_le_bytes(c.try_into().unwrap()),
            Dtype::I32 => i32::from_le_bytes(c.try_into().unwrap()) as f64,
            Dtype::I64 => i64::from_le_bytes(c.try_into().unwrap()) as f64,
        })
        .collect();
    if fortran && shape.len() == 2 {
        let (rows, cols) = (shape[0], shape[1]);
        let mut c_order = vec![0.0; data.len()];
        for r in 0..rows {
            for k in 0..cols {
                c_order[r * cols + k] = data[k * rows + r];
            }
        }
        data = c_order;
    } else if fortran && shape.len() > 2 {
        return Err("Fortran-ordered arrays of more than 2 dimensions are not supported".into());
    }
    Ok(NpyArray { dtype, shape, data })
}

/// The text after `'key':` up to the next top-level comma or closing brace.
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let at = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))?;
    let rest = &header[at + key.len() + 2..];
    let rest = rest.trim_start().strip_prefix(':')?.trim_start();
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    Some(rest[..end].trim())
}

fn parse_shape(header: &str) -> Result<Vec<usize>, String> {
    let at = header.find("'shape'").ok_or("header lacks `shape`")?;
    let rest = &header[at..];
    let open = rest.find('(').ok_or("bad shape: no `(`")?;
    let close = rest[open..]
        .find(')')
        .map(|len| open + len)
        .ok_or("bad shape: no `)` after the `(`")?;
    rest[open + 1..close]
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("bad shape entry `{s}`"))
        })
        .collect()
}

/// Encodes a C-ordered array as `.npy` version 1.0; `descr` is `<f4` or `<i8`.
pub(crate) fn encode(descr: &str, shape: &[usize], data_le: &[u8]) -> Vec<u8> {
    let shape_text = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    // Pad so that magic + version + length + header + newline is a multiple of 64.
    let total = MAGIC.len() + 2 + 2 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data_le.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data_le);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_then_decode_keeps_shape_and_values() {
        let values = [1.5f32, -2.0, 3.25, 0.0, 7.0, -0.5];
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let npy = encode("<f4", &[3, 2], &bytes);
        assert_eq!(
            (npy.len() - bytes.len()) % 64,
            0,
            "header must be 64-aligned"
        );
        let arr = decode(&npy).unwrap();
        assert_eq!(arr.dtype, Dtype::F32);
        assert_eq!(arr.shape, vec![3, 2]);
        let back: Vec<f32> = arr.data.iter().map(|&v| v as f32).collect();
        assert_eq!(back, values);
    }

    #[test]
    fn fortran_order_is_transposed_to_c_order() {
        // 2x3 matrix [[1,2,3],[4,5,6]] stored column-major.
        let col_major = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0];
        let bytes: Vec<u8> = col_major.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut npy = encode("<f8", &[2, 3], &bytes);
        let text = String::from_utf8_lossy(&npy[10..]).to_string();
        let pos = text.find("False").unwrap() + 10;
        npy[pos..pos + 5].copy_from_slice(b"True ");
        let arr = decode(&npy).unwrap();
        assert_eq!(arr.data, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn truncated_data_and_unknown_dtype_are_errors() {
        let bytes: Vec<u8> = [1.0f32, 2.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let npy = encode("<f4", &[2], &bytes);
        let err = decode(&npy[..npy.len() - 1]).unwrap_err();
        assert!(err.contains("truncated data"), "{err}");
        let npy = encode("<c8", &[1], &bytes);
        let err = decode(&npy).unwrap_err();
        assert!(err.contains("not supported"), "{err}");
        assert!(decode(b"hello world").unwrap_err().contains("magic"));
    }
}
