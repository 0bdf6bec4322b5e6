use std::fmt;
use std::sync::Arc;

use crate::coalition::{Coalition, member_names};
use crate::error::SfvError;
use crate::players::{MAX_EXACT_PLAYERS, check_player, validate_players};
use crate::sums::{Compensated, POPCOUNT, member_sums};
use crate::values::{BanzhafValues, InteractionMatrix, ShapleyValues};
use crate::weights::{interaction_weights, shapley_weights};

/// A game given by its characteristic function: the score `v(S)` of every
/// one of the `2^M` coalitions, indexed by bitmask, with the players' names.
///
/// Scores are validated once (finite, `2^M` of them, distinct names), so
/// every computation on a `SubsetScores` is infallible apart from index
/// arguments.
#[derive(Clone)]
pub struct SubsetScores {
    players: Arc<[String]>,
    scores: Vec<f64>,
    /// Midpoint of the score range. The exact values are unchanged by a
    /// constant shift of every score (the marginal contributions are), so all
    /// sums run on centred scores, which keeps rounding relative to the range
    /// of the scores rather than to their magnitude.
    center: f64,
    /// A power of two at least half the score range: centred scores are
    /// divided by it (exactly), so intermediate sums never overflow.
    scale: f64,
    inv_scale: f64,
}

impl fmt::Debug for SubsetScores {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SubsetScores")
            .field("players", &self.players)
            .field("scores", &format_args!("[{} scores]", self.scores.len()))
            .finish()
    }
}

impl SubsetScores {
    /// A table of `2^M` scores for the `M` named players; `scores[mask]` is
    /// the score of the coalition whose bit `i` is set when player `i` is
    /// present, so `scores[0]` is `v(empty)` and `scores[2^M - 1]` is `v(N)`.
    ///
    /// Errors: duplicate names, more than [`MAX_EXACT_PLAYERS`] players, a
    /// length other than `2^M`, or a non-finite score (naming its coalition).
    pub fn new(players: Vec<String>, scores: Vec<f64>) -> Result<Self, SfvError> {
        validate_players(&players, MAX_EXACT_PLAYERS, "an exact score table")?;
        let m = players.len();
        let expected = 1usize << m;
        if scores.len() != expected {
            let got = scores.len();
            if got.is_power_of_two() {
                return Err(SfvError::PlayerCountMismatch {
                    names: m,
                    implied: got.trailing_zeros() as usize,
                    got,
                });
            }
            return Err(SfvError::WrongTableLength {
                players: m,
                expected,
                got,
            });
        }
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for (mask, &v) in scores.iter().enumerate() {
            if !v.is_finite() {
                let coalition = Coalition::from_bits(mask as u64);
                return Err(SfvError::NonFiniteScore {
                    coalition,
                    members: member_names(coalition, &players),
                    value: v,
                });
            }
            lo = lo.min(v);
            hi = hi.max(v);
        }
        // Halving first keeps both finite even for scores near f64::MAX.
        let center = lo / 2.0 + hi / 2.0;
        let scale = power_of_two_at_least(hi / 2.0 - lo / 2.0);
        Ok(Self {
            players: players.into(),
            scores,
            center,
            scale,
            inv_scale: 1.0 / scale,
        })
    }

    /// The player names, in player (bit) order.
    pub fn players(&self) -> &[String] {
        &self.players
    }

    /// The number of players, M.
    pub fn player_count(&self) -> usize {
        self.players.len()
    }

    /// All `2^M` scores, indexed by bitmask.
    pub fn scores(&self) -> &[f64] {
        &self.scores
    }

    /// `v(S)`, or `None` when the coalition has a player beyond the `M`.
    pub fn score(&self, coalition: Coalition) -> Option<f64> {
        usize::try_from(coalition.bits())
            .ok()
            .and_then(|i| self.scores.get(i).copied())
    }

    /// The table and the names, consuming `self`.
    pub fn into_parts(self) -> (Vec<String>, Vec<f64>) {
        (self.players.to_vec(), self.scores)
    }

    /// The centred, scaled score `(v(S) - center) / scale`, in `[-1, 1]`.
    fn x(&self, mask: usize) -> f64 {
        (self.scores[mask] - self.center) * self.inv_scale
    }

