"""The style and content lexicons: coverage of the Bandai and 100STYLE labels, the rules
`validate_lexicon` enforces, exact lookup through `normalise_phrase`, and left/right
mirror consistency of the side-specific styles."""

from __future__ import annotations

import copy
import dataclasses
import json
import re

import pytest

from smoogpt.errors import InputError
from smoogpt.skeleton import MIRROR_PARTS, PART_NAMES
from smoogpt.text.lexicon import (
    DEFAULT_CONTENT_LEXICON, DEFAULT_STYLE_LEXICON, NEUTRAL_PART_TEXT, ContentEntry, ContentLexicon,
    LexiconError, StyleEntry, StyleLexicon, load_content_lexicon, load_style_lexicon,
    normalise_phrase, validate_lexicon,
)

BANDAI_STYLES = {
    "bandai-1": ["normal", "happy", "sad", "angry", "proud", "not-confident", "masculinity",
                 "feminine", "childish", "old", "tired", "active", "musical", "giant", "chimpira"],
    "bandai-2": ["active", "elderly", "exhausted", "feminine", "masculine", "normal", "youthful"],
}
BANDAI_CONTENTS = [
    "walk", "run", "dash", "walk-back", "walk-left", "walk-right", "bow", "bye", "guide", "byebye",
    "respond", "call", "punch", "kick", "slash", "dance-short", "walk-turn-left", "walk-turn-right",
    "wave-both-hands", "wave-left-hand", "wave-right-hand", "raise-up-both-hands",
    "raise-up-left-hand", "raise-up-right-hand",
]
LOCOMOTION = {"walk", "run", "dash", "walk-back", "walk-left", "walk-right", "walk-turn-left",
              "walk-turn-right", "jog", "sneak"}
STYLE100 = """Aeroplane Akimbo Angry ArmsAboveHead ArmsBehindBack ArmsBySide ArmsFolded Balance
BeatChest BentForward BentKnees BigSteps BouncyLeft BouncyRight Cat Chicken CrossOver Crouched
CrowdAvoidance Depressed Dinosaur DragLeftLeg DragRightLeg Drunk DuckFoot Elated FairySteps
Flapping FlickLegs Followed GracefulArms HandsBetweenLegs HandsInPockets Heavyset HighKnees
InTheDark KarateChop Kick LawnMower LeanBack LeanLeft LeanRight LeftHop LegsApart LimpLeft
LimpRight LookUp Lunge March Monk Morris Neutral Old OnHeels OnPhoneLeft OnPhoneRight
OnToesBentForward OnToesCrouched PendulumHands Penguin PigeonToed Proud Punch Quail RaisedLeftArm
RaisedRightArm RightHop Roadrunner Robot Rocket Rushed ShieldedLeft ShieldedRight Skip SlideFeet
SpinAntiClock SpinClock Star StartStop Stiff Strutting Superman Swat Sweep Swimming
SwingArmsRound SwingShoulders Teapot Tiptoe TogetherStep TwoFootJump WalkingStickLeft
WalkingStickRight Waving WhirlArms WideLegs WiggleHips WildArms WildLegs Zombie""".split()
REQUESTED_EXTRAS = ["sneaking", "superhero", "monkey", "ninja", "soldier", "ballet dancer",
                    "cowboy", "injured", "shivering with cold", "carrying something heavy",
                    "sleepy", "pirate", "model on a catwalk", "astronaut in low gravity"]
# (left-side style, right-side style): each must be the other's mirror image.
MIRROR_PAIRS = [("BouncyLeft", "BouncyRight"), ("DragLeftLeg", "DragRightLeg"),
                ("LeanLeft", "LeanRight"), ("LeftHop", "RightHop"), ("LimpLeft", "LimpRight"),
                ("OnPhoneLeft", "OnPhoneRight"), ("RaisedLeftArm", "RaisedRightArm"),
                ("ShieldedLeft", "ShieldedRight"), ("SpinAntiClock", "SpinClock"),
                ("WalkingStickLeft", "WalkingStickRight")]
# Character and mood labels that must not leak into part texts (which describe only
# posture and dynamics); "stiff", "crouched" and the like are movement vocabulary.
LABEL_WORDS = ["old", "elderly", "zombie", "drunk", "happy", "sad", "angry", "proud", "robot",
               "monkey", "ninja", "soldier", "pirate", "tired", "exhausted", "childish", "giant",
               "feminine", "masculine", "chimpira", "cowboy", "penguin", "dinosaur", "chicken",
               "superman", "astronaut", "ballet", "monk", "teapot", "thug", "sumo", "frog",
               "cat", "quail", "depressed", "elated", "sleepy", "scared", "toddler", "model"]


