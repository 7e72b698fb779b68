"""Grounded content reasoning: modifiers, templates from real takes, mirroring, the
not-a-known-content path, and the benchmark's checks."""

from __future__ import annotations

import pytest

from smoogpt.eval.bench.reason import SPLITS, load_sentences, sentence_checks
from smoogpt.skeleton import PART_NAMES
from smoogpt.text.describer import describe, says_direction, says_turning, says_waving
from smoogpt.text.lexicon import load_content_lexicon
from smoogpt.pipeline import MEMORY_SHARDS as SHARDS, reasoning_templates
from smoogpt.text.reasoning import (DEFAULT_UNKNOWN_CONTENTS, ContentReasoner, hold_in_place, known_contents,
                                    load_all_content_templates, load_content_templates, mirror_parts, parse_modifiers,
                                    raise_repeatedly, set_direction, set_pace, set_turn)


@pytest.fixture(scope="module")
def reasoner():
    from smoogpt.text.grounding import ContentGrounder, SentenceEncoder

    encoder = SentenceEncoder()
    templates, undecodable = reasoning_templates(SHARDS)
    return ContentReasoner(templates, ContentGrounder(known_contents(load_content_lexicon(), templates), encoder),
                           ContentGrounder(load_content_lexicon(DEFAULT_UNKNOWN_CONTENTS), encoder),
                           undecodable=undecodable)


@pytest.mark.parametrize("sentence, expected", [
    ("a person walks backward", dict(direction="backward", gait="walk")),
    ("someone sidesteps to the left", dict(direction="left", gait="walk")),
    ("a person walks forward and turns left", dict(direction="forward", turn="left", gait="walk")),
    ("he makes a right turn while walking", dict(turn="right")),
    ("she turns about 90 degrees to the right", dict(turn="right", turn_degrees=90)),
    ("a person waves the left hand twice", dict(sides=("left",), repeats=2)),
    ("someone raises both hands", dict(sides=("left", "right"))),
    ("the man kicks with his right leg", dict(sides=("right",))),
    ("a person jogs slowly", dict(gait="run", speed="slow", direction="forward")),
    ("a person waves quickly", dict(speed="fast")),
])
def test_modifiers_read_from_the_sentence(sentence, expected):
    modifiers = parse_modifiers(sentence)
    for key, value in expected.items():
        assert getattr(modifiers, key) == value, (sentence, key, modifiers)
    assert parse_modifiers("a person waves the left hand").direction is None   # no travel
    assert parse_modifiers("a person walks to the right").turn is None        # travel, not a turn


def test_templates_are_real_takes_of_every_known_content():
    """Every lexicon content has a template of a real normal take: a Bandai take for the Bandai
    contents, an open-source segment ("<source>/<clip>@<first>-<end>") for the shards' contents."""
    templates = load_content_templates()
    everything, _ = reasoning_templates(SHARDS)
    assert {e.name for e in load_content_lexicon()} <= set(everything)
    for name, template in templates.items():
        assert set(template.parts) == set(PART_NAMES) and template.take.split("_")[1] == name
        assert template.take.split("_")[2] == "normal" and template.takes >= 1
    for name in set(everything) - set(templates):
        if everything[name].take.startswith("composed:"):    # made from parts (smoogpt.refine.composed)
            continue
        source, rest = everything[name].take.split("/", 1)
        assert source in ("cmu-iclone", "cmu-acrnn", "cmu-m21", "cmu-expmap", "deepmimic", "hdm05") and "@" in rest
    assert says_direction(templates["walk-back"].parts["root"], "backward")
    assert says_turning(templates["walk-turn-left"].parts["root"], "left")
    assert says_waving(templates["wave-right-hand"].parts["right_arm"])
    assert not says_waving(templates["wave-right-hand"].parts["left_arm"])


def test_template_of_a_real_take_mirrors_to_the_other_side(bandai_files):
    """A real right-hand wave's describer texts, mirrored, read as a left-hand wave."""
    from smoogpt.motion.retarget import load_motion_joints

    joints = load_motion_joints(bandai_files["dataset-2_raise-up-right-hand_normal_001"])
    parts = describe(joints, canonical=True)["parts"]
    mirrored = mirror_parts(parts)
    assert mirrored["left_arm"] == parts["right_arm"].replace("right", "left")
    assert mirrored["right_arm"] == parts["left_arm"].replace("left", "right")
    checks = sentence_checks({"content": "raise-up-left-hand", "gesture": None, "sides": ["left"], "gait": "still"},
                             mirrored)
    assert all(all(v) for v in checks.values()), checks
    assert not all(sentence_checks({"content": "raise-up-left-hand", "gesture": None, "sides": ["left"]},
                                   parts)["side"])


