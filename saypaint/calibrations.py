"""The calibration file: what ``saypaint calibrate`` measured of a cap, a paint and its cans, and
how a compile takes it (``--calibration``).

It is JSON (``docs/calibration.md``): the cap's cone and flow, the paint's hiding under its film,
each measured can's colour as painted, and where they came from (the sheet's job file and the
photos, with their SHA-256), the fit's residual and the photos' marker errors. A step with a
``calibration`` option reads it here: the motion model's cap and paint, and the colours of the
palette's cans of the same names, come from it; provenance names the file and its hash.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

from saypaint.errors import SaypaintError
from saypaint.job.ir import InputRecord, Job, Paint, Palette

CALIBRATION_HELP = ("a calibration.json from 'saypaint calibrate': the cap's cone and flow, the paint's hiding and "
                    "the measured cans' colours come from it")
FORMAT = "saypaint.calibration"
VERSION = 1
MOTION_FIELDS = {"spray_angle_deg": (1.0, 170.0), "flow_ml_s": (1e-6, 1e3), "hiding": (0.01, 0.9999),
                 "film_um": (1e-3, 1e4)}
"""The motion options a calibration sets, with the ranges a file's values must lie in."""


@dataclass(frozen=True)
class Calibration:
    path: str
    sha256: str
    motion: dict[str, float]
    colours: dict[str, tuple[float, float, float]]
    """Can name → sRGB in [0, 1], as painted."""

    def record(self) -> InputRecord:
        return InputRecord(path=self.path, sha256=self.sha256, kind="calibration")


def _bad(path: str, what: str) -> SaypaintError:
    return SaypaintError(f"calibration {path} {what}", "give the calibration.json 'saypaint calibrate' wrote")


def read_calibration(path: str) -> Calibration:
    """The calibration in ``path``, every value checked."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise SaypaintError(f"calibration file not found: {path}", "check the path") from None
    except OSError as exc:
        raise SaypaintError(f"cannot read calibration {path}: {exc.strerror}", "check the path") from None
    try:
        doc = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
        raise _bad(path, "is not JSON") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise _bad(path, f"is not a saypaint calibration (no \"format\": \"{FORMAT}\")")
    if doc.get("version") != VERSION:
        raise _bad(path, f"has version {doc.get('version')!r}; this saypaint reads version {VERSION}")
    motion = {}
    for key, (lo, hi) in MOTION_FIELDS.items():
        value = doc.get("motion", {}).get(key) if isinstance(doc.get("motion"), dict) else None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or not lo <= value <= hi:
            raise _bad(path, f"has no valid motion.{key} (a number in [{lo:g}, {hi:g}])")
        motion[key] = float(value)
    colours = {}
    for i, can in enumerate(doc.get("cans") if isinstance(doc.get("cans"), list) else []):
        rgb = can.get("rgb") if isinstance(can, dict) else None
        if not isinstance(can, dict) or not isinstance(can.get("name"), str) or not isinstance(rgb, list) \
                or len(rgb) != 3 or not all(isinstance(v, (int, float)) and 0 <= v <= 1 for v in rgb):
            raise _bad(path, f"has a bad can {i} (it needs a name and an rgb of three numbers in [0, 1])")
        colours[can["name"]] = tuple(float(v) for v in rgb)
    return Calibration(str(path), hashlib.sha256(data).hexdigest(), motion, colours)


def calibrated_palette(palette: Palette, calibration: str) -> Palette:
    """``palette`` with each can the calibration measured in its colour as painted."""
    if not calibration:
        return palette
    colours = read_calibration(calibration).colours
    paints = tuple(Paint(p.name, colours.get(p.name, p.rgb)) for p in palette.paints)
    return dataclasses.replace(palette, paints=paints)


def with_record(job: Job, calibration: str) -> Job:
    """``job`` with the calibration among its provenance's inputs (once)."""
    if not calibration:
        return job
    rec = read_calibration(calibration).record()
    if rec in job.provenance.inputs:
        return job
    return job.replace(provenance=dataclasses.replace(job.provenance, inputs=job.provenance.inputs + (rec,)))


def calibration_document(motion: dict[str, float], cans: list[dict], sources: dict, figures: dict) -> dict:
    """The calibration file's JSON document."""
    return {"format": FORMAT, "version": VERSION, "motion": motion, "cans": cans, "sources": sources,
            "figures": figures}


def calibrated_job(job: Job, calibration: str) -> Job:
    """``job`` with its cap and paint as the calibration measured them and its cans in their colours
    as painted: for work on a job compiled before its robot was calibrated."""
    cal = read_calibration(calibration)
    m = cal.motion
    motion = dataclasses.replace(job.motion, spray_angle_rad=math.radians(m["spray_angle_deg"]),
                                 flow_m3_s=m["flow_ml_s"] * 1e-6, hiding=m["hiding"], film_m=m["film_um"] * 1e-6)
    return with_record(job.replace(motion=motion, palette=calibrated_palette(job.palette, calibration)), calibration)
