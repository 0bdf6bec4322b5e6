use thiserror::Error;

use crate::coalition::Coalition;

/// Everything that can be wrong with the input of a Shapley computation.
#[derive(Debug, Clone, Error)]
#[non_exhaustive]
pub enum SfvError {
    /// More players than the operation supports: [`MAX_PLAYERS`](crate::MAX_PLAYERS)
    /// for coalitions and sampling, [`MAX_EXACT_PLAYERS`](crate::MAX_EXACT_PLAYERS)
    /// for an addressable table of `2^M` scores.
    #[error("{players} players exceed the limit of {max} for {what}")]
    TooManyPlayers {
        /// The number of players asked for.
        players: usize,
        /// The largest number supported.
        max: usize,
        /// What imposes the limit.
        what: &'static str,
    },
    /// The score table does not have `2^M` entries for the `M` named players,
    /// and its length is not a power of two either.
    #[error("a score table for {players} players needs 2^{players} = {expected} scores, got {got}")]
    WrongTableLength {
        /// The number of player names given.
        players: usize,
        /// `2^players`.
        expected: usize,
        /// The length of the table given.
        got: usize,
    },
    /// The table has `2^k` entries, a valid table for `k` players, but a
    /// different number of names was given.
    #[error(
        "{names} player names were given but the table of {got} = 2^{implied} scores is for {implied} players"
    )]
    PlayerCountMismatch {
        /// The number of player names given.
        names: usize,
        /// The number of players the table length implies.
        implied: usize,
        /// The length of the table given.
        got: usize,
    },
    /// Two players share a name, so a selection by name would be ambiguous.
    #[error("players {first} and {second} are both named {name:?}")]
    DuplicatePlayer {
        /// The repeated name.
        name: String,
        /// The index of its first occurrence.
        first: usize,
        /// The index of its second occurrence.
        second: usize,
    },
    /// A score (in a table, or returned by an oracle) is NaN or infinite.
    #[error(
        "the score of coalition {{{}}} (mask {coalition}) is {value}, not a finite number",
        members.join(", ")
    )]
    NonFiniteScore {
        /// The coalition whose score is not finite (bit `i` set = player `i` present).
        coalition: Coalition,
        /// The names of its members, in player order.
        members: Vec<String>,
        /// The offending value.
        value: f64,
    },
    /// The table of `2^players` scores would not fit in the memory available.
    #[error(
        "a table of 2^{players} scores needs {bytes} bytes but only {} are available",
        available.map_or_else(|| "fewer".to_owned(), |a| a.to_string())
    )]
    InsufficientMemory {
        /// The number of players.
        players: usize,
        /// The bytes the table needs.
        bytes: u128,
        /// The bytes the operating system reports as available, when it does.
        available: Option<u64>,
    },
    /// A player index is not below the number of players.
    #[error("player {player} does not exist in a game of {players} players")]
    PlayerOutOfRange {
        /// The index given.
        player: usize,
        /// The number of players.
        players: usize,
    },
    /// The pairwise interaction index was asked for a player with itself.
    #[error("the pairwise interaction index needs two distinct players, got {player} twice")]
    SamePlayer {
        /// The index given twice.
        player: usize,
    },
    /// A [`PlayerValues`](crate::PlayerValues) implementation returned a
    /// different number of values than of players.
    #[error("{values} values were given for {players} players")]
    ValueCountMismatch {
        /// The number of player names.
        players: usize,
        /// The number of values.
        values: usize,
    },
    /// A selection threshold is NaN or infinite.
    #[error("the selection threshold must be finite, got {threshold}")]
    InvalidThreshold {
        /// The threshold given.
        threshold: f64,
    },
    /// A top-k selection asked for more players than there are.
    #[error("cannot select the top {k} of {players} players")]
    TopKTooLarge {
        /// The `k` given.
        k: usize,
        /// The number of players.
        players: usize,
    },
    /// A cumulative share outside `[0, 1]` (or NaN).
    #[error("the cumulative share must lie in [0, 1], got {share}")]
    InvalidShare {
        /// The share given.
        share: f64,
    },
    /// The sampling estimator was asked for too few permutations to estimate
    /// a standard error, or an odd number with antithetic pairs.
    #[error("{permutations} permutations is not valid: {reason}")]
    InvalidPermutationCount {
        /// The number of permutations asked for.
        permutations: usize,
        /// What a valid count is.
        reason: &'static str,
    },
}

/// The failure of an oracle-driven computation ([`try_evaluate_all`](crate::try_evaluate_all),
/// [`try_sample_permutations`](crate::try_sample_permutations)): either the
/// input was invalid, or the caller's scoring closure failed.
///
/// When several coalitions fail (possibly on several threads), the one
/// reported is the one a sequential run would meet first, so the error does
/// not depend on the number of threads.
#[derive(Debug, Clone, Error)]
#[non_exhaustive]
pub enum OracleError<E> {
    /// The players, the memory needed, or a score returned was invalid.
    #[error(transparent)]
    Invalid(#[from] SfvError),
    /// The scoring closure returned an error for a coalition.
    #[error(
        "the scoring oracle failed on coalition {{{}}} (mask {coalition})",
        members.join(", ")
    )]
    Failed {
        /// The coalition being scored.
        coalition: Coalition,
        /// The names of its members, in player order.
        members: Vec<String>,
        /// The closure's error.
        #[source]
        source: E,
    },
}