def test_real_walk_texts_take_the_sentence_direction_turn_and_pace(bandai_files):
    from smoogpt.motion.retarget import load_motion_joints

    parts = describe(load_motion_joints(bandai_files["dataset-1_walk_normal_001"]), canonical=True)["parts"]
    assert says_direction(parts["root"], "forward")
    backward = set_direction(parts, "backward")
    assert says_direction(backward["root"], "backward") and not says_direction(backward["root"], "forward")
    assert "backward" in backward["left_leg"] and "backward" in backward["right_leg"]
    turned = set_turn(parts["root"], "left", None)
    assert says_turning(turned, "left") and not says_turning(turned, "right")
    assert says_turning(set_turn(turned, "right", 180), "right") and "180" in set_turn(turned, "right", 180)
    assert "slowly" in set_pace(parts["root"], "slow") and "quickly" in set_pace(parts["root"], "fast")
    assert set_pace("stays in place", "slow") == "stays in place"


def test_in_place_and_repeats_in_the_describer_vocabulary():
    parts = {"root": "moves to the right slowly, stops and starts, turns left by about 90 degrees",
             "backbone": "upright", "left_arm": "hangs relaxed at the side", "right_arm": "hangs relaxed at the side",
             "left_leg": "walks to the right with short steps, steps slowly, wide stance",
             "right_leg": "kicks to the side three times, high, walks to the right with short steps"}
    held = hold_in_place(parts)
    assert held["root"] == "stays in place, turns left by about 90 degrees"
    assert held["left_leg"] == "stands still, wide stance" and held["right_leg"] == "kicks to the side three times, high"
    assert raise_repeatedly("holds the left hand raised above the head, elbow bent", 2) == \
        "raises the left hand above the head and lowers it twice, elbow bent"


@pytest.mark.parametrize("sentence, content, check", [
    ("a person walks backward", "walk-back", lambda p: says_direction(p["root"], "backward")),
    ("a person walks forward and turns left", "walk-turn-left",
     lambda p: says_turning(p["root"], "left") and not says_turning(p["root"], "right")),
    ("a person kicks with the left leg", "kick", lambda p: "kicks" in p["left_leg"] and "kicks" not in p["right_leg"]),
    ("a person kicks with the right leg", "kick",
     lambda p: "kicks" in p["right_leg"] and "runs" not in p["left_leg"] + p["right_leg"]),
    ("someone waves both hands", "wave-both-hands", lambda p: says_waving(p["left_arm"]) and says_waving(p["right_arm"])),
    ("a man runs backward", "run", lambda p: says_direction(p["root"], "backward") and "runs backward" in p["left_leg"]),
    # the real punch and kick takes turn about between repetitions: unasked, no turn; asked, its side
    ("a person punches", "punch",
     lambda p: "stays in place" in p["root"] and not says_turning(p["root"], "left") and "turns" not in p["root"]),
    ("a person kicks with the right leg", "kick", lambda p: p["root"] == "stays in place"),
    ("a person punches and turns right", "punch",
     lambda p: says_turning(p["root"], "right") and not says_turning(p["root"], "left")),
])
def test_modifiers_are_binding(reasoner, sentence, content, check):
    answer = reasoner.reason(sentence)
    assert answer.parts is not None and answer.understanding.content == content
    assert check(answer.parts), answer.parts
    assert answer.understanding.method == "grounded" and content in answer.understanding.note


def test_a_walk_with_a_gesture_takes_the_arm_from_the_gesture(reasoner):
    answer = reasoner.reason("a man walks ahead while waving his right hand")
    u = answer.understanding
    assert (u.content, u.gesture) == ("walk", "wave-right-hand")
    assert says_waving(answer.parts["right_arm"]) and not says_waving(answer.parts["left_arm"])
    assert says_direction(answer.parts["root"], "forward") and "walks" in answer.parts["left_leg"]


@pytest.mark.parametrize("sentence", ["a person plays the violin", "someone brushes their teeth",
                                      "the quarterly tax report", "qwzx blorp"])
