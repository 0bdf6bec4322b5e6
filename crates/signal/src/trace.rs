use std::ops::Range;

use crate::schema::{Schema, SchemaError, Side};

/// Uniformly sampled multichannel signal of one side: `len()` rows of
/// `channels()` values, row-major; row `i` was taken at
/// `t0_ns + round(i * 1e9 / rate_hz)` nanoseconds.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// The channels (columns) and their side.
    pub schema: Schema,
    /// Sampling rate in Hz (1000 for the paper's traces).
    pub rate_hz: f64,
    /// Time of row 0, nanoseconds, on the producer's clock.
    pub t0_ns: i64,
    /// `len() × channels()` values, row-major.
    pub data: Vec<f64>,
}

impl Trace {
    /// Builds a trace after checking the schema, the rate and that `data`
    /// holds whole rows.
    pub fn new(
        schema: Schema,
        rate_hz: f64,
        t0_ns: i64,
        data: Vec<f64>,
    ) -> Result<Trace, TraceError> {
        schema.validate()?;
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(TraceError::BadRate { rate_hz });
        }
        if !data.len().is_multiple_of(schema.len()) {
            return Err(TraceError::RaggedData {
                len: data.len(),
                channels: schema.len(),
            });
        }
        Ok(Trace {
            schema,
            rate_hz,
            t0_ns,
            data,
        })
    }

    /// Number of rows (samples).
    pub fn len(&self) -> usize {
        self.data.len() / self.channels().max(1)
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Number of channels (columns).
    pub fn channels(&self) -> usize {
        self.schema.len()
    }

    /// The side the trace belongs to.
    pub fn side(&self) -> Side {
        self.schema.side
    }

    /// Row `i`; panics when `i >= len()` like slice indexing.
    pub fn row(&self, i: usize) -> &[f64] {
        let c = self.channels();
        &self.data[i * c..(i + 1) * c]
    }

    /// Row `i`, or `None` past the end.
    pub fn get_row(&self, i: usize) -> Option<&[f64]> {
        (i < self.len()).then(|| self.row(i))
    }

    /// All rows in order.
    pub fn rows(&self) -> std::slice::ChunksExact<'_, f64> {
        self.data.chunks_exact(self.channels())
    }

    /// A copy of column `c`; panics when `c >= channels()`.
    pub fn column(&self, c: usize) -> Vec<f64> {
        assert!(c < self.channels(), "column {c} of {}", self.channels());
        self.rows().map(|r| r[c]).collect()
    }

    /// A copy of the column called `name`.
    pub fn column_by_name(&self, name: &str) -> Option<Vec<f64>> {
        self.schema.index_of(name).map(|c| self.column(c))
    }

    /// The timestamp of row `i`, nanoseconds.
    pub fn time_ns(&self, i: usize) -> i64 {
        self.t0_ns + (i as f64 * 1e9 / self.rate_hz).round() as i64
    }

    /// The sampling period, nanoseconds.
    pub fn period_ns(&self) -> f64 {
        1e9 / self.rate_hz
    }

    /// Duration covered, `len() / rate_hz` seconds.
    pub fn duration_s(&self) -> f64 {
        self.len() as f64 / self.rate_hz
    }

    /// The rows in `range` as a new trace whose `t0_ns` is that of the first row.
    pub fn slice(&self, range: Range<usize>) -> Result<Trace, TraceError> {
        if range.start > range.end || range.end > self.len() {
            return Err(TraceError::RowsOutOfRange {
                start: range.start,
                end: range.end,
                len: self.len(),
            });
        }
        let c = self.channels();
        Ok(Trace {
            schema: self.schema.clone(),
            rate_hz: self.rate_hz,
            t0_ns: self.time_ns(range.start),
            data: self.data[range.start * c..range.end * c].to_vec(),
        })
    }

    /// The columns `schema` names (by channel name), as a trace of that
    /// schema: a 1-DOF view of a 3-DOF recording, say. The side must match
    /// and every channel of `schema` must be one of this trace's.
    pub fn view(&self, schema: &Schema) -> Result<Trace, TraceError> {
        schema.validate()?;
        if schema.side != self.side() {
            return Err(TraceError::WrongSide {
                expected: schema.side,
                found: self.side(),
            });
        }
        let columns = schema
            .channels
            .iter()
            .map(|c| {
                self.schema
                    .index_of(&c.name)
                    .ok_or_else(|| TraceError::MissingChannel {
                        channel: c.name.clone(),
                        have: self.schema.names().collect::<Vec<_>>().join(" "),
                    })
            })
            .collect::<Result<Vec<usize>, TraceError>>()?;
        let data = self
            .rows()
            .flat_map(|row| columns.iter().map(move |&c| row[c]))
            .collect();
        Ok(Trace {
            schema: schema.clone(),
            rate_hz: self.rate_hz,
            t0_ns: self.t0_ns,
            data,
        })
    }
}

