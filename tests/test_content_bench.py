"""bench content's predicates on real motion: each holds on a real clip that shows it and not
on a real Bandai walk (the way bench fidelity's predicates are checked), and the frozen
sentence file is intact."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from smoogpt.data import cmu_m21, deepmimic, hdm05
from smoogpt.eval.bench import content as C
from smoogpt.eval.bench.fidelity import hand_above_head
from smoogpt.motion.representation import features_from_joints, joints_from_features
from tests.conftest import convert_bandai1_takes
from tests.test_sources import _read, _unpack

# Written before any run and frozen (the heldback third too): a change is a new bench.
SENTENCES_SHA256 = "4a54d4398248ea4db81ae518d2820acca5ae67bdf575eceae34c6a09b4d4f310"


def _canonical(joints: np.ndarray) -> np.ndarray:
    """As the dataset build ships a clip: through the 263-d features (floor at 0)."""
    return joints_from_features(features_from_joints(joints)).astype(np.float64)


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    take = convert_bandai1_takes({"walk_normal_001": "train"}, tmp_path_factory.mktemp("bandai"))[0]
    return take.joints.astype(np.float64)


def test_the_sentence_file_is_the_frozen_one():
    digest = hashlib.sha256(C.DEFAULT_SENTENCES.read_bytes()).hexdigest()
    assert digest == SENTENCES_SHA256
    doc = C.load_sentences()
    splits = [r["split"] for r in doc["sentences"]]
    assert len(splits) >= 60 and abs(splits.count("heldback") / len(splits) - 1 / 3) < 0.02


def test_jump_jumping_jacks_and_squat_on_the_cmu_exercise_clips(tmp_path, walk):
    root = _unpack(tmp_path, "cmu-m21-content", ["content/jump.bvh", "content/jumping-jack.bvh"])
    _, jump, _ = _read(cmu_m21, root, "jump")
    _, jacks, _ = _read(cmu_m21, root, "jumping-jack")
    jump, jacks = _canonical(jump), _canonical(jacks)
    assert C.both_feet_leave_ground(jump[:80], times=2) and C.stays_in_place(jump[:80])
    assert C.both_feet_leave_ground(jacks[:80], times=2) and hand_above_head(jacks[:80], "both") > 0.1
    squat = jacks[160:280]
    assert C.pelvis_drops(squat, 0.25) and C.rises_again(squat) and not C.both_feet_leave_ground(squat)
    assert not C.both_feet_leave_ground(walk) and not C.pelvis_drops(walk, 0.25) and not C.rises_again(walk)


def test_lying_down_and_the_hand_at_the_floor_on_hdm05(tmp_path, walk):
    root = _unpack(tmp_path, "hdm05", ["asf/HDM_bd.asf", "amc/lie_down_on_floor/HDM_bd_lieDownFloor_001_120.amc",
                                       "amc/bend_down_to_floor/HDM_bd_depositFloorR_001_120.amc"])
    _, lie, _ = _read(hdm05, root, "HDM_bd_lieDownFloor_001")
    _, bend, _ = _read(hdm05, root, "HDM_bd_depositFloorR_001")
    lie, bend = _canonical(lie), _canonical(bend)
    assert C.body_horizontal(lie) and C.ends_low(lie, 0.5)
    assert C.hand_near_floor(bend)
    assert not C.body_horizontal(walk) and not C.hand_near_floor(walk) and not C.ends_low(walk, 0.25)


def test_upside_down_crawling_and_getting_up_on_deepmimic(tmp_path, walk):
    names = ["cartwheel", "crawl", "getup_faceup"]
    root = _unpack(tmp_path, "deepmimic", [f"motions/humanoid3d_{n}.txt" for n in names])
    clips = {n: _canonical(_read(deepmimic, root, n)[1]) for n in names}
    assert C.goes_upside_down(clips["cartwheel"]) and not C.goes_upside_down(walk)
    assert C.body_horizontal(clips["crawl"])
    assert C.starts_low(clips["getup_faceup"]) and C.rises_again(clips["getup_faceup"])


def test_turns_circles_claps_and_stepping_on_made_motion(walk):
    """Predicates with no real clip that does exactly that: checked on edits whose answer is known."""
    from smoogpt.motion.representation import rotate_about_y

    n = len(walk)
    pelvis = walk[:, :1] * np.array([1.0, 0.0, 1.0])
    spun = rotate_about_y(walk - pelvis, np.linspace(0.0, 2.0 * np.pi, n)[:, None]) + walk[:1, :1] * np.array([1, 0, 1])
    assert C.turns_by(spun, 360, side="left") and not C.turns_by(spun, 360, side="right") and C.stays_in_place(spun)
    assert C.turns_by(walk, 0) and not C.turns_by(walk, 90)
    assert C.feet_alternate(walk) and not C.walks_in_circle(walk)
    clapping = walk.copy()
    t = np.arange(n) / 20.0
    gap = 0.05 + 0.3 * (0.5 + 0.5 * np.cos(2 * np.pi * 2.0 * t))
    centre = walk[:, C.J["spine3"]] + np.array([0.0, 0.0, 0.3])
    clapping[:, C.J["left_wrist"]] = centre + np.array([1.0, 0.0, 0.0]) * gap[:, None] / 2
    clapping[:, C.J["right_wrist"]] = centre - np.array([1.0, 0.0, 0.0]) * gap[:, None] / 2
    assert C.hands_meet(clapping, times=3) and not C.hands_meet(walk, times=1)
