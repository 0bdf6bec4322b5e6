//! The hyperparameter refit: the feature standardisation recomputed from
//! the history, the marginal likelihood re-optimised on the window, inline
//! or on a worker thread.

use std::sync::mpsc;
use std::thread::JoinHandle;

use tactile_gp::{FitOptions, GpError, GpRegressor, Hyperparameters, MatRef, OptimiseOptions};
use tactile_signal::Normalisation;

use super::OnlineGpPredictor;
use super::config::{GpTarget, RefitMode, config_error};
use crate::error::{BuildError, PredictError};

/// A copy of the window with the standardisation it is to be refitted
/// under: features `x` (`rows × d`, row-major), targets `y` (`rows × p`).
struct RefitJob {
    x: Vec<f64>,
    y: Vec<f64>,
    rows: usize,
    d: usize,
    p: usize,
    start: Hyperparameters,
    scale: Normalisation,
}

/// What a refit found, with the standardisation it was computed under.
struct RefitResult {
    hyper: Result<Hyperparameters, GpError>,
    scale: Normalisation,
}

impl RefitJob {
    /// Maximises the marginal likelihood from `start` (warm start).
    fn run(self, options: &OptimiseOptions) -> RefitResult {
        let x = MatRef::from_row_major_slice(&self.x, self.rows, self.d);
        let y = MatRef::from_row_major_slice(&self.y, self.rows, self.p);
        let hyper = GpRegressor::new(self.start, FitOptions::standardised())
            .optimise(x, y, options)
            .map(|(fitted, _)| fitted.hyperparameters().clone());
        RefitResult {
            hyper,
            scale: self.scale,
        }
    }
}

/// The refit thread of [`RefitMode::Background`].
pub(super) struct Worker {
    jobs: mpsc::Sender<RefitJob>,
    results: mpsc::Receiver<RefitResult>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    pub(super) fn spawn(options: OptimiseOptions) -> Result<Worker, BuildError> {
        let (jobs, job_rx) = mpsc::channel::<RefitJob>();
        let (result_tx, results) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("gp-refit".into())
            .spawn(move || {
                for job in job_rx {
                    if result_tx.send(job.run(&options)).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| config_error("refit", format!("cannot start the refit thread: {e}")))?;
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

impl OnlineGpPredictor {
    /// Mean and standard deviation per selected channel over the history
    /// of what the features hold (samples, or their increments).
    fn history_scale(&self) -> Normalisation {
        let h = &self.state.history;
        let increments = self.config.target == GpTarget::Increment;
        let first = usize::from(increments).min(h.len());
        let value = |i: usize, c: usize| {
            if increments {
                h.row(i)[c] - h.row(i - 1)[c]
            } else {
                h.row(i)[c]
            }
        };
        let n = (h.len() - first).max(1) as f64;
        let mut mean = vec![0.0; self.columns.len()];
        let mut var = vec![0.0; self.columns.len()];
        for i in first..h.len() {
            for (j, &c) in self.columns.iter().enumerate() {
                mean[j] += value(i, c) / n;
            }
        }
        for i in first..h.len() {
            for (j, &c) in self.columns.iter().enumerate() {
                let e = value(i, c) - mean[j];
                var[j] += e * e / n;
            }
        }
        // A constant channel carries no information; any positive scale keeps
        // its features at zero without dividing by zero.
        let std = var
            .iter()
            .map(|v| if v.sqrt() > 1e-12 { v.sqrt() } else { 1.0 })
            .collect();
        Normalisation { mean, std }
    }

    /// The window's features recomputed with `scale`, row-major, and targets.
    fn window_with_scale(&self, scale: &Normalisation) -> (Vec<f64>, Vec<f64>, usize) {
        let d = self.features.len();
        let mut x = Vec::with_capacity(self.state.pairs.len() * d);
        let mut y = Vec::with_capacity(self.state.pairs.len() * self.channels);
        let mut row = vec![0.0; d];
        let mut target = vec![0.0; self.channels];
        let shape = self.shape();
        let mut rows = 0;
        for &(seq, _) in &self.state.pairs {
            if let Some(index) = self.pair_index(&self.state, seq) {
                Self::features_into(
                    &self.state.history,
                    &self.columns,
                    scale,
                    shape,
                    index - 1,
                    &mut row,
                );
                x.extend_from_slice(&row);
                Self::target_into(&self.state.history, self.config.target, index, &mut target);
                y.extend_from_slice(&target);
                rows += 1;
            }
        }
        (x, y, rows)
    }

    /// Rebuilds the window with a refit's result; a failed optimisation
    /// keeps the current hyperparameters.
    fn apply_refit(&mut self, result: RefitResult) -> Result<(), PredictError> {
        if let Ok(hyper) = result.hyper {
            self.rebuild(hyper, result.scale)?;
            self.refits += 1;
        }
        Ok(())
    }

    /// Starts (or, inline, runs) a refit when one is due; applies a finished one.
    pub(super) fn maybe_refit(&mut self) -> Result<(), PredictError> {
        if !self.state.scaled && self.state.pairs.len() >= self.config.min_pairs {
            // The first standardisation from the stream, with the initial
            // hyperparameters: one O(n³) rebuild of a window of `min-pairs`.
            self.state.scaled = true;
            let scale = self.history_scale();
            self.rebuild(self.hyper.clone(), scale)?;
        }
        if let Some(worker) = &self.worker
            && let Ok(result) = worker.results.try_recv()
        {
            self.refit_in_flight = false;
            self.apply_refit(result)?;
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
                Ok(())
            }
            None => {
                let result = job.run(&self.config.optimiser);
                self.apply_refit(result)
            }
        }
    }
}
