"""Contents composed from parts: motions no clip holds, made from parts the memory has.

    composer = COMPOSED_CONTENTS["clap"]
    body_texts = composer.body_texts(parts)     # what retrieval fetches the body by
    joints, report = composer.apply(joints, parts)

This is what the body-part text space is for: a clap is a calm stance (the memory's idle)
with both hands meeting in front of the chest again and again; a hop on one foot is a jump's
root and jumping leg with the other leg held bent off the ground; kneeling on one knee is a
stance whose legs are posed by inverse kinematics with one knee on the floor; a jumping jack
is the real jumping jack's root, trunk and legs with both arms swung over the head in time with
the feet (decoded, the real arms stayed at shoulder height). Every edit keeps
the bone lengths (two-bone IK for elbows and knees, rigid shifts of whole chains), and the
report says which parts came from where.

Written by hand: no library composes body-part motions from a text's parts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.motion.gait import two_bone_ik
from smoogpt.motion.representation import forward_directions

J = sk.JOINT_INDEX
SIDES = ("left", "right")
UP = np.array([0.0, 1.0, 0.0])
CLAP_HZ = 2.0                 # claps a second (applause runs at 2–4 Hz)
CLAP_FORWARD = 0.30           # m: the hands meet this far in front of the chest ...
CLAP_BELOW_CHEST = 0.05       # ... this far below it
CLAP_OPEN = 0.40              # m: the wrists' distance with the hands apart
CLAP_CLOSED = 0.04            # m: ... and when they meet
HOP_HELD_BACK = 0.30          # m: the held foot behind its hip ...
HOP_HELD_UP = 0.30            # m: ... and this far above the standing leg's ankle
KNEEL_SECONDS = 1.0           # going down onto the knee
KNEEL_FOOT_FORWARD = 0.45     # m: the front foot ahead of its hip
KNEEL_CLEARANCE = 0.04        # m: the kneeling knee above the floor
SIT_START_SECONDS = 0.5       # standing before sitting down ...
SIT_SECONDS = 1.5             # ... then going down onto the seat over this
SIT_SEAT_HEIGHT = 0.42        # m: the seat above the toe joints' floor (about 3 cm above the ground): a 0.45 m chair
SIT_PELVIS_ABOVE_SEAT = 0.08  # m: the pelvis joint above the seat it sits on
SIT_LEAN_DEG = 30.0           # the trunk leans forward this far halfway down (the weight over the feet) ...
SIT_SEATED_LEAN_DEG = 5.0     # ... and sits nearly upright
JACK_ARM_DEG = (15.0, 170.0)  # a jumping jack's arms, from the vertical: at the sides with the feet together,
                              # above the head with the feet apart (the tokenizer kept them at shoulder height)
JACK_SMOOTHING_S = 0.05       # σ of the feet's spread that drives the arms


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True).clip(1e-9)


def _bone(joints: np.ndarray, a: str, b: str) -> np.ndarray:
    return np.linalg.norm(joints[:, J[b]] - joints[:, J[a]], axis=-1)


def _floor(joints: np.ndarray) -> float:
    feet = joints[:, [J["left_ankle"], J["right_ankle"], J["left_foot"], J["right_foot"]], 1]
    return float(np.percentile(feet.min(axis=1), 2))


def _pose_arm(out: np.ndarray, side: str, wrist: np.ndarray, pole: np.ndarray) -> None:
    shoulder = out[:, J[f"{side}_shoulder"]]
    upper, fore = _bone(out, f"{side}_shoulder", f"{side}_elbow"), _bone(out, f"{side}_elbow", f"{side}_wrist")
    reach = wrist - shoulder
    distance = np.linalg.norm(reach, axis=-1, keepdims=True)
    wrist = shoulder + reach * np.minimum(1.0, (upper + fore)[:, None] * 0.999 / distance.clip(1e-9))
    elbow = two_bone_ik(shoulder, wrist, shoulder + pole, upper, fore, pole)
    out[:, J[f"{side}_elbow"]] = elbow
    out[:, J[f"{side}_wrist"]] = wrist


def _leg_bones(out: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
    return _bone(out, f"{side}_hip", f"{side}_knee"), _bone(out, f"{side}_knee", f"{side}_ankle")


def _pose_leg(out: np.ndarray, side: str, ankle: np.ndarray, pole: np.ndarray,
              bones: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """Knee by two-bone IK towards `pole`, the ankle to `ankle` (clamped to the leg's reach),
    the foot carried along rigidly with the ankle. bones: (thigh, shin) lengths, measured before
    the hips were moved (after, hip → knee is no longer the thigh)."""
    hip = out[:, J[f"{side}_hip"]]
    thigh, shin = bones if bones is not None else _leg_bones(out, side)
    reach = ankle - hip
    distance = np.linalg.norm(reach, axis=-1, keepdims=True)
    ankle = hip + reach * np.minimum(1.0, (thigh + shin)[:, None] * 0.999 / distance.clip(1e-9))
    foot_offset = out[:, J[f"{side}_foot"]] - out[:, J[f"{side}_ankle"]]
    out[:, J[f"{side}_knee"]] = two_bone_ik(hip, ankle, hip + pole, thigh, shin, pole)
    out[:, J[f"{side}_ankle"]] = ankle
    out[:, J[f"{side}_foot"]] = ankle + foot_offset


@dataclass(frozen=True)
class ComposedContent:
    """A content made from parts: the texts the body is retrieved by, the memory content it is
    locked to (None: the calm idle texts), and the edit that makes the rest."""

    name: str
    parts: dict[str, str]                   # the content's own six texts (shown, editable)
    body: dict[str, str]                    # the texts retrieval fetches the body by
    body_content: str | None = None         # a memory content the body must come from
    edited: tuple[str, ...] = ()            # parts the composer makes
    sources: dict[str, str] = field(default_factory=dict)

    def body_texts(self, parts: dict[str, str]) -> dict[str, str]:
        """The request's texts with the composed parts' texts replaced by the body's."""
        return {p: (self.body[p] if p in self.edited or p in self.body_override else parts[p]) for p in sk.PART_NAMES}

    @property
    def body_override(self) -> tuple[str, ...]:
        return tuple(p for p in sk.PART_NAMES if self.parts[p] != self.body[p])

    def apply(self, joints: np.ndarray, parts: dict[str, str] | None = None) -> tuple[np.ndarray, dict]:
        """The composed parts made on `joints`, as the request's texts `parts` say (the side a hop
        stands on, the knee a kneel goes down on); without them, as the content's own texts."""
        out = np.array(joints, dtype=np.float64, copy=True)
        parts = self.parts if parts is None else parts
        if self.name == "clap":
            out = _clap(out)
        elif self.name == "hop":
            out = _hop(out, parts)
        elif self.name == "kneel":
            out = _kneel(out, parts)
        elif self.name == "sit down":
            out = _sit_down(out)
        elif self.name == "jumping jacks":
            out = _jumping_jack_arms(out)
        return out.astype(np.float32), {"content": self.name, "parts_made": list(self.edited),
                                        "from": dict(self.sources)}


def _clap(out: np.ndarray) -> np.ndarray:
    forward = forward_directions(out)
    chest = out[:, J["spine3"]]
    centre = chest + forward * CLAP_FORWARD - UP * CLAP_BELOW_CHEST
    across = _unit(out[:, J["left_shoulder"]] - out[:, J["right_shoulder"]])
    t = np.arange(len(out)) / sk.FPS
    ramp = np.clip(t / 0.5, 0.0, 1.0)                    # the hands come up over half a second
    gap = CLAP_CLOSED + (CLAP_OPEN - CLAP_CLOSED) * 0.5 * (1.0 + np.cos(2.0 * np.pi * CLAP_HZ * t))
    gap = gap * ramp + CLAP_OPEN * (1.0 - ramp)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        rest = out[:, J[f"{side}_wrist"]]
        target = centre + across * (sign * gap / 2.0)[:, None]
        wrist = rest * (1.0 - ramp)[:, None] + target * ramp[:, None]
        pole = _unit(-UP + across * sign * 0.6)            # elbows down and out
        _pose_arm(out, side, wrist, np.broadcast_to(pole, out[:, 0].shape).copy())
    return out


def _jumping_jack_arms(out: np.ndarray) -> np.ndarray:
    """Both arms swung out to the sides and up over the head in time with the feet: the feet's
    spread (ankle distance across the body, from its 10th to its 90th percentile) sets each
    arm's angle from the vertical (`JACK_ARM_DEG`), in the body's frontal plane."""
    from scipy.ndimage import gaussian_filter1d

    across = out[:, J["left_hip"]] - out[:, J["right_hip"]]
    across[:, 1] = 0.0                        # level: a tilted pelvis would tilt one arm up, the other down
    across = _unit(across)
    spread = ((out[:, J["left_ankle"]] - out[:, J["right_ankle"]]) * across).sum(-1)
    low, high = np.percentile(spread, [10, 90])
    if high - low < 0.1:                      # the feet hardly part: no jacks to follow
        return out
    phase = gaussian_filter1d(np.clip((spread - low) / (high - low), 0.0, 1.0), JACK_SMOOTHING_S * sk.FPS)
    angle = np.radians(JACK_ARM_DEG[0] + (JACK_ARM_DEG[1] - JACK_ARM_DEG[0]) * _smoothstep_unit(phase))
    forward = forward_directions(out)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        shoulder = out[:, J[f"{side}_shoulder"]]
        length = _bone(out, f"{side}_shoulder", f"{side}_elbow") + _bone(out, f"{side}_elbow", f"{side}_wrist")
        direction = -UP * np.cos(angle)[:, None] + sign * across * np.sin(angle)[:, None]
        wrist = shoulder + direction * (0.97 * length)[:, None]
        _pose_arm(out, side, wrist, _unit(-forward * 0.3 + sign * across))   # elbows back and out
    return out


def _held_side(parts: dict[str, str]) -> str:
    """The leg a "hops on the left foot" text stands on: the other one is held up."""
    for side in SIDES:
        if f"hops on the {side}" in parts.get("root", "") or "held bent off the ground" in parts.get(
                f"{'right' if side == 'left' else 'left'}_leg", ""):
            return side
    return "left"


def _hop(out: np.ndarray, parts: dict[str, str]) -> np.ndarray:
    standing = _held_side(parts)
    held = "right" if standing == "left" else "left"
    forward = forward_directions(out)
    ankle = out[:, J[f"{standing}_ankle"]].copy()
    hip = out[:, J[f"{held}_hip"]]
    target = hip.copy()
    target[:, 1] = ankle[:, 1] + HOP_HELD_UP
    target += -forward * HOP_HELD_BACK
    _pose_leg(out, held, target, forward)
    return out


def _kneel_side(parts: dict[str, str]) -> str:
    for side in SIDES:
        if f"kneels on the {side}" in " ".join(parts.values()):
            return side
    return "left"


def _above_floor(base: np.ndarray, end: np.ndarray, length: np.ndarray, forward: np.ndarray,
                 lowest: float) -> np.ndarray:
    """`end` of a bone from `base`, swung back (against `forward`) where it went below `lowest`,
    its length kept: a shin going down onto the floor lies back along it, not through it."""
    below = end[:, 1] < lowest
    if not below.any():
        return end
    out = end.copy()
    dy = np.maximum(lowest - base[below, 1], -length[below])
    flat = np.sqrt(np.maximum(length[below] ** 2 - dy ** 2, 0.0))
    out[below] = base[below] - forward[below] * flat[:, None] + UP * dy[:, None]
    return out


def _kneel(out: np.ndarray, parts: dict[str, str]) -> np.ndarray:
    down = _kneel_side(parts)
    front = "right" if down == "left" else "left"
    floor = _floor(out)
    forward = forward_directions(out)
    t = np.arange(len(out)) / sk.FPS
    w = np.clip(t / KNEEL_SECONDS, 0.0, 1.0)
    w = w * w * (3.0 - 2.0 * w)                            # ease in and out
    thigh = float(np.median(_bone(out, f"{down}_hip", f"{down}_knee")))
    hip_height = out[:, J[f"{down}_hip"], 1] - floor
    kneeling_hip = KNEEL_CLEARANCE + thigh * 0.97           # the thigh near vertical over the knee
    drop = (hip_height - kneeling_hip).clip(0.0) * w
    upper = [j for j in range(sk.NUM_JOINTS) if j not in
             {J[f"{s}_{n}"] for s in SIDES for n in ("knee", "ankle", "foot")}]
    planted = {s: out[:, J[f"{s}_ankle"]].copy() for s in SIDES}
    feet = {s: out[:, J[f"{s}_foot"]] - out[:, J[f"{s}_ankle"]] for s in SIDES}
    thigh_now = _bone(out, f"{down}_hip", f"{down}_knee")      # before the hips go down without the knees
    front_bones = _leg_bones(out, front)
    out[:, upper, 1] -= drop[:, None]
    # the kneeling leg: the knee goes down to the floor under the hip (set on the thigh's length,
    # not left to the IK's bend), the shin lies back along the floor, the toes behind it
    hip = out[:, J[f"{down}_hip"]]
    shin = _bone(out, f"{down}_knee", f"{down}_ankle")
    standing_knee = out[:, J[f"{down}_knee"]].copy()
    knee_goal = hip - forward * 0.05
    knee_goal[:, 1] = floor + KNEEL_CLEARANCE
    knee = standing_knee * (1.0 - w)[:, None] + knee_goal * w[:, None]
    knee = hip + _unit(knee - hip) * thigh_now[:, None]
    standing_shin = out[:, J[f"{down}_ankle"]] - standing_knee
    lying_shin = -forward * np.sqrt(np.maximum(shin ** 2 - 0.03 ** 2, 1e-6))[:, None] + UP * 0.03
    shin_dir = _unit(standing_shin * (1.0 - w)[:, None] + lying_shin * w[:, None])
    out[:, J[f"{down}_knee"]] = knee
    ankle = _above_floor(knee, knee + shin_dir * shin[:, None], shin, forward, floor + KNEEL_CLEARANCE)
    out[:, J[f"{down}_ankle"]] = ankle
    toe = np.linalg.norm(feet[down], axis=-1)
    toe_dir = _unit(feet[down] * (1.0 - w)[:, None] + (-forward - UP * 0.2) * w[:, None])
    out[:, J[f"{down}_foot"]] = _above_floor(ankle, ankle + toe_dir * toe[:, None], toe, forward, floor)
    # the front leg: the foot planted ahead, the knee bent up and forward
    hip = out[:, J[f"{front}_hip"]]
    ahead = hip + forward * KNEEL_FOOT_FORWARD
    ahead[:, 1] = planted[front][:, 1]
    ankle = planted[front] * (1.0 - w)[:, None] + ahead * w[:, None]
    _pose_leg(out, front, ankle, forward, front_bones)
    out[:, J[f"{front}_foot"]] = out[:, J[f"{front}_ankle"]] + feet[front]
    return out


def _rotate_about(points: np.ndarray, centre: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(T, K, 3) points turned about per-frame unit axes (T, 3) through centres (T, 3) by angles (T,)
    (Rodrigues' formula)."""
    v = points - centre[:, None]
    k = axis[:, None]
    cos, sin = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    return (centre[:, None] + v * cos + np.cross(k, v) * sin
            + k * np.sum(k * v, axis=-1, keepdims=True) * (1.0 - cos))


def _sit_down(out: np.ndarray) -> np.ndarray:
    """Sitting down on a chair behind: the feet stay planted, the pelvis goes back and down onto
    the seat (thighs level, shins upright) while the trunk leans forward over the feet and
    straightens again; the knees follow by two-bone IK."""
    floor = _floor(out)
    forward = forward_directions(out)
    t = np.arange(len(out)) / sk.FPS
    w = _smoothstep_unit((t - SIT_START_SECONDS) / SIT_SECONDS)
    lean = np.radians(SIT_SEATED_LEAN_DEG * w + (SIT_LEAN_DEG - SIT_SEATED_LEAN_DEG) * np.sin(np.pi * w))
    legs = {J[f"{s}_{n}"] for s in SIDES for n in ("knee", "ankle", "foot")}
    upper = [j for j in range(sk.NUM_JOINTS) if j not in legs]
    planted = {s: out[:, J[f"{s}_ankle"]].copy() for s in SIDES}
    feet = {s: out[:, J[f"{s}_foot"]] - out[:, J[f"{s}_ankle"]] for s in SIDES}
    thigh = float(np.median([_bone(out, f"{s}_hip", f"{s}_knee") for s in SIDES]))
    bones = {s: _leg_bones(out, s) for s in SIDES}
    pelvis = out[:, J["pelvis"]]
    # Seated: the hips a thigh's length behind the ankles (the knees above them), at the seat.
    ankles = 0.5 * (planted["left"] + planted["right"])
    along = np.sum((pelvis - ankles) * forward, axis=-1)            # the pelvis ahead of the ankles now
    back = (thigh + along)[:, None] * forward
    down = (pelvis[:, 1] - floor - SIT_SEAT_HEIGHT - SIT_PELVIS_ABOVE_SEAT).clip(0.0)
    shift = -back * w[:, None] - UP * (down * w)[:, None]
    out[:, upper] += shift[:, None]
    # The trunk (spine and above) leans forward about the pelvis: about the body's left axis.
    trunk = [j for j in upper if j not in (J["pelvis"], J["left_hip"], J["right_hip"])]
    left = _unit(np.cross(UP, forward))
    out[:, trunk] = _rotate_about(out[:, trunk], out[:, J["pelvis"]], left, lean)
    for side in SIDES:
        _pose_leg(out, side, planted[side], forward, bones[side])
        out[:, J[f"{side}_foot"]] = out[:, J[f"{side}_ankle"]] + feet[side]
    return out


def _smoothstep_unit(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


_IDLE = {"root": "stays in place", "backbone": "upright", "left_arm": "hangs relaxed at the side",
         "right_arm": "hangs relaxed at the side", "left_leg": "stands still, leg straight",
         "right_leg": "stands still, leg straight"}
COMPOSED_CONTENTS = {
    "sit down": ComposedContent(
        "sit down", {**_IDLE, "root": "sits down", "left_leg": "seated with the knee bent",
                     "right_leg": "seated with the knee bent"},
        _IDLE, None, ("root", "backbone", "left_leg", "right_leg"),
        {"body": "the memory's calm standing idle", "sitting": "made here: the pelvis back and down onto a "
         f"{SIT_SEAT_HEIGHT:g} m seat, the trunk leaning forward and straightening, the feet planted "
         "(two-bone IK for the knees)"}),
    "clap": ComposedContent(
        "clap", {**_IDLE, "left_arm": "hands meet in front of the chest several times",
                 "right_arm": "hands meet in front of the chest several times"},
        _IDLE, None, ("left_arm", "right_arm"),
        {"body": "the memory's calm standing idle", "arms": "made here: both hands meet in front of the chest, "
                                                            f"{CLAP_HZ:g} times a second (two-bone IK)"}),
    "hop": ComposedContent(
        "hop", {"root": "hops on the left foot several times", "backbone": "upright",
                "left_arm": "moderate swing", "right_arm": "moderate swing",
                "left_leg": "both feet leave the ground together", "right_leg": "held bent off the ground"},
        {"root": "jumps up and down on the spot", "backbone": "upright", "left_arm": "moderate swing",
         "right_arm": "moderate swing", "left_leg": "both feet leave the ground together",
         "right_leg": "both feet leave the ground together"},
        "jump", ("right_leg",),
        {"body": "a real jump's root, trunk, arms and jumping leg (open shard)",
         "held leg": "made here: held bent off the ground behind its hip (two-bone IK)"}),
    "jumping jacks": ComposedContent(
        "jumping jacks", {"root": "does jumping jacks", "backbone": "upright",
                          "left_arm": "swings the arm out to the side and above the head with each jump",
                          "right_arm": "swings the arm out to the side and above the head with each jump",
                          "left_leg": "jumps the feet apart and together", "right_leg": "jumps the feet apart and together"},
        {"root": "does jumping jacks", "backbone": "upright", "left_arm": "hangs relaxed at the side",
         "right_arm": "hangs relaxed at the side", "left_leg": "jumps the feet apart and together",
         "right_leg": "jumps the feet apart and together"},
        "jumping jacks", ("left_arm", "right_arm"),
        {"body": "a real jumping jack's root, trunk and legs (open shard)",
         "arms": "made here: out to the sides and over the head in time with the feet (two-bone IK)"}),
    "kneel": ComposedContent(
        "kneel", {**_IDLE, "left_leg": "kneels on the left knee", "right_leg": "knee bent, foot planted in front"},
        _IDLE, None, ("left_leg", "right_leg"),
        {"body": "the memory's calm standing idle, lowered", "legs": "made here: the left knee on the floor, the "
                                                                     "right foot planted ahead (two-bone IK)"}),
}
