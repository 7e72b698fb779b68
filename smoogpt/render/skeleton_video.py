"""Offscreen pyrender skeleton videos: one motion, or two to four side by side.

Each frame is ONE merged mesh: the ball-and-stick skeleton (left limbs, right limbs and
spine/head in three colours, lit per vertex in numpy by `geometry.shade_vertices`), its
flat ground shadow and the root trail. Rebuilding one merged mesh per frame ran at about
24 fps on two CPU cores, where moving dozens of scene nodes ran at 1–4 fps (see
/work/shared/NOTES.md). OpenGL only interpolates vertex colours (pyrender's FLAT mode) and
draws over a transparent background; the checker floor (`geometry.FloorImage`, numpy) is
composited underneath using OpenGL's depth, so body parts below the ground stay hidden.
Measured on llvmpipe: pyrender's PBR fragment shader doubled the cost of a frame, and a
floor drawn by OpenGL (half the picture) cost about as much again.

Threads: all OpenGL work runs on one dedicated thread (`_RenderThread`), which keeps its
pyrender renderers alive between calls (making one costs about half a second: context,
shaders, framebuffers). EGL contexts are bound to the thread that made them, and Gradio
runs handlers in changing worker threads, so callers hand their frames to that thread and
wait; calls from several threads are served one after another.

    from smoogpt.render import render_video, render_side_by_side
    render_video(joints, "walk.mp4", title="walk")             # joints (T, 22, 3), metres
    render_side_by_side([orig, recon], ["original", "recon"], "cmp.mp4")
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smoogpt.errors import InputError
from smoogpt.render import geometry
from smoogpt.render.geometry import CameraPath, RenderConfig
from smoogpt.render.gl_platform import GL_LOCK, ensure_platform
from smoogpt.render.text import stamp, text_patch
from smoogpt.skeleton import FPS

logger = logging.getLogger(__name__)

DEFAULT_SIZE = (640, 480)
VIDEO_MACRO_BLOCK = 16
MAX_PANELS = 4
# x264 constant-rate factor: flat-shaded renders stay crisp at 20 and files stay small.
X264_CRF = 20
X264_PRESET = "veryfast"  # leaves CPU for the renderer, which runs at the same time
# Lifts above the ground so the shadow and trail do not z-fight with each other (metres).
TRAIL_LIFT = 0.004
SHADOW_LIFT = 0.008
# The render thread (and the llvmpipe threads and ffmpeg it starts, which inherit it) runs at
# this niceness, so the short stages of other requests (and a browser on the same machine)
# get the cores first while a video renders. 0 leaves the priority alone.
RENDER_NICENESS = int(os.environ.get("SMOOGPT_RENDER_NICENESS", "10"))


@dataclass
class _Panel:
    """Everything needed to render one motion's frames (built once per call)."""

    joints: np.ndarray            # (T, J, 3)
    camera: CameraPath
    ground: float
    light_dir: np.ndarray         # (3,) unit vector towards the key light
    floor: geometry.FloorImage
    trail_positions: np.ndarray | None
    trail_one_side: np.ndarray | None
    label: np.ndarray | None      # RGBA patch

    @property
    def frames(self) -> int:
        return len(self.joints)


def _check_fps(fps: object) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not (1 <= float(fps) <= 120):
        raise InputError(f"fps must be a number between 1 and 120; got {fps!r}")
    return float(fps)


def _light_direction(camera: CameraPath) -> np.ndarray:
    """Towards a key light high above, behind the camera's left shoulder (fixed for the clip)."""
    right, back = camera.rotation[:, 0], camera.rotation[:, 2]
    back_h = back * np.array([1.0, 0.0, 1.0])
    source = -0.45 * right + 0.7 * back_h / max(np.linalg.norm(back_h), 1e-9) + np.array([0.0, 1.0, 0.0])
    return source / np.linalg.norm(source)


