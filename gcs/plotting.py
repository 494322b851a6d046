"""What every report's plots share: headless matplotlib, and writing a figure out."""

from __future__ import annotations

from pathlib import Path


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def grid_and_legend(axes) -> None:
    for a in axes:
        a.grid(True)
        a.legend(fontsize=7)


def save(fig, path: Path, dpi: int) -> Path:
    """Lay the figure out, write it to path and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
