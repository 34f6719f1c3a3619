"""The figures ``saypaint inspect`` prints. Keys are stable; a figure not yet computable is null."""
from __future__ import annotations

from typing import Any

from saypaint.catalog import FIGURES, load
from saypaint.job.ir import Job

SUMMARY_KEYS = ("schema_version", "canvas", "inputs", "seed", "strokes", "paints", "passes", "facets",
                "paint_length_m", "travel_length_m", "duration_s", "paint_changes")


def job_summary(job: Job) -> dict[str, Any]:
    """The job's counts and every figure the registry's figure providers compute."""
    c = job.canvas
    out: dict[str, Any] = {
        "schema_version": job.schema_version,
        "canvas": {"width_m": c.width_m, "height_m": c.height_m, "raster_width": c.raster_width,
                   "raster_height": c.raster_height, "background": list(c.background)},
        "inputs": [{"path": i.path, "kind": i.kind, "sha256": i.sha256, "left_out": dict(i.left_out)}
                   for i in job.provenance.inputs],
        "seed": job.provenance.seed,
        "strokes": len(job.strokes),
        "paints": len(job.palette.paints) if job.palette else 0,
        "passes": [{"name": r.name, "wall_s": r.wall_s} for r in job.provenance.passes],
        "facets": sorted(job.facets()),
        "paint_length_m": sum(s.length_m() for s in job.strokes),
        "travel_length_m": None,
        "duration_s": job.trajectory.duration_s if job.trajectory is not None else None,
        "paint_changes": None,
    }
    for ref in FIGURES.values():
        out.update(load(ref)(job))
    return out


def _shown(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f} {unit}".strip()
    if isinstance(v, dict):
        return "; ".join(f"{k} {_shown(x, unit)}" for k, x in v.items()) or "-"
    return f"{v} {unit}".strip()


_UNITS = {"paint_length_m": "m", "travel_length_m": "m", "duration_s": "s"}


def format_summary(s: dict[str, Any]) -> str:
    c = s["canvas"]
    rows = [
        ("canvas", f"{c['width_m']:.3f} × {c['height_m']:.3f} m, raster {c['raster_width']}×{c['raster_height']} px, "
                   f"background {tuple(round(v, 3) for v in c['background'])}"),
        ("inputs", ", ".join(f"{i['path']} ({i['kind']})" for i in s["inputs"]) or "-"),
        ("left out", "; ".join(f"{cause} {n}" for i in s["inputs"] for cause, n in i.get("left_out", {}).items())
         or "-"),
        ("seed", str(s["seed"])),
        ("strokes", str(s["strokes"])),
        ("paints", str(s["paints"])),
        ("has", ", ".join(s["facets"])),
    ]
    for key in ("paint_length_m", "travel_length_m", "duration_s", "paint_changes"):
        rows.append((key, _shown(s[key], _UNITS.get(key, ""))))
    for key in s:
        if key not in SUMMARY_KEYS:
            unit = "s" if key.endswith("_s") else "m" if key.endswith("_m") else "mL" if key.endswith("_ml") else ""
            rows.append((key, _shown(s[key], unit)))
    width = max(len(k) for k, _ in rows) + 2
    lines = [f"{k:<{width}}{v}" for k, v in rows]
    lines.append("passes")
    for p in s["passes"]:
        lines.append(f"  {p['name']:<{width - 2}}{p['wall_s']:.3f} s")
    return "\n".join(lines)
