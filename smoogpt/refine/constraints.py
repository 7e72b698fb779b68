"""Text constraints: what a part text claims, checked on the generated motion and, where
the motion does not meet it, enforced by a kinematic edit that keeps bone lengths and
leaves the legs (and so the planted feet) alone, except a leg the text says kicks.

    claims = parse_claims(parts)                       # [Claim(part, clause, quantity, low, high, share)]
    joints, report = enforce_claims(joints, parts)     # (T, 22, 3) → (T, 22, 3), ConstraintReport

Why: neither generator reads every clause. The language model ignores most of them, and a
retrieved real window matches a composed text only as far as the memory has such a take
(no train take walks with both arms held out forward). Pace and step length have their own
edit (`smoogpt.refine.pace`); this module covers posture and arm claims, each a kinematic
range in the describer's own terms and thresholds (`smoogpt.motion.kinematics.Thresholds`):

| clause (part) | quantity | range |
|---|---|---|
| leans forward strongly / slightly (about N degrees) (backbone) | trunk pitch, pelvis → neck from vertical | about N: N ± 2.5 (the describer rounds to 5°; strongly: N ± 7), or the describer's band |
| upright (backbone) | trunk pitch | [-6, 10) degrees |
| raised above the head (arm) | wrist above the head joint | ≥ 0.02 m |
| hand at chest / shoulder height (arm) | (wrist − shoulder) height / arm length | the describer's level band |
| extended / stretched forward (arm) | forward reach / arm length | ≥ 0.7 |
| extended / stretched to the side (arm) | outward reach / arm length | ≥ 0.7 |
| hand at head height (arm) | wrist rise over the shoulder → head rise | ≥ 0.5 (the describer's head level) |
| hand on the hip (arm) | wrist distance to a point 0.1 m above the hip joint | < 0.16 m |
| pelvis held low, crouched (root) | pelvis height / standing pelvis height | < 0.88 |
| kicks forward / to the side [twice, ...], high / low (leg) | the describer's kicks (of that height) | at least the count |
| punches forward [twice, ...] (arm) | the describer's punches | at least the count |
| moves forward / backward, straight (root; the backbone asks no twist) | the describer's main travel direction against the facing (hips and shoulders) | "forward" / "backward": the upper body's twist on the hips is turned back |
| turns left / right by about N degrees (root) | the describer's one turn of the facing | its rounding band of N (15° steps below 90, 45° from there): the heading change is scaled, the path bending with it |
| waves (side to side) [quickly / slowly, large / small] (arm) | share of the clip the describer finds waving | ≥ 0.3: the forearm swung about the elbow wherever the hand is up |

A claim holds when its quantity lies in range on at least `share` of the frames (0.5 for
the trunk's median lean, 0.6 for an arm's pose, 0.8 where the text says it is held still,
0.5 for a hand it "holds" or "keeps" above the head or at a height (0.2 at head height:
`HOLD_SHARES`, measured on real takes the describer reads so), 0.2 for a hand that "raises"
or "lifts" there, a movement).
Enforcement, per failing claim:
- the trunk: the upper body (spine and everything above it, arms included) turns about the
  pelvis around the body's lateral axis, frame by frame, by what brings the pitch into the
  range (smoothed in time): a rigid turn, so every bone keeps its length;
- a crouch: the pelvis and everything above it go down to the target height, the hips with
  them, and the knees are placed by two-bone IK between hips and the unmoved ankles;
- an arm: its claims together give the wrist one place relative to the shoulder (above the
  head; forward or out to the side; at chest, shoulder or head height; on the hip), around
  which the arm keeps part of its own movement unless the text says it is held, and the
  elbow is placed by two-bone IK (`smoogpt.motion.gait.two_bone_ik`) bending the way it bent
  before, so the upper arm and forearm keep their lengths.
With a style named (`enforce_claims(..., style=...)`), every graded claim and the lean are bound
by what that style's real train takes show (`styled_claims`, smoogpt.refine.style_bands): a
claim acts only where the motion is outside both its clause's band and the style's, and the
report carries the style's signature (the statistics separating its real takes from normal
ones) before and after. `scale_signature` scales that signature for the style strength.
The feet are never moved. (An optimisation of the part decoders' latents was tried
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
from smoogpt.motion.kinematics import THRESHOLDS, measure
from smoogpt.refine.claims import Claim

HELD_SHARE, DEFAULT_SHARE, RAISE_SHARE = 0.8, 0.6, 0.2
# A gesture the describer reads as "holds / keeps the hand raised above the head / at
# shoulder / head height" (not "held still") is a hand kept up, not a pose for 80 % of the
# clip: the describer says it from the arm's phases (up all along, its peak there). Measured
# on the `train` takes it reads so (scripts/claim_shares.py: 1005 / 123 / 50 arms), the
# first quartile of the share of frames in range is 0.53 / 0.50 / 0.09; asking 0.8 posed
# three real takes in four anew. The head level's share is floored at a raise's.
HOLD_SHARES = {"above_head": 0.5, "hand_level": 0.5, "head_level": RAISE_SHARE}
ABOVE_HEAD_MARGIN = 0.02
LEAN_SMOOTHING_FRAMES = 3.0
# Poses an arm claim puts the wrist in: direction from the shoulder in the body frame
# (forward, up, outward), at this share of the arm's length (nearly straight).
REACH = 0.96
REACH_MAX = 0.999          # a straight arm's wrist, short of the singular fully straight pose
ABOVE_HEAD_DIRECTION = (0.15, 1.0, 0.1)
# (wrist − shoulder) height / arm length an arm is put at for each height it is asked for.
HEIGHTS = {"chest": -0.28, "shoulder": 0.05, "head": 0.5}
# "hand at head height" is measured on the shoulder → head rise (0.5–1.0 of it): the posed
# wrist aims at this share of the arm's own rise, as a fixed elevation overshot it (a
# superman's reach at head height came out above the head).
HEAD_LEVEL_AIM = 0.75
ABOVE_HEAD_LEVEL = 1.0     # head_level's share of the shoulder → head rise: 1 is the head joint
ARM_MOTION_KEPT = 0.6      # share of an arm's own movement kept around a posed (not held) wrist
CROUCH_TARGET = 0.84       # pelvis height / standing height a "crouched" claim is brought to
HIP_HAND_OUTWARD = 0.07    # m: a hand on the hip rests this far outside the hip joint
# m from the upper spine where a folded arm's wrist rests: across the midline, in front, up
FOLD_ACROSS, FOLD_RISE, FOLD_FORWARD = 0.09, 0.02, {"left": 0.17, "right": 0.13}
# Events. The count words are the describer's (`_count_word`); "several" is four.
COUNTS = {"once": 1, "twice": 2, "three times": 3, "several times": 4}
KICK_SECONDS, KICK_GAP_SECONDS = 0.8, 0.4          # one kick, up and down; at least this apart
KICK_PEAK = {"high": 0.85, "low": 0.5}             # m above the floor (the describer: high ≥ 0.7)
KICK_LEG_REACH = 0.95                              # of the leg's length at the peak: nearly straight
PUNCH_SECONDS, PUNCH_GAP_SECONDS = 0.6, 0.3
GUARD_SECONDS = 0.3                                # into and out of the guard around the punches
GUARD = (0.35, -0.05)                              # (forward, outward) × arm length from the shoulder
PUNCH_REACH = 0.95                                 # of the arm's length, straight forward
# A wave: the forearm swings side to side about the elbow (about the body's forward axis).
WAVE_SHARE = 0.3                                   # of the clip the describer must find waving
WAVE_HZ = {"quickly": 2.4, "slowly": 0.75, None: 1.4}          # side-to-side cycles a second
WAVE_DEG = {"large": 55.0, "small": 8.0, None: 28.0}    # the forearm swing; the describer: small < 0.1 m, large > 0.3 m
# Measured on a recorded walk: the describer finds a wave only when the forearm's side-to-side
# speed beats the walking arm's own motion, so a slow wave swings wide and a small one fast.
SLOW_WAVE_MIN_DEG, SMALL_WAVE_HZ = 50.0, 2.0
WAVE_RAMP_SECONDS = 0.25

J = sk.JOINT_INDEX


_DEGREES = re.compile(r"about (\d+) degrees")
_TURN = re.compile(r"\bturns (?:to the )?(?P<side>left|right) by about (?P<deg>\d+) degrees\b"
                   r"|\bturns about (?P<deg2>\d+) degrees to the (?P<side2>left|right)\b")


def turn_band(degrees: float) -> tuple[float, float]:
    """(lowest, highest) unsigned turn the describer calls "about `degrees` degrees": it rounds
    to 15 degrees below 90 and to 45 from there (describer._degrees)."""
    if degrees < 90:
        return max(0.0, degrees - 7.5), degrees + 7.5
    return (82.5 if degrees == 90 else degrees - 22.5), degrees + 22.5


ABOUT_DEGREES = 2.5      # "leans forward about N degrees": N ± this, the describer's rounding


def _lean_claim(text: str) -> tuple[float, float] | None:
    th = THRESHOLDS
    degrees = _DEGREES.search(text)
    if re.search(r"\bleans (?:forward strongly|far forward)\b", text):
        if degrees:
            n = float(degrees.group(1))
            return max(th.lean_strong_deg, n - 7.0), n + 7.0
        return th.lean_strong_deg, 60.0
    # The describer's calibrated lean grades (walks): upright below the first boundary,
    # "slightly" up to the second, "about N degrees" beyond.
    from smoogpt.text.calibration import load_calibration

    slight, clear = load_calibration().edges["walk"]["lean_deg"]
    if re.search(r"\bleans (?:forward slightly|a little forward|forward)\b", text):
        if degrees:   # the describer writes the median lean rounded to 5 degrees
            n = float(degrees.group(1))
            return max(slight, n - ABOUT_DEGREES), min(th.lean_strong_deg, n + ABOUT_DEGREES)
        return slight, clear
    if re.search(r"^(?:upright|straightens up|keeps the back upright|holds the torso upright)$", text):
        return th.lean_back_deg, slight
    return None


def parse_claims(parts: dict[str, str]) -> list[Claim]:
    """The checkable claims of six part texts (clauses the table in the module docstring covers)."""
    from smoogpt.text.composition import split_clauses

    th = THRESHOLDS
    claims = []
    root_clauses = split_clauses("root", parts.get("root") or "")
    for clause in root_clauses:
        if re.search(r"\bpelvis held low\b|\bcrouch", clause.text):
            claims.append(Claim("root", clause.text, "pelvis_ratio", 0.0, th.crouch_ratio, DEFAULT_SHARE))
            break
    turns = [c.text for c in root_clauses if c.slot == "turn"]
    turn = _TURN.search(turns[0]) if len(turns) == 1 and "then" not in turns[0] else None
    if turn is not None:          # one turn of a named size: the describer's rounding band of it
        side, degrees = turn.group("side") or turn.group("side2"), float(turn.group("deg") or turn.group("deg2"))
        low, high = turn_band(degrees)
        sign = 1.0 if side == "left" else -1.0
        claims.append(Claim("root", turns[0], "turn", *sorted((sign * low, sign * high)), 1.0))
    travel = [c.text for c in root_clauses if c.slot == "travel"]
    straight = _straight_travel(travel[0]) if len(travel) == 1 and "then" not in travel[0] else None
    backbone_text = parts.get("backbone") or ""
    if straight is not None and not re.search(r"\btwists\b|\bturns the shoulders\b", backbone_text):
        # Travel straight ahead (or back) reads so only while the facing (hips and shoulders)
        # points along the path; a torso twisted on the hips, which a backbone taken from
        # another take can bring, turns the facing and the describer reads "forward and to
        # the right". Checked as the describer's main direction; enforced by untwisting.
        claims.append(Claim("root", travel[0], f"travel:{straight}", 1.0, np.inf, 1.0))
    for clause in split_clauses("backbone", backbone_text):
        # "then leans forward" is a later segment's posture, not the whole clip's: unchecked.
        lean = None if clause.text.startswith("then ") else _lean_claim(clause.text)
        if lean is not None:
            claims.append(Claim("backbone", clause.text, "lean_deg", lean[0], lean[1], 0.5))
    for part in ("left_arm", "right_arm"):
        text = parts.get(part) or ""
        still = bool(re.search(r"\b(held still|does not move)\b", text))
        held = still or bool(re.search(r"\b(holds|keeps)\b", text))
        held_share = HELD_SHARE if held else DEFAULT_SHARE

        def share_of(quantity: str, clause: str) -> float:
            # "raises the hand above the head (, then lowers it)" is a movement: up for a while.
            if re.search(r"\b(?:raises|lifts)\b", clause):
                return RAISE_SHARE
            if held and not still and quantity in HOLD_SHARES:
                return HOLD_SHARES[quantity]
            return held_share

        for clause in split_clauses(part, text):
            t = clause.text
            share = held_share if not re.search(r"\b(?:raises|lifts)\b", t) else RAISE_SHARE
            if re.search(r"\braised above the head\b|\b(?:holds|keeps|raises|lifts) the \w+ (?:hand|arm) "
                         r"(?:raised )?above the head\b|^above the head$", t):
                claims.append(Claim(part, t, "above_head", ABOVE_HEAD_MARGIN, np.inf, share_of("above_head", t)))
            elif re.search(r"\b(?:at|raised to|to) chest height\b", t):
                claims.append(Claim(part, t, "hand_level", th.level_chest, th.level_shoulder, share_of("hand_level", t)))
            elif re.search(r"\b(?:at|raised to|to) shoulder height\b", t):
                claims.append(Claim(part, t, "hand_level", th.level_shoulder, 0.35, share_of("hand_level", t)))
            elif re.search(r"\b(?:at|raised to|to) head height\b", t):
                claims.append(Claim(part, t, "head_level", th.head_level_share, ABOVE_HEAD_LEVEL,
                                    share_of("head_level", t)))
            if re.search(r"\bhands? on the hips?\b", t):
                claims.append(Claim(part, t, "on_hip", -np.inf, th.hip_hand_distance, held_share))
            elif re.search(r"\bfolded across the chest\b|\barms? folded\b", t):
                claims.append(Claim(part, t, "folded", 0.5, np.inf, HELD_SHARE))
            if re.search(r"\b(?:extended|stretched(?: out)?|arm stretched) forward\b", t):
                claims.append(Claim(part, t, "reach_forward", th.reach_forward, np.inf, share))
            elif re.search(r"\b(?:extended|stretched(?: out)?|arm stretched) to the side\b", t):
                claims.append(Claim(part, t, "reach_side", th.reach_side, np.inf, share))
            punch = _PUNCH.search(t)
            if punch:
                claims.append(Claim(part, t, "punches", COUNTS.get(punch.group(1), 1), np.inf, 1.0))
            if _WAVES.search(t):
                claims.append(Claim(part, t, "waves", WAVE_SHARE, np.inf, 1.0))
    for part in ("left_leg", "right_leg"):
        clauses = [c.text for c in split_clauses(part, parts.get(part) or "")]
        # The height is a clause of its own ("kicks forward twice, high"): the claim keeps both.
        height = next((c for c in clauses if c in ("high", "low", "high kick", "low kick")), None)
        for text in clauses:
            kick = _KICK.search(text)
            if kick:
                clause = f"{text}, {height}" if height and not re.search(r"\b(high|low)\b", text) else text
                claims.append(Claim(part, clause, "kicks", COUNTS.get(kick.group(2), 1), np.inf, 1.0))
    from smoogpt.refine.graded import graded_claims

    return claims + graded_claims(parts)


_COUNT_WORDS = "|".join(COUNTS)
_PUNCH = re.compile(rf"\b(?:punches forward|throws a punch forward)(?: ({_COUNT_WORDS}))?\b")
_KICK = re.compile(rf"\bkicks (forward|to the side)(?: ({_COUNT_WORDS}))?\b")
_WAVES = re.compile(r"\bwaves\b")


def _straight_travel(text: str) -> str | None:
    """"forward" or "backward" for a travel clause straight ahead or back, else None."""
    if re.search(r"\bto the (?:left|right)\b|\bsideways\b|\b(?:left|right)ward", text):
        return None
    if re.search(r"\bbackward", text):
        return "backward"
    return "forward" if re.search(r"\b(?:forward|ahead)\b", text) else None


def _kick_wish(text: str) -> tuple[str, str]:
    """(direction "forward" | "side", height "high" | "low") a leg text asks of its kicks."""
    kick = _KICK.search(text)
    direction = "side" if kick and kick.group(1) == "to the side" else "forward"
    return direction, "low" if re.search(r"\blow\b", text) and not re.search(r"\bhigh\b", text) else "high"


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
    if claim.quantity == "pelvis_ratio":
        return _pelvis_ratio(joints)
    if _graded(claim):
        from smoogpt.refine.graded import _statistic

        return np.full(len(joints), _statistic(claim, measure(np.asarray(joints, dtype=np.float32))))
    if claim.quantity in ("kicks", "punches"):
        # An event count holds for the whole clip or not at all: the describer's own count,
        # every frame (so "share of frames in range" is 1 or 0).
        return np.full(len(joints), float(_event_count(joints, claim)))
    if claim.quantity == "waves":     # the share of the clip the describer finds waving
        return np.full(len(joints), _wave_share(joints, claim.part))
    if claim.quantity.startswith("travel:"):   # 1 where the main travel direction is the asked one
        return np.full(len(joints), float(_main_direction(joints) == claim.quantity.split(":", 1)[1]))
    if claim.quantity == "turn":      # the describer's one turn (degrees, + = left); 0 for none or several
        turns = measure(np.asarray(joints, dtype=np.float32)).root.turns
        return np.full(len(joints), float(turns[0]) if len(turns) == 1 else 0.0)
    side = claim.side
    wrist, shoulder = joints[:, J[f"{side}_wrist"]], joints[:, J[f"{side}_shoulder"]]
    arm = max(_arm_length(joints, side), 1e-3)
    if claim.quantity == "above_head":
        return wrist[:, 1] - joints[:, J["head"], 1]
    if claim.quantity == "hand_level":
        return (wrist[:, 1] - shoulder[:, 1]) / arm
    if claim.quantity == "head_level":
        rise = (joints[:, J["head"], 1] - shoulder[:, 1]).clip(1e-3)
        return (wrist[:, 1] - shoulder[:, 1]) / rise
    if claim.quantity == "on_hip":
        return np.linalg.norm(wrist - _hip_point(joints, side), axis=-1)
    outward = frame.left if side == "left" else -frame.left
    if claim.quantity == "folded":   # the describer's folded forearm: across the chest, bent, chest high
        across = ((wrist - joints[:, J["spine3"]]) * outward).sum(-1) < 0.0
        elbow = joints[:, J[f"{side}_elbow"]]
        angle = np.degrees(np.arccos(np.clip((_unit(shoulder - elbow) * _unit(wrist - elbow)).sum(-1), -1.0, 1.0)))
        high = (wrist[:, 1] - shoulder[:, 1]) / arm >= THRESHOLDS.level_chest
        return (across & high & (angle < THRESHOLDS.folded_elbow_deg)).astype(np.float64)
    reach = wrist - shoulder
    if claim.quantity == "reach_forward":
        return (reach * frame.forward).sum(-1) / arm
    return (reach * outward).sum(-1) / arm


def _main_direction(joints: np.ndarray) -> str:
    """The label of the longest moving root phase ("forward", "forward_left", ...), as the
    describer names a travel's direction; "still" where nothing moves."""
    phases = [p for p in measure(np.asarray(joints, dtype=np.float32)).root.phases if p.label != "still"]
    return max(phases, key=lambda p: p.frames).label if phases else "still"


