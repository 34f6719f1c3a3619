"""finetune-clip, eval-clip and make-captions on a small synthetic caption set and a tiny open_clip
model trained here from scratch: the real training loop, the real loaders, no downloaded weights."""
import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

import saypaint
from saypaint.compiler.clip.captions import read_captions
from saypaint.compiler.clip.finetune import finetune
from saypaint.compiler.clip.synthetic import make_caption_set
from saypaint.compiler.clip.training_config import CaptionSetConfig, FinetuneConfig
from saypaint.errors import SaypaintError

TINY = {"embed_dim": 64,
        "vision_cfg": {"image_size": 32, "layers": 2, "width": 64, "head_width": 32, "patch_size": 8},
        "text_cfg": {"context_length": 24, "vocab_size": 49408, "width": 64, "heads": 2, "layers": 2}}
TRAIN = dict(from_scratch=True, epochs=10, batch_size=32, lr=2e-3, warmup_steps=10, workers=0)


@pytest.fixture(scope="module")
def shapes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shapes")
    csv_path = make_caption_set(folder, CaptionSetConfig(images=360, size=32, captions_per_image=4, seed=1))
    model_cfg = folder / "tiny-shapes.json"
    model_cfg.write_text(json.dumps(TINY))
    return csv_path, model_cfg


@pytest.fixture(scope="module")
def trained(shapes, tmp_path_factory):
    csv_path, model_cfg = shapes
    out = tmp_path_factory.mktemp("model")
    metrics = finetune(csv_path, out, FinetuneConfig(clip_model=str(model_cfg), **TRAIN), seed=3, log=lambda m: None)
    return out, metrics


def _weights(folder: Path) -> bytes:
    return (folder / "open_clip_model.safetensors").read_bytes()


def test_training_lowers_the_loss_and_raises_recall_far_above_chance(trained):
    out, m = trained
    before, after = m["before"], m["after"]
    assert after["val_loss"] < before["val_loss"] - 0.3
    assert after["t2i_r5"] > before["t2i_r5"] + 0.05
    assert after["t2i_r5"] >= 3 * after["chance_t2i_r5"]
    assert after["i2t_r5"] > before["i2t_r5"]
    assert m["data"]["val_pictures"] == 36 and m["data"]["train_pictures"] == 324
    written = json.loads((out / "metrics.json").read_text())
    assert written["after"]["t2i_r5"] == pytest.approx(after["t2i_r5"])
    assert not (out / "resume").exists()


def test_resumed_run_gives_the_same_weights_as_one_run(shapes, trained, tmp_path):
    """On the CPU the same data and seed give the same weights: stopped after 7 steps with two
    loader workers, then resumed, the run ends with exactly the bytes of the uninterrupted one."""
    csv_path, model_cfg = shapes
    cfg = FinetuneConfig(clip_model=str(model_cfg), **dict(TRAIN, workers=2), stop_after_steps=7, save_every=3)
    partial = finetune(csv_path, tmp_path, cfg, seed=3, log=lambda m: None)
    assert partial == {"step": 7, "steps": 100}
    assert (tmp_path / "resume" / "state.safetensors").is_file() and not (tmp_path / "metrics.json").exists()
    with pytest.raises(SaypaintError, match="unfinished run"):
        finetune(csv_path, tmp_path, cfg, seed=3, log=lambda m: None)
    with pytest.raises(SaypaintError, match="other lr"):
        finetune(csv_path, tmp_path, FinetuneConfig(clip_model=str(model_cfg), **dict(TRAIN, lr=1e-3)), seed=3,
                 resume=True, log=lambda m: None)
    finetune(csv_path, tmp_path, FinetuneConfig(clip_model=str(model_cfg), **TRAIN), seed=3, resume=True,
             log=lambda m: None)
    assert _weights(tmp_path) == _weights(trained[0])


