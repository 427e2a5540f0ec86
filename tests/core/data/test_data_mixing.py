"""Equal-size datasets, mixtures by share of steps, held-out split by episode."""

from __future__ import annotations

import pytest

from vbt_core.data.mixing import EpisodeSummary, parse_mix, plan_dataset


def pool() -> list[EpisodeSummary]:
    episodes, next_id = [], 1
    for protocol, lengths in {"vbt": [40, 60, 80, 100], "success": [20, 30, 40],
                              "coverage": [100, 90, 70]}.items():
        for _ in range(30):
            for n in lengths:
                episodes.append(EpisodeSummary(next_id, protocol, n))
                next_id += 1
    return episodes


def steps_of(ids, episodes) -> int:
    by_id = {e.id: e for e in episodes}
    return sum(by_id[i].num_steps for i in ids)


def test_datasets_of_the_same_size_match_in_steps_whatever_the_mix():
    episodes = pool()
    plans = [plan_dataset(episodes, mix, 2000, seed=0) for mix in
             ({"vbt": 1.0}, {"coverage": 0.5, "success": 0.5}, {"success": 1.0})]
    for plan in plans:
        assert abs(plan.train_steps - 2000) <= 50  # within half of the longest episode
        assert steps_of(plan.train, episodes) == plan.train_steps
    mixed = plans[1].steps_by_protocol
    assert abs(mixed["coverage"] - 1000) <= 50 and abs(mixed["success"] - 1000) <= 20


def test_holdout_is_by_episode_stratified_and_seeded():
    episodes = pool()
    plan = plan_dataset(episodes, {"coverage": 0.5, "success": 0.5}, 2000, holdout=0.1, seed=3)
    assert not set(plan.train) & set(plan.heldout)
    protocols = {e.id: e.protocol for e in episodes}
    assert {protocols[i] for i in plan.heldout} == {"coverage", "success"}
    assert plan == plan_dataset(episodes, {"coverage": 0.5, "success": 0.5}, 2000, holdout=0.1, seed=3)
    assert plan != plan_dataset(episodes, {"coverage": 0.5, "success": 0.5}, 2000, holdout=0.1, seed=4)


def test_requests_that_cannot_be_met_name_the_field():
    episodes = pool()
    with pytest.raises(ValueError, match="mix: play"):
        plan_dataset(episodes, {"play": 1.0}, 100)
    with pytest.raises(ValueError, match="steps"):
        plan_dataset(episodes, {"vbt": 1.0}, 0)
    with pytest.raises(ValueError, match="holdout"):
        plan_dataset(episodes, {"vbt": 1.0}, 100, holdout=1.0)


def test_parse_mix():
    assert parse_mix(["coverage=0.5,success=0.5"]) == {"coverage": 0.5, "success": 0.5}
    assert parse_mix(["vbt=1.0"]) == {"vbt": 1.0}
    assert parse_mix(["play=0.5", "success=0.5"]) == {"play": 0.5, "success": 0.5}
    for bad, message in [(["vbt"], "PROTOCOL=SHARE"), (["vbt=0.5"], "sum to 1"),
                         (["vbt=x"], "number"), (["vbt=0.5", "vbt=0.5"], "twice"),
                         (["vbt=0"], r"\(0, 1\]"), ([], "at least one")]:
        with pytest.raises(ValueError, match=message):
            parse_mix(bad)
    with pytest.raises(ValueError, match="allowed: vbt, success"):
        parse_mix(["dance=1"], allowed=("vbt", "success"))
