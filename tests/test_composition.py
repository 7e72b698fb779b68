"""Clause-level composition rules (the composer's training target) on describer texts and
the shipped lexicon's entries."""

from __future__ import annotations

import pytest

from smoogpt import skeleton as sk
from smoogpt.text.composition import (compose_part_text, compose_parts, fit_word_limit, split_clauses, travels,
                                      word_count)
from smoogpt.text.describer import SET_WORD_LIMIT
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
    # the style's step grade whole: "very short" is not the content's "short" (it was cut to it)
    assert out["left_leg"].startswith("walks with very short steps") and "normal steps" not in out["left_leg"]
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


# --- the word limit of a set a person reads ---------------------------------------------
# Describer texts of a real Bandai kick take (its content template before the limit): 92 words.
KICK = {"root": "moves to the right slowly, stops and starts, turns one way and the other several times, strong bounce",
        "backbone": "upright, then leans forward slightly, head up, torso rocks side to side",
        "left_arm": "raises the left hand to shoulder height and lowers it three times, elbow bent",
        "right_arm": "raises the right hand to shoulder height and lowers it several times, elbow bent",
        "left_leg": "walks to the right with very short steps, steps slowly, knee slightly bent, wide stance",
        "right_leg": "kicks to the side three times, high, walks to the right with very short steps, steps slowly, "
                     "knee bent"}


def _texts(part: str, text: str) -> list[str]:
    return [c.text for c in split_clauses(part, text)]


def test_word_limit_drops_qualities_first_and_keeps_each_part_s_action():
    assert word_count(KICK) >= 80
    fitted = fit_word_limit(KICK)
    assert word_count(fitted) < SET_WORD_LIMIT
    assert "kicks to the side three times" in fitted["right_leg"]
    assert "turns one way and the other several times" in fitted["root"]          # actions outlast qualities
    for part in sk.PART_NAMES:
        kept, every = _texts(part, fitted[part]), _texts(part, KICK[part])
        assert kept and kept[0] == every[0]
        assert [c for c in every if c in kept] == kept                              # same clauses, same order
    assert "strong bounce" not in fitted["root"] and "elbow bent" not in fitted["left_arm"]


# Describer texts of a whole real CMU boxing take (cmu-m21/box-1, the box template's): 84 words.
BOX = {"root": "moves forward slowly, stops and starts, turns one way and the other several times, strong bounce",
       "backbone": "bows forward several times then straightens, rounded back, head up, shoulders rotate",
       "left_arm": "raises the left hand to shoulder height and lowers it several times, punches forward several times, "
                   "elbow bent",
       "right_arm": "throws overhand twice, raises the right hand to shoulder height and lowers it several times, "
                    "punches forward several times, elbow bent",
       "left_leg": "walks with very short steps, steps quickly, knee bent, wide stance",
       "right_leg": "walks with very short steps, steps quickly, knee bent, wide stance"}


def test_word_limit_keeps_the_punches_a_boxing_take_throws():
    # Among actions an event goes last: cut as the last clause, the punches had left the box template.
    fitted = fit_word_limit(BOX)
    assert word_count(fitted) < SET_WORD_LIMIT
    for arm in ("left_arm", "right_arm"):
        assert "punches forward several times" in fitted[arm], fitted[arm]
        kept, every = _texts(arm, fitted[arm]), _texts(arm, BOX[arm])
        assert kept[0] == every[0] and [c for c in every if c in kept] == kept


def test_word_limit_keeps_a_symmetric_set_symmetric_and_a_short_set_unchanged():
    from smoogpt.text.describer import swap_sides

    long_walk = {"root": "moves forward at a moderate pace, then moves to the right slowly, then moves forward at "
                         "a moderate pace, slight bounce, sways side to side",
                 "backbone": "leans forward slightly, rounded back, head down",
                 "left_arm": "wide swing, elbow slightly bent, arm held out, hand at hip height",
                 "right_arm": "wide swing, elbow slightly bent, arm held out, hand at hip height",
                 "left_leg": "walks with normal steps, steps slowly, knee slightly bent, wide stance",
                 "right_leg": "walks with normal steps, steps slowly, knee slightly bent, wide stance"}
    fitted = fit_word_limit(long_walk)
    assert word_count(fitted) < SET_WORD_LIMIT
    assert fitted["right_arm"] == swap_sides(fitted["left_arm"]) != long_walk["left_arm"]
    assert fitted["right_leg"] == swap_sides(fitted["left_leg"])
    assert fitted["root"].startswith("moves forward at a moderate pace, then moves to the right slowly, then")
    short = {**WALK, "left_arm": "swings with the steps; wide swing"}
    assert fit_word_limit(short) == short


def test_composed_sets_stay_under_the_word_limit(lexicon):
    for style in ("Drunk", "Penguin", "Sweep", "Frog", "old", "zombie"):
        composed = compose_parts(KICK, lexicon.lookup(style).parts)
        assert word_count(composed) < SET_WORD_LIMIT, style
        assert "kicks to the side three times" in composed["right_leg"]


def test_a_body_standing_still_takes_no_qualities_of_stepping(lexicon):
    proud, old = lexicon.lookup("proud").parts, lexicon.lookup("old").parts
    assert "feet cross over" in proud["left_leg"] and "stiff" in old["backbone"]
    standing = compose_parts(WAVE, {**proud, "backbone": old["backbone"]})
    assert "cross" not in standing["left_leg"] + standing["right_leg"]
    assert "stiff" not in standing["backbone"] and "hunched" in standing["backbone"]
    walking = compose_parts(WALK, {**proud, "backbone": old["backbone"]})
    assert "feet cross over" in walking["left_leg"] and "stiff" in walking["backbone"]
    zombie_standing = compose_parts(WAVE, lexicon.lookup("zombie").parts)
    assert "stiff" not in zombie_standing["left_leg"] and "stiff" not in zombie_standing["backbone"]