def _make_panels(motions: Sequence[np.ndarray], labels: Sequence[str] | None, size: tuple[int, int], fps: float,
                 trail: bool, config: RenderConfig, shared_distance: bool) -> list[_Panel]:
    cameras = [geometry.follow_camera(j, size, fps, config) for j in motions]
    if shared_distance and len(cameras) > 1:
        # Equal distances keep the characters at the same scale, so panels compare fairly.
        distance = max(c.distance for c in cameras)
        cameras = [geometry.follow_camera(j, size, fps, config, distance=distance) for j in motions]
    panels = []
    for index, (joints, camera) in enumerate(zip(motions, cameras)):
        ground = geometry.floor_height(joints, config)
        trail_positions = trail_one_side = None
        if trail and len(joints) > 1:
            trail_positions, trail_one_side = geometry.trail_ribbon(joints[:, 0, [0, 2]], ground + TRAIL_LIFT, config)
        label = None
        if labels is not None:
            label = text_patch(str(labels[index]), height_px=max(12, size[1] // 26), color=config.text_color)
        floor = geometry.FloorImage(camera, ground, size, config)
        panels.append(_Panel(joints, camera, ground, _light_direction(camera), floor, trail_positions,
                             trail_one_side, label))
    return panels


class _FrameRenderer:
    """A pyrender renderer and scene living in the calling thread."""

    def __init__(self, size: tuple[int, int], config: RenderConfig):
        import pyrender  # imported here: ensure_platform() must run first

        self._pyrender = pyrender
        self.size = size
        self.config = config
        self.geometry = geometry.SkeletonGeometry(config)
        self.renderer = pyrender.OffscreenRenderer(size[0], size[1])
        # Transparent black background: the resolved MSAA colour is then premultiplied by coverage.
        self.scene = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 0.0], ambient_light=[0.0, 0.0, 0.0])
        self.material = pyrender.MetallicRoughnessMaterial(baseColorFactor=[1.0, 1.0, 1.0, 1.0])
        camera = pyrender.PerspectiveCamera(yfov=math.radians(config.yfov_deg), aspectRatio=size[0] / size[1],
                                            znear=config.znear, zfar=config.zfar)
        self.camera_node = self.scene.add(camera)
        self.body_node = None
        self._trail_rgba = np.append(np.asarray(config.trail_color, dtype=np.float32), np.float32(1.0))
        if os.environ.get("PYOPENGL_PLATFORM") == "egl":
            self.renderer._renderer._read_main_framebuffer = self._read_framebuffer_box

    def _read_framebuffer_box(self, scene, flags) -> tuple[np.ndarray, np.ndarray]:
        """pyrender's read-back of the multisampled framebuffer, reading depth only inside the
        box that was drawn (the skeleton covers a small part of the frame; pyrender reads and
        linearises the depth of every pixel, the largest cost of a frame on llvmpipe).

        Returns:
            (H, W, 4) uint8 colour, top row first, and (H, W) float32 linear depth in metres,
            0 where nothing was drawn (pyrender's conventions).
        """
        from OpenGL import GL

        inner = self.renderer._renderer
        width, height = inner._main_fb_dims
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, inner._main_fb_ms)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, inner._main_fb)
        GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR)
        GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_DEPTH_BUFFER_BIT, GL.GL_NEAREST)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, inner._main_fb)
        raw = GL.glReadPixels(0, 0, width, height, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE)
        color = np.frombuffer(raw, dtype=np.uint8).reshape(height, width, 4)[::-1]
        depth = np.zeros((height, width), dtype=np.float32)
        drawn = color[..., 3]
        rows = np.flatnonzero(drawn.any(axis=1))
        if len(rows):
            top, bottom = int(rows[0]), int(rows[-1]) + 1
            cols = np.flatnonzero(drawn[top:bottom].any(axis=0))
            left, right = int(cols[0]), int(cols[-1]) + 1
            raw = GL.glReadPixels(left, height - bottom, right - left, bottom - top, GL.GL_DEPTH_COMPONENT,
                                  GL.GL_FLOAT)
            window = np.frombuffer(raw, dtype=np.float32).reshape(bottom - top, right - left)[::-1]
            near, far = scene.main_camera_node.camera.znear, scene.main_camera_node.camera.zfar
            ndc = 2.0 * window - 1.0
            linear = (2.0 * near * far) / (far + near - ndc * (far - near))
            depth[top:bottom, left:right] = np.where(window < 1.0, linear, 0.0)
        return color, depth

    def render(self, panel: _Panel, t: int, floor_rgb: np.ndarray) -> np.ndarray:
        """Frame t of `panel` as (H, W, 3) uint8, over `floor_rgb` = panel.floor.image(eye[t]) (reused)."""
        pr = self._pyrender
        geo = self.geometry
        frame = panel.joints[t]
        eye = panel.camera.eye[t]
        positions, normals = geo.surface(frame)
        parts_pos = [positions, geo.shadow(frame, panel.ground + SHADOW_LIFT)]
        parts_col = [geometry.shade_vertices(positions, normals, geo.albedo, eye, panel.light_dir, self.config),
                     geo.shadow_colors]
        parts_faces = [geo.faces, geo.shadow_faces + np.uint32(geo.num_vertices)]
        if panel.trail_positions is not None and t > 0:
            offset = geo.num_vertices + geo.shadow_num_vertices
            parts_pos.append(panel.trail_positions[: 4 * t])
            parts_col.append(np.broadcast_to(self._trail_rgba, (4 * t, 4)))
            parts_faces.append(geometry.trail_faces(panel.trail_one_side, t) + np.uint32(offset))
        primitive = pr.Primitive(positions=np.concatenate(parts_pos), color_0=np.concatenate(parts_col),
                                 indices=np.concatenate(parts_faces), material=self.material)
        if self.body_node is not None:
            self.scene.remove_node(self.body_node)
        self.body_node = self.scene.add(pr.Mesh([primitive]))
        self.scene.set_pose(self.camera_node, panel.camera.pose(t))
        rgba, depth = self.renderer.render(self.scene, flags=pr.RenderFlags.RGBA | pr.RenderFlags.FLAT)
        return _composite(rgba, depth, panel.floor, floor_rgb)

    def close(self) -> None:
        self.renderer.delete()


