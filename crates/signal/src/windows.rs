use std::ops::Range;

use crate::trace::Trace;

/// Fractions of a chronological train/validation/test split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitFractions {
    /// Share of rows for training (0.70 in the paper's protocol).
    pub train: f64,
    /// Share for validation (0.15); the test split takes the rest.
    pub validation: f64,
}

impl Default for SplitFractions {
    fn default() -> Self {
        SplitFractions {
            train: 0.70,
            validation: 0.15,
        }
    }
}

/// Row ranges of a chronological split: `train` precedes `validation`
/// precedes `test`, contiguous, covering all rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Training rows.
    pub train: Range<usize>,
    /// Validation rows.
    pub validation: Range<usize>,
    /// Test rows.
    pub test: Range<usize>,
}

impl Split {
    /// Splits `rows` chronologically: `train = [0, floor(n·f_train))`,
    /// `validation = [.., floor(n·(f_train + f_validation)))`, `test` the rest.
    pub fn chronological(rows: usize, fractions: SplitFractions) -> Result<Split, WindowError> {
        let SplitFractions { train, validation } = fractions;
        let valid = |f: f64| f.is_finite() && (0.0..=1.0).contains(&f);
        if !(valid(train) && valid(validation) && train + validation <= 1.0 + 1e-12) {
            return Err(WindowError::BadFractions { train, validation });
        }
        let a = ((rows as f64 * train).floor() as usize).min(rows);
        let b = ((rows as f64 * (train + validation)).floor() as usize).clamp(a, rows);
        Ok(Split {
            train: 0..a,
            validation: a..b,
            test: b..rows,
        })
    }
}

/// Per-channel affine normalisation `z = (x − mean) / std`, fitted on the
/// training rows only. A channel whose training std is below `1e-12` (e.g. a
/// force that is zero throughout) gets std 1, so it maps to `x − mean`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalisation {
    /// Training mean per channel.
    pub mean: Vec<f64>,
    /// Training standard deviation per channel (population, divisor n).
    pub std: Vec<f64>,
}

impl Normalisation {
    /// Fits on `rows` of `trace` (normally [`Split::train`]).
    pub fn fit(trace: &Trace, rows: Range<usize>) -> Result<Normalisation, WindowError> {
        check_range(trace, &rows)?;
        if rows.is_empty() {
            return Err(WindowError::EmptyRange);
        }
        let c = trace.channels();
        let n = rows.len() as f64;
        let mut mean = vec![0.0; c];
        for i in rows.clone() {
            for (m, v) in mean.iter_mut().zip(trace.row(i)) {
                *m += v;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n);
        let mut var = vec![0.0; c];
        for i in rows {
            for ((s, v), m) in var.iter_mut().zip(trace.row(i)).zip(&mean) {
                *s += (v - m) * (v - m);
            }
        }
        let std = var
            .into_iter()
            .map(|s| {
                let sd = (s / n).sqrt();
                if sd < 1e-12 { 1.0 } else { sd }
            })
            .collect();
        Ok(Normalisation { mean, std })
    }

    /// Normalises one row in place (all channels of the trace, schema order).
    pub fn apply(&self, row: &mut [f64]) {
        for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = (*v - m) / s;
        }
    }

    /// Undoes [`Normalisation::apply`] on one row in place.
    pub fn invert(&self, row: &mut [f64]) {
        for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = *v * s + m;
        }
    }

    /// Maps a variance in normalised units back to data units (`σ² · std²`).
    pub fn invert_variance(&self, variance: &mut [f64]) {
        for (v, s) in variance.iter_mut().zip(&self.std) {
            *v *= s * s;
        }
    }
}

/// Shape of supervised windows: the last `history` rows of the `inputs`
/// channels predict the next `horizon` rows of all channels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WindowSpec {
    /// W: rows of history (10 in the paper).
    pub history: usize,
    /// H: rows to predict (10 in the paper's evaluation, 1 for next-sample).
    pub horizon: usize,
    /// Input channel indices, schema order, no repeats (an SFV subset).
    pub inputs: Vec<usize>,
    /// Rows between the starts of consecutive windows.
    pub stride: usize,
}

impl WindowSpec {
    /// All channels of a `channels`-channel trace as inputs, stride 1.
    pub fn all_channels(channels: usize, history: usize, horizon: usize) -> WindowSpec {
        WindowSpec {
            history,
            horizon,
            inputs: (0..channels).collect(),
            stride: 1,
        }
    }

