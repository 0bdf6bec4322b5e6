//! Exact Shapley feature values (SFV) over a table of subset scores.
//!
//! # The game
//! `M` players (in tactile: the input channels of a predictor) and a score
//! `v(S)` for every coalition `S` of them (the validation score of a
//! predictor that sees only the channels in `S`; `v(empty)` predicts the
//! training mean). Coalitions are bitmasks ([`Coalition`]): bit `i` set means
//! player `i` is present, and the mask is the index into the table of `2^M`
//! scores ([`SubsetScores`]).
//!
//! # What is computed
//! With `s = |S|` and `N` the set of all players:
//!
//! * Shapley value ([`SubsetScores::shapley`]):
//!   `phi_i = sum over S in N - {i} of s!(M-s-1)!/M! [v(S + i) - v(S)]`,
//!   the average marginal contribution of `i` over all orders of the players.
//!   It is the only attribution that is efficient (`sum_i phi_i = v(N) - v(empty)`),
//!   symmetric, linear and zero for null players. The difference of the two
//!   sides of the efficiency identity is returned as a rounding diagnostic.
//! * Banzhaf value ([`SubsetScores::banzhaf`]):
//!   `beta_i = 2^-(M-1) sum over S in N - {i} of [v(S + i) - v(S)]`.
//! * Shapley interaction index of a pair (Grabisch and Roubens, 1999;
//!   [`SubsetScores::interaction`], [`SubsetScores::interaction_matrix`]):
//!   `I_ij = sum over T in N - {i, j} of t!(M-t-2)!/(M-1)! [v(T+i+j) - v(T+i) - v(T+j) + v(T)]`,
//!   positive for complements, negative for substitutes, zero for a null player.
//!
//! # How
//! Regrouping each definition by coalition turns it into weighted sums of the
//! form `sum over S containing i of c(|S|) v(S)`. All `M` of them come out of
//! one streaming pass over the table that folds bits away in L1-sized chunks
//! (a pairwise summation), so the Shapley and Banzhaf values cost O(2^M)
//! operations where the textbook loop over (coalition, player) pairs costs
//! O(M * 2^M); the interaction matrix costs O(M * 2^M).
//! The weights `s!(M-s-1)!/M! = 1/(M * C(M-1, s))` come from exact integer
//! binomials (no factorial overflow), and the sums run on scores shifted by
//! the midpoint of their range and scaled by a power of two, so the rounding
//! error is relative to the range of the scores and nothing overflows.
//!
//! # Oracle mode and sampling
//! [`evaluate_all`] scores each of the `2^M` coalitions exactly once with a
//! closure (512 calls for the paper's 9 channels, where its code trains
//! 4,608 models), optionally on a rayon pool with results independent of the
//! thread count. For games too large to tabulate, [`sample_permutations`]
//! estimates the Shapley values from seeded random orders (optionally in
//! antithetic pairs) with standard errors, from the closure alone.
//!
//! # Selection
//! [`Selection`] keeps players by threshold (the paper's `phi >= 0.1`,
//! [`PAPER_THRESHOLD`]), by rank (top-k), or by cumulative share, always in
//! the order value descending, then player index ascending.
//!
//! # Example
//! ```
//! use tactile_sfv::{evaluate_all, Parallelism, Selection, PAPER_THRESHOLD};
//!
//! # fn main() -> Result<(), tactile_sfv::SfvError> {
//! let players = vec!["p_x".to_owned(), "v_x".to_owned(), "f_x".to_owned(), "f_y".to_owned()];
//! // p_x is worth 0.5 alone; v_x and f_x are worth 0.3 only together; f_y is noise.
//! let game = |s: tactile_sfv::Coalition| {
//!     0.5 * f64::from(u8::from(s.contains(0)))
//!         + 0.3 * f64::from(u8::from(s.contains(1) && s.contains(2)))
//! };
//! let evaluation = evaluate_all(players, game, Parallelism::Sequential)?;
//! assert_eq!(evaluation.evaluations(), 16);
//!
//! let scores = evaluation.scores();
//! let phi = scores.shapley();
//! assert!((phi.values()[0] - 0.5).abs() < 1e-12);
//! assert!((phi.values()[1] - 0.15).abs() < 1e-12);
//! assert!(phi.values()[3].abs() < 1e-12);
//! assert!(phi.efficiency_residual().abs() < 1e-12);
//!
//! let selected = Selection::threshold(&phi, PAPER_THRESHOLD)?;
//! assert_eq!(selected.names(), ["p_x", "v_x", "f_x"]);
//! assert!((scores.interaction(1, 2)? - 0.3).abs() < 1e-12);
//! # Ok(())
//! # }
//! ```
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod coalition;
mod error;
mod memory;
mod oracle;
mod players;
mod sampling;
mod selection;
mod sums;
mod table;
mod values;
mod weights;

pub use coalition::{Coalition, MAX_PLAYERS, Members};
pub use error::{OracleError, SfvError};
pub use oracle::{Evaluation, Parallelism, evaluate_all, try_evaluate_all};
pub use players::MAX_EXACT_PLAYERS;
pub use sampling::{SampledShapley, SamplingOptions, sample_permutations, try_sample_permutations};
pub use selection::{PAPER_THRESHOLD, Selection};
pub use table::SubsetScores;
pub use values::{BanzhafValues, InteractionMatrix, PlayerValues, ShapleyValues};
