"""Tests of smoogpt.render: input checks, geometry, offscreen frames, MP4 files, strips, CLI.

Frames are rendered small (multiples of 16) and short to keep the file fast on two
shared cores; llvmpipe is asked for one thread for the same reason.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

os.environ.setdefault("LP_NUM_THREADS", "1")  # before any OpenGL context exists

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from smoogpt.cli import render_commands
from smoogpt.errors import InputError, MotionFileError
from smoogpt.render import (MAX_FRAMES, RenderConfig, filmstrip_png, render_frames, render_side_by_side,
                            render_video, stick_figure_strip, synthetic_walk)
from smoogpt.render import geometry
from smoogpt.skeleton import BONE_LENGTHS, FPS, JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS, REST_DIRECTIONS

REPO = Path(__file__).resolve().parents[1]
SIZE = (320, 240)
CONFIG = RenderConfig()


def rest_pose() -> np.ndarray:
    """The skeleton's rest pose from REST_DIRECTIONS · BONE_LENGTHS, feet on y = 0."""
    joints = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        joints[j] = joints[PARENTS[j]] + REST_DIRECTIONS[j] * BONE_LENGTHS[j]
    joints[:, 1] -= joints[:, 1].min()
    return joints


@pytest.fixture(scope="module")
def walk() -> np.ndarray:
    return synthetic_walk(frames=40)


def _saturation_mask(image: np.ndarray) -> np.ndarray:
    """Pixels of the coloured limbs: the floor, shadow and spine are near-grey."""
    rgb = image.astype(np.int32)
    return (rgb.max(axis=-1) - rgb.min(axis=-1)) > 60


# --- inputs ---------------------------------------------------------------------------

