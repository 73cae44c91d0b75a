//! NumPy `.npy` / `.npz` arrays of floats.
//!
//! Readers accept `float32` (`<f4`) and `float64` (`<f8`, converted to `f32`) arrays in C order
//! (big-endian `>f4`/`>f8` are accepted too) and return `(shape, data)` with `data` row-major,
//! `data.len() == shape.iter().product()`. The header is parsed here (no allocation is trusted
//! to a header before it is checked against the bytes present), so bad files give errors,
//! never panics. The writer produces version 1.0 `<f4` C-order files, atomically.

use std::io::Read;
use std::path::Path;

use super::DataError;
use super::fsutil::{read_bytes, write_atomic};
use super::npy_header::parse_header;

const MAGIC: &[u8] = b"\x93NUMPY";
const FORMAT: &str = "npy";

/// Read an `.npy` file of `f32` or `f64` values: `(shape, data)`, `data` row-major (C order).
pub fn read_npy_f32(path: &Path) -> Result<(Vec<usize>, Vec<f32>), DataError> {
    let bytes = read_bytes(path)?;
    decode_npy_f32(&bytes).map_err(|m| DataError::parse(path, FORMAT, m))
}

/// Read the array `key` of an `.npz` archive (as written by `numpy.savez`, compressed or not):
/// `(shape, data)`, `data` row-major. A missing key is an error listing the keys present.
pub fn read_npz_f32(path: &Path, key: &str) -> Result<(Vec<usize>, Vec<f32>), DataError> {
    let bytes = npz_entry(path, key)?;
    decode_npy_f32(&bytes).map_err(|m| npz_error(path, format!("array `{key}`: {m}")))
}

/// The bytes of the `.npy` entry `key` of an `.npz` archive; a missing key is an error listing
/// the keys present.
fn npz_entry(path: &Path, key: &str) -> Result<Vec<u8>, DataError> {
    let mut archive =
        npyz::npz::NpzArchive::open(path).map_err(|e| npz_error(path, e.to_string()))?;
    let entry_name = npyz::npz::file_name_from_array_name(key);
    let found = match archive.zip_archive().by_name(&entry_name) {
        Ok(mut entry) => {
            let mut bytes = Vec::new();
            entry
                .read_to_end(&mut bytes)
                .map_err(|e| npz_error(path, format!("cannot read array `{key}`: {e}")))?;
            Some(bytes)
        }
        Err(npyz::zip::result::ZipError::FileNotFound) => None,
        Err(e) => return Err(npz_error(path, e.to_string())),
    };
    let Some(bytes) = found else {
        let mut names: Vec<String> = archive.array_names().map(|n| format!("`{n}`")).collect();
        names.sort();
        let have = if names.is_empty() {
            "the archive holds no arrays".to_string()
        } else {
            format!("the archive holds {}", names.join(", "))
        };
        return Err(DataError::invalid(
            path,
            key,
            None,
            format!("no array `{key}` in the archive; {have} (set `npz-key`)"),
        ));
    };
    Ok(bytes)
}

fn npz_error(path: &Path, message: String) -> DataError {
    DataError::parse(path, "npz", message)
}

/// Write `data` (row-major, `shape.iter().product()` values) as a `<f4` C-order `.npy` file,
/// atomically.
pub fn write_npy_f32(path: &Path, shape: &[usize], data: &[f32]) -> Result<(), DataError> {
    let bytes =
        encode_npy_f32(shape, data).map_err(|m| DataError::invalid(path, "array", None, m))?;
    write_atomic(path, &bytes)
}

/// Encode an `.npy` (version 1.0, `<f4`, C order) file in memory.
pub fn encode_npy_f32(shape: &[usize], data: &[f32]) -> Result<Vec<u8>, String> {
    let count = element_count(shape).ok_or("the shape overflows `usize`")?;
    if count != data.len() {
        return Err(format!(
            "shape {shape:?} holds {count} values but {} were given",
            data.len()
        ));
    }
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    let shape_text = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape_text}, }}");
    // Magic (6) + version (2) + header length (2) + header, padded to a multiple of 64.
    let unpadded = MAGIC.len() + 4 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let header_len = u16::try_from(header.len()).map_err(|_| "the shape is too long")?;
    let mut out = Vec::with_capacity(MAGIC.len() + 4 + header.len() + 4 * data.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&header_len.to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Ok(out)
}

fn element_count(shape: &[usize]) -> Option<usize> {
    shape.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d))
}

/// Decode an in-memory `.npy` file of floats; `<f4` values keep their exact bits (a signalling
/// NaN included), `<f8` values are rounded to `f32`.
fn decode_npy_f32(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f32>), String> {
    decode_npy(bytes, false, |kind, size, b| match (kind, size) {
        (b'f', 4) => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        _ => f64::from_le_bytes(b) as f32,
    })
}

/// Decode an in-memory `.npy` file of numbers as `f64`: floats always, integers
/// (`i1`–`i8`, `u1`–`u8`) when `integers` is set (converted exactly up to 2⁵³).
fn decode_npy_f64(bytes: &[u8], integers: bool) -> Result<(Vec<usize>, Vec<f64>), String> {
    decode_npy(bytes, integers, |kind, size, b| match (kind, size) {
        (b'f', 4) => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        (b'f', _) => f64::from_le_bytes(b),
        (b'i', _) => i64::from_le_bytes(b) as f64,
        _ => u64::from_le_bytes(b) as f64,
    })
}

