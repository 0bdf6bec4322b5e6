use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::schema::{Schema, Side};
use crate::trace::{Trace, TracePair};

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

    fn as_str(self) -> &'static str {
        match self {
            Delimiter::Comma => ",",
            Delimiter::Tab => "\t",
            Delimiter::Semicolon => ";",
            Delimiter::Whitespace => " ",
        }
    }
}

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

/// The header and numeric body of a delimited file.
///
/// Written by hand rather than with a CSV crate: these files are purely
/// numeric with no quoting, and every error must carry the exact 1-based line
/// and column, including "the last line was cut short", which needs to know
/// whether the file ends in a newline.
struct Table {
    /// Values of the `wanted` columns, row-major.
    data: Vec<f64>,
    /// 1-based line of each row.
    lines: Vec<usize>,
}

fn read_text(path: &Path) -> Result<String, FormatError> {
    std::fs::read_to_string(path).map_err(|source| FormatError::Io {
        path: path.to_owned(),
        source,
    })
}

fn clean_header_cell(cell: &str) -> String {
    cell.trim().trim_matches('"').trim().to_owned()
}

/// Splits off the header (the first non-blank line).
fn header_of<'a>(
    path: &Path,
    text: &'a str,
    delimiter: Option<Delimiter>,
) -> Result<(Vec<String>, Delimiter, usize, &'a str), FormatError> {
    header_at(path, text, delimiter).map(|(h, d, line, _, body)| (h, d, line, body))
}

/// Like [`header_of`], also returning the byte offset where the header line starts.
fn header_at<'a>(
    path: &Path,
    text: &'a str,
    delimiter: Option<Delimiter>,
) -> Result<(Vec<String>, Delimiter, usize, usize, &'a str), FormatError> {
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
        let header = delimiter
            .split(line)
            .into_iter()
            .map(clean_header_cell)
            .collect();
        return Ok((header, delimiter, index + 1, start, &text[offset..]));
    }
    Err(FormatError::Empty {
        path: path.to_owned(),
    })
}

fn parse_cell(
    path: &Path,
    line: usize,
    column: usize,
    name: &str,
    cell: &str,
) -> Result<f64, FormatError> {
    let cell = cell.trim();
    let value: f64 = cell.parse().map_err(|_| FormatError::NonNumeric {
        path: path.to_owned(),
        line,
        column: column + 1,
        name: name.to_owned(),
        text: cell.to_owned(),
    })?;
    if !value.is_finite() {
        return Err(FormatError::NonFinite {
            path: path.to_owned(),
            line,
            column: column + 1,
            name: name.to_owned(),
        });
    }
    Ok(value)
}

/// Parses the body after the header: every non-blank line must have exactly
/// as many cells as the header; the cells of `wanted` must be finite numbers.
fn parse_body(
    path: &Path,
    header: Vec<String>,
    delimiter: Delimiter,
    header_line: usize,
    body: &str,
    wanted: &[usize],
) -> Result<Table, FormatError> {
    let columns = header.len();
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
            return Err(if last && cells.len() < columns {
                FormatError::TruncatedRow {
                    path: path.to_owned(),
                    line: line_no,
                    found: cells.len(),
                    expected: columns,
                }
            } else {
                FormatError::WrongColumnCount {
                    path: path.to_owned(),
                    line: line_no,
                    found: cells.len(),
                    expected: columns,
                }
            });
        }
        for &c in wanted {
            data.push(parse_cell(path, line_no, c, &header[c], cells[c])?);
        }
        lines.push(line_no);
    }
    if lines.is_empty() {
        return Err(FormatError::HeaderOnly {
            path: path.to_owned(),
        });
    }
    Ok(Table { data, lines })
}

/// Checks that `times` (in any unit) advance by a constant step: every step
/// within `tolerance` (relative) of the first. Returns the mean step.
fn uniform_step(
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
            return Err(FormatError::IrregularTime {
                path: path.to_owned(),
                line: lines[i],
                step,
                expected: first,
            });
        }
    }
    Ok(Some(
        (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64,
    ))
}

