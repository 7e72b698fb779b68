"""The describer's whole-body action clauses (smoogpt.motion.actions, smoogpt.text.action_clauses)
and their claims (smoogpt.text.claims.check_action_claims), on real clips: CMU jumps and
jumping jacks (cmu-m21-content), HDM05 squats, lying down, bending to the floor, arm circles,
two-handed throws, reaching up and jumps (hdm05), DeepMimic crawling and flips (deepmimic) —
and the Bandai test takes, on which no action clause may appear.

The shared data is read-only; the archives are unpacked into a session temp folder. HDM05
and DeepMimic are Y up (their READMEs), so they are read with `fix_axes=False`: the axis
guess of `retarget.canonical_joints` would turn a clip that ends lying down.
"""

from __future__ import annotations

import dataclasses
import re
import tarfile
from pathlib import Path

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.motion.kinematics import measure
from smoogpt.motion.representation import mirror_joints
from smoogpt.text.claims import check_action_claims, parse_action_claims
from smoogpt.text.describer import describe, describe_stats, swap_sides

from .conftest import SHARED_DATA, _require

M21 = SHARED_DATA / "cmu-m21-content" / "cmu-m21-content.tar.xz"
HDM05 = SHARED_DATA / "hdm05" / "hdm05.tar.xz"
DEEPMIMIC = SHARED_DATA / "deepmimic" / "deepmimic.tar.xz"


def _unpack(archive: Path, folder: Path) -> Path:
    _require(archive)
    with tarfile.open(archive) as tar:
        tar.extractall(folder, filter="data")
    return folder


@pytest.fixture(scope="session")
def m21(tmp_path_factory) -> dict[str, np.ndarray]:
    from smoogpt.motion.retarget import load_motion_joints

    root = _unpack(M21, tmp_path_factory.mktemp("m21")) / "cmu-m21-content" / "content"
    return {name: load_motion_joints(root / f"{name}.bvh") for name in ("jump", "jumping-jack", "walk", "box-1")}


@pytest.fixture(scope="session")
def hdm05(tmp_path_factory) -> dict[str, list[np.ndarray]]:
    """HDM05 content folder → its clips' joints (20 fps)."""
    pytest.importorskip("smoogpt.motion.asf_amc")
    from smoogpt.motion.asf_amc import local_motion_from_asf_amc, parse_amc, parse_asf
    from smoogpt.motion.retarget import retarget_local

    root = _unpack(HDM05, tmp_path_factory.mktemp("hdm05")) / "hdm05-everyday"
    clips: dict[str, list[np.ndarray]] = {}
    for amc in sorted(root.glob("amc/*/*.amc")):
        skeleton = parse_asf((root / "asf" / f"HDM_{amc.name.split('_')[1]}.asf").read_text(encoding="latin-1"))
        local = local_motion_from_asf_amc(skeleton, parse_amc(amc.read_text(encoding="latin-1"), skeleton), fps=120)
        clips.setdefault(amc.parent.name, []).append(retarget_local(local, fix_axes=False)[0])
    return clips


@pytest.fixture(scope="session")
def deepmimic(tmp_path_factory) -> dict[str, np.ndarray]:
    pytest.importorskip("smoogpt.motion.deepmimic")
    from smoogpt.motion.deepmimic import local_motion_from_deepmimic, parse_deepmimic
    from smoogpt.motion.retarget import retarget_local

    root = _unpack(DEEPMIMIC, tmp_path_factory.mktemp("deepmimic")) / "deepmimic" / "motions"
    return {name: retarget_local(local_motion_from_deepmimic(parse_deepmimic(
                (root / f"humanoid3d_{name}.txt").read_text())), fix_axes=False, scheme="deepmimic")[0]
            for name in ("crawl", "cartwheel", "backflip", "jump", "walk", "run")}


def _texts(joints: np.ndarray) -> dict[str, str]:
    """Canonical part texts with every clause kept (nothing cut by the limits)."""
    return describe(joints, canonical=True, max_clauses=None, max_words=None)["parts"]


