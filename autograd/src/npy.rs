//! NumPy `.npy` files, so tensors move to and from NumPy and PyTorch (`np.save` / `np.load`).
//!
//! Layout: the magic `\x93NUMPY`, a version byte pair (1.0, 2.0 or 3.0), the header length
//! (u16 little-endian in 1.0, u32 after), then a Python dict literal such as
//! `{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }` padded with spaces and a newline
//! so that the data starts at a multiple of 64 bytes, then the raw elements.
//!
//! Reading accepts float (`f4`, `f8`), integer (`i1`..`i8`, `u1`..`u8`) and boolean (`b1`)
//! elements in either byte order and converts them to the tensor's element type; writing always
//! produces `<f4` or `<f8`, version 1.0 (2.0 for huge headers). Fortran order is refused. Every
//! malformed input is an `Error::File` naming the file and what is wrong.

use std::path::{Path, PathBuf};

use crate::shape::numel;
use crate::{Error, Float, Result, Tensor};

const MAGIC: &[u8; 6] = b"\x93NUMPY";
/// The data starts at a multiple of this many bytes (NumPy's alignment).
const ALIGN: usize = 64;
/// The name used in errors for in-memory buffers.
const IN_MEMORY: &str = "<npy bytes>";

impl<T: Float> Tensor<T> {
    /// Reads a `.npy` file (see the module doc for what is accepted).
    pub fn read_npy(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| file_error(path, e.to_string()))?;
        parse(&bytes).map_err(|message| file_error(path, message))
    }

    /// Writes the tensor as a C-order little-endian `.npy` file of its own element type.
    pub fn write_npy(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        std::fs::write(path, self.to_npy_bytes()).map_err(|e| file_error(path, e.to_string()))
    }

    /// Parses the bytes of a `.npy` file held in memory.
    pub fn from_npy_bytes(bytes: &[u8]) -> Result<Self> {
        parse(bytes).map_err(|message| file_error(Path::new(IN_MEMORY), message))
    }

    /// The bytes of a `.npy` file holding this tensor.
    pub fn to_npy_bytes(&self) -> Vec<u8> {
        let shape = match self.shape() {
            [] => "()".to_string(),
            [d] => format!("({d},)"),
            dims => {
                let parts: Vec<String> = dims.iter().map(|d| d.to_string()).collect();
                format!("({})", parts.join(", "))
            }
        };
        let dict = format!(
            "{{'descr': '{}', 'fortran_order': False, 'shape': {shape}, }}",
            T::NPY_DESCR
        );
        // Version 1.0 stores the header length in 2 bytes; longer headers need 2.0 (4 bytes).
        let v1_len = padded_len(MAGIC.len() + 4, dict.len());
        let (version, len_bytes) = if v1_len - MAGIC.len() - 4 <= u16::MAX as usize {
            (1u8, 2)
        } else {
            (2u8, 4)
        };
        let prefix = MAGIC.len() + 2 + len_bytes;
        let header_len = padded_len(prefix, dict.len()) - prefix;
        let mut out = Vec::with_capacity(prefix + header_len + self.numel() * size_of::<T>());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&[version, 0]);
        if version == 1 {
            out.extend_from_slice(&(header_len as u16).to_le_bytes());
        } else {
            out.extend_from_slice(&(header_len as u32).to_le_bytes());
        }
        out.extend_from_slice(dict.as_bytes());
        out.resize(prefix + header_len - 1, b' ');
        out.push(b'\n');
        out.extend_from_slice(&T::to_le_bytes_vec(self.data()));
        out
    }
}

fn file_error(path: &Path, message: String) -> Error {
    Error::File {
        path: PathBuf::from(path),
        message,
    }
}

/// Total length of prefix + dict + padding + newline, rounded up to the alignment.
fn padded_len(prefix: usize, dict: usize) -> usize {
    (prefix + dict + 1).div_ceil(ALIGN) * ALIGN
}

/// The element types a file may hold.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Float,
    Signed,
    Unsigned,
    Bool,
}

#[derive(Clone, Copy, Debug)]
struct Dtype {
    kind: Kind,
    width: usize,
    little_endian: bool,
}