    /// Writes `buf[lo] = x(S) * member[|S|]` for the chunk of masks
    /// `S = base + lo`, and returns `sum of x(S) * everyone[|S|]` over it.
    /// `base` is a multiple of the chunk length, so `|S|` is the popcount of
    /// `base` plus that of `lo`.
    fn weigh_chunk(&self, base: usize, buf: &mut [f64], member: &[f64], everyone: &[f64]) -> f64 {
        let pb = base.count_ones() as usize;
        let (member, everyone) = (&member[pb..], &everyone[pb..]);
        let v = &self.scores[base..base + buf.len()];
        let mut chunk = 0.0;
        for ((slot, &v), &pc) in buf.iter_mut().zip(v).zip(&POPCOUNT) {
            let x = (v - self.center) * self.inv_scale;
            *slot = x * member[pc as usize];
            chunk += x * everyone[pc as usize];
        }
        chunk
    }

    /// Exact Shapley values,
    /// `phi_i = sum over S not containing i of |S|!(M-|S|-1)!/M! [v(S + i) - v(S)]`,
    /// with the efficiency residual as a diagnostic.
    ///
    /// One pass over the table: regrouping the definition by coalition gives
    /// `phi_i = sum over S containing i of (w(|S|-1) + w(|S|)) v(S) - sum over all S of w(|S|) v(S)`
    /// (with `w(-1) = w(M) = 0`), a weighted member sum and a weighted total.
    pub fn shapley(&self) -> ShapleyValues {
        let m = self.player_count();
        let w = shapley_weights(m);
        let weight = |s: usize| if s < m { w[s] } else { 0.0 };
        // with_member[s] weighs a coalition of size s in the sums of its
        // members; everyone[s] weighs it in the sum subtracted from all.
        let with_member: Vec<f64> = (0..=m)
            .map(|s| if s > 0 { w[s - 1] } else { 0.0 } + weight(s))
            .collect();
        let everyone: Vec<f64> = (0..=m).map(weight).collect();

        let mut subtracted = Compensated::default();
        let sums = member_sums(m, |base, buf| {
            subtracted.add(self.weigh_chunk(base, buf, &with_member, &everyone));
        });
        let subtracted = subtracted.value();
        let scaled: Vec<f64> = sums.per_player.iter().map(|p| p - subtracted).collect();

        let mut total = Compensated::default();
        for &phi in &scaled {
            total.add(phi);
        }
        let full = self.scores.len() - 1;
        let residual = total.value() - (self.x(full) - self.x(0));
        ShapleyValues {
            players: Arc::clone(&self.players),
            values: scaled.iter().map(|p| p * self.scale).collect(),
            efficiency_residual: if m == 0 { 0.0 } else { residual * self.scale },
        }
    }

    /// Banzhaf values,
    /// `beta_i = 2^-(M-1) sum over S not containing i of [v(S + i) - v(S)]
    ///         = 2^-(M-1) [sum over S containing i of v(S) - sum over S not containing i of v(S)]`.
    pub fn banzhaf(&self) -> BanzhafValues {
        let m = self.player_count();
        let sums = member_sums(m, |base, buf| {
            let v = &self.scores[base..base + buf.len()];
            for (slot, &v) in buf.iter_mut().zip(v) {
                *slot = (v - self.center) * self.inv_scale;
            }
        });
        let pairs = if m == 0 {
            1.0
        } else {
            (1u64 << (m - 1)) as f64
        };
        let values = sums
            .per_player
            .iter()
            .map(|&with| ((with - (sums.total - with)) / pairs) * self.scale)
            .collect();
        BanzhafValues {
            players: Arc::clone(&self.players),
            values,
        }
    }

    /// The Shapley interaction index of players `i` and `j` (Grabisch and
    /// Roubens, 1999):
    /// `I_ij = sum over T in N - {i, j} of |T|!(M-|T|-2)!/(M-1)! [v(T+i+j) - v(T+i) - v(T+j) + v(T)]`.
    /// Positive when the pair is worth more together than apart
    /// (complements), negative when either substitutes for the other.
    ///
    /// Errors: an index out of range, or `i == j`.
    pub fn interaction(&self, i: usize, j: usize) -> Result<f64, SfvError> {
        let m = self.player_count();
        check_player(i, m)?;
        check_player(j, m)?;
        if i == j {
            return Err(SfvError::SamePlayer { player: i });
        }
        let (a, b) = (i.min(j), i.max(j));
        let (bit_a, bit_b) = (1usize << a, 1usize << b);
        let w = interaction_weights(m);
        let mut acc = Compensated::default();
        for t in 0..1usize << (m - 2) {
            let s = insert_zero_bit(insert_zero_bit(t, a), b);
            let both = self.x(s | bit_a | bit_b) - self.x(s | bit_a);
            let neither = self.x(s | bit_b) - self.x(s);
            acc.add(w[t.count_ones() as usize] * (both - neither));
        }
        Ok(acc.value() * self.scale)
    }

