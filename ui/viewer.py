"""The 3D skeleton viewer in the page: a `gr.HTML` whose value is one motion as JSON.

The browser draws and plays the motion itself (three.js, `ui/static/viewer.js`), so the
page shows the result the moment the joints exist, while the server renders the video.
Everything the viewer needs is served by the app (`gr.set_static_paths(STATIC_DIR)`); no
CDN. three.js is committed as one tree-shaken, minified ES module
(`ui/static/vendor/three/`, MIT licence beside it; rebuild with its `build.sh`).

    viewer = viewer_component()                 # inside gr.Blocks
    return viewer_payload(joints, motion_id)    # from a handler, as the viewer's new value

The payload: {"id", "fps", "frames", "parents", "joint_part", "parts": [{"name", "label",
"color"}], "joints_b64": the (T, 22, 3) positions in metres, rounded to 1 mm, as base64 of
little-endian float32 (`decode_joints` reads it back), "contacts": {"left", "right"}: a
string of "0"/"1" per frame, "contact_colors", "feet", "hips", "head", "ground",
"regenerated"}. One string instead of thousands of JSON numbers: Gradio's page copies and
compares a component's value on every update, and a 12-s clip is 15,840 numbers.
Part colours follow the video's sides (`RenderConfig`): left parts warm, right parts cool,
the arm in the side's colour and the leg a darker shade of it; spine slate, root teal.
"""

from __future__ import annotations

import base64
import uuid
from pathlib import Path

import gradio as gr
import numpy as np

from smoogpt import skeleton as sk
from smoogpt.motion.kinematics import foot_contacts
from smoogpt.render.geometry import RenderConfig, floor_height

STATIC_DIR = Path(__file__).resolve().parent / "static"
VIEWER_MODULE = STATIC_DIR / "viewer.js"
JOINT_DECIMALS = 3            # 1 mm: finer than the models' accuracy; unchanged joints stay bit-identical
LEG_SHADE = 0.72              # a leg is its side's colour darkened, so arm and leg differ on each side


def _hex(rgb) -> str:
    return "#" + "".join(f"{round(255 * min(max(c, 0.0), 1.0)):02x}" for c in rgb)


def part_colors(config: RenderConfig | None = None) -> dict[str, str]:
    """Part name → CSS colour, derived from the video's left / right / centre colours."""
    config = config or RenderConfig()
    left, right = np.asarray(config.left_color), np.asarray(config.right_color)
    return {"root": _hex(config.trail_color), "backbone": _hex(config.centre_color),
            "left_arm": _hex(left), "right_arm": _hex(right),
            "left_leg": _hex(left * LEG_SHADE), "right_leg": _hex(right * LEG_SHADE)}


def _joint_parts() -> list[int]:
    owner = [0] * sk.NUM_JOINTS
    for index, part in enumerate(sk.PART_NAMES):
        for joint in sk.PART_JOINTS[part]:
            owner[joint] = index
    return owner


def viewer_payload(joints: np.ndarray, motion_id: str | None = None, regenerated=(), fps: float = sk.FPS) -> dict:
    """One motion (T, NUM_JOINTS, 3), metres, Y up, as the viewer's JSON value."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (sk.NUM_JOINTS, 3) or len(joints) < 1:
        raise ValueError(f"viewer joints must be (T, {sk.NUM_JOINTS}, 3), got {joints.shape}")
    config = RenderConfig()
    colors = part_colors(config)
    contacts = foot_contacts(joints) if len(joints) > 2 else {s: np.zeros(len(joints), bool) for s in ("left", "right")}
    J = sk.JOINT_INDEX
    return {
        "id": motion_id or uuid.uuid4().hex,
        "fps": float(fps),
        "frames": int(len(joints)),
        "parents": list(sk.PARENTS),
        "joint_part": _joint_parts(),
        "parts": [{"name": p, "label": sk.PART_LABELS[p], "color": colors[p]} for p in sk.PART_NAMES],
        "joints_b64": base64.b64encode(np.round(joints, JOINT_DECIMALS).astype("<f4").tobytes()).decode("ascii"),
        "contacts": {side: "".join("1" if v else "0" for v in contacts[side]) for side in ("left", "right")},
        "contact_colors": {"left": colors["left_leg"], "right": colors["right_leg"]},
        "feet": {"left": J["left_foot"], "right": J["right_foot"]},
        "hips": {"left": J["left_hip"], "right": J["right_hip"]},
        "head": J["head"],
        "ground": floor_height(joints, config),     # the video's ground plane
        "floor": {"light": _hex(config.floor_light), "dark": _hex(config.floor_dark), "tile": config.tile_size},
        "regenerated": list(regenerated),
    }


def decode_joints(payload: dict) -> np.ndarray:
    """The payload's joints as (T, NUM_JOINTS, 3) float32 (what the browser decodes)."""
    flat = np.frombuffer(base64.b64decode(payload["joints_b64"]), dtype="<f4")
    return flat.reshape(payload["frames"], len(payload["parents"]), 3)


