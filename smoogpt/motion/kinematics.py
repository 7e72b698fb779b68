"""Kinematic measurements behind the describer: what each body part does, in numbers.

    stats = measure(joints)              # (T, 22, 3) metres, Y up → MotionStats
    stats.root.speed, stats.backbone.lean_deg, stats.left_arm.swing, stats.right_leg.step_length
    stats.summary()                      # flat dict of the main numbers (style-vs-normal tables)

Everything is measured in the body's own frame. The facing direction f_t (unit, horizontal)
comes from the hips and shoulders (`forward_directions`, lightly smoothed); the body's left
is l_t = up × f_t (SMPL faces +Z with its left at +X). A vector v has body coordinates
(v·l, v_y, v·f): lateral (left positive), up, forward. Per-side numbers use *outward*
(lateral for the left side, −lateral for the right side), so a mirrored motion
(`mirror_joints`) gives the same numbers with the sides swapped and signed lateral
quantities negated. That is what makes the describer mirror-symmetric.

Before measuring, the body is scaled as a whole so that its legs (hip→knee→ankle, mean of
both sides) are as long as HumanML3D's, and put on its floor, so the metre thresholds in
`Thresholds` hold for every performer. Scaling, unlike retargeting to HumanML3D's bone
lengths (which differ slightly between left and right), keeps a mirrored motion exactly
the mirror image, so the left-side numbers of one are the right-side numbers of the other.

Per-frame states (travel direction, hand height level, lean, turning) become phases by
`segment`, which merges states shorter than `Thresholds.min_phase_s` into their longer
neighbour. All decision thresholds live in the one frozen `Thresholds`; its defaults were
calibrated on the Bandai Namco takes (see its docstring).
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

from smoogpt import skeleton as sk
from smoogpt.motion.actions import ACTION_THRESHOLDS, ActionStats, ActionThresholds, measure_actions
from smoogpt.motion.representation import forward_directions, validate_joints

_UP = np.array([0.0, 1.0, 0.0])
J = sk.JOINT_INDEX
SIDES = ("left", "right")
# Hand height levels, lowest first (arm phases use these labels).
ARM_LEVELS = ("low", "hip", "chest", "shoulder", "head", "above_head")
# Root travel directions in the body frame (root phases use these labels, plus "still").
DIRECTIONS = ("forward", "forward_left", "left", "backward_left", "backward",
              "backward_right", "right", "forward_right")


@dataclass(frozen=True)
class Thresholds:
    """Every number the measurements and the describer decide with (metres, seconds, degrees).

    Calibrated on the Bandai Namco takes (734 of them, all 26 contents and 22 styles; the
    normal style as the reference body) scaled to HumanML3D's leg length (hip→ankle
    0.82 m): standing pelvis ≈ 0.93 m, arm (shoulder→wrist) ≈ 0.53 m. Per-style medians
    behind the choices are in the describer's report; a field's comment says what it decides.
    These decide what a part does (travel, raise, wave, kick); how it does it (swing size,
    step length, bounce, head, knee, stance …) is graded against the train split's
    distribution instead (`smoogpt.text.calibration`).
    """

    # --- signal processing -------------------------------------------------------------
    facing_smoothing_s: float = 0.25     # σ of the facing direction's Gaussian smoothing
    velocity_smoothing_s: float = 0.1    # σ of the Gaussian smoothing of velocities
    direction_smoothing_s: float = 0.25  # σ of the smoothing of the travel direction (keeps a 1 s zigzag)
    min_phase_s: float = 0.4             # per-frame states shorter than this merge into a neighbour
    # --- root ----------------------------------------------------------------------------
    still_speed: float = 0.25            # m/s: pelvis horizontal speed below this is "still"
    slow_speed: float = 0.9              # m/s: mean moving speed below this is "slowly"
    fast_speed: float = 1.9              # m/s: at or above this is "quickly"
    run_speed: float = 2.3               # m/s: a mean speed at or above this is running, flight or not
    sprint_speed: float = 4.0            # m/s: at or above this a run is "very fast"
    run_flight_share: float = 0.12       # share of moving frames with both feet off the ground → running
    jog_flight_share: float = 0.03       # ... or this much flight at a running cadence:
    jog_cadence: float = 145.0           # steps per minute
    min_travel: float = 0.35             # m: a moving phase covering less is a small step, not travel
    forward_cone_deg: float = 15.0       # travel within this angle of the facing is "forward"
    diagonal_cone_deg: float = 65.0      # ... up to this, diagonal (forward and to the left)
    side_cone_deg: float = 115.0         # ... up to this, sideways; then diagonal backward
    backward_cone_deg: float = 155.0     # ... beyond this, backward
    turn_min_deg: float = 30.0           # heading change below this is not a turn
    turn_rate: float = 15.0              # deg/s: heading changing faster than this is turning
    turn_smoothing_s: float = 0.4        # σ of the heading smoothing before its rate (gait wobble)
    path_turn_edge_s: float = 0.5        # the path's turn: travel direction over the first and last this long
    spin_deg: float = 400.0              # a turn beyond this is spinning around several times
    oscillation_detrend_s: float = 0.5   # σ of the slow trend removed from bounce and sway signals
    sway_min: float = 0.09               # m: peak-to-peak lateral pelvis oscillation
    crouch_ratio: float = 0.88           # pelvis height / standing pelvis height below this: lowered
    high_pelvis_ratio: float = 1.04      # above this: pelvis high (on the toes, stretched)
    hop_clearance: float = 0.08          # m: both feet this far above the floor → airborne
    hop_min_rise: float = 0.06           # m: pelvis this far above its standing height in the air → hop
    hop_min_frames: int = 2              # airborne at least this many frames
    # --- backbone -------------------------------------------------------------------------
    lean_smoothing_s: float = 0.1        # σ of the trunk pitch smoothing before lean phases and bows
    lean_slight_deg: float = 10.0        # trunk pitch (pelvis→neck from vertical) for "slightly"
    lean_strong_deg: float = 25.0        # ... for "strongly"
    lean_back_deg: float = -6.0          # pitch below this leans back
    side_lean_deg: float = 7.0           # trunk roll for "leans to the left / right"
    hunch_deg: float = 20.0              # upper-spine pitch minus lower-trunk pitch for "hunched"
    bow_min_deg: float = 18.0            # trunk pitch peak for a bow
    bow_return_deg: float = 10.0         # the bow ends at least this much below its peak
    twist_deg: float = 15.0              # shoulder line vs hip line yaw (median) for "twists"
    stiff_travel_share: float = 0.5      # ... judged only when travelling at least this share of the clip
    # --- arms -----------------------------------------------------------------------------
    above_head_margin: float = 0.06      # m: wrist this far above the head joint → "above the head"
    level_shoulder: float = -0.15        # (wrist − shoulder height) / arm length at or above → shoulder
    level_chest: float = -0.45           # ... chest
    level_hip: float = -0.72             # ... hip; below: hanging low
    head_level_share: float = 0.5        # between shoulder and head joint, above this share → head level
    raise_min_level: str = "chest"       # a phase at or above this level is a raise of the hand
    reach_forward: float = 0.7           # forward (wrist − shoulder) / arm length: "extended forward"
    reach_side: float = 0.7              # outward (wrist − shoulder) / arm length: "extended to the side"
    elbow_bent_deg: float = 125.0        # median elbow angle below this: "elbow bent"
    elbow_straight_deg: float = 160.0    # ... above this: "elbow straight"
    swing_min: float = 0.08              # m: forward wrist p2p while moving, below it: no swing
    wave_min_level: str = "chest"        # waving needs the hand at least this high
    wave_highpass_s: float = 0.3         # σ of the slow trend removed before looking for oscillation
    wave_trim_s: float = 0.25            # ends of a raised phase ignored (raising, lowering)
    wave_min_s: float = 0.8              # shortest oscillating stretch
    wave_min_speed: float = 0.03         # m/s: rms side-to-side forearm speed (a wrist-only wave ≈ 0.1)
    wave_lateral_ratio: float = 1.0      # side-to-side over forward-back motion in a wave
    wave_periodicity: float = 0.35       # normalised autocorrelation peak of a regular oscillation
    wave_min_hz: float = 0.5             # oscillation rates considered
    wave_max_hz: float = 4.0
    wave_fast_hz: float = 1.8            # side-to-side cycles per second for "quickly"
    wave_slow_hz: float = 0.9            # ... below this: "slowly"
    wave_small: float = 0.1              # m: p2p excursion below this: small
    wave_large: float = 0.3              # ... above this: large
    flap_min_speed: float = 0.4          # m/s: rms up-down wrist speed for flapping
    still_arm_speed: float = 0.12        # m/s: wrist speed (relative to shoulder, p90) below → held still
    together_min_motion: float = 0.03    # m: rms wrist excursion both arms need for a correlation
    together_corr: float = 0.6           # correlation of the two wrists' motion for "together"
    alternate_corr: float = -0.6         # ... for "alternating"
    hip_hand_distance: float = 0.16      # m: wrist within this of a point above the hip → hand on the hip
    hip_hand_height: float = 0.1         # m: that point's height above the hip joint
    behind_back: float = -0.12           # m: wrist forward of the pelvis below this → behind the back
    punch_speed: float = 1.2             # m/s: peak rate at which the shoulder→wrist distance grows
    punch_bent: float = 0.65             # shoulder→wrist distance / arm length before a punch, below
    punch_straight: float = 0.85         # ... at its end, above
    punch_forward: float = 0.45          # forward reach / arm length at its end, at least
    punch_gap_s: float = 0.3             # punches at least this far apart
    punch_window_s: float = 0.25         # bent before / straight after the peak within this
    punch_over_wave: int = 2             # this many punches outweigh a wave-like forearm swing
    flap_share: float = 0.3              # share of frames flapping for "flaps up and down"
    pose_share: float = 0.6              # share of frames a pose must hold to be reported
    pose_speed: float = 0.3              # m/s: a hand moving slower than this rests in a pose
    folded_elbow_deg: float = 100.0      # elbow angle below this with the wrist across the midline
    # --- legs -----------------------------------------------------------------------------
    contact_toe_height: float = 0.05     # m above the floor
    contact_ankle_height: float = 0.05   # m above the flat-foot ankle height
    contact_speed: float = 0.6           # m/s horizontal
    knee_lift_deg: float = 60.0          # thigh flexion (from vertical, forward) peak: knee lifted high
    stiff_knee_deg: float = 35.0         # walking with peak knee flexion below this: straight and stiff
    cross_share: float = 0.35            # share of this foot's contacts across the midline: feet cross
    kick_height: float = 0.35            # m: ankle above the floor, ahead or to the side, for a kick
    kick_high: float = 0.7               # m: kick peak at or above this: high
    kick_speed: float = 2.0              # m/s: ankle speed peak in a kick
    kick_reach: float = 0.25             # m: ankle ahead of / outward from the hip at the peak
    kick_gap_s: float = 0.4              # kicks at least this far apart
    kick_window_s: float = 0.2           # the speed peak within this of the height peak
    shuffle_clearance: float = 0.05      # m: median toe clearance in swing below this: shuffles
    drag_ratio: float = 0.5              # this foot's clearance below this × the other's: drags it
    toes_share: float = 0.6              # share of contact frames with the heel up: on the toes
    heels_share: float = 0.5             # share of contact frames with the toes up: on the heels
    heel_up: float = 0.05                # m: ankle above its flat height while the toes touch
    toe_up: float = 0.05                 # m: toes above the floor while the heel touches
    limp_ratio: float = 0.7              # this foot's mean stance time below this × the other's
    limp_min_steps: int = 3              # ... with at least this many steps on each foot
    gait_min_steps: int = 2              # steps needed before judging shuffling or dragging
    still_leg_speed: float = 0.15        # m/s: ankle speed p90 below this: the leg stands still


THRESHOLDS = Thresholds()


@dataclass(frozen=True)
class Phase:
    """A run of frames [start, end) sharing one state label."""

    label: str
    start: int
    end: int

    @property
    def frames(self) -> int:
        return self.end - self.start


@dataclass(frozen=True)
class RootStats:
    """Pelvis trajectory. Angles: positive = to the body's left (counter-clockwise from above)."""

    speed: float                  # m/s, mean over moving frames (0 if never moving)
    peak_speed: float             # m/s, 95th percentile
    distance: float               # m travelled on the ground
    moving_share: float           # share of frames moving
    direction: str                # dominant travel direction (DIRECTIONS) or "still"
    direction_deg: float          # angle of mean body-frame travel, 0 = forward, + = left
    turn_deg: float               # net heading change of the facing, + = left
    path_turn_deg: float          # net change of the travel direction while moving, + = left
    turns: tuple[float, ...]      # heading change of each turning phase, degrees, + = left
    gait: str                     # "still", "walk" or "run"
    flight_share: float           # share of moving frames with both feet in the air
    bounce: float                 # m, p2p vertical pelvis oscillation while moving
    sway: float                   # m, p2p lateral pelvis oscillation
    pelvis_height: float          # m, median
    pelvis_height_ratio: float    # median pelvis height / standing pelvis height
    hops: int                     # airborne phases with a raised pelvis, not while running
    stops: int                    # still phases between moving phases
    phases: tuple[Phase, ...]     # "still" or a direction
    phase_speeds: tuple[float, ...]  # m/s, mean speed in each phase
    phase_distances: tuple[float, ...]  # m, net ground displacement over each phase


