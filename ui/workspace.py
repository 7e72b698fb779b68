"""Where the app writes its result files, and how they go away again.

Every request gets its own folder under one per-process temporary root. Gradio copies
returned files into its own cache (cleaned by `gr.Blocks(delete_cache=...)`), so a
request folder is only needed until the response is sent: folders older than
`max_age_s` are removed whenever a new one is made, and the whole root at process exit.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
import threading
import time
import uuid
from pathlib import Path

DEFAULT_MAX_AGE_S = 15 * 60


class Workspace:
    """Per-request output folders under one temporary root, pruned by age."""

    def __init__(self, root: str | Path | None = None, max_age_s: float = DEFAULT_MAX_AGE_S):
        if root is None:
            root = tempfile.mkdtemp(prefix="smoogpt-app-")
            atexit.register(shutil.rmtree, root, True)
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.max_age_s = float(max_age_s)
        self._lock = threading.Lock()

    def new_request_dir(self) -> Path:
        """A fresh empty folder for one request's files (older folders are pruned first)."""
        self.prune()
        path = self.root / f"{time.strftime('%H%M%S')}-{uuid.uuid4().hex[:8]}"
        path.mkdir()
        return path

    def prune(self, now: float | None = None) -> int:
        """Remove request folders older than max_age_s; returns how many went."""
        now = time.time() if now is None else now
        removed = 0
        with self._lock:
            for child in self.root.iterdir():
                try:
                    if child.is_dir() and now - child.stat().st_mtime > self.max_age_s:
                        shutil.rmtree(child, ignore_errors=True)
                        removed += 1
                except FileNotFoundError:   # removed by a concurrent prune
                    continue
        return removed

    def cleanup(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)
