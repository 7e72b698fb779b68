"""Offscreen pyrender skeleton videos: one motion, or two to four side by side.

Each frame is ONE merged mesh: the ball-and-stick skeleton (left limbs, right limbs and
spine/head in three colours, lit per vertex in numpy by `geometry.shade_vertices`), its
flat ground shadow and the root trail. Rebuilding one merged mesh per frame ran at about
24 fps on two CPU cores, where moving dozens of scene nodes ran at 1–4 fps (see
/work/shared/NOTES.md). OpenGL only interpolates vertex colours (lean versions of pyrender's
FLAT shaders, `_LEAN_SHADERS`) and draws over a transparent background; the checker floor
(`geometry.FloorImage`, numpy) is composited underneath. Body parts below the ground are cut
away by a clip plane at the ground in the vertex shader (before: the depth buffer was read
back and compared with the floor's depth). Measured on llvmpipe: pyrender's PBR fragment
shader doubled the cost of a frame, and a floor drawn by OpenGL (half the picture) cost
about as much again.

With EGL, each frame's vertices are projected in numpy first and OpenGL clears, resolves
and reads back only that box (a scissor), colour only: the whole-frame multisample resolve
and read-back were the largest cost of a frame on llvmpipe, and a skeleton covers a
fraction of it. One pyrender mesh serves every frame; only its buffers' contents change.

Threads: all OpenGL work runs on one dedicated thread (`_RenderThread`), which keeps its
pyrender renderers alive between calls (making one costs about half a second: context,
shaders, framebuffers). EGL contexts are bound to the thread that made them, and Gradio
runs handlers in changing worker threads, so callers hand their frames to that thread and
wait; calls from several threads are served one after another. To render videos over
several cores, `workers.RenderWorkers` runs this module in separate processes
(`set_video_pool`): render_video and render_side_by_side then hand it a `VideoRequest`.

    from smoogpt.render import render_video, render_side_by_side
    render_video(joints, "walk.mp4", title="walk")             # joints (T, 22, 3), metres
    render_side_by_side([orig, recon], ["original", "recon"], "cmp.mp4")
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import tempfile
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
# x264 settings, measured on a 6-s 512x384 walk against the rendered frames (CPU of the
# ffmpeg process per frame, file, PSNR): "ultrafast" with CABAC and the deblocking filter
# put back, CRF 24: 2.2 ms, 680 kB, 38.9 dB; "superfast" CRF 22 (session 20): 3.0 ms, 468 kB,
# 38.8 dB; "veryfast" CRF 20 (before): 4.8–5.9 ms, 332 kB, 38.4 dB. The same fidelity for a
# quarter less encoder CPU in a file 1.45x larger (H.264 Main instead of High; browsers play
# both). One encoder thread: it still outpaces the renderer several times, and x264's frame
# threads cost CPU the renderer needs on two cores.
X264_CRF = 24
X264_PRESET = "ultrafast"
X264_PARAMS = "cabac=1:deblock=0,0"
X264_THREADS = 1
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


# pyrender's flat shaders, made lean for llvmpipe (which runs them on the CPU): the vertex
# shader drops pyrender's per-vertex normal matrix (a 4x4 inverse for a normal that FLAT
# mode never uses) and writes the vertex's height above the ground as a clip distance, so
# OpenGL cuts away whatever lies below the ground (feet that dip under it) exactly, with
# anti-aliased edges; before, the depth buffer was read back and compared with the floor's.
_LEAN_SHADERS = {
    "flat.vert": """#version 330 core
layout(location = 0) in vec3 position;
layout(location = COLOR_0_LOC) in vec4 color_0;
layout(location = INST_M_LOC) in mat4 inst_m;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
out vec4 color_multiplier;
void main()
{
    gl_Position = P * V * M * inst_m * vec4(position, 1.0);
    gl_ClipDistance[0] = position.y;   // the mesh is given relative to the ground (its node stands on it)
    color_multiplier = color_0;
}
""",
    "flat.frag": """#version 330 core