@pytest.fixture(scope="module")
def styles() -> StyleLexicon:
    return load_style_lexicon()


@pytest.fixture(scope="module")
def contents() -> ContentLexicon:
    return load_content_lexicon()


def _mirror_text(text: str) -> str:
    return re.sub(r"\b(left|right)\b", lambda m: "right" if m.group(1) == "left" else "left", text)


def _valid_style(name: str = "Sample", **changes) -> dict:
    entry = {
        "name": name, "aliases": [f"{name.lower()} walk", f"like {name.lower()}s"],
        "definition": "a sample style.", "source": "extra",
        "parts": {"root": "moves slowly", "backbone": "hunched, head down",
                  "left_arm": "hangs relaxed at the side", "right_arm": "hangs relaxed at the side",
                  "left_leg": NEUTRAL_PART_TEXT, "right_leg": NEUTRAL_PART_TEXT},
    }
    entry.update(changes)
    return entry


# --- the shipped lexicons ---------------------------------------------------------------

def test_shipped_files_validate_and_are_large_enough(styles, contents):
    validate_lexicon(json.loads(DEFAULT_STYLE_LEXICON.read_text(encoding="utf-8")), kind="style")
    validate_lexicon(json.loads(DEFAULT_CONTENT_LEXICON.read_text(encoding="utf-8")), kind="content")
    assert len(styles) >= 130
    assert len(set(styles.names())) == len(styles)
    assert set(BANDAI_CONTENTS) <= set(contents.names())
    for entry in contents:      # besides the Bandai contents: the open sources' and those made from parts
        assert entry.name in BANDAI_CONTENTS or not any(s.startswith("bandai") for s in entry.sources), entry.name


@pytest.mark.parametrize("dataset", sorted(BANDAI_STYLES))
def test_every_bandai_style_label_is_found_with_its_dataset(styles, dataset):
    for label in BANDAI_STYLES[dataset]:
        entry = styles.lookup(label)
        assert entry is not None, label
        assert dataset in entry.sources, (label, entry.source)
    assert len({lab for labs in BANDAI_STYLES.values() for lab in labs}) == 19


def test_all_100style_names_are_entries_with_split_alias(styles):
    assert len(set(STYLE100)) == 100
    for name in STYLE100:
        assert name in styles, name
        entry = styles.get(name)
        assert "100style" in entry.sources
        split = normalise_phrase(name)
        if " " in split:  # CamelCase names carry their lower-case split form as an alias
            assert split in [a.lower() for a in entry.aliases], name
    assert sorted(e.name for e in styles.by_source("100style")) == sorted(STYLE100)


def test_merged_labels_keep_both_sources(styles):
    assert styles.lookup("old").sources == ("bandai-1", "100style")
    assert styles.lookup("normal").sources == ("bandai-1", "bandai-2")
    assert styles.lookup("elderly").name == "elderly"  # a Bandai-2 style of its own
    assert styles.lookup("elderly") is not styles.lookup("old")


def test_extra_styles_people_ask_for(styles):
    extras = styles.by_source("extra")
    assert len(extras) >= 12
    for phrase in REQUESTED_EXTRAS:
        entry = styles.lookup(phrase)
        assert entry is not None and entry.source == "extra", phrase


def test_entries_are_well_formed(styles, contents):
    for entry in styles:
        assert len(entry.aliases) >= 5, entry.name
        assert "\n" not in entry.definition and len(entry.definition) < 200
        assert set(entry.parts) == set(PART_NAMES)
        assert any(t != NEUTRAL_PART_TEXT for t in entry.parts.values())
    for entry in contents:
        assert len(entry.aliases) >= 12, entry.name  # "a dozen natural ways to say it"
        assert entry.locomotion == (entry.name in LOCOMOTION)


def test_part_texts_carry_no_style_labels(styles):
    pattern = re.compile(r"\b(" + "|".join(LABEL_WORDS) + r")\b")
    for entry in styles:
        for part, text in entry.parts.items():
            assert not pattern.search(text), (entry.name, part, text)
            assert text == text.lower()


