//! The output envelope and the one gate every published sample passes.
//!
//! Channel `c` has absolute bounds `[lo_c, hi_c]` and a largest change per
//! sample `Δ_c > 0`. With `y` the direction's previous published output
//! (none before the first), the gate publishes, per channel,
//!
//! ```text
//! out_c = clamp(v_c, max(lo_c, y_c − Δ_c), min(hi_c, y_c + Δ_c)),
//! ```
//!
//! where a non-finite `v_c` is first replaced by `y_c` (by `clamp(0, lo_c,
//! hi_c)` before any output). Since `y` itself passed the gate, `lo_c ≤ y_c ≤
//! hi_c` and the interval is never empty: every output is finite, inside the
//! bounds, and within `Δ` of the previous one, whatever reached the gate.
//! Variances that are negative or not finite become `f64::MAX` ("unknown"),
//! entries past the schema's channels zero.
//!
//! A *real* sample is admitted only inside the envelope: within the bounds,
//! and within `Δ` of the real sample of the previous sequence number when
//! that one was published. One outside is malformed (a sensor fault or a
//! forged sample), treated as missing.

use tactile_signal::MAX_CHANNELS;

/// The envelope of one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Lowest value published.
    pub min: f64,
    /// Highest value published.
    pub max: f64,
    /// Largest change between consecutive outputs (> 0).
    pub max_step: f64,
}

/// What the gate changed in one sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Gated {
    /// Values moved to the bounds or the step limit.
    pub(crate) clamped: u64,
    /// Values or variances that were not finite (or negative variances).
    pub(crate) non_finite: u64,
}

/// Applies the gate to the first `envelope.len()` channels (see the module
/// docs); `previous` is the last published output.
pub(crate) fn gate(
    envelope: &[Envelope],
    previous: Option<&[f64; MAX_CHANNELS]>,
    values: &mut [f64; MAX_CHANNELS],
    variance: &mut [f64; MAX_CHANNELS],
) -> Gated {
    let mut gated = Gated::default();
    let n = envelope.len();
    for (c, e) in envelope.iter().enumerate() {
        let (lo, hi) = match previous {
            Some(y) => (e.min.max(y[c] - e.max_step), e.max.min(y[c] + e.max_step)),
            None => (e.min, e.max),
        };
        let v = &mut values[c];
        if !v.is_finite() {
            gated.non_finite += 1;
            *v = previous.map_or(0.0_f64.clamp(e.min, e.max), |y| y[c]);
        }
        if *v < lo || *v > hi {
            gated.clamped += 1;
            *v = v.clamp(lo, hi);
        }
        let s = &mut variance[c];
        if !(s.is_finite() && *s >= 0.0) {
            gated.non_finite += 1;
            *s = f64::MAX;
        }
    }
    values[n..].fill(0.0);
    variance[n..].fill(0.0);
    gated
}

/// The first channel of a real sample outside the envelope: outside the
/// bounds, or (when `previous_real` is the real sample of the sequence
/// right before) more than `Δ` away from it.
pub(crate) fn outside(
    envelope: &[Envelope],
    values: &[f64],
    previous_real: Option<&[f64; MAX_CHANNELS]>,
) -> Option<usize> {
    envelope
        .iter()
        .zip(values)
        .enumerate()
        .find_map(|(c, (e, &v))| {
            let stepped = previous_real.is_some_and(|p| (v - p[c]).abs() > e.max_step);
            (!(e.min..=e.max).contains(&v) || stepped).then_some(c)
        })
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn any_value() -> impl Strategy<Value = f64> {
        prop_oneof![
            -1e3f64..1e3,
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            any::<f64>(),
        ]
    }

    fn envelope() -> impl Strategy<Value = Envelope> {
        (-100.0f64..100.0, 0.0f64..100.0, 1e-6f64..10.0).prop_map(|(min, width, max_step)| {
            Envelope {
                min,
                max: min + width,
                max_step,
            }
        })
    }

    proptest! {
        /// Whatever reaches the gate, a run of outputs stays finite, inside
        /// the bounds, within one step of each other, with sane variances.
        #[test]
        fn every_output_is_finite_bounded_and_rate_limited(
            envelope in proptest::collection::vec(envelope(), 1..MAX_CHANNELS),
            inputs in proptest::collection::vec(
                (proptest::collection::vec(any_value(), MAX_CHANNELS),
                 proptest::collection::vec(any_value(), MAX_CHANNELS)),
                1..40,
            ),
        ) {
            let mut previous: Option<[f64; MAX_CHANNELS]> = None;
            for (v, s) in inputs {
                let mut values: [f64; MAX_CHANNELS] = v.try_into().unwrap();
                let mut variance: [f64; MAX_CHANNELS] = s.try_into().unwrap();
                gate(&envelope, previous.as_ref(), &mut values, &mut variance);
                for (c, e) in envelope.iter().enumerate() {
                    prop_assert!(values[c].is_finite() && variance[c].is_finite());
                    prop_assert!(variance[c] >= 0.0);
                    prop_assert!(e.min <= values[c] && values[c] <= e.max);
                    if let Some(y) = &previous {
                        // One ulp of slack: y ± Δ is itself rounded.
                        let tol = e.max_step * (1.0 + 4.0 * f64::EPSILON)
                            + 4.0 * f64::EPSILON * y[c].abs();
                        prop_assert!((values[c] - y[c]).abs() <= tol);
                    }
                }
                prop_assert!(values[envelope.len()..].iter().all(|v| *v == 0.0));
                previous = Some(values);
            }
        }
    }

    #[test]
    fn a_real_sample_outside_the_bounds_or_a_step_away_is_refused() {
        let e = [Envelope {
            min: -1.0,
            max: 1.0,
            max_step: 0.1,
        }; 2];
        assert_eq!(outside(&e, &[0.5, 0.5], None), None);
        assert_eq!(outside(&e, &[0.5, 1.5], None), Some(1));
        assert_eq!(outside(&e, &[f64::NAN, 0.0], None), Some(0));
        let mut p = [0.0; MAX_CHANNELS];
        p[1] = 0.45;
        assert_eq!(outside(&e, &[0.05, 0.5], Some(&p)), None);
        assert_eq!(outside(&e, &[0.05, 0.6], Some(&p)), Some(1));
    }
}
