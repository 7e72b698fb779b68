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
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from smoogpt.errors import InputError
from smoogpt.paths import ASSETS_DIR
from smoogpt.motion.kinematics import THRESHOLDS, MotionStats, Thresholds, measure

CALIBRATION_FILE = ASSETS_DIR / "lexicon" / "describer_calibration.json"
FAMILIES = ("walk", "run", "in_place")
CALIBRATION_SPLIT = "train"

# Quantiles that separate the grades of each statistic (one grade more than quantiles).
QUANTILES: dict[str, tuple[float, ...]] = {
    "bounce": (0.33, 0.67, 0.9),
    "sway": (0.6, 0.9),
    "lean_deg": (0.6, 0.9),
    "hunch_deg": (0.2, 0.5, 0.8),
    "head_pitch_deg": (0.2, 0.5, 0.8),
    "roll_range_deg": (0.7, 0.92),
    "twist_range_deg": (0.15, 0.85),
    "arm_swing": (0.2, 0.4, 0.6, 0.8),
    "elbow_deg": (0.2, 0.5, 0.8),
    "side_reach": (0.25, 0.85),
    "step_length": (0.2, 0.4, 0.6, 0.8),
    "cadence": (0.2, 0.8),
    "knee_flexion_deg": (0.2, 0.5, 0.8),
    "stance_width": (0.2, 0.8),
}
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


def family_of(stats: MotionStats, th: Thresholds = THRESHOLDS) -> str:
    """"walk", "run" or "in_place" for a measured motion (its root's gait and travel)."""
    from smoogpt.text.describer import travels_in

    if not travels_in(stats, th):
        return "in_place"
    return "run" if stats.root.gait == "run" else "walk"


def statistic_values(stats: MotionStats, name: str) -> list[float]:
    """The values of one graded statistic in a motion (two for a per-side one)."""
    if name in PER_SIDE:
        group, attr = PER_SIDE[name]
        return [float(getattr(stats.part(f"{side}_{group}"), attr)) for side in ("left", "right")]
    return [float(_WHOLE_BODY[name](stats))]


@dataclass(frozen=True)
class Calibration:
    """Grade boundaries per family and statistic, with where they came from."""

    edges: dict[str, dict[str, tuple[float, ...]]]
    quantiles: dict[str, tuple[float, ...]] = field(default_factory=lambda: dict(QUANTILES))
    takes: dict[str, int] = field(default_factory=dict)
    source: str = ""

    def grade(self, family: str, name: str, value: float) -> int:
        """0 … len(edges): how many of the family's boundaries `value` reaches."""
        if family not in self.edges or name not in self.edges[family]:
            raise InputError(f"no calibration for {name!r} in family {family!r}")
        return int(np.searchsorted(np.asarray(self.edges[family][name]), value, side="right"))

    def to_dict(self) -> dict:
        return {"source": self.source, "split": CALIBRATION_SPLIT, "takes": self.takes,
                "quantiles": {k: list(v) for k, v in self.quantiles.items()},
                "edges": {f: {k: [round(float(x), 4) for x in v] for k, v in stats.items()}
                          for f, stats in self.edges.items()}}

    @classmethod
    def from_dict(cls, data: dict) -> "Calibration":
        try:
            edges = {f: {k: tuple(float(x) for x in v) for k, v in stats.items()}
                     for f, stats in data["edges"].items()}
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            raise InputError(f"malformed describer calibration: {error}") from None
        missing = [(f, k) for f in FAMILIES for k in QUANTILES if k not in edges.get(f, {})]
        if missing:
            raise InputError(f"describer calibration lacks {missing[:3]}")
        for f in FAMILIES:
            for k, v in edges[f].items():
                if len(v) != len(QUANTILES[k]) or list(v) != sorted(v):
                    raise InputError(f"describer calibration {f}/{k} needs {len(QUANTILES[k])} rising edges")
        return cls(edges, {k: tuple(v) for k, v in data.get("quantiles", QUANTILES).items()},
                   dict(data.get("takes", {})), str(data.get("source", "")))

    def save(self, path: str | Path = CALIBRATION_FILE) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1) + "\n")
        return path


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


@lru_cache(maxsize=4)
def _load_cached(path: str, mtime: float) -> Calibration:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise InputError(f"cannot read the describer calibration {path}: {error}") from None
    return Calibration.from_dict(data)


def load_calibration(path: str | Path = CALIBRATION_FILE) -> Calibration:
    """The calibration file (read once per modification)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no describer calibration at {path}; run `python -m smoogpt data calibrate`")
    return _load_cached(str(path.resolve()), path.stat().st_mtime)
