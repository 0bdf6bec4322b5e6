//! The header and numeric body of a delimited text file, and the text I/O
//! every text format shares.
//!
//! Written by hand rather than with a CSV crate: these files are purely
//! numeric with no quoting, and every error must carry the exact 1-based line
//! and column, including "the last line was cut short", which needs to know
//! whether the file ends in a newline.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use super::{FormatError, FormatErrorKind, Location};

/// How cells are separated in a delimited text file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Delimiter {
    /// `,`
    Comma,
    /// A tab.
    Tab,
    /// `;`
    Semicolon,
    /// Runs of spaces or tabs.
    Whitespace,
}

impl Delimiter {
    /// Guesses from a header line: tab, then comma, then semicolon, else whitespace.
    fn detect(header: &str) -> Delimiter {
        if header.contains('\t') {
            Delimiter::Tab
        } else if header.contains(',') {
            Delimiter::Comma
        } else if header.contains(';') {
            Delimiter::Semicolon
        } else {
            Delimiter::Whitespace
        }
    }

    fn split(self, line: &str) -> Vec<&str> {
        match self {
            Delimiter::Comma => line.split(',').collect(),
            Delimiter::Tab => line.split('\t').collect(),
            Delimiter::Semicolon => line.split(';').collect(),
            Delimiter::Whitespace => line.split_whitespace().collect(),
        }
    }

    pub(super) fn as_str(self) -> &'static str {
        match self {
            Delimiter::Comma => ",",
            Delimiter::Tab => "\t",
            Delimiter::Semicolon => ";",
            Delimiter::Whitespace => " ",
        }
    }
}

/// The header of a delimited file and what follows it.
pub(super) struct Header<'a> {
    /// The header's cells, trimmed and unquoted.
    pub(super) names: Vec<String>,
    /// The separator, given or detected from the header.
    pub(super) delimiter: Delimiter,
    /// 1-based line of the header.
    pub(super) line: usize,
    /// The text from the start of the header line.
    from_header: &'a str,
    /// The text after the header line.
    pub(super) body: &'a str,
}

impl Header<'_> {
    /// For a file without a header: stand-in names `column 1`, `column 2`, ...
    /// and the header line read as the first data row.
    pub(super) fn into_headerless(self) -> Self {
        let names = (0..self.names.len())
            .map(|i| format!("column {}", i + 1))
            .collect();
        Header {
            names,
            line: self.line - 1,
            body: self.from_header,
            ..self
        }
    }
}

/// Values of the wanted columns of a delimited body.
pub(super) struct Table {
    /// Values of the `wanted` columns, row-major.
    pub(super) data: Vec<f64>,
    /// 1-based line of each row.
    pub(super) lines: Vec<usize>,
}

pub(super) fn read_text(path: &Path) -> Result<String, FormatError> {
    std::fs::read_to_string(path).map_err(FormatError::io(path))
}

fn clean_header_cell(cell: &str) -> String {
    cell.trim().trim_matches('"').trim().to_owned()
}

/// Splits off the header (the first non-blank line).
pub(super) fn header<'a>(
    path: &Path,
    text: &'a str,
    delimiter: Option<Delimiter>,
) -> Result<Header<'a>, FormatError> {
    let mut offset = 0;
    for (index, raw) in text.split_inclusive('\n').enumerate() {
        let start = offset;
        offset += raw.len();
        let line = raw.trim_end_matches(['\n', '\r']);
        if line.trim().is_empty() {
            continue;
        }
        let line = line.trim_start_matches('\u{feff}');
        let delimiter = delimiter.unwrap_or_else(|| Delimiter::detect(line));
        let names = delimiter
            .split(line)
            .into_iter()
            .map(clean_header_cell)
            .collect();
        return Ok(Header {
            names,
            delimiter,
            line: index + 1,
            from_header: &text[start..],
            body: &text[offset..],
        });
    }
    Err(FormatError::file(path, FormatErrorKind::Empty))
}

