"""Discrete LTI blocks discretized at the control rate.

The conversions an FMU makes while initializing (:func:`tf2ss`, :func:`cont2discrete`,
:func:`bilinear`, :func:`bessel_delay`) are scipy.signal's own algorithms, written here on numpy and
scipy.linalg: importing scipy.signal costs an FMU 0.8-1.3 s (with scipy 1.17 it imports scipy.stats,
interpolate, optimize and spatial), more than the whole initialization of a controller. The
functions give scipy.signal's results bit for bit (Bessel's to rounding: closed-form coefficients
where scipy finds the poles numerically); ``tests/unit/test_control.py`` holds them to scipy's.
"""
import math

import numpy as np

from ..errors import ConfigurationError
from ..models.jit import compiled, kernel


def _lti_example():
    return np.eye(2), np.ones(2), np.ones(2), 0.0, np.zeros(2), np.zeros(2), 0.0


@kernel(example=_lti_example)
def lti_step(A, B, C, D, x, xn, u):
    """One sample of x+ = A x + B u, y = C x + D u: returns y, the new state in ``x`` (``xn`` scratch)."""
    n = x.size
    acc = 0.0
    for i in range(n):
        acc += C[i] * x[i]
    y = acc + D * u
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += A[i, j] * x[j]
        xn[i] = s + B[i] * u
    for i in range(n):
        x[i] = xn[i]
    return y


# no example: ATTC's step kernel, the one caller, compiles it (a 6-DOF run does not pay for it)
@kernel()
def kalman_correct(C, M, xp, xk, y):
    """Measurement update of a steady-state Kalman filter: xk = xp + M (y - C xp); returns C xk."""
    n = xp.size
    acc = 0.0
    for i in range(n):
        acc += C[i] * xp[i]
    innov = y - acc
    for i in range(n):
        xk[i] = xp[i] + M[i] * innov
    est = 0.0
    for i in range(n):
        est += C[i] * xk[i]
    return est


def _biquad_example():
    return np.ones(6), np.ones(6), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)


@kernel(example=_biquad_example)
def biquad_step(b, a, s1, s2, x, y):
    """One sample of a bank of transposed direct form II biquads: outputs into ``y``, states updated;
    ``b`` and ``a`` are the (channels x 3) coefficients flat, row by row (a kernel's array views them
    so without a reshape, which numba compiles apart)."""
    for i in range(x.size):
        yi = b[3 * i] * x[i] + s1[i]
        s1[i] = b[3 * i + 1] * x[i] - a[3 * i + 1] * yi + s2[i]
        s2[i] = b[3 * i + 2] * x[i] - a[3 * i + 2] * yi
        y[i] = yi


@kernel()
def biquad_prime(b, a, s1, s2, x):
    """The states of a bank of transposed direct form II biquads (``b``, ``a`` as for
    :func:`biquad_step`) at the steady state for the constant inputs ``x``: no start-up transient."""
    for i in range(x.size):
        j = 3 * i
        y = (b[j] + b[j + 1] + b[j + 2]) / (a[j] + a[j + 1] + a[j + 2]) * x[i]
        s2[i] = b[j + 2] * x[i] - a[j + 2] * y
        s1[i] = b[j + 1] * x[i] - a[j + 1] * y + s2[i]


def normalize(num, den):
    """``num / den`` with the denominator monic and the numerator's leading zeros (``<= 1e-14``) cut,
    as ``scipy.signal.normalize`` does for one channel.

    Parameters
    ----------
    num, den : array_like
        Coefficients, descending powers.

    Returns
    -------
    num, den : ndarray
    """
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if den.size == 0:
        raise ConfigurationError("transfer function: the denominator must have a non-zero coefficient")
    num = np.atleast_1d(np.asarray(num, float))
    num, den = num / den[0], den / den[0]
    lead = 0
    while lead < num.size - 1 and abs(num[lead]) <= 1e-14:
        lead += 1
    return num[lead:], den


def tf2ss(num, den):
    """Controllable canonical realization of a proper SISO ``num / den`` (``scipy.signal.tf2ss``).

    Parameters
    ----------
    num, den : array_like
        Coefficients, descending powers of s.

    Returns
    -------
    A, B, C, D : ndarray
        (n, n), (n, 1), (1, n) and (1, 1).
    """
    num, den = normalize(num, den)
    M, K = num.size, den.size
    if M > K:
        raise ConfigurationError("transfer function is improper (numerator longer than denominator)")
    num = np.hstack((np.zeros(K - M), num))[None, :]
    D = np.atleast_2d(num[:, 0])
    if K == 1:
        return np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), D.reshape(1, 1)
    A = np.r_[-np.array([den[1:]]), np.eye(K - 2, K - 1)]
    B = np.eye(K - 1, 1)
    C = num[:, 1:] - np.outer(num[:, 0], den[1:])
    return A, B, C, D.reshape(1, 1)


