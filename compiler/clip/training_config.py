"""The options of ``make-captions`` and ``finetune-clip``, kept apart from the training code so that listing the
commands imports no torch."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from saypaint.compiler.clip.config import DEFAULT_MODEL, DEFAULT_PRETRAINED
from saypaint.errors import SaypaintError
from saypaint.options import check_range, option

LR_FROM_SCRATCH = 1e-3
LR_FINETUNE = 1e-5


@dataclass(frozen=True)
class FinetuneConfig:
    clip_model: str = option(DEFAULT_MODEL, "open_clip architecture, a .json model config, or a model "
                                            "folder's open_clip_config.json")
    clip_pretrained: str = option(DEFAULT_PRETRAINED, "open_clip pretrained tag to start from")
    clip_checkpoint: str = option("", "local weights to start from (.pt or .safetensors); overrides the tag")
    from_scratch: bool = option(False, "start from random weights (seeded) instead of a tag or checkpoint")
    images: str = option("", "folder the caption file's picture names refer to (default: the file's folder)")
    val_fraction: float = option(0.1, "share of pictures held out when the file has no split")
    epochs: int = option(10, "passes over the training pictures")
    batch_size: int = option(64, "pictures per micro-batch")
    accum_steps: int = option(1, "micro-batches per optimiser step (effective batch = batch_size × accum_steps)")
    lr: float | None = option(None, f"AdamW peak learning rate (default {LR_FROM_SCRATCH:g} from scratch, "
                                    f"{LR_FINETUNE:g} when fine-tuning)")
    weight_decay: float = option(0.2, "AdamW weight decay (not on gains, biases or the logit scale)")
    warmup_steps: int = option(100, "linear warm-up steps before the cosine decay")
    beta1: float = option(0.9, "AdamW beta1")
    beta2: float = option(0.98, "AdamW beta2")
    eps: float = option(1e-6, "AdamW epsilon")
    precision: Literal["auto", "fp32", "bf16", "fp16"] = option(
        "auto", "auto: bf16 mixed precision on CUDA, fp32 on the CPU")
    workers: int = option(2, "picture-loading worker processes (0: load in the training process)")
    max_bad: float = option(0.01, "largest share of captions whose picture is missing or corrupt, or whose "
                                  "caption is empty, before the run stops")
    save_every: int = option(0, "optimiser steps between resumable saves (0: at the end of each epoch)")
    stop_after_steps: int = option(0, "stop (resumably) after this many optimiser steps in all (0: run every epoch)")

    def __post_init__(self):
        check_range("val_fraction", self.val_fraction, 0.0, 0.9, lo_open=True)
        check_range("epochs", self.epochs, 1, 100_000)
        check_range("batch_size", self.batch_size, 2, 65_536)
        check_range("accum_steps", self.accum_steps, 1, 1024)
        if self.lr is not None:
            check_range("lr", self.lr, 0.0, 1.0, lo_open=True)
        check_range("weight_decay", self.weight_decay, 0.0, 10.0)
        check_range("warmup_steps", self.warmup_steps, 0, 10_000_000)
        check_range("beta1", self.beta1, 0.0, 1.0)
        check_range("beta2", self.beta2, 0.0, 1.0)
        check_range("eps", self.eps, 0.0, 1.0, lo_open=True)
        check_range("workers", self.workers, 0, 64)
        check_range("max_bad", self.max_bad, 0.0, 1.0)
        check_range("save_every", self.save_every, 0, 10_000_000)
        check_range("stop_after_steps", self.stop_after_steps, 0, 10_000_000)
        if self.from_scratch and self.clip_checkpoint:
            raise SaypaintError("from_scratch and clip_checkpoint both choose the starting weights",
                                "give one of them")

    @property
    def peak_lr(self) -> float:
        if self.lr is not None:
            return self.lr
        return LR_FROM_SCRATCH if self.from_scratch else LR_FINETUNE


@dataclass(frozen=True)
class CaptionSetConfig:
    images: int = option(2000, "pictures to draw")
    captions_per_image: int = option(5, "captions per picture (Flickr30k has 5)")
    size: int = option(96, "picture side in pixels")
    val_fraction: float = option(0.1, "share of the pictures in the validation split")
    seed: int = option(0, "random seed; the same seed draws the same set")

    def __post_init__(self):
        check_range("images", self.images, 10, 1_000_000)
        check_range("captions_per_image", self.captions_per_image, 1, 20)
        check_range("size", self.size, 32, 1024)
        check_range("val_fraction", self.val_fraction, 0.0, 0.9, lo_open=True)
