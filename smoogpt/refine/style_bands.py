"""What a style's own real takes show: per style and motion family, the range of each graded
statistic over the train split's windows, and the style's signature — the statistics that
separate its real takes from normal ones.

    bands = load_style_bands()                         # assets/lexicon/style_bands.json (cached)
    bands.band("active", "walk", "bounce")             # (q10, q90) of real active walks, or None
    bands.signature("active", "walk")                  # [SignatureStat("bounce", +1, ...), ...]
    bands.signature_values("active", joints)           # {statistic: shift toward the style, in its own units}

Why: a lexicon entry is words, and words are coarse ("no bounce" for a style whose real walks
bounce 0.07 m). A constraint that pulls a real window of that style to its words' band erases
the style (issue 35: the style classifier read constrained active walks as elderly). With
these bands a constraint's target is its clause's band intersected with what the style's own
real takes show (`smoogpt.refine.constraints.enforce_claims(..., style=...)`), so a real
style's bounce, sway, tempo or arm carriage is never pulled toward normal.

Data: measured on the train split of the Bandai Namco Research Motion Datasets 1 and 2 (CC BY-NC
4.0): the asset holds statistics only (quantiles and counts), in a file of its own, with that
licence noted in it. Rebuilt by `python scripts/style_bands.py` (a few minutes here).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.motion.kinematics import THRESHOLDS, MotionStats, measure
from smoogpt.paths import ASSETS_DIR
from smoogpt.text.calibration import FAMILIES, family_of, statistic_values

STYLE_BANDS_FILE = ASSETS_DIR / "lexicon" / "style_bands.json"
LICENCE = ("CC BY-NC 4.0: statistics derived from the Bandai Namco Research Motion Datasets 1 and 2 "
           "(https://github.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset)")
NORMAL = "normal"
# The statistics a style changes, in the describer's calibrated terms (smoogpt.text.calibration).
STATISTICS = ("bounce", "sway", "lean_deg", "hunch_deg", "head_pitch_deg", "roll_range_deg", "twist_range_deg",
              "arm_swing", "elbow_deg", "side_reach", "step_length", "cadence", "knee_flexion_deg", "stance_width")
QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)
BAND = (0.1, 0.9)                  # the band a style's real takes show: their 10th to 90th percentile
WINDOW_SECONDS, HOP_SECONDS = 4.0, 2.0   # the memory's window: what retrieval hands the constraints
MIN_WINDOWS = 5                    # fewer windows of a (style, family) and it has no band
# A statistic is in a style's signature when its median lies this many robust standard
# deviations (pooled IQR / 1.349) from normal's, the strongest first, at most SIGNATURE_SIZE.
SIGNATURE_EFFECT, SIGNATURE_SIZE = 0.5, 6


@dataclass(frozen=True)
class SignatureStat:
    """One statistic of a style's signature: which way it moves from normal and how far."""

    statistic: str
    direction: int          # +1: the style's real takes have more of it than normal ones; −1 less
    effect: float           # (style median − normal median) / scale, signed
    normal_median: float
    style_median: float
    scale: float            # the pooled robust standard deviation

    def shift(self, value: float) -> float:
        """How far `value` lies from normal toward the style, in units of the style's own
        distance (0 = normal's median, 1 = the style's median)."""
        return float((value - self.normal_median) / (self.style_median - self.normal_median))


def window_stats(joints: np.ndarray) -> list[MotionStats]:
    """The measured WINDOW_SECONDS windows (HOP_SECONDS apart) of one take; a shorter take whole."""
    n, size, hop = len(joints), int(WINDOW_SECONDS * sk.FPS), int(HOP_SECONDS * sk.FPS)
    starts = range(0, n - size + 1, hop) if n >= size else [0]
    return [measure(np.asarray(joints[s:s + size], dtype=np.float32)) for s in starts]


def statistic_of(stats: MotionStats, name: str) -> float:
    """One value of a statistic for a motion (a per-side one: the mean of both sides)."""
    return float(np.mean(statistic_values(stats, name)))


