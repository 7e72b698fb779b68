"""The open sources as contents: segments, memory shards kept apart by licence, the content lock,
the honest fallback (a calm standing idle) and the reasoning API's roles."""

from __future__ import annotations

import numpy as np
import pytest

from smoogpt.pipeline import MEMORY_SHARDS, SMooGPT, available_shards, calm_idle
from smoogpt.paths import ASSETS_DIR
from smoogpt.text.reasoning import IDLE_PARTS, load_all_content_templates
from smoogpt.eval.bench import content as C
from smoogpt.eval.bench.content import calm_standing, flights


@pytest.fixture(scope="module")
def model():
    return SMooGPT.from_pretrained()


def test_every_shard_ships_with_its_templates_and_a_licence_of_its_own():
    assert set(available_shards()) == set(MEMORY_SHARDS)
    for shard in MEMORY_SHARDS:
        readme = (ASSETS_DIR / f"memory-{shard}" / "README.md").read_text()
        assert ("CC BY-SA 3.0" in readme) == (shard == "hdm05")
    templates, _ = load_all_content_templates(MEMORY_SHARDS)
    bandai_only, _ = load_all_content_templates(())
    assert {"jump", "jumping jacks", "throw", "reach up"} <= set(templates) - set(bandai_only)


def test_hdm05_can_be_left_out(monkeypatch):
    monkeypatch.setenv("SMOOGPT_NO_HDM05", "1")
    assert "hdm05" not in available_shards() and "open" in available_shards()


def test_a_calm_idle_keeps_the_style_posture_and_drops_its_actions():
    styled = {"root": "moves forward slowly", "backbone": "leans forward about 15 degrees, bows forward then straightens",
              "left_arm": "raises the left hand above the head and lowers it twice, elbow bent",
              "right_arm": "hangs relaxed at the side", "left_leg": "walks with short steps, knee bent",
              "right_leg": "walks with short steps, knee bent"}
    idle = calm_idle(styled, IDLE_PARTS)
    assert idle["root"] == "stays in place"
    assert "leans forward about 15 degrees" in idle["backbone"] and "bows" not in idle["backbone"]
    assert "raises" not in idle["left_arm"] and "elbow bent" in idle["left_arm"]
    assert "walks" not in idle["left_leg"] and "knee bent" in idle["left_leg"] and "leg straight" not in idle["left_leg"]
    assert calm_idle(IDLE_PARTS, IDLE_PARTS) == IDLE_PARTS


def test_an_unknown_content_stands_calmly_and_says_so(model):
    result = model.stylize(content="a person plays the violin", style="happy", seconds=4.0, seed=0)
    u = result.content.understanding
    assert result.content.source == "idle" and not u["known"] and "calm standing idle" in u["note"]
    assert calm_standing(result.generation.joints.astype(float))


def test_a_jump_comes_from_the_open_shard_and_leaves_the_ground(model):
    result = model.stylize(content="someone jumps straight up once", style="normal", seconds=4.0, seed=0)
    assert result.content.grounded_to == "jump"
    takes = {s["take"] for s in result.generation.retrieval["sources"].values()}
    assert all(not t.startswith("dataset-") for t in takes), takes
    assert flights(result.generation.joints.astype(float)) >= 1


def test_the_reasoning_api_grounds_a_content_by_default_and_names_the_raw_model(model):
    grounded = model.reason(text="a person walks backward")
    assert grounded.source == "grounded" and grounded.grounded_to == "walk-back"
    assert model.reason(text="old", role="style").source == "lexicon"
    raw = model.reason_with_model("a person walks backward")
    assert raw.source == "model" and set(raw.parts) == set(grounded.parts)
    with pytest.raises(Exception, match="role"):
        model.reason(text="a person walks", role="gesture")


@pytest.mark.parametrize("sentence, content, check", [
    ("a person claps their hands", "clap", lambda j: C.hands_meet(j, times=3) and C.stays_in_place(j)),
    ("someone kneels down on one knee", "kneel", lambda j: C.knee_on_floor(j)),
    ("someone sits down on a chair", "sit down", lambda j: C.pelvis_drops(j, 0.3) and C.ends_low(j, 0.25)),
    # the side the request names is the one stood on (the composer read its own texts before)
    ("someone hops on their right leg", "hop", lambda j: C.hop_value(j, "right") >= C.HELD_FOOT_SHARE),
])
def test_contents_composed_from_parts_do_what_they_say(model, sentence, content, check):
    result = model.stylize(content=sentence, style="normal", seconds=4.0, seed=0)
    assert result.content.grounded_to == content
    made = result.generation.composed
    assert made["content"] == content and made["parts_made"] and made["from"]
    assert check(result.generation.joints.astype(float))


def test_a_real_window_is_held_only_to_the_clauses_the_style_added():
    from smoogpt.pipeline import added_clauses, keep_the_action

    content = {"root": "crawls forward on hands and knees", "backbone": "torso horizontal, head down",
               "left_arm": "hand touches the floor", "right_arm": "hand touches the floor",
               "left_leg": "knee on the floor", "right_leg": "knee on the floor"}
    styled = {**content, "backbone": "torso horizontal, head down, leans forward about 15 degrees",
              "left_arm": "hand touches the floor, elbow bent"}
    claims = added_clauses(styled, content)
    assert claims["root"] == content["root"]            # the path is always the content's to keep
    assert claims["backbone"] == "leans forward about 15 degrees" and claims["left_arm"] == "elbow bent"
    assert claims["right_leg"] == ""
    kept = keep_the_action(styled, content, "crawl")    # a style cannot stand a crawl up
    assert kept["backbone"] == content["backbone"] and kept["root"] == styled["root"]
    assert keep_the_action(styled, content, "jump") == styled


