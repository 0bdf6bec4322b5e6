"""`tactile report` rendering: tables shaped like the paper's and the three figures."""

import json

import pytest

pytest.importorskip("matplotlib")

from tactile.data import simulate  # noqa: E402
from tactile.evaluate import EvalOptions, evaluate_recording, write_rows  # noqa: E402
from tactile.report import render  # noqa: E402
from tactile.sfv import SubsetTable, sfv_result  # noqa: E402


def test_render_writes_tables_and_figures_from_rows(tmp_path, monkeypatch):
    import numpy as np

    monkeypatch.chdir(tmp_path)  # no bench record under ./target: table 3 says how to make one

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
    table3 = (out / "table3.md").read_text()
    assert "No record of the Rust predictor bench" in table3 and "cargo bench" in table3
    sfv = (out / "sfv.md").read_text()
    assert "p_x v_x" not in sfv or "selected" in sfv


def _latency_record(path, rows):
    path.write_text(json.dumps({"format": "tactile.latency.v1", "bench": "predictor", "unix_time": 0,
                                "machine": "test CPU, 2 cores", "unit": "ns", "rows": rows}))


def _row(subject, operation, p50, p99, clock="wall"):
    return {"subject": subject, "operation": operation, "clock": clock, "calls": 100, "p50_ns": p50,
            "p99_ns": p99, "p999_ns": p99, "max_ns": p99}


def test_inference_time_table_comes_from_the_rust_bench_record(tmp_path):
    from tactile.report import _latency_table

    record = tmp_path / "predictor.json"
    _latency_record(record, [_row("fc", "observe", 100, 200), _row("fc", "prepare", 30_000, 90_000),
                             _row("fc", "predict", 500, 1_000), _row("gp-n100", "predict", 17_000, 27_000),
                             _row("gp-n100", "observe", 11_000, 18_000),
                             _row("fc", "prepare", 29_000, 40_000, "thread_cpu"),
                             _row("fc", "predict", 400, 600, "thread_cpu"),
                             _row("gp-sfv-resnet", "prepare", 20_000, 30_000),
                             _row("gp-sfv-resnet", "predict", 1_000, 2_000),
                             _row("lefo-sfv-lstm", "predict", 3_000, 4_000)])
    _latency_table(tmp_path, record)
    lines = (tmp_path / "table3.csv").read_text().splitlines()
    assert lines[0].startswith("Predictor,per sample,p50 µs,p99 µs")
    # FC: the network run ahead of the deadline plus the row copy at it.
    assert "FC,prepare + predict,30.50,91.00,29.40 / 40.60,0.10 / 0.20,100" in lines
    assert '"GP (online, n = 100)",predict,17.00,27.00,-,11.00 / 18.00,100' in lines
    # `make table3`'s bundles, one per method and architecture, by the method's name.
    assert "GP+SFV ResNet,prepare + predict,21.00,32.00,-,-,100" in lines
    assert "LeFo+SFV LSTM,predict,3.00,4.00,-,-,100" in lines
    assert "test CPU, 2 cores" in (tmp_path / "table3.md").read_text()


def test_a_latency_record_in_another_format_is_an_error_naming_the_file(tmp_path):
    from tactile.report import read_latency

    bad = tmp_path / "criterion.json"
    bad.write_text(json.dumps({"mean": {"point_estimate": 1.0}}))
    with pytest.raises(ValueError, match="criterion.json.*format"):
        read_latency(bad)
    _latency_record(bad, [{"subject": "fc", "operation": "predict"}])
    with pytest.raises(ValueError, match=r"rows\[0\]"):
        read_latency(bad)
