"""Standing still held by a run's first and last sample: the same motion, paint and programs; and
program text written a chunk of lines at a time, the same bytes."""
import numpy as np
from test_backends import _run_backend, timed, tiny_job

from saypaint.backends import arm
from saypaint.backends.held_samples import hold_still, still_inner
from saypaint.backends.sim import SimConfig, simulate
from saypaint.backends.verify import verify


def _both(monkeypatch):
    job = timed(tiny_job("two_cans"))                     # a can change: 15 s standing still
    held, files = _run_backend("arm", job)
    monkeypatch.setattr(arm, "hold_still", lambda traj, jt: (traj, jt))
    sampled, sampled_files = _run_backend("arm", job)
    return held, files, sampled, sampled_files


def test_a_can_change_is_held_not_sampled_and_nothing_else_changes(monkeypatch):
    held, files, sampled, sampled_files = _both(monkeypatch)
    h, s = held.trajectory, sampled.trajectory
    assert len(h.t) < 0.8 * len(s.t)                      # 1 875 samples of 15 s became a handful
    at = np.searchsorted(s.t, h.t)
    assert np.array_equal(s.t[at], h.t)                   # the held samples are samples of the sampled job
    for name in ("position", "spray", "paint", "stroke"):
        assert np.array_equal(getattr(s, name)[at], getattr(h, name)), name
    for name in ("q", "qd", "qdd"):
        assert np.array_equal(getattr(sampled.joint_trajectory, name)[at], getattr(held.joint_trajectory, name))
    # Between two held samples more than a period apart, every sample of the sampled job is alike.
    gaps = np.flatnonzero(np.diff(h.t) > 1.5 / h.rate_hz)
    assert len(gaps) and h.duration_s == s.duration_s
    assert np.diff(h.t).max() >= 0.45 * held.motion.can_change_s      # each half of the change is one gap
    for g in gaps.tolist():
        run = slice(at[g], at[g + 1] + 1)
        assert not s.spray[run].any() and (s.position[run] == s.position[at[g]]).all()
        assert (sampled.joint_trajectory.q[run] == sampled.joint_trajectory.q[at[g]]).all()
    assert not still_inner(*hold_still(h, held.joint_trajectory)).any()   # held once: nothing more to hold
    # The sim lays the same paint; the programs move, wait and spray alike (only the samples' numbers differ).
    a, b = simulate(held, SimConfig()), simulate(sampled, SimConfig())
    assert np.array_equal(a.film, b.film) and np.array_equal(a.painting, b.painting)
    strip = lambda text: [x for x in text.decode().splitlines()  # noqa: E731
                          if "integer_register" not in x and "poses at" not in x]
    assert strip(files["program.script"]) == strip(sampled_files["program.script"])
    assert "sleep(" in files["program.script"].decode() or "popup(" in files["program.script"].decode()
    for name in ("joint_trajectory.csv", "joint_trajectory.json"):
        assert files[name] == sampled_files[name]


def test_the_held_job_and_its_program_verify(monkeypatch, tmp_path):
    held, files, _, _ = _both(monkeypatch)
    path = tmp_path / "program.script"
    path.write_bytes(files["program.script"])
    assert verify(held, [path]) == []


def test_program_text_is_the_same_written_a_few_lines_at_a_time(monkeypatch):
    from saypaint.backends import programs
    job, files = _run_backend("arm", timed(tiny_job("two_cans")))
    monkeypatch.setattr(programs, "TEXT_CHUNK", 5)               # many chunks, a row split at none
    assert arm.arm_programs(job) == files
    assert programs.rows(np.arange(12.0).reshape(6, 2) - 0.0000001)[0] == "0.000000,1.000000"
