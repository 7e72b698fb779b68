"""Long motions: a timeline of segments played as one performance (up to a minute).

    from smoogpt.timeline import Timeline, generate_timeline, regenerate_segment, stylize
    model = SMooGPT.from_pretrained()
    result = stylize(model, segments=[{"content": "a person walks forward", "seconds": 4},
                                      {"content": "a person turns left", "seconds": 3},
                                      {"content": "a person waves with the right hand", "seconds": 4}],
                     style="old")
    result.joints                       # (T, 22, 3) the whole, one continuous root path
    result.spans                        # [(start, end), ...] frames of each segment
    timeline = Timeline.from_text("a person walks forward, then turns left, then waves")
    again = regenerate_segment(model, result, 1, seed=5)   # segments 0 and 2 are reused as they were

A segment is a content (text or motion) with its seconds and, optionally, its own style and
edited part texts; the timeline's style applies to every segment without one. Each segment is
made by the pipeline on its own (`SMooGPT.stylize`, or `generate` from its edited texts), with
a margin of motion before and after its own seconds. Consecutive segments are joined over a
transition window (TRANSITION_FRAMES) in the part tokenizer's latent space, never by
cross-fading joints:

1. gait phase: the cut in the first segment's tail margin and the cut in the second's head
   margin are chosen together so that the two poses, their joint velocities and their four foot
   contacts match best (`_best_cut`): a walk hands over on the same foot;
2. both clips are encoded around their cuts by the part tokenizer; over the window the six part
   latents go from the first clip's to the second's (a smooth step over the window's latent
   steps), with the first clip's latents before it and the second's after it as context, and the
   tokenizer decodes them into the window's frames (the root's own velocity channels ease from
   one clip's to the other's);
3. the decoder's own reconstruction error at the window's two edges is taken out (a cubic
   Hermite curve of the two edge residuals and their rates), so the window meets the frames kept
   on either side in value and velocity, and its bones are
   set to the one skeleton every segment's features already have (`_uniform_bones`);
4. a foot on the floor in the window is kept from sliding (`_plant_feet`: a least-squares
   shift of the foot that holds its floor steps still with the least jerk and none at the kept
   frames, the knee following by FABRIK): blended latents alone let it slide.

The features are HumanML3D's (root yaw velocity, body-frame root velocity), so the concatenated
features integrate into one root path: the root's position and heading carry on across a join,
and a segment that travels goes on from where the previous one stopped, in the direction it
faced. Regenerating one segment reuses every other segment's generation object unchanged; the
frames they keep are bit-identical in the joined features (joints after the regenerated segment
are the same motion moved rigidly to where the new segment ends).
"""

from __future__ import annotations

import logging
import math
import numbers
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.motion.representation import joints_from_features
from smoogpt.pipeline import (DEFAULT_GENERATION, MAX_SECONDS, MIN_SECONDS, Generation, GenerationConfig,
                              Stylization, check_text, hip_frame, place_like)
from smoogpt.text.sequence import quarter_turn, split_sequence
from smoogpt.timing import Timer

log = logging.getLogger(__name__)

