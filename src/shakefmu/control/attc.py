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
from ..models.jit import array_property, c_entry, compiled, kernel
from .lti import (SAMPLED_DT, SAMPLED_MADE, SAMPLED_TS, DiscreteLTI, bessel_delay, kalman_correct, lti_at, lti_size,
                  lti_step, sample_due)
from .valve import dp_compensate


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


#: The controller's array (:attr:`ATTC.io`): the sampled controller's slots (shakefmu.control.lti:
#: made, Ts, dt), the inputs, the outputs, the feedback's state and gains, the compensation, where
#: each filter starts, then the filters and the Kalman filter.
MADE, TS, DT = SAMPLED_MADE, SAMPLED_TS, SAMPLED_DT
V_REF, D_REF, XA_M, PL_IN = 3, 4, 5, 6
U, U_FF, U_FB, X_REF, X_HAT, X_EST = 7, 8, 9, 10, 11, 12
E_PREV, DERIV, PD_A, PD_B, KP, KD, UMAX = 13, 14, 15, 16, 17, 18, 19
DP_ON, DP, RMAX, PRIMED = 20, 21, 22, 23
FF, XR, GT, LEAD, KAL = 24, 25, 26, 27, 28
FILTERS = 29
#: the slots an ATTC adapter gives its controllers (enough for every filter order it accepts)
IO_SIZE = 4096
#: :func:`attc_step`'s flag: nothing done, Python takes the step (the first, or a changed rate)
NEED_PYTHON = 1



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
    io : numpy.ndarray or None
        The array to keep the controller in (``IO_SIZE`` floats; an FMU adapter's, which its binary
        steps); None: one of its own.
    """

    def __init__(self, dt, at_num, at_den, xa_num, xa_den, lf_order=3, f_lf=100.0, tau=0.0, kp=0.0,
                 kd=0.0, fd=50.0, q_kf=1e-4, r_kf=4e-12, u_max=10.0, dp_comp=None, io=None):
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
        kA, kB, kC, kM = (np.ascontiguousarray(v, float) for v in (A, B.ravel(), C.ravel(), M.ravel()))
        wd = 2 * math.pi * self.fd
        self._a = (2 - wd * dt) / (2 + wd * dt)
        self._b = 2 * wd / (2 + wd * dt)
        self._place(io, kA, kB, kC, kM)
        self._sample = compiled(attc_sample)
        self.reset()

    def _place(self, io, kA, kB, kC, kM):
        """Lay the controller out in its array (see the slots above): every filter's matrices and
        state, the Kalman filter's, the gains and the compensation, each a view of it."""
        nk = kA.shape[0]
        lead = self.dp_comp.lead if self.dp_comp is not None else None
        blocks = [self.ff, self.xr, self.gt] + ([lead] if lead is not None else [])
        size = FILTERS + sum(lti_size(b.n) for b in blocks) + 1 + nk * nk + 6 * nk
        if io is None:
            io = np.zeros(size)
        elif io.size < size:
            raise ConfigurationError(f"ATTC: the filters need {size} slots, the array has {io.size}")
        self.io = io
        io[DP_ON], io[LEAD] = float(self.dp_comp is not None), -1.0
        if self.dp_comp is not None:
            io[DP], io[RMAX] = self.dp_comp.dp, self.dp_comp.r_max
        io[PD_A], io[PD_B], io[KP], io[KD], io[UMAX] = self._a, self._b, self.kp, self.kd, self.u_max
        off = FILTERS
        for slot, b in zip((FF, XR, GT, LEAD), blocks):
            io[slot] = float(off)
            off = b.place(io, off)
        io[KAL], io[off] = float(off), float(nk)
        a = off + 1
        self.kA = io[a:a + nk * nk].reshape(nk, nk)
        self.kA[...] = kA
        a += nk * nk
        self.kB, self.kC, self.kM, self.xp, self._xk, self._xn = (io[a + j * nk:a + (j + 1) * nk] for j in range(6))
        self.kB[:], self.kC[:], self.kM[:] = kB, kC, kM

    def reset(self):
        for f in (self.ff, self.xr, self.gt):
            f.reset(0.0)
        io = self.io
        self.xp[:] = 0.0
        io[E_PREV] = io[DERIV] = 0.0
        io[U:X_EST + 1] = 0.0
        io[PRIMED] = 0.0

    # the outputs and the feedback's state are slots themselves: nothing derives from them
    u = array_property(U, "valve command u = u_ff + u_fb (eq. 20) [V]", outputs=False)
    u_ff = array_property(U_FF, "acceleration feed-forward command (eq. 15) [V]", outputs=False)
    u_fb = array_property(U_FB, "displacement feedback command (eq. 19) [V]", outputs=False)
    x_ref = array_property(X_REF, "shaped reference actuator displacement (eq. 16) [m]", outputs=False)
    x_hat = array_property(X_HAT, "delayed reference actuator displacement (eq. 17) [m]", outputs=False)
    x_est = array_property(X_EST, "Kalman estimate of the actuator displacement (eq. 18) [m]", outputs=False)
    e_prev = array_property(E_PREV, "displacement error at the previous sample [m]", outputs=False)
    deriv = array_property(DERIV, "low-passed derivative of the displacement error [m/s]", outputs=False)

    def kalman_ss(self):
        """The filter as a discrete system: inputs (u [V], xa_m [m]) -> estimate [m]; (A, B, C, D)."""
        A, B, C, M = self.kA, self.kB.reshape(-1, 1), self.kC.reshape(1, -1), self.kM.reshape(-1, 1)
        I_MC = np.eye(A.shape[0]) - M @ C
        return A @ I_MC, np.hstack([B, A @ M]), C @ I_MC, np.hstack([[[0.0]], C @ M])

    def step(self, v_ref, d_ref, xa_m, pL=0.0):
        """Valve command [V] from the reference velocity [m/s], displacement [m], measured xa [m]
        and (with ``dp_comp``) the load pressure [Pa]."""
        io = self.io
        io[V_REF], io[D_REF], io[XA_M], io[PL_IN] = v_ref, d_ref, xa_m, pL
        self.prime()
        self._sample(io)
        return float(io[U])

    def prime(self):
        """Start the compensation's pressure lead at the pressure the run starts at (the first sample's)."""
        io, dp = self.io, self.dp_comp
        if dp is not None and dp.lead is not None and io[PRIMED] == 0.0:
            dp.lead.reset(float(io[PL_IN]))
            dp._primed = True
            io[PRIMED] = 1.0

    def get_state(self):
        return {"ff": self.ff.get_state(), "xr": self.xr.get_state(), "gt": self.gt.get_state(),
                "kf": self.xp.tolist(),
                "pd": [self.e_prev, self.deriv, self.u, self.u_ff, self.u_fb, self.x_ref, self.x_hat, self.x_est],
                "dp": self.dp_comp.get_state() if self.dp_comp is not None else None}

    def set_state(self, s):
        self.ff.set_state(s["ff"])
        self.xr.set_state(s["xr"])
        self.gt.set_state(s["gt"])
        io = self.io
        if self.dp_comp is not None:
            self.dp_comp.set_state(s.get("dp"))
            io[PRIMED] = float(bool(self.dp_comp._primed))
        self.xp[:] = np.array(s["kf"], float).reshape(self.kA.shape[0])
        io[E_PREV], io[DERIV], io[U], io[U_FF], io[U_FB], io[X_REF], io[X_HAT], io[X_EST] = (float(v) for v in s["pd"])