@dataclass(frozen=True)
class BackboneStats:
    """Trunk and head angles in degrees; pitch + = forward, roll/yaw + = to the left."""

    lean_deg: float               # median trunk pitch (pelvis→neck from vertical)
    lean_peak_deg: float          # 95th-percentile pitch
    side_lean_deg: float          # median trunk roll
    hunch_deg: float              # median upper-spine pitch minus lower-trunk pitch
    head_pitch_deg: float         # median neck→head pitch
    twist_deg: float              # median shoulder-line yaw minus hip-line yaw
    twist_range_deg: float        # p2p of that yaw
    roll_range_deg: float         # p2p trunk roll
    bows: int                     # lean peaks that return
    phases: tuple[Phase, ...]     # "upright", "lean_slight", "lean_strong", "lean_back"


@dataclass(frozen=True)
class ArmStats:
    """One arm; heights relative to this side's shoulder, lengths in metres."""

    side: str
    level: str                    # dominant hand height level (ARM_LEVELS)
    peak_level: str               # highest level held for a phase
    height: float                 # median (wrist − shoulder height) / arm length
    peak_height: float            # 95th percentile of it
    raised_share: float           # share of frames at or above `raise_min_level`
    above_head_share: float       # share of frames above the head
    elbow_deg: float              # median elbow angle (180 = straight)
    forward_reach: float          # median forward (wrist − shoulder) / arm length
    side_reach: float             # median outward (wrist − shoulder) / arm length
    swing: float                  # m, p2p forward wrist excursion while moving
    wave_hz: float                # side-to-side cycles per second (0 if not waving)
    wave_size: float              # m, median p2p of the side-to-side excursions
    wave_share: float             # share of frames inside a waving burst
    flap_share: float             # share of frames inside an up-down burst
    speed: float                  # m/s, p90 wrist speed relative to the shoulder
    together: float               # correlation with the other wrist's motion (+1 together, −1 alternating)
    punches: int
    hip_share: float              # share of frames with the hand on the hip
    behind_share: float           # share of frames with the hand behind the back
    folded_share: float           # share of frames with the forearm across the chest
    peak_forward_reach: float     # median forward reach over the frames at the peak level
    peak_side_reach: float        # median outward reach over those frames
    peak_elbow_deg: float         # median elbow angle over those frames
    phases: tuple[Phase, ...]     # hand height levels
    wave_phases: tuple[Phase, ...]  # "wave" / "none"


