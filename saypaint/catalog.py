"""The catalog: everything saypaint can run or derive, by name → ``"module:attr"``.

Nothing here imports a step: a module is imported the first time one of its entries is used, so
listing the steps (``saypaint passes``) or starting the CLI costs no heavy import. Four kinds of
entry share the table's shape:

* steps — front ends (a file → a new job), passes (job → job) and back ends (job → job and program
  files), with the job facets they require and provide and, for front ends, the file suffixes;
* topics — ``fn(job) -> [Topic | Attachment]``: job-file channels derived from the job itself;
* figures — ``fn(job) -> dict``: what ``saypaint inspect`` prints beyond the job's own counts;
* invariants — ``check(before, after) -> [problems]``, run with ``--check`` after the named step
  (``None``: after every step).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".webp", ".bmp", ".tif", ".tiff")


@dataclass(frozen=True)
class StepEntry:
    kind: str
    """frontend, pass or backend (``passes.STEP_KINDS``)."""
    function: str
    config: str
    requires: tuple[str, ...] = ()
    provides: tuple[str, ...] = ()
    suffixes: tuple[str, ...] = ()
    summary: str = ""
    """One line for listings (the function's docstring starts with the same line)."""


_C = "saypaint.compiler"
_B = "saypaint.backends"

STEPS: dict[str, StepEntry] = {
    "svg": StepEntry(
        "frontend", f"{_C}.frontends.svg:svg_frontend", f"{_C}.frontends.svg:SvgOptions",
        provides=("strokes",), suffixes=(".svg",),
        summary="SVG drawing → strokes: what a viewer sees of it, painted as lines, hatches and lettering."),
    "image": StepEntry(
        "frontend", f"{_C}.frontends.image:image_frontend", f"{_C}.frontends.image:ImageOptions",
        provides=("target",), suffixes=IMAGE_SUFFIXES,
        summary="Picture → target raster, resized (anti-aliased) to the canvas raster resolution."),
    "prompt": StepEntry(
        "frontend", f"{_C}.frontends.prompt:prompt_frontend", f"{_C}.frontends.prompt:PromptOptions",
        provides=("prompt",), suffixes=(".txt",),
        summary="Text file → the prompt sentence (whitespace normalised) on a canvas, square by default."),
    "machine": StepEntry(
        "pass", "saypaint.robot.machine:machine_pass", "saypaint.robot.machine:MachineConfig",
        provides=("machine",),
        summary="Choose the robot: arm, tool, trusted joint limits, and the controller that runs its programs."),
    "motion": StepEntry(
        "pass", f"{_C}.time.motion:motion_pass", f"{_C}.time.motion:MotionConfig",
        provides=("motion",),
        summary="Set the job's motion model: cap, film, standoffs, axis bounds, lift, can changes, the tool's slots."),
    "retrieve": StepEntry(
        "pass", f"{_C}.clip.retrieve:retrieve_pass", f"{_C}.clip.config:RetrieveConfig",
        requires=("prompt",), provides=("target",),
        summary="Prompt → target raster: the folder's picture CLIP ranks best for the prompt."),
    "draw": StepEntry(
        "pass", f"{_C}.clip.draw:draw_pass", f"{_C}.clip.config:DrawConfig",
        requires=("prompt", "motion"), provides=("strokes",),
        summary="Prompt → strokes: maximise CLIP similarity of augmented renders to the prompt (CLIPDraw)."),
    "vectorize": StepEntry(
        "pass", f"{_C}.fit.vectorize:vectorize", f"{_C}.fit.config:VectorizeConfig",
        requires=("target", "motion"), provides=("strokes",),
        summary="Target raster → strokes: Bézier strokes fitted through the renderer, or the report's Gaussian "
                "regions."),
    "palette": StepEntry(
        "pass", f"{_C}.palette.assign:palette_pass", f"{_C}.palette.assign:PaletteConfig",
        requires=("strokes",), provides=("palette", "paints"),
        summary="Give every stroke a spray can: fixed cans, cans selected from a catalogue, or designed colours."),
    "testsheet": StepEntry(
        "pass", f"{_C}.frontends.testsheet:testsheet_pass", f"{_C}.frontends.testsheet:TestsheetConfig",
        requires=("palette", "motion"), provides=("strokes",),
        summary="The calibration sheet's strokes for the job's cans, cap and motion model, on its own canvas."),
    "touchup": StepEntry(
        "pass", f"{_C}.fit.touchup:touchup_pass", f"{_C}.fit.config:TouchupConfig",
        requires=("target", "palette", "motion", "trajectory"), provides=("strokes",),
        summary="Extra strokes, in the job's cans, fitted over a photo of its painted canvas towards its target."),
    "stations": StepEntry(
        "pass", f"{_C}.stations.plan:stations_pass", f"{_C}.stations.plan:StationsConfig",
        requires=("strokes", "motion"), provides=("stations",),
        summary="Base poses that put every stroke wholly inside one station's reach (none by default)."),
    "order": StepEntry(
        "pass", f"{_C}.order.plan:order_pass", f"{_C}.order.plan:OrderConfig",
        requires=("strokes", "motion"), provides=("plan",),
        summary="Painting order and directions minimising travel and can changes, keeping the picture identical."),
    "time": StepEntry(
        "pass", f"{_C}.time.trajectory:time_pass", f"{_C}.time.trajectory:TimeConfig",
        requires=("plan", "motion"), provides=("trajectory",),
        summary="Plan → nozzle trajectory: standoff from width, TOPPRA under paint-speed and axis bounds, travel "
                "moves."),
    "arm": StepEntry(
        "backend", f"{_B}.arm:arm_backend", f"{_B}.arm:ArmConfig",
        requires=("trajectory",), provides=("joint_trajectory",),
        summary="Solve the trajectory onto a URDF arm (Pinocchio IK), check joint limits, write JSON/CSV/URScript."),
    "cable": StepEntry(
        "backend", f"{_B}.cable:cable_backend", f"{_B}.cable:CableConfig",
        requires=("trajectory",),
        summary="Four-cable planar robot: cable lengths over time, and x, y, spray, colour arrays."),
    "gcode": StepEntry(
        "backend", f"{_B}.gcode:gcode_backend", f"{_B}.gcode:GcodeConfig",
        requires=("trajectory",),
        summary="XYZ gantry / plotter G-code (generic, GRBL, Marlin): G1 moves within a tolerance, feeds from the "
                "timing."),
    "plotter": StepEntry(
        "backend", f"{_B}.plotter_svg:plotter_backend", f"{_B}.plotter_svg:PlotterConfig",
        requires=("plan", "palette"),
        summary="The planned strokes as SVG, one Inkscape layer per can, in painting order (for plotters and "
                "vpype)."),
    "ros2": StepEntry(
        "backend", f"{_B}.ros2_bag:ros2_backend", f"{_B}.ros2_bag:Ros2Config",
        requires=("trajectory", "joint_trajectory"),
        summary="ROS 2 bag (MCAP, CDR): joint trajectories for ros2_control, joint states, spray and can events, "
                "TF, URDF."),
    "sim": StepEntry(
        "backend", f"{_B}.sim:sim_backend", f"{_B}.sim:SimConfig",
        requires=("trajectory", "motion"),
        summary="Replay the trajectory with a spray deposition model: painting, film map, time-lapse, MSE."),
}

BACKEND_ALIASES: dict[str, str] = {"svg": "plotter"}
"""Back-end names that mean another back end (``--backend svg``: the SVG front end has the name)."""

TOPICS: dict[str, str] = {
    "log": "saypaint.job.channels:log_topics",
    "frames": "saypaint.job.channels:frame_topics",
    "images": "saypaint.job.channels:image_topics",
    "strokes": "saypaint.job.channels:stroke_topics",
    "robot": "saypaint.job.channels:robot_topics",
    "nozzle": "saypaint.job.channels:nozzle_topics",
    "meshes": "saypaint.robot.meshes:mesh_topics",
}

FIGURES: dict[str, str] = {
    "plan": f"{_C}.analysis.figures:plan_figures",
    "duration": f"{_C}.analysis.duration:time_figures",
    "routes": f"{_C}.analysis.routes:route_figures",
    "paint_use": f"{_C}.time.paint_use:paint_use_figures",
}

INVARIANTS: dict[str, tuple[str | None, str]] = {
    "strokes_on_canvas": (None, "saypaint.job.invariants:strokes_on_canvas"),
    "paints_match_palette": (None, "saypaint.job.invariants:paints_match_palette"),
    "trajectory_spray_matches_paint": (None, "saypaint.job.invariants:trajectory_spray_matches_paint"),
    "passes_do_not_drop_facets": (None, "saypaint.job.invariants:passes_do_not_drop_facets"),
    "order_keeps_the_picture": ("order", f"{_C}.order.plan:order_keeps_the_picture"),
}


def load(ref: str) -> Any:
    """The object a ``"module:attr"`` reference names, importing its module on first use."""
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)
