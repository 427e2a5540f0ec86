"""keep_freed_memory: a freed large buffer is reused, not handed back and faulted in again."""

import subprocess
import sys

# Allocate, touch and free a 40 MB buffer five times (past glibc's largest default mmap
# threshold, so by default each is mapped, faulted in page by page and unmapped): the
# minor page faults of the five (here about 2,600 by default: transparent huge pages make
# fewer faults than 4 KB pages would).
FAULTS = """
import resource, numpy as np
from vbt_core.learn.allocator import keep_freed_memory
if {keep}:
    assert keep_freed_memory()
np.ones(40 << 20, np.uint8)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(5):
    np.ones(40 << 20, np.uint8)
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def faults(keep: bool) -> int:
    out = subprocess.run([sys.executable, "-c", FAULTS.format(keep=keep)], check=True, capture_output=True, text=True)
    return int(out.stdout.split()[-1])


def test_a_freed_buffer_is_reused_without_page_faults():
    default, kept = faults(keep=False), faults(keep=True)
    assert default > 500, f"the default allocator faulted only {default} pages in: this test shows nothing here"
    assert kept < 50, f"{kept} page faults with freed memory kept (default: {default})"
