"""Small plotting helpers the benchmark reports share."""
from __future__ import annotations

from pathlib import Path


def save_figure(fig, path: Path, dpi: int) -> Path:
    """Lay out, write and close one matplotlib figure; returns its path."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