@kernel()
def attc_sample(io):
    """One control sample of the ATTC controller whose array is ``io`` (see :meth:`ATTC.step`)."""
    u_ff = lti_at(io, int(io[FF]), io[V_REF])
    x_ref = lti_at(io, int(io[XR]), io[D_REF])
    x_hat = lti_at(io, int(io[GT]), x_ref)
    k = int(io[KAL])
    n = int(io[k])
    a = k + 1
    kA = io[a:a + n * n].reshape((n, n))
    a += n * n
    kB, kC, kM = io[a:a + n], io[a + n:a + 2 * n], io[a + 2 * n:a + 3 * n]
    xp, xk, xn = io[a + 3 * n:a + 4 * n], io[a + 4 * n:a + 5 * n], io[a + 5 * n:a + 6 * n]
    x_est = kalman_correct(kC, kM, xp, xk, io[XA_M])
    e = x_hat - x_est
    deriv = io[PD_A] * io[DERIV] + io[PD_B] * (e - io[E_PREV])
    io[DERIV] = deriv
    io[E_PREV] = e
    u_fb = io[KP] * e + io[KD] * deriv
    umax = io[UMAX]
    u_lin = max(-umax, min(umax, u_ff + u_fb))
    u = u_lin
    if io[DP_ON] != 0.0:
        pL = io[PL_IN]
        if io[LEAD] >= 0.0:
            pL = lti_at(io, int(io[LEAD]), pL)
        u = max(-umax, min(umax, dp_compensate(u_lin, pL, io[DP], io[RMAX])))
    # the prediction xp = A xk + B u: the LTI step on xk, whose output is not needed
    lti_step(kA, kB, kC, 0.0, xk, xn, u_lin)
    for i in range(n):
        xp[i] = xk[i]
    io[U], io[U_FF], io[U_FB] = u, u_ff, u_fb
    io[X_REF], io[X_HAT], io[X_EST] = x_ref, x_hat, x_est


def _step_example():
    from ..models.hydraulics import ActuatorParams
    from ..models.uniaxial import UniaxialParams, nakata_polynomials
    nk = nakata_polynomials(ActuatorParams(), UniaxialParams())
    c = ATTC(5e-4, *nk["at_u"], *nk["xa_u"])
    c.io[MADE], c.io[DT] = 1.0, 5e-4
    return 0.0, 5e-4, c.io


@kernel(example=_step_example)
def attc_step(t, h, io):
    """A communication step of an ATTC adapter whose controller's array is ``io``: a sample at the
    sampling instants (shakefmu.control.lti.sample_due). Returns NEED_PYTHON, having done nothing,
    where Python steps: before the controller is made, before the pressure lead is primed, and at
    a step of the wrong rate."""
    if io[MADE] == 0.0 or (io[DP_ON] != 0.0 and io[LEAD] >= 0.0 and io[PRIMED] == 0.0):
        return NEED_PYTHON
    due = sample_due(t, h, io[TS], io[DT])
    if due < 0:
        return NEED_PYTHON
    if due > 0:
        attc_sample(io)
    return 0


carray = None  # numba.carray, bound when the C entry below is compiled (shakefmu.models.jit.c_address)


@c_entry(attc_step)
def attc_step_c(t, h, io, n):
    """:func:`attc_step` as a C function of the array's address and length (for an FMU's binary)."""
    return attc_step(t, h, carray(io, n))
