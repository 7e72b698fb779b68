"""Text constraints on real Bandai takes: a claim the motion does not meet is moved into its
range, bones keep their lengths, the legs and feet do not move, and a met claim changes
nothing."""

from __future__ import annotations

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.refine.constraints import claim_shares, enforce_claims, parse_claims
from smoogpt.text.describer import describe
from smoogpt.motion.kinematics import measure

LEGS = [sk.JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("hip", "knee", "ankle", "foot")]


def _bones(joints: np.ndarray) -> np.ndarray:
    return np.linalg.norm(joints - joints[:, [max(p, 0) for p in sk.PARENTS]], axis=-1)[:, 1:]


@pytest.fixture(scope="module")
def walk(bandai_files):
    from smoogpt.motion.retarget import load_motion_joints

    return load_motion_joints(bandai_files["dataset-1_walk_normal_001"])


def test_claims_are_read_from_the_describer_vocabulary():
    claims = parse_claims({"root": "moves forward", "backbone": "leans forward strongly (about 30 degrees), head down",
                           "left_arm": "raised above the head, held still",
                           "right_arm": "extended forward, hand at chest height", "left_leg": "walks",
                           "right_leg": "walks"})
    kinds = {(c.part, c.quantity) for c in claims}
    assert kinds == {("root", "travel:forward"), ("backbone", "lean_deg"), ("backbone", "grade:head_pitch_deg"),
                     ("left_arm", "above_head"),
                     ("left_arm", "stat:speed"), ("right_arm", "reach_forward"), ("right_arm", "hand_level")}
    lean = next(c for c in claims if c.quantity == "lean_deg")
    assert (lean.low, lean.high) == (25.0, 37.0)
    assert next(c for c in claims if c.part == "left_arm").share == 0.8       # "held still"


def test_a_walks_lean_is_moved_into_the_asked_range(walk):
    parts = {**describe(walk)["parts"], "backbone": "leans forward strongly (about 30 degrees)"}
    assert measure(walk).backbone.lean_deg < 10
    out, report = enforce_claims(walk, parts)
    lean = next(row for row in report.claims if row["quantity"] == "lean_deg")
    assert "backbone" in report.enforced and lean["before"] < 0.5 <= lean["after"]
    # Turning the upper body changes how the arms swing; their graded claims are met again.
    assert all(row["after"] >= row["share"] for row in report.claims)
    assert 25 <= measure(out).backbone.lean_deg <= 37
    assert "leans forward strongly" in describe(out)["parts"]["backbone"]
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4
    assert np.abs(out[:, LEGS] - walk[:, LEGS]).max() < 1e-5          # planted feet stay planted


def test_a_lean_of_about_n_degrees_is_read_back_as_n(walk):
    claim = next(c for c in parse_claims({"backbone": "leans forward about 15 degrees"}) if c.quantity == "lean_deg")
    assert (claim.low, claim.high) == (12.5, 17.5)            # the describer rounds to 5 degrees
    out, report = enforce_claims(walk, {**describe(walk)["parts"], "backbone": "leans forward about 15 degrees"})
    assert "backbone" in report.enforced
    assert "leans forward about 15 degrees" in describe(out, canonical=True)["parts"]["backbone"]


def test_a_raised_hand_claim_puts_the_wrist_above_the_head(walk):
    parts = {**describe(walk)["parts"], "left_arm": "raised above the head, held still"}
    out, report = enforce_claims(walk, parts)
    wrist, head = out[:, sk.JOINT_INDEX["left_wrist"], 1], out[:, sk.JOINT_INDEX["head"], 1]
    assert np.mean(walk[:, sk.JOINT_INDEX["left_wrist"], 1] > walk[:, sk.JOINT_INDEX["head"], 1]) == 0
    assert np.mean(wrist > head) > 0.95 and report.enforced == ["left_arm"]
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4
    right = [sk.JOINT_INDEX[f"right_{j}"] for j in ("shoulder", "elbow", "wrist")]
    assert np.abs(out[:, right] - walk[:, right]).max() < 1e-5        # the other arm is left alone
    assert np.abs(out[:, LEGS] - walk[:, LEGS]).max() < 1e-5