def test_sentences_outside_the_data_are_not_claimed_as_known_and_stand_calmly(reasoner, sentence):
    """Honest fallback: the note says the content is not known and names the nearest known
    contents to pick; the texts are a calm standing idle, never another motion."""
    from smoogpt.text.reasoning import IDLE_PARTS

    answer = reasoner.reason(sentence)
    u = answer.understanding
    assert answer.parts == IDLE_PARTS and not u.known and u.method == "idle"
    assert u.note.startswith("Not a known content") and "calm standing idle" in u.note
    assert len(u.nearest) >= 2 and all(name in u.note for name, _ in u.nearest)


def test_every_known_contents_own_aliases_still_ground_to_it(reasoner):
    """The unknown-motion lexicon (100 everyday motions the data does not hold) leaves out
    what the data does hold: no known content's name or alias is claimed by it, and each of
    them is still reasoned from its own content, asked in the words of its definition (a
    sentence, not an alias: an alias is matched exactly and never weighed against the
    unknown motions)."""
    known = load_content_lexicon()
    unknown = load_content_lexicon(DEFAULT_UNKNOWN_CONTENTS)
    unknown_words = {w.lower() for e in unknown for w in (e.name, *e.aliases)}
    assert len(unknown) >= 84    # 100 in session 17; the 14 the open sources now hold (climb too) and sitting down (composed) moved to the known
    for entry in known:
        assert not unknown_words & {w.lower() for w in (entry.name, *entry.aliases)}
        answer = reasoner.reason(entry.definition)
        if entry.name in reasoner.undecodable:   # held by the data, not reproducible yet: said so, by name
            assert not answer.understanding.known and entry.name in answer.understanding.note
            continue
        assert answer.understanding.known and answer.understanding.content == entry.name, \
            (entry.name, answer.understanding.note)


def test_benchmark_sentences_are_annotated_and_split():
    sentences = load_sentences()
    assert len(sentences) >= 150
    known = [s for s in sentences if s["known"]]
    assert len(sentences) - len(known) >= 30
    # bench reason covers the Bandai contents; the open sources' contents are bench content's
    assert {s["content"] for s in known} >= {e.name for e in load_content_lexicon()
                                             if any(src.startswith("bandai") for src in e.sources)}
    assert {s["split"] for s in sentences} == set(SPLITS)
    first = [s for s in sentences if s["split"] in ("tune", "heldback")]     # the first set: a third frozen
    assert abs(sum(s["split"] == "heldback" for s in first) / len(first) - 1 / 3) < 0.03
    for split in ("heldback-2", "heldback-3"):                              # written later, out of data only
        later = [s for s in sentences if s["split"] == split]
        assert len(later) >= 20 and not any(s["known"] for s in later)


def test_sentence_checks_fail_on_contradicting_texts():
    entry = {"content": "walk-back", "gesture": None, "direction": "backward", "gait": "walk", "turn": None,
             "sides": None, "speed": None, "repeats": None}
    wrong = {"root": "moves ahead at a fast pace", "backbone": "upright", "left_arm": "swings with the steps",
             "right_arm": "swings with the steps", "left_leg": "runs, taking long strides",
             "right_leg": "runs, taking long strides"}
    checks = sentence_checks(entry, wrong)
    assert not any(checks["direction"]) and not all(checks["content"])


def test_open_data_answers_are_known_contents_and_only_they_count_as_honest(reasoner):
    """An out-of-data sentence's `open_data` names contents the open sources now hold; claiming
    one of them is honest, claiming another known content still is not."""
    from types import SimpleNamespace

    from smoogpt.eval.bench.reason import score_sentences

    sentences = load_sentences()
    answered = [s for s in sentences if s.get("open_data")]
    assert len(answered) >= 15 and not any(s["known"] for s in answered)
    known_names = {e.name for e in load_content_lexicon()}
    assert all(set(s["open_data"]) <= known_names for s in answered)

    def claims(content):
        texts = SimpleNamespace(understanding={"known": True, "content": content}, grounded_to=content,
                                parts={p: "stands still" for p in ("root", "backbone", "left_arm", "right_arm",
                                                                   "left_leg", "right_leg")})
        return SimpleNamespace(reason_content=lambda text, grounded=True: texts, content_reasoner=None)

    sit = next(s for s in answered if s["text"] == "someone sits down on a chair")
    right = score_sentences(claims("sit down"), [sit], "grounded", progress=False)["out_of_data"]
    wrong = score_sentences(claims("wave-right-hand"), [sit], "grounded", progress=False)["out_of_data"]
    assert right["honest"] == 1.0 and right["honest_without_open_data"] == 0.0
    assert wrong["honest"] == 0.0