MAX_TIMELINE_SECONDS = 60.0
MAX_SEGMENTS = 12
DEFAULT_SEGMENT_SECONDS = 4.0
DEFAULT_STYLE = "normal"
# Motion made before and after a segment's own seconds, for the join to cut in and to encode
# as context: 1 s (5 tokens; half a window plus the phase search), so a segment of
# MAX_SEGMENT_SECONDS stays inside one clip's limit.
MARGIN_FRAMES = 20
MAX_SEGMENT_SECONDS = MAX_SECONDS - 2 * MARGIN_FRAMES / sk.FPS
# The window over which the latents go from one segment to the next (1.2 s, six latent steps;
# 0.8 s measured rougher: jerk peak 1.62× against 1.40× on twelve bench requests), the context
# decoded on either side of it, and how far each cut may move from its nominal frame to match
# the gait phase (± 0.4 s each, together about one step cycle).
TRANSITION_FRAMES = 24
CONTEXT_FRAMES = 8
PHASE_SEARCH_FRAMES = 8
# A segment keeps some of its own frames between its two windows even when both cuts move in.
MIN_SEGMENT_SECONDS = max(MIN_SECONDS, 2 * (TRANSITION_FRAMES // 2 + PHASE_SEARCH_FRAMES + 4) / sk.FPS)
SEGMENT_KEYS = ("content", "content_motion", "seconds", "style", "style_motion", "parts", "seed")
TIMELINE_KEYS = ("segments", "style", "style_motion", "seed")
# Cost weights of a cut pair: metres of mean joint distance (body frame) per unit below.
VELOCITY_WEIGHT = 0.1          # per m/s of mean joint-velocity difference
CONTACT_WEIGHT = 0.05          # per foot-contact flag that differs (four flags)
DRIFT_WEIGHT = 0.002           # per frame the two cuts move apart (the segment's length changes)


def _check_seconds(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise InputError(f"{what} must be a number of seconds, got {value!r}")
    value = float(value)
    if not MIN_SEGMENT_SECONDS <= value <= MAX_SEGMENT_SECONDS:
        raise InputError(f"{what} must lie in [{MIN_SEGMENT_SECONDS:g}, {MAX_SEGMENT_SECONDS:g}] seconds, got {value:g}")
    return value


def _check_seed(value, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise InputError(f"{what} must be an integer >= 0, got {value!r}")
    return int(value)


def seconds_per_action(seconds: float, count: int) -> float:
    """The seconds each of `count` actions of one sentence gets when a one-clip request of
    `seconds` (the app's Length) is played as a timeline: that length each, within a segment's
    limits and MAX_TIMELINE_SECONDS in all."""
    if count < 1:
        raise InputError("a timeline needs at least one action")
    return float(min(max(float(seconds), MIN_SEGMENT_SECONDS), MAX_SEGMENT_SECONDS, MAX_TIMELINE_SECONDS / count))


@dataclass(frozen=True)
class Segment:
    """One stretch of the timeline: a content (text, or a motion: path or array), its seconds,
    and optionally its own style (text or motion; None: the timeline's) and edited part texts
    ({part: text}, some or all six: they replace the composed texts of those parts; all six and
    no content: the segment is made from them alone); seed None: the timeline's seed + index."""

    content: str | None = None
    seconds: float = DEFAULT_SEGMENT_SECONDS
    style: str | None = None
    parts: dict | None = None
    seed: int | None = None
    content_motion: object = field(default=None, compare=False)
    style_motion: object = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "seconds", _check_seconds(self.seconds, "a segment's seconds"))
        if self.content is not None:
            object.__setattr__(self, "content", check_text(self.content, "a segment's content"))
        if self.style is not None:
            object.__setattr__(self, "style", check_text(self.style, "a segment's style"))
        if self.content is not None and self.content_motion is not None:
            raise InputError("a segment's content is a text or a motion, not both")
        if self.style is not None and self.style_motion is not None:
            raise InputError("a segment's style is a text or a motion, not both")
        if self.parts is not None:
            if not isinstance(self.parts, dict) or not self.parts:
                raise InputError(f"a segment's parts must map some of {list(sk.PART_NAMES)} to texts")
            unknown = [p for p in self.parts if p not in sk.PART_NAMES]
            if unknown:
                raise InputError(f"a segment's parts: unknown parts {unknown}; they are {list(sk.PART_NAMES)}")
            object.__setattr__(self, "parts", {p: check_text(t, f"the {sk.PART_LABELS[p]} text")
                                               for p, t in self.parts.items()})
        if self.content is None and self.content_motion is None:
            if self.parts is None or set(self.parts) != set(sk.PART_NAMES):
                raise InputError("a segment needs a content (text or motion), or all six part texts")
        if self.seed is not None:
            object.__setattr__(self, "seed", _check_seed(self.seed, "a segment's seed"))

    @classmethod
    def from_json(cls, data, index: int = 0) -> "Segment":
        if isinstance(data, str):
            return cls(content=data)
        if not isinstance(data, dict):
            raise InputError(f"segment {index + 1} must be a mapping or a content text, got {type(data).__name__}")
        unknown = sorted(set(data) - set(SEGMENT_KEYS))
        if unknown:
            raise InputError(f"segment {index + 1}: unknown keys {unknown}; a segment takes {list(SEGMENT_KEYS)}")
        try:
            return cls(**{k: v for k, v in data.items() if v is not None or k == "content"})
        except InputError as error:
            raise InputError(f"segment {index + 1}: {error}") from None

    def to_json(self) -> dict:
        out = {"content": self.content, "seconds": self.seconds}
        for key in ("style", "parts", "seed"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        for key in ("content_motion", "style_motion"):
            value = getattr(self, key)
            if isinstance(value, (str, Path)):
                out[key] = str(value)
        return out


@dataclass(frozen=True)
class Timeline:
    """Segments in order, with the style every segment without its own takes (a text, or a
    motion) and the seed. Validated when made: 1 to MAX_SEGMENTS segments, at most
    MAX_TIMELINE_SECONDS in all."""

    segments: tuple[Segment, ...]
    style: str | None = DEFAULT_STYLE
    seed: int = 0
    style_motion: object = field(default=None, compare=False)

    def __post_init__(self) -> None:
        segments = self.segments
        if not isinstance(segments, (list, tuple)) or not segments:
            raise InputError("a timeline needs at least one segment")
        if len(segments) > MAX_SEGMENTS:
            raise InputError(f"a timeline holds at most {MAX_SEGMENTS} segments, got {len(segments)}")
        segments = tuple(s if isinstance(s, Segment) else Segment.from_json(s, i) for i, s in enumerate(segments))
        object.__setattr__(self, "segments", segments)
        total = sum(s.seconds for s in segments)
        if total > MAX_TIMELINE_SECONDS + 1e-9:
            raise InputError(f"a timeline lasts at most {MAX_TIMELINE_SECONDS:g} s, got {total:g} s")
        if self.style is not None and self.style_motion is not None:
            raise InputError("the timeline's style is a text or a motion, not both")
        if self.style is not None:
            object.__setattr__(self, "style", check_text(self.style, "the timeline's style"))
        if self.style is None and self.style_motion is None and any(
                s.style is None and s.style_motion is None and s.content is not None for s in segments):
            raise InputError("give the timeline a style, or every segment its own")
        object.__setattr__(self, "seed", _check_seed(self.seed, "the timeline's seed"))

    @property
    def seconds(self) -> float:
        return float(sum(s.seconds for s in self.segments))

    @classmethod
    def from_json(cls, data) -> "Timeline":
        """{"segments": [...], "style": ..., "seed": ...} or a bare list of segments."""
        if isinstance(data, list):
            data = {"segments": data}
        if not isinstance(data, dict):
            raise InputError(f"a timeline is a mapping with {list(TIMELINE_KEYS)} or a list of segments")
        unknown = sorted(set(data) - set(TIMELINE_KEYS))
        if unknown:
            raise InputError(f"unknown timeline keys {unknown}; a timeline takes {list(TIMELINE_KEYS)}")
        if "segments" not in data:
            raise InputError("a timeline needs its segments")
        segments = data["segments"]
        if not isinstance(segments, list):
            raise InputError("a timeline's segments must be a list")
        return cls(tuple(Segment.from_json(s, i) for i, s in enumerate(segments)),
                   **{k: data[k] for k in ("style", "seed", "style_motion") if k in data})

    @classmethod
    def from_text(cls, text: str, seconds: float | list[float] = DEFAULT_SEGMENT_SECONDS,
                  style: str | None = DEFAULT_STYLE, seed: int = 0) -> "Timeline":
        """A content sentence with sequence words → one segment per action
        (smoogpt.text.sequence.split_sequence; a bare "turns left" a quarter turn: quarter_turn);
        seconds: each segment's, or one per action."""
        text = check_text(text, "the content text")
        actions = [quarter_turn(a) for a in split_sequence(text)]
        lengths = list(seconds) if isinstance(seconds, (list, tuple)) else [seconds] * len(actions)
        if len(lengths) != len(actions):
            raise InputError(f"{len(lengths)} lengths given for {len(actions)} actions: {actions}")
        return cls(tuple(Segment(content=a, seconds=s) for a, s in zip(actions, lengths)), style=style, seed=seed)

    def to_json(self) -> dict:
        out = {"segments": [s.to_json() for s in self.segments], "style": self.style, "seed": self.seed}
        if isinstance(self.style_motion, (str, Path)):
            out["style_motion"] = str(self.style_motion)
        return out

    def with_segment(self, index: int, segment: Segment) -> "Timeline":
        """This timeline with segment `index` replaced."""
        index = self._index(index)
        return replace(self, segments=self.segments[:index] + (segment,) + self.segments[index + 1:])

    def _index(self, index) -> int:
        if isinstance(index, bool) or not isinstance(index, numbers.Integral) or not 0 <= index < len(self.segments):
            raise InputError(f"segment index must be in [0, {len(self.segments) - 1}], got {index!r}")
        return int(index)

    def seed_of(self, index: int) -> int:
        own = self.segments[index].seed
        return own if own is not None else self.seed + index


@dataclass
class SegmentResult:
    """One segment as the pipeline made it: its clip is `head` margin frames, then its own
    seconds, then `tail` margin frames (the joins cut inside the margins)."""

    segment: Segment
    seed: int
    head: int
    tail: int
    generation: Generation
    stylization: Stylization | None = None

    @property
    def texts(self) -> dict[str, str]:
        return dict(self.generation.parts)

    def to_json(self) -> dict:
        st = self.stylization
        return {"segment": self.segment.to_json(), "seed": self.seed, "parts": self.texts,
                "content": st.content.to_json() if st is not None else None,
                "style": st.style.to_json() if st is not None else None,
                "margins": [self.head, self.tail], "generator": self.generation.generator}


@dataclass(frozen=True)
class Join:
    """How segment `index` hands over to `index + 1`: the cut frames in each clip, the
    transition window in the timeline [start, end) and its centre (the join), the four foot
    contacts at each cut (left ankle, left toe, right ankle, right toe) and the match cost."""

    index: int
    cut_before: int
    cut_after: int
    start: int
    end: int
    contacts_before: tuple[int, ...]
    contacts_after: tuple[int, ...]
    cost: float

    @property
    def frame(self) -> int:
        return (self.start + self.end) // 2

    def to_json(self) -> dict:
        return {"index": self.index, "frame": self.frame, "window": [self.start, self.end],
                "cuts": [self.cut_before, self.cut_after], "contacts_before": list(self.contacts_before),
                "contacts_after": list(self.contacts_after), "cost": round(self.cost, 4),
                "phase_matched": self.contacts_before == self.contacts_after}


@dataclass
class TimelineResult:
    """A timeline made: every segment's result, the joined features (T, 263) and joints
    (T, 22, 3), each segment's span [start, end) in frames (join to join) and the joins."""

    timeline: Timeline
    segments: list[SegmentResult]
    features: np.ndarray
    joints: np.ndarray
    spans: list[tuple[int, int]]
    joins: list[Join]
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def seconds(self) -> float:
        return len(self.joints) / sk.FPS

    def texts_json(self) -> dict:
        """What parts.json holds for a timeline: the request, each segment's texts and span, the joins."""
        return {"timeline": self.timeline.to_json(), "seconds": round(self.seconds, 2),
                "segments": [{**r.to_json(), "span": list(s), "span_seconds": [s[0] / sk.FPS, s[1] / sk.FPS]}
                             for r, s in zip(self.segments, self.spans)],
                "joins": [j.to_json() for j in self.joins], "fps": sk.FPS}


# --- making the segments ---------------------------------------------------------------
def _margins(index: int, count: int) -> tuple[int, int]:
    return (MARGIN_FRAMES if index > 0 else 0), (MARGIN_FRAMES if index < count - 1 else 0)


def generate_segment(model, timeline: Timeline, index: int, config: GenerationConfig | None = None) -> SegmentResult:
    """Segment `index` of `timeline` made by the pipeline, with its margins."""
    config = config or DEFAULT_GENERATION
    segment = timeline.segments[index]
    head, tail = _margins(index, len(timeline.segments))
    seconds = segment.seconds + (head + tail) / sk.FPS
    seed = timeline.seed_of(index)
    own_style = segment.style is not None or segment.style_motion is not None
    style = segment.style if own_style else timeline.style
    style_motion = segment.style_motion if own_style else timeline.style_motion
    stylization = None
    if segment.content is None and segment.content_motion is None:
        generation = model.generate(dict(segment.parts), seconds=seconds, seed=seed, style_motion=style_motion,
                                    config=config)
    else:
        stylization = model.stylize(content=segment.content, content_motion=segment.content_motion, style=style,
                                    style_motion=style_motion, seconds=seconds, seed=seed, config=config)
        generation = stylization.generation
        if segment.parts:
            edited = {**stylization.composed, **segment.parts}
            hint = model._style_hint(stylization.style) if config.style_prior else None
            generation = model.generate(edited, seconds=seconds, seed=seed, style_motion=style_motion,
                                        style_hint=hint, content_hint=stylization.content.grounded_to, config=config)
    frames = len(generation.features)
    if frames - head - tail < MIN_SEGMENT_SECONDS * sk.FPS - 2:
        raise InputError(f"segment {index + 1} came out {frames} frames long, too short to join")
    return SegmentResult(segment, seed, head, tail, generation, stylization)


# --- joining them ------------------------------------------------------------------------
def _contacts(features: np.ndarray) -> np.ndarray:
    return features[:, sk.CONTACT_START:sk.CONTACT_START + sk.CONTACT_DIM] > 0.5


def _best_cut(before: np.ndarray, after: np.ndarray, nominal_before: int, nominal_after: int,
              fixed_before: int | None = None, fixed_after: int | None = None) -> tuple[int, int, float]:
    """The cut frames (in `before`, in `after`) within ± PHASE_SEARCH_FRAMES of their nominal
    frames whose body-frame poses, joint velocities and foot contacts match best; a cut given
    as fixed stays where it is (the segment on that side is kept as it was)."""
    reach, half = PHASE_SEARCH_FRAMES, TRANSITION_FRAMES // 2
    # each cut leaves its clip room for half a window, the decoded context and one frame more
    lowest_a, highest_a = half + CONTEXT_FRAMES + 1, len(before) - half
    lowest_b, highest_b = half + 1, len(after) - half - CONTEXT_FRAMES
    a_frames = (np.array([fixed_before]) if fixed_before is not None
                else np.arange(max(lowest_a, nominal_before - reach), min(highest_a, nominal_before + reach) + 1))
    b_frames = (np.array([fixed_after]) if fixed_after is not None
                else np.arange(max(lowest_b, nominal_after - reach), min(highest_b, nominal_after + reach) + 1))
    ric = slice(sk.RIC_START, sk.ROT_START)
    vel = slice(sk.VEL_START, sk.CONTACT_START)
    pose_a = before[a_frames, ric].reshape(len(a_frames), -1, 3)
    pose_b = after[b_frames, ric].reshape(len(b_frames), -1, 3)
    pose = np.linalg.norm(pose_a[:, None] - pose_b[None], axis=-1).mean(-1)            # (A, B) metres
    vel_a = before[a_frames, vel].reshape(len(a_frames), -1, 3)
    vel_b = after[b_frames, vel].reshape(len(b_frames), -1, 3)
    velocity = np.linalg.norm(vel_a[:, None] - vel_b[None], axis=-1).mean(-1) * sk.FPS  # m/s
    contact = (_contacts(before)[a_frames][:, None] != _contacts(after)[b_frames][None]).sum(-1)
    drift = np.abs((a_frames - nominal_before)[:, None] - (b_frames - nominal_after)[None])
    cost = pose + VELOCITY_WEIGHT * velocity + CONTACT_WEIGHT * contact + DRIFT_WEIGHT * drift
    i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
    return int(a_frames[i]), int(b_frames[j]), float(cost[i, j])


def _smoothstep(x: np.ndarray) -> np.ndarray:
    return x * x * (3.0 - 2.0 * x)


def _uniform_bones(features: np.ndarray) -> np.ndarray:
    """Features whose root-relative joint positions keep the one skeleton every segment has
    (smoogpt.skeleton.BONE_LENGTHS, as features_from_joints makes it): from the root down, each
    joint is put at its bone's length from its parent's new place, towards where the decoder put
    it. Why not the decoded bone's own direction: blended latents of an arm going from down to
    up decode an arm shrunk through the shoulder (a forearm 7 cm long), whose direction turns
    over in a frame, and the wrist snapped (1800 m/s³ against a still body's 30)."""
    out = features.copy()
    n = len(features)
    relative = np.concatenate([np.stack([np.zeros(n), features[:, 3], np.zeros(n)], -1)[:, None],
                               features[:, sk.RIC_START:sk.ROT_START].reshape(n, sk.NUM_JOINTS - 1, 3)], 1)
    rebuilt = relative.copy()
    for j in range(1, sk.NUM_JOINTS):     # parents come first
        parent = sk.PARENTS[j]
        bone = relative[:, j] - rebuilt[:, parent]
        direction = bone / np.linalg.norm(bone, axis=-1, keepdims=True).clip(1e-8)
        rebuilt[:, j] = rebuilt[:, parent] + direction * sk.BONE_LENGTHS[j]
    out[:, sk.RIC_START:sk.ROT_START] = rebuilt[:, 1:].reshape(n, -1)
    return out


def _transition(tokenizer, before: np.ndarray, after: np.ndarray, cut_before: int, cut_after: int) -> np.ndarray:
    """The TRANSITION_FRAMES window frames (W, 263): `before`'s frames
    [cut_before - W/2, cut_before + W/2) and `after`'s [cut_after - W/2, cut_after + W/2) are
    two versions of the same stretch; both are encoded with context, their part latents go
    from the first to the second over the window, and the tokenizer decodes the result."""
    half, context, step = TRANSITION_FRAMES // 2, CONTEXT_FRAMES, tokenizer.downsample
    chunk_a = before[cut_before - half - context:cut_before + half]           # context + window
    chunk_b = after[cut_after - half:cut_after + half + context]              # window + context
    with torch.no_grad():
        latents_a = tokenizer.latents(tokenizer.encode(chunk_a))
        latents_b = tokenizer.latents(tokenizer.encode(chunk_b))
        steps, ctx = TRANSITION_FRAMES // step, context // step
        weight = torch.as_tensor(_smoothstep((np.arange(steps) + 0.5) / steps), dtype=torch.float32)[:, None]
        blended = {p: torch.cat([latents_a[p][:ctx],
                                 (1 - weight) * latents_a[p][ctx:] + weight * latents_b[p][:steps],
                                 latents_b[p][steps:]]) for p in sk.PART_NAMES}
        decoded = tokenizer.decode_latents(blended).cpu().numpy().astype(np.float64)
    # The decoder's reconstruction error and its rate of change at the window's two edges (the
    # real frames of each clip against their decoded context), taken out by a cubic Hermite
    # curve over the window: the window meets the kept frames on both sides in value and in
    # velocity, so the join has no kink.
    first, last = context, context + TRANSITION_FRAMES - 1
    real_a = chunk_a.astype(np.float64)                  # aligned with decoded[:context + W]
    real_b = after[cut_after - half - 1:cut_after + half + 1].astype(np.float64)   # decoded[first - 1:last + 2]
    error_a = real_a[first] - decoded[first]
    slope_a = (real_a[first] - real_a[first - 1]) - (decoded[first] - decoded[first - 1])
    error_b = real_b[-2] - decoded[last]
    slope_b = (real_b[-1] - real_b[-2]) - (decoded[last + 1] - decoded[last])
    span = TRANSITION_FRAMES - 1
    s = (np.arange(TRANSITION_FRAMES) / span)[:, None]
    h00, h10, h01, h11 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s, -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
    window = (decoded[first:last + 1] + h00 * error_a + h10 * span * slope_a + h01 * error_b
              + h11 * span * slope_b)
    # The root's own channels (yaw rate, body-frame velocity, height) ease from the first clip's to
    # the second's: the root path decoder reads snapped codes, whose speed jumps at the middle.
    share = _smoothstep((np.arange(TRANSITION_FRAMES) + 0.5) / TRANSITION_FRAMES)[:, None]
    root = slice(0, sk.ROOT_DIM)
    window[:, root] = ((1 - share) * before[cut_before - half:cut_before + half, root]
                       + share * after[cut_after - half:cut_after + half, root])
    return _uniform_bones(window).astype(np.float32)


# Feet in the transition windows: a toe this close to the floor is on it (the FS-Ratio's own test).
PLANTED_HEIGHT = 0.05
# The planting's least-squares weights (per frame, metres per frame): a toe on the floor kept
# from moving, the correction's own jerk (third difference), and the correction's size. Measured
# on the 33 bench requests, segments made once without the pipeline's foot hold (jerk peak
# ratio / join FS-Ratio over real): jerk weight 1.0 -> 1.00 / 1.08x, 0.3 -> 1.03 / 0.78x,
# 0.15 -> 1.02 / 0.65x, 0.05 -> 1.07 / 0.56x; with the bones' decoded directions (before
# _uniform_bones followed the parents), no planting 0.95 / 2.3x and the earlier planting (the foot
# moved rigidly to a held spot, the knee by two-bone IK) 1.94 / 0.26x.
PLANT_WEIGHT = 1.0
PLANT_JERK_WEIGHT = 0.15
PLANT_SIZE_WEIGHT = 0.001
# Frames kept on each side of a window that the correction must leave unmoved: two, so it
# starts and ends with the kept frames' position and velocity.
PLANT_KEPT_FRAMES = 2
# The knee takes this share of the ankle's shift, then a few FABRIK passes between the hip and
# the new ankle: smooth for a nearly straight leg, where two-bone IK's knee flips (a knee alone
# 3000-6800 m/s^3 at a frame in the bench).
KNEE_SHARE = 0.5
FABRIK_PASSES = 5
LEGS = (("left_hip", "left_knee", "left_ankle", "left_foot"), ("right_hip", "right_knee", "right_ankle", "right_foot"))


def _toe_floor(features: np.ndarray) -> float:
    toes = [sk.RIC_START + (sk.JOINT_INDEX[leg[3]] - 1) * 3 + 1 for leg in LEGS]
    return float(features[:, toes].min())


def _unit(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True).clip(1e-9)


def _difference(n: int, order: int) -> np.ndarray:
    """(n - order, n): the `order`-th forward difference as a matrix."""
    matrix = np.eye(n)
    for _ in range(order):
        matrix = matrix[1:] - matrix[:-1]
    return matrix


def _planting_shift(toe: np.ndarray, on_floor: np.ndarray, kept: int) -> np.ndarray:
    """(n, 2) horizontal shifts of a toe's track (n, 2) that keep it from moving on the steps it
    is on the floor (on_floor, (n - 1,)), with the least jerk of the shift and the least shift;
    the first and last `kept` frames are not moved. Least squares: one small solve, both axes."""
    n = len(toe)
    first, third = _difference(n, 1), _difference(n, 3)
    step = np.diff(toe, axis=0)
    normal = (PLANT_WEIGHT * first.T @ (on_floor[:, None] * first) + PLANT_JERK_WEIGHT * third.T @ third
              + PLANT_SIZE_WEIGHT * np.eye(n))
    target = -PLANT_WEIGHT * first.T @ (on_floor[:, None] * step)
    free = np.arange(kept, n - kept)
    shift = np.zeros((n, 2))
    shift[free] = np.linalg.solve(normal[np.ix_(free, free)], target[free])
    return shift


def _plant_feet(features: np.ndarray, start: int, end: int, floor: float) -> None:
    """Keep the feet on the floor in window [start, end) of `features` (edited in place, the
    window's root-relative leg positions only) from sliding: each foot is shifted over the floor
    by the least-squares correction of `_planting_shift` (its steps on the floor held still, the
    correction itself smooth, none at the kept frames on either side, which it meets in position
    and velocity), the ankle and toe moved together, the knee following (KNEE_SHARE, then FABRIK
    between the hip and the ankle), every bone kept. A hard hold (the foot moved rigidly to a
    fixed spot, released in the air) snapped feet and knees: the joins' jerk peak came from it."""
    from smoogpt.motion.representation import root_trajectory, rotate_about_y

    kept = PLANT_KEPT_FRAMES
    if start < kept or end + kept > len(features):
        return
    chunk = features[start - kept:end + kept].astype(np.float64)    # the kept frames on each side, and the window
    joints = joints_from_features(chunk).astype(np.float64)
    heading, root = root_trajectory(chunk)
    n = len(chunk)
    edited = joints.copy()
    for hip, knee, ankle, toe in ([sk.JOINT_INDEX[name] for name in leg] for leg in LEGS):
        low = joints[:, toe, 1] - floor < PLANTED_HEIGHT
        on_floor = (low[:-1] & low[1:]).astype(np.float64)
        if not on_floor[kept - 1:n - kept].any():
            continue
        shift = np.zeros((n, 3))
        shift[:, [0, 2]] = _planting_shift(joints[:, toe, [0, 2]], on_floor, kept)
        thigh = np.full((n, 1), sk.BONE_LENGTHS[knee])
        shin = np.full((n, 1), sk.BONE_LENGTHS[ankle])
        ankle_target = joints[:, ankle] + shift
        new_knee = joints[:, hip] + _unit(joints[:, knee] + KNEE_SHARE * shift - joints[:, hip]) * thigh
        for _ in range(FABRIK_PASSES):
            new_knee = ankle_target - _unit(ankle_target - new_knee) * shin
            new_knee = joints[:, hip] + _unit(new_knee - joints[:, hip]) * thigh
        new_ankle = new_knee + _unit(ankle_target - new_knee) * shin
        edited[kept:n - kept, knee] = new_knee[kept:n - kept]
        edited[kept:n - kept, ankle] = new_ankle[kept:n - kept]
        edited[kept:n - kept, toe] = (new_ankle + joints[:, toe] - joints[:, ankle])[kept:n - kept]
    relative = edited - root[:, None] * np.array([1.0, 0.0, 1.0])
    relative = rotate_about_y(relative, heading[:, None])
    features[start:end, sk.RIC_START:sk.ROT_START] = relative[kept:n - kept, 1:].reshape(n - 2 * kept, -1)


def join_segments(tokenizer, results: list[SegmentResult], fixed: dict[int, tuple] | None = None
                  ) -> tuple[np.ndarray, list[tuple[int, int]], list[Join]]:
    """The segments' features joined into one motion → (features (T, 263), spans, joins).
    fixed: {join index: (cut before or None, cut after or None)}, cuts that must stay."""
    half = TRANSITION_FRAMES // 2
    cuts = []
    for k in range(len(results) - 1):
        a, b = results[k], results[k + 1]
        fa, fb = a.generation.features, b.generation.features
        cut_a, cut_b, cost = _best_cut(fa, fb, len(fa) - a.tail, b.head, *(fixed or {}).get(k, (None, None)))
        cuts.append((cut_a, cut_b, cost))
    pieces, joins, spans, frame = [], [], [], 0
    span_start = 0
    for k, result in enumerate(results):
        features = result.generation.features
        start = cuts[k - 1][1] + half if k > 0 else 0
        end = cuts[k][0] - half if k < len(results) - 1 else len(features)
        pieces.append(features[start:end])
        frame += end - start
        if k < len(results) - 1:
            cut_a, cut_b, cost = cuts[k]
            following = results[k + 1].generation.features
            pieces.append(_transition(tokenizer, features, following, cut_a, cut_b))
            joins.append(Join(k, cut_a, cut_b, frame, frame + TRANSITION_FRAMES,
                              tuple(int(c) for c in _contacts(features)[cut_a]),
                              tuple(int(c) for c in _contacts(following)[cut_b]), cost))
            spans.append((span_start, frame + half))
            span_start = frame + half
            frame += TRANSITION_FRAMES
    spans.append((span_start, frame))
    features = np.concatenate(pieces).astype(np.float32)
    floor = _toe_floor(features)
    for join in joins:
        _plant_feet(features, join.start, join.end, floor)
    return features, spans, joins


def assemble(model, timeline: Timeline, results: list[SegmentResult], timings: dict | None = None,
             fixed: dict[int, tuple] | None = None) -> TimelineResult:
    """Made segments → the TimelineResult: joined (`join_segments`; `fixed` cuts kept), turned
    into joints and placed where the first segment stands."""
    timings = {} if timings is None else timings
    with Timer(timings, "join"):
        features, spans, joins = join_segments(model.open_tokenizer, results, fixed)
    with Timer(timings, "joints"):
        joints = joints_from_features(features)
        joints = place_like(joints, hip_frame(results[0].generation.joints))
    timings["total"] = round(sum(v for k, v in timings.items() if k != "total"), 4)
    return TimelineResult(timeline, results, features, joints, spans, joins, timings)


def generate_timeline(model, timeline: Timeline | dict | list, config: GenerationConfig | None = None,
                      **settings) -> TimelineResult:
    """A timeline (Timeline, or its JSON form) → one joined motion; settings override `config`
    (GenerationConfig) for every segment."""
    timeline = timeline if isinstance(timeline, Timeline) else Timeline.from_json(timeline)
    config = (config or DEFAULT_GENERATION).with_settings(**settings)
    timings: dict[str, float] = {}
    results = []
    with Timer(timings, "segments"):
        for index in range(len(timeline.segments)):
            results.append(generate_segment(model, timeline, index, config))
    return assemble(model, timeline, results, timings)


def stylize(model, segments: list, style: str | None = DEFAULT_STYLE, style_motion=None, seed: int = 0,
            config: GenerationConfig | None = None, **settings) -> TimelineResult:
    """`SMooGPT.stylize` for a list of segments (Segment objects, or their JSON form: a mapping
    of SEGMENT_KEYS, or a bare content text) with one style for all that have none."""
    if not isinstance(segments, (list, tuple)):
        raise InputError("segments must be a list")
    timeline = Timeline(tuple(s if isinstance(s, Segment) else Segment.from_json(s, i) for i, s in enumerate(segments)),
                        style=style, seed=seed, style_motion=style_motion)
    return generate_timeline(model, timeline, config, **settings)


def regenerate_segment(model, result: TimelineResult, index: int, segment: Segment | None = None,
                       seed: int | None = None, config: GenerationConfig | None = None, **settings) -> TimelineResult:
    """`result` with segment `index` made again (with a new `seed`, or replaced by `segment`:
    new texts, seconds or style); every other segment's result is reused as it was."""
    timeline = result.timeline
    index = timeline._index(index)
    old = timeline.segments[index]
    new = segment if segment is not None else old
    if not isinstance(new, Segment):
        new = Segment.from_json(new, index)
    if seed is not None:
        new = replace(new, seed=_check_seed(seed, "seed"))
    changed = timeline.with_segment(index, new)
    config = (config or DEFAULT_GENERATION).with_settings(**settings)
    timings: dict[str, float] = {}
    with Timer(timings, "segments"):
        made = generate_segment(model, changed, index, config)
    results = list(result.segments)
    results[index] = made
    # The neighbours' cuts stay where they were, so every frame they keep is the same.
    fixed = {}
    if index > 0:
        fixed[index - 1] = (result.joins[index - 1].cut_before, None)
    if index < len(results) - 1:
        fixed[index] = (None, result.joins[index].cut_after)
    return assemble(model, changed, results, timings, fixed)
