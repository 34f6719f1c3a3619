"""Freed memory kept for reuse: a large block freed and asked for again faults no pages in."""
import platform
import subprocess
import sys

import pytest

PROBE = """
import resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from saypaint.run.memory import keep_freed_memory
    assert keep_freed_memory() and keep_freed_memory()
np.ones(1 << 23).sum()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    np.ones(1 << 23).sum()                      # 64 MiB, freed at once
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", PROBE, mode], check=True, capture_output=True, text=True)
    return int(out.stdout.strip())


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the allocator's thresholds are glibc's")
def test_a_freed_block_is_reused_without_faulting_its_pages_in_again():
    plain, kept = _faults("plain"), _faults("keep")
    assert plain >= 20 * 32                          # 64 MiB is 32 huge pages at least, faulted in every time
    assert kept < plain / 20
