"""``finetune-clip``: contrastive training of an open_clip model on a caption set, with open_clip's
model factory, tokenizer, transforms, loss (``ClipLoss``) and cosine schedule.

The model folder is open_clip's own layout (``open_clip_config.json`` with the model and
preprocessing configs, ``open_clip_model.safetensors``), so ``open_clip.create_model("local-dir:DIR")``
loads it as well as saypaint does. Gradient accumulation follows open_clip's training script: the
features of every micro-batch are computed first, then each micro-batch is recomputed with
gradients against all the others, so the loss sees the whole effective batch as negatives.

A resumable state (weights, AdamW moments, step) is saved as safetensors plus JSON, never a
pickle. On the CPU the same data, options and seed give the same weights, resumed or not.
"""
from __future__ import annotations

import json
import math
import time
from contextlib import nullcontext
from dataclasses import asdict
from pathlib import Path

import torch

from saypaint.compiler.clip.captions import read_captions
from saypaint.compiler.clip.evaluate import evaluate
from saypaint.compiler.clip.model import OPEN_CLIP_DIR_CONFIG, build_model
from saypaint.compiler.clip.training_config import FinetuneConfig
from saypaint.compiler.clip.training_data import PictureCaptions, check_pictures, collate, epoch_batches
from saypaint.errors import SaypaintError

WEIGHTS_FILE = "open_clip_model.safetensors"
METRICS_FILE = "metrics.json"
RESUME_DIR = "resume"
# Options that change what a resumed run computes; the others (workers, saves, when to stop) do not.
RESUME_KEYS = ("clip_model", "clip_pretrained", "clip_checkpoint", "from_scratch", "images", "val_fraction",
               "epochs", "batch_size", "accum_steps", "lr", "weight_decay", "warmup_steps", "beta1", "beta2",
               "eps", "precision")


def _autocast(device: str, precision: str):
    dtype = {"bf16": torch.bfloat16, "fp16": torch.float16}.get(
        "bf16" if precision == "auto" and device.startswith("cuda") else precision)
    if dtype is None or not device.startswith("cuda"):
        if dtype is not None:
            raise SaypaintError(f"precision {precision} needs CUDA", "use --precision fp32 (or auto) on the CPU")
        return nullcontext
    return lambda: torch.autocast("cuda", dtype=dtype)


def _param_groups(net: torch.nn.Module, weight_decay: float) -> list[dict]:
    """open_clip's split: no decay on gains, biases, norms and the logit scale."""
    def exempt(n, p):
        return p.ndim < 2 or "bn" in n or "ln" in n or "bias" in n or "logit_scale" in n
    named = [(n, p) for n, p in net.named_parameters() if p.requires_grad]
    return [{"params": [p for n, p in named if exempt(n, p)], "weight_decay": 0.0},
            {"params": [p for n, p in named if not exempt(n, p)], "weight_decay": weight_decay}]


def _features(net, images, tokens, autocast):
    with autocast():
        return net.encode_image(images, normalize=True), net.encode_text(tokens, normalize=True)


def train_step(net, loss_fn, optimizer, scaler, images, tokens, accum: int, autocast) -> float:
    """One optimiser step over ``accum`` micro-batches; returns the loss of the whole batch."""
    optimizer.zero_grad(set_to_none=True)
    scale = lambda: net.logit_scale.exp()  # noqa: E731
    if accum == 1:
        img, txt = _features(net, images, tokens, autocast)
        with autocast():
            loss = loss_fn(img, txt, scale())
        scaler.scale(loss).backward()
    else:
        chunks = list(zip(images.chunk(accum), tokens.chunk(accum)))
        with torch.no_grad():
            cached = [_features(net, x, t, autocast) for x, t in chunks]
        for j, (x, t) in enumerate(chunks):
            img, txt = _features(net, x, t, autocast)
            all_img = torch.cat([c[0] for c in cached[:j]] + [img] + [c[0] for c in cached[j + 1:]])
            all_txt = torch.cat([c[1] for c in cached[:j]] + [txt] + [c[1] for c in cached[j + 1:]])
            # The logit scale enters every micro-batch's loss; its gradient is taken once (on the
            # last), so the step is the whole batch's. open_clip's script counts it accum times.
            logit_scale = scale() if j == accum - 1 else scale().detach()
            with autocast():
                loss = loss_fn(all_img, all_txt, logit_scale)
            scaler.scale(loss).backward()
    scaler.step(optimizer)
    scaler.update()
    with torch.no_grad():
        net.logit_scale.clamp_(0, math.log(100))
    return float(loss.detach())


