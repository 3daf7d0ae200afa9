r"""ATTC design from an identified plant model (Nakata 2010, sections 3.2 and 5), with python-control.

Procedure (no per-record tuning):

1. **Low-pass** :math:`G_{lf}`: Bessel, order = the relative degree of :math:`s\bar H_{a_t u}^{-1}`
   (the least that makes eq. 15 proper), delay frequency ``f_lf`` (default 100 Hz, twice the
   table's 50 Hz band): in the band a near-pure delay of :math:`1/(2\pi f_{lf})`.
2. **Delay**: the identified loop delay :math:`t_d` (the command hold plus any transport delay)
   sets the intentional delay :math:`G_t`, :math:`\tau = t_d/2` (first-order Pade of
   :math:`e^{-s t_d}`), so the shaped reference displacement lines up with the measured one; the
   GroundMotion preview is :math:`1/(2\pi f_{lf}) + t_d`. A delay below 1 % of the control period
   (a fit that put the hold into its poles) gets no :math:`G_t`: sampled by Tustin, the Pade of so short
   a delay has its pole next to z = -1.
3. **Kalman filter** (eq. 18): ``r_kf`` is the displacement-noise variance measured at rest during
   the identification; ``q_kf`` is the largest input-noise variance for which the filter passes at
   most ``noise_gain`` (default 0.1, -20 dB) of the sensor noise to the estimate (H2 norm of
   :math:`K_{x_a x_a}`) -- as fast as it can be while it cleans the measurement. Gains from
   :func:`control.dlqe` on the ZOH-sampled :math:`\bar H_{x_a u}`.
4. **PD gains** (eq. 19): the loop only prevents drift: ``kp`` puts the crossover of
   :math:`K_p\bar H_{x_a u}` at ``f_fb`` (default 1 Hz, a decade below the records' energy);
   ``kd = 0`` because the integrating plant already gives the loop about 90 degrees of phase there
   and derivative action would only pass noise. Gain and phase margins of the sampled loop
   (Kalman filter and delay included) are checked.
"""
from dataclasses import asdict, dataclass
import math

import control
import numpy as np
from scipy import linalg

from ..control.attc import ATTC
from ..control.lti import DiscreteLTI
from ..errors import ConfigurationError
from .margins import frd_margins


@dataclass
class ATTCDesign:
    """ATTC parameters and the numbers that justify them."""

    at_num: list
    at_den: list
    xa_num: list
    xa_den: list
    dt: float          # control period [s]
    lf_order: int
    f_lf: float        # [Hz]
    tau: float         # [s]
    kp: float          # [V/m]
    kd: float          # [V.s/m]
    fd: float          # [Hz]
    q_kf: float        # [V2]
    r_kf: float        # [m2]
    preview: float     # [s]
    gm_db: float       # gain margin of the displacement loop [dB]
    pm_deg: float      # phase margin [deg]
    f_c: float         # loop crossover [Hz]
    noise_gain: float  # sensor noise passed to the estimate (H2) [1]

    def parameters(self):
        """FMU parameter values of the ATTC component."""
        p = {"lf_order": self.lf_order, "f_lf": self.f_lf, "tau": self.tau, "kp": self.kp, "kd": self.kd,
             "fd": self.fd, "q_kf": self.q_kf, "r_kf": self.r_kf}
        for name in ("at_num", "at_den", "xa_num", "xa_den"):
            c = getattr(self, name)
            p[f"n_{name}"] = len(c)
            for i, v in enumerate(c):
                p[f"{name}[{i + 1}]"] = float(v)
        return p

    def controller(self):
        """The sampled controller this design configures."""
        return ATTC(self.dt, self.at_num, self.at_den, self.xa_num, self.xa_den, self.lf_order, self.f_lf,
                    self.tau, self.kp, self.kd, self.fd, self.q_kf, self.r_kf)

    def as_dict(self):
        return asdict(self)


def _zoh_model(num, den, dt):
    m = DiscreteLTI(num, den, dt, "zoh", name="ATTC Kalman model", marginal=True)
    return m.A, m.B.reshape(-1, 1), m.C.reshape(1, -1)


def kalman_gain(A, B, C, q, r):
    """Current-estimate gain M and prior covariance P of the steady-state filter (control.dlqe)."""
    try:
        _, P, _ = control.dlqe(A, B, C, np.array([[q]]), np.array([[r]]))
    except (np.linalg.LinAlgError, ValueError) as e:
        raise _undetectable(A, f"no steady-state Kalman filter ({e})") from None
    P = np.asarray(P)
    M = P @ C.T / (C @ P @ C.T + r).item()
    return M, P