/// Both sides of one recording, sample-aligned: row `i` of each side refers
/// to the same instant.
#[derive(Debug, Clone, PartialEq)]
pub struct TracePair {
    /// The operator (H) side.
    pub operator: Trace,
    /// The robot (R) side.
    pub robot: Trace,
}

impl TracePair {
    /// Pairs two traces after checking their sides, rates and lengths agree.
    pub fn new(operator: Trace, robot: Trace) -> Result<TracePair, TraceError> {
        for (trace, expected) in [(&operator, Side::Operator), (&robot, Side::Robot)] {
            if trace.side() != expected {
                return Err(TraceError::WrongSide {
                    expected,
                    found: trace.side(),
                });
            }
        }
        if operator.rate_hz != robot.rate_hz {
            return Err(TraceError::PairRateMismatch {
                operator: operator.rate_hz,
                robot: robot.rate_hz,
            });
        }
        if operator.len() != robot.len() {
            return Err(TraceError::PairLengthMismatch {
                operator: operator.len(),
                robot: robot.len(),
            });
        }
        Ok(TracePair { operator, robot })
    }

    /// The trace of `side`.
    pub fn side(&self, side: Side) -> &Trace {
        match side {
            Side::Operator => &self.operator,
            Side::Robot => &self.robot,
        }
    }

    /// Number of aligned rows.
    pub fn len(&self) -> usize {
        self.operator.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.operator.is_empty()
    }
}

/// Why a trace or pair could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TraceError {
    /// The schema is invalid.
    #[error(transparent)]
    Schema(#[from] SchemaError),
    /// The rate is not finite and positive.
    #[error("sampling rate {rate_hz} Hz must be finite and > 0")]
    BadRate {
        /// The rate given.
        rate_hz: f64,
    },
    /// `data` does not hold a whole number of rows.
    #[error("{len} values do not form whole rows of {channels} channels")]
    RaggedData {
        /// Values given.
        len: usize,
        /// Channels per row.
        channels: usize,
    },
    /// A row range exceeds the trace.
    #[error("rows {start}..{end} out of range for a trace of {len} rows")]
    RowsOutOfRange {
        /// Range start.
        start: usize,
        /// Range end.
        end: usize,
        /// Rows in the trace.
        len: usize,
    },
    /// A view names a channel the trace does not have.
    #[error("channel `{channel}` is not in the trace (it has {have})")]
    MissingChannel {
        /// The channel asked for.
        channel: String,
        /// The trace's channels.
        have: String,
    },
    /// A trace of a pair belongs to the wrong side.
    #[error("expected a {expected} trace, found a {found} trace")]
    WrongSide {
        /// The side required.
        expected: Side,
        /// The side found.
        found: Side,
    },
    /// The two sides are sampled at different rates.
    #[error("operator at {operator} Hz, robot at {robot} Hz")]
    PairRateMismatch {
        /// Operator rate.
        operator: f64,
        /// Robot rate.
        robot: f64,
    },
    /// The two sides have different lengths.
    #[error("operator has {operator} rows, robot has {robot}")]
    PairLengthMismatch {
        /// Operator rows.
        operator: usize,
        /// Robot rows.
        robot: usize,
    },
}
