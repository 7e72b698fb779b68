"""The graded words of a body-part clause: what two clauses must share to say the same
thing ("moves forward slowly" and "moves forward quickly" are close in a sentence encoder's
space, but their values differ). Used by the part-motion memory's retrieval and by the
lexicon's calibration against the describer."""

from __future__ import annotations

import re

VALUE_SYNONYMS = {
    "slowly": "slow", "slow": "slow", "quickly": "fast", "quick": "fast", "fast": "fast", "briskly": "fast",
    "steady": "moderate", "even": "moderate", "moderate": "moderate", "normal": "normal",
    "short": "short", "small": "small", "long": "long", "big": "large", "large": "large", "wide": "wide",
    "narrow": "narrow", "left": "left", "right": "right", "forward": "forward", "ahead": "forward",
    "backward": "backward", "backwards": "backward", "back": "back", "up": "up", "down": "down",
    "high": "high", "low": "low", "strongly": "strong", "far": "strong", "slightly": "slight", "little": "slight",
    "bent": "bent", "straight": "straight", "stiff": "stiff", "above": "above", "head": "head", "chest": "chest",
    "shoulder": "shoulder", "hip": "hip", "side": "side", "very": "very", "still": "still", "together": "together", "alternating": "alternate",
    "raised": "raised", "lowers": "lowers", "walks": "walk", "runs": "run", "stands": "stand",
    # graded quality words of the calibrated describer
    "no": "no", "clear": "clear", "clearly": "clear", "rounded": "rounded", "lifted": "lifted",
    "close": "close", "out": "out",
}
_WORD = re.compile(r"[a-z]+|\d+")


def angle_band(degrees: int) -> str:
    """Angles in the bands people tell apart: a little, clearly, a quarter turn, a half turn."""
    return "deg<25" if degrees < 25 else "deg<60" if degrees < 60 else "deg~90" if degrees <= 130 else "deg~180"


def value_words(clause: str) -> frozenset[str]:
    """The graded words of a clause, synonyms merged, angles in bands (`angle_band`). Counts
    ("twice", "three times") are not among them: a 4-s window holds part of a take's
    repetitions."""
    out = set()
    for word in _WORD.findall(clause.lower()):
        if word.isdigit():
            out.add(angle_band(int(word)))
        elif word in VALUE_SYNONYMS:
            out.add(VALUE_SYNONYMS[word])
    return frozenset(out)