/// Reads the IoTactileSim haptic log (`sDB.txt`): tab-separated, header
/// `time SF_x SF_y SF_z MV_x MV_y MV_z MP_x MP_y MP_z` in any order and case,
/// time in integer milliseconds at a constant step.
///
/// Returns an operator-side trace in the paper's 9-channel schema, mapping
/// `MP_* → p_*`, `MV_* → v_*`, `SF_* → f_*`; `t0_ns` is the first time stamp
/// and the rate is derived from the (uniform) step.
pub fn read_iotactilesim(path: impl AsRef<Path>) -> Result<Trace, FormatError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    let (header, delimiter, header_line, body) = header_of(path, &text, None)?;
    let lower: Vec<String> = header.iter().map(|h| h.to_ascii_lowercase()).collect();
    let find = |name: &str| {
        lower
            .iter()
            .position(|h| *h == name.to_ascii_lowercase())
            .ok_or_else(|| FormatError::MissingColumn {
                path: path.to_owned(),
                name: name.to_owned(),
            })
    };
    let schema = Schema::paper_default(Side::Operator);
    let mut wanted = vec![find("time")?];
    for channel in &schema.channels {
        let (kind, axis) = channel.name.split_once('_').unwrap_or((&channel.name, ""));
        let source = match kind {
            "p" => "MP",
            "v" => "MV",
            _ => "SF",
        };
        wanted.push(find(&format!("{source}_{axis}"))?);
    }
    let table = parse_body(path, header, delimiter, header_line, body, &wanted)?;
    let width = wanted.len();
    let times: Vec<f64> = table.data.chunks_exact(width).map(|r| r[0]).collect();
    let step_ms = uniform_step(path, &times, &table.lines, 1e-6)?.unwrap_or(1.0);
    let mut data = Vec::with_capacity(times.len() * 9);
    for row in table.data.chunks_exact(width) {
        data.extend_from_slice(&row[1..]);
    }
    Ok(Trace::new(
        schema,
        1000.0 / step_ms,
        (times[0] * 1e6).round() as i64,
        data,
    )?)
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
    schema.validate()?;
    let text = read_text(path)?;
    let (header, delimiter, header_line, body) = header_of(path, &text, options.delimiter)?;
    let lower: Vec<String> = header.iter().map(|h| h.to_ascii_lowercase()).collect();
    let find = |name: &str, qualified: Option<String>| {
        let name = name.to_ascii_lowercase();
        let qualified = qualified.map(|q| q.to_ascii_lowercase());
        let hits: Vec<usize> = (0..lower.len())
            .filter(|&i| lower[i] == name || Some(&lower[i]) == qualified.as_ref())
            .collect();
        match hits.as_slice() {
            [one] => Ok(*one),
            [] => Err(FormatError::MissingColumn {
                path: path.to_owned(),
                name: name.clone(),
            }),
            _ => Err(FormatError::DuplicateColumn {
                path: path.to_owned(),
                name: name.clone(),
            }),
        }
    };
    let mut wanted = Vec::with_capacity(schema.len() + 1);
    if let Some((name, _)) = &options.time_column {
        wanted.push(find(name, None)?);
    }
    for (i, channel) in schema.channels.iter().enumerate() {
        wanted.push(find(&channel.name, schema.qualified_name(i))?);
    }
    let table = parse_body(path, header, delimiter, header_line, body, &wanted)?;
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
    Ok(Trace::new(schema.clone(), rate_hz, t0_ns, data)?)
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
    let mut out = create(path)?;
    let mut text = String::from("time_ns");
    for name in trace.schema.names() {
        text.push_str(d);
        text.push_str(name);
    }
    text.push('\n');
    write_str(path, &mut out, &text)?;
    for (i, row) in trace.rows().enumerate() {
        text.clear();
        text.push_str(&trace.time_ns(i).to_string());
        for v in row {
            text.push_str(d);
            text.push_str(&v.to_string());
        }
        text.push('\n');
        write_str(path, &mut out, &text)?;
    }
    out.flush().map_err(|source| FormatError::Io {
        path: path.to_owned(),
        source,
    })
}

fn create(path: &Path) -> Result<BufWriter<File>, FormatError> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|source| FormatError::Io {
            path: path.to_owned(),
            source,
        })
}

