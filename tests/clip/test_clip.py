"""The CLIP stages on a tiny randomly initialised open_clip model, loaded the way users load
weights (a model config file and --clip-checkpoint): no downloads, real code paths."""
import json

import numpy as np
import pytest
import torch
from PIL import Image

import saypaint
from saypaint.compiler.clip.draw import Augment, similarity
from saypaint.compiler.clip.model import load_clip
from saypaint.compiler.clip.retrieve import list_images, rank
from saypaint.errors import SaypaintError

TINY = {"embed_dim": 32,
        "vision_cfg": {"image_size": 32, "layers": 1, "width": 64, "head_width": 32, "patch_size": 8},
        "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 32, "heads": 2, "layers": 1}}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """(config path, .pt weights, .safetensors weights, the original model)."""
    import open_clip
    from safetensors.torch import save_file
    folder = tmp_path_factory.mktemp("clip")
    cfg = folder / "tiny-clip.json"
    cfg.write_text(json.dumps(TINY))
    open_clip.add_model_config(str(cfg))
    torch.manual_seed(0)
    model = open_clip.create_model("tiny-clip").eval()
    pt, st = folder / "tiny.pt", folder / "tiny.safetensors"
    torch.save(model.state_dict(), pt)
    save_file({k: v.contiguous() for k, v in model.state_dict().items()}, str(st))
    return cfg, pt, st, model


@pytest.fixture
def pictures(tmp_path):
    rng = np.random.default_rng(0)
    folder = tmp_path / "pics"
    folder.mkdir()
    for i in range(6):
        img = np.zeros((40, 48, 3), dtype=np.uint8)
        img[:] = rng.integers(0, 255, 3)
        img[rng.integers(0, 20):, rng.integers(0, 20):] = rng.integers(0, 255, 3)
        Image.fromarray(img).save(folder / f"p{i}.png")
    return folder


def test_checkpoints_load_with_matching_embeddings(tiny):
    cfg, pt, st, model = tiny
    x = torch.rand(2, 3, 32, 32)
    import open_clip
    tokens = open_clip.get_tokenizer("tiny-clip")(["a girl", "grass"])
    with torch.no_grad():
        mean = torch.tensor((0.48145466, 0.4578275, 0.40821073))[:, None, None]
        std = torch.tensor((0.26862954, 0.26130258, 0.27577711))[:, None, None]
        want_img = torch.nn.functional.normalize(model.encode_image((x - mean) / std), dim=-1)
        want_txt = torch.nn.functional.normalize(model.encode_text(tokens), dim=-1)
    for weights in (pt, st):
        clip = load_clip(str(cfg), checkpoint=str(weights))
        with torch.no_grad():
            assert torch.allclose(clip.encode_images(x), want_img, atol=1e-5)
        assert torch.allclose(clip.encode_texts(["a girl", "grass"]), want_txt, atol=1e-5)
    assert load_clip(str(cfg), checkpoint=str(pt)) is load_clip(str(cfg), checkpoint=str(pt))  # cached


def test_missing_weights_say_which_and_how_to_provide_them(monkeypatch, tmp_path):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "empty-hf"))
    with pytest.raises(SaypaintError) as err:
        load_clip("ViT-B-32", "laion2b_s34b_b79k")
    text = str(err.value)
    assert "ViT-B-32" in text and "laion2b_s34b_b79k" in text
    assert "Hugging Face cache" in text and "--clip-checkpoint" in text
    with pytest.raises(SaypaintError, match="no pretrained tag 'nope'"):
        load_clip("ViT-B-32", "nope")
    with pytest.raises(SaypaintError, match="checkpoint not found"):
        load_clip("ViT-B-32", checkpoint=str(tmp_path / "none.pt"))


def test_unreachable_hub_fails_at_once_without_trying_to_download(monkeypatch, tmp_path):
    import socket

    import open_clip

    def no_dns(*args, **kwargs):
        raise socket.gaierror(-2, "Name or service not known")

    def must_not_download(*args, **kwargs):
        raise AssertionError("tried to download although the hub cannot be reached")

    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    monkeypatch.setenv("HF_HOME", str(tmp_path / "empty-hf"))
    monkeypatch.setenv("HF_ENDPOINT", "https://hub.example.invalid")
    monkeypatch.setattr(socket, "getaddrinfo", no_dns)
    monkeypatch.setattr(open_clip, "create_model", must_not_download)
    with pytest.raises(SaypaintError, match="hub.example.invalid cannot be reached") as err:
        load_clip("ViT-B-32", "laion2b_s34b_b79k")
    assert "--clip-checkpoint" in str(err.value)


def test_retrieve_checks_the_folder_before_loading_clip(cli, tmp_path, monkeypatch):
    from saypaint.compiler.clip import model as clip_model

    def must_not_load(*args, **kwargs):
        raise AssertionError("loaded CLIP before checking --images")

    monkeypatch.setattr(clip_model, "_load", must_not_load)
    r = cli("retrieve", "a red square", "--images", tmp_path / "nowhere")
    assert r.exit_code == 2 and "image folder not found" in r.stderr
    (tmp_path / "empty").mkdir()
    r = cli("retrieve", "a red square", "--images", tmp_path / "empty")
    assert r.exit_code == 2 and "has no pictures" in r.stderr


def test_a_checkpoint_for_another_model_is_refused(tiny, tmp_path):
    cfg, pt, _, _ = tiny
    other = dict(TINY, embed_dim=16)
    other_cfg = tmp_path / "other-clip.json"
    other_cfg.write_text(json.dumps(other))
    with pytest.raises(SaypaintError, match="does not fit model other-clip"):
        load_clip(str(other_cfg), checkpoint=str(pt))


def test_retrieve_ranks_a_duplicate_first_caches_and_writes_a_sheet(tiny, pictures, tmp_path, cli):
    cfg, pt, _, _ = tiny
    clip = load_clip(str(cfg), checkpoint=str(pt))
    cache = tmp_path / "cache"
    query = tmp_path / "query.png"
    query.write_bytes((pictures / "p3.png").read_bytes())
    r = rank(clip, list_images(pictures), query_image=query, cache_dir=cache)
    assert r.paths[0].name == "p3.png" and r.scores[0] == pytest.approx(1.0, abs=1e-5)
    assert (r.hits, r.misses) == (0, 6)
    again = rank(clip, list_images(pictures), prompt="a red square", cache_dir=cache)
    assert (again.hits, again.misses) == (6, 0)  # only the text was embedded
    sheet = tmp_path / "sheet.png"
    res = cli("retrieve", "a red square", "--images", pictures, "-k", "4", "-o", sheet, "--clip-model", cfg,
              "--clip-checkpoint", pt, "--cache-dir", cache, "--json")
    assert res.exit_code == 0, res.stderr
    assert len(json.loads(res.stdout)) == 4 and Image.open(sheet).size[0] == 2 * 192
    res = cli("retrieve", "x", "--images", tmp_path / "nope", "--clip-model", cfg, "--clip-checkpoint", pt)
    assert res.exit_code == 2 and "image folder not found" in res.stderr


def test_draw_raises_the_similarity_it_optimises(tiny, tmp_path, examples):
    cfg, pt, _, _ = tiny
    job = saypaint.run_pass("motion", saypaint.load_input(examples / "prompt.txt", raster=64))
    clip = load_clip(str(cfg), checkpoint=str(pt))
    text = clip.encode_texts([job.prompt])[0]

    def score(j):
        from saypaint.compiler.render.strokes import render_strokes
        img = torch.tensor(render_strokes(j.strokes, j.canvas), dtype=torch.float32)
        torch.manual_seed(0)
        with torch.no_grad():
            return float(similarity(clip, img, text, None, 0.0, Augment(clip.image_size, 16)))

    start = saypaint.run_pass("draw", job, clip_model=str(cfg), clip_checkpoint=str(pt), strokes=24,
                              iterations=0, palette="free")
    out = saypaint.run_pass("draw", job, clip_model=str(cfg), clip_checkpoint=str(pt), strokes=24, iterations=20,
                            palette="free")
    assert score(out) > score(start) + 0.003  # deterministic scores (fixed augmentation seed)
    tied = saypaint.run_pass("draw", job, clip_model=str(cfg), clip_checkpoint=str(pt), strokes=12, iterations=10,
                             restarts=3, restart_iterations=3, keep=2, background="auto", can_runs="1")
    rgb = tied.palette.rgb_array()
    assert all(s.color == tuple(rgb[s.paint]) for s in tied.strokes)
    from saypaint.compiler.fit.can_runs import runs_per_can
    assert runs_per_can(np.array([s.paint for s in tied.strokes])) == 1        # one run per can, as asked
    assert tied.canvas.background in {tuple(c) for c in rgb}
    msgs = " ".join(m for _, m in tied.provenance.passes[-1].messages)
    assert "3 restarts" in msgs and "background:" in msgs


def test_draw_restarts_are_the_same_wherever_they_run(tiny, examples):
    from saypaint.job import jobjson
    cfg, pt, _, _ = tiny
    job = saypaint.run_pass("motion", saypaint.load_input(examples / "prompt.txt", raster=48))
    common = dict(clip_model=str(cfg), clip_checkpoint=str(pt), strokes=8, iterations=6, restarts=3,
                  restart_iterations=3, keep=2)
    jobs = {ex: saypaint.run_pass("draw", job, executor=ex, workers=2, **common) for ex in ("serial", "local", "ray")}
    texts = {ex: jobjson.dumps(j, timings=False) for ex, j in jobs.items()}
    assert texts["serial"] == texts["local"] == texts["ray"]
    assert '"executor"' not in texts["serial"].decode()          # where it ran is not part of the job
    msgs = " ".join(m for _, m in jobs["serial"].provenance.passes[-1].messages)
    scores = json.loads(msgs.split("similarities ")[1].split(";")[0])   # the three restarts', best first
    assert len(scores) == 3 and scores == sorted(scores, reverse=True) and scores[0] > scores[-1]


def test_compile_a_prompt_with_retrieval(tiny, pictures, tmp_path, cli, examples):
    cfg, pt, _, _ = tiny
    out = tmp_path / "p.mcap"
    r = cli("compile", examples / "prompt.txt", "-o", out, "--images", pictures, "--clip-model", cfg,
            "--clip-checkpoint", pt, "--backend", "none", "--set", "vectorize.strokes=16",
            "--set", "vectorize.iterations=5", "--set", "prompt.raster=48", "-q")
    assert r.exit_code == 0, r.stderr
    job = saypaint.read_job(out)
    assert [p.name for p in job.provenance.passes][:5] == ["prompt", "machine", "motion", "retrieve", "vectorize"]
    assert job.target is not None and len(job.strokes) == 16


def test_compile_a_prompt_without_weights_is_one_clear_error(cli, tmp_path, examples, monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "empty-hf"))
    out = tmp_path / "p.mcap"
    r = cli("compile", examples / "prompt.txt", "-o", out)
    assert r.exit_code == 2
    err = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "CLIP weights for ViT-B-32" in err[0] and "--clip-checkpoint" in err[0]
    assert not out.exists()
