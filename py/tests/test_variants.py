"""The paper's methods as stated and this project's "+" variants (issue 12)."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from tactile.bundle import export_bundle, load_bundle  # noqa: E402
from tactile.data import simulate  # noqa: E402
from tactile.lefo import ksg_mi, ksg_mi_columns, train_lefo  # noqa: E402
from tactile.native import shapley_values  # noqa: E402
from tactile.sfv import SubsetTable, score_subsets_trained, sfv_result  # noqa: E402
from tactile.train import method_config, train_gp_nn  # noqa: E402

SMALL = {"epochs": 2, "max_train_windows": 300, "oracle_n_opt": 40, "oracle_n_cond": 80,
         "progress": False, "command": "pytest"}
SELECTED = [2, 5, 8]  # operator p_z, v_z, f_z


@pytest.fixture(scope="module")
def rec():
    return simulate("tapping-max-stiffness-z", 5.0, seed=4)


def _golden(rec, trained, side="operator"):
    cols = [rec.side(side).schema.names.index(q.split(".", 1)[1]) for q in trained.input_names]
    raw = rec.sides[side].data[:, cols]
    return np.stack([raw[s : s + 10] for s in (100, 2000)])


@pytest.mark.parametrize("method", ["gp-sfv", "gp-sfv+", "gp-nn", "gp-nn+"])
def test_each_gp_variant_trains_and_exports(rec, method, tmp_path):
    cfg = method_config(method, **SMALL)
    sfv = method.startswith("gp-sfv")
    trained = train_gp_nn(rec, "operator", range(9), cfg, history=SELECTED if sfv else None)
    assert len(trained.history) >= 2
    export_bundle(trained, tmp_path, _golden(rec, trained))
    meta = load_bundle(tmp_path).meta
    assert meta["training"]["method"] == method
    assert meta["training"]["switches"]["hold_skip"] is method.endswith("+")
    if method == "gp-sfv":
        # The paper's GP+SFV: its input is the selected channels, nothing else.
        assert trained.input_names == ["operator.p_z", "operator.v_z", "operator.f_z"]
        assert len(meta["input_channels"]) == len(SELECTED)
        assert trained.model.body[0].in_features == 10 * len(SELECTED) + len(SELECTED)
    elif method == "gp-sfv+":
        assert len(meta["input_channels"]) == 9
        assert trained.model.body[0].in_features == 10 * len(SELECTED) + 9


def test_the_paper_gp_sfv_predicts_a_dropped_channel_without_holding_it(rec):
    cfg = method_config("gp-sfv", **SMALL)
    trained = train_gp_nn(rec, "operator", range(9), cfg, history=SELECTED)
    skip = trained.model.head.skip
    assert skip.shape == (3, 9) and skip.sum() == 3  # only the selected channels are held
    # Each switch alone: last samples in, no hold; hold, no last samples in.
    last_only = train_gp_nn(rec, "operator", range(9), method_config("gp-sfv", last_sample_inputs=True,
                                                                     **SMALL), history=SELECTED)
    assert last_only.model.head.skip.sum() == 3 and last_only.model.body[0].in_features == 39
    hold_only = train_gp_nn(rec, "operator", range(9), method_config("gp-sfv", hold_skip=True, **SMALL),
                            history=SELECTED)
    assert hold_only.model.head.skip.sum() == 9 and hold_only.model.body[0].in_features == 33


def test_kl_warmup_is_off_in_the_paper_form(rec):
    paper = train_gp_nn(rec, "operator", range(9), method_config("gp-nn", **SMALL))
    # Epoch 1 already minimises the JSD, bounded by ln 2.
    assert paper.history[1]["train_jsd"] <= np.log(2) + 1e-6


def test_selection_without_min_keep_is_the_threshold_alone():
    w = np.array([0.3, 0.02, 0.15, 0.01, 0.12, 0.09])
    scores = np.array([sum(w[i] for i in range(6) if m >> i & 1) for m in range(64)])
    res = sfv_result(SubsetTable(list("abcdef"), scores, "test", 0.0))
    phi = np.array(res["shapley"])
    assert res["selected"] == [p for p, v in zip("abcdef", phi) if v >= 0.1] == ["a", "c", "e"]
    assert res["rule"] == "phi >= 0.1"
    none = sfv_result(SubsetTable(list("abcdef"), scores * 0.1, "test", 0.0))
    assert none["selected"] == ["a"] and "none passed" in none["rule"]


def test_the_trained_value_function_scores_every_subset_and_is_efficient(rec):
    table = score_subsets_trained(rec, "operator", max_windows=800)
    assert table.scores.shape == (512,) and table.scorer == "trained"
    assert np.isfinite(table.scores).all() and (table.scores >= 0).all() and (table.scores <= 1).all()
    phi = shapley_values(table.scores, table.players)
    assert phi.sum() == pytest.approx(table.scores[511] - table.scores[0], abs=1e-9)
    assert table.scores[511] > table.scores[0]


def test_exact_ksg_is_zero_for_independent_and_large_for_identical_variables():
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=1000), rng.normal(size=1000)
    assert abs(ksg_mi(x, y)) < 0.05
    assert ksg_mi(x, x) > 3.0
    # Ties (a force at exactly zero) are broken by the tiny noise, not left degenerate.
    z = np.where(rng.uniform(size=1000) < 0.5, 0.0, x)
    assert np.isfinite(ksg_mi(z, z)) and ksg_mi(z, z) > 1.0
    assert ksg_mi_columns(np.stack([x, x], 1), np.stack([x, y], 1)) == pytest.approx(
        (ksg_mi(x, x) + ksg_mi(x, y, seed=1)) / 2)


def test_the_lefo_game_alternates_its_two_optimisers_and_reports_the_exact_ksg(rec, monkeypatch, tmp_path):
    steps: list[int] = []
    original = torch.optim.SGD.step

    def recording_step(self, *args, **kwargs):
        steps.append(id(self))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.SGD, "step", recording_step)
    cfg = method_config("lefo", **{**SMALL, "epochs": 1, "max_train_windows": 600})
    trained = train_lefo(rec, "robot", cfg)
    assert len(steps) >= 4 and len(set(steps)) == 2
    assert all(a != b for a, b in zip(steps, steps[1:]))  # strictly in turn
    assert np.isfinite(trained.history[1]["ksg_exact"]) and "kl" in trained.history[1]
    both = np.hstack([rec.sides["robot"].data, rec.sides["operator"].data])
    export_bundle(trained, tmp_path / "b", np.stack([both[s : s + 10] for s in (0, 3000)]))
    assert json.loads((tmp_path / "b" / "bundle.json").read_text())["training"]["method"] == "lefo"


def test_lefo_plus_keeps_the_weighted_objective(rec, tmp_path):
    cfg = method_config("lefo+", **{**SMALL, "epochs": 1, "max_train_windows": 400})
    trained = train_lefo(rec, "robot", cfg)
    assert "ksg_exact" not in trained.history[1]
    both = np.hstack([rec.sides["robot"].data, rec.sides["operator"].data])
    export_bundle(trained, tmp_path / "b", np.stack([both[s : s + 10] for s in (0, 3000)]))
    assert load_bundle(tmp_path / "b").meta["training"]["method"] == "lefo+"
