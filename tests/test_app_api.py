"""The app's named API endpoints through gradio_client, 8 simultaneous calls, and the
handlers, workspace, examples gallery and `examples build` command underneath — all on a
tiny untrained pipeline (tests/tiny.py) and 127.0.0.1 only."""

from __future__ import annotations

import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
os.environ.setdefault("NO_PROXY", "127.0.0.1,localhost")

import gradio as gr  # noqa: E402

from smoogpt import skeleton as sk  # noqa: E402
from smoogpt.motion.bvh import write_bvh  # noqa: E402
from smoogpt.motion.io import load_motion_file  # noqa: E402
from smoogpt.render import synthetic_walk  # noqa: E402
from tests.tiny import serve, tiny_pipeline  # noqa: E402
from ui.handlers import AppHandlers, changed_parts, new_session  # noqa: E402
from ui.workspace import Workspace  # noqa: E402

PARTS = list(sk.PART_NAMES)
ENDPOINTS = {"/reason", "/compose", "/generate", "/regenerate", "/do_it_all", "/stylize"}
CLIENTS = 8


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    return tiny_pipeline(tmp_path_factory.mktemp("tiny_text_tokenizer"))


@pytest.fixture(scope="module")
def url(pipeline, tmp_path_factory):
    examples = tmp_path_factory.mktemp("no_examples")   # text examples only: the tests do not need the index
    with serve(pipeline, examples) as address:
        yield address


def client(url):
    from gradio_client import Client

    return Client(url, verbose=False)


def stylize(c, content="a person walks forward", style="old", seconds=1.0, seed=0, content_motion=None,
            style_motion=None, variations=1, temperature=0.0):
    from gradio_client import handle_file

    return c.predict(
        content_from="motion file" if content_motion else "text", content_text=content,
        content_motion=handle_file(str(content_motion)) if content_motion else None,
        style_from="motion file" if style_motion else "text", style_text=style,
        style_motion=handle_file(str(style_motion)) if style_motion else None,
        seconds=seconds, seed=seed, temperature=temperature, variations=variations, style_strength=1.0,
        api_name="/stylize")


def video_path(value) -> Path:
    return Path(value["video"] if isinstance(value, dict) else value)


def assert_h264_mp4(path: Path, frames: int, width: int = 512) -> None:
    import imageio_ffmpeg

    data = path.read_bytes()
    assert data[4:8] == b"ftyp" and b"avc1" in data[:4096]
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    assert meta["size"][0] == width and meta["codec"].startswith("h264")
    assert sum(1 for _ in reader) == frames


def frames_for(seconds: float, pipeline) -> int:
    return pipeline.num_tokens(seconds) * pipeline.frames_per_token


@pytest.fixture(scope="module")
def walk_bvh(tmp_path_factory) -> Path:
    """A synthetic (procedural) walk as BVH: an uploadable motion that is not a recorded take."""
    path = tmp_path_factory.mktemp("motion") / "synthetic_walk.bvh"
    write_bvh(path, synthetic_walk(frames=60))
    return path


# --- the API -------------------------------------------------------------------------------------
def test_endpoints_are_named_with_readable_parameters(url):
    api = client(url).view_api(return_format="dict", print_info=False)
    named = set(api["named_endpoints"])
    assert ENDPOINTS <= named and "/load_example" not in named
    generate = [p["parameter_name"] for p in api["named_endpoints"]["/generate"]["parameters"]]
    assert generate == [f"composed_{p}" for p in PARTS] + ["seconds", "seed", "temperature", "variations",
                                                            "style_strength", "generator", "style_amount"]


def test_stylize_returns_a_video_a_bvh_and_the_texts(url, pipeline):
    video, bvh, texts = stylize(client(url), seconds=1.5)
    frames = frames_for(1.5, pipeline)
    assert_h264_mp4(video_path(video), frames)
    motion = load_motion_file(bvh)
    assert motion.kind == "bvh" and len(motion.joints) == frames
    assert texts["style"]["source"] == "lexicon" and texts["style"]["grounded_to"] == "Old"
    assert set(texts["used"]) == set(PARTS) and all(texts["used"].values())
    assert {len(t) for t in texts["results"][0]["tokens"].values()} == {pipeline.num_tokens(1.5)}


