"""Gait variants on recorded Bandai walks: the stride or the tempo changes by the asked
factor, the rest of the walk does not, and planted feet stay planted."""

from __future__ import annotations

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.eval.metrics import fs_ratio
from smoogpt.motion.gait import change_tempo, gait_variant, hold_sliding_feet, scale_stride
from smoogpt.motion.representation import features_from_joints, joints_from_features
from smoogpt.motion.retarget import load_motion_joints
from smoogpt.text.describer import describe
from smoogpt.motion.kinematics import measure

J = sk.JOINT_INDEX


@pytest.fixture(scope="module")
def walk(bandai_files) -> np.ndarray:
    """A normal Bandai walk as the dataset stores it (features → canonical joints)."""
    features = features_from_joints(load_motion_joints(bandai_files["dataset-2_walk_normal_001"]))
    return joints_from_features(features)


def _stored(joints: np.ndarray) -> np.ndarray:
    return joints_from_features(features_from_joints(joints))


def test_shorter_strides_keep_the_cadence_and_the_bones(walk):
    shorter = scale_stride(walk, 0.6)
    before, after = measure(walk).summary(), measure(_stored(shorter)).summary()
    assert 0.5 < after["step_length"] / before["step_length"] < 0.7
    assert 0.5 < after["speed"] / before["speed"] < 0.7
    assert after["cadence"] == pytest.approx(before["cadence"], rel=0.05)
    for child in ("left_knee", "left_ankle", "right_knee", "right_ankle"):
        parent = sk.PARENTS[J[child]]
        length = lambda j: np.linalg.norm(j[:, J[child]] - j[:, parent], axis=-1)
        np.testing.assert_allclose(length(shorter), length(walk), atol=1e-6)
    # The upper body is carried along unchanged relative to the pelvis.
    relative = lambda j: j[:, [J["head"], J["left_wrist"]]] - j[:, :1]
    np.testing.assert_allclose(relative(shorter), relative(walk), atol=1e-9)
    # Planted feet stay planted: no more foot skating than the recording (plus a margin).
    assert fs_ratio(_stored(shorter)) <= fs_ratio(walk) + 0.05


def test_slower_tempo_stretches_time_only(walk):
    slower = change_tempo(walk, 0.7)
    assert len(slower) == int(np.floor((len(walk) - 1) / 0.7)) + 1
    np.testing.assert_allclose(slower[0], walk[0])
    np.testing.assert_allclose(slower[10], walk[7], atol=1e-9)     # frame 10 plays source frame 7
    before, after = measure(walk).summary(), measure(_stored(slower)).summary()
    assert after["speed"] / before["speed"] == pytest.approx(0.7, abs=0.05)
    assert after["cadence"] / before["cadence"] == pytest.approx(0.7, abs=0.07)
    assert after["step_length"] == pytest.approx(before["step_length"], rel=0.1)


def test_unit_factors_are_the_identity_and_bad_factors_are_refused(walk):
    np.testing.assert_array_equal(gait_variant(walk, 1.0, 1.0), walk)
    for bad in (0.0, -1.0, 5.0, float("nan")):
        with pytest.raises(InputError, match="must lie in"):
            scale_stride(walk, bad)
        with pytest.raises(InputError, match="must lie in"):
            change_tempo(walk, bad)


def test_the_describer_calls_the_variant_slow_and_short_stepped(walk):
    normal = describe(walk, seed=0)["parts"]
    old_like = describe(_stored(gait_variant(walk, stride=0.5)), seed=0)["parts"]
    assert "short" not in normal["left_leg"] and "short" in old_like["left_leg"]
    assert "slow" not in normal["root"] and "slow" in old_like["root"]


def test_variant_takes_are_walks_of_seen_styles_in_train_only(walk):
    from smoogpt.data import GAIT_VARIANTS, Take, gait_variant_takes, parse_gait_variant_id

    features = features_from_joints(walk)
    make = lambda take_id, content, style, split: Take(take_id, 2, content, style, split, features, walk)
    takes = [make("a", "walk", "normal", "train"), make("b", "walk", "elderly", "heldout_test"),
             make("c", "bow", "normal", "train"), make("d", "walk", "active", "test")]
    variants = gait_variant_takes(takes)
    assert len(variants) == len(GAIT_VARIANTS)
    assert {parse_gait_variant_id(v.take_id) for v in variants} == {("a", s, t) for s, t in GAIT_VARIANTS}
    assert all(v.split == "train" and v.style == "normal" and v.features.shape[1] == sk.FEATURE_DIM
               for v in variants)
    assert parse_gait_variant_id("dataset-2_walk_normal_001") is None
    assert gait_variant_takes(variants) == []                   # no variant of a variant


def _with_wobbling_bones(joints: np.ndarray) -> np.ndarray:
    """The motion with every bone's length wobbling by ±5 % over time, as decoded joints do."""
    out = joints.copy()
    t = np.arange(len(joints))[:, None]
    for j in range(1, sk.NUM_JOINTS):
        parent = sk.PARENTS[j]
        scale = 1.0 + 0.05 * np.sin(2 * np.pi * t / 17.0 + j)
        out[:, j] = out[:, parent] + (joints[:, j] - joints[:, parent]) * scale
    return out