def test_the_model_folder_loads_in_open_clip_retrieve_and_draw(trained, shapes, tmp_path, cli):
    import open_clip
    out, _ = trained
    net = open_clip.create_model(f"local-dir:{out}")
    from saypaint.compiler.clip.model import load_clip
    clip = load_clip(str(out / "open_clip_config.json"), checkpoint=str(out / "open_clip_model.safetensors"))
    ref = dict(net.state_dict())
    assert all(torch.equal(v, ref[k]) for k, v in clip.model.state_dict().items())
    images = shapes[0].parent / "images"
    r = cli("retrieve", "a red circle", "--images", images, "--clip-dir", out, "-k", "4", "--json",
            "--cache-dir", tmp_path / "cache")
    assert r.exit_code == 0, r.stderr
    assert len(json.loads(r.stdout)) == 4
    prompt = tmp_path / "p.txt"
    prompt.write_text("a red circle above green grass")
    job = tmp_path / "p.mcap"
    r = cli("compile", prompt, "-o", job, "--clip-dir", out, "--backend", "none", "--stop-after", "draw",
            "--set", "draw.strokes=8", "--set", "draw.iterations=3", "--set", "prompt.raster=48", "-q")
    assert r.exit_code == 0, r.stderr
    assert len(saypaint.read_job(job).strokes) == 8
    r = cli("compile", prompt, "-o", job, "--clip-dir", tmp_path / "nowhere", "--backend", "none", "-q")
    assert r.exit_code == 2 and "CLIP model folder not found" in r.stderr


def _dominance(job) -> tuple[float, float]:
    """How much redder and how much bluer than the other two channels the painting is, on average."""
    from saypaint.compiler.render.strokes import render_strokes
    img = np.asarray(render_strokes(job.strokes, job.canvas, profile="spray"))
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return float(np.clip(r - np.maximum(g, b), 0, 1).mean()), float(np.clip(b - np.maximum(r, g), 0, 1).mean())


def test_draw_paints_the_colour_the_prompt_names(trained, tmp_path):
    out, _ = trained
    shares = {}
    for colour in ("red", "blue"):
        prompt = tmp_path / f"{colour}.txt"
        prompt.write_text(f"a {colour} square on the white snow")
        job = saypaint.run_pass("motion", saypaint.load_input(prompt, raster=64))
        drawn = saypaint.run_pass("draw", job, clip_dir=str(out), strokes=16, iterations=40, palette="free",
                                  seed=0)
        shares[colour] = _dominance(drawn)
    red_on_red, blue_on_red = shares["red"]
    red_on_blue, blue_on_blue = shares["blue"]
    assert red_on_red > 1.5 * red_on_blue + 0.004, shares
    assert blue_on_blue > 1.5 * blue_on_red + 0.004, shares


def _write_formats(csv_path: Path, folder: Path) -> dict[str, Path]:
    rows = list(csv.DictReader(csv_path.open()))
    by_image: dict[str, list[dict]] = {}
    for r in rows:
        by_image.setdefault(Path(r["filepath"]).name, []).append(r)
    token = folder / "results_20130124.token"
    token.write_text("".join(f"{name}#{i}\t{r['caption']}\n" for name, rs in by_image.items()
                             for i, r in enumerate(rs)))
    results = folder / "results.csv"
    results.write_text("image_name| comment_number| comment\n" + "".join(
        f"{name}| {i}| {r['caption']}\n" for name, rs in by_image.items() for i, r in enumerate(rs)))
    karpathy = folder / "dataset_flickr30k.json"
    karpathy.write_text(json.dumps({"dataset": "flickr30k", "images": [
        {"filename": name, "split": rs[0]["split"], "sentences": [{"raw": r["caption"]} for r in rs]}
        for name, rs in by_image.items()]}))
    plain = folder / "train.csv"
    plain.write_text("filepath\tcaption\n" + "".join(f"{Path(r['filepath']).name}\t{r['caption']}\n" for r in rows))
    return {"flickr-token": token, "flickr-results": results, "karpathy": karpathy, "csv": plain}