def _composite(rgba: np.ndarray, depth: np.ndarray, floor: geometry.FloorImage, out: np.ndarray) -> np.ndarray:
    """Premultiplied OpenGL colour over the floor; fragments below the ground are dropped.

    `rgba` is (H, W, 4) from a framebuffer with 4x MSAA (EGL), whose alpha is the
    coverage; with OSMesa pyrender draws into the window buffer, without MSAA or alpha,
    (H, W, 3), so coverage comes from the depth buffer instead (hard edges).
    Only the bounding box of what OpenGL drew is blended into the floor image `out`
    (H, W, 3) uint8, in place; elsewhere the floor shows as is.

    Returns:
        `out`.
    """
    if rgba.shape[-1] == 4:
        coverage = rgba[..., 3]
    else:
        coverage = np.where(depth > 0, np.uint8(255), np.uint8(0))
    rows = np.flatnonzero(coverage.any(axis=1))
    if len(rows):
        cols = np.flatnonzero(coverage[rows[0]: rows[-1] + 1].any(axis=0))
        box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        color = rgba[box][..., :3].astype(np.float32)
        alpha = coverage[box].astype(np.float32) * np.float32(1.0 / 255.0)
        below = depth[box] > floor.depth[box]   # background pixels have depth 0, so they never count
        if below.any():
            # MSAA edge pixels can carry a background depth sample (0) beside a hidden
            # fragment; they take the verdict of their neighbours.
            unknown = (depth[box] <= 0) & (alpha > 0)
            if unknown.any():
                grown = below.copy()
                grown[1:] |= below[:-1]
                grown[:-1] |= below[1:]
                grown[:, 1:] |= below[:, :-1]
                grown[:, :-1] |= below[:, 1:]
                below |= unknown & grown
            color[below] = 0.0
            alpha[below] = 0.0
        region = out[box].astype(np.float32)
        region *= (1.0 - alpha)[..., None]
        region += color
        region += 0.5
        np.minimum(region, 255.0, out=region)
        out[box] = region.astype(np.uint8)
    return out


def lower_thread_priority(niceness: int = RENDER_NICENESS) -> None:
    """Raise the calling thread's niceness by `niceness` (Linux: per thread, and inherited by the
    threads and processes it starts; a no-op where that is not available or not permitted)."""
    if niceness <= 0 or not hasattr(os, "setpriority"):
        return
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + niceness))
    except OSError:   # not permitted here: run at the normal priority
        logger.debug("could not lower the priority of thread %s", threading.current_thread().name, exc_info=True)


class _RenderThread:
    """The one thread that owns every pyrender renderer of the process, kept between calls.

    Renderers are kept per (size, config); beyond MAX_RENDERERS all are deleted at once
    (pyrender's EGL platform terminates the shared display when any renderer is deleted,
    which would break the others), then made again as needed.
    """

    MAX_RENDERERS = 6

    def __init__(self):
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="smoogpt-render",
                                        initializer=lower_thread_priority)
        self._renderers: OrderedDict[tuple, _FrameRenderer] = OrderedDict()
        self._ident: int | None = None

    def run(self, size: tuple[int, int], config: RenderConfig, job: Callable[[_FrameRenderer], object]):
        """`job(renderer)` on the render thread (inline when called from it); returns its result."""
        ensure_platform()
        if threading.get_ident() == self._ident:
            return self._call(size, config, job)
        return self._pool.submit(self._call, size, config, job).result()

    def _call(self, size, config, job):
        self._ident = threading.get_ident()
        key = (tuple(size), config)
        with GL_LOCK:
            renderer = self._renderers.get(key)
            if renderer is None:
                if len(self._renderers) >= self.MAX_RENDERERS:
                    self.close_all()
                renderer = self._renderers[key] = _FrameRenderer(size, config)
            try:
                return job(renderer)
            except BaseException:
                self.close_all()   # an OpenGL failure may leave the context unusable: start afresh next time
                raise

    def close_all(self) -> None:
        while self._renderers:
            renderer = self._renderers.popitem()[1]
            try:
                renderer.close()
            except Exception:  # the first deletion terminated the shared EGL display, and these contexts with it
                logger.debug("renderer already gone with the EGL display", exc_info=True)


