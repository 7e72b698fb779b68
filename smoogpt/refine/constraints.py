"""Text constraints: what a part text claims, checked on the generated motion and, where
the motion does not meet it, enforced by a kinematic edit that keeps bone lengths and
leaves the legs (and so the planted feet) alone.

    claims = parse_claims(parts)                       # [Claim(part, clause, quantity, low, high, share)]
    joints, report = enforce_claims(joints, parts)     # (T, 22, 3) → (T, 22, 3), ConstraintReport

Why: neither generator reads every clause. The language model ignores most of them, and a
retrieved real window matches a composed text only as far as the memory has such a take
(no train take walks with both arms held out forward). Pace and step length have their own
edit (`smoogpt.refine.pace`); this module covers posture and arm claims, each a kinematic
range in the describer's own terms and thresholds (`smoogpt.text.kinematics.Thresholds`):

| clause (part) | quantity | range |
|---|---|---|
| leans forward strongly / slightly (about N degrees) (backbone) | trunk pitch, pelvis → neck from vertical | N ± 7, or the describer's band |
| upright (backbone) | trunk pitch | [-6, 10) degrees |
| raised above the head (arm) | wrist above the head joint | ≥ 0.02 m |
| hand at chest / shoulder height (arm) | (wrist − shoulder) height / arm length | the describer's level band |
| extended / stretched forward (arm) | forward reach / arm length | ≥ 0.7 |
| extended / stretched to the side (arm) | outward reach / arm length | ≥ 0.7 |

A claim holds when its quantity lies in range on at least `share` of the frames (0.5 for
the trunk's median lean, 0.6 for an arm; 0.8 where the text says the pose is held).
Enforcement, per failing claim:
- the trunk: the upper body (spine and everything above it, arms included) turns about the
  pelvis around the body's lateral axis, frame by frame, by what brings the pitch into the
  range (smoothed in time): a rigid turn, so every bone keeps its length;
- an arm: the wrist goes to the pose the claim names (above the head, forward or out to the
  side at chest height, or its own direction at the asked height), and the elbow is placed
  by two-bone IK (`smoogpt.motion.gait.two_bone_ik`) bending the way it bent before, so the
  upper arm and forearm keep their lengths.
Root and legs are never moved. (An optimisation of the part decoders' latents was tried
first: 60 Adam steps through the six decoders took 27-57 s for a 6-s clip on this CPU.)

Written by hand: no library turns body-part clauses into kinematic edits.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from smoogpt import skeleton as sk
from smoogpt.text.kinematics import THRESHOLDS

HELD_SHARE, DEFAULT_SHARE = 0.8, 0.6
ABOVE_HEAD_MARGIN = 0.02
LEAN_SMOOTHING_FRAMES = 3.0
# Poses an arm claim puts the wrist in: direction from the shoulder in the body frame
# (forward, up, outward), at this share of the arm's length (nearly straight).
REACH = 0.96
ABOVE_HEAD_DIRECTION = (0.15, 1.0, 0.1)
CHEST_HEIGHT = -0.28       # (wrist − shoulder) height / arm length: inside the chest band

J = sk.JOINT_INDEX


@dataclass(frozen=True)
class Claim:
    """One checkable claim of a part text."""

    part: str
    clause: str
    quantity: str        # "lean_deg", "above_head", "hand_level", "reach_forward", "reach_side"
    low: float
    high: float
    share: float

    @property
    def side(self) -> str | None:
        return self.part.split("_")[0] if self.part.endswith("_arm") else None

    def to_json(self) -> dict:
        return {"part": self.part, "clause": self.clause, "quantity": self.quantity,
                "range": [None if not np.isfinite(self.low) else round(self.low, 3),
                          None if not np.isfinite(self.high) else round(self.high, 3)], "share": self.share}


_DEGREES = re.compile(r"about (\d+) degrees")


def _lean_claim(text: str) -> tuple[float, float] | None:
    th = THRESHOLDS
    degrees = _DEGREES.search(text)
    if re.search(r"\bleans (?:forward strongly|far forward)\b", text):
        if degrees:
            n = float(degrees.group(1))
            return max(th.lean_strong_deg, n - 7.0), n + 7.0
        return th.lean_strong_deg, 60.0
    if re.search(r"\bleans (?:forward slightly|a little forward|forward)\b", text):
        if degrees:
            n = float(degrees.group(1))
            return max(th.lean_slight_deg, n - 5.0), min(th.lean_strong_deg, n + 5.0)
        return th.lean_slight_deg, th.lean_strong_deg
    if re.search(r"^(?:upright|straightens up|keeps the back upright|holds the torso upright)$", text):
        return th.lean_back_deg, th.lean_slight_deg
    return None


def parse_claims(parts: dict[str, str]) -> list[Claim]:
    """The checkable claims of six part texts (clauses the table in the module docstring covers)."""
    from smoogpt.text.composition import split_clauses

    th = THRESHOLDS
    claims = []
    for clause in split_clauses("backbone", parts.get("backbone") or ""):
        lean = _lean_claim(clause.text)
        if lean is not None:
            claims.append(Claim("backbone", clause.text, "lean_deg", lean[0], lean[1], 0.5))
    for part in ("left_arm", "right_arm"):
        text = parts.get(part) or ""
        held = bool(re.search(r"\b(held still|holds|keeps|does not move)\b", text))
        share = HELD_SHARE if held else DEFAULT_SHARE
        for clause in split_clauses(part, text):
            t = clause.text
            if re.search(r"\braised above the head\b|\b(?:holds|keeps|raises|lifts) the \w+ (?:hand|arm) "
                         r"(?:raised )?above the head\b|^above the head$", t):
                claims.append(Claim(part, t, "above_head", ABOVE_HEAD_MARGIN, np.inf, share))
            elif re.search(r"\bat chest height\b", t):
                claims.append(Claim(part, t, "hand_level", th.level_chest, th.level_shoulder, share))
            elif re.search(r"\bat shoulder height\b", t):
                claims.append(Claim(part, t, "hand_level", th.level_shoulder, 0.35, share))
            if re.search(r"\b(?:extended|stretched(?: out)?|arm stretched) forward\b", t):
                claims.append(Claim(part, t, "reach_forward", th.reach_forward, np.inf, share))
            elif re.search(r"\b(?:extended|stretched(?: out)?|arm stretched) to the side\b", t):
                claims.append(Claim(part, t, "reach_side", th.reach_side, np.inf, share))
    return claims


# --- measuring ---------------------------------------------------------------------------
def _subtree(root: str) -> list[int]:
    out = [J[root]]
    for j in range(sk.NUM_JOINTS):
        if sk.PARENTS[j] in out and j not in out:
            out.append(j)
    return out


UPPER_BODY = _subtree("spine1")


@dataclass
class _Frame:
    forward: np.ndarray      # (T, 3) horizontal unit
    up: np.ndarray           # (3,)
    left: np.ndarray         # (T, 3) the performer's left


def _frame(joints: np.ndarray) -> _Frame:
    from smoogpt.motion.representation import forward_directions

    forward = forward_directions(joints).astype(np.float64)
    forward[:, 1] = 0.0
    forward /= np.linalg.norm(forward, axis=-1, keepdims=True).clip(1e-9)
    up = np.array([0.0, 1.0, 0.0])
    return _Frame(forward, up, np.cross(up, forward))


def _arm_length(joints: np.ndarray, side: str) -> float:
    s, e, w = (joints[:, J[f"{side}_{n}"]] for n in ("shoulder", "elbow", "wrist"))
    return float(np.median(np.linalg.norm(e - s, axis=-1) + np.linalg.norm(w - e, axis=-1)))


def quantity(claim: Claim, joints: np.ndarray, frame: _Frame | None = None) -> np.ndarray:
    """The claim's quantity per frame (T,) on joints (T, 22, 3)."""
    frame = frame or _frame(joints)
    if claim.quantity == "lean_deg":
        trunk = joints[:, J["neck"]] - joints[:, J["pelvis"]]
        return np.degrees(np.arctan2((trunk * frame.forward).sum(-1), trunk[:, 1].clip(1e-6)))
    side = claim.side
    wrist, shoulder = joints[:, J[f"{side}_wrist"]], joints[:, J[f"{side}_shoulder"]]
    arm = max(_arm_length(joints, side), 1e-3)
    if claim.quantity == "above_head":
        return wrist[:, 1] - joints[:, J["head"], 1]
    if claim.quantity == "hand_level":
        return (wrist[:, 1] - shoulder[:, 1]) / arm
    reach = wrist - shoulder
    if claim.quantity == "reach_forward":
        return (reach * frame.forward).sum(-1) / arm
    outward = frame.left if side == "left" else -frame.left
    return (reach * outward).sum(-1) / arm