fn write_str(path: &Path, out: &mut impl Write, text: &str) -> Result<(), FormatError> {
    out.write_all(text.as_bytes())
        .map_err(|source| FormatError::Io {
            path: path.to_owned(),
            source,
        })
}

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
    schema.validate()?;
    let npy_err = |message: String| FormatError::Npy {
        path: path.to_owned(),
        message,
    };
    let file = File::open(path).map_err(|source| FormatError::Io {
        path: path.to_owned(),
        source,
    })?;
    let npy = npyz::NpyFile::new(BufReader::new(file)).map_err(|e| npy_err(e.to_string()))?;
    let shape = npy.shape().to_vec();
    let (rows, columns) = match shape.as_slice() {
        [n, c] => (*n as usize, *c as usize),
        [n] => (*n as usize, 1),
        _ => {
            return Err(npy_err(format!(
                "shape {shape:?} is not (samples, channels)"
            )));
        }
    };
    if columns != schema.len() {
        return Err(FormatError::ColumnCount {
            path: path.to_owned(),
            found: columns,
            expected: schema.len(),
        });
    }
    if rows == 0 {
        return Err(FormatError::HeaderOnly {
            path: path.to_owned(),
        });
    }
    let fortran = npy.order() == npyz::Order::Fortran;
    let dtype = npy.dtype();
    let size = match &dtype {
        npyz::DType::Plain(ty) if ty.type_char() == npyz::TypeChar::Float => ty.size_field(),
        _ => 0,
    };
    let stored: Vec<f64> = match size {
        8 => npy.into_vec::<f64>().map_err(|e| npy_err(e.to_string()))?,
        4 => npy
            .into_vec::<f32>()
            .map_err(|e| npy_err(e.to_string()))?
            .into_iter()
            .map(f64::from)
            .collect(),
        _ => {
            return Err(npy_err(format!(
                "dtype {} is not float64 or float32",
                dtype.descr()
            )));
        }
    };
    if stored.len() != rows * columns {
        return Err(npy_err(format!(
            "holds {} values, shape {shape:?} needs {}",
            stored.len(),
            rows * columns
        )));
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
                return Err(FormatError::NonFiniteElement {
                    path: path.to_owned(),
                    row: r,
                    column: c,
                });
            }
            data[r * columns + c] = v;
        }
    }
    Ok(Trace::new(schema.clone(), rate_hz, t0_ns, data)?)
}

/// Writes `trace.data` as a C-order float64 `.npy` of shape `(n, channels)`.
pub fn write_npy(trace: &Trace, path: impl AsRef<Path>) -> Result<(), FormatError> {
    use npyz::WriterBuilder;
    let path = path.as_ref();
    let io = |source| FormatError::Io {
        path: path.to_owned(),
        source,
    };
    let out = create(path)?;
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[trace.len() as u64, trace.channels() as u64])
        .writer(out)
        .begin_nd()
        .map_err(io)?;
    writer.extend(trace.data.iter().copied()).map_err(io)?;
    writer.finish().map_err(io)
}

/// How the two clocks of a Client/Server pair relate.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ClockAlignment {
    /// Both files are stamped on one time base; their spans may differ.
    SharedClock,
    /// The server clock reads `server - client` microseconds more than the
    /// client clock at the same instant.
    ServerOffsetUs(f64),
    /// Both recordings began at the same instant.
    FirstSample,
}

/// Options for [`read_client_server`].
#[derive(Debug, Clone, PartialEq)]
pub struct ClientServerOptions {
    /// How the two clocks relate.
    pub alignment: ClockAlignment,
    /// Rate of the common grid (1000 Hz for the paper).
    pub rate_hz: f64,
    /// Longest tolerated gap between consecutive time stamps of one file, µs;
    /// a longer gap is an error rather than a silent interpolation. `None`
    /// disables the check.
    pub max_gap_us: Option<f64>,
}

impl Default for ClientServerOptions {
    fn default() -> Self {
        ClientServerOptions {
            alignment: ClockAlignment::SharedClock,
            rate_hz: 1000.0,
            max_gap_us: Some(100_000.0),
        }
    }
}

/// Time stamps (µs) and the 9 values of one paper CSV file.
struct PaperSide {
    times_us: Vec<f64>,
    values: Vec<f64>,
}

