"""Still previews of motions: a rendered filmstrip PNG and a matplotlib stick-figure strip.

- `filmstrip_png(joints, path, n)`: n evenly spaced frames rendered with the video
  renderer (same following camera, colours, floor), tiled left to right, each stamped with
  its time; drawn by the render processes when they run (`workers`), as a `FilmstripRequest`.
- `stick_figure_strip([(label, joints), ...], path, n)`: a fast matplotlib grid (no
  OpenGL) with one row per motion and view: a side view (from the character's right,
  forward to the right, a ground line with world-fixed ticks so travel and foot sliding
  show) and/or the video's 3/4 perspective with a projected floor grid. Left limbs, right
  limbs and the spine use the video's colours. Meant for docs and reports, e.g. an
  original motion over its reconstruction.

    filmstrip_png(joints, "walk_strip.png", n=8)
    stick_figure_strip([("original", a), ("reconstruction", b)], "compare.png", n=6)
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smoogpt.errors import InputError
from smoogpt.render import geometry
from smoogpt.render.geometry import BONE_CHILDREN, BONE_PARENTS, JOINT_SIDES, RenderConfig
from smoogpt.render.text import stamp, text_patch
from smoogpt.skeleton import FPS, JOINT_INDEX

DEFAULT_TILE = (240, 320)   # (width, height): a standing person is taller than wide
MAX_STRIP_FRAMES = 32
VIEWS = ("side", "perspective")


def _check_count(n: object) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= int(n) <= MAX_STRIP_FRAMES:
        raise InputError(f"n must be an integer between 1 and {MAX_STRIP_FRAMES}; got {n!r}")
    return int(n)


def strip_indices(frames: int, n: int) -> np.ndarray:
    """n evenly spaced frame indices from the first to the last (fewer if the clip is shorter)."""
    return np.unique(np.round(np.linspace(0, frames - 1, min(n, frames))).astype(np.int64))


def _check_png_path(path: str | os.PathLike) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"image path must end in .png; got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


# zlib level of the filmstrip PNG: level 1 writes the app's 8-tile strip in about 20 ms of
# CPU against 49 ms at Pillow's default 6, in a file 1.3x larger (228 against 179 kB); the
# pixels are the same.
PNG_COMPRESS_LEVEL = 1


@dataclass(frozen=True)
class FilmstripRequest:
    """A validated filmstrip to draw: what a render process needs (see `write_filmstrip_request`)."""

    joints: np.ndarray        # (T, NUM_JOINTS, 3) float64
    path: Path
    n: int
    size: tuple[int, int]     # one tile
    fps: float
    trail: bool
    config: RenderConfig


def filmstrip_png(joints: np.ndarray, path: str | os.PathLike, n: int = 8, size: tuple[int, int] = DEFAULT_TILE,
                  fps: float = FPS, trail: bool = True, config: RenderConfig | None = None) -> Path:
    """Write a PNG of n evenly spaced rendered frames side by side.

    Drawn by the render processes where they are running (`workers.start_render_workers`,
    the app's choice: the app process keeps its cores for the short stages), else here.

    Args:
        joints: (T, NUM_JOINTS, 3) joint positions, metres, Y up, at `fps`.
        n: number of frames (min(n, T) distinct frames are shown).
        size: (width, height) of one tile.
    Returns:
        The path written; the image is (height, k·width) with k = min(n, T).
    Raises:
        InputError: bad joints, n, size or path.
    """
    from smoogpt.render import skeleton_video

    config = config or RenderConfig()
    joints = geometry.validate_joints(joints)
    n = _check_count(n)
    size = geometry.validate_size(size)
    fps = skeleton_video._check_fps(fps)
    request = FilmstripRequest(joints, _check_png_path(path), n, size, fps, bool(trail), config)
    pool = skeleton_video._video_pool
    if pool is not None:
        return pool.write_filmstrip(request)
    return write_filmstrip_request(request)


def write_filmstrip_request(request: FilmstripRequest) -> Path:
    """Render the request's tiles (on this process's render thread) and write the PNG."""
    from PIL import Image

    from smoogpt.render.skeleton_video import render_frames

    config, fps, size = request.config, request.fps, request.size
    indices = strip_indices(len(request.joints), request.n)
    tiles = render_frames(request.joints, fps=fps, size=size, trail=request.trail, config=config,
                          frame_indices=indices)
    height_px = max(11, size[1] // 22)
    for tile, index in zip(tiles, indices):
        stamp(tile, text_patch(f"{index / fps:.1f} s", height_px, config.text_color), 6, 6)
        tile[:, -1] = (tile[:, -1] * 0.8).astype(np.uint8)  # a hairline between tiles
    path = Path(request.path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate(list(tiles), axis=1)).save(path, compress_level=PNG_COMPRESS_LEVEL)
    return path


def _side_axes(joints: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal axis (the initial facing direction) and the view's depth axis for a side view."""
    forward = geometry.initial_facing(joints, fps)
    # Seen from the character's right, forward runs to the right of the picture; the
    # character's right side is nearer to the viewer.
    towards_viewer = np.cross(forward, geometry.UP)   # the character's right, for facing +Z: -X
    return forward, towards_viewer


