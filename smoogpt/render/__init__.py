"""Rendering motions: pyrender skeleton videos, filmstrips and matplotlib stick figures.

Input everywhere is joint positions (T, NUM_JOINTS, 3) in metres, Y up, SMPL joint order,
at `smoogpt.skeleton.FPS`. Importing this package does not import OpenGL; the video
functions choose EGL or OSMesa on first use (see `gl_platform`), and the stick-figure strip
never needs OpenGL. `workers.start_render_workers()` (the app's choice) renders videos in
separate processes, over all cores.

    from smoogpt.render import render_video, render_side_by_side, filmstrip_png, stick_figure_strip
    render_video(joints, "out.mp4")                                     # H.264, 640x480
    render_side_by_side([a, b], ["original", "reconstruction"], "cmp.mp4")
    filmstrip_png(joints, "strip.png", n=8)
    stick_figure_strip([("original", a), ("reconstruction", b)], "preview.png")
"""

from smoogpt.render.filmstrip import filmstrip_png, stick_figure_strip
from smoogpt.render.geometry import MAX_FRAMES, RenderConfig, validate_joints
from smoogpt.render.gl_platform import RendererUnavailableError, ensure_platform
from smoogpt.render.skeleton_video import render_frames, render_side_by_side, render_video
from smoogpt.render.synthetic import synthetic_walk

__all__ = [
    "MAX_FRAMES", "RenderConfig", "RendererUnavailableError", "ensure_platform", "filmstrip_png",
    "render_frames", "render_side_by_side", "render_video", "stick_figure_strip", "synthetic_walk",
    "validate_joints",
]
