"""One motion in every output (issue 38): on the shipped checkpoints, every request of the
fidelity prompt suite, and clips whose constraints turn the trunk, come out as one rigid
skeleton: the BVH written from the generation, read back by the project's own reader
(`read_bvh` + forward kinematics), is its joints.npy to 0.01 mm, every bone keeps its
length, and the constraint report says what the shipped motion does."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from smoogpt import skeleton as sk
from smoogpt.eval.bench.fidelity import load_prompts
from smoogpt.motion.bvh import read_bvh, write_bvh
from smoogpt.pipeline import SMooGPT, finalise_motion
from smoogpt.refine.constraints import claim_shares, enforce_claims, parse_claims, styled_claims

ROUND_TRIP_M = 1e-5          # 0.01 mm
# The suite's requests at 3 s rather than the benchmark's 6 s keep this test near a minute
# on two shared cores; the fit and the constraints do not depend on the length.
SUITE_SECONDS = 3.0


@pytest.fixture(scope="module")
def model():
    torch.set_num_threads(1)
    return SMooGPT.from_pretrained()


def bvh_round_trip(joints: np.ndarray, path) -> np.ndarray:
    """The joints a BVH of `joints` holds, read back from the file, metres, our joint order."""
    write_bvh(path, joints)
    motion = read_bvh(path)
    return motion.world_positions()[:, [motion.names.index(n) for n in sk.JOINT_NAMES]] / 100.0


def bone_length_spread(joints: np.ndarray) -> float:
    """The largest change of one bone's length over the clip, metres."""
    lengths = np.linalg.norm(joints[:, 1:] - joints[:, sk.PARENTS[1:]], axis=-1)
    return float((lengths.max(axis=0) - lengths.min(axis=0)).max())


def assert_report_is_of(report: dict | None, joints: np.ndarray, parts: dict[str, str]) -> None:
    """The report's after-shares are the claims measured on the shipped joints."""
    claimed = {p: t for p, t in parts.items() if t}
    claims = parse_claims(claimed)
    if report is None:
        assert not claims
        return
    # claims bound by the request's style, as the constraints measured them (issue 35)
    claims = styled_claims(claimed, joints, (report.get("style") or {}).get("name"))
    measured = [round(s, 3) for s in claim_shares(claims, joints)]
    assert [row["after"] for row in report["claims"]] == measured


def test_every_suite_request_is_one_motion_in_its_bvh(model, tmp_path):
    checked = 0
    for prompt in load_prompts():
        result = model.stylize(content=prompt["content"], style=prompt["style"], seconds=SUITE_SECONDS, seed=0)
        generation = result.generation
        if prompt["edit"] is not None:    # as bench fidelity asks it: the composed texts, one part replaced
            parts = dict(result.composed)
            parts[prompt["edit"]["part"]] = prompt["edit"]["text"]
            generation = model.generate(parts, seconds=SUITE_SECONDS, seed=0)
        joints = generation.joints
        error = float(np.abs(bvh_round_trip(joints, tmp_path / f"{prompt['id']}.bvh") - joints).max())
        assert error <= ROUND_TRIP_M, f"{prompt['id']}: BVH vs joints.npy {error * 1000:.4f} mm"
        assert bone_length_spread(joints) <= ROUND_TRIP_M, prompt["id"]
        assert_report_is_of(generation.constraints, joints, generation.parts)
        checked += 1
    assert checked == len(load_prompts()) >= 70


def test_a_lean_the_constraints_enforce_survives_the_fit_and_round_trips(model, tmp_path):
    # a request whose decoded motion leans in under a third of its frames (the old style asks half)
    result = model.stylize(content="a person waves with the left hand", style="old", seconds=6.0, seed=0)
    generation = result.generation
    lean = next(row for row in generation.constraints["claims"] if row["quantity"] == "lean_deg")
    assert lean["enforced"] and lean["before"] < lean["share"] <= lean["after"]
    joints = generation.joints
    assert np.abs(bvh_round_trip(joints, tmp_path / "wave_old.bvh") - joints).max() <= ROUND_TRIP_M
    assert bone_length_spread(joints) <= ROUND_TRIP_M
    assert_report_is_of(generation.constraints, joints, generation.parts)

    # What the constraints started from (the motion fitted once, no claims enforced): their
    # edit alone is no one skeleton (the lean varies from frame to frame, turning the spine
    # about the pelvis; its BVH moved the legs by centimetres); finalised it is, and leans.
    again = model.generate(result.composed, seconds=6.0, seed=0, constraints=False,
                           style_hint=model.memory_style(result.style.grounded_to),
                           content_hint=result.content.grounded_to)
    assert all(np.array_equal(again.tokens[p], generation.tokens[p]) for p in sk.PART_NAMES)   # the same motion
    unconstrained = again.joints
    edited, _ = enforce_claims(unconstrained, result.composed)
    assert np.abs(bvh_round_trip(edited, tmp_path / "edited.bvh") - edited).max() > 5e-3
    _, final, report = finalise_motion(unconstrained, result.composed)
    assert np.abs(bvh_round_trip(final, tmp_path / "final.bvh") - final).max() <= ROUND_TRIP_M
    asked = next(c for c in parse_claims(result.composed) if c.quantity == "lean_deg")
    assert claim_shares([asked], final)[0] >= asked.share
    assert_report_is_of(report, final, result.composed)


