"""Toggle classification on hand-made step streams (no simulator needed)."""

from vbt_core.protocols.events import ToggleClassifier


def feed(stream):
    """stream: (gripper, ee_z, grasped, lift_fraction) per step."""
    classifier = ToggleClassifier()
    for step, row in enumerate(stream):
        classifier.observe(step, *row)
    classifier.finish()
    return [(e.step, e.kind) for e in classifier.events]


def test_missed_then_recovery_then_success():
    stream = [
        (0, 0.10, False, 0.0), (0, 0.01, False, 0.0),
        (1, 0.01, False, 0.0),  # step 2: close beside the shirt
        (1, 0.06, False, 0.0),  # rises empty: missed grasp
        (0, 0.06, False, 0.0),  # step 4: open: recovery
        (0, 0.01, False, 0.0),
        (1, 0.01, True, 0.0),  # step 6: close on the shirt
        (1, 0.20, True, 0.6),  # lifted: successful grasp
        (1, 0.35, True, 1.0),
    ]
    assert feed(stream) == [(2, "missed_grasp"), (4, "recovery_open"), (6, "successful_grasp")]


def test_open_before_rising_is_still_a_miss_and_a_recovery():
    stream = [(0, 0.01, False, 0.0), (1, 0.01, False, 0.0), (0, 0.01, False, 0.0)]
    assert feed(stream) == [(1, "missed_grasp"), (2, "recovery_open")]


def test_held_then_released_without_lifting():
    stream = [(1, 0.01, True, 0.0), (1, 0.02, True, 0.1), (0, 0.02, False, 0.0)]
    assert feed(stream) == [(0, "held_grasp"), (2, "release")]


def test_release_after_success_is_not_a_recovery():
    stream = [(1, 0.01, True, 0.0), (1, 0.3, True, 1.0), (0, 0.3, False, 0.5)]
    assert feed(stream) == [(0, "successful_grasp"), (2, "release")]


def test_a_shirt_that_slips_while_rising_is_a_miss():
    stream = [(1, 0.01, True, 0.0), (1, 0.03, True, 0.1), (1, 0.08, False, 0.0)]
    assert feed(stream) == [(0, "missed_grasp")]


def test_contact_flickering_off_while_the_shirt_rises_is_no_miss():
    stream = [(1, 0.01, True, 0.0), (1, 0.04, True, 0.05), (1, 0.07, False, 0.13), (1, 0.11, True, 0.35)]
    assert feed(stream) == [(0, "successful_grasp")]


def test_close_still_pending_at_the_end_is_judged():
    assert feed([(0, 0.1, False, 0.0), (1, 0.01, False, 0.0)]) == [(1, "missed_grasp")]