@pytest.mark.parametrize("style", ["normal", "happy"])
def test_kneeling_keeps_the_legs_bone_lengths_and_puts_a_knee_on_the_floor(model, style):
    # The hips went down before the thigh was measured: the knee stopped 0.3 m above the floor
    # and the refit legs pushed the standing start 0.4 m into the air (happy).
    result = model.stylize(content="a person kneels down on one knee", style=style, seconds=4.0, seed=0)
    joints = result.generation.joints.astype(float)
    assert C.knee_on_floor(joints)
    J = C.J
    start_feet = joints[:10][:, C.FEET, 1].min(axis=1) - C.floor_height(joints)
    assert start_feet.max() < 0.1, start_feet
    for side in ("left", "right"):
        thigh = np.linalg.norm(joints[:, J[f"{side}_knee"]] - joints[:, J[f"{side}_hip"]], axis=-1)
        assert thigh.max() - thigh.min() < 0.01


def test_a_spin_keeps_its_own_turns_and_a_twirl_gets_the_turn_it_lacks(model):
    spin = model.stylize(content="a person spins around on the spot", style="normal", seconds=6.0, seed=0)
    twirl = model.stylize(content="a dancer twirls around in place", style="normal", seconds=6.0, seed=0)
    assert twirl.content.grounded_to == "dance" and "turns on the spot" in twirl.composed["root"]
    for result in (spin, twirl):
        joints = result.generation.joints.astype(float)
        assert C.net_turn(joints) >= 0.8 * 360 and C.stays_in_place(joints)
    # the real spin already turns further than asked: nothing was added to it
    assert spin.generation.path["yaw_after_deg"] == pytest.approx(spin.generation.path["yaw_before_deg"], abs=1.0)


def test_a_sentence_that_only_turns_is_a_turn_on_the_spot(model):
    result = model.stylize(content="a soldier turns to face the opposite direction", style="normal", seconds=6.0, seed=0)
    assert result.content.source == "grounded" and result.generation.path["kind"] == "spot_turn"
    assert abs(C.net_turn(result.generation.joints.astype(float))) >= 0.8 * 180


def test_a_one_shot_action_is_read_whole_from_its_segment(model):
    # a window from the middle of the squat looped and ended mid-squat
    result = model.stylize(content="a person squats down and stands back up", style="normal", seconds=6.0, seed=0)
    joints = result.generation.joints.astype(float)
    assert C.pelvis_drops(joints, 0.25) and C.rises_again(joints)


def test_the_facing_of_a_fast_spin_is_read_at_a_fraction_of_a_second():
    from smoogpt.motion.representation import facing_yaw, forward_directions, rotate_about_y

    rest = np.zeros((22, 3))
    rest[:, 0] = np.linspace(-0.2, 0.2, 22)          # an across axis: left on +X, facing +Z
    angles = np.radians(np.linspace(0.0, 720.0, 60))  # two whole turns in 3 s
    spinning = np.stack([rotate_about_y(rest, -a) for a in angles])
    turned = np.degrees(angles[50] - angles[10])       # 480° between frames 10 and 50
    quick = np.degrees(facing_yaw(spinning))
    assert abs(abs(quick[50] - quick[10]) - turned) < 5.0
    smoothed = forward_directions(spinning)             # the features' 1-s heading loses most of it
    heading = np.degrees(np.unwrap(np.arctan2(smoothed[:, 0], smoothed[:, 2])))
    assert abs(abs(heading[50] - heading[10]) - turned) > 30.0


def test_a_one_shot_action_shorter_than_the_clip_holds_its_end(model):
    # DeepMimic's get-up is 3-4 s: looped to fill 6 s it lay down again and got up a second time
    result = model.stylize(content="a person stands up from the ground", style="normal", seconds=6.0, seed=0)
    joints = result.generation.joints.astype(float)
    assert C.starts_low(joints) and C.rises_again(joints)
    standing = C.standing_pelvis_height(joints)
    last_two_seconds = C.pelvis_above_floor(joints)[-40:]
    assert last_two_seconds.min() > 0.8 * standing, last_two_seconds.min() / standing


def test_no_result_json_looks_like_a_file_to_gradio(model):
    # gradio_client downloads every JSON object with a string "path" as a file: the modifiers'
    # {"path": "spot_turn"} failed every /stylize of a turn or circle with a 403.
    def file_like(value) -> list:
        if isinstance(value, dict):
            found = [value] if isinstance(value.get("path"), str) else []
            return found + [f for v in value.values() for f in file_like(v)]
        if isinstance(value, list):
            return [f for v in value for f in file_like(v)]
        return []

    for sentence in ("a man turns around", "a person walks in a circle", "a person marches on the spot"):
        result = model.stylize(content=sentence, style="normal", seconds=3.0, seed=0)
        assert result.content.understanding["modifiers"]["path_kind"]
        assert not file_like(result.texts_json()), sentence