in vec4 color_multiplier;
out vec4 frag_color;
void main()
{
    frag_color = clamp(color_multiplier, 0.0, 1.0);
}
""",
}
_lean_shader_folder: tempfile.TemporaryDirectory | None = None


def _lean_shader_dir() -> str:
    """A folder holding `_LEAN_SHADERS` (pyrender loads shaders from files), made once per process."""
    global _lean_shader_folder
    if _lean_shader_folder is None:
        folder = tempfile.TemporaryDirectory(prefix="smoogpt_shaders_")
        for name, source in _LEAN_SHADERS.items():
            (Path(folder.name) / name).write_text(source, encoding="utf-8")
        _lean_shader_folder = folder
    return _lean_shader_folder.name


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
        # One mesh for every frame: made (and its buffers created by pyrender) on the first
        # frame, then only its buffers' contents change; a new pyrender mesh per frame cost
        # its vertex array, three buffers and their deletion each time.
        self.body_node = None
        self._primitive = None
        self._upload: tuple[np.ndarray, np.ndarray] | None = None
        self._trail_rgba = np.append(np.asarray(config.trail_color, dtype=np.float32), np.float32(1.0))
        # (top, bottom, left, right) image rows/columns that this frame's vertices can cover.
        self._box = (0, size[1], 0, size[0])
        # With EGL pyrender draws into its own framebuffer, so clearing, resolving and reading
        # back can be limited to the box (a scissor). OSMesa reads the whole window buffer,
        # where a scissor would leave the last frame's pixels outside the box.
        self.clip_to_box = os.environ.get("PYOPENGL_PLATFORM") == "egl"   # False: the whole frame, as before
        inner = self.renderer._renderer
        # The lean flat shaders (`_LEAN_SHADERS`): the ground clips what lies below it.
        inner._program_cache = pyrender.shader_program.ShaderProgramCache(shader_dir=_lean_shader_dir())
        self._box_reads = self.clip_to_box
        self._configure_viewport = inner._configure_forward_pass_viewport
        inner._configure_forward_pass_viewport = self._configure_viewport_with_scissor
        self._update_context = inner._update_context
        inner._update_context = self._update_context_and_upload
        if self._box_reads:
            inner._read_main_framebuffer = self._read_framebuffer_box

    def _update_context_and_upload(self, scene, flags) -> None:
        """pyrender's context update, then this frame's vertices and faces into the mesh's buffers."""
        from OpenGL import GL

        self._update_context(scene, flags)
        if self._upload is None:
            return
        vertices, indices = self._upload
        self._upload = None
        vertex_buffer, _, element_buffer = self._primitive._buffers   # pyrender's order: vertices, poses, faces
        GL.glBindVertexArray(self._primitive._vaid)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, vertex_buffer)
        GL.glBufferData(GL.GL_ARRAY_BUFFER, vertices.nbytes, vertices, GL.GL_STREAM_DRAW)
        GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, element_buffer)
        GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, indices.nbytes, indices, GL.GL_STREAM_DRAW)
        GL.glBindVertexArray(0)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)

    def _configure_viewport_with_scissor(self, flags) -> None:
        """pyrender's viewport set-up, then a scissor on the box: its glClear and our resolve
        touch only the pixels this frame can cover (a skeleton covers a fraction of the frame);
        and the clip plane at the ground on."""
        from OpenGL import GL

        self._configure_viewport(flags)
        GL.glEnable(GL.GL_CLIP_DISTANCE0)
        if self._box_reads:
            top, bottom, left, right = self._box
            GL.glEnable(GL.GL_SCISSOR_TEST)
            GL.glScissor(left, self.size[1] - bottom, right - left, bottom - top)

    def _screen_box(self, positions: np.ndarray, camera: CameraPath, t: int) -> tuple[int, int, int, int]:
        """(top, bottom, left, right) pixel box holding every vertex's projection, padded for
        MSAA edges; the whole frame when a vertex lies near or behind the camera."""
        width, height = self.size
        pose = camera.pose(t)
        local = (positions - pose[:3, 3].astype(np.float32)) @ pose[:3, :3].astype(np.float32)
        depth = -local[:, 2]
        if len(depth) == 0 or depth.min() <= 2.0 * self.config.znear:
            return 0, height, 0, width
        f = (height / 2.0) / math.tan(camera.yfov / 2.0)
        cols = local[:, 0] / depth
        rows = local[:, 1] / depth
        pad = 2
        left = max(0, int(math.floor(width / 2.0 + f * float(cols.min()))) - pad)
        right = min(width, int(math.ceil(width / 2.0 + f * float(cols.max()))) + pad)
        top = max(0, int(math.floor(height / 2.0 - f * float(rows.max()))) - pad)
        bottom = min(height, int(math.ceil(height / 2.0 - f * float(rows.min()))) + pad)
        if right <= left or bottom <= top:   # entirely outside the view: draw an empty 1-pixel box
            return 0, 1, 0, 1
        return top, bottom, left, right

    def _read_framebuffer_box(self, scene, flags) -> tuple[np.ndarray, None]:
        """pyrender's read-back of the multisampled framebuffer, limited to `self._box` and to
        colour (pyrender resolves, reads and linearises every pixel's colour and depth, the
        largest cost of a frame on llvmpipe; the ground's clip plane made the depth unneeded).

        Returns:
            the box's (h, w, 4) uint8 premultiplied colour, top row first (alpha: coverage),
            and None where pyrender returns the depth.
        """
        from OpenGL import GL

        inner = self.renderer._renderer
        height = inner._main_fb_dims[1]
        top, bottom, left, right = self._box
        x0, y0, x1, y1 = left, height - bottom, right, height - top
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, inner._main_fb_ms)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, inner._main_fb)
        GL.glBlitFramebuffer(x0, y0, x1, y1, x0, y0, x1, y1, GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, inner._main_fb)
        raw = GL.glReadPixels(x0, y0, x1 - x0, y1 - y0, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE)
        return np.frombuffer(raw, dtype=np.uint8).reshape((bottom - top, right - left, 4))[::-1], None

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
        all_positions = np.concatenate(parts_pos)
        self._box = (self._screen_box(all_positions, panel.camera, t) if self.clip_to_box
                     else (0, self.size[1], 0, self.size[0]))
        # OpenGL sees the world with the ground at y = 0 (vertices and camera lowered by its
        # height): the lean vertex shader's clip distance is then a vertex's own y, so what
        # lies below the ground is cut away.
        all_positions[:, 1] -= np.float32(panel.ground)
        indices = np.concatenate(parts_faces)
        if self._primitive is None:
            self._primitive = pr.Primitive(positions=all_positions, color_0=np.concatenate(parts_col),
                                           indices=indices, material=self.material)
            self.body_node = self.scene.add(pr.Mesh([self._primitive]))
        else:
            # The mesh stays in the scene; its buffers get this frame's vertices (uploaded by
            # `_update_context_and_upload` inside the render call, where the context is current).
            vertices = np.empty((len(all_positions), 7), dtype=np.float32)   # pyrender's layout: xyz, rgba
            vertices[:, :3] = all_positions
            np.concatenate(parts_col, out=vertices[:, 3:])
            self._upload = (vertices, indices)
            self._primitive._positions = all_positions
            self._primitive._indices = indices        # pyrender draws indices.size of them
        camera_pose = panel.camera.pose(t)
        camera_pose[1, 3] -= panel.ground
        self.scene.set_pose(self.camera_node, camera_pose)
        rgba, depth = self.renderer.render(self.scene, flags=pr.RenderFlags.RGBA | pr.RenderFlags.FLAT)
        top, bottom, left, right = self._box
        _composite(rgba, depth, floor_rgb[top:bottom, left:right])
        return floor_rgb

    def close(self) -> None:
        self.renderer.delete()


