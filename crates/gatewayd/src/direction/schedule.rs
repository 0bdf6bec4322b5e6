//! When each sequence number of a stream is due: pure functions of the
//! arrivals seen so far, no clock.
//!
//! With period `T`, session start `s₀` and an arrival of sequence `k` at
//! `t(k)`, the arrival's *offset* is `o(k) = t(k) − (k − s₀)·T`: a stream
//! without jitter has one constant offset. The *anchor* `a` estimates the
//! earliest offset, and
//!
//! ```text
//! expected(s) = a + (s − s₀)·T,      deadline(s) = expected(s) + slack.
//! ```
//!
//! The anchor starts at the first arrival, is lowered by every earlier
//! offset, and every `W` arrivals (the anchor window) it is re-estimated as
//! the minimum offset of the window just completed, so that a drifting clock
//! is followed in both directions while jitter only ever adds delay. In
//! symbols, after arrivals `o₁ … o_m` grouped into windows of `W`,
//! `a = min(offsets of the last complete window ∪ the current partial one)`,
//! or `min(t(s₀), o₁ … o_m)` before the first window completes.
//!
//! Offsets are `i128`: for any `u64` sequence numbers and arrival times and
//! a period below 2⁶² ns no sum overflows it, and deadlines saturate into
//! the `u64` clock.

/// The arrival schedule of one session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ArrivalSchedule {
    start_sequence: u64,
    anchor_ns: i128,
    window_min_ns: i128,
    window_count: u64,
}

impl ArrivalSchedule {
    /// A session whose first sample, `sequence`, arrived at `arrival_ns`.
    pub(crate) fn start(sequence: u64, arrival_ns: u64) -> ArrivalSchedule {
        ArrivalSchedule {
            start_sequence: sequence,
            anchor_ns: i128::from(arrival_ns),
            window_min_ns: i128::MAX,
            window_count: 0,
        }
    }

    /// The first sequence number of the session, `s₀`.
    pub(crate) fn start_sequence(&self) -> u64 {
        self.start_sequence
    }

    /// The current anchor `a`.
    #[cfg(test)]
    pub(crate) fn anchor_ns(&self) -> i128 {
        self.anchor_ns
    }

    fn elapsed_ns(&self, sequence: u64, period_ns: u64) -> i128 {
        (i128::from(sequence) - i128::from(self.start_sequence)) * i128::from(period_ns)
    }

    /// The offset `o(k)` of `sequence` arriving at `arrival_ns`.
    pub(crate) fn offset_ns(&self, sequence: u64, arrival_ns: u64, period_ns: u64) -> i128 {
        i128::from(arrival_ns) - self.elapsed_ns(sequence, period_ns)
    }

    /// Takes an arrival into the anchor estimate (see the module docs).
    pub(crate) fn observe(
        &mut self,
        sequence: u64,
        arrival_ns: u64,
        period_ns: u64,
        anchor_window: u64,
    ) {
        let offset = self.offset_ns(sequence, arrival_ns, period_ns);
        self.window_min_ns = self.window_min_ns.min(offset);
        self.anchor_ns = self.anchor_ns.min(offset);
        self.window_count += 1;
        if self.window_count >= anchor_window {
            self.anchor_ns = self.window_min_ns;
            self.window_min_ns = i128::MAX;
            self.window_count = 0;
        }
    }

    /// `expected(s)`, unclamped.
    pub(crate) fn expected_ns(&self, sequence: u64, period_ns: u64) -> i128 {
        self.anchor_ns + self.elapsed_ns(sequence, period_ns)
    }

    /// `deadline(s)` on the `u64` clock (saturating at both ends).
    pub(crate) fn deadline_ns(&self, sequence: u64, period_ns: u64, slack_ns: u64) -> u64 {
        let t = self.expected_ns(sequence, period_ns) + i128::from(slack_ns);
        t.clamp(0, i128::from(u64::MAX)) as u64
    }
}

/// Whether `sequence` is so far from `next_out` (either way) that it starts
/// a new session: a peer restarted or its counter jumped.
pub(crate) fn is_resync(next_out: u64, sequence: u64, resync_gap: u64) -> bool {
    next_out.saturating_sub(sequence) > resync_gap || sequence.saturating_sub(next_out) > resync_gap
}

