"""Caption sets as people have them: Flickr30k's token file, its ``results.csv`` variant, Karpathy's
split JSON, and open_clip's ``filepath,caption`` CSV. Each reads to the same (image, caption, split)
pairs, so training and evaluation never see which format the user had.

Splits come from the file where it has them (Karpathy's JSON, a CSV ``split`` column); otherwise an
image is in the validation split when a hash of its name falls below ``val_fraction``, which keeps
the split the same whatever the order of the lines.
"""
from __future__ import annotations

import csv
import hashlib
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

from saypaint.errors import SaypaintError

MAX_CAPTION_FILE_MB = 512
SPLIT_NAMES = {"train": "train", "restval": "train", "val": "val", "validation": "val", "test": "test"}


@dataclass(frozen=True)
class CaptionPair:
    image: Path
    caption: str
    split: str


@dataclass
class CaptionSet:
    """The pairs of one caption file, and what was wrong with its lines."""

    pairs: list[CaptionPair]
    format: str
    empty_captions: list[str] = field(default_factory=list)
    bad_lines: list[str] = field(default_factory=list)

    def images(self, split: str | None = None) -> dict[Path, list[str]]:
        """{image: its captions in file order} for one split (or all)."""
        out: dict[Path, list[str]] = {}
        for p in self.pairs:
            if split is None or p.split == split:
                out.setdefault(p.image, []).append(p.caption)
        return out


def hashed_split(name: str, val_fraction: float) -> str:
    digest = int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:8], "big")
    return "val" if digest / 2 ** 64 < val_fraction else "train"


def _text(path: Path) -> str:
    if not path.is_file():
        raise SaypaintError(f"caption file not found: {path}", "give the path of a caption file (.token, .csv, .json)")
    if path.stat().st_size > MAX_CAPTION_FILE_MB * 2 ** 20:
        raise SaypaintError(f"caption file {path.name} is over {MAX_CAPTION_FILE_MB} MB",
                            "split it, or give the part you want to train on")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise SaypaintError(f"cannot read caption file {path.name} ({type(exc).__name__})",
                            "save it as UTF-8 text") from None
    if not text.strip():
        raise SaypaintError(f"caption file {path.name} is empty", "give a file with one caption per line")
    return text


def detect_format(path: Path, text: str) -> str:
    """karpathy, flickr-token, flickr-results or csv, from the content (the suffix only breaks ties)."""
    head = text.lstrip()[:4096]
    first = head.splitlines()[0] if head else ""
    if head.startswith("{"):
        return "karpathy"
    if "\t" in first and "#" in first.split("\t", 1)[0]:
        return "flickr-token"
    if first.replace(" ", "").lower().startswith("image_name|"):
        return "flickr-results"
    if path.suffix.lower() in (".csv", ".tsv"):
        return "csv"
    raise SaypaintError(f"cannot tell the format of {path.name}",
                        "give Flickr30k's token file (image#n<TAB>caption), its results.csv "
                        "(image_name| comment_number| comment), Karpathy's dataset_*.json, or a CSV with "
                        "filepath and caption columns")


def _image_root(path: Path, images: Path | None, first_name: str) -> Path:
    """Where image names resolve: --images, else the caption file's folder, else its
    ``flickr30k-images`` sub-folder (the dataset's own layout) when the first image is there."""
    if images is not None:
        if not images.is_dir():
            raise SaypaintError(f"image folder not found: {images}", "give --images DIR, the folder of the pictures")
        return images
    root = path.parent
    if first_name and not (root / first_name).exists() and (root / "flickr30k-images" / first_name).exists():
        return root / "flickr30k-images"
    return root


def _pair(root: Path, name: str, caption: str, split: str, out: CaptionSet) -> None:
    caption = " ".join(caption.split())
    if not caption:
        out.empty_captions.append(name)
        return
    out.pairs.append(CaptionPair(root / name, caption, split))


def _karpathy(text: str, name: str) -> list[tuple[str, str, str]]:
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise SaypaintError(f"{name} is not valid JSON ({str(exc)[:80]})", "give Karpathy's dataset_*.json") from None
    entries = data.get("images") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        raise SaypaintError(f"{name} has no 'images' list", "give Karpathy's dataset_*.json")
    rows = []
    for e in entries:
        if not isinstance(e, dict) or not isinstance(e.get("filename"), str):
            rows.append(("", "", "bad"))
            continue
        image = str(Path(e["filepath"]) / e["filename"]) if isinstance(e.get("filepath"), str) else e["filename"]
        split = SPLIT_NAMES.get(str(e.get("split", "train")), "train")
        for s in e.get("sentences") or [{}]:
            raw = s.get("raw") if isinstance(s, dict) else None
            if raw is None and isinstance(s, dict) and isinstance(s.get("tokens"), list):
                raw = " ".join(map(str, s["tokens"]))
            rows.append((image, raw if isinstance(raw, str) else "", split))
    return rows


def _delimited(text: str, fmt: str) -> list[tuple[str, str, str]]:
    lines = text.splitlines()
    if fmt == "flickr-token":
        rows = []
        for line in lines:
            if not line.strip():
                continue
            key, tab, caption = line.partition("\t")
            rows.append((key.rsplit("#", 1)[0], caption, "") if tab else ("", "", "bad"))
        return rows
    if fmt == "flickr-results":
        rows = []
        for line in lines[1:]:
            if not line.strip():
                continue
            parts = [p.strip() for p in line.split("|", 2)]
            rows.append((parts[0], parts[2], "") if len(parts) == 3 else ("", "", "bad"))
        return rows
    delimiter = "\t" if "\t" in lines[0] else ","
    reader = csv.DictReader(io.StringIO(text), delimiter=delimiter)
    header = {(h or "").strip().lower(): h for h in reader.fieldnames or []}
    path_key = header.get("filepath") or header.get("image") or header.get("filename")
    caption_key = header.get("caption") or header.get("title") or header.get("text")
    if path_key is None or caption_key is None:
        raise SaypaintError("the CSV has no filepath and caption columns",
                            "write a header line 'filepath,caption' (open_clip's 'title' also works)")
    split_key = header.get("split")
    return [(r.get(path_key) or "", r.get(caption_key) or "",
             (r.get(split_key) or "").strip() if split_key else "") for r in reader]


def read_captions(path: Path, images: Path | None = None, val_fraction: float = 0.1) -> CaptionSet:
    """The (image, caption, split) pairs of a caption file in any of the four formats."""
    text = _text(path)
    fmt = detect_format(path, text)
    rows = _karpathy(text, path.name) if fmt == "karpathy" else _delimited(text, fmt)
    first = next((r[0] for r in rows if r[0]), "")
    root = _image_root(path, images, first)
    out = CaptionSet([], fmt)
    for i, (image, caption, split) in enumerate(rows):
        if split == "bad" or not image.strip():
            out.bad_lines.append(f"line {i + 2 if fmt in ('csv', 'flickr-results') else i + 1}")
            continue
        image = image.strip()
        split = SPLIT_NAMES.get(split.lower(), "") if split else ""
        _pair(root, image, caption, split or hashed_split(image, val_fraction), out)
    if not out.pairs:
        raise SaypaintError(f"{path.name} has no usable captions ({len(out.bad_lines)} unreadable lines, "
                            f"{len(out.empty_captions)} empty captions)",
                            "check the file's format: one image and one caption per line")
    return out
