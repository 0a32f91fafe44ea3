"""PNG equivalents of the paper's Figs. 2-8 from a :class:`RunRecord` (matplotlib, Agg, no pyplot state).

Depth z points down in {n} (NED), so z axes are drawn inverted (down is down). Angle errors are wrapped
to (-pi, pi] before plotting. The PNGs carry no timestamp or version metadata, so the same record gives
the same bytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.typing import RcKeyType
from numpy.typing import NDArray

from uuv_sim.metrics import error_series
from uuv_sim.record import RunRecord

__all__ = ["FIGURES", "make_figures"]

Array = NDArray[np.float64]

#: File names of the figures, keyed by the paper's figure number.
FIGURES = {
    2: "fig2_trajectory_3d.png",
    3: "fig3_projections.png",
    4: "fig4_position.png",
    5: "fig5_attitude.png",
    6: "fig6_linear_velocity.png",
    7: "fig7_angular_velocity.png",
    8: "fig8_control_inputs.png",
}

_RC: dict[RcKeyType, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "lines.linewidth": 1.0,
    "savefig.dpi": 120,
    "path.simplify": True,
    "agg.path.chunksize": 20000,
}
_REF = {"color": "black", "linestyle": "-", "linewidth": 1.3, "label": "reference"}
_ACT = {"color": "tab:blue", "linestyle": "-.", "label": "actual"}
_EST = {"color": "tab:red", "linestyle": "--", "label": "estimated"}
_ERR = {"color": "tab:blue", "label": "tracking error"}
_EERR = {"color": "tab:red", "linestyle": "--", "label": "estimation error"}
_DEG = 180.0 / np.pi


def _save(fig: Figure, path: Path) -> None:
    FigureCanvasAgg(fig)
    fig.savefig(path, format="png", metadata={"Software": None})


def _new(title: str, rows: int, cols: int, size: tuple[float, float]) -> tuple[Figure, NDArray[np.object_]]:
    fig = Figure(figsize=size, layout="constrained")
    axes = np.asarray(fig.subplots(rows, cols, squeeze=False), dtype=object)
    fig.suptitle(title)
    return fig, axes


def _time_axes(axes: NDArray[np.object_]) -> None:
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")


def _fig2(rec: RunRecord, title: str) -> Figure:
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(rec.ref[:, 0], rec.ref[:, 1], rec.ref[:, 2], **_REF)
    ax.plot(rec.eta_true[:, 0], rec.eta_true[:, 1], rec.eta_true[:, 2], **_ACT)
    ax.plot(rec.eta_hat[:, 0], rec.eta_hat[:, 1], rec.eta_hat[:, 2], **_EST)
    ax.set_xlabel("x north (m)")
    ax.set_ylabel("y east (m)")
    ax.set_zlabel("z down (m)")
    ax.invert_zaxis()
    ax.legend(loc="upper left")
    fig.suptitle(f"{title}\nFig. 2: spatial trajectory tracking")
    return fig


def _fig3(rec: RunRecord, title: str) -> Figure:
    fig, axes = _new(f"{title}\nFig. 3: projections of the trajectory", 1, 2, (10.0, 4.6))
    a, b = axes[0]
    for series, style in ((rec.ref, _REF), (rec.eta_true, _ACT), (rec.eta_hat, _EST)):
        a.plot(series[:, 0], series[:, 1], **style)
        b.plot(series[:, 0], series[:, 2], **style)
    a.set(xlabel="x north (m)", ylabel="y east (m)", title="a) x-y projection")
    a.set_aspect("equal", adjustable="datalim")
    b.set(xlabel="x north (m)", ylabel="z down (m)", title="b) x-z projection")
    b.invert_yaxis()
    a.legend(loc="best")
    return fig


def _response_error(
    axes_row: NDArray[np.object_], t: Array, actual: Array, ref: Array | None, est: Array,
    err: Array, est_err: Array, name: str, unit: str,
) -> None:
    ax, ex = axes_row
    if ref is not None:
        ax.plot(t, ref, **_REF)
    ax.plot(t, actual, **_ACT)
    ax.plot(t, est, **_EST)
    ax.set_ylabel(f"{name} ({unit})")
    ax.set_title(f"{name}: response")
    ex.plot(t, err, **_ERR)
    ex.plot(t, est_err, **_EERR)
    ex.set_ylabel(f"error ({unit})")
    ex.set_title(f"{name}: tracking and estimation errors")


def _fig4(rec: RunRecord, title: str, e: dict[str, Array]) -> Figure:
    fig, axes = _new(f"{title}\nFig. 4: position response and errors in {{n}}", 3, 2, (11.0, 8.0))
    t = rec.t
    for i, (axis, label) in enumerate((("x", "x north"), ("y", "y east"), ("z", "z down"))):
        _response_error(axes[i], t, rec.eta_true[:, i], rec.ref[:, i], rec.eta_hat[:, i],
                        e[f"{axis}_e"], e[f"{axis}_tilde"], label, "m")
    axes[2][0].invert_yaxis()
    axes[0][0].legend(loc="best")
    axes[0][1].legend(loc="best")
    _time_axes(axes)
    return fig


def _fig5(rec: RunRecord, title: str, e: dict[str, Array]) -> Figure:
    fig, axes = _new(f"{title}\nFig. 5: attitude response and wrapped errors", 2, 2, (11.0, 6.0))
    t = rec.t
    for i, (key, label) in enumerate((("theta", "pitch theta"), ("psi", "yaw psi"))):
        j = 3 + i
        _response_error(axes[i], t, rec.eta_true[:, j] * _DEG, rec.ref[:, j] * _DEG, rec.eta_hat[:, j] * _DEG,
                        e[f"{key}_e"], e[f"{key}_tilde"], label, "deg")
    axes[0][0].legend(loc="best")
    axes[0][1].legend(loc="best")
    _time_axes(axes)
    return fig


def _fig6(rec: RunRecord, title: str, e: dict[str, Array]) -> Figure:
    fig, axes = _new(f"{title}\nFig. 6: linear velocity response and errors (body frame)", 3, 2, (11.0, 8.0))
    t = rec.t
    zero = np.zeros_like(t)
    refs = (rec.ref[:, 5], zero, zero)
    for i, (key, label) in enumerate((("u", "surge u"), ("v", "sway v"), ("w", "heave w"))):
        _response_error(axes[i], t, rec.nu_true[:, i], refs[i], rec.nu_hat[:, i],
                        e[f"{key}_e"], e[f"{key}_tilde"], label, "m/s")
    axes[0][0].legend(loc="best")
    axes[0][1].legend(loc="best")
    _time_axes(axes)
    return fig


def _fig7(rec: RunRecord, title: str, e: dict[str, Array]) -> Figure:
    fig, axes = _new(f"{title}\nFig. 7: angular velocity response and errors", 2, 2, (11.0, 6.0))
    t = rec.t
    for i, (key, label) in enumerate((("q", "pitch rate q"), ("r", "yaw rate r"))):
        _response_error(axes[i], t, rec.nu_true[:, 3 + i], rec.ref[:, 6 + i], rec.nu_hat[:, 3 + i],
                        e[f"{key}_e"], e[f"{key}_tilde"], label, "rad/s")
    axes[0][0].legend(loc="best")
    axes[0][1].legend(loc="best")
    _time_axes(axes)
    return fig


def _fig8(rec: RunRecord, title: str) -> Figure:
    fig, axes = _new(f"{title}\nFig. 8: control inputs", 3, 1, (9.0, 7.0))
    t = rec.t
    labels = (("surge force tau1", "N"), ("pitch torque tau5", "N m"), ("yaw torque tau6", "N m"))
    for i, (label, unit) in enumerate(labels):
        ax: Axes = axes[i][0]
        ax.plot(t, rec.tau[:, i], color="tab:blue")
        ax.set_ylabel(f"{label.split()[-1]} ({unit})")
        ax.set_title(label)
    _time_axes(axes)
    return fig


def make_figures(record: RunRecord, out_dir: str | Path, *, title: str = "") -> list[Path]:
    """Write the seven PNGs of :data:`FIGURES` into ``out_dir`` (created) and return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    e = error_series(record)
    makers = {
        2: lambda: _fig2(record, title),
        3: lambda: _fig3(record, title),
        4: lambda: _fig4(record, title, e),
        5: lambda: _fig5(record, title, e),
        6: lambda: _fig6(record, title, e),
        7: lambda: _fig7(record, title, e),
        8: lambda: _fig8(record, title),
    }
    paths = []
    with matplotlib.rc_context(_RC):
        for number, name in FIGURES.items():
            fig = makers[number]()
            path = out / name
            _save(fig, path)
            paths.append(path)
    return paths
