"""``tactile report``: the paper's tables and figures from our own runs.

For the real trace (IoTactileSim sDB.txt, operator side) and the simulator's
seven tasks (both sides) it runs :func:`tactile.evaluate.evaluate_recording`
and writes into ``--out``:

- ``rows-<trace>.csv``: every metric per method, architecture, seed, side,
  channel and horizon; ``run-<trace>.json``: SFV results, training times;
- ``table1-<trace>.md/.csv``: accuracy (``acc_range``, %) per channel for
  LeFo, LeFo+SFV, GP+SFV x FC, LSTM, ResNet x H, R (the paper's Table 1),
  mean +- std over seeds, averaged over horizons 1..10;
- ``table2.md/.csv``: overall accuracy per architecture and trace with the
  gain over LeFo (Table 2); ``methods.md/.csv``: all seven methods with
  ``acc_range``, ``acc_rel``, NRMSE, NLPD and 95 % coverage;
- ``table3.md/.csv``: inference time per predicted sample (batch 1, p50 /
  p99), read from the Rust predictor bench's record
  (``cargo bench -p tactile-benches --bench predictor`` writes
  ``target/tactile-latency/predictor.json``; ``--latency FILE`` points
  elsewhere). Without the record the table says so and how to produce it:
  Python or onnxruntime timings would not describe the gateway;
- ``sfv.md/.csv``: Shapley values per channel, selections, scorer agreement;
- figures (matplotlib, Agg): ``heatmap-<method>.png`` (channel x trace),
  ``sfv-<trace>-<side>.png`` (bars, threshold line), ``horizon-<trace>.png``
  (NRMSE vs horizon, operator solid, robot dashed).
"""

from __future__ import annotations

import csv
import json
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from tactile.data import TASKS, Recording, load_recording, read_json_record, real_trace_path, simulate
from tactile.evaluate import METHODS, EvalOptions, evaluate_recording, read_rows, write_rows

__all__ = ["run_report", "render"]

PAPER_NAMES = {"zoh": "ZOH", "linear": "Linear", "gp": "GP", "lefo": "LeFo", "lefo+": "LeFo (ours)",
               "lefo-sfv": "LeFo+SFV", "gp-nn": "GP-NN", "gp-nn+": "GP-NN (ours)", "gp-sfv": "GP+SFV",
               "gp-sfv+": "GP+SFV (ours)"}
ARCH_NAMES = {"fc": "FC", "lstm": "LSTM", "resnet": "ResNet", "-": "-"}
SIDE_TAG = {"operator": "H", "robot": "R"}


def _recordings(traces, quick: bool, seconds: float | None = None):
    names = traces or ["real", *TASKS]
    for name in names:
        if name == "real":
            path = real_trace_path()
            if not path.exists():
                print(f"skipping the real trace: {path} is missing")
                continue
            rec = load_recording(path)
            if quick:
                rec = Recording(rec.name, {"operator": rec.side("operator").slice(5000, 17000)})
            yield rec
        elif name in TASKS:
            yield simulate(name, seconds or (12.0 if quick else 60.0), 0)
        else:
            raise ValueError(f"unknown trace {name!r}; expected 'real' or one of {TASKS}")