@pytest.mark.parametrize("bad, message", [
    (np.zeros((10, NUM_JOINTS - 1, 3)), "shape"),
    (np.zeros((10, NUM_JOINTS)), "shape"),
    (np.zeros((0, NUM_JOINTS, 3)), "no frames"),
    (np.zeros((MAX_FRAMES + 1, NUM_JOINTS, 3)), "frames"),
    (np.full((5, NUM_JOINTS, 3), 1e5), "metres"),
    (np.array([["a"] * 3] * NUM_JOINTS)[None], "numbers"),
    ("walk.npy", "shape"),
])
def test_bad_joints_raise_input_error(bad, message, tmp_path):
    with pytest.raises(InputError, match=message):
        render_frames(bad)
    with pytest.raises(InputError, match=message):
        render_video(bad, tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_joints_name_the_frame_and_joint(walk, value):
    bad = walk.copy()
    bad[7, JOINT_INDEX["left_wrist"], 2] = value
    with pytest.raises(InputError, match="frame 7, joint left_wrist"):
        render_frames(bad)


def test_bad_sizes_paths_and_counts(walk, tmp_path):
    with pytest.raises(InputError, match="multiple of 16"):
        render_video(walk, tmp_path / "a.mp4", size=(330, 240))
    with pytest.raises(InputError, match="between"):
        render_frames(walk, size=(32, 32))
    with pytest.raises(InputError, match=".mp4"):
        render_video(walk, tmp_path / "a.avi")
    with pytest.raises(InputError, match="fps"):
        render_video(walk, tmp_path / "a.mp4", fps=0)
    with pytest.raises(InputError, match="2 to"):
        render_side_by_side([walk], ["one"], tmp_path / "a.mp4")
    with pytest.raises(InputError, match="one label per motion"):
        render_side_by_side([walk, walk], ["one"], tmp_path / "a.mp4")
    with pytest.raises(InputError, match="n must be"):
        filmstrip_png(walk, tmp_path / "a.png", n=0)
    with pytest.raises(InputError, match="views"):
        stick_figure_strip([("a", walk)], tmp_path / "a.png", views=("top",))
    with pytest.raises(InputError, match="frame_indices"):
        render_frames(walk, frame_indices=[len(walk)])


# --- geometry (no OpenGL) -------------------------------------------------------------

def test_skeleton_geometry_puts_spheres_on_joints_and_tubes_on_bones():
    geo = geometry.SkeletonGeometry(CONFIG)
    pose = rest_pose()
    positions, normals = geo.surface(pose)
    assert positions.shape == normals.shape == (geo.num_vertices, 3)
    assert geo.faces.max() < geo.num_vertices
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    # Every joint's sphere is centred on it at its radius (the head's finer and larger).
    covered = np.zeros(geo.tube_offset, dtype=int)
    for j in range(NUM_JOINTS):
        ball = geo.joint_vertices(j)
        covered[ball] += 1
        radius = np.linalg.norm(positions[ball] - pose[j].astype(np.float32), axis=-1)
        expected = CONFIG.head_radius if j == JOINT_INDEX["head"] else CONFIG.joint_radius
        np.testing.assert_allclose(radius, expected, atol=1e-5)
    assert (covered == 1).all()
    head = geo.joint_vertices(JOINT_INDEX["head"])
    assert head.stop - head.start > 2 * (geo.joint_vertices(0).stop - geo.joint_vertices(0).start)
    # Each tube's rings are centred on its parent and child joints, normals ⟂ the bone.
    sections = CONFIG.tube_sections
    tubes = positions[geo.tube_offset:].reshape(-1, 2, sections, 3)
    tube_normals = normals[geo.tube_offset:].reshape(-1, 2, sections, 3)
    np.testing.assert_allclose(tubes[:, 0].mean(axis=1), pose[geometry.BONE_PARENTS], atol=1e-5)
    np.testing.assert_allclose(tubes[:, 1].mean(axis=1), pose[geometry.BONE_CHILDREN], atol=1e-5)
    axis = pose[geometry.BONE_CHILDREN] - pose[geometry.BONE_PARENTS]
    assert np.abs(np.einsum("bsk,bk->bs", tube_normals[:, 0], axis)).max() < 1e-5
    # Outward winding: each face's normal agrees with its vertices' normals.
    tri = positions[geo.faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nonzero = np.linalg.norm(face_n, axis=1) > 1e-12
    assert (np.einsum("fk,fk->f", face_n, normals[geo.faces].mean(axis=1))[nonzero] > 0).all()


def test_vertex_colours_follow_the_side_of_each_joint():
    geo = geometry.SkeletonGeometry(CONFIG)
    left = geometry.to_linear(CONFIG.left_color)
    right = geometry.to_linear(CONFIG.right_color)
    centre = geometry.to_linear(CONFIG.centre_color)
    for j, name in enumerate(JOINT_NAMES):
        expected = left if name.startswith("left_") else right if name.startswith("right_") else centre
        np.testing.assert_allclose(geo.albedo[geo.joint_vertices(j)], np.broadcast_to(expected, (
            geo.joint_vertices(j).stop - geo.joint_vertices(j).start, 3)), atol=1e-6)
    # The bone into the left elbow is left-coloured.
    k = int(np.flatnonzero(geometry.BONE_CHILDREN == JOINT_INDEX["left_elbow"])[0])
    np.testing.assert_allclose(geo.albedo[geo.tube_offset + k * 2 * CONFIG.tube_sections], left, atol=1e-6)


def test_camera_is_zero_phase_and_frames_the_body():
    joints = synthetic_walk(frames=100, speed=1.0)
    camera = geometry.follow_camera(joints, SIZE, FPS, CONFIG)
    # Zero-phase smoothing with point-reflected ends: a straight walk at constant speed keeps
    # the root exactly under the target, first and last frames included (no lag).
    lag = np.abs(joints[:, 0, [0, 2]] - camera.target[:, [0, 2]]).max()
    assert lag < 1e-6
    # The eye keeps one offset from the target (fixed orientation and distance).
    offsets = camera.eye - camera.target
    np.testing.assert_allclose(offsets, np.broadcast_to(offsets[0], offsets.shape), atol=1e-9)
    assert camera.distance >= CONFIG.min_distance
    for t in range(len(joints)):
        px = geometry.project_points(joints[t], camera, t, SIZE)
        assert (px >= 0).all() and (px[:, 0] < SIZE[0]).all() and (px[:, 1] < SIZE[1]).all()


def test_floor_is_fixed_to_the_world_and_its_depth_matches_the_camera():
    joints = synthetic_walk(frames=20)
    camera = geometry.follow_camera(joints, SIZE, FPS, CONFIG)
    floor = geometry.FloorImage(camera, 0.0, SIZE, CONFIG)
    eye = camera.eye[0]
    tile = CONFIG.tile_size
    base = floor.dark_fraction(eye).copy()
    sharp = (floor._x_gain > 1.0 / (0.1 * geometry.FIXED)) & (floor._z_gain > 1.0 / (0.1 * geometry.FIXED))
    sharp &= np.isfinite(floor.depth)
    assert sharp.sum() > 1000
    # Moving the eye by one tile swaps dark and light; by two tiles, nothing changes.
    shifted = floor.dark_fraction(eye + np.array([tile, 0.0, 0.0])).copy()
    np.testing.assert_allclose(shifted[sharp], 1.0 - base[sharp], atol=1e-3)
    again = floor.dark_fraction(eye + np.array([2 * tile, 0.0, 2 * tile]))
    np.testing.assert_allclose(again, base, atol=1e-3)
    # A ground point projects to a pixel whose floor depth is that point's camera depth,
    # and whose checker colour is the tile parity at that point.
    # The centre of a tile near the character.
    point = np.floor(camera.target[0] / tile) * tile + tile * np.array([1.5, 0.0, -1.5])
    point[1] = 0.0
    col, row = geometry.project_points(point[None], camera, 0, SIZE)[0]
    r, c = int(row), int(col)
    depth = -((point - camera.eye[0]) @ camera.rotation[:, 2])
    assert floor.depth[r, c] == pytest.approx(depth, rel=0.02)
    parity = (np.floor(point[0] / tile) + np.floor(point[2] / tile)) % 2
    assert base[r, c] == pytest.approx(parity, abs=0.05)
    assert not np.isfinite(floor.depth[0]).all()  # the top row looks above the horizon


# --- rendering ------------------------------------------------------------------------

def test_left_and_right_limbs_have_distinct_colours(walk):
    frame = render_frames(walk, size=SIZE, frame_indices=[20])[0]
    camera = geometry.follow_camera(walk, SIZE, FPS, CONFIG)
    px = np.round(geometry.project_points(walk[20], camera, 20, SIZE)).astype(int)

    def colour(name: str) -> np.ndarray:
        c, r = px[JOINT_INDEX[name]]
        return frame[r - 1: r + 2, c - 1: c + 2].reshape(-1, 3).astype(int).mean(axis=0)

    for name in ("left_knee", "left_hip", "left_shoulder"):
        r, g, b = colour(name)
        assert r > b + 50, (name, r, g, b)
    for name in ("right_knee", "right_hip", "right_shoulder"):
        r, g, b = colour(name)
        assert b > r + 50, (name, r, g, b)
    r, g, b = colour("spine2")
    assert max(r, g, b) - min(r, g, b) < 40 and max(r, g, b) < 150
    # Whole-frame histogram: both limb colours are present in quantity.
    warm = ((frame[..., 0].astype(int) - frame[..., 2]) > 60).sum()
    cool = ((frame[..., 2].astype(int) - frame[..., 0]) > 60).sum()
    assert warm > 100 and cool > 100


def test_camera_follows_the_root_over_five_metres():
    joints = synthetic_walk(frames=110, speed=1.0, turn_rate=0.3)
    travelled = np.linalg.norm(joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]])
    assert travelled > 4.5
    length = np.sum(np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=1))
    assert length >= 5.0
    frames = render_frames(joints, size=SIZE, frame_indices=[0, 55, 109], trail=False)
    centres = []
    for frame in frames:
        rows, cols = np.nonzero(_saturation_mask(frame))
        assert len(rows) > 200
        centres.append((cols.mean(), rows.mean()))
    centres = np.array(centres)
    assert (np.abs(centres[:, 0] - SIZE[0] / 2) < 0.15 * SIZE[0]).all(), centres
    assert (np.abs(centres[:, 1] - SIZE[1] / 2) < 0.2 * SIZE[1]).all(), centres
    # The floor under the character changes (it moved through the world).
    assert np.abs(frames[0].astype(int) - frames[2].astype(int)).mean() > 5


