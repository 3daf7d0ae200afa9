r"""ATTC: acceleration trajectory tracking control (Nakata 2010, section 3.2), sampled.

Blocks (continuous designs, discretized here at the control rate):

* feed-forward, eq. (15): :math:`u_{ff} = G_{lf}\,\bar H_{a_t u}^{-1}\,\tilde a_t`. The table
  acceleration model has a zero at :math:`s = 0` (eq. 13), so :math:`\bar H_{a_t u}^{-1}` holds an
  integrator; it is applied to the reference *velocity* instead,
  :math:`u_{ff} = G_{lf}\,[s\,\bar H_{a_t u}^{-1}]\,\tilde v_t`, with :math:`\tilde v_t` from the
  drift-free reference triple, so no numerical integrator can wander;
* system-dynamics command shaping, eq. (16): the reference actuator displacement is the model's
  response to the feed-forward command, :math:`\tilde x_a = \bar H_{x_a u}\,u_{ff}
  = G_{lf}\,[s^2 \bar H_{x_a u} \bar H_{a_t u}^{-1}]\,\tilde d_t` (the form behind eq. 21), again
  from the reference displacement rather than a double integral;
* intentional delay, eq. (17): :math:`\hat x_a = G_t \tilde x_a`, :math:`G_t = (1-\tau s)/(1+\tau s)`;
* Kalman filter, eq. (18): steady-state filter on the ZOH-sampled :math:`\bar H_{x_a u}` with input
  noise variance ``q_kf`` [V²] and measurement noise variance ``r_kf`` [m²]; the *current*
  estimate :math:`\bar x_a[k|k]` is fed back (no filter delay);
* PD displacement feedback, eq. (19): :math:`u_{fb} = (K_p + K_d s)(\hat x_a - \bar x_a)`
  (derivative low-passed at ``fd``);
* eq. (20): :math:`u = u_{ff} + u_{fb}`, limited to ±``u_max``; optionally linearized for the load
  pressure first (:mod:`shakefmu.control.valve`, ``dp_comp``) -- the Kalman filter then sees the
  linear command its model describes.

:math:`G_{lf}` is a Bessel low-pass normalized for a group delay of :math:`1/(2\pi f_{lf})`: in the
band it is nearly a pure delay, which a reference known in advance (the GroundMotion ``preview``)
takes back exactly.
"""
import math

import numpy as np

from ..errors import ConfigurationError
from ..models.checks import finite, nonnegative, positive
from ..models.jit import compiled
from .lti import DiscreteLTI, bessel_delay, kalman_correct, lti_step


def _poly(owner, name, coeffs):
    c = np.trim_zeros(np.asarray([finite(owner, name, v) for v in coeffs], float), "f")
    if c.size == 0:
        raise ConfigurationError(f"{owner}: {name} is all zeros")
    return c


def _strip_origin_root(owner, name, c, what):
    """``c(s) = s q(s)`` -> ``q``; refuse a polynomial without the structural root at s = 0."""
    if c.size < 2 or abs(c[-1]) > 1e-9 * np.max(np.abs(c)):
        raise ConfigurationError(f"{owner}: {name} must have a root at s = 0 ({what}); its last coefficient "
                                 f"is {c[-1]:.6g}")
    return c[:-1]


def bessel_lowpass(order, f_c):
    """Analog Bessel low-pass with DC group delay ``1/(2 pi f_c)`` [s]; returns (b, a)."""
    return bessel_delay(int(order), 2 * math.pi * f_c)


def _same_poly(p, q):
    return p.size == q.size and np.allclose(p / p[0], q / q[0], rtol=1e-10, atol=0.0)


