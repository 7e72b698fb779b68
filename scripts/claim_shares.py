"""How much of a real take an arm claim covers when the describer says it: for every `train`
take, its canonical describer texts are parsed into claims (smoogpt.refine.constraints) and
each arm pose claim's share of frames in range is measured on the take itself, grouped by
the clause's context (raises / held still / holds or keeps / plain). The first quartiles
set `HOLD_SHARES` in smoogpt/refine/constraints.py.

    PYTHONPATH=. .venv/bin/python scripts/claim_shares.py      # about a minute
"""

from __future__ import annotations

import collections
import re

import numpy as np
from tqdm import tqdm

from smoogpt.data import load_takes
from smoogpt.motion.kinematics import measure
from smoogpt.refine import constraints
from smoogpt.text.describer import describe_stats

POSE_QUANTITIES = ("above_head", "hand_level", "head_level", "reach_forward", "reach_side", "on_hip", "folded")


def context(clause: str, text: str) -> str:
    if re.search(r"\b(raises|lifts)\b", clause):
        return "raises"
    if re.search(r"\b(held still|does not move)\b", text):
        return "held still"
    return "holds / keeps" if re.search(r"\b(holds|keeps)\b", text) else "plain"


def main() -> None:
    shares = collections.defaultdict(list)
    for take in tqdm([t for t in load_takes() if t.split == "train"], desc="train takes", unit="take"):
        parts = describe_stats(measure(take.joints), canonical=True)["parts"]
        claims = [c for c in constraints.parse_claims(parts) if c.part.endswith("_arm") and c.quantity in POSE_QUANTITIES]
        for claim, share in zip(claims, constraints.claim_shares(claims, take.joints)):
            shares[(claim.quantity, context(claim.clause, parts[claim.part]))].append(share)
    print("| quantity | context | arms | share q10 | q25 | median |")
    print("|---|---|---:|---:|---:|---:|")
    for (quantity, where), values in sorted(shares.items()):
        q10, q25, q50 = np.quantile(values, [0.1, 0.25, 0.5])
        print(f"| {quantity} | {where} | {len(values)} | {q10:.2f} | {q25:.2f} | {q50:.2f} |")


if __name__ == "__main__":
    main()
