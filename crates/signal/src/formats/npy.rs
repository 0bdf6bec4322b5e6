use std::fs::File;
use std::io::{BufReader, BufWriter};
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
    let file = File::open(path).map_err(FormatError::io(path))?;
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
