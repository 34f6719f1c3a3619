"""Calibration of a cap, a paint and its cans from a photographed test sheet: the deposit model
replays the sim, a mis-set cap is recovered from a synthetic phone photo, bad photos are refused,
and a compile takes the calibration (its motion model, its cans' colours, its provenance)."""
import io
import json
import math

import numpy as np
import pytest
import torch
from PIL import Image
from synthetic_photos import mis_set, photograph

from saypaint.backends.sim import SimConfig, simulate
from saypaint.compiler.calibrate.deposit_model import deposit_model
from saypaint.compiler.calibrate.sheet_calibration import (
    SheetPhoto,
    calibrate_sheet,
    gauge_patch,
    sheet_roles,
)
from saypaint.job.mcapio import read_job_file
from saypaint.physics import spray


@pytest.fixture(scope="module")
def sheet(tmp_path_factory):
    from click.testing import CliRunner

    from saypaint.cli import main
    folder = tmp_path_factory.mktemp("calibration")
    r = CliRunner().invoke(main, ["testsheet", "-o", str(folder / "sheet.mcap"), "--cans", "black,navy",
                                  "--backend", "none"])
    assert r.exit_code == 0, r.output
    return folder, read_job_file(folder / "sheet.mcap", messages=False)


@pytest.fixture(scope="module")
def mis_set_photo(sheet):
    """A photo of the sheet as a robot with another cap and paint sprays it, and the wet film a
    gauge reads on its three-layer patch."""
    folder, f = sheet
    truth = mis_set(f.job, np.random.default_rng(4))
    painted = simulate(truth.job, SimConfig(scale=4, frames=1))
    box = gauge_patch(f.job, sheet_roles(f.metadata))
    ppm = painted.film.shape[1] / f.job.canvas.width_m
    rows, cols = np.mgrid[0:painted.film.shape[0], 0:painted.film.shape[1]]
    x, y = (cols + 0.5) / ppm, f.job.canvas.height_m - (rows + 0.5) / ppm
    inside = (x >= box[0][0]) & (x <= box[1][0]) & (y >= box[0][1]) & (y <= box[1][1])
    photo = photograph(painted.painting, f.job.canvas, seed=11)
    (folder / "photo.jpg").write_bytes(photo.jpeg)
    return truth, photo, float(painted.film[inside].mean()) * 1e6


def test_the_deposit_model_paints_what_the_sim_paints(sheet):
    _, f = sheet
    job, m = f.job, f.job.motion
    model = deposit_model(job, 1.0)
    power = torch.tensor(spray.hiding_k(m.film_m, m.hiding) * m.flow_m3_s, dtype=torch.float64)
    img = model.painting(torch.tensor(1.0, dtype=torch.float64), power,
                         torch.as_tensor(job.palette.rgb_array(), dtype=torch.float64)).numpy()
    sim = simulate(job, SimConfig(frames=1)).painting.reshape(-1, 3)
    assert float(((img - sim) ** 2).mean()) < 3e-6
    assert float(np.abs(img - sim).max()) < 0.05
    assert 0.2 < model.reached.mean() < 0.8                   # the sheet leaves canvas bare for the light


def test_a_mis_set_cap_and_paint_are_recovered_from_a_photo(sheet, mis_set_photo):
    _, f = sheet
    truth, photo, film_um = mis_set_photo
    cal = calibrate_sheet(f.job, f.metadata, [SheetPhoto("photo.jpg", photo.image)], wet_film_um=round(film_um))
    tm = truth.job.motion
    assert cal.flow_measured
    assert cal.flow_ml_s * 1e-6 == pytest.approx(tm.flow_m3_s, rel=0.02)
    assert math.radians(cal.spray_angle_deg) == pytest.approx(tm.spray_angle_rad, rel=0.01)
    k = spray.hiding_k(cal.film_um * 1e-6, cal.hiding)
    assert k == pytest.approx(spray.hiding_k(tm.film_m, tm.hiding), rel=0.03)
    for c in truth.colour_shift:
        assert np.abs(cal.fit.colours[c] - truth.job.palette.rgb_array()[c]).max() < 0.01
    assert cal.fit.mse < 5e-5                                  # about the photo's noise