def noise_gain(A, C, M):
    """H2 norm of the estimate's response to measurement noise (per unit noise RMS) [1]."""
    Af = A @ (np.eye(A.shape[0]) - M @ C)
    Bf = A @ M
    Cf = C @ (np.eye(A.shape[0]) - M @ C)
    Df = (C @ M).item()
    rho = float(np.max(np.abs(np.linalg.eigvals(Af))))
    if not rho < 1.0:
        raise _undetectable(A, f"its Kalman filter is unstable (spectral radius {rho:.6g})")
    W = linalg.solve_discrete_lyapunov(Af, Bf @ Bf.T)
    g2 = Df * Df + (Cf @ W @ Cf.T).item()
    if not (math.isfinite(g2) and g2 >= 0.0):
        raise _undetectable(A, f"its Kalman filter's noise gain is not computable ({g2:.3g})")
    return math.sqrt(g2)


def _undetectable(A, what):
    """The error for a displacement model ATTC's Kalman filter cannot estimate from: a model whose
    fit put a second pole at rest beside the integrator (measured: a 1 Hz specimen, 480 s at
    0.08 V, fitted with a real pole at -5e-8 1/s and a zero at -5e-3 1/s in place of its mode)."""
    at_rest = int(np.sum(np.abs(np.linalg.eigvals(A) - 1.0) < 1e-6))
    hint = (f"; its u -> xa has {at_rest} poles at rest where the table has one (the integrator): the fit "
            "traded a mode for a pole and zero near s = 0. Identify again (longer, another --seed, or "
            "--free-fit)") if at_rest > 1 else ""
    return ConfigurationError(f"ATTC design: the identified u -> xa model is not one the drift loop's Kalman "
                              f"filter can estimate from: {what}{hint}")


def _frf_poly(num, den, f):
    s = 2j * np.pi * np.asarray(f)
    return np.polyval(num, s) / np.polyval(den, s)


def design_attc(model, dt=5e-4, f_lf=100.0, f_fb=1.0, target_noise_gain=0.1, fd=50.0, gm_min_db=6.0,
                pm_min_deg=45.0):
    """Design ATTC for an identified :class:`~shakefmu.design.fit.PlantModel`.

    Parameters
    ----------
    model : PlantModel
    dt : control period [s]
    f_lf : Bessel low-pass delay frequency [Hz]
    f_fb : displacement-loop crossover [Hz]
    target_noise_gain : sensor noise allowed through the Kalman estimate [1]
    fd : derivative filter corner [Hz] (kd = 0 by default; kept for the FMU)
    gm_min_db, pm_min_deg : margins the loop must keep

    Returns
    -------
    ATTCDesign
    """
    r = float(model.noise_xa) ** 2
    if not r > 0:
        raise ConfigurationError("ATTC design: the model carries no displacement-noise level (noise_xa); "
                                 "identify with sensor noise in the plant")
    an, ad = np.asarray(model.at_num, float), np.asarray(model.at_den, float)
    reldeg = len(np.trim_zeros(ad, "f")) - (len(np.trim_zeros(an, "f")) - 1)
    lf_order = max(1, reldeg)
    A, B, C = _zoh_model(model.xa_num, model.xa_den, dt)
    # bisection on log q for the requested noise gain (it rises monotonically with q)
    lo, hi = -20.0, 6.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        M, _ = kalman_gain(A, B, C, 10.0 ** mid, r)
        if noise_gain(A, C, M) > target_noise_gain:
            hi = mid
        else:
            lo = mid
    q = 10.0 ** lo
    M, _ = kalman_gain(A, B, C, q, r)
    ng = noise_gain(A, C, M)
    # kp: crossover of kp*H_xa (sampled, with the delay) at f_fb
    td = float(model.td)
    hx = _frf_poly(model.xa_num, model.xa_den, [f_fb])[0] * np.exp(-2j * np.pi * f_fb * td)
    kp = 1.0 / abs(hx)
    tau = td / 2.0 if td >= 0.01 * dt else 0.0
    design = ATTCDesign(list(map(float, an)), list(map(float, ad)), list(map(float, model.xa_num)),
                        list(map(float, model.xa_den)), dt, lf_order, f_lf, tau, kp, 0.0, fd, q, r,
                        1.0 / (2 * math.pi * f_lf) + td, 0.0, 0.0, 0.0, ng)
    gm, pm, fc = loop_margins(design, model)
    design.gm_db, design.pm_deg, design.f_c = gm, pm, fc
    if gm < gm_min_db or pm < pm_min_deg:
        raise ConfigurationError(f"ATTC design: displacement loop margins {gm:.1f} dB / {pm:.1f} deg are below "
                                 f"{gm_min_db} dB / {pm_min_deg} deg (lower f_fb)")
    return design


def _ss_frf(A, B, C, D, z):
    """Frequency responses C (zI - A)^-1 B + D at the points ``z``: array (len(z), outputs, inputs)."""
    out = np.empty((z.size, C.shape[0], B.shape[1]), complex)
    eye = np.eye(A.shape[0])
    for i, zi in enumerate(z):
        out[i] = C @ np.linalg.solve(zi * eye - A, B) + D
    return out


