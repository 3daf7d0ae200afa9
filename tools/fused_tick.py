"""What a fused in-process tick would cost: the uniaxial plant joint (platform, then actuator, at
0.25 ms, a 2 Hz valve command) stepped by the shipped kernels from a Python loop over the models and
from one compiled loop. ``python tools/fused_tick.py`` prints both per step and checks they agree.

The master with the adapters takes about 40 us a step for the whole uniaxial system in-process; the
two components of the plant joint take 2.5 us of it from Python and 0.3 us in one compiled loop.
"""
import time
import numpy as np
import numba
from shakefmu.models.hydraulics import HydraulicActuator, actuator_rk4
from shakefmu.models.uniaxial import UniaxialPlatform, uniaxial_rk4
from shakefmu.models.jit import compiled

a, p = HydraulicActuator(), UniaxialPlatform()
ka, kp = a._k, p._k
rk_a, rk_p = compiled(actuator_rk4), compiled(uniaxial_rk4)
N = 40000
u = 2.0 * np.sin(np.arange(N) * 2.5e-4 * 2 * np.pi * 2.0)

@numba.njit
def fused(u, ka, kp, out):
    xv = xvd = 0.0; p1 = p2 = 0.5 * (ka[5] + ka[6])
    xt = vt = xb = vb = 0.0
    A = ka[8]
    for i in range(u.size):
        Fa = A * (p1 - p2)
        xt, vt, xb, vb = rk_p(2.5e-4, 3, xt, vt, xb, vb, Fa, 0.0, kp)
        xv, xvd, p1, p2, cav = rk_a(2.5e-4, 3, u[i], xt - xb, vt - vb, xv, xvd, p1, p2, ka)
        out[i] = xt
    return out

out = np.zeros(N)
fused(u[:10], ka, kp, out)
t0 = time.perf_counter(); fused(u, ka, kp, out); tf = time.perf_counter() - t0
t0 = time.perf_counter()
for i in range(N):
    p.step(2.5e-4, a.force)
    a.step(2.5e-4, u[i], p.xa, p.va)
tp = time.perf_counter() - t0
print(f"plant joint, per 0.25 ms step: one compiled loop {1e6 * tf / N:.2f} us, Python loop over the models {1e6 * tp / N:.2f} us; same result {out[-1] == p.xt}")
