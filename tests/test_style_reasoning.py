"""Free style text read phrase by phrase (smoogpt.text.style_reasoning): named styles from
the shipped lexicon, body-part phrases written over their clause slots, sides, negation,
and the pipeline's reason_style answering with it."""

from __future__ import annotations

import pytest

from smoogpt.pipeline import LEXICON_ANSWER_SCORE
from smoogpt.skeleton import PART_NAMES
from smoogpt.text.composition import split_clauses
from smoogpt.text.grounding import GroundingResult
from smoogpt.text.lexicon import NEUTRAL_PART_TEXT, load_style_lexicon
from smoogpt.text.style_reasoning import BODY_PHRASES, read_style_phrases, stated_clauses


@pytest.fixture(scope="module")
def lexicon():
    return load_style_lexicon()


@pytest.fixture(scope="module")
def exact_ground(lexicon):
    """The grounder without a sentence encoder: exact names and aliases only."""
    def ground(text):
        entry = lexicon.lookup(text)
        if entry is None:
            return GroundingResult(text, (), None, False, False)
        return GroundingResult(text, ((entry.name, 1.0),), entry.name, True, True)
    return ground


def _read(text, ground, lexicon):
    return read_style_phrases(text, ground, lexicon, LEXICON_ANSWER_SCORE)


def _clauses(part, text):
    return [c.text for c in split_clauses(part, text)]


def test_every_body_phrase_clause_fills_a_slot_of_the_grammar():
    for pattern, clauses in BODY_PHRASES:
        for group, clause in clauses.items():
            part = {"arms": "left_arm", "legs": "left_leg"}.get(group, group)
            assert part in PART_NAMES, (pattern, group)
            slots = [c.slot for c in split_clauses(part, clause)]
            assert slots and "other" not in slots, (pattern, clause, slots)


def test_chin_up_is_written_over_the_named_style(exact_ground, lexicon):
    proud = lexicon.get("Proud").parts
    read = _read("proudly, with the chin up", exact_ground, lexicon)
    assert read is not None and read.grounded_to == "Proud"
    backbone = _clauses("backbone", read.parts["backbone"])
    assert "head up" in backbone
    heads = [c for c in split_clauses("backbone", read.parts["backbone"]) if c.slot == "head"]
    assert [c.text for c in heads] == ["head up"]
    for part in PART_NAMES:
        if part != "backbone":
            assert read.parts[part] == proud[part], part
    assert "Proud" in read.understanding["note"] and "head up" in read.understanding["note"]


def test_the_side_a_phrase_names_and_an_arm_pose_replacing_the_swing(exact_ground, lexicon):
    zombie = lexicon.get("Zombie").parts
    read = _read("like a zombie, with the left hand on the hip", exact_ground, lexicon)
    assert read.grounded_to == "Zombie"
    assert _clauses("left_arm", read.parts["left_arm"])[-1] == "hand on the hip"
    assert "extended forward" not in read.parts["left_arm"]      # the stated pose replaced the zombie reach
    assert read.parts["right_arm"] == zombie["right_arm"]
    folded = _read("happy, arms folded", exact_ground, lexicon)
    for arm in ("left_arm", "right_arm"):
        slots = {c.slot for c in split_clauses(arm, folded.parts[arm])}
        assert "folded across the chest" in folded.parts[arm] and not slots & {"amplitude", "swing"}, folded.parts[arm]


def test_a_more_precise_style_clause_of_the_same_claim_is_kept(exact_ground, lexicon):
    bent = lexicon.get("BentForward").parts["backbone"]
    assert "leans forward" in bent
    read = _read("BentForward, bent over", exact_ground, lexicon)
    assert read.parts["backbone"] == bent
    upright = _read("BentForward, walking tall", exact_ground, lexicon)
    postures = [c.text for c in split_clauses("backbone", upright.parts["backbone"]) if c.slot == "posture"]
    assert postures == ["upright"]


