"""SFV subset scoring and values; the LeFo baseline's KSG estimator."""

import math

import numpy as np
import pytest

from tactile.data import simulate
from tactile.lefo import ksg_mi
from tactile.native import shapley_values
from tactile.sfv import SubsetTable, agreement, score_subsets_gp, sfv_result


def test_shapley_values_of_an_additive_game_are_its_weights():
    w = np.array([0.3, -0.1, 0.05, 0.2])
    scores = np.array([sum(w[i] for i in range(4) if m >> i & 1) for m in range(16)]) + 0.4
    np.testing.assert_allclose(shapley_values(scores, list("abcd")), w, atol=1e-12)


def test_shapley_values_match_brute_force_over_permutations():
    from itertools import permutations

    rng = np.random.default_rng(0)
    m = 4
    scores = rng.uniform(size=1 << m)
    brute = np.zeros(m)
    perms = list(permutations(range(m)))
    for p in perms:
        mask = 0
        for a in p:
            brute[a] += scores[mask | 1 << a] - scores[mask]
            mask |= 1 << a
    np.testing.assert_allclose(shapley_values(scores, list("abcd")), brute / len(perms), atol=1e-12)


def test_selection_keeps_the_threshold_and_at_least_the_top_k():
    w = np.array([0.3, 0.02, 0.15, 0.01])
    scores = np.array([sum(w[i] for i in range(4) if m >> i & 1) for m in range(16)])
    res = sfv_result(SubsetTable(list("abcd"), scores, "test", 0.0), threshold=0.1, min_keep=1)
    assert res["selected"] == ["a", "c"]
    res = sfv_result(SubsetTable(list("abcd"), scores, "test", 0.0), threshold=0.5, min_keep=3)
    assert res["selected"] == ["a", "b", "c"]
    assert abs(res["efficiency_residual"]) < 1e-12


def test_agreement_of_identical_results_is_perfect():
    w = np.array([0.3, 0.02, 0.15, 0.01])
    scores = np.array([sum(w[i] for i in range(4) if m >> i & 1) for m in range(16)])
    a = sfv_result(SubsetTable(list("abcd"), scores, "gp", 0.0))
    b = sfv_result(SubsetTable(list("abcd"), scores, "nn", 0.0))
    g = agreement(a, b)
    assert g["jaccard"] == 1.0 and g["spearman"] == pytest.approx(1.0)


def test_gp_scorer_scores_every_subset_and_more_channels_help_on_a_simulated_task():
    rec = simulate("tapping-max-stiffness-z", 6.0, seed=1)
    table = score_subsets_gp(rec, "operator", n_opt=60, n_cond=80, n_scale=300)
    assert table.scores.shape == (512,)
    assert np.isfinite(table.scores).all() and (table.scores >= 0).all() and (table.scores <= 1).all()
    full, empty = table.scores[511], table.scores[0]
    assert full > empty + 0.2
    res = sfv_result(table)
    assert abs(res["efficiency_residual"]) < 1e-9
    assert sum(res["shapley"]) == pytest.approx(full - empty, abs=1e-9)


def test_ksg_mutual_information_matches_the_gaussian_closed_form():
    rng = np.random.default_rng(5)
    for rho in (0.0, 0.6, 0.9):
        x = rng.normal(size=2000)
        y = rho * x + math.sqrt(1 - rho**2) * rng.normal(size=2000)
        want = -0.5 * math.log(1 - rho**2)
        assert ksg_mi(x, y, k=11) == pytest.approx(want, abs=0.03 + 0.05 * want)


def test_soft_ksg_tracks_the_exact_estimator():
    torch = pytest.importorskip("torch")
    from tactile.lefo import soft_ksg_mi

    rng = np.random.default_rng(6)
    x = rng.normal(size=(300, 1))
    y = 0.8 * x + 0.6 * rng.normal(size=(300, 1))
    soft = float(soft_ksg_mi(torch.tensor(x), torch.tensor(y))[0])
    assert soft == pytest.approx(ksg_mi(x[:, 0], y[:, 0]), abs=0.1)


def test_nn_scorer_trains_all_511_subset_models_in_one_pass():
    pytest.importorskip("torch")
    from tactile.sfv import score_subsets_nn

    rec = simulate("tapping-max-stiffness-z", 4.0, seed=2)
    table = score_subsets_nn(rec, "operator", epochs=2, max_windows=300, threads=1, oracle_n_opt=60,
                             oracle_n_cond=100)
    assert table.scores.shape == (512,) and np.isfinite(table.scores).all()
    assert table.scores[511] > table.scores[0]
    # A subset holding every position channel keeps the zero-order hold on them.
    assert table.scores[0b000000111] > table.scores[0]


def test_lefo_uses_both_sides_and_exports_a_loadable_bundle(tmp_path):
    pytest.importorskip("torch")
    from tactile.bundle import export_bundle, load_bundle
    from tactile.evaluate import EvalOptions, evaluate_recording
    from tactile.lefo import train_lefo
    from tactile.train import TrainConfig

    rec = simulate("tapping-max-stiffness-z", 5.0, seed=3)
    cfg = TrainConfig(architecture="fc", method="lefo", epochs=2, max_train_windows=600, progress=False,
                      command="tactile train --method lefo")
    trained = train_lefo(rec, "robot", cfg)
    assert len(trained.input_names) == 18 and trained.input_names[0] == "robot.p_x"
    assert trained.input_names[9] == "operator.p_x"
    both = np.hstack([rec.sides["robot"].data, rec.sides["operator"].data])
    export_bundle(trained, tmp_path / "b", np.stack([both[s : s + 10] for s in (0, 3000)]))
    assert load_bundle(tmp_path / "b").meta["training"]["method"] == "lefo"
    rows, _ = evaluate_recording(rec, EvalOptions(methods=["lefo", "zoh"], architectures=["fc"], seeds=1,
                                                  epochs=2, max_train_windows=600))
    lefo = [r for r in rows if r["method"] == "lefo"]
    assert len(lefo) == 2 * 9 * 10 and all(np.isfinite(r["nrmse"]) for r in lefo)
