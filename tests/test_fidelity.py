"""bench fidelity (smoogpt/eval/bench/fidelity.py): its predicates on real Bandai Namco takes
(each one holds on a take that shows it and fails on one that does not), the prompt file,
the read-back normaliser, and the runner and CLI on the tiny pipeline."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.eval.bench import fidelity as F
from smoogpt.motion.representation import features_from_joints, forward_directions, joints_from_features, mirror_joints
from smoogpt.motion.retarget import load_motion_joints
from smoogpt.text.describer import describe
from tests.conftest import BANDAI, RAW_CACHE, unpack_bandai1

J = sk.JOINT_INDEX
# Dataset-1 takes beside the shared fixture's (dataset-1 is a 7 MB archive: unpacked in a second).
EXTRA_TAKES = ("kick_normal_001", "bow_normal_001", "bow_old_001", "walk_musical_002", "walk_feminine_002",
               "punch_normal_001", "byebye_old_001", "run_normal_001")
WALK, WALK_OLD, WALK_BACK = "dataset-1_walk_normal_001", "dataset-1_walk_old_001", "dataset-1_walk-back_normal_001"
TURN_LEFT, TURN_RIGHT = "dataset-2_walk-turn-left_normal_001", "dataset-2_walk-turn-right_normal_001"
RAISE_RIGHT, WAVE_LEFT = "dataset-2_raise-up-right-hand_normal_001", "dataset-2_wave-left-hand_normal_001"


def _extra_files(folder) -> dict:
    """take id → BVH path of EXTRA_TAKES: from the dataset build's unpacked cache, else the archive."""
    found = {}
    for name in EXTRA_TAKES:
        take = f"dataset-1_{name}"
        cached = sorted(RAW_CACHE.glob(f"dataset-1/*/data/{take}.bvh"))
        if cached:
            found[take] = cached[0]
    missing = {f"dataset-1_{n}.bvh" for n in EXTRA_TAKES} - {f"{t}.bvh" for t in found}
    if missing and (BANDAI / "dataset-1.tar.xz").exists():
        found.update({name[:-4]: path for name, path in unpack_bandai1(missing, folder).items()})
    return found


def crouch(joints: np.ndarray, drop: float = 0.15) -> np.ndarray:
    """A real motion with the body lowered by `drop` metres: every joint above the knees goes
    down, ankles and feet stay, and each knee is placed again by two-bone inverse kinematics,
    bending forward, so thigh and shin keep their lengths."""
    out = np.asarray(joints, dtype=np.float64).copy()
    lower = [J[f"{s}_{n}"] for s in F.SIDES for n in ("knee", "ankle", "foot")]
    upper = [i for i in range(sk.NUM_JOINTS) if i not in lower]
    out[:, upper, 1] -= drop
    forward = forward_directions(out)
    for side in F.SIDES:
        hip, knee, ankle = (J[f"{side}_{n}"] for n in ("hip", "knee", "ankle"))
        thigh = np.linalg.norm(joints[:, knee] - joints[:, hip], axis=-1)[:, None]
        shin = np.linalg.norm(joints[:, ankle] - joints[:, knee], axis=-1)[:, None]
        reach = out[:, ankle] - out[:, hip]
        length = np.linalg.norm(reach, axis=-1, keepdims=True)
        u = reach / length
        length = np.minimum(length, thigh + shin - 1e-6)
        along = (thigh ** 2 - shin ** 2 + length ** 2) / (2 * length)
        off = np.sqrt(np.clip(thigh ** 2 - along ** 2, 0.0, None))
        bend = forward - (forward * u).sum(-1, keepdims=True) * u
        bend /= np.linalg.norm(bend, axis=-1, keepdims=True)
        out[:, knee] = out[:, hip] + along * u + off * bend
    return out


@pytest.fixture(scope="module")
def takes(bandai_files, tmp_path_factory) -> dict[str, np.ndarray]:
    """Joints (T, 22, 3) of real takes by id, their mirror images ("<id> mirrored") where a
    case needs one, and "crouched walk" (the normal walk lowered by 15 cm, see crouch)."""
    files = dict(bandai_files)
    files.update(_extra_files(tmp_path_factory.mktemp("fidelity_takes")))
    joints = {take: load_motion_joints(path).astype(np.float64) for take, path in files.items()}
    for take in (WAVE_LEFT, "dataset-1_kick_normal_001"):
        if take in joints:
            joints[f"{take} mirrored"] = mirror_joints(joints[take])
    if WALK in joints:
        joints["crouched walk"] = crouch(joints[WALK])
    return joints


