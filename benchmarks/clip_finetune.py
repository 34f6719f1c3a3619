"""Fine-tuning throughput and the synthetic model's recall.

(a) Images per second of ``finetune-clip``'s training step for ViT-B-32 and RN50 (random weights,
batch 64, 224 px pictures from ``make-captions``), and of open_clip's own training script
(``python -m open_clip_train.main``, from the ``open_clip_torch[training]`` extra) on the same
model, batch, pictures and worker count, where it is installed. The first step of each is a warm-up
and is not counted. (b) The README's synthetic model: ``make-captions``, ``finetune-clip``
from scratch with the README's options, its validation recall@5 (text→image) against chance, and
the wall time of training.

    python benchmarks/clip_finetune.py [--steps 4] [--device cpu|cuda] [--archs ViT-B-32 RN50]
                                       [--skip-open-clip-train] [--skip-small] [--json]
"""
from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

from saypaint.compiler.clip.finetune import _autocast, _param_groups, finetune, train_step
from saypaint.compiler.clip.model import build_model
from saypaint.compiler.clip.synthetic import make_caption_set
from saypaint.compiler.clip.training_config import CaptionSetConfig, FinetuneConfig
from saypaint.compiler.clip.training_data import PictureCaptions, collate, epoch_batches

ARCHS = ("ViT-B-32", "RN50")
BATCH = 64
WORKERS = 2
# The README's quick start (keep in step with it).
SMALL = dict(clip_model=str(Path(__file__).parents[1] / "examples" / "clip-shapes.json"), from_scratch=True,
             epochs=8, batch_size=64, lr=1e-3, warmup_steps=50)


def saypaint_rate(arch: str, data: Path, steps: int, device: str) -> float:
    """Images/s of finetune-clip's step (the same loader, loss, accumulation and schedule code)."""
    import open_clip
    from open_clip_train.scheduler import cosine_lr

    from saypaint.compiler.clip.captions import read_captions
    torch.manual_seed(0)
    net, name, _ = build_model(arch, from_scratch=True)
    net = net.to(device).train()
    pp = open_clip.get_model_preprocess_cfg(net)
    tf = open_clip.image_transform(pp["size"], is_train=True, mean=pp["mean"], std=pp["std"])
    tokenizer = open_clip.get_tokenizer(name)
    images = read_captions(data, val_fraction=0.01).images()
    dataset = PictureCaptions(images, tf, 0, train=True)
    batches = epoch_batches(len(dataset), BATCH, 0, 0)[:steps + 1]
    loader = torch.utils.data.DataLoader(dataset, batch_sampler=batches, num_workers=WORKERS, collate_fn=collate)
    opt = torch.optim.AdamW(_param_groups(net, 0.2), lr=1e-5, betas=(0.9, 0.98), eps=1e-6)
    schedule = cosine_lr(opt, 1e-5, 1, len(batches))
    scaler = torch.amp.GradScaler("cuda", enabled=False)
    loss_fn = open_clip.ClipLoss()
    autocast = _autocast(device, "auto")
    times = []
    last = time.perf_counter()
    for step, (x, texts) in enumerate(loader):
        schedule(step)
        train_step(net, loss_fn, opt, scaler, x.to(device), tokenizer(texts).to(device), 1, autocast)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        now = time.perf_counter()
        times.append(now - last)
        last = now
    print(f"{arch} finetune-clip step s: {' '.join(f'{t:.1f}' for t in times)}", file=sys.stderr)
    return BATCH / statistics.median(times[1:])