/// The source time a substitute for `sequence` carries: the last real
/// sample's, advanced by one period per sequence number since.
pub(crate) fn substitute_source_ns(
    last_source_ns: u64,
    last_source_sequence: u64,
    sequence: u64,
    period_ns: u64,
) -> u64 {
    last_source_ns.saturating_add(
        sequence
            .saturating_sub(last_source_sequence)
            .saturating_mul(period_ns),
    )
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    const MS: u64 = 1_000_000;

    /// The anchor as the module docs define it, from every offset at once.
    fn reference_anchor(first_arrival_ns: u64, offsets: &[i128], window: u64) -> i128 {
        let window = window as usize;
        let complete = offsets.len() / window;
        let current = &offsets[complete * window..];
        let base = if complete == 0 {
            i128::from(first_arrival_ns)
        } else {
            let last = &offsets[(complete - 1) * window..complete * window];
            *last.iter().min().expect("a complete window is not empty")
        };
        current.iter().copied().fold(base, i128::min)
    }

    /// A session from its first arrival and later (sequence step, arrival
    /// step) pairs; sequences may repeat or go back, as on the wire.
    fn arrivals() -> impl Strategy<Value = (u64, u64, Vec<(i64, u64)>)> {
        (
            0u64..1 << 40,
            0u64..1 << 50,
            proptest::collection::vec((-3i64..6, 0u64..4 * MS), 0..400),
        )
    }

    fn replay(
        first_seq: u64,
        first_ns: u64,
        steps: &[(i64, u64)],
        period: u64,
        window: u64,
    ) -> (ArrivalSchedule, Vec<(u64, u64, i128)>) {
        let mut schedule = ArrivalSchedule::start(first_seq, first_ns);
        let (mut seq, mut t) = (first_seq, first_ns);
        let mut seen = Vec::new();
        for (i, &(ds, dt)) in std::iter::once(&(0, 0)).chain(steps).enumerate() {
            if i > 0 {
                seq = seq.saturating_add_signed(ds);
                t += dt;
            }
            let offset = schedule.offset_ns(seq, t, period);
            schedule.observe(seq, t, period, window);
            seen.push((seq, t, offset));
        }
        (schedule, seen)
    }

    proptest! {
        #[test]
        fn the_anchor_is_the_minimum_offset_of_the_last_and_current_windows(
            (first_seq, first_ns, steps) in arrivals(),
            period in 1u64..10 * MS,
            window in 1u64..50,
        ) {
            let (schedule, seen) = replay(first_seq, first_ns, &steps, period, window);
            let offsets: Vec<i128> = seen.iter().map(|s| s.2).collect();
            prop_assert_eq!(schedule.anchor_ns(), reference_anchor(first_ns, &offsets, window));
        }

        #[test]
        fn no_deadline_is_earlier_than_the_earliest_arrival_pattern(
            (first_seq, first_ns, steps) in arrivals(),
            period in 1u64..10 * MS,
            window in 1u64..50,
            slack in 0u64..5 * MS,
            ahead in 0u64..10_000,
        ) {
            let (schedule, seen) = replay(first_seq, first_ns, &steps, period, window);
            let earliest = seen.iter().map(|s| s.2).min().expect("one arrival at least");
            let seq = first_seq + ahead;
            let floor = earliest + (i128::from(seq) - i128::from(first_seq)) * i128::from(period);
            prop_assert!(schedule.expected_ns(seq, period) >= floor);
            let floor = (floor + i128::from(slack)).clamp(0, i128::from(u64::MAX)) as u64;
            prop_assert!(schedule.deadline_ns(seq, period, slack) >= floor);
        }

        #[test]
        fn an_arrival_is_never_behind_its_own_expected_time(
            (first_seq, first_ns, steps) in arrivals(),
            period in 1u64..10 * MS,
            window in 1u64..50,
        ) {
            let mut schedule = ArrivalSchedule::start(first_seq, first_ns);
            let (mut seq, mut t) = (first_seq, first_ns);
            for &(ds, dt) in std::iter::once(&(0, 0)).chain(&steps) {
                seq = seq.saturating_add_signed(ds);
                t += dt;
                schedule.observe(seq, t, period, window);
                prop_assert!(schedule.expected_ns(seq, period) <= i128::from(t));
            }
        }

        #[test]
        fn deadlines_step_one_period_per_sequence_and_never_go_back(
            (first_seq, first_ns, steps) in arrivals(),
            period in 1u64..10 * MS,
            slack in 0u64..5 * MS,
            from in 0u64..1 << 40,
        ) {
            let (schedule, _) = replay(first_seq, first_ns, &steps, period, 1000);
            let d0 = schedule.deadline_ns(from, period, slack);
            let d1 = schedule.deadline_ns(from + 1, period, slack);
            prop_assert!(d1 >= d0);
            let unclamped = schedule.expected_ns(from, period) + i128::from(slack);
            if unclamped >= 0 && unclamped + i128::from(period) <= i128::from(u64::MAX) {
                prop_assert_eq!(d1 - d0, period);
            }
        }

        #[test]
        fn no_input_overflows(
            first_seq in any::<u64>(),
            first_ns in any::<u64>(),
            seq in any::<u64>(),
            t in any::<u64>(),
            period in 1u64..1 << 62,
            slack in any::<u64>(),
            window in 1u64..4,
            last_source in any::<u64>(),
            gap in any::<u64>(),
        ) {
            let mut schedule = ArrivalSchedule::start(first_seq, first_ns);
            schedule.observe(seq, t, period, window);
            schedule.observe(first_seq, first_ns, period, window);
            let _ = schedule.deadline_ns(seq, period, slack);
            let _ = schedule.deadline_ns(u64::MAX, period, slack);
            let _ = schedule.deadline_ns(0, period, slack);
            let _ = is_resync(seq, first_seq, gap);
            let s = substitute_source_ns(last_source, first_seq, seq, period);
            prop_assert!(s >= last_source);
        }

        #[test]
        fn a_resync_is_a_jump_beyond_the_gap_either_way(
            next in 0u64..1 << 60,
            delta in 0u64..1 << 20,
            gap in 0u64..1 << 20,
        ) {
            prop_assert_eq!(is_resync(next, next + delta, gap), delta > gap);
            prop_assert_eq!(is_resync(next + delta, next, gap), delta > gap);
        }
    }

    #[test]
    fn a_steady_stream_is_due_one_period_apart_after_the_slack() {
        let mut schedule = ArrivalSchedule::start(100, 5 * MS);
        for k in 1..10 {
            schedule.observe(100 + k, 5 * MS + k * MS, MS, 1000);
        }
        assert_eq!(schedule.deadline_ns(110, MS, MS / 2), 15 * MS + MS / 2);
    }

    #[test]
    fn a_stream_that_slows_down_is_followed_after_one_window() {
        let mut schedule = ArrivalSchedule::start(0, 0);
        schedule.observe(0, 0, MS, 4);
        // Every later arrival 0.3 ms behind the first pattern.
        for k in 1..8 {
            schedule.observe(k, k * MS + 300_000, MS, 4);
        }
        assert_eq!(schedule.anchor_ns(), 300_000);
    }
}
