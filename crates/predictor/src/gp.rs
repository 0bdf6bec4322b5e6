use std::collections::VecDeque;
use std::sync::mpsc;
use std::thread::JoinHandle;

use serde::{Deserialize, Serialize};
use tactile_gp::{
    FitOptions, GpError, GpRegressor, Hyperparameters, Kernel, MatRef, OnlineGp, OptimiseOptions,
    PredictWorkspace, SampleId,
};
use tactile_signal::PredictorId;

use crate::error::PredictError;
use crate::history::{Corrected, History, check_outputs};
use crate::predict::{Predictor, forecast_by_steps};

/// Where the hyperparameter refit runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RefitMode {
    /// On a worker thread: `observe` hands it a copy of the window and, on a
    /// later call, applies the result (one O(n³) refactorisation); no call
    /// waits for the optimiser. The gateway's mode.
    #[default]
    Background,
    /// Inside the `observe` that triggers it: deterministic, for tests and
    /// offline evaluation; that call costs the whole optimisation.
    Inline,
    /// Never: the initial hyperparameters are kept.
    Off,
}

/// Configuration of an [`OnlineGpPredictor`] (serde, kebab-case).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct GpConfig {
    /// Training pairs kept (the paper's sliding window), `n`.
    pub window: usize,
    /// Past samples per feature vector, `W`.
    pub lags: usize,
    /// Columns of the schema the features use (all when empty).
    pub input_channels: Vec<usize>,
    /// Samples between hyperparameter refits (the paper's 10).
    pub refit_every: usize,
    /// Where the refit runs.
    pub refit: RefitMode,
    /// The optimiser's bounds and budget per refit (warm-started from the
    /// current hyperparameters; `max-iterations` bounds its cost).
    pub optimiser: OptimiseOptions,
    /// Covariance family (isotropic: one length scale on standardised features).
    pub kernel: Kernel,
    /// Initial length scale, in standard deviations of a feature.
    pub length_scale: f64,
    /// Initial signal variance (targets are standardised).
    pub signal_variance: f64,
    /// Initial noise variance (targets are standardised).
    pub noise_variance: f64,
    /// Samples a pair waits before it enters the window, so that late
    /// corrections up to this lateness touch no pair already in it (see
    /// [`OnlineGpPredictor`]).
    pub train_lag: usize,
    /// Pairs needed before the first prediction.
    pub min_pairs: usize,
}

impl Default for GpConfig {
    fn default() -> Self {
        GpConfig {
            window: 100,
            lags: 10,
            input_channels: Vec::new(),
            refit_every: 10,
            refit: RefitMode::Background,
            optimiser: OptimiseOptions {
                restarts: 0,
                max_iterations: 30,
                ..OptimiseOptions::default()
            },
            kernel: Kernel::SquaredExponential,
            length_scale: 3.0,
            signal_variance: 1.0,
            noise_variance: 1e-4,
            train_lag: 10,
            min_pairs: 10,
        }
    }
}

/// The standardisation of each selected channel inside feature vectors,
/// frozen between refits.
#[derive(Debug, Clone, PartialEq)]
struct FeatureScale {
    mean: Vec<f64>,
    std: Vec<f64>,
}

/// A window copy sent to the refit worker, and what it sends back.
struct RefitJob {
    x: Vec<f64>,
    y: Vec<f64>,
    rows: usize,
    d: usize,
    p: usize,
    start: Hyperparameters,
    scale: FeatureScale,
}

struct RefitResult {
    hyper: Result<Hyperparameters, GpError>,
    scale: FeatureScale,
}