def _event_count(joints: np.ndarray, claim: Claim) -> int:
    """The describer's kicks (those reaching the asked height) or punches of the claim's limb."""
    stats = measure(np.asarray(joints, dtype=np.float32)).part(claim.part)
    if claim.quantity == "punches":
        return int(stats.punches)
    _, height = _kick_wish(claim.clause)
    reached = stats.kick_height >= THRESHOLDS.kick_high if height == "high" else True
    return int(stats.kicks) if reached else 0


def _floor(joints: np.ndarray) -> float:
    feet = joints[:, [J["left_ankle"], J["right_ankle"], J["left_foot"], J["right_foot"]], 1]
    return float(np.percentile(feet.min(axis=1), 2))


def _standing_height(joints: np.ndarray) -> float:
    """Pelvis height above the floor this skeleton has standing with straight legs."""
    hips = 0.5 * (joints[:, J["left_hip"], 1] + joints[:, J["right_hip"], 1])
    leg = np.mean([np.median(np.linalg.norm(joints[:, J[f"{s}_knee"]] - joints[:, J[f"{s}_hip"]], axis=-1)
                             + np.linalg.norm(joints[:, J[f"{s}_ankle"]] - joints[:, J[f"{s}_knee"]], axis=-1))
                   for s in ("left", "right")])
    ankle = np.percentile(joints[:, [J["left_ankle"], J["right_ankle"]], 1], 5) - _floor(joints)
    return float(np.median(joints[:, 0, 1] - hips) + leg + ankle)


