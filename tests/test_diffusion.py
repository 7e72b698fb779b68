"""Diffusion head and style adapter: sampling matches the diffusers noise process, the
zero-initialised adapter changes nothing until trained, any length works, bad style input
is refused, fp16 files round-trip, training runs and resumes, the pipeline uses the head."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.eval.bench.diffusion import clip_metrics, part_discontinuity
from smoogpt.refine.corruption import CorruptionConfig, TokenCorruptor
from smoogpt.refine.head import DiffusionConfig, DiffusionHead
from smoogpt.refine.latents import encoder_latents, split, unify
from smoogpt.tokenizer.model import PartTokenizer
from smoogpt.train.diffusion import (EncodedTake, StylePairSampler, check_no_heldout, load_recipe, resample_tokens, train_diffusion)
from smoogpt.train.tokenizer import load_recipe as load_tokenizer_recipe
from tests.tiny import REPO, TINY_TOKENIZER, tiny_head

TINY = REPO / "configs" / "diffusion_tiny.json"
SHIPPED_TOKENIZER = REPO / "assets" / "tokenizer"


@pytest.fixture(scope="module")
def tokenizer() -> PartTokenizer:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    return PartTokenizer(load_tokenizer_recipe(TINY_TOKENIZER)[0]).eval()


def random_latents(tokenizer, n: int, seed: int = 0, batch: int | None = None) -> dict:
    g = torch.Generator().manual_seed(seed)
    shape = (n,) if batch is None else (batch, n)
    tokens = {p: torch.randint(0, tokenizer.config.codebook_sizes[p], shape, generator=g) for p in sk.PART_NAMES}
    return tokenizer.latents(tokens)


def style_motion(frames: int = 30, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(frames, sk.FEATURE_DIM)).astype(np.float32)


# --- sampling ---------------------------------------------------------------------------
@pytest.mark.parametrize("sampler", ["ddim", "dpm"])
@pytest.mark.parametrize("prediction_type", ["epsilon", "sample", "v_prediction"])
def test_sampler_recovers_the_clean_latent_with_an_oracle_denoiser(tokenizer, sampler, prediction_type):
    """Round trip through the diffusers noise process: a denoiser that answers exactly what
    the training loss asks for (given the true x0) makes the sampler land on x0."""
    head = tiny_head(tokenizer, sampler=sampler, prediction_type=prediction_type, sampling_steps=8,
                     residual=prediction_type == "sample")
    noise_process = head.noise_scheduler()
    alphas = noise_process.alphas_cumprod
    x0 = torch.randn(2, 7, head.config.latent_dim, generator=torch.Generator().manual_seed(1))

    def oracle(z_t, t, z_cond, style=None):
        a = alphas[t].view(-1, 1, 1).to(z_t.dtype)
        eps = (z_t - a.sqrt() * x0) / (1 - a).sqrt()
        if prediction_type == "epsilon":
            return eps
        if prediction_type == "sample":
            return x0
        return a.sqrt() * eps - (1 - a).sqrt() * x0

    head.predict = oracle
    out = head.sample(torch.zeros_like(x0), seed=3)
    assert torch.allclose(out, x0, atol=1e-3), float((out - x0).abs().max())


def test_training_steps_lower_the_denoising_loss(tokenizer):
    """A few optimiser steps on one fixed batch lower the DDPM loss (the loss is wired to the
    parameters and the noise process)."""
    from smoogpt.train.diffusion import denoising_loss

    head = tiny_head(tokenizer).train()
    scheduler = head.noise_scheduler()
    clean = torch.randn(4, 6, head.config.latent_dim, generator=torch.Generator().manual_seed(0))
    cond = clean + 0.3 * torch.randn(clean.shape, generator=torch.Generator().manual_seed(1))
    mask = torch.ones(4, 6, dtype=torch.bool)
    t = torch.tensor([10, 40, 70, 95])
    opt = torch.optim.Adam(head.base_parameters(), lr=3e-3)

    def loss() -> torch.Tensor:
        return denoising_loss(head, scheduler, clean, cond, mask, torch.Generator().manual_seed(5), t=t)

    first = float(loss().detach())
    for _ in range(30):
        opt.zero_grad()
        loss().backward()
        opt.step()
    assert float(loss().detach()) < 0.7 * first


def test_fresh_residual_head_is_the_identity(tokenizer):
    """z_0 = code vectors + a zero-initialised correction: before training the head returns
    its input exactly, whatever the seed."""
    head = tiny_head(tokenizer, untrained_output=True)
    latents = random_latents(tokenizer, 6)
    for seed in (0, 1):
        out = head.refine(latents, seed=seed)
        assert all(torch.allclose(out[p], latents[p], atol=1e-5) for p in sk.PART_NAMES)


# --- style adapter ----------------------------------------------------------------------
def test_zero_initialised_adapter_leaves_outputs_unchanged(tokenizer):
    head = tiny_head(tokenizer)
    head.adapter_steps.fill_(1)   # pretend it trained, so style input is accepted
    latents = random_latents(tokenizer, 9)
    plain = head.refine(latents, seed=4)
    styled = head.refine(latents, seed=4, style_features=style_motion(), guidance=2.0)
    for part in sk.PART_NAMES:
        assert torch.equal(plain[part], styled[part])
    # The branch is live: once its output layer is not zero, the style changes the result.
    with torch.no_grad():
        for branch in head.adapter.branch:
            branch.zero_out.weight.normal_(0, 0.5)
    moved = head.refine(latents, seed=4, style_features=style_motion(), guidance=2.0)
    assert any(not torch.allclose(plain[p], moved[p]) for p in sk.PART_NAMES)
    again = head.refine(latents, seed=4)   # without a style, the branch is skipped
    assert all(torch.equal(plain[p], again[p]) for p in sk.PART_NAMES)


def test_guidance_zero_is_the_base_head(tokenizer):
    head = tiny_head(tokenizer)
    head.adapter_steps.fill_(1)
    with torch.no_grad():
        for branch in head.adapter.branch:
            branch.zero_out.weight.normal_(0, 0.5)
    latents = random_latents(tokenizer, 5)
    base = head.refine(latents, seed=1)
    zero = head.refine(latents, seed=1, style_features=style_motion(), guidance=0.0)
    assert all(torch.equal(base[p], zero[p]) for p in sk.PART_NAMES)


def test_style_encoder_takes_any_length_and_ignores_padding(tokenizer):
    head = tiny_head(tokenizer)
    motion = style_motion(37)
    alone = head.encode_style(motion)
    padded = np.concatenate([motion, style_motion(11, seed=9)])
    mask = torch.zeros(1, len(padded), dtype=torch.bool)
    mask[0, :len(motion)] = True
    # Stride-2 convolutions see the first padded frame next to the last real one, so the
    # pooled vector is close to, not equal to, the unpadded one.
    masked = head.encode_style(torch.from_numpy(padded)[None], mask)
    assert alone.shape == (1, head.config.style_dim)
    assert torch.allclose(alone, masked, atol=0.05)
    for frames in (8, 9, 240):
        assert head.encode_style(style_motion(frames)).shape == (1, head.config.style_dim)


@pytest.mark.parametrize("bad, message", [
    (np.zeros((30, 22, 3), dtype=np.float32), "shape"),
    (np.zeros((30, 100), dtype=np.float32), "shape"),
    (np.zeros((3, sk.FEATURE_DIM), dtype=np.float32), "too short"),
    (np.full((30, sk.FEATURE_DIM), np.nan, dtype=np.float32), "NaN"),
    (np.zeros((30, sk.FEATURE_DIM), dtype=np.int64), "floating"),
])
def test_bad_style_motion_is_refused(tokenizer, bad, message):
    head = tiny_head(tokenizer)
    head.adapter_steps.fill_(1)
    with pytest.raises(InputError, match=message):
        head.refine(random_latents(tokenizer, 4), style_features=bad)


@pytest.mark.parametrize("guidance", [-1.0, 11.0, float("nan"), "strong"])
def test_bad_guidance_is_refused(tokenizer, guidance):
    head = tiny_head(tokenizer)
    head.adapter_steps.fill_(1)
    with pytest.raises(InputError, match="guidance"):
        head.refine(random_latents(tokenizer, 4), style_features=style_motion(), guidance=guidance)


def test_untrained_adapter_refuses_style(tokenizer):
    head = tiny_head(tokenizer)
    with pytest.raises(InputError, match="no trained style adapter"):
        head.refine(random_latents(tokenizer, 4), style_features=style_motion())


# --- shapes and files -------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 7, 15])
def test_refine_keeps_shapes_for_odd_lengths(tokenizer, n):
    head = tiny_head(tokenizer)
    latents = random_latents(tokenizer, n)
    out = head.refine(latents, seed=0)
    assert {p: tuple(v.shape) for p, v in out.items()} == {p: tuple(v.shape) for p, v in latents.items()}
    assert all(torch.isfinite(v).all() for v in out.values())
    features = tokenizer.decode_latents(out)
    assert features.shape == (n * tokenizer.downsample, sk.FEATURE_DIM)
    batched = head.refine(random_latents(tokenizer, n, batch=2), seed=0)
    assert batched[sk.PART_NAMES[0]].shape == (2, n, head.config.code_dims[sk.PART_NAMES[0]])


def test_refine_is_seeded(tokenizer):
    head = tiny_head(tokenizer)
    latents = random_latents(tokenizer, 6)
    a, b, c = (head.refine(latents, seed=s) for s in (1, 1, 2))
    assert all(torch.equal(a[p], b[p]) for p in sk.PART_NAMES)
    assert any(not torch.equal(a[p], c[p]) for p in sk.PART_NAMES)


def test_zero_temperature_sampling_ignores_the_seed(tokenizer):
    head = tiny_head(tokenizer, noise_scale=0.0)
    latents = random_latents(tokenizer, 6)
    a, b = head.refine(latents, seed=1), head.refine(latents, seed=2)
    assert all(torch.equal(a[p], b[p]) for p in sk.PART_NAMES)
    noisy = tiny_head(tokenizer, noise_scale=1.0).refine(latents, seed=1)
    assert any(not torch.allclose(a[p], noisy[p]) for p in sk.PART_NAMES)


def test_refine_refuses_bad_latents(tokenizer):
    head = tiny_head(tokenizer)
    latents = random_latents(tokenizer, 4)
    with pytest.raises(InputError):
        head.refine({p: v for p, v in latents.items() if p != "root"})
    with pytest.raises(InputError):
        head.refine({**latents, "root": torch.zeros(4, 3)})
    with pytest.raises(InputError):
        head.refine({**latents, "root": latents["root"][:3]})


def test_save_load_fp16_round_trip(tokenizer, tmp_path):
    head = tiny_head(tokenizer, seed=2)
    with torch.no_grad():
        head.latent_std.uniform_(0.5, 2.0)          # float32 buffers must survive exactly
        for branch in head.adapter.branch:
            branch.zero_out.weight.normal_(0, 0.3)
    head.adapter_steps.fill_(7)
    head.save_pretrained(tmp_path / "head")
    from safetensors.torch import load_file
    stored = load_file(str(tmp_path / "head" / "model.safetensors"))
    assert stored["denoiser.out.weight"].dtype == torch.float16
    assert stored["latent_std"].dtype == torch.float32
    loaded = DiffusionHead.from_pretrained(tmp_path / "head")
    assert loaded.config == head.config and loaded.has_style_adapter and int(loaded.adapter_steps) == 7
    assert torch.equal(loaded.latent_std, head.latent_std)
    # The reloaded head is the original with its parameters rounded to fp16.
    with torch.no_grad():
        for p in head.parameters():
            p.copy_(p.half().float())
    latents = random_latents(tokenizer, 5)
    a = head.refine(latents, seed=3, style_features=style_motion(), guidance=1.5)
    b = loaded.refine(latents, seed=3, style_features=style_motion(), guidance=1.5)
    assert all(torch.allclose(a[p], b[p], atol=1e-5) for p in sk.PART_NAMES)


def test_loading_refuses_other_folders(tmp_path):
    with pytest.raises(InputError, match="not a saved diffusion head"):
        DiffusionHead.from_pretrained(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"format": "something-else"}))
    (tmp_path / "model.safetensors").write_bytes(b"")
    with pytest.raises(InputError, match="is not a"):
        DiffusionHead.from_pretrained(tmp_path)


def test_head_refuses_a_tokenizer_of_other_sizes(tokenizer):
    head = DiffusionHead(DiffusionConfig())        # the shipped tokenizer's 64/128 sizes
    with pytest.raises(ValueError, match="not trained together"):
        head.check_tokenizer(tokenizer)


# --- latents, corruption ----------------------------------------------------------------
def test_unify_split_round_trip(tokenizer):
    latents = random_latents(tokenizer, 5, batch=3)
    unified = unify(latents, tokenizer.config.code_dims)
    assert unified.shape == (3, 5, sum(tokenizer.config.code_dims.values()))
    back = split(unified, tokenizer.config.code_dims)
    assert all(torch.equal(back[p], latents[p]) for p in sk.PART_NAMES)


def test_encoder_latents_quantise_to_the_tokens(humanml3d_reference):
    """The clean target is the encoder output the tokens were quantised from: its nearest
    codes are the tokens, and it decodes to the motion about as well as the codes do.
    (With the trajectory-keeping tokenizer it no longer decodes *closer*: its decoder
    learnt on code vectors, and off them the integrated root drifts; docs/diffusion.md.)"""
    if not SHIPPED_TOKENIZER.is_dir():
        pytest.skip("no shipped tokenizer")
    tok = PartTokenizer.from_pretrained(SHIPPED_TOKENIZER)
    features = humanml3d_reference["features"][:83].astype(np.float32)
    z = encoder_latents(tok, features)
    tokens = tok.encode(features)
    for part in sk.PART_NAMES:
        assert z[part].shape == (21, tok.config.code_dims[part])
        assert torch.equal(tok.vqvae.quantizers[part].nearest(z[part]), tokens[part])
    from smoogpt.motion.representation import joints_from_features
    real = joints_from_features(features)
    with torch.no_grad():
        decoded = tok.decode_latents(z, length=83).numpy()
    def aligned(joints):
        return joints - joints[:, :1]

    err_e = np.abs(aligned(joints_from_features(decoded)) - aligned(real)).mean()
    err_q = np.abs(aligned(joints_from_features(tok.decode(tokens, length=83).numpy())) - aligned(real)).mean()
    assert err_e < 1.6 * err_q


def test_corruption_rates_and_determinism(tokenizer):
    corrupt = TokenCorruptor(tokenizer, CorruptionConfig(shift_prob=0.0))
    g = torch.Generator().manual_seed(0)
    tokens = {p: torch.randint(0, 32, (8, 50), generator=g) for p in sk.PART_NAMES}
    same = corrupt(tokens, np.random.default_rng(0), rate=0.0)
    assert all(torch.equal(same[p], tokens[p]) for p in sk.PART_NAMES)
    half = corrupt(tokens, np.random.default_rng(0), rate=0.5)
    changed = np.mean([float((half[p] != tokens[p]).float().mean()) for p in sk.PART_NAMES])
    assert 0.35 < changed < 0.55          # 0.5 drawn, minus neighbours equal by chance
    assert all(int(half[p].min()) >= 0 and int(half[p].max()) < 32 for p in sk.PART_NAMES)
    again = corrupt(tokens, np.random.default_rng(0), rate=0.5)
    assert all(torch.equal(half[p], again[p]) for p in sk.PART_NAMES)
    with pytest.raises(InputError):
        corrupt(tokens, np.random.default_rng(0), rate=1.5)


def test_shift_moves_one_whole_part(tokenizer):
    corrupt = TokenCorruptor(tokenizer, CorruptionConfig(shift_prob=1.0, max_shift=1))
    tokens = {p: torch.arange(20)[None] % 32 for p in sk.PART_NAMES}
    out = corrupt(tokens, np.random.default_rng(3), rate=0.0 + 1e-9)
    moved = [p for p in sk.PART_NAMES if not torch.equal(out[p], tokens[p])]
    assert len(moved) == 1
    diff = out[moved[0]][0, 1:-1] - tokens[moved[0]][0, 1:-1]
    assert set(diff.tolist()) <= {-1, 1}


# --- training data ----------------------------------------------------------------------
def _encoded(take_id, dataset, content, style, n=10):
    return EncodedTake(take_id, dataset, content, style, np.zeros((n, 6), dtype=np.int64),
                       np.zeros((n, 4), dtype=np.float32), np.zeros((4 * n, sk.FEATURE_DIM), dtype=np.float32))


def test_style_triples_follow_the_protocol():
    takes = [_encoded(f"{d}_{c}_{s}", d, c, s, n=6 + i)
             for i, (d, c, s) in enumerate([(1, "walk", "angry"), (1, "walk", "happy"), (1, "run", "angry"),
                                            (1, "run", "happy"), (2, "walk", "angry"), (1, "bow", "sad")])]
    sampler = StylePairSampler(takes, window=4, reference_frames=(8, 12), seed=0)
    assert sorted(takes[i].take_id for i in sampler.targets) == ["1_run_angry", "1_run_happy", "1_walk_angry",
                                                                 "1_walk_happy"]
    for i in sampler.targets:
        assert all(takes[j].content == takes[i].content and takes[j].style != takes[i].style
                   and takes[j].dataset == takes[i].dataset for j in sampler.sources[i])
        assert all(takes[j].style == takes[i].style and takes[j].content != takes[i].content
                   for j in sampler.references[i])
    tokens, target, mask, ref, ref_mask = sampler.batch(0, 5)
    assert tokens.shape == (5, 4, 6) and target.shape == (5, 4, 4) and ref.shape[0] == 5
    assert mask.any(1).all() and ref_mask.any(1).all()


def test_heldout_styles_are_refused():
    check_no_heldout([_encoded("a", 1, "walk", "angry")])
    with pytest.raises(ValueError, match="held-out"):
        check_no_heldout([_encoded("b", 1, "walk", "old")])


def test_resample_tokens_keeps_order():
    tokens = np.arange(12).reshape(6, 2)
    assert resample_tokens(tokens, 6).tolist() == tokens.tolist()
    longer = resample_tokens(tokens, 11)
    assert len(longer) == 11 and longer[0].tolist() == [0, 1] and longer[-1].tolist() == [10, 11]
    assert (np.diff(longer[:, 0]) >= 0).all()


def test_tiny_training_exports_and_resumes(tokenizer, tmp_path):
    model, train_cfg, corruption = load_recipe(TINY)
    first = train_diffusion(model, train_cfg, corruption, tokenizer, tmp_path / "run", export_dir=tmp_path / "out",
                            max_steps=2, synthetic_takes=12)
    assert (first.head_step, first.adapter_step) == (2, 2)
    info = json.loads((tmp_path / "out" / "training.json").read_text())
    assert info["complete"] is False and info["synthetic_data"] is True
    assert (tmp_path / "run" / "loss_curve.png").stat().st_size > 0
    second = train_diffusion(model, train_cfg, corruption, tokenizer, tmp_path / "run", export_dir=tmp_path / "out",
                             synthetic_takes=12)
    assert (second.head_step, second.adapter_step) == (train_cfg.head_steps, train_cfg.adapter_steps)
    log = json.loads((tmp_path / "run" / "log.json").read_text())
    assert [h["step"] for h in log["history"] if h["stage"] == "head"] == list(range(1, train_cfg.head_steps + 1))
    head = DiffusionHead.from_pretrained(tmp_path / "out")
    assert head.has_style_adapter and json.loads((tmp_path / "out" / "training.json").read_text())["complete"]
    out = head.refine(random_latents(tokenizer, 5), seed=0, style_features=style_motion())
    assert all(torch.isfinite(v).all() for v in out.values())
    # The export records the tokenizer it was trained on, and refuses any other.
    from smoogpt.tokenizer.model import TokenizerMismatch
    head.check_tokenizer(tokenizer)
    other = PartTokenizer(tokenizer.config).eval()
    with pytest.raises(TokenizerMismatch, match="diffusion head was trained with another part tokenizer"):
        head.check_tokenizer(other)


# --- metrics ----------------------------------------------------------------------------
def test_part_discontinuity_of_real_motion_is_small(humanml3d_reference):
    from smoogpt.motion.representation import joints_from_features
    joints = joints_from_features(humanml3d_reference["features"])
    clean = part_discontinuity(joints)
    assert clean["bone_error_mm"] < 1.0 and clean["bone_drift_mm"] < 0.5
    broken = joints.copy()
    broken[::2, 13] += np.array([0.0, 0.03, 0.0])           # left collar jumps 3 cm every other frame
    worse = part_discontinuity(broken)
    assert worse["bone_drift_mm"] > clean["bone_drift_mm"] + 3.0
    row = clip_metrics(joints, joints)
    assert row["mpjpe_global_mm"] == 0.0 and row["mpjpe_root_aligned_mm"] == 0.0


# --- pipeline ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pipeline_with_head(tokenizer, tmp_path_factory):
    from smoogpt.lm.model import SMooGPTLanguageModel
    from smoogpt.lm.motion_tokens import MotionVocab
    from smoogpt.lm.text_tokenizer import train_text_tokenizer
    from smoogpt.pipeline import SMooGPT
    from smoogpt.text.lexicon import load_style_lexicon
    from tests.tiny import tiny_config

    lexicon = load_style_lexicon()
    texts = [t for entry in lexicon for t in entry.parts.values()] + ["a person walks forward"]
    vocab = MotionVocab.from_tokenizer_config(tokenizer.config)
    text_tokenizer = train_text_tokenizer(texts, tmp_path_factory.mktemp("tok"), vocab_size=300, vocab=vocab)
    torch.manual_seed(0)
    lm = SMooGPTLanguageModel.from_config(tiny_config(), text_tokenizer).eval()
    head = tiny_head(tokenizer)
    head.adapter_steps.fill_(1)
    with torch.no_grad():
        for branch in head.adapter.branch:
            branch.zero_out.weight.normal_(0, 0.5)
    return SMooGPT(lm, tokenizer, lexicon, diffusion=head)


def test_pipeline_generates_with_and_without_the_head(pipeline_with_head):
    from smoogpt.text.lexicon import load_style_lexicon
    parts = load_style_lexicon().get("Old").parts
    with_head = pipeline_with_head.generate(parts, seconds=1.4, seed=0)
    without = pipeline_with_head.generate(parts, seconds=1.4, seed=0, use_diffusion=False)
    assert with_head.used_diffusion and not without.used_diffusion
    assert "diffusion" in with_head.timings and "diffusion" not in without.timings
    assert all(np.array_equal(with_head.tokens[p], without.tokens[p]) for p in sk.PART_NAMES)
    assert with_head.features.shape == without.features.shape and np.isfinite(with_head.joints).all()
    assert not np.allclose(with_head.features, without.features)
    styled = pipeline_with_head.generate(parts, seconds=1.4, seed=0, style_motion=style_motion(40),
                                         style_guidance=1.0)
    assert not np.allclose(styled.features, with_head.features)
    # the default guidance is 0 (the shipped adapter does not help yet): the style motion
    # then leaves the head's output exactly as without it
    unsteered = pipeline_with_head.generate(parts, seconds=1.4, seed=0, style_motion=style_motion(40))
    assert np.array_equal(unsteered.features, with_head.features)


def test_pipeline_refuses_a_bad_style_motion(pipeline_with_head, tmp_path):
    from smoogpt.text.lexicon import load_style_lexicon
    parts = load_style_lexicon().get("Old").parts
    bad = tmp_path / "style.npy"
    np.save(bad, np.zeros((30, 17), dtype=np.float32))
    with pytest.raises(InputError):
        pipeline_with_head.generate(parts, seconds=1.0, style_motion=bad)
    with pytest.raises(InputError):
        pipeline_with_head.generate(parts, seconds=1.0, style_motion=style_motion(40), style_guidance=-2)


def test_shipped_head_matches_the_shipped_tokenizer(humanml3d_reference):
    shipped = REPO / "assets" / "diffusion"
    if not shipped.is_dir() or not SHIPPED_TOKENIZER.is_dir():
        pytest.skip("no shipped diffusion head or tokenizer")
    tok = PartTokenizer.from_pretrained(SHIPPED_TOKENIZER)
    head = DiffusionHead.from_pretrained(shipped)
    head.check_tokenizer(tok)
    assert head.has_style_adapter and head.config.prediction_type == "sample"
    features = humanml3d_reference["features"][:60].astype(np.float32)
    latents = tok.latents(tok.encode(features))
    refined = head.refine(latents, seed=0)
    assert all(refined[p].shape == latents[p].shape for p in sk.PART_NAMES)
    styled = head.refine(latents, seed=0, style_features=features)
    assert all(torch.isfinite(styled[p]).all() for p in sk.PART_NAMES)
