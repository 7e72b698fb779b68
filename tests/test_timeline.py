"""The content timeline (smoogpt/timeline.py) and the sequence splitter (smoogpt/text/sequence.py):
the shipped model makes a three-segment request, each segment does its action inside its own
span, the root carries on across the joins, regenerating one segment keeps the others, and a
bad request changes nothing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.text.sequence import split_sequence


@pytest.mark.parametrize("text, expected", [
    ("the man walks ahead and then turns to his left", ["the man walks ahead", "the man turns to his left"]),
    ("a person walks forward, then turns left, then waves with the right hand",
     ["a person walks forward", "a person turns left", "a person waves with the right hand"]),
    ("someone jogs in place. after that kicks with the left leg, and finally bows",
     ["someone jogs in place", "someone kicks with the left leg", "someone bows"]),
    ("a person walks forward, turns left and waves", ["a person walks forward", "a person turns left",
                                                      "a person waves"]),
    # one action, or two done at once, or an action and its own ending: one segment
    ("a person walks forward", ["a person walks forward"]),
    ("a person walks and waves", ["a person walks and waves"]),
    ("a person walks forward with long strides, arms swinging", ["a person walks forward with long strides, arms swinging"]),
    ("a person bows and then straightens", ["a person bows, then straightens"]),
])
def test_the_splitter_finds_the_actions_in_order(text, expected):
    assert split_sequence(text) == expected


@pytest.mark.parametrize("action, expected", [
    ("a person turns left", "a person turns left by about 90 degrees"),
    ("the man turns to his right", "the man turns to his right by about 90 degrees"),
    ("a person turns around", "a person turns around"),
    ("a person turns left by about 45 degrees", "a person turns left by about 45 degrees"),
    ("a person walks forward and turns left", "a person walks forward and turns left"),
])
def test_a_bare_turn_in_a_timeline_is_a_quarter_turn(action, expected):
    from smoogpt.text.sequence import quarter_turn

    assert quarter_turn(action) == expected


@pytest.fixture(scope="module")
def model():
    from smoogpt.pipeline import SMooGPT

    torch.set_num_threads(1)
    return SMooGPT.from_pretrained()


@pytest.fixture(scope="module")
def three(model):
    from smoogpt.timeline import Timeline, generate_timeline

    timeline = Timeline.from_text("a person walks forward, then turns left, then waves with the right hand",
                                  seconds=[4.0, 3.0, 4.0])
    return generate_timeline(model, timeline)


def test_each_segment_does_its_action_inside_its_own_span(three):
    from smoogpt.eval.bench.fidelity import evaluate, travel_distance

    assert [s.segment.content for s in three.segments] == [
        "a person walks forward", "a person turns left by about 90 degrees", "a person waves with the right hand"]
    checks = [{"name": "travels", "args": {"direction": "forward"}}, {"name": "turns", "args": {"side": "left"}},
              {"name": "waves", "args": {"side": "right"}}]
    for (start, end), check in zip(three.spans, checks):
        assert evaluate(three.joints[start:end], check)["holds"], (check, start, end)
    # in order: the walk is done before the turn, the wave only in its own span
    walk, turn, wave = (three.joints[s:e] for s, e in three.spans)
    assert travel_distance(walk, "forward") > 1.5
    assert not evaluate(walk, checks[2])["holds"]
    assert not evaluate(turn, checks[0])["holds"]
    # the spans tile the motion and last about what was asked
    assert three.spans[0][0] == 0 and three.spans[-1][1] == len(three.joints)
    assert all(a[1] == b[0] for a, b in zip(three.spans, three.spans[1:]))
    for (start, end), seconds in zip(three.spans, (4.0, 3.0, 4.0)):
        assert abs((end - start) / sk.FPS - seconds) <= 0.85


def test_the_root_carries_on_across_the_joins(three):
    joints = three.joints
    step = np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1)          # m per frame
    walk_steps = step[three.spans[0][0] + 5:three.spans[0][1] - 10]
    for join in three.joins:
        window = step[join.start - 2:join.end + 2]
        # no jump: no pelvis step at a join longer than the walk's own fastest steps
        assert window.max() <= 1.2 * walk_steps.max(), (join.to_json(), window.max(), walk_steps.max())
    # the turn starts where the walk stopped, facing the way it walked: the pelvis 1.5 m or
    # more ahead of the start at the join, and the wave stays where the turn left it
    first = three.joins[0].frame
    assert np.linalg.norm(joints[first, 0, [0, 2]] - joints[0, 0, [0, 2]]) > 1.5
    wave_start, wave_end = three.spans[2]
    assert np.linalg.norm(joints[wave_end - 1, 0, [0, 2]] - joints[wave_start, 0, [0, 2]]) < 0.5
    # the heading at each join is carried: the facing changes no faster there than the turn itself turns
    from smoogpt.motion.representation import forward_directions, heading_angle

    heading = np.unwrap(heading_angle(forward_directions(joints)))
    rate = np.abs(np.diff(heading))
    turn_rate = rate[three.spans[1][0]:three.spans[1][1]].max()
    for join in three.joins:
        assert rate[join.start:join.end].max() <= 1.2 * turn_rate
    # one skeleton: every bone keeps its length through the windows
    bones = np.linalg.norm(joints[:, 1:] - joints[:, list(sk.PARENTS[1:])], axis=-1)
    assert np.abs(bones - sk.BONE_LENGTHS[1:]).max() < 1e-3


def test_the_planting_holds_a_sliding_foot_and_meets_the_kept_frames():
    """A toe sliding at 1 m/s over the floor for 12 steps of a window: held under the FS-Ratio's
    0.5 m/s there, the kept frames on either side not moved and met in velocity."""
    from smoogpt.timeline import PLANT_KEPT_FRAMES, TRANSITION_FRAMES, _planting_shift

    n = TRANSITION_FRAMES + 2 * PLANT_KEPT_FRAMES
    toe = np.stack([np.zeros(n), np.arange(n) / sk.FPS], -1)           # (n, 2) metres, 1 m/s forward
    on_floor = np.zeros(n - 1)
    on_floor[8:20] = 1.0
    shift = _planting_shift(toe, on_floor, PLANT_KEPT_FRAMES)
    speed = np.linalg.norm(np.diff(toe + shift, axis=0), axis=-1) * sk.FPS
    assert not shift[:PLANT_KEPT_FRAMES].any() and not shift[-PLANT_KEPT_FRAMES:].any()
    assert abs(speed[0] - 1.0) < 1e-9 and abs(speed[-1] - 1.0) < 1e-9
    assert speed[9:19].max() < 0.2 and speed[8:20].max() < 0.5
    assert not _planting_shift(toe, np.zeros(n - 1), PLANT_KEPT_FRAMES).any()


def test_the_joins_move_the_legs_no_harder_than_the_segments_do(three):
    """At each join no knee, ankle or toe accelerates harder than the 99th percentile of the
    segments' own frames (holding a foot rigidly and two-bone IK snapped them: 67 against 47 m/s²)."""
    joints = three.joints.astype(np.float64)
    legs = [sk.JOINT_INDEX[f"{side}_{j}"] for side in ("left", "right") for j in ("knee", "ankle", "foot")]
    acceleration = np.linalg.norm(np.diff(joints[:, legs], n=2, axis=0), axis=-1) * sk.FPS ** 2   # (T-2, 6)
    inside = np.ones(len(acceleration), bool)
    for join in three.joins:
        inside[join.start - 2:join.end] = False
    limit = np.percentile(acceleration[inside], 99)
    for join in three.joins:
        assert acceleration[join.start - 2:join.end].max() <= limit, (join.to_json(), limit)


