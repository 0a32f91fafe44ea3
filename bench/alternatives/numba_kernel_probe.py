"""Route not taken, measured: the plant's RK4 step (eq. 51) as a numba per-element kernel (an experiment).

What the "Open" item of docs/performance.md would buy, for the plant's share of a step: the scalar form of
bench/alternatives/scalar_probe.py compiled with numba, called once per step for one run (from Python, as a
node or the offline loop would call it) and looped over a batch axis inside one compiled call (as the batch
path would). Nothing imports it; numba is not a dependency of the stack. To rerun, in a scratch venv:

    python3.11 -m venv /tmp/nb && /tmp/nb/bin/pip install numba==0.68.1 numpy==2.4.6
    /tmp/nb/bin/python bench/alternatives/numba_kernel_probe.py

It prints the time per plant RK4 step for one run and per run-step for B runs, and compares with the
shipped numpy plant step (`python -m bench.measure corework`, about 130 us per step for one run).
"""
import time

import numpy as np
from numba import njit

# nominal coefficients (config/vehicles), in the order m11 m22 m33 m55 m66 Xu Yv Zw Mq Nr Xuu Yvv Zww Mqq Nrr BGzW
P = np.array([215.0, 265.0, 265.0, 80.0, 80.0, 70.0, 100.0, 100.0, 50.0, 50.0, 100.0, 200.0, 200.0, 100.0, 100.0,
              36.3])
CURRENT = np.array([0.375, 0.65, 0.0])


@njit(cache=False, fastmath=False)
def _f(x, tau, p, c, out):
    th, ps, u, v, w, q, r = x[3], x[4], x[5], x[6], x[7], x[8], x[9]
    ct, st, cp, sp = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    uc = cp * ct * c[0] + sp * ct * c[1] - st * c[2]
    vc = -sp * c[0] + cp * c[1]
    wc = cp * st * c[0] + sp * st * c[1] + ct * c[2]
    ur, vr, wr = u - uc, v - vc, w - wc
    out[0] = cp * ct * u - sp * v + cp * st * w
    out[1] = sp * ct * u + cp * v + sp * st * w
    out[2] = -st * u + ct * w
    out[3] = q
    out[4] = r / ct
    out[5] = (-(p[2] * wr * q - p[1] * vr * r) - (p[5] + p[10] * abs(ur)) * ur + tau[0]) / p[0]
    out[6] = (-(p[0] * ur * r) - (p[6] + p[11] * abs(vr)) * vr) / p[1]
    out[7] = (p[0] * ur * q - (p[7] + p[12] * abs(wr)) * wr) / p[2]
    out[8] = (-((p[0] - p[2]) * ur * wr) - (p[8] + p[13] * abs(q)) * q - p[15] * st + tau[1]) / p[3]
    out[9] = (-((p[1] - p[0]) * ur * vr) - (p[9] + p[14] * abs(r)) * r + tau[2]) / p[4]


@njit(cache=False)
def rk4(x, tau, p, c, h):
    k1, k2, k3, k4, y = np.empty(10), np.empty(10), np.empty(10), np.empty(10), np.empty(10)
    _f(x, tau, p, c, k1)
    for i in range(10):
        y[i] = x[i] + 0.5 * h * k1[i]
    _f(y, tau, p, c, k2)
    for i in range(10):
        y[i] = x[i] + 0.5 * h * k2[i]
    _f(y, tau, p, c, k3)
    for i in range(10):
        y[i] = x[i] + h * k3[i]
    _f(y, tau, p, c, k4)
    out = np.empty(10)
    for i in range(10):
        out[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return out


@njit(cache=False)
def rk4_batch(X, TAU, PB, CB, h):
    out = np.empty_like(X)
    for b in range(X.shape[0]):
        out[b] = rk4(X[b], TAU[b], PB[b], CB[b], h)
    return out


def main() -> None:
    x = np.array([0.0, 100.0, 11.6, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    tau = np.array([10.0, 0.1, 0.2])
    rk4(x, tau, P, CURRENT, 0.01)  # compile
    n = 200_000
    t = time.perf_counter()
    for _ in range(n):
        x = rk4(x, tau, P, CURRENT, 0.01)
    single = (time.perf_counter() - t) / n * 1e6
    print(f"numba plant RK4 step, one run, called from Python: {single:.2f} us per step")
    for b in (100, 1000):
        rng = np.random.default_rng(0)
        X = np.tile(np.array([0.0, 100.0, 11.6, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0]), (b, 1))
        TAU = np.tile(tau, (b, 1))
        PB = P * (1.0 + rng.uniform(-0.2, 0.2, (b, P.size)))
        CB = np.tile(CURRENT, (b, 1))
        rk4_batch(X, TAU, PB, CB, 0.01)  # compile
        steps = 2000
        t = time.perf_counter()
        for _ in range(steps):
            X = rk4_batch(X, TAU, PB, CB, 0.01)
        per = (time.perf_counter() - t) / (steps * b) * 1e6
        print(f"numba plant RK4 step, batch of {b} in one compiled call: {per:.3f} us per run-step")


if __name__ == "__main__":
    main()