class ATTC:
    """Sampled ATTC controller.

    Parameters
    ----------
    dt : float
        Control period [s].
    at_num, at_den : sequence of float
        Identified :math:`\\bar H_{a_t u}` [m/s²/V], descending powers of s; the numerator has its
        root at s = 0 (eq. 13).
    xa_num, xa_den : sequence of float
        Identified :math:`\\bar H_{x_a u}` [m/V]; the denominator has its root at s = 0 (eq. 12).
    lf_order : int
        Order of the Bessel low-pass :math:`G_{lf}` (at least the relative degree of the inverse).
    f_lf : float
        Low-pass delay frequency [Hz]: DC group delay :math:`1/(2\\pi f_{lf})`.
    tau : float
        Intentional delay constant of eq. (17) [s] (0 = none).
    kp : float  [V/m]
    kd : float  [V.s/m]
    fd : float  derivative low-pass corner [Hz]
    q_kf : float  Kalman input-noise variance [V²]
    r_kf : float  Kalman displacement-noise variance [m²]
    u_max : float  command limit [V]
    dp_comp : DeltaPCompensation or None
        Load-pressure compensation of the valve command.
    """

    def __init__(self, dt, at_num, at_den, xa_num, xa_den, lf_order=3, f_lf=100.0, tau=0.0, kp=0.0,
                 kd=0.0, fd=50.0, q_kf=1e-4, r_kf=4e-12, u_max=10.0, dp_comp=None):
        o = "ATTC"
        self.dt = positive(o, "step size", dt)
        self.tau = nonnegative(o, "tau", tau, "s")
        self.kp = nonnegative(o, "kp", kp, "V/m")
        self.kd = nonnegative(o, "kd", kd, "V.s/m")
        self.fd = positive(o, "fd", fd, "Hz")
        self.f_lf = positive(o, "f_lf", f_lf, "Hz")
        self.q_kf = positive(o, "q_kf", q_kf, "V2")
        self.r_kf = positive(o, "r_kf", r_kf, "m2")
        self.u_max = positive(o, "u_max", u_max, "V")
        self.dp_comp = dp_comp
        if int(lf_order) != lf_order or not 1 <= int(lf_order) <= 8:
            raise ConfigurationError(f"{o}: lf_order must be an integer 1..8, got {lf_order}")
        self.lf_order = int(lf_order)
        an = _poly(o, "at_num", at_num)
        ad = _poly(o, "at_den", at_den)
        xn = _poly(o, "xa_num", xa_num)
        xd = _poly(o, "xa_den", xa_den)
        na = _strip_origin_root(o, "at_num", an, "the table acceleration model of eq. 13")
        dx = _strip_origin_root(o, "xa_den", xd, "the actuator displacement model of eq. 12")
        if xn.size > xd.size or an.size > ad.size:
            raise ConfigurationError(f"{o}: the identified models must be proper")
        zeros = np.roots(na) if na.size > 1 else np.zeros(0)
        if np.any(zeros.real >= 0):
            z = zeros[np.argmax(zeros.real)]
            raise ConfigurationError(f"{o}: the table acceleration model has a zero at s = {z:.4g} "
                                     "(non-minimum phase); its inverse, eq. (15), would be unstable")
        bl, al = bessel_lowpass(self.lf_order, self.f_lf)
        reldeg = ad.size - na.size
        if self.lf_order < reldeg:
            raise ConfigurationError(f"{o}: lf_order {self.lf_order} is below the relative degree {reldeg} of the "
                                     "inverse acceleration model; G_lf*inv(H_at_u) would be improper")
        self.ff = DiscreteLTI(np.polymul(bl, ad), np.polymul(al, na), dt, "bilinear", name="ATTC feed-forward")
        # s^2 H_xa inv(H_at) = xn ad / (dx na)
        if _same_poly(dx, ad):  # a common-denominator fit: the plant poles cancel exactly
            xr_num, xr_den = np.polymul(bl, xn) * (ad[0] / dx[0]), np.polymul(al, na)
        else:
            xr_num, xr_den = np.polymul(np.polymul(bl, xn), ad), np.polymul(np.polymul(al, dx), na)
        self.xr = DiscreteLTI(xr_num, xr_den, dt, "bilinear", name="ATTC command shaping")
        self.gt = DiscreteLTI([-self.tau, 1.0], [self.tau, 1.0], dt, "bilinear", name="ATTC intentional delay") \
            if self.tau > 0 else DiscreteLTI([1.0], [1.0], dt, name="ATTC intentional delay")
        # Kalman filter on the ZOH-sampled displacement model (the plant sees a held command)
        model = DiscreteLTI(xn, xd, dt, "zoh", name="ATTC Kalman model", marginal=True)
        A, B, C = model.A, model.B.reshape(-1, 1), model.C.reshape(1, -1)
        Qn = self.q_kf * (B @ B.T)
        from scipy import linalg  # at setup only (see shakefmu.control.lti)
        try:
            P = linalg.solve_discrete_are(A.T, C.T, Qn, np.array([[self.r_kf]]))
        except (linalg.LinAlgError, ValueError) as e:
            raise ConfigurationError(f"{o}: no steady-state Kalman filter for these models and noise "
                                     f"covariances ({e})") from None
        M = P @ C.T / (C @ P @ C.T + self.r_kf).item()
        self.kA, self.kB, self.kC, self.kM = (np.ascontiguousarray(v, float) for v in (A, B.ravel(), C.ravel(),
                                                                                     M.ravel()))
        self._correct, self._predict = compiled(kalman_correct), compiled(lti_step)
        self._xk, self._xn = np.zeros(A.shape[0]), np.zeros(A.shape[0])
        wd = 2 * math.pi * self.fd
        self._a = (2 - wd * dt) / (2 + wd * dt)
        self._b = 2 * wd / (2 + wd * dt)
        self.reset()

    def reset(self):
        for f in (self.ff, self.xr, self.gt):
            f.reset(0.0)
        self.xp = np.zeros(self.kA.shape[0])
        self.e_prev = 0.0
        self.deriv = 0.0
        self.u = self.u_ff = self.u_fb = self.x_ref = self.x_hat = self.x_est = 0.0

    def kalman_ss(self):
        """The filter as a discrete system: inputs (u [V], xa_m [m]) -> estimate [m]; (A, B, C, D)."""
        A, B, C, M = self.kA, self.kB.reshape(-1, 1), self.kC.reshape(1, -1), self.kM.reshape(-1, 1)
        I_MC = np.eye(A.shape[0]) - M @ C
        return A @ I_MC, np.hstack([B, A @ M]), C @ I_MC, np.hstack([[[0.0]], C @ M])

    def step(self, v_ref, d_ref, xa_m, pL=0.0):
        """Valve command [V] from the reference velocity [m/s], displacement [m], measured xa [m]
        and (with ``dp_comp``) the load pressure [Pa]."""
        u_ff = self.ff.step(v_ref)
        x_ref = self.xr.step(d_ref)
        x_hat = self.gt.step(x_ref)
        xk = self._xk
        x_est = self._correct(self.kC, self.kM, self.xp, xk, float(xa_m))
        e = x_hat - x_est
        self.deriv = self._a * self.deriv + self._b * (e - self.e_prev)
        self.e_prev = e
        u_fb = self.kp * e + self.kd * self.deriv
        u_lin = max(-self.u_max, min(self.u_max, u_ff + u_fb))
        u = u_lin if self.dp_comp is None else max(-self.u_max, min(self.u_max, self.dp_comp(u_lin, pL)))
        # the prediction xp = A xk + B u: the LTI step on xk, whose output is not needed
        self._predict(self.kA, self.kB, self.kC, 0.0, xk, self._xn, float(u_lin))
        self.xp, self._xk = xk, self.xp
        self.u, self.u_ff, self.u_fb = u, u_ff, u_fb
        self.x_ref, self.x_hat, self.x_est = x_ref, x_hat, x_est
        return u

    def get_state(self):
        return {"ff": self.ff.get_state(), "xr": self.xr.get_state(), "gt": self.gt.get_state(),
                "kf": self.xp.tolist(),
                "pd": [self.e_prev, self.deriv, self.u, self.u_ff, self.u_fb, self.x_ref, self.x_hat, self.x_est],
                "dp": self.dp_comp.get_state() if self.dp_comp is not None else None}

    def set_state(self, s):
        self.ff.set_state(s["ff"])
        self.xr.set_state(s["xr"])
        self.gt.set_state(s["gt"])
        if self.dp_comp is not None:
            self.dp_comp.set_state(s.get("dp"))
        self.xp = np.array(s["kf"], float).reshape(self.kA.shape[0])
        (self.e_prev, self.deriv, self.u, self.u_ff, self.u_fb, self.x_ref, self.x_hat,
         self.x_est) = (float(v) for v in s["pd"])
