"""Stage 2 of the tokenizer: decoders trained again on frozen codes. The root path decoder
starts as the identity; neither phase changes the codes (so every checkpoint trained on them
stays valid); the root path phase brings a walk's integrated root path back when the part
decoders lose the speed, and the part decoder phase lowers the reconstruction error."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from smoogpt.errors import InputError
from smoogpt.motion.representation import Normalizer, root_trajectory
from smoogpt.skeleton import FPS, PART_FEATURE_INDEX
from smoogpt.tokenizer.model import PartTokenizer, TokenizerMismatch
from smoogpt.train.data import synthetic_features
from smoogpt.train.decoders import DecoderTrainConfig, RootPathModelConfig, load_recipe, mpjpe_of, train_decoders
from smoogpt.train.tokenizer import load_recipe as load_tokenizer_recipe, training_loss

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "configs" / "tokenizer_tiny.json"


def _stage_one(seed: int = 0, takes=None, steps: int = 40) -> PartTokenizer:
    """The tiny tokenizer; given takes, fitted to them for `steps` full-batch steps of the
    stage-1 loss (its codebooks are only filled by training)."""
    torch.manual_seed(seed)
    model_cfg, train_cfg = load_tokenizer_recipe(TINY)
    if takes is None:
        return PartTokenizer(model_cfg).eval()
    normalizer = Normalizer.fit(np.concatenate(takes))
    model = PartTokenizer(model_cfg, normalizer.mean, normalizer.std)
    x = model.pad_to_multiple(model.normalize(torch.from_numpy(np.stack(takes))))
    mask = torch.ones(x.shape[:2], dtype=torch.bool)
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-3)
    model.train()
    for _ in range(steps):
        loss, _ = training_loss(model, model(x, mask), x, mask, train_cfg)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return model.eval()


def _with_root_path(stage_one: PartTokenizer, width: int = 16, blocks: int = 2) -> PartTokenizer:
    model = PartTokenizer(replace(stage_one.config, root_path_width=width, root_path_blocks=blocks),
                          stage_one.mean, stage_one.std)
    missing, unexpected = model.load_state_dict(stage_one.state_dict(), strict=False)
    assert not unexpected and all(k.startswith("root_path.") for k in missing)
    return model.eval()


def _walks(count: int, frames: int = 96, seed: int = 0) -> list[np.ndarray]:
    """Straight walks at speeds 0.6–1.8 m/s: the root moves forward at that speed; the legs'
    channels are offset in proportion to it (what the legs' codes can tell the root path
    decoder); every other channel is smooth noise."""
    leg_columns = np.concatenate([PART_FEATURE_INDEX["left_leg"], PART_FEATURE_INDEX["right_leg"]])
    walks = []
    for k, base in enumerate(synthetic_features(count, seed=seed, min_frames=frames, max_frames=frames)):
        speed = 0.6 + 1.2 * k / max(count - 1, 1)
        features = 0.1 * base
        features[:, 0] = 0.0
        features[:, 1] = 0.0
        features[:, 2] = speed / FPS
        features[:, 3] = 0.93
        features[:, leg_columns] += speed
        walks.append(features.astype(np.float32))
    return walks


def test_an_untrained_root_path_decoder_changes_nothing():
    takes = synthetic_features(3, seed=1, min_frames=45, max_frames=45)   # not a multiple of 4: padded
    stage_one = _stage_one(takes=takes)
    model = _with_root_path(stage_one)
    for features in takes:
        tokens = stage_one.encode(features)
        assert all(torch.equal(tokens[p], model.encode(features)[p]) for p in tokens)
        assert torch.equal(stage_one.decode(tokens, length=len(features)), model.decode(tokens, length=len(features)))


def test_the_code_fingerprint_ignores_the_decoders_and_nothing_that_sets_the_codes():
    stage_one = _stage_one()
    model = _with_root_path(stage_one)
    # Adding a root path decoder, or training it or the part decoders, keeps the codes.
    assert model.code_fingerprint() == stage_one.code_fingerprint()
    assert model.fingerprint() != stage_one.fingerprint()
    with torch.no_grad():
        model.root_path.output.weight.add_(0.5)
        model.vqvae.decoder.outputs["root"].bias.add_(0.5)
    assert model.code_fingerprint() == stage_one.code_fingerprint()
    assert model.fingerprint() != _with_root_path(stage_one).fingerprint()
    model.check_trained_with("language model", stage_one.code_fingerprint())
    # Another encoder or codebook makes other codes: refused.
    for name in ("vqvae.encoder.outputs.root.bias", "vqvae.quantizers.left_arm.codebook"):
        other = _with_root_path(stage_one)
        with torch.no_grad():
            dict(other.named_parameters(), **dict(other.named_buffers()))[name].add_(0.01)
        assert other.code_fingerprint() != stage_one.code_fingerprint()
        with pytest.raises(TokenizerMismatch, match="another part tokenizer"):
            other.check_trained_with("memory", stage_one.code_fingerprint())


def test_a_saved_root_path_decoder_loads_back(tmp_path):
    model = _with_root_path(_stage_one())
    with torch.no_grad():
        model.root_path.output.bias.fill_(0.25)
    model.save_pretrained(tmp_path / "tok")
    loaded = PartTokenizer.from_pretrained(tmp_path / "tok")
    assert loaded.config.root_path_width == 16 and loaded.root_path is not None
    assert loaded.fingerprint() == model.fingerprint()
    assert loaded.code_fingerprint() == model.code_fingerprint()


def _integrated_path_error(tokenizer: PartTokenizer, walks: list[np.ndarray]) -> float:
    """Mean distance (m) between the recorded and the decoded root paths over the frames."""
    errors = []
    for features in walks:
        decoded = tokenizer.reconstruct(features).cpu().numpy().astype(np.float64)
        errors.append(np.linalg.norm(root_trajectory(decoded)[1][:, [0, 2]]
                                     - root_trajectory(features.astype(np.float64))[1][:, [0, 2]], axis=-1))
    return float(np.concatenate(errors).mean())


@pytest.mark.parametrize("decode_once", [False, True])
def test_root_path_training_brings_a_straight_walks_path_back(tmp_path, decode_once):
    torch.set_num_threads(1)
    walks = _walks(12, seed=0)
    stage_one = _stage_one(seed=0, takes=walks)
    stage_one.save_pretrained(tmp_path / "stage_one")
    (tmp_path / "stage_one" / "training.json").write_text(json.dumps({"step": 0}))
    # An untrained tokenizer decodes the root's speed badly: the path drifts.
    before = _integrated_path_error(stage_one, walks)
    assert before > 0.15
    cfg = DecoderTrainConfig(part_decoder_steps=0, root_path_steps=300, root_path_batch_size=8, root_path_window=96,
                             root_path_lr=1e-2, warmup_steps=10, val_every=300, checkpoint_every=300, log_every=25,
                             threads=1, device="cpu", root_path_decode_once=decode_once)
    result = train_decoders(tmp_path / "stage_one", RootPathModelConfig(width=32, blocks=3), cfg, tmp_path / "run",
                            export_dir=tmp_path / "export", takes=(walks, walks[:2]))
    trained = PartTokenizer.from_pretrained(result.export_dir)
    after = _integrated_path_error(trained, walks)
    # Over 4.8 s at up to 1.8 m/s the path stays within 10 cm on average (about 6 cm measured).
    assert after < 0.1 and after < 0.4 * before, (before, after)
    assert trained.code_fingerprint() == stage_one.code_fingerprint()
    record = json.loads((result.export_dir / "training.json").read_text())
    assert record["step"] == 0 and record["decoders"]["complete"] is True
    assert record["decoders"]["steps"] == {"part_decoders": 0, "root_path": 300}


def test_the_part_decoder_phase_lowers_the_error_and_keeps_the_codes(tmp_path):
    torch.set_num_threads(1)
    walks = _walks(8, seed=3)
    stage_one = _stage_one(seed=0, takes=walks, steps=10)
    stage_one.save_pretrained(tmp_path / "stage_one")
    before = mpjpe_of(stage_one, walks)
    cfg = DecoderTrainConfig(part_decoder_steps=40, part_decoder_batch_size=8, part_decoder_window=32,
                             part_decoder_lr=3e-3, root_path_steps=0, warmup_steps=2, val_every=40,
                             checkpoint_every=20, log_every=10, threads=1, device="cpu")
    result = train_decoders(tmp_path / "stage_one", RootPathModelConfig(width=16, blocks=2), cfg, tmp_path / "run",
                            export_dir=tmp_path / "export", takes=(walks, walks[:2]))
    trained = PartTokenizer.from_pretrained(result.export_dir)
    after = mpjpe_of(trained, walks)
    assert after["aligned"] < 0.8 * before["aligned"], (before, after)
    assert trained.code_fingerprint() == stage_one.code_fingerprint()
    for features in walks[:2]:
        assert all(torch.equal(a, b) for a, b in zip(stage_one.encode(features).values(),
                                                     trained.encode(features).values()))
    # A rerun resumes the finished run instead of training again.
    again = train_decoders(tmp_path / "stage_one", RootPathModelConfig(width=16, blocks=2), cfg, tmp_path / "run",
                           takes=(walks, walks[:2]))
    assert again.step == 0 and json.loads((tmp_path / "run" / "log.json").read_text())["steps"] == {
        "part_decoders": 40, "root_path": 0}


def _encoder_latents(tokenizer: PartTokenizer, features: np.ndarray) -> dict:
    """{part: (1, d_p, N)} the encoder outputs the codes of `features` are quantised from."""
    from smoogpt.motion.parts import split_parts
    x = tokenizer.pad_to_multiple(tokenizer.normalize(torch.from_numpy(features)[None]))
    with torch.no_grad():
        return tokenizer.vqvae.encoder({p: v.transpose(1, 2) for p, v in split_parts(x).items()})


def test_arm_decoders_learn_from_latents_between_codes_and_the_other_parts_stay_bit_identical(tmp_path):
    """part_decoder_parts trains only the arms; latent_mix decodes windows from points between
    the code vectors and the encoder outputs, where the diffusion head's latents lie."""
    torch.set_num_threads(1)
    arms = np.concatenate([PART_FEATURE_INDEX["left_arm"], PART_FEATURE_INDEX["right_arm"]])
    walks = _walks(8, seed=4)
    for k, walk in enumerate(walks):     # arms that swing with the steps, as a walk's do
        t = np.arange(len(walk))[:, None] / FPS
        walk[:, arms] += np.sin(2 * np.pi * (0.8 + 0.1 * k) * t + np.linspace(0, np.pi, len(arms))[None])
    stage_one = _stage_one(seed=0, takes=walks, steps=10)
    stage_one.save_pretrained(tmp_path / "stage_one")
    cfg = DecoderTrainConfig(part_decoder_steps=150, part_decoder_batch_size=8, part_decoder_window=32,
                             part_decoder_lr=3e-3, part_decoder_parts=["left_arm", "right_arm"], latent_mix=0.5,
                             root_path_steps=0, warmup_steps=2, val_every=150, checkpoint_every=150, log_every=10,
                             threads=1, device="cpu")
    result = train_decoders(tmp_path / "stage_one", RootPathModelConfig(width=16, blocks=2), cfg, tmp_path / "run",
                            export_dir=tmp_path / "export", takes=(walks, walks[:2]))
    trained = PartTokenizer.from_pretrained(result.export_dir)
    assert trained.code_fingerprint() == stage_one.code_fingerprint()
    others = np.setdiff1d(np.arange(walks[0].shape[1]), arms)
    for features in walks[:3]:
        z = _encoder_latents(stage_one, features)
        latents = {p: v[0].T for p, v in z.items()}
        # The saved checkpoint is fp16: the untouched parts agree with its rounding, bit for bit.
        reference_model = PartTokenizer.from_pretrained(tmp_path / "stage_one")
        with torch.no_grad():
            before, after = stage_one.decode_latents(latents).numpy(), trained.decode_latents(latents).numpy()
            reference = reference_model.decode_latents(latents).numpy()
        np.testing.assert_array_equal(after[:, others], reference[:, others])
        target = np.pad(features, ((0, len(after) - len(features)), (0, 0)), mode="edge")
        error = lambda decoded: (np.abs(decoded[: len(features), arms] - target[: len(features), arms])
                                 / stage_one.std.numpy()[arms]).mean()
        assert error(after) < 0.8 * error(before)
    with pytest.raises(InputError, match="part_decoder_parts"):
        DecoderTrainConfig(part_decoder_parts=["left_hand"])
    with pytest.raises(InputError, match="latent_mix"):
        DecoderTrainConfig(latent_mix=1.5)