def _draw_skeleton(ax, points: np.ndarray, depth: np.ndarray, colors: list[str], linewidth: float,
                   head_radius: float) -> None:
    """Bones, joints and a head disc of one pose in 2-D, far bones first so near limbs overlap them."""
    from matplotlib.patches import Circle

    bone_depth = 0.5 * (depth[BONE_PARENTS] + depth[BONE_CHILDREN])
    for k in np.argsort(bone_depth):
        a, b = BONE_PARENTS[k], BONE_CHILDREN[k]
        ax.plot(points[[a, b], 0], points[[a, b], 1], color=colors[JOINT_SIDES[b]], linewidth=linewidth,
                solid_capstyle="round", zorder=2)
    ax.scatter(points[:, 0], points[:, 1], s=linewidth * 3.0, c=[colors[s] for s in JOINT_SIDES], zorder=4,
               linewidths=0)
    head = points[JOINT_INDEX["head"]]
    ax.add_patch(Circle((head[0], head[1]), head_radius, color=colors[JOINT_SIDES[JOINT_INDEX["head"]]], zorder=5))


def stick_figure_strip(rows: Sequence[tuple[str, np.ndarray]], path: str | os.PathLike, n: int = 8,
                       views: Sequence[str] = ("side",), fps: float = FPS, config: RenderConfig | None = None,
                       tile_inches: tuple[float, float] = (1.5, 2.0), dpi: int = 100) -> Path:
    """Write a PNG grid of stick figures: one row per (motion, view), n frames per row.

    Args:
        rows: (label, joints) pairs, joints (T_i, NUM_JOINTS, 3); frames are chosen per
            motion, evenly from first to last.
        views: any of "side" and "perspective", in the order to draw them.
        tile_inches: size of one tile; the image is (n·w, rows·views·h) inches at `dpi`.
    Returns:
        The path written.
    Raises:
        InputError: no rows, bad labels, joints, n or views.
    """

    from matplotlib.figure import Figure

    config = config or RenderConfig()
    if isinstance(rows, np.ndarray) or len(rows) == 0:
        raise InputError("stick_figure_strip needs a list of (label, joints) pairs")
    motions = []
    for i, row in enumerate(rows):
        if not (isinstance(row, (tuple, list)) and len(row) == 2 and isinstance(row[0], str)):
            raise InputError(f"row {i} must be a (label, joints) pair")
        motions.append((row[0], geometry.validate_joints(row[1], name=f"row {i} ({row[0]})")))
    n = _check_count(n)
    views = tuple(views)
    if not views or any(v not in VIEWS for v in views):
        raise InputError(f"views must be a non-empty selection of {VIEWS}; got {views!r}")
    path = _check_png_path(path)

    colors = [_hex(config.centre_color), _hex(config.left_color), _hex(config.right_color)]
    ground_color, grid_color = _hex(config.shadow_color), _hex(config.floor_dark)
    n_rows = len(motions) * len(views)
    figure = Figure(figsize=(tile_inches[0] * n, tile_inches[1] * n_rows), dpi=dpi,
                    facecolor=_hex(config.background))
    axes = figure.subplots(n_rows, n, squeeze=False, gridspec_kw={"wspace": 0.02, "hspace": 0.08})
    tile_px = (int(round(tile_inches[0] * dpi)), int(round(tile_inches[1] * dpi)))
    row = 0
    for label, joints in motions:
        indices = strip_indices(len(joints), n)
        ground = geometry.floor_height(joints, config)
        for view in views:
            for col in range(n):
                ax = axes[row, col]
                ax.set_facecolor(_hex(config.background))
                ax.set_xticks([])
                ax.set_yticks([])
                for spine in ax.spines.values():
                    spine.set_visible(False)
                if col >= len(indices):
                    continue
                t = int(indices[col])
                if view == "side":
                    _side_tile(ax, joints, t, ground, fps, tile_px, colors, ground_color, config.head_radius)
                else:
                    _perspective_tile(ax, joints, t, ground, fps, tile_px, config, colors, grid_color)
                if row == 0 or len(motions) > 1 and view == views[0]:
                    ax.set_title(f"{t / fps:.1f} s", fontsize=8, color=_hex(config.text_color), pad=2)
            title = label if len(views) == 1 else f"{label}\n({view})"
            axes[row, 0].set_ylabel(title, fontsize=9, color=_hex(config.text_color))
            row += 1
    figure.savefig(path, dpi=dpi, facecolor=figure.get_facecolor(), bbox_inches="tight", pad_inches=0.05)
    return path