def test_regenerating_one_segment_keeps_the_others_bit_identical(model, three):
    from smoogpt.timeline import Segment, regenerate_segment

    again = regenerate_segment(model, three, 1, segment=Segment(content="a person turns right", seconds=3.0))
    assert again.segments[0] is three.segments[0] and again.segments[2] is three.segments[2]
    assert again.segments[1].texts["root"] != three.segments[1].texts["root"]
    # the first segment's frames up to its window: the same bits, features and joints
    keep = three.joins[0].start
    assert again.joins[0].start == keep
    assert np.array_equal(again.features[:keep], three.features[:keep])
    assert np.array_equal(again.joints[:keep], three.joints[:keep])
    # the last segment's frames after its window: the same features (it stands where the new turn left it)
    after, after_again = three.joins[1].end, again.joins[1].end
    assert len(three.features) - after == len(again.features) - after_again
    assert np.array_equal(again.features[after_again:], three.features[after:])
    # the timeline given back says what changed, the one given in did not change
    assert three.timeline.segments[1].content == "a person turns left by about 90 degrees"
    assert again.timeline.segments[1].content == "a person turns right"


@pytest.mark.parametrize("request_, message", [
    ([], "at least one segment"),
    ({"segments": [{"content": "a person walks forward", "seconds": 10}] * 7}, "at most 60"),
    ({"segments": [{"content": "a person walks forward", "seconds": 4, "colour": "red"}]}, "unknown keys"),
    ({"segments": [{"content": "a person walks forward"}], "tempo": 2}, "unknown timeline keys"),
    ({"segments": [{"content": "a person walks forward", "seconds": 11}]}, "seconds"),
    ({"segments": [{"content": "a person walks forward", "parts": {"tail": "wags"}}]}, "unknown parts"),
    ({"segments": [{"seconds": 3}]}, "needs a content"),
])
def test_a_bad_request_is_refused_and_changes_nothing(model, three, request_, message):
    from smoogpt.timeline import generate_timeline, regenerate_segment

    before = three.features.copy()
    with pytest.raises(InputError, match=message):
        generate_timeline(model, request_)
    with pytest.raises(InputError, match="segment index"):
        regenerate_segment(model, three, 3)
    assert np.array_equal(three.features, before)
    assert len(three.segments) == 3


