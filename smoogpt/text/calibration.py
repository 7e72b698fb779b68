"""Graded describer words calibrated on the data: where "small swing" ends and "wide" begins.

    calibration = calibrate(takes)               # quantiles over the train split's takes
    calibration.save("assets/lexicon/describer_calibration.json")
    calibration = load_calibration()             # the shipped one (cached)
    calibration.grade("walk", "arm_swing", 0.45) # → 2 (of GRADES["arm_swing"] words)

The describer's content decisions (is the hand raised, does the body travel) use the fixed
`Thresholds`; the qualities a style changes (swing size, elbow bend, bounce, sway, trunk
rotation, hunch, head pitch, lean, step length, cadence, knee flexion, stance width, arms
held from the body) are graded against the distribution of that statistic over the `train`
split's takes of the same motion family ("walk", "run" or "in_place", decided from the
measured motion, so a generated motion is graded like a real one). Each grade boundary is
a quantile of that distribution over all styles together, so a word means "in the lower
fifth of real walks", whatever the style, and every threshold is recorded in the JSON file
next to the quantiles it came from.
"""

from __future__ import annotations

import json
from typing import Callable, Iterable, Sequence

import numpy as np

from smoogpt.errors import InputError
from smoogpt.motion.kinematics import THRESHOLDS, MotionStats, Thresholds, measure
# The calibration reads the describer's vocabulary (its motion families) and writes the
# graded scale the describer reads (smoogpt.text.grades); both re-exported here.
from smoogpt.text.describer import family_of
from smoogpt.text.grades import (CALIBRATION_FILE, CALIBRATION_SPLIT, FAMILIES, QUANTILES,  # noqa: F401
                                 Calibration, load_calibration)

# Per-side statistics pool both sides of every take.
PER_SIDE = {"arm_swing": ("arm", "swing"), "elbow_deg": ("arm", "elbow_deg"), "side_reach": ("arm", "side_reach"),
            "step_length": ("leg", "step_length"), "knee_flexion_deg": ("leg", "knee_flexion_deg")}
_WHOLE_BODY: dict[str, Callable[[MotionStats], float]] = {
    "bounce": lambda s: s.root.bounce,
    "sway": lambda s: s.root.sway,
    "lean_deg": lambda s: s.backbone.lean_deg,
    "hunch_deg": lambda s: s.backbone.hunch_deg,
    "head_pitch_deg": lambda s: s.backbone.head_pitch_deg,
    "roll_range_deg": lambda s: s.backbone.roll_range_deg,
    "twist_range_deg": lambda s: s.backbone.twist_range_deg,
    "cadence": lambda s: s.left_leg.cadence,
    "stance_width": lambda s: s.left_leg.stance_width,
}
# Statistics that only mean something while the body travels (zero when standing).
MOVING_ONLY = ("bounce", "arm_swing", "step_length", "cadence", "twist_range_deg")


def statistic_values(stats: MotionStats, name: str) -> list[float]:
    """The values of one graded statistic in a motion (two for a per-side one)."""
    if name in PER_SIDE:
        group, attr = PER_SIDE[name]
        return [float(getattr(stats.part(f"{side}_{group}"), attr)) for side in ("left", "right")]
    return [float(_WHOLE_BODY[name](stats))]


def calibrate_stats(measured: Iterable[MotionStats], source: str = "",
                    th: Thresholds = THRESHOLDS) -> Calibration:
    """Quantile boundaries from measured motions (each put in its `family_of`)."""
    values: dict[str, dict[str, list[float]]] = {f: {k: [] for k in QUANTILES} for f in FAMILIES}
    counts = {f: 0 for f in FAMILIES}
    for stats in measured:
        family = family_of(stats, th)
        counts[family] += 1
        for name in QUANTILES:
            if family == "in_place" and name in MOVING_ONLY:
                continue
            values[family][name].extend(v for v in statistic_values(stats, name) if np.isfinite(v))
    edges: dict[str, dict[str, tuple[float, ...]]] = {}
    for family in FAMILIES:
        edges[family] = {}
        for name, qs in QUANTILES.items():
            pool = values[family][name] or values["walk"][name]
            if not pool:
                raise InputError(f"no {family} motion to calibrate {name!r} on")
            edges[family][name] = tuple(float(x) for x in np.quantile(pool, qs))
    return Calibration(edges, dict(QUANTILES), counts, source)


def calibrate(takes: Sequence, progress: bool = False) -> Calibration:
    """Calibration over the `train` split of `takes` (smoogpt.data.Take)."""
    from tqdm import tqdm

    chosen = [t for t in takes if t.split == CALIBRATION_SPLIT]
    if not chosen:
        raise InputError(f"no {CALIBRATION_SPLIT} takes to calibrate the describer on")
    measured = (measure(t.joints) for t in tqdm(chosen, desc="calibrate", disable=not progress))
    return calibrate_stats(measured, source=f"{len(chosen)} {CALIBRATION_SPLIT} takes of the Bandai Namco "
                           "Research Motion Datasets 1 and 2")
