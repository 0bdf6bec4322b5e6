"""Model bundles (``docs/bundle.md``, format version 1): export, load, validate.

:func:`export_bundle` writes ``bundle.json``, ``model.onnx`` (opset 17,
float32, one file) and ``golden.json`` for a :class:`tactile.train.TrainedModel`
or a LeFo model. :func:`load_bundle` reads a bundle back, checks the metadata
against the ONNX graph (tensor names, ranks, fixed dimensions W, H, n_in,
n_out, LSTM state shapes) and replays the golden cases in onnxruntime; any
disagreement raises :class:`BundleError` naming the bundle file and field.

The network files need onnx/onnxruntime; exporting needs torch.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile.train import METHODS

__all__ = ["FORMAT_VERSION", "Bundle", "BundleError", "export_bundle", "load_bundle", "schema_json"]

FORMAT_VERSION = 1
ARCHITECTURES = ("fc", "resnet", "lstm")


class BundleError(ValueError):
    """A bundle is malformed or its metadata disagrees with its model."""


def _export_onnx(trained, path: Path) -> None:
    import warnings

    import torch

    from tactile.models import LstmStep

    model = trained.model.eval()
    n_in = len(trained.input_names)
    window = trained.config.window
    # The TorchScript exporter keeps the batch dimension of the ONNX LSTM op
    # dynamic (the torch.export one specialises it to 1) and takes 0.1 s, not 10 s.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if trained.config.architecture == "lstm":
            step = LstmStep(model).eval()
            layers, hidden = model.layers, model.hidden
            args = (torch.zeros(1, 1, n_in), torch.zeros(layers, 1, hidden),
                    torch.zeros(layers, 1, hidden))
            torch.onnx.export(
                step, args, str(path), input_names=["input", "h0", "c0"],
                output_names=["mean", "log_var", "h1", "c1"], opset_version=17, dynamo=False,
                dynamic_axes={"input": {0: "batch"}, "h0": {1: "batch"}, "c0": {1: "batch"},
                              "mean": {0: "batch"}, "log_var": {0: "batch"},
                              "h1": {1: "batch"}, "c1": {1: "batch"}},
            )
        else:
            torch.onnx.export(
                model, (torch.zeros(2, window, n_in),), str(path), input_names=["input"],
                output_names=["mean", "log_var"], opset_version=17, dynamo=False,
                dynamic_axes={"input": {0: "batch"}, "mean": {0: "batch"}, "log_var": {0: "batch"}},
            )


def _golden_cases(trained, raw_windows: np.ndarray) -> list[dict]:
    """Torch outputs (de-normalised) for raw input windows ``[k, W, n_in]``."""
    import torch

    from tactile.models import LstmStep

    model = trained.model.eval()
    x = (raw_windows - trained.input_mean) / trained.input_std
    xt = torch.as_tensor(x, dtype=torch.float32)
    with torch.no_grad():
        if trained.config.architecture == "lstm":
            step = LstmStep(model)
            h = torch.zeros(model.layers, len(xt), model.hidden)
            c = torch.zeros_like(h)
            for t in range(xt.shape[1]):
                mean, log_var, h, c = step(xt[:, t : t + 1], h, c)
        else:
            mean, log_var = model(xt)
    mean = trained.output_mean + trained.output_std * mean.double().numpy()
    var = trained.output_std**2 * np.exp(log_var.double().numpy())
    return [{"input": raw_windows[i].tolist(), "mean": mean[i].tolist(), "variance": var[i].tolist()}
            for i in range(len(raw_windows))]


def schema_json(schema) -> dict:
    """The serde form of a :class:`tactile._core.Schema` or its TOML (``bundle.json`` -> ``schema``)."""
    from tactile._core import Schema

    if isinstance(schema, str):
        schema = Schema.from_toml(schema)
    return {"side": schema.side,
            "channels": [{"name": c.name, "kind": c.kind, "axis": c.axis, "unit": c.unit, "limit": c.limit}
                         for c in schema.channels]}


def export_bundle(trained, out_dir: str | Path, golden_windows: np.ndarray,
                  tolerance: float = 1e-4) -> Path:
    """Write the bundle for ``trained`` into ``out_dir`` and validate it by loading it back.

    The bundle carries the side's schema and the sample rate the network was
    trained at (``trained.schema``, ``trained.rate_hz``): the gateway refuses it
    for a side with another schema or another sample period.
    ``golden_windows`` are raw (un-normalised) input windows ``[k, W, n_in]``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = trained.config
    if cfg.architecture not in ARCHITECTURES:
        raise BundleError(f"architecture {cfg.architecture!r} is not one of {ARCHITECTURES}")
    if cfg.method not in METHODS:
        raise BundleError(f"method {cfg.method!r} is not one of {METHODS}")
    meta = {
        "format_version": FORMAT_VERSION,
        "architecture": cfg.architecture,
        "side": trained.side,
        "schema": schema_json(trained.schema),
        "sample_rate_hz": float(trained.rate_hz),
        "input_channels": list(trained.input_names),
        "output_channels": list(trained.output_names),
        "window": 1 if cfg.architecture == "lstm" else cfg.window,
        "horizon": cfg.horizon,
        "normalisation": {
            "input_mean": [float(v) for v in trained.input_mean],
            "input_std": [float(v) for v in trained.input_std],
            "output_mean": [float(v) for v in trained.output_mean],
            "output_std": [float(v) for v in trained.output_std],
        },
        "outputs": "mean_log_variance",
        "training": {
            "data_digest": trained.digest,
            "method": cfg.method,
            "command": cfg.command,
            "seed": cfg.seed,
        },
    }
    history = trained.history_names
    if history is not None and list(history) != list(trained.input_names):
        # Informational (the graph does the selection): the inputs whose window the network reads.
        meta["training"]["history_channels"] = list(history)
    # Informational: the switches that tell the paper's form of a method from its "+" variant.
    meta["training"]["switches"] = {k: getattr(cfg, k, None) for k in
                                    ("hold_skip", "last_sample_inputs", "optimizer", "kl_warmup_epochs",
                                     "noise_floor", "dropout", "lefo_game")}
    if cfg.architecture == "lstm":
        meta["lstm"] = {"layers": trained.model.layers, "hidden": trained.model.hidden}
    _export_onnx(trained, out / "model.onnx")
    golden = {"tolerance": tolerance, "cases": _golden_cases(trained, np.asarray(golden_windows))}
    (out / "bundle.json").write_text(json.dumps(meta, indent=2) + "\n")
    (out / "golden.json").write_text(json.dumps(golden) + "\n")
    load_bundle(out)
    return out