def claim_shares(claims: list[Claim], joints: np.ndarray) -> list[float]:
    """Per claim, the share of frames whose quantity lies in its range."""
    frame = _frame(joints)
    out = []
    for c in claims:
        values = quantity(c, joints, frame)
        out.append(float(np.mean((values >= c.low) & (values <= c.high))))
    return out


# --- enforcing ----------------------------------------------------------------------------
def _lean(joints: np.ndarray, claim: Claim, frame: _Frame) -> np.ndarray:
    pitch = quantity(claim, joints, frame)
    low = claim.low + 1.0 if np.isfinite(claim.low) else -np.inf
    high = claim.high - 1.0 if np.isfinite(claim.high) else np.inf
    delta = gaussian_filter1d(np.clip(pitch, low, high) - pitch, LEAN_SMOOTHING_FRAMES, mode="nearest")
    out = joints.copy()
    pelvis = joints[:, J["pelvis"]]
    rotations = Rotation.from_rotvec(frame.left * np.radians(delta)[:, None])     # + tilts up towards forward
    for j in UPPER_BODY:
        out[:, j] = pelvis + rotations.apply(joints[:, j] - pelvis)
    return out


def _wrist_target(joints: np.ndarray, claim: Claim, frame: _Frame, arm: float) -> np.ndarray:
    side = claim.side
    shoulder = joints[:, J[f"{side}_shoulder"]]
    outward = frame.left if side == "left" else -frame.left
    if claim.quantity == "above_head":
        f, u, o = ABOVE_HEAD_DIRECTION
        direction = f * frame.forward + u * frame.up + o * outward
    elif claim.quantity in ("reach_forward", "reach_side"):
        axis = frame.forward if claim.quantity == "reach_forward" else outward
        direction = np.sqrt(1 - CHEST_HEIGHT ** 2) * axis + CHEST_HEIGHT * frame.up
    else:   # hand_level: the wrist's own horizontal direction, at the band's middle height
        wrist = joints[:, J[f"{side}_wrist"]]
        high = claim.high if np.isfinite(claim.high) else claim.low + 0.3
        height = float(np.clip((claim.low + high) / 2, -REACH, REACH))
        flat = (wrist - shoulder) * np.array([1.0, 0.0, 1.0])
        flat /= np.linalg.norm(flat, axis=-1, keepdims=True).clip(1e-9)
        direction = np.sqrt(REACH ** 2 - height ** 2) / REACH * flat + height / REACH * frame.up
    direction = direction / np.linalg.norm(direction, axis=-1, keepdims=True).clip(1e-9)
    return shoulder + REACH * arm * direction


