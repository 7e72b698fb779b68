"""The path constraint on a real Bandai walk: circles close, steps on the spot stay, side-steps
go sideways, turns on the spot turn by what was asked; bones keep their lengths, feet stay
planted about as well as the source's, and the describer reads each path back."""

from __future__ import annotations

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.eval.metrics import fs_ratio
from smoogpt.motion.kinematics import foot_contacts, measure
from smoogpt.refine.paths import impose_path
from smoogpt.text.composition import split_clauses
from smoogpt.text.describer import describe, says_turning
from smoogpt.text.path_clauses import path_phrase, read_path, retrieval_parts
from smoogpt.text.reasoning import parse_modifiers, set_path
from tests.conftest import convert_bandai1_takes

J = sk.JOINT_INDEX


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> np.ndarray:
    """A real straight walk (Bandai-1 walk normal 001, 6.4 s), joints (T, 22, 3)."""
    take, = convert_bandai1_takes({"walk_normal_001": "train"}, tmp_path_factory.mktemp("paths"))
    return take.joints.astype(np.float64)


def _bones(joints: np.ndarray) -> np.ndarray:
    return np.stack([np.linalg.norm(joints[:, c] - joints[:, p], axis=-1)
                     for c, p in enumerate(sk.PARENTS) if p >= 0], axis=1)


def _pelvis_path(joints: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1).sum())


def _check_kinematics(source: np.ndarray, out: np.ndarray) -> None:
    assert out.shape == source.shape and np.isfinite(out).all()
    assert np.abs(_bones(out) - _bones(source)).max() < 1e-4          # every bone keeps its length
    assert fs_ratio(out) <= 1.3 * fs_ratio(source) + 1e-9             # planted feet stay planted


def test_a_circle_on_a_straight_walk_turns_once_and_closes(walk):
    root = "moves forward at a moderate pace, " + path_phrase("circle", 360.0)
    out, report = impose_path(walk, root)
    _check_kinematics(walk, out)
    assert report.kind == "circle" and report.imposed
    assert abs(measure(walk).root.turn_deg) < 20 and measure(out).root.turn_deg == pytest.approx(360, abs=30)
    gap = np.linalg.norm(out[-1, 0, [0, 2]] - out[0, 0, [0, 2]])
    assert gap < 0.25 * _pelvis_path(out) and _pelvis_path(out) > 0.6 * _pelvis_path(walk)
    texts = describe(out)
    assert read_path(texts["parts"]["root"]).kind == "circle" and says_turning(texts["parts"]["root"], "left")
    assert "walks" in texts["parts"]["left_leg"] and "circle" in texts["global"]
    twice, _ = impose_path(walk, path_phrase("circle", -720.0))
    assert measure(twice).root.turn_deg == pytest.approx(-720, abs=40)
    assert read_path(describe(twice)["parts"]["root"]).degrees == -720


def test_steps_on_the_spot_stay_while_the_feet_keep_stepping(walk):
    out, report = impose_path(walk, path_phrase("in_place"))
    _check_kinematics(walk, out)
    assert report.kind == "in_place" and report.travel_after_m < 0.3 and report.travel_before_m > 5
    six_seconds = out[:6 * sk.FPS]
    assert np.ptp(six_seconds[:, 0, 0]) < 0.3 and np.ptp(six_seconds[:, 0, 2]) < 0.3
    # the feet still alternate: each lands again and again, never both in the air for long
    contacts = foot_contacts(out)
    for side in ("left", "right"):
        landings = np.flatnonzero(contacts[side][1:] & ~contacts[side][:-1])
        assert len(landings) >= 4
        ankle = out[:, J[f"{side}_ankle"], 1]
        assert np.ptp(ankle) > 0.12                                  # lifted, as marching does
    assert ((~contacts["left"]) & (~contacts["right"])).mean() < 0.1
    texts = describe(out)
    assert read_path(texts["parts"]["root"]).kind == "in_place"
    assert "on the spot" in texts["parts"]["left_leg"] and "on the spot" in texts["parts"]["right_leg"]


@pytest.mark.parametrize("side", ["left", "right"])
def test_side_steps_travel_across_the_facing(walk, side):
    out, report = impose_path(walk, path_phrase("sideways", 90.0 if side == "left" else -90.0))
    _check_kinematics(walk, out)
    stats = measure(out)
    assert stats.root.direction_deg == pytest.approx(90.0 if side == "left" else -90.0, abs=20)
    assert abs(stats.root.turn_deg) < 20 and report.travel_after_m > 1.0
    assert f"to the {side}" in describe(out)["parts"]["root"]


@pytest.mark.parametrize("degrees", [180.0, -90.0])
def test_a_turn_on_the_spot_turns_by_the_angle_asked(walk, degrees):
    out, report = impose_path(walk, path_phrase("spot_turn", degrees))
    _check_kinematics(walk, out)
    assert report.yaw_after_deg == pytest.approx(degrees, abs=20) and report.travel_after_m < 0.3
    root = describe(out)["parts"]["root"]
    path = read_path(root)
    assert path.kind == "spot_turn" and path.degrees == pytest.approx(degrees, abs=20), root


def test_no_path_leaves_the_motion_untouched(walk):
    for root in ("moves forward at a moderate pace, no bounce", "", None,
                 "moves forward at a moderate pace, turns left by about 90 degrees"):
        out, report = impose_path(walk, root)
        assert out is walk and report is None
    # a direction the motion already travels in needs nothing either
    out, report = impose_path(walk[::-1].copy(), "moves backward")
    assert report is not None and not report.imposed


