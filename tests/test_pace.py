"""Pace control on a recorded walk: the texts' pace and step length are read from the
clauses, a walk that contradicts them gets the stride (and a hurried cadence) changed, and
everything else is left alone."""

from __future__ import annotations

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.motion.representation import features_from_joints, joints_from_features
from smoogpt.motion.retarget import load_motion_joints
from smoogpt.refine.pace import step_range, MAX_LENGTHEN, SLOW_MARGIN, control_pace, pace_request
from smoogpt.motion.kinematics import THRESHOLDS, measure
from smoogpt.text.lexicon import load_style_lexicon

J = sk.JOINT_INDEX
WALK = {"root": "moves forward at a steady pace", "backbone": "keeps the back upright",
        "left_arm": "swings forward and back with the steps", "right_arm": "swings forward and back with the steps",
        "left_leg": "walks, taking normal steps", "right_leg": "walks, taking normal steps"}


@pytest.fixture(scope="module")
def walk(bandai_files) -> np.ndarray:
    return joints_from_features(features_from_joints(load_motion_joints(bandai_files["dataset-2_walk_normal_001"])))


def test_requests_are_read_from_the_clauses():
    from smoogpt.text.composition import compose_parts

    old = compose_parts(WALK, load_style_lexicon().get("Old").parts)
    assert pace_request(old) == pace_request(dict(old)) and pace_request(old).pace == "slow"
    assert pace_request(old).steps == "very short" and pace_request(old).walks and pace_request(old).travels
    plain = pace_request(WALK)
    assert (plain.pace, plain.steps, plain.walks) == (None, None, True)
    running = dict(WALK, left_leg="runs, taking long strides", right_leg="runs, taking long strides")
    assert not pace_request(running).walks
    one_leg_runs = dict(WALK, right_leg="runs, taking long strides")       # the reasoner can do this
    assert pace_request(one_leg_runs).walks
    assert not pace_request(dict(WALK, root="stays in place")).travels
    assert pace_request(dict(WALK, root="goes ahead quickly", left_leg="walks with long strides")).pace == "fast"


def test_a_brisk_walk_asked_to_be_slow_and_short_stepped_becomes_it(walk):
    parts = dict(WALK, root="moves forward slowly", left_leg="walks with short steps, knee bent",
                 right_leg="walks with short steps, knee bent")
    before = measure(walk).summary()
    low, high = step_range("short")
    assert before["speed"] > THRESHOLDS.slow_speed and before["step_length"] > high
    controlled, report = control_pace(walk, parts)
    assert controlled.shape == walk.shape
    after_joints = joints_from_features(features_from_joints(controlled))
    after = measure(after_joints).summary()
    # slow, and short steps, not very short ones: the cadence slowed for the rest of the pace
    assert after["speed"] < THRESHOLDS.slow_speed and low <= after["step_length"] < high
    assert report.tempo < 1.0
    # The describer reads the controlled walk back with the asked word.
    from smoogpt.text.describer import describe
    legs = describe(after_joints, canonical=True)["parts"]["left_leg"]
    assert "short steps" in legs and "very short" not in legs, legs
    assert report.speed_before == pytest.approx(before["speed"]) and report.stride_factor < 1.0
    assert report.speed_after < SLOW_MARGIN * THRESHOLDS.slow_speed + 0.1
    # Bones keep their lengths (to the interpolation of a slowed tempo).
    thigh = lambda j: np.linalg.norm(j[:, J["left_knee"]] - j[:, J["left_hip"]], axis=-1)
    np.testing.assert_allclose(thigh(controlled), np.median(thigh(walk)), atol=5e-3)
    assert "root asks slow" in report.reason and "legs ask short steps" in report.reason


