"""Prompt front end: a UTF-8 text file's sentence, stored in the job for the CLIP stages."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from saypaint.compiler.frontends.canvas import CanvasOptions, make_canvas, provenance_for, read_input
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job
from saypaint.options import option
from saypaint.passes import PassContext


def read_prompt(data: bytes, name: str) -> str:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise SaypaintError(f"{name} is not UTF-8 text (byte {exc.start} is invalid)",
                            "save the prompt file as UTF-8") from None
    prompt = " ".join(text.split())
    if not prompt:
        raise SaypaintError(f"{name} is empty", "write the sentence to paint into the file")
    return prompt


@dataclass(frozen=True)
class PromptOptions(CanvasOptions):
    raster: int = option(224, "raster width in pixels (CLIP sees 224×224)")
    height_m: float = option(0.0, "canvas height in metres; 0 makes the canvas square")


def prompt_frontend(path: Path, cfg: PromptOptions, ctx: PassContext) -> Job:
    """Text file → the prompt sentence (whitespace normalised) on a canvas, square by default."""
    data = read_input(path)
    prompt = read_prompt(data, path.name)
    ctx.log(f"prompt: {prompt}")
    return Job(canvas=make_canvas(cfg, 1.0), prompt=prompt, provenance=provenance_for(path, data, "prompt"))
