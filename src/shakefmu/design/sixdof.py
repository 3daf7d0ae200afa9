r"""Tuning of the 6-DOF controllers, and their linear closed-loop models (ADC eqs. 13-19).

Linear plant in task space (ADC eq. 13, gravity compensated, valve included, zero-order hold as half
a control period of delay):

.. math:: q = \frac{k_v}{A} V(s) e^{-sT/2}\,\big[M_t s^3/k_h + M_t k_{ce} s^2/A^2 + J^TJ s\big]^{-1} J^T u_a

ADC (four parameters, derived rather than tuned by hand):

* ``kp``: the largest modal gain whose loop :math:`k_p V(s) L_c(s) e^{-sT/2}/s` keeps
  ``gm_db`` of gain margin (10 dB by default; the paper's 150 1/s sits 15 dB under its bound,
  eq. 19, for robustness to model error);
* ``kfd = 1``, ``kfv`` near 1 and ``kfa`` near :math:`2\xi_v/\omega_v + 2/\omega_c + T/2`: with
  those the modal loop :math:`q_m/r_m = (k_p + k_{fv}s + k_{fa}s^2)/(k_p + s\,/(V L_c e^{-sT/2}))`
  matches 1 to second order in s; from there kfv and kfa are the values that keep the response
  closest to flat (smallest largest deviation) over 1-50 Hz.

TVC (the lab's single-axis procedure, per DOF, 36 parameters): each DOF is treated alone with its
diagonal inertia :math:`M_{jj}` and stiffness :math:`(J^TJ)_{jj}` -- the view a TVC console has --
as :math:`q_j = \frac{k_v}{A}V(s)e^{-sT/2}u_j / (s(s^2/\omega_j^2 + 2\zeta_j s/\omega_j + 1))`.
Over a grid of acceleration (kba) and velocity (kbv) feedback, kbf is the largest gain with
``gm_db`` (6 dB) gain and 45 deg phase margin; the combination whose tracking response stays
within 1 dB of flat to the highest frequency wins. The feed-forward gains invert that DOF's
closed loop to second order: kfd = 1, kfv near :math:`k_{bv} + 1/(k_{bf}K)` and kfa near
:math:`k_{ba} + (2\zeta_j/\omega_j + 2\xi_v/\omega_v + T/2)/(k_{bf}K)` (:math:`K = k_v/A`), then
like ADC's the flattest over 1-50 Hz -- the same treatment for both controllers. The paper's Table 2 values belong to its hardware's units; these are ours.
"""
from dataclasses import dataclass
import math

import numpy as np

from ..control.sixdof import TVCGains
from ..models.checks import positive
from .margins import fast_margins, frd_margins



def blend_crossover(noise_x, noise_a):
    """Crossover [Hz] of the complementary displacement estimate: where the displacement sensor's
    noise, seen as acceleration (w^2 x), equals the accelerometer's, ``sqrt(noise_a / noise_x) / 2 pi``.

    Each sensor is then used where its noise is the lower one (both white, sampled at the same rate).

    Parameters
    ----------
    noise_x : displacement sensor noise RMS [m]
    noise_a : accelerometer noise RMS [m/s2]
    """
    positive("blend_crossover", "noise_x", noise_x, "m")
    positive("blend_crossover", "noise_a", noise_a, "m/s2")
    return math.sqrt(noise_a / noise_x) / (2.0 * math.pi)


def _valve(m, s):
    return 1.0 / (s * s / m.wv ** 2 + 2.0 * m.zv * s / m.wv + 1.0)


def _roll(f_c, s, order):
    return 1.0 / (1.0 + s / (2.0 * math.pi * f_c)) ** order


def _flat_band(T, f, tol_db=1.0):
    """Highest frequency [Hz] up to which |T| stays within ``tol_db`` of 0 dB."""
    bad = np.abs(20 * np.log10(np.abs(T))) > tol_db
    return float(f[np.argmax(bad)]) if bad.any() else float(f[-1])


def _flattest(T_of, kfv0, kfa0, f, f_lo=1.0, f_hi=50.0):
    """The velocity and acceleration feed-forward gains near (``kfv0``, ``kfa0``) that minimize the
    largest deviation of the tracking response ``T_of(kfv, kfa)`` from 0 dB over f_lo..f_hi, and the
    flat band (within 1 dB) they give."""
    band = (f >= f_lo) & (f <= f_hi)
    best = None
    for kv in kfv0 * np.linspace(0.5, 1.1, 31):
        for ka in kfa0 * np.linspace(0.2, 1.4, 61):
            dev = float(np.max(np.abs(20 * np.log10(np.abs(T_of(kv, ka)[band])))))
            if best is None or dev < best[0]:
                best = (dev, float(kv), float(ka))
    _, kv, ka = best
    return kv, ka, _flat_band(T_of(kv, ka), f)


@dataclass
class ADCDesign:
    """ADC's four parameters (and the realization settings) with the margins they give."""

    kp: float
    kfa: float
    kfv: float
    kfd: float
    f_c: float
    gm_db: float
    pm_deg: float
    bound: float
    flat_hz: float

    def parameters(self):
        return {"kp": self.kp, "kfa": self.kfa, "kfv": self.kfv, "kfd": self.kfd, "f_c": self.f_c}


