"""CLIPDraw step rate: 256 strokes rendered at 224×224, 4 augmentations, ViT-B-32 architecture
(random weights: timing only), Adam 1.0 / 0.1 / 0.01, palette-constrained colours.

    python benchmarks/clip_draw.py [--iters 10] [--device cpu|cuda] [--json]
"""
from __future__ import annotations

import argparse
import json
import time

import torch

from saypaint.compiler.clip.config import DrawConfig
from saypaint.compiler.clip.draw import Augment, draw_step, start_run
from saypaint.compiler.clip.model import OPENAI_MEAN, OPENAI_STD, Clip
from saypaint.compiler.fit.raster import FitSettings
from saypaint.job.ir import Canvas, Job
from saypaint.palettes import load_palette


def random_clip(device: str) -> Clip:
    import open_clip
    net = open_clip.create_model("ViT-B-32", pretrained=None, device=device).eval()
    for p in net.parameters():
        p.requires_grad_(False)
    return Clip(net, open_clip.get_tokenizer("ViT-B-32"), torch.tensor(OPENAI_MEAN, device=device),
                torch.tensor(OPENAI_STD, device=device), 224, "ViT-B-32|random", device)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iters", type=int, default=10)
    ap.add_argument("--strokes", type=int, default=256)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    device = args.device
    clip = random_clip(device)
    job = Job(canvas=Canvas(width_m=0.6, height_m=0.6, raster_width=224, raster_height=224),
              prompt="A small girl on the grass play")
    cfg = DrawConfig(strokes=args.strokes, iterations=args.iters + 2)
    cans = torch.tensor(load_palette("default-24").rgb_array(), dtype=torch.float32, device=device)
    ppm = job.canvas.pixels_per_m
    settings = FitSettings(iterations=cfg.iterations, min_width_px=cfg.min_width_m * ppm,
                           max_width_px=cfg.max_width_m * ppm, learn_opacity=False, profile="spray",
                           palette=tuple(map(tuple, cans.cpu().tolist())), tau_end=0.02)
    bg = torch.ones(3, device=device)
    text = clip.encode_texts([job.prompt])[0]
    run = start_run(cfg, job, settings, cans, bg, torch.Generator().manual_seed(0), device)
    augment = Augment(224, 4)
    draw_step(run, 0, cfg.iterations, cfg, settings, clip, text, None, cans, bg, augment, 224, 224)  # warm-up
    if device == "cuda":
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for it in range(1, args.iters + 1):
        draw_step(run, it, cfg.iterations, cfg, settings, clip, text, None, cans, bg, augment, 224, 224)
    if device == "cuda":
        torch.cuda.synchronize()
    rate = args.iters / (time.perf_counter() - t0)
    out = {"device": device, "iters_per_s": rate}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"device {device}, {args.threads} threads: {rate:.3f} steps/s ({1 / rate:.2f} s per step) for "
              f"{args.strokes} strokes at 224×224, 4 augmentations, ViT-B-32")


if __name__ == "__main__":
    main()
