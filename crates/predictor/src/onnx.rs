use std::collections::VecDeque;
use std::path::Path;

use tactile_plan::StaticState;
use tactile_signal::{PredictorId, Schema};
use tract_onnx::prelude::*;

use crate::bundle::{Architecture, Bundle, BundleNormalisation, Engine, LstmShape, Ports};
use crate::error::{BuildError, InferenceFault, PredictError, tract_message};
use crate::history::{Corrected, History, check_outputs};
use crate::predict::{Predictor, forecast_by_steps};

/// Samples an LSTM predictor keeps to replay after a late correction.
pub const LSTM_REPLAY: usize = 32;

/// LSTM state after a step: `h` of every layer, then `c` (`2 x layers x
/// hidden` values). Shared, so copying the predictor's progress around a
/// forecast copies pointers.
pub(crate) type LstmState = Arc<[f32]>;

/// Why a network run failed: the fault the per-sample path reports, or the
/// engine's own error, which only the golden replay at load spells out.
#[derive(Debug)]
pub(crate) enum NetworkFailure {
    /// Detected here, around the engine.
    Fault(InferenceFault),
    /// tract's plan refused to run.
    Tract(TractError),
    /// The static plan refused to run.
    StaticPlan(tactile_plan::RunError),
}

impl NetworkFailure {
    fn fault(&self) -> InferenceFault {
        match self {
            NetworkFailure::Fault(fault) => *fault,
            NetworkFailure::Tract(_) | NetworkFailure::StaticPlan(_) => InferenceFault::Run,
        }
    }
}

impl std::fmt::Display for NetworkFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NetworkFailure::Fault(fault) => fault.fmt(f),
            NetworkFailure::Tract(error) => f.write_str(&tract_message(error)),
            NetworkFailure::StaticPlan(error) => error.fmt(f),
        }
    }
}

impl From<InferenceFault> for NetworkFailure {
    fn from(fault: InferenceFault) -> Self {
        NetworkFailure::Fault(fault)
    }
}

/// What runs the network.
enum Runner {
    /// The static plan: inputs are written into, and outputs read from, its arena.
    StaticPlan(StaticState),
    /// tract's plan: inputs staged here and wrapped in tensors per run.
    Tract(Box<TractRunner>),
}

struct TractRunner {
    state: TypedSimpleState,
    shapes: Vec<Vec<usize>>,
    staged: Vec<Vec<f32>>,
    outputs: TVec<TValue>,
}

impl Runner {
    fn input_mut(&mut self, port: usize) -> &mut [f32] {
        match self {
            Runner::StaticPlan(state) => state.input_mut(port),
            Runner::Tract(tract) => &mut tract.staged[port],
        }
    }

    fn run(&mut self) -> Result<(), NetworkFailure> {
        match self {
            Runner::StaticPlan(state) => state.run().map_err(NetworkFailure::StaticPlan),
            Runner::Tract(tract) => {
                let TractRunner {
                    state,
                    shapes,
                    staged,
                    outputs,
                } = &mut **tract;
                let inputs = shapes
                    .iter()
                    .zip(staged.iter())
                    .map(|(shape, data)| Tensor::from_shape(shape, data).map(TValue::from))
                    .collect::<TractResult<TVec<TValue>>>()
                    .map_err(NetworkFailure::Tract)?;
                *outputs = state.run(inputs).map_err(NetworkFailure::Tract)?;
                Ok(())
            }
        }
    }

    fn output(&self, port: usize) -> Result<&[f32], InferenceFault> {
        match self {
            Runner::StaticPlan(state) => Ok(state.output(port)),
            Runner::Tract(tract) => tract
                .outputs
                .get(port)
                .and_then(|value| value.as_plain_ram())
                .and_then(|tensor| tensor.as_slice::<f32>().ok())
                .ok_or(InferenceFault::Output { port }),
        }
    }
}

/// The network of a bundle on one engine, with its reusable buffers: the
/// part of the hot path that runs the graph.
///
/// On the static engine nothing allocates per run: inputs are written into
/// the plan's arena and outputs read from it. On tract's plan each run
/// allocates its input tensors and tract allocates every intermediate.
pub(crate) struct Network {
    runner: Runner,
    engine: Engine,
    ports: Ports,
    lstm: Option<LstmShape>,
    zero_state: LstmState,
    normalisation: BundleNormalisation,
    horizon: usize,
    n_out: usize,
}

impl std::fmt::Debug for Network {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Network")
            .field("engine", &self.engine)
            .field("lstm", &self.lstm)
            .finish_non_exhaustive()
    }
}