def test_part_texts_use_the_describer_vocabulary(styles):
    # Every non-neutral text is built from the shared phrase stock; a few stems per part
    # catch texts written in some other register ("he walks like ...").
    stems = {
        "root": ("moves", "stays", "turns", "bounce", "pelvis", "stops", "sway", "zigzag", "hops"),
        "backbone": ("upright", "leans", "hunched", "chest", "bows", "twists", "rocks", "head", "stiff",
                     "rounded back", "shoulders rotate"),
        "arm": ("hangs", "swing", "held", "hand", "raised", "extended", "elbow", "waves", "folded",
                "punches", "flaps", "chops", "beats"),
        "leg": ("walks", "steps", "lifts", "knee", "legs", "leg", "stance", "kicks", "drags", "shuffles",
                "on the toes", "on the heels", "stands", "hops", "limps", "toes", "takes the weight"),
    }
    for entry in styles:
        for part, text in entry.parts.items():
            if text == NEUTRAL_PART_TEXT:
                continue
            group = part.split("_")[-1] if "_" in part else part
            assert any(stem in text for stem in stems[group]), (entry.name, part, text)


def test_every_lexicon_clause_parses_in_the_composition_grammar(styles):
    # A clause the grammar cannot place ("over and over", "stamps the foot down") is
    # neither composed by its slot nor measurable by the describer.
    from smoogpt.text.composition import split_clauses

    for entry in styles:
        for part, text in entry.parts.items():
            for clause in split_clauses(part, text):
                assert clause.slot != "other", (entry.name, part, clause.text)


def test_seen_style_entries_are_the_describers_words_for_their_walks(styles):
    # The calibrated entries (python -m smoogpt data lexicon) use the graded words.
    assert styles.get("youthful").parts["left_arm"].startswith("very wide swing")
    assert "chest lifted" in styles.get("feminine").parts["backbone"]
    assert "wide stance" in styles.get("masculine").parts["left_leg"]
    assert "very short steps" in styles.get("exhausted").parts["left_leg"]


@pytest.mark.parametrize("left_name,right_name", MIRROR_PAIRS)
def test_side_specific_styles_mirror_each_other(styles, left_name, right_name):
    left, right = styles.get(left_name).parts, styles.get(right_name).parts
    mirrored = {MIRROR_PARTS[part]: _mirror_text(text) for part, text in left.items()}
    assert mirrored == right
    # ...and each is itself asymmetric somewhere (limbs or the backbone's side words).
    assert (left["left_arm"] != left["right_arm"] or left["left_leg"] != left["right_leg"]
            or left["backbone"] != _mirror_text(left["backbone"]) or left["root"] != _mirror_text(left["root"]))


def test_named_side_is_the_side_that_changes(styles):
    assert "limps" in styles.get("LimpLeft").parts["left_leg"]
    assert "limps" not in styles.get("LimpLeft").parts["right_leg"]
    assert "drags the foot" in styles.get("DragRightLeg").parts["right_leg"]
    assert "raised above the head" in styles.get("RaisedRightArm").parts["right_arm"]
    assert styles.get("RaisedRightArm").parts["left_arm"] == NEUTRAL_PART_TEXT
    assert "head height" in styles.get("OnPhoneLeft").parts["left_arm"]
    assert "stick" in styles.get("WalkingStickRight").parts["right_arm"]
    assert "left" in styles.get("LeanLeft").parts["backbone"]
    assert "beside the face" in styles.get("ShieldedLeft").parts["left_arm"]
    assert "hops on this leg" in styles.get("LeftHop").parts["left_leg"]
    assert "turns left" in styles.get("SpinAntiClock").parts["root"]


# --- normalisation and lookup -----------------------------------------------------------

@pytest.mark.parametrize("raw,expected", [
    ("HandsInPockets", "hands in pockets"),
    ("hands-in_pockets!", "hands in pockets"),
    ("OnToesBentForward", "on toes bent forward"),
    ("like a Zombie", "zombie"),
    ("Like an old man", "old man"),
    ("as if drunk", "drunk"),
    ("as a soldier", "soldier"),
    ("a happy person", "happy person"),
    ("someone walking like a zombie", "zombie"),
    ("walking backwards", "walking backwards"),
    ("not-confident", "not confident"),
    ("I'm a little teapot", "im a little teapot"),
    ("like", "like"),
])
def test_normalise_phrase(raw, expected):
    assert normalise_phrase(raw) == expected


@pytest.mark.parametrize("query,name", [
    ("elderly person", "elderly"), ("like a zombie", "Zombie"), ("as if drunk", "Drunk"),
    ("hands in the pockets", "HandsInPockets"), ("a happy person", "happy"),
    ("ARMS ABOVE HEAD", "ArmsAboveHead"), ("arms-above-head", "ArmsAboveHead"),
    ("Not Confident", "not-confident"), ("like a thug", "chimpira"), ("Old", "Old"),
])
def test_style_lookup(styles, query, name):
    assert styles.lookup(query).name == name