def cont2discrete(A, B, C, D, dt, method="zoh"):
    """A continuous state-space system sampled at ``dt`` [s] (``scipy.signal.cont2discrete``).

    Parameters
    ----------
    A, B, C, D : ndarray
        2-D matrices.
    dt : float
        Sample time [s].
    method : str
        "zoh" (zero-order hold: ``expm`` of the augmented matrix) or "bilinear" (Tustin).

    Returns
    -------
    Ad, Bd, Cd, Dd : ndarray
    """
    from scipy import linalg  # scipy.linalg only: see the module docstring
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C, D))
    if method in ("bilinear", "tustin"):
        alpha = 0.5
        ima = np.eye(A.shape[0]) - alpha * dt * A
        Ad = linalg.solve(ima, np.eye(A.shape[0]) + (1.0 - alpha) * dt * A)
        Bd = linalg.solve(ima, dt * B)
        Cd = linalg.solve(ima.transpose(), C.transpose()).transpose()
        return Ad, Bd, Cd, D + alpha * np.dot(C, Bd)
    if method == "zoh":
        em = np.vstack((np.hstack((A, B)), np.hstack((np.zeros((B.shape[1], A.shape[0])),
                                                      np.zeros((B.shape[1], B.shape[1]))))))
        ms = linalg.expm(dt * em)[:A.shape[0], :]
        return ms[:, 0:A.shape[1]], ms[:, A.shape[1]:], C, D
    raise ConfigurationError(f"unknown discretization method {method!r} (zoh or bilinear)")


def bilinear(b, a, fs):
    """Tustin transform of ``b(s) / a(s)`` at the sample rate ``fs`` [Hz] (``scipy.signal.bilinear``).

    Parameters
    ----------
    b, a : array_like
        Coefficients, descending powers of s.
    fs : float
        Sample rate [Hz].

    Returns
    -------
    bz, az : ndarray
        Coefficients in descending powers of z, ``az[0] = 1``.
    """
    b, a = (np.trim_zeros(np.atleast_1d(np.asarray(c, float)), "f") for c in (b, a))
    # the factor 2 fs split between (z + 1) and (z - 1), against overflow at high orders (as scipy)
    fac = np.sqrt(fs * 2)
    zp1 = np.polynomial.Polynomial((+1, 1)) / fac
    zm1 = np.polynomial.Polynomial((-1, 1)) * fac
    N = max(len(a), len(b)) - 1
    num = sum(b_ * zp1 ** (N - q) * zm1 ** q for q, b_ in enumerate(b[::-1]))
    den = sum(a_ * zp1 ** (N - p) * zm1 ** p for p, a_ in enumerate(a[::-1]))
    return normalize(num.coef[::-1].copy(), den.coef[::-1].copy())


def bessel_delay(order, wn):
    """Analog Bessel low-pass of DC group delay ``1 / wn`` [s] (``scipy.signal.bessel(order, wn,
    analog=True, norm="delay")``): ``theta(0) / theta(s / wn)``, ``theta`` the reverse Bessel
    polynomial, whose coefficients are ``(2n - k)! / (2^(n - k) k! (n - k)!)``.

    Parameters
    ----------
    order : int
        Filter order n >= 1.
    wn : float
        [rad/s].

    Returns
    -------
    b, a : ndarray
        Descending powers of s, ``a[0] = 1``.
    """
    n = int(order)
    theta = [math.factorial(2 * n - k) / (2 ** (n - k) * math.factorial(k) * math.factorial(n - k))
             for k in range(n + 1)]  # ascending powers; theta[n] = 1
    a = np.array([theta[k] * wn ** (n - k) for k in range(n, -1, -1)])
    return np.array([a[-1]]), a