def design_adc(model, dt, gm_db=10.0, f_c=200.0):
    """ADC gains for ``model`` (SixDofModel) at control period ``dt`` [s]; see the module docstring."""
    f = np.logspace(-1, math.log10(0.5 / dt), 4000)
    s = 2j * np.pi * f
    shape = _valve(model, s) * _roll(f_c, s, 2) * np.exp(-s * dt / 2) / s
    g1, _, _ = frd_margins(shape, f)
    kp = 10 ** ((g1 - gm_db) / 20.0)
    gm, pm, _ = frd_margins(kp * shape, f)
    kfa0 = 2.0 * model.zv / model.wv + 2.0 / (2.0 * math.pi * f_c) + dt / 2.0
    loop = kp * shape
    kfv, kfa, flat = _flattest(lambda kv, ka: loop * (1.0 + (kv * s + ka * s * s) / kp) / (1.0 + loop),
                               1.0, kfa0, f)
    return ADCDesign(kp=float(kp), kfa=kfa, kfv=kfv, kfd=1.0, f_c=f_c, gm_db=gm, pm_deg=pm,
                     bound=model.adc_bound(), flat_hz=flat)


@dataclass
class TVCDesign:
    """TVC gains per DOF and what the per-DOF design predicted."""

    gains: TVCGains
    gm_db: list
    pm_deg: list
    flat_hz: list

    def parameters(self):
        out = {}
        for n in TVCGains.NAMES:
            for j, v in enumerate(getattr(self.gains, n)):
                out[f"{n}[{j + 1}]"] = float(v)
        return out


def dof_model(model, j):
    """(K, w_j, zeta_j): velocity gain [1/s per V.. task], oil-column frequency [rad/s] and damping [1]
    of DOF ``j`` seen alone (the TVC view)."""
    M = model.Mt[j, j]
    S = float(model.J[:, j] @ model.J[:, j])
    w = math.sqrt(model.kh * S / M)
    zeta = 0.5 * w * M * model.kce / (model.A ** 2 * S)
    return model.kv / model.A, w, zeta


