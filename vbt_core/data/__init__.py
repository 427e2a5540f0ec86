"""Episodes as arrays, frame codec, stacked transitions and dataset mixing. numpy only: no
database here (app/db reads the store into these types)."""

from vbt_core.contract import ACTION_FIELDS, episode_rewards
from vbt_core.data.episode import EpisodeArrays
from vbt_core.data.mixing import DatasetPlan, EpisodeSummary, parse_mix, plan_dataset
from vbt_core.data.transitions import FRAME_STACK, Batch, TransitionDataset, stack_indices

__all__ = [
    "ACTION_FIELDS", "Batch", "DatasetPlan", "EpisodeArrays", "EpisodeSummary", "FRAME_STACK",
    "TransitionDataset", "episode_rewards", "parse_mix", "plan_dataset", "stack_indices",
]