def test_step_by_step_and_regenerate_keeps_other_parts(url):
    c = client(url)   # one client = one session: gr.State carries the tokens between calls
    reasoned = c.predict("text", "a person walks forward", None, "text", "zombie", None, 0, api_name="/reason")
    content_parts, style_parts, grounding = reasoned[1:7], reasoned[7:13], reasoned[13]
    assert all(content_parts) and all(style_parts) and "Zombie" in grounding
    composed = c.predict(*content_parts, *style_parts, *[""] * 6, *[False] * 6, 0, api_name="/compose")[:6]
    first = c.predict(*composed, 1.0, 0, 0.0, 1, 1.0, api_name="/generate")
    first_texts = json.loads(Path(next(f for f in first[2] if f.endswith(".json"))).read_text())
    edited = list(composed)
    edited[PARTS.index("left_arm")] = "raised above the head, held still"
    second = c.predict(*edited, 0.0, 1.0, api_name="/regenerate")
    texts = json.loads(Path(next(f for f in second[2] if f.endswith(".json"))).read_text())
    assert texts["results"][0]["regenerated"] == ["left_arm"] and texts["edited_by_user"] == ["left_arm"]
    for part in PARTS:
        if part != "left_arm":
            assert texts["results"][0]["tokens"][part] == first_texts["results"][0]["tokens"][part]
    assert "motion kept" in second[3] and "Left Arm" in second[3]


def test_text_only_calls_need_no_motion_inputs(url, pipeline):
    """The obvious call names only the texts (and the length): the motion files a text mode
    does not read are optional, and so are the composed texts Compose reads only where kept."""
    from smoogpt.motion.bvh import read_bvh

    c = client(url)
    api = c.view_api(return_format="dict", print_info=False)["named_endpoints"]
    for endpoint in ("/reason", "/do_it_all", "/stylize"):
        required = [p["parameter_name"] for p in api[endpoint]["parameters"] if not p["parameter_has_default"]]
        assert required == [], (endpoint, required)
    compose_required = [p["parameter_name"] for p in api["/compose"]["parameters"] if not p["parameter_has_default"]]
    assert compose_required == [f"content_{p}" for p in PARTS] + [f"style_{p}" for p in PARTS]

    video, bvh, texts = c.predict(content_text="a person walks forward", style_text="old", seconds=1.0,
                                  api_name="/stylize")
    assert_h264_mp4(video_path(video), frames_for(1.0, pipeline))
    assert texts["style"]["grounded_to"] == "Old" and load_motion_file(bvh).kind == "bvh"
    reasoned = c.predict(content_text="a person walks forward", style_text="zombie", api_name="/reason")
    assert all(reasoned[1:13]) and "Zombie" in reasoned[13]
    composed = c.predict(*reasoned[1:13], api_name="/compose")[:6]
    assert all(composed)
    done = c.predict(content_text="a person waves the right hand", style_text="old", seconds=1.0,
                     api_name="/do_it_all")
    # (reason's 14 outputs, six composed texts, six keep boxes, then the result: video, filmstrip, downloads)
    files = done[1 + 2 * len(PARTS) + 1 + 2 * len(PARTS) + 2]
    # the downloads are one motion: the BVH read back is the joints.npy beside it
    motion = read_bvh(next(f for f in files if f.endswith(".bvh")))
    joints = np.load(next(f for f in files if f.endswith("_joints.npy")))
    back = motion.world_positions()[:, [motion.names.index(n) for n in sk.JOINT_NAMES]] / 100.0
    assert np.abs(back - joints).max() <= 1e-5


def test_compose_keeps_ticked_parts(url):
    c = client(url)
    parts = ["moves as the content needs"] * 6
    mine = "my own root text"
    composed = c.predict(*parts, *parts, mine, *[""] * 5, True, *[False] * 5, 0, api_name="/compose")
    assert composed[0] == mine and all(composed[1:6])


def test_uploaded_content_motion_is_restyled(url, pipeline, walk_bvh, tmp_path):
    features = tmp_path / "walk_features.npy"
    np.save(features, load_motion_file(walk_bvh).features)
    video, _, texts = stylize(client(url), content_motion=features, style="zombie", seconds=1.0)
    assert texts["content"]["motion"] == "walk_features.npy" and texts["content"]["global"]
    # the uploaded motion is drawn beside the result: two panels of the side-by-side size
    assert_h264_mp4(video_path(video), frames_for(1.0, pipeline), width=2 * 384)


