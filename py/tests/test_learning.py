"""The headline check: a GP+SFV network, trained only on the GP oracle, beats ZOH on held-out data."""

import numpy as np
import pytest

pytest.importorskip("torch")

from tactile.data import simulate  # noqa: E402
from tactile.evaluate import EvalOptions, evaluate_recording  # noqa: E402
from tactile.sfv import score_subsets_gp, sfv_result  # noqa: E402


def test_gp_sfv_plus_fc_beats_zero_order_hold_on_nrmse_over_horizons_1_to_10():
    """Selection by the GP scorer, oracle and network as in the pipeline, CI-sized.

    On this task the scorer keeps positions and velocities (the force channels'
    own history scores low: ZOH of an impact spike is worse than the mean), so
    at horizons 1-3 the network, which cannot see the force, loses to the hold
    of the force channels; from horizon 4 on and on average it must win.
    """
    rec = simulate("tapping-max-stiffness-z", 24.0, seed=7)
    res = sfv_result(score_subsets_gp(rec, "operator", n_opt=80, n_cond=120, n_scale=400), min_keep=6)
    selected = [rec.sides["operator"].schema.names.index(c) for c in res["selected"]]
    opts = EvalOptions(methods=["zoh", "gp-sfv+"], architectures=["fc"], seeds=1, epochs=20,
                       max_train_windows=4000)
    rec_op = type(rec)(rec.name, {"operator": rec.sides["operator"]})
    rows, _ = evaluate_recording(rec_op, opts, selections={"operator": selected})
    nrmse = {m: np.array([[r["nrmse"] for r in rows if r["method"] == m and r["horizon"] == h]
                          for h in range(1, 11)]) for m in ("zoh", "gp-sfv+")}
    # Held-out test split (the last 15 %), real samples as ground truth, mean over channels.
    zoh, net = nrmse["zoh"].mean(1), nrmse["gp-sfv+"].mean(1)
    assert net.mean() < 0.95 * zoh.mean(), (net, zoh)
    assert (net[4:] < zoh[4:]).all(), (net, zoh)