fn read_paper_side(path: &Path, max_gap_us: Option<f64>) -> Result<PaperSide, FormatError> {
    let text = read_text(path)?;
    let (header, delimiter, header_line, header_start, body) = header_at(path, &text, None)?;
    // Tolerate a file without a header: a fully numeric first line is data.
    let numeric_first = header.iter().all(|h| h.parse::<f64>().is_ok());
    let (header, header_line, body) = if numeric_first {
        let names = (0..header.len())
            .map(|i| format!("column {}", i + 1))
            .collect();
        (names, header_line - 1, &text[header_start..])
    } else {
        (header, header_line, body)
    };
    if header.len() < 10 {
        return Err(FormatError::ColumnCount {
            path: path.to_owned(),
            found: header.len(),
            expected: 10,
        });
    }
    let wanted: Vec<usize> = (0..10).collect();
    let table = parse_body(path, header, delimiter, header_line, body, &wanted)?;
    let mut times_us = Vec::with_capacity(table.lines.len());
    let mut values = Vec::with_capacity(table.lines.len() * 9);
    for (i, row) in table.data.chunks_exact(10).enumerate() {
        if let Some(&prev) = times_us.last() {
            let step: f64 = row[0] - prev;
            if step < 0.0 {
                return Err(FormatError::NonMonotonicTime {
                    path: path.to_owned(),
                    line: table.lines[i],
                });
            }
            if max_gap_us.is_some_and(|gap| step > gap) {
                return Err(FormatError::Gap {
                    path: path.to_owned(),
                    line: table.lines[i],
                    gap_us: step,
                });
            }
        }
        times_us.push(row[0]);
        values.extend_from_slice(&row[1..]);
    }
    Ok(PaperSide { times_us, values })
}

/// Linear interpolation of `side` at each time of `grid` (all within its span).
fn resample(side: &PaperSide, offset_us: f64, grid: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(grid.len() * 9);
    let t = |j: usize| side.times_us[j] - offset_us;
    let last = side.times_us.len() - 1;
    let mut j = 0;
    for &tg in grid {
        while j < last && t(j + 1) <= tg {
            j += 1;
        }
        let a = &side.values[j * 9..j * 9 + 9];
        if j == last || t(j + 1) <= t(j) || tg <= t(j) {
            out.extend_from_slice(a);
        } else {
            let b = &side.values[(j + 1) * 9..(j + 1) * 9 + 9];
            let w = (tg - t(j)) / (t(j + 1) - t(j));
            out.extend(a.iter().zip(b).map(|(x, y)| x + w * (y - x)));
        }
    }
    out
}

/// Reads the paper's Client (operator) / Server (robot) CSV pair.
///
/// Each file: one header row (names ignored), then rows whose column 0 is a
/// time stamp in µs and columns 1–9 are `P x,y,z, V x,y,z, F x,y,z`; further
/// columns (the trailing `PacketRate`/`ForcePacketRate`) are ignored. Time
/// stamps must not decrease. The server stamps are mapped onto the client
/// clock per `options.alignment`, both sides are linearly interpolated onto
/// the grid `t_k = max(start) + k / rate_hz` over the overlap of the two
/// spans, and both traces get the grid's start (client clock) as `t0_ns`.
pub fn read_client_server(
    client: impl AsRef<Path>,
    server: impl AsRef<Path>,
    options: &ClientServerOptions,
) -> Result<TracePair, FormatError> {
    let (client, server) = (client.as_ref(), server.as_ref());
    if !(options.rate_hz.is_finite() && options.rate_hz > 0.0) {
        return Err(FormatError::Trace(crate::trace::TraceError::BadRate {
            rate_hz: options.rate_hz,
        }));
    }
    let c = read_paper_side(client, options.max_gap_us)?;
    let s = read_paper_side(server, options.max_gap_us)?;
    let offset = match options.alignment {
        ClockAlignment::SharedClock => 0.0,
        ClockAlignment::ServerOffsetUs(offset) => offset,
        ClockAlignment::FirstSample => s.times_us[0] - c.times_us[0],
    };
    let start = c.times_us[0].max(s.times_us[0] - offset);
    let end = c.times_us[c.times_us.len() - 1].min(s.times_us[s.times_us.len() - 1] - offset);
    if end < start {
        return Err(FormatError::NoOverlap {
            client: client.to_owned(),
            server: server.to_owned(),
        });
    }
    let period_us = 1e6 / options.rate_hz;
    // The tolerance keeps a grid point that lands on `end` up to rounding.
    let n = ((end - start) / period_us + 1e-9).floor() as usize + 1;
    let grid: Vec<f64> = (0..n).map(|k| start + k as f64 * period_us).collect();
    let t0_ns = (start * 1e3).round() as i64;
    let operator = Trace::new(
        Schema::paper_default(Side::Operator),
        options.rate_hz,
        t0_ns,
        resample(&c, 0.0, &grid),
    )?;
    let robot = Trace::new(
        Schema::paper_default(Side::Robot),
        options.rate_hz,
        t0_ns,
        resample(&s, offset, &grid),
    )?;
    Ok(TracePair::new(operator, robot)?)
}

