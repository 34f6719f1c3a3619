"""The precedences a job's plan was ordered under, for the figures that bound every allowed order."""
from __future__ import annotations

from saypaint.compiler.order.plan import OrderConfig, Precedence, precedence
from saypaint.job.ir import Job
from saypaint.passes import config_from_provenance


def job_precedence(job: Job) -> Precedence:
    """The plan's own (transitively reduced) precedences. A plan that does not carry them, from a
    hand-built job or an older saypaint, gets them worked out under the options its order pass ran
    with."""
    if job.plan is not None and job.plan.precedence is not None:
        return Precedence(len(job.strokes), job.plan.precedence)
    cfg = config_from_provenance(job, "order", OrderConfig)
    return precedence(job, cfg.profile, "cpu", cfg.overlap_tolerance).reduced()