def test_every_caption_format_reads_to_the_same_pairs(tmp_path):
    csv_path = make_caption_set(tmp_path / "set", CaptionSetConfig(images=12, size=32, seed=2))
    images = tmp_path / "set" / "images"
    want = {(p.image.resolve(), p.caption) for p in read_captions(csv_path).pairs}
    assert len(want) >= 50
    for fmt, path in _write_formats(csv_path, tmp_path).items():
        got = read_captions(path, images=images)
        assert got.format == fmt
        assert {(p.image.resolve(), p.caption) for p in got.pairs} == want, fmt
    splits = {p.image.name: p.split for p in read_captions(tmp_path / "dataset_flickr30k.json", images).pairs}
    assert sorted(set(splits.values())) == ["train", "val"]
    hashed = read_captions(tmp_path / "results_20130124.token", images, val_fraction=0.5)
    again = read_captions(tmp_path / "results.csv", images, val_fraction=0.5)
    assert {p.image: p.split for p in hashed.pairs} == {p.image: p.split for p in again.pairs}


def test_bad_data_is_counted_named_and_refused_above_max_bad(tmp_path, cli):
    csv_path = make_caption_set(tmp_path, CaptionSetConfig(images=20, size=32, seed=4))
    (tmp_path / "images" / "000003.png").unlink()
    (tmp_path / "images" / "000007.png").write_bytes(b"\x89PNG\r\n\x1a\n not a picture")
    with csv_path.open("a") as f:
        f.write("images/000001.png,   ,train\n")
    r = cli("eval-clip", csv_path, "--clip-model", "nope-model")
    assert r.exit_code == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "1 missing pictures (000003.png)" in err[0] and "1 corrupt pictures (000007.png)" in err[0]
    assert "1 empty captions" in err[0] and "11 of 101 captions" in err[0] and "--max-bad" in err[0]
    r = cli("eval-clip", csv_path, "--max-bad", "0.2", "--clip-model", "nope-model")
    assert r.exit_code == 2 and "unknown CLIP model 'nope-model'" in r.stderr  # the data passed
    for content, message in ((b"", "is empty"), (b"\xff\xfe\x00garbage", "cannot read caption file"),
                             (b"just some words\n", "cannot tell the format"),
                             (b"{\"images\": 3}", "has no 'images' list")):
        bad = tmp_path / "bad.txt"
        bad.write_bytes(content)
        r = cli("finetune-clip", bad, "-o", tmp_path / "m", "--from-scratch")
        assert r.exit_code == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    r = cli("finetune-clip", tmp_path / "none.csv", "-o", tmp_path / "m")
    assert r.exit_code == 2 and "not found" in r.stderr
    assert not (tmp_path / "m").exists()


def test_eval_clip_prints_recall_both_ways(trained, shapes, cli):
    out, m = trained
    r = cli("eval-clip", shapes[0], "--clip-dir", out, "--json")
    assert r.exit_code == 0, r.stderr
    figures = json.loads(r.stdout)
    for key in ("t2i_r1", "t2i_r5", "t2i_r10", "i2t_r1", "i2t_r5", "i2t_r10"):
        assert figures[key] == pytest.approx(m["after"][key], abs=1e-6), key
    assert figures["pictures"] == 36


def test_make_captions_is_deterministic_and_the_cli_writes_the_set(tmp_path, cli):
    r = cli("make-captions", tmp_path / "a", "--images", "12", "--size", "32")
    assert r.exit_code == 0, r.stderr
    make_caption_set(tmp_path / "b", CaptionSetConfig(images=12, size=32))
    for name in ["captions.csv"] + [f"images/{i:06d}.png" for i in range(12)]:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    rows = list(csv.DictReader((tmp_path / "a" / "captions.csv").open()))
    assert len(rows) == 60 and {r["split"] for r in rows} == {"train", "val"}
    assert not any(" a orange" in r["caption"] or " a aqua" in r["caption"] for r in rows)
    r = cli("make-captions", tmp_path / "c", "--images", "0")
    assert r.exit_code == 2 and "images" in r.stderr


