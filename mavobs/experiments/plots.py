"""matplotlib (Agg) figures of the experiments, like the papers': time series of truth,
estimate and reference, error curves. Only the experiments' ``plot`` functions import this."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mavobs.model.state import STATE_NAMES, STATE_UNITS  # noqa: E402


#: the shared time axis of every time-series grid
TIME_LABEL = "t [s]"


def suptitle(fig, title: str, width_in: float) -> None:
    """A figure title wrapped to the figure's width (a one-column figure cut a long title off
    at both sides: smfo2023_reconstruction)."""
    fig.suptitle(textwrap.fill(title, max(20, int(width_in * 11))), fontsize=11)


def grid(n_rows: int, n_cols: int, title: str, height: float = 2.2):
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(5.0 * n_cols, height * n_rows),
                             sharex=True, squeeze=False)
    suptitle(fig, title, 5.0 * n_cols)
    return fig, axes


def label(ax, idx: int):
    ax.set_ylabel(f"{STATE_NAMES[idx]} [{STATE_UNITS[idx]}]")


def save(fig, out_dir: Path, name: str, xlabel: str = TIME_LABEL) -> Path:
    """Grid lines, ``xlabel`` (the time axis) under each column's bottom axes that has none,
    a tight layout, PNG at 110 dpi."""
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
        spec = ax.get_subplotspec() if hasattr(ax, "get_subplotspec") else None
        if xlabel and ax.name != "3d" and spec is not None and spec.is_last_row() \
                and not ax.get_xlabel():
            ax.set_xlabel(xlabel)
    fig.tight_layout()
    path = Path(out_dir) / f"{name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
