use std::fmt;
use std::path::{Path, PathBuf};

use super::ResampleError;
use crate::schema::SchemaError;
use crate::trace::TraceError;

/// Why a trace file could not be read or written: which file, where in it,
/// and what was wrong there. Every importer and exporter returns it.
///
/// Displayed as `path[:line[:column]]: what`, e.g.
/// `run.csv:3:2: column `v_x`: "oops" is not a number`.
#[derive(Debug)]
#[non_exhaustive]
pub struct FormatError {
    /// The file.
    pub path: PathBuf,
    /// Where in the file.
    pub at: Location,
    /// What was wrong.
    pub kind: FormatErrorKind,
}

/// Where in a file a [`FormatError`] was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Location {
    /// The file as a whole: opening or writing it, its header, its shape.
    File,
    /// A 1-based line of a text file.
    Line(usize),
    /// A cell of a text file: 1-based line and column.
    Cell {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
    },
    /// An element of an array: 0-based row and column.
    Element {
        /// 0-based row.
        row: usize,
        /// 0-based column.
        column: usize,
    },
}

/// What was wrong, with what was expected and what was found.
#[derive(Debug)]
#[non_exhaustive]
pub enum FormatErrorKind {
    /// The file could not be opened, read or written.
    Io(std::io::Error),
    /// The file has no non-blank line.
    Empty,
    /// The file has a header but no data rows (or an array with 0 rows).
    HeaderOnly,
    /// The last line stops early and has no final newline: the file was cut off.
    TruncatedRow {
        /// Cells found.
        found: usize,
        /// Cells in the header.
        expected: usize,
    },
    /// A row has a different number of cells than the header.
    WrongColumnCount {
        /// Cells found.
        found: usize,
        /// Cells in the header.
        expected: usize,
    },
    /// The file has the wrong number of columns overall (header or array shape).
    ColumnCount {
        /// Columns found.
        found: usize,
        /// Columns required.
        expected: usize,
    },
    /// A cell is not a number.
    NonNumeric {
        /// The column's header.
        name: String,
        /// The cell's text.
        found: String,
    },
    /// A cell is NaN or infinite.
    NonFinite {
        /// The column's header.
        name: String,
        /// The value read.
        found: f64,
    },
    /// An array element is NaN or infinite.
    NonFiniteElement {
        /// The value read.
        found: f64,
    },
    /// A required column is absent from the header.
    MissingColumn {
        /// The column looked for.
        name: String,
    },
    /// A column name matches more than one header cell.
    DuplicateColumn {
        /// The column.
        name: String,
    },
    /// Time stamps are not evenly spaced where they must be.
    IrregularTime {
        /// The step ending on this line.
        found: f64,
        /// The first step.
        expected: f64,
    },
    /// A time stamp is earlier than the one before it.
    NonMonotonicTime {
        /// The stamp on this line.
        found: f64,
        /// The stamp on the line before.
        previous: f64,
    },
    /// A time stamp equals the one before it: two samples for one instant.
    RepeatedTime {
        /// The stamp on this line and the line before.
        found: f64,
    },
    /// Consecutive time stamps are further apart than allowed.
    Gap {
        /// The gap ending on this line, µs.
        found_us: f64,
        /// The longest gap allowed, µs.
        max_us: f64,
    },
    /// This file (the Client) and the Server file do not overlap in time
    /// after alignment.
    NoOverlap {
        /// The server file.
        server: PathBuf,
    },
    /// A `.npy` array is not two-dimensional (or one-dimensional).
    NotAMatrix {
        /// The array's shape.
        shape: Vec<u64>,
    },
    /// A `.npy` array's dtype is neither float64 nor float32.
    UnsupportedDtype {
        /// The dtype's descriptor, e.g. `<i4`.
        found: String,
    },
    /// A `.npy` array holds a different number of values than its shape.
    ElementCount {
        /// Values read.
        found: usize,
        /// Values the shape needs.
        expected: usize,
    },
    /// A `.npy` file is malformed (its header, or its data cut short).
    Npy {
        /// The reader's diagnostic.
        message: String,
    },
    /// The paper CSV writer needs the paper's 9-channel schema.
    NotPaperSchema,
    /// The content matches no trace format this crate reads.
    UnknownFormat {
        /// What the first bytes looked like.
        found: String,
    },
    /// The schema given is invalid.
    Schema(SchemaError),
    /// The data do not form a valid trace.
    Trace(TraceError),
    /// The resampling options are invalid.
    Resample(ResampleError),
}