def test_walks_that_already_match_and_non_walks_are_left_alone(walk):
    same, report = control_pace(walk, WALK)
    assert same is walk and report.stride_factor == 1.0 and "no pace" in report.reason
    slow = dict(WALK, root="moves forward slowly")
    slowed, report = control_pace(walk, slow)                        # the brisk walk asked slow changes ...
    assert report.stride_factor < 1.0
    again, report = control_pace(slowed, slow)                       # ... once: then it is slow
    assert again is slowed and "already" in report.reason
    standing = np.repeat(walk[:1], 60, axis=0)                       # a body standing still is no walk
    kept, report = control_pace(standing, slow)
    assert kept is standing and "does not walk" in report.reason


def test_fast_or_long_requests_lengthen_the_stride_at_most_by_the_cap(walk):
    long_only = dict(WALK, left_leg="walks with very long strides", right_leg="walks with very long strides")
    controlled, report = control_pace(walk, long_only)
    assert 1.0 < report.stride_factor <= MAX_LENGTHEN and report.tempo == 1.0
    assert report.speed_after > report.speed_before


def test_a_fast_walk_with_a_step_grade_quickens_its_cadence_and_stays_a_walk(walk):
    """Fast and long-stepped: the stride goes to the long grade and the tempo makes up the
    pace, but never so far that the describer reads a run (flight, a jogging cadence)."""
    parts = dict(WALK, root="goes forward quickly", left_leg="walks with long strides",
                 right_leg="walks with long strides")
    controlled, report = control_pace(walk, parts)
    assert report.stride_factor <= MAX_LENGTHEN and report.tempo > 1.0
    assert report.speed_after > 1.15 * report.speed_before
    assert measure(walk).root.gait == "walk" and measure(controlled).root.gait == "walk"
    # played at twice the tempo the same walk reads as a run: the edit backed off before that
    from smoogpt.motion.gait import change_tempo, extend_walk, gait_period

    period = gait_period(walk, measure(walk).left_leg.cadence)
    doubled = change_tempo(extend_walk(walk, 2 * len(walk), period), 2.0)[:len(walk)]
    assert measure(doubled).root.gait == "run" and report.tempo < 2.0


def test_the_pipeline_reports_pace_control_and_keeps_the_tokens(tmp_path):
    from tests.tiny import tiny_pipeline

    pipeline = tiny_pipeline(tmp_path)
    parts = load_style_lexicon().get("Old").parts
    on = pipeline.generate(parts, seconds=1.0, seed=0)
    off = pipeline.generate(parts, seconds=1.0, seed=0, pace_control=False)
    assert off.pace is None and on.pace is not None and on.pace["request"]["pace"] == "slow"
    assert all(np.array_equal(on.tokens[p], off.tokens[p]) for p in sk.PART_NAMES)
    assert on.features.shape == off.features.shape and "pace" in on.timings


def test_a_slow_walk_with_very_short_steps_gets_short_steps_and_stays_slow(walk):
    """The steps lengthen into the asked grade and the cadence slows so the pace stays slow."""
    from smoogpt.motion.gait import scale_stride

    shuffling = scale_stride(walk, 0.6)          # the same cadence, very short steps
    before = measure(shuffling).summary()
    low, high = step_range("short")
    assert before["step_length"] < low
    parts = dict(WALK, root="moves forward slowly", left_leg="walks with short steps",
                 right_leg="walks with short steps")
    controlled, report = control_pace(shuffling, parts)
    after = measure(joints_from_features(features_from_joints(controlled))).summary()
    assert report.stride_factor > 1.0 and report.tempo < 1.0
    assert low <= after["step_length"] < high and after["speed"] < THRESHOLDS.slow_speed


