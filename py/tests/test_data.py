"""Traces: the real IoTactileSim trace, the simulator, split, normalisation, windows."""

import os

import numpy as np
import pytest

from tactile.data import (CHANNELS, TASKS, Normaliser, data_digest, load_recording, real_trace_path,
                          simulate, split_chronological, windows)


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
    assert list(rec.sides) == ["operator"] and op.values.shape == (25000, 9)
    assert op.channels == CHANNELS
    # Force is zero for the first ~2,500 rows and SF_z follows the wall afterwards.
    assert np.all(op.values[:2000, 6:] == 0) and np.abs(op.values[5000:, 8]).max() > 1
    # Velocity is close to d(position)/dt (units undocumented; the correlation says it).
    dp = np.gradient(op.values[:, 0]) * 1000
    assert np.corrcoef(dp, op.values[:, 3])[0, 1] > 0.5


@pytest.mark.parametrize("task", TASKS)
def test_every_task_simulates_both_sides_finite(task):
    rec = simulate(task, 2.0, seed=0)
    for side in ("operator", "robot"):
        v = rec.sides[side].values
        assert v.shape == (2000, 9) and np.isfinite(v).all()


def test_simulation_is_seeded():
    a = simulate("tapping-max-stiffness-z", 1.0, seed=4).sides["robot"].values
    b = simulate("tapping-max-stiffness-z", 1.0, seed=4).sides["robot"].values
    c = simulate("tapping-max-stiffness-z", 1.0, seed=5).sides["robot"].values
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_split_is_chronological_70_15_15_and_normalises_from_train_only():
    v = np.arange(1000, dtype=float)[:, None] * np.ones((1, 2))
    sp = split_chronological(v)
    assert (len(sp.train), len(sp.validation), len(sp.test)) == (700, 150, 150)
    assert sp.train[-1, 0] + 1 == sp.validation[0, 0]
    n = Normaliser.fit(sp.train)
    np.testing.assert_allclose(n.mean, 349.5)
    np.testing.assert_allclose(n.invert(n.apply(sp.test)), sp.test)


def test_windows_pair_w_past_rows_with_the_next_h():
    v = np.arange(30, dtype=float)[:, None]
    x, y = windows(v, 4, 3, stride=2)
    assert x.shape == (12, 4, 1) and y.shape == (12, 3, 1)
    assert x[1, :, 0].tolist() == [2, 3, 4, 5] and y[1, :, 0].tolist() == [6, 7, 8]


def test_too_short_input_is_an_error_naming_the_sizes():
    with pytest.raises(ValueError, match="window 10"):
        windows(np.zeros((5, 1)), 10, 10)


def test_digest_is_of_the_float64_bytes():
    import hashlib

    v = np.array([[1.0, 2.0]])
    assert data_digest(v) == "sha256:" + hashlib.sha256(v.astype("<f8").tobytes()).hexdigest()