def test_the_command_line_reads_a_timeline_and_refuses_a_bad_one(tmp_path, capsys):
    import json

    from smoogpt.cli import main

    assert main(["timeline", "split", "--text", "a person walks forward and then waves the right hand",
                 "--seconds", "3"]) == 0
    written = json.loads(capsys.readouterr().out)
    assert [s["content"] for s in written["segments"]] == ["a person walks forward", "a person waves the right hand"]
    assert [s["seconds"] for s in written["segments"]] == [3.0, 3.0]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"segments": [{"content": "a person walks forward", "speed": 2}]}))
    out = tmp_path / "out"
    assert main(["generate", "--timeline", str(bad), "--out", str(out), "--no-video"]) == 2
    assert "unknown keys" in capsys.readouterr().err
    assert main(["generate", "--then", "a person waves", "--out", str(out), "--no-video"]) == 2
    assert "--then follows a first content" in capsys.readouterr().err
    assert not out.exists()


def test_the_app_panel_rows_become_a_timeline():
    from ui.timeline import add_row, move_row, remove_row, split_rows, timeline_from_rows

    rows = split_rows("a person walks forward, then turns left, then waves with the right hand", seconds=3)
    assert [r[0] for r in rows] == ["a person walks forward", "a person turns left by about 90 degrees",
                                    "a person waves with the right hand"]
    rows = move_row(rows, 3, -1)
    assert [r[0] for r in rows][1:] == ["a person waves with the right hand", "a person turns left by about 90 degrees"]
    rows = remove_row(add_row(rows), 4)
    rows[0][2] = "old"
    timeline = timeline_from_rows(rows, "proud", 2)
    assert [s.style for s in timeline.segments] == ["old", None, None] and timeline.style == "proud"
    assert timeline.seed == 2 and timeline.seconds == 9.0
    with pytest.raises(InputError, match="segment 2: seconds"):
        timeline_from_rows([rows[0], ["a person bows", "long", ""]], "normal", 0)
    with pytest.raises(InputError, match="no segment 5"):
        move_row(rows, 5, 1)


SEQUENCE = "a person walks forward, then turns left, then waves with the right hand"


