"""The shipped checkpoints (assets/lm, assets/tokenizer, assets/diffusion, assets/memory) load with
`SMooGPT.from_pretrained()` and do what their texts say, measured kinematically on
seeded generations: a walk travels, raised arms go above the head, a standing motion stays."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from smoogpt import skeleton as sk
from pathlib import Path

from smoogpt.pipeline import SMooGPT

REPO = Path(__file__).resolve().parents[1]

WALK = {"root": "moves ahead at an even pace", "backbone": "keeps the back upright",
        "left_arm": "swings back and forth with the steps", "right_arm": "swings back and forth with the steps",
        "left_leg": "walks with even steps", "right_leg": "walks with even steps"}
RAISE_BOTH = {"root": "stays in place", "backbone": "keeps the back upright",
              "left_arm": "holds the left arm raised above the head, in sync with the right arm",
              "right_arm": "holds the right arm raised above the head, in sync with the left arm",
              "left_leg": "stands in place", "right_leg": "stands in place"}


@pytest.fixture(scope="module")
def model():
    torch.set_num_threads(1)
    return SMooGPT.from_pretrained()


def _travel(joints: np.ndarray) -> float:
    """Horizontal distance of the pelvis from the first to the last frame, metres."""
    return float(np.linalg.norm(joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]))


def _wrists_above_head(joints: np.ndarray) -> float:
    head = sk.JOINT_NAMES.index("head")
    wrists = [sk.JOINT_NAMES.index("left_wrist"), sk.JOINT_NAMES.index("right_wrist")]
    return float((joints[:, wrists, 1] > joints[:, head:head + 1, 1]).all(axis=1).mean())


def test_shipped_checkpoints_load_together(model):
    assert model.diffusion is not None
    assert 9e6 < model.lm.num_parameters() < 12e6
    assert model.lm.vocab.codebook_sizes == model.tokenizer.config.codebook_sizes


def test_a_walk_travels_and_raised_arms_go_up(model):
    """Five seeded samples of each text set (sampling is the shipped default)."""
    walks = [model.generate(WALK, seconds=4.0, seed=seed).joints for seed in range(5)]
    stands = [model.generate(RAISE_BOTH, seconds=4.0, seed=seed).joints for seed in range(5)]
    assert all(w.shape == (80, sk.NUM_JOINTS, 3) and np.isfinite(w).all() for w in walks)
    travel = [_travel(w) for w in walks]
    assert np.median(travel) > 2.0 and min(travel) > 1.0    # the real test walks: about 4 m in 4 s
    assert all(0.6 < np.median(w[:, 0, 1]) < 1.2 for w in walks)   # pelvis height: upright
    assert max(_travel(s) for s in stands) < 0.5
    assert np.mean([_wrists_above_head(s) for s in stands]) > 0.2  # hands up for part of the clips
    assert max(_wrists_above_head(w) for w in walks) < 0.05


def test_stylize_end_to_end_on_the_shipped_model(model):
    """Default: retrieval from the shipped memory (real motion, no diffusion head); the
    language model generator still runs with the head."""
    result = model.stylize(content="a person walks forward", style="old", seconds=3.0, seed=0)
    assert result.style.source == "lexicon" and result.style.grounded_to == "Old"
    assert result.content.source == "grounded" and result.content.grounded_to == "walk"
    generation = result.generation
    assert generation.generator == "retrieval" and not generation.used_diffusion
    assert {src["take"] for src in generation.retrieval["sources"].values()} and generation.constraints is not None
    assert generation.joints.shape == (60, sk.NUM_JOINTS, 3)
    assert set(result.composed) == set(sk.PART_NAMES) and all(result.composed.values())
    assert result.timings["total"] > 0
    lm = model.stylize(content="a person walks forward", style="old", seconds=3.0, seed=0, generator="lm")
    assert lm.generation.generator == "lm" and lm.generation.used_diffusion and lm.generation.retrieval is None


def test_shipped_memory_matches_the_shipped_tokenizer(model):
    assert model.retriever is not None
    assert model.retriever.memory.tokenizer_fingerprint == model.tokenizer.code_fingerprint()
    assert set(model.retriever.memory.take_styles) <= {"normal", "active", "feminine", "happy", "sad", "angry",
                                                       "proud", "not-confident", "masculinity", "childish",
                                                       "tired", "chimpira", "exhausted", "masculine", "youthful"}


def test_package_exposes_the_pipeline():
    import smoogpt

    assert smoogpt.SMooGPT is SMooGPT
    with pytest.raises(AttributeError):
        smoogpt.NoSuchThing  # noqa: B018


def test_an_uploaded_style_motion_gives_its_own_parts(model, bandai_files):
    """With retrieval, the windows of an uploaded style motion join the memory's for that
    request: texts that describe the upload are answered with the upload's own motion (it
    wins ties as the style asked for), and without the setting with the memory's takes."""
    from smoogpt.memory import PartMemory
    from smoogpt.memory.store import UPLOAD_TAKE

    path = bandai_files["dataset-2_raise-up-right-hand_normal_001"]
    features = model.load_motion(path).features
    own = PartMemory.from_motion(features, model.tokenizer, model.retriever.encoder)
    parts = {p: own.window_text(0, p) for p in sk.PART_NAMES}
    with_upload = model.generate(parts, seconds=3.0, seed=0, style_motion=path, generator="retrieval")
    assert {s["take"] for s in with_upload.retrieval["sources"].values()} == {UPLOAD_TAKE}
    without = model.generate(parts, seconds=3.0, seed=0, style_motion=path, generator="retrieval",
                             upload_candidates=False)
    assert UPLOAD_TAKE not in {s["take"] for s in without.retrieval["sources"].values()}
    assert model.upload_retriever(features) is model.upload_retriever(features)   # built once per upload
    assert model.retriever.memory.num_windows < model.upload_retriever(features).memory.num_windows