def test_planted_feet_survive_a_rigid_refit(walk):
    from smoogpt.motion.bvh import rigid_joints, rigid_motion
    from smoogpt.motion.gait import plant_feet
    from smoogpt.motion.kinematics import foot_contacts

    decoded = _with_wobbling_bones(walk)
    fitted = rigid_joints(decoded)
    planted = plant_feet(fitted, decoded)
    down = foot_contacts(decoded)
    for side in ("left", "right"):
        a = sk.JOINT_INDEX[f"{side}_ankle"]
        gap = lambda j: np.median(np.linalg.norm(j[down[side], a] - decoded[down[side], a], axis=-1))
        assert gap(planted) < 0.002 < gap(fitted)      # the refit moved the planted ankle; planting puts it back
    bones = lambda j: np.linalg.norm(j - j[:, [max(p, 0) for p in sk.PARENTS]], axis=-1)[:, 1:]
    assert np.abs(bones(planted) - bones(fitted)).max() < 1e-4      # still one rigid skeleton
    _, shipped = rigid_motion(decoded)
    for side in ("left", "right"):
        assert abs(foot_contacts(shipped)[side].mean() - down[side].mean()) < 0.03


def test_a_walk_extended_by_its_gait_cycle_continues_like_the_recording(walk):
    """Cut a real walk short, extend it by its own last cycle, compare with what was recorded."""
    from smoogpt.motion.gait import extend_walk, gait_period
    from smoogpt.motion.gait import _body_local

    cadence = measure(walk).left_leg.cadence
    cut = 100
    period = gait_period(walk[:cut], cadence)
    assert 0.75 * 2400 / cadence <= period <= 1.25 * 2400 / cadence    # 2 steps at 20 fps
    extended = extend_walk(walk[:cut], cut + 30, period)
    assert extended.shape == (cut + 30, 22, 3)
    np.testing.assert_array_equal(extended[:cut], walk[:cut])
    # The pose relative to the pelvis and facing matches the real continuation (a few cm),
    # and the pelvis goes on the way the walk went.
    pose_error = np.linalg.norm(_body_local(extended[cut:]) - _body_local(walk[cut:cut + 30]), axis=-1).mean()
    assert pose_error < 0.06, pose_error
    travelled = np.linalg.norm((extended[-1, 0] - extended[cut - 1, 0])[[0, 2]])
    recorded = np.linalg.norm((walk[cut + 29, 0] - walk[cut - 1, 0])[[0, 2]])
    assert travelled == pytest.approx(recorded, rel=0.2)
    # No jump at the seam larger than the walk's own fastest frame step
    steps = np.linalg.norm(np.diff(extended, axis=0), axis=-1).max(axis=1)
    assert steps[cut - 1] <= 1.5 * np.linalg.norm(np.diff(walk[:cut], axis=0), axis=-1).max()
    with pytest.raises(InputError, match="gait period"):
        extend_walk(walk[:cut], cut + 10, 0)
    assert gait_period(walk[:10], cadence) == 0


def _bone_lengths(joints: np.ndarray) -> np.ndarray:
    return np.stack([np.linalg.norm(joints[:, j] - joints[:, sk.PARENTS[j]], axis=-1)
                     for j in range(1, sk.NUM_JOINTS)], axis=1)


_LEG_JOINTS = [J[n] for side in ("left", "right") for n in (f"{side}_knee", f"{side}_ankle", f"{side}_foot")]


def test_holding_feet_leaves_a_real_walk_as_it_is(walk):
    held, report = hold_sliding_feet(walk)
    others = [j for j in range(sk.NUM_JOINTS) if j not in _LEG_JOINTS]
    np.testing.assert_array_equal(held[:, others], walk[:, others])     # nothing above the knees moves
    assert max(report.max_offset_m.values()) < 0.04                     # a real foot is barely touched
    assert fs_ratio(held) <= fs_ratio(walk) + 1e-9
    np.testing.assert_allclose(_bone_lengths(held), _bone_lengths(walk), atol=1e-4)


def test_holding_feet_stops_a_sliding_stance(walk):
    """The real walk swayed sideways at up to 0.63 m/s, feet and all: the planted feet skate
    until they are held, then creep at most while the body sways over them."""
    seconds = np.arange(len(walk)) / sk.FPS
    slid = walk.copy()
    slid[..., 0] += (0.1 * np.sin(2 * np.pi * seconds))[:, None]
    added = fs_ratio(slid) - fs_ratio(walk)
    assert added > 0.15
    held, report = hold_sliding_feet(slid)
    assert fs_ratio(held) - fs_ratio(walk) < 0.3 * added
    assert min(report.held_frames.values()) > 0
    np.testing.assert_allclose(_bone_lengths(held), _bone_lengths(slid), atol=1e-4)
    np.testing.assert_array_equal(held[:, J["pelvis"]], slid[:, J["pelvis"]])
    # where the real walk's foot stands still, the held foot creeps (0.2 m/s) at most
    for toe in (J["left_foot"], J["right_foot"]):
        still = np.linalg.norm(np.diff(walk[:, toe][:, [0, 2]], axis=0), axis=-1) * sk.FPS < 0.05
        moving = np.linalg.norm(np.diff(held[:, toe][:, [0, 2]], axis=0), axis=-1) * sk.FPS
        assert np.median(moving[still]) < 0.25