@pytest.mark.parametrize("words,read", [("quickly, large", "quickly in large movements"), ("slowly", "slowly"),
                                        ("small", "in small movements")])
def test_a_walk_asked_to_wave_waves_as_fast_and_as_large_as_asked(walk, words, read):
    """No train window walks and waves: the wave is made, the forearm swung about the elbow."""
    text = f"raised above the head, waves side to side, {words}"
    assert "waves" not in describe(walk)["parts"]["right_arm"]
    out, report = enforce_claims(walk, {**describe(walk)["parts"], "right_arm": text})
    wave = next(r for r in report.claims if r["quantity"] == "waves")
    assert wave["enforced"] and wave["value_before"] < 0.3 <= wave["value_after"]
    said = describe(out, canonical=True)["parts"]["right_arm"]
    assert "raised above the head" in said and f"waves it side to side {read}" in said, said
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4
    assert np.abs(out[:, LEGS] - walk[:, LEGS]).max() < 1e-5


def test_zombie_arms_forward_at_chest_height(walk):
    zombie = "extended forward, hand at chest height, elbow straight, held still"
    out, report = enforce_claims(walk, {**describe(walk)["parts"], "left_arm": zombie, "right_arm": zombie})
    assert all(row["after"] >= row["share"] for row in report.claims)
    stats = measure(out)
    for arm in (stats.left_arm, stats.right_arm):
        assert arm.forward_reach >= 0.7 and arm.level == "chest"


def test_met_claims_change_nothing(bandai_files):
    from smoogpt.motion.retarget import load_motion_joints

    raise_take = load_motion_joints(bandai_files["dataset-2_raise-up-right-hand_normal_001"])
    parts = describe(raise_take)["parts"]
    claims = parse_claims(parts)
    assert claims and all(s >= c.share for c, s in zip(claims, claim_shares(claims, raise_take)))
    out, report = enforce_claims(raise_take, parts)
    assert out is raise_take and report.enforced == []


def test_a_crouch_lowers_the_pelvis_with_the_feet_planted(walk):
    parts = {**describe(walk)["parts"], "root": "moves forward at a moderate pace, pelvis held low, crouched"}
    assert measure(walk).root.pelvis_height_ratio > 0.88
    out, report = enforce_claims(walk, parts)
    assert report.enforced == ["root"] and measure(out).root.pelvis_height_ratio < 0.88
    feet = [sk.JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("ankle", "foot")]
    assert np.abs(out[:, feet] - walk[:, feet]).max() < 1e-5
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4


def test_hands_on_the_hips(walk):
    akimbo = "hand on the hip, elbow bent"
    out, report = enforce_claims(walk, {**describe(walk)["parts"], "left_arm": akimbo, "right_arm": akimbo})
    stats = measure(out)
    assert report.enforced == ["left_arm", "right_arm"] and all(row["after"] >= 0.6 for row in report.claims
                                                                 if row["quantity"] == "on_hip")
    assert stats.left_arm.hip_share >= 0.6 and stats.right_arm.hip_share >= 0.6


def test_a_waving_hand_held_at_a_height_keeps_waving(bandai_files):
    # "holds the left hand raised to head height, waves it ..." on a take whose hand waves
    # above the head: the height claim fails, and an edit is kept only if the wave the text
    # names survives it and the arm's claims hold no less.
    from smoogpt.eval.bench.fidelity import waves
    from smoogpt.motion.retarget import load_motion_joints

    take = load_motion_joints(bandai_files["dataset-2_wave-left-hand_normal_001"])
    assert waves(take, "left") > 0.5
    parts = dict(describe(take, canonical=True)["parts"],
                 left_arm="holds the left hand raised to head height, waves it side to side quickly, elbow bent")
    out, report = enforce_claims(take, parts)
    assert waves(out, "left") > 0.5
    rows = [r for r in report.claims if r["part"] == "left_arm"]
    assert rows and all(r["after"] >= r["before"] for r in rows)