def test_body_below_the_ground_is_hidden(walk):
    sunk = walk.copy()
    sunk[..., 1] -= 2.5
    config = RenderConfig(floor_height=0.0)
    visible = render_frames(walk, size=SIZE, frame_indices=[5], config=config)[0]
    hidden = render_frames(sunk, size=SIZE, frame_indices=[5], config=config)[0]
    assert _saturation_mask(visible).sum() > 200
    assert _saturation_mask(hidden).sum() == 0


def test_render_is_deterministic_and_works_from_worker_threads(walk):
    reference = render_frames(walk[:6], size=SIZE)
    results: dict[int, np.ndarray] = {}
    errors: list[BaseException] = []

    def work(key: int) -> None:
        try:
            results[key] = render_frames(walk[:6], size=SIZE)
        except BaseException as error:  # noqa: BLE001 - reported by the assertion below
            errors.append(error)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert not errors, errors
    assert set(results) == {0, 1}
    for frames in results.values():
        assert frames.shape == reference.shape == (6, SIZE[1], SIZE[0], 3)
        assert np.abs(frames.astype(int) - reference).max() <= 1


def _read_video(path: Path) -> tuple[dict, list[np.ndarray]]:
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(meta["size"][1], meta["size"][0], 3) for f in reader]
    return meta, frames


