"""Batches drawn in a background thread while the device trains on earlier ones.

Drawing a batch of stacked 96x96 frames is a ~30 MB numpy gather: done in line it cost a
quarter of every step here. Each batch comes with the sampler's state right after it was
drawn, so a checkpoint records exactly where sampling stands and a resumed run draws the
same batches as an uninterrupted one.
"""

from __future__ import annotations

import queue
import threading

import numpy as np

from vbt_core.learn.source import DataSource


class Prefetch:
    def __init__(self, source: DataSource, batch_size: int, rng: np.random.Generator, count: int, depth: int = 2):
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(source, batch_size, rng, count), daemon=True)
        self._thread.start()

    def _run(self, source, batch_size, rng, count) -> None:
        try:
            for _ in range(count):
                item = (source.sample(batch_size, rng), rng.bit_generator.state)
                while not self._stop.is_set():
                    try:
                        self._queue.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if self._stop.is_set():
                    return
        except Exception as error:  # handed to the consumer, raised there
            self._queue.put((error, None))

    def next(self) -> tuple[dict, dict]:
        """(batch, sampler state after drawing it)."""
        batch, state = self._queue.get()
        if isinstance(batch, Exception):
            raise batch
        return batch, state

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