impl Dtype {
    /// Parses a NumPy `descr` such as `<f4`, `>i8`, `|u1`.
    fn parse(descr: &str) -> std::result::Result<Dtype, String> {
        let unsupported = || format!("unsupported dtype '{descr}' (expected e.g. '<f4' or '<f8')");
        let mut chars = descr.chars();
        let order = chars.next().ok_or_else(unsupported)?;
        let kind = match chars.next().ok_or_else(unsupported)? {
            'f' => Kind::Float,
            'i' => Kind::Signed,
            'u' => Kind::Unsigned,
            'b' => Kind::Bool,
            _ => return Err(unsupported()),
        };
        let width: usize = chars.as_str().parse().map_err(|_| unsupported())?;
        let width_ok = match kind {
            Kind::Float => width == 4 || width == 8,
            Kind::Signed | Kind::Unsigned => [1, 2, 4, 8].contains(&width),
            Kind::Bool => width == 1,
        };
        let little_endian = match order {
            '<' => true,
            '>' => false,
            // '|' means "byte order does not apply" and is only valid for one-byte elements.
            '|' if width == 1 => true,
            _ => return Err(unsupported()),
        };
        if !width_ok {
            return Err(unsupported());
        }
        Ok(Dtype {
            kind,
            width,
            little_endian,
        })
    }

    /// One element from its bytes, as f64 (exact for every float and for integers below 2^53).
    fn decode(&self, bytes: &[u8]) -> f64 {
        let mut b = [0u8; 8];
        b[..self.width].copy_from_slice(bytes);
        if !self.little_endian {
            b[..self.width].reverse();
        }
        let w = self.width;
        match self.kind {
            Kind::Float if w == 4 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Kind::Float => f64::from_le_bytes(b),
            Kind::Unsigned | Kind::Bool => u64::from_le_bytes(b) as f64,
            Kind::Signed => {
                // Sign-extend from `w` bytes.
                let shift = 64 - 8 * w as u32;
                ((u64::from_le_bytes(b) << shift) as i64 >> shift) as f64
            }
        }
    }
}

/// The three header fields this reader needs.
struct Header {
    dtype: Dtype,
    shape: Vec<usize>,
}

fn parse<T: Float>(bytes: &[u8]) -> std::result::Result<Tensor<T>, String> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not a .npy file (bad magic)".into());
    }
    let version = bytes
        .get(6..8)
        .ok_or("truncated before the version bytes")?;
    let len_bytes = match (version[0], version[1]) {
        (1, 0) => 2,
        (2, 0) | (3, 0) => 4,
        (major, minor) => return Err(format!("unsupported .npy version {major}.{minor}")),
    };
    let len_field = bytes
        .get(8..8 + len_bytes)
        .ok_or("truncated in the header length")?;
    let header_len = len_field
        .iter()
        .rev()
        .fold(0usize, |acc, &b| (acc << 8) | b as usize);
    let start = 8 + len_bytes;
    let header = bytes
        .get(start..start + header_len)
        .ok_or_else(|| format!("truncated header: {header_len} bytes announced"))?;
    let header = std::str::from_utf8(header).map_err(|_| "the header is not UTF-8 text")?;
    let Header { dtype, shape } = parse_header(header)?;

    let n = shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .and_then(|n| n.checked_mul(dtype.width))
        .ok_or_else(|| format!("shape {shape:?} is too large"))?;
    let data = &bytes[start + header_len..];
    if data.len() != n {
        let what = if data.len() < n {
            "truncated data"
        } else {
            "trailing bytes after the data"
        };
        return Err(format!(
            "{what}: shape {shape:?} of {} needs {n} bytes, the file holds {}",
            dtype_name(&dtype),
            data.len()
        ));
    }
    let values: Vec<T> =
        if dtype.kind == Kind::Float && dtype.little_endian && T::NPY_DESCR == dtype_name(&dtype) {
            T::from_le_bytes_slice(data)
        } else {
            data.chunks_exact(dtype.width)
                .map(|c| T::from_f64(dtype.decode(c)))
                .collect()
        };
    debug_assert_eq!(values.len(), numel(&shape));
    Ok(Tensor::from_parts(values, shape))
}

/// The little-endian descr of a dtype, for messages and the fast path.
fn dtype_name(d: &Dtype) -> String {
    let kind = match d.kind {
        Kind::Float => 'f',
        Kind::Signed => 'i',
        Kind::Unsigned => 'u',
        Kind::Bool => 'b',
    };
    let order = if d.width == 1 {
        '|'
    } else if d.little_endian {
        '<'
    } else {
        '>'
    };
    format!("{order}{kind}{}", d.width)
}

