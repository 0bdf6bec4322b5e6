use tactile_signal::MAX_CHANNELS;

/// Online accuracy of substituted samples, scored when the true sample
/// arrives late. The definitions are the project's (docs/paper.md):
///
/// - `acc_range`: share with `|ŷ - y| <= 0.1 · range_c`, where `range_c` is the
///   channel's configured scale (P99 − P1 of the training split);
/// - `acc_rel`: share with `|ŷ - y| / (|y| + 1e-8) < 0.1`;
/// - RMSE `sqrt(mean((ŷ - y)²))`;
/// - for predictions with positive variance: coverage of the 95 % interval
///   (`|ŷ - y| <= 1.959964 σ`) and the mean negative log predictive density
///   `0.5 ln(2π σ²) + (ŷ - y)² / (2 σ²)`;
/// - beside each substitute, the shadow zero-order hold it replaced (the
///   last real sample forwarded before it) is scored against the same
///   truth, so `rmse / hold_rmse < 1` says the predictor beat holding.
#[derive(Debug, Clone, PartialEq)]
pub struct OnlineScore {
    range_tolerance: Vec<f64>,
    per_channel: Vec<ChannelScore>,
}

/// Accumulated score of one channel.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChannelScore {
    /// Scored substitutions.
    pub count: u64,
    /// Within `0.1 · range`.
    pub hits_range: u64,
    /// Relative error below 0.1.
    pub hits_rel: u64,
    /// Sum of squared errors.
    pub sum_squared_error: f64,
    /// Sum of squared errors of the shadow hold on the same samples.
    pub hold_sum_squared_error: f64,
    /// Scored substitutions that carried a positive variance.
    pub probabilistic: u64,
    /// Of those, inside the 95 % interval.
    pub covered95: u64,
    /// Sum of the negative log predictive densities.
    pub sum_nlpd: f64,
}

/// Half-width of the central 95 % interval of a standard normal.
const Z95: f64 = 1.959_963_984_540_054;

impl ChannelScore {
    /// `acc_range` in [0, 1], `None` before the first score.
    pub fn acc_range(&self) -> Option<f64> {
        (self.count > 0).then(|| self.hits_range as f64 / self.count as f64)
    }
    /// `acc_rel` in [0, 1].
    pub fn acc_rel(&self) -> Option<f64> {
        (self.count > 0).then(|| self.hits_rel as f64 / self.count as f64)
    }
    /// Root mean squared error.
    pub fn rmse(&self) -> Option<f64> {
        (self.count > 0).then(|| (self.sum_squared_error / self.count as f64).sqrt())
    }
    /// Root mean squared error of the shadow hold on the same samples.
    pub fn hold_rmse(&self) -> Option<f64> {
        (self.count > 0).then(|| (self.hold_sum_squared_error / self.count as f64).sqrt())
    }
    /// `rmse / hold_rmse`: below 1 the substitutes beat holding the last
    /// real sample; `None` before the first score or when the hold was exact.
    pub fn rmse_vs_hold(&self) -> Option<f64> {
        let ratio = (self.sum_squared_error / self.hold_sum_squared_error).sqrt();
        (self.count > 0 && ratio.is_finite()).then_some(ratio)
    }
    /// Coverage of the 95 % interval.
    pub fn coverage95(&self) -> Option<f64> {
        (self.probabilistic > 0).then(|| self.covered95 as f64 / self.probabilistic as f64)
    }
    /// Mean NLPD.
    pub fn nlpd(&self) -> Option<f64> {
        (self.probabilistic > 0).then(|| self.sum_nlpd / self.probabilistic as f64)
    }
}

impl OnlineScore {
    /// A scorer with one range scale per channel.
    pub fn new(ranges: &[f64]) -> OnlineScore {
        OnlineScore {
            range_tolerance: ranges.iter().map(|r| 0.1 * r).collect(),
            per_channel: vec![ChannelScore::default(); ranges.len()],
        }
    }

    /// Scores one substituted sample, and the hold it replaced, against its
    /// late truth.
    pub fn score(
        &mut self,
        predicted: &[f64; MAX_CHANNELS],
        variance: &[f64; MAX_CHANNELS],
        hold: &[f64; MAX_CHANNELS],
        truth: &[f64],
    ) {
        for (c, acc) in self.per_channel.iter_mut().enumerate() {
            let (y_hat, y) = (predicted[c], truth[c]);
            let err = (y_hat - y).abs();
            acc.count += 1;
            acc.hold_sum_squared_error += (hold[c] - y) * (hold[c] - y);
            acc.hits_range += u64::from(err <= self.range_tolerance[c]);
            acc.hits_rel += u64::from(err / (y.abs() + 1e-8) < 0.1);
            acc.sum_squared_error += err * err;
            let var = variance[c];
            if var > 0.0 && var.is_finite() {
                acc.probabilistic += 1;
                acc.covered95 += u64::from(err <= Z95 * var.sqrt());
                acc.sum_nlpd +=
                    0.5 * (2.0 * std::f64::consts::PI * var).ln() + err * err / (2.0 * var);
            }
        }
    }

    /// Per-channel scores in schema order.
    pub fn channels(&self) -> &[ChannelScore] {
        &self.per_channel
    }

    /// Mean of [`ChannelScore::rmse_vs_hold`] over the channels that have one.
    pub fn mean_rmse_vs_hold(&self) -> Option<f64> {
        let ratios: Vec<f64> = self
            .per_channel
            .iter()
            .filter_map(ChannelScore::rmse_vs_hold)
            .collect();
        (!ratios.is_empty()).then(|| ratios.iter().sum::<f64>() / ratios.len() as f64)
    }

    /// Mean `acc_range` over the channels that have been scored.
    pub fn mean_acc_range(&self) -> Option<f64> {
        let scored: Vec<f64> = self
            .per_channel
            .iter()
            .filter_map(ChannelScore::acc_range)
            .collect();
        (!scored.is_empty()).then(|| scored.iter().sum::<f64>() / scored.len() as f64)
    }
}