# (predicate, args, a take that shows it, a take that does not)
CASES = [
    ("travels", {"direction": "forward"}, WALK, WALK_BACK),
    ("travels", {"direction": "backward"}, WALK_BACK, WALK),
    ("travels", {"direction": "left"}, TURN_LEFT, TURN_RIGHT),
    ("travels", {"direction": "right"}, TURN_RIGHT, TURN_LEFT),
    ("travels", {"direction": "left"}, TURN_LEFT, WALK),          # a straight walk drifts, not left
    ("stays_in_place", {}, WAVE_LEFT, WALK),
    ("turns", {"side": "left"}, TURN_LEFT, TURN_RIGHT),
    ("turns", {"side": "right"}, TURN_RIGHT, WALK),
    ("speed_below", {"mps": 0.9}, WALK_OLD, WALK),
    ("speed_above", {"mps": 2.0}, "dataset-1_run_normal_001", WALK),
    ("leans_forward", {"deg": 10}, WALK_OLD, WALK),
    ("upright", {}, WALK, WALK_OLD),
    ("hand_above_head", {"side": "left"}, WAVE_LEFT, RAISE_RIGHT),
    ("hand_above_head", {"side": "right"}, f"{WAVE_LEFT} mirrored", WAVE_LEFT),
    ("hand_raised", {"side": "right"}, RAISE_RIGHT, WAVE_LEFT),
    ("hand_stays_down", {"side": "right"}, WAVE_LEFT, RAISE_RIGHT),
    ("waves", {"side": "left"}, WAVE_LEFT, f"{WAVE_LEFT} mirrored"),
    ("waves", {"side": "right"}, f"{WAVE_LEFT} mirrored", RAISE_RIGHT),   # raised, not waving
    ("hands_forward_at_chest", {}, "dataset-1_byebye_old_001", WALK),
    ("arms_out_to_the_side", {"side": "both"}, "dataset-1_walk_musical_002", WALK),
    ("hands_on_hips", {"side": "both"}, "dataset-1_bow_old_001", "dataset-1_bow_normal_001"),
    ("kicks", {"side": "right"}, "dataset-1_kick_normal_001", "dataset-1_run_normal_001"),
    ("kicks", {"side": "left"}, "dataset-1_kick_normal_001 mirrored", "dataset-1_kick_normal_001"),
    ("crouched", {}, "crouched walk", WALK),
    ("bows", {}, "dataset-1_bow_normal_001", WAVE_LEFT),
    ("punches", {"side": "left"}, "dataset-1_punch_normal_001", WAVE_LEFT),
    ("sways", {}, "dataset-1_walk_feminine_002", WALK),
]


def _joints(takes, take):
    if take not in takes:
        pytest.skip(f"take {take} not available")
    return takes[take]


@pytest.mark.parametrize("name,args,shows,lacks", CASES, ids=[f"{c[0]}-{'-'.join(map(str, c[1].values()))}"
                                                             for c in CASES])
def test_predicate_holds_on_the_take_that_shows_it(takes, name, args, shows, lacks):
    spec = {"name": name, "args": args}
    passed, failed = F.evaluate(_joints(takes, shows), spec), F.evaluate(_joints(takes, lacks), spec)
    assert passed["holds"], f"{name}{args} should hold on {shows}: value {passed['value']}"
    assert not failed["holds"], f"{name}{args} should fail on {lacks}: value {failed['value']}"


def test_every_predicate_is_checked_on_real_takes():
    assert {c[0] for c in CASES} == set(F.PREDICATES)


def test_facing_and_left_follow_the_smpl_convention(takes):
    """Canonical joints face +Z at frame 0 with the left at +X; a left turn ends up at +X."""
    walk = joints_from_features(features_from_joints(_joints(takes, WALK)))
    forward, left = F.initial_axes(walk)
    np.testing.assert_allclose(forward, [0, 0, 1], atol=0.15)
    np.testing.assert_allclose(left, [1, 0, 0], atol=0.15)
    turn = joints_from_features(features_from_joints(_joints(takes, TURN_LEFT)))
    assert turn[-1, 0, 0] - turn[0, 0, 0] > 0.5
    assert F.travels(turn, "left") and not F.travels(turn, "right")


