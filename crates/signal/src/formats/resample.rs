//! Irregular time stamps onto the nominal grid, with gaps.
//!
//! A log written by a middleware (a ROS 2 joint-state topic of a "1 kHz"
//! arm) has steps from 0.7 to 2 ms. Given source stamps `s_0 < s_1 < … <
//! s_{n−1}` (ns) and the nominal period `P` (from an explicit rate, else the
//! median source step), the grid is `g_k = s_0 + k·P` for
//! `k = 0 ..= floor((s_{n−1} − s_0) / P)`, and each channel is read at `g_k`
//! by its [`Resample`] method from the source samples `s_j ≤ g_k < s_{j+1}`:
//!
//! - [`Resample::Hold`]: `x(g_k) = x_j`, the last sample at or before `g_k`,
//!   never a later one;
//! - [`Resample::Linear`]: `x(g_k) = x_j + (x_{j+1} − x_j)·(g_k − s_j) /
//!   (s_{j+1} − s_j)`, exact on a signal linear in time.
//!
//! A source step `s_{j+1} − s_j > max_gap_periods · P` is a *gap*: nothing is
//! known inside it, so no grid point `s_j < g_k < s_{j+1}` is produced, and
//! the first grid point after it is a gap row — the representation of
//! [`ReceivedTrace::gaps`](crate::ReceivedTrace::gaps), which
//! [`windows_between_gaps`](crate::windows_between_gaps) never spans.
//!
//! The default method follows the channel's [`ChannelKind`]
//! ([`Resample::default_for`]): position and velocity are continuous
//! kinematics (the integrals of a bounded acceleration), so linear
//! interpolation is accurate to `O(a·Δs²)`; force is `hold`, because a
//! contact onset is a step, and interpolating across it would start the rise
//! before the contact happened — a value taken from the future, which a
//! predictor trained on the grid would then learn to expect.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::schema::{ChannelKind, Schema};
use crate::trace::{Trace, TraceError};

/// Relative deviation from the nominal period beyond which a step counts as
/// irregular, in [`ResampleReport::irregular_steps`] and for the uniformity
/// test of [`read_delimited`](crate::read_delimited).
pub const STEP_TOLERANCE: f64 = 0.01;

/// How a channel is read at a grid time between two source samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Resample {
    /// Linear interpolation between the bracketing source samples.
    Linear,
    /// The last source sample at or before the grid time (zero-order hold).
    Hold,
}

impl Resample {
    /// The default method of a channel kind: `linear` for position and
    /// velocity (continuous), `hold` for force (contact onsets are steps; see
    /// the module docs).
    pub const fn default_for(kind: ChannelKind) -> Resample {
        match kind {
            ChannelKind::Position | ChannelKind::Velocity => Resample::Linear,
            ChannelKind::Force => Resample::Hold,
        }
    }

    /// The name used in options and reports: `linear` or `hold`.
    pub const fn name(self) -> &'static str {
        match self {
            Resample::Linear => "linear",
            Resample::Hold => "hold",
        }
    }
}

impl fmt::Display for Resample {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Resample {
    type Err = ResampleError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "linear" => Ok(Resample::Linear),
            "hold" => Ok(Resample::Hold),
            _ => Err(ResampleError::UnknownMethod { name: s.to_owned() }),
        }
    }
}

/// How irregular time stamps are put onto the nominal grid.
#[derive(Debug, Clone, PartialEq)]
pub struct ResampleOptions {
    /// One method for every channel; `None` takes each channel's
    /// [`Resample::default_for`] its kind.
    pub method: Option<Resample>,
    /// A source step longer than this many nominal periods is a gap; finite
    /// and > 1.
    pub max_gap_periods: f64,
    /// The nominal rate; `None` takes the median source step.
    pub rate_hz: Option<f64>,
}

impl Default for ResampleOptions {
    fn default() -> Self {
        ResampleOptions {
            method: None,
            max_gap_periods: 5.0,
            rate_hz: None,
        }
    }
}

