use std::path::Path;

use super::table::{Delimiter, TextOut, find_column, header, parse_body, read_text, uniform_step};
use super::{FormatError, FormatErrorKind};
use crate::schema::Schema;
use crate::trace::Trace;

/// Unit of a time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TimeUnit {
    /// Seconds.
    Seconds,
    /// Milliseconds.
    Milliseconds,
    /// Microseconds.
    Microseconds,
    /// Nanoseconds.
    Nanoseconds,
}

impl TimeUnit {
    fn to_ns(self) -> f64 {
        match self {
            TimeUnit::Seconds => 1e9,
            TimeUnit::Milliseconds => 1e6,
            TimeUnit::Microseconds => 1e3,
            TimeUnit::Nanoseconds => 1.0,
        }
    }
}

/// Options for [`read_delimited`].
#[derive(Debug, Clone, PartialEq)]
pub struct DelimitedOptions {
    /// The separator; `None` detects it from the header.
    pub delimiter: Option<Delimiter>,
    /// Rate used when there is no time column.
    pub rate_hz: f64,
    /// Start time used when there is no time column.
    pub t0_ns: i64,
    /// A column holding sample times (name matched case-insensitively) and
    /// its unit; when set, the times must be uniform (within 1 % of the first
    /// step) and define the rate and start time.
    pub time_column: Option<(String, TimeUnit)>,
}

impl Default for DelimitedOptions {
    fn default() -> Self {
        DelimitedOptions {
            delimiter: None,
            rate_hz: 1000.0,
            t0_ns: 0,
            time_column: None,
        }
    }
}

/// Reads a delimited text file with a header row, taking each channel of
/// `schema` from the column whose header equals its name or qualified name
/// (`p_x` or `operator.p_x`, case-insensitive). Other columns are ignored.
pub fn read_delimited(
    path: impl AsRef<Path>,
    schema: &Schema,
    options: &DelimitedOptions,
) -> Result<Trace, FormatError> {
    let path = path.as_ref();
    schema
        .validate()
        .map_err(|e| FormatError::file(path, FormatErrorKind::Schema(e)))?;
    let text = read_text(path)?;
    let header = header(path, &text, options.delimiter)?;
    let lower: Vec<String> = header
        .names
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let find = |name: &str, qualified: Option<String>| {
        let name = name.to_ascii_lowercase();
        let qualified = qualified.map(|q| q.to_ascii_lowercase());
        find_column(path, &lower, &name, |h| {
            h == name || Some(h) == qualified.as_deref()
        })
    };
    let mut wanted = Vec::with_capacity(schema.len() + 1);
    if let Some((name, _)) = &options.time_column {
        wanted.push(find(name, None)?);
    }
    for (i, channel) in schema.channels.iter().enumerate() {
        wanted.push(find(&channel.name, schema.qualified_name(i))?);
    }
    let table = parse_body(path, &header, &wanted)?;
    let width = wanted.len();
    let (rate_hz, t0_ns, skip) = match &options.time_column {
        None => (options.rate_hz, options.t0_ns, 0),
        Some((_, unit)) => {
            let times: Vec<f64> = table
                .data
                .chunks_exact(width)
                .map(|r| r[0] * unit.to_ns())
                .collect();
            let rate = match uniform_step(path, &times, &table.lines, 0.01)? {
                Some(step_ns) => 1e9 / step_ns,
                None => options.rate_hz,
            };
            (rate, times[0].round() as i64, 1)
        }
    };
    let data = if skip == 0 {
        table.data
    } else {
        table
            .data
            .chunks_exact(width)
            .flat_map(|r| r[skip..].iter().copied())
            .collect()
    };
    Trace::new(schema.clone(), rate_hz, t0_ns, data).map_err(FormatError::trace(path))
}

/// Writes `trace` as delimited text: header `time_ns` then the channel names,
/// one row per sample, values in shortest round-trip form (so
/// [`read_delimited`] with `time_column = ("time_ns", Nanoseconds)` restores
/// the trace exactly).
pub fn write_delimited(
    trace: &Trace,
    path: impl AsRef<Path>,
    delimiter: Delimiter,
) -> Result<(), FormatError> {
    let path = path.as_ref();
    let d = delimiter.as_str();
    let mut out = TextOut::create(path)?;
    let mut text = String::from("time_ns");
    for name in trace.schema.names() {
        text.push_str(d);
        text.push_str(name);
    }
    text.push('\n');
    out.write(&text)?;
    for (i, row) in trace.rows().enumerate() {
        text.clear();
        text.push_str(&trace.time_ns(i).to_string());
        for v in row {
            text.push_str(d);
            text.push_str(&v.to_string());
        }
        text.push('\n');
        out.write(&text)?;
    }
    out.finish()
}