/// Decode an in-memory `.npy` file: each element, as `(kind, size, little-endian bytes
/// sign-extended to 8)`, goes through `convert`; integer kinds only when `integers` is set.
fn decode_npy<T>(
    bytes: &[u8],
    integers: bool,
    convert: impl Fn(u8, usize, [u8; 8]) -> T,
) -> Result<(Vec<usize>, Vec<T>), String> {
    if bytes.len() < MAGIC.len() + 2 || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not an npy file (bad magic string)".into());
    }
    let major = bytes[MAGIC.len()];
    let (len_size, rest) = match major {
        1 => (2, &bytes[MAGIC.len() + 2..]),
        2 | 3 => (4, &bytes[MAGIC.len() + 2..]),
        v => return Err(format!("unsupported npy format version {v}")),
    };
    if rest.len() < len_size {
        return Err("file is truncated inside the header".into());
    }
    let header_len = if len_size == 2 {
        usize::from(u16::from_le_bytes([rest[0], rest[1]]))
    } else {
        let n = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]);
        usize::try_from(n).map_err(|_| "header length overflows `usize`")?
    };
    let rest = &rest[len_size..];
    if rest.len() < header_len {
        return Err("file is truncated inside the header".into());
    }
    let header = std::str::from_utf8(&rest[..header_len])
        .map_err(|_| "the header is not valid text".to_string())?;
    let header = parse_header(header)?;
    let payload = &rest[header_len..];
    let count = element_count(&header.shape).ok_or("the shape overflows `usize`")?;
    let d = header.descr.as_bytes();
    let kind = (d.len() == 3 && matches!(d[0], b'<' | b'>' | b'=' | b'|'))
        .then(|| (d[0] != b'>', d[1], d[2].wrapping_sub(b'0') as usize));
    let (little, size, kind) = match kind {
        Some((little, k @ b'f', size @ (4 | 8))) => (little, size, k),
        Some((little, k @ (b'i' | b'u'), size @ (1 | 2 | 4 | 8))) if integers => (little, size, k),
        _ => {
            let expected = if integers {
                "a float or integer type (`<f4`, `<f8`, `<i4`, `<i8`, `<u4`, …)"
            } else {
                "`<f4` (float32) or `<f8` (float64)"
            };
            return Err(format!(
                "dtype `{}` is not supported; expected {expected}",
                header.descr
            ));
        }
    };
    if header.fortran_order && header.shape.iter().filter(|&&d| d > 1).count() > 1 {
        return Err(
            "array is in Fortran order; save it in C order (`numpy.ascontiguousarray`)".into(),
        );
    }
    let needed = count
        .checked_mul(size)
        .ok_or("the shape overflows `usize`")?;
    if payload.len() < needed {
        return Err(format!(
            "file is truncated: shape {:?} needs {needed} data bytes, found {}",
            header.shape,
            payload.len()
        ));
    }
    let data = payload[..needed]
        .chunks_exact(size)
        .map(|c| {
            let mut b = [0u8; 8];
            if little {
                b[..size].copy_from_slice(c);
            } else {
                for (k, x) in c.iter().rev().enumerate() {
                    b[k] = *x;
                }
            }
            let negative = kind == b'i' && b[size - 1] & 0x80 != 0;
            if negative {
                b[size..].fill(0xff);
            }
            convert(kind, size, b)
        })
        .collect();
    Ok((header.shape, data))
}

/// Read the array `key` of an `.npz` archive as `f64`, accepting integer arrays too (e.g. the
/// face and kinematic-tree tables of a body model): `(shape, data)`, `data` row-major.
pub fn read_npz_f64(path: &Path, key: &str) -> Result<(Vec<usize>, Vec<f64>), DataError> {
    let bytes = npz_entry(path, key)?;
    decode_npy_f64(&bytes, true).map_err(|m| npz_error(path, format!("array `{key}`: {m}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_padded_to_64_bytes() {
        for shape in [vec![], vec![3], vec![2, 22, 3], vec![100_000, 52, 3]] {
            let n = shape.iter().product();
            let bytes = encode_npy_f32(&shape, &vec![0.5; n]).expect("encode");
            let header_len = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
            assert_eq!((10 + header_len) % 64, 0);
            assert_eq!(bytes[10 + header_len - 1], b'\n');
            let (s, d) = decode_npy_f32(&bytes).expect("decode");
            assert_eq!(s, shape);
            assert_eq!(d.len(), n);
        }
    }

    #[test]
    fn encode_rejects_wrong_length() {
        assert!(encode_npy_f32(&[2, 3], &[0.0; 5]).is_err());
    }

    #[test]
    fn decode_rejects_bad_input_without_panicking() {
        let good = encode_npy_f32(&[2, 2], &[1.0, 2.0, 3.0, 4.0]).expect("encode");
        for cut in 0..good.len() {
            assert!(decode_npy_f32(&good[..cut]).is_err(), "cut at {cut}");
        }
        let text = String::from_utf8_lossy(&good[10..]).to_string();
        for (from, to) in [
            ("(2, 2)", "(99999999999, 99999999999)"),
            ("'<f4'", "'<i8'"),
            ("False", "True"),
            ("'<f4'", "[('a', '<f4')]"),
        ] {
            let header = text.replace(from, to);
            let mut bytes = good[..8].to_vec();
            let h = header.split('\n').next().unwrap_or_default().to_string() + "\n";
            bytes.extend_from_slice(&(h.len() as u16).to_le_bytes());
            bytes.extend_from_slice(h.as_bytes());
            bytes.extend_from_slice(&good[good.len() - 16..]);
            let err = decode_npy_f32(&bytes).expect_err(to);
            assert!(!err.is_empty());
        }
    }
}
