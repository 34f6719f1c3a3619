"""The nozzle's motion model: the cap (standoff and paint speed from a stroke's width) and the axis
bounds. The time pass flies it; the order pass weighs travel by it, so both share these options."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.options import check_range, option


@dataclass(frozen=True)
class MotionModel:
    spray_angle_deg: float = option(30.0, "full angle θ of the cap's spray cone (degrees)")
    min_standoff_m: float = option(0.01, "closest the nozzle may paint from the canvas (m)")
    max_standoff_m: float = option(0.30, "farthest the nozzle may paint from the canvas (m)")
    flow_ml_s: float = option(0.5, "paint flow of the cap Q (mL/s)")
    film_um: float = option(40.0, "target wet film thickness h (µm); sets the paint speed Q/(h·w)")
    max_velocity: tuple[float, float, float] = option((0.6, 0.6, 0.4), "velocity bound per axis x,y,z (m/s)")
    max_acceleration: tuple[float, float, float] = option((3.0, 3.0, 3.0), "acceleration bound per axis x,y,z (m/s²)")
    retract_m: float = option(0.01, "lift above the higher of the two standoffs during travel (m)")

    def __post_init__(self):
        check_range("spray_angle_deg", self.spray_angle_deg, 1, 170)
        check_range("min_standoff_m", self.min_standoff_m, 0, None, lo_open=True)
        if self.max_standoff_m <= self.min_standoff_m:
            raise SaypaintError("max_standoff_m must exceed min_standoff_m", "set min_standoff_m < max_standoff_m")
        check_range("flow_ml_s", self.flow_ml_s, 0, None, lo_open=True)
        check_range("film_um", self.film_um, 0, None, lo_open=True)
        for name in ("max_velocity", "max_acceleration"):
            if any(v <= 0 for v in getattr(self, name)):
                raise SaypaintError(f"option '{name}' needs three positive values", f"use --set {name}=1,1,0.5")
        check_range("retract_m", self.retract_m, 0, None)

    @property
    def tan_half(self) -> float:
        return math.tan(math.radians(self.spray_angle_deg) / 2)

    def standoff(self, width):
        return np.asarray(width) / (2 * self.tan_half)

    def paint_speed(self, width):
        """v = Q / (h·w), m/s (Q in m³/s, h in m)."""
        return (self.flow_ml_s * 1e-6) / (self.film_um * 1e-6 * np.asarray(width))


def motion_fields() -> set[str]:
    """Names of the options every config built on MotionModel shares."""
    return {f.name for f in dataclasses.fields(MotionModel)}