def test_uploaded_style_motion_step_by_step(url, pipeline, walk_bvh):
    from gradio_client import handle_file

    c = client(url)
    reasoned = c.predict("text", "a person walks forward", None, "motion file", "", handle_file(str(walk_bvh)), 0,
                         api_name="/reason")
    assert "synthetic_walk.bvh" in reasoned[13] and all(reasoned[7:13])
    composed = c.predict(*reasoned[1:13], *[""] * 6, *[False] * 6, 0, api_name="/compose")[:6]
    result = c.predict(*composed, 1.0, 0, 0.0, 1, 1.0, api_name="/generate")
    assert_h264_mp4(video_path(result[0]), frames_for(1.0, pipeline), width=2 * 384)   # style motion | result


def test_variations_are_side_by_side(url, pipeline):
    video, _, texts = stylize(client(url), variations=2, temperature=1.0, seed=5, seconds=1.0)
    assert [r["seed"] for r in texts["results"]] == [5, 6]
    assert_h264_mp4(video_path(video), frames_for(1.0, pipeline), width=2 * 384)


@pytest.mark.parametrize("kwargs, message", [
    ({"content": ""}, "the content text is empty"),
    ({"style": "x" * 1001}, "at most 1000"),
])
def test_bad_input_is_a_readable_error(url, kwargs, message):
    from gradio_client.exceptions import AppError

    with pytest.raises(AppError, match=message) as raised:
        stylize(client(url), **kwargs)
    assert "Traceback" not in str(raised.value)


def test_malformed_bvh_upload_is_a_readable_error(url, tmp_path):
    from gradio_client.exceptions import AppError

    broken = tmp_path / "broken.bvh"
    broken.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition\n")
    with pytest.raises(AppError, match="broken.bvh"):
        stylize(client(url), style_motion=broken)
    renamed = tmp_path / "picture.bvh"
    renamed.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    with pytest.raises(AppError, match="not a motion file"):
        stylize(client(url), style_motion=renamed)


def test_regenerate_before_generate_is_refused(url):
    from gradio_client.exceptions import AppError

    with pytest.raises(AppError, match="nothing to regenerate yet"):
        client(url).predict(*["stands still"] * 6, 0.0, 1.0, api_name="/regenerate")


def test_eight_simultaneous_calls_all_complete(url, pipeline):
    def call(seed):
        return stylize(client(url), seed=seed, seconds=1.0, temperature=1.0)

    with ThreadPoolExecutor(CLIENTS) as pool:
        results = list(pool.map(call, range(CLIENTS)))
    frames = frames_for(1.0, pipeline)
    for seed, (video, bvh, texts) in enumerate(results):
        assert texts["results"][0]["seed"] == seed
        assert_h264_mp4(video_path(video), frames)
        assert len(load_motion_file(bvh).joints) == frames
    # each caller got its own result (an untrained decoder can draw identical videos, so tokens are compared)
    assert len({json.dumps(texts["results"][0]["tokens"]) for _, _, texts in results}) > 1
    assert stylize(client(url), seconds=1.0)[2]["used"]                  # the server is still up


# --- underneath: handlers, workspace, examples -----------------------------------------------------
def test_changed_parts_ignores_whitespace_only():
    before = {p: "stands still" for p in PARTS}
    now = {**before, "backbone": "  stands   still ", "right_leg": "kicks forward"}
    assert changed_parts(before, now) == ["right_leg"]


def test_handlers_never_touch_the_shared_pipeline(pipeline, tmp_path):
    handlers = AppHandlers(pipeline, Workspace(tmp_path / "ws"))
    state = {name: param.detach().clone() for name, param in pipeline.lm.state_dict().items()}
    session = new_session()
    handlers.reason(session, "text", "a person walks forward", None, "text", "old", None, 0)
    outputs = handlers.generate(session, session["style"]["parts"], 1.0, 0)
    assert Path(outputs.video).is_file() and len(outputs.files) == 5
    assert all(p.equal(state[n]) for n, p in pipeline.lm.state_dict().items())
    assert new_session()["results"] == []


