"""The pictures behind a caption set, checked before training: missing and corrupt images and
empty captions are counted and named in one line, and a set with too many is refused.

Each sample's augmentation is seeded by (seed, epoch, index), so an epoch's batches are the same
bytes whichever worker loads them, and a resumed run sees exactly what the first run would have.
"""
from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageOps

from saypaint.compiler.clip.captions import CaptionSet
from saypaint.compiler.frontends.image import in_srgb
from saypaint.errors import SaypaintError


@dataclass
class BadData:
    missing: list[str]
    corrupt: list[str]
    empty_captions: list[str]
    bad_lines: list[str]
    rows: int
    bad_rows: int

    @property
    def share(self) -> float:
        return self.bad_rows / max(1, self.rows)

    def summary(self) -> str:
        def part(label: str, names: list[str]) -> str:
            shown = ", ".join(names[:3]) + (" …" if len(names) > 3 else "")
            return f"{len(names)} {label} ({shown})" if names else ""
        parts = [p for p in (part("missing pictures", self.missing), part("corrupt pictures", self.corrupt),
                             part("empty captions", self.empty_captions), part("unreadable lines", self.bad_lines))
                 if p]
        if not parts:
            return f"data: {self.rows} captions, none bad"
        return f"bad data: {'; '.join(parts)} — {self.bad_rows} of {self.rows} captions ({100 * self.share:.2f} %)"

    def as_dict(self) -> dict:
        return {"missing": len(self.missing), "corrupt": len(self.corrupt), "empty_captions": len(self.empty_captions),
                "unreadable_lines": len(self.bad_lines), "rows": self.rows, "bad_rows": self.bad_rows}


def readable(path: Path) -> str:
    """'' when the picture decodes, else 'missing' or 'corrupt'."""
    if not path.is_file():
        return "missing"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                im.draft("RGB", (64, 64))
                im.load()
                in_srgb(im, path.name)
    except Exception:  # PIL raises many types for damaged or hostile files
        return "corrupt"
    return ""


def check_pictures(data: CaptionSet, max_bad: float, progress=lambda it, total: it) -> tuple[CaptionSet, BadData]:
    """The caption set without the pairs whose picture is missing or corrupt, and the tally."""
    status = {img: readable(img) for img in progress(sorted({p.image for p in data.pairs}), None)}
    kept = [p for p in data.pairs if not status[p.image]]
    bad = BadData(sorted(str(i.name) for i, s in status.items() if s == "missing"),
                  sorted(str(i.name) for i, s in status.items() if s == "corrupt"),
                  list(data.empty_captions), list(data.bad_lines),
                  rows=len(data.pairs) + len(data.empty_captions) + len(data.bad_lines),
                  bad_rows=len(data.pairs) - len(kept) + len(data.empty_captions) + len(data.bad_lines))
    if bad.share > max_bad:
        raise SaypaintError(f"{bad.summary()}, above --max-bad {100 * max_bad:g} %",
                            "fix or remove those lines, or raise --max-bad")
    if not kept:
        raise SaypaintError("no caption has a readable picture", "check --images: the folder the names refer to")
    return CaptionSet(kept, data.format, data.empty_captions, data.bad_lines), bad


def sample_seed(seed: int, epoch: int, index: int) -> int:
    return int.from_bytes(hashlib.sha256(f"{seed}:{epoch}:{index}".encode()).digest()[:8], "big") >> 1


class PictureCaptions(torch.utils.data.Dataset):
    """(picture tensor, caption) per picture; each epoch picks one of its captions."""

    def __init__(self, images: dict[Path, list[str]], transform, seed: int, train: bool):
        self.paths = sorted(images)
        self.captions = [images[p] for p in self.paths]
        self.transform = transform
        self.seed = seed
        self.train = train
        self.epoch = 0

    def __len__(self) -> int:
        return len(self.paths)

    def __getitem__(self, index: int):
        s = sample_seed(self.seed, self.epoch, index)
        captions = self.captions[index]
        caption = captions[s % len(captions)] if self.train else captions[0]
        with Image.open(self.paths[index]) as im:
            picture = in_srgb(ImageOps.exif_transpose(im), self.paths[index].name).convert("RGB")
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(s)
            x = self.transform(picture)
        return x, caption


def epoch_batches(n: int, batch: int, seed: int, epoch: int) -> list[list[int]]:
    """The epoch's shuffled batches (the last, short one dropped, as CLIP training does)."""
    order = np.random.default_rng([seed, epoch]).permutation(n)
    return [order[i:i + batch].tolist() for i in range(0, n - batch + 1, batch)]


def collate(items):
    return torch.stack([x for x, _ in items]), [c for _, c in items]