@dataclass(frozen=True)
class StyleBands:
    """Quantiles per style, family and statistic, and the count of windows they came from."""

    quantiles: dict[str, dict[str, dict[str, tuple[float, ...]]]]   # style → family → statistic → QUANTILES
    windows: dict[str, dict[str, int]]                               # style → family → windows
    source: str = ""

    @property
    def styles(self) -> tuple[str, ...]:
        return tuple(sorted(self.quantiles))

    def has(self, style: str | None, family: str) -> bool:
        return bool(style) and self.windows.get(style, {}).get(family, 0) >= MIN_WINDOWS

    def band(self, style: str | None, family: str, statistic: str,
             strength: float = 1.0) -> tuple[float, float] | None:
        """(low, high) of the statistic over the style's real windows of this family, or None
        (also for normal itself: its words are the reference the others are kept from).
        strength (the pipeline's style strength): the band scaled about normal's median,
        normal + strength × (band − normal): 0 is normal's median, 1.5 exaggerates."""
        if style == NORMAL or not self.has(style, family) or statistic not in self.quantiles[style][family]:
            return None     # normal is what the others are kept from: its words stand as they are
        q = self.quantiles[style][family][statistic]
        low, high = float(q[QUANTILES.index(BAND[0])]), float(q[QUANTILES.index(BAND[1])])
        if strength != 1.0 and self.has(NORMAL, family) and statistic in self.quantiles[NORMAL][family]:
            normal = self.median(NORMAL, family, statistic)
            low, high = sorted((normal + strength * (low - normal), normal + strength * (high - normal)))
        return low, high

    def median(self, style: str, family: str, statistic: str) -> float:
        return float(self.quantiles[style][family][statistic][QUANTILES.index(0.5)])

    def signature(self, style: str | None, family: str = "walk") -> list[SignatureStat]:
        """The statistics that separate the style's real windows of `family` from normal ones."""
        if style == NORMAL or not self.has(style, family) or not self.has(NORMAL, family):
            return []
        out = []
        for name in STATISTICS:
            s, n = self.quantiles[style][family].get(name), self.quantiles[NORMAL][family].get(name)
            if s is None or n is None:
                continue
            iqr = 0.5 * ((s[3] - s[1]) + (n[3] - n[1]))
            scale = max(iqr / 1.349, 1e-6)
            effect = (s[2] - n[2]) / scale
            if abs(effect) >= SIGNATURE_EFFECT:
                out.append(SignatureStat(name, int(np.sign(effect)), float(effect), float(n[2]), float(s[2]), scale))
        return sorted(out, key=lambda x: -abs(x.effect))[:SIGNATURE_SIZE]

    def signature_values(self, style: str | None, joints: np.ndarray | None = None,
                         stats: MotionStats | None = None) -> dict[str, float]:
        """Per signature statistic of the style (in the motion's own family), the motion's
        shift from normal toward the style (0 normal, 1 the style's median); {} without one."""
        stats = stats or measure(np.asarray(joints, dtype=np.float32))
        return {s.statistic: round(s.shift(statistic_of(stats, s.statistic)), 3)
                for s in self.signature(style, family_of(stats, THRESHOLDS))}

    def to_dict(self) -> dict:
        return {"licence": LICENCE, "source": self.source, "quantiles_at": list(QUANTILES),
                "band": list(BAND), "window_seconds": WINDOW_SECONDS, "hop_seconds": HOP_SECONDS,
                "windows": self.windows,
                "styles": {st: {f: {k: [round(float(x), 4) for x in v] for k, v in stats.items()}
                                for f, stats in fams.items()} for st, fams in self.quantiles.items()}}

    @classmethod
    def from_dict(cls, data: dict) -> "StyleBands":
        try:
            if list(data["quantiles_at"]) != list(QUANTILES):
                raise ValueError(f"quantiles {data['quantiles_at']} are not {list(QUANTILES)}")
            quantiles = {st: {f: {k: tuple(float(x) for x in v) for k, v in stats.items()}
                              for f, stats in fams.items()} for st, fams in data["styles"].items()}
            windows = {st: {f: int(n) for f, n in fams.items()} for st, fams in data["windows"].items()}
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            raise InputError(f"malformed style bands: {error}") from None
        for st, fams in quantiles.items():
            for f, stats in fams.items():
                for k, v in stats.items():
                    if len(v) != len(QUANTILES) or list(v) != sorted(v):
                        raise InputError(f"style bands {st}/{f}/{k} need {len(QUANTILES)} rising quantiles")
        return cls(quantiles, windows, str(data.get("source", "")))

    def save(self, path: str | Path = STYLE_BANDS_FILE) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1) + "\n")
        return path


def bands_from_stats(measured: Iterable[tuple[str, MotionStats]], source: str = "") -> StyleBands:
    """Quantiles from (style, measured window) pairs, each window in its `family_of`."""
    values: dict[str, dict[str, dict[str, list[float]]]] = {}
    for style, stats in measured:
        family = family_of(stats, THRESHOLDS)
        pool = values.setdefault(style, {}).setdefault(family, {k: [] for k in STATISTICS})
        for name in STATISTICS:
            value = statistic_of(stats, name)
            if np.isfinite(value):
                pool[name].append(value)
    quantiles: dict = {}
    windows: dict = {}
    for style, fams in values.items():
        for family, stats in fams.items():
            count = max((len(v) for v in stats.values()), default=0)
            windows.setdefault(style, {})[family] = count
            quantiles.setdefault(style, {})[family] = {k: tuple(float(x) for x in np.quantile(v, QUANTILES))
                                                       for k, v in stats.items() if v}
    return StyleBands(quantiles, windows, source)


def measure_style_bands(takes: Sequence, progress: bool = False) -> StyleBands:
    """Style bands over the `train` takes (smoogpt.data.Take) with a style label."""
    from tqdm import tqdm

    chosen = [t for t in takes if t.split == "train" and t.style]
    if not chosen:
        raise InputError("no train takes to measure style bands on")

    def pairs():
        for take in tqdm(chosen, desc="style bands", disable=not progress):
            for stats in window_stats(take.joints):
                yield take.style, stats

    return bands_from_stats(pairs(), source=f"{len(chosen)} train takes, {WINDOW_SECONDS:g}-s windows "
                            f"every {HOP_SECONDS:g} s, families {list(FAMILIES)}")


@lru_cache(maxsize=4)
def _load_cached(path: str, mtime: float) -> StyleBands:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise InputError(f"cannot read the style bands {path}: {error}") from None
    return StyleBands.from_dict(data)


def load_style_bands(path: str | Path = STYLE_BANDS_FILE) -> StyleBands | None:
    """The shipped style bands (read once per modification), or None where the file is absent
    (the constraints then use their clauses' bands alone)."""
    path = Path(path)
    if not path.is_file():
        return None
    return _load_cached(str(path.resolve()), path.stat().st_mtime)


__all__ = ["STATISTICS", "STYLE_BANDS_FILE", "SignatureStat", "StyleBands", "bands_from_stats",
           "load_style_bands", "measure_style_bands", "statistic_of", "window_stats"]
