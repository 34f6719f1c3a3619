"""Retrieval recall of a CLIP on a caption split, both ways, as the CLIP papers report it:
text→image (each caption: is its picture among the k best pictures?) and image→text (each
picture: is one of its captions among the k best captions?), and the contrastive loss of
(picture, first caption) batches.
"""
from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F

from saypaint.compiler.clip.training_data import PictureCaptions, collate

KS = (1, 5, 10)


@torch.no_grad()
def embed_split(net, tokenizer, transform, images: dict[Path, list[str]], device: str, batch_size: int = 64,
                autocast=None):
    """Unit embeddings of every picture and every caption; ``owner[j]`` is caption j's picture."""
    data = PictureCaptions(images, transform, seed=0, train=False)
    loader = torch.utils.data.DataLoader(data, batch_size=batch_size, shuffle=False, collate_fn=collate)
    pics = []
    for x, _ in loader:
        with autocast():
            pics.append(F.normalize(net.encode_image(x.to(device)).float(), dim=-1))
    captions = [c for cs in data.captions for c in cs]
    owner = torch.tensor([i for i, cs in enumerate(data.captions) for _ in cs], device=device)
    texts = []
    for i in range(0, len(captions), batch_size):
        with autocast():
            texts.append(F.normalize(net.encode_text(tokenizer(captions[i:i + batch_size]).to(device)).float(), dim=-1))
    return torch.cat(pics), torch.cat(texts), owner


def recalls(pics: torch.Tensor, texts: torch.Tensor, owner: torch.Tensor) -> dict[str, float]:
    sim = texts @ pics.T                              # captions × pictures
    out = {}
    n_pics = pics.shape[0]
    # text → image: the rank of the caption's own picture among all pictures
    own = sim.gather(1, owner[:, None])
    t2i_rank = (sim > own).sum(1)
    # image → text: the best rank any of the picture's captions reaches
    by_pic = sim.T                                    # pictures × captions
    order = by_pic.argsort(dim=1, descending=True, stable=True)
    hit = owner[order] == torch.arange(n_pics, device=pics.device)[:, None]
    i2t_rank = hit.float().argmax(1)
    for k in KS:
        out[f"t2i_r{k}"] = float((t2i_rank < k).float().mean())
        out[f"i2t_r{k}"] = float((i2t_rank < k).float().mean())
    out["chance_t2i_r5"] = min(1.0, 5 / n_pics)
    return out


@torch.no_grad()
def contrastive_loss(net, pics: torch.Tensor, texts: torch.Tensor, owner: torch.Tensor, batch_size: int) -> float:
    """The mean ClipLoss over (picture, its first caption) batches in file order."""
    import open_clip
    first = torch.tensor([int((owner == i).nonzero()[0]) for i in range(pics.shape[0])], device=pics.device)
    scale = net.logit_scale.exp().float()
    loss_fn = open_clip.ClipLoss()
    losses, weights = [], []
    for i in range(0, pics.shape[0], batch_size):
        p, t = pics[i:i + batch_size], texts[first[i:i + batch_size]]
        if p.shape[0] < 2:
            continue
        losses.append(float(loss_fn(p, t, scale)))
        weights.append(p.shape[0])
    return sum(l * w for l, w in zip(losses, weights)) / max(1, sum(weights))


def evaluate(net, tokenizer, transform, images: dict[Path, list[str]], device: str, batch_size: int = 64,
             autocast=None) -> dict[str, float]:
    """Recall@1/5/10 both ways and the validation loss of ``net`` on ``images`` ({picture: captions})."""
    from contextlib import nullcontext
    autocast = autocast or nullcontext
    was_training = net.training
    net.eval()
    try:
        pics, texts, owner = embed_split(net, tokenizer, transform, images, device, batch_size, autocast)
        out = recalls(pics, texts, owner)
        out["val_loss"] = contrastive_loss(net, pics, texts, owner, batch_size)
    finally:
        net.train(was_training)
    out["pictures"] = pics.shape[0]
    out["captions"] = texts.shape[0]
    return out