impl Network {
    /// The network on `engine`; the error says why it cannot run there.
    pub(crate) fn new(bundle: &Bundle, engine: Engine) -> Result<Network, String> {
        let m = bundle.metadata();
        let plans = &bundle.plans;
        let runner = match engine {
            Engine::StaticPlan => match &plans.static_plan {
                Ok(plan) => Runner::StaticPlan(plan.spawn()),
                Err(why) => return Err(format!("no static plan: {why}")),
            },
            Engine::Tract => Runner::Tract(Box::new(TractRunner {
                state: plans.tract.spawn().map_err(|e| tract_message(&e))?,
                shapes: plans.input_shapes.clone(),
                staged: plans
                    .input_shapes
                    .iter()
                    .map(|s| vec![0.0; s.iter().product()])
                    .collect(),
                outputs: TVec::new(),
            })),
        };
        let state_len = m.lstm.map_or(0, |s| 2 * s.layers * s.hidden);
        Ok(Network {
            runner,
            engine,
            ports: bundle.ports,
            lstm: m.lstm,
            zero_state: vec![0.0; state_len].into(),
            normalisation: m.normalisation.clone(),
            horizon: m.horizon,
            n_out: m.output_channels.len(),
        })
    }

    /// Writes the normalised `rows` (selecting `columns` of each) into the input.
    fn fill<'a>(
        &mut self,
        mut rows: impl Iterator<Item = &'a [f64]>,
        columns: &[usize],
    ) -> Result<(), InferenceFault> {
        let slice = self.runner.input_mut(self.ports.input);
        let n_in = columns.len();
        let expected = slice.len() / n_in.max(1);
        let input = &self.normalisation.input;
        let mut written = 0;
        while let Some(row) = rows.next() {
            let Some(dst) = slice.get_mut(written * n_in..(written + 1) * n_in) else {
                return Err(InferenceFault::InputRows {
                    expected,
                    found: written + 1 + rows.count(),
                });
            };
            for ((d, &c), (m, s)) in dst
                .iter_mut()
                .zip(columns)
                .zip(input.mean.iter().zip(&input.std))
            {
                *d = ((row[c] - m) / s) as f32;
            }
            written += 1;
        }
        if written * n_in != slice.len() {
            return Err(InferenceFault::InputRows {
                expected,
                found: written,
            });
        }
        Ok(())
    }

    /// De-normalises the outputs (output channel order, `horizon × n_out`).
    fn read_outputs(&self, mean: &mut [f64], variance: &mut [f64]) -> Result<(), InferenceFault> {
        let mu = self.runner.output(self.ports.mean)?;
        let log_var = self.runner.output(self.ports.log_var)?;
        let len = self.horizon * self.n_out;
        if mu.len() != len || log_var.len() != len {
            return Err(InferenceFault::OutputLength {
                expected: len,
                found: mu.len().min(log_var.len()),
            });
        }
        let output = &self.normalisation.output;
        let (om, os) = (&output.mean, &output.std);
        for k in 0..len {
            let c = k % self.n_out;
            mean[k] = om[c] + os[c] * f64::from(mu[k]);
            variance[k] = os[c] * os[c] * f64::from(log_var[k]).exp();
        }
        Ok(())
    }

    /// Runs a window network on `rows` (full rows, `columns` selected).
    fn run_window<'a>(
        &mut self,
        rows: impl Iterator<Item = &'a [f64]>,
        columns: &[usize],
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), NetworkFailure> {
        self.fill(rows, columns)?;
        self.runner.run()?;
        Ok(self.read_outputs(mean, variance)?)
    }

    /// Feeds one sample to the LSTM from state `from`; returns the new state.
    fn step(
        &mut self,
        row: &[f64],
        columns: &[usize],
        from: &[f32],
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<LstmState, NetworkFailure> {
        self.fill(std::iter::once(row), columns)?;
        let p = self.ports;
        let (h, c) = from.split_at(from.len() / 2);
        self.runner.input_mut(p.h0).copy_from_slice(h);
        self.runner.input_mut(p.c0).copy_from_slice(c);
        self.runner.run()?;
        self.read_outputs(mean, variance)?;
        let (h, c) = (self.runner.output(p.h1)?, self.runner.output(p.c1)?);
        Ok(h.iter().chain(c).copied().collect())
    }

    /// Runs raw input rows (already in input channel order) the way the
    /// golden cases are defined: one window, or LSTM steps from the zero state.
    pub(crate) fn run_rows<'a>(
        &mut self,
        rows: impl ExactSizeIterator<Item = &'a [f64]>,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), NetworkFailure> {
        let columns: Vec<usize> = (0..self.normalisation.input.mean.len()).collect();
        if self.lstm.is_none() {
            return self.run_window(rows, &columns, mean, variance);
        }
        let mut state = Arc::clone(&self.zero_state);
        for row in rows {
            state = self.step(row, &columns, &state, mean, variance)?;
        }
        Ok(())
    }
}

