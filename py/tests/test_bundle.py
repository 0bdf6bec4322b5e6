"""Bundles: export from a real (briefly) trained model, validate in onnxruntime, reject mismatches."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("onnxruntime")

from tactile.bundle import BundleError, export_bundle, load_bundle  # noqa: E402
from tactile.bundle import schema_json  # noqa: E402
from tactile.data import simulate  # noqa: E402
from tactile import Schema  # noqa: E402
from tactile.train import TrainConfig, train_gp_nn  # noqa: E402

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture(scope="module")
def recording():
    return simulate("tapping-max-stiffness-z", 6.0, seed=3)


@pytest.fixture(scope="module", params=["fc", "resnet", "lstm"])
def bundle_dir(request, recording, tmp_path_factory):
    cfg = TrainConfig(architecture=request.param, method="gp-sfv+", epochs=1, kl_warmup_epochs=0,
                      hold_skip=True, last_sample_inputs=True, max_train_windows=300, oracle_n_opt=60, oracle_n_cond=120, progress=False,
                      command="pytest")
    trained = train_gp_nn(recording, "operator", [2, 5, 8], cfg)
    raw = recording.sides["operator"].data[:, [2, 5, 8]]
    golden = np.stack([raw[s : s + 10] for s in (100, 2000, 4000)])
    out = tmp_path_factory.mktemp(request.param)
    export_bundle(trained, out, golden)
    return out


def test_exported_bundle_loads_and_reproduces_its_golden_outputs(bundle_dir):
    b = load_bundle(bundle_dir, expected_schema=schema_json(Schema.paper_default("operator")))
    meta = json.loads((bundle_dir / "bundle.json").read_text())
    assert meta["input_channels"] == ["operator.p_z", "operator.v_z", "operator.f_z"]
    assert len(meta["output_channels"]) == 9
    assert meta["training"]["data_digest"].startswith("sha256:")
    golden = json.loads((bundle_dir / "golden.json").read_text())
    x = np.asarray([c["input"] for c in golden["cases"]])
    mean, var = b.predict(x)
    np.testing.assert_allclose(mean, [c["mean"] for c in golden["cases"]], rtol=1e-4, atol=1e-4)
    assert (var > 0).all()
    if meta["architecture"] == "lstm":
        assert meta["window"] == 1 and meta["lstm"] == {"layers": 2, "hidden": 128}
    assert sum(f.stat().st_size for f in bundle_dir.iterdir()) < 2_000_000


def _tampered(bundle_dir, tmp_path, edit):
    d = tmp_path / "b"
    shutil.copytree(bundle_dir, d)
    meta = json.loads((d / "bundle.json").read_text())
    edit(meta, d)
    (d / "bundle.json").write_text(json.dumps(meta))
    return d


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda m, d: m.update(format_version=2), "format_version"),
        (lambda m, d: m.update(input_channels=m["input_channels"][:-1]), "normalisation.input_mean|shape"),
        (lambda m, d: (m.update(input_channels=m["input_channels"][:-1]),
                       [m["normalisation"][k].pop() for k in ("input_mean", "input_std")]), "shape"),
        (lambda m, d: m.update(horizon=m["horizon"] + 1), "shape"),
        (lambda m, d: m.update(architecture="gru"), "architecture"),
        (lambda m, d: m["normalisation"]["output_mean"].__setitem__(0, 5.0), "golden"),
        (lambda m, d: m.update(input_channels=["operator.q_x", *m["input_channels"][1:]]), "q_x"),
        (lambda m, d: m.pop("outputs"), "outputs"),
    ],
    ids=["version", "n_in-vs-normalisation", "n_in-vs-graph", "horizon", "arch", "golden", "channel",
         "missing-field"],
)
def test_a_bundle_whose_metadata_disagrees_with_its_model_is_rejected(bundle_dir, tmp_path, edit, message):
    d = _tampered(bundle_dir, tmp_path, edit)
    with pytest.raises(BundleError, match=message) as err:
        load_bundle(d)
    assert str(d) in str(err.value)


def test_a_wrong_window_is_rejected_for_window_networks(bundle_dir, tmp_path):
    meta = json.loads((bundle_dir / "bundle.json").read_text())
    if meta["architecture"] == "lstm":
        pytest.skip("the streaming LSTM has window 1 by definition")
    d = _tampered(bundle_dir, tmp_path, lambda m, _: m.update(window=m["window"] + 2))
    with pytest.raises(BundleError, match="shape"):
        load_bundle(d)


def test_a_missing_model_file_is_named(bundle_dir, tmp_path):
    d = _tampered(bundle_dir, tmp_path, lambda m, dd: (dd / "model.onnx").unlink())
    with pytest.raises(BundleError, match="model.onnx"):
        load_bundle(d)


def test_an_unexpected_schema_is_rejected(bundle_dir):
    with pytest.raises(BundleError, match="schema"):
        load_bundle(bundle_dir, expected_schema=schema_json(Schema.paper_default("robot")))


COMMITTED = sorted(p.parent for p in MODELS.glob("*/bundle.json"))


def test_one_committed_bundle_per_architecture_exists():
    archs = {json.loads((p / "bundle.json").read_text())["architecture"] for p in COMMITTED}
    assert archs == {"fc", "resnet", "lstm"}, f"committed bundles in {MODELS}: {COMMITTED}"


@pytest.mark.parametrize("path", COMMITTED, ids=[p.name for p in COMMITTED])
def test_committed_bundles_validate_and_are_small(path):
    b = load_bundle(path)
    side, arch = path.name.split("-", 1)
    assert b.meta["side"] == side and b.meta["architecture"] == arch
    assert b.meta["training"]["command"].startswith("tactile ")
    assert sum(f.stat().st_size for f in path.iterdir()) < 2_000_000


@pytest.mark.parametrize("arch", ["fc", "lstm"])
def test_a_gp_sfv_plus_network_reads_the_selected_windows_and_every_last_sample(recording, arch, tmp_path):
    """History channels: only the selected channels' windows reach the network; the others'
    last sample does (the hold of a channel SFV leaves out), in torch and in the exported bundle."""
    from tactile.train import predict_normalised

    cfg = TrainConfig(architecture=arch, method="gp-sfv+", epochs=1, kl_warmup_epochs=0,
                      hold_skip=True, last_sample_inputs=True, max_train_windows=300, oracle_n_opt=60, oracle_n_cond=120, progress=False,
                      command="pytest")
    trained = train_gp_nn(recording, "operator", range(9), cfg, history=[2, 5, 8])
    assert trained.history_names == ["operator.p_z", "operator.v_z", "operator.f_z"]
    raw = recording.sides["operator"].data
    golden = np.stack([raw[s : s + 10] for s in (100, 2000, 4000)])
    export_bundle(trained, tmp_path, golden)
    meta = json.loads((tmp_path / "bundle.json").read_text())
    assert len(meta["input_channels"]) == 9
    assert meta["training"]["history_channels"] == trained.history_names
    b = load_bundle(tmp_path, expected_schema=schema_json(Schema.paper_default("operator")))

    x = (golden - trained.input_mean) / trained.input_std
    dropped = [0, 1, 3, 4, 6, 7]
    earlier = x.copy()
    earlier[:, :-1, dropped] += 5.0  # the dropped channels' past: invisible
    last = x.copy()
    last[:, -1, dropped] += 0.5  # their last sample: held
    base, _ = predict_normalised(trained.model, x)
    np.testing.assert_allclose(predict_normalised(trained.model, earlier)[0], base, atol=1e-6)
    moved = predict_normalised(trained.model, last)[0]
    # The hold moves each dropped output by exactly its last sample's shift (plus what the
    # window networks make of the clipped level).
    assert np.abs(moved[:, :, dropped] - base[:, :, dropped]).min() > 0.1
    # The same holds for the exported graph (raw units in and out).
    raw_earlier = earlier * trained.input_std + trained.input_mean
    np.testing.assert_allclose(b.predict(raw_earlier)[0], b.predict(golden)[0], rtol=1e-4, atol=1e-4)
