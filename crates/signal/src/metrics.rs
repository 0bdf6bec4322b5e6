use std::ops::Range;

use crate::trace::Trace;

/// Relative-error threshold of `acc_rel`.
pub const ACC_REL_THRESHOLD: f64 = 0.1;
/// Share of the P1–P99 range used as tolerance by `acc_range`.
pub const ACC_RANGE_SHARE: f64 = 0.1;
/// The `|y| + ε` guard of `acc_rel`, as in the paper's published code.
pub const ACC_REL_EPSILON: f64 = 1e-8;
/// The 97.5 % standard normal quantile: the 95 % interval is `μ ± z·σ`.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Training-split statistics of one channel, the scales the metrics use.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChannelStats {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation (divisor n); NRMSE divides by it.
    pub std: f64,
    /// 1st percentile.
    pub p1: f64,
    /// 99th percentile.
    pub p99: f64,
}

/// The `q`-quantile (0 ≤ q ≤ 1) of sorted data by linear interpolation between
/// closest ranks (NumPy's default): position `q·(n−1)`.
fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (pos - lo as f64) * (sorted[hi] - sorted[lo])
}

impl ChannelStats {
    /// Statistics of one column of values.
    pub fn from_values(values: &[f64]) -> Result<ChannelStats, MetricsError> {
        if values.is_empty() {
            return Err(MetricsError::NoData);
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(MetricsError::NonFinite { index });
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let std = (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        Ok(ChannelStats {
            mean,
            std,
            p1: quantile_sorted(&sorted, 0.01),
            p99: quantile_sorted(&sorted, 0.99),
        })
    }

    /// Statistics of every channel over `rows` of `trace` (normally the
    /// training split).
    pub fn from_trace(
        trace: &Trace,
        rows: Range<usize>,
    ) -> Result<Vec<ChannelStats>, MetricsError> {
        if rows.start > rows.end || rows.end > trace.len() {
            return Err(MetricsError::RowsOutOfRange {
                start: rows.start,
                end: rows.end,
                len: trace.len(),
            });
        }
        (0..trace.channels())
            .map(|c| {
                let column: Vec<f64> = rows.clone().map(|i| trace.row(i)[c]).collect();
                ChannelStats::from_values(&column)
            })
            .collect()
    }

    /// The `acc_range` tolerance `0.1 · (P99 − P1)`.
    pub fn range_tolerance(&self) -> f64 {
        ACC_RANGE_SHARE * (self.p99 - self.p1)
    }
}

/// Accuracy and error figures of a set of predictions. Accuracies are shares
/// in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    /// Predictions scored.
    pub count: usize,
    /// Share with `|ŷ − y| / (|y| + 1e-8) < 0.1`.
    pub acc_rel: f64,
    /// Share with `|ŷ − y| ≤ 0.1 · (P99 − P1)` of the channel's training split.
    pub acc_range: f64,
    /// `sqrt(mean (ŷ − y)²)`.
    pub rmse: f64,
    /// RMSE divided by the channel's training std (infinite for a constant channel).
    pub nrmse: f64,
    /// Mean negative log predictive density `½ log(2πσ²) + (y − μ)² / (2σ²)`,
    /// when variances were given.
    pub nlpd: Option<f64>,
    /// Share with `|y − μ| ≤ 1.96 σ`, when variances were given.
    pub coverage_95: Option<f64>,
}

/// Running sums of one (horizon step, channel) cell.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Cell {
    count: usize,
    rel_hits: usize,
    range_hits: usize,
    squared_error: f64,
    nlpd_sum: f64,
    covered: usize,
    with_variance: usize,
}

impl Cell {
    fn merge(&mut self, other: &Cell) {
        self.count += other.count;
        self.rel_hits += other.rel_hits;
        self.range_hits += other.range_hits;
        self.squared_error += other.squared_error;
        self.nlpd_sum += other.nlpd_sum;
        self.covered += other.covered;
        self.with_variance += other.with_variance;
    }