def _hex(rgb: tuple[float, float, float]) -> str:
    return "#" + "".join(f"{int(round(np.clip(c, 0, 1) * 255)):02x}" for c in rgb)


def _side_tile(ax, joints: np.ndarray, t: int, ground: float, fps: float, tile_px: tuple[int, int],
               colors: list[str], ground_color: str, head_radius: float) -> None:
    forward, towards_viewer = _side_axes(joints, fps)
    pose = joints[t]
    along = pose @ forward
    centre = float(joints[t, 0] @ forward)
    points = np.stack([along, pose[:, 1]], axis=1)
    top = max(float(joints[..., 1].max()) - ground, 1.0) + 0.15
    half_width = 0.5 * (top + 0.15) * tile_px[0] / tile_px[1]
    ax.set_xlim(centre - half_width, centre + half_width)
    ax.set_ylim(ground - 0.15, ground + top)
    ax.set_aspect("equal", adjustable="box")
    ax.axhline(ground, color=ground_color, linewidth=1.2, zorder=1)
    # World-fixed ticks every half metre: their drift against the feet shows travel and sliding.
    ticks = np.arange(np.floor((centre - half_width) / 0.5) * 0.5, centre + half_width + 0.5, 0.5)
    for x in ticks:
        ax.plot([x, x], [ground, ground - 0.06], color=ground_color, linewidth=1.0, zorder=1)
    _draw_skeleton(ax, points, pose @ towards_viewer, colors, linewidth=2.2, head_radius=head_radius)


def _perspective_tile(ax, joints: np.ndarray, t: int, ground: float, fps: float, tile_px: tuple[int, int],
                      config: RenderConfig, colors: list[str], grid_color: str) -> None:
    camera = geometry.follow_camera(joints, tile_px, fps, config)
    width, height = tile_px
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_aspect("equal", adjustable="box")
    target = camera.target[t]
    extent, step = 4.0, config.tile_size
    # Grid lines on world multiples of a tile, so they stay put while the character moves.
    cx, cz = np.round(target[[0, 2]] / step) * step
    lines = np.arange(-extent, extent + step / 2, step)
    for offset in lines:
        for start, end in (((cx + offset, cz - extent), (cx + offset, cz + extent)),
                           ((cx - extent, cz + offset), (cx + extent, cz + offset))):
            seg = np.linspace([start[0], ground, start[1]], [end[0], ground, end[1]], 24)
            pose = camera.pose(t)
            depth = -((seg - pose[:3, 3]) @ pose[:3, 2])
            seg = seg[depth > config.znear]
            if len(seg) < 2:
                continue
            px = geometry.project_points(seg, camera, t, tile_px)
            ax.plot(px[:, 0], px[:, 1], color=grid_color, linewidth=0.6, zorder=1)
    pose = camera.pose(t)
    points = geometry.project_points(joints[t], camera, t, tile_px)
    depth_towards_camera = (joints[t] - pose[:3, 3]) @ pose[:3, 2]
    focal = (height / 2.0) / np.tan(camera.yfov / 2.0)
    head_px = focal * config.head_radius / max(-depth_towards_camera[JOINT_INDEX["head"]], config.znear)
    _draw_skeleton(ax, points, depth_towards_camera, colors, linewidth=2.0, head_radius=head_px)
