//! Subset weights from exact integer binomials.
//!
//! `|S|!(M-|S|-1)!/M! = 1/(M * C(M-1, |S|))`. The binomial is built exactly
//! in `u128` (for `M <= 64` every intermediate `C(n, k) * (n - k)` stays below
//! `2^70`), so each weight carries at most two roundings: the conversion of
//! the exact integer `M * C(M-1, s)` to `f64`, and the reciprocal. Factorials
//! in floating point would overflow past `M = 170` and lose digits long before.

/// `w[k] = 1 / (scale * C(n, k))` for `k = 0..=n`.
fn reciprocal_binomials(n: usize, scale: usize) -> Vec<f64> {
    let n128 = n as u128;
    let mut binomial: u128 = 1;
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..=n {
        out.push(1.0 / ((scale as u128 * binomial) as f64));
        let k128 = k as u128;
        if k < n {
            binomial = binomial * (n128 - k128) / (k128 + 1);
        }
    }
    out
}

/// Shapley weights `w[s] = s!(m-s-1)!/m!` for coalitions of size `s = 0..m`
/// that do not contain the player. Empty for `m = 0`.
pub(crate) fn shapley_weights(m: usize) -> Vec<f64> {
    if m == 0 {
        return Vec::new();
    }
    reciprocal_binomials(m - 1, m)
}

/// Shapley interaction weights `w[t] = t!(m-t-2)!/(m-1)!` for coalitions of
/// size `t = 0..=m-2` that contain neither player of the pair. Empty for `m < 2`.
pub(crate) fn interaction_weights(m: usize) -> Vec<f64> {
    if m < 2 {
        return Vec::new();
    }
    reciprocal_binomials(m - 2, m - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn factorial(n: usize) -> f64 {
        (1..=n).map(|k| k as f64).product()
    }

    #[test]
    fn shapley_weights_match_factorials_for_small_games() {
        for m in 1..=15 {
            let w = shapley_weights(m);
            assert_eq!(w.len(), m);
            for (s, &ws) in w.iter().enumerate() {
                let direct = factorial(s) * factorial(m - s - 1) / factorial(m);
                assert!(
                    (ws - direct).abs() <= 4.0 * f64::EPSILON * direct,
                    "m={m} s={s}"
                );
            }
        }
    }

    #[test]
    fn interaction_weights_match_factorials_for_small_games() {
        for m in 2..=15 {
            let w = interaction_weights(m);
            assert_eq!(w.len(), m - 1);
            for (t, &wt) in w.iter().enumerate() {
                let direct = factorial(t) * factorial(m - t - 2) / factorial(m - 1);
                assert!(
                    (wt - direct).abs() <= 4.0 * f64::EPSILON * direct,
                    "m={m} t={t}"
                );
            }
        }
    }

    #[test]
    fn each_players_weights_sum_to_one_up_to_sixty_four_players() {
        // Sum over S not containing i of w(|S|) = sum_s C(m-1, s) w(s) = 1.
        for m in 1..=64 {
            let w = shapley_weights(m);
            let mut binomial = 1.0f64;
            let mut total = 0.0;
            for (s, &ws) in w.iter().enumerate() {
                total += binomial * ws;
                binomial = binomial * (m - 1 - s) as f64 / (s + 1) as f64;
            }
            assert!(
                (total - 1.0).abs() <= 8.0 * m as f64 * f64::EPSILON,
                "m={m}: {total}"
            );
            assert!(w.iter().all(|x| x.is_finite() && *x > 0.0));
        }
    }

    #[test]
    fn weights_are_symmetric_in_size() {
        for m in 1..=64 {
            let w = shapley_weights(m);
            for s in 0..m {
                assert_eq!(w[s], w[m - 1 - s]);
            }
        }
    }

    #[test]
    fn degenerate_games_have_no_weights() {
        assert!(shapley_weights(0).is_empty());
        assert!(interaction_weights(0).is_empty());
        assert!(interaction_weights(1).is_empty());
        assert_eq!(shapley_weights(1), vec![1.0]);
        assert_eq!(interaction_weights(2), vec![1.0]);
    }
}
