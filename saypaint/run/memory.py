"""Freed memory kept for reuse in this process instead of handed back to the kernel.

The fit, the order search and the arm's solve allocate and free arrays of tens to hundreds of
megabytes every step. glibc maps each large block afresh and unmaps it when freed, so every step
faults its pages in again: on the mural's tiles the kernel's share of the time was a third. With
the mmap and trim thresholds raised, a freed block stays in the heap and the next step reuses it,
at the cost of a little more resident memory. Only the allocator's policy changes, never a
number: the outputs are the same bytes. Elsewhere than glibc this does nothing.
"""
from __future__ import annotations

import ctypes
import ctypes.util

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
KEEP_BYTES = 1 << 30
"""Blocks up to this size come from the heap, and up to this much free memory stays at its top."""

_done = False


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds for this process (once); whether it took."""
    global _done
    if _done:
        return True
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    # The mmap threshold is capped lower on older glibc: fall back to the largest it takes.
    mapped = any(mallopt(M_MMAP_THRESHOLD, size) == 1 for size in (KEEP_BYTES, 32 << 20))
    trimmed = mallopt(M_TRIM_THRESHOLD, KEEP_BYTES) == 1
    _done = mapped and trimmed
    return _done
