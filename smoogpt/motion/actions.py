"""Whole-body actions beyond walking and gesturing: jumps, hops, jumping jacks, squats, sitting,
kneeling, lying, crawling, reaching the floor, clapping, throwing, arm circles, reaching up
and turning upside down — detected from the joints, for the describer's action clauses.

    stats = measure(joints)                       # smoogpt.motion.kinematics
    stats.actions.jumps, stats.actions.squats, stats.actions.lying, stats.actions.left_arm.throws

`measure_actions` works on the motion `kinematics` has already prepared (scaled so that the
legs are HumanML3D's length, floor at y = 0, facing per frame), so its metre thresholds hold
for every performer. Each detector is one or two physical signals compared with a field of
`ActionThresholds`: pelvis height over the standing pelvis height (the legs' length plus the
hip drop), feet off the ground (toe and heel both lifted), the two feet's take-off and
landing times, knee height, wrist height and distance, trunk angle from vertical, head below
the pelvis. How each threshold was chosen — the measurement's quantiles on real clips that do
and do not do the action — is written beside it, and `scripts/calibrate_actions.py` prints
those quantiles again. Mirror-symmetric like the rest of the measurement: per-side numbers
swap with `mirror_joints`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from smoogpt import skeleton as sk

J = sk.JOINT_INDEX
SIDES = ("left", "right")


@dataclass(frozen=True)
class ActionThresholds:
    """Decision numbers of the action detectors (metres after scaling, seconds, degrees).

    Chosen between the measurement on real clips that do the action and on 304 Bandai takes
    that do not (every Bandai-1 take, 130 Bandai-2 takes: walks, runs, dashes, waves, raises,
    bows, punches, kicks, slashes, one dance); `scripts/calibrate_actions.py` prints the
    quantiles (min / 5 % / median / 95 % / max) again. Evidence per field group:
    - flights (foot_off, flight_rise, sync_s): a two-footed jump's feet leave within 0–0.05 s
      of each other (35 flights of the CMU jump and jumping-jack clips, HDM05, DeepMimic);
      the Bandai run and dash flights that rise that high leave 0.35–0.50 s apart. A boxer's
      bounce (CMU box) lifts the pelvis to at most 1.03 × standing, a jump to 1.05–1.33.
    - squat_ratio: squat troughs are 0.37–0.47 of the standing pelvis height (HDM05 ×4, CMU
      ×2); the Bandai takes stay above 0.74 (all but the one dance, 0.30), a jump's landing
      dips to 0.58–0.66 and its crouch is excluded by jump_guard_s.
    - lying (floor_pelvis, horizontal_deg): HDM05 lie-down ends at 0.01–0.12 × standing with
      the trunk 87–93° from vertical; Bandai's trunk stays below 64° (deep bows; dance 79°).
    - hand_floor, bend_deg: HDM05 depositFloor's wrist reaches 0.11–0.18 m with the trunk at
      66–114°; Bandai's lowest wrist has 5 % at 0.71 m (one dance at −0.01).
    - crawling (crawl_*): DeepMimic crawl keeps the pelvis at 0.13–0.39 × standing, the trunk
      at 69–88°, a wrist below 0.25 m and a knee on the floor while the pelvis moves 0.39 m/s.
    - upside down: the cartwheel, flips and roll put the trunk 137–168° from vertical;
      Bandai's stays below 80°. HDM05 bending down puts the head below the hips with the
      feet down, hence the feet-over-the-pelvis condition.
    - arm circles: HDM05's backward circles sweep 363–378° about the shoulder in the sagittal
      plane; Bandai raises and waves sweep less once the wrist's passes near the shoulder's
      axis are left out (one Bandai dance circles).
    - two-handed throw: HDM05 basketball shots keep the wrists 0.26–0.51 m apart (a sword grip in
      Bandai's slash: 0.09–0.20), rise at 0.74–1.16 m/s with the pelvis dipping to 0.86–0.95 ×.
    - reach up: HDM05 grabHighR holds the straight arm forward-up (0.86–0.93 arm lengths
      forward, wrist −0.01 to +0.05 m over the head) 0.7–0.8 s; Bandai raises point up, not
      forward (forward ≤ 0.53 at the peak). A Bandai wave goodbye (bye) and a walk hold the same
      pose: the describer reads no reach while the arm waves or the body travels.
    - claps, kneeling, sitting: no real clip of them is in the shared data; their thresholds
      are physical guesses (a clap's hands both move ≥ 1 m/s towards each other; the retracting
      fist of a Bandai punch comes back to a still guard), checked only to stay silent on Bandai.
    """

    foot_off: float = 0.05           # m: toe and ankle (above its flat height) both this high → foot off the ground
    min_flight_s: float = 0.1        # both feet off at least this long → a flight ...
    flight_rise: float = 1.04        # ... with the pelvis rising above this × its standing height
    flight_clearance: float = 0.075  # ... and both feet at least this high at some frame
    sync_s: float = 0.15             # both feet leave (and land) within this of each other → a two-footed jump
    jump_on_spot: float = 0.3        # m: median pelvis travel per jump below this → on the spot
    min_hops: int = 2                # one-footed hops on the same foot needed to say "hops on the foot"
    jack_open_width: float = 0.45    # m: ankles this far apart (across the body) → feet apart
    jack_closed_width: float = 0.3   # m: ... this close → feet together
    min_jacks: int = 2               # open-with-hands-up phases between closed ones ...
    jack_jump_s: float = 0.3         # ... each within this of a two-footed jump
    squat_ratio: float = 0.6         # pelvis height / standing pelvis height below this → squatting
    squat_knee_deg: float = 80.0     # knee flexion (180 − the knee angle) above this while squatting
    risen_ratio: float = 0.85        # ... above this → standing again
    climb_rise: float = 0.3          # m: climbing: the pelvis ends this much above where it started ...
    climb_feet_rise: float = 0.25    # m: ... with both feet this far above their starting floor (standing on what it climbed)
    jump_guard_s: float = 0.5        # a dip this close before a take-off or after a landing is part of the jump
    sit_ratio: float = 0.72          # pelvis low for sitting ...
    sit_behind: float = 0.25         # m: ... and this far behind the ankles (only a seat holds that)
    sit_thigh: float = 0.15          # m: knee within this of the hip's height (thigh level)
    kneel_height: float = 0.15       # m: a knee this low is on (or at) the floor
    floor_pelvis: float = 0.4        # pelvis / standing below this → the body is down on the floor
    horizontal_deg: float = 60.0     # trunk (pelvis → neck) this far from vertical → horizontal
    face_dot: float = 0.5            # the chest's normal · up above this → face up, below minus → face down
    crawl_deg: float = 45.0          # trunk this far from vertical on hands and knees
    hand_floor: float = 0.2          # m: wrist this low → the hand touches the floor
    crawl_speed: float = 0.15        # m/s: pelvis moving this fast on hands and knees → crawling
    crawl_hand: float = 0.25         # m: a wrist this low (on the hand or the forearm) while crawling
    bend_deg: float = 45.0           # trunk pitch at the hand's lowest for "bends down to the floor"
    clap_distance: float = 0.12      # m: wrists this close → hands meet
    clap_open: float = 0.25          # m: ... and this far apart at most half a second before ...
    clap_speed: float = 1.0          # m/s: ... each hand moving towards the other this fast (an impact) ...
    clap_over_shoulder: float = 0.05 # m: ... the wrists at most this over the shoulders ...
    min_claps: int = 2               # ... and this many meetings (one is hands joined, not clapping)
    throw_speed: float = 4.5         # m/s: wrist speed peak of a throw
    throw_back: float = -0.05        # forward (wrist − shoulder) / arm before the throw: behind the shoulder
    throw_window_s: float = 0.6      # the hand behind within this before the peak
    two_hand_distance: float = 0.55 # m: wrists at most this far apart (holding the ball) ...
    two_hand_min_gap: float = 0.22   # m: ... and at least this (a ball between them; a sword's grip is 0.1–0.2) ...
    two_hand_keep: float = 0.08      # m: ... their distance changing by at most this ...
    two_hand_over_head: float = -0.05  # m: ... rising from below the shoulders to this over the head ...
    two_hand_rise_speed: float = 0.6 # m/s: ... at least this fast on average ...
    two_hand_dip: float = 0.96       # ... with the pelvis dipping below this × standing (the legs drive it) ...
    two_hand_max_drop: float = 2.0   # m/s: ... and the hands not struck down faster than this after
    circle_deg: float = 300.0        # the arm's winding about the shoulder for one circle ...
    circle_extension: float = 0.7    # ... with the wrist this far from the shoulder (arm lengths) ...
    circle_plane_radius: float = 0.2 # ... counting frames this far from the shoulder's axis in the plane
    circle_over_head: float = 0.1    # m: ... passing this far over the head
    circle_max_step_deg: float = 90.0  # a frame-to-frame turn larger than this breaks the sweep
    reach_extension: float = 0.93    # shoulder → wrist / arm length: the arm stretched out fully ...
    reach_elbow_deg: float = 145.0   # ... the elbow at least this straight ...
    reach_over_head: float = -0.1    # m: ... the wrist at least this high over the head joint ...
    reach_forward: float = 0.5       # ... and this far forward (arm lengths): reaching up, not raising ...
    reach_min_s: float = 0.6         # ... held this long ...
    reach_max_s: float = 1.5         # ... but no longer (pointing the way holds it) ...
    reach_still_speed: float = 0.5   # m/s: ... nearly still, the other hand below its shoulder
    inverted: float = 0.1            # m: head this far below the pelvis → upside down
    min_phase_s: float = 0.4         # a held state (lying, kneeling, sitting, crawling) lasts at least this


ACTION_THRESHOLDS = ActionThresholds()


@dataclass(frozen=True)
class ArmActions:
    side: str
    floor_touches: int        # separate stretches with the wrist at the floor
    throws: int               # overhand throws with this hand
    circles: int              # full circles of the arm passing over the head
    reaches_up: bool          # stretched straight up, on the toes


def _climbs(j: np.ndarray, held_frames: int, th) -> bool:
    """Climbed up onto something: over the clip's last `held_frames` the pelvis is `climb_rise`
    above its height over the first ones and both feet `climb_feet_rise` above their first floor
    (a jump comes down again; standing on the frame it climbed does not)."""
    n = max(1, min(held_frames, len(j) // 4))
    feet = np.minimum(j[:, J["left_ankle"], 1], j[:, J["right_ankle"], 1])
    pelvis_rise = float(np.median(j[-n:, J["pelvis"], 1]) - np.median(j[:n, J["pelvis"], 1]))
    feet_rise = float(np.median(feet[-n:]) - np.median(feet[:n]))
    return pelvis_rise >= th.climb_rise and feet_rise >= th.climb_feet_rise


@dataclass(frozen=True)
class LegActions:
    side: str
    hops: int                 # one-footed hops on this foot (the other held off the ground)
    first_hop: int            # frame of the first of them (−1 without)
    kneel_share: float        # share of frames with this knee on the floor
    held_up_share: float      # share of frames this foot is off the ground while the other hops


@dataclass(frozen=True)
class ActionStats:
    """What the whole body does, beyond the gait and gestures of MotionStats."""

    jumps: int                # two-footed flights (both feet leave and land together)
    jump_travel: float        # m, median pelvis ground distance per jump
    jump_direction: str       # "forward", "backward", "left", "right" or "" (on the spot / none)
    jacks: int                # jumping-jack cycles (feet apart with hands over the head, then together)
    squats: int               # dips into a deep squat that rise again
    squat_start: bool         # the clip starts squatting (rises from it)
    squat_end: bool           # ... ends squatting (lowers into it)
    sit_start: bool           # seated at the start (low, pelvis behind the feet, thighs level)
    sit_end: bool             # seated at the end
    kneel: str                # "left", "right", "both" or ""
    lying_start: str          # "back", "front", "side" or "": lying at the start
    lying_end: str            # ... at the end
    floor_start: bool         # pelvis down at the floor at the start
    floor_end: bool           # ... at the end
    gets_up: bool             # down at the floor at the start, standing at the end
    gets_down: bool           # standing at the start, down at the floor at the end
    crawl_share: float        # share of frames on hands and knees
    crawl_speed: float        # m/s, pelvis speed while on hands and knees
    bend_to_floor: bool       # a hand reaches the floor with the trunk bent forward
    claps: int                # hands meeting in front of the chest
    two_hand_throws: int      # both hands thrown together from the chest or over the head
    inverted_share: float     # share of frames with the head below the pelvis
    climbs: bool              # ends higher up, standing on something (a frame, a ledge): climbed onto it
    flip: str                 # "backward", "forward", "sideways" (cartwheel) or "" — the body's rotation
    left_arm: ArmActions
    right_arm: ArmActions
    left_leg: LegActions
    right_leg: LegActions

    def arm(self, side: str) -> ArmActions:
        return self.left_arm if side == "left" else self.right_arm

    def leg(self, side: str) -> LegActions:
        return self.left_leg if side == "left" else self.right_leg

    @property
    def lying(self) -> str:
        return self.lying_end or self.lying_start


# --- helpers ----------------------------------------------------------------------------
def _other(side: str) -> str:
    return "right" if side == "left" else "left"


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of the True runs of a bool array."""
    padded = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _held(mask: np.ndarray, frames: int) -> np.ndarray:
    """mask with its True runs shorter than `frames` removed."""
    out = np.zeros(len(mask), dtype=bool)
    for a, e in _runs(mask):
        if e - a >= frames:
            out[a:e] = True
    return out


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)).clip(1e-9)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _edge_state(mask: np.ndarray, frames: int, at_end: bool) -> bool:
    """Whether the state holds over the clip's first (last) `frames` frames, mostly."""
    part = mask[-frames:] if at_end else mask[:frames]
    return bool(len(part) and part.mean() >= 0.8)