def test_regenerating_an_arm_leaves_the_root_and_legs_where_they_were(model):
    """The re-fitted motion's facing reads the shoulders; each result is placed where its decoded
    pelvis and hips stand (pipeline.place_like), so an edited arm no longer turns the whole walk
    (before: the pelvis 0.56 m away at the end of a 6-s old walk)."""
    legs_and_root = [sk.JOINT_INDEX[n] for n in ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee",
                                                 "left_ankle", "right_ankle")]
    first = model.stylize(content="a person walks forward", style="old", seconds=6.0, seed=0)
    parts = {**first.composed, "left_arm": "raised above the head, held still"}
    for settings, bound in (({"constraints": False, "pace_control": False}, 1e-4), ({}, 0.15)):
        a = model.generate(first.composed, seconds=6.0, seed=0, content_hint="walk", style_hint="old", **settings)
        b = model.generate(parts, keep_tokens=a.tokens, regenerate=["left_arm"], content_hint="walk",
                           style_hint="old", **settings)
        moved = np.abs(b.joints[:, legs_and_root] - a.joints[:, legs_and_root]).max()
        assert moved <= bound, (settings, moved)
        assert np.abs(b.joints[:, sk.JOINT_INDEX["left_wrist"]] - a.joints[:, sk.JOINT_INDEX["left_wrist"]]).max() > 0.2


def test_lying_down_rests_on_the_floor_to_the_end(model):
    """HDM05's lying down, decoded by the open tokenizer: a leg and a hand the rigid fit put
    through the floor once lifted the whole lying body 0.3 m into the air (the floor is the clip's
    lowest point), and the held last code decoded with zero padding sat up in the last 0.5 s."""
    from smoogpt.errors import InputError
    from smoogpt.motion.representation import joints_from_features
    from smoogpt.pipeline import held_end

    generation = model.stylize(content="a person lies down on the floor", style="normal", seconds=6.0,
                               seed=0).generation
    joints = generation.joints
    head = sk.JOINT_INDEX["head"]
    above = joints[..., 1] - joints[..., 1].min()
    assert above[0, head] > 1.4                               # it starts standing
    assert above[-40:, sk.JOINT_INDEX["pelvis"]].max() < 0.3  # ... and ends lying on the floor
    assert above[-40:, head].max() < 0.35                     # ... to the last frame
    assert held_end(generation.tokens) > 0
    tokens = {p: torch.as_tensor(t) for p, t in generation.tokens.items()}
    with torch.no_grad():
        plain = joints_from_features(model.open_tokenizer.decode(tokens).cpu().numpy())
        held = joints_from_features(model.open_tokenizer.decode_latents(model.open_tokenizer.latents(tokens),
                                                                        hold_end=held_end(generation.tokens))
                                    .cpu().numpy())
    assert plain[-1, head, 1] - held[-1, head, 1] > 0.2       # zero padding past the end sits it up
    np.testing.assert_allclose(held[:60], plain[:60], atol=2e-3)   # the first half: beyond the end's reach
    with pytest.raises(InputError, match="hold_end"):
        model.open_tokenizer.decode_latents(model.open_tokenizer.latents(tokens), hold_end=-1)


def test_a_soccer_clip_keeps_its_kick(model):
    """An open content's own texts are not imposed on its real windows, except the event the
    content is: the open tokenizer's decoding lost the soccer kick (no kick in 3 of 3 clips)."""
    from smoogpt.motion.kinematics import measure
    from smoogpt.pipeline import added_clauses

    template = model.content_reasoner.templates["soccer"].parts
    kept = added_clauses(template, template)
    assert "kicks" in kept["right_leg"] and "runs" not in kept["right_leg"]
    assert all(kept[p] == "" for p in ("backbone", "left_arm", "right_arm", "left_leg"))
    generation = model.stylize(content="someone kicks a soccer ball", style="normal", seconds=6.0, seed=0).generation
    kick = next(row for row in generation.constraints["claims"] if row["quantity"] == "kicks")
    assert kick["enforced"] and kick["after"] >= kick["share"]
    stats = measure(generation.joints)
    assert max(stats.left_leg.kicks, stats.right_leg.kicks) >= 1


def test_jumping_jacks_swing_the_arms_over_the_head_with_the_feet(model):
    """The real jumping jack's legs, its arms composed in time with them: decoded, the real
    arms stayed at shoulder height. The arms go over the head when the feet are apart."""
    result = model.stylize(content="a person does jumping jacks", style="normal", seconds=6.0, seed=0)
    generation = result.generation
    assert generation.composed["parts_made"] == ["left_arm", "right_arm"]
    assert "above the head" in result.composed["left_arm"]
    joints = generation.joints.astype(np.float64)
    J = sk.JOINT_INDEX
    head = joints[:, J["head"], 1]
    up = (joints[:, J["left_wrist"], 1] > head) & (joints[:, J["right_wrist"], 1] > head)
    assert 0.2 < up.mean() < 0.6                                  # overhead part of the time, not all of it
    across = joints[:, J["left_hip"]] - joints[:, J["right_hip"]]
    across[:, 1] = 0.0
    across /= np.linalg.norm(across, axis=-1, keepdims=True)
    spread = ((joints[:, J["left_ankle"]] - joints[:, J["right_ankle"]]) * across).sum(-1)
    assert np.median(spread[up]) > np.median(spread[~up]) + 0.1   # ... when the feet are apart
    angles = []
    for side in ("left", "right"):
        arm = joints[:, J[f"{side}_wrist"]] - joints[:, J[f"{side}_shoulder"]]
        angles.append(np.degrees(np.arccos(np.clip(-arm[:, 1] / np.linalg.norm(arm, axis=-1), -1.0, 1.0))))
    assert np.median(np.abs(angles[0] - angles[1])) < 10.0        # the two arms together
