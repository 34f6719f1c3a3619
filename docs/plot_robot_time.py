"""Draw the can-run budget's trade: each picture's simulated-painting MSE against its job's length,
one point per budget, from ``benchmarks/robot_time.py --json`` runs.

    python benchmarks/robot_time.py --set vectorize.can_runs=free --json > free.json   # and 1, 2, 3 ...
    python docs/plot_robot_time.py free=free.json 1=one.json 2=two.json 3=three.json   # a budget may repeat

Writes docs/images/robot_time.png.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from PIL import Image, ImageDraw

IMAGES = Path(__file__).parent / "images"
COLOURS = {"astronaut": (200, 60, 40), "coffee": (120, 80, 40), "chelsea": (40, 110, 190)}
W, H, PAD = 720, 460, 70


def points(runs: list[tuple[str, Path]]) -> dict[str, list[tuple[str, float, float]]]:
    """Per picture, (budget, job seconds, sim MSE) for every run that has it."""
    out: dict[str, list[tuple[str, float, float]]] = {}
    for budget, path in runs:
        for job in json.loads(path.read_text())["jobs"]:
            if job["name"] in COLOURS:
                out.setdefault(job["name"], []).append((budget, job["job_s"], job["sim_mse"]))
    return out


def plot(data: dict[str, list[tuple[str, float, float]]], out: Path) -> None:
    xs = [x for pts in data.values() for _, x, _ in pts]
    ys = [y for pts in data.values() for _, _, y in pts]
    x0, x1 = 0.0, max(xs) * 1.08
    y0, y1 = min(ys) * 0.9, max(ys) * 1.06
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)

    def at(x, y):
        return PAD + (x - x0) / (x1 - x0) * (W - 1.5 * PAD), H - PAD - (y - y0) / (y1 - y0) * (H - 1.5 * PAD)

    d.line([at(x0, y0), at(x1, y0)], fill="black")
    d.line([at(x0, y0), at(x0, y1)], fill="black")
    for k in range(0, int(x1) + 1, 250):
        px, py = at(k, y0)
        d.line([(px, py), (px, py + 5)], fill="black")
        d.text((px - 12, py + 8), str(k), fill="black")
    step = (y1 - y0) / 5
    for k in range(6):
        px, py = at(x0, y0 + k * step)
        d.line([(px - 5, py), (px, py)], fill="black")
        d.text((8, py - 6), f"{y0 + k * step:.4f}", fill="black")
    d.text((W // 2 - 60, H - 28), "job (robot seconds)", fill="black")
    d.text((8, 12), "simulated painting's MSE against the target; points: can_runs", fill="black")
    for i, (name, pts) in enumerate(sorted(data.items())):
        colour = COLOURS[name]
        pts = sorted(pts, key=lambda p: p[1])
        d.line([at(x, y) for _, x, y in pts], fill=colour, width=2)
        for budget, x, y in pts:
            px, py = at(x, y)
            d.ellipse([px - 4, py - 4, px + 4, py + 4], fill=colour)
            d.text((px + 6, py - 14), budget, fill=colour)
        d.text((W - PAD - 90, 40 + 16 * i), name, fill=colour)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", metavar="BUDGET=FILE.json")
    ap.add_argument("-o", "--output", type=Path, default=IMAGES / "robot_time.png")
    args = ap.parse_args()
    runs = [(item.partition("=")[0], Path(item.partition("=")[2])) for item in args.runs]
    plot(points(runs), args.output)


if __name__ == "__main__":
    main()
