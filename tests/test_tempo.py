"""Action tempo: "moves quickly" / "moves slowly" on the acting part of an action in place
plays it faster or slower, from as much more or less generated motion; walks are left to
pace control; the reasoner writes the clause where a sentence's speed word belongs."""

from __future__ import annotations

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.motion.representation import features_from_joints, joints_from_features
from smoogpt.motion.retarget import load_motion_joints
from smoogpt.refine.tempo import TEMPO_RATES, action_tempo, play_at_tempo
from smoogpt.text.composition import compose_part_text, tempo_clause_of, with_tempo_clause

J = sk.JOINT_INDEX
STANDING = {"root": "stays in place", "backbone": "bows forward then straightens, head slightly down",
            "left_arm": "hangs relaxed at the side", "right_arm": "hangs relaxed at the side",
            "left_leg": "stands still", "right_leg": "stands still"}


@pytest.fixture(scope="module")
def raise_take(bandai_files) -> np.ndarray:
    return joints_from_features(features_from_joints(load_motion_joints(bandai_files["dataset-2_raise-up-right-hand_normal_001"])))


def test_the_tempo_clause_is_read_on_the_acting_part_and_not_on_a_walk():
    slow = dict(STANDING, backbone=with_tempo_clause(STANDING["backbone"], "slowly"))
    assert slow["backbone"] == "bows forward then straightens, head slightly down, moves slowly"
    request = action_tempo(slow)
    assert request.rate == TEMPO_RATES["slowly"] < 1 and request.parts == ("backbone",)
    assert request.source_length(30) == 18 and request.played_length(18) == 30
    quick = dict(STANDING, right_arm=with_tempo_clause("punches forward three times", "quickly"))
    assert action_tempo(quick).rate == TEMPO_RATES["quickly"] > 1
    # Set twice, the clause is replaced, not repeated.
    assert with_tempo_clause(with_tempo_clause("punches forward", "quickly"), "slowly") == "punches forward, moves slowly"
    assert action_tempo(STANDING) is None
    walking = dict(quick, left_leg="walks with short steps", right_leg="walks with short steps")
    assert action_tempo(walking) is None                        # the walk's speed is the pace's
    kicking = dict(quick, right_leg="kicks to the side, high, walks with very short steps")
    assert action_tempo(kicking) is not None                    # a dance's steps between kicks
    contradicting = dict(quick, backbone=with_tempo_clause("upright", "slowly"))
    assert action_tempo(contradicting) is None
    assert tempo_clause_of("root", "stays in place, moves quickly") is None
    # Composition keeps an action's tempo clause on the part that acts.
    assert tempo_clause_of("right_arm", compose_part_text("right_arm", quick["right_arm"], "hangs relaxed at the side")) \
        == "quickly"
    assert tempo_clause_of("backbone", compose_part_text("backbone", slow["backbone"], "hunched, head down")) == "slowly"


def test_a_real_action_played_at_a_tempo_keeps_its_length_and_changes_its_speed(raise_take):
    frames = len(raise_take)
    def wrist_speed(joints):
        return np.linalg.norm(np.diff(joints[:, J["right_wrist"]] - joints[:, J["pelvis"]], axis=0), axis=-1).mean()

    # Played faster from 1.5× as much motion, the clip is as long and moves 1.5× as fast.
    source = np.concatenate([raise_take, raise_take[::-1]])[: int(round(frames * 1.5))]
    quick = play_at_tempo(source, 1.5, frames)
    assert quick.shape == raise_take.shape
    assert wrist_speed(quick) == pytest.approx(1.5 * wrist_speed(source), rel=0.1)
    slow = play_at_tempo(raise_take, 0.6, frames)
    assert slow.shape == raise_take.shape
    np.testing.assert_allclose(slow[0], raise_take[0])
    # 0.6× as fast: the take's first 60 % fill the clip, the raise reaches its top later.
    top = int(np.argmax(raise_take[:, J["right_wrist"], 1]))
    top_slow = int(np.argmax(slow[:, J["right_wrist"], 1]))
    assert top_slow == pytest.approx(top / 0.6, abs=2) or top / 0.6 > frames


def test_the_reasoner_writes_a_speed_word_onto_the_part_that_acts():
    from smoogpt.text.grounding import ContentGrounder, SentenceEncoder
    from smoogpt.text.lexicon import load_content_lexicon
    from smoogpt.pipeline import MEMORY_SHARDS, reasoning_templates
    from smoogpt.text.reasoning import DEFAULT_UNKNOWN_CONTENTS, ContentReasoner, known_contents

    encoder = SentenceEncoder()
    templates, undecodable = reasoning_templates(MEMORY_SHARDS)
    reasoner = ContentReasoner(templates, ContentGrounder(known_contents(load_content_lexicon(), templates), encoder),
                               ContentGrounder(load_content_lexicon(DEFAULT_UNKNOWN_CONTENTS), encoder),
                               undecodable=undecodable)
    bow = reasoner.reason("a person bows slowly").parts
    assert tempo_clause_of("backbone", bow["backbone"]) == "slowly" and action_tempo(bow).rate < 1
    kick = reasoner.reason("a person kicks quickly with the left leg").parts
    assert tempo_clause_of("left_leg", kick["left_leg"]) == "quickly"
    assert tempo_clause_of("right_leg", kick["right_leg"]) is None and action_tempo(kick).rate > 1
    raised = reasoner.reason("a person raises the right hand quickly").parts
    assert tempo_clause_of("right_arm", raised["right_arm"]) == "quickly"
    assert tempo_clause_of("left_arm", raised["left_arm"]) is None
    # A wave's speed stays its waving frequency; a walk's its pace: neither gets the clause.
    wave = reasoner.reason("a person waves the right hand quickly").parts
    assert "waves it side to side quickly" in wave["right_arm"] and action_tempo(wave) is None
    walk = reasoner.reason("a person walks slowly").parts
    assert "slowly" in walk["root"] and action_tempo(walk) is None
    # A count asked of a raise is said the describer's way, "once" included.
    once = reasoner.reason("a person raises the right hand once").parts
    assert "and lowers it once" in once["right_arm"]


def test_the_pipeline_plays_an_action_at_its_tempo_and_regenerates_at_the_same_length(tmp_path):
    from tests.tiny import tiny_pipeline

    pipeline = tiny_pipeline(tmp_path)
    parts = dict(STANDING, backbone=with_tempo_clause(STANDING["backbone"], "slowly"))
    slow = pipeline.generate(parts, seconds=2.0, seed=0)
    plain = pipeline.generate(STANDING, seconds=2.0, seed=0)
    clip = pipeline.num_tokens(2.0)
    assert plain.tempo is None and len(plain.tokens["root"]) == clip
    assert slow.tempo["rate"] == TEMPO_RATES["slowly"] and slow.tempo["clip_tokens"] == clip
    assert len(slow.tokens["root"]) == slow.tempo["source_tokens"] == round(clip * TEMPO_RATES["slowly"])
    assert slow.features.shape == plain.features.shape and "tempo" in slow.timings
    off = pipeline.generate(parts, seconds=2.0, seed=0, pace_control=False)
    assert off.tempo is None and len(off.tokens["root"]) == clip
    again = pipeline.generate(parts, seed=1, keep_tokens=slow.tokens, regenerate=["left_arm"])
    assert again.features.shape == slow.features.shape and again.seconds == pytest.approx(slow.seconds)
    assert all(np.array_equal(again.tokens[p], slow.tokens[p]) for p in sk.PART_NAMES if p != "left_arm")
