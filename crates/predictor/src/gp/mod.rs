//! The online GP predictor: its state, prediction and the [`Predictor`]
//! calls; the configuration in `config`, the window of pairs in `window`,
//! the hyperparameter refit in `refit`.

use std::collections::VecDeque;

use tactile_gp::{FitOptions, Hyperparameters, OnlineGp, PredictWorkspace, SampleId};
use tactile_signal::{Normalisation, PredictorId};

use crate::error::{BuildError, PredictError};
use crate::history::{Corrected, History, check_outputs};
use crate::predict::{Predictor, forecast_by_steps};

mod config;
mod refit;
mod window;

pub use config::{GpConfig, GpTarget, RefitMode};
use refit::Worker;

/// The state a forecast saves and restores.
#[derive(Clone)]
struct GpState {
    history: History,
    gp: OnlineGp,
    /// Target sequence number and handle of each pair in the window, oldest first.
    pairs: VecDeque<(u64, SampleId)>,
    /// Sequence number of the first sample since reset.
    first_seq: Option<u64>,
    /// Standardisation of each selected channel inside feature vectors,
    /// `(x − mean) / std`, frozen between refits.
    scale: Normalisation,
    noise: Vec<f64>,
    since_refit: usize,
    /// Whether `scale` has been computed from the stream yet (it starts as
    /// the identity, which on channels of different units would let the
    /// largest one decide every distance until the first refit).
    scaled: bool,
}

/// The paper's online GP: features are the last `W` samples of the selected
/// channels (standardised, flattened oldest first), targets the next sample
/// of every channel ([`GpTarget::Level`]) or its change from the newest
/// sample ([`GpTarget::Increment`], the default), standardised per output by
/// the GP.
///
/// **Standardisation.** The features' mean and standard deviation per
/// channel come from the history when the window first holds `min-pairs`
/// pairs, and again at every refit.
///
/// **Window.** Every sample entering the history, real or provisional
/// (predictions stand in for lost samples, as in the paper), makes the pair
/// whose target it is; the pair enters the [`OnlineGp`] window of `n` pairs
/// `train-lag` samples later (O(n²) Cholesky extension, the oldest pair
/// downdated out in O(n²)).
///
/// **Late truth.** A correction of sample `s` arriving `ℓ` samples after it:
/// for `ℓ < train-lag` no pair in the window contains `s` and only the
/// history changes; for `ℓ = train-lag` the pair whose target is `s` is in
/// the window and its target is replaced by [`OnlineGp::replace_target`] in
/// O(n²); for later corrections pairs in the window also hold `s` among
/// their features, and the window is rebuilt from the corrected history
/// (O(n³), the one slow path). In every case the posterior equals a batch
/// fit on the pairs of the corrected history with the current
/// hyperparameters and scalings.
///
/// **Refit.** Every `refit-every` samples the feature standardisation is
/// recomputed from the history and the hyperparameters re-optimised
/// (marginal likelihood, L-BFGS warm-started, at most `max-iterations`
/// iterations), then the window is rebuilt with both (O(n³)). With
/// [`RefitMode::Background`] the optimisation runs on a worker thread on a
/// copy of the window and the result is applied by a later `observe`, so
/// `predict_next` never waits for it; `observe` pays the rebuild when it
/// applies a result.
///
/// **Prediction.** Mean and variance of the next sample: the posterior at
/// the newest `W` samples (provisional ones included), variance = latent
/// variance + noise variance per channel.
/// [`Predictor::prepare`] computes it ahead; `predict_next` copies it while
/// nothing has changed since (an epoch counter, bumped by every change of
/// the history, the window or the hyperparameters, says so).
pub struct OnlineGpPredictor {
    config: GpConfig,
    channels: usize,
    columns: Vec<usize>,
    hyper: Hyperparameters,
    state: GpState,
    workspace: PredictWorkspace,
    features: Vec<f64>,
    /// A pair's target row, as the GP regresses it.
    target_row: Vec<f64>,
    worker: Option<Worker>,
    refit_in_flight: bool,
    refits: usize,
    /// Counts every change of the window, the history or the
    /// hyperparameters; a prepared prediction is valid for one value.
    epoch: u64,
    /// The epoch `prepared_mean` and `prepared_variance` (the next
    /// prediction, noise included) were computed in by `prepare`.
    prepared_epoch: Option<u64>,
    prepared_mean: Vec<f64>,
    prepared_variance: Vec<f64>,
}

