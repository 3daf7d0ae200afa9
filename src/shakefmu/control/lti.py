"""Discrete LTI blocks discretized with scipy at the control rate."""
import numpy as np
from scipy import signal

from ..errors import ConfigurationError


class DiscreteLTI:
    """SISO discrete state-space block ``x+ = A x + B u, y = C x + D u``.

    Parameters
    ----------
    num, den : sequence of float
        Continuous-time transfer function coefficients, descending powers of s.
    dt : float
        Sample time [s].
    method : str
        scipy ``cont2discrete`` method ("bilinear" = Tustin, "zoh", ...).
    name : str
        For messages.
    marginal : bool
        Accept poles on the unit circle (a plant model with an integrator, for a Kalman filter).
    """

    def __init__(self, num, den, dt, method="bilinear", name="filter", marginal=False):
        num = np.atleast_1d(np.asarray(num, float))
        den = np.atleast_1d(np.asarray(den, float))
        num = np.trim_zeros(num, "f") if np.any(num) else np.array([0.0])
        den = np.trim_zeros(den, "f")
        if den.size == 0 or not np.all(np.isfinite(den)) or not np.all(np.isfinite(num)):
            raise ConfigurationError(f"{name}: transfer function coefficients must be finite and the "
                                     "denominator non-zero")
        if num.size > den.size:
            raise ConfigurationError(f"{name}: transfer function is improper "
                                     f"(numerator degree {num.size - 1} > denominator degree {den.size - 1})")
        if dt <= 0:
            raise ConfigurationError(f"{name}: sample time must be > 0, got {dt}")
        if den.size == 1:  # a static gain
            self.A, self.B, self.C = np.zeros((0, 0)), np.zeros(0), np.zeros(0)
            self.D, self.n = float(num[-1] / den[0]), 0
            self.x = np.zeros(0)
            return
        # scale s = w0 p so the coefficients are O(1): tf2ss of raw high-order coefficients (1e17)
        # is badly conditioned; the realization in p, times w0, is the same system
        n = den.size - 1
        nz = np.flatnonzero(den)[-1]  # roots at s = 0 do not set the scale
        w0 = abs(den[nz] / den[0]) ** (1.0 / nz) if nz > 0 else 1.0
        powers = w0 ** np.arange(n, -1, -1.0)
        # (a shorter numerator is padded by tf2ss itself; padding here would trip scipy's
        # leading-zero warning)
        A, B, C, D = signal.tf2ss(num * powers[-num.size:] / den[0] / powers[0], den * powers / den[0] / powers[0])
        Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A * w0, B * w0, C, D), dt, method=method)
        self.A = np.asarray(Ad)
        self.B = np.asarray(Bd).ravel()
        self.C = np.asarray(Cd).ravel()
        self.D = float(np.asarray(Dd).ravel()[0]) if np.size(Dd) else 0.0
        self.n = self.A.shape[0]
        rho = np.max(np.abs(np.linalg.eigvals(self.A))) if self.n else 0.0
        if rho > 1.0 + 1e-9 or (rho >= 1.0 and not marginal):
            raise ConfigurationError(f"{name}: the filter is unstable (pole {'outside' if rho > 1 else 'on'} "
                                     "the unit circle)")
        self.x = np.zeros(self.n)

    def reset(self, u0=0.0):
        """Set the state to the steady state for a constant input ``u0``."""
        if self.n:
            self.x = np.zeros(self.n) if u0 == 0 else np.linalg.solve(np.eye(self.n) - self.A, self.B * u0)

    def step(self, u):
        """Output for input ``u`` at this sample, then advance the state."""
        if self.n == 0:
            return self.D * u
        x = self.x
        y = float(self.C @ x) + self.D * u
        self.x = self.A @ x + self.B * u
        return y

    def dc_gain(self):
        if self.n == 0:
            return self.D
        return float(self.C @ np.linalg.solve(np.eye(self.n) - self.A, self.B) + self.D)

    def get_state(self):
        return self.x.tolist()

    def set_state(self, s):
        self.x = np.asarray(s, float).reshape(self.n).copy()