def test_video_is_browser_playable_h264_with_every_frame(walk, tmp_path):
    path = render_video(walk, tmp_path / "sub" / "walk.mp4", size=SIZE, title="walk")
    assert path == tmp_path / "sub" / "walk.mp4" and path.is_file()
    assert not list(path.parent.glob("*.partial*"))
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == len(walk)
    assert seconds == pytest.approx(len(walk) / FPS, abs=0.06)
    meta, decoded = _read_video(path)
    assert "h264" in meta["codec"]
    assert meta["pix_fmt"].startswith("yuv420p")
    assert tuple(meta["size"]) == SIZE
    assert meta["fps"] == pytest.approx(FPS)
    assert len(decoded) == len(walk)
    data = path.read_bytes()
    assert data.find(b"moov") < data.find(b"mdat")  # faststart: playable while downloading
    # The decoded video shows the rendered frames (up to compression error).
    rendered = render_frames(walk, size=SIZE, title="walk", frame_indices=[0, 30])
    for k, t in enumerate((0, 30)):
        assert np.abs(decoded[t].astype(int) - rendered[k]).mean() < 4.0


def test_side_by_side_has_one_panel_per_motion_and_the_longest_length(walk, tmp_path):
    short = walk[:25]
    turning = synthetic_walk(frames=len(walk), turn_rate=0.8)
    path = render_side_by_side([short, walk, turning], ["a", "b", "c"], tmp_path / "cmp.mp4",
                               size=(160, 128), trail=False)
    meta, decoded = _read_video(path)
    assert tuple(meta["size"]) == (3 * 160, 128)
    assert len(decoded) == len(walk)
    # The short motion holds its last pose: its panel stops changing after frame 24.
    first = [f[:, :160].astype(int) for f in decoded]
    assert np.abs(first[-1] - first[30]).mean() < 1.0
    assert np.abs(decoded[-1][:, 160:320].astype(int) - decoded[30][:, 160:320]).mean() > 1.0


def test_filmstrip_png_size_and_content(walk, tmp_path):
    path = filmstrip_png(walk, tmp_path / "strip.png", n=5, size=(96, 128))
    image = np.asarray(Image.open(path).convert("RGB"))
    assert image.shape == (128, 5 * 96, 3)
    for k in range(5):
        assert _saturation_mask(image[:, k * 96: (k + 1) * 96]).sum() > 20
    short = filmstrip_png(walk[:3], tmp_path / "short.png", n=8, size=(96, 128))
    assert Image.open(short).size == (3 * 96, 128)
    single = filmstrip_png(walk[:1], tmp_path / "single.png", n=8, size=(96, 128))
    assert Image.open(single).size == (96, 128)


