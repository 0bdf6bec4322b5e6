"""Bindings of tactile-sfv, checked against brute-force definitions in Python."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from tactile import (
    PAPER_THRESHOLD,
    Selection,
    SfvError,
    SubsetScores,
    TactileError,
    evaluate_all,
    sample_permutations,
)


def _names(m: int) -> list[str]:
    return [f"c{i}" for i in range(m)]


def _brute_shapley(scores: np.ndarray, m: int) -> np.ndarray:
    phi = np.zeros(m)
    for order in itertools.permutations(range(m)):
        mask = 0
        for player in order:
            phi[player] += scores[mask | (1 << player)] - scores[mask]
            mask |= 1 << player
    return phi / math.factorial(m)


def _brute_banzhaf(scores: np.ndarray, m: int) -> np.ndarray:
    beta = np.zeros(m)
    for i in range(m):
        for mask in range(1 << m):
            if not mask & (1 << i):
                beta[i] += scores[mask | (1 << i)] - scores[mask]
    return beta / 2 ** (m - 1)


def _brute_interaction(scores: np.ndarray, m: int, i: int, j: int) -> float:
    total = 0.0
    for t in range(1 << m):
        if t & (1 << i) or t & (1 << j):
            continue
        s = bin(t).count("1")
        w = math.factorial(s) * math.factorial(m - s - 2) / math.factorial(m - 1)
        total += w * (scores[t | 1 << i | 1 << j] - scores[t | 1 << i] - scores[t | 1 << j] + scores[t])
    return total


def test_shapley_banzhaf_and_interaction_agree_with_brute_force(rng: np.random.Generator) -> None:
    m = 6
    scores = rng.uniform(0.0, 1.0, size=1 << m)
    table = SubsetScores(_names(m), scores)
    phi = table.shapley()
    assert phi.values.shape == (m,)
    assert phi.players == _names(m)
    tol = 64 * m * np.finfo(float).eps
    np.testing.assert_allclose(phi.values, _brute_shapley(scores, m), rtol=0, atol=tol)
    assert abs(phi.efficiency_residual) <= tol
    np.testing.assert_allclose(table.banzhaf().values, _brute_banzhaf(scores, m), rtol=0, atol=tol)
    assert table.interaction(1, 4) == pytest.approx(_brute_interaction(scores, m, 1, 4), abs=tol)
    matrix = table.interaction_matrix()
    assert matrix.shape == (m, m)
    np.testing.assert_allclose(np.diag(matrix), phi.values, atol=tol)
    np.testing.assert_allclose(matrix[2, 5], _brute_interaction(scores, m, 2, 5), atol=tol)
    np.testing.assert_allclose(matrix, matrix.T, atol=tol)


def test_the_glove_game_splits_the_value_in_closed_form() -> None:
    # Players 0 and 1 hold left gloves, player 2 a right glove; a pair is worth 1.
    def v(mask: int) -> float:
        left = (mask & 1) + ((mask >> 1) & 1)
        right = (mask >> 2) & 1
        return float(min(left, right))

    table = evaluate_all(["left_a", "left_b", "right"], v)
    np.testing.assert_allclose(table.shapley().values, [1 / 6, 1 / 6, 2 / 3], atol=1e-15)
    assert table.score(0b101) == 1.0
    assert table.score(1 << 3) is None
    assert len(table) == 8 and table.player_count == 3
    np.testing.assert_array_equal(table.scores, [v(mask) for mask in range(8)])


def test_the_oracle_is_called_once_per_coalition_and_parallel_runs_agree(rng: np.random.Generator) -> None:
    m = 7
    weights = rng.uniform(size=m)
    calls: list[int] = []

    def v(mask: int) -> float:
        calls.append(mask)
        return float(sum(weights[i] for i in range(m) if mask >> i & 1) ** 1.5)

    sequential = evaluate_all(_names(m), v)
    assert sorted(calls) == list(range(1 << m))
    calls.clear()
    parallel = evaluate_all(_names(m), v, parallel=True)
    assert sorted(calls) == list(range(1 << m))
    np.testing.assert_array_equal(sequential.scores, parallel.scores)


def test_an_oracle_exception_becomes_sfv_error_naming_the_coalition_with_the_cause_kept() -> None:
    def v(mask: int) -> float:
        if mask == 0b011:
            raise RuntimeError("training diverged")
        return 0.0

    with pytest.raises(SfvError, match=r"coalition \{a, b\} \(mask") as info:
        evaluate_all(["a", "b", "c"], v)
    assert isinstance(info.value.__cause__, RuntimeError)
    assert "training diverged" in str(info.value.__cause__)


def test_non_finite_scores_and_bad_tables_raise_sfv_error() -> None:
    with pytest.raises(SfvError, match=r"coalition \{b\}.*nan|coalition \{b\}.*NaN"):
        evaluate_all(["a", "b"], lambda mask: math.nan if mask == 0b10 else 1.0)
    with pytest.raises(SfvError, match=r"2\^3 = 8 scores, got 7"):
        SubsetScores(["a", "b", "c"], np.zeros(7))
    with pytest.raises(SfvError, match=r"both named \"a\""):
        SubsetScores(["a", "a"], np.zeros(4))
    scores = np.zeros(4)
    scores[3] = np.inf
    with pytest.raises(SfvError, match=r"\{a, b\}"):
        SubsetScores(["a", "b"], scores)
    with pytest.raises(SfvError, match=r"two distinct players"):
        SubsetScores(["a", "b"], np.zeros(4)).interaction(1, 1)
    assert issubclass(SfvError, TactileError)


def test_permutation_sampling_is_seeded_and_close_to_the_exact_values(rng: np.random.Generator) -> None:
    m = 8
    scores = rng.uniform(size=1 << m)
    exact = SubsetScores(_names(m), scores).shapley().values
    estimate = sample_permutations(_names(m), lambda mask: float(scores[mask]), 4000, seed=11, antithetic=True)
    assert estimate.values.shape == estimate.standard_errors.shape == (m,)
    assert estimate.permutations == 4000
    assert estimate.evaluations > 0
    assert np.all(np.abs(estimate.values - exact) <= 5 * estimate.standard_errors + 1e-12)
    again = sample_permutations(_names(m), lambda mask: float(scores[mask]), 4000, seed=11, antithetic=True, parallel=True)
    np.testing.assert_array_equal(again.values, estimate.values)
    with pytest.raises(SfvError, match=r"even"):
        sample_permutations(_names(m), lambda mask: 0.0, 5, seed=0, antithetic=True)


def test_selection_by_threshold_rank_and_share_in_rank_order() -> None:
    # Additive game: each channel's Shapley value is its weight.
    weights = [0.05, 0.30, 0.12, 0.40, 0.15]
    table = evaluate_all(_names(5), lambda mask: sum(w for i, w in enumerate(weights) if mask >> i & 1))
    phi = table.shapley()
    np.testing.assert_allclose(phi.values, weights, atol=1e-14)
    chosen = Selection.threshold(phi)
    assert PAPER_THRESHOLD == 0.1
    assert chosen.names == ["c3", "c1", "c4", "c2"]
    assert chosen.indices == [3, 1, 4, 2]
    assert chosen.mask == 0b11110
    np.testing.assert_allclose(chosen.values, [0.40, 0.30, 0.15, 0.12], atol=1e-14)
    assert len(Selection.threshold(phi, 0.2)) == 2
    assert Selection.top_k(phi, 2).names == ["c3", "c1"]
    assert Selection.cumulative_share(phi, 0.6).names == ["c3", "c1"]
    assert Selection.top_k(table.banzhaf(), 1).names == ["c3"]
    with pytest.raises(SfvError, match=r"top 6 of 5"):
        Selection.top_k(phi, 6)
    with pytest.raises(SfvError, match=r"\[0, 1\]"):
        Selection.cumulative_share(phi, 1.5)
    with pytest.raises(SfvError, match=r"finite"):
        Selection.threshold(phi, math.nan)


def test_selection_accepts_any_object_with_players_and_values() -> None:
    class Values:
        players = ["a", "b", "c"]
        values = np.array([0.2, 0.5, 0.2])

    assert Selection.top_k(Values(), 3).names == ["b", "a", "c"]
