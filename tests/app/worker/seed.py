"""A small store to train on: scripted VBT episodes at 32x32 and a dataset "d" with a
held-out half, written with the real `vbt` command line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.conftest import server_env

TINY_NET = {"image_size": 16, "channels": [4], "blocks": [0], "feature_dim": 8, "hidden_dims": [16]}


def vbt(data_dir: Path, *args: str) -> str:
    done = subprocess.run([sys.executable, "-m", "app.cli", *args], cwd=data_dir.parent, env=server_env(data_dir),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def seed_store(data_dir: Path, episodes: int = 4) -> None:
    vbt(data_dir, "collect", "--protocol", "vbt", "--episodes", str(episodes), "--seed", "0", "--image-size", "32")
    listed = vbt(data_dir, "dataset", "create", "d", "--mix", "vbt=1", "--steps", "120", "--holdout", "0.5")
    assert "dataset d" in listed, listed


def train_params(steps: int, algo: str = "iql", seed: int = 0) -> dict:
    return {"kind": "train", "dataset": "d", "algo": algo, "steps": steps, "seed": seed, "batch_size": 8,
            "net": TINY_NET}
