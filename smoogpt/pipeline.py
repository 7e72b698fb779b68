"""The SMooGPT pipeline: reason → compose → generate, with every intermediate kept.

    model = SMooGPT.from_pretrained()                          # shipped assets/
    result = model.stylize(content="a person walks forward", style="old", seconds=6.0, seed=0)
    result.composed                                            # six part texts used
    result.generation.joints                                   # (T, 22, 3) metres, 20 fps

    content = model.reason(text="a person waves the right hand")          # PartTexts
    style = model.reason_style("like a tired robot")                      # PartTexts (+ grounding)
    parts = model.compose(content.parts, style.parts)                     # dict part → text
    first = model.generate(parts, seconds=6.0, seed=0)                    # Generation
    parts["left_arm"] = "raised above the head, held still"
    second = model.generate(parts, keep_tokens=first.tokens, regenerate=["left_arm"])

Style text: a lexicon name or alias answers from the lexicon (no model call); other text
is grounded to the nearest lexicon entries by the sentence encoder and, when it lands
close enough, answered with that entry; free descriptions go to the model's reasoner.
Content text is grounded first (smoogpt.text.reasoning): near a known content it gets the
describer's texts of a representative real take of that content, with the sentence's
modifiers (direction, turn, side, speed, repeats) written in; a sentence outside the data
is said to be so and goes to the model's reasoner. A motion is read by the kinematic
describer (the model's motion reasoner on request). Each reasoned set carries an
`understanding` that says how the input was read.

Generation: by default the part texts choose real part motion from the part-motion memory
(smoogpt.memory: one coherent whole-body window of a train take, arms or backbone from
another window where the texts ask for them); `generator="lm"` asks the language model,
one "generate the <part> motion" prompt per part, decoded with constraints, its code
vectors harmonised by the diffusion head. Every model call is part-wise (reasoning asks
"reason out the <part> text", composition one composed part text per part); the paper's
six-part answer formats exist in smoogpt.lm.prompts, but the shipped model was not
trained on them (configs/lm.json says why). After decoding: pace control
(smoogpt.refine.pace) rescales a walk's stride where the root and leg texts ask for a pace
or step length the motion does not have; then `finalise_motion`, the last step: the motion
is fitted to one rigid skeleton, the text constraints (smoogpt.refine.constraints) enforce
the posture and arm claims it does not meet, and the result is fitted again, the one fit
every output is written from. docs/generation.md measures all of it.
"""

from __future__ import annotations

import hashlib
import logging
import math
import numbers
import os
import re
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch

from smoogpt.paths import ASSETS_DIR
from smoogpt.timing import Timer
from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.memory.retrieval import STYLE_MARGIN
from smoogpt.memory.store import UPLOAD_STYLE
from smoogpt.motion.io import LoadedMotion, load_motion_array, load_motion_file
from smoogpt.motion.bvh import rigid_motion
from smoogpt.motion.gait import hold_sliding_feet
from smoogpt.motion.representation import features_from_joints, joints_from_features
from smoogpt.refine.composed import COMPOSED_CONTENTS
from smoogpt.refine.pace import control_pace, feasible_gait_texts
from smoogpt.refine.tempo import action_tempo, play_at_tempo
from smoogpt.text.composition import fit_word_limit
from smoogpt.text.reasoning import shard_templates_path

log = logging.getLogger(__name__)

DEFAULT_ASSETS = ASSETS_DIR
MIN_SECONDS, MAX_SECONDS = 1.0, 12.0
MAX_TEXT_CHARS = 1000
MAX_PART_TEXT_CHARS = MAX_TEXT_CHARS
# A grounded style is answered from the lexicon when its similarity reaches this; below it
# (but above the grounder's "known" threshold) the reasoner writes the parts and the
# matches are only reported.
LEXICON_ANSWER_SCORE = 0.6
COMPOSERS = ("model", "rules")
# The clause rules compose by default: the shipped model, trained on their answers, wrote one
# generic styled text ("leans forward slightly, head down") for every held-out style
# (old and proud alike; docs/lm.md measures both). composer="model" asks the model.
DEFAULT_COMPOSER = "rules"
# Reasoning a content sentence: answers per part the sentence encoder chooses from, and the
# temperature of the sampled ones (the first is greedy). Measured by bench lm on plain
# content sentences: legs walk-or-run right 20/24 against 17/24 greedy, content checks equal;
# on sentences that also name a style it lowers the checks, so reason() is greedy by default.
REASON_CANDIDATES = 6
REASON_SAMPLE_TEMPERATURE = 0.8
# Who makes the motion tokens: the language model ("lm"), retrieval from the part-motion
# memory of real takes ("retrieval", smoogpt.memory), or the language model editing what
# retrieval found, each part's text and retrieved stream in its prompt ("rag"). bench
# fidelity measures all three in one run.
GENERATORS = ("lm", "retrieval", "rag")
RETRIEVING = ("retrieval", "rag")
DEFAULT_GENERATOR = "retrieval"
MEMORY_DIR = "memory"
MEMORY_SHARDS = ("open", "hdm05")      # assets/memory-<shard>: the open sources' memory shards
OPEN_TOKENIZER_DIR = "tokenizer-open"  # the tokenizer of those shards' codes (else assets/tokenizer)
UPLOAD_RETRIEVERS_KEPT = 4      # uploads whose windows stay ready (a few MB each with the memory)
# A style read from an uploaded motion is that motion's texts, mostly of another content (a
# bye-bye, a bow): they fit the named style's walks less well than its lexicon entry does, so
# the windows of the style the upload is nearest to score further below the best (walk ×
# chimpira from a bye-bye: 5.3 below) and lose at retrieval's STYLE_MARGIN (4). With an upload
# they (and its own windows) win within this margin instead; motion-seen SRA-L (30 locomotion
# clips): 0.73 at 4, 0.77 at 5, 0.80 at 6, 0.77 at 7 and 8; motion-heldout the same at 4 and 6.
UPLOAD_STYLE_MARGIN = 6.0
# Who reads an uploaded motion: the kinematic describer (exact by construction: it measures
# the motion) or the model's motion reasoner (bench reason compares them on real takes).
MOTION_REASONERS = ("describer", "model")
DEFAULT_MOTION_REASONER = "describer"
# The nearest known style of an uploaded motion is named by the pipeline's own style recogniser
# (configs/style_recognizer.json: seen styles only, another seed), never by bench all's judge
# in assets/evaluators: a hint from the judge would steer retrieval to what the judge scores.
STYLE_CLASSIFIER_DIR = Path("style_recognizer")
_GAIT_WORD = re.compile(r"\b(walks|runs|jogs|hops|skips|marches|stands|kicks|steps)\b")


def _gait_word(text: str) -> str | None:
    match = _GAIT_WORD.search(text)
    return match.group(1) if match else None


def _agreeing_legs(left: list[str], right: list[str], left_scores, right_scores) -> tuple[str, str]:
    """Leg answers from candidates: the single best-scoring leg answer decides the gait, the
    other leg takes its best answer with that gait word, or the mirror of the first one.
    (Picking each leg on its own gave "walks" + "runs" for "a person walks forward";
    taking both from one sampled draw still could, and preferring draws that agree made
    the walk run, because agreeing draws were mostly running ones.)"""
    from smoogpt.text.describer import swap_sides

    best_left, best_right = int(np.argmax(left_scores)), int(np.argmax(right_scores))
    lead_is_left = left_scores[best_left] >= right_scores[best_right]
    lead, other, other_scores = ((left[best_left], right, right_scores) if lead_is_left
                                 else (right[best_right], left, left_scores))
    gait = _gait_word(lead)
    same = [k for k, text in enumerate(other) if text and _gait_word(text) == gait]
    follow = other[max(same, key=lambda k: other_scores[k])] if same else swap_sides(lead)
    return (lead, follow) if lead_is_left else (follow, lead)


def tidy_part_text(text: str) -> str:
    """A decoded part text with its whitespace normalised and repeated clauses dropped (a
    small model can loop on a clause: "elbow bent, elbow, elbow, …")."""
    clauses = [" ".join(c.split()) for c in text.split(",")]
    kept = list(dict.fromkeys(c for c in clauses if c))
    return ", ".join(kept)