def test_a_hugging_face_text_tower_without_transformers_is_one_clear_error(tmp_path, monkeypatch):
    import open_clip.hf_model
    monkeypatch.setattr(open_clip.hf_model, "transformers", None)
    cfg = tmp_path / "rn-hf.json"
    cfg.write_text((Path(__file__).parents[2] / "examples" / "clip-rn50-distilbert.json").read_text())
    from saypaint.compiler.clip.model import build_model
    with pytest.raises(SaypaintError, match="Hugging Face text tower, and transformers is not installed"):
        build_model(str(cfg), from_scratch=True)


def test_a_hugging_face_text_tower_trains_from_a_local_folder(tmp_path, shapes):
    """The report's shape (ResNet image tower, DistilBERT text tower) at toy size, with the text
    tower's files in a local folder as the Hugging Face cache would hold them."""
    transformers = pytest.importorskip("transformers")
    words = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"] + sorted(
        {w for p in read_captions(shapes[0]).pairs for w in p.caption.replace(",", " ").split()})
    hf = tmp_path / "tiny-distilbert"
    hf.mkdir()
    (hf / "vocab.txt").write_text("\n".join(words) + "\n")
    transformers.BertTokenizerFast(vocab_file=str(hf / "vocab.txt")).save_pretrained(str(hf))
    torch.manual_seed(0)
    bert = transformers.DistilBertModel(transformers.DistilBertConfig(
        vocab_size=len(words), dim=32, n_layers=1, n_heads=2, hidden_dim=64, max_position_embeddings=64))
    bert.save_pretrained(str(hf))
    cfg = tmp_path / "rn-hf-tiny.json"
    cfg.write_text(json.dumps({
        "embed_dim": 32, "vision_cfg": {"image_size": 32, "layers": [1, 1, 1, 1], "width": 16, "patch_size": None},
        "text_cfg": {"hf_model_name": str(hf), "hf_tokenizer_name": str(hf), "hf_proj_type": "linear",
                     "hf_pooler_type": "mean_pooler", "context_length": 24}}))
    m = finetune(shapes[0], tmp_path / "model", FinetuneConfig(clip_model=str(cfg), from_scratch=True, epochs=1,
                                                               batch_size=32, workers=0, lr=1e-3),
                 log=lambda m: None)
    assert m["train"]["loss_last"] < m["train"]["loss_first"]
    from saypaint.compiler.clip.config import ClipOptions
    clip = ClipOptions(clip_dir=str(tmp_path / "model")).clip("cpu")
    assert clip.encode_texts(["a red circle", "blue sea"]).shape == (2, 32)


def test_accumulated_micro_batches_take_the_step_of_the_whole_batch(shapes):
    """open_clip's accumulation: two micro-batches of 8 against each other's cached features give
    the optimiser step one batch of 16 gives (the contrastive loss sees all 16 as negatives)."""
    import open_clip

    from saypaint.compiler.clip.finetune import _param_groups, train_step
    from saypaint.compiler.clip.model import build_model
    csv_path, model_cfg = shapes
    torch.manual_seed(0)
    images = torch.rand(16, 3, 32, 32)
    texts = [p.caption for p in read_captions(csv_path).pairs[:16]]
    after = []
    for accum in (1, 2):
        torch.manual_seed(5)
        net, name, _ = build_model(str(model_cfg), from_scratch=True)
        opt = torch.optim.SGD(_param_groups(net, 0.0), lr=0.5)
        scaler = torch.amp.GradScaler("cuda", enabled=False)
        from contextlib import nullcontext
        loss = train_step(net, open_clip.ClipLoss(), opt, scaler, images, open_clip.get_tokenizer(name)(texts),
                          accum, nullcontext)
        after.append((loss, {k: v.clone() for k, v in net.state_dict().items()}))
    (loss1, w1), (loss2, w2) = after
    moved = max(float((w1[k] - v).abs().max()) for k, v in w2.items())
    assert loss2 == pytest.approx(loss1, rel=1e-5)
    assert moved < 1e-5
    torch.manual_seed(5)
    fresh, _, _ = build_model(str(model_cfg), from_scratch=True)
    assert max(float((w1[k] - v).abs().max()) for k, v in fresh.state_dict().items()) > 1e-3  # the step moved
