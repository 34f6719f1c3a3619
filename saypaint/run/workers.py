"""Ordered parallel map over forked worker processes, for pure functions of picklable arguments.

Results come back in input order and do not depend on the number of workers, so outputs stay
byte-identical. Small inputs, a single core, a platform without ``fork`` or a daemonic process run
in this process (starting workers costs more than it saves there, or is not allowed).
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                                   # not on Linux
        return os.cpu_count() or 1


def can_fork() -> bool:
    """Whether worker processes can be forked here: not on platforms without ``fork``, nor inside a
    daemonic process (a multiprocessing pool's worker may not have children)."""
    import multiprocessing
    return hasattr(os, "fork") and not multiprocessing.current_process().daemon


def _forked_pool(workers: int):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))


def ordered_map(fn: Callable, items: Sequence, workers: int = 0, min_items: int = 2) -> Iterator:
    """``map(fn, items)``; ``workers`` 0 means one per available core."""
    n = workers or available_cores()
    if n <= 1 or len(items) < min_items or not can_fork():
        yield from map(fn, items)
        return
    with _forked_pool(min(n, len(items))) as pool:
        yield from pool.map(fn, items, chunksize=max(1, len(items) // (16 * n)))


def side_by_side(fn: Callable, here, there, parallel: bool = True) -> tuple:
    """``(fn(here), fn(there))``, ``there`` in one forked worker while this process works on
    ``here`` (one after the other where ``can_fork`` says no, or with ``parallel`` false)."""
    if not parallel or not can_fork():
        return fn(here), fn(there)
    with _forked_pool(1) as pool:
        future = pool.submit(fn, there)
        return fn(here), future.result()
