import subprocess
import sys

import numpy as np

from saypaint.job import jobjson
from saypaint.job.mcapio import read_job_file


def _compile(tmp_path, name, src):
    out = tmp_path / name
    subprocess.run([sys.executable, "-m", "saypaint.cli", "compile", str(src), "-o", str(out), "-q", "--seed", "7"],
                   check=True)
    return read_job_file(out)


def test_same_input_and_seed_give_identical_job_content(tmp_path, examples):
    a = _compile(tmp_path, "a.mcap", examples / "girl_on_grass.svg")
    b = _compile(tmp_path, "b.mcap", examples / "girl_on_grass.svg")
    # Wall-clock figures live only in provenance timings; everything else must match byte for byte.
    assert jobjson.dumps(a.job, timings=False) == jobjson.dumps(b.job, timings=False)
    assert a.topics == b.topics
    assert {k: v.data for k, v in a.files.items()} == {k: v.data for k, v in b.files.items()}  # programs too
    assert "program.script" in a.files
    assert a.job.provenance.seed == 7
    # The arm's meshes add at most 4 MB; without them the SDK's protobuf channels keep the file
    # under 5.5 MB per minute of motion (the hand-written JSON took 2.75 MB for 28 s of it: 5.9).
    growth = _mesh_bytes(a, tmp_path)
    assert 0.5e6 < growth <= 4e6
    traj = a.job.trajectory
    moving_s = float(np.count_nonzero(np.any(np.diff(traj.position, axis=0) != 0, axis=1))) / traj.rate_hz
    assert (tmp_path / "a.mcap").stat().st_size - growth < 5.5e6 * moving_s / 60


def _mesh_bytes(jf, tmp_path) -> int:
    """What the /robot/meshes channel adds to the job file: written with and without it."""
    from saypaint import catalog
    from saypaint.job.mcapio import write_job
    files = list(jf.files.values())
    write_job(jf.job, tmp_path / "with.mcap", files)
    saved = dict(catalog.TOPICS)
    try:
        del catalog.TOPICS["meshes"]
        write_job(jf.job, tmp_path / "without.mcap", files)
    finally:
        catalog.TOPICS.clear()
        catalog.TOPICS.update(saved)
    return (tmp_path / "with.mcap").stat().st_size - (tmp_path / "without.mcap").stat().st_size
