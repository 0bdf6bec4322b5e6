use std::path::Path;

use super::resample::{
    ResampleError, ResampleOptions, ResampleReport, Resampled, STEP_TOLERANCE, check_times,
    resample, step_report,
};
use super::table::{Delimiter, TextOut, find_column, header, parse_body, read_text, uniform_step};
use super::{FormatError, FormatErrorKind, Location};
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
    /// its unit; when set, the times define the start time, and, when
    /// uniform (every step within 1 % of the first), the rate (their mean
    /// step).
    pub time_column: Option<(String, TimeUnit)>,
    /// What to do with time stamps that are not uniform: `None` refuses them
    /// ([`FormatErrorKind::IrregularTime`]); `Some` resamples them onto the
    /// nominal grid ([`resample`](crate::resample)), with gaps. Uniform
    /// stamps are taken as they are either way.
    pub resample: Option<ResampleOptions>,
}

impl Default for DelimitedOptions {
    fn default() -> Self {
        DelimitedOptions {
            delimiter: None,
            rate_hz: 1000.0,
            t0_ns: 0,
            time_column: None,
            resample: None,
        }
    }
}

/// A delimited file as read: the trace, its gaps and its time steps.
#[derive(Debug, Clone, PartialEq)]
pub struct DelimitedTrace {
    /// The samples, uniform at `trace.rate_hz` except across the gaps.
    pub trace: Trace,
    /// Rows `i` (ascending) whose predecessor `i − 1` is not the previous
    /// grid point (see [`Resampled::gaps`]); empty unless resampled.
    pub gaps: Vec<usize>,
    /// The time column's steps and, if resampled, the method per channel;
    /// `None` without a time column.
    pub steps: Option<ResampleReport>,
}

/// Reads a delimited text file with a header row, taking each channel of
/// `schema` from the column whose header equals its name or qualified name
/// (`p_x` or `operator.p_x`, case-insensitive). Other columns are ignored.
///
/// A trace has no gaps, so a file that [`read_delimited_with_gaps`] would
/// give gaps is refused ([`FormatErrorKind::Gap`] at the line ending the
/// first one).
pub fn read_delimited(
    path: impl AsRef<Path>,
    schema: &Schema,
    options: &DelimitedOptions,
) -> Result<Trace, FormatError> {
    let path = path.as_ref();
    let (read, first_gap) = read_timed(path, schema, options)?;
    match first_gap {
        None => Ok(read.trace),
        Some(e) => Err(e),
    }
}

/// [`read_delimited`], keeping the gaps of resampled time stamps and the
/// step statistics of the time column.
///
/// With [`DelimitedOptions::resample`] set, strictly increasing stamps are
/// required (an equal or an earlier stamp is an error at its line), and
/// stamps that are not uniform are resampled onto `t0 + k·P`.
pub fn read_delimited_with_gaps(
    path: impl AsRef<Path>,
    schema: &Schema,
    options: &DelimitedOptions,
) -> Result<DelimitedTrace, FormatError> {
    read_timed(path.as_ref(), schema, options).map(|(read, _)| read)
}

/// The file as read, and the error [`read_delimited`] gives for its first gap.
fn read_timed(
    path: &Path,
    schema: &Schema,
    options: &DelimitedOptions,
) -> Result<(DelimitedTrace, Option<FormatError>), FormatError> {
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
    let Some((_, unit)) = &options.time_column else {
        let trace = Trace::new(schema.clone(), options.rate_hz, options.t0_ns, table.data)
            .map_err(FormatError::trace(path))?;
        let read = DelimitedTrace {
            trace,
            gaps: Vec::new(),
            steps: None,
        };
        return Ok((read, None));
    };
    let scale = unit.to_ns();
    let times: Vec<f64> = table
        .data
        .chunks_exact(width)
        .map(|r| r[0] * scale)
        .collect();
    let values: Vec<f64> = table
        .data
        .chunks_exact(width)
        .flat_map(|r| r[1..].iter().copied())
        .collect();
    let resampling = options.resample.as_ref();
    let located = |e: ResampleError| located(path, &table.lines, scale, e);
    if let Some(r) = resampling {
        r.check().map_err(located)?;
        check_times(&times).map_err(located)?;
    }
    let Some(resampling) = resampling.filter(|_| !uniform(&times)) else {
        let rate = match uniform_step(path, &times, &table.lines, STEP_TOLERANCE)? {
            Some(step_ns) => 1e9 / step_ns,
            None => resampling
                .and_then(|r| r.rate_hz)
                .unwrap_or(options.rate_hz),
        };
        let trace = Trace::new(schema.clone(), rate, times[0].round() as i64, values)
            .map_err(FormatError::trace(path))?;
        let max_gap = resampling.map_or(ResampleOptions::default().max_gap_periods, |r| {
            r.max_gap_periods
        });
        let read = DelimitedTrace {
            trace,
            gaps: Vec::new(),
            steps: Some(step_report(&times, 1e9 / rate, max_gap)),
        };
        return Ok((read, None));
    };
    let Resampled {
        trace,
        gaps,
        report,
    } = resample(schema, &times, &values, resampling).map_err(located)?;
    let max_ns = resampling.max_gap_periods * report.period_ns;
    let first_gap = times
        .windows(2)
        .position(|w| w[1] - w[0] > max_ns)
        .map(|j| {
            FormatError::at(
                path,
                Location::Line(table.lines[j + 1]),
                FormatErrorKind::Gap {
                    found_us: (times[j + 1] - times[j]) / 1e3,
                    max_us: max_ns / 1e3,
                },
            )
        });
    let read = DelimitedTrace {
        trace,
        gaps,
        steps: Some(report),
    };
    Ok((read, first_gap))
}

/// Whether every step is within [`STEP_TOLERANCE`] of the first (the rule of
/// `uniform_step`); fewer than two stamps are uniform.
fn uniform(times: &[f64]) -> bool {
    let Some(first) = times.get(1).map(|t| t - times[0]) else {
        return true;
    };
    times
        .windows(2)
        .all(|w| ((w[1] - w[0]) - first).abs() <= STEP_TOLERANCE * first)
}

/// A resampling failure as a file error: a stamp's at its line, in the file's
/// unit; the options' at the file.
fn located(path: &Path, lines: &[usize], scale: f64, e: ResampleError) -> FormatError {
    match e {
        ResampleError::Backwards {
            row,
            time_ns,
            previous_ns,
        } => FormatError::at(
            path,
            Location::Line(lines[row]),
            FormatErrorKind::NonMonotonicTime {
                found: time_ns / scale,
                previous: previous_ns / scale,
            },
        ),
        ResampleError::Repeated { row, time_ns } => FormatError::at(
            path,
            Location::Line(lines[row]),
            FormatErrorKind::RepeatedTime {
                found: time_ns / scale,
            },
        ),
        e => FormatError::file(path, FormatErrorKind::Resample(e)),
    }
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
