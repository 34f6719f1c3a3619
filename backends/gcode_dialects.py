"""What each G-code controller family reads differently: dwell units, how the valve is switched,
how a program ends. Its feed and acceleration limits and planner line rate are the machine's
(``saypaint.robot.controllers``), which the timing is held to.

* ``generic`` — RS-274 / LinuxCNC: ``G4 P`` in seconds, the valve on M-codes (M3/M5), ``M2`` at the end.
* ``grbl`` — GRBL 1.1 in laser mode (``$32=1``): ``G4 P`` in seconds; ``M3`` once, then the valve
  opens and closes through the ``S`` word of the moves themselves, which laser mode changes without
  stopping; ``S`` alone where the nozzle stands still. Lines stay under GRBL's 80-character buffer.
* ``marlin`` — Marlin 2: ``G4 P`` in milliseconds (whole numbers); the valve on the part-cooling fan
  output (``M106 S255``/``M107``), which Marlin built with ``LASER_SYNCHRONOUS_M106_M107`` switches
  in step with the planner; no ``M2`` (Marlin does not know it).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Dialect:
    name: str
    spray_on: str
    spray_off: str
    inline_spray: bool
    """The valve is the S word of motion lines (GRBL laser mode) rather than M-code lines."""
    dwell_ms: bool
    """``G4 P`` counts milliseconds (Marlin), not seconds."""
    end: tuple[str, ...]
    max_line_chars: int

    def dwell(self, seconds: float) -> str:
        if self.dwell_ms:
            return "G4 P%d" % max(1, round(seconds * 1000))
        return "G4 P%.4f" % seconds


DIALECTS: dict[str, Dialect] = {
    "generic": Dialect("generic", "M3 S1000", "M5", False, False, ("M2",), 256),
    "grbl": Dialect("grbl", "S1000", "S0", True, False, ("M5", "M2"), 80),
    "marlin": Dialect("marlin", "M106 S255", "M107", False, True, ("M400",), 96),
}