def test_a_hand_held_up_that_throws_keeps_moving(bandai_files):
    # A raise-up-both-hands reference lends a run "throws overarm, holds the left hand raised
    # above the head": posed still, the arm stopped and the run x active read as normal.
    from smoogpt.motion.retarget import load_motion_joints

    walk = load_motion_joints(bandai_files["dataset-2_walk_normal_001"])
    parts = dict(describe(walk, canonical=True)["parts"],
                 left_arm="throws overarm, holds the left hand raised above the head")
    out, report = enforce_claims(walk, parts)
    assert "left_arm" in report.enforced
    before, after = measure(walk).left_arm, measure(out).left_arm
    assert after.speed >= 0.5 * before.speed, (before.speed, after.speed)


@pytest.fixture(scope="module")
def standing(bandai_files):
    from smoogpt.motion.retarget import load_motion_joints

    take = load_motion_joints(bandai_files["dataset-2_raise-up-right-hand_normal_001"])   # 1.95 s
    return np.concatenate([take, take[::-1], take])     # played forth, back and forth: 5.85 s, continuous


def test_a_kick_claim_makes_the_leg_kick_as_asked(standing):
    # The tokenizer cannot carry a kick, so the constraint must make one: the describer then
    # reads the asked count, direction and height, and only the kicking leg moved.
    parts = {**describe(standing, canonical=True)["parts"], "right_leg": "kicks forward twice, high"}
    assert measure(standing).right_leg.kicks == 0
    out, report = enforce_claims(standing, parts)
    leg = measure(out).right_leg
    assert report.enforced == ["right_leg"] and leg.kicks == 2 and leg.kick_direction == "forward"
    row = next(r for r in report.claims if r["quantity"] == "kicks")
    assert (row["value_before"], row["value_after"]) == (0, 2)      # a count, not a share of frames
    assert leg.kick_height >= 0.7
    assert "kicks forward twice, high" in describe(out, canonical=True)["parts"]["right_leg"]
    assert np.abs(_bones(out) - _bones(standing)).max() < 1e-4
    untouched = [j for j in range(sk.NUM_JOINTS)
                 if j not in {sk.JOINT_INDEX[f"right_{n}"] for n in ("knee", "ankle", "foot")}]
    assert np.abs(out[:, untouched] - standing[:, untouched]).max() < 1e-5


def test_a_side_kick_goes_out_to_the_side_and_low_stays_low(standing):
    out, _ = enforce_claims(standing, {"left_leg": "kicks to the side, low"})
    leg = measure(out).left_leg
    assert leg.kicks == 1 and leg.kick_direction == "side" and 0.35 <= leg.kick_height < 0.7


def test_a_punch_claim_makes_the_arm_punch(standing):
    parts = {**describe(standing, canonical=True)["parts"], "left_arm": "punches forward three times"}
    assert measure(standing).left_arm.punches == 0
    out, report = enforce_claims(standing, parts)
    assert report.enforced == ["left_arm"] and measure(out).left_arm.punches >= 3
    assert "punches forward" in describe(out, canonical=True)["parts"]["left_arm"]
    assert np.abs(_bones(out) - _bones(standing)).max() < 1e-4
    left = [sk.JOINT_INDEX[f"left_{n}"] for n in ("elbow", "wrist")]
    others = [j for j in range(sk.NUM_JOINTS) if j not in left]
    assert np.abs(out[:, others] - standing[:, others]).max() < 1e-5


def test_a_later_segments_posture_is_not_a_whole_clip_claim():
    claims = parse_claims({"backbone": "upright, then leans forward slightly"})
    assert [c.clause for c in claims] == ["upright"]