/// Parses the header dict: string keys mapping to strings, booleans or tuples of integers.
fn parse_header(text: &str) -> std::result::Result<Header, String> {
    let mut p = DictParser {
        s: text.trim_end_matches(['\n', ' ', '\0']).as_bytes(),
        at: 0,
    };
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    p.expect(b'{')?;
    loop {
        p.skip_space();
        if p.eat(b'}') {
            break;
        }
        let key = p.string()?;
        p.expect(b':')?;
        match key.as_str() {
            "descr" => descr = Some(p.string()?),
            "fortran_order" => fortran = Some(p.boolean()?),
            "shape" => shape = Some(p.tuple()?),
            other => return Err(format!("unexpected header key '{other}'")),
        }
        p.skip_space();
        if !p.eat(b',') {
            p.expect(b'}')?;
            break;
        }
    }
    p.skip_space();
    if p.at != p.s.len() {
        return Err("unexpected text after the header dict".into());
    }
    let descr = descr.ok_or("the header has no 'descr'")?;
    let fortran = fortran.ok_or("the header has no 'fortran_order'")?;
    let shape = shape.ok_or("the header has no 'shape'")?;
    if fortran {
        return Err("Fortran-order arrays are not supported (save a C-order array)".into());
    }
    Ok(Header {
        dtype: Dtype::parse(&descr)?,
        shape,
    })
}

/// A cursor over the header dict text.
struct DictParser<'a> {
    s: &'a [u8],
    at: usize,
}

impl DictParser<'_> {
    fn skip_space(&mut self) {
        while self.at < self.s.len() && self.s[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
    }

    fn eat(&mut self, c: u8) -> bool {
        self.skip_space();
        if self.s.get(self.at) == Some(&c) {
            self.at += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, c: u8) -> std::result::Result<(), String> {
        if self.eat(c) {
            Ok(())
        } else {
            Err(format!(
                "malformed header: expected '{}' at byte {}",
                c as char, self.at
            ))
        }
    }

    /// A quoted string ('...' or "..."), without escapes (NumPy never writes any).
    fn string(&mut self) -> std::result::Result<String, String> {
        self.skip_space();
        let quote = match self.s.get(self.at) {
            Some(&q) if q == b'\'' || q == b'"' => q,
            _ => {
                return Err(format!(
                    "malformed header: expected a string at byte {}",
                    self.at
                ))
            }
        };
        let begin = self.at + 1;
        let len = self.s[begin..]
            .iter()
            .position(|&c| c == quote)
            .ok_or("malformed header: unterminated string")?;
        self.at = begin + len + 1;
        Ok(String::from_utf8_lossy(&self.s[begin..begin + len]).into_owned())
    }

    fn boolean(&mut self) -> std::result::Result<bool, String> {
        self.skip_space();
        for (word, value) in [("True", true), ("False", false)] {
            if self.s[self.at..].starts_with(word.as_bytes()) {
                self.at += word.len();
                return Ok(value);
            }
        }
        Err(format!(
            "malformed header: expected True or False at byte {}",
            self.at
        ))
    }

    /// A tuple of non-negative integers: `()`, `(3,)`, `(2, 3)`.
    fn tuple(&mut self) -> std::result::Result<Vec<usize>, String> {
        self.expect(b'(')?;
        let mut dims = Vec::new();
        loop {
            if self.eat(b')') {
                return Ok(dims);
            }
            let begin = self.at;
            while self.at < self.s.len() && self.s[self.at].is_ascii_digit() {
                self.at += 1;
            }
            let digits = std::str::from_utf8(&self.s[begin..self.at]).unwrap_or("");
            let d = digits
                .parse::<usize>()
                .map_err(|_| format!("malformed header: bad shape entry at byte {begin}"))?;
            dims.push(d);
            if !self.eat(b',') {
                self.expect(b')')?;
                return Ok(dims);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_readable_by_numpy_conventions() {
        let t = Tensor::<f32>::from_vec(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &[2, 3]).unwrap();
        let b = t.to_npy_bytes();
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let header_len = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + header_len) % ALIGN, 0);
        let header = std::str::from_utf8(&b[10..10 + header_len]).unwrap();
        assert!(header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"));
        assert!(header.ends_with('\n'));
        assert_eq!(b.len(), 10 + header_len + 24);
    }

    #[test]
    fn dtypes_parse_and_decode() {
        let i2 = Dtype::parse(">i2").unwrap();
        assert_eq!(i2.decode(&[0xff, 0xfe]), -2.0);
        let u1 = Dtype::parse("|u1").unwrap();
        assert_eq!(u1.decode(&[255]), 255.0);
        let i8 = Dtype::parse("<i8").unwrap();
        assert_eq!(i8.decode(&(-5i64).to_le_bytes()), -5.0);
        for bad in ["<c8", "<f2", "|i4", "f4", "<U3", "<f", "<i3", "<b2"] {
            assert!(Dtype::parse(bad).is_err(), "{bad} should be refused");
        }
    }
}
