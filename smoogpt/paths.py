"""Where the project's own folders are: one owner for the repository root and assets/."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
ASSETS_DIR = REPO_ROOT / "assets"

# The app's gallery of generated example motions: written by `python -m smoogpt examples
# build` (smoogpt/cli/examples_commands.py), read by ui/examples.py.
EXAMPLES_DIR = ASSETS_DIR / "examples"
EXAMPLES_INDEX_NAME = "index.json"
EXAMPLES_INDEX_FORMAT = 1
