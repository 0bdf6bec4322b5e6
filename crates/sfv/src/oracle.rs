use std::convert::Infallible;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::coalition::{Coalition, member_names};
use crate::error::{OracleError, SfvError};
use crate::memory::allocate_table;
use crate::players::{MAX_EXACT_PLAYERS, validate_players};
use crate::table::SubsetScores;

/// Where oracle calls run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Parallelism {
    /// On the calling thread, in increasing order.
    #[default]
    Sequential,
    /// On the current rayon pool (choose its size with
    /// `rayon::ThreadPool::install`). Results are identical to a sequential
    /// run for a deterministic oracle: each result has its own slot, and
    /// reductions run afterwards in a fixed order.
    Rayon,
}

/// A table of scores built by calling an oracle once per coalition.
#[derive(Debug, Clone)]
pub struct Evaluation {
    scores: SubsetScores,
    evaluations: u64,
}

impl Evaluation {
    /// The scores.
    pub fn scores(&self) -> &SubsetScores {
        &self.scores
    }

    /// The scores, consuming `self`.
    pub fn into_scores(self) -> SubsetScores {
        self.scores
    }

    /// How many times the oracle was called: `2^M`, one per distinct
    /// coalition.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }
}

/// Scores every one of the `2^M` coalitions of `players` with `oracle`,
/// exactly once each, and returns the table.
///
/// For the paper's `M = 9` channels that is 512 trainings, where scoring
/// each (player, coalition) pair separately takes `M * 2^(M-1) * 2 = 4608`.
///
/// Errors: invalid names, a table too large for memory, or a non-finite
/// score (the lowest such coalition, whatever the parallelism).
pub fn evaluate_all<F>(
    players: Vec<String>,
    oracle: F,
    parallelism: Parallelism,
) -> Result<Evaluation, SfvError>
where
    F: Fn(Coalition) -> f64 + Sync,
{
    try_evaluate_all(players, |c| Ok::<_, Infallible>(oracle(c)), parallelism).map_err(
        |e| match e {
            OracleError::Invalid(e) => e,
            OracleError::Failed { source, .. } => match source {},
        },
    )
}

/// [`evaluate_all`] for a fallible oracle: the first failure (in coalition
/// order, whatever the parallelism) is returned with its coalition.
/// Coalitions above a known failure are not evaluated.
pub fn try_evaluate_all<F, E>(
    players: Vec<String>,
    oracle: F,
    parallelism: Parallelism,
) -> Result<Evaluation, OracleError<E>>
where
    F: Fn(Coalition) -> Result<f64, E> + Sync,
    E: Send,
{
    validate_players(&players, MAX_EXACT_PLAYERS, "an exact score table")?;
    let mut table = allocate_table(players.len())?;
    let evaluations = fill_rows(&mut table, 1, parallelism, |mask, slot| {
        let coalition = Coalition::from_bits(mask as u64);
        slot[0] = score(&oracle, coalition)?;
        Ok(())
    })
    .map_err(|(_, failure): (usize, Failure<E>)| failure.into_error(&players))?;
    let scores = SubsetScores::new(players, table)?;
    Ok(Evaluation {
        scores,
        evaluations: evaluations as u64,
    })
}

/// Why one oracle call did not produce a usable score.
#[derive(Debug)]
pub(crate) enum Failure<E> {
    NonFinite { coalition: Coalition, value: f64 },
    Oracle { coalition: Coalition, source: E },
}

impl<E> Failure<E> {
    pub(crate) fn into_error(self, players: &[String]) -> OracleError<E> {
        match self {
            Self::NonFinite { coalition, value } => SfvError::NonFiniteScore {
                coalition,
                members: member_names(coalition, players),
                value,
            }
            .into(),
            Self::Oracle { coalition, source } => OracleError::Failed {
                coalition,
                members: member_names(coalition, players),
                source,
            },
        }
    }
}

/// One oracle call, checked for a finite result.
pub(crate) fn score<F, E>(oracle: &F, coalition: Coalition) -> Result<f64, Failure<E>>
where
    F: Fn(Coalition) -> Result<f64, E>,
{
    match oracle(coalition) {
        Ok(value) if value.is_finite() => Ok(value),
        Ok(value) => Err(Failure::NonFinite { coalition, value }),
        Err(source) => Err(Failure::Oracle { coalition, source }),
    }
}

/// Fills `out` row by row (`row_len` entries each) with `f(row, &mut row_slice)`
/// and returns the number of rows filled. On failure, returns the failure of
/// the lowest failing row: rows above a known failure are skipped, rows below
/// it all run, so the answer is the one a sequential run gives.
pub(crate) fn fill_rows<T, F>(
    out: &mut [f64],
    row_len: usize,
    parallelism: Parallelism,
    f: F,
) -> Result<usize, (usize, T)>
where
    F: Fn(usize, &mut [f64]) -> Result<(), T> + Sync,
    T: Send,
{
    if row_len == 0 {
        return Ok(0);
    }
    match parallelism {
        Parallelism::Sequential => {
            for (row, slice) in out.chunks_exact_mut(row_len).enumerate() {
                f(row, slice).map_err(|e| (row, e))?;
            }
            Ok(out.len() / row_len)
        }
        Parallelism::Rayon => {
            let lowest_failure = AtomicUsize::new(usize::MAX);
            let failure: Mutex<Option<(usize, T)>> = Mutex::new(None);
            out.par_chunks_exact_mut(row_len)
                .enumerate()
                .for_each(|(row, slice)| {
                    if row > lowest_failure.load(Ordering::Acquire) {
                        return;
                    }
                    if let Err(e) = f(row, slice) {
                        lowest_failure.fetch_min(row, Ordering::AcqRel);
                        // A poisoned lock means another closure panicked;
                        // that panic propagates out of for_each regardless.
                        if let Ok(mut slot) = failure.lock()
                            && slot.as_ref().is_none_or(|(r, _)| row < *r)
                        {
                            *slot = Some((row, e));
                        }
                    }
                });
            match failure.into_inner() {
                Ok(Some(found)) => Err(found),
                _ => Ok(out.len() / row_len),
            }
        }
    }
}
