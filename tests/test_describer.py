"""Tests of the kinematic describer (smoogpt.text.describer, smoogpt.motion.kinematics) and of
`python -m smoogpt describe`.

Synthetic motions with known properties are built here by forward kinematics of the rest
pose (REST_DIRECTIONS · BONE_LENGTHS: standing, arms hanging, facing +Z); real takes come
from the dataset cache when it is built, else straight from the Bandai archives.
"""

from __future__ import annotations

import dataclasses
import json
import random
import re
import tarfile
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.errors import MotionFileError
from smoogpt.motion.representation import (features_from_joints, joints_from_features, mirror_joints,
                                           rotate_about_y)
from smoogpt.text import describer as d
from smoogpt.motion.kinematics import THRESHOLDS, Thresholds, measure, segment

from .conftest import BANDAI, HUMANML3D_REFERENCE

J = sk.JOINT_INDEX
OFFSETS = sk.REST_DIRECTIONS * sk.BONE_LENGTHS[:, None]
STYLE_WORDS = {"happy", "sad", "angry", "proud", "old", "tired", "feminine", "masculine", "childish",
               "elderly", "exhausted", "youthful", "zombie", "drunk", "normal"}


# --- synthetic motions ------------------------------------------------------------------
def rest_pose() -> np.ndarray:
    """(22, 3) standing rest pose, feet on the floor, facing +Z, left at +X, head up."""
    offsets = OFFSETS.copy()
    # HumanML3D's rest offset of the head points forward; a standing person's head is above the neck.
    offsets[J["head"]] = [0.0, sk.BONE_LENGTHS[J["head"]], 0.0]
    pose = np.zeros((sk.NUM_JOINTS, 3))
    for j in range(1, sk.NUM_JOINTS):
        pose[j] = pose[sk.PARENTS[j]] + offsets[j]
    pose[:, 1] -= pose[:, 1].min()
    return pose


def _hang(angle: np.ndarray, length: float) -> np.ndarray:
    """A bone hanging down, rotated by `angle` (T,) about the forward axis (+ swings it to +X)."""
    return np.stack([length * np.sin(angle), -length * np.cos(angle), np.zeros_like(angle)], axis=-1)


def build(frames: int, *, velocity=(0.0, 0.0), yaw0: float = 0.0, yaw=None, left=None, right=None) -> np.ndarray:
    """A synthetic motion (T, 22, 3).

    velocity: world (x, z) pelvis velocity, m/s, constant or (T, 2). yaw0 / yaw (T,): facing
    angle in radians (+ turns left, towards +X). left / right: functions t (T,) → (raise,
    bend) in radians: the upper arm swung outward from hanging by `raise`, the forearm
    bent further outward by `bend`, both in the body's frontal plane.
    """
    t = np.arange(frames) / sk.FPS
    pose = np.repeat(rest_pose()[None], frames, axis=0)
    for side, spec in (("left", left), ("right", right)):
        if spec is None:
            continue
        lift, bend = (np.broadcast_to(np.asarray(v, dtype=float), t.shape) for v in spec(t))
        sign = 1.0 if side == "left" else -1.0
        s, e, w = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
        pose[:, e] = pose[:, s] + _hang(sign * lift, sk.BONE_LENGTHS[e])
        pose[:, w] = pose[:, e] + _hang(sign * (lift + bend), sk.BONE_LENGTHS[w])
    heading = np.full(frames, yaw0) if yaw is None else np.asarray(yaw, dtype=float)
    pelvis = pose[:, :1].copy()
    pose = rotate_about_y(pose - pelvis, heading[:, None]) + pelvis
    velocity = np.broadcast_to(np.asarray(velocity, dtype=float), (frames, 2))
    travelled = np.concatenate([np.zeros((1, 2)), np.cumsum(velocity[:-1], axis=0) / sk.FPS])
    pose[..., 0] += travelled[:, None, 0]
    pose[..., 2] += travelled[:, None, 1]
    return pose