impl FormatError {
    /// An error about `path` as a whole.
    pub(crate) fn file(path: &Path, kind: FormatErrorKind) -> Self {
        Self::at(path, Location::File, kind)
    }

    /// An error at `at` in `path`.
    pub(crate) fn at(path: &Path, at: Location, kind: FormatErrorKind) -> Self {
        FormatError {
            path: path.to_owned(),
            at,
            kind,
        }
    }

    /// An I/O failure on `path`.
    pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::file(path, FormatErrorKind::Io(source))
    }

    /// A schema or trace failure attributed to `path`.
    pub(crate) fn trace(path: &Path) -> impl FnOnce(TraceError) -> Self + '_ {
        move |e| Self::file(path, e.into())
    }
}

impl From<TraceError> for FormatErrorKind {
    fn from(e: TraceError) -> Self {
        match e {
            TraceError::Schema(e) => FormatErrorKind::Schema(e),
            e => FormatErrorKind::Trace(e),
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::File => Ok(()),
            Location::Line(line) => write!(f, ":{line}"),
            Location::Cell { line, column } => write!(f, ":{line}:{column}"),
            Location::Element { row, column } => write!(f, ": element [{row}, {column}]"),
        }
    }
}

impl fmt::Display for FormatErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use FormatErrorKind as K;
        match self {
            K::Io(e) => write!(f, "{e}"),
            K::Empty => f.write_str("the file is empty"),
            K::HeaderOnly => f.write_str("the file has a header but no data rows"),
            K::TruncatedRow { found, expected } => write!(
                f,
                "truncated row: {found} of {expected} columns and no final newline"
            ),
            K::WrongColumnCount { found, expected } => {
                write!(f, "{found} columns, the header has {expected}")
            }
            K::ColumnCount { found, expected } => {
                write!(f, "{found} columns, expected {expected}")
            }
            K::NonNumeric { name, found } => {
                write!(f, "column `{name}`: {found:?} is not a number")
            }
            K::NonFinite { name, found } => write!(f, "column `{name}`: {found} is not finite"),
            K::NonFiniteElement { found } => write!(f, "{found} is not finite"),
            K::MissingColumn { name } => write!(f, "no column `{name}` in the header"),
            K::DuplicateColumn { name } => {
                write!(f, "column `{name}` appears more than once in the header")
            }
            K::IrregularTime { found, expected } => {
                write!(
                    f,
                    "time step {found} differs from the first step {expected}"
                )
            }
            K::NonMonotonicTime { found, previous } => write!(
                f,
                "time stamp {found} goes backwards from the previous {previous}"
            ),
            K::RepeatedTime { found } => write!(
                f,
                "time stamp {found} repeats the previous one (expected a later time)"
            ),
            K::Gap { found_us, max_us } => write!(
                f,
                "gap of {found_us} µs in the time stamps (at most {max_us} µs allowed)"
            ),
            K::NoOverlap { server } => write!(
                f,
                "this client file and {} do not overlap in time",
                server.display()
            ),
            K::NotAMatrix { shape } => write!(f, "shape {shape:?} is not (samples, channels)"),
            K::UnsupportedDtype { found } => write!(f, "dtype {found} is not float64 or float32"),
            K::ElementCount { found, expected } => {
                write!(f, "holds {found} values, its shape needs {expected}")
            }
            K::Npy { message } => write!(f, "not a readable .npy array: {message}"),
            K::NotPaperSchema => {
                f.write_str("the paper CSV layout needs the 9 channels p_x..f_z in order")
            }
            K::UnknownFormat { found } => write!(
                f,
                "not a trace file this reader knows (found {found}; expected MCAP, .npy, .npz, \
                 or text with a header row)"
            ),
            K::Schema(e) => write!(f, "{e}"),
            K::Trace(e) => write!(f, "{e}"),
            K::Resample(e) => write!(f, "{e}"),
        }
    }
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}{}: {}", self.path.display(), self.at, self.kind)
    }
}

impl std::error::Error for FormatError {
    /// The kind's own cause (the OS error, the schema's or trace's source);
    /// the kind itself is part of this error's message.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            FormatErrorKind::Io(e) => e.source(),
            FormatErrorKind::Schema(e) => e.source(),
            FormatErrorKind::Trace(e) => e.source(),
            _ => None,
        }
    }
}