@pytest.mark.parametrize("clause, statistic, grade", [
    ("stiff", "twist_range_deg", 0), ("shoulders rotate", "twist_range_deg", 2),
    ("torso rocks side to side", "roll_range_deg", 2), ("head down", "head_pitch_deg", 3),
    ("rounded back", "hunch_deg", 3)])
def test_a_graded_backbone_claim_is_read_back_in_its_grade(walk, clause, statistic, grade):
    # The describer's grade of the edited walk is the asked one; the legs do not move.
    from smoogpt.text.calibration import load_calibration

    parts = {**describe(walk, canonical=True)["parts"], "backbone": f"upright, {clause}"}
    out, report = enforce_claims(walk, parts)
    value = getattr(measure(out).backbone, statistic)
    assert load_calibration().grade("walk", statistic, value) == grade
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4
    assert np.abs(out[:, LEGS] - walk[:, LEGS]).max() < 1e-5


@pytest.mark.parametrize("arm_text", ["very small swing, elbow bent", "very wide swing, elbow straight"])
def test_swing_size_and_elbow_are_moved_into_their_grades(walk, arm_text):
    from smoogpt.text.calibration import load_calibration

    out, report = enforce_claims(walk, {**describe(walk, canonical=True)["parts"], "left_arm": arm_text})
    arm = measure(out).left_arm
    swing, elbow = (load_calibration().grade("walk", s, v) for s, v in (("arm_swing", arm.swing),
                                                                         ("elbow_deg", arm.elbow_deg)))
    assert (swing, elbow) == ((0, 0) if "small" in arm_text else (4, 3))
    assert "left_arm" in report.enforced and np.abs(_bones(out) - _bones(walk)).max() < 1e-4


def test_a_knee_claim_bends_both_knees_with_the_feet_planted(walk):
    from smoogpt.text.calibration import load_calibration

    parts = {**describe(walk, canonical=True)["parts"], "left_leg": "walks with long steps, knee bent",
             "right_leg": "walks with long steps, knee bent"}
    out, report = enforce_claims(walk, parts)
    stats = measure(out)
    for leg in (stats.left_leg, stats.right_leg):
        assert load_calibration().grade("walk", "knee_flexion_deg", leg.knee_flexion_deg) == 3
    feet = [sk.JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("ankle", "foot")]
    assert np.abs(out[:, feet] - walk[:, feet]).max() < 1e-5
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4
    assert out[:, 0, 1].mean() < walk[:, 0, 1].mean() - 0.01       # the body went down to bend them


def test_a_wide_stance_claim_sets_the_feet_apart(walk):
    parts = {**describe(walk, canonical=True)["parts"], "left_leg": "walks with long steps, wide stance",
             "right_leg": "walks with long steps, wide stance"}
    assert measure(walk).left_leg.stance_width < 0.1
    out, report = enforce_claims(walk, parts)
    assert measure(out).left_leg.stance_width >= 0.2012          # the describer's "wide" for walks
    assert "wide stance" in describe(out, canonical=True)["parts"]["left_leg"]
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4


@pytest.mark.parametrize("clause, statistic, grade", [("sways side to side", "sway", 2), ("clear bounce", "bounce", 2)])
def test_a_pelvis_oscillation_claim_is_met_with_the_feet_planted(walk, clause, statistic, grade):
    from smoogpt.text.calibration import load_calibration

    parts = {"root": f"moves forward at a moderate pace, {clause}", "left_leg": "walks", "right_leg": "walks"}
    assert load_calibration().grade("walk", statistic, getattr(measure(walk).root, statistic)) < grade
    out, report = enforce_claims(walk, parts)
    assert load_calibration().grade("walk", statistic, getattr(measure(out).root, statistic)) == grade
    assert report.enforced == ["root"]
    feet = [sk.JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("ankle", "foot")]
    assert np.abs(out[:, feet] - walk[:, feet]).max() < 1e-5
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4