def _pelvis_ratio(joints: np.ndarray) -> np.ndarray:
    return (joints[:, 0, 1] - _floor(joints)) / max(_standing_height(joints), 1e-3)


def _hip_point(joints: np.ndarray, side: str) -> np.ndarray:
    return joints[:, J[f"{side}_hip"]] + np.array([0.0, THRESHOLDS.hip_hand_height, 0.0])


def claim_shares(claims: list[Claim], joints: np.ndarray) -> list[float]:
    """Per claim, the share of frames whose quantity lies in its range."""
    from smoogpt.refine.graded import holds

    frame = _frame(joints)
    stats = None
    out = []
    for c in claims:
        if _graded(c):      # the describer's grade of the whole clip: holds or not
            stats = stats or measure(np.asarray(joints, dtype=np.float32))
            out.append(float(holds(c, joints, stats)))
            continue
        values = quantity(c, joints, frame)
        out.append(float(np.mean((values >= c.low) & (values <= c.high))))
    return out


def _graded(claim: Claim) -> bool:
    return claim.quantity.startswith(("grade:", "stat:"))


def _whole_clip(claim: Claim) -> bool:
    """A claim on one value of the whole clip (a grade, a count of events), not on frames."""
    return _graded(claim) or claim.quantity in ("kicks", "punches", "waves", "turn") \
        or claim.quantity.startswith("travel:")


