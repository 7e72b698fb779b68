"""What every `bench` command writes: its results as JSON (NaN and infinity as null, numpy
numbers as numbers, so a strict parser reads it) and its report as markdown, each only
where a path is given, folders created."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def _plain(value):
    """JSON-able: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_report(results: dict | None = None, json_path: str | Path | None = None, markdown: str | None = None,
                 markdown_path: str | Path | None = None, indent: int = 1) -> list[Path]:
    """Write `results` to json_path and `markdown` to markdown_path (either may be None);
    → the paths written."""
    written = []
    if json_path is not None and results is not None:
        path = Path(json_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(_plain(results), indent=indent, ensure_ascii=False) + "\n", encoding="utf-8")
        written.append(path)
    if markdown_path is not None and markdown is not None:
        path = Path(markdown_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(markdown if markdown.endswith("\n") else markdown + "\n", encoding="utf-8")
        written.append(path)
    return written
