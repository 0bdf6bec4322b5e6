"""Evaluation metrics and protocol, against hand-computed values; the model really learns."""

import math

import numpy as np
import pytest

from tactile.data import simulate
from tactile.evaluate import EvalOptions, channel_metrics, evaluate_recording


def test_metrics_match_their_definitions_on_a_hand_example():
    y = np.array([[[1.0, 0.0]], [[2.0, 10.0]]])          # k=2, H=1, C=2
    y_hat = np.array([[[1.05, 0.5]], [[2.5, 10.0]]])
    var = np.array([[[0.01, 1.0]], [[0.01, 4.0]]])
    from tactile import ChannelStats

    stats = ChannelStats(mean=[0.0, 0.0], std=[0.5, 2.0], p1=[0.0, 0.0], p99=[1.0, 10.0])
    m = channel_metrics(y, y_hat, var, stats)
    np.testing.assert_allclose(m["acc_rel"][0], [0.5, 0.5])     # |0.05|/1 < 0.1; 0.5/2 no; 0.5/1e-8 no; 0 yes
    np.testing.assert_allclose(m["acc_range"][0], [0.5, 1.0])   # tolerances 0.1 and 1.0
    np.testing.assert_allclose(m["rmse"][0], [math.sqrt((0.05**2 + 0.5**2) / 2), math.sqrt(0.125)])
    np.testing.assert_allclose(m["nrmse"][0], m["rmse"][0] / [0.5, 2.0])
    nlpd0 = np.mean([0.5 * math.log(2 * math.pi * 0.01) + 0.05**2 / 0.02,
                     0.5 * math.log(2 * math.pi * 0.01) + 0.5**2 / 0.02])
    assert m["nlpd"][0, 0] == pytest.approx(nlpd0)
    np.testing.assert_allclose(m["cov95"][0], [0.5, 1.0])


def test_protocol_scores_baselines_on_every_side_channel_and_horizon():
    rec = simulate("horizontal-movement-slow", 6.0, seed=2)
    rows, info = evaluate_recording(rec, EvalOptions(methods=["zoh", "linear", "gp"], gp_history=60, gp_n_opt=60))
    assert len(rows) == 3 * 2 * 9 * 10
    by = {(r["side"], r["method"], r["channel"], r["horizon"]): r for r in rows}
    # ZOH is exact at no horizon but degrades with it on a moving position.
    assert by[("operator", "zoh", "p_x", 10)]["rmse"] > by[("operator", "zoh", "p_x", 1)]["rmse"]
    # Smooth motion: linear extrapolation and the GP beat ZOH on position ten steps ahead.
    for m in ("linear", "gp"):
        assert by[("operator", m, "p_x", 10)]["nrmse"] < by[("operator", "zoh", "p_x", 10)]["nrmse"]
    assert 0.0 < by[("operator", "gp", "p_x", 5)]["cov95"] <= 1.0


def test_a_channel_constant_in_training_has_no_nrmse():
    from tactile import ChannelStats
    from tactile.evaluate import channel_metrics
    from tactile.sfv import _acc_range

    train = np.column_stack([np.linspace(0.0, 1.0, 101), np.zeros(101)])
    stats = ChannelStats.from_values(train)
    y = np.zeros((4, 2, 2))
    y_hat = y + np.array([0.05, 1e-9])  # within 10 % of channel 0's range; off on channel 1
    m = channel_metrics(y, y_hat, None, stats)
    assert (m["acc_range"][:, 0] == 1.0).all()
    assert np.isnan(m["nrmse"][:, 1]).all() and (m["rmse"][:, 1] > 0).all()
    rng99 = np.array([0.98, np.nan])
    # The SFV scorer's acc_range averages over the channels where it is defined.
    assert _acc_range(y_hat, y, np.ones(2), rng99) == 1.0