def open_clip_train_rate(arch: str, data: Path, steps: int, device: str, logs: Path) -> float | None:
    """Images/s that open_clip's training script logs per step (its 'Batch (t)' time)."""
    try:
        import open_clip_train.main  # noqa: F401  (needs the [training] extra: pandas, webdataset …)
    except ImportError:
        return None
    absolute = logs / f"{arch}.csv"
    text = data.read_text().splitlines()
    absolute.write_text("\n".join([text[0]] + [f"{data.parent / line.split(',', 1)[0]},{line.split(',', 1)[1]}"
                                               for line in text[1:]]) + "\n")
    cmd = [sys.executable, "-m", "open_clip_train.main", "--train-data", str(absolute), "--dataset-type", "csv",
           "--csv-separator", ",", "--csv-img-key", "filepath", "--csv-caption-key", "caption",
           "--model", arch, "--batch-size", str(BATCH), "--epochs", "1", "--workers", str(WORKERS),
           "--lr", "1e-5", "--warmup", "1", "--precision", "amp" if device.startswith("cuda") else "fp32",
           "--log-every-n-steps", "1", "--save-frequency", "0", "--logs", str(logs), "--name", f"bench-{arch}",
           "--report-to", "", "--seed", "0", "--train-num-samples", str(BATCH * (steps + 1))]
    if not device.startswith("cuda"):
        cmd += ["--device", "cpu"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    out = run.stdout + run.stderr
    batch_times = [float(t) for t in re.findall(r"Batch \(t\): ([0-9.]+)", out)]
    if run.returncode != 0 or len(batch_times) < 2:
        print(out[-2000:], file=sys.stderr)
        return None
    print(f"{arch} open_clip_train step s: {' '.join(f'{t:.1f}' for t in batch_times)}", file=sys.stderr)
    return BATCH / statistics.median(batch_times[1:])


def small_model(folder: Path, device: str) -> dict:
    t0 = time.perf_counter()
    data = make_caption_set(folder / "shapes", CaptionSetConfig())
    made = time.perf_counter() - t0
    t0 = time.perf_counter()
    m = finetune(data, folder / "model", FinetuneConfig(**SMALL), device=device, log=lambda s: None)
    return {"recall_at_5_t2i": m["after"]["t2i_r5"], "chance_at_5": m["after"]["chance_t2i_r5"],
            "recall_at_5_i2t": m["after"]["i2t_r5"], "recall_at_5_t2i_before": m["before"]["t2i_r5"],
            "train_s": time.perf_counter() - t0, "make_captions_s": made,
            "images_per_s": m["train"]["images_per_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=4, help="timed steps per model (after one warm-up step)")
    ap.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    ap.add_argument("--skip-open-clip-train", action="store_true")
    ap.add_argument("--skip-small", action="store_true")
    ap.add_argument("--archs", nargs="+", default=list(ARCHS), choices=ARCHS)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = make_caption_set(tmp / "big", CaptionSetConfig(images=BATCH * (args.steps + 1) + 8, size=224,
                                                              captions_per_image=1))
        rates, reference = {}, {}
        for arch in args.archs:
            rates[arch] = saypaint_rate(arch, data, args.steps, args.device)
            if not args.skip_open_clip_train:
                reference[arch] = open_clip_train_rate(arch, data, args.steps, args.device, tmp)
        out = {"images_per_s": rates, "device": args.device, "batch": BATCH, "workers": WORKERS,
               "threads": torch.get_num_threads()}
        if reference:
            out["open_clip_train_images_per_s"] = reference
            out["open_clip_train_over_saypaint"] = {a: (reference[a] / rates[a] if reference[a] else None)
                                                    for a in args.archs}
        if not args.skip_small:
            out["small_model"] = small_model(tmp, args.device)
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for arch in args.archs:
        ref = reference.get(arch)
        print(f"{arch}: finetune-clip {rates[arch]:.2f} images/s" +
              (f", open_clip_train {ref:.2f} images/s ({ref / rates[arch]:.2f}×)" if ref else ""))
    if "small_model" in out:
        s = out["small_model"]
        print(f"small model: recall@5 text→image {s['recall_at_5_t2i']:.3f} (chance {s['chance_at_5']:.3f}, "
              f"{s['recall_at_5_t2i'] / s['chance_at_5']:.1f}×), trained in {s['train_s']:.0f} s")


if __name__ == "__main__":
    main()
