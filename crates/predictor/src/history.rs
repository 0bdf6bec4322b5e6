use tactile_signal::MAX_SEQUENCE;

use crate::error::PredictError;

/// What `History::correct` did with a late sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Corrected {
    /// The provisional value at this chronological index was replaced.
    At(usize),
    /// The sample is older than the history keeps; nothing changed.
    Forgotten,
}

/// The most recent samples of one side, oldest first, in a fixed ring so
/// that appending never allocates.
///
/// Invariant: the samples are consecutive in sequence number; the newest
/// has `next_seq - 1`. Each is real (observed or corrected) or provisional
/// (a prediction standing in for a missing sample).
#[derive(Debug, Clone)]
pub(crate) struct History {
    channels: usize,
    capacity: usize,
    data: Vec<f64>,
    provisional: Vec<bool>,
    start: usize,
    len: usize,
    next_seq: Option<u64>,
    /// Sequence number of the newest real sample, kept even after it leaves the ring.
    last_real: Option<u64>,
}

impl History {
    pub(crate) fn new(channels: usize, capacity: usize) -> History {
        let capacity = capacity.max(1);
        History {
            channels,
            capacity,
            data: vec![0.0; channels * capacity],
            provisional: vec![false; capacity],
            start: 0,
            len: 0,
            next_seq: None,
            last_real: None,
        }
    }

    pub(crate) fn channels(&self) -> usize {
        self.channels
    }

    pub(crate) fn capacity(&self) -> usize {
        self.capacity
    }

    pub(crate) fn len(&self) -> usize {
        self.len
    }

    pub(crate) fn next_seq(&self) -> Option<u64> {
        self.next_seq
    }

    /// Sequence number of the sample at chronological index `index`.
    pub(crate) fn seq_at(&self, index: usize) -> u64 {
        debug_assert!(index < self.len);
        // `next_seq` is set whenever `len > 0`.
        self.next_seq.unwrap_or(0) - (self.len - index) as u64
    }

    pub(crate) fn clear(&mut self) {
        self.start = 0;
        self.len = 0;
        self.next_seq = None;
        self.last_real = None;
    }

    /// Checks that `values` is one finite sample of this side.
    pub(crate) fn check_values(&self, seq: u64, values: &[f64]) -> Result<(), PredictError> {
        check_sample(self.channels, seq, values)
    }

    /// Checks that `seq` is the sample right after the history (and one a
    /// sample can carry, so that the one after it is a number too).
    pub(crate) fn check_next(&self, seq: u64) -> Result<(), PredictError> {
        if seq > MAX_SEQUENCE {
            return Err(PredictError::SequenceTooLarge {
                seq,
                max: MAX_SEQUENCE,
            });
        }
        match self.next_seq {
            None => Ok(()),
            Some(expected) if seq == expected => Ok(()),
            Some(expected) if seq > expected => Err(PredictError::SequenceGap {
                expected,
                found: seq,
            }),
            Some(expected) => Err(PredictError::StaleSequence {
                expected,
                found: seq,
            }),
        }
    }

    /// Appends sample `seq`; the caller has checked it with `check_next`.
    pub(crate) fn push(&mut self, seq: u64, values: &[f64], provisional: bool) {
        let slot = if self.len < self.capacity {
            self.len += 1;
            (self.start + self.len - 1) % self.capacity
        } else {
            let slot = self.start;
            self.start = (self.start + 1) % self.capacity;
            slot
        };
        self.data[slot * self.channels..(slot + 1) * self.channels].copy_from_slice(values);
        self.provisional[slot] = provisional;
        self.next_seq = Some(seq + 1);
        if !provisional {
            self.last_real = Some(seq);
        }
    }

    /// Sample at chronological index `index` (0 is the oldest kept).
    pub(crate) fn row(&self, index: usize) -> &[f64] {
        let slot = (self.start + index) % self.capacity;
        &self.data[slot * self.channels..(slot + 1) * self.channels]
    }

    pub(crate) fn is_provisional(&self, index: usize) -> bool {
        self.provisional[(self.start + index) % self.capacity]
    }

    /// Number of provisional samples since the newest real one (which may
    /// have left the ring).
    pub(crate) fn provisional_tail(&self) -> u64 {
        match (self.next_seq, self.last_real) {
            (Some(next), Some(real)) => next - 1 - real,
            (Some(_), None) => self.len as u64,
            _ => 0,
        }
    }