    fn check(&self, channels: usize) -> Result<(), WindowError> {
        if self.history == 0 || self.horizon == 0 || self.stride == 0 {
            return Err(WindowError::ZeroSize);
        }
        if self.inputs.is_empty() {
            return Err(WindowError::NoInputs);
        }
        let mut seen = vec![false; channels];
        for &c in &self.inputs {
            if c >= channels || seen[c] {
                return Err(WindowError::BadInput {
                    channel: c,
                    channels,
                });
            }
            seen[c] = true;
        }
        Ok(())
    }
}

/// Supervised windows cut from one range of rows.
///
/// Window `k` starts at row `s_k = range.start + k·stride`; its input is rows
/// `s_k .. s_k + W` of the input channels, flattened row-major (`W × |inputs|`);
/// its target is rows `s_k + W .. s_k + W + H` of all channels (`H × C`). Every
/// window lies wholly inside the range, so splits never leak into each other.
#[derive(Debug, Clone, PartialEq)]
pub struct Windows {
    /// The shape.
    pub spec: WindowSpec,
    /// Channels per target row.
    pub channels: usize,
    /// `len() × W × |inputs|` values.
    pub inputs: Vec<f64>,
    /// `len() × H × C` values.
    pub targets: Vec<f64>,
    /// Row of the first target of each window.
    pub target_rows: Vec<usize>,
}

impl Windows {
    /// Number of windows.
    pub fn len(&self) -> usize {
        self.target_rows.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.target_rows.is_empty()
    }

    /// Values per input window (`W × |inputs|`).
    pub fn input_width(&self) -> usize {
        self.spec.history * self.spec.inputs.len()
    }

    /// Values per target window (`H × C`).
    pub fn target_width(&self) -> usize {
        self.spec.horizon * self.channels
    }

    /// Input of window `k`.
    pub fn input(&self, k: usize) -> &[f64] {
        let w = self.input_width();
        &self.inputs[k * w..(k + 1) * w]
    }

    /// Target of window `k`.
    pub fn target(&self, k: usize) -> &[f64] {
        let w = self.target_width();
        &self.targets[k * w..(k + 1) * w]
    }
}

fn check_range(trace: &Trace, rows: &Range<usize>) -> Result<(), WindowError> {
    if rows.start > rows.end || rows.end > trace.len() {
        return Err(WindowError::RangeOutOfBounds {
            start: rows.start,
            end: rows.end,
            len: trace.len(),
        });
    }
    Ok(())
}

/// Cuts windows from `rows` of `trace`, normalising every value with
/// `normalisation` when given. A range shorter than `W + H` yields none.
pub fn windows(
    trace: &Trace,
    rows: Range<usize>,
    spec: &WindowSpec,
    normalisation: Option<&Normalisation>,
) -> Result<Windows, WindowError> {
    let c = trace.channels();
    spec.check(c)?;
    check_range(trace, &rows)?;
    if let Some(n) = normalisation
        && (n.mean.len() != c || n.std.len() != c)
    {
        return Err(WindowError::NormalisationChannels {
            found: n.mean.len(),
            expected: c,
        });
    }
    let span = spec.history + spec.horizon;
    let count = if rows.len() >= span {
        (rows.len() - span) / spec.stride + 1
    } else {
        0
    };
    let mut out = Windows {
        spec: spec.clone(),
        channels: c,
        inputs: Vec::with_capacity(count * spec.history * spec.inputs.len()),
        targets: Vec::with_capacity(count * spec.horizon * c),
        target_rows: Vec::with_capacity(count),
    };
    let mut row = vec![0.0; c];
    let load = |i: usize, row: &mut [f64]| {
        row.copy_from_slice(trace.row(i));
        if let Some(n) = normalisation {
            n.apply(row);
        }
    };
    for k in 0..count {
        let s = rows.start + k * spec.stride;
        for i in s..s + spec.history {
            load(i, &mut row);
            out.inputs.extend(spec.inputs.iter().map(|&ch| row[ch]));
        }
        for i in s + spec.history..s + span {
            load(i, &mut row);
            out.targets.extend_from_slice(&row);
        }
        out.target_rows.push(s + spec.history);
    }
    Ok(out)
}