@pytest.mark.parametrize("left, right, read", [("shuffles", "shuffles", ("shuffles", "shuffles")),
                                               ("drags the foot", "", ("drags the foot", None))])
def test_a_shuffle_or_drag_claim_lowers_the_swinging_foot_and_keeps_planted_feet(walk, left, right, read):
    from smoogpt.motion.kinematics import THRESHOLDS

    before = measure(walk)
    assert min(before.left_leg.clearance, before.right_leg.clearance) > THRESHOLDS.shuffle_clearance
    legs = {"left_leg": ", ".join(x for x in ("walks with long steps", left) if x),
            "right_leg": ", ".join(x for x in ("walks with long steps", right) if x)}
    parts = {**describe(walk, canonical=True)["parts"], **legs}
    out, report = enforce_claims(walk, parts)
    stats = measure(out)
    if right:
        assert max(stats.left_leg.clearance, stats.right_leg.clearance) < THRESHOLDS.shuffle_clearance
    else:
        assert stats.left_leg.clearance < THRESHOLDS.drag_ratio * stats.right_leg.clearance
        right_foot = [sk.JOINT_INDEX["right_ankle"], sk.JOINT_INDEX["right_foot"]]
        np.testing.assert_allclose(out[:, right_foot], walk[:, right_foot], atol=1e-6)   # the other foot as it was
    described = describe(out, canonical=True, max_clauses=None)["parts"]
    for side, word in zip(("left_leg", "right_leg"), read):
        if word:
            assert word in described[side], described[side]
    assert "left_leg" in report.enforced
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4
    # A planted foot does not move: the frames with the ankle at its lowest are unchanged.
    ankle = sk.JOINT_INDEX["left_ankle"]
    planted = walk[:, ankle, 1] <= np.percentile(walk[:, ankle, 1], 5)
    assert np.abs(out[planted, ankle] - walk[planted, ankle]).max() < 1e-6
    # ...and the body above the hips at most goes down a little (so the legs reach the low foot)
    head = sk.JOINT_INDEX["head"]
    np.testing.assert_allclose(out[:, head, [0, 2]], walk[:, head, [0, 2]], atol=1e-6)
    assert 0.0 <= (walk[:, head, 1] - out[:, head, 1]).max() <= 0.15


def test_folded_arms_are_posed_across_the_chest_and_read_back(walk):
    parts = {**describe(walk, canonical=True)["parts"], "left_arm": "folded across the chest, elbow bent",
             "right_arm": "folded across the chest, elbow bent"}
    assert measure(walk).left_arm.folded_share == 0.0
    out, report = enforce_claims(walk, parts)
    stats = measure(out)
    assert stats.left_arm.folded_share >= 0.8 and stats.right_arm.folded_share >= 0.8
    described = describe(out, canonical=True)["parts"]
    assert described["left_arm"].startswith("folded across the chest"), described["left_arm"]
    assert set(report.enforced) >= {"left_arm", "right_arm"}
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4
    # the forearms cross in front of the chest without meeting: the wrists stay apart
    gap = np.linalg.norm(out[:, sk.JOINT_INDEX["left_wrist"]] - out[:, sk.JOINT_INDEX["right_wrist"]], axis=-1)
    assert gap.min() > 0.03


def test_stiff_legs_swing_straight_and_keep_the_feet_planted_and_clear(walk):
    from smoogpt.eval.metrics import fs_ratio
    from smoogpt.motion.kinematics import THRESHOLDS

    parts = {**describe(walk, canonical=True)["parts"], "left_leg": "walks with normal steps, legs straight and stiff",
             "right_leg": "walks with normal steps, legs straight and stiff"}
    before = measure(walk)
    assert before.left_leg.knee_peak_deg > 60.0            # a recorded swing bends the knee far more
    out, report = enforce_claims(walk, parts)
    after = measure(out)
    for leg in (after.left_leg, after.right_leg):
        assert leg.knee_peak_deg < THRESHOLDS.stiff_knee_deg
    assert "legs straight and stiff" in describe(out, canonical=True, max_clauses=None)["parts"]["left_leg"]
    assert after.root.gait == "walk" and set(report.enforced) >= {"left_leg", "right_leg"}
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4
    # the feet still clear the floor (the straight leg swings out instead) and skate no more
    feet = [sk.JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("ankle", "foot")]
    assert out[:, feet, 1].min() >= walk[:, feet, 1].min() - 0.01
    assert fs_ratio(out) <= fs_ratio(walk) + 0.02


