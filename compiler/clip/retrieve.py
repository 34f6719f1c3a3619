"""Stage I, ``retrieve``: CLIP ranks the pictures of a folder for the prompt (or for a query
picture); the best becomes the job's target raster for ``vectorize``.

Image embeddings are cached on disk per model, keyed by each file's SHA-256, so a second query over
the same folder embeds only the text.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw

from saypaint.catalog import IMAGE_SUFFIXES
from saypaint.compiler.clip.config import RetrieveConfig
from saypaint.compiler.clip.model import Clip
from saypaint.compiler.frontends.image import decode_image, target_raster
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job
from saypaint.passes import PassContext


def default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "saypaint" / "clip-embeddings"


@dataclass
class Ranking:
    paths: list[Path]
    scores: list[float]
    hits: int = 0
    misses: int = 0
    extra: dict = field(default_factory=dict)


def list_images(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise SaypaintError(f"image folder not found: {folder}", "give --images DIR, a folder of pictures")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
    if not files:
        raise SaypaintError(f"{folder} has no pictures ({', '.join(IMAGE_SUFFIXES)})", "put some pictures in it")
    return files


def _square(img: Image.Image, size: int) -> np.ndarray:
    """Centre crop to a square and resize: what CLIP sees of a picture."""
    side = min(img.size)
    left, top = (img.width - side) // 2, (img.height - side) // 2
    return target_raster(img.crop((left, top, left + side, top + side)), size, size)


class EmbeddingCache:
    """{file SHA-256: embedding} for one model, in one .npz file."""

    def __init__(self, folder: Path, key: str):
        self.path = folder / (hashlib.sha256(key.encode()).hexdigest()[:24] + ".npz")
        self.table: dict[str, np.ndarray] = {}
        if self.path.is_file():
            try:
                with np.load(self.path) as data:
                    self.table = {k: data[k] for k in data.files}
            except (OSError, ValueError):
                self.table = {}  # a damaged cache is rebuilt

    def save(self) -> None:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            buf = io.BytesIO()
            np.savez(buf, **self.table)
            tmp = self.path.with_suffix(".tmp")
            tmp.write_bytes(buf.getvalue())
            os.replace(tmp, self.path)
        except OSError:
            pass  # caching is an optimisation; a read-only cache folder only costs time


def embed_folder(clip: Clip, files: list[Path], cache: EmbeddingCache) -> tuple[torch.Tensor, int, int]:
    """Embeddings of ``files`` (computing only those not cached); returns them, hits, misses."""
    digests, missing = [], []
    for f in files:
        data = f.read_bytes()
        digest = hashlib.sha256(data).hexdigest()
        digests.append(digest)
        if digest not in cache.table:
            missing.append((f, digest, data))
    for batch in range(0, len(missing), 16):
        chunk = missing[batch:batch + 16]
        arrays = [_square(decode_image(data, f.name, (1.0, 1.0, 1.0)), clip.image_size) for f, _, data in chunk]
        x = torch.tensor(np.stack(arrays), dtype=torch.float32, device=clip.device).permute(0, 3, 1, 2) / 255.0
        with torch.no_grad():
            emb = clip.encode_images(x).cpu().numpy()
        for (_, digest, _), e in zip(chunk, emb):
            cache.table[digest] = e
    emb = torch.tensor(np.stack([cache.table[d] for d in digests]), device=clip.device)
    if missing:
        cache.save()
    return emb, len(files) - len(missing), len(missing)


def rank(clip: Clip, files: list[Path], prompt: str | None = None, query_image: Path | None = None,
         cache_dir: Path | None = None) -> Ranking:
    """The pictures ``files`` (``list_images`` of a folder, listed before CLIP is loaded so a wrong
    folder fails at once) by cosine similarity to the prompt's (or query picture's) embedding."""
    cache = EmbeddingCache(cache_dir or default_cache_dir(), clip.key)
    emb, hits, misses = embed_folder(clip, files, cache)
    if query_image is not None:
        img = decode_image(query_image.read_bytes(), query_image.name, (1.0, 1.0, 1.0))
        x = torch.tensor(_square(img, clip.image_size), dtype=torch.float32, device=clip.device)
        with torch.no_grad():
            q = clip.encode_images(x.permute(2, 0, 1)[None] / 255.0)[0]
    else:
        q = clip.encode_texts([prompt])[0]
    scores = (emb @ q).cpu().numpy()
    order = np.argsort(-scores, kind="stable")
    return Ranking([files[i] for i in order], [float(scores[i]) for i in order], hits, misses)


def contact_sheet(ranking: Ranking, k: int, title: str, tile: int = 192) -> Image.Image:
    """The top k pictures in a grid, each captioned with its rank and CLIP score."""
    k = min(k, len(ranking.paths))
    cols = int(np.ceil(np.sqrt(k)))
    rows = int(np.ceil(k / cols))
    sheet = Image.new("RGB", (cols * tile, rows * (tile + 18) + 22), "white")
    draw = ImageDraw.Draw(sheet)
    draw.text((4, 4), title[:120], fill=(0, 0, 0))
    for i in range(k):
        img = decode_image(ranking.paths[i].read_bytes(), ranking.paths[i].name, (1.0, 1.0, 1.0))
        img.thumbnail((tile - 8, tile - 8))
        x, y = (i % cols) * tile, 22 + (i // cols) * (tile + 18)
        sheet.paste(img, (x + (tile - img.width) // 2, y + (tile - 8 - img.height) // 2 + 4))
        draw.text((x + 4, y + tile), f"{i + 1}. {ranking.scores[i]:.3f} {ranking.paths[i].name}"[:32], fill=(0, 0, 0))
    return sheet


def retrieve_pass(job: Job, cfg: RetrieveConfig, ctx: PassContext) -> Job:
    """Prompt → target raster: the folder's picture CLIP ranks best for the prompt."""
    if not cfg.images:
        raise SaypaintError("retrieve needs a folder of pictures", "pass --images DIR (or --set retrieve.images=DIR)")
    files = list_images(Path(cfg.images))
    clip = cfg.clip(ctx.device)
    r = rank(clip, files, prompt=job.prompt, cache_dir=Path(cfg.cache_dir) if cfg.cache_dir else None)
    best = r.paths[0]
    img = decode_image(best.read_bytes(), best.name, job.canvas.background)
    top = "; ".join(f"{p.name} {s:.3f}" for p, s in zip(r.paths[:cfg.k], r.scores[:cfg.k]))
    ctx.log(f"CLIP {clip.key}: {len(r.paths)} pictures ({r.hits} cached), top {min(cfg.k, len(r.paths))}: {top}")
    return job.replace(target=target_raster(img, job.canvas.raster_width, job.canvas.raster_height))


def ranking_json(r: Ranking, k: int) -> str:
    return json.dumps([{"path": str(p), "score": s} for p, s in zip(r.paths[:k], r.scores[:k])], indent=2)
