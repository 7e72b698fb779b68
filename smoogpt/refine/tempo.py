"""Action tempo: an action done in place as quickly or as slowly as its part texts say.

    request = action_tempo(parts)          # TempoRequest or None
    source_tokens = request.source_length(tokens)      # generate this many tokens...
    joints = play_at_tempo(joints, request.rate, frames)  # ...and play them back at the rate

Why: "bows slowly", "punches quickly", "raises the hand slowly" are modifiers the sentence
states, and the memory's windows of an action are played at the speed they were recorded.
The walk's speed words live on the root ("moves forward slowly") and pace control
(`smoogpt.refine.pace`) sets them by stride and cadence; a wave's ("waves it side to side
quickly") sets the waving frequency (`smoogpt.refine.constraints`). Everything else a body
does in place has one tempo: its clause "moves quickly" / "moves slowly" on the acting
part (the arm that punches, the leg that kicks, the back that bows) makes the whole clip
play `TEMPO_RATES` times as fast. The generator makes `rate ×` as many tokens of motion,
so a quick action fits more repetitions into the clip and a slow one still finishes; the
frames are resampled in time (linear, per joint) to the clip's length.

The tempo applies only where the legs do not walk or run: a walking body's speed is the
pace's (a "moves quickly" arm on a walk is left to the walk).

Written by hand: resampling joint positions in time is one interpolation, and which clause
sets it is this project's grammar.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from smoogpt.motion.gait import change_tempo
from smoogpt.skeleton import PART_NAMES
from smoogpt.text.composition import split_clauses, tempo_clause_of

# Played this many times as fast. A quick action at 1.5×: a punch's arm reaches about 1.5×
# the wrist speed; a slow one at 0.6×, so a 2-s bow takes over 3 s.
TEMPO_RATES = {"quickly": 1.5, "slowly": 0.6}


@dataclass(frozen=True)
class TempoRequest:
    word: str                      # "quickly" | "slowly"
    rate: float                    # playback rate (TEMPO_RATES)
    parts: tuple[str, ...]         # the parts whose text asks for it

    def source_length(self, length: int) -> int:
        """Tokens to generate for a clip of `length` tokens played at the rate."""
        return max(1, int(round(length * self.rate)))

    def played_length(self, source_length: int) -> int:
        """Tokens of clip that `source_length` generated tokens fill at the rate."""
        return max(1, int(round(source_length / self.rate)))

    def to_json(self) -> dict:
        return {**asdict(self), "parts": list(self.parts)}


def _legs_travel(parts: dict) -> bool:
    """Whether the legs walk or run (a dance's steps between its kicks do not count)."""
    slots = {c.slot for leg in ("left_leg", "right_leg") for c in split_clauses(leg, parts.get(leg) or "")}
    return bool(slots & {"locomotion", "length", "pace"}) and "kick" not in slots


def action_tempo(parts: dict) -> TempoRequest | None:
    """The tempo the part texts ask of an action in place; None when none asks one, when the
    legs walk or run, or when two parts ask opposite tempos (the texts contradict)."""
    asked = {p: w for p in PART_NAMES if p != "root" and (w := tempo_clause_of(p, parts.get(p)))}
    if not asked or _legs_travel(parts) or len(set(asked.values())) > 1:
        return None
    word = next(iter(asked.values()))
    return TempoRequest(word, TEMPO_RATES[word], tuple(asked))


def play_at_tempo(joints: np.ndarray, rate: float, frames: int) -> np.ndarray:
    """(T, 22, 3) played `rate` times as fast, then cut or held on its last frame to `frames`."""
    played = change_tempo(joints, rate)
    if len(played) >= frames:
        return played[:frames]
    return np.concatenate([played, np.repeat(played[-1:], frames - len(played), axis=0)])
