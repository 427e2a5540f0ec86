"""The arithmetic of the value analysis on arrays: key-step statistics and shared-edge
histograms (the store's side is tested through the API in tests/app/worker)."""

import numpy as np
import pytest

from vbt_core.learn.analysis import calibration, first_key_steps, histograms, key_step_values


def test_first_key_steps_take_each_kinds_first_event_of_episodes_holding_all_three():
    events = [(1, 9, "missed_grasp"), (1, 3, "missed_grasp"), (1, 5, "recovery_open"), (1, 12, "recovery_open"),
              (1, 20, "successful_grasp"), (1, 8, "release"),
              (2, 4, "missed_grasp"), (2, 6, "successful_grasp"),  # no recovery: left out
              (3, 2, "successful_grasp"), (3, 0, "missed_grasp"), (3, 1, "recovery_open")]
    assert first_key_steps(events) == {1: {"missed_grasp": 3, "recovery_open": 5, "successful_grasp": 20},
                                       3: {"missed_grasp": 0, "recovery_open": 1, "successful_grasp": 2}}


def test_key_steps_read_q_v_and_g_at_each_episodes_key_step_with_standard_errors():
    values = {1: (np.array([0.0, 1.0, 2.0]), np.array([5.0, 6.0, 7.0]), np.array([0.5, 0.5, 1.0])),
              2: (np.array([10.0, 11.0]), np.zeros(2), np.array([2.0, 3.0])),
              3: (np.array([99.0]), np.array([99.0]), np.array([99.0]))}  # not among the key steps: not read
    key_steps = {1: {"missed_grasp": 1, "recovery_open": 0, "successful_grasp": 3},
                 2: {"missed_grasp": 0, "recovery_open": 1, "successful_grasp": 1}}
    summary = key_step_values(values, key_steps)
    assert summary["missed_grasp"]["q"] == {"mean": 5.5, "se": pytest.approx(4.5), "n": 2}
    assert summary["missed_grasp"]["v"]["mean"] == 3.0
    assert summary["missed_grasp"]["g"]["mean"] == 1.25 and summary["missed_grasp"]["q_minus_g"]["mean"] == 4.25
    # An event on the observation after the last action reads the last step.
    assert summary["successful_grasp"]["q"] == {"mean": 6.5, "se": pytest.approx(4.5), "n": 2}
    assert summary["recovery_open"]["v"] == {"mean": 2.5, "se": pytest.approx(2.5), "n": 2}
    assert key_step_values(values, {})["recovery_open"]["q"] == {"mean": None, "se": None, "n": 0}


def test_histograms_share_their_edges_and_compare_as_densities():
    out = histograms({"train": np.array([0.0, 0.5, 1.5, 1.5]), "heldout": np.array([3.0]), "none": np.zeros(0)}, 3)
    assert out["edges"] == [0.0, 1.0, 2.0, 3.0]
    assert out["train"]["counts"] == [2, 2, 0] and out["train"]["density"] == [0.5, 0.5, 0.0]
    assert out["heldout"]["density"] == [0.0, 0.0, 1.0] and out["heldout"]["mean"] == 3.0
    assert out["none"] == {"counts": [0, 0, 0], "n": 0, "density": [0.0, 0.0, 0.0], "mean": None}


def test_calibration_is_q_minus_g_overall_at_each_kind_and_in_bins_of_g():
    values = {1: (np.array([1.0, 2.0]), np.zeros(2), np.array([0.0, 1.0])),
              2: (np.array([0.0, 0.0]), np.zeros(2), np.array([1.0, 1.0]))}
    out = calibration(values, {1: {"missed_grasp": 1}, 2: {"missed_grasp": 0, "recovery_open": 5}}, bins=2)
    assert out["overall"] == {"n": 4, "mean_q_minus_g": 0.0, "mean_abs_q_minus_g": 1.0}
    assert out["key_steps"]["missed_grasp"] == {"n": 2, "mean_q_minus_g": 0.0, "mean_abs_q_minus_g": 1.0}
    assert out["key_steps"]["recovery_open"]["n"] == 1  # past the end: the last step
    assert out["key_steps"]["successful_grasp"] == {"n": 0, "mean_q_minus_g": None, "mean_abs_q_minus_g": None}
    assert out["bins"] == {"edges": [0.0, 0.5, 1.0], "count": [1, 3], "mean_g": [0.0, 1.0], "mean_q": [1.0, 2 / 3]}