impl ResampleOptions {
    /// Rejects a `max_gap_periods` that is not finite and > 1 and a rate that
    /// is not finite and > 0.
    pub fn check(&self) -> Result<(), ResampleError> {
        if !(self.max_gap_periods.is_finite() && self.max_gap_periods > 1.0) {
            return Err(ResampleError::MaxGapPeriods {
                found: self.max_gap_periods,
            });
        }
        match self.rate_hz {
            Some(rate_hz) if !(rate_hz.is_finite() && rate_hz > 0.0) => {
                Err(ResampleError::BadRate { rate_hz })
            }
            _ => Ok(()),
        }
    }

    /// The method of each channel of `schema`, in column order.
    pub fn methods(&self, schema: &Schema) -> Vec<Resample> {
        schema
            .channels
            .iter()
            .map(|c| self.method.unwrap_or(Resample::default_for(c.kind)))
            .collect()
    }
}

/// The source time steps and what was done with them.
#[derive(Debug, Clone, PartialEq)]
pub struct ResampleReport {
    /// Rows in the source.
    pub source_rows: usize,
    /// The nominal period of the grid, ns.
    pub period_ns: f64,
    /// The shortest source step, ns.
    pub min_step_ns: f64,
    /// The longest source step, ns.
    pub max_step_ns: f64,
    /// The median source step (the upper one of an even count), ns.
    pub median_step_ns: f64,
    /// Source steps more than [`STEP_TOLERANCE`] away from the nominal period.
    pub irregular_steps: usize,
    /// Source steps longer than `max_gap_periods` periods (gaps).
    pub gap_steps: usize,
    /// The longest step interpolated across, in nominal periods.
    pub max_gap_periods: f64,
    /// The method of each channel, in column order; `None` when the rows were
    /// taken as they are (uniform within [`STEP_TOLERANCE`]).
    pub methods: Option<Vec<Resample>>,
}

/// A trace on the nominal grid and its gaps.
#[derive(Debug, Clone, PartialEq)]
pub struct Resampled {
    /// One row per grid point outside the gaps, at the nominal rate from the
    /// first source stamp.
    pub trace: Trace,
    /// Rows `i` (ascending) whose predecessor `i − 1` is not the previous grid
    /// point: the first grid point after each gap.
    pub gaps: Vec<usize>,
    /// The steps and the methods.
    pub report: ResampleReport,
}

/// Why irregular samples could not be resampled.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ResampleError {
    /// A time stamp is earlier than the one before it.
    #[error("row {row}: time stamp {time_ns} ns goes backwards from the previous {previous_ns} ns")]
    Backwards {
        /// 0-based source row.
        row: usize,
        /// Its stamp, ns.
        time_ns: f64,
        /// The stamp of the row before, ns.
        previous_ns: f64,
    },
    /// A time stamp equals the one before it: two samples for one instant.
    #[error("row {row}: time stamp {time_ns} ns repeats the previous one")]
    Repeated {
        /// 0-based source row.
        row: usize,
        /// The stamp, ns.
        time_ns: f64,
    },
    /// A time stamp is NaN or infinite.
    #[error("row {row}: time stamp {time_ns} is not finite")]
    NonFinite {
        /// 0-based source row.
        row: usize,
        /// The stamp.
        time_ns: f64,
    },
    /// Fewer than two rows and no rate: there is no step to take a period from.
    #[error("{rows} rows and no rate: the nominal period needs at least two time stamps")]
    TooFewRows {
        /// Rows given.
        rows: usize,
    },
    /// `values` does not hold one row of the schema per time stamp.
    #[error("{values} values are not {rows} rows of {channels} channels")]
    Shape {
        /// Values given.
        values: usize,
        /// Time stamps given.
        rows: usize,
        /// Channels of the schema.
        channels: usize,
    },
    /// `max_gap_periods` is not finite and > 1.
    #[error("max-gap-periods {found} must be finite and > 1")]
    MaxGapPeriods {
        /// The value given.
        found: f64,
    },
    /// The nominal rate is not finite and > 0.
    #[error("resampling rate {rate_hz} Hz must be finite and > 0")]
    BadRate {
        /// The rate given.
        rate_hz: f64,
    },
    /// A method name other than `linear` or `hold`.
    #[error("unknown resampling method {name:?}: expected \"linear\" or \"hold\"")]
    UnknownMethod {
        /// The name given.
        name: String,
    },
    /// The grid does not form a trace.
    #[error(transparent)]
    Trace(#[from] TraceError),
}