def test_the_texts_used_say_what_pace_control_did(pipeline, tmp_path):
    from dataclasses import replace

    handlers = AppHandlers(pipeline, Workspace(tmp_path / "ws"))
    session = new_session()
    handlers.reason(session, "text", "a person walks forward", None, "text", "old", None, 0)
    generation = pipeline.generate(session["style"]["parts"], seconds=1.0, seed=0)
    untouched = replace(generation, pace={"stride_factor": 1.0, "tempo": 1.0, "reason": "no pace asked"})
    assert "Pace control" not in handlers.texts_markdown(session, [untouched])
    slowed = replace(generation, pace={"stride_factor": 0.5, "tempo": 0.9, "speed_after": 0.7, "step_after": 0.33,
                                       "reason": "root asks slow: 1.40 m/s → stride × 0.50, tempo × 0.90"})
    text = handlers.texts_markdown(session, [slowed])
    assert "*Pace control*" in text and "stride × 0.50" in text and "0.70 m/s" in text
    assert handlers.texts_json(session, [slowed])["pace_control"]["stride_factor"] == 0.5


def test_the_texts_used_say_what_the_action_tempo_did(pipeline, tmp_path):
    handlers = AppHandlers(pipeline, Workspace(tmp_path / "ws"))
    session = new_session()
    handlers.reason(session, "text", "a person bows slowly", None, "text", "normal", None, 0)
    parts = {"root": "stays in place", "backbone": "bows forward then straightens, moves slowly",
             "left_arm": "hangs relaxed at the side", "right_arm": "hangs relaxed at the side",
             "left_leg": "stands still", "right_leg": "stands still"}
    slow = pipeline.generate(parts, seconds=2.0, seed=0)
    text = handlers.texts_markdown(session, [slow])
    assert "*Action tempo* (Backbone: “moves slowly”)" in text and "0.6× as fast" in text
    assert handlers.texts_json(session, [slow])["tempo"]["rate"] == 0.6
    plain = pipeline.generate(dict(parts, backbone="bows forward then straightens"), seconds=2.0, seed=0)
    assert "Action tempo" not in handlers.texts_markdown(session, [plain])


def test_the_texts_used_say_what_the_constraints_enforced(pipeline, tmp_path):
    from dataclasses import replace

    handlers = AppHandlers(pipeline, Workspace(tmp_path / "ws"))
    session = new_session()
    handlers.reason(session, "text", "a person walks forward", None, "text", "old", None, 0)
    generation = pipeline.generate(session["style"]["parts"], seconds=1.0, seed=0)
    claims = [{"part": "right_leg", "clause": "kicks forward twice", "quantity": "kicks", "before": 0.0, "after": 1.0,
               "enforced": True, "value_before": 0, "value_after": 2},
              {"part": "backbone", "clause": "leans forward slightly", "quantity": "lean_deg", "before": 0.1,
               "after": 0.9, "enforced": True},
              {"part": "left_arm", "clause": "small swing", "quantity": "grade:arm_swing", "before": 1.0,
               "after": 1.0, "enforced": False}]
    text = handlers.texts_markdown(session, [replace(generation, constraints={"claims": claims})])
    assert "“kicks forward twice” kicks 0 → 2" in text           # a count over the clip
    assert "“leans forward slightly” 10% → 90% of frames" in text
    assert "“small swing”" not in text                            # held already: nothing enforced


def test_bad_upload_changes_nothing(pipeline, tmp_path):
    handlers = AppHandlers(pipeline, Workspace(tmp_path / "ws"))
    session = new_session()
    handlers.reason(session, "text", "a person walks forward", None, "text", "old", None, 0)
    before = json.dumps(session["style"])
    broken = tmp_path / "broken.bvh"
    broken.write_text("HIERARCHY\nnonsense")
    with pytest.raises(Exception, match="broken.bvh"):
        handlers.reason(session, "text", "a person walks", None, "motion file", "", str(broken), 0)
    assert json.dumps(session["style"]) == before


