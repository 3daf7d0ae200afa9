r"""Analytic linear models of the uniaxial table (Nakata 2010, eqs. 8-14), built with python-control.

:func:`nakata_tfs` writes the open-loop transfer functions exactly as eqs. (12)-(13), generalized by
the guide damping :math:`c_t` (they reduce to the paper's form for :math:`c_t = 0`):

.. math::
    H_{x_a u} &= \frac{k_v}{s\,G_v^{-1}(s)}\,\frac{N(s)}{A N(s) + (k_e + k_1 s)(m_t s + c_t) Z_b(s)} \\
    H_{a_t u} &= \frac{k_v\, s\, Z_b(s)}{G_v^{-1}(s)\,[A N(s) + (k_e + k_1 s)(m_t s + c_t) Z_b(s)]}

with :math:`Z_b = m_b s^2 + c_b s + k_b`, :math:`N = (m_t+m_b)s^2 + (c_b+c_t)s + k_b` and the valve
:math:`G_v = 1/(1+\tau s)` (eq. 1) or :math:`\omega_v^2/(s^2+2\xi_v\omega_v s+\omega_v^2)`.
:func:`linear_ss` is an independent state-space form of the same physics (used to cross-check).
"""
import math

import control
import numpy as np

from ..models.hydraulics import ActuatorParams
from ..models.uniaxial import UniaxialParams, nakata_polynomials


def _valve_den(act):
    if int(act.valve_order) == 1:
        return np.array([act.tau, 1.0]), np.array([1.0])
    w = 2 * math.pi * act.f_v
    return np.array([1.0 / w ** 2, 2 * act.zeta_v / w, 1.0]), np.array([1.0])


def nakata_tfs(act=None, plat=None):
    """Open-loop transfer functions of the bare table (no specimen).

    Parameters
    ----------
    act : ActuatorParams
    plat : UniaxialParams

    Returns
    -------
    dict
        ``"xa_u"``: valve command [V] to actuator displacement [m] (eq. 12);
        ``"at_u"``: valve command [V] to table acceleration [m/s2] (eq. 13);
        ``"D"``: the polynomial :math:`\bar D(s)` of eq. 14 (numpy poly1d, generalized by c_t).
    """
    act = act or ActuatorParams()
    plat = plat or UniaxialParams()
    c = nakata_polynomials(act, plat)
    xa_u = control.tf(*c["xa_u"])
    at_u = control.tf(*c["at_u"])
    D = np.poly1d(c["D"])
    return {"xa_u": xa_u, "at_u": at_u, "D": D}


def actuator_ss(act):
    """Linear actuator: states [xv, (xvd,) pL], inputs [u, va], output Fa [N]."""
    c = 4.0 * act.beta / act.Vt
    if int(act.valve_order) == 1:
        A = [[-1.0 / act.tau, 0.0], [c * act.kv, -c * act.Cl]]
        B = [[1.0 / act.tau, 0.0], [0.0, -c * act.A]]
        C = [[0.0, act.A]]
    else:
        w, z = 2 * math.pi * act.f_v, act.zeta_v
        A = [[0.0, 1.0, 0.0], [-w * w, -2 * z * w, 0.0], [c * act.kv, 0.0, -c * act.Cl]]
        B = [[0.0, 0.0], [w * w, 0.0], [0.0, -c * act.A]]
        C = [[0.0, 0.0, act.A]]
    return control.ss(A, B, C, np.zeros((1, 2)))


def platform_ss(plat):
    """Linear platform: states [xt, vt, xb, vb], input Fa [N], outputs [xa, va, at]."""
    mt, ct, mb, cb, kb = plat.mt, plat.ct, plat.mb, plat.cb, plat.kb
    A = [[0, 1, 0, 0], [0, -ct / mt, 0, 0], [0, 0, 0, 1], [0, 0, -kb / mb, -cb / mb]]
    B = [[0], [1 / mt], [0], [-1 / mb]]
    C = [[1, 0, -1, 0], [0, 1, 0, -1], [0, -ct / mt, 0, 0]]
    D = [[0], [0], [1 / mt]]
    return control.ss(A, B, C, D)


def linear_ss(act=None, plat=None):
    """Monolithic linear model, input u [V], outputs [xa [m], at [m/s2]]."""
    act = act or ActuatorParams()
    plat = plat or UniaxialParams()
    a = actuator_ss(act)
    p = platform_ss(plat)
    # actuator inputs: u (external), va (platform output 1); platform input Fa (actuator output 0)
    sys = control.interconnect(
        [control.ss(a.A, a.B, a.C, a.D, inputs=["u", "va"], outputs=["Fa"], name="act"),
         control.ss(p.A, p.B, p.C, p.D, inputs=["Fa"], outputs=["xa", "va", "at"], name="plat")],
        inplist=["u"], outlist=["xa", "at"])
    return sys


def oil_column_mode(sys_or_poles, f_range=(15.0, 80.0)):
    """Frequency [Hz] and damping ratio of the oil-column mode among the poles of a model."""
    poles = sys_or_poles.poles() if hasattr(sys_or_poles, "poles") else np.asarray(sys_or_poles)
    cand = [p for p in poles if p.imag > 0 and f_range[0] <= abs(p) / (2 * math.pi) <= f_range[1]]
    if not cand:
        raise ValueError("no oscillatory pole in the oil-column band")
    # the oil column is the mode with the most table participation: the lowest such mode
    p = min(cand, key=lambda q: abs(q))
    return abs(p) / (2 * math.pi), -p.real / abs(p)
