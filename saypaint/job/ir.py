"""The job: saypaint's one intermediate representation.

Plain frozen dataclasses over read-only numpy arrays, so a pass cannot mutate the job it was given
and must build a new one (``dataclasses.replace``). Every class validates itself on construction, so
a job loaded from a file is checked the same way as one built in memory; an error names the field.

Units are SI throughout: metres, seconds, radians. Colours are sRGB in [0, 1].

Canvas frame: origin at the canvas's bottom-left corner, x to the right, y up, z out of the painted
surface towards the robot (right-handed). A nozzle at standoff d is at z = d. Rasters are stored
top row first, so pixel row 0 is the canvas's top edge (y = height).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from saypaint.errors import SaypaintError

SCHEMA_VERSION = 2
MAX_RASTER_SIDE = 8192
STROKE_KINDS = ("bezier", "polyline")


def _invalid(where: str, problem: str) -> SaypaintError:
    return SaypaintError(f"invalid job: {where} {problem}",
                         "rebuild the job with 'saypaint compile' or fix that field")


def immutable(value: Any) -> bool:
    """Whether ``value`` is an array nothing can write to: read-only, and so is every array it is
    a view of, down to memory of its own or an immutable ``bytes`` (as a job file's arrays are)."""
    while isinstance(value, np.ndarray):
        if value.flags.writeable:
            return False
        if value.base is None:
            return value.flags.owndata
        value = value.base
    return isinstance(value, bytes)


def frozen_array(where: str, value: Any, dtype: Any, shape: tuple, finite: bool = True) -> np.ndarray:
    """``value`` as a read-only array of ``dtype`` (a copy, unless it is one already that nothing
    can write to: the IR's own arrays are shared between jobs, not copied), its shape checked
    (``None`` = any size)."""
    try:
        shared = isinstance(value, np.ndarray) and value.dtype == np.dtype(dtype) and value.flags.c_contiguous \
            and immutable(value)
        arr = value if shared else np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise _invalid(where, f"is not an array of {np.dtype(dtype).name}: {exc}") from None
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "×".join("N" if s is None else str(s) for s in shape) or "scalar"
        raise _invalid(where, f"has shape {arr.shape}, expected {want}")
    if finite and arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise _invalid(where, "contains NaN or infinite values")
    if not shared:
        arr.setflags(write=False)
    return arr


def _color(where: str, value: Any) -> tuple[float, float, float]:
    arr = frozen_array(where, value, np.float64, (3,))
    if np.any(arr < 0) or np.any(arr > 1):
        raise _invalid(where, f"must be sRGB in [0, 1], got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def _positive(where: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _invalid(where, f"must be a number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise _invalid(where, f"must be a positive finite number, got {value!r}")
    return v


@dataclass(frozen=True)
class Canvas:
    """The surface being painted: its size, background and the raster resolution passes work at."""

    width_m: float
    height_m: float
    background: tuple[float, float, float] = (1.0, 1.0, 1.0)
    raster_width: int = 256
    raster_height: int = 256
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    """4×4 rigid transform of the canvas frame in the robot's base frame."""

    def __post_init__(self):
        object.__setattr__(self, "width_m", _positive("canvas.width_m", self.width_m))
        object.__setattr__(self, "height_m", _positive("canvas.height_m", self.height_m))
        object.__setattr__(self, "background", _color("canvas.background", self.background))
        for name in ("raster_width", "raster_height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= MAX_RASTER_SIDE:
                raise _invalid(f"canvas.{name}", f"must be an integer in [1, {MAX_RASTER_SIDE}], got {v!r}")
            object.__setattr__(self, name, int(v))
        pose = frozen_array("canvas.pose", self.pose, np.float64, (4, 4))
        rot = pose[:3, :3]
        if (not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0
                or not np.allclose(pose[3], [0, 0, 0, 1])):
            raise _invalid("canvas.pose", "must be a rigid transform (orthonormal rotation, last row 0 0 0 1)")
        object.__setattr__(self, "pose", pose)

    @property
    def pixels_per_m(self) -> float:
        return self.raster_width / self.width_m

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Canvas metres (y up) → raster pixel coordinates (x right, y down, pixel centres at +0.5)."""
        xy = np.asarray(xy, dtype=np.float64)
        sx = self.raster_width / self.width_m
        sy = self.raster_height / self.height_m
        return np.stack([xy[..., 0] * sx, (self.height_m - xy[..., 1]) * sy], axis=-1)

    def from_pixels(self, px: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_pixels`."""
        px = np.asarray(px, dtype=np.float64)
        sx = self.raster_width / self.width_m
        sy = self.raster_height / self.height_m
        return np.stack([px[..., 0] / sx, self.height_m - px[..., 1] / sy], axis=-1)


@dataclass(frozen=True)
class Paint:
    """One spray can: a name and its colour."""

    name: str
    rgb: tuple[float, float, float]

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise _invalid("paint.name", "must be a non-empty string")
        object.__setattr__(self, "rgb", _color(f"paint '{self.name}'.rgb", self.rgb))


@dataclass(frozen=True)
class Palette:
    """The cans a job may use; stroke ``paint`` indices point into ``paints``."""

    paints: tuple[Paint, ...]
    name: str = "custom"

    def __post_init__(self):
        paints = tuple(self.paints)
        if not paints:
            raise _invalid("palette.paints", "is empty")
        names = [p.name for p in paints]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise _invalid("palette.paints", f"repeats the name(s) {', '.join(dup)}")
        object.__setattr__(self, "paints", paints)

    def rgb_array(self) -> np.ndarray:
        return np.array([p.rgb for p in self.paints], dtype=np.float64)


@dataclass(frozen=True)
class Stroke:
    """One stroke in canvas metres.

    ``kind='bezier'``: ``points`` are the control points of a chain of cubic Bézier segments
    (3·k + 1 points for k segments, consecutive segments share an end point). ``kind='polyline'``:
    ``points`` are vertices joined by straight lines (one point is a dot). ``widths`` is the painted
    width at each point (m). ``color`` is the continuous sRGB colour the fit wants; ``paint`` is the
    palette index once quantised (then ``color`` equals that can's colour).
    """

    points: np.ndarray
    widths: np.ndarray
    color: tuple[float, float, float]
    kind: str = "bezier"
    opacity: float = 1.0
    paint: int | None = None

    def __post_init__(self):
        if self.kind not in STROKE_KINDS:
            raise _invalid("stroke.kind", f"must be one of {STROKE_KINDS}, got {self.kind!r}")
        pts = frozen_array("stroke.points", self.points, np.float64, (None, 2))
        n = len(pts)
        if self.kind == "bezier" and (n < 4 or (n - 1) % 3):
            raise _invalid("stroke.points", f"of a Bézier stroke must number 3·k+1 (k ≥ 1), got {n}")
        if n < 1:
            raise _invalid("stroke.points", "is empty")
        widths = frozen_array("stroke.widths", self.widths, np.float64, (n,))
        if np.any(widths <= 0):
            raise _invalid("stroke.widths", "must all be positive")
        op = float(self.opacity)
        if not 0 < op <= 1:
            raise _invalid("stroke.opacity", f"must be in (0, 1], got {self.opacity!r}")
        if self.paint is not None:
            if isinstance(self.paint, bool) or not isinstance(self.paint, (int, np.integer)) or self.paint < 0:
                raise _invalid("stroke.paint", f"must be a non-negative palette index, got {self.paint!r}")
            object.__setattr__(self, "paint", int(self.paint))
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "widths", widths)
        object.__setattr__(self, "color", _color("stroke.color", self.color))
        object.__setattr__(self, "opacity", op)

    def bezier_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Control points and widths as a cubic Bézier chain (straight lines become exact cubics)."""
        if self.kind == "bezier":
            return self.points, self.widths
        pts, w = self.points, self.widths
        if len(pts) == 1:
            return np.repeat(pts, 4, axis=0), np.repeat(w, 4)
        a, b = pts[:-1], pts[1:]
        wa, wb = w[:-1], w[1:]
        thirds = np.array([0.0, 1 / 3, 2 / 3])
        ctrl = a[:, None, :] + thirds[None, :, None] * (b - a)[:, None, :]
        cw = wa[:, None] + thirds[None, :] * (wb - wa)[:, None]
        ctrl = np.concatenate([ctrl.reshape(-1, 2), pts[-1:]], axis=0)
        cw = np.concatenate([cw.reshape(-1), w[-1:]])
        return ctrl, cw

    def sample(self, per_segment: int = 16) -> np.ndarray:
        """Points along the stroke's centreline (polylines: the vertices themselves)."""
        if self.kind == "polyline":
            return self.points
        t = np.linspace(0.0, 1.0, per_segment + 1)
        basis = np.stack([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t ** 2 * (1 - t), t ** 3], axis=1)
        k = (len(self.points) - 1) // 3
        segs = np.stack([self.points[3 * i:3 * i + 4] for i in range(k)])  # (k, 4, 2)
        pts = np.einsum("sj,kjd->ksd", basis, segs)
        return np.concatenate([pts[:, :-1].reshape(-1, 2), pts[-1, -1:]], axis=0)

    def length_m(self) -> float:
        pts = self.sample()
        return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


MAX_SLOTS = 24
"""No tool holds more cans than a palette has."""


@dataclass(frozen=True)
class Plan:
    """The painting order: ``order[i]`` is the index of the i-th stroke painted; ``reverse[i]`` says
    whether it is painted from its last point to its first. ``precedence`` holds the edges i → j
    (stroke i before stroke j) that every order keeping the picture respects, transitively reduced:
    the constraints the order was chosen under, which later steps and figures reuse (``None``: not
    known, as in a plan written by hand or by an older saypaint). With stations, ``visit[i]`` is the
    visit the i-th stroke painted belongs to (non-decreasing) and ``visits[v]`` the station visit v
    paints from; a station may be visited more than once where precedences cross between them.
    ``profile`` and ``overlap_tolerance`` are the render profile and the tolerance the picture was
    kept under (``None``: not known). With a tool of several slots, ``slot[i]`` is the slot the
    i-th stroke's can is sprayed from (``None``: a one-can tool); a stroke whose can is not the one
    last loaded into its slot is where that can is swapped in."""

    order: np.ndarray
    reverse: np.ndarray
    precedence: np.ndarray | None = None
    visit: np.ndarray | None = None
    visits: np.ndarray | None = None
    profile: str | None = None
    overlap_tolerance: float | None = None
    slot: np.ndarray | None = None

    def __post_init__(self):
        order = frozen_array("plan.order", self.order, np.int64, (None,))
        reverse = frozen_array("plan.reverse", self.reverse, np.bool_, (len(order),))
        object.__setattr__(self, "order", order)
        object.__setattr__(self, "reverse", reverse)
        if self.precedence is not None:
            edges = frozen_array("plan.precedence", np.reshape(self.precedence, (-1, 2)), np.int64, (None, 2))
            if len(edges) and (edges.min() < 0 or edges.max() >= len(order)):
                raise _invalid("plan.precedence", f"names a stroke outside 0–{len(order) - 1}")
            object.__setattr__(self, "precedence", edges)
        if (self.visit is None) != (self.visits is None):
            raise _invalid("plan.visit", "and plan.visits come together (both or neither)")
        if self.visit is not None:
            visit = frozen_array("plan.visit", self.visit, np.int64, (len(order),))
            visits = frozen_array("plan.visits", self.visits, np.int64, (None,))
            if len(visit) and (visit.min() < 0 or visit.max() >= len(visits) or np.any(np.diff(visit) < 0)):
                raise _invalid("plan.visit", f"must be non-decreasing visit numbers in 0–{len(visits) - 1}")
            if len(visits) and visits.min() < 0:
                raise _invalid("plan.visits", "names a negative station")
            object.__setattr__(self, "visit", visit)
            object.__setattr__(self, "visits", visits)
        if self.profile is not None and self.profile not in ("spray", "brush"):
            raise _invalid("plan.profile", f"must be spray or brush, got {self.profile!r}")
        if self.overlap_tolerance is not None:
            tol = float(self.overlap_tolerance)
            if not 0 <= tol < 1:
                raise _invalid("plan.overlap_tolerance", f"must be in [0, 1), got {self.overlap_tolerance!r}")
            object.__setattr__(self, "overlap_tolerance", tol)
        if self.slot is not None:
            slot = frozen_array("plan.slot", self.slot, np.int64, (len(order),))
            if len(slot) and (slot.min() < 0 or slot.max() >= MAX_SLOTS):
                raise _invalid("plan.slot", f"must be slot numbers in 0–{MAX_SLOTS - 1}")
            object.__setattr__(self, "slot", slot)


@dataclass(frozen=True)
class Stations:
    """Base poses an arm paints a canvas larger than its reach from. Station k stands with its base
    moved by ``offsets[k]`` (m, along the canvas's x and y) from where it paints the window
    [0, W] × [0, H] of the canvas (``window_m``); from there it paints the window moved by the same
    offset. ``layout`` says how they were chosen (rail: a row along the canvas's x; grid: rows and
    columns in the canvas plane, as a mobile base with a lift, or on a floor canvas; explicit).
    A move between stations takes ``settle_s`` plus the distance at ``speed_m_s``. A stroke may be
    painted from a station when its box, grown by ``margin_m`` for run-ups and travel, lies inside
    that station's window."""

    offsets: np.ndarray
    window_m: tuple[float, float]
    layout: str
    speed_m_s: float
    settle_s: float
    margin_m: float

    def __post_init__(self):
        offsets = frozen_array("stations.offsets", np.reshape(self.offsets, (-1, 2)), np.float64, (None, 2))
        if len(offsets) == 0:
            raise _invalid("stations.offsets", "is empty")
        object.__setattr__(self, "offsets", offsets)
        w = frozen_array("stations.window_m", self.window_m, np.float64, (2,))
        if np.any(w <= 0):
            raise _invalid("stations.window_m", f"must be two positive lengths, got {w.tolist()}")
        object.__setattr__(self, "window_m", (float(w[0]), float(w[1])))
        if self.layout not in ("rail", "grid", "explicit"):
            raise _invalid("stations.layout", f"must be rail, grid or explicit, got {self.layout!r}")
        object.__setattr__(self, "speed_m_s", _positive("stations.speed_m_s", self.speed_m_s))
        settle = float(self.settle_s)
        if not np.isfinite(settle) or settle < 0:
            raise _invalid("stations.settle_s", f"must be a non-negative number of seconds, got {self.settle_s!r}")
        object.__setattr__(self, "settle_s", settle)
        margin = float(self.margin_m)
        if not np.isfinite(margin) or margin < 0:
            raise _invalid("stations.margin_m", f"must be a non-negative length, got {self.margin_m!r}")
        object.__setattr__(self, "margin_m", margin)

    def move_s(self, a: int, b: int) -> float:
        """Seconds to move the base from station a to station b."""
        return 0.0 if a == b else self.settle_s + float(np.linalg.norm(self.offsets[b] - self.offsets[a])) / \
            self.speed_m_s


def _triple(where: str, value: Any) -> tuple[float, float, float]:
    arr = frozen_array(where, value, np.float64, (3,))
    if np.any(arr <= 0):
        raise _invalid(where, f"must be three positive numbers, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Motion:
    """What the robot can do with its cap and axes, in SI units: the motion model that ``order``
    weighs travel by, ``time`` flies, and ``sim`` and ``verify`` check against.

    The cap sprays a cone of full angle ``spray_angle_rad`` at a volume flow ``flow_m3_s``; at
    standoff d it paints a spot of diameter w = 2·d·tan(θ/2). The paint hides ``hiding`` of the
    layer below under a film of ``film_m``; no pass may lay more than ``max_film_m``. How a pass's
    speed sets its film, and its film its opacity, is ``saypaint.physics.spray``.
    """

    spray_angle_rad: float
    min_standoff_m: float
    max_standoff_m: float
    flow_m3_s: float
    film_m: float
    max_velocity: tuple[float, float, float]
    """Per axis x, y, z (m/s)."""
    max_acceleration: tuple[float, float, float]
    """Per axis x, y, z (m/s²)."""
    retract_m: float
    """Lift above the higher of two standoffs while travelling between strokes."""
    can_change_s: float
    """Time to swap the spray can, at rest at the safe standoff."""
    hiding: float
    """The paint: the fraction of the layer below that a film of ``film_m`` hides."""
    max_film_m: float
    """The thickest wet film one pass may lay before the paint sags and runs."""
    travel_acceleration_share: float
    """Of ``max_acceleration``, the share moves with the valve shut (travel, turns) use: gentler
    than painting, so an arm's joints follow them without slowing the strokes beside them."""
    slots: int
    """Cans the tool holds at once (1: one can, swapped from the rack at every change)."""
    slot_switch_s: float
    """Time to select another loaded slot, at rest at the safe standoff (a swap from the rack
    takes ``can_change_s``)."""

    @property
    def travel_acceleration(self) -> tuple[float, float, float]:
        """Per axis x, y, z (m/s²), with the valve shut."""
        return tuple(a * self.travel_acceleration_share for a in self.max_acceleration)

    def __post_init__(self):
        for name in ("spray_angle_rad", "min_standoff_m", "max_standoff_m", "flow_m3_s", "film_m"):
            object.__setattr__(self, name, _positive(f"motion.{name}", getattr(self, name)))
        if self.spray_angle_rad >= math.pi:
            raise _invalid("motion.spray_angle_rad", f"must be below π, got {self.spray_angle_rad!r}")
        if self.max_standoff_m <= self.min_standoff_m:
            raise _invalid("motion.max_standoff_m", "must exceed min_standoff_m")
        object.__setattr__(self, "max_velocity", _triple("motion.max_velocity", self.max_velocity))
        object.__setattr__(self, "max_acceleration", _triple("motion.max_acceleration", self.max_acceleration))
        h = float(self.hiding)
        if not 0 < h < 1:
            raise _invalid("motion.hiding", f"must be in (0, 1), got {self.hiding!r}")
        object.__setattr__(self, "hiding", h)
        object.__setattr__(self, "max_film_m", _positive("motion.max_film_m", self.max_film_m))
        share = _positive("motion.travel_acceleration_share", self.travel_acceleration_share)
        if share > 1:
            raise _invalid("motion.travel_acceleration_share", f"must be at most 1, got {share!r}")
        object.__setattr__(self, "travel_acceleration_share", share)
        slots = self.slots
        if isinstance(slots, bool) or not isinstance(slots, (int, np.integer)) or not 1 <= slots <= MAX_SLOTS:
            raise _invalid("motion.slots", f"must be a whole number of cans in 1–{MAX_SLOTS}, got {slots!r}")
        object.__setattr__(self, "slots", int(slots))
        for name in ("retract_m", "can_change_s", "slot_switch_s"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v < 0:
                raise _invalid(f"motion.{name}", f"must be a non-negative finite number, got {v!r}")
            object.__setattr__(self, name, v)

    def standoff(self, width):
        """The standoff (m) at which the cone paints ``width`` (m)."""
        from saypaint.physics.spray import standoff_for_width  # the spray model loads scipy: on first use
        return standoff_for_width(width, self.spray_angle_rad)

    def spot_width(self, standoff):
        """The width (m) the cone paints at ``standoff`` (m)."""
        from saypaint.physics.spray import spot_width
        return spot_width(standoff, self.spray_angle_rad)



CONTROLLER_NAMES = ("ur", "generic", "grbl", "marlin")
"""What runs the programs: a UR arm's controller (URScript), or a G-code controller family."""


@dataclass(frozen=True)
class Machine:
    """The robot that paints the job, chosen once by the ``machine`` step and read by every later
    one: the arm (a shipped name or a URDF file) and the joints it moves, the nozzle on its tool,
    the joint limits it is trusted with, and the controller that runs its programs with the axis
    limits that controller holds the nozzle to (the motion model's bounds unless set there)."""

    robot: str
    tool_frame: str
    """URDF frame the nozzle is mounted on ('': the robot's flange)."""
    keep_joints: tuple[str, ...]
    """Joints the IK moves (empty: all but gripper and finger joints)."""
    nozzle_offset_m: float | None
    """Nozzle tip distance along the tool frame's z axis (None: the robot's own)."""
    velocity_scale: float
    """Fraction of the URDF's joint velocity limits the arm may use."""
    acceleration_limit: float
    """Joint acceleration limit (rad/s²; URDFs carry none)."""
    controller: str
    axis_velocity: tuple[float, float, float]
    """Per axis x, y, z (m/s): the fastest the controller moves the nozzle."""
    axis_acceleration: tuple[float, float, float]
    """Per axis x, y, z (m/s²)."""
    planner_lines_s: float | None
    """Moves a second a G-code controller's planner keeps up with (None: not a G-code controller)."""
    spray_output: int
    """The digital output that opens the valve (UR)."""
    slot_output: int
    """The digital output that selects a tool's first slot; slot n uses the output n above it (UR)."""
    progress_register: int
    """The output integer register a UR program writes its sample index to before each pose, so
    the controller reports where a stopped job stopped (``resume --at``)."""
    can_capacity_m3: float
    """The paint one can sprays before it is empty (m³; a 400 mL aerosol)."""

    def __post_init__(self):
        if not isinstance(self.robot, str) or not self.robot.strip():
            raise _invalid("machine.robot", f"must name a robot, got {self.robot!r}")
        if not isinstance(self.tool_frame, str):
            raise _invalid("machine.tool_frame", f"must be a frame name, got {self.tool_frame!r}")
        if not all(isinstance(j, str) for j in self.keep_joints):
            raise _invalid("machine.keep_joints", "must be joint names")
        object.__setattr__(self, "keep_joints", tuple(self.keep_joints))
        if self.nozzle_offset_m is not None:
            v = float(self.nozzle_offset_m)
            if not 0 <= v <= 2:
                raise _invalid("machine.nozzle_offset_m", f"must be in [0, 2] m, got {self.nozzle_offset_m!r}")
            object.__setattr__(self, "nozzle_offset_m", v)
        scale = _positive("machine.velocity_scale", self.velocity_scale)
        if scale > 1:
            raise _invalid("machine.velocity_scale", f"must be at most 1, got {scale!r}")
        object.__setattr__(self, "velocity_scale", scale)
        object.__setattr__(self, "acceleration_limit", _positive("machine.acceleration_limit", self.acceleration_limit))
        if self.controller not in CONTROLLER_NAMES:
            raise _invalid("machine.controller",
                           f"must be one of {', '.join(CONTROLLER_NAMES)}, got {self.controller!r}")
        object.__setattr__(self, "axis_velocity", _triple("machine.axis_velocity", self.axis_velocity))
        object.__setattr__(self, "axis_acceleration", _triple("machine.axis_acceleration", self.axis_acceleration))
        if self.planner_lines_s is not None:
            object.__setattr__(self, "planner_lines_s", _positive("machine.planner_lines_s", self.planner_lines_s))
        if isinstance(self.spray_output, bool) or not isinstance(self.spray_output, (int, np.integer)) \
                or not 0 <= self.spray_output <= 15:
            raise _invalid("machine.spray_output", f"must be a digital output 0–15, got {self.spray_output!r}")
        object.__setattr__(self, "spray_output", int(self.spray_output))
        if isinstance(self.slot_output, bool) or not isinstance(self.slot_output, (int, np.integer)) \
                or not 0 <= self.slot_output <= 15:
            raise _invalid("machine.slot_output", f"must be a digital output 0–15, got {self.slot_output!r}")
        object.__setattr__(self, "slot_output", int(self.slot_output))
        if isinstance(self.progress_register, bool) or not isinstance(self.progress_register, (int, np.integer)) \
                or not 0 <= self.progress_register <= 47:
            raise _invalid("machine.progress_register",
                           f"must be an output integer register 0–47, got {self.progress_register!r}")
        object.__setattr__(self, "progress_register", int(self.progress_register))
        object.__setattr__(self, "can_capacity_m3", _positive("machine.can_capacity_m3", self.can_capacity_m3))

    @property
    def gcode(self) -> bool:
        """Whether a G-code controller runs the programs."""
        return self.controller != "ur"


@dataclass(frozen=True)
class Trajectory:
    """Time-stamped nozzle states sampled at the control rate.

    Samples are one control period apart, except where the nozzle stands still with the valve
    shut and nothing changes (a can change, a wait): the arm's pass keeps such a run as its first
    and last sample only (``hold_still``), so its time is not sampled at the paint rate.
    ``position[:, :2]`` is the nozzle's (x, y) on the canvas, ``position[:, 2]`` its standoff z (m);
    ``spray`` is whether paint is flowing (physical state: a program commands the valve
    ``valve_on_lead_s`` earlier and ``valve_off_lead_s`` earlier to get it); ``paint`` is the loaded
    can's palette index (-1 before the first can); ``stroke`` the stroke being painted (-1 in travel);
    ``path_grid_m`` the spacing of the centreline points the strokes were timed on (the duration's
    lower bound cuts them the same way); ``cusp_turns`` whether the nozzle turned at strokes' cusps
    with the valve shut (else it stopped there, spraying); ``bend_tolerance`` how far (a share of
    the width) bends too tight for the paint speed were rounded. ``base_offset`` (with stations) is
    where the arm's base stands at each sample, as its offset along the canvas's x and y
    (``Stations``): it changes only while the base moves between stations, with the valve shut.
    ``slot`` (with a tool of several slots) is the slot selected at each sample; ``paint`` is then
    the can in that slot. It changes only at rest, with the valve shut. ``can`` (where a can runs
    out) is which can of its colour is in use at each sample, counted from 0: where it changes and
    the paint does not, the robot stops and a full can of the same colour is swapped in.
    """

    t: np.ndarray
    position: np.ndarray
    spray: np.ndarray
    paint: np.ndarray
    rate_hz: float
    valve_on_lead_s: float
    valve_off_lead_s: float
    path_grid_m: float
    cusp_turns: bool
    bend_tolerance: float
    stroke: np.ndarray | None = None
    base_offset: np.ndarray | None = None
    slot: np.ndarray | None = None
    can: np.ndarray | None = None

    def __post_init__(self):
        t = frozen_array("trajectory.t", self.t, np.float64, (None,))
        n = len(t)
        if n and np.any(np.diff(t) <= 0):
            raise _invalid("trajectory.t", "must be strictly increasing")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "position", frozen_array("trajectory.position", self.position, np.float64, (n, 3)))
        object.__setattr__(self, "spray", frozen_array("trajectory.spray", self.spray, np.bool_, (n,)))
        object.__setattr__(self, "paint", frozen_array("trajectory.paint", self.paint, np.int64, (n,)))
        object.__setattr__(self, "rate_hz", _positive("trajectory.rate_hz", self.rate_hz))
        stroke = np.full(n, -1) if self.stroke is None else self.stroke
        object.__setattr__(self, "stroke", frozen_array("trajectory.stroke", stroke, np.int64, (n,)))
        for name in ("valve_on_lead_s", "valve_off_lead_s"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v < 0:
                raise _invalid(f"trajectory.{name}", f"must be a non-negative number of seconds, got {v!r}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "path_grid_m", _positive("trajectory.path_grid_m", self.path_grid_m))
        if not isinstance(self.cusp_turns, (bool, np.bool_)):
            raise _invalid("trajectory.cusp_turns", f"must be true or false, got {self.cusp_turns!r}")
        object.__setattr__(self, "cusp_turns", bool(self.cusp_turns))
        bend = float(self.bend_tolerance)
        if not 0 <= bend <= 1:
            raise _invalid("trajectory.bend_tolerance", f"must be in [0, 1], got {self.bend_tolerance!r}")
        object.__setattr__(self, "bend_tolerance", bend)
        if self.base_offset is not None:
            object.__setattr__(self, "base_offset",
                               frozen_array("trajectory.base_offset", self.base_offset, np.float64, (n, 2)))
        if self.slot is not None:
            slot = frozen_array("trajectory.slot", self.slot, np.int64, (n,))
            if n and (slot.min() < 0 or slot.max() >= MAX_SLOTS):
                raise _invalid("trajectory.slot", f"must be slot numbers in 0–{MAX_SLOTS - 1}")
            object.__setattr__(self, "slot", slot)
        if self.can is not None:
            can = frozen_array("trajectory.can", self.can, np.int64, (n,))
            if n and can.min() < 0:
                raise _invalid("trajectory.can", "must be can numbers ≥ 0")
            object.__setattr__(self, "can", can)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


@dataclass(frozen=True)
class LinkMesh:
    """One visual mesh of a link, as glTF-binary (Y-up), at its pose in the link's frame."""

    link: str
    glb: bytes
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]

    def __post_init__(self):
        if not isinstance(self.glb, bytes) or not self.glb.startswith(b"glTF"):
            raise _invalid(f"joint_trajectory.meshes[{self.link}]", "is not glTF-binary")
        for name in ("xyz", "rpy"):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise _invalid(f"joint_trajectory.meshes[{self.link}].{name}", "must be three finite numbers")
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class JointTrajectory:
    """Joint-space motion of an arm: positions (rad or m), velocities and accelerations per sample."""

    robot: str
    joint_names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    urdf: str = ""
    meshes: tuple[LinkMesh, ...] = ()
    """A user URDF's visual meshes, carried so the job file shows the arm with no mesh files beside
    it (the robots saypaint ships are drawn from example-robot-data instead)."""

    def __post_init__(self):
        names = tuple(str(n) for n in self.joint_names)
        if not names:
            raise _invalid("joint_trajectory.joint_names", "is empty")
        t = frozen_array("joint_trajectory.t", self.t, np.float64, (None,))
        if len(t) and np.any(np.diff(t) <= 0):
            raise _invalid("joint_trajectory.t", "must be strictly increasing")
        shape = (len(t), len(names))
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "meshes", tuple(self.meshes))
        for name in ("q", "qd", "qdd"):
            object.__setattr__(self, name, frozen_array(f"joint_trajectory.{name}", getattr(self, name),
                                                        np.float64, shape))


@dataclass(frozen=True)
class PassRecord:
    """What one pass did: its name, full configuration, wall time and the messages it logged."""

    name: str
    config: Mapping[str, Any]
    wall_s: float = 0.0
    messages: tuple[tuple[str, str], ...] = ()
    """(level, text) pairs; levels are debug, info, warning, error."""


@dataclass(frozen=True)
class InputRecord:
    path: str
    sha256: str
    kind: str
    left_out: Mapping[str, int] = field(default_factory=dict)
    """What of the input could not be painted as given, counted by cause (``svg``'s causes)."""


@dataclass(frozen=True)
class Provenance:
    """Where a job came from: inputs, seed, every pass that ran and the package versions used."""

    inputs: tuple[InputRecord, ...] = ()
    seed: int = 0
    passes: tuple[PassRecord, ...] = ()
    versions: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Job:
    """Everything known about one painting job; passes add to it stage by stage."""

    canvas: Canvas
    strokes: tuple[Stroke, ...] = ()
    palette: Palette | None = None
    motion: Motion | None = None
    plan: Plan | None = None
    trajectory: Trajectory | None = None
    joint_trajectory: JointTrajectory | None = None
    target: np.ndarray | None = None
    """Target raster, uint8 H×W×3 at the canvas's raster resolution."""
    prompt: str | None = None
    provenance: Provenance = field(default_factory=Provenance)
    schema_version: int = SCHEMA_VERSION
    stations: Stations | None = None
    """Where an arm's base stands to paint a canvas beyond its reach (None: one base pose)."""
    machine: Machine | None = None
    """The robot that paints it (None: not chosen yet; later steps then take the default machine)."""

    def __post_init__(self):
        if self.schema_version != SCHEMA_VERSION:
            raise SaypaintError(f"job schema version {self.schema_version} is not supported "
                                f"(this saypaint reads version {SCHEMA_VERSION})",
                                "re-create the job with this version of saypaint")
        object.__setattr__(self, "strokes", tuple(self.strokes))
        if self.target is not None:
            shape = (self.canvas.raster_height, self.canvas.raster_width, 3)
            object.__setattr__(self, "target", frozen_array("target", self.target, np.uint8, shape))
        if self.prompt is not None and not self.prompt.strip():
            raise _invalid("prompt", "is empty")
        if self.palette is not None:
            n = len(self.palette.paints)
            for i, s in enumerate(self.strokes):
                if s.paint is not None and s.paint >= n:
                    raise _invalid(f"strokes[{i}].paint", f"is {s.paint} but the palette has {n} paints")
        elif any(s.paint is not None for s in self.strokes):
            raise _invalid("strokes", "have paint indices but the job has no palette")
        if self.plan is not None:
            n = len(self.strokes)
            if sorted(self.plan.order.tolist()) != list(range(n)):
                raise _invalid("plan.order", f"is not a permutation of the job's {n} strokes")
            if self.plan.precedence is not None and not respects(self.plan.order, self.plan.precedence):
                raise _invalid("plan.order", "breaks the plan's own precedences")
            if self.plan.visits is not None:
                if self.stations is None:
                    raise _invalid("plan.visits", "name stations but the job has none")
                if len(self.plan.visits) and self.plan.visits.max() >= len(self.stations.offsets):
                    raise _invalid("plan.visits", f"name a station outside 0–{len(self.stations.offsets) - 1}")
        if self.trajectory is not None and self.trajectory.base_offset is not None and self.stations is None:
            raise _invalid("trajectory.base_offset", "moves the base but the job has no stations")

    def facets(self) -> frozenset[str]:
        """Names of what this job holds; passes declare the facets they require and provide."""
        have = {"canvas"}
        if self.strokes:
            have.add("strokes")
            if all(s.paint is not None for s in self.strokes):
                have.add("paints")
        for name in ("palette", "motion", "plan", "trajectory", "joint_trajectory", "target", "prompt", "stations",
                     "machine"):
            if getattr(self, name) is not None:
                have.add(name)
        return frozenset(have)

    def replace(self, **changes: Any) -> Job:
        return dataclasses.replace(self, **changes)


def respects(order: np.ndarray, edges: np.ndarray) -> bool:
    """Whether ``order`` paints every edge's first stroke before its second."""
    if len(edges) == 0:
        return True
    rank = np.empty(len(order), dtype=np.int64)
    rank[np.asarray(order)] = np.arange(len(order))
    return bool(np.all(rank[edges[:, 0]] < rank[edges[:, 1]]))