# Longest part text the model may write, in text pieces: corpus part texts are at most 45
# words; six of these plus the task words keep a generate prompt inside 512 tokens.
MAX_PART_TOKENS = 48
# Longest part stream the reasoner reads from a motion: the corpus windows are at most
# 192 frames = 48 tokens (9.6 s), so longer motions are read from their first 9.6 s.
MAX_REASON_TOKENS = 48
# Motion tokens are sampled (seeded, so still reproducible): greedy decoding of the shipped
# model collapses to its most frequent codes — a walk given "moves ahead at an even pace"
# covered 1.3 m in 4 s greedily and 3.0–4.1 m sampled at 0.7–1.0 (the real take: 4.1 m).
GENERATE_TEMPERATURE, GENERATE_TOP_K = 0.8, 40
# The shipped style adapter does not yet add recognisable style and doubles foot skating at
# guidance 1 (docs/diffusion.md), so a style motion steers through its part texts only
# unless a caller asks for guidance.
DEFAULT_STYLE_GUIDANCE = 0.0


MAX_STYLE_STRENGTH = 1.5     # GenerationConfig.style_strength: beyond it the edits leave real motion behind


@dataclass(frozen=True)
class GenerationConfig:
    """How a motion is made from its texts: one typed set of settings for `generate` and
    `stylize`, shared by the CLI, the app and the benchmarks.

        config = GenerationConfig(generator="lm", pace_control=False)
        model.stylize(content="a person walks forward", style="old", config=config)
        model.generate(parts, config=config.with_settings(temperature=0.7))

    Settings given to `generate`/`stylize` as keywords override the config's."""

    generator: str | None = None          # "lm" | "retrieval" | "rag"; None: the pipeline's default
    use_diffusion: bool = True            # the diffusion head (applied to the LM's tokens only)
    temperature: float = GENERATE_TEMPERATURE
    top_k: int = GENERATE_TOP_K           # 0: no top-k cut
    style_guidance: float = DEFAULT_STYLE_GUIDANCE   # the style adapter's strength for a style motion
    pace_control: bool = True             # match the walk's stride and cadence, and an action's tempo, to the texts
    constraints: bool = True              # enforce the texts' poses, graded qualities and events
    composer: str = DEFAULT_COMPOSER      # stylize: "rules" | "model"
    style_prior: bool = True              # stylize: retrieval prefers the named style among ties
    content_prior: bool = False           # retrieval: ...then the grounded content (measured: no gain; off)
    upload_candidates: bool = True        # retrieval: a style motion's own windows join the memory's
    style_strength: float = 1.0           # stylize: 0 content only, 1 as described, up to 1.5 exaggerated
    hold_feet: bool = True                # a foot on the floor may creep, never slide (smoogpt.motion.gait)

    def __post_init__(self) -> None:
        if self.generator is not None and self.generator not in GENERATORS:
            raise InputError(f"generator must be one of {list(GENERATORS)}, got {self.generator!r}")
        if self.composer not in COMPOSERS:
            raise InputError(f"composer must be one of {list(COMPOSERS)}, got {self.composer!r}")
        if not (isinstance(self.temperature, numbers.Real) and math.isfinite(self.temperature)
                and self.temperature >= 0):
            raise InputError(f"temperature must be a finite number >= 0, got {self.temperature!r}")
        if isinstance(self.top_k, bool) or not isinstance(self.top_k, numbers.Integral) or self.top_k < 0:
            raise InputError(f"top_k must be an integer >= 0, got {self.top_k!r}")
        if not (isinstance(self.style_guidance, numbers.Real) and math.isfinite(self.style_guidance)):
            raise InputError(f"style_guidance must be a finite number, got {self.style_guidance!r}")
        if not (isinstance(self.style_strength, numbers.Real) and not isinstance(self.style_strength, bool)
                and 0.0 <= self.style_strength <= MAX_STYLE_STRENGTH):
            raise InputError(f"style_strength must be a number from 0 to {MAX_STYLE_STRENGTH}, "
                             f"got {self.style_strength!r}")

    def with_settings(self, **settings) -> "GenerationConfig":
        """A copy with `settings` changed; an unknown setting name is an InputError."""
        unknown = sorted(set(settings) - {f.name for f in fields(self)})
        if unknown:
            raise InputError(f"unknown generation settings {unknown}; they are {[f.name for f in fields(self)]}")
        return replace(self, **settings) if settings else self


DEFAULT_GENERATION = GenerationConfig()


# The style qualities a calm idle keeps, per part group (composition's slot names): how the
# body stands and holds itself, never an action, a travel or a hand lifted.
IDLE_KEPT_SLOTS = {"root": ("sway", "pelvis"), "backbone": ("posture", "side_lean", "chest", "head", "stiff", "sway"),
                   "arm": ("elbow", "carry"), "leg": ("knee", "stance", "toes")}


def available_shards(root: Path | None = None) -> tuple[str, ...]:
    """The memory shards present under `root` (with their templates), HDM05 left out when
    $SMOOGPT_NO_HDM05 is set (its CC BY-SA licence is one a user may not want)."""
    root = Path(root) if root is not None else DEFAULT_ASSETS
    skip = {"hdm05"} if os.environ.get("SMOOGPT_NO_HDM05") else set()
    return tuple(s for s in MEMORY_SHARDS if s not in skip and (root / f"{MEMORY_DIR}-{s}").is_dir()
                 and shard_templates_path(s).is_file())


def reasoning_templates(shards: tuple[str, ...] = ()) -> tuple[dict, dict[str, str]]:
    """The content templates the reasoner grounds to: the Bandai ones, the shards' (with the
    contents their decoding loses, `undecodable`), and the contents composed from parts
    (smoogpt.refine.composed) whose body content is there → (templates, undecodable)."""
    from smoogpt.text.reasoning import ContentTemplate, load_all_content_templates

    templates, undecodable = load_all_content_templates(shards)
    for name, composer in COMPOSED_CONTENTS.items():
        body = composer.body_content
        if name in templates:       # a content the data holds, parts of it made here: those parts say so
            held = templates[name]
            templates[name] = replace(held, parts={p: composer.parts[p] if p in composer.edited else t
                                                   for p, t in held.parts.items()})
        elif body is None or body in templates:
            templates.setdefault(name, ContentTemplate(name, dict(composer.parts), f"a person does {name}",
                                                       f"composed:{name}", 0, {p: 1.0 for p in sk.PART_NAMES}))
            if body in undecodable:
                undecodable.setdefault(name, undecodable[body])
    return templates, undecodable


# Contents whose action is the whole body's posture (lying, crawling, going upside down, reaching
# the floor, kneeling): a style's posture clauses ("leans forward about 15 degrees", "leg
# straight") would stand the body up, so these parts keep the content's own texts and the style
# shows in the others. Measured on bench content: crawl × old lay flat only without it.
ACTION_BODY_PARTS = {
    **{c: ("backbone", "left_arm", "right_arm", "left_leg", "right_leg")
       for c in ("crawl", "cartwheel", "flip", "roll", "get up", "lie down")},
    "kneel": ("left_leg", "right_leg"), "hop": ("left_leg", "right_leg"), "clap": ("left_arm", "right_arm"),
    "jumping jacks": ("left_arm", "right_arm"),
}


def keep_the_action(composed: dict[str, str], content: dict[str, str], name: str | None) -> dict[str, str]:
    """The composed set with the parts that carry a whole-body action kept as the content says
    (`ACTION_BODY_PARTS`); any other content's set is returned as it is."""
    parts = ACTION_BODY_PARTS.get(name or "")
    if not parts:
        return composed
    return {p: (content[p] if p in parts else t) for p, t in composed.items()}


def hip_frame(joints: np.ndarray) -> tuple[np.ndarray, float]:
    """(pelvis ground point, facing yaw in radians) at frame 0, from the pelvis and the hips only."""
    across = joints[0, sk.JOINT_INDEX["left_hip"]] - joints[0, sk.JOINT_INDEX["right_hip"]]
    return joints[0, 0] * np.array([1.0, 0.0, 1.0]), float(np.arctan2(across[2], across[0]))


def place_like(joints: np.ndarray, frame: tuple[np.ndarray, float]) -> np.ndarray:
    """`joints` turned about Y and moved on the ground so that frame 0's pelvis and hips stand
    where `frame` (hip_frame) says: a rigid move of the whole motion (bone lengths, the BVH and
    the features are unchanged by it)."""
    from smoogpt.motion.representation import rotate_about_y

    ground, yaw = hip_frame(joints)
    turn = yaw - frame[1]            # rotate_about_y turns +Z towards +X, i.e. lowers this yaw
    if abs(turn) < 1e-9 and np.allclose(ground, frame[0]):
        return joints
    placed = rotate_about_y(joints - ground, turn) + frame[0]
    return placed.astype(joints.dtype)


# The claims of a content's own texts that are kept on its real windows: the event the content is
# (a soccer kick), which the open tokenizer's decoding can lose (bench content: no kick in three
# of three soccer clips). Its graded qualities describe one segment and are not imposed on another.
KEPT_EVENT_CLAIMS = ("kicks", "punches")


