"""The arithmetic of the value analysis on arrays: key-step statistics and shared-edge
histograms (the store's side is tested through the API in tests/app/worker)."""

import numpy as np
import pytest

from vbt_core.learn.analysis import histograms, key_step_values


def test_key_steps_read_q_and_v_at_each_event_with_standard_errors():
    values = {1: (np.array([0.0, 1.0, 2.0]), np.array([5.0, 6.0, 7.0])), 2: (np.array([10.0, 11.0]), np.zeros(2))}
    events = [(1, 1, "missed_grasp"), (2, 0, "missed_grasp"), (1, 3, "successful_grasp")]
    summary = key_step_values(values, events)
    assert summary["missed_grasp"]["q"] == {"mean": 5.5, "se": pytest.approx(4.5), "n": 2}
    assert summary["missed_grasp"]["v"]["mean"] == 3.0
    # An event on the observation after the last action reads the last step.
    assert summary["successful_grasp"]["q"] == {"mean": 2.0, "se": None, "n": 1}
    assert summary["recovery_open"]["v"] == {"mean": None, "se": None, "n": 0}


def test_histograms_share_their_edges_and_compare_as_densities():
    out = histograms({"train": np.array([0.0, 0.5, 1.5, 1.5]), "heldout": np.array([3.0]), "none": np.zeros(0)}, 3)
    assert out["edges"] == [0.0, 1.0, 2.0, 3.0]
    assert out["train"]["counts"] == [2, 2, 0] and out["train"]["density"] == [0.5, 0.5, 0.0]
    assert out["heldout"]["density"] == [0.0, 0.0, 1.0] and out["heldout"]["mean"] == 3.0
    assert out["none"] == {"counts": [0, 0, 0], "n": 0, "density": [0.0, 0.0, 0.0], "mean": None}
