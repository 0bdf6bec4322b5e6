"""`tactile report` rendering: tables shaped like the paper's and the three figures."""

import json

import pytest

pytest.importorskip("matplotlib")

from tactile.data import simulate  # noqa: E402
from tactile.evaluate import EvalOptions, evaluate_recording, write_rows  # noqa: E402
from tactile.report import render  # noqa: E402
from tactile.sfv import SubsetTable, sfv_result  # noqa: E402


def test_render_writes_tables_and_figures_from_rows(tmp_path):
    import numpy as np

    rec = simulate("horizontal-movement-fast", 3.0, seed=0)
    rows, info = evaluate_recording(rec, EvalOptions(methods=["zoh", "linear"]))
    write_rows(rows, tmp_path / f"rows-{rec.name}.csv")
    w = np.linspace(0.02, 0.15, 9)
    scores = np.array([sum(w[i] for i in range(9) if m >> i & 1) for m in range(512)])
    info["sides"]["operator"]["sfv"] = sfv_result(SubsetTable(
        ["p_x", "p_y", "p_z", "v_x", "v_y", "v_z", "f_x", "f_y", "f_z"], scores, "gp", 1.0))
    (tmp_path / f"run-{rec.name}.json").write_text(json.dumps(info))
    out = tmp_path / "report"
    render(tmp_path, out)
    table1 = (out / f"table1-{rec.name}.md").read_text()
    assert "Average" in table1 and "p_x" in table1
    methods = (out / "methods.csv").read_text()
    assert "ZOH" in methods and "Linear" in methods
    assert (out / f"horizon-{rec.name}.png").stat().st_size > 1000
    assert (out / f"sfv-{rec.name}-operator.png").stat().st_size > 1000
    assert "Rust predictor" in (out / "table3.md").read_text()
    sfv = (out / "sfv.md").read_text()
    assert "p_x v_x" not in sfv or "selected" in sfv
