"""`reason`, `compose` and `generate` on the command line, on tiny untrained checkpoints
saved the way the shipped ones are: the files and their shapes, JSON outputs, and bad input
that exits with status 2, one line, and nothing written."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from smoogpt import skeleton as sk
from smoogpt.cli import main
from smoogpt.lm.model import SMooGPTLanguageModel
from smoogpt.lm.motion_tokens import MotionVocab
from smoogpt.lm.text_tokenizer import train_text_tokenizer
from smoogpt.motion.bvh import read_bvh
from smoogpt.text.composition import compose_parts
from smoogpt.text.lexicon import load_style_lexicon
from smoogpt.tokenizer.model import PartTokenizer
from smoogpt.train.tokenizer import load_recipe
from tests.tiny import TINY_TOKENIZER, tiny_config


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    """A checkpoint folder with lm/ and tokenizer/, as `from_pretrained` expects."""
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("assets")
    lexicon = load_style_lexicon()
    texts = [t for entry in lexicon for t in entry.parts.values()] + ["a person walks forward"]
    tokenizer = PartTokenizer(load_recipe(TINY_TOKENIZER)[0]).eval()
    tokenizer.save_pretrained(root / "tokenizer")
    vocab = MotionVocab.from_tokenizer_config(tokenizer.config)
    text_tokenizer = train_text_tokenizer(texts, tmp_path_factory.mktemp("tok"), vocab_size=300, vocab=vocab)
    torch.manual_seed(0)
    # Paired like a trained model: the LM records the tokenizer whose codes it speaks.
    SMooGPTLanguageModel.from_config(tiny_config(), text_tokenizer).save_pretrained(
        root / "lm", tokenizer_fingerprint=PartTokenizer.from_pretrained(root / "tokenizer").code_fingerprint())
    return root


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_generate_writes_every_file(assets, tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = _run(capsys, "generate", "--content", "a person walks forward", "--style", "old",
                        "--seconds", 2, "--out", out, "--no-video", "--assets", assets)
    assert code == 0, err
    features, joints = np.load(out / "motion.npy"), np.load(out / "joints.npy")
    frames = 2 * sk.FPS
    assert features.shape == (frames, sk.FEATURE_DIM) and joints.shape == (frames, sk.NUM_JOINTS, 3)
    assert np.isfinite(features).all()
    texts = json.loads((out / "parts.json").read_text())
    assert texts["style"]["source"] == "lexicon" and texts["style"]["grounded_to"] == "Old"
    assert set(texts["composed"]) == set(sk.PART_NAMES)
    # What pace control read from the composed texts and did (the tiny model's texts vary).
    assert set(texts["pace_control"]["request"]) == {"travels", "walks", "pace", "steps", "cadence"}
    assert texts["pace_control"]["reason"] and texts["pace_control"]["stride_factor"] > 0
    timings = json.loads((out / "timings.json").read_text())
    assert {"reason", "compose", "generate_tokens", "decode", "pace", "total", "load_models"} <= set(timings)
    bvh = read_bvh(out / "motion.bvh")
    assert bvh.num_frames == frames
    assert not (out / "video.mp4").exists()


def test_generate_from_parts_json_is_reproducible(assets, tmp_path, capsys):
    parts = tmp_path / "parts.json"
    parts.write_text(json.dumps({"parts": load_style_lexicon().get("Zombie").parts}))
    for name in ("a", "b"):
        code, _, err = _run(capsys, "generate", "--parts-json", parts, "--seconds", 1, "--seed", 3,
                            "--out", tmp_path / name, "--no-video", "--assets", assets)
        assert code == 0, err
    assert np.array_equal(np.load(tmp_path / "a" / "motion.npy"), np.load(tmp_path / "b" / "motion.npy"))
    assert json.loads((tmp_path / "a" / "parts.json").read_text())["composed"] == \
        load_style_lexicon().get("Zombie").parts


def test_reason_and_compose_print_part_json(assets, tmp_path, capsys):
    code, out, err = _run(capsys, "reason", "--text", "old", "--style", "--assets", assets)
    assert code == 0, err
    style = json.loads(out)
    assert style["source"] == "lexicon" and style["parts"] == load_style_lexicon().get("Old").parts
    code, out, err = _run(capsys, "reason", "--text", "a person waves with the right hand", "--assets", assets)
    assert code == 0, err
    content = json.loads(out)
    assert set(content["parts"]) == set(sk.PART_NAMES) and all(content["parts"].values())
    (tmp_path / "c.json").write_text(json.dumps(content))
    (tmp_path / "s.json").write_text(json.dumps(style))
    code, out, err = _run(capsys, "compose", "--content-json", tmp_path / "c.json",
                          "--style-json", tmp_path / "s.json", "--assets", assets)
    assert code == 0, err
    assert set(json.loads(out)["parts"]) == set(sk.PART_NAMES)
    code, out, err = _run(capsys, "compose", "--content-json", tmp_path / "c.json",
                          "--style-json", tmp_path / "s.json", "--composer", "rules", "--assets", assets)
    assert code == 0, err
    assert json.loads(out)["parts"] == compose_parts(content["parts"], style["parts"])


def _bad_inputs(tmp_path):
    nan = tmp_path / "nan.npy"
    array = np.zeros((40, sk.FEATURE_DIM), np.float32)
    array[3, 5] = np.nan
    np.save(nan, array)
    wrong = tmp_path / "wrong.npy"
    np.save(wrong, np.zeros((40, 7), np.float32))
    broken = tmp_path / "broken.bvh"
    broken.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    base = ["generate", "--style", "old", "--no-video"]
    return {
        "empty content": (base + ["--content", "   "], "empty"),
        "long content": (base + ["--content", "walk " * 300], "at most 1000"),
        "seconds too long": (base + ["--content", "a person walks", "--seconds", "13"], "seconds"),
        "seconds too short": (base + ["--content", "a person walks", "--seconds", "0.5"], "seconds"),
        "NaN motion": (["generate", "--content", "a person walks", "--style-motion", str(nan), "--no-video"], "NaN"),
        "wrong shape": (["generate", "--content", "a person walks", "--style-motion", str(wrong), "--no-video"],
                        "shape|263"),
        "malformed BVH": (["generate", "--content-motion", str(broken), "--style", "old", "--no-video"], "BVH|bvh"),
        "missing file": (["generate", "--content", "a walk", "--style-motion", str(tmp_path / "nope.bvh"),
                          "--no-video"], "(?i)no such file|not exist"),
        "no style": (["generate", "--content", "a person walks", "--no-video"], "style"),
    }


@pytest.mark.parametrize("case", ["empty content", "long content", "seconds too long", "seconds too short",
                                  "NaN motion", "wrong shape", "malformed BVH", "missing file", "no style"])
def test_bad_input_exits_with_one_line_and_writes_nothing(assets, tmp_path, capsys, case):
    import re

    argv, pattern = _bad_inputs(tmp_path)[case]
    out = tmp_path / "out"
    code, _, err = _run(capsys, *argv, "--out", out, "--assets", assets)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and re.search(pattern, lines[0]), err
    assert not out.exists()
    assert not list(tmp_path.glob(".out-*"))


def test_missing_checkpoints_are_a_clear_error(tmp_path, capsys):
    code, _, err = _run(capsys, "reason", "--text", "a person walks", "--assets", tmp_path)
    assert code == 2 and "checkpoints are missing" in err
