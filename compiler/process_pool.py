"""Ordered parallel map over forked worker processes, for pure functions of picklable arguments.

Results come back in input order and do not depend on the number of workers, so outputs stay
byte-identical. Small inputs, a single core, or a platform without ``fork`` run in this process
(starting workers costs more than it saves there).
"""
from __future__ import annotations

import os
from typing import Callable, Iterator, Sequence


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                                   # not on Linux
        return os.cpu_count() or 1


def ordered_map(fn: Callable, items: Sequence, workers: int = 0, min_items: int = 2) -> Iterator:
    """``map(fn, items)``; ``workers`` 0 means one per available core."""
    n = workers or available_cores()
    if n <= 1 or len(items) < min_items or not hasattr(os, "fork"):
        yield from map(fn, items)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    with ProcessPoolExecutor(max_workers=min(n, len(items)), mp_context=multiprocessing.get_context("fork")) as pool:
        yield from pool.map(fn, items, chunksize=max(1, len(items) // (16 * n)))


def side_by_side(fn: Callable, here, there, parallel: bool = True) -> tuple:
    """``(fn(here), fn(there))``, ``there`` in one forked worker while this process works on
    ``here`` (without ``fork``, or with ``parallel`` false, one after the other)."""
    if not parallel or not hasattr(os, "fork"):
        return fn(here), fn(there)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork")) as pool:
        future = pool.submit(fn, there)
        return fn(here), future.result()