/// Options for [`write_paper_csv`] and [`write_client_server`].
#[derive(Debug, Clone, PartialEq)]
pub struct PaperCsvOptions {
    /// Added to every time stamp of the server file (µs): the server clock
    /// minus the client clock.
    pub server_clock_offset_us: i64,
    /// Standard deviation of Gaussian noise added to each written time stamp
    /// (µs), clipped to ±0.45 periods so stamps stay increasing; 0 for none.
    pub jitter_sd_us: f64,
    /// Seed of the jitter (the server file uses `seed + 1`).
    pub seed: u64,
}

impl Default for PaperCsvOptions {
    fn default() -> Self {
        PaperCsvOptions {
            server_clock_offset_us: 0,
            jitter_sd_us: 0.0,
            seed: 0,
        }
    }
}

/// Writes one side in the paper's CSV layout: `Timestamp,Px,Py,Pz,Vx,Vy,Vz,
/// Fx,Fy,Fz,PacketRate` (`ForcePacketRate` on the robot side), time stamps in
/// integer µs = `time_ns(i) / 1000 + clock_offset_us + jitter`. The trace must
/// use the paper's 9-channel schema.
pub fn write_paper_csv(
    trace: &Trace,
    path: impl AsRef<Path>,
    clock_offset_us: i64,
    jitter_sd_us: f64,
    seed: u64,
) -> Result<(), FormatError> {
    let path = path.as_ref();
    let paper = Schema::paper_default(trace.side());
    if !trace.schema.names().eq(paper.names()) {
        return Err(FormatError::NotPaperSchema {
            path: path.to_owned(),
        });
    }
    let normal = Normal::new(0.0, jitter_sd_us.max(0.0))
        .map_err(|_| FormatError::BadJitter { jitter_sd_us })?;
    if !jitter_sd_us.is_finite() {
        return Err(FormatError::BadJitter { jitter_sd_us });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let bound = 0.45 * trace.period_ns() / 1e3;
    let rate_column = match trace.side() {
        Side::Operator => "PacketRate",
        Side::Robot => "ForcePacketRate",
    };
    let mut out = create(path)?;
    let mut text = format!("Timestamp,Px,Py,Pz,Vx,Vy,Vz,Fx,Fy,Fz,{rate_column}\n");
    write_str(path, &mut out, &text)?;
    let rate = trace.rate_hz.round() as i64;
    for (i, row) in trace.rows().enumerate() {
        let jitter = if jitter_sd_us > 0.0 {
            normal.sample(&mut rng).clamp(-bound, bound)
        } else {
            0.0
        };
        let stamp =
            (trace.time_ns(i) as f64 / 1e3 + clock_offset_us as f64 + jitter).round() as i64;
        text.clear();
        text.push_str(&stamp.to_string());
        for v in row {
            text.push(',');
            text.push_str(&v.to_string());
        }
        text.push(',');
        text.push_str(&rate.to_string());
        text.push('\n');
        write_str(path, &mut out, &text)?;
    }
    out.flush().map_err(|source| FormatError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Writes a pair as the paper's Client (operator) and Server (robot) files.
pub fn write_client_server(
    pair: &TracePair,
    client: impl AsRef<Path>,
    server: impl AsRef<Path>,
    options: &PaperCsvOptions,
) -> Result<(), FormatError> {
    write_paper_csv(
        &pair.operator,
        client,
        0,
        options.jitter_sd_us,
        options.seed,
    )?;
    write_paper_csv(
        &pair.robot,
        server,
        options.server_clock_offset_us,
        options.jitter_sd_us,
        options.seed.wrapping_add(1),
    )
}

/// Why a trace file could not be read or written. Every variant names the
/// file; row-level variants name the 1-based line and column.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FormatError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file has no non-blank line.
    #[error("{}: the file is empty", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file has a header but no data rows (or an array with 0 rows).
    #[error("{}: the file has a header but no data rows", path.display())]
    HeaderOnly {
        /// The file.
        path: PathBuf,
    },
    /// The last line stops early and has no final newline: the file was cut off.
    #[error("{}:{line}: truncated row: {found} of {expected} columns and no final newline", path.display())]
    TruncatedRow {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Cells found.
        found: usize,
        /// Cells in the header.
        expected: usize,
    },
    /// A row has a different number of cells than the header.
    #[error("{}:{line}: {found} columns, the header has {expected}", path.display())]
    WrongColumnCount {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Cells found.
        found: usize,
        /// Cells in the header.
        expected: usize,
    },
    /// The file has the wrong number of columns overall (header or array shape).
    #[error("{}: {found} columns, expected {expected}", path.display())]
    ColumnCount {
        /// The file.
        path: PathBuf,
        /// Columns found.
        found: usize,
        /// Columns required.
        expected: usize,
    },
    /// A cell is not a number.
    #[error("{}:{line}:{column}: column `{name}`: {text:?} is not a number", path.display())]
    NonNumeric {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The column's header.
        name: String,
        /// The cell's text.
        text: String,
    },
    /// A cell is NaN or infinite.
    #[error("{}:{line}:{column}: column `{name}` is not finite", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The column's header.
        name: String,
    },
    /// An array element is NaN or infinite.
    #[error("{}: element [{row}, {column}] is not finite", path.display())]
    NonFiniteElement {
        /// The file.
        path: PathBuf,
        /// 0-based row.
        row: usize,
        /// 0-based column.
        column: usize,
    },
    /// A required column is absent from the header.
    #[error("{}: no column `{name}` in the header", path.display())]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column looked for.
        name: String,
    },
    /// A column name matches more than one header cell.
    #[error("{}: column `{name}` appears more than once in the header", path.display())]
    DuplicateColumn {
        /// The file.
        path: PathBuf,
        /// The column.
        name: String,
    },
    /// Time stamps are not evenly spaced where they must be.
    #[error("{}:{line}: time step {step} differs from the first step {expected}", path.display())]
    IrregularTime {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The step ending on this line.
        step: f64,
        /// The first step.
        expected: f64,
    },
    /// A time stamp is earlier than the one before it.
    #[error("{}:{line}: time stamp goes backwards", path.display())]
    NonMonotonicTime {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
    },
    /// Consecutive time stamps are further apart than allowed.
    #[error("{}:{line}: gap of {gap_us} µs in the time stamps", path.display())]
    Gap {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The gap.
        gap_us: f64,
    },
    /// The Client and Server spans do not overlap after alignment.
    #[error("{} and {} do not overlap in time", client.display(), server.display())]
    NoOverlap {
        /// The client file.
        client: PathBuf,
        /// The server file.
        server: PathBuf,
    },
    /// A `.npy` file is malformed or of an unsupported dtype or shape.
    #[error("{}: {message}", path.display())]
    Npy {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The paper CSV writer needs the paper's 9-channel schema.
    #[error("{}: the paper CSV layout needs the 9 channels p_x..f_z in order", path.display())]
    NotPaperSchema {
        /// The file.
        path: PathBuf,
    },
    /// The jitter is negative or not finite.
    #[error("timestamp jitter {jitter_sd_us} µs must be finite and >= 0")]
    BadJitter {
        /// The value given.
        jitter_sd_us: f64,
    },
    /// The schema given is invalid.
    #[error(transparent)]
    Schema(#[from] crate::schema::SchemaError),
    /// The data do not form a valid trace.
    #[error(transparent)]
    Trace(#[from] crate::trace::TraceError),
}