@dataclass(frozen=True)
class LegStats:
    """One leg; steps are counted at this foot's ground contacts."""

    side: str
    steps: int                    # contacts of this foot after a swing
    cadence: float                # steps per minute, both feet, over the stepping span
    step_length: float            # m, median distance to the other ankle at this foot's contacts
    knee_lift_deg: float          # 95th-percentile thigh flexion forward
    knee_flexion_deg: float       # median knee flexion while this foot is on the ground
    knee_peak_deg: float          # 95th-percentile knee flexion
    stance_width: float           # m, median lateral distance between the ankles
    cross_share: float            # share of contact frames with the foot across the midline
    clearance: float              # m, median peak toe height of this foot's swings
    toes_share: float             # share of contact frames on the toes
    heels_share: float            # share of contact frames on the heels
    stance_s: float               # mean contact duration, seconds
    contact_share: float          # share of frames on the ground
    kicks: int
    kick_height: float            # m, highest kick's ankle height (0 without kicks)
    kick_direction: str           # "forward", "side" or "" without kicks
    still: bool


@dataclass(frozen=True)
class MotionStats:
    """Measured properties of one motion, one field per body part (PART_NAMES)."""

    frames: int
    seconds: float
    standing_pelvis_height: float
    root: RootStats
    backbone: BackboneStats
    left_arm: ArmStats
    right_arm: ArmStats
    left_leg: LegStats
    right_leg: LegStats
    actions: ActionStats | None = None   # jumps, squats, lying, throws … (smoogpt.motion.actions)

    def part(self, name: str):
        """Stats of one part by its PART_NAMES name."""
        return getattr(self, name)

    def summary(self) -> dict[str, float]:
        """The main numbers, side-neutral where two sides exist (means of left and right)."""
        arms, legs = (self.left_arm, self.right_arm), (self.left_leg, self.right_leg)

        def mean(values) -> float:
            return float(np.mean(list(values)))

        return {
            "speed": self.root.speed,
            "turn_deg": self.root.turn_deg,
            "pelvis_height": self.root.pelvis_height,
            "pelvis_height_ratio": self.root.pelvis_height_ratio,
            "bounce": self.root.bounce,
            "sway": self.root.sway,
            "lean_deg": self.backbone.lean_deg,
            "side_lean_abs_deg": abs(self.backbone.side_lean_deg),
            "hunch_deg": self.backbone.hunch_deg,
            "head_pitch_deg": self.backbone.head_pitch_deg,
            "twist_range_deg": self.backbone.twist_range_deg,
            "roll_range_deg": self.backbone.roll_range_deg,
            "arm_swing": mean(a.swing for a in arms),
            "hand_height": mean(a.height for a in arms),
            "elbow_deg": mean(a.elbow_deg for a in arms),
            "arm_speed": mean(a.speed for a in arms),
            "cadence": self.left_leg.cadence,
            "step_length": mean(l.step_length for l in legs),
            "knee_lift_deg": mean(l.knee_lift_deg for l in legs),
            "knee_flexion_deg": mean(l.knee_flexion_deg for l in legs),
            "stance_width": self.left_leg.stance_width,
            "clearance": mean(l.clearance for l in legs),
        }

    def as_dict(self) -> dict:
        """Every field as plain Python values (nested dicts; a phase is {"label", "start", "end"})."""
        return asdict(self)


