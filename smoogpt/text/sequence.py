"""A content sentence that lays several actions out in time → one sentence per action.

    split_sequence("the man walks ahead and then turns to his left")
    # ["the man walks ahead", "the man turns to his left"]
    split_sequence("a person walks forward, then turns left, then waves with the right hand")
    # ["a person walks forward", "a person turns left", "a person waves with the right hand"]
    split_sequence("a person walks and waves")          # one action done at once
    # ["a person walks and waves"]

Sequence words: "then" (also "and then", ", then"), "after that", "afterwards", "next",
"and finally", "finally", "before" is not read (it reverses the order), and a list of actions
separated by commas ("walks forward, turns left and waves": the last "and" of such a list
is sequential too). A plain "and" between two verbs is one action done at once. A clause
that only ends the previous action ("then straightens", "then stops", "then lowers it again")
stays with it: the content templates say these in one sentence ("bows, then straightens").
Each later clause without a subject takes the first clause's ("a person", "the man").

A timeline's segment of a bare turn to a side ("then turns left") is a change of direction, a
quarter turn: `quarter_turn` writes its size in ("turns left by about 90 degrees"), since the
content reasoner reads a turn with no size and no walking words as a half turn on the spot.
"""

from __future__ import annotations

import re

# Words that start a new action in the sequence (longest first: "and then" before "then").
_SEQUENCE_MARKERS = (
    r",?\s*and\s+then\b", r",?\s*and\s+after\s+that\b", r",?\s*and\s+afterwards\b", r",?\s*and\s+finally\b",
    r",?\s*after\s+that\b,?", r",?\s*afterwards\b,?", r",?\s*then\b", r",?\s*finally\b,?", r";\s*",
    r",\s*next\b,?", r"\.\s+(?=\S)",
)
_MARKER = re.compile("|".join(f"(?:{m})" for m in _SEQUENCE_MARKERS), re.IGNORECASE)
_SUBJECT = re.compile(r"^(?:(?:a|the|an|this|that)\s+(?:person|man|woman|figure|character|human|dancer|guy|girl|boy|"
                      r"actor|performer|someone)|someone|somebody|he|she|they|it)\b", re.IGNORECASE)
# Clauses that finish the action before them rather than start one.
_ENDING = re.compile(r"^(?:straightens(?: up| back up)?|stands (?:back )?up(?: straight)?|stops|comes to a stop|"
                     r"stands still|lowers (?:it|them|the \w+ \w+)(?: again| back down)?|brings (?:it|them) "
                     r"(?:back )?down|returns to (?:standing|the start)|comes back up|rises again)\b", re.IGNORECASE)
# A third-person verb (walks, turns, waves, does, goes) or one of the bare verbs of an imperative.
_VERB = re.compile(r"^(?:[a-z]+(?:s|es)|walk|run|jog|turn|wave|bow|kick|punch|jump|hop|step|sidestep|stand|sit|"
                   r"squat|crouch|clap|raise|lift|spin|dance|march|stop|lean|reach|crawl|kneel|throw|look)\b",
                   re.IGNORECASE)
_NOT_VERBS = {"hands", "arms", "legs", "steps", "strides", "times", "sides", "his", "hers", "its", "this", "was", "is",
              "as", "us", "yes", "always", "towards", "backwards", "sideways", "upwards", "downwards", "afterwards",
              "circles", "knees", "feet", "fists", "shoulders", "elbows", "wrists", "ankles", "hips"}


_BARE_TURN = re.compile(r"^turns\s+(?:to\s+(?:the|his|her|their)\s+)?(?:left|right)$", re.IGNORECASE)


def quarter_turn(action: str) -> str:
    """"a person turns left" → "a person turns left by about 90 degrees"; any other action
    (a turn with its size, "turns around", a walk that turns) unchanged."""
    action = action.strip()
    if _BARE_TURN.match(split_subject(action)[1]) is None:
        return action
    return f"{action} by about 90 degrees"


def _is_action(clause: str) -> bool:
    """Does `clause` (subject removed) start with a verb?"""
    word = clause.split()[0].lower() if clause.split() else ""
    return bool(word) and word not in _NOT_VERBS and bool(_VERB.match(word))


def _comma_list(clause: str) -> list[str]:
    """"walks forward, turns left and waves" → three actions when every comma piece (and the
    last "and" piece) starts with a verb; otherwise the clause unchanged."""
    pieces = [p.strip() for p in clause.split(",")]
    if len(pieces) < 2:
        return [clause]
    last = re.split(r"\s+and\s+", pieces[-1])
    if len(last) == 2 and _is_action(last[1]):
        pieces = pieces[:-1] + last
    if all(_is_action(p) for p in pieces[1:]) and pieces[0]:
        return pieces
    return [clause]


def split_subject(sentence: str) -> tuple[str, str]:
    """("the man", "walks ahead") for "the man walks ahead"; ("", text) without a subject."""
    match = _SUBJECT.match(sentence.strip())
    if match is None:
        return "", sentence.strip()
    return match.group(0), sentence.strip()[match.end():].strip()


def split_sequence(text: str) -> list[str]:
    """A content sentence → its actions in order, each a whole sentence with the subject of
    the first (one element when the sentence names one action, or actions done together)."""
    text = " ".join(str(text).split()).strip().rstrip(".").strip()
    if not text:
        return []
    subject, rest = split_subject(text)
    pieces = [p.strip(" ,") for p in _MARKER.split(rest)]
    actions: list[str] = []
    for piece in pieces:
        if not piece:
            continue
        own_subject, body = split_subject(piece)
        for action in _comma_list(body):
            if actions and _ENDING.match(action):
                actions[-1] = f"{actions[-1]}, then {action}"
                continue
            actions.append(action if not own_subject else f"{own_subject} {action}")
    if not actions:
        return [text]
    out = []
    for action in actions:
        has_subject = bool(_SUBJECT.match(action))
        out.append(action if has_subject or not subject else f"{subject} {action}")
    return out