/// Checks that `times_ns` are finite and strictly increasing.
pub(super) fn check_times(times_ns: &[f64]) -> Result<(), ResampleError> {
    for (row, &time_ns) in times_ns.iter().enumerate() {
        if !time_ns.is_finite() {
            return Err(ResampleError::NonFinite { row, time_ns });
        }
        if row > 0 {
            let previous_ns = times_ns[row - 1];
            if time_ns == previous_ns {
                return Err(ResampleError::Repeated { row, time_ns });
            }
            if time_ns < previous_ns {
                return Err(ResampleError::Backwards {
                    row,
                    time_ns,
                    previous_ns,
                });
            }
        }
    }
    Ok(())
}

/// Steps of increasing stamps, sorted.
fn sorted_steps(times_ns: &[f64]) -> Vec<f64> {
    let mut steps: Vec<f64> = times_ns.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    steps
}

/// The step statistics of increasing stamps against `period_ns`; `methods`
/// `None` (rows taken as they are).
pub(super) fn step_report(
    times_ns: &[f64],
    period_ns: f64,
    max_gap_periods: f64,
) -> ResampleReport {
    let steps = sorted_steps(times_ns);
    let off = |s: f64| (s - period_ns).abs() > STEP_TOLERANCE * period_ns;
    ResampleReport {
        source_rows: times_ns.len(),
        period_ns,
        min_step_ns: steps.first().copied().unwrap_or(period_ns),
        max_step_ns: steps.last().copied().unwrap_or(period_ns),
        median_step_ns: steps.get(steps.len() / 2).copied().unwrap_or(period_ns),
        irregular_steps: steps.iter().filter(|&&s| off(s)).count(),
        gap_steps: steps
            .iter()
            .filter(|&&s| s > max_gap_periods * period_ns)
            .count(),
        max_gap_periods,
        methods: None,
    }
}

