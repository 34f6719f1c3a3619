"""The precedences a job's plan was ordered under, for the figures that bound every allowed order."""
from __future__ import annotations

from saypaint.compiler.order.plan import OrderConfig, Precedence, precedence
from saypaint.job.ir import Job


def job_precedence(job: Job) -> Precedence:
    """The plan's own (transitively reduced) precedences. A plan that does not carry them, from a
    hand-built job or an older saypaint, gets them worked out under its own profile and tolerance
    where it records them, else the order pass's defaults."""
    if job.plan is not None and job.plan.precedence is not None:
        return Precedence(len(job.strokes), job.plan.precedence)
    plan = job.plan
    profile = plan.profile if plan is not None and plan.profile is not None else OrderConfig.profile
    tolerance = plan.overlap_tolerance if plan is not None and plan.overlap_tolerance is not None \
        else OrderConfig.overlap_tolerance
    return precedence(job, profile, "cpu", tolerance).reduced()
