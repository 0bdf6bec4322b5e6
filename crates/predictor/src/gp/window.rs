//! The sliding window of training pairs: feature vectors built from the
//! history, pairs admitted `train-lag` samples after their target, the
//! window rebuilt when the standardisation or the hyperparameters change.

use std::collections::VecDeque;

use tactile_gp::{FitOptions, Hyperparameters, OnlineGp};
use tactile_signal::Normalisation;

use super::{GpState, GpTarget, OnlineGpPredictor};
use crate::error::PredictError;
use crate::history::History;

impl OnlineGpPredictor {
    /// Feature vector (standardised) of the `W` samples ending at history
    /// index `end` (inclusive), into `out`: the samples themselves for
    /// [`GpTarget::Level`], their `W` increments (so `W + 1` samples) for
    /// [`GpTarget::Increment`].
    pub(super) fn features_into(
        history: &History,
        columns: &[usize],
        scale: &Normalisation,
        (lags, target): (usize, GpTarget),
        end: usize,
        out: &mut [f64],
    ) {
        let start = end + 1 - lags;
        for (k, i) in (start..=end).enumerate() {
            let row = history.row(i);
            for (j, &c) in columns.iter().enumerate() {
                let x = match target {
                    GpTarget::Level => row[c],
                    GpTarget::Increment => row[c] - history.row(i - 1)[c],
                };
                out[k * columns.len() + j] = (x - scale.mean[j]) / scale.std[j];
            }
        }
    }

    /// Samples one feature vector spans.
    pub(super) fn span(&self) -> usize {
        self.config.lags + usize::from(self.config.target == GpTarget::Increment)
    }

    /// The lag count and target mode `features_into` takes.
    pub(super) fn shape(&self) -> (usize, GpTarget) {
        (self.config.lags, self.config.target)
    }

    /// The target row of the pair whose target is at history index `index`
    /// (at least 1: a pair's features precede it), into `out`.
    pub(super) fn target_into(history: &History, target: GpTarget, index: usize, out: &mut [f64]) {
        let row = history.row(index);
        match target {
            GpTarget::Level => out.copy_from_slice(row),
            GpTarget::Increment => {
                for ((o, x), prev) in out.iter_mut().zip(row).zip(history.row(index - 1)) {
                    *o = x - prev;
                }
            }
        }
    }

    /// The feature vector of the newest `W` samples of `history`, with this
    /// predictor's standardisation (for comparing against a batch fit).
    pub fn features_of_latest(&self) -> Option<Vec<f64>> {
        let (h, shape) = (&self.state.history, self.shape());
        (h.len() >= self.span()).then(|| {
            let mut out = vec![0.0; self.features.len()];
            Self::features_into(
                h,
                &self.columns,
                &self.state.scale,
                shape,
                h.len() - 1,
                &mut out,
            );
            out
        })
    }

    /// History index of the target of pair `seq`, if its features are all in the history.
    pub(super) fn pair_index(&self, state: &GpState, seq: u64) -> Option<usize> {
        let h = &state.history;
        let first_kept = h.seq_at(0);
        let first = state.first_seq?.max(first_kept);
        (seq >= first + self.span() as u64 && seq < h.next_seq()?)
            .then(|| (seq - first_kept) as usize)
    }

    /// Pushes the pair that became old enough when the newest sample arrived.
    pub(super) fn admit_pair(&mut self) -> Result<(), PredictError> {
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
        let shape = self.shape();
        let state = &mut self.state;
        Self::features_into(
            &state.history,
            &self.columns,
            &state.scale,
            shape,
            index - 1,
            &mut self.features,
        );
        Self::target_into(
            &state.history,
            self.config.target,
            index,
            &mut self.target_row,
        );
        let id = state.gp.push(&self.features, &self.target_row)?;
        if state.pairs.len() == self.config.window {
            state.pairs.pop_front();
        }
        state.pairs.push_back((target, id));
        Ok(())
    }

    /// Rebuilds the window from the history with `hyper` and `scale` (O(n³)).
    pub(super) fn rebuild(
        &mut self,
        hyper: Hyperparameters,
        scale: Normalisation,
    ) -> Result<(), PredictError> {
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
        let mut y = vec![0.0; self.channels];
        let shape = self.shape();
        for &(seq, _) in &self.state.pairs {
            let Some(index) = self.pair_index(&self.state, seq) else {
                continue;
            };
            Self::features_into(
                &self.state.history,
                &self.columns,
                &scale,
                shape,
                index - 1,
                &mut x,
            );
            Self::target_into(&self.state.history, self.config.target, index, &mut y);
            let id = gp.push(&x, &y)?;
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
}