@pytest.fixture(scope="module")
def app_url(model, tmp_path_factory):
    import os

    os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
    os.environ.setdefault("NO_PROXY", "127.0.0.1,localhost")
    from tests.tiny import serve

    with serve(model, tmp_path_factory.mktemp("no_examples")) as url:   # no gallery previews to compute
        yield url


def do_it_all(url, content: str, seconds: float = 4.0):
    from gradio_client import Client

    out = Client(url, verbose=False).predict(
        content_from="text", content_text=content, content_motion=None, style_from="text", style_text="normal",
        style_motion=None, seconds=seconds, seed=0, temperature=0.8, variations=1, style_strength=1.0,
        api_name="/do_it_all")
    grounding, downloads, texts_used = out[13], out[28], out[29]
    files = {Path(f).name: Path(f) for f in downloads}
    return grounding, files, texts_used


def test_do_it_all_plays_a_then_sentence_as_one_motion_that_does_each_action_in_order(app_url):
    """The issue's sentence typed into the content box and run with "Do it all" (the shipped
    model, through the app's API): one motion of three segments, each doing its action inside
    its own span, read back from the downloaded joints."""
    import json

    from smoogpt.eval.bench.fidelity import evaluate, heading_change_deg, travel_distance
    from smoogpt.motion.io import load_motion_file

    grounding, files, texts_used = do_it_all(app_url, SEQUENCE)
    assert "split into 3 segments" in texts_used and "Timeline" in texts_used
    for action in ("walks forward", "turns left", "waves with the right hand"):
        assert action in texts_used
    assert "split into 3 segments" in grounding and "this is one clip of it" not in grounding
    joints = np.load(files["smoogpt_result_joints.npy"])
    texts = json.loads(files["smoogpt_texts.json"].read_text())
    spans = [tuple(s["span"]) for s in texts["timeline"]["segments"]]
    assert texts["sequence"] == ["a person walks forward", "a person turns left by about 90 degrees",
                                 "a person waves with the right hand"]
    note = texts["content"]["understanding"]["note"]       # the JSON says what was made, as the page does
    assert "split into 3 segments" in note and "this is one clip of it" not in note
    # the downloads are the whole sequence: three 4-s actions, spans tiling it, the BVH as long
    assert spans[0][0] == 0 and spans[-1][1] == len(joints) and all(a[1] == b[0] for a, b in zip(spans, spans[1:]))
    assert len(joints) / sk.FPS > 10.5
    assert len(load_motion_file(files["smoogpt_result.bvh"]).joints) == len(joints)
    walk, turn, wave = (joints[s:e] for s, e in spans)
    # walks forward, then turns left by about a quarter turn, then waves the right hand up high
    assert travel_distance(walk, "forward") > 1.5
    assert 50.0 < heading_change_deg(turn) < 135.0
    assert evaluate(wave, {"name": "waves", "args": {"side": "right"}})["holds"]
    wrist, shoulder = sk.JOINT_INDEX["right_wrist"], sk.JOINT_INDEX["right_shoulder"]
    assert (wave[:, wrist, 1] > wave[:, shoulder, 1]).mean() > 0.5
    # each only in its own span: no wave while walking or turning, no walk away while waving
    for other in (walk, turn):
        assert not evaluate(other, {"name": "waves", "args": {"side": "right"}})["holds"]
    assert abs(heading_change_deg(walk)) < 30.0
    assert np.linalg.norm(wave[-1, 0, [0, 2]] - wave[0, 0, [0, 2]]) < 0.6


def test_do_it_all_keeps_one_clip_for_a_single_action(app_url):
    import json

    grounding, files, texts_used = do_it_all(app_url, "a person walks forward")
    assert "segments" not in texts_used and "Timeline" not in grounding
    joints = np.load(files["smoogpt_result_joints.npy"])
    assert len(joints) == 4 * sk.FPS
    texts = json.loads(files["smoogpt_texts.json"].read_text())
    assert "timeline" not in texts and set(texts["used"]) == set(sk.PART_NAMES)
