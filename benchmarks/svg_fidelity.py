"""SVG fidelity: how near the simulated painting of each corpus SVG comes to the SVG itself.

Each file of ``examples/svg/`` (and the girl) is compiled with the defaults, as a user would
(``saypaint compile``: arm and sim), and the sim's painting is compared with resvg's rendering
of the SVG at the same size over the canvas colour (``resvg-py``, the reference renderer; text
in DejaVu Sans). Printed per file: the MSE, what was left out by cause (the job's count), the
thinnest line the drawing has and the canvas width at which that line is as wide as the
narrowest spray line (below it, line widths set a floor on the MSE), and the compile's wall time.
``--code DIR`` compiles with the saypaint importable from DIR (an older checkout), for a baseline.

    python benchmarks/svg_fidelity.py [--files NAME ...] [--code DIR] [--set STEP.KEY=VALUE ...]
                                      [--backend sim] [--keep DIR] [--json]
"""
from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "examples" / "svg"
REFERENCE_FONT = "DejaVu Sans"


def corpus() -> dict[str, Path]:
    files = {p.stem: p for p in sorted(CORPUS.glob("*.svg"))}
    files["girl_on_grass"] = ROOT / "examples" / "girl_on_grass.svg"
    return files


def reference(svg: Path, width: int, height: int, background: tuple[float, float, float]) -> np.ndarray:
    """resvg's rendering of the SVG at width × height over ``background``, float RGB in [0, 1]."""
    import resvg_py
    from PIL import Image
    bg = "#" + "".join(f"{round(c * 255):02x}" for c in background)
    png = resvg_py.svg_to_bytes(svg_path=str(svg), background=bg, width=width, height=height, dpi=96,
                                font_family=REFERENCE_FONT, sans_serif_family=REFERENCE_FONT,
                                serif_family=REFERENCE_FONT)
    image = Image.open(io.BytesIO(bytes(png))).convert("RGB")
    if image.size != (width, height):             # resvg keeps the aspect; the canvas rounds its height
        image = image.resize((width, height), Image.Resampling.LANCZOS)
    return np.asarray(image, dtype=np.float64) / 255.0


def thinnest_line(job_path: Path) -> tuple[float, float, float] | None:
    """(the thinnest stroke width the SVG asks for, the viewport's width and height), in its user units."""
    from saypaint.compiler.frontends.svg.shapes import read_painted
    from saypaint.compiler.frontends.svg.tree import plain_tree
    data = job_path.read_bytes()
    vw, vh, items, _ = read_painted(plain_tree(data, job_path.name), job_path.name)
    widths = [it.width for it in items if it.kind == "stroke"]
    return (min(widths), vw, vh) if widths else None


def measure(name: str, svg: Path, folder: Path, env: dict, sets: list[str], backend: str | None = None) -> dict:
    from saypaint.backends.sim import SimConfig, simulate
    from saypaint.job.mcapio import read_job
    out = folder / f"{name}.mcap"
    extra = [arg for kv in sets for arg in ("--set", kv)] + (["--backend", backend] if backend else [])
    start = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "saypaint.cli", "compile", str(svg), "-o", str(out), "-q", *extra],
                         env=env, cwd=folder, capture_output=True, text=True)   # not in the checkout: --code
    compile_s = time.perf_counter() - start
    if run.returncode != 0:
        return {"name": name, "sim_vs_svg_mse": None, "left_out": {}, "compile_s": compile_s, "strokes": 0,
                "job_s": None, "error": (run.stderr.strip().splitlines() or ["?"])[-1]}
    job = read_job(out)
    painting = simulate(job, SimConfig()).painting
    ref = reference(svg, painting.shape[1], painting.shape[0], job.canvas.background)
    mse = float(np.mean((painting - ref) ** 2))
    left_out = dict(job.provenance.inputs[0].left_out) if job.provenance.inputs else {}
    thin = thinnest_line(svg)
    narrow = 0.006
    for record in job.provenance.passes:
        if record.name == "svg":
            narrow = float(record.config.get("min_width_m", narrow))
    row = {"name": name, "sim_vs_svg_mse": mse, "left_out": left_out, "compile_s": compile_s,
           "strokes": len(job.strokes), "job_s": job.trajectory.duration_s if job.trajectory else None}
    if thin is not None:
        width_user, vw, vh = thin
        scale = min(job.canvas.width_m / vw, job.canvas.height_m / vh)
        row["thinnest_line_m"] = width_user * scale
        row["lines_all_paintable"] = bool(width_user * scale >= narrow * (1 - 1e-9))
        row["canvas_for_lines_m"] = job.canvas.width_m * max(1.0, narrow / max(width_user * scale, 1e-12))
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", nargs="*", default=None)
    ap.add_argument("--code", type=Path, default=None, help="compile with the saypaint importable from DIR")
    ap.add_argument("--set", action="append", default=[], dest="sets", metavar="STEP.KEY=VALUE")
    ap.add_argument("--keep", type=Path, default=None, help="keep the job files in DIR")
    ap.add_argument("--backend", default=None, help="compile's back ends (default: the arm and the sim)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    files = corpus()
    names = args.files or list(files)
    env = dict(os.environ)
    if args.code is not None:
        env["PYTHONPATH"] = str(args.code.resolve())
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        rows = [measure(n, files[n], folder, env, args.sets, args.backend) for n in names]
    if args.json:
        print(json.dumps({"files": rows}, indent=2))
        return
    print(f"{'file':<18} {'MSE':>8} {'strokes':>7} {'job s':>7} {'thinnest mm':>11} {'canvas for lines':>16}  left out")
    for r in rows:
        if r["sim_vs_svg_mse"] is None:
            print(f"{r['name']:<18} {'-':>8}  {r['error']}")
            continue
        thin = f"{r['thinnest_line_m'] * 1e3:.2f}" if "thinnest_line_m" in r else "-"
        canvas = f"{r['canvas_for_lines_m']:.2f} m" if "canvas_for_lines_m" in r else "-"
        causes = ", ".join(f"{k} {v}" for k, v in r["left_out"].items()) or "-"
        job_s = f"{r['job_s']:.0f}" if r["job_s"] is not None else "-"
        print(f"{r['name']:<18} {r['sim_vs_svg_mse']:>8.4f} {r['strokes']:>7} {job_s:>7} {thin:>11} {canvas:>16}  "
              f"{causes}")


if __name__ == "__main__":
    main()