def run_report(out: Path, quick: bool = False, traces=None, seeds=None, epochs=None,
               from_csv: str | None = None, seconds: float | None = None,
               max_windows: int | None = None, nn_scorer_epochs: int | None = None,
               latency: Path | None = None) -> None:
    """Evaluate (or re-read with ``from_csv``) and render every table and figure into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    if from_csv is None:
        opts = EvalOptions(seeds=seeds or (1 if quick else 10), epochs=epochs or (2 if quick else 40),
                           max_train_windows=max_windows or (1500 if quick else 12000))
        for rec in _recordings(traces, quick, seconds):
            t0 = time.perf_counter()
            rows, info = evaluate_recording(rec, opts, progress=True)
            # Rows first: the NN scorer below is the slowest step and may be cut short.
            write_rows(rows, out / f"rows-{rec.name}.csv")
            (out / f"run-{rec.name}.json").write_text(json.dumps(info, indent=2, default=float) + "\n")
            if not quick or rec.name == "sDB":
                from tactile.sfv import agreement, score_subsets_nn, sfv_result

                for side in rec.sides:
                    nn = sfv_result(score_subsets_nn(rec, side, epochs=nn_scorer_epochs or (3 if quick else 30),
                                                     max_windows=800 if quick else min(4000, opts.max_train_windows)),
                                    opts.threshold, opts.min_keep)
                    info["sides"][side]["sfv_nn"] = nn
                    if "sfv" in info["sides"][side]:
                        info["sides"][side]["sfv_agreement"] = agreement(info["sides"][side]["sfv"], nn)
            info["seconds"] = time.perf_counter() - t0
            info["options"] = vars(opts)
            write_rows(rows, out / f"rows-{rec.name}.csv")
            (out / f"run-{rec.name}.json").write_text(json.dumps(info, indent=2, default=float) + "\n")
            print(f"{rec.name}: {len(rows)} rows in {info['seconds']:.0f} s")
        src = out
    else:
        src = Path(from_csv)
    render(src, out, latency)


LATENCY_FORMAT = "tactile.latency.v1"
DEFAULT_LATENCY = Path("target/tactile-latency/predictor.json")

# What one predicted sample costs, per predictor of the Rust bench: the
# operations the gateway runs for it (see benches/benches/predictor.rs): the
# work done ahead of the deadline (`prepare`: the FC/ResNet run, the GP
# posterior; nothing for the others) plus what happens at it (`predict`: a
# copy, the LSTM's step for the provisional sample, the hold's or the line's
# arithmetic). Each network runs on the static plan (the gateway's default
# engine) and, for comparison, on tract's plan (`<arch>-tract`).
_PREDICTOR_NAMES = {"zoh": "ZOH", "linear": "Linear", "gp-n100": "GP (online, n = 100)",
                    "gp-refit": "GP, refit inline", "fc": "FC", "resnet": "ResNet",
                    "lstm": "LSTM (streaming)", "fc-tract": "FC on tract's plan",
                    "resnet-tract": "ResNet on tract's plan",
                    "lstm-tract": "LSTM (streaming) on tract's plan"}


def _subject_name(subject: str) -> str:
    """A bench subject's row label: a predictor above, or ``<method>-<arch>``, one of the
    bundles ``make table3`` trains per method and architecture (``TACTILE_BENCH_BUNDLES``)."""
    if subject in _PREDICTOR_NAMES:
        return _PREDICTOR_NAMES[subject]
    method, _, arch = subject.rpartition("-")
    if method in PAPER_NAMES and arch in ARCH_NAMES:
        return f"{PAPER_NAMES[method]} {ARCH_NAMES[arch]}"
    return subject


def read_latency(path: Path) -> dict:
    """The Rust predictor bench's record: ``predictors[subject][clock][operation]`` =
    ``{calls, p50_ns, p99_ns, p999_ns, max_ns}`` (clock ``wall`` or ``thread_cpu``), plus
    ``machine`` and ``unix_time``; a file in another format is a ``ValueError`` naming it."""
    doc = read_json_record(path, LATENCY_FORMAT, "latency record")
    table: dict = {}
    for i, row in enumerate(doc.get("rows", [])):
        try:
            table.setdefault(row["subject"], {}).setdefault(row["clock"], {})[row["operation"]] = {
                k: int(row[k]) for k in ("calls", "p50_ns", "p99_ns", "p999_ns", "max_ns")}
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{path}: rows[{i}] lacks or mangles {e}") from e
    return {"machine": doc.get("machine", "?"), "unix_time": doc.get("unix_time"), "predictors": table}


def _latency_table(out: Path, latency: Path | None) -> None:
    path = latency or DEFAULT_LATENCY
    if latency is None and not path.exists():
        (out / "table3.md").write_text(
            "# Inference time per predicted sample\n\n"
            f"No record of the Rust predictor bench at `{path}`: run\n"
            "`cargo bench -p tactile-benches --bench predictor` (from the repo root; it writes\n"
            "that file; `make table3` adds a bundle per method and architecture), or pass\n"
            "`--latency FILE`. Per-sample latency at batch 1 is measured in\n"
            "the Rust predictor that the gateway runs (the bundles in `models/` on its engines);\n"
            "Python or onnxruntime timings would not describe the gateway.\n")
        return
    rec = read_latency(path)
    when = (time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(rec["unix_time"]))
            if rec["unix_time"] else "unknown time")
    header = ["Predictor", "per sample", "p50 µs", "p99 µs", "CPU p50 / p99 µs", "observe p50 / p99 µs",
              "calls"]
    body = []

    def summed(ops: dict, per, key: str) -> float:
        # Percentiles of a sum are not sums of percentiles; adding them is an
        # upper bound for p99 and close for p50 when one operation dominates.
        return sum(ops[o][key] for o in per) / 1e3

    for subject, clocks in rec["predictors"].items():
        ops = clocks.get("wall", {})
        per = [o for o in ("prepare", "predict") if o in ops]
        if not per:
            continue
        cpu = clocks.get("thread_cpu", {})
        cpu_cell = (f"{summed(cpu, per, 'p50_ns'):.2f} / {summed(cpu, per, 'p99_ns'):.2f}"
                    if all(o in cpu for o in per) else "-")
        obs = ops.get("observe")
        body.append([_subject_name(subject), " + ".join(per),
                     f"{summed(ops, per, 'p50_ns'):.2f}", f"{summed(ops, per, 'p99_ns'):.2f}", cpu_cell,
                     "-" if obs is None else f"{obs['p50_ns'] / 1e3:.2f} / {obs['p99_ns'] / 1e3:.2f}",
                     min(ops[o]["calls"] for o in per)])
    _write_table(out / "table3", header, body,
                 f"Inference time per predicted sample, batch 1, measured by the Rust predictor bench "
                 f"(`{path}`, {rec['machine']}, {when}). p99 of a two-operation row is the sum of the "
                 "two p99s, an upper bound; CPU: the thread's CPU time (without preemption). "
                 "The paper's figures for comparison: LeFo 12.4 ms, "
                 "LeFo+SFV 8.8 ms, GP 7.3 ms, GP+SFV 2.2 ms per sample.")


def _load(src: Path):
    rows, infos = [], {}
    for p in sorted(src.glob("rows-*.csv")):
        rows += read_rows(p)
        info_path = src / f"run-{p.stem[5:]}.json"
        if info_path.exists():
            infos[p.stem[5:]] = json.loads(info_path.read_text())
    if not rows:
        raise ValueError(f"{src}: no rows-*.csv to render")
    return rows, infos


def _agg(rows, keys, metric="acc_range"):
    """mean over horizons per seed, then mean and std over seeds, keyed by ``keys``."""
    per_seed = defaultdict(list)
    for r in rows:
        per_seed[tuple(r[k] for k in keys) + (r["seed"],)].append(r[metric])
    by_key = defaultdict(list)
    for k, vals in per_seed.items():
        vals = np.asarray(vals)
        finite = vals[~np.isnan(vals)]
        by_key[k[:-1]].append(float(finite.mean()) if len(finite) else float("nan"))
    return {k: (float(np.mean(v)), float(np.std(v)), len(v)) for k, v in by_key.items()}


def _write_table(path_stem: Path, header, body, note: str = "") -> None:
    with open(path_stem.with_suffix(".csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(body)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in body]
    path_stem.with_suffix(".md").write_text((note + "\n\n" if note else "") + "\n".join(lines) + "\n")


def _fmt(v):
    return "-" if v is None else f"{100 * v[0]:.2f} ± {100 * v[1]:.2f}"


def render(src: Path, out: Path, latency: Path | None = None) -> None:
    """All tables and figures from the ``rows-*.csv`` / ``run-*.json`` in ``src``.

    ``latency``: the Rust predictor bench's record for the inference-time
    table (default ``target/tactile-latency/predictor.json`` when present).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    rows, infos = _load(src)
    traces = sorted({r["trace"] for r in rows})
    archs = [a for a in ("fc", "lstm", "resnet") if any(r["arch"] == a for r in rows)]
    sides = [s for s in ("operator", "robot") if any(r["side"] == s for r in rows)]
    # The channels as the rows name them, in first-seen (schema) order: tables and
    # figures are sized to the schema the traces have.
    channels = list(dict.fromkeys(r["channel"] for r in rows))

    # Table 1 per trace.
    per_chan = _agg(rows, ("trace", "method", "arch", "side", "channel"))
    per_side = _agg(rows, ("trace", "method", "arch", "side"))
    for trace in traces:
        header = ["Channel"]
        cols = []
        for a in archs:
            for m in ("lefo", "lefo-sfv", "gp-sfv"):
                for s in sides:
                    header.append(f"{ARCH_NAMES[a]} {PAPER_NAMES[m]} {SIDE_TAG[s]}")
                    cols.append((m, a, s))
        body = []
        for c in dict.fromkeys(r["channel"] for r in rows if r["trace"] == trace):
            body.append([c] + [_fmt(per_chan.get((trace, m, a, s, c))) for m, a, s in cols])
        body.append(["Average"] + [_fmt(per_side.get((trace, m, a, s))) for m, a, s in cols])
        _write_table(out / f"table1-{trace}", header, body,
                     f"Accuracy acc_range (%) on {trace}, horizons 1..10, mean ± std over seeds.")

    # Table 2: overall per architecture, averaged over both sides.
    overall = _agg(rows, ("trace", "method", "arch"))
    header = ["Trace", "Architecture", "LeFo", "LeFo+SFV", "gain", "GP+SFV", "gain"]
    body = []
    for trace in traces:
        for a in archs:
            lefo = overall.get((trace, "lefo", a))
            ls = overall.get((trace, "lefo-sfv", a))
            gs = overall.get((trace, "gp-sfv", a))

            def gain(v):
                return "-" if v is None or lefo is None else f"{100 * (v[0] / lefo[0] - 1):+.1f} %"

            body.append([trace, ARCH_NAMES[a], _fmt(lefo), _fmt(ls), gain(ls), _fmt(gs), gain(gs)])
    _write_table(out / "table2", header, body, "Overall acc_range (%) per architecture (both sides).")

    # All methods, all metrics.
    header = ["Trace", "Side", "Method", "Arch", "acc_range %", "acc_rel %", "NRMSE", "NLPD", "cov95 %", "seeds"]
    body = []
    metr = {m: _agg(rows, ("trace", "side", "method", "arch"), m)
            for m in ("acc_range", "acc_rel", "nrmse", "nlpd", "cov95")}
    for key in sorted(metr["acc_range"], key=lambda k: (k[0], k[1], METHODS.index(k[2]), k[3])):
        v = {m: metr[m][key] for m in metr}
        body.append([key[0], SIDE_TAG[key[1]], PAPER_NAMES[key[2]], ARCH_NAMES[key[3]],
                     f"{100 * v['acc_range'][0]:.2f}", f"{100 * v['acc_rel'][0]:.2f}",
                     f"{v['nrmse'][0]:.4f}", "-" if np.isnan(v["nlpd"][0]) else f"{v['nlpd'][0]:.3f}",
                     "-" if np.isnan(v["cov95"][0]) else f"{100 * v['cov95'][0]:.1f}", v["acc_range"][2]])
    _write_table(out / "methods", header, body, "All methods, averaged over channels and horizons 1..10.")

    _latency_table(out, latency)

    # SFV tables and figures.
    header = ["Trace", "Side", "Scorer", *channels, "selected", "v(N)", "v(∅)", "seconds"]
    body, agree = [], []
    for trace, info in infos.items():
        for side, si in info.get("sides", {}).items():
            for key in ("sfv", "sfv_nn"):
                if key in si:
                    r = si[key]
                    body.append([trace, SIDE_TAG[side], r["scorer"], *[f"{v:.3f}" for v in r["shapley"]],
                                 " ".join(r["selected"]), f"{r['v_full']:.3f}", f"{r['v_empty']:.3f}",
                                 f"{r['score_seconds']:.1f}"])
            if "sfv_agreement" in si:
                g = si["sfv_agreement"]
                agree.append([trace, SIDE_TAG[side], f"{g['jaccard']:.2f}", f"{g['spearman']:.2f}",
                              " ".join(g["both"])])
            if "sfv" in si:
                r = si["sfv"]
                fig, ax = plt.subplots(figsize=(6, 3))
                ax.bar(r["players"], r["shapley"], color="tab:blue", label="GP scorer")
                if "sfv_nn" in si:
                    ax.bar(np.arange(len(r["players"])) + 0.3, si["sfv_nn"]["shapley"], width=0.3,
                           color="tab:orange", label="NN scorer")
                ax.axhline(0.1, color="red", linestyle="--", label="threshold 0.1")
                ax.set_ylabel("SFV φ")
                ax.set_title(f"{trace} {side}")
                ax.legend(fontsize=7)
                fig.tight_layout()
                fig.savefig(out / f"sfv-{trace}-{side}.png", dpi=120)
                plt.close(fig)
    if body:
        _write_table(out / "sfv", header, body,
                     "Shapley feature values (skill score on the validation split; see tactile.sfv).")
    if agree:
        _write_table(out / "sfv-agreement", ["Trace", "Side", "Jaccard", "Spearman ρ", "both select"],
                     agree, "Agreement of the GP and NN subset scorers.")

    # Heatmaps channel x trace.
    for method, arch in (("gp-sfv", "resnet"), ("gp-nn", "resnet"), ("lefo", "resnet"), ("gp", "-")):
        if not any(r["method"] == method and r["arch"] == arch for r in rows):
            continue
        fig, axes = plt.subplots(1, len(sides), figsize=(4 + 2.2 * len(traces) * len(sides) / 2, 4),
                                 squeeze=False)
        for ax, side in zip(axes[0], sides):
            grid = np.full((len(channels), len(traces)), np.nan)
            for j, t in enumerate(traces):
                for i, c in enumerate(channels):
                    v = per_chan.get((t, method, arch, side, c))
                    if v is not None:
                        grid[i, j] = 100 * v[0]
            im = ax.imshow(grid, vmin=0, vmax=100, cmap="viridis", aspect="auto")
            ax.set_xticks(range(len(traces)), traces, rotation=60, ha="right", fontsize=6)
            ax.set_yticks(range(len(channels)), channels)
            ax.set_title(f"{PAPER_NAMES[method]} {ARCH_NAMES[arch]} {SIDE_TAG[side]}")
            for i in range(grid.shape[0]):
                for j in range(grid.shape[1]):
                    if not np.isnan(grid[i, j]):
                        ax.text(j, i, f"{grid[i, j]:.0f}", ha="center", va="center", fontsize=6, color="w")
        fig.colorbar(im, ax=axes[0].tolist(), label="acc_range %")
        fig.savefig(out / f"heatmap-{method}-{arch}.png", dpi=120, bbox_inches="tight")
        plt.close(fig)

    # Error vs horizon.
    hz = _agg(rows, ("trace", "method", "arch", "side", "horizon"), "nrmse")
    for trace in traces:
        fig, ax = plt.subplots(figsize=(6, 4))
        for k, (method, arch) in enumerate((("zoh", "-"), ("linear", "-"), ("gp", "-"), ("lefo", "resnet"),
                                            ("gp-nn", "resnet"), ("gp-sfv", "resnet"))):
            for side, style in (("operator", "-"), ("robot", "--")):
                ys = [hz.get((trace, method, arch, side, h)) for h in range(1, 11)]
                if all(v is None for v in ys):
                    continue
                ax.plot(range(1, 11), [np.nan if v is None else v[0] for v in ys], style, color=f"C{k}",
                        label=f"{PAPER_NAMES[method]} {ARCH_NAMES[arch]} {SIDE_TAG[side]}")
        ax.set_xlabel("horizon (samples)")
        ax.set_ylabel("NRMSE")
        ax.set_yscale("log")
        ax.set_title(f"{trace}: error vs horizon (H solid, R dashed)")
        ax.legend(fontsize=6, ncol=2)
        fig.tight_layout()
        fig.savefig(out / f"horizon-{trace}.png", dpi=120)
        plt.close(fig)

    # Training times.
    header = ["Trace", "Side", "Job", "mean s", "runs", "SFV GP scorer s", "SFV NN scorer s", "selected"]
    body = []
    for trace, info in infos.items():
        for side, si in info.get("sides", {}).items():
            for job, secs in si.get("train_seconds", {}).items():
                body.append([trace, SIDE_TAG[side], job, f"{np.mean(secs):.1f}", len(secs),
                             f"{si.get('sfv', {}).get('score_seconds', float('nan')):.1f}",
                             f"{si.get('sfv_nn', {}).get('score_seconds', float('nan')):.1f}",
                             " ".join(si.get("selected", []))])
    if body:
        _write_table(out / "training-times", header, body, "Training time per job (oracle fit included).")
    print(f"report written to {out}")