# --- helpers ----------------------------------------------------------------------------
def _runs(values: Sequence) -> list[list]:
    """Run-length encoding: [[value, start, end), ...] of a 1-D sequence."""
    arr = np.asarray(values)
    if len(arr) == 0:
        return []
    change = np.flatnonzero(arr[1:] != arr[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(arr)]])
    return [[arr[a].item(), int(a), int(b)] for a, b in zip(starts, ends)]


def segment(labels: Sequence, min_frames: int) -> tuple[Phase, ...]:
    """Runs of equal labels, with runs shorter than `min_frames` merged away.

    The shortest short run is merged into its longer neighbour (the earlier one on a tie)
    until every run is long enough or one run is left. Depends only on run lengths and
    positions, never on label names, so mirrored label sequences segment the same way.
    """
    runs = _runs(labels)
    while len(runs) > 1:
        lengths = [r[2] - r[1] for r in runs]
        i = int(np.argmin(lengths))
        if lengths[i] >= min_frames:
            break
        if i == 0:
            target = 1
        elif i == len(runs) - 1:
            target = i - 1
        else:
            target = i - 1 if lengths[i - 1] >= lengths[i + 1] else i + 1
        if target < i:
            runs[target][2] = runs[i][2]
        else:
            runs[target][1] = runs[i][1]
        del runs[i]
        merged: list[list] = []
        for run in runs:
            if merged and merged[-1][0] == run[0]:
                merged[-1][2] = run[2]
            else:
                merged.append(run)
        runs = merged
    return tuple(Phase(label, start, end) for label, start, end in runs)


def _smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    if sigma_frames <= 0 or len(x) < 2:
        return x
    return gaussian_filter1d(x, sigma_frames, axis=0, mode="nearest")


def _velocity(x: np.ndarray) -> np.ndarray:
    """Per-second time derivative along axis 0 (central differences)."""
    return np.gradient(x, axis=0) * sk.FPS


def _p2p(x: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Robust peak-to-peak (5th to 95th percentile) of x, over mask if given."""
    if mask is not None:
        x = x[mask]
    if len(x) < 2:
        return 0.0
    lo, hi = np.percentile(x, [5, 95])
    return float(hi - lo)


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between (..., 3) vectors."""
    cos = (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)).clip(1e-9)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _yaw(v: np.ndarray) -> np.ndarray:
    """Yaw (radians) of horizontal vectors (..., 3); + turns +Z towards +X (the body's left)."""
    return np.arctan2(v[..., 0], v[..., 2])


def _wrap_deg(angle: np.ndarray) -> np.ndarray:
    return (angle + 180.0) % 360.0 - 180.0