def _seconds(joints: np.ndarray, start: float, end: float) -> np.ndarray:
    return joints[round(start * sk.FPS):round(end * sk.FPS)]


def _all_held(joints: np.ndarray) -> None:
    """Every action clause of the clip's texts (three seeds, all wordings) holds on the clip."""
    for seed in (0, 1, 2):
        parts = describe(joints, seed=seed, max_clauses=None, max_words=None)["parts"]
        verdicts = check_action_claims(parts, joints)
        assert verdicts, parts
        assert all(v.held for v in verdicts), [v for v in verdicts if not v.held]


# --- CMU (m21) ------------------------------------------------------------------------------
def test_cmu_jump_reads_as_jumps_not_a_run(m21):
    jumps = _seconds(m21["jump"], 0.0, 7.5)        # five two-footed jumps on the spot
    parts = _texts(jumps)
    assert parts["root"].startswith("jumps up and down on the spot several times"), parts
    for leg in ("left_leg", "right_leg"):
        assert parts[leg].startswith("both feet leave the ground together"), parts
        assert "runs" not in parts[leg] and "strides" not in parts[leg]
    stats = measure(jumps).actions
    assert stats.jumps == 5 and stats.jump_direction == ""
    _all_held(jumps)


def test_cmu_jump_hops_on_one_foot_with_the_other_held_up(m21):
    hops = _seconds(m21["jump"], 7.5, 12.2)        # hops on the left foot, the right one held up
    parts = _texts(hops)
    assert "hops on the left foot" in parts["root"], parts
    assert parts["left_leg"].startswith("hops on the left foot"), parts
    assert "held bent off the ground" in parts["right_leg"], parts
    assert "both feet leave the ground together" not in parts["left_leg"]
    _all_held(hops)


def test_the_whole_cmu_jump_is_mirror_symmetric(m21):
    joints = m21["jump"]
    texts, mirrored = _texts(joints), _texts(mirror_joints(joints))
    assert "hops on the left foot" in texts["root"] and "hops on the right foot" in texts["root"]
    for part, text in texts.items():
        other = part.replace("left", "@").replace("right", "left").replace("@", "right")
        assert mirrored[other] == swap_sides(text), part


def test_jumping_jacks_then_squats(m21):
    jacks = _texts(_seconds(m21["jumping-jack"], 0.0, 4.0))
    assert jacks["root"].startswith("does jumping jacks three times"), jacks
    assert jacks["left_leg"].startswith("jumps the feet apart and together"), jacks
    assert "above the head" in jacks["left_arm"] and "above the head" in jacks["right_arm"]
    squats = _seconds(m21["jumping-jack"], 8.0, 13.0)
    parts = _texts(squats)
    assert parts["root"].startswith("lowers into a squat and rises twice"), parts
    assert parts["left_leg"].startswith("knee deeply bent"), parts
    _all_held(_seconds(m21["jumping-jack"], 0.0, 4.0))
    _all_held(squats)


def test_boxing_footwork_and_a_walk_are_no_jumps(m21):
    # A boxer bounces on the balls of the feet (flights of 0.1 s, pelvis ≤ 1.03 × standing).
    for name in ("box-1", "walk"):
        assert measure(m21[name]).actions.jumps == 0, name
        assert not re.search(r"\bjump", " ".join(_texts(m21[name]).values())), name


# --- HDM05 ----------------------------------------------------------------------------------
def test_hdm05_squats_lying_and_bending_down(hdm05):
    for joints in hdm05["squat_and_stand_up"]:
        parts = _texts(joints)
        assert re.match(r"lowers into a squat and rises", parts["root"]), parts
        _all_held(joints)
    for joints in hdm05["lie_down_on_floor"]:
        parts = _texts(joints)
        assert parts["root"].startswith("lies down on the back"), parts
        assert parts["backbone"].startswith("torso horizontal, lies face up"), parts
        _all_held(joints)
    for joints in hdm05["bend_down_to_floor"]:       # depositFloorR: the right hand puts something down
        parts = _texts(joints)
        assert "bends down to the floor" in parts["backbone"], parts
        assert parts["right_arm"].startswith("hand touches the floor"), parts
        assert "floor" not in parts["left_arm"]


