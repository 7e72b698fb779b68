"""Clause-level composition rules (the composer's training target) on describer texts and
the shipped lexicon's entries."""

from __future__ import annotations

import pytest

from smoogpt import skeleton as sk
from smoogpt.text.composition import compose_part_text, compose_parts, split_clauses, travels
from smoogpt.text.lexicon import NEUTRAL_PART_TEXT, load_style_lexicon

# Describer texts of a real normal walk and of a standing right-hand wave (corpus phrasing).
WALK = {"root": "moves forward at a steady pace", "backbone": "upright",
        "left_arm": "swings with the steps, wide swing", "right_arm": "swings forward and back with the steps, wide swing",
        "left_leg": "walks, taking normal steps", "right_leg": "walks, taking normal steps"}
WAVE = {"root": "stays in place", "backbone": "keeps the back upright", "left_arm": "hangs relaxed at the side",
        "right_arm": "raises the right hand above the head, waves it side to side",
        "left_leg": "stands in place", "right_leg": "stands still, knee bent"}


@pytest.fixture(scope="module")
def lexicon():
    return load_style_lexicon()


def test_clauses_get_their_slots():
    slots = [c.slot for c in split_clauses("left_leg", "walks with short steps, knee bent, legs flexed, wide stance, shuffles")]
    assert slots == ["locomotion", "knee", "knee", "stance", "shuffle"]
    assert [c.slot for c in split_clauses("backbone", "leans forward slightly (about 15 degrees), hunched, head down")] == \
        ["posture", "chest", "head"]
    assert [c.slot for c in split_clauses("right_arm", "raises the right hand above the head, then lowers it")] == \
        ["gesture", "gesture"]
    assert split_clauses("root", NEUTRAL_PART_TEXT) == []


def test_old_walk_takes_the_manner_of_the_style(lexicon):
    out = compose_parts(WALK, lexicon.lookup("old").parts)
    assert out["root"] == "moves forward slowly"           # the content's travel, the style's pace
    assert "hunched" in out["backbone"] and "leans forward" in out["backbone"] and "upright" not in out["backbone"]
    assert out["left_leg"].startswith("walks with short steps") and "normal steps" not in out["left_leg"]
    assert "small swing" in out["left_arm"] and "wide swing" not in out["left_arm"]


def test_style_never_adds_steps_or_travel_to_a_standing_content(lexicon):
    for name in ("old", "tired", "chimpira", "Zombie", "March"):
        out = compose_parts(WAVE, lexicon.lookup(name).parts)
        assert out["root"].startswith("stays in place"), (name, out["root"])
        for leg in ("left_leg", "right_leg"):
            assert "steps" not in out[leg] and "walks" not in out[leg] and "shuffles" not in out[leg], (name, out[leg])
        # The waving arm is the content's action and survives every style.
        assert out["right_arm"] == WAVE["right_arm"], name


def test_free_arms_take_the_style_pose(lexicon):
    out = compose_parts(WALK, lexicon.lookup("aeroplane").parts)
    assert out["left_arm"] == lexicon.lookup("aeroplane").parts["left_arm"]
    assert out["left_leg"] == WALK["left_leg"]               # the style leaves the legs to the content
    wave = compose_parts(WAVE, lexicon.lookup("aeroplane").parts)
    assert wave["left_arm"] == lexicon.lookup("aeroplane").parts["left_arm"]   # the idle arm
    assert wave["right_arm"] == WAVE["right_arm"]                              # the waving arm


def test_bow_keeps_the_content_back_and_takes_the_head():
    out = compose_part_text("backbone", "bows forward about 40 degrees, then straightens",
                            "leans back slightly, head looks up", False)
    assert out == "bows forward about 40 degrees, then straightens, head looks up"


def test_swing_only_where_the_body_steps():
    style = "swings forward and back with the steps, small swing, elbow bent"
    assert compose_part_text("left_arm", "hangs relaxed at the side", style, content_travels=False) == \
        "hangs relaxed at the side, elbow bent"
    assert compose_part_text("left_arm", "hangs relaxed at the side", style, content_travels=True) == style
    assert travels(WALK) and not travels(WAVE)


def test_every_lexicon_entry_composes_into_six_texts(lexicon):
    for entry in lexicon:
        for content in (WALK, WAVE):
            out = compose_parts(content, entry.parts)
            assert set(out) == set(sk.PART_NAMES) and all(out.values()), entry.name
            assert all(NEUTRAL_PART_TEXT not in text for text in out.values()), entry.name


def test_a_part_neither_side_describes_keeps_the_content_words():
    neutral = {p: NEUTRAL_PART_TEXT for p in sk.PART_NAMES}
    assert compose_parts(neutral, neutral) == neutral
    assert compose_parts(neutral, WALK) == WALK


def test_missing_parts_are_refused():
    with pytest.raises(ValueError, match="missing"):
        compose_parts({"root": "stays in place"}, WALK)