def test_crops_sliced_from_one_decode_match_the_crops_decoded_alone_away_from_their_edges():
    """decode_once: the same windows as `windows` draws, their codes' vectors exactly, and the
    decode equal to the crop's own decode except near the crop's edges (the decoders'
    receptive field sees past them)."""
    from smoogpt.train.decoders import EncodedTakes, part_decode
    from smoogpt.tokenizer.root_path import ROOT_PATH_PARTS

    torch.set_num_threads(1)
    walks = _walks(4, frames=160, seed=2)
    model = _stage_one(seed=0, takes=walks, steps=5)
    data = EncodedTakes(model, walks, seed=0)
    data.decode_once(model, ROOT_PATH_PARTS)
    codes, x, mask = data.windows(3, 0, 4, 96, salt=1)
    vectors, decoded, x_once, mask_once = data.decoded_windows(3, 0, 4, 96, salt=1)
    assert torch.equal(x, x_once) and torch.equal(mask, mask_once)
    with torch.no_grad():
        crop_vectors, crop_decoded = part_decode(model, codes)
    for part in ROOT_PATH_PARTS:
        assert torch.equal(vectors[part], crop_vectors[part])
        torch.testing.assert_close(decoded[part][..., 32:-32], crop_decoded[part][..., 32:-32], atol=1e-4, rtol=1e-4)


