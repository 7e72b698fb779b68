"""Measure the style bands (smoogpt.refine.style_bands) on the train takes of the built Bandai
dataset and write assets/lexicon/style_bands.json (statistics only, CC BY-NC 4.0 noted).

    PYTHONPATH=. .venv/bin/python scripts/style_bands.py      # a few minutes on 2 cores
"""

from __future__ import annotations

import logging

from smoogpt.data import load_takes
from smoogpt.refine.style_bands import STYLE_BANDS_FILE, measure_style_bands

if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO)
    bands = measure_style_bands(load_takes(split="train"), progress=True)
    path = bands.save(STYLE_BANDS_FILE)
    for style in bands.styles:
        signature = ", ".join(f"{s.statistic} {s.effect:+.1f}" for s in bands.signature(style, "walk"))
        logging.info("%s: %s walk windows; signature: %s", style, bands.windows[style].get("walk", 0), signature)
    logging.info("wrote %s", path)
