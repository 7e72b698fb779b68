"""Which pairs a participant sees, in which order, and which method is on the left.

    plan = plan_participant(study, sequence=17)      # participant number 17 (0-based) of the study
    plan[0]   # PlannedPair(position=0, kind="pair", prompt_id=..., left_method=..., right_method=..., ...)

Participants are numbered in the order they start. Number s joins group s mod G (one group
per comparison when assignment is "between", else a single group) as that group's r-th
member, r = s // G. Within a group the design is counterbalanced, not left to chance:

- order: the rows of a Williams design over the group's n pairs (a Latin square in which
  each pair also follows every other pair equally often), R = n rows for even n, 2n for
  odd n. Each block of R members gets every row once, in a random order per block, and
  shows the first `pairs_per_participant` entries of its row. Over any block every pair
  sits at every position equally often.
- sides: per row a random balanced left/right pattern over positions, mirrored in every
  other block. Over any two consecutive blocks each pair is shown on each side exactly as
  often, at every position; within a participant the sides differ by at most one.
- attention checks: `attention_checks` extra pairs at random distinct positions (never the first),
  an intact clip of the group's first method against a broken copy of the same clip, the
  broken one on a balanced random side.

Everything is a function of (study, sequence), so a plan can be recomputed; the server
still stores each plan when the participant starts, so a report reads what was shown.
The Williams construction is a few lines of arithmetic written here; no maintained Python
package provides it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smoogpt.study.definition import Study

SIDES = ("A", "B")  # A is shown on the left


@dataclass(frozen=True)
class PlannedPair:
    """One screen of a participant's study. For attention checks both sides show
    `left_method`'s clip of the prompt and `broken_side` says which copy is broken."""

    position: int
    kind: str                 # "pair" or "check"
    prompt_id: str
    left_method: str
    right_method: str
    broken_side: str | None = None   # "A" or "B" for checks

    @property
    def pair_key(self) -> str:
        """Identifies the stimulus across participants (ignores side and position)."""
        if self.kind == "check":
            return f"check:{self.left_method}:{self.prompt_id}"
        a, b = sorted((self.left_method, self.right_method))
        return f"{a}|{b}|{self.prompt_id}"


def williams_design(n: int) -> list[list[int]]:
    """Rows of a Williams design for n treatments: n rows when n is even, 2n when odd.

    The first row is 0, 1, n-1, 2, n-2, ...; row i adds i modulo n. For odd n the reversed
    rows are appended so first-order carry-over is balanced too."""
    if n < 1:
        raise ValueError("a design needs at least one treatment")
    first = [0]
    low, high = 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    rows = [[(value + i) % n for value in first] for i in range(n)]
    if n % 2:
        rows += [list(reversed(row)) for row in rows]
    return rows


def group_of(study: Study, sequence: int) -> int:
    return sequence % len(study.groups)


def group_pool(study: Study, group: int) -> list[tuple[tuple[str, str], str]]:
    """The (comparison, prompt id) pairs a group's participants draw from."""
    return [(comparison, prompt_id) for comparison in study.groups[group] for prompt_id in study.prompt_ids]


def _balanced_bits(rng: np.random.Generator, count: int) -> np.ndarray:
    bits = np.array([0, 1] * (count // 2) + [int(rng.integers(2))] * (count % 2), dtype=np.int64)
    return rng.permutation(bits)


def plan_participant(study: Study, sequence: int) -> list[PlannedPair]:
    """The screens participant number `sequence` (0-based, in order of arrival) sees."""
    if sequence < 0:
        raise ValueError("participant sequence numbers start at 0")
    group = group_of(study, sequence)
    member = sequence // len(study.groups)
    pool = group_pool(study, group)
    rows = williams_design(len(pool))
    block, within = divmod(member, len(rows))
    symbol_to_pair = np.random.default_rng([study.seed, group, 1]).permutation(len(pool))
    row_index = int(np.random.default_rng([study.seed, group, 2, block]).permutation(len(rows))[within])
    count = study.pairs_per_participant
    row = rows[row_index][:count]
    sides = _balanced_bits(np.random.default_rng([study.seed, group, 3, row_index]), count) ^ (block % 2)

    pairs = []
    for (symbol, flipped) in zip(row, sides):
        (first, second), prompt_id = pool[symbol_to_pair[symbol]]
        left, right = (second, first) if flipped else (first, second)
        pairs.append(("pair", prompt_id, left, right, None))

    checks = study.attention_checks
    if checks:
        rng = np.random.default_rng([study.seed, group, 4, sequence])
        source = study.groups[group][0][0]
        prompt_ids = list(study.prompt_ids)
        chosen = [prompt_ids[i] for i in rng.permutation(len(prompt_ids))]
        chosen = (chosen * (checks // len(chosen) + 1))[:checks]
        broken = _balanced_bits(rng, checks)
        total = count + checks
        slots = sorted(int(v) for v in rng.choice(np.arange(1, total), size=checks, replace=False))
        for slot, prompt_id, side in sorted(zip(slots, chosen, broken)):
            pairs.insert(slot, ("check", prompt_id, source, source, SIDES[int(side)]))
    return [PlannedPair(position, kind, prompt_id, left, right, broken_side)
            for position, (kind, prompt_id, left, right, broken_side) in enumerate(pairs)]
