//! Every exact value against an independent brute-force reference, in the
//! "problem" style: an arbitrary game plus a `check()` against the reference.
//! Shrunk failures are kept below as named tests.

mod reference;

use proptest::prelude::*;
use reference::{
    Game, banzhaf_by_definition, game, interaction_by_definition, range, shapley_by_permutations,
    shapley_by_subsets, tolerance,
};
use tactile_sfv::SubsetScores;

impl Game {
    fn check(&self) -> Result<(), TestCaseError> {
        let m = self.m;
        let v = &self.scores;
        let tol = tolerance(m, range(v));
        let scores = SubsetScores::new(self.names(), v.clone()).unwrap();

        let phi = scores.shapley();
        let reference = shapley_by_permutations(m, v);
        for (i, (&got, &want)) in phi.values().iter().zip(&reference).enumerate() {
            prop_assert!(
                (got - want).abs() <= tol,
                "shapley {i}: {got} vs {want} (tol {tol})"
            );
        }
        prop_assert!(phi.efficiency_residual().abs() <= tol);

        let beta = scores.banzhaf();
        for (i, (&got, &want)) in beta
            .values()
            .iter()
            .zip(&banzhaf_by_definition(m, v))
            .enumerate()
        {
            prop_assert!(
                (got - want).abs() <= tol,
                "banzhaf {i}: {got} vs {want} (tol {tol})"
            );
        }

        let matrix = scores.interaction_matrix();
        for i in 0..m {
            prop_assert_eq!(matrix.get(i, i), Some(phi.values()[i]));
            for j in 0..m {
                if i == j {
                    continue;
                }
                let want = interaction_by_definition(m, v, i, j);
                let pair = scores.interaction(i, j).unwrap();
                let entry = matrix.get(i, j).unwrap();
                prop_assert!(
                    (pair - want).abs() <= tol,
                    "pair ({i}, {j}): {pair} vs {want} (tol {tol})"
                );
                prop_assert!(
                    (entry - want).abs() <= tol,
                    "matrix ({i}, {j}): {entry} vs {want} (tol {tol})"
                );
                prop_assert_eq!(matrix.get(j, i), Some(entry));
            }
        }
        Ok(())
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn exact_values_agree_with_brute_force_up_to_seven_players(g in game(0..=7)) {
        g.check()?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// Beyond the size where `m!` orders can be walked, against the subset
    /// formula, which spans several chunks of the streaming pass.
    #[test]
    fn shapley_agrees_with_the_subset_formula_up_to_thirteen_players(g in game(8..=13)) {
        let tol = tolerance(g.m, range(&g.scores));
        let phi = SubsetScores::new(g.names(), g.scores.clone()).unwrap().shapley();
        for (got, want) in phi.values().iter().zip(shapley_by_subsets(g.m, &g.scores)) {
            prop_assert!((got - want).abs() <= tol, "{got} vs {want} (tol {tol})");
        }
        prop_assert!(phi.efficiency_residual().abs() <= tol);
    }
}

#[test]
fn a_game_without_players_has_no_values() {
    Game {
        m: 0,
        scores: vec![3.5],
    }
    .check()
    .unwrap();
}

#[test]
fn a_single_player_is_worth_the_whole_game() {
    let g = Game {
        m: 1,
        scores: vec![0.25, 1.0],
    };
    g.check().unwrap();
    let scores = SubsetScores::new(g.names(), g.scores).unwrap();
    assert_eq!(scores.shapley().values(), [0.75]);
    assert_eq!(scores.banzhaf().values(), [0.75]);
}

#[test]
fn a_large_offset_does_not_cost_accuracy_relative_to_the_range() {
    let m = 6;
    let scores: Vec<f64> = (0..1usize << m)
        .map(|s| 1e12 + 1e-3 * ((s * 37 % 11) as f64))
        .collect();
    Game { m, scores }.check().unwrap();
}

#[test]
fn the_permutation_reference_walks_every_order_once() {
    let perms = reference::permutations(5);
    assert_eq!(perms.len(), 120);
    let mut sorted = perms.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), 120);
}
