"""``tactile results``: ``docs/results.md`` from one command.

For each trace, real first (IoTactileSim sDB.txt, the operator side), then
any simulated task asked for (labelled as simulated):

1. :func:`tactile.tune.tune_recording` chooses every open setting of every
   network method on the validation split (seed ``0``);
2. :func:`tactile.evaluate.evaluate_recording` reads the test split once,
   with those settings, for every seed;
3. the best ``+`` variant is the method and architecture with the lowest
   *validation* score of step 1 (never a test figure);
4. with ``--ablation``, the paper's GP+SFV is run again with each switch of
   :data:`tactile.train.PLUS_SWITCHES` turned on alone, on the same seeds.

Seeds: on the real trace a seed is the network initialisation (and the
order of its batches and Monte-Carlo draws); the trace is fixed, so ZOH,
Linear and the online GP have one value. On a simulated task a seed is also
the simulator seed: seed ``s`` simulates the task with seed ``s`` and trains
the networks with seed ``s``, so every method has a value per seed.

The headline is the NRMSE gain over ZOH, ``1 - NRMSE_method / NRMSE_ZOH``
per channel at horizons 1, 5 and 10 (acc_range, the paper's accuracy, sits
at 99.5-99.9 % for every learned method on the real trace and separates
nothing), with a paired test across seeds: the Wilcoxon signed-rank test
(two-sided, exact) of the per-seed differences, against ZOH and between
the best variant and the paper's GP+SFV.
"""

from __future__ import annotations

import json
import os
import platform
import shlex
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tactile.data import TASKS, Recording, load_recording, real_trace_path, simulate
from tactile.evaluate import EvalOptions, evaluate_recording, read_rows, write_rows
from tactile.train import PAPER_SWITCHES, PLUS_SWITCHES

__all__ = ["HORIZONS", "ResultsOptions", "paired_p", "render_results", "run_results"]

HORIZONS = (1, 5, 10)
# The methods the headline compares; the "+" ones compete for "best variant".
PAPER_METHODS = ("gp-sfv", "lefo", "gp-nn")
PLUS_METHODS = ("gp-sfv+", "lefo+", "gp-nn+")
NAMES = {"zoh": "ZOH", "linear": "Linear", "gp": "GP (online)", "gp-sfv": "GP+SFV (paper)",
         "lefo": "LeFo (paper)", "gp-nn": "GP-NN (paper)", "gp-sfv+": "GP+SFV+", "lefo+": "LeFo+",
         "gp-nn+": "GP-NN+", "lefo-sfv": "LeFo+SFV"}
# Switches differing between the paper's and our methods, and their "on" values (the ablation).
ABLATION = {k: v for k, v in PLUS_SWITCHES.items() if PAPER_SWITCHES[k] != v and k != "lefo_game"}


@dataclass
class ResultsOptions:
    """What :func:`run_results` runs."""

    traces: list[str] = field(default_factory=lambda: ["real"])
    architectures: list[str] = field(default_factory=lambda: ["fc", "resnet"])
    seeds: int = 10
    epochs: int = 40
    max_train_windows: int = 12000
    seconds: float = 60.0  # a simulated task's length
    ablation: bool = False
    ablation_arch: str = "fc"
    quick: bool = False  # CI size: a slice of the real trace, and the small grid
    small_grid: bool = False  # the tuner's two candidates per setting