def test_negation_states_nothing_and_plain_names_are_left_to_the_caller(exact_ground, lexicon):
    assert stated_clauses("not hunched")[0] == []
    assert [c.clause for c in stated_clauses("without bouncing")[0]] == ["no bounce"]
    assert _read("like a soldier, not hunched", exact_ground, lexicon) is None
    assert _read("like an old man", exact_ground, lexicon) is None
    assert _read("a strange and unusual way", exact_ground, lexicon) is None
    assert _read(", ".join(["head up"] * 13), exact_ground, lexicon) is None       # too many phrases to read


def test_two_named_styles_merge_the_first_keeping_its_slots(exact_ground, lexicon):
    read = _read("proud and angry", exact_ground, lexicon)
    assert [n for _, n, _ in read.styles] == ["Proud", "Angry"]
    proud, angry = lexicon.get("Proud").parts, lexicon.get("Angry").parts
    for part in PART_NAMES:
        mine = split_clauses(part, read.parts[part])
        first = split_clauses(part, proud[part])
        assert [c.text for c in mine[:len(first)]] == [c.text for c in first], part
        assert {c.slot for c in mine[len(first):]}.isdisjoint({c.slot for c in first}), part
        assert all(c.text in angry[part] for c in mine[len(first):]), part


def test_a_body_phrase_alone_leaves_the_other_parts_to_the_content(exact_ground, lexicon):
    read = _read("with long strides and the head held high", exact_ground, lexicon)
    assert read.grounded_to is None
    assert read.parts["left_leg"] == read.parts["right_leg"] == "walks with long steps"
    assert read.parts["backbone"] == "head up"
    assert read.parts["left_arm"] == read.parts["root"] == NEUTRAL_PART_TEXT


def test_reason_style_answers_phrase_by_phrase(pipeline):
    style = pipeline.reason_style("proudly, with the chin up")
    assert style.source == "phrases" and style.grounded_to == "Proud"
    assert "head up" in style.parts["backbone"] and "head slightly down" not in style.parts["backbone"]
    assert style.understanding["method"] == "phrases"
    # A plain name is still the lexicon's own entry.
    assert pipeline.reason_style("proud").source == "lexicon"


def test_step_one_says_how_the_style_was_read(pipeline):
    from ui.handlers import describe_reasoning

    style = pipeline.reason_style("proudly, with the chin up").to_json()
    shown = describe_reasoning({"global": "a person walks forward", "grounding": []}, style)
    assert "phrase by phrase" in shown and "lexicon style Proud" in shown and "head up" in shown
    assert "model's reasoner wrote" not in shown.split("**Style**")[1]


def test_the_style_phrase_benchmark_is_annotated_in_the_describers_words(lexicon):
    from smoogpt.eval.bench.reason import load_style_phrases

    texts = load_style_phrases()
    assert len(texts) >= 40 and {t["split"] for t in texts} == {"tune", "heldback"}
    for entry in texts:
        assert entry["expect"] or entry["absent"], entry["text"]
        for want in entry["expect"] + entry["absent"]:
            part = {"arms": "left_arm", "legs": "left_leg"}.get(want["part"], want["part"])
            assert part in PART_NAMES and want["clause"], entry["text"]
        if entry["style"]:
            lexicon.get(entry["style"])             # a real lexicon name


def test_the_style_phrase_score_counts_both_sides_and_negations(pipeline):
    from smoogpt.eval.bench.reason import score_style_phrases

    entries = [{"text": "proudly, with the chin up", "split": "tune", "style": "Proud",
                "expect": [{"part": "backbone", "clause": "head up"}], "absent": []},
               {"text": "Zombie, with the left hand on the hip", "split": "tune", "style": "Zombie",
                "expect": [{"part": "arms", "clause": "hand on the hip"}],
                "absent": [{"part": "right_arm", "clause": "hand on the hip"}]}]
    read = score_style_phrases(pipeline, entries, "phrases", progress=False)
    # the left hand is on the hip, the right is not: one of two "arms" checks holds
    assert read["stated_checks"] == 3 and read["stated_clauses"] == pytest.approx(2 / 3, abs=1e-3)
    assert read["negated_absent"] == 1.0 and read["style_named"] == 1.0 and read["crashes"] == 0
    assert read["rows"][1]["missed"] == ["arms: hand on the hip"]
    whole = score_style_phrases(pipeline, entries, "whole", progress=False)
    assert whole["rows"][0]["source"] != "phrases"
