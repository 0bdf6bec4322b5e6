"""Irregular time stamps of a delimited file: resampled by the signal crate, gaps carried like MCAP's."""

import json

import numpy as np
import pytest

from tactile.cli import main
from tactile.data import load_recording

HOLE_NS = 20_000_000
PERIOD_NS = 1_000_000


def _irregular_csv(path, rng, rows=600, hole_after=300):
    """A one-dof log with steps drawn from 0.7-2 ms, one 20 ms hole, and a contact (force step) at 0.2 s."""
    steps = rng.integers(700_000, 2_000_001, size=rows - 1)
    steps[hole_after] = HOLE_NS
    t_ns = 3_000_000 + np.concatenate([[0], np.cumsum(steps)])
    s = t_ns * 1e-9
    force = np.where(s > 0.2, 1.5, 0.0)
    lines = [f"{ti:.9f},{np.sin(ti)},{np.cos(ti)},{fi}" for ti, fi in zip(s, force)]
    path.write_text("time_s,p_x,v_x,f_x\n" + "\n".join(lines) + "\n")
    return t_ns, hole_after


def _grid(t_ns, hole_after):
    """Grid times at 1 kHz from the first stamp, those strictly inside the hole left out."""
    k = np.arange((t_ns[-1] - t_ns[0]) // PERIOD_NS + 1)
    g = t_ns[0] + k * PERIOD_NS
    before, after = t_ns[hole_after], t_ns[hole_after + 1]
    return g[(g <= before) | (g >= after)], int(np.sum(g <= before))


def _inspect(capsys, *argv):
    assert main(["inspect", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_an_irregular_log_is_resampled_onto_the_nominal_grid_with_the_hole_as_a_gap(tmp_path, rng, capsys):
    path = tmp_path / "arm.csv"
    t_ns, hole_after = _irregular_csv(path, rng)
    grid, first_after = _grid(t_ns, hole_after)

    doc = _inspect(capsys, str(path), "--rate", "1000")
    side = doc["sides"]["operator"]
    assert doc["rate_hz"] == 1000.0 and side["rows"] == len(grid) and side["gaps"] == 1
    r = side["resample"]
    assert r["resampled"] is True and r["max_gap_periods"] == 5.0
    assert r["methods"] == {"p_x": "linear", "v_x": "linear", "f_x": "hold"}
    st = r["steps"]
    assert st["source_rows"] == len(t_ns) and st["period_ns"] == pytest.approx(PERIOD_NS)
    assert st["min_step_ns"] >= 0.7e6 - 1 and st["max_step_ns"] == pytest.approx(HOLE_NS)
    assert st["gap_steps"] == 1 and st["irregular_steps"] > len(t_ns) // 2

    rec = load_recording(path, rate_hz=1000.0)
    trace = rec.sides["operator"]
    assert len(trace) == len(grid) and rec.gaps["operator"] == [first_after]
    assert rec.steps["operator"]["methods"] == ["linear", "linear", "hold"]
    # Linear position within the interpolation error of sin over a 2 ms step; the force is held,
    # so no grid point before the contact at 0.2 s sees it.
    g_s = grid * 1e-9
    np.testing.assert_allclose(trace.data[:, 0], np.sin(g_s), atol=(2e-3) ** 2 / 8 + 1e-9)
    assert np.all(trace.data[g_s <= 0.2, 2] == 0.0)


def test_the_method_and_the_gap_limit_are_options(tmp_path, rng, capsys):
    path = tmp_path / "arm.csv"
    t_ns, _ = _irregular_csv(path, rng)
    doc = _inspect(capsys, str(path), "--resample", "hold", "--max-gap-periods", "50")
    r = doc["sides"]["operator"]["resample"]
    assert set(r["methods"].values()) == {"hold"} and doc["sides"]["operator"]["gaps"] == 0
    # Without --rate the grid's period is the median source step.
    assert r["steps"]["period_ns"] == r["steps"]["median_step_ns"]
    assert doc["rate_hz"] == pytest.approx(1e9 / r["steps"]["median_step_ns"])
    rec = load_recording(path, resample="hold", max_gap_periods=50.0)
    assert rec.gaps["operator"] == [] and rec.steps["operator"]["methods"] == ["hold"] * 3


def test_uniform_time_stamps_are_taken_as_they_are(tmp_path, capsys):
    path = tmp_path / "even.csv"
    t = np.arange(100) * 5e-4
    path.write_text("time_s,p_x,v_x,f_x\n" + "\n".join(f"{ti:.6f},{ti},1,0" for ti in t) + "\n")
    side = _inspect(capsys, str(path))["sides"]["operator"]
    assert side["rows"] == 100 and side["resample"]["resampled"] is False and side["resample"]["methods"] is None


@pytest.mark.parametrize("stamps, line", [((0.0, 1.0, 2.5, 1.5), 5), ((0.0, 1.0, 1.0, 2.0), 4)])
def test_a_decreasing_or_repeated_time_stamp_exits_2_naming_the_file_and_line(tmp_path, capsys, stamps, line):
    path = tmp_path / "bad.csv"
    path.write_text("time_ms,p_x,v_x,f_x\n" + "".join(f"{t},0,0,0\n" for t in stamps))
    assert main(["inspect", str(path), "--json"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{line}:" in err and "time stamp" in err
