//! numpy's `.npz`: a zip archive of `.npy` arrays, one per key (`KEY.npy`), stored
//! uncompressed as `numpy.savez` writes it, so `numpy.load(path)` reads it without pickle.
//!
//! The zip container is the `zip` crate's. The `.npy` headers are written here: the format
//! (version 1.0, numpy's `format.py`) is a magic string, a version, a little-endian `u16`
//! header length and a Python dict literal padded to a multiple of 64 bytes; no crate does
//! only that without pulling in an ndarray type this program has no other use for.

use std::io::Write;

/// One array's element type and little-endian bytes.
pub enum Data {
    F64(Vec<f64>),
    I64(Vec<i64>),
    /// Interleaved (re, im).
    C128(Vec<(f64, f64)>),
    /// Fixed-width UTF-32 strings (`<U{width}`), as numpy stores `str` arrays.
    Str(Vec<String>),
}

pub struct Array {
    pub shape: Vec<usize>,
    pub data: Data,
}

impl Array {
    pub fn f64(shape: Vec<usize>, v: Vec<f64>) -> Self {
        Array {
            shape,
            data: Data::F64(v),
        }
    }
    pub fn i64(shape: Vec<usize>, v: Vec<i64>) -> Self {
        Array {
            shape,
            data: Data::I64(v),
        }
    }
    pub fn c128(shape: Vec<usize>, v: Vec<(f64, f64)>) -> Self {
        Array {
            shape,
            data: Data::C128(v),
        }
    }
    /// A 1-d string array.
    pub fn strings(v: Vec<String>) -> Self {
        Array {
            shape: vec![v.len()],
            data: Data::Str(v),
        }
    }
    /// A 0-d string (`numpy.load(..)["model"][()]`, or `str(...)`).
    pub fn string(v: &str) -> Self {
        Array {
            shape: vec![],
            data: Data::Str(vec![v.to_string()]),
        }
    }

    /// The `.npy` file: header then data, C order.
    pub fn npy(&self) -> Vec<u8> {
        let (descr, body) = match &self.data {
            Data::F64(v) => (
                "<f8".to_string(),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Data::I64(v) => (
                "<i8".to_string(),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            Data::C128(v) => (
                "<c16".to_string(),
                v.iter()
                    .flat_map(|(re, im)| re.to_le_bytes().into_iter().chain(im.to_le_bytes()))
                    .collect(),
            ),
            Data::Str(v) => {
                let width = v
                    .iter()
                    .map(|s| s.chars().count())
                    .max()
                    .unwrap_or(0)
                    .max(1);
                let mut body: Vec<u8> = Vec::with_capacity(v.len() * width * 4);
                for s in v {
                    let mut n = 0;
                    for ch in s.chars() {
                        body.extend_from_slice(&(ch as u32).to_le_bytes());
                        n += 1;
                    }
                    body.resize(body.len() + 4 * (width - n), 0);
                }
                (format!("<U{width}"), body)
            }
        };
        let shape = match self.shape.as_slice() {
            [] => "()".to_string(),
            [n] => format!("({n},)"),
            dims => format!(
                "({})",
                dims.iter()
                    .map(|d| d.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        // magic (6) + version (2) + length (2) + header + '\n', to a multiple of 64.
        let unpadded = 10 + header.len() + 1;
        header.extend(std::iter::repeat_n(
            ' ',
            unpadded.next_multiple_of(64) - unpadded,
        ));
        header.push('\n');
        let mut out = Vec::with_capacity(10 + header.len() + body.len());
        out.extend_from_slice(b"\x93NUMPY\x01\x00");
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(&body);
        out
    }
}

/// The archive of `arrays` (key, array), in order.
pub fn archive(arrays: &[(String, Array)]) -> std::io::Result<Vec<u8>> {
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    for (key, array) in arrays {
        let bytes = array.npy();
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .large_file(bytes.len() as u64 >= u64::from(u32::MAX));
        zip.start_file(format!("{key}.npy"), options)
            .map_err(std::io::Error::other)?;
        zip.write_all(&bytes)?;
    }
    Ok(zip.finish().map_err(std::io::Error::other)?.into_inner())
}
