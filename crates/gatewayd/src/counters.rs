//! The counters of one direction: one `#[repr(C)]` struct that the direction
//! increments, the stats service publishes as is, the JSON snapshot carries
//! and the Prometheus export lists, all from the one declaration below.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};
use tactile_signal::RejectReason;

/// Reasons a sample can be rejected for: one counter each.
pub const REJECT_REASONS: usize = RejectReason::LABELS.len();

/// Declares [`DirectionCounters`] and the name and help text of each scalar
/// counter from one list, so the struct, the wire message and the
/// Prometheus export cannot disagree.
macro_rules! direction_counters {
    ($( #[doc = $doc:literal] $name:ident, )*) => {
        /// Event counters of one direction, monotone over the gateway's life.
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, Deserialize, schemars::JsonSchema)]
        pub struct DirectionCounters {
            $( #[doc = $doc] pub $name: u64, )*
            /// Malformed samples by [`RejectReason::code`] − 1 (labels:
            /// [`RejectReason::LABELS`]).
            pub malformed: [u64; REJECT_REASONS],
        }

        impl DirectionCounters {
            /// Every scalar counter's name and one-line description, in
            /// declaration order (the order of [`DirectionCounters::scalars`]).
            pub const SCALARS: &[(&str, &str)] =
                &[$( (stringify!($name), $doc.trim_ascii()), )*];

            /// Every scalar counter's value, in the order of
            /// [`DirectionCounters::SCALARS`].
            pub fn scalars(&self) -> impl Iterator<Item = u64> + use<> {
                [$( self.$name, )*].into_iter()
            }
        }
    };
}

direction_counters! {
    /// Samples received, valid or not, duplicates included.
    received,
    /// Valid samples that arrived before their deadline.
    on_time,
    /// Valid samples that arrived after their deadline, scored or not.
    late,
    /// Late samples whose substitute was scored.
    late_scored,
    /// Substitutes published, predicted or held.
    substituted,
    /// Substitutes produced by the safety hold.
    held,
    /// Real samples published.
    forwarded,
    /// Duplicate samples dropped.
    duplicates,
    /// Output values moved to the envelope's bounds or step limit.
    clamped,
    /// Failed predictor calls.
    predictor_errors,
    /// Substitutes the predictor thread had not computed by the deadline (published from its hold).
    predictor_late,
    /// Sessions started.
    sessions,
    // -- output safety --
    /// Predictions (a chain member's or the predictor's) refused for a non-finite mean.
    non_finite_mean,
    /// Predictions refused for a non-finite variance (the mean finite).
    non_finite_variance,
    /// Non-finite values the output gate replaced (0 unless a path failed to filter them).
    gated_non_finite,
}

impl DirectionCounters {
    /// Substitutes whose true sample has not arrived (so far).
    pub fn lost(&self) -> u64 {
        self.substituted.saturating_sub(self.late_scored)
    }

    /// Malformed samples, all reasons.
    pub fn malformed_total(&self) -> u64 {
        self.malformed.iter().sum()
    }

    /// Malformed samples with their reason's label.
    pub fn malformed_by_reason(&self) -> impl Iterator<Item = (&'static str, u64)> + use<> {
        RejectReason::LABELS.into_iter().zip(self.malformed)
    }

    /// Counts a rejected sample under its reason.
    pub fn count_malformed(&mut self, reason: RejectReason) {
        let code = usize::from(reason.code().saturating_sub(1)).min(REJECT_REASONS - 1);
        self.malformed[code] += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scalar_has_a_name_a_description_and_a_value() {
        let c = DirectionCounters {
            received: 1,
            gated_non_finite: 11,
            ..DirectionCounters::default()
        };
        let values: Vec<u64> = c.scalars().collect();
        assert_eq!(values.len(), DirectionCounters::SCALARS.len());
        assert_eq!(DirectionCounters::SCALARS[0].0, "received");
        assert_eq!(values[0], 1);
        assert_eq!(*values.last().expect("counters"), 11);
        for (name, help) in DirectionCounters::SCALARS {
            assert!(!name.is_empty() && help.ends_with('.') && !help.starts_with(' '));
        }
    }

    #[test]
    fn malformed_counters_follow_the_reason_codes() {
        let mut c = DirectionCounters::default();
        c.count_malformed(RejectReason::NonFinite { channel: 2 });
        c.count_malformed(RejectReason::UnknownPredictor { id: 99 });
        let by: Vec<(&str, u64)> = c.malformed_by_reason().filter(|r| r.1 > 0).collect();
        assert_eq!(by, [("non_finite", 1), ("unknown_predictor", 1)]);
        assert_eq!(c.malformed_total(), 2);
    }
}