def test_an_arm_asked_to_hang_still_on_a_walk_stops_swinging_and_the_legs_do_not_move(walk):
    from smoogpt.motion.kinematics import THRESHOLDS

    parts = {**describe(walk, canonical=True)["parts"], "left_arm": "hangs relaxed at the side, held still"}
    before = measure(walk)
    assert before.left_arm.swing > THRESHOLDS.swing_min and before.left_arm.speed > THRESHOLDS.still_arm_speed
    out, report = enforce_claims(walk, parts)
    after = measure(out)
    assert after.left_arm.swing < THRESHOLDS.swing_min and after.left_arm.speed < THRESHOLDS.still_arm_speed
    read = describe(out, canonical=True, max_clauses=None, max_words=None)["parts"]["left_arm"]
    assert read.startswith("hangs relaxed at the side") and read.endswith("held still")
    assert "left_arm" in report.enforced and after.right_arm.swing == pytest.approx(before.right_arm.swing, rel=0.05)
    assert np.abs(_bones(out) - _bones(walk)).max() < 1e-4
    assert np.abs(out[:, LEGS] - walk[:, LEGS]).max() < 1e-6


def test_a_turn_of_a_named_size_is_scaled_into_the_describers_band(walk):
    from smoogpt.motion.gait import change_tempo
    from smoogpt.motion.representation import rotate_about_y
    from smoogpt.refine.constraints import turn_band

    assert turn_band(75) == (67.5, 82.5) and turn_band(90) == (82.5, 112.5) and turn_band(135) == (112.5, 157.5)
    # a real straight walk bent into a left turn over its middle
    frames = len(walk)
    ramp = np.radians(60.0) * np.clip((np.arange(frames) - 0.3 * frames) / (0.4 * frames), 0.0, 1.0)
    pelvis = walk[:, 0] * np.array([1.0, 0.0, 1.0])
    steps = rotate_about_y(np.diff(pelvis, axis=0), ramp[1:])
    path = np.concatenate([pelvis[:1], pelvis[:1] + np.cumsum(steps, axis=0)])
    turning = path[:, None] + rotate_about_y(walk - pelvis[:, None], ramp[:, None])
    before = measure(turning).root.turns
    assert len(before) == 1 and 37.5 <= before[0] < 67.5, before       # "about 45" or "about 60"
    parts = {**describe(walk, canonical=True)["parts"], "root": "moves forward at a moderate pace, turns left by about 90 degrees"}
    out, report = enforce_claims(turning, parts)
    after = measure(out).root.turns
    assert len(after) == 1 and 82.5 <= after[0] <= 112.5, after
    assert "root" in report.enforced
    assert np.abs(_bones(out) - _bones(turning)).max() < 1e-4
    # a turn the other way is not flipped: the claim stays unmet and the motion as it was
    right = {**parts, "root": "moves forward at a moderate pace, turns right by about 90 degrees"}
    same, report = enforce_claims(turning, right)
    assert measure(same).root.turns[0] > 0 and "root" not in report.enforced