/// The forecast a network made from the history ending at sample `seq`:
/// `horizon` rows in schema order.
#[derive(Debug, Clone)]
struct Anchor {
    seq: u64,
    mean: Vec<f64>,
    variance: Vec<f64>,
}

/// LSTM state after feeding one sample, and how many provisional samples
/// ended the history then.
#[derive(Debug, Clone)]
struct Checkpoint {
    state: LstmState,
    tail: u64,
}

/// Everything that changes as samples arrive; cloned and restored around a
/// forecast, which therefore equals consecutive `predict_next` calls.
#[derive(Debug, Clone)]
struct Progress {
    history: History,
    anchor: Option<Anchor>,
    /// LSTM only: state after each history sample, plus the one before the
    /// oldest; front is the oldest.
    checkpoints: VecDeque<Checkpoint>,
    /// LSTM only: sequence number of the sample `checkpoints[0]` follows.
    first_checkpoint_seq: u64,
}

/// A network from a model bundle behind the [`Predictor`] interface.
///
/// Predictions follow the evaluation protocol: the network forecasts
/// `horizon` samples from the history ending at an *anchor*, the newest real
/// sample; the `k`-th provisional sample after it is row `k` of that
/// forecast (mean and variance straight from the network). Once `horizon`
/// provisional samples have been used, the newest provisional sample
/// becomes the anchor and the network forecasts again from a history that
/// includes its own predictions.
///
/// FC and ResNet run on the window of the `window` samples ending at the
/// anchor, when a prediction needs it. The LSTM is streaming: every sample,
/// real or provisional, is fed once as it enters the history, carrying `h`
/// and `c`; its output at the anchor is the forecast. A late correction
/// restores the state saved before the corrected sample and replays the
/// history after it (at most [`LSTM_REPLAY`] steps), so the state always
/// equals the network run from the zero state over the corrected history.
/// (The LSTM was trained on windows from the zero state; carried over a long
/// stream its state is whatever the network makes of the whole stream.)
///
/// **Allocation on the hot path.** On the static plan (the default engine,
/// [`Bundle::engine`]) a network run writes its input into, and reads its
/// outputs from, the plan's preallocated arena and allocates nothing; the
/// LSTM allocates one shared state vector per step (its checkpoint). On
/// tract's plan each run allocates its input tensors and tract every
/// intermediate. Between runs of a window network, `predict_next` copies a
/// row and allocates nothing. `forecast` and `correct` copy the
/// predictor's state (history, forecast, LSTM checkpoints, which are
/// shared pointers) so that they can restore it.
#[derive(Debug)]
pub struct OnnxPredictor {
    id: PredictorId,
    architecture: Architecture,
    network: Network,
    input_columns: Vec<usize>,
    output_columns: Vec<usize>,
    channels: usize,
    window: usize,
    horizon: usize,
    progress: Progress,
    first_seq: Option<u64>,
    out_mean: Vec<f64>,
    out_variance: Vec<f64>,
}

impl OnnxPredictor {
    /// Loads and validates the bundle in `dir` ([`Bundle::load`]) for `schema`.
    pub fn load(dir: impl AsRef<Path>, schema: &Schema) -> Result<OnnxPredictor, BuildError> {
        OnnxPredictor::new(&Bundle::load(dir, schema)?)
    }

    /// A predictor running `bundle`'s network on its default engine ([`Bundle::engine`]).
    pub fn new(bundle: &Bundle) -> Result<OnnxPredictor, BuildError> {
        OnnxPredictor::with_engine(bundle, bundle.engine())
    }