    fn metrics(&self, stats: &ChannelStats) -> Metrics {
        let n = self.count as f64;
        let rmse = (self.squared_error / n).sqrt();
        let probabilistic = self.count > 0 && self.with_variance == self.count;
        Metrics {
            count: self.count,
            acc_rel: self.rel_hits as f64 / n,
            acc_range: self.range_hits as f64 / n,
            rmse,
            nrmse: rmse / stats.std,
            nlpd: probabilistic.then(|| self.nlpd_sum / n),
            coverage_95: probabilistic.then(|| self.covered as f64 / n),
        }
    }
}

fn mean_of(metrics: &[Metrics]) -> Metrics {
    let k = metrics.len() as f64;
    let avg = |f: fn(&Metrics) -> f64| metrics.iter().map(f).sum::<f64>() / k;
    let avg_opt = |f: fn(&Metrics) -> Option<f64>| {
        metrics
            .iter()
            .map(f)
            .collect::<Option<Vec<f64>>>()
            .map(|v| v.iter().sum::<f64>() / k)
    };
    Metrics {
        count: metrics.iter().map(|m| m.count).sum(),
        acc_rel: avg(|m| m.acc_rel),
        acc_range: avg(|m| m.acc_range),
        rmse: avg(|m| m.rmse),
        nrmse: avg(|m| m.nrmse),
        nlpd: avg_opt(|m| m.nlpd),
        coverage_95: avg_opt(|m| m.coverage_95),
    }
}

/// Metrics broken down as the paper reports them.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricsReport {
    /// Per channel, pooled over horizon steps.
    pub per_channel: Vec<Metrics>,
    /// Per horizon step (index 0 = one step ahead), mean over channels.
    pub per_step: Vec<Metrics>,
    /// Per (step, channel), row-major `steps × channels`.
    pub per_step_channel: Vec<Metrics>,
    /// Mean over channels of `per_channel` (the paper's "average over 9 channels").
    pub overall: Metrics,
}

/// Accumulates scored predictions of one side, per horizon step and channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluator {
    steps: usize,
    stats: Vec<ChannelStats>,
    cells: Vec<Cell>,
}

impl Evaluator {
    /// An evaluator for forecasts of `steps` horizon steps over the channels
    /// described by `stats` (training-split statistics, schema order).
    pub fn new(steps: usize, stats: Vec<ChannelStats>) -> Result<Evaluator, MetricsError> {
        if steps == 0 || stats.is_empty() {
            return Err(MetricsError::NoData);
        }
        Ok(Evaluator {
            steps,
            cells: vec![Cell::default(); steps * stats.len()],
            stats,
        })
    }

    /// Channels scored.
    pub fn channels(&self) -> usize {
        self.stats.len()
    }

    /// Horizon steps scored.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Scores one predicted row at horizon `step` (0 = one step ahead)
    /// against the true row; `variance` (all > 0) enables NLPD and coverage.
    pub fn add(
        &mut self,
        step: usize,
        truth: &[f64],
        mean: &[f64],
        variance: Option<&[f64]>,
    ) -> Result<(), MetricsError> {
        let c = self.channels();
        if step >= self.steps {
            return Err(MetricsError::StepOutOfRange {
                step,
                steps: self.steps,
            });
        }
        for len in [truth.len(), mean.len()]
            .into_iter()
            .chain(variance.map(<[f64]>::len))
        {
            if len != c {
                return Err(MetricsError::Shape {
                    found: len,
                    expected: c,
                });
            }
        }
        for ch in 0..c {
            let (y, mu) = (truth[ch], mean[ch]);
            if !(y.is_finite() && mu.is_finite()) {
                return Err(MetricsError::NonFinite { index: ch });
            }
            if let Some(var) = variance
                && !(var[ch].is_finite() && var[ch] > 0.0)
            {
                return Err(MetricsError::NonPositiveVariance {
                    step,
                    channel: ch,
                    variance: var[ch],
                });
            }
        }
        for ch in 0..c {
            let (y, mu) = (truth[ch], mean[ch]);
            let err = (mu - y).abs();
            let cell = &mut self.cells[step * c + ch];
            cell.count += 1;
            cell.rel_hits += usize::from(err / (y.abs() + ACC_REL_EPSILON) < ACC_REL_THRESHOLD);
            cell.range_hits += usize::from(err <= self.stats[ch].range_tolerance());
            cell.squared_error += err * err;
            if let Some(var) = variance {
                let v = var[ch];
                cell.with_variance += 1;
                cell.nlpd_sum +=
                    0.5 * (2.0 * std::f64::consts::PI * v).ln() + err * err / (2.0 * v);
                cell.covered += usize::from(err <= Z_95 * v.sqrt());
            }
        }
        Ok(())
    }

