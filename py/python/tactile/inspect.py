"""``tactile inspect``: what a trace file holds, as the pipeline will read it."""

from __future__ import annotations

import numpy as np

from tactile._core import ChannelStats
from tactile.data import Recording, split_rows

__all__ = ["describe", "render"]


def _resampling(steps: dict | None, names: list[str]) -> dict | None:
    """The time steps of a delimited file and whether and how they were resampled; ``None`` without a time column."""
    if steps is None:
        return None
    methods = steps["methods"]
    return {
        "resampled": steps["resampled"],
        "methods": dict(zip(names, methods)) if methods is not None else None,
        "max_gap_periods": steps["max_gap_periods"],
        "steps": {k: steps[k] for k in ("source_rows", "period_ns", "min_step_ns", "median_step_ns", "max_step_ns",
                                        "irregular_steps", "gap_steps")},
    }


def describe(rec: Recording) -> dict:
    """Schema, rate, duration, gaps, time steps and resampling, per-channel range and std, and the split."""
    train, validation, test = split_rows(len(rec))
    doc: dict = {"name": rec.name, "format": rec.source, "rate_hz": rec.rate_hz, "sides": {}}
    for side, trace in rec.sides.items():
        stats = ChannelStats.from_values(trace.data)
        channels = []
        for i, c in enumerate(trace.schema.channels):
            col = trace.data[:, i]
            channels.append({"name": c.name, "kind": c.kind, "unit": c.unit, "min": float(col.min()),
                             "max": float(col.max()), "std": float(np.asarray(stats.std)[i])})
        doc["sides"][side] = {
            "rows": len(trace), "duration_s": trace.duration_s, "channels": channels,
            "gaps": len(rec.gaps_of(side)), "lost": rec.lost.get(side, {}),
            "resample": _resampling(rec.steps.get(side), trace.schema.names),
        }
    doc["split"] = {"train": train, "validation": validation, "test": test}
    return doc


def _render_resampling(r: dict | None) -> str:
    if r is None:
        return "none (the rows are taken as the file holds them)"
    st = r["steps"]
    ms = ", ".join(f"{st[k] / 1e6:.4g}" for k in ("min_step_ns", "median_step_ns", "max_step_ns"))
    steps = f"{st['source_rows']} source rows, steps min/median/max {ms} ms, {st['irregular_steps']} irregular"
    if not r["resampled"]:
        return f"none (uniform time stamps: {steps})"
    methods = ", ".join(f"{c} {m}" for c, m in r["methods"].items())
    return (f"onto the {1e9 / st['period_ns']:g} Hz grid ({steps}, {st['gap_steps']} longer than "
            f"{r['max_gap_periods']:g} periods: gaps); {methods}")


def render(doc: dict) -> str:
    lines = [f"{doc['name']} ({doc['format']}): {doc['rate_hz']:g} Hz"]
    for side, s in doc["sides"].items():
        lost = ", ".join(f"{k} {v}" for k, v in s["lost"].items()) or "none"
        lines.append(f"{side}: {s['rows']} rows, {s['duration_s']:.3f} s, {len(s['channels'])} channels, "
                     f"{s['gaps']} gaps (samples left out: {lost}); resampling: {_render_resampling(s['resample'])}")
        for c in s["channels"]:
            lines.append(f"  {c['name']:8s} {c['kind']:9s} [{c['min']:.6g}, {c['max']:.6g}] {c['unit']}, "
                         f"std {c['std']:.6g}")
    sp = doc["split"]
    lines.append(f"split (rows): train {sp['train'][0]}..{sp['train'][1]}, validation "
                 f"{sp['validation'][0]}..{sp['validation'][1]}, test {sp['test'][0]}..{sp['test'][1]}")
    return "\n".join(lines)
