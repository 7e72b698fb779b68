"""The claim type: one checkable claim of a part text (a quantity, its range, the share of
frames it must hold on). Owned here, below both the pose and event constraints
(`smoogpt.refine.constraints`) and the graded ones (`smoogpt.refine.graded`), which both
make claims, so neither imports the other for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Claim:
    """One checkable claim of a part text."""

    part: str
    clause: str
    quantity: str        # "lean_deg", "pelvis_ratio", "above_head", "hand_level", "head_level",
                         # "reach_forward", "reach_side", "on_hip", "folded"; events: "kicks", "punches"
    low: float
    high: float
    share: float
    # The style whose real takes bound the claim's target band (smoogpt.refine.style_bands):
    # the clause's band intersected with the style's, so a real style is never pulled to normal.
    style: str | None = None
    strength: float = 1.0   # the style strength its band is scaled by (StyleBands.band)

    @property
    def side(self) -> str | None:
        return self.part.split("_")[0] if self.part.endswith(("_arm", "_leg")) else None

    def to_json(self) -> dict:
        return {"part": self.part, "clause": self.clause, "quantity": self.quantity,
                "range": [None if not np.isfinite(self.low) else round(self.low, 3),
                          None if not np.isfinite(self.high) else round(self.high, 3)], "share": self.share}