def test_travel_threshold_scales_with_clip_length(takes):
    walk = _joints(takes, WALK)
    short = walk[:20]                                       # 1 s: needs 0.083 m
    assert F.travels(short, "forward") and not F.travels(short, "backward")
    still = np.repeat(walk[:1], 120, axis=0)
    assert not any(F.travels(still, d) for d in F.DIRECTIONS) and F.stays_in_place(still)


# --- the prompt file ------------------------------------------------------------------------
def test_prompt_file_loads_and_covers_the_suite():
    prompts = F.load_prompts()
    assert len(prompts) >= 60
    ids = {p["id"] for p in prompts}
    assert set(F.FILMSTRIP_PROMPTS) <= ids
    edits = [p for p in prompts if p["edit"] is not None]
    assert len(edits) >= 10 and all(p["edit"]["part"] in sk.PART_NAMES for p in edits)
    styles = {p["style"] for p in prompts}
    assert {"old", "Zombie", "Proud", "Akimbo", "Drunk", "Sneaking", "Crouched"} <= styles
    contents = " | ".join(p["content"] for p in prompts)
    for word in ("walks backward", "sidesteps to the left", "sidesteps to the right", "turns left", "turns right",
                 "runs", "waves the left hand", "waves the right hand", "waves both hands", "raises the left hand",
                 "raises the right hand", "raises both hands", "bows", "kicks", "punches"):
        assert word in contents, word
    used = {s["name"] for p in prompts for s in p["predicates"]}
    assert used == set(F.PREDICATES)
    for p in prompts:
        for spec in p["predicates"]:
            assert F.predicate_words(spec)


@pytest.mark.parametrize("broken,message", [
    ({"predicates": [{"name": "flies", "args": {}}]}, "unknown predicate"),
    ({"predicates": [{"name": "travels", "args": {"speed": 1}}]}, "does not take"),
    ({"predicates": [{"name": "travels", "args": {"direction": "up"}}]}, "bad direction"),
    ({"predicates": [{"name": "turns", "args": {"side": "both"}}]}, "bad side"),
    ({"edit": {"part": "tail", "text": "wags"}}, "edit must be"),
    ({"style": " "}, "non-empty"),
])
def test_validate_prompts_rejects_bad_requests(broken, message):
    good = F.load_prompts()[0]
    with pytest.raises(ValueError, match=message):
        F.validate_prompts([{**good, **broken}])
    with pytest.raises(ValueError, match="duplicate id"):
        F.validate_prompts([good, dict(good)])


# --- read-back normaliser -------------------------------------------------------------------
@pytest.mark.parametrize("a,b", [
    ("goes ahead at an even pace", "moves forward at a moderate pace"),
    ("turns about 90 degrees to the left", "turns left by about 90 degrees"),
    ("then brings it back down", "lowers it"),
    ("lifts the left arm above the head", "raises the left hand above the head"),
    ("leans forward slightly (about 15 degrees)", "leans a little forward"),
    ("Stays planted on the ground.", "stands still"),
    ("holds the left hand raised above the head", "raised above the head"),
    ("keeps the right hand raised to shoulder height", "raised to shoulder height"),
])
def test_normaliser_equates_wordings(a, b):
    assert F.normalise_clause(a) == F.normalise_clause(b)


@pytest.mark.parametrize("a,b", [
    ("turns left by about 45 degrees", "turns left by about 90 degrees"),
    ("moves forward slowly", "moves forward at a moderate pace"),
    ("moves backward at a moderate pace", "moves forward at a moderate pace"),
    ("hand at chest height", "hand at shoulder height"),
    ("holds the left hand raised above the head", "raised to head height"),
])
def test_normaliser_keeps_meanings_apart(a, b):
    assert F.normalise_clause(a) != F.normalise_clause(b)


