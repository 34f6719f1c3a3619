"""The options of ``retrieve`` and ``draw``, and the CLIP options they share (``--clip-model``,
``--clip-pretrained``, ``--clip-checkpoint``, ``--clip-dir`` on the command line). Kept apart from the CLIP code
so that listing the steps imports no torch."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from saypaint.calibrations import CALIBRATION_HELP
from saypaint.compiler.fit.config import (
    CAN_RUNS_HELP,
    REPORT_LR_COLORS,
    REPORT_LR_POINTS,
    REPORT_LR_WIDTHS,
    VectorizeConfig,
    can_runs_budget,
)
from saypaint.errors import SaypaintError
from saypaint.options import check_range, option
from saypaint.palettes import check_palette_option

if TYPE_CHECKING:
    from saypaint.compiler.clip.model import Clip

DEFAULT_MODEL = "ViT-B-32"
DEFAULT_PRETRAINED = "laion2b_s34b_b79k"


@dataclass(frozen=True)
class ClipOptions:
    clip_model: str = option(DEFAULT_MODEL, "open_clip architecture (e.g. ViT-B-32) or a .json model config")
    clip_pretrained: str = option(DEFAULT_PRETRAINED, "open_clip pretrained tag, looked up in the Hugging Face cache")
    clip_checkpoint: str = option("", "local CLIP weights (.pt or .safetensors state dict); overrides the tag")
    clip_dir: str = option("", "a model folder from finetune-clip (open_clip_config.json and "
                               "open_clip_model.safetensors); overrides the three above")

    def clip(self, device: str) -> Clip:
        from saypaint.compiler.clip.model import load_clip, model_dir_files
        if self.clip_dir:
            config, weights = model_dir_files(self.clip_dir)
            return load_clip(str(config), checkpoint=str(weights), device=device)
        return load_clip(self.clip_model, self.clip_pretrained, self.clip_checkpoint, device)


@dataclass(frozen=True)
class RetrieveConfig(ClipOptions):
    images: str = option("", "folder of candidate pictures (required)")
    k: int = option(9, "how many candidates to report (the report showed 9)")
    cache_dir: str = option("", "embedding cache folder (default ~/.cache/saypaint/clip-embeddings)")

    def __post_init__(self):
        check_range("k", self.k, 1, 1000)


@dataclass(frozen=True)
class DrawConfig(ClipOptions):
    strokes: int = option(256, "number of strokes")
    iterations: int = option(200, "optimisation steps (CLIPDraw ran 1000)")
    segments: int = option(3, "up to this many cubic segments per stroke")
    augmentations: int = option(4, "augmented copies per step")
    negative: tuple[str, ...] = option((), "negative prompts, comma-separated")
    negative_weight: float = option(0.3, "weight of the negative prompts' similarity")
    lr_points: float = option(REPORT_LR_POINTS, "Adam rate for points, annealed by a cosine to a tenth")
    lr_widths: float = option(REPORT_LR_WIDTHS, "Adam rate for widths")
    lr_colors: float = option(REPORT_LR_COLORS, "Adam rate for colours")
    min_width_m: float = option(0.008, "narrowest stroke (m)")
    max_width_m: float = option(0.04, "widest stroke (m)")
    background: Literal["canvas", "auto"] = option("canvas", "auto: the swatch (or can) CLIP finds best suited")
    init: Literal["random", "target"] = option("random", "random, or from the job's target picture")
    restarts: int = option(1, "random restarts R")
    restart_iterations: int = option(30, "steps every restart runs before the best are kept")
    keep: int = option(1, "restarts kept and continued")
    executor: Literal["serial", "local", "ray"] = option("serial", "where the restarts' first steps run: here, in "
                                                         "local worker processes or as Ray tasks (same result)",
                                                         where=True)
    workers: int = option(0, "local processes or Ray CPUs for the restarts (0: one per core)", where=True)
    ray_address: str = option("", "a Ray cluster to join for the restarts (empty: start one here)", where=True)
    palette: str = option("default-24", "cans the colours are tied to (name or file), or 'free'")
    calibration: str = option("", CALIBRATION_HELP)
    can_runs: str = option(VectorizeConfig.can_runs, CAN_RUNS_HELP)
    profile: Literal["spray", "brush"] = option("spray", "stroke cross-section")
    report_every: int = option(10, "steps between progress-bar similarity updates (each one syncs)")

    def __post_init__(self):
        check_range("strokes", self.strokes, 1, 100_000)
        check_range("iterations", self.iterations, 0, 1_000_000)
        check_range("segments", self.segments, 1, 16)
        check_range("augmentations", self.augmentations, 1, 64)
        check_range("restarts", self.restarts, 1, 64)
        check_range("keep", self.keep, 1, self.restarts)
        can_runs_budget(self.can_runs, "draw")
        check_range("workers", self.workers, 0, 1024)
        if self.ray_address and self.executor != "ray":
            raise SaypaintError("a Ray address is given but the executor is not ray",
                                "add --executor ray (or --set draw.executor=ray)")
        check_range("report_every", self.report_every, 1, 1_000_000)
        if self.max_width_m < self.min_width_m:
            raise SaypaintError("max_width_m is below min_width_m", "set max_width_m ≥ min_width_m")
        check_palette_option(self.palette)