def design_tvc(model, dt, gm_db=6.0, pm_min=45.0, n_grid=12):
    """TVC gains for ``model`` (SixDofModel) at control period ``dt`` [s]; see the module docstring."""
    f = np.logspace(-1, math.log10(0.5 / dt), 2000)
    s = 2j * np.pi * f
    fb = f <= 100.0
    res = {n: [] for n in ("kbf", "kbv", "kba", "kfd", "kfv", "kfa", "gm", "pm", "flat")}
    for j in range(6):
        K, w, z = dof_model(model, j)
        P = K * _valve(model, s) * np.exp(-s * dt / 2) / (s * (s * s / w ** 2 + 2 * z * s / w + 1.0))
        best = None
        for kba_n in np.concatenate([[0.0], np.logspace(-2, 1, n_grid)]):
            for kbv_n in np.concatenate([[0.0], np.logspace(-2, 1, n_grid // 2)]):
                # grid in the oil column's own time scale: kba w^2 and kbv w are dimensionless
                kba, kbv = kba_n / w ** 2, kbv_n / w
                shape = (1.0 + kbv * s + kba * s * s) * P
                g1, _ = fast_margins(shape, f)
                if not math.isfinite(g1):
                    continue
                kbf = 10 ** ((g1 - gm_db) / 20.0)
                gm, pm = fast_margins(kbf * shape, f)
                while pm < pm_min and kbf > 1e-6:
                    kbf *= 0.9
                    gm, pm = fast_margins(kbf * shape, f)
                kfv = kbv + 1.0 / (kbf * K)
                kfa = kba + (2 * z / w + 2 * model.zv / model.wv + dt / 2) / (kbf * K)
                flat = _flat_band(kbf * P[fb] * (1.0 + kfv * s[fb] + kfa * s[fb] ** 2) / (1.0 + kbf * shape[fb]),
                                  f[fb])
                if best is None or flat > best[0] * 1.001:
                    best = (flat, kbf, kbv, kba, kfv, kfa)
        _, kbf, kbv, kba, kfv0, kfa0 = best
        shape = (1.0 + kbv * s[fb] + kba * s[fb] ** 2) * P[fb]
        kfv, kfa, flat = _flattest(lambda kv, ka: kbf * P[fb] * (1.0 + kv * s[fb] + ka * s[fb] ** 2)
                                   / (1.0 + kbf * shape), kfv0, kfa0, f[fb])
        gm, pm, _ = frd_margins(kbf * (1.0 + kbv * s + kba * s * s) * P, f)
        for n, v in (("kbf", kbf), ("kbv", kbv), ("kba", kba), ("kfd", 1.0), ("kfv", kfv), ("kfa", kfa),
                     ("gm", gm), ("pm", pm), ("flat", flat)):
            res[n].append(float(v))
    gains = TVCGains(*(res[n] for n in TVCGains.NAMES))
    return TVCDesign(gains=gains, gm_db=res["gm"], pm_deg=res["pm"], flat_hz=res["flat"])


def plant_frf(model, f, dt, acts=None):
    """Task-space plant q(u_a) (len(f) x 6 x 8) of the linear model at ``f`` [Hz].

    ``acts``: eight ActuatorParams when the actuators differ from each other and from ``model.act``
    (a plant with model errors); the valve dynamics are then each actuator's own. Per actuator the load
    flow ``k_v u - k_ce p_L = A x' + V_t/(4 beta) p_L'`` gives the force ``w (k_v u - A s x)`` with
    ``w = A / (V_t s/(4 beta) + k_ce)``, and ``(M_t s^2 + s J^T W A J) q = J^T W K_v u``.
    """
    out = np.zeros((len(f), 6, 8), complex)
    if acts is None:
        JTJ = model.J.T @ model.J
        for k, fk in enumerate(f):
            s = 2j * np.pi * fk
            D = model.Mt * s ** 3 / model.kh + model.Mt * model.kce * s * s / model.A ** 2 + JTJ * s
            g = model.kv / model.A * _valve(model, s) * np.exp(-s * dt / 2)
            out[k] = g * np.linalg.solve(D, model.J.T)
        return out
    if len(acts) != model.J.shape[0]:
        raise ValueError(f"plant_frf: {model.J.shape[0]} actuators, {len(acts)} parameter sets given")
    A = np.array([a.A for a in acts])
    kv = np.array([a.kv for a in acts])
    kce = np.array([a.Cl for a in acts])
    c = np.array([a.Vt / (4.0 * a.beta) for a in acts])
    wv = 2.0 * np.pi * np.array([a.f_v for a in acts])
    zv = np.array([a.zeta_v for a in acts])
    for k, fk in enumerate(f):
        s = 2j * np.pi * fk
        w = A / (c * s + kce)
        gv = kv / (s * s / wv ** 2 + 2.0 * zv * s / wv + 1.0) * np.exp(-s * dt / 2)
        D = model.Mt * s * s + s * model.J.T @ ((w * A)[:, None] * model.J)
        out[k] = np.linalg.solve(D, model.J.T * (w * gv)[None, :])
    return out


def closed_loop_frf(model, f, dt, adc=None, tvc=None, plant=None, acts=None):
    """Closed-loop acceleration FRF matrix (len(f) x 6 x 6), h[:, i, j] = out_i / in_j, of the linear
    model under an ADCDesign or a TVCDesign (exactly one).

    The controller is built on ``model``; the plant is ``plant`` (a SixDofModel, default ``model``)
    with the actuators ``acts`` (see :func:`plant_frf`): a design kept nominal on a plant with model
    errors."""
    plant = plant or model
    Hp = plant_frf(plant, f, dt, acts)
    out = np.zeros((len(f), 6, 6), complex)
    for k, fk in enumerate(f):
        s = 2j * np.pi * fk
        if adc is not None:
            m = model
            lam = m.lam
            gc = m.A / (m.kv * lam) * (s * s / m.kh + s * m.kce / m.A ** 2 + lam) * _roll(adc.f_c, s, 2)
            C = m.J @ m.P @ np.diag(gc) @ m.Pinv  # u_a = C u'
            Kfb = adc.kp * np.eye(6)
            Kff = (adc.kp * adc.kfd + adc.kfv * s + adc.kfa * s * s) * np.eye(6)
        else:
            g = tvc.gains.arrays()
            C = model.J @ np.diag(g["kbf"])
            Kfb = np.diag(1.0 + g["kbv"] * s + g["kba"] * s * s)
            Kff = np.diag(g["kfd"] + g["kfv"] * s + g["kfa"] * s * s)
        G = Hp[k] @ C
        out[k] = np.linalg.solve(np.eye(6) + G @ Kfb, G @ Kff)
    return out


#: band over which the tracking delay is fitted [Hz]: where the records carry their motion
DELAY_BAND = (0.5, 10.0)


def tracking_delay(model, dt, adc=None, tvc=None, band=DELAY_BAND):
    """The delay the linear closed loop tracks with [s]: the slope of the diagonal terms' phase
    over ``band``, averaged over the six DOFs. A reference source that offers the reference this
    much early (``SixDofMotion.preview``) takes it back, as ``GroundMotion.preview`` does the
    uniaxial designs' delay.

    Parameters
    ----------
    model : SixDofModel
    dt : float
        Control period [s].
    adc, tvc : ADCDesign or TVCDesign
        Exactly one.
    band : tuple of float
        [Hz].

    Returns
    -------
    float
    """
    f = np.linspace(band[0], band[1], 40)
    H = closed_loop_frf(model, f, dt, adc=adc, tvc=tvc)
    w = 2.0 * np.pi * f
    return float(np.mean([-np.polyfit(w, np.unwrap(np.angle(H[:, j, j])), 1)[0] for j in range(6)]))


__all__ = ["blend_crossover", "ADCDesign", "TVCDesign", "design_adc", "design_tvc", "dof_model", "plant_frf",
           "closed_loop_frf", "tracking_delay"]