# What a whole-clip claim's value is, for people reading the report.
VALUE_LABELS = {"bounce": "bounce (m)", "sway": "sway (m)", "knee_flexion_deg": "knee bend (°)", "stance_width": "stance width (m)", "kicks": "kicks", "punches": "punches", "hunch_deg": "chest bend (°)", "head_pitch_deg": "head pitch (°)",
                "elbow_deg": "elbow angle (°)", "peak_elbow_deg": "elbow angle (°)", "arm_swing": "swing (m)",
                "twist_range_deg": "shoulder turn (°)", "roll_range_deg": "trunk rock (°)",
                "clearance": "toe clearance (m)", "clearance_ratio": "toe clearance / the other foot's",
                "knee_peak_deg": "knee peak bend (°)", "turn": "turn (°)", "speed": "wrist speed (m/s)"}


def value_label(quantity_name: str) -> str:
    if quantity_name.startswith("travel:"):
        return f"travels {quantity_name.split(':', 1)[1]} (1 yes, 0 no)"
    return VALUE_LABELS.get(quantity_name.split(":", 1)[-1], quantity_name)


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


def _crouch(joints: np.ndarray, claim: Claim) -> np.ndarray:
    from smoogpt.motion.gait import two_bone_ik

    frame = _frame(joints)
    floor, standing = _floor(joints), _standing_height(joints)
    drop = np.clip(joints[:, 0, 1] - floor - CROUCH_TARGET * standing, 0.0, None)
    drop = gaussian_filter1d(drop, LEAN_SMOOTHING_FRAMES, mode="nearest")
    out = joints.copy()
    lowered = [j for j in range(sk.NUM_JOINTS) if j not in
               {J[f"{s}_{n}"] for s in ("left", "right") for n in ("knee", "ankle", "foot")}]
    out[:, lowered, 1] -= drop[:, None]
    for side in ("left", "right"):
        hip, knee, ankle = J[f"{side}_hip"], J[f"{side}_knee"], J[f"{side}_ankle"]
        thigh = np.linalg.norm(joints[:, knee] - joints[:, hip], axis=-1)
        shin = np.linalg.norm(joints[:, ankle] - joints[:, knee], axis=-1)
        out[:, knee] = two_bone_ik(out[:, hip], joints[:, ankle], joints[:, knee], thigh, shin, frame.forward)
    return out


def _arm_direction(claims: list[Claim], joints: np.ndarray, frame: _Frame, side: str,
                   reach: float | None = None) -> np.ndarray:
    """(T, 3) unit direction from the shoulder to where the arm's claims put the wrist
    (`reach`: the shoulder–wrist distance it will be posed at, metres)."""
    kinds = {c.quantity for c in claims}
    shoulder, wrist = joints[:, J[f"{side}_shoulder"]], joints[:, J[f"{side}_wrist"]]
    outward = frame.left if side == "left" else -frame.left
    if "above_head" in kinds:
        f, u, o = ABOVE_HEAD_DIRECTION
        return _unit(f * frame.forward + u * frame.up + o * outward)
    if "reach_forward" in kinds or "reach_side" in kinds:
        flat = frame.forward if "reach_forward" in kinds else outward
    else:   # only a height: the wrist's own horizontal direction
        flat = _unit((wrist - shoulder) * np.array([1.0, 0.0, 1.0]))
    height = next((HEIGHTS[h] for q, h in (("head_level", "head"), ("hand_level", None)) if q in kinds and h), None)
    if "head_level" in kinds and reach:
        rise = float(np.median(joints[:, J["head"], 1] - shoulder[:, 1]))
        height = float(np.clip(HEAD_LEVEL_AIM * rise / reach, -0.95, 0.95))
    level = next((c for c in claims if c.quantity == "hand_level"), None)
    if height is None and level is not None:
        height = HEIGHTS["chest"] if level.high <= THRESHOLDS.level_shoulder else HEIGHTS["shoulder"]
    if height is None:
        height = HEIGHTS["chest"]
    return _unit(np.sqrt(1.0 - height ** 2) * flat + height * frame.up)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True).clip(1e-9)


