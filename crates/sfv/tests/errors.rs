//! Bad tables and bad arguments get typed errors that name what is wrong.

use tactile_sfv::{Coalition, MAX_EXACT_PLAYERS, SfvError, SubsetScores};

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[test]
fn a_table_of_the_wrong_length_is_refused_with_both_lengths() {
    let err = SubsetScores::new(names(&["a", "b", "c"]), vec![0.0; 7]).unwrap_err();
    assert!(matches!(
        err,
        SfvError::WrongTableLength {
            players: 3,
            expected: 8,
            got: 7
        }
    ));
    assert_eq!(
        err.to_string(),
        "a score table for 3 players needs 2^3 = 8 scores, got 7"
    );
}

#[test]
fn a_table_for_a_different_number_of_players_is_refused() {
    let err = SubsetScores::new(names(&["a", "b", "c"]), vec![0.0; 16]).unwrap_err();
    assert!(matches!(
        err,
        SfvError::PlayerCountMismatch {
            names: 3,
            implied: 4,
            got: 16
        }
    ));
    assert!(err.to_string().contains("for 4 players"), "{err}");
}

#[test]
fn a_non_finite_score_is_refused_naming_its_coalition_and_members() {
    let mut v = vec![0.5; 16];
    v[0b1010] = f64::INFINITY;
    v[0b1100] = f64::NAN;
    let err = SubsetScores::new(names(&["p_x", "p_y", "f_x", "f_y"]), v).unwrap_err();
    match &err {
        SfvError::NonFiniteScore {
            coalition,
            members,
            value,
        } => {
            assert_eq!(*coalition, Coalition::from_bits(0b1010));
            assert_eq!(members, &["p_y", "f_y"]);
            assert_eq!(*value, f64::INFINITY);
        }
        other => panic!("unexpected {other:?}"),
    }
    assert_eq!(
        err.to_string(),
        "the score of coalition {p_y, f_y} (mask 10) is inf, not a finite number"
    );
}

#[test]
fn a_non_finite_empty_coalition_is_named_too() {
    let err = SubsetScores::new(names(&["a"]), vec![f64::NAN, 1.0]).unwrap_err();
    assert!(err.to_string().contains("{} (mask 0) is NaN"), "{err}");
}

#[test]
fn duplicate_names_are_refused_with_both_positions() {
    let err = SubsetScores::new(names(&["a", "b", "a"]), vec![0.0; 8]).unwrap_err();
    assert_eq!(err.to_string(), "players 0 and 2 are both named \"a\"");
}

#[test]
fn more_players_than_a_table_can_address_are_refused() {
    let many: Vec<String> = (0..=MAX_EXACT_PLAYERS).map(|i| i.to_string()).collect();
    let err = SubsetScores::new(many, vec![0.0; 4]).unwrap_err();
    assert!(matches!(err, SfvError::TooManyPlayers { max, .. } if max == MAX_EXACT_PLAYERS));
}

#[test]
fn interaction_arguments_are_checked() {
    let scores = SubsetScores::new(names(&["a", "b", "c"]), vec![0.0; 8]).unwrap();
    assert!(matches!(
        scores.interaction(0, 3),
        Err(SfvError::PlayerOutOfRange {
            player: 3,
            players: 3
        })
    ));
    assert!(matches!(
        scores.interaction(1, 1),
        Err(SfvError::SamePlayer { player: 1 })
    ));
    assert!(scores.interaction(2, 0).is_ok());
}

#[test]
fn lookups_outside_the_table_are_none() {
    let scores = SubsetScores::new(names(&["a", "b"]), vec![0.0, 1.0, 2.0, 3.0]).unwrap();
    assert_eq!(scores.score(Coalition::from_bits(3)), Some(3.0));
    assert_eq!(scores.score(Coalition::from_bits(4)), None);
    assert_eq!(scores.score(Coalition::from_bits(u64::MAX)), None);
    assert_eq!(scores.shapley().value_of("b"), Some(2.0));
    assert_eq!(scores.shapley().value_of("z"), None);
    let (players, table) = scores.into_parts();
    assert_eq!((players.len(), table.len()), (2, 4));
}

#[test]
fn coalitions_check_their_player_indices() {
    assert_eq!(Coalition::full(64).unwrap().bits(), u64::MAX);
    assert_eq!(Coalition::full(3).unwrap().bits(), 0b111);
    assert!(matches!(
        Coalition::full(65),
        Err(SfvError::TooManyPlayers { players: 65, .. })
    ));
    assert!(matches!(
        Coalition::from_players(&[1, 64]),
        Err(SfvError::PlayerOutOfRange { player: 64, .. })
    ));
    let c = Coalition::from_players(&[5, 1, 5]).unwrap();
    assert_eq!(c.members().collect::<Vec<_>>(), [1, 5]);
    assert_eq!(c.len(), 2);
    assert!(c.contains(5) && !c.contains(2) && !c.contains(200));
    assert!(Coalition::EMPTY.is_empty());
}
