"""Tests of the calibrated text space: the describer's grade boundaries
(smoogpt.text.calibration), the seen styles' lexicon entries written from the describer
(smoogpt.text.lexicon_calibration) and the describer telling real styles apart."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smoogpt.errors import InputError
from smoogpt.motion.retarget import load_motion_joints
from smoogpt.text import calibration as cal
from smoogpt.text.describer import describe, swap_sides
from smoogpt.motion.kinematics import measure
from smoogpt.text.lexicon import NEUTRAL_PART_TEXT
from smoogpt.text.lexicon_calibration import clause_agreement, clause_key, modal_style_parts

from .conftest import unpack_bandai1

WALKS = ("dataset-1_walk_feminine_001.bvh", "dataset-1_walk_normal_002.bvh", "dataset-1_walk_old_001.bvh",
         "dataset-1_walk_active_001.bvh", "dataset-1_walk_childish_001.bvh", "dataset-1_walk_tired_001.bvh",
         "dataset-1_bow_normal_001.bvh", "dataset-1_bye_normal_001.bvh")


@pytest.fixture(scope="module")
def walks(tmp_path_factory) -> dict[str, np.ndarray]:
    files = unpack_bandai1(set(WALKS), tmp_path_factory.mktemp("calibration"))
    return {name.removesuffix(".bvh"): load_motion_joints(path) for name, path in files.items()}


# --- grade boundaries -------------------------------------------------------------------
def test_shipped_calibration_has_rising_edges_for_every_family_and_statistic():
    calibration = cal.load_calibration()
    for family in cal.FAMILIES:
        for name, quantiles in cal.QUANTILES.items():
            edges = calibration.edges[family][name]
            assert len(edges) == len(quantiles) and list(edges) == sorted(edges), (family, name)
    assert calibration.takes["walk"] > 100 and calibration.takes["in_place"] > 100
    # A grade is the number of boundaries reached: below all, between, above all.
    edges = calibration.edges["walk"]["arm_swing"]
    assert calibration.grade("walk", "arm_swing", edges[0] - 0.01) == 0
    assert calibration.grade("walk", "arm_swing", (edges[1] + edges[2]) / 2) == 2
    assert calibration.grade("walk", "arm_swing", edges[-1] + 0.01) == len(edges)


def test_calibration_boundaries_are_quantiles_of_the_measured_motions(walks):
    stats = [measure(j) for j in walks.values()]
    calibration = cal.calibrate_stats(stats)
    moving = [s for s in stats if cal.family_of(s) == "walk"]
    assert len(moving) >= 5
    swings = [v for s in moving for v in cal.statistic_values(s, "arm_swing")]
    assert np.allclose(calibration.edges["walk"]["arm_swing"], np.quantile(swings, cal.QUANTILES["arm_swing"]))
    standing = [s for s in stats if cal.family_of(s) == "in_place"]
    assert standing, "the bow and the wave stand in place"
    heads = [v for s in standing for v in cal.statistic_values(s, "head_pitch_deg")]
    assert np.allclose(calibration.edges["in_place"]["head_pitch_deg"],
                       np.quantile(heads, cal.QUANTILES["head_pitch_deg"]))


def test_a_malformed_calibration_is_refused(tmp_path):
    good = cal.load_calibration().to_dict()
    falling = json.loads(json.dumps(good))
    falling["edges"]["walk"]["arm_swing"] = [0.5, 0.4, 0.3, 0.2]
    missing = json.loads(json.dumps(good))
    del missing["edges"]["run"]["bounce"]
    for document, message in ((falling, "rising"), (missing, "lacks")):
        path = tmp_path / "calibration.json"
        path.write_text(json.dumps(document))
        with pytest.raises(InputError, match=message):
            cal.load_calibration(path)
    with pytest.raises(InputError, match="no describer calibration"):
        cal.load_calibration(tmp_path / "absent.json")
    with pytest.raises(InputError, match="no calibration for"):
        cal.load_calibration().grade("walk", "not_a_statistic", 1.0)


# --- the describer separates styles -------------------------------------------------------
def test_calibrated_describer_separates_a_feminine_and_a_normal_walk_of_the_same_actor(walks):
    # Dataset 1 is one performer: the same person walking femininely and normally.
    feminine = describe(walks["dataset-1_walk_feminine_001"], canonical=True)["parts"]
    normal = describe(walks["dataset-1_walk_normal_002"], canonical=True)["parts"]
    differing = [p for p in feminine if feminine[p] != normal[p]]
    assert len(differing) >= 4, (feminine, normal)
    # The feminine walk crosses its feet, carries its arms out from the body and lifts its
    # chest; the normal walk's left foot never crosses, its arms hang closer, its chest is
    # not lifted. (Each measured number is far from its boundary.)
    stats_f, stats_n = measure(walks["dataset-1_walk_feminine_001"]), measure(walks["dataset-1_walk_normal_002"])
    assert min(stats_f.left_leg.cross_share, stats_f.right_leg.cross_share) > 0.8 and stats_n.left_leg.cross_share < 0.1
    assert "feet cross over" in feminine["left_leg"] and "feet cross over" in feminine["right_leg"]
    assert "cross" not in normal["left_leg"]
    assert all("arm held out" in feminine[f"{side}_arm"] and "held out" not in normal[f"{side}_arm"]
               for side in ("left", "right"))
    assert "chest lifted" in feminine["backbone"] and "chest lifted" not in normal["backbone"]
    assert "short steps" in feminine["left_leg"] and "long steps" in normal["left_leg"]


def test_graded_words_follow_the_measured_size(walks):
    # An old walk's short steps and a normal walk's long ones get different step words.
    old = describe(walks["dataset-1_walk_old_001"], canonical=True)["parts"]["left_leg"]
    normal = describe(walks["dataset-1_walk_normal_002"], canonical=True)["parts"]["left_leg"]
    assert "short steps" in old and "long steps" in normal


# --- lexicon entries from the describer ---------------------------------------------------
def _takes(*rows):
    parts = ("root", "backbone", "left_arm", "right_arm", "left_leg", "right_leg")
    return [dict(zip(parts, row)) for row in rows]


def test_modal_style_parts_keep_the_majority_clause_of_each_slot_and_mirror_the_sides():
    texts = _takes(
        ("moves forward at a moderate pace, no bounce", "upright, chest lifted", "small swing, arm held out",
         "small swing", "walks with short steps, narrow stance", "walks with short steps, narrow stance"),
        ("moves backward at a moderate pace, no bounce", "upright, head up", "small swing",
         "small swing, arm held out", "walks backward with short steps, narrow stance", "walks with short steps"),
        ("moves to the left slowly, slight bounce", "upright, chest lifted", "wide swing",
         "small swing", "walks to the left with normal steps", "walks with normal steps, narrow stance"),
    )
    parts = modal_style_parts(texts, min_support=0.6)
    assert parts["root"] == "moves at a moderate pace, no bounce"      # the content's direction dropped
    assert parts["backbone"] == "upright, chest lifted"                  # head up: 1 of 3
    assert parts["left_arm"] == parts["right_arm"] == "small swing"      # 5 of 6 arm texts
    assert parts["left_leg"] == "walks with short steps, narrow stance"
    assert parts["right_leg"] == swap_sides(parts["left_leg"])
    # 2 of 3 is under a support of 0.7: nothing is claimed, the content decides.
    assert modal_style_parts(texts, min_support=0.7)["backbone"] == "upright"
    assert modal_style_parts(texts, min_support=0.7)["root"] == NEUTRAL_PART_TEXT


def test_clause_agreement_counts_clauses_that_hold_on_the_takes():
    texts = _takes(("moves forward slowly, no bounce",) + ("upright",) * 5,
                   ("moves forward slowly, strong bounce",) + ("upright",) * 5)
    entry = {"root": "moves slowly, no bounce", "backbone": "upright", "left_arm": NEUTRAL_PART_TEXT,
             "right_arm": NEUTRAL_PART_TEXT, "left_leg": NEUTRAL_PART_TEXT, "right_leg": NEUTRAL_PART_TEXT}
    # pace: 2 of 2, bounce: 1 of 2, upright: 2 of 2 → 5 of 6
    assert clause_agreement(entry, texts) == pytest.approx(5 / 6)
    assert clause_key("walks backward with very short steps") == clause_key("walks with very short steps")
    assert clause_key("very short steps") != clause_key("short steps")


def test_shipped_seen_style_entries_agree_with_the_describer_on_their_walks(walks):
    # The feminine entry was written from the describer's texts of the feminine train walks.
    from smoogpt.text.lexicon import load_style_lexicon

    entry = load_style_lexicon().get("feminine")
    texts = [describe(walks["dataset-1_walk_feminine_001"], canonical=True)["parts"]]
    assert clause_agreement(entry.parts, texts) >= 0.6


# --- the separation figures of bench text-space -------------------------------------------
def test_style_separation_counts_identical_sets_and_classifies_distinct_texts():
    from types import SimpleNamespace

    from smoogpt.eval.bench.separation import style_separation
    from smoogpt.text.grounding import SentenceEncoder

    base = {"root": "moves forward at a moderate pace", "backbone": "upright", "left_arm": "moderate swing",
            "right_arm": "moderate swing", "left_leg": "walks with normal steps", "right_leg": "walks with normal steps"}
    styles = {"feminine": {"backbone": "upright, chest lifted", "left_leg": "walks with short steps, narrow stance"},
              "masculine": {"backbone": "leans forward slightly, rounded back", "left_leg": "walks with long steps, wide stance"},
              "normal": {}}
    takes, texts = [], []
    for style, changes in styles.items():
        for i in range(10):
            split = "test" if i < 3 else "train"
            takes.append(SimpleNamespace(style=style, split=split))
            texts.append({**base, **changes})
    result = style_separation(takes, texts, SentenceEncoder())
    assert result["text_classifier_accuracy"] == 1.0 and result["max_identical_share"] == 0.0
    assert result["distinct_sets"] == 3 and result["per_style"]["normal"]["distinct_sets"] == 1
    # Two styles written identically cannot be told apart, and say so.
    same = [dict(t) for t in texts]
    for take, parts in zip(takes, same):
        if take.style == "feminine":
            parts.update(base)
    result = style_separation(takes, same, SentenceEncoder())
    assert result["per_style"]["feminine"]["identical_to_other_style"] == 1.0
    assert result["max_identical_share"] == 1.0 and result["text_classifier_accuracy"] < 0.9
