"""Exact eigen-analysis of the actuator-platform co-simulation joint with zero-order-hold exchange.

Each subsystem is discretized exactly (ZOH) at the exchange step; the coupled one-step map is built
for the Jacobi scheme (both read the outputs of the previous step), for Gauss-Seidel with the
platform first (the actuator reads the platform's new velocity), and for Jacobi with extrapolated
inputs (``extrapolate_inputs`` of the FMUs: each holds its input at u_k + (u_k - u_k-1) / 2, its
linear extrapolation to the middle of the step; the map then carries the previous inputs as states).
Its eigenvalues ``z`` map to ``s = log(z) / h``, from which the oil-column frequency and damping
follow.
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
    scheme : {"jacobi", "gauss-seidel", "jacobi-extrapolated"}
        Gauss-Seidel steps the platform first; "jacobi-extrapolated" has both FMUs hold their input
        at its extrapolation to the middle of the step (the state then ends with the previous Fa
        and va).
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
    if scheme == "jacobi-extrapolated":
        # x = [actuator, platform, Fa_k-1, va_k-1]; held inputs 1.5 u_k - 0.5 u_k-1
        N = na + npl + 2
        M = np.zeros((N, N))
        M[:na, :na] = Pa
        M[:na, na:na + npl] = 1.5 * Gva @ Cv
        M[:na, N - 1:] = -0.5 * Gva
        M[na:na + npl, :na] = 1.5 * Gp @ Ca
        M[na:na + npl, na:na + npl] = Pp
        M[na:na + npl, N - 2:N - 1] = -0.5 * Gp
        M[N - 2:N - 1, :na] = Ca
        M[N - 1:, na:na + npl] = Cv
        return M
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
    z = z[np.abs(z) > 1e-12]  # the extrapolated map's structural zero eigenvalues have no s
    s = np.log(z.astype(complex)) / h
    return oil_column_mode(s)