/// [`windows`] with none spanning a gap: `gaps` are rows (ascending, as
/// [`ReceivedTrace::gaps`](crate::ReceivedTrace::gaps)) whose predecessor is
/// not the previous sample, so a window that holds row `g - 1` and row `g`
/// joins two stretches that never met. Returns the windows that lie wholly
/// between gaps and how many of the gap-free stride grid were dropped.
pub fn windows_between_gaps(
    trace: &Trace,
    rows: Range<usize>,
    spec: &WindowSpec,
    normalisation: Option<&Normalisation>,
    gaps: &[usize],
) -> Result<(Windows, usize), WindowError> {
    let all = windows(trace, rows, spec, normalisation)?;
    if gaps.is_empty() {
        return Ok((all, 0));
    }
    let span = spec.history + spec.horizon;
    let (iw, tw) = (all.input_width(), all.target_width());
    let mut kept = Windows {
        spec: all.spec.clone(),
        channels: all.channels,
        inputs: Vec::with_capacity(all.inputs.len()),
        targets: Vec::with_capacity(all.targets.len()),
        target_rows: Vec::with_capacity(all.len()),
    };
    for (k, &target_row) in all.target_rows.iter().enumerate() {
        let start = target_row - spec.history;
        // A gap at `start` only cuts it from rows before the window.
        let first = gaps.partition_point(|&g| g <= start);
        if gaps.get(first).is_some_and(|&g| g < start + span) {
            continue;
        }
        kept.inputs
            .extend_from_slice(&all.inputs[k * iw..(k + 1) * iw]);
        kept.targets
            .extend_from_slice(&all.targets[k * tw..(k + 1) * tw]);
        kept.target_rows.push(target_row);
    }
    let dropped = all.len() - kept.len();
    Ok((kept, dropped))
}

/// The paper's supervised data set: chronological split, normalisation from
/// the training split, and windows of each split.
#[derive(Debug, Clone, PartialEq)]
pub struct SupervisedData {
    /// The row ranges.
    pub split: Split,
    /// Fitted on `split.train`.
    pub normalisation: Normalisation,
    /// Windows of the training rows.
    pub train: Windows,
    /// Windows of the validation rows.
    pub validation: Windows,
    /// Windows of the test rows.
    pub test: Windows,
}

impl SupervisedData {
    /// Splits `trace`, fits the normalisation on the training rows, and cuts
    /// normalised windows from each split.
    pub fn new(
        trace: &Trace,
        spec: &WindowSpec,
        fractions: SplitFractions,
    ) -> Result<SupervisedData, WindowError> {
        let split = Split::chronological(trace.len(), fractions)?;
        let normalisation = Normalisation::fit(trace, split.train.clone())?;
        let cut = |r: &Range<usize>| windows(trace, r.clone(), spec, Some(&normalisation));
        Ok(SupervisedData {
            train: cut(&split.train)?,
            validation: cut(&split.validation)?,
            test: cut(&split.test)?,
            split,
            normalisation,
        })
    }
}

/// Why windows could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WindowError {
    /// Split fractions are not in [0, 1] or sum past 1.
    #[error(
        "split fractions train {train}, validation {validation} must lie in [0, 1] and sum to at most 1"
    )]
    BadFractions {
        /// Training share.
        train: f64,
        /// Validation share.
        validation: f64,
    },
    /// A row range exceeds the trace.
    #[error("rows {start}..{end} out of range for a trace of {len} rows")]
    RangeOutOfBounds {
        /// Range start.
        start: usize,
        /// Range end.
        end: usize,
        /// Rows in the trace.
        len: usize,
    },
    /// Normalisation needs at least one row.
    #[error("cannot fit a normalisation on zero rows")]
    EmptyRange,
    /// History, horizon or stride is zero.
    #[error("window history, horizon and stride must be at least 1")]
    ZeroSize,
    /// The input subset is empty.
    #[error("a window needs at least one input channel")]
    NoInputs,
    /// An input channel is out of range or repeated.
    #[error("input channel {channel} is out of range (0..{channels}) or repeated")]
    BadInput {
        /// The index.
        channel: usize,
        /// Channels in the trace.
        channels: usize,
    },
    /// The normalisation was fitted on a different channel count.
    #[error("normalisation has {found} channels, the trace {expected}")]
    NormalisationChannels {
        /// Channels in the normalisation.
        found: usize,
        /// Channels in the trace.
        expected: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_window_spans_a_gap_and_the_dropped_are_counted() {
        let schema = crate::Schema::one_dof(crate::Side::Robot);
        let data: Vec<f64> = (0..30).flat_map(|i| [i as f64, 0.0, 0.0]).collect();
        let trace = Trace::new(schema, 1000.0, 0, data).unwrap();
        let spec = WindowSpec::all_channels(3, 3, 2);
        let (w, dropped) = windows_between_gaps(&trace, 0..30, &spec, None, &[10, 20]).unwrap();
        let all = windows(&trace, 0..30, &spec, None).unwrap();
        assert_eq!(all.len(), w.len() + dropped);
        for k in 0..w.len() {
            let start = w.target_rows[k] - 3;
            assert!(
                [10, 20].iter().all(|&g| g <= start || g >= start + 5),
                "window at {start} spans a gap"
            );
            assert_eq!(w.input(k)[0], start as f64);
        }
        // Starts 6..=9 and 16..=19 span a gap: 8 of the 26 windows.
        assert_eq!(dropped, 8);
    }
}