def _lti_frf(blk, z):
    """Frequency response of a SISO DiscreteLTI at the points ``z`` on the unit circle."""
    if blk.n == 0:
        return np.full(z.shape, blk.D, complex)
    return _ss_frf(blk.A, blk.B.reshape(-1, 1), blk.C.reshape(1, -1), np.array([[blk.D]]), z)[:, 0, 0]


def controller_frfs(ctrl, f):
    """Responses of the sampled ATTC blocks at ``f`` [Hz]: dict of complex arrays.

    ``ff`` (v_ref -> u_ff), ``xr`` (d_ref -> x_ref), ``gt``, ``kxu``/``kxx`` (Kalman, eq. 18) and
    ``pd`` (eq. 19).
    """
    z = np.exp(2j * np.pi * np.asarray(f, float) * ctrl.dt)
    Ak, Bk, Ck, Dk = ctrl.kalman_ss()
    K = _ss_frf(Ak, Bk, Ck, Dk, z)
    pd = ctrl.kp + ctrl.kd * ctrl._b * (1 - 1 / z) / (1 - ctrl._a / z)
    return {"ff": _lti_frf(ctrl.ff, z), "xr": _lti_frf(ctrl.xr, z), "gt": _lti_frf(ctrl.gt, z),
            "kxu": K[:, 0, 0], "kxx": K[:, 0, 1], "pd": pd}


def zoh_plant_frf(num, den, f, dt, td_extra=0.0):
    """Response of a continuous plant behind a zero-order hold, sampled every ``dt`` [s]."""
    m = DiscreteLTI(num, den, dt, "zoh", name="plant", marginal=True)
    z = np.exp(2j * np.pi * np.asarray(f, float) * dt)
    return _lti_frf(m, z) * np.exp(-2j * np.pi * np.asarray(f) * td_extra)


def loop_margins(design, model, f=None):
    """Gain margin [dB], phase margin [deg] and crossover [Hz] of the sampled displacement loop."""
    ctrl = design.controller()
    f = np.logspace(-2, math.log10(0.5 / design.dt) - 1e-3, 3000) if f is None else f
    k = controller_frfs(ctrl, f)
    hx = zoh_plant_frf(model.xa_num, model.xa_den, f, design.dt, max(model.td - design.dt / 2, 0.0))
    return frd_margins(k["pd"] * (k["kxu"] + k["kxx"] * hx), f)


def closed_loop_at(ctrl, preview, plant_xa, plant_at, f, td_extra=0.0):
    r"""Eq. (21): table acceleration per reference acceleration of the sampled ATTC loop.

    .. math:: H_{a_t \tilde a_t} = \frac{G_{lf}\bar H_{a_t u}^{-1} H_{a_t u}
              \,[1 + G_t (K_p + K_d s) \bar H_{x_a u}]}{1 + (K_p + K_d s)(K_{x_a u} + K_{x_a x_a} H_{x_a u})}

    evaluated with the discretized blocks of ``ctrl`` (:class:`~shakefmu.control.attc.ATTC`) and the
    ZOH-sampled plant ``plant_xa``, ``plant_at`` ((num, den) each). The controller sees the
    reference ``preview`` s early, so the returned response includes that advance.
    """
    f = np.asarray(f, float)
    k = controller_frfs(ctrl, f)
    hx = zoh_plant_frf(*plant_xa, f, ctrl.dt, td_extra)
    ha = zoh_plant_frf(*plant_at, f, ctrl.dt, td_extra)
    # the reference triple is exact: v(jw) = a(jw) / (jw), d(jw) = a(jw) / (jw)^2
    s = 2j * np.pi * f
    ff = k["ff"] / s
    xr = k["xr"] / (s * s)
    u = (ff + k["pd"] * k["gt"] * xr) / (1 + k["pd"] * (k["kxu"] + k["kxx"] * hx))
    return u * ha * np.exp(s * preview)


def closed_loop_at_dfcs(ctrl, preview, plant_xa, plant_at, f, td_extra=0.0):
    r"""Reference-to-table acceleration of the sampled DFCS loop (:class:`~shakefmu.control.dfcs.DFCS`).

    :math:`u = C(S\,\tilde d - x_a)` with the shaping S and the PI(D) C, so
    :math:`a_t/\tilde a_t = S\,C\,H_{a_t u} / [(1 + C H_{x_a u})\,s^2]`.
    """
    f = np.asarray(f, float)
    z = np.exp(2j * np.pi * f * ctrl.dt)
    S = _lti_frf(ctrl.shaper, z)
    # PI with forward-Euler integral (the controller integrates e*dt after the sample) + filtered D
    C = ctrl.kp + ctrl.ki * ctrl.dt / (z - 1) + ctrl.kd * ctrl._b * (1 - 1 / z) / (1 - ctrl._a / z)
    hx = zoh_plant_frf(*plant_xa, f, ctrl.dt, td_extra)
    ha = zoh_plant_frf(*plant_at, f, ctrl.dt, td_extra)
    s = 2j * np.pi * f
    return S * C * ha / (1 + C * hx) / (s * s) * np.exp(s * preview)