def test_a_torso_twisted_on_the_hips_is_turned_back_so_a_forward_walk_reads_forward(walk):
    """A backbone taken from another take can sit turned on the hips; the facing (hips and
    shoulders) then points off the path and the describer reads "forward and to the right"."""
    from smoogpt.refine.constraints import UPPER_BODY
    from scipy.spatial.transform import Rotation

    pelvis = walk[:, :1]
    twisted = walk.copy()
    twisted[:, UPPER_BODY] = pelvis + Rotation.from_rotvec([0.0, np.radians(-40.0), 0.0]).apply(
        (walk[:, UPPER_BODY] - pelvis).reshape(-1, 3)).reshape(len(walk), -1, 3)
    assert "to the left" in describe(twisted, canonical=True)["parts"]["root"]
    parts = {**describe(walk, canonical=True)["parts"], "root": "moves forward at a moderate pace"}
    out, report = enforce_claims(twisted, parts)
    row = next(r for r in report.claims if r["quantity"] == "travel:forward")
    assert (row["before"], row["after"], row["enforced"]) == (0.0, 1.0, True)
    read = describe(out, canonical=True)["parts"]
    assert read["root"].startswith("moves forward at") and "to the" not in read["left_leg"], read
    assert abs(measure(out).backbone.twist_deg) < 2.0 <= 30.0 < abs(measure(twisted).backbone.twist_deg)
    assert np.abs(_bones(out) - _bones(twisted)).max() < 1e-4
    assert np.abs(out[:, LEGS] - twisted[:, LEGS]).max() < 1e-5          # the legs and feet do not move
    # a twist the backbone asks for is left alone, and so is a walk asked to go diagonally
    asked = dict(parts, backbone="upright, twists to the right")
    assert not any(c.quantity.startswith("travel:") for c in parse_claims(asked))
    diagonal = dict(parts, root="moves forward and to the left at a moderate pace")
    assert not any(c.quantity.startswith("travel:") for c in parse_claims(diagonal))


def test_straight_legs_where_the_most_stretched_frame_leaves_no_room_to_rise(walk):
    """A walk whose body sank except where a leg is already at full stretch: one rise for
    every frame is capped there, at 0; rising frame by frame as far as the legs reach
    straightens the planted knees ("leg straight") with the feet unmoved."""
    from scipy.ndimage import gaussian_filter1d
    from smoogpt.refine.graded import _highest_raise, _lower_body, _raise_room, _shift_body, move_to_grade

    sink = np.zeros((len(walk), 3))
    sink[:, 1] = -0.05 * gaussian_filter1d(np.clip(_raise_room(walk) / 0.02, 0.0, 1.0), 2.0)
    sunk = _shift_body(walk, sink)
    assert "knee bent" in describe(sunk, canonical=True)["parts"]["left_leg"]
    claim = next(c for c in parse_claims({"left_leg": "walks with long steps, leg straight"})
                 if c.quantity == "grade:knee_flexion_deg")
    one_rise = _lower_body(sunk, -_highest_raise(sunk))
    assert claim_shares([claim], one_rise)[0] < claim.share           # the old edit's reach
    out = move_to_grade(sunk, claim)
    assert claim_shares([claim], out)[0] >= claim.share
    assert "leg straight" in describe(out, canonical=True)["parts"]["left_leg"]
    feet = [sk.JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("ankle", "foot")]
    assert np.abs(out[:, feet] - sunk[:, feet]).max() < 1e-6
    assert np.abs(_bones(out) - _bones(sunk)).max() < 1e-4


def test_a_pose_asked_without_a_gesture_does_not_keep_the_sources_raise(bandai_files):
    """The movement an unheld pose keeps around its wrist is the source's: a recorded
    raise of the right hand posed "extended to the side, hand at shoulder height" would still
    rise and fall ("raises the right hand ... and lowers it"); the pose is held instead."""
    from smoogpt.motion.retarget import load_motion_joints
    from smoogpt.refine.graded import gesturing

    raising = load_motion_joints(bandai_files["dataset-2_raise-up-right-hand_normal_001"])
    before = describe(raising, canonical=True, max_clauses=None)["parts"]["right_arm"]
    assert "raises the right hand" in before
    parts = {**describe(raising, canonical=True)["parts"],
             "right_arm": "extended to the side, elbow straight, hand at shoulder height"}
    out, report = enforce_claims(raising, parts)
    assert "right_arm" in report.enforced
    after = describe(out, canonical=True, max_clauses=None)["parts"]["right_arm"]
    assert "raises" not in after and "lowers" not in after, after
    assert "extended to the side" in after and "shoulder height" in after, after
    assert np.abs(_bones(out) - _bones(raising)).max() < 1e-4