struct Worker {
    jobs: mpsc::Sender<RefitJob>,
    results: mpsc::Receiver<RefitResult>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    fn spawn(options: OptimiseOptions) -> Result<Worker, PredictError> {
        let (jobs, job_rx) = mpsc::channel::<RefitJob>();
        let (result_tx, results) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("gp-refit".into())
            .spawn(move || {
                for job in job_rx {
                    let x = MatRef::from_row_major_slice(&job.x, job.rows, job.d);
                    let y = MatRef::from_row_major_slice(&job.y, job.rows, job.p);
                    let hyper = GpRegressor::new(job.start, FitOptions::standardised())
                        .optimise(x, y, &options)
                        .map(|(fitted, _)| fitted.hyperparameters().clone());
                    let sent = result_tx.send(RefitResult {
                        hyper,
                        scale: job.scale,
                    });
                    if sent.is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| PredictError::Config {
                field: "refit".into(),
                message: format!("cannot start the refit thread: {e}"),
            })?;
        Ok(Worker {
            jobs,
            results,
            handle: Some(handle),
        })
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Closing the job channel ends the worker's loop after its current job.
        let (closed, _) = mpsc::channel();
        self.jobs = closed;
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}

/// The state a forecast saves and restores.
#[derive(Clone)]
struct GpState {
    history: History,
    gp: OnlineGp,
    /// Target sequence number and handle of each pair in the window, oldest first.
    pairs: VecDeque<(u64, SampleId)>,
    /// Sequence number of the first sample since reset.
    first_seq: Option<u64>,
    scale: FeatureScale,
    noise: Vec<f64>,
    since_refit: usize,
}

/// The paper's online GP: features are the last `W` samples of the selected
/// channels (standardised, flattened oldest first), targets the next sample
/// of every channel (standardised per output by the GP).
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

fn config_error(field: &str, message: impl Into<String>) -> PredictError {
    PredictError::Config {
        field: field.into(),
        message: message.into(),
    }
}

impl OnlineGpPredictor {
    /// A predictor for a side with `channels` channels.
    pub fn new(channels: usize, config: GpConfig) -> Result<OnlineGpPredictor, PredictError> {
        if channels == 0 {
            return Err(config_error("channels", "at least one channel is needed"));
        }
        for (field, value) in [
            ("window", config.window),
            ("lags", config.lags),
            ("refit-every", config.refit_every),
            ("min-pairs", config.min_pairs),
        ] {
            if value == 0 {
                return Err(config_error(field, "must be at least 1"));
            }
        }
        if config.min_pairs > config.window {
            return Err(config_error(
                "min-pairs",
                format!("{} exceeds window = {}", config.min_pairs, config.window),
            ));
        }
        let columns: Vec<usize> = if config.input_channels.is_empty() {
            (0..channels).collect()
        } else {
            config.input_channels.clone()
        };
        for (i, &c) in columns.iter().enumerate() {
            if c >= channels {
                return Err(config_error(
                    &format!("input-channels[{i}]"),
                    format!("column {c} is out of range for {channels} channels"),
                ));
            }
            if columns[..i].contains(&c) {
                return Err(config_error(
                    &format!("input-channels[{i}]"),
                    format!("column {c} is listed twice"),
                ));
            }
        }
        let d = config.lags * columns.len();
        let hyper = Hyperparameters::isotropic(
            config.kernel,
            config.signal_variance,
            config.length_scale,
            config.noise_variance,
        );
        hyper
            .check(d)
            .map_err(|e| config_error("kernel", e.to_string()))?;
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
        let capacity = config.window + config.lags + config.train_lag + 1;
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
                scale: FeatureScale {
                    mean: vec![0.0; columns.len()],
                    std: vec![1.0; columns.len()],
                },
                noise,
                since_refit: 0,
            },
            workspace,
            features: vec![0.0; d],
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

    /// Feature vector (standardised) of the `W` samples ending at history
    /// index `end` (inclusive), into `out`.
    fn features_into(
        history: &History,
        columns: &[usize],
        scale: &FeatureScale,
        lags: usize,
        end: usize,
        out: &mut [f64],
    ) {
        let start = end + 1 - lags;
        for (k, i) in (start..=end).enumerate() {
            let row = history.row(i);
            for (j, &c) in columns.iter().enumerate() {
                out[k * columns.len() + j] = (row[c] - scale.mean[j]) / scale.std[j];
            }
        }
    }

    /// The feature vector of the newest `W` samples of `history`, with this
    /// predictor's standardisation (for comparing against a batch fit).
    pub fn features_of_latest(&self) -> Option<Vec<f64>> {
        let h = &self.state.history;
        (h.len() >= self.config.lags).then(|| {
            let mut out = vec![0.0; self.features.len()];
            Self::features_into(
                h,
                &self.columns,
                &self.state.scale,
                self.config.lags,
                h.len() - 1,
                &mut out,
            );
            out
        })
    }

    /// History index of the target of pair `seq`, if its features are all in the history.
    fn pair_index(&self, state: &GpState, seq: u64) -> Option<usize> {
        let h = &state.history;
        let first_kept = h.seq_at(0);
        let first = state.first_seq?.max(first_kept);
        (seq >= first + self.config.lags as u64 && seq < h.next_seq()?)
            .then(|| (seq - first_kept) as usize)
    }

    /// Pushes the pair that became old enough when the newest sample arrived.
    fn admit_pair(&mut self) -> Result<(), PredictError> {
        let Some(next) = self.state.history.next_seq() else {
            return Ok(());
        };
        let newest = next - 1;
        let Some(target) = newest.checked_sub(self.config.train_lag as u64) else {
            return Ok(());
        };
        let Some(index) = self.pair_index(&self.state, target) else {
            return Ok(());
        };
        let state = &mut self.state;
        Self::features_into(
            &state.history,
            &self.columns,
            &state.scale,
            self.config.lags,
            index - 1,
            &mut self.features,
        );
        let id = state.gp.push(&self.features, state.history.row(index))?;
        if state.pairs.len() == self.config.window {
            state.pairs.pop_front();
        }
        state.pairs.push_back((target, id));
        Ok(())
    }

    /// Rebuilds the window from the history with `hyper` and `scale` (O(n³)).
    fn rebuild(&mut self, hyper: Hyperparameters, scale: FeatureScale) -> Result<(), PredictError> {
        self.epoch += 1;
        let d = self.features.len();
        let mut gp = OnlineGp::new(
            hyper.clone(),
            d,
            self.channels,
            self.config.window,
            FitOptions::standardised(),
        )?;
        let mut pairs = VecDeque::with_capacity(self.config.window + 1);
        let mut x = vec![0.0; d];
        for &(seq, _) in &self.state.pairs {
            let Some(index) = self.pair_index(&self.state, seq) else {
                continue;
            };
            Self::features_into(
                &self.state.history,
                &self.columns,
                &scale,
                self.config.lags,
                index - 1,
                &mut x,
            );
            let id = gp.push(&x, self.state.history.row(index))?;
            pairs.push_back((seq, id));
        }
        // Resolves the target standardisation from the window and refactorises.
        gp.set_hyperparameters(hyper.clone())?;
        self.state.noise = gp.observation_noise();
        self.state.gp = gp;
        self.state.pairs = pairs;
        self.state.scale = scale;
        self.hyper = hyper;
        Ok(())
    }

    /// Mean and standard deviation per selected channel over the history.
    fn history_scale(&self) -> FeatureScale {
        let h = &self.state.history;
        let n = h.len().max(1) as f64;
        let mut mean = vec![0.0; self.columns.len()];
        let mut var = vec![0.0; self.columns.len()];
        for i in 0..h.len() {
            for (j, &c) in self.columns.iter().enumerate() {
                mean[j] += h.row(i)[c] / n;
            }
        }
        for i in 0..h.len() {
            for (j, &c) in self.columns.iter().enumerate() {
                let e = h.row(i)[c] - mean[j];
                var[j] += e * e / n;
            }
        }
        // A constant channel carries no information; any positive scale keeps
        // its features at zero without dividing by zero.
        let std = var
            .iter()
            .map(|v| if v.sqrt() > 1e-12 { v.sqrt() } else { 1.0 })
            .collect();
        FeatureScale { mean, std }
    }

    /// The window's features recomputed with `scale`, row-major, and targets.
    fn window_with_scale(&self, scale: &FeatureScale) -> (Vec<f64>, Vec<f64>, usize) {
        let d = self.features.len();
        let mut x = Vec::with_capacity(self.state.pairs.len() * d);
        let mut y = Vec::with_capacity(self.state.pairs.len() * self.channels);
        let mut row = vec![0.0; d];
        let mut rows = 0;
        for &(seq, _) in &self.state.pairs {
            if let Some(index) = self.pair_index(&self.state, seq) {
                Self::features_into(
                    &self.state.history,
                    &self.columns,
                    scale,
                    self.config.lags,
                    index - 1,
                    &mut row,
                );
                x.extend_from_slice(&row);
                y.extend_from_slice(self.state.history.row(index));
                rows += 1;
            }
        }
        (x, y, rows)
    }

    /// Starts (or, inline, runs) a refit when one is due; applies a finished one.
    fn maybe_refit(&mut self) -> Result<(), PredictError> {
        if let Some(worker) = &self.worker
            && let Ok(result) = worker.results.try_recv()
        {
            self.refit_in_flight = false;
            // A failed optimisation keeps the current hyperparameters.
            if let Ok(hyper) = result.hyper {
                self.rebuild(hyper, result.scale)?;
                self.refits += 1;
            }
        }
        if self.config.refit == RefitMode::Off
            || self.state.since_refit < self.config.refit_every
            || self.state.pairs.len() < self.config.min_pairs
            || self.refit_in_flight
        {
            return Ok(());
        }
        self.state.since_refit = 0;
        let scale = self.history_scale();
        let (x, y, rows) = self.window_with_scale(&scale);
        let job = RefitJob {
            x,
            y,
            rows,
            d: self.features.len(),
            p: self.channels,
            start: self.hyper.clone(),
            scale,
        };
        match &self.worker {
            Some(worker) => {
                self.refit_in_flight = worker.jobs.send(job).is_ok();
            }
            None => {
                let xm = MatRef::from_row_major_slice(&job.x, job.rows, job.d);
                let ym = MatRef::from_row_major_slice(&job.y, job.rows, job.p);
                let optimised = GpRegressor::new(job.start, FitOptions::standardised()).optimise(
                    xm,
                    ym,
                    &self.config.optimiser,
                );
                if let Ok((fitted, _)) = optimised {
                    self.rebuild(fitted.hyperparameters().clone(), job.scale)?;
                    self.refits += 1;
                }
            }
        }
        Ok(())
    }

    /// The posterior at the newest `W` samples, noise added to the variance.
    fn posterior_of_next(
        &mut self,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let have = self.state.pairs.len();
        if have < self.config.min_pairs || self.state.history.len() < self.config.lags {
            return Err(PredictError::NotEnoughHistory {
                predictor: "online GP",
                needed: self.config.min_pairs.max(self.config.lags),
                have: have.min(self.state.history.len()),
            });
        }
        let h = &self.state.history;
        Self::features_into(
            h,
            &self.columns,
            &self.state.scale,
            self.config.lags,
            h.len() - 1,
            &mut self.features,
        );
        self.state
            .gp
            .predict_one_into(&self.features, &mut self.workspace, mean, variance)?;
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
        let lags = self.config.lags as u64;
        let mut target_of = None;
        let mut in_features = false;
        for &(target, id) in &self.state.pairs {
            if target == seq {
                target_of = Some(id);
            } else if target > seq && target <= seq + lags {
                in_features = true;
            }
        }
        let result = if in_features {
            let (hyper, scale) = (self.hyper.clone(), self.state.scale.clone());
            self.rebuild(hyper, scale)
        } else if let Some(id) = target_of {
            self.state
                .gp
                .replace_target(id, values)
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