_render_thread = _RenderThread()


def _floor_images(panels: list[_Panel], t: int) -> list[np.ndarray]:
    return [p.floor.image(p.camera.eye[min(t, p.frames - 1)]) for p in panels]


def _frames(renderer: _FrameRenderer, panels: list[_Panel], indices: Sequence[int],
            title: np.ndarray | None) -> Iterator[np.ndarray]:
    """Composed frames for `indices`; the floors of the next frame are drawn in a helper thread.

    The floor (numpy, which releases the GIL) only depends on the camera, so it is computed
    one frame ahead while OpenGL renders the current one; the helper never touches OpenGL.
    """
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="smoogpt-floor") as pool:
        pending = pool.submit(_floor_images, panels, indices[0])
        for k, t in enumerate(indices):
            floors = pending.result()
            if k + 1 < len(indices):
                pending = pool.submit(_floor_images, panels, indices[k + 1])
            yield _compose(renderer, panels, t, title, floors)


def _compose(renderer: _FrameRenderer, panels: list[_Panel], t: int, title: np.ndarray | None,
             floors: list[np.ndarray]) -> np.ndarray:
    """Frame t of all panels side by side (shorter motions hold their last pose)."""
    images = []
    for panel, floor_rgb in zip(panels, floors):
        image = renderer.render(panel, min(t, panel.frames - 1), floor_rgb)
        if panel.label is not None:
            stamp(image, panel.label, (image.shape[1] - panel.label.shape[1]) // 2, 8)
        images.append(image)
    if len(images) > 1:
        # A thin darker seam between panels.
        for image in images[1:]:
            image[:, :2] = (image[:, :2] * 0.75).astype(np.uint8)
    out = images[0] if len(images) == 1 else np.concatenate(images, axis=1)
    if title is not None:
        stamp(out, title, 8, out.shape[0] - title.shape[0] - 8)
    return out


def _title_patch(title: str | None, size: tuple[int, int], config: RenderConfig) -> np.ndarray | None:
    if title is None:
        return None
    return text_patch(str(title), height_px=max(12, size[1] // 24), color=config.text_color)


def render_frames(joints: np.ndarray, fps: float = FPS, size: tuple[int, int] = DEFAULT_SIZE, trail: bool = True,
                  title: str | None = None, config: RenderConfig | None = None,
                  frame_indices: Sequence[int] | None = None) -> np.ndarray:
    """Render a motion to an array of images (all held in memory; use render_video for long clips).

    Args:
        joints: (T, NUM_JOINTS, 3) joint positions, metres, Y up, at `fps`.
        size: (width, height) in pixels.
        trail: draw the root's path on the ground so far.
        title: text drawn in the bottom-left corner.
        frame_indices: render only these frames (the camera still follows the whole clip).
    Returns:
        (N, H, W, 3) uint8, N = T or len(frame_indices).
    Raises:
        InputError: bad joints, size, fps or frame indices.
    """
    config = config or RenderConfig()
    joints = geometry.validate_joints(joints)
    fps = _check_fps(fps)
    size = geometry.validate_size(size)
    indices = list(range(len(joints))) if frame_indices is None else [int(i) for i in frame_indices]
    if not indices or min(indices) < 0 or max(indices) >= len(joints):
        raise InputError(f"frame_indices must be non-empty and within 0..{len(joints) - 1}")
    panels = _make_panels([joints], None, size, fps, trail, config, shared_distance=False)
    title_patch = _title_patch(title, size, config)
    out = np.empty((len(indices), size[1], size[0], 3), dtype=np.uint8)
    start = time.perf_counter()

    def render_all(renderer: _FrameRenderer) -> None:
        for k, frame in enumerate(_frames(renderer, panels, indices, title_patch)):
            out[k] = frame

    _render_thread.run(size, config, render_all)
    logger.debug("rendered %d frames at %dx%d in %.2f s", len(indices), size[0], size[1], time.perf_counter() - start)
    return out


@contextlib.contextmanager
def _mp4_writer(path: Path, size: tuple[int, int], fps: float) -> Iterator[object]:
    """An imageio-ffmpeg frame sink writing H.264/yuv420p with faststart; the file appears only on success."""
    import imageio_ffmpeg

    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.stem + ".partial" + path.suffix)
    writer = imageio_ffmpeg.write_frames(
        str(partial), size, fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
        quality=None, macro_block_size=VIDEO_MACRO_BLOCK, ffmpeg_log_level="error",
        output_params=["-crf", str(X264_CRF), "-preset", X264_PRESET, "-movflags", "+faststart"],
    )
    writer.send(None)
    try:
        yield writer
    except BaseException:
        writer.close()
        partial.unlink(missing_ok=True)
        raise
    writer.close()
    os.replace(partial, path)


def _check_video_path(path: str | os.PathLike) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise InputError(f"video path must end in .mp4; got {str(path)!r}")
    return path


def _write_video(panels: list[_Panel], path: Path, size: tuple[int, int], fps: float, title: str | None,
                 config: RenderConfig) -> Path:
    frames = max(p.frames for p in panels)
    full_size = (size[0] * len(panels), size[1])
    title_patch = _title_patch(title, size, config)
    start = time.perf_counter()

    def render_and_encode(renderer: _FrameRenderer) -> None:
        # ffmpeg encodes in its own process while the next frames render.
        with _mp4_writer(path, full_size, fps) as writer:
            for frame in _frames(renderer, panels, range(frames), title_patch):
                writer.send(frame)

    _render_thread.run(size, config, render_and_encode)
    logger.debug("wrote %s: %d frames at %dx%d in %.2f s", path, frames, full_size[0], full_size[1],
                 time.perf_counter() - start)
    return path


def render_video(joints: np.ndarray, path: str | os.PathLike, fps: float = FPS, size: tuple[int, int] = DEFAULT_SIZE,
                 trail: bool = True, title: str | None = None, config: RenderConfig | None = None) -> Path:
    """Render a motion to an H.264 MP4 (yuv420p, faststart: plays in browsers).

    Args:
        joints: (T, NUM_JOINTS, 3) joint positions, metres, Y up, at `fps`.
        path: output file, must end in .mp4 (parent folders are created).
        size: (width, height), multiples of 16.
        trail: draw the root's path on the ground so far.
        title: text drawn in the bottom-left corner.
    Returns:
        The path written.
    Raises:
        InputError: bad joints, size, fps or path.
    """
    config = config or RenderConfig()
    joints = geometry.validate_joints(joints)
    fps = _check_fps(fps)
    size = geometry.validate_size(size, multiple=VIDEO_MACRO_BLOCK)
    path = _check_video_path(path)
    panels = _make_panels([joints], None, size, fps, trail, config, shared_distance=False)
    return _write_video(panels, path, size, fps, title, config)


def render_side_by_side(motions: Sequence[np.ndarray], labels: Sequence[str], path: str | os.PathLike,
                        fps: float = FPS, size: tuple[int, int] = DEFAULT_SIZE, trail: bool = True,
                        title: str | None = None, config: RenderConfig | None = None) -> Path:
    """Render two to four motions next to each other in one MP4, each panel labelled.

    Every panel has its own following camera at a shared distance (same scale); shorter
    motions hold their last pose until the longest ends.

    Args:
        motions: 2..MAX_PANELS arrays (T_i, NUM_JOINTS, 3).
        labels: one text per motion, drawn at the top of its panel.
        size: (width, height) of ONE panel, multiples of 16; the video is
            (len(motions)·width) × height.
    Returns:
        The path written.
    Raises:
        InputError: wrong number of motions/labels, bad joints, size, fps or path.
    """
    config = config or RenderConfig()
    if isinstance(motions, np.ndarray) or not 2 <= len(motions) <= MAX_PANELS:
        raise InputError(f"render_side_by_side needs a list of 2 to {MAX_PANELS} motions")
    if isinstance(labels, str) or len(labels) != len(motions):
        raise InputError(f"need one label per motion: {len(motions)} motions, labels {labels!r}")
    checked = [geometry.validate_joints(j, name=f"motion {i} ({labels[i]})") for i, j in enumerate(motions)]
    fps = _check_fps(fps)
    size = geometry.validate_size(size, multiple=VIDEO_MACRO_BLOCK)
    path = _check_video_path(path)
    panels = _make_panels(checked, [str(label) for label in labels], size, fps, trail, config, shared_distance=True)
    return _write_video(panels, path, size, fps, title, config)