def test_lookup_misses_return_none(styles, contents):
    assert styles.lookup("like a tired robot") is None
    assert contents.lookup("qwzx blorp") is None
    with pytest.raises(InputError):
        styles.lookup(None)


@pytest.mark.parametrize("query,name", [
    ("a person strolls ahead", "walk"), ("Walk-Turn-Left", "walk-turn-left"),
    ("waving with the left hand", "wave-left-hand"), ("bye bye", "byebye"),
    ("dance short", "dance-short"),
])
def test_content_lookup(contents, query, name):
    assert contents.lookup(query).name == name


def test_lexicon_container_behaviour(styles, contents):
    assert list(styles)[0].name == styles.names()[0]
    assert "Zombie" in styles and "zombie" not in styles  # `in` tests exact names
    with pytest.raises(KeyError, match="no style named"):
        styles.get("Nope")
    with pytest.raises(KeyError, match="unknown source"):
        styles.by_source("bandai-3")
    assert [n for n in contents.locomotion_names() if n in BANDAI_CONTENTS] == [n for n in BANDAI_CONTENTS
                                                                                 if n in LOCOMOTION]
    entry = styles.get("Zombie")
    with pytest.raises(dataclasses.FrozenInstanceError):
        entry.name = "Other"
    assert hash(entry) == hash(styles.get("Zombie"))
    assert isinstance(contents.get("walk"), ContentEntry)


def test_digest_follows_content_not_formatting(tmp_path, styles):
    compact = tmp_path / "styles.json"
    compact.write_text(json.dumps(json.loads(DEFAULT_STYLE_LEXICON.read_text(encoding="utf-8"))),
                       encoding="utf-8")
    assert load_style_lexicon(compact).digest == styles.digest
    data = json.loads(compact.read_text(encoding="utf-8"))
    data["styles"][0]["aliases"].append("a brand new alias")
    compact.write_text(json.dumps(data), encoding="utf-8")
    assert load_style_lexicon(compact).digest != styles.digest


def test_in_memory_lexicon_round_trip(styles):
    rebuilt = StyleLexicon([StyleEntry(**{**e.to_dict(), "aliases": tuple(e.aliases)}) for e in styles])
    assert rebuilt.digest == styles.digest and rebuilt.names() == styles.names()


# --- validation rules -------------------------------------------------------------------

def _style_lexicon_with(*entries) -> dict:
    return {"version": 1, "styles": list(entries)}


def test_validate_accepts_small_valid_lexicon():
    validate_lexicon(_style_lexicon_with(_valid_style("Alpha"), _valid_style(
        "Beta", parts={**_valid_style()["parts"], "root": "moves quickly"})))


@pytest.mark.parametrize("mutate,message", [
    (lambda e: e["parts"].pop("left_leg"), r"missing parts \['left_leg'\]"),
    (lambda e: e["parts"].update(tail="wags"), r"unknown parts \['tail'\]"),
    (lambda e: e["parts"].update(root=""), r"part 'root' must be a non-empty string"),
    (lambda e: e["parts"].update(root="Moves slowly"), r"part 'root' must be lower case"),
    (lambda e: e["parts"].update(root="moves slowly. hops. stops."), r"3 sentences"),
    (lambda e: e["parts"].update(backbone="moves slowly"), r"parts 'root' and 'backbone' repeat"),
    (lambda e: e["parts"].update(left_leg="hangs relaxed at the side"), r"parts 'left_arm' and 'left_leg' repeat"),
    (lambda e: e.update(parts={p: NEUTRAL_PART_TEXT for p in PART_NAMES}), r"every part is"),
    (lambda e: e.update(source="bandai-3"), r"source 'bandai-3' must be one or more of"),
    (lambda e: e.update(source="extra+extra"), r"source 'extra\+extra'"),
    (lambda e: e.update(aliases=[]), r"aliases must be a non-empty list"),
    (lambda e: e.update(aliases=["foo bar", "Foo-Bar"]), r"repeats another alias"),
    (lambda e: e.update(definition=" padded "), r"definition must be one line"),
    (lambda e: e.update(colour="red"), r"unknown keys \['colour'\]"),
    (lambda e: e.pop("definition"), r"missing keys \['definition'\]"),
    (lambda e: e["parts"].update(left_leg="walks with short steps, steps slowly, knee bent, wide stance, "
                                          "feet cross over now and then, drags the foot, on the toes",
                                 right_leg="walks with long steps, steps quickly, knee slightly bent, narrow stance, "
                                           "feet cross over now and then, lifts the knee high, on the heels"),
     r"the six part texts have \d+ words together; a set a person reads stays under 60"),
])
def test_validate_rejects_broken_entry(mutate, message):
    entry = copy.deepcopy(_valid_style())
    mutate(entry)
    with pytest.raises(LexiconError, match=message):
        validate_lexicon(_style_lexicon_with(entry))