def test_read_back_agreement_per_clause_and_slot():
    requested = {"root": "moves forward at a moderate pace, turns left by about 90 degrees", "backbone": "upright",
                 "left_arm": "raised above the head, held still", "right_arm": "hangs relaxed at the side",
                 "left_leg": "walks with normal steps", "right_leg": "walks with normal steps"}
    described = {"root": "goes ahead at an even pace", "backbone": "holds the torso upright",
                 "left_arm": "hangs loosely at the side, does not move", "right_arm": "rests at the side",
                 "left_leg": "walks, taking normal steps", "right_leg": "takes short steps"}
    rows = {(r["part"], r["clause"]): (r["slot"], r["agreed"]) for r in F.read_back(requested, described)}
    assert rows[("root", "moves forward at a moderate pace")] == ("root.travel", True)
    assert rows[("root", "turns left by about 90 degrees")] == ("root.turn", False)
    assert rows[("backbone", "upright")] == ("backbone.posture", True)
    assert rows[("left_arm", "raised above the head")] == ("arm.gesture", False)
    assert rows[("left_arm", "held still")] == ("arm.still", True)
    assert rows[("right_arm", "hangs relaxed at the side")] == ("arm.idle", True)
    assert rows[("left_leg", "walks with normal steps")] == ("leg.locomotion", True)
    assert rows[("right_leg", "walks with normal steps")] == ("leg.locomotion", False)


def test_read_back_of_any_wording_agrees_with_the_first_wording(takes):
    """The describer's random wordings (seeds) of a real take read back as its first wordings."""
    for take in (WAVE_LEFT, TURN_LEFT, WALK_OLD):
        canonical = describe(_joints(takes, take), canonical=True)["parts"]
        for seed in range(4):
            worded = describe(_joints(takes, take), seed=seed)["parts"]
            for a, b in ((canonical, worded), (worded, canonical)):
                rows = F.read_back(a, b)
                assert rows and all(r["agreed"] for r in rows), [r for r in rows if not r["agreed"]]


# --- runner and CLI on the tiny pipeline ----------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from tests.tiny import tiny_pipeline

    return tiny_pipeline(tmp_path_factory.mktemp("fidelity_tiny"))


def _check_generator_layout(g: dict, prompts: int):
    for key in ("read_back_agreement", "prompt_suite_pass", "seconds_per_6s_clip", "per_prompt", "per_slot"):
        assert key in g
    assert 0.0 <= g["prompt_suite_pass"] <= 1.0 and 0.0 <= g["read_back_agreement"] <= 1.0
    assert g["seconds_per_6s_clip"] > 0 and g["errors"] == 0
    assert len(g["per_prompt"]) == prompts
    for row in g["per_prompt"]:
        assert set(row["requested"]) == set(sk.PART_NAMES) and set(row["read_back"]) == set(sk.PART_NAMES)
        assert all(isinstance(e["holds"], bool) for e in row["predicates"])
    assert all(slot.split(".")[0] in ("root", "backbone", "arm", "leg") and 0 <= v["share"] <= 1
               for slot, v in g["per_slot"].items())


def test_cli_runs_the_first_requests_with_limit(tiny, tmp_path, monkeypatch):
    from smoogpt.cli.fidelity_commands import register
    from smoogpt.pipeline import SMooGPT

    monkeypatch.setattr(SMooGPT, "from_pretrained", classmethod(lambda cls, path=None: tiny))
    parser = argparse.ArgumentParser()
    commands = parser.add_subparsers(dest="command")
    train = commands.add_parser("train").add_subparsers(dest="component")
    bench = commands.add_parser("bench").add_subparsers(dest="component")
    register(commands, train, bench)
    out = tmp_path / "docs"
    args = parser.parse_args(["bench", "fidelity", "--json", str(out / "fidelity.json"), "--markdown",
                              str(out / "fidelity.md"), "--generators", "lm", "retrieval", "--seeds", "0",
                              "--limit", "2", "--seconds", "2"])
    assert args.func(args) == 0
    results = json.loads((out / "fidelity.json").read_text())
    assert results["default_generator"] == getattr(tiny, "default_generator", "lm")
    assert set(results["generators"]) == {"lm"} and "retrieval" in results["skipped_generators"]
    g = results["generators"]["lm"]
    _check_generator_layout(g, prompts=2)
    assert [r["id"] for r in g["per_prompt"]] == [p["id"] for p in F.load_prompts()[:2]]
    assert (out / "fidelity_lm.png").stat().st_size > 0          # walk_backward is a filmstrip request
    markdown = (out / "fidelity.md").read_text()
    assert "| lm |" in markdown and "skipped" in markdown