def added_clauses(parts: dict[str, str], content: dict[str, str]) -> dict[str, str]:
    """Each part's clauses that its content's own text does not have, and those of its own that
    claim an event (KEPT_EVENT_CLAIMS) ("" where none); the Root keeps all of its clauses: a
    spin's turn or a jump's stay is the path the content must take, which decoding can lose."""
    from smoogpt.refine.constraints import parse_claims
    from smoogpt.text.composition import split_clauses

    def event(part: str, clause: str) -> bool:
        return any(c.quantity in KEPT_EVENT_CLAIMS for c in parse_claims({part: clause}))

    out = {"root": parts.get("root") or ""} if "root" in parts else {}
    for part, text in parts.items():
        if part == "root":
            continue
        own = {c.text for c in split_clauses(part, content.get(part) or "")}
        out[part] = ", ".join(c.text for c in split_clauses(part, text or "")
                              if c.text not in own or event(part, c.text))
    return out


def calm_idle(composed: dict[str, str], idle: dict[str, str]) -> dict[str, str]:
    """A composed set for a content outside the data: the idle's texts with the style's posture
    qualities (a stoop, bent knees, arms held close) and none of its actions (a gesture, a bow,
    a step): the motion must be a calm standing idle, whatever the style's entry does."""
    from smoogpt.memory.store import part_group
    from smoogpt.text.composition import split_clauses

    out = {}
    for part, text in composed.items():
        kept = IDLE_KEPT_SLOTS[part_group(part)]
        qualities = [c for c in split_clauses(part, text) if c.slot in kept]
        overridden = {c.slot for c in qualities}     # the style's "knee bent" replaces the idle's "leg straight"
        own = [c.text for c in split_clauses(part, idle[part]) if c.slot not in overridden]
        out[part] = ", ".join(own + [c.text for c in qualities if c.text not in own])
    return out


def check_text(text, what: str, limit: int = MAX_TEXT_CHARS) -> str:
    """Strip and validate a user text: non-empty, at most `limit` characters."""
    if not isinstance(text, str):
        raise InputError(f"{what} must be text, got {type(text).__name__}")
    text = " ".join(text.split())
    if not text:
        raise InputError(f"{what} is empty")
    if len(text) > limit:
        raise InputError(f"{what} is {len(text)} characters long; at most {limit} are accepted")
    return text


def check_parts(parts: dict, what: str = "part texts") -> dict[str, str]:
    """Six non-empty part texts keyed by smoogpt.skeleton.PART_NAMES."""
    if not isinstance(parts, dict):
        raise InputError(f"{what} must be a mapping of the six parts {list(sk.PART_NAMES)}")
    missing = [p for p in sk.PART_NAMES if p not in parts]
    unknown = [p for p in parts if p not in sk.PART_NAMES]
    if missing or unknown:
        raise InputError(f"{what}: missing parts {missing}, unknown parts {unknown}; expected {list(sk.PART_NAMES)}")
    return {p: check_text(parts[p], f"the {sk.PART_LABELS[p]} text", MAX_PART_TEXT_CHARS) for p in sk.PART_NAMES}


def check_seconds(seconds) -> float:
    try:
        seconds = float(seconds)
    except (TypeError, ValueError):
        raise InputError(f"seconds must be a number, got {seconds!r}") from None
    if not MIN_SECONDS <= seconds <= MAX_SECONDS:
        raise InputError(f"seconds must lie in [{MIN_SECONDS:g}, {MAX_SECONDS:g}], got {seconds:g}")
    return seconds


@dataclass(frozen=True)
class PartTexts:
    """A global sentence and six body-part texts, with where they came from.

    source: "lexicon" (a style entry), "phrases" (a style text read phrase by phrase,
    smoogpt.text.style_reasoning), "model" (the reasoner), "grounded" (a content
    template of real takes, smoogpt.text.reasoning), "describer" (measured from a motion
    without the model) or "user". understanding: how the input was read, in words
    (smoogpt.text.reasoning.Understanding.to_json()), shown in the app and parts.json.
    """

    global_text: str | None
    parts: dict[str, str]
    source: str
    grounding: tuple[tuple[str, float], ...] = ()
    grounded_to: str | None = None
    understanding: dict | None = field(default=None, compare=False)

    def to_json(self) -> dict:
        return {"global": self.global_text, "parts": dict(self.parts), "source": self.source,
                "grounding": [list(m) for m in self.grounding], "grounded_to": self.grounded_to,
                "understanding": self.understanding}


@dataclass
class Generation:
    """One generated motion and what produced it.

    tokens: {part: int64 (N,)}, N = frames / 4 (× the tempo's rate when `tempo` is set: the
    tokens are the motion before it was played faster or slower); features (T, 263); joints
    (T, 22, 3).
    """

    parts: dict[str, str]
    tokens: dict[str, np.ndarray]
    features: np.ndarray
    joints: np.ndarray
    seconds: float
    seed: int
    used_diffusion: bool
    regenerated: tuple[str, ...]
    timings: dict[str, float] = field(default_factory=dict)
    pace: dict | None = None     # smoogpt.refine.pace.PaceReport.to_json() when pace control ran
    generator: str = "lm"
    retrieval: dict | None = None   # smoogpt.memory.Retrieved.to_json(): which takes each part came from
    constraints: dict | None = None  # smoogpt.refine.constraints.ConstraintReport.to_json()
    tempo: dict | None = None        # smoogpt.refine.tempo.TempoRequest.to_json() when an action's tempo was set
    path: dict | None = None         # smoogpt.refine.paths.PathReport.to_json() when the Root text names a path
    composed: dict | None = None     # smoogpt.refine.composed: which parts were made and from what (a clap, a hop)
    feet: dict | None = None         # smoogpt.motion.gait.FootHold.to_json(): the sliding feet held on the floor


@dataclass
class Stylization:
    """Everything `stylize` did: both reasoned sets, the composition and the generation."""

    content: PartTexts
    style: PartTexts
    composed: dict[str, str]
    generation: Generation
    timings: dict[str, float] = field(default_factory=dict)

    def texts_json(self) -> dict:
        return {"content": self.content.to_json(), "style": self.style.to_json(),
                "composed": dict(self.composed), "seconds": self.generation.seconds, "seed": self.generation.seed}


def _upload_words(details: dict) -> str:
    """", a bandai rig at 30 fps resampled to 20 fps, in centimetres" for a BVH's details."""
    if "rig" not in details:
        return f" ({details['array']})" if "array" in details else ""
    words = f", a {details['rig']} rig at {details['source_fps']:g} fps"
    if details["source_fps"] != details["fps"]:
        words += f" resampled to {details['fps']} fps"
    words += f", in {details['units']}"
    fixes = [w for w, on in (("turned Y up", details.get("turned_y_up")), ("mirrored back", details.get("mirrored"))) if on]
    return words + (f" ({', '.join(fixes)})" if fixes else "")


# A clip whose streams all end on HELD_END_TOKENS equal codes ends holding a pose: its last codes
# are repeated DECODE_HOLD_END times past the end when it is decoded (PartTokenizer.decode_latents).
# With zero padding there a body lying still sat up in its last 0.5 s. Only held ends: a walk's
# end decoded either way differs enough to tip a brisk walk into a run.
HELD_END_TOKENS = 3
DECODE_HOLD_END = 4


def held_end(tokens: dict) -> int:
    """DECODE_HOLD_END when every stream of `tokens` ends on HELD_END_TOKENS equal codes, else 0."""
    tails = [np.asarray(t).reshape(-1)[-HELD_END_TOKENS:] for t in tokens.values()]
    return DECODE_HOLD_END if all(len(t) == HELD_END_TOKENS and (t == t[0]).all() for t in tails) else 0


# Rounds of "enforce the claims, fit one rigid skeleton" at most, when a fit undoes an edit.
FINAL_FIT_ROUNDS = 3


