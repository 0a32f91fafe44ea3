"""Route not taken, measured: can numba compile the SAME core source? (an experiment; nothing imports it)

numba is not a dependency of the stack. To rerun (a scratch venv, so the repo's pins stay as they are):

    python3.11 -m venv /tmp/nb && /tmp/nb/bin/pip install numba==0.68.1 numpy==2.4.6
    PYTHONPATH=src/uuv_common:src/uuv_plant:src/uuv_observer:src/uuv_controller:src/uuv_reference \
        /tmp/nb/bin/python bench/alternatives/numba_probe.py

Part 1 applies ``numba.njit`` to the core functions one by one, unchanged (parameters as a NamedTuple where a
dataclass cannot be typed), and compares speed and bits with numpy. Part 2 jits every core function in
place, so that callers see jitted callees, and tries the composite functions. Findings: docs/performance.md.
"""
# --- part 1: leaf functions, one by one
import time
from typing import NamedTuple

import numba
import numpy as np

from uuv_common import angles, integrators, model
from uuv_controller import controller
from uuv_observer import observer
from uuv_plant import plant

print("numba", numba.__version__, "numpy", np.__version__)

def timed(f, *a, n=20000):
    f(*a); t = time.perf_counter()
    for _ in range(n): f(*a)
    return (time.perf_counter() - t) / n * 1e6

rng = np.random.default_rng(0)
eta = rng.uniform(-1, 1, 5); nu = rng.uniform(-1, 1, 5)
vp = model.VehicleParams(**{k: 100.0 + i for i, k in enumerate(model.COEFFICIENT_NAMES)})
class NT(NamedTuple):
    m11: float; m22: float; m33: float; m55: float; m66: float; BGzW: float
    mass_diag: np.ndarray; linear_drag: np.ndarray; quadratic_drag: np.ndarray
nt = NT(vp.m11, vp.m22, vp.m33, vp.m55, vp.m66, vp.BGzW, vp.mass_diag, vp.linear_drag, vp.quadratic_drag)

def attempt(name, fn, *args):
    try:
        j = numba.njit(fn)
        out = j(*args)
        ref = fn(*args)
        same = np.array_equal(np.asarray(out), np.asarray(ref))
        print(f"OK   {name:34s} numpy {timed(fn, *args):7.2f} us  numba {timed(j, *args):7.2f} us  bit-identical {same}")
    except Exception as e:
        msg = str(e).strip().splitlines()
        first = next((l for l in msg if l.strip() and not l.startswith("No implementation")), msg[0] if msg else "")
        print(f"FAIL {name:34s} {type(e).__name__}: {first[:150]}")

attempt("model.body_to_ned(eta, nu)", model.body_to_ned, eta, nu)
attempt("model.ned_to_body(eta, y)", model.ned_to_body, eta, nu)
attempt("model.coriolis(nu, VehicleParams)", model.coriolis, nu, vp)
attempt("model.coriolis(nu, NamedTuple)", model.coriolis, nu, nt)
attempt("model.damping(nu, NamedTuple)", model.damping, nu, nt)
attempt("model.restoring(eta, NamedTuple)", model.restoring, eta, nt)
attempt("model.tau_5dof(tau)", model.tau_5dof, np.array([1.0, 2.0, 3.0]))
attempt("model.current_body(eta, c)", model.current_body, eta, np.array([0.3, 0.2, 0.0]))
attempt("angles.wrap(a)", angles.wrap, nu)
attempt("controller.sig(x, alpha)", controller.sig, nu[:3], np.array([0.1, 0.12, 0.2]))
attempt("controller.shunting_filter", controller.shunting_filter, nu[:3], eta[:3], np.ones(3), 2*np.ones(3), np.ones(3))
class PNT(NamedTuple):
    vehicle: NT; current_n: np.ndarray; pitch_guard: float
pnt = PNT(nt, np.array([0.3, 0.2, 0.0]), 1.4)
x = np.concatenate([eta * 0.1, nu]); tau = np.array([10.0, 1.0, 2.0])
attempt("plant.derivatives(t, x, tau, NamedTuple)", plant.derivatives, 0.0, x, tau, pnt)
attempt("plant.step(x, tau, t, dt, NT) (closure)", plant.step, x, tau, 0.0, 0.01, pnt)
attempt("observer.eta_error", observer.eta_error, eta, eta * 0.9)
attempt("controller.tracking_errors", controller.tracking_errors, eta, np.r_[eta * 0.9, 1.0, 0.0, 0.01])