def test_stick_figure_strip_draws_both_sides_without_opengl(walk, tmp_path):
    path = tmp_path / "sticks.png"
    code = (
        "import sys, numpy as np\n"
        "from smoogpt.render import stick_figure_strip, synthetic_walk\n"
        "w = synthetic_walk(30)\n"
        f"stick_figure_strip([('original', w), ('shifted', w + 0.1)], {str(path)!r}, n=4,\n"
        "                   views=('side', 'perspective'))\n"
        "assert 'OpenGL' not in sys.modules and 'pyrender' not in sys.modules\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=REPO, timeout=120)
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    # 4 columns of 1.5 x 2 inch tiles at 100 dpi, 4 rows (2 motions × 2 views), trimmed margins.
    assert 450 <= image.shape[1] <= 650 and 550 <= image.shape[0] <= 850

    def count(color) -> int:
        target = np.round(np.asarray(color) * 255)
        return int((np.abs(image - target).max(axis=-1) < 12).sum())

    assert count(CONFIG.left_color) > 200 and count(CONFIG.right_color) > 200
    assert count(CONFIG.shadow_color) > 50  # ground lines


def test_render_reference_clip(humanml3d_reference, tmp_path):
    joints = humanml3d_reference["joints"]
    path = filmstrip_png(joints, tmp_path / "ref.png", n=3, size=(96, 128))
    image = np.asarray(Image.open(path).convert("RGB"))
    assert image.shape == (128, 3 * 96, 3)
    assert _saturation_mask(image).sum() > 60


# --- CLI ------------------------------------------------------------------------------

def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    commands = parser.add_subparsers(dest="command", required=True)
    train = commands.add_parser("train").add_subparsers(dest="component")
    bench = commands.add_parser("bench").add_subparsers(dest="component")
    render_commands.register(commands, train, bench)
    return parser


def test_cli_render_joints_file_with_filmstrip(walk, tmp_path, capsys):
    source = tmp_path / "walk.npy"
    np.save(source, walk[:12].astype(np.float32))
    args = _parser().parse_args(["render", str(source), "--out", str(tmp_path / "walk.mp4"),
                                 "--filmstrip", str(tmp_path / "walk.png"), "--size", "160x128", "--no-trail"])
    assert args.size == (160, 128) and args.trail is False
    assert args.func(args) == 0
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "walk.mp4"))[0] == 12
    assert Image.open(tmp_path / "walk.png").size[1] == 320
    assert "walk.mp4" in capsys.readouterr().out


def test_cli_loader_reads_features_and_rejects_bad_files(humanml3d_reference, tmp_path):
    features = tmp_path / "features.npy"
    np.save(features, humanml3d_reference["features"])
    joints = render_commands.load_joints_file(features)
    assert joints.shape == (len(humanml3d_reference["features"]), NUM_JOINTS, 3)
    from smoogpt.motion.representation import joints_from_features

    np.testing.assert_array_equal(joints, joints_from_features(humanml3d_reference["features"]))
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((5, 7)))
    with pytest.raises(MotionFileError, match="expected"):
        render_commands.load_joints_file(bad)
    with pytest.raises(MotionFileError, match="no such file"):
        render_commands.load_joints_file(tmp_path / "missing.npy")
    text = tmp_path / "motion.txt"
    text.write_text("1 2 3")
    with pytest.raises(MotionFileError, match="not a motion file: expected a .bvh"):
        render_commands.load_joints_file(text)
    with pytest.raises(SystemExit):
        _parser().parse_args(["render", str(bad), "--out", "x.mp4", "--size", "640by480"])


def test_cli_bench_render_writes_json(tmp_path, capsys):
    out = tmp_path / "bench" / "render.json"
    args = _parser().parse_args(["bench", "render", "--json", str(out), "--seconds", "0.5",
                                 "--size", "160x128", "--repeats", "1"])
    assert args.func(args) == 0
    result = json.loads(out.read_text())
    assert result["frames"] == round(0.5 * FPS)
    assert result["size"] == [160, 128]
    assert result["platform"] in ("egl", "osmesa")
    assert result["render_fps"] > 0 and result["render_encode_fps"] > 0
    assert "fps" in capsys.readouterr().out