impl std::fmt::Debug for OnlineGpPredictor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnlineGpPredictor")
            .field("config", &self.config)
            .field("hyperparameters", &self.hyper)
            .field("pairs", &self.state.pairs.len())
            .finish_non_exhaustive()
    }
}

impl OnlineGpPredictor {
    /// A predictor for a side with `channels` channels.
    pub fn new(channels: usize, config: GpConfig) -> Result<OnlineGpPredictor, BuildError> {
        let columns = config.check(channels)?;
        let d = config.lags * columns.len();
        let hyper = config.initial_hyperparameters(d)?;
        let gp = OnlineGp::new(
            hyper.clone(),
            d,
            channels,
            config.window,
            FitOptions::standardised(),
        )?;
        let worker = match config.refit {
            RefitMode::Background => Some(Worker::spawn(config.optimiser)?),
            _ => None,
        };
        // The pairs' targets and the `W + 1` samples an increment feature
        // vector spans.
        let capacity = config.window + config.lags + config.train_lag + 2;
        let workspace = gp.workspace();
        let noise = gp.observation_noise();
        Ok(OnlineGpPredictor {
            channels,
            hyper,
            state: GpState {
                history: History::new(channels, capacity),
                gp,
                pairs: VecDeque::with_capacity(config.window + 1),
                first_seq: None,
                scale: Normalisation {
                    mean: vec![0.0; columns.len()],
                    std: vec![1.0; columns.len()],
                },
                noise,
                since_refit: 0,
                scaled: false,
            },
            workspace,
            features: vec![0.0; d],
            target_row: vec![0.0; channels],
            columns,
            config,
            worker,
            refit_in_flight: false,
            refits: 0,
            epoch: 0,
            prepared_epoch: None,
            prepared_mean: vec![0.0; channels],
            prepared_variance: vec![0.0; channels],
        })
    }

    /// The current hyperparameters.
    pub fn hyperparameters(&self) -> &Hyperparameters {
        &self.hyper
    }

    /// The configuration.
    pub fn config(&self) -> &GpConfig {
        &self.config
    }

    /// Refits applied so far.
    pub fn refits(&self) -> usize {
        self.refits
    }

    /// The GP over the current window (inputs are standardised features).
    pub fn gp(&self) -> &OnlineGp {
        &self.state.gp
    }

    /// The feature standardisation per selected channel, `(mean, std)`:
    /// feature = (value − mean) / std, frozen between refits.
    pub fn feature_standardisation(&self) -> (&[f64], &[f64]) {
        (&self.state.scale.mean, &self.state.scale.std)
    }

    /// Schema columns the features use, in feature order.
    pub fn input_columns(&self) -> &[usize] {
        &self.columns
    }

    /// Target sequence numbers of the pairs in the window, oldest first.
    pub fn pair_targets(&self) -> impl Iterator<Item = u64> + '_ {
        self.state.pairs.iter().map(|(seq, _)| *seq)
    }

    /// The posterior at the newest `W` samples, noise added to the variance.
    fn posterior_of_next(
        &mut self,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let have = self.state.pairs.len();
        let span = self.span();
        if have < self.config.min_pairs || self.state.history.len() < span {
            return Err(PredictError::NotEnoughHistory {
                predictor: "online GP",
                needed: self.config.min_pairs.max(span),
                have: have.min(self.state.history.len()),
            });
        }
        let shape = self.shape();
        let h = &self.state.history;
        Self::features_into(
            h,
            &self.columns,
            &self.state.scale,
            shape,
            h.len() - 1,
            &mut self.features,
        );
        self.state
            .gp
            .predict_one_into(&self.features, &mut self.workspace, mean, variance)?;
        if self.config.target == GpTarget::Increment {
            for (m, last) in mean.iter_mut().zip(h.row(h.len() - 1)) {
                *m += last;
            }
        }
        for (v, noise) in variance.iter_mut().zip(&self.state.noise) {
            *v += noise;
        }
        Ok(())
    }

    fn append(&mut self, seq: u64, values: &[f64], provisional: bool) {
        self.epoch += 1;
        if self.state.first_seq.is_none() {
            self.state.first_seq = Some(seq);
        }
        self.state.history.push(seq, values, provisional);
        self.state.since_refit += 1;
        if self.admit_pair().is_err() {
            // The kernel matrix with this pair is not positive definite even
            // with the largest jitter: the window does without it. A full
            // window evicted its oldest pair first.
            while self.state.pairs.len() > self.state.gp.len() {
                self.state.pairs.pop_front();
            }
        }
    }
}

