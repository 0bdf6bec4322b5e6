//! Selecting channels by their values: threshold, top-k and cumulative
//! share, with deterministic tie-breaking.

use tactile_sfv::{
    Coalition, PAPER_THRESHOLD, Parallelism, PlayerValues, Selection, SfvError, SubsetScores,
    evaluate_all,
};

/// Values given directly, as any attribution method could produce them.
struct Given {
    players: Vec<String>,
    values: Vec<f64>,
}

impl PlayerValues for Given {
    fn players(&self) -> &[String] {
        &self.players
    }
    fn values(&self) -> &[f64] {
        &self.values
    }
}

fn given(values: &[f64]) -> Given {
    Given {
        players: (0..values.len()).map(|i| format!("c{i}")).collect(),
        values: values.to_vec(),
    }
}

const CHANNELS: [&str; 9] = [
    "p_x", "p_y", "p_z", "v_x", "v_y", "v_z", "f_x", "f_y", "f_z",
];

/// An additive 9-channel game on a [0, 1] accuracy scale, shaped like the
/// paper's result: Force Y and Position Z highest, six channels above 0.1.
fn paper_like() -> SubsetScores {
    let worth = [0.02, 0.05, 0.135, 0.11, 0.03, 0.105, 0.12, 0.14, 0.125];
    let players = CHANNELS.iter().map(|s| s.to_string()).collect();
    evaluate_all(
        players,
        |s: Coalition| 0.06 + s.members().map(|i| worth[i]).sum::<f64>(),
        Parallelism::Sequential,
    )
    .unwrap()
    .into_scores()
}

#[test]
fn the_paper_threshold_keeps_six_of_nine_channels_in_rank_order() {
    let phi = paper_like().shapley();
    let selected = Selection::threshold(&phi, PAPER_THRESHOLD).unwrap();
    assert_eq!(selected.names(), ["f_y", "p_z", "f_z", "f_x", "v_x", "v_z"]);
    assert_eq!(selected.indices(), [7, 2, 8, 6, 3, 5]);
    assert_eq!(selected.len(), 6);
    assert!(selected.values().windows(2).all(|w| w[0] >= w[1]));
    assert_eq!(selected.coalition().bits(), 0b1_1110_1100);
    assert_eq!(
        selected.coalition(),
        Coalition::from_players(&[2, 3, 5, 6, 7, 8]).unwrap()
    );
}

#[test]
fn ties_are_broken_by_player_index() {
    let v = given(&[0.2, 0.5, 0.2, 0.5, -0.0, 0.0]);
    assert_eq!(
        Selection::top_k(&v, 6).unwrap().indices(),
        [1, 3, 0, 2, 4, 5]
    );
    assert_eq!(Selection::top_k(&v, 3).unwrap().indices(), [1, 3, 0]);
    assert_eq!(
        Selection::threshold(&v, 0.2).unwrap().indices(),
        [1, 3, 0, 2]
    );
    assert_eq!(
        Selection::threshold(&v, 0.0).unwrap().indices(),
        [1, 3, 0, 2, 4, 5]
    );
}

#[test]
fn top_k_takes_exactly_k_and_refuses_more_than_there_are() {
    let phi = paper_like().shapley();
    assert!(Selection::top_k(&phi, 0).unwrap().is_empty());
    assert_eq!(Selection::top_k(&phi, 2).unwrap().names(), ["f_y", "p_z"]);
    assert_eq!(Selection::top_k(&phi, 9).unwrap().len(), 9);
    assert!(matches!(
        Selection::top_k(&phi, 10),
        Err(SfvError::TopKTooLarge { k: 10, players: 9 })
    ));
}

#[test]
fn cumulative_share_takes_the_fewest_leaders_that_reach_it() {
    let v = given(&[0.1, 0.4, -0.2, 0.3, 0.2, 0.0]);
    // Positive total 1.0: 0.4 reaches 40 %, 0.4 + 0.3 reaches 70 %.
    assert_eq!(Selection::cumulative_share(&v, 0.4).unwrap().indices(), [1]);
    assert_eq!(
        Selection::cumulative_share(&v, 0.41).unwrap().indices(),
        [1, 3]
    );
    assert_eq!(
        Selection::cumulative_share(&v, 0.7).unwrap().indices(),
        [1, 3]
    );
    assert_eq!(
        Selection::cumulative_share(&v, 0.95).unwrap().indices(),
        [1, 3, 4, 0]
    );
    // A share of 1 takes every positive player, never the zero or negative ones.
    assert_eq!(
        Selection::cumulative_share(&v, 1.0).unwrap().indices(),
        [1, 3, 4, 0]
    );
    assert!(Selection::cumulative_share(&v, 0.0).unwrap().is_empty());
    assert!(
        Selection::cumulative_share(&given(&[-1.0, 0.0]), 0.5)
            .unwrap()
            .is_empty()
    );
}

#[test]
fn invalid_selection_arguments_are_refused() {
    let v = given(&[0.1, 0.2]);
    for t in [f64::NAN, f64::INFINITY] {
        assert!(matches!(
            Selection::threshold(&v, t),
            Err(SfvError::InvalidThreshold { .. })
        ));
    }
    for share in [f64::NAN, -0.1, 1.5] {
        assert!(matches!(
            Selection::cumulative_share(&v, share),
            Err(SfvError::InvalidShare { .. })
        ));
    }
    let lopsided = Given {
        players: vec!["a".into()],
        values: vec![0.1, 0.2],
    };
    assert!(matches!(
        Selection::top_k(&lopsided, 1),
        Err(SfvError::ValueCountMismatch {
            players: 1,
            values: 2
        })
    ));
}

#[test]
fn nan_values_rank_last_and_are_never_above_a_threshold() {
    let v = given(&[f64::NAN, 0.3, 0.1]);
    assert_eq!(Selection::top_k(&v, 3).unwrap().indices(), [1, 2, 0]);
    assert_eq!(Selection::threshold(&v, -1.0).unwrap().indices(), [1, 2]);
}

#[test]
fn banzhaf_values_select_the_same_way() {
    let beta = paper_like().banzhaf();
    let selected = Selection::threshold(&beta, PAPER_THRESHOLD).unwrap();
    assert_eq!(selected.names()[0], "f_y");
    assert_eq!(selected.len(), 6);
}