TEMPLATE = """
<div class="smoo-viewer" data-background="#f3f4f6">
  <div class="smoo-stage"><p class="smoo-empty">The 3D skeleton appears here the moment a motion is generated
    (drag to turn, scroll to zoom, right-drag to pan); the video follows below.</p></div>
  <div class="smoo-bar">
    <button type="button" class="smoo-play" aria-pressed="true">❚❚ pause</button>
    <input class="smoo-scrub" type="range" min="0" max="0" step="1" value="0" aria-label="frame">
    <span class="smoo-counter">frame 0 / 0</span>
    <select class="smoo-speed" aria-label="speed">
      <option value="0.25">0.25×</option><option value="0.5">0.5×</option>
      <option value="1" selected>1×</option><option value="2">2×</option>
    </select>
    <label><input type="checkbox" class="smoo-loop" checked> loop</label>
    <label><input type="checkbox" class="smoo-follow" checked> follow</label>
    <label><input type="checkbox" class="smoo-ghost" disabled> compare with previous</label>
  </div>
  <div class="smoo-legend"></div>
</div>
"""

CSS = """
.smoo-viewer { display: flex; flex-direction: column; gap: 6px; }
.smoo-stage { position: relative; width: 100%; height: 400px; border-radius: 8px; overflow: hidden;
  background: #f3f4f6; }
.smoo-stage canvas { width: 100%; height: 100%; display: block; touch-action: none; }
.smoo-empty { position: absolute; inset: 0; margin: 0; padding: 2em; display: flex; align-items: center;
  justify-content: center; text-align: center; color: #555; }
.smoo-empty[hidden] { display: none; }
.smoo-bar { display: flex; align-items: center; gap: 10px; flex-wrap: wrap; font-size: 14px; }
.smoo-scrub { flex: 1; min-width: 120px; }
.smoo-counter { font-variant-numeric: tabular-nums; min-width: 11em; }
.smoo-play { min-width: 6em; padding: 2px 8px; border: 1px solid #bbb; border-radius: 6px; }
.smoo-legend { display: flex; flex-wrap: wrap; gap: 4px 14px; font-size: 13px; }
.smoo-legend-item i { display: inline-block; width: 12px; height: 12px; border-radius: 3px; margin-right: 5px;
  vertical-align: -1px; }
"""


def _loader_js() -> str:
    # js_on_load runs once per page; `watch` re-runs the callback whenever a handler sends a new value.
    module = VIEWER_MODULE.as_posix()
    return f"""
const root = (window.gradio_config && window.gradio_config.root) || window.location.origin;
const url = root.replace(/\\/$/, "") + "/gradio_api/file=" + {module!r};
import(url).then((m) => {{
  const viewer = m.mountViewer(element.querySelector(".smoo-viewer"));
  viewer.setMotion(props.value);
  watch("value", () => viewer.setMotion(props.value));
}}).catch((error) => {{
  element.querySelector(".smoo-empty").textContent = "The 3D viewer could not load: " + error;
}});
"""


def viewer_component() -> gr.HTML:
    """The viewer (elem_id "viewer"); its value is a `viewer_payload` dict or None."""
    gr.set_static_paths([STATIC_DIR])
    return gr.HTML(None, html_template=TEMPLATE, css_template=CSS, js_on_load=_loader_js(),
                   elem_id="viewer", label="3D viewer", show_label=False, container=False)
