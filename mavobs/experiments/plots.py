"""matplotlib (Agg) figures of the experiments, like the papers': time series of truth,
estimate and reference, error curves. Only the experiments' ``plot`` functions import this."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mavobs.model.state import STATE_NAMES, STATE_UNITS  # noqa: E402


def grid(n_rows: int, n_cols: int, title: str, height: float = 2.2):
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(5.0 * n_cols, height * n_rows),
                             sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes


def label(ax, idx: int):
    ax.set_ylabel(f"{STATE_NAMES[idx]} [{STATE_UNITS[idx]}]")


def save(fig, out_dir: Path, name: str) -> Path:
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    path = Path(out_dir) / f"{name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
