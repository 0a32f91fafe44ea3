"""Steady-state metrics of a run, side by side with the bounds the paper reports (section IV).

Every quantity is computed over the steady-state window from the ground truth, the reference and the
estimate of a :class:`RunRecord`, so it works on any run directory's bag. Errors follow the paper:
tracking errors are actual minus reference, estimation errors are actual minus estimate
(x~ = x - x_hat), attitude errors are wrapped to (-pi, pi] (the paper's 300 deg yaw jumps come from not
wrapping) and reported in degrees.

Position tracking errors are reported in both frames: ``x_e, y_e, z_e`` are p - p_R in {n} (eq. (8)),
which is what the paper's bounds are compared against, since its Fig. 4 plots the n-axes; the body-frame
errors of eq. (9), R(Theta)^T (p - p_R), are reported as ``x_e_b, y_e_b, z_e_b`` with the same bounds
for information but are not counted in the summary.
"""

from __future__ import annotations

import math
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import NDArray

from uuv_common.angles import wrap
from uuv_common.model import rotation
from uuv_sim.record import RunRecord

__all__ = [
    "METRICS_FORMAT",
    "PAPER_BOUNDS",
    "QUANTITIES",
    "PaperCase",
    "assemble_metrics",
    "compute_metrics",
    "error_series",
    "paper_case_for",
]

Array = NDArray[np.float64]
PaperCase = Literal["no_current", "current"]

METRICS_FORMAT: Final = "uuv_sim.metrics/1"


def _abs(b: float, text: str) -> dict[str, Any]:
    return {"abs_max": b, "text": text}


def _range(lo: float, hi: float, text: str) -> dict[str, Any]:
    return {"min": lo, "max": hi, "text": text}


def _text(text: str) -> dict[str, Any]:
    return {"text": text}


_LIN_NC = "linear velocity tracking and estimation errors all less than 0.03 m/s (no current)"
_ZERO_ATT = "attitude tracking errors almost zero without current (no number given)"
_ZERO_EST = "the estimated errors all are almost zero (no number given)"

#: The paper's steady-state bounds (section IV), per scenario. ``abs_max``: |e| <= b; ``min``/``max``: a
#: signed range; ``text`` only: a statement without a number (``meets`` is then null).
PAPER_BOUNDS: Final[dict[str, dict[str, dict[str, Any]]]] = {
    "no_current": {
        "x_e": _abs(0.13, "|xe| < 0.13 m"),
        "y_e": _abs(0.95, "|ye| < 0.95 m"),
        "z_e": _abs(0.01, "|ze| < 0.01 m"),
        "x_tilde": _abs(0.39, "|x~| < 0.39 m"),
        "y_tilde": _abs(0.41, "|y~| < 0.41 m"),
        "z_tilde": _abs(0.2, "|z~| < 0.2 m"),
        "theta": _text("pitch follows theta_R"),
        "theta_e": _text(_ZERO_ATT),
        "psi_e": _text(_ZERO_ATT),
        "theta_tilde": _text(_ZERO_EST),
        "psi_tilde": _text(_ZERO_EST),
        "u_e": _abs(0.03, _LIN_NC),
        "v_e": _abs(0.03, _LIN_NC),
        "w_e": _abs(0.03, _LIN_NC),
        "u_tilde": _abs(0.03, _LIN_NC),
        "v_tilde": _abs(0.03, _LIN_NC),
        "w_tilde": _abs(0.03, _LIN_NC),
        "q_e": _abs(0.002, "|qe| <= 0.002 rad/s"),
        "r_e": _abs(0.005, "|re| <= 0.005 rad/s"),
        "q_tilde": _abs(0.003, "|q~| <= 0.003 rad/s"),
        "r_tilde": _abs(0.004, "|r~| <= 0.004 rad/s"),
    },
    "current": {
        "x_e": _abs(2.6, "|xe| < 2.6 m"),
        "y_e": _abs(2.63, "|ye| < 2.63 m"),
        "z_e": _abs(3.14, "|ze| < 3.14 m"),
        "x_tilde": _abs(0.42, "|x~| < 0.42 m"),
        "y_tilde": _abs(0.46, "|y~| < 0.46 m"),
        "z_tilde": _abs(0.31, "|z~| < 0.31 m"),
        "theta": _text("pitch sits at the -20 deg limit for a long time (no saturation appears in the laws)"),
        "theta_e": _text("not given (pitch held at -20 deg)"),
        "psi_e": _abs(50.0, "yaw has a +/-50 deg tracking error"),
        "theta_tilde": _text(_ZERO_EST),
        "psi_tilde": _text(_ZERO_EST),
        "u_e": _range(-0.35, 0.0, "-0.35 m/s <= ue <= 0 m/s"),
        "v_e": _abs(0.75, "|ve| <= 0.75 m/s"),
        "w_e": _range(-0.30, 0.13, "-0.30 m/s <= we <= 0.13 m/s"),
        "u_tilde": _abs(0.80, "|u~| <= 0.80 m/s"),
        "v_tilde": _abs(0.75, "|v~| <= 0.75 m/s"),
        "w_tilde": _range(-0.35, 0.17, "-0.35 m/s <= w~ <= 0.17 m/s"),
        "q_e": _abs(0.1, "maximum pitch-rate tracking error -0.1 rad/s"),
        "r_e": _abs(0.026, "maximum yaw-rate tracking error -0.026 rad/s"),
        "q_tilde": _text("not given"),
        "r_tilde": _text("a certain fluctuation in the yaw-rate estimate (no number given)"),
    },
}

