"""Calibration from photos: a sheet's cap, paint and cans recovered, and a painting touched up.

The default test sheet is compiled once (``saypaint testsheet``). For each of ``--photos`` draws a
real robot sprays it with a cap, paint and cans other than the job's (``tests/synthetic_photos.
mis_set``: flow ±40 %, cone angle ±30 %, hiding power ±50 %, each can's colour moved 4–8 ΔE76);
the sim paints what it sprays at four times the sheet's raster, and a phone photographs it
(``photograph``: a random perspective, uneven light, vignetting, noise σ = 0.01, JPEG 88), and a
wet-film wheel gauge is read on the first can's three-layer patch, to the nearest 2 µm.
``saypaint calibrate`` (a fresh process, timed: ``calibrate_s``) fits the photo. The errors are
relative, of the flow, of the cone's full angle and of the hiding power k (−ln(1 − hiding) per
film), and ΔE00 of each can's colour; the median over the photos and the largest. The sim's MSE
against the photo (both on the fit's fine raster, the markers left out) is taken with the job's
parameters (``photo_mse_before``) and with the calibration's (``photo_mse_after``), and set
against the noise floor: the MSE between two photos of the same scene that differ only in their
noise (``noise_floor``).

Touch-up (unless ``--no-touchup``): the astronaut compiled with the defaults (the UR5's
trajectory, as a user compiles it) is painted by a robot
whose cap and paint are mis-set — at the far corner of the sheet's ranges (flow −40 %, cone +30 %,
hiding power −50 %) and, with the keys prefixed ``mild_``, a milder one (−30 %, +20 %, −40 %). The
robot's sheet is photographed and calibrated (``robot.json``), the canvas photographed bare and
then painted from the same place, and ``saypaint touchup --calibration robot.json`` fits extra
strokes on the photo; ``touchup_mse_before`` is the photo's MSE against the target,
``touchup_mse_after`` that of the robot's painting of the extra strokes over the photo (the sim
with the robot's true cap), both without the markers' corners.

    python benchmarks/calibrate.py [--photos 10] [--seed 0] [--no-touchup] [--json]
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

GAUGE_STEP_UM = 2.0


def saypaint(*args: str, cwd: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "saypaint.cli", *args], check=True, cwd=cwd)
    return time.perf_counter() - start


def hiding_power(motion) -> float:
    from saypaint.physics import spray
    return spray.hiding_k(motion.film_m, motion.hiding)


def sheet_figures(tmp: str, photos: int, seed: int) -> dict:
    from skimage.color import deltaE_ciede2000, rgb2lab
    from synthetic_photos import mis_set, photograph

    from saypaint.backends.sim import SimConfig, simulate
    from saypaint.compiler.calibrate.deposit_model import deposit_model
    from saypaint.compiler.calibrate.sheet_calibration import (
        SCALES,
        SheetPhoto,
        gauge_patch,
        marker_mask,
        normalised_photo,
        sheet_roles,
    )
    from saypaint.job.mcapio import read_job_file
    from saypaint.palettes import load_palette
    jf = read_job_file(Path(tmp) / "sheet.mcap", messages=False)
    job, canvas = jf.job, jf.job.canvas
    box = gauge_patch(job, sheet_roles(jf.metadata))
    fine = SCALES[-1]
    model = deposit_model(job, fine)
    usable = marker_mask(canvas, fine)
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(photos):
        truth = mis_set(job, rng)
        painted = simulate(truth.job, SimConfig(scale=4, frames=1))
        ys, xs = np.mgrid[0:painted.film.shape[0], 0:painted.film.shape[1]]
        ppm = painted.film.shape[1] / canvas.width_m
        x, y = (xs + 0.5) / ppm, canvas.height_m - (ys + 0.5) / ppm
        inside = (x >= box[0][0]) & (x <= box[1][0]) & (y >= box[0][1]) & (y <= box[1][1])
        reading = GAUGE_STEP_UM * round(float(painted.film[inside].mean()) * 1e6 / GAUGE_STEP_UM)
        shot = photograph(painted.painting, canvas, seed=seed * 1000 + i)
        again = photograph(painted.painting, canvas, seed=seed * 1000 + i, noise_seed=1)
        (Path(tmp) / "photo.jpg").write_bytes(shot.jpeg)
        wall = saypaint("calibrate", "sheet.mcap", "photo.jpg", "-o", "cal.json", "--wet-film-um", f"{reading:g}", "-q",
                        cwd=tmp)
        doc = json.loads((Path(tmp) / "cal.json").read_text())
        m = doc["motion"]
        got_k = -math.log(1 - m["hiding"]) / (m["film_um"] * 1e-6)
        errs = {"flow_err": abs(m["flow_ml_s"] * 1e-6 / truth.job.motion.flow_m3_s - 1),
                "cone_err": abs(math.radians(m["spray_angle_deg"]) / truth.job.motion.spray_angle_rad - 1),
                "hiding_err": abs(got_k / hiding_power(truth.job.motion) - 1)}
        true_rgb = truth.job.palette.rgb_array()
        names = {p.name: k for k, p in enumerate(job.palette.paints)}
        des = [float(deltaE_ciede2000(rgb2lab(np.array(c["rgb"])[None, None]),
                                      rgb2lab(true_rgb[names[c["name"]]][None, None]))[0, 0]) for c in doc["cans"]]
        a, _ = normalised_photo(SheetPhoto("a", shot.image), canvas, fine, model, usable, checks=False)
        b, _ = normalised_photo(SheetPhoto("b", again.image), canvas, fine, model, usable, checks=False)
        calibrated = job.replace(motion=_motion_from(job.motion, m),
                                 palette=load_palette("default-24", calibration=str(Path(tmp) / "cal.json")))

        def mse(img, ref=a):
            return float(((img - ref) ** 2)[usable].mean())
        rows.append({**errs, "colour_de": max(des), "calibrate_s": wall, "noise_floor": mse(b),
                     "photo_mse_before": mse(simulate(job, SimConfig(scale=fine, frames=1)).painting),
                     "photo_mse_after": mse(simulate(calibrated, SimConfig(scale=fine, frames=1)).painting)})
        print(f"photo {i}: flow ×{truth.flow:.2f}, cone ×{truth.cone:.2f}, hiding power ×{truth.power:.2f} → errors "
              f"{errs['flow_err']:.2%}, {errs['cone_err']:.2%}, {errs['hiding_err']:.2%}; colour ΔE00 ≤ "
              f"{max(des):.2f}; MSE {rows[-1]['photo_mse_before']:.2e} → {rows[-1]['photo_mse_after']:.2e} (floor "
              f"{rows[-1]['noise_floor']:.2e}); {wall:.1f} s", file=sys.stderr)
    out = {}
    for key in ("flow_err", "cone_err", "hiding_err", "colour_de", "calibrate_s"):
        vals = [r[key] for r in rows]
        out[key] = {"median": float(np.median(vals)), "max": float(np.max(vals))}
    for key in ("photo_mse_before", "photo_mse_after", "noise_floor"):
        out[key] = float(np.median([r[key] for r in rows]))
    out["after_over_floor"] = {"median": float(np.median([r["photo_mse_after"] / r["noise_floor"] for r in rows])),
                               "max": float(np.max([r["photo_mse_after"] / r["noise_floor"] for r in rows]))}
    return out


TOUCHUP_MIS_SETS = {"": {"flow": 0.6, "cone": 1.3, "power": 0.5}, "mild_": {"flow": 0.7, "cone": 1.2, "power": 0.6}}
"""The far corner of the sheet's ranges (the headline figures), and a milder robot."""


