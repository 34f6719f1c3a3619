"""The CLIP options shared by ``retrieve`` and ``draw`` (``--clip-model``, ``--clip-pretrained``,
``--clip-checkpoint`` on the command line)."""
from __future__ import annotations

from dataclasses import dataclass

from saypaint.options import option

from .clip_model import DEFAULT_MODEL, DEFAULT_PRETRAINED, Clip, load_clip


@dataclass(frozen=True)
class ClipOptions:
    clip_model: str = option(DEFAULT_MODEL, "open_clip architecture (e.g. ViT-B-32) or a .json model config")
    clip_pretrained: str = option(DEFAULT_PRETRAINED, "open_clip pretrained tag, looked up in the Hugging Face cache")
    clip_checkpoint: str = option("", "local CLIP weights (.pt or .safetensors state dict); overrides the tag")

    def clip(self, device: str) -> Clip:
        return load_clip(self.clip_model, self.clip_pretrained, self.clip_checkpoint, device)
