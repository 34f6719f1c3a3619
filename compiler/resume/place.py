"""Where a stopped job stopped: the place its controller reported, as one of the job's samples.

A controller reports a sample index (URScript's progress register, a ROS 2 trajectory point), a
stroke and how far along it (a G-code sender's last comment and the distance since), or a time
from the job's start. Each is resolved to the first sample the robot did not run; a place the
job does not have is refused by name.
"""
from __future__ import annotations

import re

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.job.ir import Trajectory

_FORMS = ("sample=K (the progress register's value), stroke=N:F (stroke N, fraction F of its length "
          "painted) or time=T (seconds from the job's start)")


def _number(text: str, kind=float):
    try:
        return kind(text)
    except ValueError:
        raise SaypaintError(f"--at: {text!r} is not a number", f"give {_FORMS}") from None


def stroke_samples(traj: Trajectory, stroke: int) -> np.ndarray:
    """The samples that spray ``stroke``, in order."""
    return np.flatnonzero(traj.spray & (traj.stroke == stroke))


def painted_lengths(traj: Trajectory, samples: np.ndarray) -> np.ndarray:
    """Cumulative painted length (m) at each of a stroke's sprayed samples, from its first."""
    if len(samples) < 2:
        return np.zeros(len(samples))
    steps = np.linalg.norm(np.diff(traj.position[samples, :2], axis=0), axis=1)
    steps[np.diff(samples) != 1] = 0.0               # a turn between two pieces paints nothing
    return np.r_[0.0, np.cumsum(steps)]


def stop_sample(traj: Trajectory, place: str) -> int:
    """The first sample not run, for a PLACE as a controller reports it."""
    kind, eq, value = place.partition("=")
    if not eq:
        kind, value = "sample", place
    kind, value = kind.strip().lower(), value.strip()
    n = len(traj.t)
    if kind == "sample":
        k = _number(value, int)
        if not 0 <= k < n:
            raise SaypaintError(f"--at sample={k} is not in the job, which has samples 0–{n - 1}",
                                "give the sample the controller reported")
        return k
    if kind == "time":
        t = _number(value)
        if not traj.t[0] <= t <= traj.t[-1]:
            raise SaypaintError(f"--at time={t:g} is not in the job, which runs {traj.t[0]:g}–{traj.t[-1]:g} s",
                                "give the time from the job's start the controller reported")
        return int(np.searchsorted(traj.t, t, side="left"))
    if kind == "stroke":
        m = re.fullmatch(r"\s*(\d+)\s*[:,]\s*([0-9.eE+-]+)\s*", value)
        if m is None:
            raise SaypaintError(f"--at stroke={value} is not N:F", f"give {_FORMS}")
        stroke, fraction = int(m.group(1)), _number(m.group(2))
        samples = stroke_samples(traj, stroke)
        if not len(samples):
            raise SaypaintError(f"--at stroke={stroke}: the job sprays no stroke {stroke}",
                                "give a stroke the program's comments name")
        if not 0 <= fraction <= 1:
            raise SaypaintError(f"--at stroke={stroke}:{fraction:g}: the fraction must lie in 0–1",
                                "give how much of the stroke's length was painted, from 0 to 1")
        done = painted_lengths(traj, samples)
        return int(samples[min(int(np.searchsorted(done, fraction * done[-1], side="left")), len(samples) - 1)]) \
            if fraction < 1 else int(samples[-1]) + 1
    raise SaypaintError(f"--at {place}: unknown kind of place {kind!r}", f"give {_FORMS}")
