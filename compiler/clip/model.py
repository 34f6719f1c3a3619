"""CLIP through open_clip: a named architecture with a pretrained tag, or local weights.

``model`` is an open_clip architecture name (``ViT-B-32``) or a JSON model config file (its stem
becomes the name); weights come from ``checkpoint`` (a local ``.pt`` or ``.safetensors`` state dict)
or else the open_clip ``pretrained`` tag, looked up in the Hugging Face cache first. When the
weights are neither cached nor downloadable the error says which weights and the two ways to
provide them; random weights are never used silently. Loaded models are cached once per process.
"""
from __future__ import annotations

import hashlib
import logging
import os
import socket
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from urllib.parse import urlparse

import torch
import torch.nn.functional as F

from saypaint.compiler.clip.config import DEFAULT_MODEL, DEFAULT_PRETRAINED
from saypaint.errors import SaypaintError

HF_FILES = ("open_clip_model.safetensors", "open_clip_pytorch_model.bin")
OPENAI_MEAN = (0.48145466, 0.4578275, 0.40821073)
OPENAI_STD = (0.26862954, 0.26130258, 0.27577711)


@dataclass
class Clip:
    """A loaded CLIP: differentiable image encoder from [0, 1] RGB, text encoder, identity key."""

    model: torch.nn.Module
    tokenizer: object
    mean: torch.Tensor
    std: torch.Tensor
    image_size: int
    key: str
    device: str

    def encode_images(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) in [0, 1] → unit embeddings (B, D); differentiable."""
        x = images
        if x.shape[-1] != self.image_size or x.shape[-2] != self.image_size:
            # antialias when shrinking: a small model (64 px) would otherwise see every fourth pixel
            x = F.interpolate(x, size=(self.image_size, self.image_size), mode="bilinear", align_corners=False,
                              antialias=x.shape[-1] > self.image_size)
        x = (x - self.mean[:, None, None]) / self.std[:, None, None]
        return F.normalize(self.model.encode_image(x), dim=-1)

    @torch.no_grad()
    def encode_texts(self, texts: list[str]) -> torch.Tensor:
        tokens = self.tokenizer(texts).to(self.device)
        return F.normalize(self.model.encode_text(tokens), dim=-1)


def _missing(name: str, tag: str, detail: str) -> SaypaintError:
    return SaypaintError(
        f"CLIP weights for {name} (open_clip pretrained tag '{tag}') are not on this machine and could not be "
        f"downloaded ({detail})",
        "either download them where there is internet into the Hugging Face cache and copy it here (HF_HOME), "
        "or pass a local weights file with --clip-checkpoint FILE (.pt or .safetensors), or a model folder "
        "trained here with --clip-dir DIR (saypaint make-captions, then finetune-clip: see the README)")


OPEN_CLIP_DIR_CONFIG = "open_clip_config.json"


def _model_name(model: str) -> str:
    """The open_clip name of ``model``: a built-in architecture, a ``.json`` model config (its stem
    becomes the name), or a model folder's ``open_clip_config.json`` (``local-dir:`` the folder, as
    ``finetune-clip`` writes and the Hugging Face hub serves)."""
    import open_clip
    if model.lower().endswith(".json"):
        path = Path(model)
        if not path.is_file():
            raise SaypaintError(f"CLIP model config not found: {path}", "check the path of --clip-model")
        if path.name == OPEN_CLIP_DIR_CONFIG:
            return f"local-dir:{path.parent.resolve()}"
        open_clip.add_model_config(str(path))
        return path.stem
    if model not in open_clip.list_models():
        raise SaypaintError(f"unknown CLIP model '{model}'",
                            "use an open_clip architecture such as ViT-B-32 (open_clip.list_models()) or a "
                            ".json config")
    return model


def model_dir_files(folder: str | Path) -> tuple[Path, Path]:
    """The config and weights of a model folder in open_clip's layout (``finetune-clip`` writes one)."""
    folder = Path(folder)
    config, weights = folder / OPEN_CLIP_DIR_CONFIG, folder / "open_clip_model.safetensors"
    if not folder.is_dir():
        raise SaypaintError(f"CLIP model folder not found: {folder}", "give --clip-dir the folder finetune-clip wrote")
    for f in (config, weights):
        if not f.is_file():
            raise SaypaintError(f"CLIP model folder {folder} has no {f.name}",
                                "give --clip-dir a folder written by finetune-clip (or train one)")
    return config, weights


