"""A resumed job's joints: the stopped job's own from where it takes up, only the approach solved.

The resumed trajectory is the stopped job's samples from the restart on, behind an approach from
where the robot stopped (``compiler.resume.remainder``). Those samples were solved, re-timed and
checked when the job was compiled, and the wall has not moved, so their joint states carry over as
they are. Only the approach is solved, warm-started from the pose the arm stopped in, so that it
leaves that pose and arrives on the job's own branch. Where it cannot be joined so (an unsolved
sample, a joint limit across the seam), the arm solves the whole resumed job instead.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from saypaint.backends.arm import ArmConfig, nozzle_targets, solved_already
from saypaint.compiler.resume.remainder import resumed
from saypaint.job.ir import Job, JointTrajectory, Trajectory
from saypaint.robot.ik import machine_arm
from saypaint.robot.ik_path import PathIK
from saypaint.robot.machine import job_machine
from saypaint.robot.torques import derivatives

APPROACH_SHARES = (1.0, 0.6, 0.35)
"""Shares of the travel acceleration the approach is tried at: the Cartesian limits may ask more of
a joint near the seam than it has, and a gentler approach only takes longer."""
SEAM_SAMPLES = 3
"""Samples of the job's own joints either side of the seam whose limits are checked again."""


def resumed_on_the_arm(job: Job, stop: int, reload: bool = False) -> tuple[Job, dict] | None:
    """The resumed job with its joint trajectory (the approach at the first share of the travel
    acceleration the arm's joints can follow), and what the stop left; None where the job's own
    joints cannot be reused."""
    for share in APPROACH_SHARES:
        rest, info = resumed(job, stop, reload, share)
        joints = resumed_joints(job, rest.trajectory, stop, info["restart"])
        if joints is not None:
            return rest.replace(joint_trajectory=joints), info
    return None


def resumed_joints(job: Job, rest: Trajectory, stop: int, restart: int,
                   tolerance_m: float = ArmConfig.reach_tolerance_m) -> JointTrajectory | None:
    """The joint trajectory of ``rest`` (``job`` stopped at sample ``stop``, taken up from
    ``restart``), or None where the job's own joints cannot be reused."""
    if not solved_already(job):
        return None
    jt, traj = job.joint_trajectory, job.trajectory
    kept = len(traj.t) - restart
    approach = len(rest.t) - kept
    if approach <= 0 or not np.array_equal(rest.position[approach:], traj.position[restart:]):
        return None
    machine = job_machine(job)
    robot, ik = machine_arm(machine)
    local = rest.position.copy()
    if rest.base_offset is not None:
        local[:, :2] -= rest.base_offset
    targets, axis = nozzle_targets(replace(rest, position=local, base_offset=None), job.canvas.pose)
    sol = PathIK(ik, robot, tolerance_m).solve(targets[:approach], axis, jt.q[max(stop - 1, 0)],
                                               np.ones(approach, dtype=bool))
    if sol.failed(tolerance_m).any():
        return None
    q = np.r_[sol.q, jt.q[restart:]]
    qd, qdd = derivatives(rest.t, q)
    near = slice(0, approach + SEAM_SAMPLES)
    vlim = robot.velocity_limit * machine.velocity_scale
    if np.any(np.abs(qd[near]) > vlim) or np.any(np.abs(qdd[near]) > machine.acceleration_limit):
        return None
    qd[approach + SEAM_SAMPLES:], qdd[approach + SEAM_SAMPLES:] = jt.qd[restart + SEAM_SAMPLES:], \
        jt.qdd[restart + SEAM_SAMPLES:]
    return JointTrajectory(robot=jt.robot, joint_names=jt.joint_names, t=rest.t, q=q, qd=qd, qdd=qdd,
                           urdf=jt.urdf, meshes=jt.meshes)