# --- part 2: every core function jitted in place, composites tried
def part2() -> None:
    import time
    from typing import NamedTuple

    import numba
    import numpy as np

    from uuv_common import angles, model
    from uuv_controller import controller
    from uuv_observer import observer
    from uuv_plant import plant
    mods = [angles, model, integrators, observer, controller, plant]
    names = {angles: ["wrap"], model: ["body_to_ned", "ned_to_body", "coriolis", "damping", "restoring", "tau_5dof", "current_body", "mass"],
             integrators: ["integrate"], observer: ["eta_error", "injection", "derivatives", "step", "outputs"],
             controller: ["sig", "tracking_errors", "virtual_control", "shunting_filter", "control", "step"],
             plant: ["derivatives", "advance", "step"]}
    jitted = {}
    for m in mods:
        for n in names[m]:
            jitted[(m.__name__, n)] = numba.njit(getattr(m, n))
    for m in mods:  # every module sees the jitted versions of what it imports
        for (mn, n), j in jitted.items():
            if n in vars(m) and (vars(m)[n].__module__ == mn if hasattr(vars(m)[n], "__module__") else False):
                setattr(m, n, j)
    vp = model.VehicleParams(**{k: 100.0 + i for i, k in enumerate(model.COEFFICIENT_NAMES)})
    class NT(NamedTuple):
        m11: float; m22: float; m33: float; m55: float; m66: float; Xu: float; Xuu: float; Mq: float; Mqq: float; Nr: float; Nrr: float; BGzW: float
        mass_diag: np.ndarray; linear_drag: np.ndarray; quadratic_drag: np.ndarray
    nt = NT(vp.m11, vp.m22, vp.m33, vp.m55, vp.m66, vp.Xu, vp.Xuu, vp.Mq, vp.Mqq, vp.Nr, vp.Nrr, vp.BGzW, vp.mass_diag, vp.linear_drag, vp.quadratic_drag)
    class PNT(NamedTuple):
        vehicle: NT; current_n: np.ndarray; pitch_guard: float
    class ONT(NamedTuple):
        vehicle: NT; gamma1: np.ndarray; eps0: np.ndarray; eps1: np.ndarray; T0: np.ndarray
    class CNT(NamedTuple):
        vehicle: NT; kx: float; ktheta: float; kpsi: float; A: np.ndarray; B: np.ndarray; D: np.ndarray; lam: np.ndarray; alpha: np.ndarray; eta_reach: np.ndarray; bound: float
    rng = np.random.default_rng(0)
    x = np.r_[rng.uniform(-0.1, 0.1, 5), rng.uniform(-1, 1, 5)]; tau = np.array([10.0, 1.0, 2.0]); xo = np.r_[x, np.ones(5), np.zeros(5)]
    pp = PNT(nt, np.array([0.3, 0.2, 0.0]), 1.4); op = ONT(nt, np.ones(5), np.ones(5), np.ones(5), np.ones(5))
    cp = CNT(nt, 0.6, 4.9, 3.9, np.ones(3), 2 * np.ones(3), np.ones(3), np.ones(3), np.array([0.1, 0.12, 0.2]), np.ones(3), 0.2)
    def attempt(label, fn, *a):
        try:
            fn(*a); t = time.perf_counter()
            for _ in range(5000): fn(*a)
            print(f"OK   {label:40s} {(time.perf_counter() - t) / 5000 * 1e6:7.2f} us per call")
        except Exception as e:
            lines = [l.strip() for l in str(e).splitlines() if l.strip()]
            print(f"FAIL {label:40s} {type(e).__name__}: {' | '.join(lines[:4])[:300]}")
    attempt("plant.derivatives (NamedTuple params)", jitted[("uuv_plant.plant", "derivatives")], 0.0, x, tau, pp)
    attempt("observer.derivatives", jitted[("uuv_observer.observer", "derivatives")], 0.0, xo, x[:5], tau, op)
    attempt("plant.advance (lambda closure -> integrate)", jitted[("uuv_plant.plant", "advance")], x, tau, 0.0, 0.01, pp, "rk4", 1)
    attempt("controller.virtual_control", jitted[("uuv_controller.controller", "virtual_control")], x[:5], np.r_[x[:5], 1.0, 0.0, 0.01], cp)
    attempt("controller.control (returns a dataclass)", jitted[("uuv_controller.controller", "control")], np.zeros(6), x[:5], x[5:], x[5:], np.r_[x[:5], 1.0, 0.0, 0.01], cp)


part2()
