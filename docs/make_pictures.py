"""Redraw the README's pipeline picture and time-lapse from a compiled job file.

    saypaint compile examples/astronaut.png -o astro.mcap
    python docs/make_pictures.py astro.mcap
    python docs/make_pictures.py shapes.mcap --name shapes --no-timelapse   # the README's prompt job

Writes docs/images/NAME_pipeline.png (target, when the job has one | fitted strokes | simulated
painting | nozzle path: can colours while spraying, grey travel) and docs/images/NAME_timelapse.gif.
"""
from __future__ import annotations

import argparse
import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from saypaint.compiler.render.strokes import render_strokes
from saypaint.job.mcapio import read_job_file
from saypaint.job.pictures import to_uint8

IMAGES = Path(__file__).parent / "images"
SIDE = 256


def nozzle_path_image(job, side: int = SIDE, supersample: int = 3) -> Image.Image:
    """The trajectory seen from the front: spraying samples in their can's colour, travel in grey."""
    big = side * supersample
    img = Image.new("RGB", (big, big), "white")
    draw = ImageDraw.Draw(img)
    t, c = job.trajectory, job.canvas
    px = np.column_stack([t.position[:, 0] / c.width_m, 1 - t.position[:, 1] / c.height_m]) * (big - 1)
    colours = {i: tuple(int(round(255 * v)) for v in p.rgb) for i, p in enumerate(job.palette.paints)}
    for k in range(len(px) - 1):
        spraying = t.spray[k] and t.spray[k + 1]
        colour = colours.get(int(t.paint[k]), (0, 0, 0)) if spraying else (200, 200, 200)
        draw.line([tuple(px[k]), tuple(px[k + 1])], fill=colour, width=supersample if spraying else 1)
    return img.resize((side, side), Image.Resampling.LANCZOS)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("job", type=Path)
    ap.add_argument("--name", default="astronaut", help="picture names' prefix")
    ap.add_argument("--no-timelapse", action="store_true")
    args = ap.parse_args()
    jf = read_job_file(args.job)
    job = jf.job
    target = [] if job.target is None else [Image.fromarray(np.asarray(job.target)).convert("RGB").resize((SIDE, SIDE))]
    tiles = target + [
             Image.fromarray(to_uint8(render_strokes(job.strokes, job.canvas, order=job.plan.order, profile="spray"))),
             Image.open(io.BytesIO(jf.files["painting.png"].data)).convert("RGB").resize((SIDE, SIDE)),
             nozzle_path_image(job)]
    sheet = Image.new("RGB", (len(tiles) * SIDE + (len(tiles) - 1) * 8, SIDE), "white")
    for i, tile in enumerate(tiles):
        sheet.paste(tile.resize((SIDE, SIDE)), (i * (SIDE + 8), 0))
    IMAGES.mkdir(exist_ok=True)
    sheet.save(IMAGES / f"{args.name}_pipeline.png", optimize=True)
    print(f"wrote {IMAGES / (args.name + '_pipeline.png')}")
    if not args.no_timelapse:
        (IMAGES / f"{args.name}_timelapse.gif").write_bytes(jf.files["timelapse.gif"].data)
        print(f"wrote {IMAGES / (args.name + '_timelapse.gif')}")


if __name__ == "__main__":
    main()
