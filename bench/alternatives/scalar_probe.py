"""Route not taken, measured: how fast is a pure-scalar (``math`` on floats) plant step in CPython?

An experiment only: it re-types the plant's eq. (51) in scalar form to time it, which is exactly the
second implementation the design rules out; nothing imports it. ``python bench/alternatives/scalar_probe.py``.
Findings: docs/performance.md.
"""
import math
import time

m = dict(m11=215., m22=265., m33=265., m55=80., m66=80., Xu=70., Yv=100., Zw=100., Mq=50., Nr=50., Xuu=100., Yvv=200., Zww=200., Mqq=100., Nrr=100., BGzW=36.3)
cx, cy = 0.375, 0.65
def f(x, tau):
    X, Y, Z, th, ps, u, v, w, q, r = x
    ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    uc = cp*ct*cx + sp*ct*cy; vc = -sp*cx + cp*cy; wc = cp*st*cx + sp*st*cy
    ur, vr, wr = u-uc, v-vc, w-wc
    return (cp*ct*u - sp*v + cp*st*w, sp*ct*u + cp*v + sp*st*w, -st*u + ct*w, q, r/ct,
            (-(m['m33']*wr*q - m['m22']*vr*r) - (m['Xu'] + m['Xuu']*abs(ur))*ur + tau[0]) / m['m11'],
            (-(m['m11']*ur*r) - (m['Yv'] + m['Yvv']*abs(vr))*vr) / m['m22'],
            (m['m11']*ur*q - (m['Zw'] + m['Zww']*abs(wr))*wr) / m['m33'],
            (-((m['m11']-m['m33'])*ur*wr) - (m['Mq'] + m['Mqq']*abs(q))*q - m['BGzW']*st + tau[1]) / m['m55'],
            (-((m['m22']-m['m11'])*ur*vr) - (m['Nr'] + m['Nrr']*abs(r))*r + tau[2]) / m['m66'])
def rk4(x, tau, h):
    k1 = f(x, tau); k2 = f([a + 0.5*h*b for a, b in zip(x, k1)], tau); k3 = f([a + 0.5*h*b for a, b in zip(x, k2)], tau)
    k4 = f([a + h*b for a, b in zip(x, k3)], tau)
    return [a + h/6*(b + 2*c + 2*d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
x = [0.0, 100.0, 11.6, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0]; tau = (10.0, 0.1, 0.2)
n = 20000; t = time.perf_counter()
for _ in range(n): x = rk4(x, tau, 0.01)
print(f"scalar CPython plant RK4 step: {(time.perf_counter()-t)/n*1e6:.1f} us")
