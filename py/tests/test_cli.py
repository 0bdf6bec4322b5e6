"""The `tactile` command line: help on every subcommand, errors that name the culprit."""

import subprocess
import sys

import numpy as np
import pytest

from tactile.cli import main
from tactile.data import load_recording

SUBCOMMANDS = ["simulate", "import", "sfv", "train", "export", "evaluate", "tune", "results", "report"]


@pytest.mark.parametrize("sub", SUBCOMMANDS)
def test_every_subcommand_has_help(sub, capsys):
    with pytest.raises(SystemExit) as e:
        main([sub, "--help"])
    assert e.value.code == 0
    assert "usage: tactile " + sub in capsys.readouterr().out


def test_console_entry_runs_as_a_module():
    out = subprocess.run([sys.executable, "-m", "tactile.cli", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and all(s in out.stdout for s in SUBCOMMANDS)


def test_simulate_writes_both_sides(tmp_path, capsys):
    assert main(["simulate", "--task", "tapping-max-stiffness-z", "--seconds", "1", "--out",
                 str(tmp_path / "t.npz")]) == 0
    z = np.load(tmp_path / "t.npz")
    assert z["operator"].shape == (1000, 9) and z["robot"].shape == (1000, 9)


def test_simulate_at_another_rate_and_schema(tmp_path, capsys):
    out = tmp_path / "arm.npz"
    assert main(["simulate", "--task", "horizontal-movement-fast", "--seconds", "1", "--rate", "2000",
                 "--schema", "one-dof", "--out", str(out)]) == 0
    rec = load_recording(out)
    assert rec.rate_hz == 2000
    for trace in rec.sides.values():
        assert trace.schema.names == ["p_x", "v_x", "f_x"] and len(trace) == 2000
    # A schema whose channels the simulator lacks is refused by name.
    assert main(["simulate", "--task", "horizontal-movement-fast", "--seconds", "1", "--schema", "six-dof",
                 "--out", str(out)]) == 2
    assert "p_roll" in capsys.readouterr().err


def test_unknown_task_names_the_option(capsys):
    assert main(["simulate", "--task", "juggling", "--out", "x.npz"]) == 2
    err = capsys.readouterr().err
    assert "--task" in err and "juggling" in err


def test_missing_trace_file_names_the_file(tmp_path, capsys):
    missing = tmp_path / "nope.txt"
    assert main(["sfv", "--trace", str(missing), "--out", str(tmp_path)]) == 2
    assert str(missing) in capsys.readouterr().err


def test_malformed_trace_names_the_file(tmp_path, capsys):
    bad = tmp_path / "bad.txt"
    bad.write_text("time a b\n1 2 x\n")
    assert main(["import", str(bad), "--out", str(tmp_path / "o.npz")]) == 2
    assert str(bad) in capsys.readouterr().err


def test_unknown_channel_names_the_option_and_channel(tmp_path, capsys):
    assert main(["train", "--task", "tapping-max-stiffness-z", "--seconds", "1", "--channels", "p_x,q_q",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--channels" in err and "q_q" in err


def test_export_without_a_trained_model_names_the_directory(tmp_path, capsys):
    assert main(["export", "--model", str(tmp_path), "--task", "tapping-max-stiffness-z",
                 "--out", str(tmp_path / "b")]) == 2
    assert str(tmp_path) in capsys.readouterr().err


def test_lefo_on_a_recording_with_gaps_is_refused_with_the_way_out(tmp_path, capsys):
    # Both sides, one 20 ms hole in the time stamps: a gap on each side.
    t = [k * 1e-3 for k in range(400)] + [0.42 + k * 1e-3 for k in range(400)]
    names = [f"{s}.{c}" for s in ("operator", "robot") for c in ("p_x", "v_x", "f_x")]
    lines = ["time_s," + ",".join(names)]
    lines += [f"{x}," + ",".join(f"{0.01 * i * x:.6f}" for i in range(6)) for x in t]
    path = tmp_path / "two-sided.csv"
    path.write_text("\n".join(lines) + "\n")
    assert main(["train", "--trace", str(path), "--side", "robot", "--method", "lefo", "--epochs", "1",
                 "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "gap-free" in err and "gp-nn" in err, err
