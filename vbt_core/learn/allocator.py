"""Keep the memory a training step frees inside the process.

Every gradient step allocates and frees the same large buffers (XLA's temporaries, each
augmentation stage's 12.6 MB of frames, the batches). By default glibc's malloc maps
allocations past its mmap threshold (adjusted as it goes, at most 32 MB) and unmaps them when
freed, and hands the heap's free top past its trim threshold back to the kernel: the next
step faults every page in again. Two `small` IQL runs side by side in one-thread processes,
as `vbt reproduce` trains (1,500 steps each): 3,000-4,300 minor page faults and 5-8 ms of
system time a step, 28.2-33.0 grad steps/s summed; with the thresholds fixed at 1 GB and a
256 MB top pad, ~140 faults and 1 ms a step, 35.2-37.7 steps/s. A process that has trained
keeps up to 1 GB of freed memory for its next run.
"""

from __future__ import annotations

import ctypes
from functools import cache

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3  # glibc's malloc.h
KEEP = {M_MMAP_THRESHOLD: 1 << 30, M_TRIM_THRESHOLD: 1 << 30, M_TOP_PAD: 256 << 20}


@cache  # process-wide settings: once is enough
def keep_freed_memory() -> bool:
    """Tell glibc's malloc to keep freed memory (up to 1 GB); False where there is no glibc."""
    mallopt = getattr(ctypes.CDLL(None), "mallopt", None)  # the process's own C library
    if mallopt is None:  # musl, macOS: their allocators have no such knobs
        return False
    return all(mallopt(param, value) == 1 for param, value in KEEP.items())
