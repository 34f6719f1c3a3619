"""What each controller holds the nozzle to: its axes' feed and acceleration limits, and for a
G-code controller the moves a second its planner keeps up with.

The motion model takes these as its axis bounds unless set there, and the G-code back end refuses
a job timed faster than its controller moves. A G-code controller's own words (dwell units, how
the valve is switched) are the back end's (``saypaint.backends.gcode_dialects``).

* ``ur`` — a UR arm's controller: the Cartesian bounds its nozzle path is timed to (the arm back
  end then slows whatever its joints cannot follow).
* ``generic`` — RS-274 / LinuxCNC: a 1 kHz trajectory planner.
* ``grbl`` and ``marlin`` — hobby boards: a serial link and a 16-block planner buffer.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Controller:
    max_feed_mm_min: tuple[float, float, float]
    acceleration_mm_s2: tuple[float, float, float]
    planner_lines_s: float | None


CONTROLLERS: dict[str, Controller] = {
    "ur": Controller((36000.0, 36000.0, 24000.0), (3000.0, 3000.0, 3000.0), None),
    "generic": Controller((36000.0, 36000.0, 24000.0), (3000.0, 3000.0, 3000.0), 1000.0),
    "grbl": Controller((10000.0, 10000.0, 3000.0), (1000.0, 1000.0, 500.0), 50.0),
    "marlin": Controller((12000.0, 12000.0, 3000.0), (1500.0, 1500.0, 500.0), 50.0),
}


def m_s(feed_mm_min: tuple[float, ...]) -> tuple[float, ...]:
    """mm/min as m/s (rounded to 9 places, so 36000 mm/min is exactly 0.6 m/s)."""
    return tuple(round(v / 60_000.0, 9) for v in feed_mm_min)


def m_s2(acceleration_mm_s2: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(round(a / 1000.0, 9) for a in acceleration_mm_s2)