def test_renderers_are_kept_and_remade_when_more_sizes_are_asked_than_kept(walk):
    """The render thread keeps one renderer per size; beyond its limit it deletes them all
    (pyrender's EGL deletion ends the shared display) and later calls still render."""
    from smoogpt.render.skeleton_video import _render_thread

    reference = render_frames(walk[:2], size=SIZE)
    for k in range(_render_thread.MAX_RENDERERS + 1):
        render_frames(walk[:1], size=(64 + 16 * k, 64))
    assert len(_render_thread._renderers) <= _render_thread.MAX_RENDERERS
    np.testing.assert_array_equal(render_frames(walk[:2], size=SIZE), reference)


@pytest.mark.skipif(not hasattr(os, "setpriority"), reason="per-thread niceness is a Linux/Unix facility")
def test_render_thread_runs_below_the_request_threads(walk):
    """The render thread (and so the llvmpipe threads and ffmpeg it starts) is niced, so the
    short stages of other requests get the cores first while a video renders."""
    from smoogpt.render import skeleton_video
    from smoogpt.render.skeleton_video import RenderConfig as Config, _render_thread

    render_frames(walk[:1], size=SIZE)
    niceness = _render_thread.run(SIZE, Config(),
                                  lambda renderer: os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))
    here = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    assert niceness == min(19, here + skeleton_video.RENDER_NICENESS) and niceness > here


