"""Tests of the six-part motion tokenizer: shapes, quantiser behaviour, overfit round trip,
save/load, input checks, the training loop (resume determinism) and the benchmark."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from smoogpt.cli import build_parser
from smoogpt.errors import InputError
from smoogpt.eval.bench.tokenizer import evaluate_split, to_markdown
from smoogpt.motion.parts import split_parts
from smoogpt.skeleton import FEATURE_DIM, PART_FEATURE_INDEX, PART_JOINTS, PART_NAMES
from smoogpt.tokenizer import PartTokenizer, TokenizerConfig
from smoogpt.tokenizer.vqvae import EMAQuantizer
from smoogpt.train import distributed as ddp
from smoogpt.train.data import WindowSampler, synthetic_features
from smoogpt.train.tokenizer import load_recipe, reconstruction_losses, train_tokenizer


REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "configs" / "tokenizer_tiny.json"
REFERENCE_CLIP = REPO.parent / "shared" / "data" / "humanml3d-reference" / "new_joint_vecs" / "012314.npy"


def tiny_model(seed: int = 0, mean=None, std=None) -> PartTokenizer:
    torch.manual_seed(seed)
    return PartTokenizer(load_recipe(TINY)[0], mean, std)


def warm_up(model: PartTokenizer, clip: np.ndarray, steps: int, lr: float = 3e-3) -> list[float]:
    """Train `model` on one clip (all of it, every step); returns the loss per step."""
    x = model.normalize(torch.from_numpy(clip))[None]
    x = model.pad_to_multiple(x)
    mask = torch.ones(x.shape[:2], dtype=torch.bool)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    model.train()
    losses = []
    for _ in range(steps):
        out = model(x, mask)
        feat, vel = reconstruction_losses(out.recon, x, mask)
        loss = feat + 0.5 * vel + out.commit_loss
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    model.eval()
    return losses


@pytest.fixture(scope="module")
def clip() -> np.ndarray:
    return synthetic_features(1, seed=3, min_frames=64, max_frames=64)[0]


# --- configs ----------------------------------------------------------------------------
def test_shipped_recipe_matches_the_paper():
    model_cfg, train_cfg = load_recipe(REPO / "configs" / "tokenizer.json")
    assert model_cfg.codebook_sizes == {p: 512 for p in PART_NAMES}
    assert model_cfg.code_dims == {**{p: 128 for p in PART_NAMES}, "root": 64}
    assert model_cfg.downsample == 4
    assert train_cfg.window % model_cfg.downsample == 0
    assert load_recipe(TINY)[0].downsample == 4


def test_config_rejects_missing_parts_and_unknown_keys(tmp_path):
    with pytest.raises(InputError, match="exactly the parts"):
        TokenizerConfig(code_dims={"root": 8})
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"model": {"widths": 3}}))
    with pytest.raises(InputError, match="unknown tokenizer config keys"):
        load_recipe(bad)


# --- shapes -----------------------------------------------------------------------------
@pytest.mark.parametrize("frames", [4, 37, 64, 65])
def test_shapes_including_odd_lengths(frames):
    model = tiny_model().eval()
    cfg = model.config
    features = np.random.default_rng(frames).normal(size=(frames, FEATURE_DIM)).astype(np.float32)
    n = -(-frames // 4)
    tokens = model.encode(features)
    assert set(tokens) == set(PART_NAMES)
    for part in PART_NAMES:
        assert tokens[part].shape == (n,) and tokens[part].dtype == torch.int64
        assert 0 <= int(tokens[part].min()) and int(tokens[part].max()) < cfg.codebook_sizes[part]
    assert model.decode(tokens).shape == (4 * n, FEATURE_DIM)
    assert model.decode(tokens, length=frames).shape == (frames, FEATURE_DIM)
    latents = model.latents(tokens)
    for part in PART_NAMES:
        assert latents[part].shape == (n, cfg.code_dims[part])
    # Decoding the code vectors directly is decoding the tokens.
    torch.testing.assert_close(model.decode_latents(latents, length=frames),
                               model.decode(tokens, length=frames))
    assert model.reconstruct(features).shape == (frames, FEATURE_DIM)

    batch = torch.from_numpy(np.stack([features, features[::-1].copy()]))
    batch_tokens = model.encode(batch)
    for part in PART_NAMES:
        assert batch_tokens[part].shape == (2, n)
        assert torch.equal(batch_tokens[part][0], tokens[part])
    assert model.decode(batch_tokens, length=frames).shape == (2, frames, FEATURE_DIM)


def test_parts_are_independent_networks(clip):
    """Changing one part's features changes only that part's tokens and decoded columns
    (the grouped convolutions never mix parts)."""
    model = tiny_model(mean=clip.mean(0), std=clip.std(0) + 1e-3)
    warm_up(model, clip, steps=3)
    changed = clip.copy()
    changed[:, PART_FEATURE_INDEX["left_arm"]] += 5.0
    a, b = model.encode(clip), model.encode(changed)
    assert not torch.equal(a["left_arm"], b["left_arm"])
    for part in PART_NAMES:
        if part != "left_arm":
            assert torch.equal(a[part], b[part]), part
    latents_a, latents_b = model.latents(a), model.latents(a)
    latents_b["left_arm"] = latents_b["left_arm"] + 1.0
    out_a = split_parts(model.decode_latents(latents_a))
    out_b = split_parts(model.decode_latents(latents_b))
    for part in PART_NAMES:
        if part == "left_arm":
            assert not torch.allclose(out_a[part], out_b[part])
        else:
            torch.testing.assert_close(out_a[part], out_b[part], rtol=0, atol=1e-5)


def test_decode_latents_is_differentiable():
    model = tiny_model().eval()
    latents = {p: torch.zeros(3, model.config.code_dims[p], requires_grad=True) for p in PART_NAMES}
    model.decode_latents(latents).square().sum().backward()
    assert all(latents[p].grad is not None and latents[p].grad.abs().sum() > 0 for p in PART_NAMES)


def test_padding_repeats_the_last_frame():
    model = tiny_model()
    x = torch.arange(2 * 5 * 3, dtype=torch.float32).reshape(2, 5, 3)
    padded = model.pad_to_multiple(x)
    assert padded.shape == (2, 8, 3)
    assert torch.equal(padded[:, :5], x)
    assert torch.equal(padded[:, 5:], x[:, 4:5].expand(-1, 3, -1))


# --- input checks -----------------------------------------------------------------------
def test_bad_tokens_and_features_are_rejected():
    model = tiny_model().eval()
    tokens = {part: torch.zeros(5, dtype=torch.long) for part in PART_NAMES}
    model.decode(tokens)
    unequal = {**tokens, "left_arm": torch.zeros(6, dtype=torch.long)}
    with pytest.raises(InputError, match="same length"):
        model.decode(unequal)
    with pytest.raises(InputError, match="six parts"):
        model.decode({p: t for p, t in tokens.items() if p != "root"})
    with pytest.raises(InputError, match=r"must lie in \[0, 32\)"):
        model.decode({**tokens, "root": torch.full((5,), 32)})
    with pytest.raises(InputError, match="integers"):
        model.decode({**tokens, "root": torch.zeros(5)})
    latents = model.latents(tokens)
    with pytest.raises(InputError, match="same length"):
        model.decode_latents({**latents, "backbone": latents["backbone"][:4]})
    with pytest.raises(InputError, match=r"\(N, d\) or \(B, N, d\)"):
        model.decode({p: t[None, None] for p, t in tokens.items()})
    with pytest.raises(InputError, match="shape"):
        model.encode(np.zeros((10, FEATURE_DIM - 1), dtype=np.float32))
    with pytest.raises(InputError, match="no frames"):
        model.encode(np.zeros((0, FEATURE_DIM), dtype=np.float32))


# --- quantiser --------------------------------------------------------------------------
def test_ema_moves_used_codes_to_their_data_and_resets_dead_codes():
    torch.manual_seed(0)
    q = EMAQuantizer(codebook_size=4, code_dim=2, decay=0.5, dead_code_patience=2)
    q.codebook.copy_(torch.tensor([[0.0, 0.0], [10.0, 10.0], [50.0, 50.0], [-50.0, 50.0]]))
    q.ema_sum.copy_(q.codebook)
    q.ema_count.fill_(1.0)
    q.initialised.fill_(True)
    q.train()
    # Two clusters near codes 0 and 1; codes 2 and 3 get nothing.
    data = torch.tensor([[1.0, 1.0], [1.2, 0.8], [9.0, 9.0], [9.2, 9.4]])
    out = q(data.t()[None])                                      # (1, 2, 4)
    assert out.indices.tolist() == [[0, 0, 1, 1]]
    # EMA: count 0.5·1 + 0.5·2 = 1.5, sum 0.5·code + 0.5·Σx → mean moves toward the data.
    expected0 = (0.5 * torch.tensor([0.0, 0.0]) + 0.5 * data[:2].sum(0)) / 1.5
    torch.testing.assert_close(q.codebook[0], expected0, atol=1e-3, rtol=1e-3)
    # Codes 2 and 3 went unpicked for one step, under the patience: kept (the Laplace
    # smoothing of the counts moves them by a hair).
    torch.testing.assert_close(q.codebook[2], torch.tensor([50.0, 50.0]), rtol=1e-4, atol=0)
    assert q.steps_unused.tolist() == [0, 0, 1, 1]
    q(data.t()[None])                                            # unpicked twice: reset
    rows = {tuple(r) for r in data.tolist()}
    assert tuple(q.codebook[2].tolist()) in rows and tuple(q.codebook[3].tolist()) in rows
    assert float(q.ema_count[2]) == 1.0 and q.steps_unused.tolist() == [0, 0, 0, 0]
    # The straight-through output equals the codes in value and passes gradients to z_e.
    z = data.t()[None].clone().requires_grad_(True)
    q.eval()
    out = q(z)
    out.z_q.sum().backward()
    assert torch.equal(z.grad, torch.ones_like(z))
    prob = torch.bincount(out.indices.reshape(-1), minlength=4).float() / 4
    entropy = -(prob[prob > 0] * prob[prob > 0].log()).sum()
    assert out.perplexity.item() == pytest.approx(float(entropy.exp()), rel=1e-4)


def test_eval_mode_leaves_the_codebook_alone(clip):
    model = tiny_model()
    warm_up(model, clip, steps=2)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    model.encode(clip)
    model.reconstruct(clip)
    for key, value in model.state_dict().items():
        assert torch.equal(value, before[key]), key


# --- round trip -------------------------------------------------------------------------
def test_overfitting_one_clip_reduces_reconstruction_error(clip):
    model = tiny_model(mean=clip.mean(0), std=clip.std(0) + 1e-3)
    warm_up(model, clip, steps=1)
    err_before = float(np.abs(model.reconstruct(clip).numpy() - clip).mean())
    losses = warm_up(model, clip, steps=100)
    err_after = float(np.abs(model.reconstruct(clip).numpy() - clip).mean())
    assert losses[-1] < 0.5 * losses[0]
    assert err_after < 0.5 * err_before, (err_before, err_after)


# --- persistence ------------------------------------------------------------------------
def test_save_load_gives_same_tokens_and_output(tmp_path, clip):
    model = tiny_model(mean=clip.mean(0), std=clip.std(0) + 1e-3)
    warm_up(model, clip, steps=5)
    tokens = model.encode(clip)
    decoded = model.decode(tokens, length=len(clip))

    model.save_pretrained(tmp_path / "fp32", dtype=torch.float32)
    loaded = PartTokenizer.from_pretrained(tmp_path / "fp32", device="cpu")
    assert loaded.config == model.config and not loaded.training
    again = loaded.encode(clip)
    assert all(torch.equal(again[p], tokens[p]) for p in PART_NAMES)
    assert torch.equal(loaded.decode(tokens, length=len(clip)), decoded)

    path = model.save_pretrained(tmp_path / "fp16")
    assert {f.name for f in path.iterdir()} >= {"config.json", "model.safetensors", "mean.npy", "std.npy"}
    assert (path / "model.safetensors").stat().st_size < (tmp_path / "fp32" / "model.safetensors").stat().st_size
    half = PartTokenizer.from_pretrained(path)
    torch.testing.assert_close(half.mean, model.mean, rtol=0, atol=0)   # normaliser stays fp32
    scale = float(decoded.abs().mean())
    assert float((half.decode(tokens, length=len(clip)) - decoded).abs().mean()) < 1e-2 * scale


def test_from_pretrained_rejects_a_folder_without_a_tokenizer(tmp_path):
    with pytest.raises(InputError, match="not a saved tokenizer"):
        PartTokenizer.from_pretrained(tmp_path)


# --- training loop ----------------------------------------------------------------------
def test_window_sampler_is_deterministic_and_masks_short_takes():
    takes = [np.full((10, FEATURE_DIM), i, dtype=np.float32) + np.arange(10)[:, None]
             for i in range(3)] + [np.zeros((40, FEATURE_DIM), dtype=np.float32)]
    sampler = WindowSampler(takes, window=16, seed=1)
    x1, m1 = sampler.batch(step=5, rank=0, size=32)
    x2, m2 = sampler.batch(step=5, rank=0, size=32)
    assert np.array_equal(x1, x2) and np.array_equal(m1, m2)
    assert not np.array_equal(sampler.batch(step=5, rank=1, size=32)[0], x1)
    short = m1.sum(1) == 10
    assert short.any() and (m1.sum(1)[~short] == 16).all()
    # A short take's padded frames repeat its last frame.
    assert np.array_equal(x1[short][:, 10:], np.repeat(x1[short][:, 9:10], 6, axis=1))


def test_training_resumes_exactly_and_exports_at_the_end(tmp_path):
    model_cfg, train_cfg = load_recipe(TINY)
    full = train_tokenizer(model_cfg, train_cfg, tmp_path / "full", export_dir=tmp_path / "exp_full",
                           synthetic_takes=8)
    assert full.step == train_cfg.steps and full.export_dir == tmp_path / "exp_full"

    part = train_tokenizer(model_cfg, train_cfg, tmp_path / "split", export_dir=tmp_path / "exp_split",
                           synthetic_takes=8, max_steps=2)
    assert part.step == 2 and part.export_dir == tmp_path / "exp_split"
    training = json.loads((tmp_path / "exp_split" / "training.json").read_text())
    assert training["step"] == 2 and training["complete"] is False and training["synthetic_data"]
    resumed = train_tokenizer(model_cfg, train_cfg, tmp_path / "split",
                              export_dir=tmp_path / "exp_split", synthetic_takes=8)
    assert resumed.step == train_cfg.steps

    a = torch.load(tmp_path / "full" / "checkpoint.pt", weights_only=False)
    b = torch.load(tmp_path / "split" / "checkpoint.pt", weights_only=False)
    for key in a["model"]:
        assert torch.equal(a["model"][key], b["model"][key]), key
    log = json.loads((tmp_path / "split" / "log.json").read_text())
    assert [h["step"] for h in log["history"]] == list(range(1, train_cfg.steps + 1))
    assert log["val_history"][-1]["step"] == train_cfg.steps
    assert (tmp_path / "split" / "loss_curve.png").stat().st_size > 0
    exported = PartTokenizer.from_pretrained(tmp_path / "exp_split")
    assert json.loads((tmp_path / "exp_split" / "training.json").read_text())["complete"] is True
    assert ddp.state_digest(exported) == ddp.state_digest(PartTokenizer.from_pretrained(tmp_path / "exp_full"))


def test_resume_with_another_architecture_is_refused(tmp_path):
    model_cfg, train_cfg = load_recipe(TINY)
    train_tokenizer(model_cfg, train_cfg, tmp_path, synthetic_takes=4, max_steps=1)
    other = TokenizerConfig(**{**model_cfg.to_dict(), "depth": 2})
    with pytest.raises(InputError, match="different tokenizer config"):
        train_tokenizer(other, train_cfg, tmp_path, synthetic_takes=4)


# --- benchmark --------------------------------------------------------------------------
def test_benchmark_metrics_are_consistent():
    if not REFERENCE_CLIP.exists():
        pytest.skip(f"HumanML3D reference clip missing at {REFERENCE_CLIP}")
    features = np.load(REFERENCE_CLIP).astype(np.float32)
    model = tiny_model(mean=features.mean(0), std=features.std(0) + 1e-2)
    warm_up(model, features[:160], steps=3)
    result = evaluate_split(model, [features, features[:41]])
    assert result["frames"] == len(features) + 41 and result["takes"] == 2
    mpjpe = result["mpjpe_mm"]
    assert mpjpe["global"] > 0 and mpjpe["root_aligned"] > 0
    # The six parts partition the 22 joints, so the joint-weighted mean of the per-part
    # errors is the whole-body error.
    weighted = sum(len(PART_JOINTS[p]) * mpjpe["per_part"]["global"][p] for p in PART_NAMES)
    assert weighted / sum(len(j) for j in PART_JOINTS.values()) == pytest.approx(mpjpe["global"], rel=1e-6)
    assert "root" not in mpjpe["per_part"]["root_aligned"]
    for part in PART_NAMES:
        assert 0 < result["codebook_usage"][part] <= 1
        assert 1 <= result["perplexity"][part] <= model.config.codebook_sizes[part]
    assert result["realtime_factor"] == pytest.approx(
        1000 / result["encode_decode_ms_per_second_of_motion"])
    table = to_markdown({"splits": {"test": result}})
    assert "MPJPE root-aligned" in table and "left_arm" in table


def test_cli_registers_train_and_bench():
    parser = build_parser()
    args = parser.parse_args(["train", "tokenizer", "--max-steps", "5", "--synthetic", "3"])
    assert args.max_steps == 5 and args.synthetic == 3 and callable(args.func)
    assert args.config == Path("configs/tokenizer.json")
    args = parser.parse_args(["bench", "tokenizer", "--json", "out.json"])
    assert args.checkpoint == Path("assets/tokenizer") and callable(args.func)


def test_cli_trains_a_tiny_model(tmp_path):
    from smoogpt.cli import main
    rc = main(["train", "tokenizer", "--config", str(TINY), "--out", str(tmp_path / "run"),
               "--export", str(tmp_path / "export"), "--synthetic", "4"])
    assert rc == 0
    tok = PartTokenizer.from_pretrained(tmp_path / "export")
    assert tok.encode(np.zeros((9, FEATURE_DIM), dtype=np.float32))["root"].shape == (3,)


# --- trajectory-keeping losses (the integrated root path) ------------------------------
def _straight_walk(frames: int = 64, speed: float = 1.2, turn_per_frame: float = 0.0) -> np.ndarray:
    """Features (1, T, 263) of a root moving `speed` m/s forward, turning by
    `turn_per_frame` radians each frame (only the root channels matter here)."""
    from smoogpt.skeleton import FPS

    features = np.zeros((1, frames, FEATURE_DIM), dtype=np.float32)
    features[0, :, 0] = turn_per_frame / 2.0          # the feature stores half the yaw step
    features[0, :, 2] = speed / FPS                     # forward (z) step per frame, root frame
    features[0, :, 3] = 0.93
    return features


def test_integrated_root_path_reproduces_the_root_trajectory():
    from smoogpt.motion.representation import root_trajectory
    from smoogpt.train.tokenizer import integrated_root_path

    for turn in (0.0, 0.02):
        features = _straight_walk(turn_per_frame=turn)
        heading, path = integrated_root_path(torch.from_numpy(features), torch.ones(1, 64, dtype=torch.bool))
        ref_heading, ref_root = root_trajectory(features[0].astype(np.float64))
        assert np.allclose(heading[0].numpy(), ref_heading, atol=1e-5)
        assert np.allclose(path[0].numpy(), ref_root[:, [0, 2]], atol=1e-5)
    # A straight walk: the path is the straight line v·t along +Z.
    _, path = integrated_root_path(torch.from_numpy(_straight_walk()), torch.ones(1, 64, dtype=torch.bool))
    assert np.allclose(path[0, :, 1].numpy(), 1.2 * np.arange(64) / 20.0, atol=1e-5)
    assert np.abs(path[0, :, 0].numpy()).max() < 1e-6


def test_trajectory_losses_measure_drift_and_pass_gradients():
    from smoogpt.train.tokenizer import joint_position_loss, trajectory_losses

    target = torch.from_numpy(_straight_walk())
    mask = torch.ones(1, 64, dtype=torch.bool)
    path, heading = trajectory_losses(target, target, mask)
    assert float(path) < 1e-3 and float(heading) < 1e-6
    # 2 % too fast: the error grows linearly, 0.02 · v · t, averaged over the window.
    slow = target.clone().requires_grad_(True)
    fast = slow * torch.tensor([1.0, 1.0, 1.02, 1.0] + [1.0] * (FEATURE_DIM - 4))
    path, heading = trajectory_losses(fast, target, mask)
    expected = float(np.mean(0.02 * 1.2 * np.arange(64) / 20.0))
    assert float(path) == pytest.approx(expected, rel=0.02) and float(heading) < 1e-6
    path.backward()
    assert slow.grad[0, :, 2].abs().sum() > 0
    # A heading off by 0.01 rad per frame shows in the heading term.
    _, heading = trajectory_losses(torch.from_numpy(_straight_walk(turn_per_frame=0.01)), target, mask)
    assert float(heading) == pytest.approx(0.01 * np.mean(np.arange(64)), rel=0.02)
    # Padded frames (mask False) add neither steps nor error.
    padded = mask.clone()
    padded[:, 32:] = False
    path, _ = trajectory_losses(fast.detach(), target, padded)
    assert float(path) == pytest.approx(float(np.mean(0.02 * 1.2 * np.arange(32) / 20.0)), rel=0.02)
    # The joint term is the mean joint distance in metres.
    from smoogpt.skeleton import RIC_START, ROT_START
    moved = target.clone()
    moved[..., RIC_START:ROT_START] += torch.tensor([0.03, 0.0, 0.04]).repeat(21)
    assert float(joint_position_loss(moved, target, mask)) == pytest.approx(0.05, rel=1e-3)


def test_training_loss_adds_the_trajectory_terms_only_when_weighted():
    from smoogpt.train.tokenizer import TokenizerTrainConfig, training_loss

    model = tiny_model()
    x = model.normalize(torch.from_numpy(synthetic_features(1, seed=0, min_frames=32)[0][:32]))[None]
    mask = torch.ones(1, 32, dtype=torch.bool)
    out = model(x, mask)
    plain, terms = training_loss(model, out, x, mask, TokenizerTrainConfig(steps=1))
    assert set(terms) == {"recon", "vel", "commit"}
    weighted, terms = training_loss(model, out, x, mask, TokenizerTrainConfig(
        steps=1, trajectory_weight=1.0, heading_weight=1.0, joint_weight=2.0))
    assert {"path_m", "heading_rad", "joints_m"} <= set(terms)
    extra = terms["path_m"] + terms["heading_rad"] + 2.0 * terms["joints_m"]
    assert float(weighted) == pytest.approx(float(plain + extra), rel=1e-5)


# --- checkpoints refuse another tokenizer -------------------------------------------------
def test_a_checkpoint_refuses_a_tokenizer_it_was_not_trained_with():
    from smoogpt.tokenizer.model import TokenizerMismatch

    a, b = tiny_model(seed=0), tiny_model(seed=1)
    a.check_trained_with("language model", a.code_fingerprint())
    with pytest.raises(TokenizerMismatch, match="another part tokenizer"):
        b.check_trained_with("language model", a.code_fingerprint())
    with pytest.raises(TokenizerMismatch, match="records no part-tokenizer fingerprint"):
        a.check_trained_with("diffusion head", None)


def test_shipped_pipeline_refuses_a_language_model_of_another_tokenizer(tmp_path):
    from smoogpt.pipeline import SMooGPT
    from smoogpt.tokenizer.model import TokenizerMismatch

    assets = REPO / "assets"
    if not (assets / "lm" / "model.safetensors").is_file():
        pytest.skip("shipped checkpoints missing")
    root = tmp_path / "assets"
    (root / "lm").mkdir(parents=True)
    for item in (assets / "lm").iterdir():
        (root / "lm" / item.name).symlink_to(item)
    meta = json.loads((assets / "lm" / "smoogpt_lm.json").read_text())
    assert meta["tokenizer_fingerprint"] == PartTokenizer.from_pretrained(assets / "tokenizer").code_fingerprint()
    meta["tokenizer_fingerprint"] = "0" * 64
    (root / "lm" / "smoogpt_lm.json").unlink()
    (root / "lm" / "smoogpt_lm.json").write_text(json.dumps(meta))
    (root / "tokenizer").symlink_to(assets / "tokenizer")
    with pytest.raises(TokenizerMismatch, match="language model was trained with another part tokenizer"):
        SMooGPT.from_pretrained(root, grounding=False)
