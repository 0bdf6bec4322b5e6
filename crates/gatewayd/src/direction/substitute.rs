//! Substitutes: the prediction at a missed deadline, the safety hold, and
//! the final safe sample of a lost stream.

use tactile_predictor::{PredictError, check_prediction};
use tactile_signal::{MAX_CHANNELS, PredictorId, Sample, SampleFlags};

use super::safety::{Hold, Prediction};
use super::score_window::OutStatus;
use super::{Direction, DirectionEvent, DirectionSink, Session, schedule};

impl Direction {
    /// Publishes the final safe sample of a lost stream and ends the session.
    pub(super) fn end_stream(&mut self, now_ns: u64, sink: &mut impl DirectionSink) {
        let Some(s) = self.session.take() else { return };
        let seq = s.next_out;
        let hold = s.hold.unwrap_or(Hold {
            start_sequence: seq,
            values: self.last_output.unwrap_or([0.0; MAX_CHANNELS]),
        });
        let values = hold.safe_state(&self.velocity_channels, &self.force_channels);
        let mut out = self.held_sample(&s, seq, &values);
        out.flags |= SampleFlags::DECAYED.bits();
        self.emit(now_ns, &mut out, sink);
        self.metrics.counters.held += 1;
        self.metrics.counters.substituted += 1;
        self.pending.clear();
        sink.event(now_ns, DirectionEvent::StreamLost { last_sequence: seq });
    }

    /// Asks the predictor for `seq` and classifies the answer; non-finite
    /// outputs (a chain member's that fell through, or the predictor's own)
    /// are counted by which output was not finite.
    fn predict(&mut self, seq: u64) -> Prediction {
        let n = self.channels;
        let before = self.predictor.output_rejections();
        let late_before = self.predictor.late_predictions();
        let result = self
            .predictor
            .predict_next(seq, &mut self.mean[..n], &mut self.variance[..n]);
        let after = self.predictor.output_rejections();
        let counters = &mut self.metrics.counters;
        counters.predictor_late += self
            .predictor
            .late_predictions()
            .saturating_sub(late_before);
        counters.non_finite_mean += after.non_finite_mean.saturating_sub(before.non_finite_mean);
        counters.non_finite_variance += after
            .non_finite_variance
            .saturating_sub(before.non_finite_variance);
        match result.and_then(|()| {
            check_prediction(&self.mean[..n], &self.variance[..n]).inspect_err(|e| {
                if let PredictError::NonFiniteOutput { output, .. } = e {
                    if *output == "mean" {
                        counters.non_finite_mean += 1;
                    } else {
                        counters.non_finite_variance += 1;
                    }
                }
                // Its history now holds the value it could not predict:
                // it restarts from the next real sample.
                self.predictor.reset();
            })
        }) {
            Ok(()) => Prediction::Finite,
            Err(PredictError::NonFiniteOutput { .. }) => Prediction::NonFinite,
            Err(_) => {
                counters.predictor_errors += 1;
                Prediction::Failed
            }
        }
    }

    /// A `PREDICTED | HELD` sample of the hold predictor with `values`.
    fn held_sample(&self, s: &Session, seq: u64, values: &[f64; MAX_CHANNELS]) -> Sample {
        let n = self.channels;
        let source_ns = schedule::substitute_source_ns(
            s.last_source_ns,
            s.last_source_sequence,
            seq,
            self.params.stream.period_ns,
        );
        let mut out = Sample::predicted(
            self.side,
            seq,
            source_ns,
            PredictorId::Hold,
            &values[..n],
            &[0.0; MAX_CHANNELS][..n],
        )
        .expect("a direction's channels fit the wire (checked by the config)");
        out.flags |= SampleFlags::HELD.bits();
        out
    }

    pub(super) fn substitute(&mut self, now_ns: u64, seq: u64, sink: &mut impl DirectionSink) {
        let n = self.channels;
        let prediction = self.predict(seq);
        let source = self.predictor.id();
        let (stream, safety) = (&self.params.stream, &self.params.safety);
        let Some(s) = self.session.as_mut() else {
            return;
        };
        let spent = s.budget.spend(safety.recover_samples);
        s.last_real = None;
        let trip = safety.trip(prediction, spent, &self.variance[..n]);
        if let (Some(reason), None) = (trip, &s.hold) {
            s.hold = Some(Hold {
                start_sequence: seq,
                values: self.last_output.unwrap_or([0.0; MAX_CHANNELS]),
            });
            s.release = None;
            sink.event(
                now_ns,
                DirectionEvent::SafetyEngaged {
                    sequence: seq,
                    reason,
                },
            );
        }
        s.next_out = seq + 1;
        let s = *s;
        // Before the emit below makes this substitute the last output.
        let shadow = s.zoh.or(self.last_output);
        let mut out = if let Some(hold) = &s.hold {
            let (values, decayed) = hold.output(
                seq,
                stream.period_ns,
                safety.force_ramp_ns,
                &self.velocity_channels,
                &self.force_channels,
            );
            let mut out = self.held_sample(&s, seq, &values);
            if decayed {
                out.flags |= SampleFlags::DECAYED.bits();
            }
            self.metrics.counters.held += 1;
            out
        } else {
            let source_ns = schedule::substitute_source_ns(
                s.last_source_ns,
                s.last_source_sequence,
                seq,
                stream.period_ns,
            );
            Sample::predicted(
                self.side,
                seq,
                source_ns,
                source,
                &self.mean[..n],
                &self.variance[..n],
            )
            .expect("a direction's channels fit the wire (checked by the config)")
        };
        self.emit(now_ns, &mut out, sink);
        self.metrics.counters.substituted += 1;
        let hold = shadow.unwrap_or(out.values);
        self.outputs.store(seq, OutStatus::Substituted, &out, &hold);
    }
}
