"""The ``tactile`` command line: simulate, import, sfv, train, export, evaluate, report.

Every subcommand has ``--help``. Bad input exits with status 2 and a message
that names the offending file or option.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from tactile._core import TactileError, Trace
from tactile.data import Recording

__all__ = ["main"]


# The TrainConfig switches that `tactile train` exposes as flags (None: the method's value).
SWITCHES = ("hold_skip", "last_sample_inputs", "optimizer", "kl_warmup_epochs", "noise_floor", "dropout",
            "lefo_game")


class CliError(Exception):
    """A user error: printed as ``tactile: error: ...`` with exit status 2."""


def _recording(args: argparse.Namespace) -> Recording:
    from tactile.data import TASKS, TraceFileError, load_recording, simulate

    if getattr(args, "trace", None):
        try:
            return load_recording(args.trace, format=args.format, schema=args.schema, rate_hz=args.rate,
                                  resample=args.resample, max_gap_periods=args.max_gap_periods)
        except ValueError as e:
            raise CliError(f"--trace: {e}") from e
    task = getattr(args, "task", None)
    if task:
        if task not in TASKS:
            raise CliError(f"--task {task!r}: expected one of {', '.join(TASKS)}")
        try:
            return simulate(task, args.seconds, args.sim_seed, schema=args.schema)
        except (TraceFileError, ValueError) as e:
            raise CliError(f"--schema: {e}") from e
    raise CliError("give --trace FILE or --task NAME")


def _side(rec: Recording, side: str) -> Trace:
    if side not in rec.sides:
        raise CliError(f"--side {side}: the recording has only {', '.join(rec.sides)}")
    return rec.sides[side]


def _channels(arg: str | None, names, option: str) -> list[int]:
    if arg is None:
        return list(range(len(names)))
    picked = []
    for c in arg.split(","):
        c = c.strip().split(".")[-1]
        if c not in names:
            raise CliError(f"{option}: unknown channel {c!r}; channels are {', '.join(names)}")
        picked.append(list(names).index(c))
    if not picked:
        raise CliError(f"{option}: no channels given")
    return sorted(set(picked))


def _add_source(p: argparse.ArgumentParser, simulated: bool = True) -> None:
    from tactile.data import FORMATS, RESAMPLE, SCHEMAS

    g = p.add_argument_group("data")
    g.add_argument("--trace", help="a trace file: IoTactileSim sDB.txt, delimited text with a header, "
                                   ".npy, .npz, a gatewayd MCAP recording, or CLIENT.csv,SERVER.csv")
    g.add_argument("--format", choices=FORMATS, help="the trace's format (default: detected from its content)")
    g.add_argument("--schema", help=f"the channels: {', '.join(SCHEMAS)} or a schema TOML file "
                                    "(default: from the file's header, or its channel count)")
    g.add_argument("--rate", type=float, help="sample rate in Hz of a file without a time column; for irregular "
                                              "time stamps, the nominal rate of the grid (default: the median step)")
    g.add_argument("--resample", choices=RESAMPLE,
                   help="how irregular time stamps of a delimited file are put onto the nominal grid, for every "
                        "channel (default: by channel kind: position and velocity linear, force hold)")
    g.add_argument("--max-gap-periods", type=float,
                   help="a time step longer than this many nominal periods is a gap, not interpolated across "
                        "(default 5; must be > 1)")
    if simulated:
        g.add_argument("--task", help="simulate this task instead (see `tactile simulate --help`)")
        g.add_argument("--seconds", type=float, default=20.0, help="simulated length in s (default 20)")
        g.add_argument("--sim-seed", type=int, default=0, help="simulator seed (default 0)")


def cmd_simulate(args) -> int:
    from tactile.data import TASKS, save_recording, simulate

    tasks = TASKS if args.task == "all" else [args.task]
    for t in tasks:
        if t not in TASKS:
            raise CliError(f"--task {t!r}: expected one of all, {', '.join(TASKS)}")
    out = Path(args.out)
    for t in tasks:
        try:
            rec = simulate(t, args.seconds, args.seed, schema=args.schema, rate_hz=args.rate)
        except (ValueError, TactileError) as e:
            raise CliError(f"simulate {t}: {e}") from e
        path = out / f"{t}.npz" if len(tasks) > 1 or out.suffix != ".npz" else out
        path.parent.mkdir(parents=True, exist_ok=True)
        save_recording(rec, path)
        print(f"{path}: {len(rec)} samples at {rec.rate_hz:g} Hz, sides {', '.join(rec.sides)}")
    return 0


def cmd_import(args) -> int:
    from tactile.data import load_recording, save_recording

    try:
        rec = load_recording(args.input)
    except ValueError as e:
        raise CliError(str(e)) from e
    save_recording(rec, args.out)
    print(f"{args.out}: {len(rec)} samples, sides {', '.join(rec.sides)}")
    return 0


def cmd_sfv(args) -> int:
    from tactile.sfv import VALUES, score_subsets, sfv_result

    rec = _recording(args)
    _side(rec, args.side)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for value in (VALUES if args.value == "all" else [args.value]):
        t0 = time.perf_counter()
        table = score_subsets(value, rec, args.side, seed=args.seed, nn_epochs=args.epochs, progress=True)
        res = sfv_result(table, threshold=args.threshold, min_keep=args.min_keep)
        res["seconds"] = time.perf_counter() - t0
        results[table.scorer] = res
        print(f"{value} value function ({res['seconds']:.1f} s): selected {', '.join(res['selected'])} "
              f"({res['rule']})")
        for name, phi in zip(res["players"], res["shapley"]):
            print(f"  {name:5s} {phi:+.4f}")
    doc = {"trace": rec.name, "side": args.side, "threshold": args.threshold, "scorers": results}
    (out / f"sfv-{args.side}.json").write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {out / f'sfv-{args.side}.json'}")
    return 0


def _selected_from(path: str, side: str, names) -> list[int]:
    try:
        doc = json.loads(Path(path).read_text())
        scorers = doc["scorers"]
        # The paper's value function first, then the GP scorer, then whichever was run.
        sel = scorers.get("trained", scorers.get("gp", next(iter(scorers.values()))))["selected"]
    except (OSError, json.JSONDecodeError, KeyError, StopIteration) as e:
        raise CliError(f"--sfv {path}: not an sfv result written by `tactile sfv` ({e})") from e
    if doc.get("side") != side:
        raise CliError(f"--sfv {path}: selection is for side {doc.get('side')!r}, not {side!r}")
    return _channels(",".join(sel), names, "--sfv")


def cmd_train(args) -> int:
    import torch

    from tactile.train import method_config, train_gp_nn

    rec = _recording(args)
    names = _side(rec, args.side).schema.names
    if args.sfv and args.channels:
        raise CliError("--sfv and --channels are exclusive")
    inputs = (_selected_from(args.sfv, args.side, names) if args.sfv
              else _channels(args.channels, names, "--channels"))
    method = args.method
    if method.startswith("gp-sfv") and not (args.sfv or args.channels):
        raise CliError(f"--method {method} needs --sfv FILE or --channels")
    try:
        cfg = method_config(method, architecture=args.arch, epochs=args.epochs, seed=args.seed,
                            max_train_windows=args.max_windows, threads=args.threads, lr=args.lr,
                            checkpoint_dir=Path(args.out) / "checkpoints",
                            command="tactile " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
                            **{k: getattr(args, k) for k in SWITCHES})
    except ValueError as e:
        raise CliError(str(e)) from e
    if method in ("lefo", "lefo+", "lefo-sfv"):
        from tactile.lefo import require_aligned, train_lefo

        try:
            require_aligned(rec)
        except ValueError as e:
            raise CliError(f"{e}; a recording with lost samples trains --method gp-nn or gp-sfv "
                           "(windows are cut at gaps), LeFo needs a trace of both sides") from e
        trained = train_lefo(rec, args.side, cfg, own_inputs=inputs if method == "lefo-sfv" else None)
    else:
        # GP+SFV: the selected channels' windows; the switches decide what it does with the rest.
        history = inputs if method.startswith("gp-sfv") else None
        trained = train_gp_nn(rec, args.side, range(len(names)) if history else inputs, cfg,
                              history=history)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.save({"trained": trained, "recording": rec.name}, out / "trained.pt")
    reads = ", ".join(trained.input_names)
    if trained.history_names and trained.history_names != trained.input_names:
        reads += f" (windows of {', '.join(trained.history_names)}; last sample of the rest)"
    print(f"{out / 'trained.pt'}: {args.arch} {method} on {reads}; "
          f"oracle {trained.oracle_seconds:.1f} s, training {trained.train_seconds:.1f} s, "
          f"best val JSD {min(h['val_jsd'] for h in trained.history):.4f}; "
          f"{trained.dropped_for_gaps} windows dropped for gaps")
    if args.export:
        _export(trained, rec, args.export)
    return 0


def _golden_windows(trained, rec: Recording, count: int = 4) -> np.ndarray:
    """Raw input windows ``[count, W, n_in]`` from the validation split, by the signal crate."""
    from tactile._core import windows
    from tactile.data import split_rows

    w = trained.config.window
    _, (start, stop), _ = split_rows(len(rec))
    stride = max(1, (stop - start - w - 1) // count)
    parts = []
    for side in dict.fromkeys(q.split(".", 1)[0] for q in trained.input_names):
        trace = rec.side(side)
        cols = [trace.schema.names.index(q.split(".", 1)[1]) for q in trained.input_names
                if q.split(".", 1)[0] == side]
        x, _, _ = windows(trace, start, stop, w, 1, inputs=cols, stride=stride)
        parts.append(x[:count])
    return np.concatenate(parts, axis=2)


def _export(trained, rec: Recording, out_dir: str) -> None:
    from tactile.bundle import export_bundle

    path = export_bundle(trained, out_dir, _golden_windows(trained, rec))
    size = sum(f.stat().st_size for f in Path(path).iterdir())
    print(f"{path}: bundle written and validated ({size / 1e6:.2f} MB; {len(trained.output_names)} channels at "
          f"{trained.rate_hz:g} Hz)")


def cmd_export(args) -> int:
    import torch

    path = Path(args.model) / "trained.pt"
    if not path.exists():
        raise CliError(f"--model {args.model}: no trained.pt there (run `tactile train --out DIR`)")
    try:
        saved = torch.load(path, weights_only=False)
    except Exception as e:  # torch raises many types for a corrupt file
        raise CliError(f"--model {path}: cannot load: {e}") from e
    trained = saved["trained"]
    if args.trace or args.task:
        rec = _recording(args)
    else:
        raise CliError("give the training data again (--trace or --task) for the golden windows")
    _export(trained, rec, args.out)
    return 0


def cmd_evaluate(args) -> int:
    from tactile.evaluate import EvalOptions, evaluate_recording, nrmse_table, write_rows

    rec = _recording(args)
    opts = EvalOptions(architectures=args.arch.split(","), seeds=args.seeds, epochs=args.epochs,
                       methods=args.methods.split(",") if args.methods else None,
                       max_train_windows=args.max_windows, min_keep=args.min_keep)
    if args.tuned:
        from tactile.tune import load_tuned

        try:
            opts.tuned = load_tuned(args.tuned, rec)
        except ValueError as e:
            raise CliError(f"--tuned: {e}") from e
    try:
        rows, info = evaluate_recording(rec, opts, progress=True)
    except ValueError as e:
        raise CliError(str(e)) from e
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_rows(rows, out / f"{rec.name}.csv")
    (out / f"{rec.name}.json").write_text(json.dumps(info, indent=2, default=float) + "\n")
    table = nrmse_table(rows)
    (out / f"{rec.name}.md").write_text(table)
    print(table)
    print(f"wrote {out / (rec.name + '.csv')} ({len(rows)} rows) and {out / (rec.name + '.md')}")
    return 0


def cmd_tune(args) -> int:
    from tactile.evaluate import EvalOptions
    from tactile.tune import tune_recording

    rec = _recording(args)
    base = EvalOptions(architectures=args.arch.split(","), epochs=args.epochs,
                       methods=args.methods.split(","), max_train_windows=args.max_windows)
    try:
        doc = tune_recording(rec, base, quick=args.quick, progress=True)
    except ValueError as e:
        raise CliError(str(e)) from e
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n")
    for key, choice in doc["choices"].items():
        print(f"{key}: {choice['settings']} (validation NRMSE {choice['val_nrmse']:.4f})")
    print(f"wrote {out} ({len(doc['trials'])} trials, {doc['seconds']:.0f} s); "
          f"use it with `tactile evaluate --tuned {out}`")
    return 0


def cmd_results(args) -> int:
    from tactile.data import TASKS
    from tactile.results import ResultsOptions, run_results

    traces = args.traces.split(",")
    for t in traces:
        if t != "real" and t not in TASKS:
            raise CliError(f"--traces: unknown trace {t!r}; expected 'real' or one of {', '.join(TASKS)}")
    opts = ResultsOptions(traces=traces, architectures=args.arch.split(","), seeds=args.seeds,
                          epochs=args.epochs, max_train_windows=args.max_windows, seconds=args.seconds,
                          ablation=args.ablation, quick=args.quick, small_grid=args.small_grid)
    try:
        run_results(Path(args.out), Path(args.work), opts)
    except FileNotFoundError as e:
        raise CliError(f"{e}: the real trace is missing (see docs/datasets.md)") from e
    except ValueError as e:
        raise CliError(str(e)) from e
    return 0


def cmd_inspect(args) -> int:
    from tactile.inspect import describe, render

    args.trace = args.file
    doc = describe(_recording(args))
    print(json.dumps(doc, indent=2) if args.json else render(doc))
    return 0


def cmd_report(args) -> int:
    from tactile.data import TASKS
    from tactile.report import run_report

    traces = args.traces.split(",") if args.traces else None
    for t in traces or []:
        if t != "real" and t not in TASKS:
            raise CliError(f"--traces: unknown trace {t!r}; expected 'real' or one of {', '.join(TASKS)}")
    if args.from_dir and not Path(args.from_dir).is_dir():
        raise CliError(f"--from-dir {args.from_dir}: not a directory")
    if args.latency and not Path(args.latency).is_file():
        raise CliError(f"--latency {args.latency}: no such file")
    run_report(Path(args.out), quick=args.quick, traces=traces, seeds=args.seeds, epochs=args.epochs,
               from_csv=args.from_dir, seconds=args.seconds, max_windows=args.max_windows,
               nn_scorer_epochs=args.nn_scorer_epochs,
               latency=Path(args.latency) if args.latency else None)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from tactile.data import SIDES
    from tactile.train import METHODS

    p = argparse.ArgumentParser(prog="tactile", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate a task (both sides) into an .npz")
    s.add_argument("--task", required=True, help="task name or 'all'")
    s.add_argument("--seconds", type=float, default=60.0)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--rate", type=float, help="sample rate of both sides, Hz (default 1000)")
    s.add_argument("--schema", help="the view of each side to keep: one-dof, six-dof or a schema TOML file "
                                    "(default: the simulator's nine channels)")
    s.add_argument("--out", required=True, help="output .npz (or a directory for --task all)")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("import", help="convert a trace file (IoTactileSim sDB.txt) into an .npz")
    s.add_argument("input")
    s.add_argument("--out", required=True)
    s.set_defaults(func=cmd_import)

    s = sub.add_parser("sfv", help="Shapley feature values over all 2^M channel subsets")
    _add_source(s)
    s.add_argument("--side", choices=SIDES, default="operator")
    s.add_argument("--value", choices=("trained", "gp-scorer", "nn-scorer", "all"), default="trained",
                   help="the value function v(S): trained (the paper's: a predictor trained per subset, its "
                        "validation accuracy), gp-scorer (restricted-length-scale GP, fast), nn-scorer "
                        "(batched MLPs against the GP oracle) or all of them (tactile.sfv)")
    s.add_argument("--threshold", type=float, default=0.1, help="keep channels with phi >= this")
    s.add_argument("--min-keep", type=int,
                   help="also keep the top this many (the + methods' selection; default: phi >= threshold "
                        "alone, as the paper)")
    s.add_argument("--epochs", type=int, default=30, help="nn-scorer epochs")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True, help="output directory")
    s.set_defaults(func=cmd_sfv)

    s = sub.add_parser("train", help="train a network (GP oracle + JSD, or LeFo)")
    _add_source(s)
    s.add_argument("--side", choices=SIDES, default="operator")
    s.add_argument("--arch", choices=("fc", "resnet", "lstm"), default="fc")
    s.add_argument("--method", choices=METHODS, default="gp-nn",
                   help="a name without + is the paper as it states it, a + name this project's variant "
                        "with every switch below on; lefo-sfv is LeFo+SFV (tactile.train.method_config)")
    s.add_argument("--sfv", help="sfv-<side>.json from `tactile sfv`: train on its selection")
    s.add_argument("--channels", help="comma-separated input channels (default: all)")
    s.add_argument("--epochs", type=int, default=40)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--max-windows", type=int, default=12000, help="subsample training windows")
    s.add_argument("--threads", type=int, default=1)
    g = s.add_argument_group("switches", "each overrides the method's value (tactile.train.TrainConfig "
                                         "says why each exists), so an ablation turns one on alone")
    g.add_argument("--hold-skip", action=argparse.BooleanOptionalAction, default=None,
                   help="predict each channel SFV drops as its hold plus a learnt change (+ methods: on)")
    g.add_argument("--last-sample-inputs", action=argparse.BooleanOptionalAction, default=None,
                   help="the dropped channels' last sample is an input (+ methods: on)")
    g.add_argument("--optimizer", choices=("sgd", "adam"),
                   help="sgd: the paper's SGD, momentum 0.9 (paper methods); adam (+ methods)")
    g.add_argument("--kl-warmup-epochs", type=int,
                   help="epochs of closed-form KL before the MC-JSD (paper methods 0, + methods 2)")
    g.add_argument("--noise-floor", action=argparse.BooleanOptionalAction, default=None,
                   help="bound the oracle's likelihood noise below by 0.1 (+ methods: on)")
    g.add_argument("--dropout", type=float, help="dropout rate (paper methods 0.1, + methods 0)")
    g.add_argument("--lefo-game", choices=("alternating", "weighted"),
                   help="LeFo: the alternating min-max game (lefo) or one weighted loss (lefo+, lefo-sfv)")
    s.add_argument("--lr", type=float, help="learning rate (default 0.01 SGD, 1e-3 Adam)")
    s.add_argument("--out", required=True, help="output directory (trained.pt, checkpoints/)")
    s.add_argument("--export", help="also write a bundle to this directory")
    s.set_defaults(func=cmd_train)

    s = sub.add_parser("export", help="write a model bundle (docs/bundle.md) from `tactile train` output")
    _add_source(s)
    s.add_argument("--model", required=True, help="the --out directory of `tactile train`")
    s.add_argument("--out", required=True, help="bundle directory")
    s.set_defaults(func=cmd_export)

    s = sub.add_parser("evaluate", help="the paper's protocol on one recording, rows to CSV")
    _add_source(s)
    s.add_argument("--arch", default="fc,lstm,resnet")
    s.add_argument("--methods", help="comma-separated subset of methods (default all)")
    s.add_argument("--seeds", type=int, default=10)
    s.add_argument("--epochs", type=int, default=40)
    s.add_argument("--max-windows", type=int, default=12000, help="training windows per model")
    s.add_argument("--min-keep", type=int, default=6,
                   help="the + methods' SFV selection keeps at least this many channels (gp-sfv: "
                        "phi >= 0.1 alone)")
    s.add_argument("--tuned", help="the settings `tactile tune` chose on the validation split (its JSON)")
    s.add_argument("--out", required=True)
    s.set_defaults(func=cmd_evaluate)

    s = sub.add_parser("tune", help="choose every open setting on the validation split (JSON for evaluate)")
    _add_source(s)
    s.add_argument("--arch", default="fc")
    s.add_argument("--methods", default="gp-sfv,lefo,gp-nn,gp-sfv+,lefo+,gp-nn+",
                   help="comma-separated network methods (default the paper's three and their + forms)")
    s.add_argument("--epochs", type=int, default=40, help="the epoch budget (candidates: it and half of it)")
    s.add_argument("--max-windows", type=int, default=12000, help="training windows per model")
    s.add_argument("--quick", action="store_true", help="two candidates per setting")
    s.add_argument("--out", required=True, help="the JSON record of every trial and the choices")
    s.set_defaults(func=cmd_tune)

    s = sub.add_parser("results", help="docs/results.md: tune on validation, evaluate on test, render")
    s.add_argument("--out", default="docs/results.md")
    s.add_argument("--work", default="target/results", help="rows and tuning records (default target/results)")
    s.add_argument("--traces", default="real", help="comma-separated: real and/or task names (default real)")
    s.add_argument("--arch", default="fc,resnet")
    s.add_argument("--seeds", type=int, default=10)
    s.add_argument("--epochs", type=int, default=40)
    s.add_argument("--max-windows", type=int, default=12000, help="training windows per model")
    s.add_argument("--seconds", type=float, default=60.0, help="a simulated task's length in s")
    s.add_argument("--ablation", action="store_true", help="also GP+SFV (paper) with each switch on alone")
    s.add_argument("--quick", action="store_true", help="CI size: a slice of the real trace, two candidates")
    s.add_argument("--small-grid", action="store_true", help="tune two candidates per setting")
    s.set_defaults(func=cmd_results)

    s = sub.add_parser("inspect", help="what a trace file holds: schema, rate, duration, gaps, ranges, split")
    s.add_argument("file")
    _add_source(s, simulated=False)
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s.set_defaults(func=cmd_inspect)

    s = sub.add_parser("report", help="tables (Markdown, CSV) and figures for the real trace and seven tasks")
    s.add_argument("--out", required=True)
    s.add_argument("--quick", action="store_true", help="CI size: short traces, 1 seed, few epochs")
    s.add_argument("--traces", help="comma-separated: real and/or task names (default all)")
    s.add_argument("--seeds", type=int, default=None)
    s.add_argument("--epochs", type=int, default=None)
    s.add_argument("--seconds", type=float, help="simulated task length in s (default 60; quick 12)")
    s.add_argument("--max-windows", type=int, help="training windows per model (default 12000)")
    s.add_argument("--nn-scorer-epochs", type=int, help="epochs of the batched NN SFV scorer (default 30)")
    s.add_argument("--from-dir", help="re-render from the CSVs of an earlier report directory")
    s.add_argument("--latency", help="the Rust predictor bench's record for the inference-time table "
                                     "(default target/tactile-latency/predictor.json when present)")
    s.set_defaults(func=cmd_report)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CliError as e:
        print(f"tactile {args.command}: error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        print(f"tactile {args.command}: error: {e.filename}: {e.strerror}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