def test_the_shipped_recipe_reads_and_bad_windows_are_refused(tmp_path):
    model_cfg, train_cfg = load_recipe(REPO / "configs" / "tokenizer_decoders.json")
    assert train_cfg.root_path_window % 4 == 0 and train_cfg.part_decoder_window % 4 == 0
    assert model_cfg.width > 0 and model_cfg.blocks > 0
    with pytest.raises(InputError, match="root_path_window"):
        DecoderTrainConfig(root_path_window=0)
    _stage_one().save_pretrained(tmp_path / "stage_one")
    with pytest.raises(InputError, match="multiple of the downsampling"):
        train_decoders(tmp_path / "stage_one", RootPathModelConfig(), DecoderTrainConfig(part_decoder_window=30),
                       tmp_path / "run", takes=([], []))


def test_the_root_path_decoder_reads_the_nearest_codes_of_latents_between_codes():
    """It learnt on code vectors; the diffusion head's refined latents lie between codes."""
    walks = _walks(4, seed=5)
    model = _with_root_path(_stage_one(seed=0, takes=walks, steps=10))
    tokens = model.encode(walks[0])
    exact = {p: z[None].transpose(1, 2) for p, z in model.latents(tokens).items()}
    torch.manual_seed(0)
    nudged = {p: z + 1e-3 * torch.randn_like(z) for p, z in exact.items()}
    snapped = model._nearest_codes(nudged)
    for part, z in snapped.items():
        assert torch.equal(z, exact[part]), part