def _composite(rgba: np.ndarray, depth: np.ndarray | None, out: np.ndarray) -> np.ndarray:
    """Premultiplied OpenGL colour over the floor image `out` (a view, blended in place).

    `rgba` is (H, W, 4) from a framebuffer with 4x MSAA (EGL), whose alpha is the
    coverage (`depth` None); with OSMesa pyrender draws into the window buffer, without
    MSAA or alpha, (H, W, 3), so coverage comes from its depth buffer (> 0 where drawn: hard
    edges). Nothing below the ground reaches here (the vertex shader clips it). Only the
    bounding box of what OpenGL drew is blended, in integers: out·(255 − a)/255 + colour,
    rounded.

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
        keep = np.uint16(255) - coverage[box].astype(np.uint16)
        blended = out[box].astype(np.uint16)
        blended *= keep[..., None]
        blended += np.uint16(127)
        # x // 255 for x < 2**16, exactly: (x + 1 + (x >> 8)) >> 8
        blended += (blended >> np.uint16(8)) + np.uint16(1)
        blended >>= np.uint16(8)
        blended += rgba[box][..., :3]
        np.minimum(blended, np.uint16(255), out=blended)
        out[box] = blended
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
        output_params=["-crf", str(X264_CRF), "-preset", X264_PRESET, "-x264-params", X264_PARAMS,
                       "-threads", str(X264_THREADS),
                       "-movflags", "+faststart"],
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


# Set by `workers.RenderWorkers.install()`: videos are then rendered by its processes.
_video_pool = None


def set_video_pool(pool) -> None:
    """Route render_video / render_side_by_side to `pool.write_video(request)` (None: render here)."""
    global _video_pool
    _video_pool = pool


@dataclass(frozen=True)
class VideoRequest:
    """A validated video to write: what a render process needs to draw frames [start, stop)."""

    motions: tuple            # of (T_i, NUM_JOINTS, 3) float64 arrays
    labels: tuple | None
    path: Path
    size: tuple[int, int]     # one panel
    fps: float
    trail: bool
    title: str | None
    config: RenderConfig
    shared_distance: bool
    start: int = 0
    stop: int | None = None   # None: to the end

    @property
    def frames(self) -> int:
        return max(len(m) for m in self.motions)


def write_video_request(request: VideoRequest) -> Path:
    """Render and encode the request's frames into its path (here, on the render thread)."""
    panels = _make_panels(list(request.motions), None if request.labels is None else list(request.labels),
                          request.size, request.fps, request.trail, request.config, request.shared_distance)
    stop = request.frames if request.stop is None else request.stop
    return _write_video(panels, request.path, request.size, request.fps, request.title, request.config,
                        range(request.start, stop))


def _dispatch(request: VideoRequest) -> Path:
    if _video_pool is not None:
        return _video_pool.write_video(request)
    return write_video_request(request)


def _write_video(panels: list[_Panel], path: Path, size: tuple[int, int], fps: float, title: str | None,
                 config: RenderConfig, indices: range | None = None) -> Path:
    indices = range(max(p.frames for p in panels)) if indices is None else indices
    full_size = (size[0] * len(panels), size[1])
    title_patch = _title_patch(title, size, config)
    start = time.perf_counter()

    def render_and_encode(renderer: _FrameRenderer) -> None:
        # ffmpeg encodes in its own process while the next frames render.
        with _mp4_writer(path, full_size, fps) as writer:
            for frame in _frames(renderer, panels, indices, title_patch):
                writer.send(frame)

    _render_thread.run(size, config, render_and_encode)
    logger.debug("wrote %s: %d frames at %dx%d in %.2f s", path, len(indices), full_size[0], full_size[1],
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
    return _dispatch(VideoRequest((joints,), None, path, size, fps, trail, title, config, shared_distance=False))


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
    return _dispatch(VideoRequest(tuple(checked), tuple(str(label) for label in labels), path, size, fps, trail,
                                  title, config, shared_distance=True))
