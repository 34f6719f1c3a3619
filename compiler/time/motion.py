"""``motion`` pass: the robot's motion model becomes part of the job.

The cap (cone angle, flow), the paint (the film that hides, the thickest film a pass may lay),
the standoff range, the axis bounds (by default the machine controller's), the lift
between strokes and the can-change time are what ``order`` weighs travel by, what ``time`` flies,
and what ``sim`` and ``verify`` check against. Setting them once, as a facet of the job, keeps
those steps on one model; the options here are in the units spray-paint users quote, the job
holds SI units.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from saypaint.calibrations import CALIBRATION_HELP, read_calibration, with_record
from saypaint.errors import SaypaintError
from saypaint.job.ir import MAX_SLOTS, Job, Machine, Motion
from saypaint.options import check_range, option
from saypaint.passes import PassContext


@dataclass(frozen=True)
class MotionConfig:
    spray_angle_deg: float = option(30.0, "full angle θ of the cap's spray cone (degrees)")
    min_standoff_m: float = option(0.01, "closest the nozzle may paint from the canvas (m)")
    max_standoff_m: float = option(0.30, "farthest the nozzle may paint from the canvas (m)")
    flow_ml_s: float = option(0.2, "paint flow of the cap Q (mL/s); 0.2 is a skinny cap, which lays the thin "
                              "films fine strokes need at the axes' speed")
    film_um: float = option(40.0, "wet film (µm) that hides `hiding` of the layer below")
    hiding: float = option(0.95, "fraction of the layer below that a film of film_um hides (the paint's opacity)")
    max_film_um: float = option(75.0, "thickest wet film one pass may lay (µm): spray enamels sag and run above "
                                "about 3 mils wet a coat")
    max_velocity: tuple[float, float, float] | None = option(
        None, "velocity bound per axis x,y,z (m/s; default: the machine controller's, 0.6,0.6,0.4 on a UR arm)")
    max_acceleration: tuple[float, float, float] | None = option(
        None, "acceleration bound per axis x,y,z (m/s²; default: the machine controller's, 3,3,3 on a UR arm)")
    travel_acceleration_share: float = option(0.7, "share of the acceleration bounds that moves with the valve "
                                              "shut (travel, turns) use: gentler, so an arm's joints follow "
                                              "them without slowing the strokes beside them")
    retract_m: float = option(0.01, "lift above the higher of the two standoffs during travel (m)")
    can_change_s: float = option(15.0, "time to swap a spray can from the rack into the tool (s)")
    slots: int = option(1, "cans the tool holds at once (a turret or a multi-valve head); order then loads and "
                           "unloads them like pages of memory")
    slot_switch_s: float = option(0.5, "time to select another loaded slot (s)")
    calibration: str = option("", CALIBRATION_HELP + " (they replace spray_angle_deg, flow_ml_s, hiding and film_um)")

    def __post_init__(self):
        check_range("spray_angle_deg", self.spray_angle_deg, 1, 170)
        check_range("min_standoff_m", self.min_standoff_m, 0, None, lo_open=True)
        if self.max_standoff_m <= self.min_standoff_m:
            raise SaypaintError("max_standoff_m must exceed min_standoff_m", "set min_standoff_m < max_standoff_m")
        check_range("flow_ml_s", self.flow_ml_s, 0, None, lo_open=True)
        check_range("film_um", self.film_um, 0, None, lo_open=True)
        check_range("hiding", self.hiding, 0.01, 0.9999)
        check_range("max_film_um", self.max_film_um, 0, None, lo_open=True)
        for name in ("max_velocity", "max_acceleration"):
            if any(v <= 0 for v in getattr(self, name) or ()):
                raise SaypaintError(f"option '{name}' needs three positive values", f"use --set {name}=1,1,0.5")
        check_range("travel_acceleration_share", self.travel_acceleration_share, 0.05, 1)
        check_range("retract_m", self.retract_m, 0, None)
        check_range("can_change_s", self.can_change_s, 0, None)
        check_range("slots", self.slots, 1, MAX_SLOTS)
        check_range("slot_switch_s", self.slot_switch_s, 0, None)
        if self.calibration:
            read_calibration(self.calibration)          # a bad file fails before the first step runs

    def motion(self, machine: Machine | None = None) -> Motion:
        """These options in the job's SI units; the axis bounds not set here are ``machine``'s (by
        default the default machine's)."""
        if machine is None:
            from saypaint.robot.machine import default_machine
            machine = default_machine()
        if self.calibration:
            measured = read_calibration(self.calibration).motion
            return dataclasses.replace(self, calibration="", **measured).motion(machine)
        return Motion(spray_angle_rad=math.radians(self.spray_angle_deg), min_standoff_m=self.min_standoff_m,
                      max_standoff_m=self.max_standoff_m, flow_m3_s=self.flow_ml_s * 1e-6,
                      film_m=self.film_um * 1e-6, max_velocity=self.max_velocity or machine.axis_velocity,
                      max_acceleration=self.max_acceleration or machine.axis_acceleration, retract_m=self.retract_m,
                      can_change_s=self.can_change_s, hiding=self.hiding, max_film_m=self.max_film_um * 1e-6,
                      travel_acceleration_share=self.travel_acceleration_share, slots=self.slots,
                      slot_switch_s=self.slot_switch_s)


def motion_pass(job: Job, cfg: MotionConfig, ctx: PassContext) -> Job:
    """Set the job's motion model: cap, film, standoffs, axis bounds, lift, can changes, the tool's slots."""
    motion = cfg.motion(job.machine)
    job = with_record(job, cfg.calibration)
    if job.motion is None or job.motion == motion or job.trajectory is None:
        return job.replace(motion=motion)
    ctx.log("the motion model changed: the job's trajectory and joint trajectory were dropped; run 'time' again",
            "warning")
    return job.replace(motion=motion, trajectory=None, joint_trajectory=None)