    /// Replaces the provisional sample `seq` by its true value.
    pub(crate) fn correct(&mut self, seq: u64, values: &[f64]) -> Result<Corrected, PredictError> {
        let next = match self.next_seq {
            Some(next) if seq < next => next,
            next => {
                return Err(PredictError::CorrectionAhead {
                    seq,
                    next: next.unwrap_or(0),
                });
            }
        };
        let age = (next - seq) as usize;
        if age > self.len {
            return Ok(Corrected::Forgotten);
        }
        let index = self.len - age;
        if !self.is_provisional(index) {
            return Err(PredictError::NotProvisional { seq });
        }
        let slot = (self.start + index) % self.capacity;
        self.data[slot * self.channels..(slot + 1) * self.channels].copy_from_slice(values);
        self.provisional[slot] = false;
        if self.last_real.is_none_or(|real| real < seq) {
            self.last_real = Some(seq);
        }
        Ok(Corrected::At(index))
    }

    /// Mean squared innovation per channel of a random walk of order `order`
    /// (1: first differences, the residual of a hold; 2: second differences,
    /// the residual of a linear extrapolation), over the newest `window`
    /// residuals whose samples are all real. `None` when there is none.
    pub(crate) fn innovation_variance(
        &self,
        order: usize,
        window: usize,
        out: &mut [f64],
    ) -> Option<usize> {
        out.iter_mut().for_each(|v| *v = 0.0);
        let mut count = 0;
        let mut end = self.len;
        while end > order && count < window {
            let first = end - 1 - order;
            if (first..end).all(|i| !self.is_provisional(i)) {
                let (a, b, c) = (
                    self.row(end - 1),
                    self.row(end - 2),
                    (order == 2).then(|| self.row(end - 3)),
                );
                for ch in 0..self.channels {
                    let residual = match c {
                        Some(c) => a[ch] - 2.0 * b[ch] + c[ch],
                        None => a[ch] - b[ch],
                    };
                    out[ch] += residual * residual;
                }
                count += 1;
            }
            end -= 1;
        }
        if count == 0 {
            return None;
        }
        out.iter_mut().for_each(|v| *v /= count as f64);
        Some(count)
    }
}

/// Checks that `values` is one finite sample of `channels` channels.
pub(crate) fn check_sample(channels: usize, seq: u64, values: &[f64]) -> Result<(), PredictError> {
    if values.len() != channels {
        return Err(PredictError::ChannelCount {
            expected: channels,
            found: values.len(),
        });
    }
    if let Some((channel, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(PredictError::NonFinite {
            seq,
            channel,
            value,
        });
    }
    Ok(())
}

/// Checks the `mean` and `variance` buffers of a call that writes `needed` values each.
pub(crate) fn check_outputs(
    mean: &[f64],
    variance: &[f64],
    needed: usize,
) -> Result<(), PredictError> {
    check_buffer("mean", mean, needed)?;
    check_buffer("variance", variance, needed)
}

/// Checks that an output buffer holds at least `needed` values.
pub(crate) fn check_buffer(
    buffer: &'static str,
    slice: &[f64],
    needed: usize,
) -> Result<(), PredictError> {
    if slice.len() < needed {
        return Err(PredictError::BufferTooSmall {
            buffer,
            needed,
            found: slice.len(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_keeps_the_newest_samples_in_order() {
        let mut h = History::new(2, 3);
        for seq in 10..15 {
            h.push(seq, &[seq as f64, -(seq as f64)], false);
        }
        assert_eq!(h.len(), 3);
        assert_eq!(h.row(0), &[12.0, -12.0]);
        assert_eq!(h.row(2), &[14.0, -14.0]);
        assert_eq!(h.seq_at(0), 12);
        assert_eq!(h.next_seq(), Some(15));
    }

    #[test]
    fn correction_replaces_only_provisional_samples() {
        let mut h = History::new(1, 4);
        h.push(0, &[0.0], false);
        h.push(1, &[1.5], true);
        h.push(2, &[2.5], true);
        assert_eq!(h.provisional_tail(), 2);
        assert_eq!(h.correct(1, &[1.0]).unwrap(), Corrected::At(1));
        assert_eq!(h.provisional_tail(), 1);
        assert!(matches!(
            h.correct(0, &[0.0]),
            Err(PredictError::NotProvisional { seq: 0 })
        ));
        assert!(matches!(
            h.correct(3, &[0.0]),
            Err(PredictError::CorrectionAhead { seq: 3, next: 3 })
        ));
        for seq in 3..10 {
            h.push(seq, &[seq as f64], true);
        }
        assert_eq!(h.correct(2, &[2.0]).unwrap(), Corrected::Forgotten);
    }

    #[test]
    fn innovation_variance_skips_residuals_touching_provisional_samples() {
        let mut h = History::new(1, 8);
        for (seq, v) in [0.0, 1.0, 3.0, 100.0, 4.0].into_iter().enumerate() {
            h.push(seq as u64, &[v], seq == 3);
        }
        let mut out = [0.0];
        // Real first differences: 1 - 0 and 3 - 1 (those through sample 3 are skipped).
        assert_eq!(h.innovation_variance(1, 10, &mut out), Some(2));
        assert!((out[0] - 2.5).abs() < 1e-15);
    }
}