def test_without_a_gauge_the_flow_stays_and_the_hiding_carries_the_product(sheet, mis_set_photo):
    _, f = sheet
    truth, photo, _ = mis_set_photo
    cal = calibrate_sheet(f.job, f.metadata, [SheetPhoto("photo.jpg", photo.image)])
    m, tm = f.job.motion, truth.job.motion
    assert not cal.flow_measured and cal.flow_ml_s * 1e-6 == pytest.approx(m.flow_m3_s)
    product = spray.hiding_k(cal.film_um * 1e-6, cal.hiding) * cal.flow_ml_s * 1e-6
    assert product == pytest.approx(spray.hiding_k(tm.film_m, tm.hiding) * tm.flow_m3_s, rel=0.03)


def test_calibrate_writes_the_file_and_a_compile_takes_it(sheet, mis_set_photo, cli, simple_svg):
    folder, f = sheet
    truth, _, film_um = mis_set_photo
    out = folder / "cal.json"
    r = cli("calibrate", folder / "sheet.mcap", folder / "photo.jpg", "-o", out, "--wet-film-um", f"{film_um:.0f}")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["format"] == "saypaint.calibration" and {c["name"] for c in doc["cans"]} == {"black", "navy"}
    assert doc["sources"]["photos"][0]["markers"] == [0, 1, 2, 3]
    side = np.asarray(Image.open(folder / "cal-fit.png"))
    assert side.shape[1] > 3 * side.shape[0]                   # photo, sim and difference side by side
    job_path = folder / "calibrated.mcap"
    r = cli("compile", simple_svg, "-o", job_path, "--calibration", out, "--stop-after", "palette")
    assert r.exit_code == 0, r.stderr
    job = read_job_file(job_path, messages=False).job
    assert job.motion.spray_angle_rad == pytest.approx(math.radians(doc["motion"]["spray_angle_deg"]))
    assert job.motion.flow_m3_s == pytest.approx(doc["motion"]["flow_ml_s"] * 1e-6)
    assert job.motion.hiding == pytest.approx(doc["motion"]["hiding"])
    navy = next(c for c in doc["cans"] if c["name"] == "navy")
    assert job.palette.paints[[p.name for p in job.palette.paints].index("navy")].rgb == pytest.approx(navy["rgb"])
    import hashlib
    record = [i for i in job.provenance.inputs if i.kind == "calibration"]
    assert len(record) == 1 and record[0].sha256 == hashlib.sha256(out.read_bytes()).hexdigest()
    plain = folder / "plain.mcap"
    assert cli("compile", simple_svg, "-o", plain, "--stop-after", "motion").exit_code == 0
    r = cli("run", "motion", plain, "-o", folder / "run.mcap", "--calibration", out)
    assert r.exit_code == 0, r.stderr
    assert read_job_file(folder / "run.mcap", messages=False).job.motion == job.motion
    r = cli("run", "order", plain, "-o", folder / "x.mcap", "--calibration", out)
    assert r.exit_code == 2 and "takes no calibration" in r.stderr
    r = cli("testsheet", "-o", folder / "again.mcap", "--cans", "navy", "--calibration", out, "--backend", "none")
    assert r.exit_code == 0, r.stderr
    again = read_job_file(folder / "again.mcap", messages=False).job
    assert again.motion.spray_angle_rad == job.motion.spray_angle_rad
    assert again.palette.paints[[p.name for p in again.palette.paints].index("navy")].rgb == pytest.approx(navy["rgb"])


def _jpeg(img: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, "JPEG", quality=90)
    return buf.getvalue()