def _oscillation(x: np.ndarray, other: np.ndarray, candidate: np.ndarray, min_speed: float,
                 th: Thresholds) -> tuple[np.ndarray, float, float]:
    """Periodic oscillation of signal x (T,) in metres inside runs of `candidate` frames.

    Works on the velocity of x with its slow trend removed: differentiating weights a fast
    small wave (a hand waved from the wrist moves the forearm ~2 cm at 2.5 Hz) as much as a
    slow large one, and removes drift. A run (trimmed by `wave_trim_s` at both ends, so that
    raising and lowering the hand do not count) oscillates when that velocity has rms ≥
    `min_speed` (m/s), at least `wave_lateral_ratio` times the rms of `other`'s (the
    direction that must not dominate), and its normalised autocorrelation has a local peak
    ≥ `wave_periodicity` at a period between 1/`wave_max_hz` and 1/`wave_min_hz`.
    Returns (mask of oscillating frames, cycles per second, median p2p size of x in
    metres), zeros without oscillation.
    """
    fps = sk.FPS
    mask = np.zeros(len(x), dtype=bool)
    if len(x) < 3:
        return mask, 0.0, 0.0
    x_high = x - _smooth(x, th.wave_highpass_s * fps)
    x_speed = _velocity(x_high)
    other_speed = _velocity(other - _smooth(other, th.wave_highpass_s * fps))
    trim, shortest = round(th.wave_trim_s * fps), max(4, round(th.wave_min_s * fps))
    lo = max(2, round(fps / th.wave_max_hz))
    rates, sizes = [], []
    for run in segment(candidate, 1):
        start, end = run.start + trim, run.end - trim
        if not run.label or end - start < shortest:
            continue
        v = x_speed[start:end] - x_speed[start:end].mean()
        rms = float(np.sqrt((v ** 2).mean()))
        if rms < min_speed or rms < th.wave_lateral_ratio * float(other_speed[start:end].std()):
            continue
        autocorr = np.correlate(v, v, mode="full")[len(v) - 1:] / (v ** 2).sum()
        hi = min(round(fps / th.wave_min_hz), len(v) // 2)
        if hi <= lo:
            continue
        lag = lo + int(np.argmax(autocorr[lo:hi + 1]))
        # A real period is a local peak, not the still-falling autocorrelation of lag lo.
        if autocorr[lag] < th.wave_periodicity or autocorr[lag] <= autocorr[lag - 1]:
            continue
        mask[run.start:run.end] = True
        rates.append(fps / lag)
        sizes.append(_p2p(x_high[start:end]))
    if not rates:
        return mask, 0.0, 0.0
    return mask, float(np.median(rates)), float(np.median(sizes))


_SMPL_LEG = float(np.mean([sk.BONE_LENGTHS[J[f"{s}_knee"]] + sk.BONE_LENGTHS[J[f"{s}_ankle"]] for s in SIDES]))


def _bone(joints: np.ndarray, child: str) -> np.ndarray:
    """Per-frame length (T,) of the bone from `child`'s parent to `child`."""
    c = J[child]
    return np.linalg.norm(joints[:, c] - joints[:, sk.PARENTS[c]], axis=-1)


def _arm_length(joints: np.ndarray, side: str) -> float:
    """Shoulder→elbow→wrist length of one side, metres (median over frames)."""
    return float(np.median(_bone(joints, f"{side}_elbow") + _bone(joints, f"{side}_wrist")))


@dataclass(frozen=True)
class _Body:
    """Per-frame body frame and shared signals (internal)."""

    joints: np.ndarray            # (T, 22, 3), floor at y = 0
    forward: np.ndarray           # (T, 3)
    left: np.ndarray              # (T, 3)
    moving: np.ndarray            # (T,) bool
    contact: dict                 # side → (T,) bool
    flat_ankle: float             # ankle height with the foot flat, m

    def body(self, v: np.ndarray) -> np.ndarray:
        """World vectors (T, ..., 3) → body coordinates (lateral-left, up, forward)."""
        shape = (len(v),) + (1,) * (v.ndim - 2) + (3,)
        left = self.left.reshape(shape)
        forward = self.forward.reshape(shape)
        return np.stack([(v * left).sum(-1), v[..., 1], (v * forward).sum(-1)], axis=-1)


def _prepare(joints: np.ndarray, th: Thresholds) -> _Body:
    """Scale, floor, body frame, moving frames and foot contacts of a (T, 22, 3) motion."""
    joints = validate_joints(joints, min_frames=1) * 1.0
    leg = np.median(sum(_bone(joints, f"{s}_knee") + _bone(joints, f"{s}_ankle") for s in SIDES) / 2.0)
    joints *= _SMPL_LEG / max(float(leg), 1e-6)
    if len(joints) == 1:
        joints = np.repeat(joints, 2, axis=0)
    feet = joints[:, [J["left_ankle"], J["right_ankle"], J["left_foot"], J["right_foot"]], 1]
    joints[..., 1] -= np.percentile(feet.min(axis=1), 2)
    fps = sk.FPS
    forward = _smooth(forward_directions(joints, smooth=False), th.facing_smoothing_s * fps)
    forward[:, 1] = 0.0
    forward /= np.linalg.norm(forward, axis=-1, keepdims=True).clip(1e-8)
    left = np.cross(_UP, forward)

    # Differentiate, then smooth: smoothing positions first would slow down the clip's ends.
    speed = np.linalg.norm(_smooth(_velocity(joints[:, 0]), th.velocity_smoothing_s * fps)[:, [0, 2]], axis=-1)
    moving = speed >= th.still_speed

    ankles = {s: joints[:, J[f"{s}_ankle"]] for s in SIDES}
    toes = {s: joints[:, J[f"{s}_foot"]] for s in SIDES}
    flat_ankle = float(np.percentile(np.concatenate([ankles[s][:, 1] for s in SIDES]), 5))
    contact = {}
    for s in SIDES:
        ankle_speed = np.linalg.norm(_velocity(_smooth(ankles[s], 1.0))[:, [0, 2]], axis=-1)
        toe_speed = np.linalg.norm(_velocity(_smooth(toes[s], 1.0))[:, [0, 2]], axis=-1)
        ankle_down = (ankles[s][:, 1] < flat_ankle + th.contact_ankle_height) & (ankle_speed < th.contact_speed)
        toe_down = (toes[s][:, 1] < th.contact_toe_height) & (toe_speed < th.contact_speed)
        contact[s] = ankle_down | toe_down
    return _Body(joints, forward, left, moving, contact, flat_ankle)


def foot_contacts(joints: np.ndarray, th: Thresholds = THRESHOLDS) -> dict[str, np.ndarray]:
    """{"left", "right"}: (T,) bool, each foot on the ground (the describer's own contacts)."""
    return {side: c[:len(joints)] for side, c in _prepare(joints, th).contact.items()}


# --- root -------------------------------------------------------------------------------
def _onsets(contact: np.ndarray) -> list[int]:
    """Frames where a foot lands after at least two frames in the air."""
    return [i for i in range(2, len(contact)) if contact[i] and not contact[i - 1] and not contact[i - 2]]


def _cadence(b: _Body) -> float:
    """Steps per minute, both feet, over the span from the first to the last landing."""
    landings = sorted(_onsets(b.contact["left"]) + _onsets(b.contact["right"]))
    if len(landings) < 3 or landings[-1] == landings[0]:
        return 0.0
    return (len(landings) - 1) / ((landings[-1] - landings[0]) / sk.FPS) * 60.0


def _direction_label(angle_deg: float, th: Thresholds) -> str:
    a, side = abs(angle_deg), ("left" if angle_deg > 0 else "right")
    if a <= th.forward_cone_deg:
        return "forward"
    if a <= th.diagonal_cone_deg:
        return f"forward_{side}"
    if a <= th.side_cone_deg:
        return side
    if a <= th.backward_cone_deg:
        return f"backward_{side}"
    return "backward"


def _standing_pelvis_height(b: _Body) -> float:
    """Pelvis height this skeleton would have standing with straight legs, in metres."""
    j = b.joints
    hip_drop = np.median(j[:, 0, 1] - 0.5 * (j[:, J["left_hip"], 1] + j[:, J["right_hip"], 1]))
    leg = _SMPL_LEG
    return float(hip_drop + leg + b.flat_ankle)


def _measure_root(b: _Body, standing: float, th: Thresholds) -> RootStats:
    j, fps = b.joints, sk.FPS
    n = len(j)
    pelvis = j[:, 0]
    velocity = _smooth(_velocity(pelvis), th.velocity_smoothing_s * fps)
    velocity[:, 1] = 0.0
    speed = np.linalg.norm(velocity, axis=-1)
    local = b.body(velocity)                                     # (T, 3)
    smooth_local = _smooth(local, th.direction_smoothing_s * fps)   # evens out the sway of the steps
    angle = np.degrees(np.arctan2(smooth_local[:, 0], smooth_local[:, 2]))
    yaw = np.degrees(np.unwrap(_yaw(b.forward)))
    rate = _velocity(_smooth(yaw, th.turn_smoothing_s * fps))
    turning = np.abs(rate) > th.turn_rate
    # While turning, the body leads its curving path, so diagonal travel then is forward
    # (or backward) travel; sideways is read only while the heading is steady.
    steady = np.where(np.abs(angle) <= th.diagonal_cone_deg, 0.0, np.where(np.abs(angle) >= 180.0 - th.diagonal_cone_deg,
                                                                          180.0, angle))
    angle = np.where(turning, steady, angle)
    labels = [(_direction_label(a, th) if m else "still") for a, m in zip(angle, b.moving)]
    phases = segment(labels, max(1, round(th.min_phase_s * fps)))
    moving = b.moving
    if moving.any():
        mean_local = local[moving].mean(0)
        direction_deg = float(np.degrees(np.arctan2(mean_local[0], mean_local[2])))
        direction = _direction_label(direction_deg, th)
        mean_speed = float(speed[moving].mean())
    else:
        direction_deg, direction, mean_speed = 0.0, "still", 0.0
    turn = float(yaw[-1] - yaw[0])
    # Turning phases: where the (further smoothed) heading changes faster than
    # `turn_rate`; each phase's heading change, if at least `turn_min_deg`, is one turn.
    turn_labels = np.where(rate > th.turn_rate, 1, np.where(rate < -th.turn_rate, -1, 0))
    turns = tuple(float(yaw[min(p.end, n - 1)] - yaw[max(p.start - 1, 0)])
                  for p in segment(turn_labels, max(1, round(th.min_phase_s * fps))) if p.label != 0)
    turns = tuple(t for t in turns if abs(t) >= th.turn_min_deg)
    # The path's own turn: travel direction over the first and the last half second of
    # moving (a walk along a curve can keep facing a little off its path).
    path_turn = 0.0
    travel = _smooth(velocity, th.direction_smoothing_s * fps)[moving]
    edge = max(1, round(th.path_turn_edge_s * fps))
    if len(travel) >= 3 * edge:
        heading = np.degrees(np.unwrap(_yaw(travel)))
        path_turn = float(np.median(heading[-edge:]) - np.median(heading[:edge]))

    airborne = ~(b.contact["left"] | b.contact["right"])
    flight_share = float(airborne[moving].mean()) if moving.any() else 0.0
    cadence = _cadence(b)
    if not moving.any():
        gait = "still"
    elif (flight_share >= th.run_flight_share or mean_speed >= th.run_speed
          or (flight_share >= th.jog_flight_share and cadence >= th.jog_cadence)):
        gait = "run"
    else:
        gait = "walk"

    height = j[:, 0, 1]
    detrended = height - _smooth(height, th.oscillation_detrend_s * fps)
    bounce = _p2p(detrended, moving) if moving.sum() >= 4 else 0.0
    # Sway: the lateral (body-frame) pelvis velocity with its slow part removed, integrated;
    # in the body frame a curved path or a sidestep leaves no oscillation behind.
    lateral_velocity = local[:, 0] - _smooth(local[:, 0], th.oscillation_detrend_s * fps)
    lateral = np.cumsum(lateral_velocity) / fps
    sway = _p2p(lateral - _smooth(lateral, th.oscillation_detrend_s * fps))

    feet = j[:, [J["left_ankle"], J["right_ankle"], J["left_foot"], J["right_foot"]], 1]
    air = (feet.min(axis=1) > th.hop_clearance) & (height > standing + th.hop_min_rise)
    hops = 0 if gait == "run" else sum(1 for p in segment(air, 1) if p.label and p.frames >= th.hop_min_frames)

    moving_phases = [p.label != "still" for p in phases]
    stops = sum(1 for i in range(1, len(phases) - 1)
                if not moving_phases[i] and moving_phases[i - 1] and moving_phases[i + 1])
    distance = float(np.linalg.norm(np.diff(pelvis[:, [0, 2]], axis=0), axis=-1).sum())
    return RootStats(
        speed=mean_speed, peak_speed=float(np.percentile(speed, 95)), distance=distance,
        moving_share=float(moving.mean()), direction=direction, direction_deg=direction_deg,
        turn_deg=turn, path_turn_deg=path_turn, turns=turns, gait=gait, flight_share=flight_share, bounce=bounce, sway=sway,
        pelvis_height=float(np.median(height)), pelvis_height_ratio=float(np.median(height) / standing),
        hops=hops, stops=stops, phases=phases,
        phase_speeds=tuple(float(speed[p.start:p.end].mean()) for p in phases),
        phase_distances=tuple(float(np.linalg.norm(pelvis[p.end - 1, [0, 2]] - pelvis[p.start, [0, 2]]))
                              for p in phases))


# --- backbone ---------------------------------------------------------------------------
def _pitch_roll(b: _Body, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward pitch and leftward roll (degrees) of world vectors (T, 3) from vertical."""
    local = b.body(v)
    pitch = np.degrees(np.arctan2(local[:, 2], local[:, 1]))
    roll = np.degrees(np.arctan2(local[:, 0], local[:, 1]))
    return pitch, roll


def _measure_backbone(b: _Body, th: Thresholds) -> BackboneStats:
    j, fps = b.joints, sk.FPS
    pitch, roll = _pitch_roll(b, j[:, J["neck"]] - j[:, 0])
    lower, _ = _pitch_roll(b, j[:, J["spine2"]] - j[:, 0])
    upper, _ = _pitch_roll(b, j[:, J["neck"]] - j[:, J["spine3"]])
    head, _ = _pitch_roll(b, j[:, J["head"]] - j[:, J["neck"]])
    shoulders = j[:, J["left_shoulder"]] - j[:, J["right_shoulder"]]
    hips = j[:, J["left_hip"]] - j[:, J["right_hip"]]
    # A line's yaw: the direction its left end points to; shoulders turned left → positive.
    twist = _wrap_deg(np.degrees(_yaw(shoulders) - _yaw(hips)))
    twist_range = _p2p(twist)

    smooth_pitch = _smooth(pitch, th.lean_smoothing_s * fps)
    labels = []
    for p in smooth_pitch:
        if p >= th.lean_strong_deg:
            labels.append("lean_strong")
        elif p >= th.lean_slight_deg:
            labels.append("lean_slight")
        elif p <= th.lean_back_deg:
            labels.append("lean_back")
        else:
            labels.append("upright")
    phases = segment(labels, max(1, round(th.min_phase_s * fps)))
    # A bow: a pitch peak well above both the clip's start and its end.
    peaks, _ = find_peaks(smooth_pitch, height=th.bow_min_deg, prominence=th.bow_return_deg)
    bows = 0
    for peak in peaks:
        if b.moving[peak]:
            continue                 # a lean that comes and goes while walking is no bow
        before = smooth_pitch[:peak].min() if peak > 0 else smooth_pitch[peak]
        after = smooth_pitch[peak:].min()
        if smooth_pitch[peak] - before >= th.bow_return_deg and smooth_pitch[peak] - after >= th.bow_return_deg:
            bows += 1
    return BackboneStats(
        lean_deg=float(np.median(pitch)), lean_peak_deg=float(np.percentile(pitch, 95)),
        side_lean_deg=float(np.median(roll)), hunch_deg=float(np.median(upper - lower)),
        head_pitch_deg=float(np.median(head)), twist_deg=float(np.median(twist)),
        twist_range_deg=twist_range, roll_range_deg=_p2p(roll), bows=bows, phases=phases)


# --- arms -------------------------------------------------------------------------------
def _arm_levels(b: _Body, side: str, th: Thresholds) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame level index into ARM_LEVELS and relative height (wrist − shoulder)/arm."""
    j = b.joints
    s, e, w = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
    arm = _arm_length(j, side)
    rel = (j[:, w, 1] - j[:, s, 1]) / arm
    head_y = j[:, J["head"], 1]
    mid_head = j[:, s, 1] + th.head_level_share * (head_y - j[:, s, 1])
    level = np.zeros(len(j), dtype=int)
    level[rel >= th.level_hip] = 1
    level[rel >= th.level_chest] = 2
    level[rel >= th.level_shoulder] = 3
    level[j[:, w, 1] >= mid_head] = 4
    level[j[:, w, 1] >= head_y + th.above_head_margin] = 5
    return level, rel


def _measure_arm(b: _Body, side: str, th: Thresholds) -> ArmStats:
    j, fps = b.joints, sk.FPS
    sign = 1.0 if side == "left" else -1.0
    other = "right" if side == "left" else "left"
    s, e, w = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
    arm = _arm_length(j, side)
    level, rel = _arm_levels(b, side, th)
    min_frames = max(1, round(th.min_phase_s * fps))
    phases = tuple(Phase(ARM_LEVELS[p.label], p.start, p.end) for p in segment(level, min_frames))
    held = [p for p in phases if p.frames >= min_frames or len(phases) == 1]
    peak_level = max((p.label for p in held), key=ARM_LEVELS.index) if held else ARM_LEVELS[int(level.max())]
    counts = np.bincount(level, minlength=len(ARM_LEVELS))
    raise_index = ARM_LEVELS.index(th.raise_min_level)

    hand = b.body(j[:, w] - j[:, s])                            # (T, 3) lateral, up, forward
    forearm = b.body(j[:, w] - j[:, e])
    elbow = _angle_between(j[:, s] - j[:, e], j[:, w] - j[:, e])
    moving = b.moving
    swing = _p2p(hand[:, 2], moving) if moving.sum() >= 4 else 0.0

    # Waving: the forearm swings side to side while the hand is up (pumping arms in a run
    # move forward and back instead); flapping: the hand goes up and down, standing.
    # While walking, only a hand at shoulder height or above counts (arms carried in front
    # swing with the gait).
    raised = (level >= ARM_LEVELS.index(th.wave_min_level)) & (~moving | (level >= ARM_LEVELS.index("shoulder")))
    wave_mask, wave_hz, wave_size = _oscillation(forearm[:, 0] * sign, hand[:, 2], raised,
                                                 th.wave_min_speed, th)
    flap_mask, _, _ = _oscillation(hand[:, 1], hand[:, 2], ~moving & ~wave_mask & (level <= ARM_LEVELS.index("shoulder")),
                                   th.flap_min_speed, th)

    hand_speed = np.linalg.norm(_velocity(_smooth(hand, 1.0)), axis=-1)
    other_hand = b.body(j[:, J[f"{other}_wrist"]] - j[:, J[f"{other}_shoulder"]])
    # Height and forward excursions of both wrists; mirrored poses correlate positively.
    a, c = hand[:, [1, 2]], other_hand[:, [1, 2]]
    a, c = a - a.mean(0), c - c.mean(0)
    if min(np.sqrt((a ** 2).sum(-1).mean()), np.sqrt((c ** 2).sum(-1).mean())) > th.together_min_motion:
        together = float((a * c).sum() / np.sqrt((a ** 2).sum() * (c ** 2).sum()))
    else:
        together = 0.0

    # Punches: the arm goes from bent to straight fast, ending in front at chest height or higher.
    extension = np.linalg.norm(hand, axis=-1) / arm
    extension_speed = _velocity(_smooth(extension, 1.0)) * arm
    punch_peaks, _ = find_peaks(extension_speed, height=th.punch_speed, distance=max(1, round(th.punch_gap_s * fps)))
    window = max(1, round(th.punch_window_s * fps))
    punches = 0
    for p in punch_peaks:
        end = min(len(j) - 1, p + int(np.argmax(extension[p:p + window])))
        punches += bool(extension[max(0, p - window):p + 1].min() < th.punch_bent
                        and extension[end] > th.punch_straight and hand[end, 1] / arm >= th.level_chest
                        and hand[end, 2] / arm >= th.punch_forward)

    # Held poses: the hand rests (moves slowly relative to the shoulder) in a place.
    resting = hand_speed < th.pose_speed
    hip = j[:, J[f"{side}_hip"]] + np.array([0.0, th.hip_hand_height, 0.0])
    hip_share = float(((np.linalg.norm(j[:, w] - hip, axis=-1) < th.hip_hand_distance)
                       & (elbow < th.elbow_bent_deg) & resting).mean())
    behind = b.body(j[:, w] - j[:, 0])[:, 2] < th.behind_back
    behind_share = float((behind & (level <= 1) & (elbow < th.elbow_straight_deg) & resting).mean())
    folded = ((b.body(j[:, w] - j[:, J["spine3"]])[:, 0] * sign < 0.0) & (level >= 2)
              & (elbow < th.folded_elbow_deg) & resting)
    at_peak = level == ARM_LEVELS.index(peak_level)
    if not at_peak.any():
        at_peak = np.ones(len(j), dtype=bool)
    return ArmStats(
        side=side, level=ARM_LEVELS[int(np.argmax(counts))], peak_level=peak_level,
        height=float(np.median(rel)), peak_height=float(np.percentile(rel, 95)),
        raised_share=float((level >= raise_index).mean()), above_head_share=float((level == 5).mean()),
        elbow_deg=float(np.median(elbow)), forward_reach=float(np.median(hand[:, 2]) / arm),
        side_reach=float(np.median(hand[:, 0] * sign) / arm), swing=swing,
        wave_hz=float(wave_hz), wave_size=float(wave_size), wave_share=float(wave_mask.mean()),
        flap_share=float(flap_mask.mean()), speed=float(np.percentile(hand_speed, 90)),
        together=together, punches=punches, hip_share=hip_share, behind_share=behind_share,
        folded_share=float(folded.mean()), peak_forward_reach=float(np.median(hand[at_peak, 2]) / arm),
        peak_side_reach=float(np.median(hand[at_peak, 0] * sign) / arm),
        peak_elbow_deg=float(np.median(elbow[at_peak])), phases=phases,
        wave_phases=tuple(Phase("wave" if p.label else "none", p.start, p.end) for p in segment(wave_mask, min_frames)))


# --- legs -------------------------------------------------------------------------------
def _measure_leg(b: _Body, side: str, th: Thresholds) -> LegStats:
    j, fps = b.joints, sk.FPS
    sign = 1.0 if side == "left" else -1.0
    other = "right" if side == "left" else "left"
    hip, knee, ankle, toe = (J[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
    contact = b.contact[side]
    onsets = _onsets(contact)
    cadence = _cadence(b)
    # Step length: half of this foot's stride, the ground distance between where it left
    # the floor and where it lands again (robust to late contact detection in running).
    runs = segment(contact, 1)
    swings = [p for p in runs if not p.label and 0 < p.start]   # complete or running to the end
    strides = [np.linalg.norm(j[p.end, ankle, [0, 2]] - j[p.start - 1, ankle, [0, 2]])
               for p in swings if p.end < len(j)]
    step_length = float(np.median(strides)) / 2.0 if strides else 0.0

    thigh, _ = _pitch_roll(b, j[:, hip] - j[:, knee])           # forward flexion of the thigh (hip over knee)
    thigh = -thigh                                               # knee ahead of the hip → positive
    flexion = 180.0 - _angle_between(j[:, hip] - j[:, knee], j[:, ankle] - j[:, knee])
    knee_flexion = float(np.median(flexion[contact])) if contact.any() else float(np.median(flexion))

    lateral = b.body(j[:, [J["left_ankle"], J["right_ankle"]]] - j[:, None, 0])[..., 0]   # (T, 2)
    width = float(np.median(np.abs(lateral[:, 0] - lateral[:, 1])))
    own = lateral[:, 0] if side == "left" else lateral[:, 1]
    cross_share = float((own[contact] * sign < 0.0).mean()) if contact.any() else 0.0

    # Toe clearance: the highest toe point of each swing (frames between two contacts).
    clearances = [float(j[p.start:p.end, toe, 1].max()) for p in swings]
    clearance = float(np.median(clearances)) if clearances else 0.0
    ankle_h, toe_h = j[:, ankle, 1] - b.flat_ankle, j[:, toe, 1]
    toes_share = float(((ankle_h > th.heel_up) & (toe_h < th.contact_toe_height))[contact].mean()) if contact.any() else 0.0
    heels_share = float(((toe_h > th.toe_up) & (ankle_h < th.heel_up))[contact].mean()) if contact.any() else 0.0
    stances = [p.frames / fps for p in runs if p.label]
    ankle_speed = np.linalg.norm(_velocity(_smooth(j[:, ankle], 1.0)), axis=-1)

    relative = b.body(j[:, ankle] - j[:, hip])
    smooth_h = _smooth(j[:, ankle, 1], 1.0)
    peaks, _ = find_peaks(smooth_h, height=th.kick_height, distance=max(1, round(th.kick_gap_s * fps)))
    kicks, kick_height, kick_direction = 0, 0.0, ""
    for p in peaks:
        half = max(1, round(th.kick_window_s * fps))
        window = slice(max(0, p - half), min(len(j), p + half + 1))
        forward, outward = relative[p, 2], relative[p, 0] * sign
        if ankle_speed[window].max() < th.kick_speed or max(forward, outward) < th.kick_reach:
            continue
        kicks += 1
        if smooth_h[p] > kick_height:
            kick_height = float(smooth_h[p])
            kick_direction = "forward" if forward >= outward else "side"
    return LegStats(
        side=side, steps=len(onsets), cadence=float(cadence), step_length=step_length,
        knee_lift_deg=float(np.percentile(thigh, 95)), knee_flexion_deg=knee_flexion,
        knee_peak_deg=float(np.percentile(flexion, 95)), stance_width=width, cross_share=cross_share,
        clearance=clearance, toes_share=toes_share, heels_share=heels_share,
        stance_s=float(np.mean(stances)) if stances else 0.0, contact_share=float(contact.mean()),
        kicks=kicks, kick_height=kick_height, kick_direction=kick_direction,
        still=bool(np.percentile(ankle_speed, 90) < th.still_leg_speed))


_MEASURED: "OrderedDict[tuple, MotionStats]" = OrderedDict()
_MEASURED_SIZE = 64
_MEASURED_LOCK = threading.Lock()


def measure(joints: np.ndarray, thresholds: Thresholds = THRESHOLDS,
            action_thresholds: ActionThresholds = ACTION_THRESHOLDS) -> MotionStats:
    """Measure a motion: joints (T, 22, 3) in metres, Y up, at FPS → MotionStats.

    Raises MotionFileError for a badly shaped or non-finite array. The last few results are
    kept by the joints' bytes: one generation measured 17 distinct motions 131 times (the
    constraints re-check every claim on the same edit), 12 ms each; MotionStats is frozen.
    """
    array = np.asarray(joints)
    key = None
    if isinstance(array, np.ndarray) and array.dtype.kind == "f":
        digest = hashlib.blake2b(np.ascontiguousarray(array).view(np.uint8).reshape(-1), digest_size=16).digest()
        key = (digest, array.shape, array.dtype.str, thresholds, action_thresholds)
        with _MEASURED_LOCK:
            if key in _MEASURED:
                _MEASURED.move_to_end(key)
                return _MEASURED[key]
    stats = _measure(joints, thresholds, action_thresholds)
    if key is not None:
        with _MEASURED_LOCK:
            _MEASURED[key] = stats
            while len(_MEASURED) > _MEASURED_SIZE:
                _MEASURED.popitem(last=False)
    return stats


def _measure(joints: np.ndarray, thresholds: Thresholds, action_thresholds: ActionThresholds) -> MotionStats:
    b = _prepare(joints, thresholds)
    standing = _standing_pelvis_height(b)
    actions = measure_actions(b.joints, b.forward, standing, b.flat_ankle, action_thresholds)
    return MotionStats(
        frames=len(np.asarray(joints)), seconds=len(np.asarray(joints)) / sk.FPS,
        standing_pelvis_height=standing,
        root=_measure_root(b, standing, thresholds),
        backbone=_measure_backbone(b, thresholds),
        left_arm=_measure_arm(b, "left", thresholds), right_arm=_measure_arm(b, "right", thresholds),
        left_leg=_measure_leg(b, "left", thresholds), right_leg=_measure_leg(b, "right", thresholds),
        actions=actions)
