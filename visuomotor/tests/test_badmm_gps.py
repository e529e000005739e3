"""BADMM guided policy search end to end on a short peg2d: the loop runs, the network is
trained and evaluated alone, and a run resumes."""

from __future__ import annotations

import numpy as np

from visuomotor.config import from_dict
from visuomotor.train import train


def _config(name="gps", iterations=2):
    return from_dict({"name": name, "task": "peg2d", "task_options": {"short": 30},
                      "algorithm": {"iterations": iterations, "samples_per_condition": 4},
                      "gps": {"method": "badmm", "train_steps": 300}})


def test_badmm_gps_trains_and_evaluates_the_network(tmp_path):
    run = train(_config(), tmp_path, progress=False, video=False)
    metrics = run.metrics()
    assert len(metrics) == 2
    for m in metrics:
        assert len(m["policy_distance"]) == len(m["distance"]) == 4
        assert len(m["policy_test_distance"]) == 9  # peg2d's held-out holes
        assert all(np.isfinite(m["policy_distance"] + m["policy_test_distance"]))
        before, after = m["policy_loss"]  # on all pairs, before and after the step
        assert after < before or (m["iteration"] == 0 and np.isnan(before))
        assert m["seconds"]["policy"] > 0 and m["seconds"]["evaluation"] > 0
    # The duals moved: nu follows each step's KL, so its mean leaves the initial 0.01.
    assert any(abs(nu - 0.01) > 1e-9 for nu in metrics[-1]["nu_mean"])
    assert (run.path / "learning_curve.png").stat().st_size > 0  # with the network's curves


def test_badmm_gps_resumes(tmp_path):
    train(_config(iterations=1), tmp_path, progress=False, video=False)
    run = train(_config(iterations=2), tmp_path, resume=True, progress=False, video=False)
    assert [m["iteration"] for m in run.metrics()] == [0, 1]
