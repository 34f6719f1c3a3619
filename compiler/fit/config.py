"""``vectorize``'s and ``touchup``'s options, apart from the fitting code so that listing them imports no torch."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from saypaint.calibrations import CALIBRATION_HELP
from saypaint.errors import SaypaintError
from saypaint.options import check_range, option
from saypaint.palettes import check_palette_option

CAN_RUNS_HELP = ("with a palette: how often the painting may come back to a can, each return a can change: N "
                 "(each can's strokes in at most N runs of the order; fewer: a shorter job, a coarser picture) or "
                 "free (strokes layered as the fit likes)")


def can_runs_budget(text: str, step: str) -> int | None:
    """A ``can_runs`` option as the fit takes it: a number of runs ≥ 1, or None (free)."""
    if text == "free":
        return None
    try:
        runs = int(text)
    except ValueError:
        runs = 0
    if runs < 1:
        raise SaypaintError(f"option 'can_runs' is {text!r}",
                            f"give free or a whole number of runs per can ≥ 1, e.g. --set {step}.can_runs=1")
    return runs


BEZIER_ITERATIONS = 150
"""The report's Stage II-B: 150 Adam steps."""
GAUSSIAN_ITERATIONS = 80
"""The report's Stage II-A: 80 SGD steps."""
REPORT_LR_POINTS, REPORT_LR_WIDTHS, REPORT_LR_COLORS = 1.0, 0.1, 0.01
"""The report's (and CLIPDraw's) Adam learning rates for points, widths and colours."""


@dataclass(frozen=True)
class VectorizeConfig:
    method: Literal["bezier", "gaussian"] = option(
        "bezier", "bezier: Bézier strokes fitted through the renderer; gaussian: the report's SLIC regions + "
        "Gaussian trajectories")
    strokes: int = option(256, "bezier: number of strokes to fit")
    iterations: int | None = option(None, f"optimisation steps (default: {BEZIER_ITERATIONS} for bezier, "
                                          f"{GAUSSIAN_ITERATIONS} for gaussian)")
    segments: int = option(2, "cubic segments per stroke (random init: up to this many)")
    init: Literal["image", "random"] = option("image", "image: placed where the error is largest, along "
                                              "image structure; random: diffvg painterly style")
    lr_points: float = option(2.0, "Adam learning rate for control points (pixels)")
    lr_widths: float = option(0.2, "Adam learning rate for widths (pixels)")
    lr_colors: float = option(0.01, "Adam learning rate for colours and opacity")
    min_width_m: float = option(0.008, "narrowest stroke (m)")
    max_width_m: float = option(0.04, "widest stroke (m)")
    width_per_point: bool = option(False, "fit a width at every control point instead of one per stroke")
    learn_opacity: bool = option(True, "fit each stroke's opacity (else opaque)")
    curl_weight: float = option(0.003, "weight of the penalty on curves tighter than the stroke's paint speed lets "
                                "the axes follow (radius < v²/a): the nozzle turns there, valve shut, or slows and "
                                "lays extra paint")
    smooth_joins: bool = option(False, "keep a stroke's direction continuous where its segments join: the nozzle "
                                "must stop at a kink, which lays extra paint there")
    can_runs: str = option("2", "bezier " + CAN_RUNS_HELP)
    layer_from: float = option(0.4, "bezier with can_runs: share of the steps fitted before the strokes are first "
                                    "kept in can layers (0: layered from the start)")
    coarse_share: float = option(0.0, "bezier: share of the steps fitted first at half the resolution, where a step "
                                      "costs about a third: the strokes find their places and cans there, the "
                                      "rest sharpen them at full resolution (0: every step at full; the last is always "
                                      "at full)")
    profile: Literal["spray", "brush"] = option("spray", "stroke cross-section the fit renders with")
    edge_weight: float = option(0.0, "weight of the edge-aware term (Sobel gradients at 2 scales) added to MSE")
    samples: int = option(16, "line pieces per Bézier segment in the renderer")
    renderer: Literal["saypaint", "diffvg"] = option("saypaint", "differentiable renderer (diffvg needs pydiffvg)")
    palette: str = option("default-24", "cans the fit is constrained to (shipped name or .gpl/.json file), "
                          "or 'free' for unconstrained colours")
    calibration: str = option("", CALIBRATION_HELP)
    regions: int = option(50, "gaussian: SLIC regions K (the report suggests 20–70)")
    points: int = option(8, "gaussian: Gaussians per region trajectory N")
    adaptive_points: bool = option(False, "gaussian: N per region from its area and boundary raggedness")
    min_points: int = option(4, "gaussian: fewest points per region with adaptive_points")
    max_points: int = option(32, "gaussian: most points per region with adaptive_points")
    circle_radius_px: float = option(10.0, "gaussian: radius r of the initial circle (fit pixels)")
    sigma_c: float = option(2.0, "gaussian: c in the initial σ_i = c + i/N (fit pixels)")
    alpha: float = option(10.0, "gaussian: weight α of the region-mask term")
    beta: float = option(0.05, "gaussian: weight β of the trajectory-length term")
    lr_xy: float = option(100.0, "gaussian: SGD learning rate for the Gaussians' means")
    lr_sigma: float = option(0.004, "gaussian: SGD learning rate for σ")
    fit_resolution: int = option(128, "gaussian: width in pixels the regions are fitted at")
    compactness: float = option(10.0, "gaussian: SLIC compactness (higher: squarer regions)")
    skip_background: bool = option(True, "gaussian: paint no stroke for regions of the canvas colour")
    tile_px: int = option(0, "bezier: fit a target larger than this many pixels as tiles of about this size, "
                             "each on its own, and stitch them (0: one fit)")
    tile_halo_px: int = option(0, "bezier: pixels around each tile it fits too (0: half a stroke's length and the "
                                  "widest width)")
    executor: Literal["serial", "local", "ray"] = option("serial", "where tiles are fitted: here, in local worker "
                                                                   "processes, or as Ray tasks", where=True)
    workers: int = option(0, "local processes or Ray CPUs for the tiles (0: one per core)", where=True)
    ray_address: str = option("", "a Ray cluster to join for the tiles (empty: start one here)", where=True)

    def __post_init__(self):
        check_range("strokes", self.strokes, 1, 100_000)
        if self.iterations is not None:
            check_range("iterations", self.iterations, 0, 1_000_000)
        check_range("segments", self.segments, 1, 16)
        check_range("samples", self.samples, 2, 128)
        check_range("min_width_m", self.min_width_m, 0, None, lo_open=True)
        check_range("edge_weight", self.edge_weight, 0, None)
        check_range("curl_weight", self.curl_weight, 0, None)
        check_range("layer_from", self.layer_from, 0, 1)
        check_range("coarse_share", self.coarse_share, 0, 1)
        check_range("regions", self.regions, 1, 10_000)
        check_range("points", self.points, 2, 1024)
        check_range("fit_resolution", self.fit_resolution, 8, 4096)
        if self.tile_px:
            check_range("tile_px", self.tile_px, 16, 100_000)
        check_range("tile_halo_px", self.tile_halo_px, 0, 10_000)
        check_range("workers", self.workers, 0, 1024)
        if self.ray_address and self.executor != "ray":
            raise SaypaintError("a Ray address is given but the executor is not ray",
                                "add --executor ray (or --set vectorize.executor=ray)")
        check_palette_option(self.palette)
        self.fit_can_runs()
        if self.min_points > self.max_points or self.min_points < 2:
            raise SaypaintError(f"min_points ({self.min_points}) must be ≥ 2 and ≤ max_points ({self.max_points})",
                                "set 2 ≤ min_points ≤ max_points")
        if self.max_width_m < self.min_width_m:
            raise SaypaintError(f"max_width_m ({self.max_width_m}) is below min_width_m ({self.min_width_m})",
                                "set max_width_m ≥ min_width_m")

    def fit_can_runs(self) -> int | None:
        """``can_runs`` as the fit takes it: a number of runs, or None (free)."""
        return can_runs_budget(self.can_runs, "vectorize")

    def fit_iterations(self) -> int:
        """The steps the chosen method takes."""
        if self.iterations is not None:
            return self.iterations
        return GAUSSIAN_ITERATIONS if self.method == "gaussian" else BEZIER_ITERATIONS


