"""SFV selection agreement between the GP scorer and the NN scorer on one side of one trace.

Usage (from the repo root, after `make wheel`; not CI, the NN scorer takes minutes):
  OMP_NUM_THREADS=1 .venv/bin/python py/scripts/scorer_agreement.py real operator \
      --epochs 8 --max-windows 1500 --out agreement.json

Prints the Jaccard index of the selected sets and the rank correlation of the values, then
both value vectors; writes the whole comparison as JSON to --out.
"""

import argparse
import json
import time
from pathlib import Path

import torch

from tactile.data import load_recording, real_trace_path, simulate
from tactile.sfv import agreement, score_subsets_gp, score_subsets_nn, sfv_result

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("trace", help="`real` (the IoTactileSim trace) or a simulator task name")
parser.add_argument("side", choices=["operator", "robot"])
parser.add_argument("--epochs", type=int, default=30)
parser.add_argument("--max-windows", type=int, default=4000)
parser.add_argument("--seconds", type=float, default=24.0, help="simulated length of a task")
parser.add_argument("--out", type=Path, required=True)
args = parser.parse_args()

torch.set_num_threads(1)
rec = load_recording(real_trace_path()) if args.trace == "real" else simulate(args.trace, args.seconds, 0)
t0 = time.perf_counter()
gp = sfv_result(score_subsets_gp(rec, args.side))
gp["seconds"] = time.perf_counter() - t0
t0 = time.perf_counter()
nn = sfv_result(score_subsets_nn(rec, args.side, epochs=args.epochs, max_windows=args.max_windows, threads=1))
nn["seconds"] = time.perf_counter() - t0
doc = {
    "trace": rec.name,
    "side": args.side,
    "nn_epochs": args.epochs,
    "nn_max_windows": args.max_windows,
    "gp": gp,
    "nn": nn,
    "agreement": agreement(gp, nn),
}
print(json.dumps({k: doc[k] for k in ("trace", "side", "agreement")}, indent=1))
for scorer in ("gp", "nn"):
    print(scorer, f"{doc[scorer]['seconds']:.0f} s", doc[scorer]["selected"],
          [round(v, 3) for v in doc[scorer]["shapley"]])
args.out.write_text(json.dumps(doc, indent=1, default=float))