def _direction(local: np.ndarray) -> str:
    """"forward", "backward", "left" or "right" of a body-frame (lateral, forward) displacement."""
    lateral, forward = float(local[0]), float(local[1])
    if abs(forward) >= abs(lateral):
        return "forward" if forward > 0 else "backward"
    return "left" if lateral > 0 else "right"


# --- the detectors ----------------------------------------------------------------------
def _flights(lowest: dict, ratio: np.ndarray, th: ActionThresholds) -> list[dict]:
    """Both-feet-off stretches (feet clear of the floor, pelvis risen) with each foot's last
    frame down before and first frame down after. lowest: side → (T,) the foot's lowest point."""
    fps = sk.FPS
    off = {s: lowest[s] > th.foot_off for s in SIDES}
    both = off["left"] & off["right"]
    n = len(both)
    out = []
    for a, e in _runs(both):
        if e - a < max(2, round(th.min_flight_s * fps)) or ratio[a:e].max() < th.flight_rise:
            continue
        flight = {"start": a, "end": e, "clearance": min(float(lowest[s][a:e].max()) for s in SIDES)}
        for s in SIDES:
            down_before = np.flatnonzero(~off[s][:a])
            down_after = np.flatnonzero(~off[s][e:])
            flight[f"{s}_left_at"] = int(down_before[-1]) if len(down_before) else None
            flight[f"{s}_lands_at"] = int(e + down_after[0]) if len(down_after) else None
        flight["end_of_clip"] = e >= n
        out.append(flight)
    return out


