"""``machine`` pass: the robot that paints the job becomes part of it.

The arm and the joints it moves, the nozzle on its tool, the joint limits it is trusted with and
the controller that runs its programs are chosen here, once, and every later step reads them from
the job's ``machine`` facet: ``motion`` takes the controller's axis limits as its bounds (unless
set there), ``stations`` measures this arm's reach, ``arm`` solves onto it, ``gcode`` writes for
this controller and ``verify`` checks its valve output. A job without the facet (built by hand, or
by an older saypaint) is painted by the default machine.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from saypaint.job.ir import Job, Machine
from saypaint.options import check_range, option
from saypaint.passes import PassContext


@dataclass(frozen=True)
class MachineConfig:
    robot: str = option("ur5", "robot: ur3, ur5, ur10, panda (example-robot-data) or a .urdf file")
    tool_frame: str = option("", "URDF frame the nozzle is mounted on (default: the robot's flange)")
    keep_joints: tuple[str, ...] = option((), "joints the IK moves (default: all but gripper and finger joints, "
                                              "which are locked)")
    nozzle_offset_m: float | None = option(None, "nozzle tip distance along the tool frame's z axis (m; default "
                                                 "0.10, on the Panda 0.15, past its fingers)")
    velocity_scale: float = option(1.0, "fraction of the URDF's joint velocity limits to use")
    acceleration_limit: float = option(15.0, "joint acceleration limit (rad/s²; URDFs carry none)")
    controller: Literal["ur", "generic", "grbl", "marlin"] = option(
        "ur", "what runs the programs: ur (a UR arm's controller), or a G-code controller: generic (RS-274, "
              "LinuxCNC), grbl (1.1 in laser mode) or marlin")
    max_feed_mm_min: tuple[float, float, float] | None = option(
        None, "the controller's feed limit per axis x,y,z (mm/min; default: its profile: 36000,36000,24000 on ur and "
              "generic, 10000,10000,3000 on grbl, 12000,12000,3000 on marlin)")
    acceleration_mm_s2: tuple[float, float, float] | None = option(
        None, "the controller's acceleration limit per axis x,y,z (mm/s²; default: its profile: 3000 on ur and "
              "generic, 1000,1000,500 on grbl, 1500,1500,500 on marlin)")
    planner_lines_s: float | None = option(None, "most moves a second a G-code controller's planner keeps up with "
                                                 "(default: its profile: 50 on grbl and marlin, 1000 generic)")
    spray_output: int = option(0, "UR digital output that opens the valve")
    slot_output: int = option(1, "UR digital output that selects slot 1 of a tool of several slots (motion.slots); "
                                 "slot n uses the output n−1 above it")
    progress_register: int = option(24, "UR output integer register the program writes its sample index to "
                                        "before each pose: where a stopped job stopped, for saypaint resume")
    can_capacity_ml: float = option(400.0, "paint one spray can sprays before it is empty (mL)")

    def __post_init__(self):
        from saypaint.robot.robots import check_robot_spec
        if self.nozzle_offset_m is not None:
            check_range("nozzle_offset_m", self.nozzle_offset_m, 0, 2)
        check_range("velocity_scale", self.velocity_scale, 0, 1, lo_open=True)
        check_range("acceleration_limit", self.acceleration_limit, 0, None, lo_open=True)
        check_range("spray_output", self.spray_output, 0, 15)
        check_range("slot_output", self.slot_output, 0, 15)
        check_range("progress_register", self.progress_register, 0, 47)
        check_range("can_capacity_ml", self.can_capacity_ml, 0, None, lo_open=True)
        if self.planner_lines_s is not None:
            check_range("planner_lines_s", self.planner_lines_s, 0, None, lo_open=True)
        for name in ("max_feed_mm_min", "acceleration_mm_s2"):
            for v in getattr(self, name) or ():
                check_range(name, v, 0, None, lo_open=True)
        check_robot_spec(self.robot)

    def machine(self) -> Machine:
        """These options as the job's machine, in SI units."""
        from saypaint.robot.controllers import CONTROLLERS, m_s, m_s2
        profile = CONTROLLERS[self.controller]
        lines = None if self.controller == "ur" else (self.planner_lines_s or profile.planner_lines_s)
        return Machine(robot=self.robot, tool_frame=self.tool_frame, keep_joints=self.keep_joints,
                       nozzle_offset_m=self.nozzle_offset_m, velocity_scale=self.velocity_scale,
                       acceleration_limit=self.acceleration_limit, controller=self.controller,
                       axis_velocity=m_s(self.max_feed_mm_min or profile.max_feed_mm_min),
                       axis_acceleration=m_s2(self.acceleration_mm_s2 or profile.acceleration_mm_s2),
                       planner_lines_s=lines, spray_output=self.spray_output, slot_output=self.slot_output,
                       progress_register=self.progress_register, can_capacity_m3=self.can_capacity_ml * 1e-6)


def default_machine() -> Machine:
    """The machine of a job that has none: the defaults of the ``machine`` step."""
    return MachineConfig().machine()


def job_machine(job: Job) -> Machine:
    return job.machine if job.machine is not None else default_machine()


def machine_pass(job: Job, cfg: MachineConfig, ctx: PassContext) -> Job:
    """Choose the robot: arm, tool, trusted joint limits, and the controller that runs its programs."""
    machine = cfg.machine()
    if job.machine is None or job.machine == machine:
        return job.replace(machine=machine)
    later = ("stations", "plan", "trajectory", "joint_trajectory") if job.stations is not None \
        else ("trajectory", "joint_trajectory")     # stations were measured for the old arm's reach
    dropped = [name for name in later if getattr(job, name) is not None]
    if dropped:
        ctx.log(f"the machine changed: the job's {', '.join(dropped)} were dropped; run 'motion' and the steps "
                "after it again", "warning")
    return job.replace(machine=machine, **{name: None for name in later})
