"""Figures of a campaign: error distributions and min/max envelopes against the paper's bounds (matplotlib, Agg)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from uuv_sim.metrics import PAPER_BOUNDS, QUANTITIES

__all__ = ["BOUNDED", "campaign_figures"]

#: The counted quantities with a numeric bound in at least one of the paper's cases.
BOUNDED: tuple[str, ...] = tuple(
    q for q in QUANTITIES
    if not q.endswith("_b")
    and any("abs_max" in PAPER_BOUNDS[c][q] or "min" in PAPER_BOUNDS[c][q] for c in PAPER_BOUNDS)
)
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


def _grid(n: int, cols: int = 4) -> tuple[Figure, list[Axes]]:
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(3.4 * cols, 2.4 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(rows, cols, i + 1) for i in range(n)]
    return fig, axes


def _bound_lines(ax: Axes, bound: dict[str, Any], *, vertical: bool, color: str, label: str | None) -> None:
    line = ax.axvline if vertical else ax.axhline
    if "abs_max" in bound:
        b = float(bound["abs_max"])
        line(b, color=color, linestyle="--", linewidth=1.0, label=label)
        if not vertical:
            line(-b, color=color, linestyle="--", linewidth=1.0)
    elif "min" in bound:
        if vertical:
            line(max(abs(bound["min"]), abs(bound["max"])), color=color, linestyle="--", linewidth=1.0, label=label)
        else:
            line(bound["min"], color=color, linestyle="--", linewidth=1.0, label=label)
            line(bound["max"], color=color, linestyle="--", linewidth=1.0)


def campaign_figures(
    folder: Path,
    rows: Sequence[dict[str, Any]],
    t_ns: NDArray[np.int64] | None,
    names: Sequence[str],
    envelopes: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    *,
    window_start: float,
    title: str,
    reference: NDArray[np.float64] | None = None,
) -> list[Path]:
    """Write ``error_distributions.png``, ``envelope_<group>.png`` and ``trajectory_<group>.png``."""
    folder.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    groups = sorted({r["group"] for r in rows})
    case_of = {r["group"]: r["paper_case"] for r in rows}
    # error distributions: per-run steady-state max-abs, one colour per group, the paper's bound dashed
    fig, axes = _grid(len(BOUNDED))
    for ax, q in zip(axes, BOUNDED, strict=True):
        for gi, g in enumerate(groups):
            vals = np.array([r[f"{q}_max_abs"] for r in rows if r["group"] == g and r["completed"]
                             and r[f"{q}_max_abs"] is not None], dtype=float)
            color = _COLORS[gi % len(_COLORS)]
            if vals.size:
                ax.hist(vals, bins=30, color=color, alpha=0.55, label=g)
            _bound_lines(ax, PAPER_BOUNDS[case_of[g]][q], vertical=True, color=color, label=None)
        ax.set_title(f"{q} max|.| ({QUANTITIES[q][0]})")
        ax.set_ylabel("runs")
    axes[0].legend(loc="upper right", fontsize=7)
    fig.suptitle(f"{title}: steady-state max-abs per run (dashed: paper's bound)")
    paths.append(folder / "error_distributions.png")
    fig.savefig(paths[-1], metadata={"Software": None})
    if t_ns is None:
        return paths
    t = t_ns / 1e9
    idx = {n: i for i, n in enumerate(names)}
    for gi, (g, (lo, hi)) in enumerate(sorted(envelopes.items())):
        case = case_of.get(g, "current" if "current" in g and "no current" not in g else "no_current")
        color = _COLORS[gi % len(_COLORS)]
        fig, axes = _grid(len(BOUNDED))
        for ax, q in zip(axes, BOUNDED, strict=True):
            j = idx[q]
            ax.fill_between(t, lo[:, j], hi[:, j], color=color, alpha=0.4, linewidth=0, label="min-max over runs")
            _bound_lines(ax, PAPER_BOUNDS[case][q], vertical=False, color="black", label="paper bound")
            ax.axvline(window_start, color="grey", linestyle=":", linewidth=1.0)
            ax.set_title(f"{q} ({QUANTITIES[q][0]})")
            ax.set_xlabel("t (s)")
            # zoom on the steady state: the transient dwarfs the bounds
            ss = t >= window_start
            if ss.any() and np.isfinite(lo[ss, j]).any():
                a, b = np.nanmin(lo[ss, j]), np.nanmax(hi[ss, j])
                bound = PAPER_BOUNDS[case][q]
                extent = [a, b] + ([-bound["abs_max"], bound["abs_max"]] if "abs_max" in bound else
                                   [bound["min"], bound["max"]] if "min" in bound else [])
                pad = 0.1 * (max(extent) - min(extent) or 1.0)
                ax.set_ylim(min(extent) - pad, max(extent) + pad)
        axes[0].legend(loc="upper right", fontsize=7)
        fig.suptitle(f"{title} - {g}: envelope of the errors over every run (steady state from {window_start:g} s, "
                     "dotted)")
        paths.append(folder / f"envelope_{_slug(g)}.png")
        fig.savefig(paths[-1], metadata={"Software": None})

        fig = Figure(figsize=(11, 3.2), layout="constrained")
        FigureCanvasAgg(fig)
        for k, axis in enumerate(("x", "y", "z")):
            ax = fig.add_subplot(1, 3, k + 1)
            j = idx[axis]
            ax.fill_between(t, lo[:, j], hi[:, j], color=color, alpha=0.5, linewidth=0, label="min-max over runs")
            if reference is not None:
                ax.plot(t, reference[:, k], color="black", linewidth=0.8, label="reference")
            ax.set_title(f"{axis} (m)")
            ax.set_xlabel("t (s)")
            if axis == "z":
                ax.invert_yaxis()  # NED: down is down
        fig.axes[0].legend(loc="best", fontsize=7)
        fig.suptitle(f"{title} - {g}: envelope of the trajectories")
        paths.append(folder / f"trajectory_{_slug(g)}.png")
        fig.savefig(paths[-1], metadata={"Software": None})
    return paths
