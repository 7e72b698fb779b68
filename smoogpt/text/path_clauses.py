"""The root's path clauses: the words a Root text uses for where the body goes when no take
in the memory goes there, read and written in one place.

    path = read_path("moves forward at a moderate pace, walks in a full circle to the left")
    path.kind, path.degrees              # "circle", 360.0   (+ = to the left)
    path_phrase("spot_turn", degrees=-180)   # "turns on the spot to the right by about 180 degrees"
    retrieval_parts(parts)               # the same texts saying only the gait a path is made from

Kinds (`PATH_KINDS`):
- "circle": "walks in a full circle to the left" (", twice": 720 degrees) — travel whose
  heading turns a whole number of times;
- "curve": "curves to the right by about 90 degrees" — travel along an arc of that turn;
- "spot_turn": "turns on the spot to the left by about 180 degrees" — stepping on the spot
  while the facing turns;
- "in_place": "steps on the spot" / "jogs on the spot" — a gait's steps without travel;
- "sideways": "moves sideways to the right" (the describer's own "moves to the right") —
  travel perpendicular to the facing;
- "backward": "moves backward" — travel against the facing.
The last two are the describer's ordinary direction words: a motion that already travels so
needs nothing (`smoogpt.refine.paths.impose_path` checks); the first four are words only this
module writes, and no Bandai take does them, so retrieval asks the memory for the gait they
are made from (`retrieval_parts`) and the path constraint makes the path.

Written by hand: a clause grammar of this project's own vocabulary.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

PATH_KINDS = ("circle", "curve", "spot_turn", "in_place", "sideways", "backward")
# Kinds whose words no real take's text has: retrieval replaces them by their source gait.
SYNTHETIC_KINDS = ("circle", "curve", "spot_turn", "in_place")
COUNT_WORDS = {"once": 1, "twice": 2, "three times": 3, "four times": 4}
_SIDE = r"(?:to the )?(left|right)"

_CIRCLE = re.compile(rf"\b(walks|runs|jogs|moves|goes) in a (?:full )?circle(?: {_SIDE})?"
                     rf"(?: ({'|'.join(COUNT_WORDS)}))?")
_CURVE = re.compile(rf"\bcurves {_SIDE}(?: by about (\d+) degrees)?")
_SPOT_TURN = re.compile(rf"\bturns (?:around )?on the spot(?: {_SIDE})?(?: by about (\d+) degrees)?")
_IN_PLACE = re.compile(r"\b(steps|walks|marches|jogs|runs) (?:on the spot|in place)\b")
_SIDEWAYS = re.compile(r"\b(?:moves|travels|goes|steps) (?:sideways )?to the (left|right)\b")
_LEG_SIDEWAYS = re.compile(r"\b(?:walks|steps) (?:sideways )?to the (left|right)\b")
_BACKWARD = re.compile(r"\b(?:moves|travels|goes|steps|walks) backwards?\b")
_RUNNING = {"runs", "jogs"}


@dataclass(frozen=True)
class PathClause:
    """One path a Root text names. degrees: the total turn, + = to the body's left (0 for
    the straight kinds); gait: "walk" or "run" (the gait the words name, "walk" when none)."""

    kind: str
    degrees: float
    gait: str
    clause: str

    @property
    def side(self) -> str | None:
        return None if self.degrees == 0 else ("left" if self.degrees > 0 else "right")

    def to_json(self) -> dict:
        return {"kind": self.kind, "degrees": self.degrees, "gait": self.gait, "clause": self.clause}


def _signed(side: str | None, degrees: float) -> float:
    return -abs(degrees) if side == "right" else abs(degrees)


def read_path(root_text: str | None) -> PathClause | None:
    """The path a Root text names (the first of spot turn, circle, curve, on the spot,
    sideways, backward that it says), or None: a straight path or one the memory's own
    turn words describe ("turns left by about 90 degrees" while walking)."""
    text = " ".join((root_text or "").lower().split())
    if (m := _SPOT_TURN.search(text)) is not None:
        stepping = _IN_PLACE.search(text)
        gait = "run" if stepping and stepping.group(1) in _RUNNING else "walk"
        return PathClause("spot_turn", _signed(m.group(1), float(m.group(2) or 180)), gait, m.group(0))
    if (m := _CIRCLE.search(text)) is not None:
        turns = COUNT_WORDS.get(m.group(3) or "once", 1)
        return PathClause("circle", _signed(m.group(2), 360.0 * turns),
                          "run" if m.group(1) in _RUNNING else "walk", m.group(0))
    if (m := _CURVE.search(text)) is not None:
        return PathClause("curve", _signed(m.group(1), float(m.group(2) or 90)), "walk", m.group(0))
    if (m := _IN_PLACE.search(text)) is not None:
        return PathClause("in_place", 0.0, "run" if m.group(1) in _RUNNING else "walk", m.group(0))
    if (m := _SIDEWAYS.search(text)) is not None:
        return PathClause("sideways", 90.0 if m.group(1) == "left" else -90.0, "walk", m.group(0))
    if (m := _BACKWARD.search(text)) is not None:
        return PathClause("backward", 0.0, "walk", m.group(0))
    return None


def _count(n: int) -> str:
    return {v: k for k, v in COUNT_WORDS.items()}.get(n, f"{n} times")


def path_phrase(kind: str, degrees: float = 0.0, gait: str = "walk") -> str:
    """The Root clause of a path (the inverse of `read_path` for its kind, side and angle)."""
    side = "left" if degrees >= 0 else "right"
    n = int(round(abs(degrees)))
    if kind == "circle":
        circles = max(1, round(abs(degrees) / 360.0))
        verb = "runs" if gait == "run" else "walks"
        return f"{verb} in a full circle to the {side}" + ("" if circles == 1 else f" {_count(circles)}")
    if kind == "curve":
        return f"curves to the {side} by about {n} degrees"
    if kind == "spot_turn":
        return f"turns on the spot to the {side} by about {n} degrees"
    if kind == "in_place":
        return "jogs on the spot" if gait == "run" else "steps on the spot"
    if kind == "sideways":
        return f"moves sideways to the {side}"
    if kind == "backward":
        return "moves backward"
    raise ValueError(f"unknown path kind {kind!r}; kinds are {list(PATH_KINDS)}")


def leg_phrase(gait: str = "walk") -> str:
    """The legs' clause of stepping without travel."""
    return "jogs on the spot" if gait == "run" else "steps on the spot"