/// Finds the single header cell that `matches` accepts; `name` is what the
/// error reports.
pub(super) fn find_column(
    path: &Path,
    names: &[String],
    name: &str,
    matches: impl Fn(&str) -> bool,
) -> Result<usize, FormatError> {
    let hits: Vec<usize> = (0..names.len()).filter(|&i| matches(&names[i])).collect();
    match hits.as_slice() {
        [one] => Ok(*one),
        [] => Err(FormatError::file(
            path,
            FormatErrorKind::MissingColumn {
                name: name.to_owned(),
            },
        )),
        _ => Err(FormatError::file(
            path,
            FormatErrorKind::DuplicateColumn {
                name: name.to_owned(),
            },
        )),
    }
}

fn parse_cell(
    path: &Path,
    line: usize,
    column: usize,
    name: &str,
    cell: &str,
) -> Result<f64, FormatError> {
    let at = Location::Cell {
        line,
        column: column + 1,
    };
    let cell = cell.trim();
    let value: f64 = cell.parse().map_err(|_| {
        FormatError::at(
            path,
            at,
            FormatErrorKind::NonNumeric {
                name: name.to_owned(),
                found: cell.to_owned(),
            },
        )
    })?;
    if !value.is_finite() {
        return Err(FormatError::at(
            path,
            at,
            FormatErrorKind::NonFinite {
                name: name.to_owned(),
                found: value,
            },
        ));
    }
    Ok(value)
}

/// Parses the body after the header: every non-blank line must have exactly
/// as many cells as the header; the cells of `wanted` must be finite numbers.
pub(super) fn parse_body(
    path: &Path,
    header: &Header<'_>,
    wanted: &[usize],
) -> Result<Table, FormatError> {
    let Header {
        names,
        delimiter,
        line: header_line,
        body,
        ..
    } = header;
    let columns = names.len();
    let mut data = Vec::new();
    let mut lines = Vec::new();
    for (index, raw) in body.split_inclusive('\n').enumerate() {
        let line_no = header_line + 1 + index;
        let line = raw.trim_end_matches(['\n', '\r']);
        if line.trim().is_empty() {
            continue;
        }
        let cells = delimiter.split(line);
        if cells.len() != columns {
            let last = !raw.ends_with('\n');
            let (found, expected) = (cells.len(), columns);
            let kind = if last && found < expected {
                FormatErrorKind::TruncatedRow { found, expected }
            } else {
                FormatErrorKind::WrongColumnCount { found, expected }
            };
            return Err(FormatError::at(path, Location::Line(line_no), kind));
        }
        for &c in wanted {
            data.push(parse_cell(path, line_no, c, &names[c], cells[c])?);
        }
        lines.push(line_no);
    }
    if lines.is_empty() {
        return Err(FormatError::file(path, FormatErrorKind::HeaderOnly));
    }
    Ok(Table { data, lines })
}

/// Checks that `times` (in any unit) advance by a constant step: every step
/// within `tolerance` (relative) of the first. Returns the mean step.
pub(super) fn uniform_step(
    path: &Path,
    times: &[f64],
    lines: &[usize],
    tolerance: f64,
) -> Result<Option<f64>, FormatError> {
    if times.len() < 2 {
        return Ok(None);
    }
    let first = times[1] - times[0];
    for i in 1..times.len() {
        let step = times[i] - times[i - 1];
        if first <= 0.0 || first.is_nan() || (step - first).abs() > tolerance * first {
            return Err(FormatError::at(
                path,
                Location::Line(lines[i]),
                FormatErrorKind::IrregularTime {
                    found: step,
                    expected: first,
                },
            ));
        }
    }
    Ok(Some(
        (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64,
    ))
}

/// A text file being written, line by line, whose errors name it.
pub(super) struct TextOut<'a> {
    path: &'a Path,
    out: BufWriter<File>,
}

impl<'a> TextOut<'a> {
    pub(super) fn create(path: &'a Path) -> Result<Self, FormatError> {
        let out = File::create(path)
            .map(BufWriter::new)
            .map_err(FormatError::io(path))?;
        Ok(TextOut { path, out })
    }

    pub(super) fn write(&mut self, text: &str) -> Result<(), FormatError> {
        self.out
            .write_all(text.as_bytes())
            .map_err(FormatError::io(self.path))
    }

    pub(super) fn finish(mut self) -> Result<(), FormatError> {
        self.out.flush().map_err(FormatError::io(self.path))
    }
}