def test_workspace_prunes_old_request_folders(tmp_path):
    workspace = Workspace(tmp_path / "ws", max_age_s=60)
    old = workspace.new_request_dir()
    (old / "video.mp4").write_bytes(b"x")
    os.utime(old, (time.time() - 120, time.time() - 120))
    fresh = workspace.new_request_dir()
    assert not old.exists() and fresh.exists()


def test_examples_build_and_gallery(pipeline, tmp_path):
    from smoogpt.cli import build_parser
    from smoogpt.cli.examples_commands import EXAMPLE_MOTIONS, build_examples
    from ui.examples import TEXT_EXAMPLES, gallery, load_index

    args = build_parser().parse_args(["examples", "build", "--out", str(tmp_path), "--seconds", "1"])
    assert args.func.__name__ == "_build" and args.out == tmp_path
    index = build_examples(pipeline, tmp_path, seconds=1.0, specs=EXAMPLE_MOTIONS[:2], model={"lm": "tiny"},
                           seed=3, candidates=2)
    entries = load_index(tmp_path)
    assert [e["file"] for e in entries] == ["walk_old.bvh", "walk_zombie.bvh"]
    for entry in json.loads(index.read_text())["motions"]:   # the best of seeds 3 and 4 by read-back
        assert entry["seed"] in (3, 4) and entry["seeds_tried"] == [3, 4]
        assert set(entry["read_back"]) == set(PARTS) and 0.0 <= entry["read_back_agreement"] <= 1.0
    assert json.loads(index.read_text())["generated_by"]["lm"] == "tiny"
    from smoogpt.text.describer import describe

    by_file = {e["file"]: e for e in json.loads(index.read_text())["motions"]}
    for entry in entries:
        assert len(load_motion_file(entry["path"]).joints) == frames_for(1.0, pipeline)
        # the read-back recorded is that of the file as an upload reads it
        uploaded = describe(load_motion_file(entry["path"]).joints, canonical=True)["parts"]
        assert by_file[entry["file"]]["read_back"] == uploaded
    rows = gallery(tmp_path)
    assert len(TEXT_EXAMPLES) >= 8 and len(rows) == len(TEXT_EXAMPLES) + 2
    assert [r.style_from for r in rows[len(TEXT_EXAMPLES):]] == ["motion file", "motion file"]
    assert gallery(tmp_path / "absent") == list(TEXT_EXAMPLES)


def test_gr_error_carries_the_input_message(pipeline, tmp_path):
    from ui.handlers import user_facing_errors

    handlers = AppHandlers(pipeline, Workspace(tmp_path / "ws"))
    guarded = user_facing_errors("Generate")(handlers.generate)
    with pytest.raises(gr.Error, match="Generate: seconds must lie in"):
        guarded(new_session(), {p: "stands still" for p in PARTS}, 30, 0)


class _RefusingCompose:
    """The tiny pipeline, except that Compose refuses its input (as the model does when it
    writes no text for a part): the error path of a later step."""

    def __init__(self, pipeline):
        self._pipeline = pipeline

    def __getattr__(self, name):
        return getattr(self._pipeline, name)

    def compose(self, content_parts, style_parts, seed=0):
        from smoogpt.errors import InputError
        raise InputError("the model wrote no text for Left Arm; edit the inputs or the seed")


def test_do_it_all_keeps_step_1_when_a_later_step_fails(pipeline, tmp_path):
    from gradio_client.exceptions import AppError

    with serve(_RefusingCompose(pipeline), tmp_path) as address:
        out = client(address).predict("text", "a person walks forward", None, "text", "old", None,
                                      1.0, 0, 0.0, 1, 1.0, api_name="/do_it_all")
        with pytest.raises(AppError, match="wrote no text for Left Arm"):
            stylize(client(address))                     # the compact endpoint reports the error itself
    reason_outputs = 1 + 2 * len(PARTS) + 1
    assert out[0] == "a person walks forward" and all(out[1:13]) and "Old" in out[13]
    video = out[reason_outputs + 2 * len(PARTS)]
    assert video == {"__type__": "update"}               # left as it was: nothing generated