def finalise_motion(joints: np.ndarray, parts: dict | None = None, timings: dict | None = None,
                    style: str | None = None, strength: float = 1.0) -> tuple[np.ndarray, np.ndarray, dict | None]:
    """The motion that is shipped: (features (T, 263), joints (T, 22, 3), constraint report
    (ConstraintReport.to_json()) or None), from the motion so far, joints (T, 22, 3).

    Every step that changes a motion runs before this one, and this one ends in the single
    rigid fit (`rigid_motion`) that the video, filmstrip, joints.npy, features, BVH and the
    app's viewer are all written from: the BVH writer fits a skeleton of constant offsets, so
    a motion that one skeleton cannot hold came out of a BVH different from its npy (a lean
    turns the spine about the pelvis, away from the hips: up to 22 mm, the legs shifted).

    parts: the part texts whose claims are enforced (smoogpt.refine.constraints); None or no
    text: the fit alone. The claims are measured on a rigid motion, enforced, and the edit is
    fitted; the report's after-values are measured on the fitted motion, and a claim the fit
    undid is enforced again on it and fitted again (FINAL_FIT_ROUNDS rounds at most; a later round
    is kept only where it leaves no fewer claims holding). timings: "rigid_fit" and
    "constraints" are added to it. style: the memory style whose real takes bound the
    claims' targets (smoogpt.refine.constraints.enforce_claims), scaled by the style strength."""
    timings = {} if timings is None else timings
    with Timer(timings, "rigid_fit"):
        features, joints = rigid_motion(joints)
    claimed = {p: t for p, t in (parts or {}).items() if t}
    if not claimed:
        return features, joints, None
    from smoogpt.refine.constraints import enforce_claims, recheck

    report = None          # of the motion fitted last
    for _ in range(FINAL_FIT_ROUNDS):
        with Timer(timings, "constraints"):
            edited, enforced = enforce_claims(joints, claimed, style=style, strength=strength)
        if edited is joints:      # every claim holds (or none could be met): nothing to fit
            report = report or enforced.to_json()
            break
        with Timer(timings, "rigid_fit"):
            fitted_features, fitted = rigid_motion(edited)
        with Timer(timings, "constraints"):
            # the user's "before" is the first round's; what this round enforced is added
            edit_report = enforced.to_json() if report is None else _merged_reports(report, enforced.to_json())
            fitted_report, broken = recheck(edit_report, fitted, claimed, style=style, strength=strength)
        if report is not None and _claims_held(fitted_report) < _claims_held(report):
            break                 # a later round that loses claims is not kept
        features, joints, report = fitted_features, fitted, fitted_report
        if not broken:
            break
    return features, joints, report


def _claims_held(report: dict) -> int:
    return sum(row["after"] >= row["share"] for row in report["claims"])


def _merged_reports(first: dict, later: dict) -> dict:
    """A later round's report (claims measured on the fitted motion) under the first round's
    before-values: enforced where either round enforced, after-values of the later round."""
    rows = []
    for a, b in zip(first["claims"], later["claims"]):
        row = {**b, "before": a["before"], "enforced": a.get("enforced", False) or b.get("enforced", False)}
        if "value_before" in a:
            row["value_before"] = a["value_before"]
        rows.append(row)
    parts = set(first["enforced_parts"]) | set(later["enforced_parts"])
    return {**later, "claims": rows, "enforced_parts": [p for p in sk.PART_NAMES if p in parts]}


