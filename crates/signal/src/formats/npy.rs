use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek};
use std::path::Path;

use super::{FormatError, FormatErrorKind, Location};
use crate::schema::Schema;
use crate::trace::Trace;

/// Reads a NumPy `.npy` array of shape `(n, schema.len())` (or `(n,)` for a
/// one-channel schema), dtype float64 or float32 of either byte order, C or
/// Fortran order.
pub fn read_npy(
    path: impl AsRef<Path>,
    schema: &Schema,
    rate_hz: f64,
    t0_ns: i64,
) -> Result<Trace, FormatError> {
    let path = path.as_ref();
    let fail = |kind| FormatError::file(path, kind);
    let npy_err = |e: std::io::Error| {
        fail(FormatErrorKind::Npy {
            message: e.to_string(),
        })
    };
    schema
        .validate()
        .map_err(|e| fail(FormatErrorKind::Schema(e)))?;
    let mut file = File::open(path).map_err(FormatError::io(path))?;
    if let Some(message) = refuse_header(&mut file).map_err(FormatError::io(path))? {
        return Err(fail(FormatErrorKind::Npy { message }));
    }
    file.rewind().map_err(FormatError::io(path))?;
    let npy = npyz::NpyFile::new(BufReader::new(file)).map_err(npy_err)?;
    let shape = npy.shape().to_vec();
    let (rows, columns) = match shape.as_slice() {
        [n, c] => (*n as usize, *c as usize),
        [n] => (*n as usize, 1),
        _ => return Err(fail(FormatErrorKind::NotAMatrix { shape })),
    };
    if columns != schema.len() {
        return Err(fail(FormatErrorKind::ColumnCount {
            found: columns,
            expected: schema.len(),
        }));
    }
    if rows == 0 {
        return Err(fail(FormatErrorKind::HeaderOnly));
    }
    let fortran = npy.order() == npyz::Order::Fortran;
    let dtype = npy.dtype();
    let size = match &dtype {
        npyz::DType::Plain(ty) if ty.type_char() == npyz::TypeChar::Float => ty.size_field(),
        _ => 0,
    };
    let stored: Vec<f64> = match size {
        8 => npy.into_vec::<f64>().map_err(npy_err)?,
        4 => npy
            .into_vec::<f32>()
            .map_err(npy_err)?
            .into_iter()
            .map(f64::from)
            .collect(),
        _ => {
            return Err(fail(FormatErrorKind::UnsupportedDtype {
                found: dtype.descr(),
            }));
        }
    };
    if stored.len() != rows * columns {
        return Err(fail(FormatErrorKind::ElementCount {
            found: stored.len(),
            expected: rows * columns,
        }));
    }
    let mut data = vec![0.0; rows * columns];
    for r in 0..rows {
        for c in 0..columns {
            let v = if fortran {
                stored[c * rows + r]
            } else {
                stored[r * columns + c]
            };
            if !v.is_finite() {
                return Err(FormatError::at(
                    path,
                    Location::Element { row: r, column: c },
                    FormatErrorKind::NonFiniteElement { found: v },
                ));
            }
            data[r * columns + c] = v;
        }
    }
    Trace::new(schema.clone(), rate_hz, t0_ns, data).map_err(FormatError::trace(path))
}

/// numpy's own limit on the header text (`max_header_size`, numpy 1.24 on).
const MAX_HEADER_LEN: usize = 10_000;

/// Deepest bracket nesting of a plain array's header, `{'shape': (n, c)}`.
const MAX_HEADER_DEPTH: usize = 2;

/// Why the header of the `.npy` file at the reader's start is refused before
/// npyz parses it, if it is: longer than numpy writes, or nested deeper than
/// a plain array's (npyz's Python-literal parser takes exponential time on
/// unclosed brackets, and allocates whatever length the header claims).
/// A header too short or cut off is left for npyz to report.
fn refuse_header(file: &mut File) -> std::io::Result<Option<String>> {
    let mut pre = Vec::with_capacity(12);
    (&mut *file).take(12).read_to_end(&mut pre)?;
    if !pre.starts_with(b"\x93NUMPY") {
        return Ok(None);
    }
    let (text_at, len) = match (pre.get(6), pre.get(8..10), pre.get(8..12)) {
        (Some(1), Some(&[a, b]), _) => (10, usize::from(u16::from_le_bytes([a, b]))),
        (Some(2 | 3), _, Some(&[a, b, c, d])) => (12, u32::from_le_bytes([a, b, c, d]) as usize),
        _ => return Ok(None),
    };
    if len > MAX_HEADER_LEN {
        return Ok(Some(format!(
            "header of {len} bytes, more than numpy's {MAX_HEADER_LEN}"
        )));
    }
    file.seek(std::io::SeekFrom::Start(text_at))?;
    let mut text = Vec::with_capacity(len);
    (&mut *file).take(len as u64).read_to_end(&mut text)?;
    let mut depth = 0usize;
    for &b in &text {
        match b {
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        if depth > MAX_HEADER_DEPTH {
            return Ok(Some(format!(
                "header nests brackets deeper than a plain array's {MAX_HEADER_DEPTH}"
            )));
        }
    }
    Ok(None)
}

/// Writes `trace.data` as a C-order float64 `.npy` of shape `(n, channels)`.
pub fn write_npy(trace: &Trace, path: impl AsRef<Path>) -> Result<(), FormatError> {
    use npyz::WriterBuilder;
    let path = path.as_ref();
    let out = File::create(path)
        .map(BufWriter::new)
        .map_err(FormatError::io(path))?;
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[trace.len() as u64, trace.channels() as u64])
        .writer(out)
        .begin_nd()
        .map_err(FormatError::io(path))?;
    writer
        .extend(trace.data.iter().copied())
        .map_err(FormatError::io(path))?;
    writer.finish().map_err(FormatError::io(path))
}