    /// A predictor running `bundle`'s network on `engine`; an error if the
    /// bundle cannot run there ([`Bundle::runs_on`]).
    pub fn with_engine(bundle: &Bundle, engine: Engine) -> Result<OnnxPredictor, BuildError> {
        let m = bundle.metadata();
        let network = Network::new(bundle, engine)
            .map_err(|message| BuildError::Engine { engine, message })?;
        let channels = bundle.output_columns().len();
        let capacity = match m.architecture {
            Architecture::Lstm => LSTM_REPLAY.max(m.horizon),
            _ => m.window + m.horizon,
        };
        let id = match m.architecture {
            Architecture::Fc => PredictorId::Fc,
            Architecture::Resnet => PredictorId::ResNet,
            Architecture::Lstm => PredictorId::Lstm,
        };
        let out_len = m.horizon * channels;
        Ok(OnnxPredictor {
            id,
            architecture: m.architecture,
            network,
            input_columns: bundle.input_columns().to_vec(),
            output_columns: bundle.output_columns().to_vec(),
            channels,
            window: m.window,
            horizon: m.horizon,
            progress: Progress {
                history: History::new(channels, capacity),
                anchor: None,
                checkpoints: VecDeque::with_capacity(capacity + 1),
                first_checkpoint_seq: 0,
            },
            first_seq: None,
            out_mean: vec![0.0; out_len],
            out_variance: vec![0.0; out_len],
        })
    }

    /// The engine running the network.
    pub fn engine(&self) -> Engine {
        self.network.engine
    }

    /// Samples per forecast the network makes.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Past samples the window network sees (1 for the LSTM).
    pub fn window(&self) -> usize {
        self.window
    }

    fn inference(&self, fault: InferenceFault) -> PredictError {
        PredictError::Inference {
            engine: self.network.engine,
            fault,
        }
    }

    /// Copies the network's output-order forecast into an anchor in schema order.
    fn store_anchor(&mut self, seq: u64) {
        let (n, h) = (self.channels, self.horizon);
        let anchor = self.progress.anchor.get_or_insert_with(|| Anchor {
            seq,
            mean: vec![0.0; n * h],
            variance: vec![0.0; n * h],
        });
        anchor.seq = seq;
        for step in 0..h {
            for (j, &col) in self.output_columns.iter().enumerate() {
                anchor.mean[step * n + col] = self.out_mean[step * n + j];
                anchor.variance[step * n + col] = self.out_variance[step * n + j];
            }
        }
    }

    /// LSTM: feeds sample `seq` (about to enter the history, followed by
    /// `tail` provisional samples counting itself) from the newest state;
    /// returns the state, the forecast left in `out_*`.
    fn feed(&mut self, seq: u64, values: &[f64]) -> Result<LstmState, PredictError> {
        let from = match self.progress.checkpoints.back() {
            Some(last) => Arc::clone(&last.state),
            None => {
                self.progress.first_checkpoint_seq = seq;
                Arc::clone(&self.network.zero_state)
            }
        };
        self.network
            .step(
                values,
                &self.input_columns,
                &from,
                &mut self.out_mean,
                &mut self.out_variance,
            )
            .map_err(|failure| self.inference(failure.fault()))
    }

    /// LSTM: saves the state after sample `seq` and, when it is an anchor, its forecast.
    fn checkpoint(&mut self, seq: u64, state: LstmState, tail: u64) {
        let checkpoints = &mut self.progress.checkpoints;
        checkpoints.push_back(Checkpoint { state, tail });
        // One more than the history: the state before its oldest sample.
        while checkpoints.len() > self.progress.history.capacity() + 1 {
            checkpoints.pop_front();
            self.progress.first_checkpoint_seq += 1;
        }
        if tail.is_multiple_of(self.horizon as u64) {
            self.store_anchor(seq);
        }
    }

    /// Makes sure the anchor for the next sample is computed; returns the
    /// row of its forecast the next sample is.
    fn prepare_anchor(&mut self) -> Result<usize, PredictError> {
        let history = &self.progress.history;
        let have = history.len();
        let tail = history.provisional_tail();
        let row = (tail % self.horizon as u64) as usize;
        let needed = row + self.window;
        if have < needed || have == 0 {
            return Err(PredictError::NotEnoughHistory {
                predictor: "ONNX network",
                needed,
                have,
            });
        }
        let anchor_index = have - 1 - row;
        let anchor_seq = history.seq_at(anchor_index);
        if self
            .progress
            .anchor
            .as_ref()
            .is_some_and(|a| a.seq == anchor_seq)
        {
            return Ok(row);
        }
        if self.architecture == Architecture::Lstm {
            // Anchors are stored as they are fed; one can only be missing
            // after its forecast was invalidated, which a replay restores.
            return Err(self.inference(InferenceFault::MissingForecast { seq: anchor_seq }));
        }
        let start = anchor_index + 1 - self.window;
        let history = &self.progress.history;
        self.network
            .run_window(
                (start..=anchor_index).map(|i| history.row(i)),
                &self.input_columns,
                &mut self.out_mean,
                &mut self.out_variance,
            )
            .map_err(|failure| self.inference(failure.fault()))?;
        self.store_anchor(anchor_seq);
        Ok(row)
    }