def paired_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of the paired differences ``a - b``; NaN with fewer
    than 5 pairs (no two-sided p below 0.05 exists then) and 1 when every difference is 0."""
    from scipy.stats import wilcoxon

    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    d = d[np.isfinite(d)]
    if len(d) < 5:
        return float("nan")
    if np.all(d == 0):
        return 1.0
    return float(wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def _machine() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}, " \
           f"Python {platform.python_version()}"


def _recordings(name: str, opts: ResultsOptions) -> tuple[str, list[tuple[int, Recording]]]:
    """``(label, [(seed, recording)])``: one recording for a real trace, one per seed simulated."""
    if name == "real":
        path = real_trace_path()
        if not path.exists():
            raise FileNotFoundError(path)
        rec = load_recording(path)
        if opts.quick:
            rec = Recording(rec.name, {"operator": rec.side("operator").slice(5000, 17000)})
        return f"{rec.name} (real, IoTactileSim operator trace)", [(0, rec)]
    if name not in TASKS:
        raise ValueError(f"unknown trace {name!r}; expected 'real' or one of {', '.join(TASKS)}")
    return (f"{name} (simulated, {opts.seconds:g} s per seed)",
            [(s, simulate(name, opts.seconds, s)) for s in range(opts.seeds)])


def run_results(out: Path, work: Path, opts: ResultsOptions, progress: bool = True) -> None:
    """Tune, evaluate and render ``out`` (Markdown); rows and tuning records go to ``work``."""
    from tactile.tune import tune_recording

    started = time.perf_counter()
    work.mkdir(parents=True, exist_ok=True)
    sections = []
    for name in opts.traces:
        t0 = time.perf_counter()
        label, recs = _recordings(name, opts)
        base = EvalOptions(architectures=opts.architectures, epochs=opts.epochs, seeds=1,
                           max_train_windows=opts.max_train_windows,
                           methods=["zoh", "linear", "gp", *PAPER_METHODS, *PLUS_METHODS])
        tuned = tune_recording(recs[0][1], base, quick=opts.quick or opts.small_grid, progress=progress)
        (work / f"tune-{name}.json").write_text(json.dumps(tuned, indent=2) + "\n")
        choices = {k: v["settings"] for k, v in tuned["choices"].items()}
        plus = {k: v for k, v in tuned["choices"].items() if k.split("/")[0] in PLUS_METHODS}
        best = min(plus, key=lambda k: plus[k]["val_nrmse"])
        rows: list[dict] = []
        section = {"name": name, "label": label, "rows": str(work / f"rows-{name}.csv"),
                   "tune": str(work / f"tune-{name}.json"), "best": best, "seconds": 0.0}
        sections.append(section)
        # Seed by seed, rendering after each, so a long run shows its seeds so far.
        for seed in range(opts.seeds):
            rec = recs[seed][1] if len(recs) > 1 else recs[0][1]
            methods = base.methods if len(recs) > 1 or seed == 0 else [*PAPER_METHODS, *PLUS_METHODS]
            eval_opts = EvalOptions(**{**vars(base), "methods": methods, "seeds": 1, "first_seed": seed,
                                       "tuned": choices})
            rows += evaluate_recording(rec, eval_opts, progress=progress)[0]
            if opts.ablation:
                for switch, value in ABLATION.items():
                    abl = EvalOptions(**{**vars(eval_opts), "methods": ["gp-sfv"],
                                         "architectures": [opts.ablation_arch], "overrides": {switch: value}})
                    for r in evaluate_recording(rec, abl)[0]:
                        rows.append({**r, "method": f"gp-sfv +{switch}"})
            write_rows(rows, work / f"rows-{name}.csv")
            section["seconds"] = time.perf_counter() - t0
            _write(out, work, opts, sections, started)
    _write(out, work, opts, sections, started)
    print(f"wrote {out} ({time.perf_counter() - started:.0f} s); rows and tuning records in {work}")


def _write(out: Path, work: Path, opts: ResultsOptions, sections: list[dict], started: float) -> None:
    meta = {"command": "tactile " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else
            "tactile results", "machine": _machine(), "seconds": time.perf_counter() - started,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "options": vars(opts),
            "sections": sections}
    (work / "results.json").write_text(json.dumps(meta, indent=2) + "\n")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render_results(meta))


def _label(key: tuple[str, str]) -> str:
    method, arch = key
    base = NAMES.get(method, method)
    return base if arch == "-" else f"{base} {arch}"


def _by_seed(rows: list[dict]) -> dict:
    """``table[(method, arch)][(channel, horizon)][seed] = nrmse``."""
    table: dict = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        table[(r["method"], r["arch"])][(r["channel"], r["horizon"])][r["seed"]] = r["nrmse"]
    return table


def _paired(table: dict, key, ref, cell) -> tuple[np.ndarray, np.ndarray]:
    """The per-seed values of ``key`` and ``ref`` at ``cell``; a reference with one value (a
    deterministic method on a real trace) pairs with every seed."""
    mine, theirs = table[key][cell], table[ref][cell]
    seeds = sorted(mine)
    a = np.array([mine[s] for s in seeds])
    b = np.array([theirs.get(s, next(iter(theirs.values()))) if len(theirs) == 1 else theirs.get(s, np.nan)
                  for s in seeds])
    return a, b


def _fmt(values: np.ndarray, scale: float = 1.0, digits: int = 3, sign: bool = False) -> str:
    v = np.asarray(values, dtype=np.float64) * scale
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return "n/a"
    lead = f"{v.mean():+.{digits}f}" if sign else f"{v.mean():.{digits}f}"
    return lead if len(v) == 1 else f"{lead} ± {v.std(ddof=1):.{digits}f}"


def _star(p: float) -> str:
    return "" if not np.isfinite(p) else " **" if p < 0.01 else " *" if p < 0.05 else ""


def render_results(meta: dict) -> str:
    """The Markdown of ``docs/results.md`` from :func:`run_results`' record."""
    lines = ["# Results", "",
             f"Generated by `{meta['command']}` on {meta['date']} in {meta['seconds']:.0f} s, on "
             f"{meta['machine']}. Everything below is regenerated by that command; "
             "`tactile.results` says how each figure is made.", "",
             "- Every setting was chosen on the validation split by `tactile tune` (its choices are listed per "
             "trace); the test split was read once, by the evaluation.",
             "- Seeds: on a real trace a seed is the network initialisation (ZOH, Linear and the online GP are "
             "deterministic: one value); on a simulated task it is also the simulator seed.",
             "- NRMSE is the RMSE over the channel's training-split standard deviation. Gain over ZOH is "
             "`1 - NRMSE / NRMSE_ZOH` in %, positive is better. `*` p < 0.05, `**` p < 0.01: two-sided "
             "Wilcoxon signed-rank test of the per-seed differences (n/a below 5 seeds).",
             "- The best variant is the `+` method and architecture with the lowest validation score.", ""]
    for section in meta["sections"]:
        rows = read_rows(Path(section["rows"]))
        tune = json.loads(Path(section["tune"]).read_text())
        table = _by_seed(rows)
        chans = list(dict.fromkeys(r["channel"] for r in rows))
        seeds = sorted({r["seed"] for r in rows})
        best = tuple(section["best"].split("/"))
        paper = [k for k in table if k[0] in PAPER_METHODS]
        plus = [k for k in table if k[0] in PLUS_METHODS]
        lines += [f"## {section['label']}", "",
                  f"{len(seeds)} seed(s), {section['seconds']:.0f} s. Best variant (validation): "
                  f"**{_label(best)}**.", ""]
        zoh = ("zoh", "-")
        lines += [f"### NRMSE per channel at horizon 10, mean ± std over {len(seeds)} seeds", "",
                  "| method | " + " | ".join(chans) + " |", "|---" * (len(chans) + 1) + "|"]
        for key in [zoh, *[k for k in paper if k[0] in ("gp-sfv", "lefo")], best]:
            if key not in table:
                continue
            cells = []
            for c in chans:
                a = np.array(list(table[key][(c, 10)].values()))
                cell = _fmt(a, digits=4)
                if key == best and ("gp-sfv", best[1]) in table:
                    x, y = _paired(table, key, ("gp-sfv", best[1]), (c, 10))
                    cell += _star(paired_p(x, y))
                cells.append(cell)
            lines.append(f"| {_label(key)} | " + " | ".join(cells) + " |")
        lines += ["", f"Stars on the best variant: its paired test against GP+SFV (paper) {best[1]}.", ""]
        for h in HORIZONS:
            lines += [f"### Gain over ZOH (%) at horizon {h}", "",
                      "| method | " + " | ".join(chans) + " | mean |", "|---" * (len(chans) + 2) + "|"]
            for key in sorted(table, key=lambda k: (k[0] not in ("linear", "gp"), k[0] not in PAPER_METHODS,
                                                    k[0], k[1])):
                if key == zoh:
                    continue
                cells, means = [], []
                for c in chans:
                    a, z = _paired(table, key, zoh, (c, h))
                    gain = 1 - a / z
                    means.append(gain)
                    cells.append(_fmt(gain, 100, 1, sign=True) + _star(paired_p(a, z)))
                mean = np.nanmean(np.vstack(means), axis=0) if means else np.array([])
                lines.append(f"| {_label(key)} | " + " | ".join(cells) + f" | {_fmt(mean, 100, 1, sign=True)} |")
            lines.append("")
        abl = sorted(k for k in table if k[0].startswith("gp-sfv +"))
        ref: tuple[str, str] | None = ("gp-sfv", abl[0][1]) if abl else None
        if ref is not None and ref in table:
            lines += [f"### Ablation: GP+SFV (paper) {ref[1]} with one switch on", "",
                      "Mean NRMSE over channels and horizons 1..10 on the test split; change against the paper's "
                      "form, paired by seed.", "", "| variant | NRMSE | change (%) |", "|---|---|---|"]

            def overall(key: tuple[str, str]) -> dict[int, float]:
                per: defaultdict[int, list[float]] = defaultdict(list)
                for _cell, by in table[key].items():
                    for s, v in by.items():
                        if np.isfinite(v):
                            per[s].append(v)
                return {s: float(np.mean(v)) for s, v in per.items()}

            base_vals = overall(ref)
            lines.append(f"| {_label(ref)} | {_fmt(np.array(list(base_vals.values())), digits=4)} | - |")
            for key in abl:
                vals = overall(key)
                s_common = sorted(set(vals) & set(base_vals))
                a = np.array([vals[s] for s in s_common])
                b = np.array([base_vals[s] for s in s_common])
                lines.append(f"| {key[0]} {key[1]} | {_fmt(a, digits=4)} | "
                             f"{_fmt(a / b - 1, 100, 1, sign=True)}{_star(paired_p(a, b))} |")
            lines.append("")
        lines += ["### acc_range (%) for reference, mean over channels and horizons 1..10", "",
                  "| method | acc_range |", "|---|---|"]
        acc: defaultdict[tuple[str, str], defaultdict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
        for r in rows:
            if np.isfinite(r["acc_range"]):
                acc[(r["method"], r["arch"])][r["seed"]].append(r["acc_range"])
        for key in [zoh, *paper, *plus]:
            if key in acc:
                lines.append(f"| {_label(key)} | "
                             f"{_fmt(np.array([np.mean(v) for v in acc[key].values()]), 100, 2)} |")
        lines += ["", f"### Tuning on the validation split ({len(tune['trials'])} trials, "
                      f"{tune['seconds']:.0f} s)", "", "| method | chosen | validation NRMSE | trials |",
                  "|---|---|---|---|"]
        for key, choice in tune["choices"].items():
            m, a = key.split("/")
            n = sum(1 for t in tune["trials"] if t["method"] == m and t["arch"] == a)
            shown = ", ".join(f"{k}={v}" for k, v in choice["settings"].items())
            lines.append(f"| {_label((m, a))} | {shown} | {choice['val_nrmse']:.4f} | {n} |")
        lines.append("")
    return "\n".join(lines)
