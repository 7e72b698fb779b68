"""Saving a matplotlib figure as a report's PNG: laid out, its folder made, closed after
(pyplot keeps every open figure alive otherwise)."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig, path: str | Path, dpi: int = 100) -> Path:
    """Write `fig` to `path` (folders created) after tight_layout, close it; → the path."""
    from matplotlib import pyplot as plt

    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
