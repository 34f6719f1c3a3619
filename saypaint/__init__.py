"""saypaint: a trajectory compiler for spray-painting robots.

Library entry points mirror the CLI: ``load_input`` (a front end), ``run_pass`` (one pass),
``read_job`` / ``write_job`` (the MCAP job file), ``job_summary`` (``saypaint inspect``).
"""
from .errors import SaypaintError
from .ir import SCHEMA_VERSION, Canvas, Job, JointTrajectory, Paint, Palette, Plan, Provenance, Stroke, Trajectory
from .mcapio import read_job, read_job_file, write_job
from .passes import load_input, registry, run_pass
from .summary import job_summary

__all__ = ["SCHEMA_VERSION", "Canvas", "Job", "JointTrajectory", "Paint", "Palette", "Plan", "Provenance",
           "SaypaintError", "Stroke", "Trajectory", "job_summary", "load_input", "read_job", "read_job_file",
           "registry", "run_pass", "write_job"]
__version__ = "0.1.0"
