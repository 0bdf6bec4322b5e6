use std::convert::Infallible;
use std::sync::Arc;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::coalition::{Coalition, MAX_PLAYERS};
use crate::error::{OracleError, SfvError};
use crate::oracle::{Failure, Parallelism, fill_rows, score};
use crate::players::validate_players;
use crate::values::PlayerValues;

/// How [`sample_permutations`] samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SamplingOptions {
    permutations: usize,
    seed: u64,
    antithetic: bool,
    parallelism: Parallelism,
}

impl SamplingOptions {
    /// `permutations` random orders (at least 2, for a standard error) drawn
    /// from a generator seeded with `seed`; sequential, not antithetic.
    pub fn new(permutations: usize, seed: u64) -> Self {
        Self {
            permutations,
            seed,
            antithetic: false,
            parallelism: Parallelism::Sequential,
        }
    }

    /// Draw permutations in antithetic pairs: each random order together with
    /// its reverse, whose marginal contributions are negatively correlated for
    /// most games. The pair mean is then the sampling unit, so `permutations`
    /// must be even and at least 4.
    pub fn antithetic(mut self, antithetic: bool) -> Self {
        self.antithetic = antithetic;
        self
    }

    /// Where the oracle calls run. Estimates do not depend on it.
    pub fn parallelism(mut self, parallelism: Parallelism) -> Self {
        self.parallelism = parallelism;
        self
    }

    /// The number of permutations.
    pub fn permutations(&self) -> usize {
        self.permutations
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Whether permutations come in antithetic pairs.
    pub fn is_antithetic(&self) -> bool {
        self.antithetic
    }

    fn units(&self) -> Result<usize, SfvError> {
        let n = self.permutations;
        let invalid = |reason| SfvError::InvalidPermutationCount {
            permutations: n,
            reason,
        };
        if self.antithetic {
            if n % 2 == 1 {
                return Err(invalid("antithetic sampling needs an even number"));
            }
            if n < 4 {
                return Err(invalid("antithetic sampling needs at least 2 pairs"));
            }
            Ok(n / 2)
        } else if n < 2 {
            Err(invalid("a standard error needs at least 2"))
        } else {
            Ok(n)
        }
    }
}

/// Shapley values estimated from random permutations, with standard errors.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledShapley {
    players: Arc<[String]>,
    values: Vec<f64>,
    standard_errors: Vec<f64>,
    permutations: usize,
    evaluations: u64,
}

impl SampledShapley {
    /// The player names, in player (bit) order.
    pub fn players(&self) -> &[String] {
        &self.players
    }

    /// The estimates `phi_hat_i`, in player order.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The standard error of each estimate: the sample standard deviation of
    /// the player's marginal contributions (of pair means, when antithetic)
    /// over the square root of their number.
    pub fn standard_errors(&self) -> &[f64] {
        &self.standard_errors
    }

    /// The number of permutations walked.
    pub fn permutations(&self) -> usize {
        self.permutations
    }

    /// How many times the oracle was called: `v(empty)` and `v(N)` once, and
    /// `M - 1` proper prefixes per permutation.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }
}

impl PlayerValues for SampledShapley {
    fn players(&self) -> &[String] {
        &self.players
    }
    fn values(&self) -> &[f64] {
        &self.values
    }
}

/// Monte Carlo Shapley values for games too large to tabulate: the Shapley
/// value is the expected marginal contribution `v(P_i + i) - v(P_i)` of player
/// `i` to the set `P_i` of players before it in a uniformly random order, so
/// the mean over sampled orders is unbiased and each order yields one
/// contribution per player from `M + 1` prefix scores.
///
/// Permutation `k` comes from ChaCha8 seeded with `seed` on stream `k`, so the
/// estimates depend only on the seed and the count, not on the parallelism.
/// Each permutation's contributions telescope to `v(N) - v(empty)`, so the
/// estimates are efficient up to rounding.
///
/// Errors: invalid names, more than [`MAX_PLAYERS`] players, an invalid
/// permutation count, or a non-finite score.
pub fn sample_permutations<F>(
    players: Vec<String>,
    oracle: F,
    options: SamplingOptions,
) -> Result<SampledShapley, SfvError>
where
    F: Fn(Coalition) -> f64 + Sync,
{
    try_sample_permutations(players, |c| Ok::<_, Infallible>(oracle(c)), options).map_err(|e| {
        match e {
            OracleError::Invalid(e) => e,
            OracleError::Failed { source, .. } => match source {},
        }
    })
}

/// [`sample_permutations`] for a fallible oracle.
pub fn try_sample_permutations<F, E>(
    players: Vec<String>,
    oracle: F,
    options: SamplingOptions,
) -> Result<SampledShapley, OracleError<E>>
where
    F: Fn(Coalition) -> Result<f64, E> + Sync,
    E: Send,
{
    validate_players(&players, MAX_PLAYERS, "a coalition bitmask")?;
    let units = options.units()?;
    let m = players.len();
    let players: Arc<[String]> = players.into();
    if m == 0 {
        return Ok(SampledShapley {
            players,
            values: Vec::new(),
            standard_errors: Vec::new(),
            permutations: options.permutations,
            evaluations: 0,
        });
    }
    let full = Coalition::full(m)?;
    let v_empty = score(&oracle, Coalition::EMPTY).map_err(|f| f.into_error(&players))?;
    let v_full = score(&oracle, full).map_err(|f| f.into_error(&players))?;

    let walk = |order: &[usize], out: &mut [f64]| -> Result<(), Failure<E>> {
        let mut prefix = 0u64;
        let mut previous = v_empty;
        for (position, &player) in order.iter().enumerate() {
            prefix |= 1u64 << player;
            let value = if position + 1 == m {
                v_full
            } else {
                score(&oracle, Coalition::from_bits(prefix))?
            };
            out[player] = value - previous;
            previous = value;
        }
        Ok(())
    };

    let mut contributions = vec![0.0; units * m];
    fill_rows(&mut contributions, m, options.parallelism, |unit, row| {
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        rng.set_stream(unit as u64);
        let mut order: Vec<usize> = (0..m).collect();
        order.shuffle(&mut rng);
        walk(&order, row)?;
        if options.antithetic {
            order.reverse();
            let mut reverse = vec![0.0; m];
            walk(&order, &mut reverse)?;
            for (r, b) in row.iter_mut().zip(&reverse) {
                *r = 0.5 * (*r + b);
            }
        }
        Ok(())
    })
    .map_err(|(_, failure): (usize, Failure<E>)| failure.into_error(&players))?;

    // Welford's update, in unit order, so the result is independent of how
    // the rows were filled.
    let mut mean = vec![0.0; m];
    let mut squares = vec![0.0; m];
    for (k, row) in contributions.chunks_exact(m).enumerate() {
        let n = (k + 1) as f64;
        for ((mu, s), &x) in mean.iter_mut().zip(squares.iter_mut()).zip(row) {
            let delta = x - *mu;
            *mu += delta / n;
            *s += delta * (x - *mu);
        }
    }
    let n = units as f64;
    let standard_errors = squares.iter().map(|s| (s / (n - 1.0) / n).sqrt()).collect();
    Ok(SampledShapley {
        players,
        values: mean,
        standard_errors,
        permutations: options.permutations,
        evaluations: 2 + (options.permutations as u64) * (m as u64 - 1),
    })
}