class DiscreteLTI:
    """SISO discrete state-space block ``x+ = A x + B u, y = C x + D u``.

    Parameters
    ----------
    num, den : sequence of float
        Continuous-time transfer function coefficients, descending powers of s.
    dt : float
        Sample time [s].
    method : str
        "bilinear" (Tustin) or "zoh" (:func:`cont2discrete`).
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
        # (a shorter numerator is padded by tf2ss itself)
        A, B, C, D = tf2ss(num * powers[-num.size:] / den[0] / powers[0], den * powers / den[0] / powers[0])
        Ad, Bd, Cd, Dd = cont2discrete(A * w0, B * w0, C, D, dt, method=method)
        self.A = np.asarray(Ad)
        self.B = np.asarray(Bd).ravel()
        self.C = np.asarray(Cd).ravel()
        self.D = float(np.asarray(Dd).ravel()[0]) if np.size(Dd) else 0.0
        self.n = self.A.shape[0]
        self.A = np.ascontiguousarray(self.A, float)
        self.B = np.ascontiguousarray(self.B, float)
        self.C = np.ascontiguousarray(self.C, float)
        self._xn = np.zeros(self.n)
        self._step = compiled(lti_step)
        rho = np.max(np.abs(np.linalg.eigvals(self.A))) if self.n else 0.0
        if rho > 1.0 + 1e-9 or (rho >= 1.0 and not marginal):
            raise ConfigurationError(f"{name}: the filter is unstable (pole {'outside' if rho > 1 else 'on'} "
                                     "the unit circle)")
        self.x = np.zeros(self.n)

    def reset(self, u0=0.0):
        """Set the state to the steady state for a constant input ``u0``."""
        if self.n:
            self.x[:] = 0.0 if u0 == 0 else np.linalg.solve(np.eye(self.n) - self.A, self.B * u0)

    def place(self, io, off):
        """Keep the block's matrices and state in the array ``io`` from ``off`` on, as :func:`lti_at`
        reads them (the block's arrays become views of it).

        Returns
        -------
        int
            The next free slot.
        """
        n = self.n
        io[off], io[off + 1] = float(n), self.D
        a = off + 2
        views = []
        for shape, value in (((n, n), self.A), ((n,), self.B), ((n,), self.C), ((n,), self.x),
                             ((n,), self._xn if n else np.zeros(0))):
            size = int(np.prod(shape))
            v = io[a:a + size].reshape(shape)
            v[...] = value
            views.append(v)
            a += size
        self.A, self.B, self.C, self.x, self._xn = views
        return a

    def step(self, u):
        """Output for input ``u`` at this sample, then advance the state."""
        if self.n == 0:
            return self.D * u
        return self._step(self.A, self.B, self.C, self.D, self.x, self._xn, float(u))

    def dc_gain(self):
        if self.n == 0:
            return self.D
        return float(self.C @ np.linalg.solve(np.eye(self.n) - self.A, self.B) + self.D)

    def get_state(self):
        return self.x.tolist()

    def set_state(self, s):
        self.x[:] = np.array(s, float).reshape(self.n)


def lti_size(n):
    """Slots of a block of order ``n`` in an array (:meth:`DiscreteLTI.place`)."""
    return 2 + n * n + 4 * n


@kernel()
def lti_at(io, off, u):
    """One sample of the block kept in ``io`` from ``off`` (:meth:`DiscreteLTI.place`): its output for
    the input ``u``, its state advanced (:func:`lti_step`)."""
    n = int(io[off])
    D = io[off + 1]
    if n == 0:
        return D * u
    a = off + 2
    A = io[a:a + n * n].reshape((n, n))
    a += n * n
    return lti_step(A, io[a:a + n], io[a + n:a + 2 * n], D, io[a + 2 * n:a + 3 * n], io[a + 3 * n:a + 4 * n], u)


#: where a sampled controller kept in an array has its made flag (1.0 once made for a period), its
#: sample period Ts (0: every step) and the period it was made for (shakefmu.control.attc's layout)
SAMPLED_MADE, SAMPLED_TS, SAMPLED_DT = 0, 1, 2


@kernel()
def sample_due(t, h, Ts, dt):
    """Whether a sampled controller made for the period ``dt`` [s] samples in the step from ``t`` of
    ``h`` [s]: 1 yes, 0 no (``Ts`` > 0: not a multiple of Ts, the time rounded to the nanosecond),
    -1 the step is not the rate it runs at (``Ts`` = 0: an error)."""
    if Ts > 0.0:
        k = t / Ts
        return 1 if abs(k - round(k)) <= 1e-6 else 0
    if abs(h - dt) > 1e-9 * dt:  # hosts that count time in ns round the step
        return -1
    return 1


def _matched(num, den, dt, name):
    """Pole-zero matched discretization of num/den (descending powers of s), DC gain kept; zeros at
    infinity go to z = -1."""
    if num.size == 0 or num[-1] == 0.0 or den[-1] == 0.0:
        raise ConfigurationError(f"{name}: a matched discretization needs a finite, non-zero DC gain")
    zd = np.exp(np.roots(num) * dt)
    pd = np.exp(np.roots(den) * dt)
    zd = np.concatenate([zd, -np.ones(pd.size - zd.size)])
    bd = np.real(np.poly(zd))
    ad = np.real(np.poly(pd))
    bd = bd * (num[-1] / den[-1]) * np.sum(ad) / np.sum(bd)
    return np.concatenate([np.zeros(ad.size - bd.size), bd]), ad


class BiquadBank:
    """Parallel bank of SISO continuous filters of order <= 2, Tustin-discretized and stepped together.

    One channel per actuator or per mode: a vectorized transposed direct form II, so a control
    sample costs a few array operations however many channels there are.

    Parameters
    ----------
    nums, dens : sequence of sequences of float
        Per channel, continuous-time coefficients in descending powers of s (proper, order <= 2).
    dt : float
        Sample time [s].
    name : str
        For messages.
    matched : bool
        Discretize by pole-zero matching (z = exp(s dt), DC gain kept) instead of Tustin. The sampled
        poles of a plant under zero-order hold are exactly exp(p dt), so a matched inverse cancels them
        exactly, where Tustin leaves an error that grows with p dt.
    """

    def __init__(self, nums, dens, dt, name="filter bank", matched=False):
        if dt <= 0:
            raise ConfigurationError(f"{name}: sample time must be > 0, got {dt}")
        b, a = [], []
        done = {}  # channels alike (a bank per actuator often is) are discretized once
        for num, den in zip(nums, dens):
            num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
            den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
            key = (tuple(num.tolist()), tuple(den.tolist()))
            if key not in done:
                done[key] = self._discretize(num, den, dt, name, matched)
            bd, ad = done[key]
            b.append(bd)
            a.append(ad)
        self.b = np.array(b)
        self.a = np.array(a)
        self.s1 = np.zeros(len(b))
        self.s2 = np.zeros(len(b))
        self._step = compiled(biquad_step)

    def step(self, x):
        """Outputs for the inputs ``x`` (one per channel) at this sample, then advance."""
        if not (type(x) is np.ndarray and x.dtype == np.float64 and x.shape == self.s1.shape
                and x.flags.c_contiguous):
            x = np.ascontiguousarray(np.broadcast_to(np.asarray(x, float), self.s1.shape))
        y = np.empty(x.size)
        self._step(self.b.reshape(-1), self.a.reshape(-1), self.s1, self.s2, x, y)
        return y

    @staticmethod
    def _discretize(num, den, dt, name, matched):
        """One channel's (b, a), three coefficients each, a[0] = 1."""
        if den.size == 0 or den.size > 3 or num.size > den.size:
            raise ConfigurationError(f"{name}: each channel must be a proper filter of order <= 2")
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise ConfigurationError(f"{name}: filter coefficients must be finite")
        if matched:
            bd, ad = _matched(num, den, dt, name)
        else:
            bd, ad = bilinear(num if num.size else [0.0], den, fs=1.0 / dt)
        if np.max(np.abs(np.roots(ad)), initial=0.0) >= 1.0:
            raise ConfigurationError(f"{name}: a channel is unstable")
        # the transform gives b and a of equal length (order + 1): pad to b0 + b1 z^-1 + b2 z^-2
        bd = np.concatenate([bd, np.zeros(3 - bd.size)])
        ad = np.concatenate([ad, np.zeros(3 - ad.size)])
        return bd / ad[0], ad / ad[0]

    def place(self, io, off):
        """Keep the bank in a float64 array: b (n x 3), a (n x 3), s1 (n) and s2 (n) from ``off`` on,
        which become views of it (a compiled kernel steps it there).

        Parameters
        ----------
        io : numpy.ndarray
            The array (a controller's), with ``8 n`` free slots from ``off``.
        off : int
            The first slot.

        Returns
        -------
        int
            The slot after the bank.
        """
        n = self.s1.size
        views = (io[off:off + 3 * n].reshape(n, 3), io[off + 3 * n:off + 6 * n].reshape(n, 3),
                 io[off + 6 * n:off + 7 * n], io[off + 7 * n:off + 8 * n])
        for v, x in zip(views, (self.b, self.a, self.s1, self.s2)):
            v[...] = x
        self.b, self.a, self.s1, self.s2 = views
        return off + 8 * n

    def prime(self, x):
        """Set the state to the steady state for the constant inputs ``x`` (no start-up transient)."""
        x = np.ascontiguousarray(np.broadcast_to(np.asarray(x, float), self.s1.shape))
        compiled(biquad_prime)(self.b.reshape(-1), self.a.reshape(-1), self.s1, self.s2, x)

    def freqresp(self, f, dt):
        """Discrete frequency responses (channels x frequencies) at ``f`` [Hz]."""
        z = np.exp(-2j * np.pi * np.asarray(f, float) * dt)
        num = self.b[:, :1] + self.b[:, 1:2] * z + self.b[:, 2:3] * z * z
        den = self.a[:, :1] + self.a[:, 1:2] * z + self.a[:, 2:3] * z * z
        return num / den

    def get_state(self):
        return [self.s1.tolist(), self.s2.tolist()]

    def set_state(self, s):
        self.s1[:] = np.array(s[0], float)
        self.s2[:] = np.array(s[1], float)