def _refused(cli, folder, name: str, data: bytes, words: str):
    (folder / name).write_bytes(data)
    out = folder / f"{name}.json"
    r = cli("calibrate", folder / "sheet.mcap", folder / name, "-o", out)
    assert r.exit_code == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert not out.exists() and not (folder / f"{name}-fit.png").exists()


def test_bad_photos_are_refused_in_one_line(sheet, mis_set_photo, cli):
    folder, f = sheet
    truth, photo, _ = mis_set_photo
    painted = simulate(truth.job, SimConfig(scale=2, frames=1)).painting
    _refused(cli, folder, "no-markers.jpg", photograph(painted, f.job.canvas, seed=3, hide=(0, 1, 2)).jpeg,
             "shows 1 of the sheet's 4 markers")
    _refused(cli, folder, "tiny.png", _png(np.full((1, 1, 3), 255, np.uint8)), "shows 0 of the sheet's 4 markers")
    _refused(cli, folder, "dark.jpg", _jpeg((photo.image * 0.08).astype(np.uint8)), "too dark")
    _refused(cli, folder, "blurred.jpg", photograph(painted, f.job.canvas, seed=3, blur_px=2.5).jpeg, "too blurred")
    blank = np.ones_like(painted)
    _refused(cli, folder, "other.jpg", photograph(blank, f.job.canvas, seed=3).jpeg, "does not show this sheet")
    _refused(cli, folder, "cut.jpg", photo.jpeg[: len(photo.jpeg) // 2], "cut.jpg")
    huge = _png(np.zeros((8, 8, 3), np.uint8))
    huge = huge[:16] + (30000).to_bytes(4, "big") + (30000).to_bytes(4, "big") + huge[24:]
    _refused(cli, folder, "huge.png", huge, "huge.png")


def _png(img: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, "PNG")
    return buf.getvalue()


def test_a_job_that_is_not_a_sheet_and_bad_calibration_files_are_refused(sheet, cli, simple_svg, tmp_path):
    folder, _ = sheet
    job = tmp_path / "job.mcap"
    assert cli("compile", simple_svg, "-o", job, "--stop-after", "palette").exit_code == 0
    r = cli("calibrate", job, folder / "photo.jpg", "-o", tmp_path / "c.json")
    assert r.exit_code == 2 and "not a test sheet" in r.stderr
    for text, words in (("{", "is not JSON"), ('{"format": "x"}', "is not a saypaint calibration"),
                        ('{"format": "saypaint.calibration", "version": 1, "motion": {"spray_angle_deg": 400}}',
                         "motion.spray_angle_deg")):
        bad = tmp_path / "bad.json"
        bad.write_text(text)
        r = cli("compile", simple_svg, "-o", tmp_path / "out.mcap", "--calibration", bad)
        assert r.exit_code == 2 and words in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not (tmp_path / "out.mcap").exists()


def test_a_lens_seen_in_three_photos_is_taken_out(sheet, mis_set_photo):
    from saypaint.compiler.calibrate.lens import lens_from_photos
    _, f = sheet
    truth, _, film_um = mis_set_photo
    painted = simulate(truth.job, SimConfig(scale=4, frames=1)).painting
    bent = [photograph(painted, f.job.canvas, seed=s, distortion=(-0.15, 0.0)).image for s in (21, 22, 23)]
    straight = [photograph(painted, f.job.canvas, seed=s).image for s in (21, 22, 23)]
    assert lens_from_photos(straight, f.job.canvas) is None           # a pinhole explains them
    assert lens_from_photos(bent[:2], f.job.canvas) is None           # two photos cannot tell a lens
    cal = calibrate_sheet(f.job, f.metadata, [SheetPhoto(f"p{i}", b) for i, b in enumerate(bent)],
                          wet_film_um=round(film_um))
    assert cal.lens is not None and cal.lens.distortion[0] < 0 and cal.lens.rms_px < 0.4 * cal.lens.pinhole_rms_px
    assert math.radians(cal.spray_angle_deg) == pytest.approx(truth.job.motion.spray_angle_rad, rel=0.005)
    assert cal.fit.mse < 5e-4