def test_uploads_are_read_whole_by_the_describer_and_say_how(pipeline, tmp_path):
    from ui.handlers import describe_reasoning, load_upload

    long = tmp_path / "long.bvh"
    write_bvh(long, synthetic_walk(frames=900))            # 45 s: longer than the model's reasoner reads
    upload = load_upload(long, "style")
    session = new_session()
    content, style, _ = AppHandlers(pipeline, Workspace(tmp_path / "ws")).reason(
        session, "text", "a person walks", None, "motion file", "", str(long), 0)
    understanding = style["understanding"]
    assert style["source"] == "describer" and understanding["method"] == "describer"
    details = understanding["details"]
    assert details["seconds_read"] == upload["seconds"] and details["kind"] == "bvh"
    assert details["source_fps"] > 0 and details["units"] and details["rig"]
    shown = describe_reasoning(content, style)
    assert "kinematic describer" in shown and f"{upload['seconds']:.1f} s" in shown


def test_style_strength_steers_the_style_adapter(pipeline, walk_bvh, tmp_path):
    import torch

    from smoogpt.pipeline import SMooGPT
    from tests.tiny import tiny_head

    head = tiny_head(pipeline.tokenizer)
    with_head = SMooGPT(pipeline.lm, pipeline.tokenizer, pipeline.style_lexicon, diffusion=head)
    handlers = AppHandlers(with_head, Workspace(tmp_path / "ws"))
    session = new_session()
    handlers.reason(session, "text", "a person walks forward", None, "motion file", "", str(walk_bvh), 0)
    parts = {p: "moves as the content needs" for p in PARTS}
    assert not handlers.has_style_adapter            # an untrained adapter: the style motion acts through texts only
    plain = handlers.generate(session, parts, 1.0, 0)
    assert plain.texts_json["diffusion_applied"] and not plain.texts_json["style_adapter_applied"]
    head.adapter_steps.fill_(1)                      # as if the adapter had trained, with a live branch
    with torch.no_grad():
        for branch in head.adapter.branch:
            branch.zero_out.weight.normal_(0, 0.5)
    weak = handlers.generate(session, parts, 1.0, 0, style_strength=0.0)
    strong = handlers.generate(session, parts, 1.0, 0, style_strength=2.0)
    assert strong.texts_json["style_adapter_applied"] and "strength 2" in strong.texts_markdown
    assert np.array_equal(np.load(plain.files[2]), np.load(weak.files[2]))       # strength 0 = no style steering
    assert not np.allclose(np.load(weak.files[2]), np.load(strong.files[2]))


def test_example_seed_score_ranks_travel_and_gait_on_a_real_walk(bandai_files):
    """The example builder keeps the seed whose read-back holds the travel and the gait: a
    real walk scores full marks against its own texts and loses the gait against "runs"."""
    from smoogpt.cli.examples_commands import read_back_score
    from smoogpt.motion.retarget import load_motion_joints
    from smoogpt.text.describer import describe

    joints = load_motion_joints(bandai_files["dataset-1_walk_normal_001"])
    own = describe(joints, canonical=True)["parts"]
    (travel, gait, share), described = read_back_score(own, joints)
    assert (travel, gait, share) == (1, 2, 1.0) and described == own
    running = {**own, "left_leg": "runs with normal steps", "right_leg": "runs with normal steps"}
    backward = {**own, "root": "moves backward at a moderate pace"}
    assert read_back_score(running, joints)[0][:2] == (1, 0)
    assert read_back_score(backward, joints)[0][0] == 0
    assert read_back_score(own, joints)[0] > read_back_score(running, joints)[0] > read_back_score(backward, joints)[0]


EXIT_WHILE_PREVIEWING = """
import time, torch
from ui.handlers import AppHandlers

class BusyHandlers(AppHandlers):   # a gallery preview that is inside torch when the app exits
    def example_viewer(self, *row):
        a = torch.randn(256, 256)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            a = torch.tanh(a @ a)
        return {}

BusyHandlers(pipeline=None).preview_examples([[i] for i in range(4)])
time.sleep(0.2)
"""


def test_the_app_exits_cleanly_while_gallery_previews_run(tmp_path):
    """A daemon thread inside torch at interpreter exit aborts the process (pytorch#38228: exit
    code 134, 'terminate called without an active exception'); the previews stop first."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root), "SMOOGPT_RENDER_PROCESSES": "0"}
    done = subprocess.run([sys.executable, "-c", EXIT_WHILE_PREVIEWING], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
