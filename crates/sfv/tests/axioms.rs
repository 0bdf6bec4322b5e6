//! The axioms that characterise the Shapley value (and the matching
//! properties of the Banzhaf value and the interaction index), as property
//! tests over random games of up to 11 players.

mod reference;

use proptest::prelude::*;
use reference::{
    Game, game, input_rounding, max_abs, range, relabel, swap_bits, tolerance, with_null_player,
};
use tactile_sfv::SubsetScores;

fn table(m: usize, v: Vec<f64>) -> SubsetScores {
    SubsetScores::new(reference::names(m), v).unwrap()
}

fn close(a: &[f64], b: &[f64], tol: f64) -> Result<(), TestCaseError> {
    prop_assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        prop_assert!((x - y).abs() <= tol, "entry {i}: {x} vs {y} (tol {tol})");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn shapley_values_add_up_to_the_grand_coalitions_gain(g in game(0..=11)) {
        let tol = tolerance(g.m, range(&g.scores));
        let phi = table(g.m, g.scores.clone()).shapley();
        let gain = g.scores[g.scores.len() - 1] - g.scores[0];
        let total: f64 = phi.values().iter().sum();
        prop_assert!((total - gain).abs() <= tol, "{total} vs {gain}");
        prop_assert!(phi.efficiency_residual().abs() <= tol);
        // The residual is the computed discrepancy, not a constant zero.
        prop_assert!((phi.efficiency_residual() - (total - gain)).abs() <= tol);
    }

    #[test]
    fn interchangeable_players_get_equal_values(
        g in game(2..=10),
        pick in (any::<prop::sample::Index>(), any::<prop::sample::Index>()),
    ) {
        let i = pick.0.index(g.m);
        let j = (i + 1 + pick.1.index(g.m - 1)) % g.m;
        // Averaging v with its i<->j mirror makes i and j interchangeable.
        let v: Vec<f64> = (0..g.scores.len())
            .map(|s| 0.5 * (g.scores[s] + g.scores[swap_bits(s, i, j)]))
            .collect();
        let tol = tolerance(g.m, range(&v));
        let scores = table(g.m, v);
        let phi = scores.shapley();
        prop_assert!((phi.values()[i] - phi.values()[j]).abs() <= tol);
        let beta = scores.banzhaf();
        prop_assert!((beta.values()[i] - beta.values()[j]).abs() <= tol);
        let matrix = scores.interaction_matrix();
        for k in (0..g.m).filter(|&k| k != i && k != j) {
            let (a, b) = (matrix.get(i, k).unwrap(), matrix.get(j, k).unwrap());
            prop_assert!((a - b).abs() <= tol, "I({i},{k}) = {a} vs I({j},{k}) = {b}");
        }
    }

    #[test]
    fn a_null_player_gets_zero_and_changes_nobody_elses_value(
        g in game(0..=9),
        k in any::<prop::sample::Index>(),
    ) {
        let k = k.index(g.m + 1);
        let v = with_null_player(g.m, &g.scores, k);
        let tol = tolerance(g.m + 1, range(&v));
        let bigger = table(g.m + 1, v);
        let smaller = table(g.m, g.scores.clone());

        let phi = bigger.shapley();
        prop_assert!(phi.values()[k].abs() <= tol, "null player's value {}", phi.values()[k]);
        let mut others = phi.values().to_vec();
        others.remove(k);
        close(&others, smaller.shapley().values(), tol)?;

        let beta = bigger.banzhaf();
        prop_assert!(beta.values()[k].abs() <= tol);
        let mut others = beta.values().to_vec();
        others.remove(k);
        close(&others, smaller.banzhaf().values(), tol)?;

        let matrix = bigger.interaction_matrix();
        for j in (0..=g.m).filter(|&j| j != k) {
            prop_assert!(matrix.get(k, j).unwrap().abs() <= tol);
            prop_assert!(bigger.interaction(k, j).unwrap().abs() <= tol);
        }
    }

    #[test]
    fn values_are_linear_in_the_game(
        (a, b) in (game(0..=10), -4.0..4.0f64, -4.0..4.0f64)
            .prop_flat_map(|(a, x, y)| {
                let m = a.m;
                (Just((a, x, y)), game(m..=m))
            })
            .prop_map(|((a, x, y), b)| ((a, x), (b, y))),
    ) {
        let ((ga, x), (gb, y)) = (a, b);
        let m = ga.m;
        let mixed: Vec<f64> = ga.scores.iter().zip(&gb.scores).map(|(p, q)| x * p + y * q).collect();
        let tol = tolerance(m, x.abs() * range(&ga.scores) + y.abs() * range(&gb.scores) + range(&mixed))
            + input_rounding(x.abs() * max_abs(&ga.scores) + y.abs() * max_abs(&gb.scores));
        let (ta, tb, tm) = (table(m, ga.scores), table(m, gb.scores), table(m, mixed));
        let combine = |p: &[f64], q: &[f64]| -> Vec<f64> {
            p.iter().zip(q).map(|(p, q)| x * p + y * q).collect()
        };
        close(tm.shapley().values(), &combine(ta.shapley().values(), tb.shapley().values()), tol)?;
        close(tm.banzhaf().values(), &combine(ta.banzhaf().values(), tb.banzhaf().values()), tol)?;
        close(
            tm.interaction_matrix().as_slice(),
            &combine(ta.interaction_matrix().as_slice(), tb.interaction_matrix().as_slice()),
            tol,
        )?;
    }

    #[test]
    fn relabelling_the_players_relabels_the_values(
        (g, perm) in game(1..=9).prop_flat_map(|g| {
            let m = g.m;
            (Just(g), Just((0..m).collect::<Vec<usize>>()).prop_shuffle())
        }),
    ) {
        let tol = tolerance(g.m, range(&g.scores));
        let original = table(g.m, g.scores.clone());
        let moved = table(g.m, relabel(&g.scores, &perm));
        let (phi, phi_moved) = (original.shapley(), moved.shapley());
        let (beta, beta_moved) = (original.banzhaf(), moved.banzhaf());
        let (im, im_moved) = (original.interaction_matrix(), moved.interaction_matrix());
        for i in 0..g.m {
            prop_assert!((phi.values()[i] - phi_moved.values()[perm[i]]).abs() <= tol);
            prop_assert!((beta.values()[i] - beta_moved.values()[perm[i]]).abs() <= tol);
            for j in 0..g.m {
                let d = im.get(i, j).unwrap() - im_moved.get(perm[i], perm[j]).unwrap();
                prop_assert!(d.abs() <= tol);
            }
        }
    }

    #[test]
    fn a_dummy_player_is_worth_exactly_what_it_adds(
        g in game(0..=9),
        k in any::<prop::sample::Index>(),
        c in -10.0..10.0f64,
    ) {
        let k = k.index(g.m + 1);
        let v: Vec<f64> = with_null_player(g.m, &g.scores, k)
            .iter()
            .enumerate()
            .map(|(s, x)| x + if s >> k & 1 == 1 { c } else { 0.0 })
            .collect();
        let tol = tolerance(g.m + 1, range(&v)) + input_rounding(max_abs(&v));
        let scores = table(g.m + 1, v);
        prop_assert!((scores.shapley().values()[k] - c).abs() <= tol);
        prop_assert!((scores.banzhaf().values()[k] - c).abs() <= tol);
    }

    #[test]
    fn adding_a_constant_to_every_score_changes_nothing(g in game(0..=10), c in -1e6..1e6f64) {
        let shifted: Vec<f64> = g.scores.iter().map(|x| x + c).collect();
        let tol = tolerance(g.m, range(&g.scores) + range(&shifted)) + input_rounding(max_abs(&shifted));
        let (a, b) = (table(g.m, g.scores.clone()), table(g.m, shifted));
        close(a.shapley().values(), b.shapley().values(), tol)?;
        close(a.banzhaf().values(), b.banzhaf().values(), tol)?;
    }
}

