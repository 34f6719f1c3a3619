"""A synthetic caption set saypaint can draw itself: coloured shapes and figures on coloured grounds
under a sky, each picture with several Flickr30k-style captions. A CLIP trained on it from scratch
knows these words (colours, shapes, grounds, skies, a sun, left and right), so the prompt path can
run end to end on a machine without downloaded weights.
"""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from saypaint.compiler.clip.training_config import CaptionSetConfig
from saypaint.errors import SaypaintError

COLOURS = {"red": (220, 30, 30), "blue": (30, 60, 220), "green": (30, 170, 40), "yellow": (245, 215, 30),
           "purple": (140, 40, 170), "orange": (250, 130, 20), "black": (15, 15, 15), "white": (250, 250, 250),
           "pink": (250, 140, 190)}
SKIES = {"blue sky": (120, 185, 240), "grey sky": (150, 150, 158), "orange sunset sky": (245, 165, 95),
         "dark night sky": (20, 25, 65)}
GROUNDS = {"green grass": (60, 150, 50), "yellow sand": (225, 200, 120), "white snow": (240, 242, 248),
           "blue sea": (35, 85, 185)}
SHAPES = ("circle", "square", "triangle", "person")
SUPERSAMPLE = 4


@dataclass(frozen=True)
class Thing:
    colour: str
    shape: str
    x: float       # centre, 0 (left) … 1 (right)
    in_sky: bool


@dataclass(frozen=True)
class Scene:
    sky: str
    ground: str
    horizon: float  # from the top, 0 … 1
    sun: str        # "", "left" or "right"
    things: tuple[Thing, ...]

    @property
    def light(self) -> str:
        return "moon" if self.sky == "dark night sky" else "sun"


def random_scene(rng: np.random.Generator) -> Scene:
    sky = str(rng.choice(list(SKIES)))
    ground = str(rng.choice(list(GROUNDS)))
    sun = str(rng.choice(["", "left", "right"], p=[0.4, 0.3, 0.3]))
    things = []
    slots = [0.22, 0.5, 0.78]
    rng.shuffle(slots)
    for k in range(1 if rng.random() < 0.65 else 2):
        shape = str(rng.choice(SHAPES))
        in_sky = shape != "person" and bool(rng.random() < 0.5)
        background = np.array(SKIES[sky] if in_sky else GROUNDS[ground])
        colours = [c for c, rgb in COLOURS.items() if np.abs(np.array(rgb) - background).sum() > 120]
        things.append(Thing(str(rng.choice(colours)), shape, slots[k], in_sky))
    return Scene(sky, ground, float(rng.uniform(0.5, 0.68)), sun, tuple(things))


def _polygon(shape: str, cx: float, cy: float, r: float) -> list[tuple[float, float]]:
    if shape == "triangle":
        return [(cx, cy - r), (cx + r * 0.95, cy + r * 0.8), (cx - r * 0.95, cy + r * 0.8)]
    return [(cx - r, cy - r), (cx + r, cy - r), (cx + r, cy + r), (cx - r, cy + r)]


def draw_scene(scene: Scene, size: int) -> np.ndarray:
    """The scene as an (size, size, 3) uint8 picture."""
    s = size * SUPERSAMPLE
    img = Image.new("RGB", (s, s), SKIES[scene.sky])
    d = ImageDraw.Draw(img)
    horizon = scene.horizon * s
    d.rectangle([0, horizon, s, s], fill=GROUNDS[scene.ground])
    if scene.sun:
        cx = 0.15 * s if scene.sun == "left" else 0.85 * s
        r = 0.09 * s
        colour = (235, 235, 215) if scene.light == "moon" else (255, 225, 40)
        d.ellipse([cx - r, 0.14 * s - r, cx + r, 0.14 * s + r], fill=colour)
    for t in scene.things:
        cx = t.x * s
        rgb = COLOURS[t.colour]
        if t.shape == "person":
            foot = horizon + 0.22 * (s - horizon)
            h = 0.36 * s
            w = max(2, int(0.025 * s))
            head = 0.055 * s
            top = foot - h
            d.ellipse([cx - head, top, cx + head, top + 2 * head], fill=rgb)
            neck, hip = top + 2 * head, foot - 0.42 * h
            d.line([cx, neck, cx, hip], fill=rgb, width=w)
            d.line([cx - 0.13 * s, neck + 0.05 * s, cx + 0.13 * s, neck + 0.05 * s], fill=rgb, width=w)
            d.line([cx, hip, cx - 0.08 * s, foot], fill=rgb, width=w)
            d.line([cx, hip, cx + 0.08 * s, foot], fill=rgb, width=w)
            continue
        r = 0.12 * s
        cy = 0.36 * horizon + 0.1 * s if t.in_sky else horizon + 0.5 * (s - horizon)
        if t.shape == "circle":
            d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=rgb)
        else:
            d.polygon(_polygon(t.shape, cx, cy, r), fill=rgb)
    return np.asarray(img.resize((size, size), Image.Resampling.LANCZOS))