    /// LSTM: recomputes the states after a corrected history index.
    fn replay_from(&mut self, index: usize) -> Result<(), PredictError> {
        let seq = self.progress.history.seq_at(index);
        // Keep the checkpoints of the samples before `index`, which the
        // correction does not touch.
        let keep = (seq - self.progress.first_checkpoint_seq) as usize;
        let keep = keep.min(self.progress.checkpoints.len());
        self.progress.checkpoints.truncate(keep);
        if keep == 0 && Some(seq) != self.first_seq {
            // No state saved before the corrected sample (capacity covers
            // the whole history plus one, so this needs a corrupted ledger).
            return Err(self.inference(InferenceFault::MissingState { seq }));
        }
        if keep == 0 {
            self.progress.first_checkpoint_seq = seq;
        }
        self.progress.anchor = None;
        let len = self.progress.history.len();
        let mut tail = self.progress.checkpoints.back().map_or(0, |c| c.tail);
        for i in index..len {
            let (seq, provisional) = (
                self.progress.history.seq_at(i),
                self.progress.history.is_provisional(i),
            );
            tail = if provisional { tail + 1 } else { 0 };
            let values = self.progress.history.row(i).to_vec();
            let state = self.feed(seq, &values)?;
            self.checkpoint(seq, state, tail);
        }
        Ok(())
    }

    fn append(&mut self, seq: u64, values: &[f64], provisional: bool) -> Result<(), PredictError> {
        if self.architecture == Architecture::Lstm {
            // Run the network before touching the history, so a failure changes nothing.
            let tail = if provisional {
                self.progress.history.provisional_tail() + 1
            } else {
                0
            };
            let state = self.feed(seq, values)?;
            self.progress.history.push(seq, values, provisional);
            self.checkpoint(seq, state, tail);
        } else {
            self.progress.history.push(seq, values, provisional);
            if !provisional {
                // A new real sample is the next anchor; the old forecast is stale.
                self.progress.anchor = None;
            }
        }
        if self.first_seq.is_none() {
            self.first_seq = Some(seq);
        }
        Ok(())
    }
}

impl Predictor for OnnxPredictor {
    fn id(&self) -> PredictorId {
        self.id
    }

    fn channels(&self) -> usize {
        self.channels
    }

    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.progress.history.check_values(seq, values)?;
        self.progress.history.check_next(seq)?;
        self.append(seq, values, false)
    }

    fn predict_next(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let n = self.channels;
        check_outputs(mean, variance, n)?;
        self.progress.history.check_next(seq)?;
        let row = self.prepare_anchor()?;
        let anchor = self.progress.anchor.as_ref().ok_or_else(|| {
            // The anchor is the sample `row + 1` before `seq`.
            self.inference(InferenceFault::MissingForecast {
                seq: seq - 1 - row as u64,
            })
        })?;
        mean[..n].copy_from_slice(&anchor.mean[row * n..(row + 1) * n]);
        variance[..n].copy_from_slice(&anchor.variance[row * n..(row + 1) * n]);
        self.append(seq, &mean[..n], true)
    }

    fn forecast(
        &mut self,
        steps: usize,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        let n = self.channels;
        check_outputs(mean, variance, steps * n)?;
        let saved = self.progress.clone();
        let first_seq = self.first_seq;
        let next = self.progress.history.next_seq().unwrap_or(0);
        let result = forecast_by_steps(next, steps, n, mean, variance, |seq, m, v| {
            self.predict_next(seq, m, v)
        });
        self.progress = saved;
        self.first_seq = first_seq;
        result
    }

    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.progress.history.check_values(seq, values)?;
        let saved = self.progress.clone();
        match self.progress.history.correct(seq, values)? {
            Corrected::Forgotten => Ok(()),
            Corrected::At(index) => {
                if self.architecture != Architecture::Lstm {
                    self.progress.anchor = None;
                    return Ok(());
                }
                let result = self.replay_from(index);
                if result.is_err() {
                    self.progress = saved;
                }
                result
            }
        }
    }

    fn prepare(&mut self) -> Result<(), PredictError> {
        // Window networks run here, once per anchor; the LSTM's forecast
        // is already stored as each sample is fed.
        if self.architecture.is_windowed() {
            self.prepare_anchor()?;
        }
        Ok(())
    }

    fn reset(&mut self) {
        self.progress.history.clear();
        self.progress.anchor = None;
        self.progress.checkpoints.clear();
        self.first_seq = None;
    }
}