def _pose_arm(joints: np.ndarray, claims: list[Claim], frame: _Frame, held: bool,
              elbow_deg: float | None = None) -> np.ndarray:
    """The arm's wrist put where its claims say, the elbow by two-bone IK; `elbow_deg` (an
    elbow claim's target) sets how far from the shoulder, so the elbow bends as asked."""
    from smoogpt.motion.gait import two_bone_ik

    side = claims[0].side
    s, e, w = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
    upper = np.linalg.norm(joints[:, e] - joints[:, s], axis=-1)
    fore = np.linalg.norm(joints[:, w] - joints[:, e], axis=-1)
    arm = float(np.median(upper + fore))
    reach_share = REACH
    if elbow_deg is not None:     # the shoulder–wrist distance of that elbow angle
        u, f = float(np.median(upper)), float(np.median(fore))
        reach_share = min(REACH_MAX, float(np.sqrt(u * u + f * f - 2 * u * f * np.cos(np.radians(elbow_deg)))) / arm)
    outward = frame.left if side == "left" else -frame.left
    if any(c.quantity == "folded" for c in claims):
        # Across the chest, one place relative to the shoulder in the body frame; the left
        # forearm a little in front of the right so the two cross rather than meet.
        spot = (joints[:, J["spine3"]] + FOLD_ACROSS * -outward + FOLD_FORWARD[side] * frame.forward
                + FOLD_RISE * frame.up - joints[:, s])
        local = np.median(np.stack([(spot * frame.forward).sum(-1), spot[:, 1], (spot * frame.left).sum(-1)], -1), 0)
        target = joints[:, s] + local[0] * frame.forward + local[1] * frame.up + local[2] * frame.left
        bend = outward - 0.5 * frame.up               # the elbow points out and down
        reach_share = REACH_MAX
    elif any(c.quantity == "on_hip" for c in claims):
        # Resting on the hip: one place relative to the shoulder in the body frame (the hand
        # does not move against the shoulder, as the describer asks of a held pose).
        spot = _hip_point(joints, side) + HIP_HAND_OUTWARD * outward - joints[:, s]
        local = np.median(np.stack([(spot * frame.forward).sum(-1), spot[:, 1], (spot * frame.left).sum(-1)], -1), 0)
        target = joints[:, s] + local[0] * frame.forward + local[1] * frame.up + local[2] * frame.left
        bend = outward - 0.5 * frame.forward          # the elbow points out and back
    else:
        target = joints[:, s] + reach_share * arm * _arm_direction(claims, joints, frame, side, reach_share * arm)
        bend = -frame.up + 0.3 * frame.forward
    if not held:   # keep part of the arm's own movement (a wave, a swing) around the new place
        relative = joints[:, w] - joints[:, s]
        target = target + ARM_MOTION_KEPT * (relative - np.median(relative, axis=0))
    reach = target - joints[:, s]
    distance = np.linalg.norm(reach, axis=-1, keepdims=True)
    target = joints[:, s] + reach * np.minimum(1.0, reach_share * arm / distance.clip(1e-9))
    out = joints.copy()
    out[:, e] = two_bone_ik(joints[:, s], target, joints[:, e], upper, fore, bend)
    out[:, w] = out[:, e] + _unit(target - out[:, e]) * fore[:, None]
    return out


def _scale_turn(joints: np.ndarray, claim: Claim) -> np.ndarray:
    """The facing's heading change over the clip scaled so that its one turn lands in the
    claim's band: each frame's body turns about its pelvis by the extra heading, and each
    step of the pelvis path turns with it, so the walk bends along the new heading (a planted
    foot slides by the extra turn's small change per frame). Unchanged when the motion turns
    the other way, or not at all."""
    from smoogpt.motion.representation import forward_directions, heading_angle, rotate_about_y

    turns = measure(np.asarray(joints, dtype=np.float32)).root.turns
    turned = float(turns[0]) if len(turns) == 1 else 0.0
    wanted = 0.5 * (claim.low + claim.high)
    if turned * wanted <= 0 or abs(turned) < 1.0:
        return joints
    heading = np.unwrap(heading_angle(forward_directions(joints)))
    # rotate_about_y(·, heading[0] - heading[t]) takes the first facing to frame t's: the
    # turn so far, which is scaled by wanted / turned
    extra = (wanted / turned - 1.0) * (heading[0] - heading)
    ground = np.array([1.0, 0.0, 1.0])
    pelvis = joints[:, J["pelvis"]] * ground
    steps = rotate_about_y(np.diff(pelvis, axis=0), extra[1:])
    new_pelvis = np.concatenate([pelvis[:1], pelvis[:1] + np.cumsum(steps, axis=0)])
    return new_pelvis[:, None] + rotate_about_y(joints - pelvis[:, None], extra[:, None])


