"""The open sources' clips as contents: labelled segments a memory shard and templates are built from.

    segments = open_content_segments(split="train", shard="open")    # CMU + DeepMimic
    segments = open_content_segments(split="train", shard="hdm05")   # HDM05 (CC BY-SA 3.0) alone

Each source clip's label (`smoogpt.data.open_sources`, from its file name and the CMU
description) maps to one content of the content lexicon (`CONTENT_OF_LABEL`); a label
whose content the Bandai takes already hold (walks, runs, kicks, punches, sword slashes) is
left out, so what the shipped memory does for those contents does not change. Long takes
that hold several actions are cut into labelled segments (`SEGMENTS`: seconds in the 20-fps
clip, read off the kinematic detectors of `smoogpt.eval.bench.content` — flights, pelvis
drop, hands above the head, travel, turn — and the CMU description; docs/data.md lists
them). A segment keeps its source, trial and frames in its id: "<source>/<clip>@<first>-<end>".

Short clips: a cyclic DeepMimic clip ("Loop": "wrap": a jog or spin cycle) is repeated to
`MIN_SEGMENT_SECONDS` in feature space (root velocities carry on across the repeat); a
one-shot clip shorter than that (one HDM05 squat, a DeepMimic jump) is held still on its
first and last pose, as a performer stands before and after.

Shards (licences never mixed in one file): "open" = CMU (its terms: free to use, not to resell
the data) and DeepMimic (MIT); "hdm05" = HDM05 (CC BY-SA 3.0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.data.open_sources import SHARE_ALIKE_SOURCES, load_open_clips
from smoogpt.errors import InputError
from smoogpt.motion.representation import joints_from_features

SHARDS = ("open", "hdm05")
MIN_SEGMENT_SECONDS = 2.4
# Source label → content (lexicon name); None: the Bandai takes hold it already.
CONTENT_OF_LABEL = {
    # cmu-iclone
    "playground": None, "walk": None, "run": None, "jump": "jump", "punch": None, "bend-and-scoop": "pick up",
    "swordplay": None, "wash-self": None, "walk-uneven-terrain": None, "ballet": "dance",
    "basketball-dribble": "basketball",
    # cmu-acrnn
    "salsa-dance": "dance", "indian-dance": "dance", "martial-arts": "martial arts",
    # cmu-m21
    "boxing": "box", "dance": "dance", "long-jump": "jump", "jump-in-place": "jump", "jumping-jacks": None,
    "kick": None, "mime-swimming": "swim", "wipe-window": "wipe",
    # cmu-expmap
    "basketball": "basketball", "jumping": "jump", "soccer": "soccer", "basketball-signal": "signal",
    "directing-traffic": "directing traffic", "washwindow": "wipe",
    # deepmimic
    "backflip": "flip", "sideflip": "flip", "cartwheel": "cartwheel", "crawl": "crawl", "dance-a": "dance",
    "dance-b": "dance", "dance-spin": "spin", "get-up-face-down": "get up", "get-up-face-up": "get up",
    "jog": "jog", "roll": "roll", "spin": "spin", "spinkick": None, "stealthy-walk": "sneak", "zombie-walk": None,
    # hdm05
    "arm_circles_overhead": "arm circles", "bend_down_to_floor": "pick up", "jog_turning_left": "jog",
    "jump_forward_both_feet": "jump", "lie_down_on_floor": "lie down", "reach_up_high": "reach up",
    "sneak": "sneak", "squat_and_stand_up": "squat", "throw_two_handed": "throw",
}
# Multi-action takes: take id → [(content, first second, end second)]; the rest of the take is not used.
SEGMENTS = {
    "cmu-m21/jumping-jack": [("jumping jacks", 0.0, 4.0), ("squat", 8.0, 14.0)],   # later: arm stretches
    "cmu-iclone/001_01": [("jump", 2.0, 8.0), ("jump", 10.0, 16.0), ("jump", 18.0, 22.9)],  # forward jumps, turns between
    "cmu-iclone/002_06": [("pick up", 0.0, 16.0)],                                  # bend over, scoop up, rise
    "cmu-m21/jump": [("jump", 0.0, 4.0), ("jump", 10.0, 17.3)],                    # between: a deep crouch
    "cmu-iclone/001_08": [("climb", 1.5, 7.5)],      # playground: hands onto the frame, climbs up to stand on it
    "cmu-iclone/001_14": [("climb", 2.0, 5.0)],      # test take: climbs up onto the bars (then drops down)
}
CYCLIC = ("deepmimic/jog", "deepmimic/spin", "deepmimic/dance_a", "deepmimic/dance_b", "deepmimic/dance_spin",
          "deepmimic/crawl", "deepmimic/stealthy_walk")
# Contents that end in another state than they begin (down on the floor, up on a frame): a clip longer
# than their segment holds the end instead of doing it again (smoogpt.memory.Retriever).
END_STATE_CONTENTS = ("lie down", "get up", "climb")
# Feature channels that are velocities (root yaw rate, root XZ velocity, local joint velocities):
# zero on a held pose.
_VELOCITY_CHANNELS = np.r_[0:3, 193:259]


@dataclass(frozen=True)
class Segment:
    """A labelled stretch of an open-source clip, shaped like `smoogpt.data.Take` (features
    (T, 263) float32 at 20 fps, joints recovered from them)."""

    take_id: str
    source: str
    clip: str
    content: str
    split: str
    features: np.ndarray
    joints: np.ndarray
    licence: str
    first: int
    end: int
    style: str = "normal"
    dataset: int = 0


def shard_of(source: str) -> str:
    return "hdm05" if source in SHARE_ALIKE_SOURCES else "open"


def _held(features: np.ndarray, frames: int) -> np.ndarray:
    still = np.repeat(features[:1], frames, axis=0).copy()
    still[:, _VELOCITY_CHANNELS] = 0.0
    return still


def lengthen(features: np.ndarray, cyclic: bool, seconds: float = MIN_SEGMENT_SECONDS) -> np.ndarray:
    """A clip shorter than `seconds`: repeated (cyclic) or held on its first and last pose."""
    want = int(round(seconds * sk.FPS))
    if len(features) >= want:
        return features
    if cyclic:
        reps = -(-want // len(features))
        return np.concatenate([features] * reps)[:want]
    pad = want - len(features)
    before = pad // 2
    return np.concatenate([_held(features[:1], before), features, _held(features[-1:], pad - before)])


def open_content_segments(split: str | None = "train", shard: str = "open", contents: tuple[str, ...] | None = None,
                          cache_dir=None) -> list[Segment]:
    """The labelled segments of one shard's clips (see the module docstring)."""
    if shard not in SHARDS:
        raise InputError(f"unknown shard {shard!r}; choose one of {SHARDS}")
    clips = load_open_clips(split=split, include_hdm05=shard == "hdm05", cache_dir=cache_dir)
    out = []
    for clip in clips:
        if shard_of(clip.source) != shard:
            continue
        if clip.take_id in SEGMENTS:
            pieces = [(c, int(round(a * sk.FPS)), int(round(b * sk.FPS))) for c, a, b in SEGMENTS[clip.take_id]]
        else:
            content = CONTENT_OF_LABEL.get(clip.content, None)
            if clip.content not in CONTENT_OF_LABEL:
                raise InputError(f"{clip.take_id}: label {clip.content!r} has no content in CONTENT_OF_LABEL")
            pieces = [(content, 0, len(clip.features))] if content else []
        for content, first, end in pieces:
            if contents is not None and content not in contents:
                continue
            end = min(end, len(clip.features))
            features = lengthen(clip.features[first:end].astype(np.float32), clip.take_id in CYCLIC)
            out.append(Segment(f"{clip.take_id}@{first}-{end}", clip.source, clip.take_id, content, clip.split,
                               features, joints_from_features(features), clip.licence, first, end))
    return out