def model_config(name: str) -> dict:
    import open_clip
    if name.startswith("local-dir:"):
        return json.loads((Path(name[len("local-dir:"):]) / OPEN_CLIP_DIR_CONFIG).read_text())["model_cfg"]
    cfg = open_clip.get_model_config(name)
    if cfg is None:
        raise SaypaintError(f"open_clip has no config for {name}", "give --clip-model as a .json config")
    return cfg


def _tensor_bytes(tensors: dict[str, torch.Tensor]) -> bytes:
    from safetensors.torch import save
    return save({k: v.detach().cpu().contiguous() for k, v in tensors.items()})


def save_model(out: Path, net, name: str, tokenizer) -> None:
    """open_clip's model folder: a Hugging Face tokenizer's files (open_clip reads them from the
    folder itself), the weights, then the configs."""
    import open_clip

    from saypaint.job.mcapio import atomic_write
    pp = dict(open_clip.get_model_preprocess_cfg(net))
    pp = {k: list(v) if isinstance(v, tuple) else v for k, v in pp.items()}
    config = {"model_cfg": model_config(name), "preprocess_cfg": pp}
    if config["model_cfg"].get("text_cfg", {}).get("hf_tokenizer_name"):
        tokenizer.tokenizer.save_pretrained(str(out))
    atomic_write(out / WEIGHTS_FILE, _tensor_bytes(net.state_dict()))
    atomic_write(out / OPEN_CLIP_DIR_CONFIG, (json.dumps(config, indent=2) + "\n").encode())


def save_state(out: Path, net, optimizer, scaler, progress: dict) -> None:
    """Weights, AdamW moments and the loop's position, for ``--resume``."""
    from saypaint.job.mcapio import atomic_write
    opt = optimizer.state_dict()
    tensors = {f"model.{k}": v for k, v in net.state_dict().items()}
    for idx, st in opt["state"].items():
        for key, value in st.items():
            tensors[f"optim.{idx}.{key}"] = value if torch.is_tensor(value) else torch.tensor(value)
    groups = [{k: v for k, v in g.items()} for g in opt["param_groups"]]
    state = dict(progress, param_groups=groups, scaler=scaler.state_dict() if scaler.is_enabled() else None)
    folder = out / RESUME_DIR
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write(folder / "state.safetensors", _tensor_bytes(tensors))
    atomic_write(folder / "state.json", (json.dumps(state, indent=1) + "\n").encode())


def load_state(out: Path, net, optimizer, scaler) -> dict:
    from safetensors.torch import load_file
    folder = out / RESUME_DIR
    try:
        state = json.loads((folder / "state.json").read_text())
        tensors = load_file(str(folder / "state.safetensors"))
    except (OSError, ValueError) as exc:
        raise SaypaintError(f"cannot read the saved run in {folder} ({type(exc).__name__})",
                            "start again without --resume") from None
    net.load_state_dict({k[6:]: v for k, v in tensors.items() if k.startswith("model.")})
    opt_state: dict = {}
    for key, value in tensors.items():
        if key.startswith("optim."):
            _, idx, name = key.split(".", 2)
            opt_state.setdefault(int(idx), {})[name] = value
    optimizer.load_state_dict({"state": opt_state, "param_groups": state.pop("param_groups")})
    if state.get("scaler"):
        scaler.load_state_dict(state["scaler"])
    return state