def test_hdm05_arm_circles_throws_reaches_and_jumps(hdm05):
    for joints in hdm05["arm_circles_overhead"]:
        parts = _texts(joints)
        for arm in ("left_arm", "right_arm"):
            assert parts[arm].startswith("circles the arm overhead"), parts
        _all_held(joints)
    for joints in hdm05["throw_two_handed"]:
        parts = _texts(joints)
        assert parts["left_arm"].startswith("throws with both hands"), parts
        assert parts["right_arm"].startswith("throws with both hands"), parts
    for joints in hdm05["reach_up_high"]:            # grabHighR: the right hand
        parts = _texts(joints)
        assert parts["right_arm"].startswith("reaches up high"), parts
        assert "reaches" not in parts["left_arm"]
        _all_held(joints)
    for joints in hdm05["jump_forward_both_feet"]:
        parts = _texts(joints)
        assert parts["root"].startswith("jumps forward with both feet"), parts
    for name in ("sneak", "jog_turning_left"):
        for joints in hdm05[name]:
            assert not parse_action_claims(describe(joints, max_clauses=None, max_words=None)["parts"]), name


# --- DeepMimic ------------------------------------------------------------------------------
def test_deepmimic_crawl_and_flips(deepmimic):
    crawl = _texts(deepmimic["crawl"])
    assert crawl["root"].startswith("crawls forward on hands and knees"), crawl
    assert crawl["backbone"].startswith("torso horizontal"), crawl
    assert "lies" not in " ".join(crawl.values())
    cartwheel = _texts(deepmimic["cartwheel"])
    assert cartwheel["root"].startswith("turns upside down in a cartwheel"), cartwheel
    backflip = _texts(deepmimic["backflip"])
    assert backflip["root"].startswith("turns upside down in a backflip"), backflip
    assert _texts(deepmimic["jump"])["root"].startswith("jumps forward with both feet")
    for name in ("crawl", "cartwheel", "backflip"):
        _all_held(deepmimic[name])
    for name in ("walk", "run"):
        assert not parse_action_claims(_texts(deepmimic[name])), name


# --- claims ---------------------------------------------------------------------------------
def test_action_claims_fail_on_a_motion_that_does_not_do_them(m21, deepmimic):
    jump_parts = _texts(_seconds(m21["jump"], 0.0, 7.5))
    verdicts = check_action_claims(jump_parts, m21["walk"])
    assert {v.action for v in verdicts} >= {"jump_on_spot", "jump"}
    assert not any(v.held for v in verdicts), verdicts
    crawl_verdicts = check_action_claims(_texts(deepmimic["crawl"]), deepmimic["walk"])
    assert crawl_verdicts and not any(v.held for v in crawl_verdicts)
    # A wrong count does not hold: five jumps are not "twice".
    twice = {**jump_parts, "root": "jumps up and down on the spot twice"}
    (verdict,) = [v for v in check_action_claims(twice, _seconds(m21["jump"], 0.0, 7.5)) if v.part == "root"]
    assert not verdict.held and verdict.measured == "5 jumps on the spot"


# --- Bandai: none of it fires ---------------------------------------------------------------
def test_no_action_clause_on_the_bandai_test_takes(bandai_files):
    from smoogpt.motion.retarget import load_motion_joints

    assert bandai_files
    for name, path in bandai_files.items():
        joints = load_motion_joints(path)
        stats = measure(joints)
        for seed in (0, 1):
            texts = describe_stats(stats, seed=seed)
            assert not parse_action_claims(texts["parts"]), (name, texts)
            # The texts are the ones the describer wrote before it knew any action.
            assert texts == describe_stats(dataclasses.replace(stats, actions=None), seed=seed), name