/// Resamples `values` (row-major, one row of `schema` per stamp of
/// `times_ns`, strictly increasing, ns) onto the nominal grid, leaving out
/// the grid points inside gaps (see the module docs for the grid, the
/// methods and the gap rule).
pub fn resample(
    schema: &Schema,
    times_ns: &[f64],
    values: &[f64],
    options: &ResampleOptions,
) -> Result<Resampled, ResampleError> {
    options.check()?;
    let (n, c) = (times_ns.len(), schema.len());
    if c == 0 || values.len() != n * c {
        return Err(ResampleError::Shape {
            values: values.len(),
            rows: n,
            channels: c,
        });
    }
    check_times(times_ns)?;
    let period_ns = match options.rate_hz {
        Some(rate_hz) => 1e9 / rate_hz,
        None if n >= 2 => sorted_steps(times_ns)[(n - 1) / 2],
        None => return Err(ResampleError::TooFewRows { rows: n }),
    };
    let methods = options.methods(schema);
    let mut report = step_report(times_ns, period_ns, options.max_gap_periods);
    let t0 = times_ns[0];
    // The slack absorbs the rounding of `t0 + k·P`, so a last stamp on the
    // grid is not lost; a grid time past the last stamp reads the last row.
    let last_k = ((times_ns[n - 1] - t0) / period_ns + 1e-9).floor() as usize;
    let max_step = options.max_gap_periods * period_ns;
    let mut data = Vec::with_capacity((last_k + 1) * c);
    let mut gaps = Vec::new();
    let (mut j, mut k, mut after_gap) = (0, 0, false);
    while k <= last_k {
        let g = t0 + k as f64 * period_ns;
        while j + 1 < n && times_ns[j + 1] <= g {
            j += 1;
        }
        if j + 1 < n && g > times_ns[j] && times_ns[j + 1] - times_ns[j] > max_step {
            after_gap = true;
            let next = ((times_ns[j + 1] - t0) / period_ns).ceil() as usize;
            k = next.max(k + 1);
            continue;
        }
        if after_gap {
            gaps.push(data.len() / c);
            after_gap = false;
        }
        let here = &values[j * c..(j + 1) * c];
        if j + 1 == n {
            data.extend_from_slice(here);
        } else {
            let next = &values[(j + 1) * c..(j + 2) * c];
            let w = (g - times_ns[j]) / (times_ns[j + 1] - times_ns[j]);
            data.extend(
                methods
                    .iter()
                    .zip(here.iter().zip(next))
                    .map(|(m, (&a, &b))| match m {
                        Resample::Hold => a,
                        Resample::Linear => a + (b - a) * w,
                    }),
            );
        }
        k += 1;
    }
    report.methods = Some(methods);
    let trace = Trace::new(schema.clone(), 1e9 / period_ns, t0.round() as i64, data)?;
    Ok(Resampled {
        trace,
        gaps,
        report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::Side;

    #[test]
    fn the_default_method_follows_the_channel_kind() {
        assert_eq!(
            Resample::default_for(ChannelKind::Position),
            Resample::Linear
        );
        assert_eq!(
            Resample::default_for(ChannelKind::Velocity),
            Resample::Linear
        );
        assert_eq!(Resample::default_for(ChannelKind::Force), Resample::Hold);
        let methods = ResampleOptions::default().methods(&Schema::one_dof(Side::Robot));
        assert_eq!(
            methods,
            [Resample::Linear, Resample::Linear, Resample::Hold]
        );
    }

    #[test]
    fn method_names_round_trip_through_text_and_serde() {
        for m in [Resample::Linear, Resample::Hold] {
            assert_eq!(m.name().parse::<Resample>().unwrap(), m);
            assert_eq!(
                serde_json::to_string(&m).unwrap(),
                format!("\"{}\"", m.name())
            );
        }
        assert!(matches!(
            "cubic".parse::<Resample>(),
            Err(ResampleError::UnknownMethod { name }) if name == "cubic"
        ));
    }

    #[test]
    fn options_reject_a_gap_limit_of_one_period_or_less() {
        for bad in [1.0, 0.5, f64::NAN, f64::INFINITY] {
            let options = ResampleOptions {
                max_gap_periods: bad,
                ..ResampleOptions::default()
            };
            assert!(matches!(
                options.check(),
                Err(ResampleError::MaxGapPeriods { .. })
            ));
        }
        let options = ResampleOptions {
            rate_hz: Some(0.0),
            ..ResampleOptions::default()
        };
        assert!(matches!(
            options.check(),
            Err(ResampleError::BadRate { .. })
        ));
    }

    #[test]
    fn equal_and_decreasing_stamps_are_refused_with_their_row() {
        assert!(matches!(
            check_times(&[0.0, 1.0, 1.0]),
            Err(ResampleError::Repeated { row: 2, time_ns }) if time_ns == 1.0
        ));
        assert!(matches!(
            check_times(&[0.0, 2.0, 1.0]),
            Err(ResampleError::Backwards { row: 2, time_ns, previous_ns })
                if time_ns == 1.0 && previous_ns == 2.0
        ));
    }

    #[test]
    fn the_period_is_the_median_step_without_a_rate() {
        let schema = Schema::one_dof(Side::Operator);
        let times = [0.0, 1e6, 2e6, 3.5e6, 4.5e6];
        let values: Vec<f64> = times.iter().flat_map(|_| [0.0, 0.0, 0.0]).collect();
        let r = resample(&schema, &times, &values, &ResampleOptions::default()).unwrap();
        assert_eq!(r.report.period_ns, 1e6);
        assert_eq!(r.trace.rate_hz, 1000.0);
        assert_eq!(r.trace.len(), 5);
        assert_eq!(r.report.irregular_steps, 1);
        assert_eq!((r.report.min_step_ns, r.report.max_step_ns), (1e6, 1.5e6));
    }
}
