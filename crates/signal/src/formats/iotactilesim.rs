use std::path::Path;

use super::table::{header, parse_body, read_text, uniform_step};
use super::{FormatError, FormatErrorKind};
use crate::schema::{Schema, Side};
use crate::trace::Trace;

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
    let header = header(path, &text, None)?;
    let lower: Vec<String> = header
        .names
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let find = |name: &str| {
        lower
            .iter()
            .position(|h| *h == name.to_ascii_lowercase())
            .ok_or_else(|| {
                FormatError::file(
                    path,
                    FormatErrorKind::MissingColumn {
                        name: name.to_owned(),
                    },
                )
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
    let table = parse_body(path, &header, &wanted)?;
    let width = wanted.len();
    let times: Vec<f64> = table.data.chunks_exact(width).map(|r| r[0]).collect();
    let step_ms = uniform_step(path, &times, &table.lines, 1e-6)?.unwrap_or(1.0);
    let mut data = Vec::with_capacity(times.len() * 9);
    for row in table.data.chunks_exact(width) {
        data.extend_from_slice(&row[1..]);
    }
    Trace::new(
        schema,
        1000.0 / step_ms,
        (times[0] * 1e6).round() as i64,
        data,
    )
    .map_err(FormatError::trace(path))
}