def _two_footed(flight: dict, th: ActionThresholds) -> bool:
    sync = round(th.sync_s * sk.FPS)
    if flight["clearance"] < th.flight_clearance:
        return False
    left, right = flight["left_left_at"], flight["right_left_at"]
    if left is None or right is None or abs(left - right) > sync:
        return False
    land_l, land_r = flight["left_lands_at"], flight["right_lands_at"]
    return land_l is None or land_r is None or abs(land_l - land_r) <= sync


def _hop_foot(flight: dict, th: ActionThresholds) -> str:
    """The foot that both takes off last and lands first (the other held up), or ""."""
    sync = round(th.sync_s * sk.FPS)
    for s, o in (("left", "right"), ("right", "left")):
        left_s, left_o = flight[f"{s}_left_at"], flight[f"{o}_left_at"]
        land_s, land_o = flight[f"{s}_lands_at"], flight[f"{o}_lands_at"]
        if left_s is None or land_s is None:
            continue
        if (left_o is None or left_s - left_o > sync) and (land_o is None or land_o - land_s > sync):
            return s
    return ""


def _arm_circles(hand: np.ndarray, above_head: np.ndarray, th: ActionThresholds) -> int:
    """Full turns of the shoulder → wrist vector (in arm lengths, body frame) in the sagittal
    or frontal plane, over stretches with the arm extended and the hand passing over the head.
    Frames where the wrist passes close to the shoulder's axis in that plane (the angle is
    undefined there; a punch or a wave swings through it) are left out of the winding."""
    best = 0.0
    extended = np.linalg.norm(hand, axis=-1) >= th.circle_extension
    for a, e in _runs(extended):
        if e - a < 3 or not above_head[a:e].any():
            continue
        for plane in ((1, 2), (1, 0)):       # (up, forward) and (up, lateral)
            h = hand[a:e][:, plane]
            h = h[np.hypot(h[:, 0], h[:, 1]) >= th.circle_plane_radius]
            if len(h) < 3:
                continue
            step = np.degrees(np.diff(np.unwrap(np.arctan2(h[:, 1], h[:, 0]))))
            # A jump of the angle is the wrist passing the axis, not sweeping round it: restart there.
            start = 0
            for cut in list(np.flatnonzero(np.abs(step) > th.circle_max_step_deg)) + [len(step)]:
                swept = np.concatenate([[0.0], np.cumsum(step[start:cut])])
                best = max(best, float(swept.max() - swept.min()))
                start = cut + 1
    return int(best // th.circle_deg) if best >= th.circle_deg else 0


def _two_hand_throws(wrist: dict, ratio: np.ndarray, head_y: np.ndarray, shoulder_y: np.ndarray,
                     distance: np.ndarray, th: ActionThresholds) -> int:
    """Both hands driven together from below the shoulders to over the head, keeping their
    distance (holding the ball), with the knees dipping to drive it: a basketball shot or a
    two-handed throw. (Raising both hands keeps the legs straight.)"""
    fps = sk.FPS
    low = np.minimum(wrist["left"][:, 1], wrist["right"][:, 1])
    high = np.maximum(wrist["left"][:, 1], wrist["right"][:, 1])
    window = round(th.throw_window_s * fps)
    throws = 0
    for a, _ in _runs(low > head_y + th.two_hand_over_head):
        below = np.flatnonzero(high[max(0, a - window):a] < shoulder_y[max(0, a - window):a])
        if not len(below):
            continue
        k = max(0, a - window) + int(below[-1])
        gap = distance[k:a + 1]
        rise = (low[a] - low[k]) / max(1, a - k) * fps
        dip = float(ratio[max(0, k - window):a + 1].min())
        # A two-handed strike (a sword slash) comes down fast after; a thrown ball is let go.
        after = low[a:min(len(low), a + 2 * window)]
        drop = float(-np.diff(after).min() * fps) if len(after) > 1 else 0.0
        if (rise >= th.two_hand_rise_speed and th.two_hand_min_gap <= gap.min() and gap.max() <= th.two_hand_distance
                and drop <= th.two_hand_max_drop
                and gap.max() - gap.min() <= th.two_hand_keep and dip <= th.two_hand_dip):
            throws += 1
    return throws


def measure_actions(joints: np.ndarray, forward: np.ndarray, standing: float, flat_ankle: float,
                    th: ActionThresholds = ACTION_THRESHOLDS) -> ActionStats:
    """Actions of a prepared motion: joints (T, 22, 3) scaled and on the floor (y = 0),
    forward (T, 3) the unit horizontal facing, `standing` the standing pelvis height and
    `flat_ankle` the ankle height with the foot flat (metres)."""
    j, fps = joints, sk.FPS
    n = len(j)
    left = np.cross(np.array([0.0, 1.0, 0.0]), forward)

    def body(v: np.ndarray) -> np.ndarray:      # (T, 3) world → (lateral-left, up, forward)
        return np.stack([(v * left).sum(-1), v[:, 1], (v * forward).sum(-1)], axis=-1)

    held_frames = max(1, round(th.min_phase_s * fps))
    pelvis = j[:, 0]
    ratio = pelvis[:, 1] / max(standing, 1e-6)
    toe = {s: j[:, J[f"{s}_foot"], 1] for s in SIDES}
    ankle = {s: j[:, J[f"{s}_ankle"], 1] - flat_ankle for s in SIDES}
    lowest = {s: np.minimum(toe[s], ankle[s]) for s in SIDES}
    off = {s: lowest[s] > th.foot_off for s in SIDES}
    knee_y = {s: j[:, J[f"{s}_knee"], 1] for s in SIDES}
    flexion = {s: 180.0 - _angle(j[:, J[f"{s}_hip"]] - j[:, J[f"{s}_knee"]],
                                 j[:, J[f"{s}_ankle"]] - j[:, J[f"{s}_knee"]]) for s in SIDES}
    trunk = j[:, J["neck"]] - pelvis
    trunk_deg = _angle(trunk, np.array([0.0, 1.0, 0.0]))
    trunk_local = body(trunk)
    pitch = np.degrees(np.arctan2(trunk_local[:, 2], trunk_local[:, 1]))
    wrist = {s: j[:, J[f"{s}_wrist"]] for s in SIDES}
    hand_low = {s: wrist[s][:, 1] < th.hand_floor for s in SIDES}

    # Jumps, hops and jumping jacks: flights of both feet.
    flights = _flights(lowest, ratio, th)
    jumps = [f for f in flights if _two_footed(f, th)]
    hop_feet = [_hop_foot(f, th) for f in flights]
    hops = {s: sum(1 for h in hop_feet if h == s) for s in SIDES}
    first_hop = {s: next((f["start"] for f, h in zip(flights, hop_feet) if h == s), -1) for s in SIDES}
    travels = []
    for f in jumps:
        a = min(f["left_left_at"], f["right_left_at"])
        lands = [x for x in (f["left_lands_at"], f["right_lands_at"]) if x is not None]
        e = min(lands) if lands else n - 1
        step = pelvis[e] - pelvis[a]
        step[1] = 0.0
        travels.append((float(np.linalg.norm(step)), np.array([step @ left[a], step @ forward[a]])))
    jump_travel = float(np.median([t for t, _ in travels])) if travels else 0.0
    jump_direction = ""
    if travels and jump_travel >= th.jump_on_spot:
        jump_direction = _direction(np.sum([v for _, v in travels], axis=0))
    held_up = {s: np.zeros(n, dtype=bool) for s in SIDES}
    for f, h in zip(flights, hop_feet):
        if h:
            other = "right" if h == "left" else "left"
            a, e = f[f"{h}_left_at"], f[f"{h}_lands_at"]
            held_up[other][a:e + 1] = True

    lateral = body(j[:, J["left_ankle"]] - j[:, J["right_ankle"]])[:, 0]
    width = np.abs(lateral)
    head_y = j[:, J["head"], 1]
    hands_up = (wrist["left"][:, 1] > head_y) & (wrist["right"][:, 1] > head_y)
    shoulder_y = np.minimum(j[:, J["left_shoulder"], 1], j[:, J["right_shoulder"], 1])
    hands_down = (wrist["left"][:, 1] < shoulder_y) & (wrist["right"][:, 1] < shoulder_y)
    opened = _runs((width > th.jack_open_width) & hands_up)
    closed = [a for a, _ in _runs((width < th.jack_closed_width) & hands_down)]
    # A jack opens on a two-footed jump (climbing or hanging from a bar also lifts both feet).
    near = round(th.jack_jump_s * sk.FPS)
    jump_frames = [x for f in jumps for x in (f["start"], f["end"])]
    jacks = sum(1 for a, e in opened
                if (any(c < a for c in closed) or any(c >= e for c in closed))
                and any(a - near <= x <= e + near for x in jump_frames))
    if jacks < th.min_jacks or len(jumps) < th.min_jacks:
        jacks = 0

    # Sitting: pelvis low and well behind the feet (no balance without a seat), thighs level.
    ankles_mid = 0.5 * (j[:, J["left_ankle"]] + j[:, J["right_ankle"]])
    behind = -body(pelvis - ankles_mid)[:, 2]
    hips_y = 0.5 * (j[:, J["left_hip"], 1] + j[:, J["right_hip"], 1])
    thighs_level = np.abs(0.5 * (knee_y["left"] + knee_y["right"]) - hips_y) < th.sit_thigh
    seated = _held((ratio < th.sit_ratio) & (behind > th.sit_behind) & thighs_level
                   & (trunk_deg < th.horizontal_deg), held_frames)

    knee_down = (knee_y["left"] < th.kneel_height) | (knee_y["right"] < th.kneel_height)
    # Squats: a deep dip of the pelvis with the knees bent and the feet down, not part of a jump.
    feet_down = ~off["left"] | ~off["right"]
    deep = (ratio < th.squat_ratio) & (np.minimum(flexion["left"], flexion["right"]) > th.squat_knee_deg) \
        & feet_down & (trunk_deg < th.horizontal_deg) & ~seated & ~knee_down   # (a seat or a knee holds the body)
    guard = round(th.jump_guard_s * fps)
    takeoffs = [min(f["left_left_at"], f["right_left_at"]) for f in jumps]
    landings = [min(x for x in (f["left_lands_at"], f["right_lands_at"]) if x is not None) for f in jumps
                if f["left_lands_at"] is not None or f["right_lands_at"] is not None]
    squats, squat_start, squat_end = 0, False, False
    risen = ratio > th.risen_ratio
    for a, e in _runs(deep):
        if any(0 <= t - e <= guard for t in takeoffs) or any(0 <= a - t <= guard for t in landings):
            continue
        before, after = risen[:a], risen[e:]
        if a == 0:
            squat_start = True
        if e >= n - 1:
            squat_end = squat_end or bool(before.any())
            continue
        if not after.any():
            continue
        if before.any() and after.any():
            squats += 1

    # Crawling and lying: the trunk near horizontal, down at the floor. On hands (or forearms)
    # and knees and moving is crawling, however low the pelvis; down and not crawling is lying.
    speed = np.linalg.norm(gaussian_filter1d(np.gradient(pelvis[:, [0, 2]], axis=0) * fps, 2.0, axis=0), axis=-1) \
        if n > 2 else np.zeros(n)
    knees_low = {s: knee_y[s] < th.kneel_height for s in SIDES}
    all_fours = (trunk_deg > th.crawl_deg) & (np.minimum(wrist["left"][:, 1], wrist["right"][:, 1]) < th.crawl_hand) \
        & (knees_low["left"] | knees_low["right"])
    on_all_fours = np.zeros(n, dtype=bool)
    for a, e in _runs(all_fours):
        if e - a >= held_frames and float(speed[a:e].mean()) >= th.crawl_speed:
            on_all_fours[a:e] = True
    crawl_speed = float(np.median(speed[on_all_fours])) if on_all_fours.any() else 0.0
    down = ratio < th.floor_pelvis
    lying = _held(down & (trunk_deg > th.horizontal_deg) & ~on_all_fours, held_frames)
    across = j[:, J["left_hip"]] - j[:, J["right_hip"]] + j[:, J["left_shoulder"]] - j[:, J["right_shoulder"]]
    chest_normal = np.cross(across, trunk)
    chest_normal /= np.linalg.norm(chest_normal, axis=-1, keepdims=True).clip(1e-9)
    facing_up = chest_normal[:, 1]

    def lying_kind(at_end: bool) -> str:
        if not _edge_state(lying, held_frames, at_end):
            return ""
        up = float(np.median(facing_up[-held_frames:] if at_end else facing_up[:held_frames]))
        return "back" if up > th.face_dot else "front" if up < -th.face_dot else "side"

    upright = trunk_deg < th.crawl_deg
    kneeling = {s: _held(knees_low[s] & upright & ~lying, held_frames) for s in SIDES}   # (crawling: not upright)
    kneel_share = {s: float(kneeling[s].mean()) for s in SIDES}
    kneel = ("both" if (kneeling["left"] & kneeling["right"]).any()
             else "" if not any(kneeling[s].any() for s in SIDES)
             else max(SIDES, key=lambda s: kneel_share[s]) if kneel_share["left"] != kneel_share["right"] else "both")

    # Upside down: the head below the pelvis; the rotation's axis in the body frame before it.
    # (Bending down with straight legs also puts the head below the hips: the feet must go over them.)
    feet_over = 0.5 * (j[:, J["left_ankle"], 1] + j[:, J["right_ankle"], 1]) > pelvis[:, 1]
    inverted = _held((head_y < pelvis[:, 1] - th.inverted) & feet_over, 2)
    flip = ""
    if inverted.any():
        # The rotation's axis, in the body frame of half a second before the body inverts.
        first = int(np.flatnonzero(inverted)[0])
        ref = max(0, first - round(0.5 * fps))
        seg = trunk[ref:first + 1]
        axis = np.cross(seg[:-1], seg[1:]).sum(0) if len(seg) > 1 else np.zeros(3)
        about_lateral, about_forward = float(axis @ left[ref]), float(axis @ forward[ref])
        if abs(about_forward) > abs(about_lateral):
            flip = "sideways"
        else:
            # The trunk turning from up towards −forward turns about up × −forward = −left.
            flip = "backward" if about_lateral < 0 else "forward"
    # Hands at the floor, clapping, throwing, circling, reaching up.
    arm_len = {s: float(np.median(np.linalg.norm(wrist[s] - j[:, J[f"{s}_elbow"]], axis=-1)
                                  + np.linalg.norm(j[:, J[f"{s}_elbow"]] - j[:, J[f"{s}_shoulder"]], axis=-1)))
               for s in SIDES}
    near_jump = np.zeros(n, dtype=bool)
    for t in takeoffs:
        near_jump[max(0, t - guard):t + 1] = True
    for t in landings:
        near_jump[t:t + guard + 1] = True
    standing_up = ~lying & ~on_all_fours & (ratio > th.floor_pelvis) & ~near_jump & ~seated
    touches = {s: sum(1 for a, e in _runs(hand_low[s] & standing_up)) for s in SIDES}
    bend_to_floor = bool(((hand_low["left"] | hand_low["right"]) & standing_up & (pitch > th.bend_deg)).any())

    distance = np.linalg.norm(wrist["left"] - wrist["right"], axis=-1)
    chest = j[:, J["spine3"]]
    in_front = np.minimum(body(wrist["left"] - chest)[:, 2], body(wrist["right"] - chest)[:, 2]) > 0.05
    between = (np.maximum(wrist["left"][:, 1], wrist["right"][:, 1]) < head_y) \
        & (np.minimum(wrist["left"][:, 1], wrist["right"][:, 1]) > hips_y)
    # In front of the chest, not at the face (a boxer's guard brings the fists together there).
    chest_high = np.maximum(wrist["left"][:, 1], wrist["right"][:, 1]) < shoulder_y + th.clap_over_shoulder
    claps, opened_at = 0, None
    # Both hands move towards each other in a clap (a punching fist comes back to a still guard).
    between_vec = wrist["right"] - wrist["left"]
    between_vec = between_vec / np.linalg.norm(between_vec, axis=-1, keepdims=True).clip(1e-9)
    if n > 1:
        v_left, v_right = np.gradient(wrist["left"], axis=0) * fps, np.gradient(wrist["right"], axis=0) * fps
        approach = np.minimum((v_left * between_vec).sum(-1), -(v_right * between_vec).sum(-1))
    else:
        approach = np.zeros(n)
    for i in range(n):
        if distance[i] > th.clap_open:
            opened_at = i
        elif (distance[i] < th.clap_distance and opened_at is not None and i - opened_at <= round(0.5 * fps)
              and in_front[i] and between[i] and upright[i] and chest_high[i]
              and approach[max(0, i - 4):i + 1].max() >= th.clap_speed):
            claps += 1
            opened_at = None

    wrist_speed = {s: np.linalg.norm(np.gradient(gaussian_filter1d(wrist[s] - pelvis, 1.0, axis=0), axis=0), axis=-1)
                   * fps if n > 2 else np.zeros(n) for s in SIDES}
    hand_local = {s: body(wrist[s] - j[:, J[f"{s}_shoulder"]]) / arm_len[s] for s in SIDES}
    window = round(th.throw_window_s * fps)
    gap = round(0.5 * fps)

    def throw_peaks(s: str) -> list[int]:
        """Fast forward-or-up wrist peaks reached from behind the shoulder, released at or over it."""
        peaks = []
        v = np.gradient(wrist[s], axis=0) * fps
        v_local = body(v)
        for i in range(1, n - 1):
            if wrist_speed[s][i] < th.throw_speed or wrist_speed[s][i] < wrist_speed[s][i - 1] \
                    or wrist_speed[s][i] < wrist_speed[s][i + 1] or (peaks and i - peaks[-1] < gap):
                continue
            before = hand_local[s][max(0, i - window):i + 1]
            if (before[:, 2].min() <= th.throw_back and before[:, 1].max() >= -0.15
                    and hand_local[s][i, 1] >= -0.15 and v_local[i, 2] > 0 and v_local[i, 1] > -0.5 * abs(v_local[i, 2])
                    and upright[i]):
                peaks.append(i)
        return peaks

    throws = {s: throw_peaks(s) for s in SIDES}
    two_hand_throws = _two_hand_throws(wrist, ratio, head_y, shoulder_y, distance, th)
    two_hand = []
    one_hand = {s: sum(1 for i in throws[s] if not any(abs(i - k) <= 2 for k in two_hand)) for s in SIDES}

    circles = {s: 0 if inverted.any() else _arm_circles(hand_local[s], wrist[s][:, 1] > head_y + th.circle_over_head, th)
               for s in SIDES}
    elbow = {s: _angle(j[:, J[f"{s}_shoulder"]] - j[:, J[f"{s}_elbow"]], wrist[s] - j[:, J[f"{s}_elbow"]])
             for s in SIDES}
    # Reaching up: the arm stretched out fully, up and forward, the hand at head height or higher.
    reach_pose = {s: (np.linalg.norm(hand_local[s], axis=-1) >= th.reach_extension) & (elbow[s] >= th.reach_elbow_deg)
                  & (wrist[s][:, 1] >= head_y + th.reach_over_head) & (hand_local[s][:, 2] >= th.reach_forward)
                  for s in SIDES}
    other_low = {s: wrist[_other(s)][:, 1] < j[:, J[f"{_other(s)}_shoulder"], 1] for s in SIDES}
    reaches = {s: any(th.reach_min_s * fps <= e - a <= th.reach_max_s * fps
                      and float(wrist_speed[s][a:e].mean()) <= th.reach_still_speed
                      for a, e in _runs(reach_pose[s] & upright & other_low[s])) for s in SIDES}

    arms = {s: ArmActions(s, touches[s], one_hand[s], circles[s], reaches[s]) for s in SIDES}
    legs = {s: LegActions(s, hops[s] if hops[s] >= th.min_hops else 0, first_hop[s], kneel_share[s],
                          float(held_up[s].mean()) if hops["right" if s == "left" else "left"] >= th.min_hops else 0.0)
            for s in SIDES}
    return ActionStats(
        jumps=len(jumps), jump_travel=jump_travel, jump_direction=jump_direction, jacks=jacks, squats=squats,
        squat_start=squat_start, squat_end=squat_end,
        sit_start=_edge_state(seated, held_frames, False), sit_end=_edge_state(seated, held_frames, True),
        kneel=kneel, lying_start=lying_kind(False), lying_end=lying_kind(True),
        floor_start=_edge_state(down, held_frames, False), floor_end=_edge_state(down, held_frames, True),
        gets_up=_edge_state(down, held_frames, False) and _edge_state(risen, held_frames, True),
        gets_down=_edge_state(risen, held_frames, False) and _edge_state(down, held_frames, True),
        crawl_share=float(on_all_fours.mean()), crawl_speed=crawl_speed, bend_to_floor=bend_to_floor,
        claps=claps if claps >= th.min_claps else 0, two_hand_throws=two_hand_throws, inverted_share=float(inverted.mean()), flip=flip,
        climbs=_climbs(j, held_frames, th),
        left_arm=arms["left"], right_arm=arms["right"], left_leg=legs["left"], right_leg=legs["right"])
