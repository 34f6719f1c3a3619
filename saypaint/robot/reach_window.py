"""How much of a wall an arm paints from one base pose: the largest window the placement search
(placement.py) places so that the arm reaches its corners, edges and middle at the cap's lowest and
highest standoff and at the travel height, with no collision. A rail's window has the canvas's
height and the widest width that fits; a grid's is the largest square. Found by bisection, each
step one placement search.
"""
from __future__ import annotations

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas, Machine, Motion, Trajectory
from saypaint.robot.ik import machine_arm
from saypaint.robot.placement import ranked_placements

BISECTION_STEPS = 6
LONGEST_M = 3.0      # no arm saypaint ships reaches a window this wide
REACH_SHARE = 0.9    # of the largest window placed, kept: the probes are a grid, and every sample between
#                      them must solve too


def probe_trajectory(width: float, height: float, motion: Motion) -> Trajectory:
    """Two samples spanning the window at the cap's standoffs and the travel height (the probes
    are laid over their box)."""
    low, high = motion.min_standoff_m, motion.max_standoff_m
    pos = np.array([[0.0, 0.0, low], [width, height, high], [width, height, high + motion.retract_m]])
    return Trajectory(t=[0.0, 1.0, 2.0], position=pos, spray=[True, True, False], paint=[0, 0, 0], rate_hz=1.0,
                      valve_on_lead_s=0.0, valve_off_lead_s=0.0, path_grid_m=motion.min_standoff_m, cusp_turns=False,
                      bend_tolerance=0.0)


def places(width: float, height: float, robot, ik, placement, motion: Motion) -> bool:
    canvas = Canvas(width_m=width, height_m=height)
    return bool(ranked_placements(canvas, probe_trajectory(width, height, motion), robot, ik, placement, keep=1))


def reach_window(machine: Machine, placement, motion: Motion, height_m: float | None = None) -> tuple[float, float]:
    """(W, H): with ``height_m`` (a rail) the widest window of that height, else the largest square;
    ``placement``: the ranges the arm back end's placement search covers (its ``ArmConfig``)."""
    robot, ik = machine_arm(machine)

    def fits(side: float) -> bool:
        return places(side, height_m if height_m is not None else side, robot, ik, placement, motion)

    lo, hi = 0.0, LONGEST_M
    for _ in range(BISECTION_STEPS):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    if lo == 0.0:
        what = f"a window {height_m:.2f} m tall" if height_m is not None else "any window"
        raise SaypaintError(f"{robot.name} reaches no placement of {what} from one base pose",
                            "use stations.poses=grid (rows as well as columns), a lower canvas, or another robot")
    return (REACH_SHARE * lo, height_m if height_m is not None else REACH_SHARE * lo)