def _event_starts(frames: int, count: int, seconds: float, gap_seconds: float) -> list[int]:
    """First frames of `count` events of `seconds` each, evenly over the clip (as many as fit
    with `gap_seconds` between them)."""
    length, gap = round(seconds * sk.FPS), round(gap_seconds * sk.FPS)
    if frames < length:
        return []
    count = max(1, min(count, (frames + gap) // (length + gap)))
    return [int(np.clip(round((k + 0.5) * frames / count - length / 2), 0, frames - length)) for k in range(count)]


def _shin_turn(before: np.ndarray, after: np.ndarray) -> Rotation:
    """Per frame, the rotation taking each `before` direction (T, 3) to `after`."""
    a, b = _unit(before), _unit(after)
    axis = np.cross(a, b)
    sin = np.linalg.norm(axis, axis=-1)
    angle = np.arctan2(sin, (a * b).sum(-1))
    return Rotation.from_rotvec(axis / sin.clip(1e-9)[:, None] * angle[:, None])


def _kick(joints: np.ndarray, claim: Claim, frame: _Frame) -> np.ndarray:
    from smoogpt.motion.gait import two_bone_ik

    side = claim.side
    hip, knee, ankle, toe = (J[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
    direction, height = _kick_wish(claim.clause)
    starts = _event_starts(len(joints), int(claim.low), KICK_SECONDS, KICK_GAP_SECONDS)
    if not starts:
        return joints
    length = round(KICK_SECONDS * sk.FPS)
    weight = np.zeros(len(joints))
    bump = np.sin(np.pi * np.arange(length) / (length - 1)) ** 2     # 0 → 1 at the peak → 0
    for start in starts:
        weight[start:start + length] = np.maximum(weight[start:start + length], bump)
    thigh = np.linalg.norm(joints[:, knee] - joints[:, hip], axis=-1)
    shin = np.linalg.norm(joints[:, ankle] - joints[:, knee], axis=-1)
    leg = float(np.median(thigh + shin))
    outward = frame.left if side == "left" else -frame.left
    along = frame.forward if direction == "forward" else outward
    rise = _floor(joints) + KICK_PEAK[height] - joints[:, hip, 1]                  # (T,) target − hip height
    ahead = np.sqrt(np.clip((KICK_LEG_REACH * leg) ** 2 - rise ** 2, 0.0, None))
    target = joints[:, hip] + ahead[:, None] * along + rise[:, None] * frame.up
    out = joints.copy()
    out[:, ankle] = joints[:, ankle] + weight[:, None] * (target - joints[:, ankle])
    # The knee bends up and forward in a kick (it points at the floor in a step).
    knee_ref = joints[:, knee] + weight[:, None] * 0.3 * (frame.up + along)
    out[:, knee] = two_bone_ik(joints[:, hip], out[:, ankle], knee_ref, thigh, shin, along)
    out[:, ankle] = out[:, knee] + _unit(out[:, ankle] - out[:, knee]) * shin[:, None]
    turn = _shin_turn(joints[:, ankle] - joints[:, knee], out[:, ankle] - out[:, knee])
    out[:, toe] = out[:, ankle] + turn.apply(joints[:, toe] - joints[:, ankle])
    return out


def _punch_profile(length: int) -> np.ndarray:
    """0 → 1 (straight) → 0 over one punch: a fast shot (a quarter), a short hold, a slower return."""
    u = np.arange(length) / max(1, length - 1)
    shot, hold = 0.25, 0.4
    rising = np.clip(u / shot, 0, 1)
    falling = np.clip((1 - u) / (1 - hold), 0, 1)
    smooth = lambda x: x * x * (3 - 2 * x)
    return np.where(u <= shot, smooth(rising), np.where(u <= hold, 1.0, smooth(falling)))


def _punch(joints: np.ndarray, claim: Claim, claims: list[Claim], frame: _Frame) -> np.ndarray:
    from smoogpt.motion.gait import two_bone_ik

    side = claim.side
    s, e, w = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
    starts = _event_starts(len(joints), int(claim.low), PUNCH_SECONDS, PUNCH_GAP_SECONDS)
    if not starts:
        return joints
    length, ramp = round(PUNCH_SECONDS * sk.FPS), round(GUARD_SECONDS * sk.FPS)
    shot = np.zeros(len(joints))
    for start in starts:
        shot[start:start + length] = np.maximum(shot[start:start + length], _punch_profile(length))
    # In the guard from a little before the first punch to a little after the last.
    guard = np.zeros(len(joints))
    first, last = starts[0], starts[-1] + length
    guard[first:last] = 1.0
    ease = np.sin(0.5 * np.pi * np.arange(1, ramp + 1) / ramp) ** 2
    before = np.arange(first - ramp, first)
    guard[before[before >= 0]] = ease[before >= 0]
    after = np.arange(last, last + ramp)
    guard[after[after < len(joints)]] = ease[::-1][after < len(joints)]
    upper = np.linalg.norm(joints[:, e] - joints[:, s], axis=-1)
    fore = np.linalg.norm(joints[:, w] - joints[:, e], axis=-1)
    arm = float(np.median(upper + fore))
    outward = frame.left if side == "left" else -frame.left
    level = next((c for c in claims if c.part == claim.part and c.quantity == "hand_level"), None)
    up = 0.5 * (level.low + min(level.high, 0.35)) if level is not None else 0.0
    ready = GUARD[0] * frame.forward + GUARD[1] * outward + up * frame.up
    straight = _unit(np.sqrt(max(0.0, 1.0 - up ** 2)) * frame.forward + up * frame.up)
    posed = arm * (ready + shot[:, None] * (PUNCH_REACH * straight - ready))
    own = joints[:, w] - joints[:, s]
    target = joints[:, s] + guard[:, None] * posed + (1 - guard[:, None]) * own
    bend = -frame.up + 0.5 * outward                       # the elbow drops and points out in a guard
    out = joints.copy()
    out[:, e] = two_bone_ik(joints[:, s], target, joints[:, e], upper, fore, bend)
    out[:, w] = out[:, e] + _unit(target - out[:, e]) * fore[:, None]
    return out


def _wave(joints: np.ndarray, claim: Claim, frame: _Frame, text: str) -> np.ndarray:
    """The forearm (and hand) swung side to side about the elbow, around the body's forward
    axis, at the speed and size the arm's text names ("quickly", "large"), wherever the hand
    is at chest height or above (the describer's wave needs it up), easing in and out."""
    side = claim.side
    e, w = J[f"{side}_elbow"], J[f"{side}_wrist"]
    speed = next((k for k in ("quickly", "slowly") if re.search(rf"\b{k}\b", text)), None)
    size = next((k for k in ("large", "small") if re.search(rf"\b{k}\b", text)), None)
    level = quantity(Claim(claim.part, claim.clause, "hand_level", 0.0, 0.0, 0.0), joints, frame)
    up = gaussian_filter1d((level >= THRESHOLDS.level_chest).astype(np.float64),
                           WAVE_RAMP_SECONDS * sk.FPS, mode="nearest")
    hz, degrees = WAVE_HZ[speed], WAVE_DEG[size]
    if speed == "slowly":
        degrees = max(degrees, SLOW_WAVE_MIN_DEG)
    if size == "small" and speed is None:
        hz = SMALL_WAVE_HZ
    t = np.arange(len(joints)) / sk.FPS
    angle = np.radians(degrees) * np.sin(2 * np.pi * hz * t) * up
    rotations = Rotation.from_rotvec(frame.forward * angle[:, None])
    out = joints.copy()
    out[:, w] = joints[:, e] + rotations.apply(joints[:, w] - joints[:, e])
    return out


def _reads_as_gesture(joints: np.ndarray, part: str) -> bool:
    """Whether the describer reads this arm as gesturing (raised, held up, waving...)."""
    from smoogpt.refine.graded import gesturing
    from smoogpt.text.describer import describe

    return gesturing(describe(np.asarray(joints, dtype=np.float32), canonical=True, max_words=None)["parts"][part])


def _graded_edit(joints: np.ndarray, claim: Claim, claims: list[Claim], enforced: list[Claim],
                 text: str) -> np.ndarray:
    """`joints` with the graded claim's statistic moved into its grade (`smoogpt.refine.graded`),
    kept only when the claim then holds, no other claim of the part holds less and a wave the
    part's text names still waves."""
    from smoogpt.refine.graded import gesturing, move_to_grade

    edited = move_to_grade(joints, claim)
    # (A chest edit may tip the trunk and the head: the lean and the head are enforced after
    # it, the lean keeping the chest's bend.)
    later = ("lean_deg", "grade:head_pitch_deg") if claim.quantity.endswith("hunch_deg") else ()
    # A knee edit moves the whole body above the knees: the other leg and the pelvis are its too.
    whole_body = ("knee_flexion_deg", "stance_width", "bounce", "sway", "clearance", "clearance_ratio")
    parts = {"left_leg", "right_leg", "root"} if claim.quantity.endswith(whole_body) else {claim.part}
    mine = [c for c in claims if c.part in parts and c is not claim and c.quantity not in later]
    if claim_shares([claim], edited)[0] < claim.share:
        return joints
    if any(after < before - 1e-9 for before, after in zip(claim_shares(mine, joints), claim_shares(mine, edited))):
        return joints
    if re.search(r"\bwaves\b", text) and _wave_share(edited, claim.part) < 0.5 * _wave_share(joints, claim.part):
        return joints
    if (claim.part.endswith("_arm") and not gesturing(text) and _reads_as_gesture(edited, claim.part)
            and not _reads_as_gesture(joints, claim.part)):
        return joints       # bending an elbow must not lift a hanging hand into a gesture
    if claim not in enforced:
        enforced.append(claim)
    return edited


@dataclass
class ConstraintReport:
    claims: list[dict]
    enforced: list[str]
    # The style whose real takes bound the targets, and its signature before and after
    # (`style_signature`): None without a style.
    style: dict | None = None

    def to_json(self) -> dict:
        out = {"claims": self.claims, "enforced_parts": self.enforced}
        if self.style is not None:
            out["style"] = self.style
        return out


def styled_claims(parts: dict[str, str], joints: np.ndarray, style: str | None,
                  strength: float = 1.0) -> list[Claim]:
    """`parse_claims(parts)` bound by what `style`'s real takes show (smoogpt.refine.style_bands):
    every claim carries the style (a graded claim's band is then its grade's band intersected
    with the style's, `smoogpt.refine.graded.within_style`), and a lean's range is intersected
    likewise with the style's median lean in this motion's family. strength: the style
    strength the style's bands are scaled by (StyleBands.band)."""
    claims = parse_claims(parts)
    if style is None:
        return claims
    from dataclasses import replace

    from smoogpt.refine.graded import style_band, within_style

    stats = measure(np.asarray(joints, dtype=np.float32))
    out = []
    for claim in claims:
        claim = replace(claim, style=style, strength=float(strength))
        if claim.quantity == "lean_deg":
            band = within_style(claim.low, claim.high, style_band(claim, stats), stats.backbone.lean_deg)
            claim = replace(claim, low=band[0], high=band[1])
        out.append(claim)
    return out


def style_signature(style: str | None, joints: np.ndarray) -> dict[str, float]:
    """The style's signature statistics on `joints`: per statistic that separates the style's
    real takes from normal ones, the motion's shift toward the style (0 = normal's median,
    1 = the style's; smoogpt.refine.style_bands.StyleBands.signature_values); {} without one."""
    from smoogpt.refine.style_bands import load_style_bands

    bands = load_style_bands()
    if style is None or bands is None:
        return {}
    return bands.signature_values(style, joints)


# Signature statistics the style strength scales, and the parts whose graded edit moves each
# (smoogpt.refine.graded.move_to_grade).
STRENGTH_PARTS = {"bounce": ("root",), "sway": ("root",), "hunch_deg": ("backbone",),
                  "head_pitch_deg": ("backbone",), "twist_range_deg": ("backbone",), "roll_range_deg": ("backbone",),
                  "elbow_deg": ("left_arm", "right_arm"), "arm_swing": ("left_arm", "right_arm"),
                  "knee_flexion_deg": ("left_leg", "right_leg"), "stance_width": ("left_leg",)}
STRENGTH_TOLERANCE = 0.1      # of the style's distance from normal: a scaled statistic this near its aim is kept


def scale_signature(joints: np.ndarray, style: str | None, strength: float) -> np.ndarray:
    """Joints whose style signature follows the style strength: each signature statistic the
    graded edits can move (`STRENGTH_PARTS`) goes from its value v to normal + strength × (v −
    normal), normal's median of real takes of the motion's family (smoogpt.refine.style_bands):
    below 1 toward normal, above 1 exaggerated. Strength 1 (or no style) returns `joints` itself."""
    from smoogpt.refine.graded import _statistic, move_to_grade
    from smoogpt.refine.style_bands import NORMAL, load_style_bands
    from smoogpt.text.calibration import family_of

    bands = load_style_bands()
    if style is None or strength == 1.0 or bands is None:
        return joints
    out = np.asarray(joints, dtype=np.float64)
    family = family_of(measure(out.astype(np.float32)))
    if not bands.has(NORMAL, family):
        return joints
    for signature in bands.signature(style, family):
        tolerance = STRENGTH_TOLERANCE * abs(signature.style_median - signature.normal_median)
        normal = bands.median(NORMAL, family, signature.statistic)
        for part in STRENGTH_PARTS.get(signature.statistic, ()):
            probe = Claim(part, "style strength", f"stat:{signature.statistic}", 0.0, 0.0, 1.0)
            value = _statistic(probe, measure(out.astype(np.float32)))
            aim = normal + strength * (value - normal)
            if abs(aim - value) <= tolerance:
                continue
            claim = Claim(part, f"style strength {strength:g}", f"stat:{signature.statistic}",
                          aim - tolerance, aim + tolerance, 1.0)
            out = move_to_grade(out, claim)
    return out.astype(np.float32)


def _style_report(style: str | None, before: np.ndarray, after: np.ndarray) -> dict | None:
    if style is None:
        return None
    return {"name": style, "signature_before": style_signature(style, before),
            "signature_after": style_signature(style, after)}


def recheck(report: dict, joints: np.ndarray, parts: dict[str, str],
            style: str | None = None, strength: float = 1.0) -> tuple[dict, list[str]]:
    """`report` (ConstraintReport.to_json() of these `parts`) with every claim's after-share,
    and an enforced whole-clip claim's value_after, measured again on `joints`; and the
    clauses that held in the report but fail on `joints`. The pipeline fits the edited motion
    to one rigid skeleton last (smoogpt.pipeline.finalise_motion): the report must say what
    the shipped motion does, and a claim the fit undid must be known."""
    claims = styled_claims(parts, joints, style, strength)
    if [c.clause for c in claims] != [row["clause"] for row in report["claims"]]:
        raise ValueError("the constraint report was not made from these part texts")
    rows, broken = [], []
    for claim, row, share in zip(claims, report["claims"], claim_shares(claims, joints)):
        # (the report's shares are rounded to 3 decimals; a clip's frame shares are steps of
        # 1/T, T ≤ 240, so the rounding cannot carry a share across a claim's threshold)
        if row["after"] >= claim.share > share:
            broken.append(claim.clause)
        row = {**row, "after": round(share, 3)}
        if row.get("enforced") and _whole_clip(claim):
            row["value_after"] = round(float(quantity(claim, joints)[0]), 2)
        rows.append(row)
    out = {**report, "claims": rows}
    if style is not None and "style" in report:
        out["style"] = {**report["style"], "signature_after": style_signature(style, joints)}
    return out, broken


def _band_note(claim: Claim, stats) -> dict:
    """For a claim its style bounds: the style's band and the target band used."""
    if stats is None or claim.style is None or not _graded(claim):
        return {}
    from smoogpt.refine.graded import _band, style_band

    band = style_band(claim, stats)
    if band is None:
        return {}
    low, high = _band(claim, stats)
    return {"style_band": [round(band[0], 3), round(band[1], 3)], "target_band": [round(low, 3), round(high, 3)]}


def _wave_share(joints: np.ndarray, part: str) -> float:
    """Share of frames the describer's wave detector finds this arm waving in."""
    phases = measure(np.asarray(joints, dtype=np.float32)).part(part).wave_phases
    return sum(p.frames for p in phases if p.label == "wave") / max(1, len(joints))


def enforce_claims(joints: np.ndarray, parts: dict[str, str], style: str | None = None,
                   strength: float = 1.0) -> tuple[np.ndarray, ConstraintReport]:
    """Joints (T, 22, 3) that meet the texts' claims, and a report of every claim with its
    share of frames in range before and after. The input comes back unchanged (the same
    array) when every claim already holds.

    style: a memory style label (smoogpt.refine.style_bands): each claim's target band is
    then its clause's band intersected with what that style's real train takes show
    (`styled_claims`), so a claim acts only where the motion is outside both, and the report
    carries the style's signature before and after. strength: the style strength those
    bands are scaled by (`scale_signature` makes the motion's own signature follow it)."""
    from smoogpt.refine.graded import gesturing, target_value

    claims = styled_claims(parts, joints, style, strength)
    before = claim_shares(claims, joints)
    measured = measure(np.asarray(joints, dtype=np.float32)) if style is not None else None
    rows = [{**c.to_json(), **_band_note(c, measured), "before": round(s, 3)} for c, s in zip(claims, before)]
    failing = [c for c, share in zip(claims, before) if share < c.share]
    out = joints
    enforced: list[Claim] = []     # the failing claims whose edit was kept
    if failing:
        out = np.asarray(joints, dtype=np.float64).copy()
        # The trunk and the pelvis first: the arms' poses are set relative to where the
        # shoulders end up.
        # (The chest before the lean, which turns the whole upper body and keeps the chest's
        # bend; the head last, as its pitch is measured from vertical.)
        # Each is checked when its turn comes: an earlier edit may have met or broken it.
        for claim in (c for c in failing if c.quantity == "turn"):
            # first, as it turns the whole motion: every later edit works in the body's frame
            turned = _scale_turn(out, claim)
            if claim_shares([claim], turned)[0] >= claim.share:
                out = turned
                enforced.append(claim)
        for claim in (c for c in failing if c.quantity.startswith("travel:")):
            # The upper body turned about the pelvis's vertical by minus its mean twist on the
            # hips (a rigid turn; the legs, and so the planted feet, do not move; the walk's
            # shoulder counter-rotation about that mean stays).
            from smoogpt.refine.graded import _scale_upper_body

            untwisted = _scale_upper_body(out, "twist", 1.0, recentre=True)
            if claim_shares([claim], untwisted)[0] >= claim.share:
                out = untwisted
                enforced.append(claim)
        trunk = [c for c in claims if c.part in ("root", "backbone") and c.quantity != "turn"
                 and not c.quantity.startswith("travel:")]
        order = ("pelvis_ratio", "grade:bounce", "grade:sway", "stat:hunch_deg", "grade:hunch_deg", "lean_deg",
                 "grade:twist_range_deg", "grade:roll_range_deg", "grade:head_pitch_deg")
        for claim in sorted(trunk, key=lambda c: order.index(c.quantity)):
            if claim_shares([claim], out)[0] >= claim.share:
                continue
            if _graded(claim):
                out = _graded_edit(out, claim, claims, enforced, parts.get(claim.part) or "")
                continue
            out = _crouch(out, claim) if claim.quantity == "pelvis_ratio" else _lean(out, claim, _frame(out))
            enforced.append(claim)
        for part in ("left_arm", "right_arm"):
            arm_claims = [c for c in claims if c.part == part and c.quantity not in ("punches", "waves")
                          and not _graded(c)]
            # checked now: the trunk's edits move the shoulders and the head the arm's claims
            # are measured from (a superman's right hand at head height held before the lean)
            arm_failing = [c for c, share in zip(arm_claims, claim_shares(arm_claims, out)) if share < c.share]
            if arm_failing:
                text = parts.get(part) or ""
                # A hand held up that also waves or punches keeps moving: posing it still
                # would erase the action the text names.
                held = ((bool(re.search(r"\b(held still|holds|keeps|does not move)\b", text))
                         and not re.search(r"\b(waves|punches|flaps|throws)\b", text))
                        or any(c.quantity in ("on_hip", "folded") for c in arm_claims))   # a posed hand rests
                elbow = next((c for c in claims if c.part == part
                              and c.quantity in ("grade:elbow_deg", "grade:peak_elbow_deg")), None)
                aim = None if elbow is None else target_value(elbow, out)
                posed = _pose_arm(out, arm_claims, _frame(out), held, aim)
                if not held and not gesturing(text) and _reads_as_gesture(posed, part):
                    # The movement kept around the posed wrist is a raise or a wave of the source
                    # (a dance's arms under "extended to the side, hand at shoulder height"):
                    # a pose the text names without a gesture is held instead.
                    posed = _pose_arm(out, arm_claims, _frame(out), True, aim)
                # Keep the edit only when it brings the arm's claims closer to holding and
                # leaves a wave the text names still waving.
                better = np.mean(claim_shares(arm_claims, posed)) > np.mean(claim_shares(arm_claims, out))
                if better and (not re.search(r"\bwaves\b", text)
                               or _wave_share(posed, part) >= 0.5 * _wave_share(out, part)):
                    out = posed
                    enforced += arm_failing
        # The knees (everything above them shifts down or up, the arms' poses with it), then
        # the elbow and the swing over the arm's place; then events, over the poses they start
        # from, each kept only where it adds events.
        for claim in (c for c in claims if _graded(c) and c.part.endswith("_leg")):
            if claim_shares([claim], out)[0] < claim.share:
                out = _graded_edit(out, claim, claims, enforced, parts.get(claim.part) or "")
        for claim in (c for c in claims if _graded(c) and c.part.endswith("_arm")):
            if claim_shares([claim], out)[0] < claim.share:    # (posing the arm may have met or broken it)
                out = _graded_edit(out, claim, claims, enforced, parts.get(claim.part) or "")
        for claim in (c for c in failing if c.quantity in ("kicks", "punches")):
            frame = _frame(out)
            acted = _kick(out, claim, frame) if claim.quantity == "kicks" else _punch(out, claim, claims, frame)
            if _event_count(acted, claim) > _event_count(out, claim):
                out = acted
                enforced.append(claim)
        for claim in (c for c in failing if c.quantity == "waves"):
            if _wave_share(out, claim.part) >= claim.low:
                continue                 # (a pose edit may have left it waving)
            waved = _wave(out, claim, _frame(out), parts.get(claim.part) or claim.clause)
            # kept only where it waves more and the arm's pose claims hold as well as before
            pose = [c for c in claims if c.part == claim.part and c.quantity not in ("waves", "punches")]
            if (_wave_share(waved, claim.part) > _wave_share(out, claim.part)
                    and all(a >= b - 0.05 for a, b in zip(claim_shares(pose, waved), claim_shares(pose, out)))):
                out = waved
                enforced.append(claim)
        out = out.astype(np.float32)
    after = claim_shares(claims, out)
    for row, claim, share in zip(rows, claims, after):
        row.update(after=round(share, 3), enforced=any(claim is c for c in enforced))
        if _whole_clip(claim) and row["enforced"]:
            # Held or not over the whole clip: the measured value says more than a share of frames.
            row.update(value_before=round(float(quantity(claim, joints)[0]), 2),
                       value_after=round(float(quantity(claim, out)[0]), 2))
    edited = {c.part for c in enforced}
    return out, ConstraintReport(rows, sorted(edited, key=sk.PART_NAMES.index), _style_report(style, joints, out))