class SMooGPT:
    """The whole system, loaded once and kept in memory; thread-safe for concurrent calls
    because nothing it holds is mutated by a request (torch modules run in eval mode)."""

    def __init__(self, lm, tokenizer, style_lexicon, style_grounder=None, content_grounder=None,
                 diffusion=None, content_reasoner=None, style_classifier=None, memory=None, open_memory=None,
                 open_tokenizer=None):
        self.lm = lm
        self.tokenizer = tokenizer
        self.style_lexicon = style_lexicon
        self.style_grounder = style_grounder
        self.content_grounder = content_grounder
        self.diffusion = diffusion
        # smoogpt.text.reasoning.ContentReasoner: content sentences from real takes' texts
        # (None: the language model reasons every sentence).
        self.content_reasoner = content_reasoner
        # A style classifier (smoogpt.evaluators.style_classifier; shipped: assets/style_recognizer)
        # that names the nearest known style of an uploaded motion; None: not reported.
        self.style_classifier = style_classifier
        # The part-motion memory's retriever (smoogpt.memory): None without a memory or encoder.
        self.retriever = None
        if memory is not None:
            from smoogpt.memory import Retriever

            encoder = content_grounder.encoder if content_grounder is not None else None
            if encoder is None:
                raise InputError("the part-motion memory needs the sentence encoder (grounding=True)")
            memory.check_tokenizer(tokenizer)
            self.retriever = Retriever(memory, encoder, tokenizer)
        # The open sources' shards (CMU, DeepMimic, HDM05), with the tokenizer their codes come from
        # (assets/tokenizer-open: the shipped one fine-tuned on Bandai + CMU + DeepMimic): a request
        # grounded to a content only they hold (a jump, a squat) is retrieved and decoded there.
        self.open_retriever, self.open_tokenizer = None, open_tokenizer or tokenizer
        if open_memory is not None and self.retriever is not None:
            open_memory.check_tokenizer(self.open_tokenizer)
            from smoogpt.data.open_contents import END_STATE_CONTENTS

            self.open_retriever = Retriever(open_memory, self.retriever.encoder, self.open_tokenizer,
                                            whole_actions=True, held_contents=END_STATE_CONTENTS)
        # Retrievers over the memory plus one uploaded style motion's windows, by the upload's
        # digest: a user generates many times from one upload (a lock: requests run concurrently).
        self._upload_retrievers: OrderedDict[str, object] = OrderedDict()
        self._upload_lock = threading.Lock()
        self.frames_per_token = tokenizer.downsample
        lm_sizes = dict(lm.vocab.codebook_sizes)
        tokenizer_sizes = {p: int(n) for p, n in tokenizer.config.codebook_sizes.items()}
        if lm_sizes != tokenizer_sizes or lm.vocab.frames_per_token != tokenizer.downsample:
            raise ValueError(f"the language model's motion vocabulary ({lm_sizes}, {lm.vocab.frames_per_token} "
                             f"frames per token) does not match the part tokenizer ({tokenizer_sizes}, "
                             f"{tokenizer.downsample}): they were not trained together")

    # --- loading ------------------------------------------------------------------------
    @classmethod
    def from_pretrained(cls, path: str | Path | None = None, device: str = "cpu",
                        grounding: bool = True, shards: tuple[str, ...] | None = None) -> "SMooGPT":
        """Load the shipped models from `path` (default: the project's assets/ folder):
        lm/, tokenizer/ and, when present, diffusion/. The lexicon comes from assets/lexicon.

        shards: the memory shards of the open sources to add to the Bandai memory (`memory-open`:
        CMU + DeepMimic; `memory-hdm05`: HDM05, CC BY-SA 3.0), each with its content templates;
        default every shard present, without "hdm05" when $SMOOGPT_NO_HDM05 is set. A content
        whose shard is left out is not known (its sentences get the honest fallback)."""
        from smoogpt.lm.model import SMooGPTLanguageModel
        from smoogpt.text.lexicon import load_style_lexicon
        from smoogpt.tokenizer.model import PartTokenizer

        root = Path(path) if path is not None else DEFAULT_ASSETS
        for needed in ("lm", "tokenizer"):
            if not (root / needed).is_dir():
                raise FileNotFoundError(f"{root / needed} not found: the SMooGPT checkpoints are missing "
                                        f"(train them with `python -m smoogpt train ...`, see the README)")
        lm = SMooGPTLanguageModel.from_pretrained(root / "lm", device=device).eval()
        tokenizer = PartTokenizer.from_pretrained(root / "tokenizer", device=device).eval()
        tokenizer.check_trained_with("language model", lm.tokenizer_fingerprint)
        diffusion = None
        if (root / "diffusion").is_dir():
            from smoogpt.refine.head import DiffusionHead
            diffusion = DiffusionHead.from_pretrained(root / "diffusion", device=device).eval()
            diffusion.check_tokenizer(tokenizer)
        lexicon = load_style_lexicon()
        style_grounder = content_grounder = reasoner = None
        if grounding:
            from smoogpt.text.grounding import ContentGrounder, SentenceEncoder, StyleGrounder
            from smoogpt.text.lexicon import load_content_lexicon
            from smoogpt.text.reasoning import DEFAULT_UNKNOWN_CONTENTS, ContentReasoner, known_contents
            encoder = SentenceEncoder()
            style_grounder = StyleGrounder(lexicon, encoder)
            unknown_grounder = ContentGrounder(load_content_lexicon(DEFAULT_UNKNOWN_CONTENTS), encoder)
            shards = available_shards(root) if shards is None else tuple(shards)
            templates, undecodable = reasoning_templates(shards)
            contents = known_contents(load_content_lexicon(), templates)
            content_grounder = ContentGrounder(contents, encoder)
            reasoner = ContentReasoner(templates, content_grounder, unknown_grounder, undecodable=undecodable)
        classifier = None
        if (root / STYLE_CLASSIFIER_DIR).is_dir():
            from smoogpt.evaluators.style_classifier import StyleClassifier
            classifier = StyleClassifier.from_pretrained(root / STYLE_CLASSIFIER_DIR, device=device)
        memory = None
        if grounding and (root / MEMORY_DIR).is_dir():
            from smoogpt.memory import PartMemory
            memory = PartMemory.load(root / MEMORY_DIR, tokenizer)
        open_memory = open_tokenizer = None
        if memory is not None and shards:
            open_tokenizer = (PartTokenizer.from_pretrained(root / OPEN_TOKENIZER_DIR, device=device).eval()
                              if (root / OPEN_TOKENIZER_DIR).is_dir() else tokenizer)
            for shard in shards:
                loaded = PartMemory.load(root / f"{MEMORY_DIR}-{shard}", open_tokenizer)
                open_memory = loaded if open_memory is None else open_memory.merged(loaded)
        return cls(lm, tokenizer, lexicon, style_grounder, content_grounder, diffusion, reasoner, classifier, memory,
                   open_memory, open_tokenizer)

    # --- motion inputs ------------------------------------------------------------------
    @staticmethod
    def load_motion(motion) -> LoadedMotion:
        """A path (BVH / .npy) or an array (features or joints) → LoadedMotion."""
        if isinstance(motion, LoadedMotion):
            return motion
        if isinstance(motion, (str, Path)):
            return load_motion_file(motion)
        return load_motion_array(np.asarray(motion))

    def motion_tokens(self, motion) -> dict[str, np.ndarray]:
        """Encode a motion with the part tokenizer: {part: int64 (N,)}."""
        loaded = self.load_motion(motion)
        tokens = self.tokenizer.encode(loaded.features)
        return {p: t.cpu().numpy().astype(np.int64) for p, t in tokens.items()}

    # --- step 1: reason -----------------------------------------------------------------
    def reason(self, text: str | None = None, motion=None, seed: int = 0, role: str = "content",
               reasoner: str = DEFAULT_MOTION_REASONER, temperature: float = 0.0) -> PartTexts:
        """Text or motion → six part texts, on the path a user means.

        text: read in its `role`: "content" (default) grounds the sentence in real takes
        (`reason_content`: a known content's texts with the sentence's modifiers written in; a
        content outside the data is said to be so and gets a calm standing idle), "style" reads it
        as a style (`reason_style`: the lexicon entry, or its phrases). The raw language model is
        `reason_with_model`. motion: a path, array or LoadedMotion; reasoner="describer" (default)
        measures it with the kinematic describer, the whole clip; "model" reads its part token
        streams with the model's motion reasoner. Either way the result says how the upload was read
        (rig, frame rate, units, length, nearest known style).
        """
        if (text is None) == (motion is None):
            raise InputError("reason needs exactly one of text or motion")
        if motion is not None:
            return self.reason_motion(motion, seed=seed, temperature=temperature, reasoner=reasoner)
        if role == "content":
            return self.reason_content(text, seed=seed)
        if role == "style":
            return self.reason_style(text, seed=seed)
        raise InputError(f"role must be 'content' or 'style', got {role!r} (the raw language model is "
                         f"reason_with_model)")

    def reason_with_model(self, text: str, seed: int = 0, temperature: float = 0.0,
                          candidates: int = 1) -> PartTexts:
        """A global sentence → six part texts written by the language model's reasoner alone (six
        part-wise prompts "reason out the <part> text"), with no grounding.

        With a sentence encoder loaded and candidates > 1, each part gets `candidates` answers
        (the greedy one and samples at REASON_SAMPLE_TEMPERATURE) and keeps the one whose
        embedding is closest to the sentence's (the shipped reasoner, decoded greedily, wrote
        "runs, taking long strides" for "a person walks forward"; its samples held "walks with
        normal steps", and the encoder picks it)."""
        from smoogpt.lm.decoding import generate_text
        from smoogpt.lm.prompts import reason_part_prompt

        text = check_text(text, "the text")
        prompts = [reason_part_prompt(text, p) for p in sk.PART_NAMES]
        answers = generate_text(self.lm, prompts, max_tokens=MAX_PART_TOKENS, temperature=temperature, seed=seed)
        encoder = self.content_grounder.encoder if self.content_grounder is not None else None
        if candidates > 1 and encoder is not None:
            answers = self._rerank(text, prompts, answers, candidates, seed, encoder)
        return PartTexts(text, self._non_empty(answers), "model")

    def reason_motion(self, motion, seed: int = 0, temperature: float = 0.0,
                      reasoner: str = DEFAULT_MOTION_REASONER) -> PartTexts:
        """A motion (path, array or LoadedMotion) → six part texts, with how it was read."""
        from smoogpt.text.describer import describe

        if reasoner not in MOTION_REASONERS:
            raise InputError(f"reasoner must be one of {list(MOTION_REASONERS)}, got {reasoner!r}")
        loaded = self.load_motion(motion)
        details = {"kind": loaded.kind, **loaded.info, "seconds_read": round(loaded.seconds, 2)}
        described = describe(loaded.joints, seed=seed)
        if reasoner == "model":
            texts = self.reason_tokens(self.motion_tokens(loaded), seed=seed, temperature=temperature)
            read = min(loaded.seconds, MAX_REASON_TOKENS * self.frames_per_token / sk.FPS)
            details["seconds_read"] = round(read, 2)
            who = "the model's motion reasoner"
            parts, source = texts.parts, "model"
        else:
            who = "the kinematic describer (it measures the motion)"
            parts, source = described["parts"], "describer"
        style = self.nearest_style(loaded)
        if style is not None:
            details["nearest_style"] = style
        note = f"Read by {who} from {details['seconds_read']:.1f} s of motion" + _upload_words(details) + "."
        if style is not None:
            note += f" Nearest known style: {style[0][0]} ({style[0][1]:.2f})."
        understanding = {"method": source, "note": note, "content": None, "gesture": None, "similarity": None,
                         "known": False, "nearest": [], "modifiers": {}, "edits": [], "details": details}
        return PartTexts(described["global"], parts, source, understanding=understanding)

    def nearest_style(self, motion, top_k: int = 3) -> list[list] | None:
        """The style recogniser's top styles of a motion: [[label, probability], ...]."""
        if self.style_classifier is None:
            return None
        loaded = self.load_motion(motion)
        probs = self.style_classifier.predict_proba([loaded.features])[0]
        order = np.argsort(-probs)[:top_k]
        return [[self.style_classifier.labels[i], round(float(probs[i]), 3)] for i in order]

    def _rerank(self, text: str, prompts: list[str], first: list[str], candidates: int, seed: int,
                encoder) -> list[str]:
        """The candidate answers closest to the sentence in the encoder's space, per part; the
        legs must agree on the gait (see _agreeing_legs)."""
        from smoogpt.lm.decoding import generate_text

        sampled = generate_text(self.lm, prompts * (candidates - 1), max_tokens=MAX_PART_TOKENS,
                                temperature=REASON_SAMPLE_TEMPERATURE, seed=seed)
        n = len(prompts)
        options = [[tidy_part_text(first[i])] + [tidy_part_text(a) for a in sampled[i::n]] for i in range(n)]
        vectors = encoder.encode([text] + [o for opts in options for o in opts])
        scores = (vectors[1:] @ vectors[0]).reshape(n, candidates)
        scores[np.array([[not o for o in opts] for opts in options])] = -np.inf   # empty answers lose
        answers = [options[i][int(np.argmax(scores[i]))] for i in range(n)]
        left, right = sk.PART_NAMES.index("left_leg"), sk.PART_NAMES.index("right_leg")
        answers[left], answers[right] = _agreeing_legs(options[left], options[right], scores[left], scores[right])
        return answers

    def reason_tokens(self, tokens: dict, seed: int = 0, temperature: float = 0.0) -> PartTexts:
        """Six part token streams {part: codes (N,)} → six part texts (first MAX_REASON_TOKENS)."""
        from smoogpt.lm.decoding import generate_text
        from smoogpt.lm.prompts import part_to_text_prompt

        prompts = [part_to_text_prompt(p, np.asarray(tokens[p])[:MAX_REASON_TOKENS], self.lm.vocab)
                   for p in sk.PART_NAMES]
        answers = generate_text(self.lm, prompts, max_tokens=MAX_PART_TOKENS, temperature=temperature, seed=seed)
        return PartTexts(None, self._non_empty(answers), "model")

    def _non_empty(self, answers: list[str]) -> dict[str, str]:
        """Six decoded part texts, under the word limit of a set a person reads; an empty answer
        (the model stopped at once) is an error."""
        empty = [sk.PART_LABELS[p] for p, a in zip(sk.PART_NAMES, answers) if not a.strip()]
        if empty:
            raise InputError(f"the model wrote no text for {', '.join(empty)}; edit the inputs or the seed")
        return fit_word_limit({p: tidy_part_text(a) for p, a in zip(sk.PART_NAMES, answers)})

    def ground_style(self, text: str):
        """Nearest lexicon styles of a style text (GroundingResult), or None without a grounder."""
        text = check_text(text, "the style text")
        if self.style_grounder is None:
            entry = self.style_lexicon.lookup(text)
            if entry is None:
                return None
            from smoogpt.text.grounding import GroundingResult
            return GroundingResult(text, ((entry.name, 1.0),), entry.name, True, True)
        return self.style_grounder.ground(text)

    def ground_content(self, text: str):
        """Nearest known content of a content text (GroundingResult), or None without a grounder."""
        text = check_text(text, "the content text")
        return None if self.content_grounder is None else self.content_grounder.ground(text)

    def reason_style(self, text: str, seed: int = 0, read_phrases: bool = True) -> PartTexts:
        """A style text → part texts: the lexicon entry it names; else, where its phrases
        state body-part qualities or name two styles, read phrase by phrase
        (smoogpt.text.style_reasoning: "proudly, with the chin up" → Proud with "head up";
        read_phrases=False skips this and grounds the text whole); else the entry it lands close
        to; else the model's reasoner. The grounding matches are always attached."""
        from smoogpt.text.style_reasoning import read_style_phrases

        text = check_text(text, "the style text")
        grounding = self.ground_style(text)
        matches = tuple(grounding.matches) if grounding is not None else ()
        if read_phrases and (grounding is None or not grounding.exact):
            read = read_style_phrases(text, self.ground_style, self.style_lexicon, LEXICON_ANSWER_SCORE)
            if read is not None:
                return PartTexts(text, read.parts, "phrases", matches, read.grounded_to, read.understanding)
        if grounding is not None and grounding.known and (grounding.exact or grounding.best_score >= LEXICON_ANSWER_SCORE):
            entry = self.style_lexicon.get(grounding.best)
            return PartTexts(text, dict(entry.parts), "lexicon", matches, entry.name)
        reasoned = self.reason_with_model(text, seed=seed)
        return PartTexts(text, reasoned.parts, "model", matches, None)

    def reason_content(self, text: str, seed: int = 0, grounded: bool = True) -> PartTexts:
        """A content sentence → part texts. Grounded first (smoogpt.text.reasoning): a
        sentence near a known content gets the texts of real takes of it, with the
        sentence's modifiers (direction, turn, side, speed, repeats) written in; a sentence
        outside the data gets a calm standing idle (source "idle") with a "not a known content"
        note naming the nearest known contents; grounded=False asks the model's reasoner."""
        text = check_text(text, "the content text")
        answer = None
        if grounded and self.content_reasoner is not None:
            answer = self.content_reasoner.reason(text)
            if answer.parts is not None:
                u = answer.understanding
                # Modifiers written in may add clauses. A content outside the data ("idle") stands calmly.
                return PartTexts(text, fit_word_limit(answer.parts), "grounded" if u.known else "idle", u.nearest,
                                 u.content, u.to_json())
        grounding = self.ground_content(text)
        reasoned = self.reason_with_model(text, seed=seed, candidates=REASON_CANDIDATES)
        matches = tuple(grounding.matches) if grounding is not None else ()
        understanding = answer.understanding.to_json() if answer is not None else {
            "method": "model", "note": "The language model wrote these texts (grounded reasoning is off).",
            "content": None, "gesture": None, "similarity": matches[0][1] if matches else None,
            "known": bool(grounding is not None and grounding.known), "nearest": [list(m) for m in matches[:3]],
            "modifiers": {}, "edits": []}
        return PartTexts(text, reasoned.parts, "model", matches, grounding.best if grounding is not None else None,
                         understanding)

    # --- step 2: compose ----------------------------------------------------------------
    def compose(self, content_parts: dict, style_parts: dict, seed: int = 0,
                composer: str = DEFAULT_COMPOSER) -> dict[str, str]:
        """Content part texts + style part texts → one conflict-free set of six part texts.

        composer="model": six part-wise prompts (a part's content and style texts plus the
        content's root text) decoded as one batch, the paper's method; "rules" (default):
        the clause rules of smoogpt.text.composition the model was trained to follow
        (deterministic; see DEFAULT_COMPOSER for why they are the default). Either way the
        legs' step grade is one the composed pace and cadence allow
        (`smoogpt.refine.pace.feasible_gait_texts`) and the set stays under the word limit."""
        from smoogpt.lm.decoding import generate_text
        from smoogpt.lm.prompts import compose_part_prompt

        if composer not in COMPOSERS:
            raise InputError(f"composer must be one of {list(COMPOSERS)}, got {composer!r}")
        content_parts = check_parts(content_parts, "content part texts")
        style_parts = check_parts(style_parts, "style part texts")
        if composer == "rules":
            from smoogpt.text.composition import compose_parts

            composed = compose_parts(content_parts, style_parts)
        else:
            prompts = [compose_part_prompt(content_parts, style_parts, p) for p in sk.PART_NAMES]
            composed = self._non_empty(generate_text(self.lm, prompts, max_tokens=MAX_PART_TOKENS, seed=seed))
        # A composed pace, cadence and step length a walk can keep together (a slow walk that
        # steps quickly takes very short steps), under the word limit of a set a person reads.
        return fit_word_limit(feasible_gait_texts(composed))

    # --- step 3: generate ---------------------------------------------------------------
    @property
    def default_generator(self) -> str:
        return DEFAULT_GENERATOR if self.retriever is not None else "lm"

    @property
    def available_generators(self) -> tuple[str, ...]:
        """The GENERATORS this pipeline can run: retrieval needs the part-motion memory, rag also
        a language model trained on the edit task (configs/lm_rag.json)."""
        return tuple(g for g in GENERATORS if self._generator_missing(g) is None)

    def _generator_missing(self, generator: str) -> str | None:
        if generator in RETRIEVING and self.retriever is None:
            return (f"the {generator} generator needs the part-motion memory (assets/memory; "
                    "`python -m smoogpt memory build`)")
        if generator == "rag" and "edit_part" not in (getattr(self.lm, "trained_tasks", None) or ()):
            return ("the rag generator needs a language model trained on the edit task (configs/lm_rag.json, "
                    "`python -m smoogpt memory pairs`); this one was not (docs/lm.md says why the shipped one is not)")
        return None

    def open_content(self, content: str | None) -> str | None:
        """`content` when only the open shards hold it (retrieved and decoded there), else None."""
        if content is None or self.open_retriever is None:
            return None
        bandai = self.retriever.memory.take_contents if self.retriever is not None else ()
        return content if content in self.open_retriever.memory.take_contents and content not in bandai else None

    def memory_style(self, style_name: str | None) -> str | None:
        """The memory's style label for a lexicon style name ("Feminine" → "feminine"), or None."""
        if style_name is None or self.retriever is None:
            return None
        label = style_name.strip().lower().replace(" ", "-")
        return label if label in self.retriever.memory.styles else None

    def upload_retriever(self, features: np.ndarray):
        """A retriever whose candidates are the memory's windows plus those of `features` (a
        request's uploaded style motion, tokenised and described as the memory's train takes
        were; style label UPLOAD_STYLE), or None when the motion is shorter than one window.
        The parts the composition gives to the style can then take the upload's own motion."""
        from smoogpt.memory import PartMemory, Retriever

        key = hashlib.sha256(np.ascontiguousarray(features, dtype=np.float32).tobytes()).hexdigest()
        with self._upload_lock:
            if key in self._upload_retrievers:
                self._upload_retrievers.move_to_end(key)
                return self._upload_retrievers[key]
        own = PartMemory.from_motion(features, self.tokenizer, self.retriever.encoder)
        retriever = None if own is None else Retriever(self.retriever.memory.merged(own), self.retriever.encoder,
                                                       self.tokenizer)
        with self._upload_lock:
            self._upload_retrievers[key] = retriever
            while len(self._upload_retrievers) > UPLOAD_RETRIEVERS_KEPT:
                self._upload_retrievers.popitem(last=False)
        return retriever

    @staticmethod
    def _upload_walking_as_asked(features: np.ndarray, parts: dict) -> np.ndarray:
        """An uploaded style walk that goes another way than the Root text asks forward (a
        giant's walk to the left, a walk backward) re-aimed forward (`paths.walk_forward`), so
        its windows pass retrieval's travel filter and can give the body; otherwise `features`.
        Measured on bench all's motion-heldout references: the giant walks that walked had
        been filtered out, and the body came from a wrong seen style."""
        from smoogpt.memory.retrieval import travel_signature
        from smoogpt.refine.paths import walk_forward
        from smoogpt.text.composition import split_clauses

        asked = set()
        for clause in split_clauses("root", parts.get("root") or ""):
            asked |= travel_signature(clause.text)
        if asked != {("travel", "forward")}:
            return features
        walked, report = walk_forward(joints_from_features(features))
        if report is None:
            return features
        edited = features_from_joints(walked)          # one frame fewer: repeat the last one
        return np.concatenate([edited, edited[-1:]]).astype(np.float32)

    def _style_hint(self, style: PartTexts) -> str | None:
        """The memory style a reasoned style names: its lexicon entry, or an upload's nearest style."""
        if style.grounded_to is not None:
            return self.memory_style(style.grounded_to)
        nearest = ((style.understanding or {}).get("details") or {}).get("nearest_style")
        return self.memory_style(nearest[0][0]) if nearest else None

    def num_tokens(self, seconds: float) -> int:
        return max(1, int(round(check_seconds(seconds) * sk.FPS / self.frames_per_token)))

    def generate(self, parts: dict | None, seconds: float = 6.0, seed: int = 0, global_text: str | None = None,
                 keep_tokens: dict | None = None, regenerate: list[str] | tuple[str, ...] | None = None,
                 style_motion=None, style_hint: str | None = None, content_hint: str | None = None,
                 config: GenerationConfig | None = None, style_name: str | None = None,
                 style_clauses: dict | None = None, **settings) -> Generation:
        """Part texts → motion, made as `config` says (GenerationConfig; keyword `settings`
        such as generator="lm" or pace_control=False override it).

        With keep_tokens and regenerate, only the listed parts are generated again; the
        others keep exactly the given tokens. parts=None with a global_text generates from the
        global sentence alone (every part text masked), the task the global-text baseline
        runs. style_motion: the style adapter's reference (with config.style_guidance > 0), and with
        retrieval its own windows join the candidates (config.upload_candidates; they, then the
        style it is nearest to, win within UPLOAD_STYLE_MARGIN);
        style_hint: a memory style preferred among equally matching windows (`memory_style`);
        content_hint: a memory content preferred after it (the content a sentence was grounded
        to), with config.content_prior on. style_name: the memory style whose real takes bound
        the constraints' targets (smoogpt.refine.style_bands; default: style_hint when it names one).
        style_clauses: per part, the clauses of `parts` a style brought (stylize marks them,
        smoogpt.text.composition.style_clauses): retrieval weighs them above the content's.
        The settings (GenerationConfig): generator "retrieval" (real part motion from the
        memory, default when one is loaded) or "lm" (the language model); pace_control
        rescales the decoded walk's stride (and a hurried cadence) to the pace and step length
        the root and leg texts name (smoogpt.refine.pace); constraints enforce the texts'
        claims the motion does not meet: poses, the describer's graded qualities and kicks or
        punches (smoogpt.refine.constraints and .graded; what was enforced is in
        Generation.constraints)."""
        config = (config or DEFAULT_GENERATION).with_settings(**settings)
        if style_name is None and isinstance(style_hint, str):
            style_name = style_hint
        use_diffusion, temperature, top_k = config.use_diffusion, config.temperature, config.top_k
        style_guidance, pace_control, constraints = config.style_guidance, config.pace_control, config.constraints
        timings: dict[str, float] = {}
        if parts is None:   # whole-body generation from the global sentence alone (the baseline)
            if global_text is None:
                raise InputError("generate needs part texts, or a global text when parts is None")
            parts = {p: None for p in sk.PART_NAMES}
        else:
            parts = check_parts(parts)
        if global_text is not None:
            global_text = check_text(global_text, "the global text")
        fixed = None
        regenerated = tuple(sk.PART_NAMES)
        if keep_tokens is not None or regenerate is not None:
            if keep_tokens is None or regenerate is None:
                raise InputError("partial regeneration needs both keep_tokens and regenerate")
            unknown = [p for p in regenerate if p not in sk.PART_NAMES]
            if unknown or not regenerate:
                raise InputError(f"regenerate must list some of {list(sk.PART_NAMES)}, got {list(regenerate)}")
            lengths = {len(np.asarray(keep_tokens[p])) for p in sk.PART_NAMES if p in keep_tokens}
            if len(lengths) != 1 or any(p not in keep_tokens for p in sk.PART_NAMES):
                raise InputError("keep_tokens must hold six token streams of one length")
            length = lengths.pop()
            fixed = {p: torch.as_tensor(np.asarray(keep_tokens[p])) for p in sk.PART_NAMES if p not in regenerate}
            regenerated = tuple(p for p in sk.PART_NAMES if p in regenerate)
        # An action in place asked "quickly" / "slowly" (smoogpt.refine.tempo): rate × as many
        # tokens are made and played back at the rate. Kept tokens are that motion already.
        tempo = action_tempo(parts) if pace_control and any(parts.values()) else None
        if fixed is not None:
            clip_length = tempo.played_length(length) if tempo else length
            seconds = clip_length * self.frames_per_token / sk.FPS
        else:
            clip_length = self.num_tokens(seconds)
            length = tempo.source_length(clip_length) if tempo else clip_length
        style_features = None
        if style_motion is not None:
            style_features = self.load_motion(style_motion).features

        generator = self.default_generator if config.generator is None else config.generator
        missing = self._generator_missing(generator)
        if missing:
            raise InputError(missing)
        if generator in RETRIEVING and any(parts[p] is None for p in sk.PART_NAMES):
            generator = "lm"    # a global sentence alone has no part texts to retrieve by
        retrieval = None
        # A content composed from parts (smoogpt.refine.composed): its body is retrieved by the
        # body's texts (the calm idle, a jump), and the composed parts are made after decoding.
        composer = COMPOSED_CONTENTS.get(content_hint) if generator in RETRIEVING and fixed is None else None
        retrieval_parts = parts if composer is None else composer.body_texts(parts)
        # A content only the open shards hold: every part from its windows, decoded by their tokenizer.
        locked = (self.open_content(composer.body_content if composer is not None else content_hint)
                  if generator in RETRIEVING else None)
        codec = self.open_tokenizer if locked is not None else self.tokenizer
        with Timer(timings, "generate_tokens"):
            if generator in RETRIEVING:
                todo = tuple(p for p in sk.PART_NAMES if fixed is None or p not in fixed)
                retriever = self.retriever
                style_margin = None     # retrieval's STYLE_MARGIN
                if locked is not None:
                    retriever = self.open_retriever
                elif style_features is not None and config.upload_candidates:
                    with_upload = self.upload_retriever(self._upload_walking_as_asked(style_features, parts))
                    if with_upload is not None:   # the upload's windows win ties: it is the style asked for
                        # then the memory style it is nearest to, for the parts the upload does not give
                        retriever = with_upload
                        style_hint = (UPLOAD_STYLE,) + ((style_hint,) if isinstance(style_hint, str) else ())
                        style_margin = UPLOAD_STYLE_MARGIN
                found = retriever.retrieve(retrieval_parts, length, seed=seed or 0, style=style_hint,
                                           content=content_hint if config.content_prior else None,
                                           # (an open shard's takes have no styles to pick: unmeasured there)
                                           emphasis=style_clauses if locked is None else None,
                                           require_content=locked,
                                           only=None if fixed is None else todo,
                                           # the style strength weighs the named style's windows
                                           style_margin=(style_margin if config.style_strength == 1.0 else
                                                         (style_margin or STYLE_MARGIN) * config.style_strength))
                tokens = {p: (fixed[p].cpu().numpy().astype(np.int64) if fixed is not None and p in fixed
                              else np.asarray(found.tokens[p], dtype=np.int64)) for p in sk.PART_NAMES}
                retrieval = found.to_json()
                if generator == "rag":
                    tokens = self._rag_tokens(parts, tokens, fixed, temperature, top_k, seed)
            else:
                tokens = self._lm_tokens(parts, global_text, length, fixed, temperature, top_k, seed)
        with torch.no_grad():
            with Timer(timings, "latents"):
                latents = codec.latents({p: torch.from_numpy(t) for p, t in tokens.items()})
            applied = False
            # The head was trained on the language model's corrupted tokens. On retrieved tokens it
            # does not help (bench fidelity: prompt suite 0.863 with it, 0.871 without; read-back
            # 0.547 / 0.558) and it can break a real window (a slow walk came out backward), so
            # retrieval decodes the real codes as they are.
            if use_diffusion and self.diffusion is not None and generator == "lm":
                with Timer(timings, "diffusion"):
                    latents = self.diffusion.refine(latents, seed=seed, style_features=style_features,
                                                    guidance=style_guidance)
                applied = True
            with Timer(timings, "decode"):
                features = codec.decode_latents(latents, hold_end=held_end(tokens)).cpu().numpy().astype(np.float32)
        with Timer(timings, "joints"):
            joints = joints_from_features(features)
        # Where the decoded body stands and faces at frame 0, from the pelvis and hips alone: the
        # later steps re-canonicalise through the features, whose facing also reads the shoulders,
        # so an edited arm would turn (and at the end of a walk, move) the whole motion.
        anchor = hip_frame(joints)
        if tempo is not None:
            with Timer(timings, "tempo"):
                played = play_at_tempo(joints, tempo.rate, clip_length * self.frames_per_token)
                edited = features_from_joints(played)        # one frame fewer: repeat the last one
                features = np.concatenate([edited, edited[-1:]]).astype(np.float32)
                joints = joints_from_features(features)
        pace = None
        if pace_control and any(parts.values()):
            with Timer(timings, "pace"):
                controlled, report = control_pace(joints, parts)
                if controlled is not joints:
                    edited = features_from_joints(controlled)   # one frame fewer: repeat the last one
                    features = np.concatenate([edited, edited[-1:]]).astype(np.float32)
                    joints = joints_from_features(features)
                pace = report.to_json()
        # The path the Root text names (a circle, steps or a turn on the spot, side-steps), which
        # no take in the memory walks, imposed on the gait it gave (smoogpt.refine.paths); a
        # Root text without one leaves the joints as they are.
        path = None
        if parts.get("root"):
            from smoogpt.refine.paths import hold_in_place, impose_path

            with Timer(timings, "path"):
                walked, path_report = impose_path(joints, parts["root"])
                held = None
                if path_report is None:     # a root that stays, drifting away (a decoded squat): held where it began
                    walked, held = hold_in_place(walked, parts["root"])
                if walked is not joints:
                    edited = features_from_joints(walked)      # one frame fewer: repeat the last one
                    features = np.concatenate([edited, edited[-1:]]).astype(np.float32)
                    joints = joints_from_features(features)
                path = held if path_report is None else path_report.to_json()
        # A content composed from parts (a clap on the calm idle, a hop from a jump): its parts made here.
        composed = None
        if composer is not None:
            with Timer(timings, "composed_parts"):
                joints, composed = composer.apply(joints, parts)
        # The last step: the text constraints, then the one rigid fit every output is written from.
        # A real window of an open content already does what its content's texts say (they describe
        # one of its segments): only the clauses the style or the user added, and the event the
        # content is, are claims to enforce.
        claimed = parts
        if locked is not None and self.content_reasoner is not None and content_hint in self.content_reasoner.templates:
            claimed = added_clauses(parts, self.content_reasoner.templates[content_hint].parts)
        if style_name is not None and config.style_strength != 1.0:
            # the style's signature scaled about normal (smoogpt.refine.constraints.scale_signature)
            from smoogpt.refine.constraints import scale_signature

            with Timer(timings, "style_strength"):
                joints = scale_signature(joints, style_name, config.style_strength)
        # Decoded feet slide where the real take's stood (the root and the legs are separate token
        # streams): a foot on the floor is held there; nothing that does not slide moves.
        feet = None
        if config.hold_feet:
            with Timer(timings, "hold_feet"):
                joints, hold = hold_sliding_feet(joints)
            feet = hold.to_json()
        features, joints, constraint_report = finalise_motion(joints, claimed if constraints else None, timings,
                                                              style=style_name, strength=config.style_strength)
        joints = place_like(joints, anchor)
        return Generation(parts, tokens, features, joints, float(seconds), int(seed), applied, regenerated, timings,
                          pace, generator, retrieval, constraint_report,
                          None if tempo is None else {**tempo.to_json(), "source_tokens": int(length),
                                                      "clip_tokens": int(clip_length),
                                                      "source_seconds": length * self.frames_per_token / sk.FPS},
                          path=path, composed=composed, feet=feet)

    def _rag_tokens(self, parts, references, fixed, temperature, top_k, seed) -> dict[str, np.ndarray]:
        """One "edit the reference <part> motion" prompt per part: its text and the stream
        retrieval found for it; the model keeps or changes it. Fixed parts are not decoded."""
        from smoogpt.lm.decoding import generate_part_motion
        from smoogpt.lm.prompts import edit_part_prompt

        tokens = {}
        for index, part in enumerate(sk.PART_NAMES):
            reference = np.asarray(references[part], dtype=np.int64)
            if fixed is not None and part in fixed:
                tokens[part] = reference
                continue
            prompt = edit_part_prompt(part, parts[part], reference, self.lm.vocab)
            stream = generate_part_motion(self.lm, [prompt], part, len(reference), temperature=temperature,
                                          top_k=top_k, seed=None if seed is None else seed + 7919 * index)
            tokens[part] = stream[0].cpu().numpy().astype(np.int64)
        return tokens

    def _lm_tokens(self, parts, global_text, length, fixed, temperature, top_k, seed) -> dict[str, np.ndarray]:
        """One "generate the <part> motion" prompt per part, from its text (or, for the
        global-text baseline, from the global sentence); fixed parts are not decoded."""
        from smoogpt.lm.decoding import generate_part_motion
        from smoogpt.lm.prompts import text_to_part_prompt

        tokens = {}
        for index, part in enumerate(sk.PART_NAMES):
            if fixed is not None and part in fixed:
                tokens[part] = fixed[part].cpu().numpy().astype(np.int64)
                continue
            source_text = parts[part] if parts[part] is not None else global_text
            prompt = text_to_part_prompt(part, source_text, length)
            stream = generate_part_motion(self.lm, [prompt], part, length, temperature=temperature,
                                          top_k=top_k, seed=None if seed is None else seed + 7919 * index)
            tokens[part] = stream[0].cpu().numpy().astype(np.int64)
        return tokens

    # --- the whole chain ----------------------------------------------------------------
    def stylize(self, content: str | None = None, style: str | None = None, content_motion=None,
                style_motion=None, seconds: float = 6.0, seed: int = 0, config: GenerationConfig | None = None,
                **settings) -> Stylization:
        """Content (text or motion) + style (text or motion) → stylized motion, all intermediates
        kept; made as `config` says (keyword `settings` override it, as in `generate`)."""
        config = (config or DEFAULT_GENERATION).with_settings(**settings)
        timings: dict[str, float] = {}
        if (content is None) == (content_motion is None):
            raise InputError("give the content as text or as a motion (exactly one)")
        if (style is None) == (style_motion is None):
            raise InputError("give the style as text or as a motion (exactly one)")
        check_seconds(seconds)
        with Timer(timings, "reason"):
            content_texts = (self.reason_content(content, seed=seed) if content is not None
                             else self.reason_motion(content_motion, seed=seed))
            style_texts = (self.reason_style(style, seed=seed) if style is not None
                           else self.reason_motion(style_motion, seed=seed))
        content_only = config.style_strength == 0      # the style's texts and priors dropped
        with Timer(timings, "compose"):
            composed = (dict(content_texts.parts) if content_only else
                        self.compose(content_texts.parts, style_texts.parts, seed=seed, composer=config.composer))
            if content_texts.source == "idle":
                composed = calm_idle(composed, content_texts.parts)
            composed = keep_the_action(composed, content_texts.parts, content_texts.grounded_to)
        from smoogpt.text.composition import style_clauses as brought_clauses
        generation = self.generate(composed, seconds=seconds, seed=seed, style_motion=style_motion,
                                   style_hint=(self._style_hint(style_texts) if config.style_prior and not content_only
                                               else None),
                                   style_name=None if content_only else self._style_hint(style_texts),
                                   content_hint=content_texts.grounded_to,
                                   # without the style prior, retrieval reads the style from the clauses it
                                   # brought (a text style's). With it, a held-out style (no memory windows)
                                   # gained nothing from them (bench all text-heldout SRA-L 0.73 either way)
                                   # and lost content (R-P top-3 0.43 -> 0.33).
                                   style_clauses=(brought_clauses(composed, content_texts.parts, style_texts.parts)
                                                  if style is not None and not content_only and not config.style_prior
                                                  else None),
                                   config=config)
        timings.update(generation.timings)
        timings["total"] = round(sum(v for k, v in timings.items() if k != "total"), 4)
        return Stylization(content_texts, style_texts, composed, generation, timings)