def _pose_arm(joints: np.ndarray, claim: Claim, frame: _Frame) -> np.ndarray:
    from smoogpt.motion.gait import two_bone_ik

    side = claim.side
    s, e, w = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
    upper = np.linalg.norm(joints[:, e] - joints[:, s], axis=-1)
    fore = np.linalg.norm(joints[:, w] - joints[:, e], axis=-1)
    target = _wrist_target(joints, claim, frame, float(np.median(upper + fore)))
    out = joints.copy()
    out[:, e] = two_bone_ik(joints[:, s], target, joints[:, e], upper, fore, -frame.up + 0.3 * frame.forward)
    to_target = target - out[:, e]
    out[:, w] = out[:, e] + to_target / np.linalg.norm(to_target, axis=-1, keepdims=True).clip(1e-9) * fore[:, None]
    return out


@dataclass
class ConstraintReport:
    claims: list[dict]
    enforced: list[str]

    def to_json(self) -> dict:
        return {"claims": self.claims, "enforced_parts": self.enforced}


def enforce_claims(joints: np.ndarray, parts: dict[str, str]) -> tuple[np.ndarray, ConstraintReport]:
    """Joints (T, 22, 3) that meet the texts' claims, and a report of every claim with its
    share of frames in range before and after. The input comes back unchanged (the same
    array) when every claim already holds."""
    claims = parse_claims(parts)
    before = claim_shares(claims, joints)
    rows = [{**c.to_json(), "before": round(s, 3)} for c, s in zip(claims, before)]
    failing = [c for c, share in zip(claims, before) if share < c.share]
    out = joints
    if failing:
        out = np.asarray(joints, dtype=np.float64).copy()
        # The trunk first: the arms' poses are set relative to where the shoulders end up.
        for claim in sorted(failing, key=lambda c: c.part != "backbone"):
            frame = _frame(out)
            out = _lean(out, claim, frame) if claim.quantity == "lean_deg" else _pose_arm(out, claim, frame)
        out = out.astype(np.float32)
    after = claim_shares(claims, out)
    failing_ids = {id(c) for c in failing}
    for row, claim, share in zip(rows, claims, after):
        row.update(after=round(share, 3), enforced=id(claim) in failing_ids)
    return out, ConstraintReport(rows, sorted({c.part for c in failing}, key=sk.PART_NAMES.index))