def mis_set_by(job, flow: float, cone: float, power: float):
    """``job`` with its flow, cone angle and hiding power times these."""
    import dataclasses

    from saypaint.physics import spray
    m = job.motion
    k = spray.hiding_k(m.film_m, m.hiding) * power
    return job.replace(motion=dataclasses.replace(m, flow_m3_s=m.flow_m3_s * flow, spray_angle_rad=m.spray_angle_rad
                                                  * cone, hiding=-math.expm1(-k * m.film_m)))


def gauge_reading(job, metadata, painted) -> float:
    """A wet-film wheel gauge on the sheet's first three-layer patch, to GAUGE_STEP_UM."""
    from saypaint.compiler.calibrate.sheet_calibration import gauge_patch, sheet_roles
    box = gauge_patch(job, sheet_roles(metadata))
    canvas = job.canvas
    ys, xs = np.mgrid[0:painted.film.shape[0], 0:painted.film.shape[1]]
    ppm = painted.film.shape[1] / canvas.width_m
    x, y = (xs + 0.5) / ppm, canvas.height_m - (ys + 0.5) / ppm
    inside = (x >= box[0][0]) & (x <= box[1][0]) & (y >= box[0][1]) & (y <= box[1][1])
    return GAUGE_STEP_UM * round(float(painted.film[inside].mean()) * 1e6 / GAUGE_STEP_UM)