def _ramp(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """0 before `start`, 1 after `end`, smooth in between."""
    x = np.clip((t - start) / (end - start), 0.0, 1.0)
    return x * x * (3 - 2 * x)


def raise_and_lower(t: np.ndarray):
    """Hand hanging, raised straight above the head (1–1.5 s), held, lowered (2.5–3 s)."""
    up = _ramp(t, 1.0, 1.5) - _ramp(t, 2.5, 3.0)
    return np.radians(170.0) * up, 0.0 * t


def raise_wave_lower(t: np.ndarray, hz: float = 2.5, seconds: float = 2.0):
    """Upper arm out to the side, forearm up, waved side to side at `hz` for `seconds` from 1.5 s."""
    end = 1.5 + seconds
    up = _ramp(t, 0.8, 1.4) - _ramp(t, end + 0.1, end + 0.7)
    wave = np.radians(30.0) * np.sin(2 * np.pi * hz * t) * _ramp(t, 1.4, 1.6) * (1 - _ramp(t, end - 0.1, end + 0.1))
    return np.radians(90.0) * up, (np.radians(90.0) + wave) * up


def still() -> np.ndarray:
    return build(60)


def swapped(texts: dict) -> dict:
    """The texts a mirrored motion should get: sides swapped in words and in part keys."""
    parts = {part: d.swap_sides(texts["parts"][sk.MIRROR_PARTS[part]]) for part in sk.PART_NAMES}
    return {"global": d.swap_sides(texts["global"]), "parts": parts}


# --- output contract and synthetic motions ----------------------------------------------
def test_output_contract_and_vocabulary():
    texts = d.describe(build(100, left=raise_and_lower), seed=4)
    assert set(texts) == {"global", "parts"}
    assert tuple(texts["parts"]) == sk.PART_NAMES
    for text in [texts["global"], *texts["parts"].values()]:
        assert isinstance(text, str) and text and text == text.lower()
        assert not STYLE_WORDS & set(re.findall(r"[a-z]+", text))
        assert len(text) <= 200


def test_standing_still_says_still():
    texts = d.describe(still())
    parts = texts["parts"]
    assert re.fullmatch(r"(stays in place|stays in one spot|remains in place|does not leave the spot)", parts["root"])
    assert not d.says_moving(parts["root"])
    for side in ("left", "right"):
        assert re.search(r"\b(hangs|rests)\b", parts[f"{side}_arm"]) and re.search(r"held still|does not move",
                                                                               parts[f"{side}_arm"])
        assert re.match(r"(stands still|stays planted|stands in place)", parts[f"{side}_leg"])
    assert parts["backbone"] in ("upright", "keeps the back upright", "holds the torso upright")
    assert re.search(r"\b(stands|stays)\b", texts["global"])
    stats = measure(still())
    assert stats.root.speed == 0.0 and stats.root.direction == "still" and stats.root.turns == ()
    assert stats.left_arm.level == "low" and stats.left_arm.peak_level == "low"


def test_raising_the_left_hand():
    motion = build(80, left=raise_and_lower)
    texts = d.describe(motion)
    left, right = texts["parts"]["left_arm"], texts["parts"]["right_arm"]
    assert d.says_raised(left) and "above the head" in left and "lower" in left and "left" in left
    assert not d.says_raised(right) and not d.says_waving(left)
    assert "left hand" in texts["global"] and re.search(r"rais", texts["global"])
    stats = measure(motion)
    assert stats.left_arm.peak_level == "above_head" and stats.right_arm.peak_level == "low"
    assert [p.label for p in stats.left_arm.phases] == ["low", "above_head", "low"]
    assert stats.left_arm.peak_elbow_deg > 175


def test_waving_the_right_hand_quickly():
    motion = build(100, right=raise_wave_lower)
    texts = d.describe(motion)
    right = texts["parts"]["right_arm"]
    assert d.says_waving(right) and re.search(r"\b(quickly|fast)\b", right) and d.says_raised(right)
    assert not d.says_waving(texts["parts"]["left_arm"])
    assert "waving the right hand" in texts["global"] or "waves the right hand" in texts["global"]
    arm = measure(motion).right_arm
    assert arm.wave_hz == pytest.approx(2.5, abs=0.3)
    assert 0.1 < arm.wave_size < 0.35           # forearm ±30°: ±0.13 m


def test_slow_waving_is_slow():
    stats = measure(build(160, left=lambda t: raise_wave_lower(t, hz=0.75, seconds=4.5)))
    assert stats.left_arm.wave_hz == pytest.approx(0.75, abs=0.1)
    assert re.search(r"\bslow", d.describe_stats(stats)["parts"]["left_arm"])


@pytest.mark.parametrize("yaw0, velocity, direction", [
    (0.0, (0.0, 1.2), "forward"), (0.0, (0.0, -1.0), "backward"),
    (0.0, (1.0, 0.0), "left"), (0.0, (-1.0, 0.0), "right"),
    # Facing +X, the body's left is −Z: directions follow the body, not the world.
    (np.pi / 2, (1.2, 0.0), "forward"), (np.pi / 2, (0.0, -1.0), "left"), (np.pi / 2, (-1.0, 0.0), "backward"),
])
def test_root_direction_in_the_body_frame(yaw0, velocity, direction):
    texts = d.describe(build(60, velocity=velocity, yaw0=yaw0))
    assert d.says_direction(texts["parts"]["root"], direction)
    for other in {"forward", "backward", "left", "right"} - {direction}:
        assert not d.says_direction(texts["parts"]["root"], other)
    assert measure(build(60, velocity=velocity, yaw0=yaw0)).root.direction == direction


def test_speed_words_follow_the_speed():
    slow = d.describe(build(60, velocity=(0.0, 0.5)))["parts"]["root"]
    moderate = d.describe(build(60, velocity=(0.0, 1.3)))["parts"]["root"]
    fast = d.describe(build(60, velocity=(0.0, 2.5)))["parts"]["root"]
    assert re.search(r"slowly|slow pace", slow)
    assert re.search(r"moderate|steady|even", moderate)
    assert re.search(r"quickly|fast", fast)
    assert measure(build(60, velocity=(0.0, 1.3))).root.speed == pytest.approx(1.3, rel=0.02)


@pytest.mark.parametrize("degrees, side", [(90.0, "left"), (-90.0, "right"), (45.0, "left")])
def test_turning_in_place(degrees, side):
    t = np.arange(80) / sk.FPS
    motion = build(80, yaw=np.radians(degrees) * _ramp(t, 1.0, 3.0))
    root = d.describe(motion)["parts"]["root"]
    assert d.says_turning(root, side) and f"{abs(int(degrees))} degrees" in root
    assert not d.says_moving(root)
    turns = measure(motion).root.turns
    assert len(turns) == 1 and turns[0] == pytest.approx(degrees, abs=8)


def test_arm_swing_together_or_alternating():
    def swing(phase):
        return lambda t: (np.radians(25.0) * np.sin(2 * np.pi * 0.9 * t + phase), 0.0 * t)

    def forward_swing(motion):
        # Turn the sideways swing of `build` into a forward-and-back swing: rotate each arm
        # about its shoulder by 90° about the vertical axis (mirrored between the sides).
        out = motion.copy()
        for side, angle in (("left", -np.pi / 2), ("right", np.pi / 2)):
            s = J[f"{side}_shoulder"]
            for joint in (J[f"{side}_elbow"], J[f"{side}_wrist"]):
                out[:, joint] = rotate_about_y(motion[:, joint] - motion[:, s], angle) + motion[:, s]
        return out

    together = forward_swing(build(80, velocity=(0.0, 1.2), left=swing(0.0), right=swing(0.0)))
    alternating = forward_swing(build(80, velocity=(0.0, 1.2), left=swing(0.0), right=swing(np.pi)))
    a, b = measure(alternating), measure(together)
    assert a.left_arm.together < -0.9 and b.left_arm.together > 0.9
    assert a.left_arm.swing == pytest.approx(2 * np.sin(np.radians(25.0)) * 0.52, rel=0.15)
    assert re.search(r"\bswing", d.describe_stats(a)["parts"]["left_arm"])
    assert re.search(r"(together with|in sync with) the right arm", d.describe_stats(b)["parts"]["left_arm"])
    assert not re.search(r"together|in sync", d.describe_stats(a)["parts"]["left_arm"])


def test_standing_then_walking_forward_is_two_phases():
    velocity = np.zeros((80, 2))
    velocity[40:, 1] = 1.2
    stats = measure(build(80, velocity=velocity))
    assert [p.label for p in stats.root.phases] == ["still", "forward"]
    assert stats.root.phases[1].start == pytest.approx(40, abs=3)
    root = d.describe_stats(stats)["parts"]["root"]
    assert re.match(r"(stays in place|stays in one spot|remains in place|does not leave the spot), then "
                    r"(moves|travels|goes) (forward|ahead)", root)


def test_zigzag():
    t = np.arange(100) / sk.FPS
    velocity = np.stack([0.8 * np.sign(np.sin(np.pi * t + 1e-9)), np.full_like(t, 1.0)], axis=1)
    root = d.describe(build(100, velocity=velocity))["parts"]["root"]
    assert "zigzag" in root and d.says_direction(root, "forward")
    assert d.describe(mirror_joints(build(100, velocity=velocity)))["parts"]["root"] == d.swap_sides(root)


def test_phase_segmentation_merges_short_runs():
    phases = segment(["a"] * 10 + ["b"] * 2 + ["a"] * 10 + ["c"] * 9, 4)
    assert [(p.label, p.start, p.end) for p in phases] == [("a", 0, 22), ("c", 22, 31)]
    assert segment([], 3) == ()
    # Depends on run lengths only: relabelled sequences segment the same way.
    relabelled = segment(["x"] * 10 + ["y"] * 2 + ["x"] * 10 + ["z"] * 9, 4)
    assert [(p.start, p.end) for p in relabelled] == [(p.start, p.end) for p in phases]


# --- symmetry, determinism, paraphrases --------------------------------------------------
@pytest.mark.parametrize("motion", [
    build(80, left=raise_and_lower),
    build(100, right=raise_wave_lower, velocity=(0.3, 1.0)),
    build(80, yaw=np.radians(70.0) * _ramp(np.arange(80) / sk.FPS, 0.5, 2.5), velocity=(0.0, 1.0)),
], ids=["raise", "wave-walk", "turn"])
@pytest.mark.parametrize("seed", [0, 5])
def test_mirrored_motion_gets_mirrored_texts(motion, seed):
    assert d.describe(mirror_joints(motion), seed=seed) == swapped(d.describe(motion, seed=seed))


def test_mirrored_stats_swap_sides():
    motion = build(100, right=raise_wave_lower, velocity=(0.4, 1.0))
    a, b = measure(motion), measure(mirror_joints(motion))
    assert dataclasses.replace(b.left_arm, side="right") == a.right_arm
    assert b.root.direction_deg == pytest.approx(-a.root.direction_deg)
    assert b.root.direction == a.root.direction.replace("left", "right")


def test_same_seed_same_texts_and_no_global_rng():
    motion = build(100, right=raise_wave_lower)
    random.seed(123)
    np.random.seed(7)
    py_state, np_state = random.getstate(), np.random.get_state()
    first = d.describe(motion, seed=11)
    assert d.describe(motion, seed=11) == first
    assert random.getstate() == py_state
    assert all(np.array_equal(x, y) for x, y in zip(np.random.get_state(), np_state) if isinstance(x, np.ndarray))


def test_seeds_vary_the_wording_not_the_facts():
    motion = build(100, left=raise_wave_lower, velocity=(0.0, 1.0))
    texts = [d.describe(motion, seed=s) for s in range(8)]
    for part in ("root", "left_arm", "right_arm", "left_leg"):
        assert len({t["parts"][part] for t in texts}) > 1, part
    assert len({t["global"] for t in texts}) > 1
    for t in texts:
        assert d.says_waving(t["parts"]["left_arm"]) and d.says_raised(t["parts"]["left_arm"])
        assert d.says_direction(t["parts"]["root"], "forward")
        assert not d.says_waving(t["parts"]["right_arm"])


# --- inputs and thresholds ---------------------------------------------------------------
def test_features_are_described_like_joints():
    motion = build(80, left=raise_and_lower, velocity=(0.0, 1.0))
    from_features = d.describe(features_from_joints(motion))
    assert d.says_raised(from_features["parts"]["left_arm"]) and not d.says_raised(from_features["parts"]["right_arm"])
    assert d.says_direction(from_features["parts"]["root"], "forward")
    np.testing.assert_allclose(d.motion_to_joints(features_from_joints(motion)),
                               joints_from_features(features_from_joints(motion)))


@pytest.mark.parametrize("shape", [(10, sk.NUM_JOINTS - 1, 3), (10, sk.FEATURE_DIM - 1), (sk.FEATURE_DIM,),
                                   (10, sk.NUM_JOINTS, 2)])
def test_bad_shapes_raise_motion_file_error(shape):
    with pytest.raises(MotionFileError, match="expected"):
        d.describe(np.zeros(shape))


def test_non_finite_and_one_frame_inputs():
    motion = still()
    motion[3, 5, 1] = np.nan
    with pytest.raises(MotionFileError):
        d.describe(motion)
    texts = d.describe(still()[:1])
    assert not d.says_moving(texts["parts"]["root"])


def test_thresholds_are_frozen_and_decide():
    with pytest.raises(dataclasses.FrozenInstanceError):
        THRESHOLDS.still_speed = 1.0
    motion = build(60, velocity=(0.0, 0.6))
    assert d.says_moving(d.describe(motion)["parts"]["root"])
    lenient = Thresholds(still_speed=1.0)
    assert not d.says_moving(d.describe(motion, thresholds=lenient)["parts"]["root"])


def test_summary_numbers():
    summary = measure(build(60, velocity=(0.0, 1.0))).summary()
    assert summary["speed"] == pytest.approx(1.0, rel=0.02)
    assert summary["lean_deg"] == pytest.approx(0.0, abs=1.0)
    assert summary["pelvis_height_ratio"] == pytest.approx(1.0, abs=0.03)
    assert all(isinstance(v, float) for v in summary.values())


# --- real motions -----------------------------------------------------------------------
class _Take(NamedTuple):
    take_id: str
    dataset: int
    content: str
    style: str
    split: str
    joints: np.ndarray


# Test-split contents the tests check, plus walk-back, which has no test takes (dataset 1
# has one take per content × style, and single takes go to train), so all of it is used.
TEST_CONTENTS = ("raise-up-right-hand", "wave-left-hand", "walk-turn-left", "walk", "run")
ALL_CONTENTS = ("walk-back",)
FALLBACK_PER_CONTENT = 8   # without a dataset cache, the first takes of each content but this one:
EVERY_TEST_TAKE = "raise-up-right-hand"


def _from_archives() -> list[_Take]:
    """Takes straight from the Bandai archives (one streaming pass each), converted as the data build does.

    Every test-split take of EVERY_TEST_TAKE; of the other contents the first
    FALLBACK_PER_CONTENT takes in the archive, whatever their split.
    """
    import tempfile

    from smoogpt.data import assign_splits
    from smoogpt.motion.retarget import load_motion_joints

    if not BANDAI.exists():
        pytest.skip(f"neither a dataset cache nor the Bandai archives ({BANDAI}) are available")
    wanted = TEST_CONTENTS + ALL_CONTENTS
    files: dict[str, tuple[int, bytes]] = {}
    counts: dict[str, int] = {}
    for dataset in (1, 2):
        # Reading members in archive order keeps xz decompression to a single pass.
        with tarfile.open(BANDAI / f"dataset-{dataset}.tar.xz") as tar:
            for member in tar:
                name = member.name.rsplit("/", 1)[-1]
                if not name.endswith(".bvh") or name.split("_")[1] not in wanted:
                    continue
                content = name.split("_")[1]
                if content != EVERY_TEST_TAKE and counts.get(content, 0) >= FALLBACK_PER_CONTENT:
                    continue
                counts[content] = counts.get(content, 0) + 1
                files[name[:-4]] = (dataset, tar.extractfile(member).read())
    groups: dict = {}
    for take_id in files:
        groups.setdefault(tuple(take_id.split("_")[1:3]), []).append(take_id)
    split_of, _ = assign_splits(groups)
    takes = []
    with tempfile.TemporaryDirectory() as tmp:
        for take_id, (dataset, data) in sorted(files.items()):
            content, style = take_id.split("_")[1:3]
            if content == EVERY_TEST_TAKE and split_of[take_id] != "test":
                continue
            path = Path(tmp) / f"{take_id}.bvh"
            path.write_bytes(data)
            canonical = joints_from_features(features_from_joints(load_motion_joints(path)))
            takes.append(_Take(take_id, dataset, content, style, split_of[take_id], canonical))
    return takes


@pytest.fixture(scope="session")
def real_takes() -> list[_Take]:
    """Test-split takes of TEST_CONTENTS and every take of ALL_CONTENTS, as canonical joints."""
    from smoogpt import data

    cache = data.default_cache_dir()
    if not (cache / "manifest.json").exists():
        return _from_archives()
    takes = data.load_takes("test", contents=TEST_CONTENTS) + data.load_takes(None, contents=ALL_CONTENTS)
    return [_Take(t.take_id, t.dataset, t.content, t.style, t.split, t.joints) for t in takes]


@pytest.fixture(scope="session")
def real_texts(real_takes) -> dict[str, list[tuple[_Take, dict]]]:
    out: dict = {}
    for take in real_takes:
        out.setdefault(take.content, []).append((take, d.describe(take.joints)))
    return out


def _share(items, check) -> float:
    return sum(1 for take, texts in items if check(texts)) / len(items)


def test_every_raise_up_right_hand_test_take_raises_the_right_hand_only(real_texts):
    items = real_texts["raise-up-right-hand"]
    assert len(items) >= 10
    for take, texts in items:
        assert d.says_raised(texts["parts"]["right_arm"]), (take.take_id, texts)
        assert not d.says_raised(texts["parts"]["left_arm"]), (take.take_id, texts)
        assert not d.says_moving(texts["parts"]["root"]), (take.take_id, texts)


def test_wave_left_hand_waves_the_left_hand(real_texts):
    items = real_texts["wave-left-hand"]
    assert _share(items, lambda t: d.says_waving(t["parts"]["left_arm"])) >= 0.9
    assert _share(items, lambda t: not d.says_waving(t["parts"]["right_arm"])) >= 0.95


def test_walk_back_moves_backward(real_texts):
    items = real_texts["walk-back"]
    assert len(items) >= 5
    assert _share(items, lambda t: d.says_direction(t["parts"]["root"], "backward")) >= 0.9


def test_walk_turn_left_turns_left(real_texts):
    items = real_texts["walk-turn-left"]
    assert _share(items, lambda t: d.says_turning(t["parts"]["root"], "left")) >= 0.9
    assert _share(items, lambda t: re.search(r"\b(turns|turning)\b.*\bleft\b", t["global"]) is not None) >= 0.9


def test_walks_and_runs_move_forward_and_runs_are_faster(real_takes, real_texts):
    for content in ("walk", "run"):
        assert _share(real_texts[content], lambda t: d.says_direction(t["parts"]["root"], "forward")) >= 0.9
    assert _share(real_texts["run"], lambda t: re.search(r"\b(runs|sprints)\b", t["global"])) >= 0.9
    speeds = {c: np.median([measure(t.joints).root.speed for t in real_takes if t.content == c]) for c in ("walk", "run")}
    assert 0.8 < speeds["walk"] < 1.6 and speeds["run"] > 1.5 * speeds["walk"]


def test_walk_stats_are_plausible(real_takes):
    stats = [measure(t.joints) for t in real_takes if t.content == "walk" and t.style == "normal"]
    assert stats
    for s in stats:
        assert s.root.gait == "walk" and s.root.moving_share > 0.8
        assert 80 < s.left_leg.cadence < 140 and 0.4 < s.left_leg.step_length < 0.9
        assert 0.9 < s.root.pelvis_height_ratio < 1.02 and abs(s.backbone.lean_deg) < 10
        assert s.left_arm.swing > 0.1 and s.left_arm.together < 0   # arms alternate


def test_real_takes_are_mirror_symmetric(real_takes):
    for take in real_takes[::7]:
        assert d.describe(mirror_joints(take.joints), seed=2) == swapped(d.describe(take.joints, seed=2)), take.take_id


def test_agreement_table(real_takes):
    from smoogpt.eval.bench.describer import agreement_table

    rows = agreement_table(real_takes)
    by_name = {r["property"]: r for r in rows}
    assert {"raised arm", "other arm not raised", "waving arm", "backward", "turning left",
            "moving forward", "faster than walk (same dataset and style)"} <= set(by_name)
    for row in rows:
        assert set(row) == {"property", "contents", "takes", "agree", "share"}
        assert 0 <= row["agree"] <= row["takes"] and row["share"] == pytest.approx(row["agree"] / row["takes"])
    assert by_name["raised arm"]["share"] == 1.0 and by_name["other arm not raised"]["share"] == 1.0
    assert by_name["backward"]["share"] >= 0.9 and by_name["turning left"]["share"] >= 0.9


def test_humanml3d_reference_features_and_joints_agree():
    root = HUMANML3D_REFERENCE
    if not root.exists():
        pytest.skip(f"HumanML3D reference clip not found at {root}")
    joints = np.load(root / "new_joints" / "012314.npy", allow_pickle=False)
    features = np.load(root / "new_joint_vecs" / "012314.npy", allow_pickle=False)
    assert d.describe(features, seed=1) == d.describe(joints, seed=1)
    assert d.describe(mirror_joints(joints), seed=1) == swapped(d.describe(joints, seed=1))


# --- command line -----------------------------------------------------------------------
def test_cli_describe_npy(tmp_path, capsys):
    from smoogpt.cli import main

    joints = build(80, left=raise_and_lower)
    np.save(tmp_path / "joints.npy", joints.astype(np.float32))
    np.save(tmp_path / "features.npy", features_from_joints(joints))
    assert main(["describe", str(tmp_path / "joints.npy"), "--seed", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == d.describe(joints.astype(np.float32), seed=3)
    assert main(["describe", str(tmp_path / "features.npy"), "--stats"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert d.says_raised(out["parts"]["left_arm"]) and "speed" in out["stats"]


@pytest.mark.parametrize("name, content, message", [
    ("bad.npy", np.zeros((10, 21, 3)), "expected"), ("flat.npy", np.zeros(263), "expected"),
    ("take.txt", None, "not a motion file: expected a .bvh"), ("missing.npy", None, "no such file")])
def test_cli_describe_rejects_bad_files(tmp_path, capsys, name, content, message):
    from smoogpt.cli import main

    path = tmp_path / name
    if content is not None:
        np.save(path, content)
    elif name.endswith(".txt"):
        path.write_text("hello")
    assert main(["describe", str(path)]) == 2
    assert message in capsys.readouterr().err


def test_cli_describe_bvh(tmp_path, capsys):
    from smoogpt.cli import main
    from smoogpt.motion.bvh import write_bvh

    joints = build(80, right=raise_and_lower)
    write_bvh(tmp_path / "take.bvh", joints, fps=sk.FPS)
    assert main(["describe", str(tmp_path / "take.bvh")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert d.says_raised(out["parts"]["right_arm"]) and not d.says_raised(out["parts"]["left_arm"])
    assert not d.says_moving(out["parts"]["root"])


def test_every_clause_found_can_be_asked_for_and_the_shown_texts_are_its_first_ones(real_takes):
    """max_clauses=None writes every clause the describer finds (bench fidelity checks a motion
    with it); the default keeps the first MAX_CLAUSES of each part, in the same order."""
    from smoogpt.text.composition import split_clauses

    longer = 0
    for take in real_takes[:40]:
        shown = d.describe(take.joints, canonical=True, max_words=None)["parts"]
        full = d.describe(take.joints, canonical=True, max_clauses=None, max_words=None)["parts"]
        # One more clause allowed: where it differs from the shown text, the limit cut a clause.
        # (A describer clause may hold commas itself, "raises the hand, holds it there", so the
        # comma pieces of a shown text can outnumber MAX_CLAUSES.)
        one_more = d.describe(take.joints, canonical=True, max_clauses=d.MAX_CLAUSES + 1, max_words=None)["parts"]
        for part in sk.PART_NAMES:
            short, every = split_clauses(part, shown[part]), split_clauses(part, full[part])
            assert [c.text for c in every[:len(short)]] == [c.text for c in short]
            assert shown[part] == full[part] or one_more[part] != shown[part]
            longer += len(every) > len(short)
    assert longer > 0                                  # some part has more to say than it shows
    assert d.describe(real_takes[0].joints)["parts"] == d.describe(real_takes[0].joints, max_clauses=d.MAX_CLAUSES)["parts"]


def _is_subsequence(short: list[str], every: list[str]) -> bool:
    rest = iter(every)
    return all(any(c == e for e in rest) for c in short)


def test_shown_sets_stay_under_the_word_limit_keeping_what_each_part_does(real_takes):
    """The six texts a person reads stay under SET_WORD_LIMIT words: qualities go before
    actions, no part loses its first clause, and what is kept is in the describer's order."""
    from smoogpt.text.composition import split_clauses, word_count

    full_sets = [(t, d.describe(t.joints, canonical=True, max_words=None)["parts"]) for t in real_takes]
    long_ones = [(t, full) for t, full in full_sets if word_count(full) >= d.SET_WORD_LIMIT]
    assert len(long_ones) >= 3                          # real takes that need the limit
    for take, full in long_ones:
        shown = d.describe(take.joints, canonical=True)["parts"]
        assert word_count(shown) < d.SET_WORD_LIMIT
        for part in sk.PART_NAMES:
            every = [c.text for c in split_clauses(part, full[part])]
            kept = [c.text for c in split_clauses(part, shown[part])]
            assert kept[:1] == every[:1] and _is_subsequence(kept, every)
    short = next(t for t, full in full_sets if word_count(full) < d.SET_WORD_LIMIT - 10)
    assert d.describe(short.joints, canonical=True)["parts"] == \
        d.describe(short.joints, canonical=True, max_words=None)["parts"]


def test_a_raised_hand_held_without_moving_is_held_still_and_a_wave_is_not(real_takes):
    """The user's "raised above the head, held still" has to be readable back: a raised pose
    held for two seconds says "held still"; the raising take itself and a wave do not."""
    take = next(t for t in real_takes if t.content == "raise-up-right-hand")
    wrist = take.joints[:, sk.JOINT_INDEX["right_wrist"], 1]
    held = np.repeat(take.joints[int(np.argmax(wrist))][None], 60, axis=0)
    right = d.describe(held, canonical=True, max_words=None)["parts"]["right_arm"]
    assert "raised above the head" in right and right.endswith("held still")
    assert "held still" not in d.describe(take.joints, canonical=True, max_words=None)["parts"]["right_arm"]
    wave = next(t for t in real_takes if t.content == "wave-left-hand")
    assert "held still" not in d.describe(wave.joints, canonical=True, max_words=None)["parts"]["left_arm"]
