"""The examples gallery: content × style pairs that fill the inputs at once (no model run).

Text examples are fixed here. Examples with a motion file use the BVH files in
`assets/examples/`, which `python -m smoogpt examples build` generates with the shipped
model (nothing from the Bandai Namco takes is shipped); its `index.json` lists them. A
missing index only removes the motion examples.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

from smoogpt.paths import EXAMPLES_DIR, EXAMPLES_INDEX_FORMAT, EXAMPLES_INDEX_NAME

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Example:
    """One gallery row. content/style_motion: a BVH path when that input comes from a file."""

    label: str
    content_text: str | None = None
    style_text: str | None = None
    content_motion: str | None = None
    style_motion: str | None = None
    seconds: float = 4.0
    seed: int = 0

    @property
    def content_from(self) -> str:
        return "motion file" if self.content_motion else "text"

    @property
    def style_from(self) -> str:
        return "motion file" if self.style_motion else "text"

    def row(self) -> list:
        """Values in the order of `ui.layout` EXAMPLE_INPUTS."""
        return [self.content_from, self.content_text or "", self.content_motion, self.style_from,
                self.style_text or "", self.style_motion, self.seconds, self.seed]


TEXT_EXAMPLES = (
    Example("walk × old", "a person walks forward", "old"),
    Example("walk × zombie", "a person walks forward", "like a zombie"),
    Example("run × proud", "a person runs forward", "proud"),
    Example("wave right hand × tired", "a person waves the right hand", "tired"),
    Example("walk backwards × drunk", "a person walks backwards", "as if drunk"),
    Example("kick × angry", "a person kicks forward", "angry"),
    Example("raise both hands × childish", "a person raises both hands", "childish"),
    Example("walk × hands in pockets", "a person walks forward", "hands in the pockets"),
    Example("bow × a tired robot (free text)", "a person bows", "like a tired robot with stiff joints"),
    Example("turn left × chicken", "a person walks and turns left", "chicken"),
)


def load_index(folder: str | Path = EXAMPLES_DIR) -> list[dict]:
    """The generated example motions listed in folder/index.json (empty when absent)."""
    path = Path(folder) / EXAMPLES_INDEX_NAME
    if not path.is_file():
        return []
    data = json.loads(path.read_text(encoding="utf-8"))
    if data.get("format") != EXAMPLES_INDEX_FORMAT:
        raise ValueError(f"{path}: unknown examples index format {data.get('format')!r}")
    entries = []
    for entry in data["motions"]:
        file = Path(folder) / entry["file"]
        if file.is_file():
            entries.append({**entry, "path": str(file)})
        else:
            log.warning("examples index lists %s, which is missing", file)
    return entries


def motion_examples(folder: str | Path = EXAMPLES_DIR) -> list[Example]:
    """Gallery rows that use the generated motions: each one as a style motion for another
    content, and (for the first) as a content motion restyled by text."""
    rows = []
    for entry in load_index(folder):
        for use in entry.get("gallery", []):
            if use["as"] == "style":
                rows.append(Example(f"{use['content']} × style motion “{entry['label']}”",
                                    content_text=use["content"], style_motion=entry["path"],
                                    seconds=use.get("seconds", 4.0), seed=use.get("seed", 0)))
            elif use["as"] == "content":
                rows.append(Example(f"content motion “{entry['label']}” × {use['style']}",
                                    content_motion=entry["path"], style_text=use["style"],
                                    seconds=use.get("seconds", 4.0), seed=use.get("seed", 0)))
    return rows


def gallery(folder: str | Path = EXAMPLES_DIR) -> list[Example]:
    return list(TEXT_EXAMPLES) + motion_examples(folder)