@dataclass(frozen=True)
class TouchupConfig:
    photos: str = option("", "comma-separated photos of the painted canvas, its four markers in view")
    bare: str = option("", "comma-separated photos of the canvas before it was painted, from the same place under "
                           "the same light (its light is measured there; default: on the canvas the job leaves bare)")
    strokes: int = option(64, "most extra strokes")
    iterations: int = option(400, "optimisation steps")
    segments: int = option(4, "cubic segments per extra stroke")
    starts: int = option(3, "fits from different starts, the best kept (a few strokes' fit varies with its start)")
    start_length: float = option(0.36, "each extra stroke's length at the start, as a share of the canvas's mean "
                                       "side: long strokes carry a broad correction")
    can_runs: str = option(VectorizeConfig.can_runs, CAN_RUNS_HELP)
    min_width_m: float = option(0.008, "narrowest extra stroke (m)")
    max_width_m: float = option(0.08, "widest extra stroke (m): wider than a fit from a bare canvas, since a "
                                      "touch-up corrects broad areas (a cap mis-set paints a whole picture light) "
                                      "as well as edges")

    def __post_init__(self):
        check_range("strokes", self.strokes, 1, 10_000)
        check_range("iterations", self.iterations, 1, 100_000)
        check_range("segments", self.segments, 1, 16)
        check_range("start_length", self.start_length, 0, 4, lo_open=True)
        check_range("starts", self.starts, 1, 100)
        check_range("min_width_m", self.min_width_m, 0, None, lo_open=True)
        can_runs_budget(self.can_runs, "touchup")
        if self.max_width_m < self.min_width_m:
            raise SaypaintError(f"max_width_m ({self.max_width_m}) is below min_width_m ({self.min_width_m})",
                                "set max_width_m ≥ min_width_m")