#: name -> (unit, description); the order of the output.
QUANTITIES: Final[dict[str, tuple[str, str]]] = {
    "x_e": ("m", "x - x_R in {n} (eq. 8)"),
    "y_e": ("m", "y - y_R in {n} (eq. 8)"),
    "z_e": ("m", "z - z_R in {n} (eq. 8)"),
    "x_e_b": ("m", "x_e in {b}: first row of R^T (p - p_R) (eq. 9)"),
    "y_e_b": ("m", "y_e in {b} (eq. 9)"),
    "z_e_b": ("m", "z_e in {b} (eq. 9)"),
    "x_tilde": ("m", "x - x_hat"),
    "y_tilde": ("m", "y - y_hat"),
    "z_tilde": ("m", "z - z_hat"),
    "theta": ("deg", "pitch angle"),
    "theta_e": ("deg", "wrap(theta - theta_R) (eq. 11)"),
    "psi_e": ("deg", "wrap(psi - psi_R) (eq. 11)"),
    "theta_tilde": ("deg", "wrap(theta - theta_hat)"),
    "psi_tilde": ("deg", "wrap(psi - psi_hat)"),
    "u_e": ("m/s", "u - u_R"),
    "v_e": ("m/s", "v (desired sway is 0)"),
    "w_e": ("m/s", "w (desired heave is 0)"),
    "q_e": ("rad/s", "q - q_R"),
    "r_e": ("rad/s", "r - r_R"),
    "u_tilde": ("m/s", "u - u_hat"),
    "v_tilde": ("m/s", "v - v_hat"),
    "w_tilde": ("m/s", "w - w_hat"),
    "q_tilde": ("rad/s", "q - q_hat"),
    "r_tilde": ("rad/s", "r - r_hat"),
}

_BODY_OF: Final = {"x_e_b": "x_e", "y_e_b": "y_e", "z_e_b": "z_e"}

FRAME_NOTE: Final = (
    "x_e, y_e, z_e are p - p_R in {n} (world_ned) and are the ones compared with the paper's bounds, "
    "as its Fig. 4 plots the n-axes; x_e_b, y_e_b, z_e_b are the body-frame errors of eq. (9), "
    "R(Theta)^T (p - p_R), shown against the same bounds for information only (not counted)."
)


def paper_case_for(current_speed: float) -> PaperCase:
    """The paper scenario a run compares against: ``no_current`` for V_c = 0, else ``current``."""
    return "no_current" if float(current_speed) == 0.0 else "current"


def error_series(record: RunRecord) -> dict[str, Array]:
    """Every quantity of :data:`QUANTITIES` as a series over the record's steps (NaN where unknown)."""
    eta, nu, ref, eh, nh = record.eta_true, record.nu_true, record.ref, record.eta_hat, record.nu_hat
    p_e = eta[:, :3] - ref[:, :3]
    R = rotation(eta)
    p_b = np.einsum("kji,kj->ki", R, p_e)  # R^T p_e
    deg = 180.0 / math.pi
    return {
        "x_e": p_e[:, 0], "y_e": p_e[:, 1], "z_e": p_e[:, 2],
        "x_e_b": p_b[:, 0], "y_e_b": p_b[:, 1], "z_e_b": p_b[:, 2],
        "x_tilde": eta[:, 0] - eh[:, 0], "y_tilde": eta[:, 1] - eh[:, 1], "z_tilde": eta[:, 2] - eh[:, 2],
        "theta": eta[:, 3] * deg,
        "theta_e": wrap(eta[:, 3] - ref[:, 3]) * deg,
        "psi_e": wrap(eta[:, 4] - ref[:, 4]) * deg,
        "theta_tilde": wrap(eta[:, 3] - eh[:, 3]) * deg,
        "psi_tilde": wrap(eta[:, 4] - eh[:, 4]) * deg,
        "u_e": nu[:, 0] - ref[:, 5], "v_e": nu[:, 1], "w_e": nu[:, 2],
        "q_e": nu[:, 3] - ref[:, 6], "r_e": nu[:, 4] - ref[:, 7],
        "u_tilde": nu[:, 0] - nh[:, 0], "v_tilde": nu[:, 1] - nh[:, 1], "w_tilde": nu[:, 2] - nh[:, 2],
        "q_tilde": nu[:, 3] - nh[:, 3], "r_tilde": nu[:, 4] - nh[:, 4],
    }


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _stats(x: Array) -> dict[str, Any]:
    ok = x[np.isfinite(x)]
    if ok.size == 0:
        return {"samples": 0, "max_abs": None, "rms": None, "min": None, "max": None}
    return {
        "samples": int(ok.size),
        "max_abs": _num(float(np.max(np.abs(ok)))),
        "rms": _num(float(np.sqrt(np.mean(ok * ok)))),
        "min": _num(float(np.min(ok))),
        "max": _num(float(np.max(ok))),
    }