#[test]
fn the_interaction_matrix_is_exactly_symmetric() {
    let m = 12;
    let v: Vec<f64> = (0..1usize << m)
        .map(|s| ((s as f64) * 0.618).sin() + s.count_ones() as f64)
        .collect();
    let matrix = table(m, v).interaction_matrix();
    for i in 0..m {
        for j in 0..m {
            assert_eq!(matrix.get(i, j), matrix.get(j, i));
        }
    }
    assert_eq!(matrix.get(m, 0), None);
    assert_eq!(matrix.row(m), None);
    assert_eq!(matrix.row(3).unwrap().len(), m);
}

#[test]
fn a_random_game_is_not_accidentally_symmetric() {
    // Guards the symmetry property above against vacuity: without the
    // mirroring, two players' values differ.
    let g = Game {
        m: 3,
        scores: vec![0.0, 0.1, 0.5, 0.9, 0.2, 0.3, 0.4, 1.0],
    };
    let phi = table(g.m, g.scores).shapley();
    assert!((phi.values()[0] - phi.values()[1]).abs() > 1e-3);
}

/// Shrunk from `a_dummy_player_is_worth_exactly_what_it_adds`: on scores near
/// 1e9, adding the dummy's worth rounds each score by up to 1e9 * eps, which
/// the tolerance must (and now does) allow for.
#[test]
fn a_dummy_player_on_a_billion_offset_is_exact_up_to_input_rounding() {
    let (m, k, c) = (8, 0, 0.123_456_789);
    let v: Vec<f64> = with_null_player(m, &[1e9; 256], k)
        .iter()
        .enumerate()
        .map(|(s, x)| x + if s >> k & 1 == 1 { c } else { 0.0 })
        .collect();
    let tol = tolerance(m + 1, range(&v)) + input_rounding(max_abs(&v));
    let phi = table(m + 1, v).shapley();
    assert!((phi.values()[k] - c).abs() <= tol);
    assert!(phi.values()[1..].iter().all(|x| x.abs() <= tol));
}