def test_box_clipped_render_equals_the_whole_frame_render(walk):
    """With EGL only the pixels a frame's vertices can cover are cleared, resolved and read
    back; the frames must equal the whole-frame render (the earlier path), body below the
    ground and trail included."""
    from smoogpt.render import ensure_platform, skeleton_video

    if ensure_platform() != "egl":
        pytest.skip("box clipping is EGL's (OSMesa reads its whole window buffer)")
    sunk = walk.copy()
    sunk[:, :, 1] -= 0.3   # the feet below the ground: the depth test against the floor matters
    panels = skeleton_video._make_panels([walk, sunk], None, SIZE, FPS, True, CONFIG, shared_distance=False)

    def both_ways(renderer) -> dict:
        out, areas = {True: [], False: []}, []
        try:
            for clip in (True, False):
                renderer.clip_to_box = clip
                for panel in panels:
                    for t in (0, 20, len(walk) - 1):
                        out[clip].append(renderer.render(panel, t, panel.floor.image(panel.camera.eye[t])).copy())
                        top, bottom, left, right = renderer._box
                        areas.append((bottom - top) * (right - left))
        finally:
            renderer.clip_to_box = True
        return out, areas

    frames, areas = skeleton_video._render_thread.run(SIZE, CONFIG, both_ways)
    assert min(areas[: len(areas) // 2]) < 0.5 * SIZE[0] * SIZE[1]   # the box really is smaller
    for clipped, whole in zip(frames[True], frames[False]):
        assert np.abs(clipped.astype(int) - whole).max() <= 1
    assert _saturation_mask(frames[True][0]).sum() > 100   # the skeleton is there


def test_render_processes_write_the_same_video_in_joined_segments(tmp_path):
    """Two render processes draw the two halves of a clip at once; the joined file is one
    browser-playable H.264 video with every frame, showing what the in-process renderer draws."""
    from smoogpt.render import skeleton_video
    from smoogpt.render.workers import MIN_SEGMENT_FRAMES, RenderWorkers

    motion = synthetic_walk(frames=2 * MIN_SEGMENT_FRAMES + 5, turn_rate=0.4)
    workers = RenderWorkers(processes=2)
    assert workers.segments(len(motion)) == [(0, 42), (42, 85)]
    assert workers.segments(MIN_SEGMENT_FRAMES + 5) == [(0, MIN_SEGMENT_FRAMES + 5)]
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the video's folder would be")
    try:
        workers.install()
        path = render_video(motion, tmp_path / "joined.mp4", size=SIZE, title="walk")
        assert skeleton_video._video_pool is workers
        # A failure inside a render process reaches the caller, and the processes keep serving.
        with pytest.raises(OSError):
            render_video(motion[:10], blocker / "x.mp4", size=SIZE)
        assert render_video(motion[:10], tmp_path / "after.mp4", size=SIZE).is_file()
    finally:
        workers.close()
    assert skeleton_video._video_pool is None
    blocker.unlink()
    (tmp_path / "after.mp4").unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["joined.mp4"]   # no segment left behind
    meta, decoded = _read_video(path)
    assert "h264" in meta["codec"] and meta["pix_fmt"].startswith("yuv420p")
    assert meta["fps"] == pytest.approx(FPS)
    assert len(decoded) == len(motion)
    data = path.read_bytes()
    assert data.find(b"moov") < data.find(b"mdat")
    here = render_frames(motion, size=SIZE, title="walk")
    for t in (0, 41, 42, len(motion) - 1):   # both sides of the join
        assert np.abs(decoded[t].astype(int) - here[t]).mean() < 4.0
    # Frames from the wrong half would differ far more than compression does.
    assert np.abs(decoded[42].astype(int) - here[0]).mean() > 2 * np.abs(decoded[42].astype(int) - here[42]).mean()


def test_render_processes_draw_the_filmstrip_this_process_draws(walk, tmp_path):
    """With the render processes running (the app's set-up) the filmstrip is drawn by one of
    them, first come, first served with the videos; the PNG equals the in-process one, and a
    bad request's error reaches the caller."""
    from smoogpt.render import skeleton_video
    from smoogpt.render.filmstrip import DEFAULT_TILE, FilmstripRequest
    from smoogpt.render.workers import RenderWorkers

    here = np.asarray(Image.open(filmstrip_png(walk, tmp_path / "here.png")).convert("RGB"))
    workers = RenderWorkers(processes=1)
    served: list[object] = []
    submit = workers._submit
    workers._submit = lambda request: served.append(request) or submit(request)
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the filmstrip's folder would be")
    try:
        workers.install()
        path = filmstrip_png(walk, tmp_path / "there.png")
        with pytest.raises(InputError):
            filmstrip_png(walk, tmp_path / "there.jpg")   # refused here, before any process sees it
    finally:
        workers.close()
    assert skeleton_video._video_pool is None
    assert [type(r) for r in served] == [FilmstripRequest] and served[0].path == tmp_path / "there.png"
    there = np.asarray(Image.open(path).convert("RGB"))
    assert there.shape == here.shape == (DEFAULT_TILE[1], 8 * DEFAULT_TILE[0], 3)
    assert np.abs(there.astype(int) - here).max() <= 1
    assert _saturation_mask(there).sum() > 500   # the skeletons are there


def test_the_ground_cuts_away_what_lies_below_it(walk):
    """Legs sunk half a metre into the ground end at its surface: no limb colour lower in the
    picture than the ground under the feet (the vertex shader's clip plane), while the legs
    above the ground still show."""
    sunk = walk.copy()
    sunk[..., 1] -= 0.5
    config = RenderConfig(floor_height=0.0)
    t = 5
    image = render_frames(sunk, size=SIZE, frame_indices=[t], config=config)[0]
    camera = geometry.follow_camera(sunk, SIZE, FPS, config)
    feet = [JOINT_INDEX[n] for n in JOINT_NAMES if "ankle" in n or "foot" in n]
    on_ground = sunk[t, feet] * np.array([1.0, 0.0, 1.0])
    ground_row = geometry.project_points(on_ground, camera, t, SIZE)[:, 1].max()
    sunk_row = geometry.project_points(sunk[t, feet], camera, t, SIZE)[:, 1].max()
    assert sunk_row > ground_row + 15   # where the feet would show without the cut
    rows = np.flatnonzero(_saturation_mask(image).any(axis=1))
    assert len(rows) and rows.max() <= ground_row + 3