class _WithoutGeneratorKeyword:
    """A pipeline from before the `generator` keyword: stylize and generate without it."""

    def __init__(self, pipeline):
        self.pipeline = pipeline

    def stylize(self, content=None, style=None, seconds=6.0, seed=0):
        return self.pipeline.stylize(content=content, style=style, seconds=seconds, seed=seed)

    def generate(self, parts, seconds=6.0, seed=0):
        return self.pipeline.generate(parts, seconds=seconds, seed=seed)


def test_runner_with_an_edit_and_no_generator_keyword(tiny, tmp_path):
    prompt = next(p for p in F.load_prompts() if p["id"] == "edit_left_arm_above_head")
    results = F.run_fidelity(_WithoutGeneratorKeyword(tiny), ("lm", "retrieval"), [prompt], seconds=2.0,
                             progress=False, filmstrip_dir=tmp_path)
    assert results["default_generator"] == "lm" and not results["generator_keyword"]
    assert list(results["generators"]) == ["lm"] and "retrieval" in results["skipped_generators"]
    g = results["generators"]["lm"]
    _check_generator_layout(g, prompts=1)
    row = g["per_prompt"][0]
    assert row["requested"]["left_arm"] == "raised above the head, held still"
    assert {c["slot"] for c in row["clauses"] if c["part"] == "left_arm"} == {"arm.gesture", "arm.still"}
    written = F.write_fidelity_report(results, tmp_path / "f.json", tmp_path / "f.md")
    assert json.loads(written[0].read_text())["generators"]["lm"]["prompt_suite_pass"] == g["prompt_suite_pass"]
    assert (tmp_path / "fidelity_lm.png").exists()


def test_a_qualifier_the_request_leaves_open_still_agrees_but_not_the_other_way():
    asked_plain = {"right_arm": "holds the right hand raised above the head, waves it side to side"}
    asked_quick = {"right_arm": "holds the right hand raised above the head, waves it side to side quickly"}
    quick = {"right_arm": "holds the right hand raised above the head, waves it side to side quickly"}
    plain = {"right_arm": "holds the right hand raised above the head, waves it side to side"}
    agreed = lambda asked, got: {r["clause"]: r["agreed"] for r in F.read_back(asked, got)}
    assert agreed(asked_plain, quick)["waves it side to side"]
    assert not agreed(asked_quick, plain)["waves it side to side quickly"]
    # a speed or size written as a clause of its own (the Waving entry's "…, quickly, large")
    asked_apart = {"right_arm": "raised above the head, waves side to side, quickly, large"}
    large = {"right_arm": "holds the right hand raised above the head, waves it side to side quickly in large movements"}
    assert agreed(asked_apart, large)["quickly"] and agreed(asked_apart, large)["large"]
    assert agreed(asked_apart, quick)["quickly"] and not agreed(asked_apart, quick)["large"]
    assert not agreed({"right_arm": "waves side to side, slowly"}, quick)["slowly"]


def test_now_and_then_agrees_with_the_clause_it_qualifies():
    agreed = lambda asked, got: {r["clause"]: r["agreed"] for r in F.read_back({"left_leg": asked}, {"left_leg": got})}
    assert agreed("walks with short steps, feet cross over now and then",
                  "walks with short steps, feet cross over")["feet cross over now and then"]
    assert not agreed("walks with short steps, feet cross over now and then",
                      "walks with short steps, narrow stance")["feet cross over now and then"]


def test_a_pose_agrees_with_what_it_implies_and_nothing_else():
    agreed = lambda asked, got: {r["clause"]: r["agreed"] for r in F.read_back({"left_arm": asked}, {"left_arm": got})}
    assert agreed("hand on the hip, elbow bent", "hand on the hip")["elbow bent"]
    assert agreed("folded across the chest, elbow bent", "forearm folded across the chest, held still")["elbow bent"]
    assert not agreed("hand on the hip, elbow straight", "hand on the hip")["elbow straight"]
    assert not agreed("hangs relaxed at the side, elbow bent", "hangs relaxed at the side")["elbow bent"]
    # a hand held raised to a height is at that height; a raise that comes down again is not
    assert agreed("hand at shoulder height", "holds the left hand raised to shoulder height")["hand at shoulder height"]
    assert not agreed("hand at head height", "raises the left hand to head height and lowers it twice")["hand at head height"]
    assert not agreed("hand at chest height", "holds the left hand raised to shoulder height")["hand at chest height"]
