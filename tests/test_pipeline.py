"""The pipeline end to end on tiny untrained models: every stage runs, shapes and
constraints hold, partial regeneration keeps the other parts' tokens, bad input is refused."""

from __future__ import annotations

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.pipeline import GenerationConfig, SMooGPT, check_seconds, tidy_part_text
from smoogpt.text.composition import compose_parts
from smoogpt.text.lexicon import load_style_lexicon
from smoogpt.tokenizer.model import PartTokenizer, TokenizerConfig


def test_stylize_runs_every_stage(pipeline):
    result = pipeline.stylize(content="a person walks forward", style="old", seconds=2.0, seed=0)
    assert result.style.source == "lexicon" and result.style.grounded_to == "Old"
    assert result.style.parts == load_style_lexicon().get("Old").parts
    assert set(result.composed) == set(sk.PART_NAMES) and all(result.composed.values())
    generation = result.generation
    tokens_per_part = round(2.0 * sk.FPS / pipeline.frames_per_token)
    assert {len(t) for t in generation.tokens.values()} == {tokens_per_part}
    frames = tokens_per_part * pipeline.frames_per_token
    assert generation.features.shape == (frames, sk.FEATURE_DIM)
    assert generation.joints.shape == (frames, sk.NUM_JOINTS, 3)
    assert np.isfinite(generation.joints).all()
    stages = ("reason", "compose", "generate_tokens", "decode", "rigid_fit")
    assert set(stages) <= set(result.timings)
    assert result.timings["total"] == pytest.approx(sum(v for k, v in result.timings.items() if k != "total"), abs=1e-3)


def test_rules_composer_gives_the_old_walk_its_manner(pipeline):
    result = pipeline.stylize(content="a person walks forward", style="old", seconds=1.0, seed=0, composer="rules")
    assert result.composed == compose_parts(result.content.parts, result.style.parts)
    walk = {"root": "moves forward at a steady pace", "backbone": "upright", "left_arm": "swings with the steps",
            "right_arm": "swings with the steps", "left_leg": "walks", "right_leg": "walks"}
    composed = pipeline.compose(walk, result.style.parts, composer="rules")
    assert "hunched" in composed["backbone"] and composed["left_leg"].startswith("walks with very short steps")


def test_decoded_part_texts_lose_repeated_clauses():
    assert tidy_part_text("swings with the steps,  elbow bent, elbow, elbow, elbow bent") == \
        "swings with the steps, elbow bent, elbow"


def test_generation_is_seeded(pipeline):
    parts = load_style_lexicon().get("Zombie").parts
    a = pipeline.generate(parts, seconds=1.0, seed=3, temperature=1.0, top_k=20)
    b = pipeline.generate(parts, seconds=1.0, seed=3, temperature=1.0, top_k=20)
    c = pipeline.generate(parts, seconds=1.0, seed=4, temperature=1.0, top_k=20)
    assert all(np.array_equal(a.tokens[p], b.tokens[p]) for p in sk.PART_NAMES)
    assert any(not np.array_equal(a.tokens[p], c.tokens[p]) for p in sk.PART_NAMES)


def test_a_generation_config_is_the_same_as_its_keyword_settings(pipeline):
    parts = load_style_lexicon().get("Zombie").parts
    config = GenerationConfig(temperature=1.0, top_k=20, pace_control=False, constraints=False)
    by_config = pipeline.generate(parts, seconds=3.0, seed=3, config=config)
    by_keywords = pipeline.generate(parts, seconds=3.0, seed=3, temperature=1.0, top_k=20, pace_control=False,
                                    constraints=False)
    overridden = pipeline.generate(parts, seconds=3.0, seed=3, config=config, top_k=0)
    assert all(np.array_equal(by_config.tokens[p], by_keywords.tokens[p]) for p in sk.PART_NAMES)
    assert np.array_equal(by_config.joints, by_keywords.joints)
    assert by_config.pace is None and by_config.constraints is None
    assert any(not np.array_equal(by_config.tokens[p], overridden.tokens[p]) for p in sk.PART_NAMES)
    assert config.with_settings(top_k=0) == GenerationConfig(temperature=1.0, top_k=0, pace_control=False,
                                                             constraints=False)
    assert config.with_settings() is config


@pytest.mark.parametrize("settings, message", [
    ({"generator": "diffusion"}, "generator must be one of"), ({"composer": "llm"}, "composer must be one of"),
    ({"temperature": -0.1}, "temperature must be"), ({"temperature": float("nan")}, "temperature must be"),
    ({"top_k": 2.5}, "top_k must be"), ({"top_k": -1}, "top_k must be"),
    ({"style_guidance": float("inf")}, "style_guidance must be"),
])
def test_a_generation_config_refuses_bad_settings(settings, message):
    with pytest.raises(InputError, match=message):
        GenerationConfig(**settings)