def _hf_text_tower_error(name: str, exc: Exception) -> SaypaintError | None:
    """A Hugging Face text tower (e.g. the report's DistilBERT) needs transformers and its files."""
    text = str(exc)
    if "transformers" in text and "install" in text:
        return SaypaintError(f"CLIP model {name} has a Hugging Face text tower, and transformers is not installed",
                             "pip install transformers (its weights must also be in the Hugging Face cache)")
    if "huggingface" in text.lower() or "hf_model_name" in text or isinstance(exc, OSError):
        return SaypaintError(f"the Hugging Face text tower of CLIP model {name} cannot be loaded "
                             f"({type(exc).__name__}: {text.splitlines()[0][:160] if text else ''})",
                             "put its files in the Hugging Face cache (HF_HOME) or give a local folder as "
                             "text_cfg.hf_model_name")
    return None


def _know_distilbert() -> None:
    """open_clip's Hugging Face tower names each architecture's config fields; DistilBERT (the
    report's text tower) is missing from its table. Its config maps BERT's field names onto its
    own (hidden_size → dim …), so BERT's entry describes it."""
    from open_clip import hf_configs
    if "distilbert" not in hf_configs.arch_dict and "bert" in hf_configs.arch_dict:
        hf_configs.arch_dict["distilbert"] = {"config_names": dict(hf_configs.arch_dict["bert"]["config_names"]),
                                              "pooler": "mean_pooler"}


def _quietly(make):
    """open_clip logs "initialized randomly" for an architecture built without a tag; weights are
    loaded next (or training starts), so that message would mislead."""
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)
    try:
        return make()
    finally:
        root.setLevel(level)


def build_model(model: str, pretrained: str = DEFAULT_PRETRAINED, checkpoint: str = "",
                from_scratch: bool = False) -> tuple[torch.nn.Module, str, str]:
    """An open_clip model on the CPU in training mode: weights from ``checkpoint``, else random
    (``from_scratch``), else the ``pretrained`` tag. Returns (model, open_clip name, weights key)."""
    import open_clip
    name = _model_name(model)
    _know_distilbert()

    def create(**kw):
        try:
            return _quietly(lambda: open_clip.create_model(name, device="cpu", **kw))
        except (RuntimeError, OSError, ValueError, ImportError) as exc:
            if (err := _hf_text_tower_error(name, exc)) is not None:
                raise err from None
            raise

    if checkpoint or from_scratch:
        # From scratch, a tower the config names on Hugging Face (DistilBERT …) still starts
        # from its base weights, as open_clip does; a checkpoint brings every weight itself.
        net = create(pretrained=None, load_weights=False, pretrained_text=not checkpoint)
        if checkpoint:
            try:
                net.load_state_dict(_state_dict(Path(checkpoint)))
            except RuntimeError as exc:
                first = str(exc).splitlines()[0]
                raise SaypaintError(f"CLIP checkpoint {Path(checkpoint).name} does not fit model {name}: {first}",
                                    "pass the --clip-model the weights were trained for") from None
        return net, name, "checkpoint" if checkpoint else "random"
    cfg = open_clip.get_pretrained_cfg(name, pretrained)
    if not cfg:
        tags = ", ".join(open_clip.list_pretrained_tags_by_model(name)) or "none"
        raise SaypaintError(f"open_clip has no pretrained tag '{pretrained}' for {name}",
                            f"use one of: {tags}, or --clip-checkpoint FILE")
    if not _cached_hub_file(name, pretrained) and (why := _hub_unreachable()):
        raise _missing(name, pretrained, why)
    try:
        net = create(pretrained=pretrained, require_pretrained=True)
    except SaypaintError:
        raise
    except Exception as exc:  # network, hub and file errors
        raise _missing(name, pretrained, type(exc).__name__) from None
    return net, name, pretrained