def test_a_four_channel_root_path_decoder_brings_the_root_height_back(tmp_path):
    # Root-aligned joints are measured from the decoded pelvis: its height error is in every
    # joint's. Walks whose root height goes with what the legs' channels say (as the decoded
    # hips do): the fourth channel learns it, the three velocity channels alone cannot.
    torch.set_num_threads(1)
    walks = _walks(12, seed=0)
    for k, features in enumerate(walks):
        features[:, 3] = 0.80 + 0.2 * k / (len(walks) - 1)
    stage_one = _stage_one(seed=0, takes=walks)
    stage_one.save_pretrained(tmp_path / "stage_one")
    (tmp_path / "stage_one" / "training.json").write_text(json.dumps({"step": 0}))

    def height_error(tokenizer):
        return float(np.mean([np.abs(tokenizer.reconstruct(w).cpu().numpy()[:, 3] - w[:, 3]).mean() for w in walks]))

    cfg = DecoderTrainConfig(part_decoder_steps=0, root_path_steps=300, root_path_batch_size=8, root_path_window=96,
                             root_path_lr=1e-2, warmup_steps=10, val_every=300, checkpoint_every=300, log_every=25,
                             threads=1, device="cpu", root_path_decode_once=True)
    errors = {}
    for channels in (3, 4):
        result = train_decoders(tmp_path / "stage_one", RootPathModelConfig(width=32, blocks=3, channels=channels),
                                cfg, tmp_path / f"run{channels}", export_dir=tmp_path / f"export{channels}",
                                takes=(walks, walks[:2]))
        trained = PartTokenizer.from_pretrained(result.export_dir)
        assert trained.config.root_path_channels == channels and trained.root_path.channels == channels
        assert trained.code_fingerprint() == stage_one.code_fingerprint()
        errors[channels] = height_error(trained)
    before = height_error(stage_one)
    assert errors[3] == pytest.approx(before, rel=1e-4)        # the velocities' decoder leaves the height
    assert errors[4] < 0.8 * before, (before, errors)          # 12 → 7.6 mm measured
    with pytest.raises(InputError, match="root_path_channels"):
        replace(stage_one.config, root_path_width=16, root_path_channels=5)
