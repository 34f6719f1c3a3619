"""The Stage I training commands: ``make-captions``, ``finetune-clip`` and ``eval-clip``.

Their options are the fields of the commands' frozen config dataclasses, turned into click options
here, so the library call and the command take the same names.
"""
from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path

import click

from saypaint.cli.commands import _input_file, _progress, device_option, friendly, main, progress_option
from saypaint.compiler.clip.training_config import CaptionSetConfig, FinetuneConfig
from saypaint.errors import SaypaintError
from saypaint.options import build_config, field_help


def config_options(config_cls: type):
    """Click options ``--field-name`` for each field of ``config_cls`` (a flag for a boolean that
    is off by default); unset options keep the dataclass default."""
    hints = typing.get_type_hints(config_cls)

    def decorate(fn):
        for f in reversed(dataclasses.fields(config_cls)):
            flag = "--" + f.name.replace("_", "-")
            default = f.default
            shown = "" if default in ("", None) else f" (default {default})"
            if hints[f.name] is bool and default is False:
                fn = click.option(flag, f.name, is_flag=True, default=None, help=field_help(f))(fn)
            else:
                fn = click.option(flag, f.name, default=None, metavar="VALUE", help=field_help(f) + shown)(fn)
        return fn
    return decorate


def _config(config_cls: type, kwargs: dict, command: str):
    names = {f.name for f in dataclasses.fields(config_cls)}
    values = {k: v for k, v in kwargs.items() if k in names and v is not None}
    return build_config(config_cls, values, command, set_prefix="--")


def _device(device: str) -> str:
    from saypaint.passes import resolve_device
    return resolve_device(device)


@main.command("make-captions")
@click.argument("folder", metavar="DIR")
@config_options(CaptionSetConfig)
@friendly
def make_captions_cmd(folder, **kwargs):
    """Draw a synthetic caption set into DIR: shapes and figures on grounds under skies, with captions.

    Writes DIR/images/*.png and DIR/captions.csv (filepath, caption, split), open_clip's CSV format.
    """
    from saypaint.compiler.clip.synthetic import make_caption_set
    cfg = _config(CaptionSetConfig, kwargs, "make-captions")
    out = make_caption_set(Path(folder), cfg)
    click.echo(f"wrote {out} ({cfg.images} pictures, {cfg.images * cfg.captions_per_image} captions)", err=True)


@main.command("finetune-clip")
@click.argument("data", metavar="DATA")
@click.option("-o", "--output", "output", required=True, type=click.Path(), metavar="MODEL_DIR",
              help="Folder for the model (open_clip_config.json, open_clip_model.safetensors, metrics.json).")
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed (initial weights, order, crops).")
@click.option("--resume", is_flag=True, help="Continue the run saved in MODEL_DIR.")
@device_option
@progress_option
@config_options(FinetuneConfig)
@friendly
def finetune_clip_cmd(data, output, seed, resume, device, progress, **kwargs):
    """Contrastively train an open_clip model on the caption file DATA, and evaluate it.

    DATA is Flickr30k's token file, its results.csv, Karpathy's dataset_*.json, or a CSV with
    filepath and caption columns. Recall@1/5/10 on the validation split, before and after, are
    printed and written to MODEL_DIR/metrics.json. Load the model with --clip-dir MODEL_DIR.
    """
    from saypaint.compiler.clip.finetune import finetune
    cfg = _config(FinetuneConfig, kwargs, "finetune-clip")
    out = Path(output)
    metrics = finetune(_input_file(data), out, cfg, seed=seed, device=_device(device), resume=resume,
                       show_progress=_progress(progress), log=lambda m: click.echo(m, err=True))
    if "after" in metrics:
        t = metrics["train"]
        click.echo(f"wrote {out} ({t['steps']} steps, {t['images_per_s']:.1f} images/s, {t['train_s']:.0f} s)",
                   err=True)


@main.command("eval-clip")
@click.argument("data", metavar="DATA")
@click.option("--images", default=None, metavar="DIR", help="Folder the picture names refer to.")
@click.option("--split", type=click.Choice(["val", "test", "train", "all"]), default="val", show_default=True,
              help="Which split to evaluate.")
@click.option("--val-fraction", type=click.FloatRange(0, 0.9, min_open=True), default=0.1, show_default=True,
              help="Share held out as validation when the file has no split.")
@click.option("--max-bad", type=click.FloatRange(0, 1), default=0.01, show_default=True,
              help="Largest share of bad captions (missing or corrupt pictures, empty captions).")
@click.option("--batch-size", type=click.IntRange(1, 65536), default=64, show_default=True)
@click.option("--clip-model", default=None, help="open_clip architecture or .json config (default ViT-B-32).")
@click.option("--clip-pretrained", default=None, help="open_clip pretrained tag (default laion2b_s34b_b79k).")
@click.option("--clip-checkpoint", default=None, help="Local CLIP weights (.pt or .safetensors).")
@click.option("--clip-dir", default=None, metavar="DIR", help="A model folder written by finetune-clip.")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
@device_option
@friendly
def eval_clip_cmd(data, images, split, val_fraction, max_bad, batch_size, clip_model, clip_pretrained,
                  clip_checkpoint, clip_dir, as_json, device):
    """Retrieval recall@1/5/10 (text→image and image→text) of a CLIP on the caption file DATA."""
    import open_clip

    from saypaint.compiler.clip.captions import read_captions
    from saypaint.compiler.clip.config import ClipOptions
    from saypaint.compiler.clip.evaluate import evaluate
    from saypaint.compiler.clip.training_data import check_pictures

    captions = read_captions(_input_file(data), Path(images) if images else None, val_fraction)
    captions, bad = check_pictures(captions, max_bad)
    chosen = captions.images(None if split == "all" else split)
    if not chosen:
        raise SaypaintError(f"the caption set has no {split} pictures", "choose another --split")
    given = {"clip_model": clip_model, "clip_pretrained": clip_pretrained, "clip_checkpoint": clip_checkpoint,
             "clip_dir": clip_dir}
    opts = build_config(ClipOptions, {k: v for k, v in given.items() if v is not None}, "eval-clip", "--")
    clip = opts.clip(_device(device))
    transform = open_clip.image_transform(clip.image_size, is_train=False, mean=tuple(clip.mean.tolist()),
                                          std=tuple(clip.std.tolist()))
    from saypaint.run.reproducible import deterministic
    with deterministic(clip.device):
        m = evaluate(clip.model, clip.tokenizer, transform, chosen, clip.device, batch_size)
    m["split"], m["model"], m["bad"] = split, clip.key, bad.as_dict()
    click.echo(bad.summary(), err=True)
    if as_json:
        click.echo(json.dumps(m, indent=2))
        return
    for way, label in (("t2i", "text→image"), ("i2t", "image→text")):
        click.echo(f"{label}: R@1 {m[way + '_r1']:.3f}  R@5 {m[way + '_r5']:.3f}  R@10 {m[way + '_r10']:.3f}")
    click.echo(f"validation loss {m['val_loss']:.4f}; {m['pictures']} pictures, {m['captions']} captions; "
               f"chance R@5 (text→image) {m['chance_t2i_r5']:.4f}")