def _side(x: float) -> str:
    return "on the left" if x < 0.35 else "on the right" if x > 0.65 else "in the middle"


def _a(words: str) -> str:
    return ("an " if words[0] in "aeiou" else "a ") + words


def _noun(t: Thing) -> str:
    """'a red circle', 'an orange person'."""
    return _a(f"{t.colour} {t.shape}")


def _where(t: Thing, scene: Scene) -> str:
    ground = scene.ground.split()[-1]
    if t.shape == "person":
        return f"standing on the {ground}"
    return f"in the {scene.sky.split()[-1]} above the {ground}" if t.in_sky else f"on the {ground}"


def captions_for(scene: Scene, n: int, rng: np.random.Generator) -> list[str]:
    """n different captions in the style of Flickr30k's, each naming a part of the scene."""
    main = scene.things[0]
    light = _a(f"{'yellow' if scene.light == 'sun' else 'white'} {scene.light}") if scene.sun else ""
    other = scene.things[1] if len(scene.things) > 1 else None
    with_other = f" and {_noun(other)}" if other else ""
    templates = [
        f"{_noun(main)} {_where(main, scene)}",
        f"{_noun(main)} {_side(main.x)} under {_a(scene.sky)}",
        f"a picture of {_noun(main)}{with_other} with {scene.ground}",
        f"{scene.ground} under {_a(scene.sky)}" + (f" with {light}" if light else ""),
        f"there is {_noun(main)} {_side(main.x)}" + (f" and {light} in the sky" if light else ""),
        f"{_noun(main)} and {scene.ground}" + (f", {light} on the {scene.sun}" if light else ""),
        f"a drawing of {_noun(main)}{with_other} {_where(main, scene)}",
    ]
    if other:
        templates.append(f"{_noun(other)} {_side(other.x)} and {_noun(main)} {_side(main.x)}")
    order = rng.permutation(len(templates))
    return [templates[i] for i in order[:n]] + [templates[order[i % len(order)]] for i in range(len(order), n)]


def make_caption_set(folder: Path, cfg: CaptionSetConfig) -> Path:
    """Draw the set into ``folder`` (``images/*.png`` and ``captions.csv`` with filepath, caption,
    split); returns the CSV's path. Files are written whole, the CSV last."""
    from saypaint.job.mcapio import atomic_write
    from saypaint.job.pictures import png_bytes
    if folder.exists() and not folder.is_dir():
        raise SaypaintError(f"{folder} is a file", "give a folder for the caption set")
    (folder / "images").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(cfg.seed)
    n_val = max(1, int(round(cfg.images * cfg.val_fraction)))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["filepath", "caption", "split"])
    for i in range(cfg.images):
        scene = random_scene(rng)
        name = f"images/{i:06d}.png"
        atomic_write(folder / name, png_bytes(draw_scene(scene, cfg.size)))
        split = "val" if i >= cfg.images - n_val else "train"
        for caption in captions_for(scene, cfg.captions_per_image, rng):
            writer.writerow([name, caption, split])
    out = folder / "captions.csv"
    atomic_write(out, buf.getvalue().encode("utf-8"))
    return out
