"""Where independent tasks run: in this process, in spawned local worker processes, or as Ray tasks.

Every executor takes a module-level function and its arguments, and yields ``(index, result)``
as tasks finish, so a caller can show progress and still put results back in input order. A task
that raises yields the exception as its result: one failure never stops the others. Ray is
imported only when asked for; ``ray.init()`` starts a local cluster (``num_cpus`` from
``workers``), or joins one at ``address``. Tasks ask Ray for ``gpus`` each, so a job compiled
with ``--device cuda`` is placed where a GPU is free.
"""
from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from saypaint.errors import SaypaintError

EXECUTORS = ("serial", "local", "ray")


@dataclass(frozen=True)
class ExecutorConfig:
    kind: str = "serial"
    workers: int = 0
    """Local processes or Ray CPUs (0: one per available core)."""
    address: str | None = None
    """A running Ray cluster to join (``ray://HOST:PORT`` or ``HOST:PORT``); None starts one here."""
    gpus: float = 0.0
    """GPUs each Ray task asks for."""

    def __post_init__(self):
        if self.kind not in EXECUTORS:
            raise SaypaintError(f"unknown executor '{self.kind}'", f"give one of {', '.join(EXECUTORS)}")
        if self.workers < 0:
            raise SaypaintError(f"--workers is {self.workers}", "give 0 (one per core) or more")
        if self.address and self.kind != "ray":
            raise SaypaintError("--ray-address needs --executor ray", "add --executor ray, or drop --ray-address")


def step_executor(cfg, device: str) -> ExecutorConfig:
    """The executor a step's options name (``executor``, ``workers``, ``ray_address``): Ray tasks
    ask for a GPU each when the step runs on CUDA."""
    return ExecutorConfig(cfg.executor, cfg.workers, cfg.ray_address or None,
                          1.0 if cfg.executor == "ray" and device == "cuda" else 0.0)


def _guarded(fn: Callable, args: tuple):
    try:
        return fn(*args)
    except Exception as exc:  # noqa: BLE001 — a task's failure is its result, reported by the caller
        return exc


def _worker_task(fn: Callable, args: tuple):
    """A task in a worker process: freed memory kept for the next step there too."""
    from saypaint.run.memory import keep_freed_memory
    keep_freed_memory()
    return _guarded(fn, args)


def run_tasks(fn: Callable, tasks: Sequence[tuple],
              cfg: ExecutorConfig = ExecutorConfig()) -> Iterator[tuple[int, object]]:
    """``(i, fn(*tasks[i]))`` for every task, in the order they finish (an exception raised by a
    task comes back as its result)."""
    if cfg.kind == "serial" or not tasks:
        for i, args in enumerate(tasks):
            yield i, _guarded(fn, args)
    elif cfg.kind == "local":
        yield from _local(fn, tasks, cfg)
    else:
        yield from _ray(fn, tasks, cfg)


def _local(fn: Callable, tasks: Sequence[tuple], cfg: ExecutorConfig):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from saypaint.run.workers import available_cores
    n = min(cfg.workers or available_cores(), len(tasks))
    context = multiprocessing.get_context("spawn")          # a fresh interpreter: no torch threads forked
    with ProcessPoolExecutor(max_workers=n, mp_context=context) as pool:
        futures = {pool.submit(_worker_task, fn, args): i for i, args in enumerate(tasks)}
        for future in as_completed(futures):
            yield futures[future], future.result()


def _ray(fn: Callable, tasks: Sequence[tuple], cfg: ExecutorConfig):
    try:
        import ray
    except ImportError:
        raise SaypaintError("--executor ray needs Ray, which is not installed", "pip install 'ray>=2.40'") from None
    started = not ray.is_initialized()
    if started:
        from saypaint.run.workers import available_cores
        try:
            quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
            if cfg.address:
                ray.init(address=cfg.address, **quiet)
            else:
                ray.init(num_cpus=cfg.workers or available_cores(), include_dashboard=False, **quiet)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise SaypaintError(f"cannot start or join Ray{' at ' + cfg.address if cfg.address else ''}: {exc}",
                                "check --ray-address, or leave it out to start a local cluster") from None
    try:
        remote = ray.remote(num_cpus=1, num_gpus=cfg.gpus, max_retries=0)(_worker_task)
        pending = {remote.remote(fn, args): i for i, args in enumerate(tasks)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if started:
            ray.shutdown()
