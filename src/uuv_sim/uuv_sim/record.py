"""The per-step record of a run: exactly what the section-4 topics carry, as arrays over steps.

The offline runner produces one, the bag writer turns it into messages, and the bag reader turns any
run directory's bag (offline or recorded from the ROS graph) back into one; metrics and figures read it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

__all__ = ["RunRecord"]


@dataclass
class RunRecord:
    """Arrays over the N recorded steps k = 0..N-1, all at sim time t_ns[k] (integer nanoseconds).

    * ``eta``: the measured pose (/uuv/measured_pose), (N, 5) = x, y, z, theta, psi
    * ``eta_true``, ``nu_true``: ground truth (/uuv/ground_truth), (N, 5) each
    * ``ref``: /uuv/reference, (N, 8) = x_R, y_R, z_R, theta_R, psi_R, u_R, q_R, r_R
    * ``eta_hat``, ``nu_hat``: /uuv/estimate, (N, 5) each
    * ``f``: /uuv/observer/injection, (N, 5) = f_u, f_v, f_w, f_q, f_r
    * ``tau``: /uuv/wrench, (N, 3) = tau1, tau5, tau6
    * ``q_eta``, ``q_true``, ``q_ref``: the quaternions (x, y, z, w), (N, 4), that the measured pose, the
      ground truth and the reference messages carry. The angles above are those quaternions decoded, as a
      subscriber sees them; the quaternions are kept because decoding and re-encoding them does not give
      the same bits back. The offline runner records the ones its topics would carry (from the plant's and
      the reference's own angles, as the nodes encode them), so the bag it writes equals the graph's bit
      for bit; the bag reader fills them from the bag. Where they are ``None`` or a row is NaN (a record
      filled by hand), the bag writer encodes the angles. /uuv/estimate needs none: ``eta_hat`` holds
      the observer's own angles.
    """

    t_ns: NDArray[np.int64]
    eta: NDArray[np.float64]
    eta_true: NDArray[np.float64]
    nu_true: NDArray[np.float64]
    ref: NDArray[np.float64]
    eta_hat: NDArray[np.float64]
    nu_hat: NDArray[np.float64]
    f: NDArray[np.float64]
    tau: NDArray[np.float64]
    q_eta: NDArray[np.float64] | None = None
    q_true: NDArray[np.float64] | None = None
    q_ref: NDArray[np.float64] | None = None

    @classmethod
    def empty(cls, n: int) -> RunRecord:
        widths = {"eta": 5, "eta_true": 5, "nu_true": 5, "ref": 8, "eta_hat": 5, "nu_hat": 5, "f": 5, "tau": 3,
                  "q_eta": 4, "q_true": 4, "q_ref": 4}
        arrays = {k: np.full((n, w), np.nan) for k, w in widths.items()}
        return cls(t_ns=np.zeros(n, dtype=np.int64), **arrays)

    def rows(self, a: int, b: int) -> RunRecord:
        """Steps a..b-1 (views)."""
        return RunRecord(**{f.name: None if (v := getattr(self, f.name)) is None else v[a:b] for f in fields(self)})

    def truncated(self, n: int) -> RunRecord:
        """The first n steps (a run that stopped early)."""
        return self.rows(0, n)

    @property
    def t(self) -> NDArray[np.float64]:
        """Sim time in seconds (floats only inside the maths)."""
        return self.t_ns.astype(np.float64) * 1e-9

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])