def test_a_bow_comes_with_a_bowing_body_and_a_named_gesture_is_done(model):
    """A content action a part text names (the backbone's bow, an arm's wave) must be done:
    the body comes from a window that bows, and an arm replaced for its text comes from a
    window that does its gesture, not from one that only matches its posture words."""
    from smoogpt.eval.bench.fidelity import bow_count, waves

    still = "stands still, leg straight, narrow stance"
    bow = {"root": "stays in place", "backbone": "bows forward then straightens, torso rocks slightly, head slightly down",
           "left_arm": "hand at hip height, elbow bent, arm held close",
           "right_arm": "hand at hip height, elbow bent, arm held close", "left_leg": still, "right_leg": still}
    g = model.generate(bow, seconds=6.0, seed=0, generator="retrieval")
    assert "_bow_" in g.retrieval["sources"]["backbone"]["take"] and bow_count(g.joints) >= 1
    wave = {**bow, "backbone": "upright, chest lifted, head slightly down", "right_arm": "hand on the hip, elbow bent",
            "left_arm": "raises the left hand above the head, waves it side to side quickly, elbow bent"}
    g = model.generate(wave, seconds=6.0, seed=0, generator="retrieval")
    assert waves(g.joints, "left") > 0


def test_the_pipeline_names_upload_styles_with_its_own_recogniser_not_the_judge(model):
    """The nearest-style hint comes from assets/style_recognizer (seen styles only), never from
    bench all's judge: a hint from the judge would steer retrieval to what the judge scores."""
    from smoogpt.data import HELDOUT_STYLES
    from smoogpt.evaluators.style_classifier import StyleClassifier

    labels = set(model.style_classifier.labels)
    assert labels and not labels & set(HELDOUT_STYLES)
    judge = StyleClassifier.from_pretrained(REPO / "assets" / "evaluators" / "style_classifier")
    assert set(HELDOUT_STYLES) <= set(judge.labels)


def test_the_app_steps_make_the_motion_stylize_makes_for_a_held_out_text_style(model, tmp_path):
    """Reason → compose → generate in the app asks retrieval what stylize asks (the same texts,
    style and content hints), so the step-by-step result is the one the API gives."""
    from ui.handlers import AppHandlers, new_session
    from ui.workspace import Workspace

    content, style = "a person walks forward", "like an elderly person"
    expected = model.stylize(content=content, style=style, seconds=4.0, seed=0)
    handlers = AppHandlers(model, Workspace(tmp_path / "ws"))
    session = new_session()
    reasoned_content, reasoned_style, _ = handlers.reason(session, "text", content, None, "text", style, None, 0)
    composed, _ = handlers.compose(session, reasoned_content["parts"], reasoned_style["parts"], seed=0)
    assert composed == expected.composed
    draft = handlers.generate(session, composed, 4.0, 0, render=False)
    tokens = session["results"][0]["tokens"]
    assert all(np.array_equal(np.asarray(tokens[p]), expected.generation.tokens[p]) for p in sk.PART_NAMES), draft
