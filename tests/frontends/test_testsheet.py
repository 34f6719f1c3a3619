"""The calibration sheet: an ordinary job that sprays passes at three standoffs and speeds, dots and
layered patches per can, clear of four ArUco markers whose printed page OpenCV reads back."""
import json

import numpy as np
import pytest

from saypaint.compiler.frontends.testsheet import MARGIN_M, MARKER_M, STANDOFFS_M
from saypaint.job.mcapio import read_job_file


@pytest.fixture(scope="module")
def sheet(tmp_path_factory):
    from click.testing import CliRunner

    from saypaint.cli import main
    folder = tmp_path_factory.mktemp("sheet")
    out = folder / "sheet.mcap"
    r = CliRunner().invoke(main, ["testsheet", "-o", str(out), "--cans", "black,navy", "--backend", "arm"])
    assert r.exit_code == 0, r.output
    assert "0 top-left" in r.output and "sheet-markers.png" in r.output
    return folder, read_job_file(out, messages=False)


def test_the_sheet_is_a_job_that_verifies(sheet, cli):
    folder, f = sheet
    (folder / "program.script").write_bytes(f.files["program.script"].data)
    v = cli("verify", folder / "sheet.mcap", folder / "program.script")
    assert v.exit_code == 0 and v.stdout.startswith("ok:"), v.stdout + v.stderr


def test_each_pass_is_sprayed_at_its_standoff_and_speed(sheet):
    _, f = sheet
    job, roles = f.job, json.loads(f.metadata["testsheet"]["strokes"])
    assert len(roles) == len(job.strokes)
    names = {job.palette.paints[r["can"]].name for r in roles}
    assert names == {"black", "navy"}
    tr = job.trajectory
    for kind, count in (("pass", 2 * 9), ("dot", 2 * 3)):
        assert sum(r["kind"] == kind for r in roles) == count
    assert {r["layer"] for r in roles if r["kind"] == "patch"} == {1, 2, 3}
    for i, r in enumerate(roles):
        on = tr.spray & (tr.stroke == i)
        assert on.any(), i
        assert np.median(tr.position[on, 2]) == pytest.approx(r["standoff_m"], rel=0.01)
        if r["kind"] == "pass":
            k = np.flatnonzero(on)
            steady = k[len(k) // 4: 3 * len(k) // 4]
            speed = np.linalg.norm(np.diff(tr.position[steady, :2], axis=0), axis=1) * tr.rate_hz
            assert np.median(speed) == pytest.approx(r["speed_m_s"], rel=0.03)
    speeds = {round(r["speed_m_s"], 4) for r in roles if r["kind"] == "pass" and r["standoff_m"] == STANDOFFS_M[1]}
    assert len(speeds) >= 3                                            # three speeds at one standoff (per can)


def test_no_stroke_comes_into_the_markers_corners(sheet):
    _, f = sheet
    c = f.job.canvas
    for s in f.job.strokes:
        pts, half = s.sample(), float(s.widths.max()) / 2
        assert pts[:, 0].min() - half >= MARGIN_M - MARKER_M and pts[:, 0].max() + half <= c.width_m - MARKER_M
        assert pts[:, 1].min() - half >= MARKER_M and pts[:, 1].max() + half <= c.height_m - MARKER_M


def test_the_marker_page_is_read_back_by_opencv_at_its_printed_size(sheet):
    import cv2
    folder, f = sheet
    page = cv2.imread(str(folder / "sheet-markers.png"), cv2.IMREAD_GRAYSCALE)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters()).detectMarkers(page)
    assert sorted(ids.ravel().tolist()) == [0, 1, 2, 3]
    side_px = np.mean([np.linalg.norm(c[0, 1] - c[0, 0]) for c in corners])
    assert side_px / (300 / 0.0254) == pytest.approx(MARKER_M, rel=0.01)
    markers = json.loads(f.metadata["testsheet"]["markers"])
    assert markers["dictionary"] == "DICT_4X4_50" and markers["corners"]["0"]["corner"] == "top-left"


def test_a_can_the_palette_lacks_is_one_line_naming_the_choices(cli, tmp_path):
    r = cli("testsheet", "-o", tmp_path / "s.mcap", "--cans", "black,unobtainium")
    assert r.exit_code == 2 and "unobtainium" in r.stderr and "choose from" in r.stderr
    assert "Traceback" not in r.stderr and not list(tmp_path.iterdir())