def touchup_figures(tmp: str, seed: int, mis: dict, prefix: str) -> dict:
    """The astronaut painted by a mis-set robot, calibrated on its sheet, photographed and touched up."""
    from PIL import Image
    from synthetic_photos import photograph

    from saypaint.backends.sim import SimConfig, simulate
    from saypaint.compiler.calibrate.sheet_calibration import marker_mask
    from saypaint.job.mcapio import read_job_file
    folder = Path(tmp)
    sheet = read_job_file(folder / "sheet.mcap", messages=False)
    painted_sheet = simulate(mis_set_by(sheet.job, **mis), SimConfig(scale=4, frames=1))
    (folder / "robot-sheet.jpg").write_bytes(photograph(painted_sheet.painting, sheet.job.canvas, seed=seed + 7).jpeg)
    saypaint("calibrate", "sheet.mcap", "robot-sheet.jpg", "-o", "robot.json", "--wet-film-um",
             f"{gauge_reading(sheet.job, sheet.metadata, painted_sheet):g}", "-q", cwd=tmp)
    if not (folder / "astronaut.mcap").exists():
        saypaint("compile", str(ROOT / "examples" / "astronaut.png"), "-o", "astronaut.mcap", "-q", cwd=tmp)
    job = read_job_file(folder / "astronaut.mcap", messages=False).job
    robot = mis_set_by(job, **mis)
    painting = simulate(robot, SimConfig(scale=2, frames=1)).painting
    (folder / "painted.jpg").write_bytes(photograph(painting, job.canvas, seed=seed + 8).jpeg)
    (folder / "bare.jpg").write_bytes(photograph(np.ones_like(painting), job.canvas, seed=seed + 8,
                                                 noise_seed=1).jpeg)
    wall = saypaint("touchup", "astronaut.mcap", "painted.jpg", "--bare", "bare.jpg", "--calibration", "robot.json",
                    "-o", "touchup.mcap", "--backend", "sim", "-q", cwd=tmp)
    tf = read_job_file(folder / "touchup.mcap", messages=False)
    over = str(folder / "touchup-photo.png")
    after = simulate(tf.job.replace(motion=robot.motion, palette=job.palette), SimConfig(over=over, frames=1))
    target = np.asarray(Image.fromarray(job.target).resize(after.painting.shape[1::-1], Image.Resampling.LANCZOS),
                        dtype=np.float64) / 255.0
    usable = marker_mask(job.canvas, after.painting.shape[1] / job.canvas.raster_width)
    photo = np.asarray(Image.open(over).convert("RGB"), dtype=np.float64) / 255.0
    figures = {"touchup_mse_before": float(((photo - target) ** 2)[usable].mean()),
               "touchup_mse_after": float(((after.painting - target) ** 2)[usable].mean()),
               "touchup_strokes": len(tf.job.strokes), "touchup_s": wall,
               "touchup_job_s": float(tf.job.trajectory.duration_s)}
    figures["touchup_fall"] = 1 - figures["touchup_mse_after"] / figures["touchup_mse_before"]
    print(f"touch-up{' (' + prefix[:-1] + ')' if prefix else ''}: flow ×{mis['flow']}, cone ×{mis['cone']}, hiding "
          f"power ×{mis['power']}: MSE {figures['touchup_mse_before']:.5f} → {figures['touchup_mse_after']:.5f} "
          f"({figures['touchup_fall']:.0%} less) with {figures['touchup_strokes']} strokes, {wall:.1f} s",
          file=sys.stderr)
    return {prefix + k: v for k, v in figures.items()}


def _motion_from(motion, measured: dict):
    import dataclasses
    return dataclasses.replace(motion, spray_angle_rad=math.radians(measured["spray_angle_deg"]),
                               flow_m3_s=measured["flow_ml_s"] * 1e-6, hiding=measured["hiding"],
                               film_m=measured["film_um"] * 1e-6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-touchup", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        saypaint("testsheet", "-o", "sheet.mcap", "--backend", "none", "-q", cwd=tmp)
        out = sheet_figures(tmp, args.photos, args.seed) if args.photos > 0 else {}
        if not args.no_touchup:
            for prefix, mis in TOUCHUP_MIS_SETS.items():
                out.update(touchup_figures(tmp, args.seed, mis, prefix))
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")


if __name__ == "__main__":
    main()