def preprocess_mean_std(net: torch.nn.Module) -> tuple[tuple[float, ...], tuple[float, ...]]:
    import open_clip
    pp = open_clip.get_model_preprocess_cfg(net)
    return tuple(pp.get("mean", OPENAI_MEAN)), tuple(pp.get("std", OPENAI_STD))


def _state_dict(path: Path) -> dict:
    if not path.is_file():
        raise SaypaintError(f"CLIP checkpoint not found: {path}", "check the path of --clip-checkpoint")
    try:
        if path.suffix.lower() == ".safetensors":
            from safetensors.torch import load_file
            sd = load_file(str(path))
        else:
            sd = torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch and safetensors raise many types for damaged files
        why = str(exc).strip()
        why = f"{type(exc).__name__}: {why}" if why and not why.isdigit() else "it is not a saved state dict"
        raise SaypaintError(f"cannot read CLIP checkpoint {path.name} ({why[:200]})",
                            "give a .pt or .safetensors state dict saved from an open_clip model") from None
    if isinstance(sd, dict) and "state_dict" in sd and isinstance(sd["state_dict"], dict):
        sd = sd["state_dict"]
    if not isinstance(sd, dict):
        raise SaypaintError(f"CLIP checkpoint {path.name} holds no state dict", "save model.state_dict()")
    return {k[7:] if k.startswith("module.") else k: v for k, v in sd.items()}


def _cached_hub_file(name: str, tag: str) -> bool:
    """Whether the tag's weights are already in the Hugging Face cache."""
    import open_clip
    from huggingface_hub import try_to_load_from_cache
    repo = (open_clip.get_pretrained_cfg(name, tag) or {}).get("hf_hub", "").strip("/")
    return bool(repo) and any(isinstance(try_to_load_from_cache(repo, f), str) for f in HF_FILES)


def _hub_unreachable() -> str:
    """Why the Hugging Face endpoint cannot be reached ('' when it can be tried): a host that does
    not resolve would otherwise cost half a minute of download retries before the same error."""
    if os.environ.get("HF_HUB_OFFLINE", "").lower() in ("1", "true", "yes"):
        return "Hugging Face is set offline and they are not cached"
    host = urlparse(os.environ.get("HF_ENDPOINT") or "https://huggingface.co").hostname or "huggingface.co"
    try:
        socket.getaddrinfo(host, 443)
    except OSError:
        return f"they are not cached and {host} cannot be reached"
    return ""


@lru_cache(maxsize=4)
def _load(model: str, pretrained: str, checkpoint: str, checkpoint_id: str, device: str) -> Clip:
    import open_clip
    net, name, weights = build_model(model, pretrained, checkpoint)
    label = "local-dir" if name.startswith("local-dir:") else name
    key = f"{label}|sha256:{checkpoint_id}" if checkpoint else f"{label}|{weights}"
    mean, std = preprocess_mean_std(net)
    net = net.to(device).eval()
    for p in net.parameters():
        p.requires_grad_(False)
    size = net.visual.image_size
    size = size[0] if isinstance(size, (tuple, list)) else int(size)
    return Clip(net, open_clip.get_tokenizer(name), torch.tensor(mean, device=device),
                torch.tensor(std, device=device), size, key, device)


def load_clip(model: str = DEFAULT_MODEL, pretrained: str = DEFAULT_PRETRAINED, checkpoint: str = "",
              device: str = "cpu") -> Clip:
    """A CLIP model, loaded once per process per (model, weights, device)."""
    checkpoint_id = ""
    if checkpoint:
        p = Path(checkpoint)
        if not p.is_file():
            raise SaypaintError(f"CLIP checkpoint not found: {p}", "check the path of --clip-checkpoint")
        checkpoint_id = hashlib.sha256(p.read_bytes()).hexdigest()
    return _load(model, pretrained, str(Path(checkpoint).resolve()) if checkpoint else "", checkpoint_id, device)