def _meets(stats: dict[str, Any], bound: dict[str, Any]) -> bool | None:
    if stats["samples"] == 0:
        return None
    if "abs_max" in bound:
        return bool(stats["max_abs"] <= bound["abs_max"])
    if "min" in bound:
        return bool(bound["min"] <= stats["min"] and stats["max"] <= bound["max"])
    return None


def compute_metrics(
    record: RunRecord,
    *,
    window: tuple[float, float | None] = (300.0, None),
    paper_case: PaperCase = "no_current",
    completed: bool | None = None,
    stop_reason: str = "",
) -> dict[str, Any]:
    """Steady-state max-abs, RMS, min and max of every quantity the paper reports, with its bound.

    ``window`` is ``(start, end)`` in seconds of sim time, end ``None`` meaning the end of the run; a
    step k is in it if start <= t_k <= end. The result is JSON-serializable with a fixed key order.
    """
    if paper_case not in PAPER_BOUNDS:
        raise ValueError(f"paper_case {paper_case!r}: expected one of {list(PAPER_BOUNDS)}")
    t_ns = record.t_ns
    t = t_ns / 1e9  # correctly rounded (record.t multiplies by 1e-9, off by an ulp)
    n = len(record)
    start = float(window[0])
    end = float(window[1]) if window[1] is not None else (float(t[-1]) if n else start)
    mask = (t_ns >= round(start * 1e9)) & (t_ns <= round(end * 1e9))
    dt = float(np.median(np.diff(t))) if n > 1 else 0.0
    series = error_series(record)
    stats = {name: _stats(series[name][mask]) for name in QUANTITIES}
    return assemble_metrics(
        stats, paper_case=paper_case, steps=n, t_start=float(t[0]) if n else None,
        t_end=float(t[-1]) if n else None, dt=dt, window=(start, end), window_steps=int(np.count_nonzero(mask)),
        completed=completed, stop_reason=stop_reason,
    )


def assemble_metrics(
    stats: dict[str, dict[str, Any]],
    *,
    paper_case: PaperCase,
    steps: int,
    t_start: float | None,
    t_end: float | None,
    dt: float,
    window: tuple[float, float],
    window_steps: int,
    completed: bool | None,
    stop_reason: str,
) -> dict[str, Any]:
    """The metrics document from the per-quantity window statistics (``samples``, ``max_abs``, ``rms``, ``min``,
    ``max``): shared by :func:`compute_metrics` (one record) and the batch's online accumulation."""
    if paper_case not in PAPER_BOUNDS:
        raise ValueError(f"paper_case {paper_case!r}: expected one of {list(PAPER_BOUNDS)}")
    start, end = window
    warnings = []
    if window_steps == 0:
        last = t_end if t_end is not None else 0.0
        warnings.append(f"the window [{start:g}, {end:g}] s holds no step of the run (0 .. {last:g} s)")
    bounds = PAPER_BOUNDS[paper_case]
    quantities: dict[str, Any] = {}
    met: list[str] = []
    failed: list[str] = []
    unknown: list[str] = []
    for name, (unit, desc) in QUANTITIES.items():
        st = stats[name]
        bound = bounds[_BODY_OF.get(name, name)]
        meets = _meets(st, bound)
        counted = name not in _BODY_OF
        quantities[name] = {"unit": unit, "definition": desc, **st, "paper": bound, "meets": meets,
                            "counted": counted}
        if counted and ("abs_max" in bound or "min" in bound):
            (unknown if meets is None else met if meets else failed).append(name)
    return {
        "format": METRICS_FORMAT,
        "paper_case": paper_case,
        "run": {
            "steps": steps,
            "t_start_s": t_start,
            "t_end_s": t_end,
            "duration_s": float(t_end - t_start) + dt if steps and t_end is not None and t_start is not None else 0.0,
            "dt_s": dt,
            "completed": completed,
            "stop_reason": stop_reason,
        },
        "window": {"start_s": start, "end_s": end, "steps": window_steps},
        "frames": FRAME_NOTE,
        "quantities": quantities,
        "summary": {
            "compared": len(met) + len(failed),
            "met": len(met),
            "failed": failed,
            "not_evaluated": unknown,
        },
        "warnings": warnings,
    }