@dataclass
class Bundle:
    """A loaded, validated bundle; :meth:`predict` runs it on raw windows."""

    path: Path
    meta: dict
    session: Any  # an onnxruntime.InferenceSession

    @property
    def architecture(self) -> str:
        return self.meta["architecture"]

    @property
    def input_channels(self) -> list[str]:
        return self.meta["input_channels"]

    @property
    def output_channels(self) -> list[str]:
        return self.meta["output_channels"]

    def predict(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """De-normalised mean and variance ``[k, H, n_out]`` for raw windows ``[k, T, n_in]``.

        Window networks need ``T = window``; the streaming LSTM takes any T
        and is fed one step at a time from the zero state.
        """
        raw = np.asarray(raw, dtype=np.float64)
        norm = self.meta["normalisation"]
        x = ((raw - np.asarray(norm["input_mean"])) / np.asarray(norm["input_std"])).astype(np.float32)
        if self.architecture == "lstm":
            lstm = self.meta["lstm"]
            h = np.zeros((lstm["layers"], len(x), lstm["hidden"]), dtype=np.float32)
            c = np.zeros_like(h)
            for t in range(x.shape[1]):
                mean, log_var, h, c = self.session.run(
                    None, {"input": x[:, t : t + 1], "h0": h, "c0": c})
        else:
            mean, log_var = self.session.run(None, {"input": x})
        om, os_ = np.asarray(norm["output_mean"]), np.asarray(norm["output_std"])
        return om + os_ * mean.astype(np.float64), os_**2 * np.exp(log_var.astype(np.float64))


def _field(meta: dict, key: str, path: Path):
    if key not in meta:
        raise BundleError(f"{path}: missing field `{key}`")
    return meta[key]


def _check_meta(meta: dict, path: Path) -> None:
    version = _field(meta, "format_version", path)
    if version != FORMAT_VERSION:
        raise BundleError(f"{path}: unknown format_version {version!r} (this loader reads {FORMAT_VERSION})")
    arch = _field(meta, "architecture", path)
    if arch not in ARCHITECTURES:
        raise BundleError(f"{path}: `architecture` = {arch!r} is not one of {ARCHITECTURES}")
    side = _field(meta, "side", path)
    if side not in ("operator", "robot"):
        raise BundleError(f"{path}: `side` = {side!r} is not operator or robot")
    schema = _field(meta, "schema", path)
    names = [c["name"] for c in schema.get("channels", [])]
    rate = _field(meta, "sample_rate_hz", path)
    if not isinstance(rate, (int, float)) or not rate > 0 or rate != rate or rate == float("inf"):
        raise BundleError(f"{path}: `sample_rate_hz` = {rate!r} must be a positive, finite rate")
    for key in ("input_channels", "output_channels"):
        chans = _field(meta, key, path)
        if not chans:
            raise BundleError(f"{path}: `{key}` is empty")
        for q in chans:
            s, _, c = q.partition(".")
            if s not in ("operator", "robot") or not c:
                raise BundleError(f"{path}: `{key}` entry {q!r} is not '<side>.<channel>'")
            if s == side and c not in names:
                raise BundleError(f"{path}: `{key}` entry {q!r} is not a channel of the schema")
    for key in ("window", "horizon"):
        v = _field(meta, key, path)
        if not isinstance(v, int) or v < 1:
            raise BundleError(f"{path}: `{key}` = {v!r} must be a positive integer")
    if arch == "lstm":
        if meta["window"] != 1:
            raise BundleError(f"{path}: `window` must be 1 for the streaming lstm, got {meta['window']}")
        lstm = _field(meta, "lstm", path)
        if not {"layers", "hidden"} <= set(lstm):
            raise BundleError(f"{path}: `lstm` needs `layers` and `hidden`")
    norm = _field(meta, "normalisation", path)
    for key, n in (("input_mean", len(meta["input_channels"])), ("input_std", len(meta["input_channels"])),
                   ("output_mean", len(meta["output_channels"])),
                   ("output_std", len(meta["output_channels"]))):
        v = norm.get(key)
        if v is None or len(v) != n:
            raise BundleError(f"{path}: `normalisation.{key}` must have {n} entries")
        if key.endswith("std") and not all(s > 0 for s in v):
            raise BundleError(f"{path}: `normalisation.{key}` has a non-positive entry")
    if _field(meta, "outputs", path) != "mean_log_variance":
        raise BundleError(f"{path}: `outputs` = {meta['outputs']!r}, expected 'mean_log_variance'")
    training = _field(meta, "training", path)
    if training.get("method") not in METHODS:
        raise BundleError(f"{path}: `training.method` = {training.get('method')!r} is not one of {METHODS}")


def _dims(value_info) -> list:
    return [d.dim_value if d.HasField("dim_value") else None for d in value_info.type.tensor_type.shape.dim]


def _check_graph(meta: dict, model_path: Path) -> tuple[dict, dict, Any]:
    import onnx

    try:
        model = onnx.load(str(model_path))
    except Exception as e:  # onnx raises several unrelated types for a bad file
        raise BundleError(f"{model_path}: not a readable ONNX model: {e}") from e
    n_in, n_out = len(meta["input_channels"]), len(meta["output_channels"])
    h = meta["horizon"]
    if meta["architecture"] == "lstm":
        layers, hidden = meta["lstm"]["layers"], meta["lstm"]["hidden"]
        want_in = {"input": [None, 1, n_in], "h0": [layers, None, hidden], "c0": [layers, None, hidden]}
        want_out = {"mean": [None, h, n_out], "log_var": [None, h, n_out],
                    "h1": [layers, None, hidden], "c1": [layers, None, hidden]}
    else:
        want_in = {"input": [None, meta["window"], n_in]}
        want_out = {"mean": [None, h, n_out], "log_var": [None, h, n_out]}
    return want_in, want_out, model


def _check_names_and_static_shapes(want_in, want_out, model, model_path: Path) -> None:
    for kind, values, want in (("input", model.graph.input, want_in), ("output", model.graph.output, want_out)):
        got = {v.name: _dims(v) for v in values}
        if set(got) != set(want):
            raise BundleError(f"{model_path}: graph {kind}s are {sorted(got)}, metadata implies {sorted(want)}")
        for name, shape in want.items():
            g = got[name]
            if len(g) != len(shape) or any(w is not None and d is not None and d != w
                                           for d, w in zip(g, shape)):
                raise BundleError(f"{model_path}: tensor `{name}` has shape {g}, metadata implies {shape}")


def load_bundle(path: str | Path, expected_schema: dict | None = None) -> Bundle:
    """Load and validate the bundle directory ``path``; raise :class:`BundleError` on any mismatch."""
    import onnxruntime as ort

    root = Path(path)
    meta_path = root / "bundle.json"
    try:
        meta = json.loads(meta_path.read_text())
    except OSError as e:
        raise BundleError(f"{meta_path}: cannot read: {e.strerror}") from e
    except json.JSONDecodeError as e:
        raise BundleError(f"{meta_path}: invalid JSON: {e}") from e
    _check_meta(meta, meta_path)
    if expected_schema is not None and meta["schema"] != expected_schema:
        raise BundleError(f"{meta_path}: `schema` differs from the expected schema")
    model_path = root / "model.onnx"
    if not model_path.exists():
        raise BundleError(f"{model_path}: missing")
    want_in, want_out, model = _check_graph(meta, model_path)
    _check_names_and_static_shapes(want_in, want_out, model, model_path)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    try:
        session = ort.InferenceSession(str(model_path), opts, providers=["CPUExecutionProvider"])
        # Exporters leave some output dimensions symbolic: run batch 1 and compare real shapes.
        feed = {name: np.zeros([1 if d is None else d for d in shape], dtype=np.float32)
                for name, shape in want_in.items()}
        outputs = session.run(list(want_out), feed)
    except Exception as e:  # onnxruntime raises its own hierarchy for bad graphs and inputs
        raise BundleError(f"{model_path}: onnxruntime cannot run the model with the metadata's "
                          f"input shapes: {e}") from e
    for (name, shape), got in zip(want_out.items(), outputs):
        if list(got.shape) != [1 if d is None else d for d in shape]:
            raise BundleError(f"{model_path}: output `{name}` has shape {list(got.shape)}, "
                              f"metadata implies {shape} with batch 1")
    bundle = Bundle(root, meta, session)
    golden_path = root / "golden.json"
    try:
        golden = json.loads(golden_path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise BundleError(f"{golden_path}: cannot read: {e}") from e
    tol = float(golden.get("tolerance", 1e-4))
    cases = golden.get("cases") or []
    if not cases:
        raise BundleError(f"{golden_path}: no golden cases")
    for k, case in enumerate(cases):
        x = np.asarray(case["input"], dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != len(meta["input_channels"]):
            raise BundleError(f"{golden_path}: case {k} input has shape {x.shape}")
        mean, var = bundle.predict(x[None])
        for name, got in (("mean", mean[0]), ("variance", var[0])):
            want = np.asarray(case[name], dtype=np.float64)
            if want.shape != got.shape:
                raise BundleError(f"{golden_path}: case {k} `{name}` has shape {want.shape}, model gives {got.shape}")
            err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
            if err.max() > tol:
                raise BundleError(f"{golden_path}: case {k} `{name}` differs by {err.max():.3g} > tolerance {tol}")
    return bundle
