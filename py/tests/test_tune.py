"""Choosing settings on the validation split, and the results file (issue 12)."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import tactile.evaluate as evaluate  # noqa: E402
from tactile.data import simulate  # noqa: E402
from tactile.evaluate import EvalOptions, evaluate_recording  # noqa: E402
from tactile.results import ResultsOptions, paired_p, run_results  # noqa: E402
from tactile.train import PAPER_SWITCHES  # noqa: E402
from tactile.tune import GRIDS, grid_for, load_tuned, tune_recording  # noqa: E402

SMALL = dict(architectures=["fc"], epochs=2, max_train_windows=200, gp_n_opt=20,
             overrides={"oracle_n_opt": 20, "oracle_n_cond": 60})


@pytest.fixture(scope="module")
def rec():
    return simulate("tapping-max-stiffness-z", 4.0, seed=3)


def test_the_paper_methods_never_tune_a_switch_on():
    for method in ("gp-sfv", "gp-nn", "lefo"):
        grid = grid_for(method, epochs=40)
        assert not set(grid) & (set(PAPER_SWITCHES) - {"dropout"}), grid
        assert "threshold" not in grid and "lr" not in grid  # stated by the paper
    assert grid_for("gp-sfv+", epochs=40)["epochs"] == [40, 20]
    assert all(len(v) <= 2 for v in grid_for("gp-sfv+", epochs=40, quick=True).values())
    with pytest.raises(ValueError, match="no tuning grid"):
        grid_for("zoh", epochs=40)


def test_tuning_reads_the_validation_split_only_and_keeps_the_best_trial(rec, monkeypatch):
    parts = []
    real_stream = evaluate._stream

    def spy(rec_, side, window, horizon, part="test"):
        parts.append(part)
        return real_stream(rec_, side, window, horizon, part)

    monkeypatch.setattr(evaluate, "_stream", spy)
    doc = tune_recording(rec, EvalOptions(**SMALL), methods=["gp-nn+", "gp-sfv"], quick=True)
    assert parts and set(parts) == {"validation"}
    assert set(doc["choices"]) == {"gp-nn+/fc", "gp-sfv/fc"}
    for key, choice in doc["choices"].items():
        method, arch = key.split("/")
        mine = [t for t in doc["trials"] if t["method"] == method and t["arch"] == arch]
        # Coordinate search: the first trial, then each other candidate of each setting once.
        assert len(mine) == 1 + sum(len(v) - 1 for v in grid_for(method, 2, quick=True).values())
        assert all(np.isfinite(t["val_nrmse"]) for t in mine)
        assert choice["val_nrmse"] == min(t["val_nrmse"] for t in mine)
        assert choice["settings"] in [t["settings"] for t in mine]
    assert set(GRIDS["gp-nn+"]) == set(doc["choices"]["gp-nn+/fc"]["settings"])


def test_a_tuning_record_is_refused_for_other_data_or_in_another_format(rec, tmp_path):
    doc = tune_recording(rec, EvalOptions(**SMALL), methods=["gp-sfv"], quick=True)
    path = tmp_path / "tune.json"
    path.write_text(json.dumps(doc))
    assert load_tuned(path, rec) == {"gp-sfv/fc": doc["choices"]["gp-sfv/fc"]["settings"]}
    with pytest.raises(ValueError, match="tuned on other data"):
        load_tuned(path, simulate("tapping-max-stiffness-z", 4.0, seed=4))
    path.write_text(json.dumps({**doc, "format": "something.else"}))
    with pytest.raises(ValueError, match="expected 'tactile.tune.v1'"):
        load_tuned(path)
    path.write_text("{")
    with pytest.raises(ValueError, match="cannot read the tuning record"):
        load_tuned(path)


def test_the_evaluation_runs_with_the_tuned_selection(rec):
    def selected(threshold):
        opts = EvalOptions(**{**SMALL, "methods": ["gp-sfv+"], "seeds": 1,
                              "tuned": {"gp-sfv+/fc": {"threshold": threshold, "min_keep": 1}}})
        _, info = evaluate_recording(rec, opts)
        return info["sides"]["operator"]["selected_by_job"]["gp-sfv+/fc"]

    # Every channel's phi is below 2 and at least one is above -1: the threshold decides.
    assert len(selected(2.0)) == 1
    assert len(selected(-1.0)) == 9


def test_the_paired_test():
    rng = np.random.default_rng(0)
    a = rng.normal(size=10)
    assert paired_p(a, a) == 1.0
    assert np.isnan(paired_p(a[:4], a[:4] + 1))
    assert paired_p(a + 1, a) == pytest.approx(2 / 2**10)
    assert paired_p(a - 1, a) == pytest.approx(2 / 2**10)


def test_results_label_simulated_traces_and_pair_seeds_of_the_simulator(tmp_path, monkeypatch):
    opts = ResultsOptions(traces=["tapping-max-stiffness-z"], architectures=["fc"], seeds=2, epochs=1,
                          max_train_windows=300, seconds=4.0, quick=True)
    # CI size: the oracle and the online GP fit briefly.
    real_opts = evaluate.EvalOptions

    def small(**kw):
        return real_opts(**{**kw, "gp_n_opt": 10, "overrides": {"oracle_n_opt": 10, "oracle_n_cond": 40}})

    monkeypatch.setattr("tactile.results.EvalOptions", small)
    out = tmp_path / "results.md"
    run_results(out, tmp_path / "work", opts, progress=False)
    text = out.read_text()
    assert "## tapping-max-stiffness-z (simulated, 4 s per seed)" in text
    assert "### Gain over ZOH (%) at horizon 10" in text and "### Tuning on the validation split" in text
    assert "logical CPUs" in text
    rows = evaluate.read_rows(tmp_path / "work" / "rows-tapping-max-stiffness-z.csv")
    zoh = {r["seed"] for r in rows if r["method"] == "zoh"}
    assert zoh == {0, 1}  # the simulator seed varies, so the hold has a value per seed
    nets = {(r["method"], r["seed"]) for r in rows if r["method"] == "gp-sfv"}
    assert nets == {("gp-sfv", 0), ("gp-sfv", 1)}
    meta = json.loads((tmp_path / "work" / "results.json").read_text())
    assert meta["seconds"] > 0 and meta["sections"][0]["best"].split("/")[0].endswith("+")