def test_cadence_words_are_read_and_a_slow_walk_that_steps_quickly_takes_quick_short_steps(walk):
    from smoogpt.motion.gait import change_tempo
    from smoogpt.refine.pace import cadence_range

    assert pace_request(dict(WALK, left_leg="walks with short steps, steps quickly")).cadence == "quick"
    assert pace_request(dict(WALK, left_leg="steps quickly", right_leg="slow steps")).cadence == "slow"
    assert pace_request(WALK).cadence is None
    # A slow-cadence walk (the normal walk played at 0.65x) asked to move slowly but step quickly:
    ambling = change_tempo(walk, 0.65)[:len(walk)]
    before = measure(ambling).summary()
    quick_from = cadence_range("quick")[0]
    assert before["cadence"] < cadence_range("slow")[1]
    parts = dict(WALK, root="moves forward slowly", left_leg="walks with short steps, steps quickly",
                 right_leg="walks with short steps, steps quickly")
    controlled, report = control_pace(ambling, parts)
    assert controlled.shape == ambling.shape and report.tempo > 1.0
    after_joints = joints_from_features(features_from_joints(controlled))
    after = measure(after_joints).summary()
    # the cadence the legs ask, the pace the root asks; the stride gives way (very short steps)
    assert after["cadence"] >= quick_from and after["speed"] < THRESHOLDS.slow_speed
    assert after["step_length"] < before["step_length"]
    from smoogpt.text.describer import describe
    assert "steps quickly" in describe(after_joints, canonical=True)["parts"]["left_leg"]
    assert "legs ask to step quickly" in report.reason


def test_a_walk_asked_to_step_slowly_is_played_slower_and_keeps_its_steps(walk):
    from smoogpt.refine.pace import cadence_range

    before = measure(walk).summary()
    assert before["cadence"] >= cadence_range("slow")[1]
    parts = dict(WALK, left_leg="walks, steps slowly", right_leg="walks, steps slowly")
    controlled, report = control_pace(walk, parts)
    after = measure(joints_from_features(features_from_joints(controlled))).summary()
    assert report.tempo < 1.0 and report.stride_factor == 1.0
    assert after["cadence"] < cadence_range("slow")[1]
    assert after["step_length"] == pytest.approx(before["step_length"], rel=0.1)


def test_a_pace_cadence_and_step_grade_no_walk_can_keep_together_is_made_feasible(walk):
    """speed ≈ SPEED_PER_STEP_RATE × step × steps per second: a slow walk that steps quickly can
    only take very short steps, so composed texts asking short ones are moved to very short,
    and the controlled real walk then reads back with every one of the three claims."""
    from smoogpt.refine.pace import SPEED_PER_STEP_RATE, feasible_gait_texts, feasible_step_grade
    from smoogpt.text.describer import describe

    stats = measure(walk)
    rate = stats.root.speed / (np.mean([stats.left_leg.step_length, stats.right_leg.step_length])
                               * stats.left_leg.cadence / 60.0)
    assert abs(rate - SPEED_PER_STEP_RATE) < 0.06                   # the relation holds on a real walk
    assert feasible_step_grade("slow", "quick", "short") == "very short"
    assert feasible_step_grade("fast", "slow", "normal") == "very long"
    assert feasible_step_grade("slow", "slow", "short") == "short"     # possible: left as asked
    parts = dict(WALK, root="moves forward slowly", left_leg="walks with short steps, steps quickly, knee bent",
                 right_leg="walks with normal steps, steps quickly")
    feasible = feasible_gait_texts(parts)
    assert feasible["left_leg"] == "walks with very short steps, steps quickly, knee bent"
    assert feasible["right_leg"] == "walks with very short steps, steps quickly"
    assert feasible_gait_texts(dict(WALK, root="moves forward slowly")) == dict(WALK, root="moves forward slowly")
    # one walk, one step length: the shorter of two
    uneven = dict(WALK, root="moves backward slowly", left_leg="walks backward with short steps, leg straight",
                  right_leg="walks backward with normal steps, leg straight")
    assert feasible_gait_texts(uneven)["right_leg"] == "walks backward with short steps, leg straight"
    assert feasible_gait_texts(uneven)["left_leg"] == uneven["left_leg"]
    # a run is never slow (the data's slowest runs read "at a moderate pace")
    slow_run = dict(WALK, root="moves forward slowly, no bounce", left_leg="runs with short steps",
                    right_leg="runs with short steps")
    assert feasible_gait_texts(slow_run)["root"] == "moves forward at a moderate pace, no bounce"
    controlled, _ = control_pace(walk, feasible)
    read = describe(joints_from_features(features_from_joints(controlled)), canonical=True, max_words=None)["parts"]
    assert "slowly" in read["root"] or "slow pace" in read["root"]
    for leg in ("left_leg", "right_leg"):
        assert "very short steps" in read[leg] and "steps quickly" in read[leg]