# --- synthetic poses for the actions no shared clip holds -----------------------------------
def _posed(lower: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], pelvis_drop: float) -> np.ndarray:
    """The rest pose with its upper body lowered by `pelvis_drop` and each leg's hip, knee,
    ankle and toe put where `lower` says (side → four points)."""
    from .test_describer import rest_pose

    pose = rest_pose()
    legs = {J_[f"{s}_{n}"] for s in ("left", "right") for n in ("hip", "knee", "ankle", "foot")}
    for j in range(sk.NUM_JOINTS):
        if j not in legs:
            pose[j, 1] -= pelvis_drop
    for side, points in lower.items():
        for name, point in zip(("hip", "knee", "ankle", "foot"), points):
            pose[J_[f"{side}_{name}"]] = point
    return pose


J_ = sk.JOINT_INDEX


def _leg_lengths(pose: np.ndarray, side: str) -> tuple[float, float, np.ndarray]:
    hip, knee, ankle, foot = (pose[J_[f"{side}_{n}"]] for n in ("hip", "knee", "ankle", "foot"))
    return float(np.linalg.norm(knee - hip)), float(np.linalg.norm(ankle - knee)), foot - ankle


def _sit_down_and_kneel() -> tuple[np.ndarray, np.ndarray]:
    """(standing → seated on a chair, standing → kneeling on the left knee), 4 s each at 20 fps."""
    from .test_describer import rest_pose

    rest = rest_pose()
    poses = {}
    # Seated: thighs level and forward, shins straight down, the feet flat where the knees are.
    lower, drop = {}, 0.0
    for side in ("left", "right"):
        thigh, shin, toe = _leg_lengths(rest, side)
        ankle_y = rest[J_[f"{side}_ankle"], 1]
        hip = rest[J_[f"{side}_hip"]].copy()
        drop = hip[1] - (ankle_y + shin)
        hip[1] -= drop
        knee = hip + [0.0, 0.0, thigh]
        ankle = knee - [0.0, shin, 0.0]
        lower[side] = (hip, knee, ankle, ankle + toe)
    poses["sit"] = _posed(lower, drop)
    # Kneeling on the left knee: left thigh straight down, shin flat behind; right foot planted ahead.
    thigh, shin, toe = _leg_lengths(rest, "left")
    knee_y = 0.06
    drop = rest[J_["left_hip"], 1] - (knee_y + thigh)
    hip_l = rest[J_["left_hip"]] - [0.0, drop, 0.0]
    knee_l = hip_l - [0.0, thigh, 0.0]
    ankle_l = knee_l - [0.0, 0.0, shin]
    hip_r = rest[J_["right_hip"]] - [0.0, drop, 0.0]
    thigh_r, shin_r, toe_r = _leg_lengths(rest, "right")
    down = (hip_r[1] - shin_r - rest[J_["right_ankle"], 1]) / thigh_r
    knee_r = hip_r + thigh_r * np.array([0.0, -down, np.sqrt(1 - down ** 2)])
    ankle_r = knee_r - [0.0, shin_r, 0.0]
    poses["kneel"] = _posed({"left": (hip_l, knee_l, ankle_l, ankle_l + [0.0, -0.03, -0.1]),
                             "right": (hip_r, knee_r, ankle_r, ankle_r + toe_r)}, drop)
    t = np.clip((np.arange(80) - 20) / 20.0, 0.0, 1.0)[:, None, None]   # 1 s standing, 1 s going down
    return tuple(rest[None] * (1 - t) + poses[k][None] * t for k in ("sit", "kneel"))


def test_sitting_down_and_kneeling_synthetic():
    sit, kneel = _sit_down_and_kneel()
    a = measure(sit).actions
    assert a.sit_end and not a.sit_start and a.squats == 0 and not a.squat_end and not a.kneel
    parts = _texts(sit)
    assert parts["root"].startswith("sits down"), parts
    assert parts["left_leg"].startswith("seated with the knee bent"), parts
    assert "floor" not in " ".join(parts.values())
    _all_held(sit)
    a = measure(kneel).actions
    assert a.kneel == "left" and not a.squat_end and not a.sit_end
    parts = _texts(kneel)
    assert parts["left_leg"].startswith("kneels on the left knee"), parts
    assert "kneels" not in parts["right_leg"]
    _all_held(kneel)
    # The mirrored kneel kneels on the right knee.
    assert _texts(mirror_joints(kneel))["right_leg"].startswith("kneels on the right knee")
