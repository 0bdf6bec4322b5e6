"""Full-size evaluation (not CI): the evaluation protocol on the real trace and the seven tasks.

Usage (from the repo root, after `make wheel`):
  OMP_NUM_THREADS=1 .venv/bin/python py/scripts/full_results.py --out results \
      --seeds 1 --epochs 15 --seconds 24 --max-windows 3000

Writes rows-<trace>.csv and run-<trace>.json (the `tactile report` format) per trace, then
renders the report tables with tactile.report.render. SFV selection: GP scorer (inside
evaluate_recording). The NN scorer runs only for --nn-task (both sides) for the agreement.
"""
import argparse, json, time
from pathlib import Path

import torch

from tactile.data import TASKS, load_recording, real_trace_path, simulate
from tactile.evaluate import EvalOptions, evaluate_recording, write_rows
from tactile.report import render
from tactile.sfv import agreement, score_subsets_nn, sfv_result

p = argparse.ArgumentParser()
p.add_argument("--out", required=True)
p.add_argument("--traces", default=",".join(["real", *TASKS]))
p.add_argument("--seeds", type=int, default=1)
p.add_argument("--epochs", type=int, default=15)
p.add_argument("--seconds", type=float, default=24.0)
p.add_argument("--max-windows", type=int, default=3000)
p.add_argument("--archs", default="fc,resnet,lstm")
p.add_argument("--methods", default=None, help="comma-separated (default all)")
p.add_argument("--nn-task", default="tapping-max-stiffness-z")
p.add_argument("--nn-epochs", type=int, default=30)
a = p.parse_args()
torch.set_num_threads(1)
out = Path(a.out); out.mkdir(parents=True, exist_ok=True)
opts = EvalOptions(architectures=a.archs.split(","), seeds=a.seeds, epochs=a.epochs,
                   max_train_windows=a.max_windows, threads=1,
                   methods=a.methods.split(",") if a.methods else None)
for name in a.traces.split(","):
    rec = load_recording(real_trace_path()) if name == "real" else simulate(name, a.seconds, 0)
    t0 = time.perf_counter()
    rows, info = evaluate_recording(rec, opts, progress=False)
    if name == a.nn_task:
        for side in rec.sides:
            t1 = time.perf_counter()
            nn = sfv_result(score_subsets_nn(rec, side, epochs=a.nn_epochs, max_windows=min(4000, a.max_windows),
                                             threads=1), opts.threshold, opts.min_keep)
            nn["seconds"] = time.perf_counter() - t1
            info["sides"][side]["sfv_nn"] = nn
            info["sides"][side]["sfv_agreement"] = agreement(info["sides"][side]["sfv"], nn)
    info["seconds"] = time.perf_counter() - t0
    info["options"] = vars(opts)
    write_rows(rows, out / f"rows-{rec.name}.csv")
    (out / f"run-{rec.name}.json").write_text(json.dumps(info, indent=2, default=float) + "\n")
    print(f"{rec.name}: {len(rows)} rows in {info['seconds']:.0f} s", flush=True)
render(out, out)
print("rendered", out, flush=True)