    /// Scores a whole forecast: `truth`, `mean` (and `variance`) hold
    /// `steps × channels` values, row-major, row `h` being step `h`.
    pub fn add_forecast(
        &mut self,
        truth: &[f64],
        mean: &[f64],
        variance: Option<&[f64]>,
    ) -> Result<(), MetricsError> {
        let c = self.channels();
        let expected = self.steps * c;
        for len in [truth.len(), mean.len()]
            .into_iter()
            .chain(variance.map(<[f64]>::len))
        {
            if len != expected {
                return Err(MetricsError::Shape {
                    found: len,
                    expected,
                });
            }
        }
        for h in 0..self.steps {
            let r = h * c..(h + 1) * c;
            self.add(
                h,
                &truth[r.clone()],
                &mean[r.clone()],
                variance.map(|v| &v[r]),
            )?;
        }
        Ok(())
    }

    /// The metrics so far; `NoData` when some (step, channel) has no predictions.
    pub fn report(&self) -> Result<MetricsReport, MetricsError> {
        if self.cells.iter().any(|cell| cell.count == 0) {
            return Err(MetricsError::NoData);
        }
        let c = self.channels();
        let per_step_channel: Vec<Metrics> = self
            .cells
            .iter()
            .enumerate()
            .map(|(i, cell)| cell.metrics(&self.stats[i % c]))
            .collect();
        let per_channel: Vec<Metrics> = (0..c)
            .map(|ch| {
                let mut pooled = Cell::default();
                for h in 0..self.steps {
                    pooled.merge(&self.cells[h * c + ch]);
                }
                pooled.metrics(&self.stats[ch])
            })
            .collect();
        let per_step = per_step_channel.chunks(c).map(mean_of).collect();
        Ok(MetricsReport {
            overall: mean_of(&per_channel),
            per_channel,
            per_step,
            per_step_channel,
        })
    }
}

/// Scores `n` forecasts at once: `truth` and `mean` (and `variance`) hold
/// `n × steps × channels` values, forecast-major then row-major.
pub fn evaluate(
    truth: &[f64],
    mean: &[f64],
    variance: Option<&[f64]>,
    steps: usize,
    stats: &[ChannelStats],
) -> Result<MetricsReport, MetricsError> {
    let mut evaluator = Evaluator::new(steps, stats.to_vec())?;
    let width = steps * stats.len();
    if truth.len() != mean.len()
        || !truth.len().is_multiple_of(width)
        || variance.is_some_and(|v| v.len() != truth.len())
    {
        return Err(MetricsError::Shape {
            found: mean.len(),
            expected: truth.len(),
        });
    }
    for k in 0..truth.len() / width {
        let r = k * width..(k + 1) * width;
        evaluator.add_forecast(&truth[r.clone()], &mean[r.clone()], variance.map(|v| &v[r]))?;
    }
    evaluator.report()
}

/// Why metrics could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// Nothing to score or summarise (or zero steps/channels).
    #[error("no predictions to score")]
    NoData,
    /// A value is NaN or infinite.
    #[error("value at index {index} is not finite")]
    NonFinite {
        /// Index within the row or column.
        index: usize,
    },
    /// A predictive variance is not strictly positive and finite.
    #[error("variance {variance} at step {step}, channel {channel} must be finite and > 0")]
    NonPositiveVariance {
        /// Horizon step.
        step: usize,
        /// Channel.
        channel: usize,
        /// The value.
        variance: f64,
    },
    /// A slice has the wrong length.
    #[error("{found} values where {expected} are needed")]
    Shape {
        /// Length given.
        found: usize,
        /// Length needed.
        expected: usize,
    },
    /// A horizon step beyond the evaluator's.
    #[error("step {step} out of range for {steps} steps")]
    StepOutOfRange {
        /// Step given.
        step: usize,
        /// Steps configured.
        steps: usize,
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
}