def _check_resumable(out: Path, cfg: FinetuneConfig, resume: bool) -> bool:
    saved = out / RESUME_DIR / "state.json"
    if not resume:
        if saved.is_file():
            raise SaypaintError(f"{out} holds an unfinished run", "pass --resume to continue it, or choose another -o")
        return False
    if not saved.is_file():
        raise SaypaintError(f"--resume: {out} holds no saved run", "start without --resume")
    before = json.loads(saved.read_text()).get("options", {})
    now = asdict(cfg)
    changed = [k for k in RESUME_KEYS if before.get(k) != now[k]]
    if changed:
        raise SaypaintError(f"--resume: the saved run used other {', '.join(changed)}",
                            "resume with the options it was started with")
    return True


def finetune(data: Path, out: Path, cfg: FinetuneConfig, *, seed: int = 0, device: str = "cpu",
             resume: bool = False, show_progress: bool = False, log=print) -> dict:
    """Train, evaluate before and after, write the model folder and ``metrics.json``; returns the metrics."""
    import open_clip
    from open_clip_train.scheduler import cosine_lr
    from tqdm.auto import tqdm

    from saypaint.job.mcapio import atomic_write
    from saypaint.run.reproducible import deterministic

    if out.exists() and not out.is_dir():
        raise SaypaintError(f"output {out} is a file", "give a folder for the model (-o DIR)")
    resuming = _check_resumable(out, cfg, resume)
    autocast = _autocast(device, cfg.precision)
    captions = read_captions(data, Path(cfg.images) if cfg.images else None, cfg.val_fraction)
    bar = (lambda it, total: tqdm(it, total=total, desc="checking pictures", leave=False)) if show_progress else \
        (lambda it, total: it)
    captions, bad = check_pictures(captions, cfg.max_bad, bar)
    log(bad.summary())
    train, val = captions.images("train"), captions.images("val")
    if not val:
        raise SaypaintError("the caption set has no validation pictures",
                            "raise --val-fraction, or mark a split in the file")
    step_batch = cfg.batch_size * cfg.accum_steps
    if len(train) < step_batch:
        raise SaypaintError(f"{len(train)} training pictures are fewer than one batch ({step_batch})",
                            "lower --batch-size or --accum-steps")
    torch.manual_seed(seed)
    net, name, start = build_model(cfg.clip_model, cfg.clip_pretrained,
                                   "" if resuming else cfg.clip_checkpoint, cfg.from_scratch or resuming)
    net = net.to(device).train()
    tokenizer = open_clip.get_tokenizer(name)
    pp = open_clip.get_model_preprocess_cfg(net)
    size = pp.get("size", net.visual.image_size)
    train_tf = open_clip.image_transform(size, is_train=True, mean=pp.get("mean"), std=pp.get("std"))
    val_tf = open_clip.image_transform(size, is_train=False, mean=pp.get("mean"), std=pp.get("std"))
    optimizer = torch.optim.AdamW(_param_groups(net, cfg.weight_decay), lr=cfg.peak_lr,
                                  betas=(cfg.beta1, cfg.beta2), eps=cfg.eps)
    scaler = torch.amp.GradScaler("cuda", enabled=device.startswith("cuda") and cfg.precision == "fp16")
    steps_per_epoch = len(train) // step_batch
    total = steps_per_epoch * cfg.epochs
    warmup = min(cfg.warmup_steps, max(0, total - 1))
    schedule = cosine_lr(optimizer, cfg.peak_lr, warmup, total)
    loss_fn = open_clip.ClipLoss()
    dataset = PictureCaptions(train, train_tf, seed, train=True)

    with deterministic(device):
        if resuming:
            progress = load_state(out, net, optimizer, scaler)
            log(f"resuming at step {progress['step']} of {total}")
        else:
            before = evaluate(net, tokenizer, val_tf, val, device, cfg.batch_size, autocast)
            progress = {"step": 0, "options": asdict(cfg), "seed": seed, "start": start, "before": before,
                        "losses": [], "train_s": 0.0, "images": 0}
            log(_recall_line("before", before))
        step = progress["step"]
        bar = tqdm(total=total, initial=step, desc="finetune-clip", disable=not show_progress, dynamic_ncols=True)
        stop_at = min(total, cfg.stop_after_steps) if cfg.stop_after_steps else total
        while step < stop_at:
            epoch, in_epoch = divmod(step, steps_per_epoch)
            dataset.epoch = epoch
            batches = epoch_batches(len(dataset), step_batch, seed, epoch)[in_epoch:steps_per_epoch]
            loader = torch.utils.data.DataLoader(dataset, batch_sampler=batches, num_workers=cfg.workers,
                                                 collate_fn=collate)
            last = time.perf_counter()
            for images, texts in loader:
                schedule(step)
                loss = train_step(net, loss_fn, optimizer, scaler, images.to(device), tokenizer(texts).to(device),
                                  cfg.accum_steps, autocast)
                step += 1
                now = time.perf_counter()
                progress["train_s"] += now - last
                progress["losses"].append(loss)
                progress["images"] += images.shape[0]
                progress["step"] = step
                bar.update(1)
                bar.set_postfix(loss=f"{loss:.3f}", img_s=f"{progress['images'] / max(progress['train_s'], 1e-9):.1f}")
                due = step % cfg.save_every == 0 if cfg.save_every else step % steps_per_epoch == 0
                if step < total and (due or step == stop_at):
                    save_state(out, net, optimizer, scaler, progress)
                last = time.perf_counter()
                if step >= stop_at:
                    break
        bar.close()
        if step < total:
            log(f"stopped at step {step} of {total}; --resume continues")
            return {"step": step, "steps": total}
        after = evaluate(net, tokenizer, val_tf, val, device, cfg.batch_size, autocast)
    log(_recall_line("after", after))
    out.mkdir(parents=True, exist_ok=True)
    save_model(out, net, name, tokenizer)
    metrics = {
        "model": name, "start": progress["start"], "seed": seed, "device": device,
        "data": {"format": captions.format, "train_pictures": len(train), "val_pictures": len(val),
                 "train_captions": sum(map(len, train.values())), "val_captions": sum(map(len, val.values())),
                 **bad.as_dict()},
        "before": progress["before"], "after": after,
        "train": {"steps": total, "epochs": cfg.epochs, "effective_batch": step_batch,
                  "images": progress["images"], "train_s": progress["train_s"],
                  "images_per_s": progress["images"] / max(progress["train_s"], 1e-9),
                  "loss_first": progress["losses"][0], "loss_last": progress["losses"][-1]},
        "files": {"config": OPEN_CLIP_DIR_CONFIG, "weights": WEIGHTS_FILE},
        "options": asdict(cfg),
    }
    atomic_write(out / METRICS_FILE, (json.dumps(metrics, indent=2) + "\n").encode())
    for f in ("state.safetensors", "state.json"):
        (out / RESUME_DIR / f).unlink(missing_ok=True)
    if (out / RESUME_DIR).is_dir():
        (out / RESUME_DIR).rmdir()
    return metrics


def _recall_line(when: str, m: dict) -> str:
    return (f"{when}: val loss {m['val_loss']:.3f}; text→image R@1/5/10 {m['t2i_r1']:.3f}/{m['t2i_r5']:.3f}/"
            f"{m['t2i_r10']:.3f}, image→text {m['i2t_r1']:.3f}/{m['i2t_r5']:.3f}/{m['i2t_r10']:.3f} "
            f"({m['pictures']} pictures, chance R@5 {m['chance_t2i_r5']:.3f})")