def test_a_run_takes_no_walking_cadence_or_shuffle(lexicon):
    run = {**WALK, "root": "moves forward quickly", "left_leg": "runs with short steps, narrow stance",
           "right_leg": "runs with short steps, narrow stance"}
    old = lexicon.lookup("old").parts
    assert "shuffles" in old["left_leg"]
    composed = compose_parts(run, {**old, "left_leg": old["left_leg"] + ", steps slowly",
                                   "right_leg": old["right_leg"] + ", steps slowly"})
    for leg in ("left_leg", "right_leg"):
        assert composed[leg].startswith("runs with very short steps") and "knee bent" in composed[leg]   # the style's grade
        assert "shuffles" not in composed[leg] and "steps slowly" not in composed[leg]
    walked = compose_parts(WALK, old)
    assert "shuffles" in walked["left_leg"]


def _content_template(name: str) -> dict:
    import json
    from smoogpt.paths import ASSETS_DIR

    return json.loads((ASSETS_DIR / "lexicon" / "content_templates.json").read_text())["contents"][name]["parts"]


def test_a_sideways_walk_keeps_the_style_posture(lexicon):
    # The shipped walk-left template (a real take's describer texts) twists the trunk toward
    # where it goes: the twist is the content's, the stoop and the head are the style's.
    sideways = _content_template("walk-left")
    assert "twists" in sideways["backbone"] and "upright" in sideways["backbone"]
    out = compose_parts(sideways, lexicon.lookup("old").parts)["backbone"]
    assert out.startswith("leans forward about 15 degrees") and "hunched" in out and "head down" in out
    assert "upright" not in out and "chest lifted" not in out and "head up" not in out
    assert "twists to the right" in out
    # a bow still owns the back: the style gives it only its head and stiffness
    bowed = compose_parts(_content_template("bow"), lexicon.lookup("old").parts)["backbone"]
    assert bowed.startswith("bows forward") and "leans forward about 15 degrees" not in bowed


def test_a_very_grade_of_steps_survives_composition(lexicon):
    # Sad's and exhausted's real walks take very short steps (their entries say so); the
    # composed walk said "short" (the rule read "very short" as "short").
    walk = _content_template("walk")
    for name in ("sad", "exhausted", "elderly", "old"):
        assert "very short steps" in lexicon.lookup(name).parts["left_leg"], name
        for leg in ("left_leg", "right_leg"):
            assert "very short steps" in compose_parts(walk, lexicon.lookup(name).parts)[leg], (name, leg)


def test_a_jog_on_the_spot_keeps_its_feet_leaving_the_ground_whatever_the_style(lexicon):
    # The old entry shuffles; on a jog on the spot the clearance edit planted both feet.
    old = lexicon.lookup("old").parts
    assert "shuffles" in old["left_leg"]
    jog = dict(_content_template("run"), root="jogs on the spot, slight bounce",
               left_leg="jogs on the spot, knee bent", right_leg="jogs on the spot, knee bent")
    composed = compose_parts(jog, old)
    for leg in ("left_leg", "right_leg"):
        assert composed[leg].startswith("jogs on the spot") and "shuffles" not in composed[leg], composed[leg]
    assert "hunched" in composed["backbone"]         # the rest of the style stays
    walk = compose_parts(_content_template("walk"), old)
    assert "shuffles" in walk["left_leg"]           # a walk still shuffles


@pytest.fixture(scope="module")
def angry_dash(tmp_path_factory):
    """A real Bandai-1 dash (angry): the built dataset's take, or converted from the shared archive."""
    from smoogpt import data
    from tests.conftest import convert_bandai_takes

    if (data.default_cache_dir() / "manifest.json").exists():
        return data.load_takes(contents=("dash",), styles=("angry",))[0]
    return convert_bandai_takes(1, {"dash_angry_001": "train"}, tmp_path_factory.mktemp("bandai1_dash"))[0]


def test_a_run_read_as_the_style_gives_a_walk_no_run_pace(angry_dash):
    # The motion protocols' reference for walk × angry is a dash: its describer texts say how
    # fast that dash went and that it runs, which is the dash's content, not how angry walks.
    from smoogpt.text.composition import gait_of, style_for_gait
    from smoogpt.text.describer import describe

    style = describe(angry_dash.joints)["parts"]
    walk = _content_template("walk")
    assert gait_of(style) == "runs" and gait_of(walk) == "walks" and "fast pace" in style["root"]
    composed = compose_parts(walk, style)
    assert "fast" not in composed["root"] and composed["root"].startswith("moves forward at a moderate pace")
    for leg in ("left_leg", "right_leg"):
        assert composed[leg].startswith("walks with") and "runs" not in composed[leg]
    # the rest of the style is kept: its lean, sway, arms and stance
    assert "leans forward about 20 degrees" in composed["backbone"] and "sways side to side" in composed["root"]
    assert composed["right_arm"] == compose_part_text("right_arm", walk["right_arm"], style["right_arm"], True)
    assert "narrow stance" in composed["left_leg"]
    # a run content takes the dash's pace as it did; lexicon entries never change
    run = _content_template("run")
    assert style_for_gait(style, run) == style


def test_lexicon_entries_are_never_cut_by_the_gait_rule(lexicon):
    for content in ("walk", "run", "bow", "walk-left"):
        parts = _content_template(content)
        for entry in lexicon:
            assert style_for_gait_unchanged(entry.parts, parts), (entry.name, content)


def style_for_gait_unchanged(style: dict, content: dict) -> bool:
    from smoogpt.text.composition import style_for_gait

    return style_for_gait(style, content) == dict(style)