def test_the_pipeline_composes_a_feasible_gait(pipeline):
    style = load_style_lexicon().lookup("elderly").parts
    assert "steps quickly" in style["left_leg"] and "short steps" in style["left_leg"]
    walk_texts = dict(WALK, root="moves forward at a steady pace")
    composed = pipeline.compose(walk_texts, style)
    assert "slowly" in composed["root"]
    assert "very short steps" in composed["left_leg"] and "very short steps" in composed["right_leg"]


@pytest.mark.parametrize("stride", [0.868, 0.875])
def test_a_walk_just_inside_its_step_grade_is_moved_to_the_middle_so_both_legs_read_it(walk, stride):
    """The describer grades each leg's step: a walk whose two legs' mean is just inside the
    asked grade (one leg out, or the mean near the edge, where later edits push it out)
    gets its stride moved to the grade's middle, both legs inside."""
    from smoogpt.motion.gait import scale_stride

    low, high = step_range("short")
    near_edge = scale_stride(walk, stride)
    before = measure(near_edge)
    mean = 0.5 * (before.left_leg.step_length + before.right_leg.step_length)
    assert low <= mean < low + 0.25 * (high - low)
    parts = dict(WALK, left_leg="walks, taking short steps", right_leg="walks, taking short steps")
    controlled, report = control_pace(near_edge, parts)
    assert report.stride_factor > 1.0
    after = measure(controlled)
    for leg in (after.left_leg, after.right_leg):
        assert low + 0.1 * (high - low) <= leg.step_length < high - 0.1 * (high - low)


def test_a_slow_walk_that_takes_very_short_steps_keeps_them(walk):
    """An old man's walk ("moves slowly", "very short steps"): a real walk shortened to the very
    short steps of the styles that take them (0.3 m) is already what the texts ask, so its
    stride stays; before, the grade's floor (0.44 m) lengthened it to 0.5 m and slowed the
    cadence to about 70 steps/min to stay slow."""
    from smoogpt.motion.gait import scale_stride
    from smoogpt.text.grades import load_calibration

    shuffling = scale_stride(walk, 0.5)
    before = measure(shuffling).summary()
    very_short_below = load_calibration().edges["walk"]["step_length"][0]
    assert 0.25 < before["step_length"] < 0.8 * very_short_below       # under the old floor
    low, high = step_range("very short")
    assert low < before["step_length"] < high == very_short_below
    old = load_style_lexicon().get("Old").parts
    parts = dict(WALK, root="moves forward slowly", left_leg=old["left_leg"], right_leg=old["right_leg"])
    assert pace_request(parts).steps == "very short"
    controlled, report = control_pace(shuffling, parts)
    after = measure(joints_from_features(features_from_joints(controlled))).summary()
    assert report.stride_factor == pytest.approx(1.0, abs=0.05)
    assert after["step_length"] == pytest.approx(before["step_length"], rel=0.1)
    # a walk asked for very short steps that takes longer ones still gets them shortened
    _, longer = control_pace(walk, parts)
    assert longer.stride_factor < 0.8


def test_a_boxers_shuffle_is_not_stretched_into_a_walk():
    """Shadow boxing's footwork reads "walks with very short steps"; the shortest grade has no
    lower edge, so its 3-cm steps are left as they are (stretched 2x, the boxer walked off 0.66 m)."""
    from smoogpt.pipeline import SMooGPT

    generation = SMooGPT.from_pretrained().stylize(content="a person shadow boxes", style="normal", seconds=6,
                                                   seed=0).generation
    assert "very short steps" in generation.parts["left_leg"]
    assert generation.pace["stride_factor"] == 1.0, generation.pace["reason"]
