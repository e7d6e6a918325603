"""``mavobs sweep --report RESULTS``: per grid point (or per combination of the axes
``--by`` names) and metric, the mean and its 95 % confidence interval (Student's t on the
point's seeds and random draws: mean +- t(0.975, n-1) s/sqrt(n); one sample has no interval), and figures: box plots of the main metrics per observer (or per
the first axis when the observer is not swept) and, with two or more axes, a heat map of the
mean tracking RMS over the first two.

Rows with status "error" are left out of the statistics (counted); a metric's n counts its
finite values (``settling_s`` is inf for a case that never settled: those are counted apart).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from mavobs.errors import UserError
from mavobs.sweep import results
from mavobs.sweep.casemetrics import METRICS

REPORT_METRICS = (*METRICS, "n_faults", "wall_s")
BOX_METRICS = ("tracking_rms_m", "estimate_rms_m")


def axes_of(rows: list[dict]) -> list[str]:
    """The grid axes of a RESULTS file: the columns between case_id and seed, up to "draw"
    (the drawn axes after it are pooled with the seeds: Monte Carlo samples of a point)."""
    cols = list(rows[0])
    try:
        axes = cols[cols.index("case_id") + 1:cols.index("seed")]
    except ValueError:
        raise UserError("RESULTS has no case_id / seed columns: not a sweep's file") from None
    return axes[:axes.index("draw")] if "draw" in axes else axes


def all_axes(rows: list[dict]) -> list[str]:
    cols = list(rows[0])
    return [c for c in cols[cols.index("case_id") + 1:cols.index("seed")] if c != "draw"]


def interval(values) -> dict:
    """n, mean, and the 95 % confidence interval of the mean of the finite ``values``."""
    from scipy import stats

    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    n = int(v.size)
    n_inf = int(sum(1 for x in values if x is not None and np.isinf(x)))
    if n == 0:
        return {"n": 0, "n_inf": n_inf, "mean": math.nan, "lo": math.nan, "hi": math.nan}
    mean = float(v.mean())
    if n < 2:
        return {"n": n, "n_inf": n_inf, "mean": mean, "lo": math.nan, "hi": math.nan}
    half = float(stats.t.ppf(0.975, n - 1) * v.std(ddof=1) / math.sqrt(n))
    return {"n": n, "n_inf": n_inf, "mean": mean, "lo": mean - half, "hi": mean + half}


def summarise(rows: list[dict], by: list[str] | None = None) -> dict:
    """{"axes": [...], "points": [{"point": {...}, "cases": n, "errors": k, "metrics": {m:
    interval}}], "errors": k}: per grid point, or per combination of the axes ``by``."""
    if not rows:
        raise UserError("RESULTS has no rows")
    axes = axes_of(rows) if by is None else list(by)
    known = all_axes(rows)
    for a in axes:
        if a not in known:
            raise UserError(f"--by {a}: not an axis of this RESULTS (its axes: "
                            f"{', '.join(known) or 'none'})")
    groups: dict = defaultdict(list)
    for r in rows:
        groups[tuple(r[a] for a in axes)].append(r)
    points = []
    for key in sorted(groups, key=lambda k: tuple(str(x) for x in k)):
        rs = groups[key]
        good = [r for r in rs if r["status"] != "error"]
        points.append({"point": dict(zip(axes, key)), "cases": len(rs),
                       "errors": len(rs) - len(good),
                       "metrics": {m: interval([float(r[m]) for r in good])
                                   for m in REPORT_METRICS}})
    return {"axes": axes, "points": points, "rows": len(rows),
            "errors": sum(1 for r in rows if r["status"] == "error")}


def _g(v: float) -> str:
    return "-" if not np.isfinite(v) else f"{v:.4g}"


def table(summary: dict, metrics=REPORT_METRICS) -> str:
    """The table: one line per grid point and metric (mean, 95 % interval, n)."""
    axes = summary["axes"]
    head = [*axes, "metric", "mean", "95 % interval", "n"]
    lines = []
    for p in summary["points"]:
        for m in metrics:
            s = p["metrics"][m]
            ci = f"[{_g(s['lo'])}, {_g(s['hi'])}]" if np.isfinite(s["lo"]) else "-"
            n = f"{s['n']}" + (f" (+{s['n_inf']} inf)" if s["n_inf"] else "")
            lines.append([*(str(p["point"][a]) for a in axes), m, _g(s["mean"]), ci, n])
    widths = [max(len(h), *(len(r[i]) for r in lines)) if lines else len(h)
              for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [fmt.format(*head).rstrip(), fmt.format(*("-" * w for w in widths))]
    out += [fmt.format(*r).rstrip() for r in lines]
    tail = f"{summary['rows']} rows"
    if summary["errors"]:
        tail += f", {summary['errors']} with status error (left out)"
    return "\n".join(out + [tail])


def figures(rows: list[dict], summary: dict, out_dir: str | Path) -> list[str]:
    """Box plots per observer (or the first axis) of BOX_METRICS; a heat map of the mean
    tracking RMS over the first two axes. Returns the paths written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--figures {out_dir}: cannot create it ({exc.strerror or exc})") from None
    axes = summary["axes"]
    good = [r for r in rows if r["status"] != "error"]
    paths = []
    by = "observer" if "observer" in axes else (axes[0] if axes else None)
    if good:
        groups: dict = defaultdict(list)
        for r in good:
            groups[str(r[by]) if by else "all"].append(r)
        names = sorted(groups)
        fig, axs = plt.subplots(1, len(BOX_METRICS), figsize=(5 * len(BOX_METRICS), 4),
                                squeeze=False)
        for ax, m in zip(axs[0], BOX_METRICS):
            data = [[float(r[m]) for r in groups[n] if np.isfinite(float(r[m]))] for n in names]
            ax.boxplot(data, showmeans=True)
            ax.set_xticks(range(1, len(names) + 1), names)
            ax.set_ylabel(m)
            ax.set_xlabel(by or "")
            ax.grid(alpha=0.3)
        fig.suptitle(f"sweep: {len(good)} cases" + (f", by {by}" if by else ""))
        fig.tight_layout()
        p = out_dir / f"box_{by or 'all'}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(str(p))
    if len(axes) >= 2 and good:
        a, b = axes[0], axes[1]
        xa = sorted({r[a] for r in good}, key=_sort_key)
        xb = sorted({r[b] for r in good}, key=_sort_key)
        grid = np.full((len(xa), len(xb)), np.nan)
        for i, va in enumerate(xa):
            for j, vb in enumerate(xb):
                v = [float(r["tracking_rms_m"]) for r in good if r[a] == va and r[b] == vb]
                v = [x for x in v if np.isfinite(x)]
                if v:
                    grid[i, j] = float(np.mean(v))
        fig, ax = plt.subplots(figsize=(1.4 * len(xb) + 3, 0.8 * len(xa) + 2.5))
        im = ax.imshow(grid, cmap="viridis", aspect="auto")
        mid = np.nanmean([np.nanmin(grid), np.nanmax(grid)]) if np.isfinite(grid).any() else 0
        ax.set_xticks(range(len(xb)), [str(v) for v in xb], rotation=30, ha="right")
        ax.set_yticks(range(len(xa)), [str(v) for v in xa])
        ax.set_xlabel(b)
        ax.set_ylabel(a)
        for i in range(len(xa)):
            for j in range(len(xb)):
                if np.isfinite(grid[i, j]):
                    ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=8,
                            color="k" if grid[i, j] > mid else "w")
        fig.colorbar(im, ax=ax, label="mean tracking_rms_m")
        fig.tight_layout()
        p = out_dir / f"heatmap_{_safe(a)}_{_safe(b)}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(str(p))
    return paths


def _sort_key(v):
    return (0, v, "") if isinstance(v, (int, float)) else (1, 0, str(v))


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name)


def report(path: str | Path, by: list[str] | None = None) -> tuple[list[dict], dict]:
    rows = results.read_rows(path)
    return rows, summarise(rows, by)