impl Predictor for OnlineGpPredictor {
    fn id(&self) -> PredictorId {
        PredictorId::Gp
    }

    fn channels(&self) -> usize {
        self.channels
    }

    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.state.history.check_values(seq, values)?;
        self.state.history.check_next(seq)?;
        self.append(seq, values, false);
        self.maybe_refit()
    }

    fn predict_next(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let n = self.channels;
        check_outputs(mean, variance, n)?;
        self.state.history.check_next(seq)?;
        if self.prepared_epoch == Some(self.epoch) {
            mean[..n].copy_from_slice(&self.prepared_mean);
            variance[..n].copy_from_slice(&self.prepared_variance);
        } else {
            self.posterior_of_next(&mut mean[..n], &mut variance[..n])?;
        }
        self.append(seq, &mean[..n], true);
        Ok(())
    }

    /// Computes the next prediction now, so that `predict_next` copies it
    /// until the window, the history or the hyperparameters change.
    fn prepare(&mut self) -> Result<(), PredictError> {
        if self.prepared_epoch == Some(self.epoch) {
            return Ok(());
        }
        // Out of `self` while the posterior borrows it; no allocation.
        let mut mean = std::mem::take(&mut self.prepared_mean);
        let mut variance = std::mem::take(&mut self.prepared_variance);
        let result = self.posterior_of_next(&mut mean, &mut variance);
        (self.prepared_mean, self.prepared_variance) = (mean, variance);
        result?;
        self.prepared_epoch = Some(self.epoch);
        Ok(())
    }

    fn forecast(
        &mut self,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let n = self.channels;
        check_outputs(mean, variance, steps * n)?;
        let saved = self.state.clone();
        let first = self.state.history.next_seq().unwrap_or(0);
        let result = forecast_by_steps(first, steps, n, mean, variance, |seq, m, v| {
            self.predict_next(seq, m, v)
        });
        self.state = saved;
        // The state is the one before, but its epoch was passed: move on
        // rather than restore it (a prepared prediction is recomputed).
        self.epoch += 1;
        result
    }

    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.state.history.check_values(seq, values)?;
        self.epoch += 1;
        let saved = self.state.history.clone();
        if self.state.history.correct(seq, values)? == Corrected::Forgotten {
            return Ok(());
        }
        let lags = self.span() as u64;
        let mut target_of = None;
        let mut in_features = false;
        for &(target, id) in &self.state.pairs {
            if target == seq {
                target_of = Some(id);
            } else if target > seq && target <= seq + lags {
                in_features = true;
            }
        }
        // A pair in the window always has its rows in the history; were one
        // ever missing, the rebuild below recomputes the window from what is.
        let target_of = target_of.map(|id| (id, self.pair_index(&self.state, seq)));
        let result = if in_features || matches!(target_of, Some((_, None))) {
            let (hyper, scale) = (self.hyper.clone(), self.state.scale.clone());
            self.rebuild(hyper, scale)
        } else if let Some((id, Some(index))) = target_of {
            // The pair's target row changed (its features did not).
            Self::target_into(
                &self.state.history,
                self.config.target,
                index,
                &mut self.target_row,
            );
            self.state
                .gp
                .replace_target(id, &self.target_row)
                .map_err(PredictError::from)
        } else {
            Ok(())
        };
        if result.is_err() {
            self.state.history = saved;
        }
        result
    }

    fn reset(&mut self) {
        self.epoch += 1;
        self.state.history.clear();
        self.state.pairs.clear();
        self.state.first_seq = None;
        self.state.since_refit = 0;
        self.state.scaled = false;
        // The same hyperparameters validated at construction or by a refit,
        // so a fresh empty window cannot fail; keep the old one if it did.
        if let Ok(gp) = OnlineGp::new(
            self.hyper.clone(),
            self.features.len(),
            self.channels,
            self.config.window,
            FitOptions::standardised(),
        ) {
            self.state.gp = gp;
        }
    }
}
