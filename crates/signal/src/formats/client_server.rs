use std::path::Path;

use super::table::{TextOut, header, parse_body, read_text};
use super::{FormatError, FormatErrorKind, Location};
use crate::schema::{Schema, Side};
use crate::trace::{Trace, TraceError, TracePair};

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
    let mut header = header(path, &text, None)?;
    // Tolerate a file without a header: a fully numeric first line is data.
    if header.names.iter().all(|h| h.parse::<f64>().is_ok()) {
        header = header.into_headerless();
    }
    if header.names.len() < 10 {
        return Err(FormatError::file(
            path,
            FormatErrorKind::ColumnCount {
                found: header.names.len(),
                expected: 10,
            },
        ));
    }
    let wanted: Vec<usize> = (0..10).collect();
    let table = parse_body(path, &header, &wanted)?;
    let mut times_us: Vec<f64> = Vec::with_capacity(table.lines.len());
    let mut values = Vec::with_capacity(table.lines.len() * 9);
    for (i, row) in table.data.chunks_exact(10).enumerate() {
        if let Some(&previous) = times_us.last() {
            let at = Location::Line(table.lines[i]);
            let step = row[0] - previous;
            if step < 0.0 {
                return Err(FormatError::at(
                    path,
                    at,
                    FormatErrorKind::NonMonotonicTime {
                        found: row[0],
                        previous,
                    },
                ));
            }
            if let Some(max_us) = max_gap_us.filter(|&gap| step > gap) {
                return Err(FormatError::at(
                    path,
                    at,
                    FormatErrorKind::Gap {
                        found_us: step,
                        max_us,
                    },
                ));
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
/// Errors that concern the pair rather than one file name the client file.
pub fn read_client_server(
    client: impl AsRef<Path>,
    server: impl AsRef<Path>,
    options: &ClientServerOptions,
) -> Result<TracePair, FormatError> {
    let (client, server) = (client.as_ref(), server.as_ref());
    if !(options.rate_hz.is_finite() && options.rate_hz > 0.0) {
        return Err(FormatError::trace(client)(TraceError::BadRate {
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
        return Err(FormatError::file(
            client,
            FormatErrorKind::NoOverlap {
                server: server.to_owned(),
            },
        ));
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
    )
    .map_err(FormatError::trace(client))?;
    let robot = Trace::new(
        Schema::paper_default(Side::Robot),
        options.rate_hz,
        t0_ns,
        resample(&s, offset, &grid),
    )
    .map_err(FormatError::trace(server))?;
    TracePair::new(operator, robot).map_err(FormatError::trace(client))
}

/// Writes one side in the paper's CSV layout: `Timestamp,Px,Py,Pz,Vx,Vy,Vz,
/// Fx,Fy,Fz,PacketRate` (`ForcePacketRate` on the robot side), time stamps in
/// integer µs = `round(time_ns(i) / 1000 + clock_offset_us + jitter_i)`. The
/// trace must use the paper's 9-channel schema.
///
/// `stamp_jitter_us` is called once per row, in order, for `jitter_i` (µs);
/// each value is clipped to ±0.45 periods so that stamps stay increasing.
/// Pass `|| 0.0` for exact stamps; `tactile-sim` draws seeded Gaussian
/// jitter.
pub fn write_paper_csv(
    trace: &Trace,
    path: impl AsRef<Path>,
    clock_offset_us: i64,
    mut stamp_jitter_us: impl FnMut() -> f64,
) -> Result<(), FormatError> {
    let path = path.as_ref();
    let paper = Schema::paper_default(trace.side());
    if !trace.schema.names().eq(paper.names()) {
        return Err(FormatError::file(path, FormatErrorKind::NotPaperSchema));
    }
    let bound = 0.45 * trace.period_ns() / 1e3;
    let rate_column = match trace.side() {
        Side::Operator => "PacketRate",
        Side::Robot => "ForcePacketRate",
    };
    let mut out = TextOut::create(path)?;
    let mut text = format!("Timestamp,Px,Py,Pz,Vx,Vy,Vz,Fx,Fy,Fz,{rate_column}\n");
    out.write(&text)?;
    let rate = trace.rate_hz.round() as i64;
    for (i, row) in trace.rows().enumerate() {
        let jitter = stamp_jitter_us().clamp(-bound, bound);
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
        out.write(&text)?;
    }
    out.finish()
}

/// Writes a pair as the paper's Client (operator) and Server (robot) files
/// with exact stamps, the server's `server_clock_offset_us` ahead.
pub fn write_client_server(
    pair: &TracePair,
    client: impl AsRef<Path>,
    server: impl AsRef<Path>,
    server_clock_offset_us: i64,
) -> Result<(), FormatError> {
    write_paper_csv(&pair.operator, client, 0, || 0.0)?;
    write_paper_csv(&pair.robot, server, server_clock_offset_us, || 0.0)
}