    /// The interaction index of every pair, with the Shapley values on the
    /// diagonal.
    ///
    /// Regrouped by coalition, `I_ij = Q_ij - P_i - P_j + G` where, with
    /// `w` the interaction weights and `s = |S|`,
    /// `Q_ij = sum over S containing i and j of (w(s-2) + 2w(s-1) + w(s)) v(S)`,
    /// `P_i = sum over S containing i of (w(s-1) + w(s)) v(S)` and
    /// `G = sum over S of w(s) v(S)` (`w` is zero outside `0..=M-2`). `P` and
    /// `G` take one pass; `Q_i.` one pass over the half table containing `i`,
    /// so the matrix costs O(M 2^M) rather than the O(M^2 2^M) of evaluating
    /// each pair.
    pub fn interaction_matrix(&self) -> InteractionMatrix {
        let m = self.player_count();
        let shapley = self.shapley();
        let mut values = vec![0.0; m * m];
        for i in 0..m {
            values[i * m + i] = shapley.values[i];
        }
        if m >= 2 {
            let w = interaction_weights(m);
            let weight = |s: isize| {
                usize::try_from(s)
                    .ok()
                    .and_then(|s| w.get(s).copied())
                    .unwrap_or(0.0)
            };
            let sizes = 0..=m as isize;
            let pair: Vec<f64> = sizes
                .clone()
                .map(|s| weight(s - 2) + 2.0 * weight(s - 1) + weight(s))
                .collect();
            let single: Vec<f64> = sizes.clone().map(|s| weight(s - 1) + weight(s)).collect();
            let none: Vec<f64> = sizes.map(weight).collect();

            let mut g = Compensated::default();
            let p = member_sums(m, |base, buf| {
                g.add(self.weigh_chunk(base, buf, &single, &none));
            })
            .per_player;
            let g = g.value();

            for i in 0..m - 1 {
                let bit = 1usize << i;
                let q = member_sums(m - 1, |base, buf| {
                    for (slot, t) in buf.iter_mut().zip(base..) {
                        let s = insert_zero_bit(t, i) | bit;
                        *slot = self.x(s) * pair[t.count_ones() as usize + 1];
                    }
                })
                .per_player;
                for j in i + 1..m {
                    let scaled = (q[j - 1] - p[i]) - (p[j] - g);
                    let v = scaled * self.scale;
                    values[i * m + j] = v;
                    values[j * m + i] = v;
                }
            }
        }
        InteractionMatrix {
            players: Arc::clone(&self.players),
            values,
        }
    }
}

/// `t` with a zero bit inserted at position `pos` (higher bits move up).
fn insert_zero_bit(t: usize, pos: usize) -> usize {
    let low = (1usize << pos) - 1;
    ((t & !low) << 1) | (t & low)
}

/// A power of two in `[x, 2x]` for `x >= 0` (1 for zero), clamped to the
/// normal range.
fn power_of_two_at_least(x: f64) -> f64 {
    if x == 0.0 {
        return 1.0;
    }
    let biased = ((x.to_bits() >> 52) & 0x7ff) as i32;
    // A normal x lies in [2^(biased-1023), 2^(biased-1022)); a subnormal one
    // (biased 0) lies below 2^-1022.
    let exponent = (biased - 1022).clamp(-1022, 1023);
    f64::from_bits(((exponent + 1023) as u64) << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn powers_of_two_bound_their_argument_from_above() {
        for x in [
            1e-310,
            f64::MIN_POSITIVE,
            0.3,
            0.5,
            1.0,
            3.0,
            1e300,
            f64::MAX / 2.0,
        ] {
            let p = power_of_two_at_least(x);
            assert!(p >= x && p.is_finite(), "{x} -> {p}");
            assert_eq!(
                p.to_bits() & ((1 << 52) - 1),
                0,
                "{p} is not a power of two"
            );
            if (f64::MIN_POSITIVE..1e300).contains(&x) {
                assert!(p <= 2.0 * x, "{x} -> {p}");
            }
        }
        assert_eq!(power_of_two_at_least(0.0), 1.0);
        assert_eq!(power_of_two_at_least(f64::MAX), 2f64.powi(1023));
    }

    #[test]
    fn inserting_a_zero_bit_shifts_the_bits_above_it() {
        assert_eq!(insert_zero_bit(0b1011, 0), 0b10110);
        assert_eq!(insert_zero_bit(0b1011, 2), 0b10011);
        assert_eq!(insert_zero_bit(0b1011, 4), 0b1011);
    }
}
