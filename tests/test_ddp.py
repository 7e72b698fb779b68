"""DDP tests: every trainer under `torchrun --nproc_per_node=2` (gloo, CPU) on tiny configs and
synthetic data (the tokenizer through its CLI, the others through tests/ddp_worker.py); both
replicas must end with identical weights, and rank 0 must have written the checkpoint and log."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from smoogpt.tokenizer import PartTokenizer
from smoogpt.train import distributed as ddp
from smoogpt.train.tokenizer import load_recipe

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "configs" / "tokenizer_tiny.json"


def test_single_process_context_needs_no_process_group(monkeypatch):
    for name in ("WORLD_SIZE", "RANK", "LOCAL_RANK"):
        monkeypatch.delenv(name, raising=False)
    ctx = ddp.init_distributed("cpu")
    assert (ctx.rank, ctx.world_size, ctx.distributed, ctx.is_main) == (0, 1, False, True)
    module = torch.nn.Linear(2, 2)
    assert ddp.wrap_ddp(module, ctx) is module and ddp.unwrap(module) is module
    assert ddp.gather_digests(module, ctx) == [ddp.state_digest(module)]
    value = torch.tensor([1.0, 3.0])
    assert torch.equal(ddp.all_reduce_mean(value, ctx), value)


def test_state_digest_sees_every_parameter_and_buffer():
    torch.manual_seed(0)
    a = PartTokenizer(load_recipe(TINY)[0])
    b = PartTokenizer(load_recipe(TINY)[0])
    b.load_state_dict(a.state_dict())
    assert ddp.state_digest(a) == ddp.state_digest(b)
    with torch.no_grad():
        b.vqvae.quantizers["left_leg"].ema_count[3] += 1e-3
    assert ddp.state_digest(a) != ddp.state_digest(b)


def test_two_ranks_end_with_identical_weights(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK")}
    env["OMP_NUM_THREADS"] = "1"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--standalone",
           "-m", "smoogpt", "train", "tokenizer", "--config", str(TINY),
           "--out", str(tmp_path / "run"), "--export", str(tmp_path / "export"),
           "--synthetic", "8"]
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]

    steps = load_recipe(TINY)[1].steps
    log = json.loads((tmp_path / "run" / "log.json").read_text())
    assert log["world_size"] == 2 and log["step"] == steps
    digests = log["replica_digests"]
    assert len(digests) == 2 and digests[0] == digests[1]
    checkpoint = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert checkpoint["step"] == steps
    model = PartTokenizer(load_recipe(TINY)[0])
    model.load_state_dict(checkpoint["model"])
    # The checkpoint rank 0 wrote is the state both replicas agreed on.
    assert ddp.state_digest(model) == digests[0]
    # Training moved the codebooks away from their initial zeros on every part.
    for part, q in model.vqvae.quantizers.items():
        assert bool(q.initialised) and float(q.codebook.abs().sum()) > 0, part
    assert PartTokenizer.from_pretrained(tmp_path / "export").config == model.config


def test_the_tokenizer_decoders_train_on_two_ranks_with_identical_replicas(tmp_path):
    """Stage 2 of the tokenizer (both phases) through its CLI under torchrun."""
    torch.manual_seed(0)
    PartTokenizer(load_recipe(TINY)[0]).save_pretrained(tmp_path / "stage_one")
    recipe = {"model": {"width": 16, "blocks": 2},
              "train": {"part_decoder_steps": 3, "part_decoder_batch_size": 4, "part_decoder_window": 16,
                        "root_path_steps": 3, "root_path_batch_size": 4, "root_path_window": 32,
                        "warmup_steps": 1, "val_every": 3, "checkpoint_every": 2, "log_every": 1,
                        "threads": 2, "device": "cpu"}}
    (tmp_path / "recipe.json").write_text(json.dumps(recipe))
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK")}
    env["OMP_NUM_THREADS"] = "1"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--standalone",
           "-m", "smoogpt", "train", "tokenizer-decoders", "--tokenizer", str(tmp_path / "stage_one"),
           "--config", str(tmp_path / "recipe.json"), "--out", str(tmp_path / "run"),
           "--export", str(tmp_path / "export"), "--synthetic", "8"]
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    log = json.loads((tmp_path / "run" / "log.json").read_text())
    assert log["world_size"] == 2 and log["steps"] == {"part_decoders": 3, "root_path": 3}
    digests = log["replica_digests"]
    assert len(digests) == 2 and digests[0] == digests[1]
    exported = PartTokenizer.from_pretrained(tmp_path / "export")
    assert exported.root_path is not None
    assert exported.code_fingerprint() == PartTokenizer.from_pretrained(tmp_path / "stage_one").code_fingerprint()


@pytest.mark.slow
@pytest.mark.parametrize("trainer", ["lm", "diffusion", "retrieval", "style"])
def test_every_trainer_runs_on_two_ranks_with_identical_replicas(trainer, tmp_path):
    """The one training loop (smoogpt.train.loop) under torchrun with gloo: both processes
    train, rank 0 writes the run folder, and the replicas end bit-identical."""
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK")}
    env["OMP_NUM_THREADS"] = "1"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--standalone",
           str(REPO / "tests" / "ddp_worker.py"), trainer, str(tmp_path)]
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    log = json.loads((tmp_path / "run" / "log.json").read_text())
    assert log["world_size"] == 2
    digests = log["replica_digests"]
    assert len(digests) == 2 and digests[0] == digests[1]
    checkpoint = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert all(steps > 0 for steps in checkpoint["steps"].values()) and checkpoint["history"]


def test_the_learning_rate_warms_up_then_decays_to_its_floor():
    from smoogpt.train.loop import lr_factor

    factors = [lr_factor(step, 100, 10, 0.05) for step in range(0, 130)]
    assert factors[0] == pytest.approx(0.1) and factors[9] == pytest.approx(1.0)
    assert all(a >= b for a, b in zip(factors[10:], factors[11:]))       # cosine, never up
    assert factors[55] == pytest.approx(0.05 + 0.95 * 0.5, abs=0.02)      # half way down
    assert factors[100] == pytest.approx(0.05) and factors[129] == pytest.approx(0.05)