def test_paths_are_read_written_and_asked_of_the_memory_as_their_gait():
    for kind, degrees in (("circle", 360.0), ("circle", -720.0), ("curve", -90.0), ("spot_turn", 180.0),
                          ("in_place", 0.0), ("sideways", -90.0), ("backward", 0.0)):
        path = read_path(f"{path_phrase(kind, degrees)}, no bounce")
        assert (path.kind, path.degrees) == (kind, degrees)
    assert read_path("jogs on the spot").gait == "run"
    # the clause grammar gives each its slot, so composition keeps the path as the content's action
    slots = [c.slot for c in split_clauses("root", "moves forward, walks in a full circle to the left, "
                                                   "turns on the spot to the right by about 90 degrees, steps on the spot")]
    assert slots == ["travel", "turn", "turn", "stay"]
    asked = retrieval_parts({"root": "turns on the spot to the left by about 180 degrees, no bounce",
                             "left_leg": "jogs on the spot", "right_leg": "steps on the spot, knee bent"})
    assert asked == {"root": "moves forward, no bounce", "left_leg": "runs", "right_leg": "walks, knee bent"}
    plain = {"root": "moves forward slowly", "left_leg": "walks with short steps"}
    assert retrieval_parts(plain) == plain
    # a side-step is asked of the memory as the data's diagonal walk to that side
    side = retrieval_parts({"root": "moves to the right at a moderate pace", "left_leg": "walks to the right, leg straight"})
    assert side == {"root": "moves forward and to the right at a moderate pace",
                    "left_leg": "walks forward and to the right, leg straight"}


@pytest.mark.parametrize("sentence, path, side, degrees", [
    ("a person walks in a circle", "circle", "left", 360),
    ("a person walks in a circle to the right", "circle", "right", 360),
    ("someone walks clockwise in two circles", "circle", "right", 720),
    ("a person turns around", "spot_turn", "left", 180),
    ("someone spins around twice", "spot_turn", "left", 720),
    ("a person turns twice", "spot_turn", "left", 720),
    ("a person makes a quarter turn to the left", "spot_turn", "left", 90),
    ("she turns three quarters to the right", "spot_turn", "right", 270),
    ("a person marches on the spot", "in_place", None, None),
    ("a person jogs in place", "in_place", None, None),
])
def test_path_sentences_are_read(sentence, path, side, degrees):
    mods = parse_modifiers(sentence)
    assert mods.path == path and mods.direction is None, mods
    if side is not None:
        assert (mods.turn, mods.turn_degrees) == (side, degrees)


def test_walking_turns_and_side_steps_stay_what_they_were():
    assert parse_modifiers("a woman makes a quarter turn to the left while walking").path is None
    assert parse_modifiers("he walks slowly and turns around to his left").path is None
    assert parse_modifiers("a person dances briefly on the spot").path is None
    side = parse_modifiers("a person side-steps to the right")
    assert side.path is None and side.direction == "right"
    parts = {"root": "moves forward at a moderate pace, turns left by about 90 degrees, no bounce",
             "left_leg": "walks with short steps", "right_leg": "walks with short steps, knee bent"}
    turned = set_path(parts, "spot_turn", "right", 180)
    assert turned["root"] == "turns on the spot to the right by about 180 degrees, no bounce"
    assert turned["left_leg"] == "steps on the spot" and turned["right_leg"] == "steps on the spot, knee bent"
    circle = set_path(parts, "circle", "left", 360)
    assert circle["root"] == "moves forward at a moderate pace, walks in a full circle to the left, no bounce"
    assert circle["left_leg"] == parts["left_leg"]


def test_the_pipeline_walks_a_circle():
    from smoogpt.pipeline import SMooGPT

    model = SMooGPT.from_pretrained()
    result = model.stylize(content="a person walks in a circle", style="normal", seconds=6, seed=0)
    generation = result.generation
    assert read_path(generation.parts["root"]).kind == "circle"
    assert generation.path is not None and generation.path["imposed"]
    joints = generation.joints
    assert measure(joints).root.turn_deg == pytest.approx(360, abs=30)
    gap = np.linalg.norm(joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]])
    assert gap < 0.25 * _pelvis_path(joints)


def test_the_pipeline_side_steps_to_the_right_from_a_walk():
    """The memory's only windows that move straight to the right are a bye-bye and a dance
    drifting: a side-step is made from a walk to the right (Bandai walk-right) instead."""
    from smoogpt.pipeline import SMooGPT

    model = SMooGPT.from_pretrained()
    generation = model.stylize(content="a person sidesteps to the right", style="normal", seconds=6, seed=0).generation
    assert "walk-right" in generation.retrieval["sources"]["root"]["take"]
    assert generation.path is not None and generation.path["imposed"]
    stats = measure(generation.joints)
    assert stats.root.direction_deg == pytest.approx(-90.0, abs=25) and abs(stats.root.turn_deg) < 25
    assert "to the right" in describe(generation.joints)["parts"]["root"]


def test_a_reference_walking_backward_is_re_aimed_forward(bandai_files, walk):
    """An uploaded style walk that goes another way (the motion-heldout giants walk to a side or
    backward) is walked forward for a forward request, so its own windows can give the body."""
    from smoogpt.motion.retarget import load_motion_joints
    from smoogpt.refine.paths import walk_forward

    backward = load_motion_joints(bandai_files["dataset-1_walk-back_normal_001"])
    assert measure(backward).root.direction == "backward"
    out, report = walk_forward(backward)
    assert report is not None and report.imposed
    _check_kinematics(backward, out)
    assert abs(measure(out).root.direction_deg) < 25 and "moves forward" in describe(out, canonical=True)["parts"]["root"]
    assert walk_forward(walk)[0] is walk                    # a forward walk is left as it is