def test_validate_rejects_collisions_across_entries():
    other_parts = {**_valid_style()["parts"], "root": "moves quickly"}
    with pytest.raises(LexiconError, match=r"name collides with 'Alpha'"):
        validate_lexicon(_style_lexicon_with(_valid_style("Alpha"), _valid_style("ALPHA", parts=other_parts)))
    with pytest.raises(LexiconError, match=r"alias 'alpha walk' is already a name or alias of 'Alpha'"):
        validate_lexicon(_style_lexicon_with(
            _valid_style("Alpha"), _valid_style("Beta", aliases=["alpha walk"], parts=other_parts)))
    with pytest.raises(LexiconError, match=r"same six part texts as 'Alpha'"):
        validate_lexicon(_style_lexicon_with(_valid_style("Alpha"), _valid_style("Beta")))


def test_validate_content_rules():
    entry = {"name": "walk", "aliases": ["walking"], "definition": "walking.", "source": "bandai-1",
             "locomotion": True}
    validate_lexicon({"contents": [entry]}, kind="content")
    with pytest.raises(LexiconError, match="locomotion must be true or false"):
        validate_lexicon({"contents": [{**entry, "locomotion": "yes"}]}, kind="content")
    with pytest.raises(LexiconError, match="must have a 'contents' list"):
        validate_lexicon({"styles": [entry]}, kind="content")
    with pytest.raises(LexiconError, match="non-empty list"):
        validate_lexicon([], kind="style")


def test_loading_bad_files_raises_input_error(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_style_lexicon(tmp_path / "missing.json")
    broken = tmp_path / "broken.json"
    broken.write_text("{not json", encoding="utf-8")
    with pytest.raises(InputError, match="not valid JSON"):
        load_content_lexicon(broken)
    future = tmp_path / "future.json"
    future.write_text(json.dumps({"version": 99, "styles": [_valid_style()]}), encoding="utf-8")
    with pytest.raises(InputError, match="format version 99"):
        load_style_lexicon(future)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_style_lexicon_with(_valid_style(source="mocap"))), encoding="utf-8")
    with pytest.raises(LexiconError, match=r"bad\.json: style 'Sample': source 'mocap'"):
        load_style_lexicon(bad)


def test_hand_written_entries_bend_the_elbow_only_where_the_definition_does(styles):
    # "elbow bent" is the sharpest calibrated elbow grade (about 104 degrees and under), and
    # the constraints bend the arm that far: a style without data claims it only when its
    # definition bends the arms. Seen styles' entries are the describer's words for their takes.
    from smoogpt.data import HELDOUT_STYLES

    hand_written = [e for e in styles if e.name.lower() in HELDOUT_STYLES
                    or not any(s.startswith("bandai") for s in e.sources)]
    assert len(hand_written) > 100
    assert [(e.name, e.unsupported_bent_elbows()) for e in hand_written if e.unsupported_bent_elbows()] == []
    # the rule has teeth: an outstretched arm that the definition leaves straight is refused
    musical = styles.get("musical")
    bent = dataclasses.replace(musical, parts={**musical.parts, "left_arm": musical.parts["left_arm"] + ", elbow bent"})
    assert bent.unsupported_bent_elbows() == ["left_arm"]
    # ...and folded arms keep theirs
    assert "elbow bent" in styles.get("ArmsFolded").parts["left_arm"]
    assert styles.get("ArmsFolded").unsupported_bent_elbows() == []


def test_no_entry_drags_both_feet(styles):
    # The describer's "drags the foot" is one foot lower than the other; both feet low is "shuffles".
    both = [e.name for e in styles if all("drags the foot" in e.parts[p] for p in ("left_leg", "right_leg"))]
    assert both == []
    assert "drags the foot" in styles.get("DragLeftLeg").parts["left_leg"]
    assert "shuffles" in styles.get("Zombie").parts["left_leg"]