def test_an_unknown_generation_setting_is_refused_and_changes_nothing(pipeline):
    parts = load_style_lexicon().get("Zombie").parts
    with pytest.raises(InputError, match=r"unknown generation settings \['use_difusion'\]"):
        pipeline.generate(parts, seconds=1.0, seed=0, use_difusion=False)
    with pytest.raises(InputError, match="unknown generation settings"):
        pipeline.stylize(content="a person walks forward", style="old", seconds=1.0, speed=2)


def test_partial_regeneration_keeps_other_parts(pipeline):
    parts = dict(load_style_lexicon().get("Drunk").parts)
    first = pipeline.generate(parts, seconds=1.0, seed=0, temperature=1.0, top_k=50)
    parts["left_arm"] = "raised above the head, held still"
    second = pipeline.generate(parts, keep_tokens=first.tokens, regenerate=["left_arm"], seed=1,
                               temperature=1.0, top_k=50)
    assert second.regenerated == ("left_arm",)
    for part in sk.PART_NAMES:
        if part != "left_arm":
            assert np.array_equal(first.tokens[part], second.tokens[part])
    assert not np.array_equal(first.tokens["left_arm"], second.tokens["left_arm"])


def test_reason_from_motion(pipeline, humanml3d_reference):
    """The describer reads an upload by default (its texts are the measured ones); the
    model's motion reasoner stays available; both say how the motion was read."""
    from smoogpt.text.describer import describe

    features = humanml3d_reference["features"][:40]
    texts = pipeline.reason(motion=features)
    assert texts.source == "describer" and texts.parts == describe(features)["parts"]
    assert texts.understanding["details"]["seconds_read"] == round(len(features) / sk.FPS, 2)
    assert "kinematic describer" in texts.understanding["note"]
    model = pipeline.reason(motion=features, reasoner="model")
    assert model.source == "model" and set(model.parts) == set(sk.PART_NAMES)
    with pytest.raises(InputError, match="reasoner must be one of"):
        pipeline.reason(motion=features, reasoner="oracle")


@pytest.mark.parametrize("call", [
    lambda p: p.stylize(content="", style="old"),
    lambda p: p.stylize(content="x" * 1001, style="old"),
    lambda p: p.stylize(content="a person walks", style="old", seconds=20),
    lambda p: p.stylize(content="a person walks", style="old", content_motion=np.zeros((10, 263))),
    lambda p: p.generate({"root": "stays in place"}),
    lambda p: p.generate(load_style_lexicon().get("Old").parts, keep_tokens=None, regenerate=["left_arm"]),
    lambda p: p.reason(motion=np.full((30, 263), np.nan)),
    lambda p: p.compose(load_style_lexicon().get("Old").parts, load_style_lexicon().get("Old").parts, composer="gpt"),
])
def test_bad_input_is_refused(pipeline, call):
    with pytest.raises(InputError):
        call(pipeline)


def test_mismatched_models_are_refused(pipeline):
    big = PartTokenizer(TokenizerConfig()).eval()  # the shipped 512 codes per part, not the tiny 32
    with pytest.raises(ValueError, match="not trained together"):
        SMooGPT(pipeline.lm, big, pipeline.style_lexicon)


def test_seconds_bounds():
    assert check_seconds("6") == 6.0
    for bad in (0.5, 12.5, "six", None):
        with pytest.raises(InputError):
            check_seconds(bad)


class _WordEncoder:
    """Stand-in sentence encoder: a text's vector counts a few motion words (L2-normalised)."""
    WORDS = ("walks", "runs", "waves", "stays", "raised")

    def encode(self, texts):
        vectors = np.array([[t.count(w) for w in self.WORDS] + [0.1] for t in texts], float)
        return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)


def test_reasoning_reranks_candidates_and_the_legs_agree_on_the_gait(pipeline, monkeypatch):
    import smoogpt.lm.decoding as decoding

    greedy = ["stays in place", "upright", "hangs at the side", "hangs at the side", "runs fast", "runs"]
    # Two sampled rounds (the prompts repeated); each leg's own best could be a walk for one
    # and a run for the other only if they were picked apart.
    sampled = ["moves ahead", "upright", "hangs", "waves it", "stands", "walks",
               "walks forward", "upright", "hangs", "hangs", "walks, short steps", "runs fast"]
    monkeypatch.setattr(decoding, "generate_text", lambda lm, prompts, **kw: sampled[:len(prompts)])
    chosen = pipeline._rerank("a person walks and waves", [f"p{i}" for i in range(6)], greedy, 3, 0, _WordEncoder())
    assert chosen[0] == "walks forward"                              # root: the closest candidate
    assert chosen[3] == "waves it"                                   # right arm, from another draw
    assert chosen[4] == "walks, short steps" and chosen[5] == "walks"   # legs from different draws, one gait
    # No walking answer for the right leg at all: it mirrors the left leg's.
    sampled[5], sampled[11] = "runs", "stands"
    greedy[4] = "walks, left leg leading"
    chosen = pipeline._rerank("a person walks", [f"p{i}" for i in range(6)], greedy, 3, 0, _WordEncoder())
    assert chosen[4] == "walks, left leg leading" and chosen[5] == "walks, right leg leading"