def test_superman_arms_forward_at_head_height_land_inside_the_head_band(walk):
    # "hand at head height" is measured on the shoulder → head rise (0.5–1.0 of it); a fixed
    # elevation posed the straight arm's wrist above the head, and the pose was thrown away.
    superman = "extended forward, hand at head height, elbow straight"
    asked = {**describe(walk)["parts"], "left_arm": superman, "right_arm": superman}
    out, report = enforce_claims(walk, asked)
    rows = [r for r in report.claims if r["clause"] == "hand at head height"]
    assert len(rows) == 2 and all(r["after"] >= r["share"] and r["enforced"] for r in rows)
    head = out[:, sk.JOINT_INDEX["head"], 1]
    for side in ("left", "right"):
        wrist, shoulder = out[:, sk.JOINT_INDEX[f"{side}_wrist"]], out[:, sk.JOINT_INDEX[f"{side}_shoulder"]]
        assert np.median(wrist[:, 1] - shoulder[:, 1]) > 0.0 and np.median(wrist[:, 1] - head) < 0.0
    np.testing.assert_allclose(_bones(out), _bones(walk), atol=1e-4)
    np.testing.assert_allclose(out[:, LEGS], walk[:, LEGS], atol=1e-6)
    read = describe(out)["parts"]
    assert "head height" in read["left_arm"] and "head height" in read["right_arm"]


def test_a_hand_the_describer_reads_as_held_up_is_not_posed_anew(bandai_files):
    """A real raise, cut to the stretch where the hand stays up: the describer reads "holds the
    right hand raised above the head" with the wrist above the head in about 60 % of frames.
    That claim (HOLD_SHARES, 0.5) is met and nothing moves; "held still" (0.8) asks more and
    poses the wrist above the head; "raises" (0.2) asks less."""
    from smoogpt.motion.retarget import load_motion_joints
    from smoogpt.refine.constraints import HELD_SHARE, HOLD_SHARES, RAISE_SHARE

    held_up = load_motion_joints(bandai_files["dataset-2_raise-up-right-hand_normal_001"])[12:31]
    parts = describe(held_up, canonical=True)["parts"]
    assert parts["right_arm"].startswith("holds the right hand raised above the head")
    share = {c.clause: c.share for c in parse_claims(parts) if c.quantity == "above_head"}
    assert share == {"holds the right hand raised above the head": HOLD_SHARES["above_head"]}
    out, report = enforce_claims(held_up, parts)
    assert "right_arm" not in report.enforced
    assert np.abs(out[:, sk.JOINT_INDEX["right_wrist"]] - held_up[:, sk.JOINT_INDEX["right_wrist"]]).max() < 1e-6
    still = {**parts, "right_arm": "raised above the head, held still"}
    claim = next(c for c in parse_claims(still) if c.quantity == "above_head")
    assert claim.share == HELD_SHARE
    before = claim_shares([claim], held_up)[0]
    assert RAISE_SHARE < HOLD_SHARES["above_head"] <= before < HELD_SHARE
    posed, report = enforce_claims(held_up, still)
    assert "right_arm" in report.enforced and claim_shares([claim], posed)[0] >= HELD_SHARE
    assert np.abs(_bones(posed) - _bones(held_up)).max() < 1e-4
    raises = next(c for c in parse_claims({**parts, "right_arm": "raises the right hand above the head"})
                  if c.quantity == "above_head")
    assert raises.share == RAISE_SHARE
