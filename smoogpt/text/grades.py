"""The describer's graded scale as data: per motion family and statistic, the boundaries
between its grade words ("small swing" ends where "moderate" begins), read from the shipped
calibration file.

    calibration = load_calibration()             # assets/lexicon/describer_calibration.json (cached)
    calibration.grade("walk", "arm_swing", 0.45) # → 2 (of the statistic's grade words)

`smoogpt.text.calibration` measures these boundaries on the train split; the describer only
reads them, so this module sits below both (no import circle).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from smoogpt.errors import InputError
from smoogpt.paths import ASSETS_DIR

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
