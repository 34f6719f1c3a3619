"""Touch-up from a photo: extra strokes fitted over the photographed painting bring it nearer its
target, and the result is an ordinary job that is ordered, timed, solved, verified and exported."""
import dataclasses
import json

import numpy as np
import pytest
from PIL import Image
from synthetic_photos import photograph

from saypaint.backends.sim import SimConfig, simulate
from saypaint.job.mcapio import read_job_file


@pytest.fixture(scope="module")
def painted(tmp_path_factory):
    """A small compiled job, and photos of its canvas bare and as a robot with a weaker cap painted it."""
    from click.testing import CliRunner

    from saypaint.cli import main
    folder = tmp_path_factory.mktemp("touchup")
    yy, xx = np.mgrid[0:96, 0:96]
    picture = np.full((96, 96, 3), 255, np.uint8)
    picture[(xx - 40) ** 2 + (yy - 50) ** 2 < 26 ** 2] = (200, 30, 30)
    picture[(xx > 55) & (xx < 85) & (yy > 15) & (yy < 80)] = (20, 40, 140)
    Image.fromarray(picture).save(folder / "picture.png")
    r = CliRunner().invoke(main, ["compile", str(folder / "picture.png"), "-o", str(folder / "job.mcap"),
                                  "--set", "vectorize.strokes=24", "--set", "vectorize.iterations=60",
                                  "--set", "image.width_m=0.4", "--backend", "none"])
    assert r.exit_code == 0, r.output
    job = read_job_file(folder / "job.mcap", messages=False).job
    weak = job.replace(motion=dataclasses.replace(job.motion, hiding=0.5))
    painting = simulate(weak, SimConfig(scale=2, frames=1)).painting
    (folder / "painted.jpg").write_bytes(photograph(painting, job.canvas, seed=2).jpeg)
    (folder / "bare.jpg").write_bytes(photograph(np.ones_like(painting), job.canvas, seed=2, noise_seed=1).jpeg)
    return folder, job


def test_a_touch_up_comes_nearer_the_target_and_is_an_ordinary_job(painted, cli):
    folder, job = painted
    out = folder / "touchup.mcap"
    r = cli("touchup", folder / "job.mcap", folder / "painted.jpg", "--bare", folder / "bare.jpg", "-o", out,
            "--strokes", "12", "--set", "touchup.iterations=120", "--set", "touchup.starts=2", "--backend", "arm,sim")
    assert r.exit_code == 0, r.stderr
    f = read_job_file(out, messages=False)
    record = f.metadata["touchup"]
    before, after = float(record["photo_mse"]), float(record["touched_up_mse"])
    assert 0 < len(f.job.strokes) <= 12 and int(record["strokes"]) == len(f.job.strokes)
    assert after < 0.8 * before, (before, after)
    said = [t for r in f.job.provenance.passes if r.name == "touchup" for _, t in r.messages]
    assert any("the best of 2 starts" in t for t in said), said
    assert [p["path"] for p in json.loads(record["photos"])] == [str(folder / "painted.jpg"), str(folder / "bare.jpg")]
    assert {s.paint for s in f.job.strokes} <= set(range(len(job.palette.paints)))
    assert f.job.palette == job.palette and f.job.trajectory is not None and f.job.joint_trajectory is not None
    photo = np.asarray(Image.open(folder / "touchup-photo.png"))
    assert photo.shape == job.target.shape
    (folder / "program.script").write_bytes(f.files["program.script"].data)
    v = cli("verify", out, folder / "program.script")
    assert v.exit_code == 0 and v.stdout.startswith("ok:"), v.stdout + v.stderr


def test_the_light_comes_from_the_bare_canvas_the_painting_leaves(painted, cli):
    folder, _ = painted
    out = folder / "no-bare.mcap"
    r = cli("touchup", folder / "job.mcap", folder / "painted.jpg", "-o", out, "--strokes", "4",
            "--set", "touchup.iterations=20", "--set", "touchup.starts=1", "--backend", "none")
    assert r.exit_code == 0, r.stderr
    assert "photo_mse" in read_job_file(out, messages=False).metadata["touchup"]


def test_a_photo_without_the_markers_is_refused_and_leaves_nothing(painted, cli):
    folder, job = painted
    painting = simulate(job, SimConfig(frames=1)).painting
    (folder / "no-markers.jpg").write_bytes(photograph(painting, job.canvas, seed=5, hide=(0, 1, 2)).jpeg)
    out = folder / "refused.mcap"
    r = cli("touchup", folder / "job.mcap", folder / "no-markers.jpg", "-o", out)
    assert r.exit_code == 2 and "markers" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists() and not (folder / "refused-photo.png").exists()
