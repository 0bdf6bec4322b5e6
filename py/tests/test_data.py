"""Recordings on the Rust data model: every trace format, schemas, gaps, the split."""

import os

import numpy as np
import pytest

from tactile import Schema, Trace, read_recording, score_forecasts
from tactile.data import (TASKS, TraceFileError, data_digest, load_recording, real_trace_path,
                          save_recording, simulate, split_rows)


def _real_trace():
    path = real_trace_path()
    if not path.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"the real trace is missing: {path}")
        pytest.skip(f"the real trace is not here: {path}")
    return load_recording(path)


def test_real_trace_loads_as_the_operator_side_in_schema_order():
    rec = _real_trace()
    op = rec.sides["operator"]
    assert list(rec.sides) == ["operator"] and op.data.shape == (25000, 9)
    assert op.schema == Schema.paper_default("operator") and rec.source == "iotactilesim"
    # Force is zero for the first ~2,500 rows and SF_z follows the wall afterwards.
    assert np.all(op.data[:2000, 6:] == 0) and np.abs(op.data[5000:, 8]).max() > 1


@pytest.mark.parametrize("task", TASKS)
def test_every_task_simulates_both_sides_finite(task):
    rec = simulate(task, 2.0, seed=0)
    for side in ("operator", "robot"):
        assert rec.sides[side].data.shape == (2000, 9) and np.isfinite(rec.sides[side].data).all()


def test_a_one_dof_view_of_the_simulator_keeps_the_x_channels():
    full, one = simulate("tapping-max-stiffness-z", 1.0), simulate("tapping-max-stiffness-z", 1.0, schema="one-dof")
    assert one.sides["robot"].schema.names == ["p_x", "v_x", "f_x"]
    np.testing.assert_array_equal(one.sides["robot"].data, full.sides["robot"].data[:, [0, 3, 6]])


def test_split_is_the_signal_crates_floor_split():
    assert split_rows(1000) == ((0, 700), (700, 850), (850, 1000))
    # 0.7 * 1001 = 700.7: floor, not round.
    assert split_rows(1001)[0] == (0, 700)


def test_a_delimited_file_with_a_time_column_gives_schema_and_rate(tmp_path):
    path = tmp_path / "arm.log"
    t = np.arange(200) / 2000.0
    rows = "\n".join(f"{ti:.6f},{np.sin(ti)},{np.cos(ti)},{0.5}" for ti in t)
    path.write_text("time_s,p_x,v_x,f_x\n" + rows + "\n")
    rec = load_recording(path)
    trace = rec.sides["operator"]
    assert rec.source == "delimited" and trace.schema == Schema.one_dof("operator")
    assert trace.rate_hz == pytest.approx(2000.0) and len(trace) == 200


def test_a_delimited_file_without_time_needs_a_rate(tmp_path):
    path = tmp_path / "arm.csv"
    path.write_text("p_x,v_x,f_x\n1,2,3\n4,5,6\n")
    with pytest.raises(TraceFileError, match="--rate"):
        load_recording(path)
    assert load_recording(path, rate_hz=500.0).rate_hz == 500.0


def test_bad_files_name_the_file_line_and_what_was_expected(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("time_ms,p_x,v_x,f_x\n0,1,2,3\n1,1,oops,3\n")
    with pytest.raises(TraceFileError, match=r"bad\.csv:3.*oops"):
        load_recording(path)
    garbage = tmp_path / "blob"
    garbage.write_bytes(b"\x00\x01\x02\x03")
    with pytest.raises(TraceFileError, match="blob.*not a trace file"):
        load_recording(garbage)
    with pytest.raises(TraceFileError, match="no such file"):
        load_recording(tmp_path / "absent.csv")


def test_npz_round_trips_with_its_schema_and_rate(tmp_path):
    rec = simulate("drag-max-stiffness-y", 0.5, schema="one-dof")
    save_recording(rec, tmp_path / "r.npz")
    back = load_recording(tmp_path / "r.npz")
    for side in ("operator", "robot"):
        assert back.sides[side].schema == rec.sides[side].schema
        np.testing.assert_array_equal(back.sides[side].data, rec.sides[side].data)


def test_npy_without_names_takes_the_only_schema_of_its_width(tmp_path):
    np.save(tmp_path / "x.npy", np.zeros((50, 3)))
    assert load_recording(tmp_path / "x.npy").sides["operator"].schema == Schema.one_dof("operator")
    np.save(tmp_path / "y.npy", np.zeros((50, 5)))
    with pytest.raises(TraceFileError, match="--schema"):
        load_recording(tmp_path / "y.npy")


def test_offline_metrics_are_the_rust_metrics_bit_for_bit():
    from tactile import ChannelStats
    from tactile.evaluate import channel_metrics

    rng = np.random.default_rng(3)
    y = rng.normal(size=(40, 5, 3))
    y_hat = y + rng.normal(scale=0.1, size=y.shape)
    var = np.full(y.shape, 0.02)
    stats = ChannelStats.from_values(rng.normal(size=(100, 3)))
    ours = channel_metrics(y, y_hat, var, stats)
    rust = score_forecasts(y, y_hat, stats, var)["per_step_channel"]
    for h in range(5):
        for c in range(3):
            assert ours["nrmse"][h, c] == rust[h][c]["nrmse"]
            assert ours["acc_range"][h, c] == rust[h][c]["acc_range"]
            assert ours["cov95"][h, c] == rust[h][c]["coverage_95"]
            assert ours["nlpd"][h, c] == rust[h][c]["nlpd"]


def test_digest_is_of_the_float64_bytes():
    import hashlib

    v = np.array([[1.0, 2.0]])
    assert data_digest(v) == "sha256:" + hashlib.sha256(v.astype("<f8").tobytes()).hexdigest()


def test_a_non_finite_value_in_an_npz_is_refused_naming_its_row(tmp_path):
    data = np.zeros((20, 3))
    data[7, 1] = np.nan
    np.savez(tmp_path / "r.npz", operator=data, operator_schema=np.array(Schema.one_dof("operator").to_toml()))
    with pytest.raises(TraceFileError, match="row 7 column 1: nan"):
        load_recording(tmp_path / "r.npz")
    assert Trace  # the data model the reader builds


_ = read_recording  # the MCAP reader: exercised end to end by the gateway loop test
