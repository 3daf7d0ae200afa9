"""Exact eigen-analysis of the actuator-platform co-simulation joint with zero-order-hold exchange.

Each subsystem is discretized exactly (ZOH) at the exchange step; the coupled one-step map is built
for the Jacobi scheme (both read the outputs of the previous step) and for Gauss-Seidel with the
platform first (the actuator reads the platform's new velocity). Its eigenvalues ``z`` map to
``s = log(z) / h``, from which the oil-column frequency and damping follow.
"""

import numpy as np
from scipy.linalg import expm

from .analytic import actuator_ss, platform_ss, oil_column_mode


def _zoh(A, B, h):
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


def coupled_map(act, plat, h, scheme):
    """One-step state-transition matrix of the coupled pair (u = 0).

    Parameters
    ----------
    act, plat : ActuatorParams, UniaxialParams
    h : float
        Exchange step [s].
    scheme : {"jacobi", "gauss-seidel"}
        Gauss-Seidel steps the platform first.
    """
    a = actuator_ss(act)
    p = platform_ss(plat)
    Pa, Ga = _zoh(np.asarray(a.A), np.asarray(a.B), h)
    Pp, Gp = _zoh(np.asarray(p.A), np.asarray(p.B), h)
    Ca = np.asarray(a.C)            # Fa
    Cv = np.asarray(p.C)[1:2, :]   # va
    Gva = Ga[:, 1:2]
    na, npl = Pa.shape[0], Pp.shape[0]
    M = np.zeros((na + npl, na + npl))
    if scheme == "jacobi":
        M[:na, :na] = Pa
        M[:na, na:] = Gva @ Cv
        M[na:, :na] = Gp @ Ca
        M[na:, na:] = Pp
    elif scheme == "gauss-seidel":
        M[na:, :na] = Gp @ Ca
        M[na:, na:] = Pp
        M[:na, :na] = Pa + Gva @ Cv @ Gp @ Ca
        M[:na, na:] = Gva @ Cv @ Pp
    else:
        raise ValueError(f"unknown scheme {scheme!r}")
    return M


def coupled_oil_column(act, plat, h, scheme):
    """Oil-column frequency [Hz] and damping ratio of the co-simulated pair."""
    z = np.linalg.eigvals(coupled_map(act, plat, h, scheme))
    s = np.log(z.astype(complex)) / h
    return oil_column_mode(s)
