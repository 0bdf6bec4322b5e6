//! Oracle mode: every coalition scored exactly once, the same table on any
//! number of threads, and failures reported deterministically.

mod reference;

use std::fmt;
use std::sync::atomic::{AtomicU32, Ordering};

use reference::names;
use tactile_sfv::{Coalition, OracleError, Parallelism, SfvError, evaluate_all, try_evaluate_all};

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// A deterministic but irregular score, like a validation accuracy.
fn score(s: Coalition) -> f64 {
    let x = s.bits() as f64;
    0.5 + 0.3 * (x * 0.77).sin() * (s.len() as f64 / 9.0)
}

#[test]
fn nine_channels_take_512_evaluations_each_coalition_once() {
    let calls: Vec<AtomicU32> = (0..512).map(|_| AtomicU32::new(0)).collect();
    for parallelism in [Parallelism::Sequential, Parallelism::Rayon] {
        calls.iter().for_each(|c| c.store(0, Ordering::Relaxed));
        let evaluation = evaluate_all(
            names(9),
            |s| {
                calls[s.bits() as usize].fetch_add(1, Ordering::Relaxed);
                score(s)
            },
            parallelism,
        )
        .unwrap();
        assert_eq!(evaluation.evaluations(), 512);
        assert!(calls.iter().all(|c| c.load(Ordering::Relaxed) == 1));
        for (mask, &v) in evaluation.scores().scores().iter().enumerate() {
            assert_eq!(v, score(Coalition::from_bits(mask as u64)));
        }
    }
}

#[test]
fn the_table_and_its_values_do_not_depend_on_the_thread_count() {
    let sequential = evaluate_all(names(12), score, Parallelism::Sequential)
        .unwrap()
        .into_scores();
    for threads in [1, 2, 3, 4] {
        let parallel = pool(threads)
            .install(|| evaluate_all(names(12), score, Parallelism::Rayon))
            .unwrap()
            .into_scores();
        assert_eq!(parallel.scores(), sequential.scores(), "{threads} threads");
        assert_eq!(parallel.shapley(), sequential.shapley());
    }
}

#[test]
fn a_non_finite_score_names_the_lowest_such_coalition_on_any_thread_count() {
    let oracle = |s: Coalition| match s.bits() {
        37 => f64::NAN,
        300 | 511 => f64::INFINITY,
        _ => score(s),
    };
    let sequential = evaluate_all(names(9), oracle, Parallelism::Sequential).unwrap_err();
    for threads in [1, 2, 4] {
        let parallel = pool(threads)
            .install(|| evaluate_all(names(9), oracle, Parallelism::Rayon))
            .unwrap_err();
        assert_eq!(parallel.to_string(), sequential.to_string());
    }
    match sequential {
        SfvError::NonFiniteScore {
            coalition,
            members,
            value,
        } => {
            assert_eq!(coalition.bits(), 37);
            assert_eq!(members, ["player0", "player2", "player5"]);
            assert!(value.is_nan());
        }
        other => panic!("unexpected {other:?}"),
    }
}

#[derive(Debug, Clone, PartialEq)]
struct TrainingFailed(u64);

impl fmt::Display for TrainingFailed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "training diverged on mask {}", self.0)
    }
}

impl std::error::Error for TrainingFailed {}

#[test]
fn a_failing_oracle_reports_its_error_with_the_first_failing_coalition() {
    let oracle = |s: Coalition| {
        if s.bits() == 100 || s.bits() == 6 {
            Err(TrainingFailed(s.bits()))
        } else {
            Ok(score(s))
        }
    };
    for threads in [1, 2, 4] {
        let err = pool(threads)
            .install(|| try_evaluate_all(names(8), oracle, Parallelism::Rayon))
            .unwrap_err();
        match &err {
            OracleError::Failed {
                coalition,
                members,
                source,
            } => {
                assert_eq!(coalition.bits(), 6);
                assert_eq!(members, &["player1", "player2"]);
                assert_eq!(source, &TrainingFailed(6));
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(err.to_string().contains("{player1, player2} (mask 6)"));
        let source = std::error::Error::source(&err).unwrap();
        assert_eq!(source.to_string(), "training diverged on mask 6");
    }
}

#[test]
fn the_sequential_oracle_stops_at_the_first_failure() {
    let calls = AtomicU32::new(0);
    let err = try_evaluate_all(
        names(10),
        |s| {
            calls.fetch_add(1, Ordering::Relaxed);
            if s.bits() == 9 {
                Err(TrainingFailed(9))
            } else {
                Ok(1.0)
            }
        },
        Parallelism::Sequential,
    )
    .unwrap_err();
    assert!(matches!(err, OracleError::Failed { coalition, .. } if coalition.bits() == 9));
    assert_eq!(calls.load(Ordering::Relaxed), 10);
}

#[test]
fn too_many_players_are_refused_before_any_evaluation() {
    let calls = AtomicU32::new(0);
    let oracle = |_: Coalition| {
        calls.fetch_add(1, Ordering::Relaxed);
        0.0
    };
    let err = evaluate_all(names(70), oracle, Parallelism::Sequential).unwrap_err();
    assert!(
        matches!(err, SfvError::TooManyPlayers { players: 70, .. }),
        "{err}"
    );
    #[cfg(target_pointer_width = "64")]
    {
        // 2^44 scores are 128 TiB: addressable, but not in memory.
        let err = evaluate_all(names(44), oracle, Parallelism::Sequential).unwrap_err();
        assert!(
            matches!(err, SfvError::InsufficientMemory { players: 44, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("bytes"), "{err}");
    }
    assert_eq!(calls.load(Ordering::Relaxed), 0);
}

#[test]
fn duplicate_player_names_are_refused() {
    let players = vec!["p_x".to_owned(), "f_z".to_owned(), "p_x".to_owned()];
    let err = evaluate_all(players, score, Parallelism::Sequential).unwrap_err();
    assert!(
        matches!(&err, SfvError::DuplicatePlayer { name, first: 0, second: 2 } if name == "p_x"),
        "{err}"
    );
}

#[test]
fn a_game_without_players_scores_only_the_empty_coalition() {
    let evaluation = evaluate_all(Vec::new(), |_| 0.4, Parallelism::Rayon).unwrap();
    assert_eq!(evaluation.evaluations(), 1);
    assert_eq!(evaluation.scores().scores(), [0.4]);
    assert!(evaluation.scores().shapley().values().is_empty());
}
