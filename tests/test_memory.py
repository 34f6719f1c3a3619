"""Freed memory kept for reuse: a large block freed and asked for again faults no pages in; a job
file read in about its arrays' own size."""
import platform
import subprocess
import sys

import pytest

PROBE = """
import resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from saypaint.run.memory import keep_freed_memory
    assert keep_freed_memory() and keep_freed_memory()
np.ones(1 << 23).sum()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    np.ones(1 << 23).sum()                      # 64 MiB, freed at once
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", PROBE, mode], check=True, capture_output=True, text=True)
    return int(out.stdout.strip())


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the allocator's thresholds are glibc's")
def test_a_freed_block_is_reused_without_faulting_its_pages_in_again():
    plain, kept = _faults("plain"), _faults("keep")
    assert plain >= 20 * 32                          # 64 MiB is 32 huge pages at least, faulted in every time
    assert kept < plain / 20


READ = """
import sys, tracemalloc
from saypaint.job.mcapio import read_job
tracemalloc.start()
job = read_job(sys.argv[1])
print(tracemalloc.get_traced_memory()[1])
"""
"""Reads a job file; prints the most memory Python and numpy held at once while reading it."""


def test_reading_a_job_costs_about_its_arrays_own_size(tmp_path):
    """The arrays are read once and kept as they were read (not copied into the IR again), and a
    large program file beside them is never held by a reader that skips the files."""
    import numpy as np

    from saypaint.job.ir import Canvas, Job, JointTrajectory, Trajectory
    from saypaint.job.mcapio import Attachment, write_job
    n = 300_000
    t = np.arange(n) / 125.0
    q = np.cumsum(np.full((n, 6), 1e-5), axis=0)
    traj = Trajectory(t=t, position=np.c_[np.zeros((n, 2)), np.full(n, 0.05)], spray=np.zeros(n, dtype=bool),
                      paint=np.zeros(n, dtype=np.int64), rate_hz=125.0, valve_on_lead_s=0.04, valve_off_lead_s=0.02,
                      path_grid_m=0.001, cusp_turns=True, bend_tolerance=0.0005)
    jt = JointTrajectory(robot="ur5", joint_names=tuple(f"j{k}" for k in range(6)), t=t, q=q, qd=q, qdd=q)
    job = Job(canvas=Canvas(width_m=1, height_m=1, raster_width=8, raster_height=8), trajectory=traj,
              joint_trajectory=jt)
    arrays_kib = sum(a.nbytes for a in (t, traj.position, traj.spray, traj.paint, traj.stroke, t, q, q, q)) / 1024
    program = Attachment("program.script", "text/plain", b"servoj([0, 0, 0, 0, 0, 0], t=0.008)\n" * 1_500_000)
    path = tmp_path / "big.mcap"
    write_job(job, path, [program])
    out = subprocess.run([sys.executable, "-c", READ, str(path)], check=True, capture_output=True, text=True)
    held_kib = int(out.stdout.strip()) / 1024
    assert len(program.data) / 1024 > 0.5 * arrays_kib
    assert held_kib < 1.5 * arrays_kib + 8 * 1024, (held_kib, arrays_kib)   # 3.5× before
