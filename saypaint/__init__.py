"""saypaint: a trajectory compiler for spray-painting robots.

Library entry points mirror the CLI: ``load_input`` (a front end), ``run_pass`` (one pass),
``read_job`` / ``write_job`` (the MCAP job file), ``job_summary`` (``saypaint inspect``). Each is
imported on first use, so ``import saypaint`` loads no mcap, Foxglove SDK or torch.
"""
from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "SaypaintError": "saypaint.errors",
    "SCHEMA_VERSION": "saypaint.job.ir", "Canvas": "saypaint.job.ir", "Job": "saypaint.job.ir",
    "JointTrajectory": "saypaint.job.ir", "Paint": "saypaint.job.ir",
    "Palette": "saypaint.job.ir", "Plan": "saypaint.job.ir", "Provenance": "saypaint.job.ir",
    "Stroke": "saypaint.job.ir", "Trajectory": "saypaint.job.ir",
    "read_job": "saypaint.job.mcapio", "read_job_file": "saypaint.job.mcapio", "write_job": "saypaint.job.mcapio",
    "load_input": "saypaint.passes", "registry": "saypaint.passes", "run_pass": "saypaint.passes",
    "job_summary": "saypaint.job.summary",
}

__all__ = sorted(_LAZY)
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'saypaint' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