_ROOT_TRAVEL = re.compile(r"\b(moves|travels|goes)\b")
_ROOT_STAYS = re.compile(r"\bstays in place\b")


def retrieval_parts(parts: dict) -> dict:
    """`parts` with every synthetic path clause (`SYNTHETIC_KINDS`) replaced by the gait it is
    made from: a circle, a curve, a turn or steps on the spot are made from a walk (or a run)
    the memory has, so the memory is asked for that ("moves forward", legs "walks"/"runs");
    a side-step from the data's diagonal walk to that side ("moves forward and to the left").
    Texts without such a clause come back as they are."""
    root = parts.get("root") or ""
    path = read_path(root)
    out = dict(parts)
    if path is not None and path.kind in SYNTHETIC_KINDS:
        clauses = [c.strip() for c in re.split(r",\s*", root) if c.strip()]
        kept = [c for c in clauses if read_path(c) is None or read_path(c).kind not in SYNTHETIC_KINDS]
        # An action turning in place (a spin) is asked for as it stays; a gait's path, as its walk.
        if not any(_ROOT_TRAVEL.search(c) or _ROOT_STAYS.search(c) for c in kept):
            kept.insert(0, "moves forward")
        out["root"] = ", ".join(kept)
    if path is not None and path.kind == "sideways":
        # The data's sideways walks go forward and to the side (Bandai walk-left / walk-right);
        # asked "to the right" as such, the memory answered with a bye-bye that drifted right.
        out["root"] = _SIDEWAYS.sub(lambda m: f"moves forward and to the {m.group(1)}", out["root"])
        for leg in ("left_leg", "right_leg"):
            if out.get(leg):
                out[leg] = _LEG_SIDEWAYS.sub(lambda m: f"walks forward and to the {m.group(1)}", out[leg])
    for leg in ("left_leg", "right_leg"):
        text = out.get(leg)
        if text and _IN_PLACE.search(text):
            out[leg] = _IN_PLACE.sub(lambda m: "runs" if m.group(1) in _RUNNING else "walks", text)
    return out


__all__ = ["PATH_KINDS", "SYNTHETIC_KINDS", "PathClause", "read_path", "path_phrase", "leg_phrase",
           "retrieval_parts"]
