r"""Uniaxial shake table: table on guides, actuator, and a compliant base support.

Equations (Nakata 2010 eqs. 4-6, with guide friction added):

.. math::
    m_t \ddot x_t &= F_a + F_s - c_t \dot x_t - F_c \tanh(\dot x_t / v_\epsilon) + F_{stop} \\
    m_b \ddot x_b &= -F_a - c_b \dot x_b - k_b x_b - F_{stop} \\
    x_a &= x_t - x_b

:math:`F_s` is the base shear of the specimen on the table, :math:`F_{stop}` the end-stop contact
force between rod and cylinder (:class:`~shakefmu.models.hydraulics.EndStop`).

Base support defaults (not in the paper, chosen as a plausible lab installation): a 1 t reaction
mass (cylinder mount) on a stiff isolated foundation, kb = 1e9 N/m (159 Hz alone) with 5 % damping
(cb = 1e5 N.s/m). With them the bare-table oil column sits at 39.8 Hz with 4.19 % damping.
"""
from dataclasses import dataclass
import math

from .checks import check_all
from .jit import compiled, constants, kernel
from .hydraulics import EndStop, end_stop_force


@dataclass
class UniaxialParams:
    """Uniaxial platform parameters (defaults: docs/design.md section 5).

    Attributes
    ----------
    mt : table + piston rod mass [kg]
    ct : guide viscous damping [N.s/m]
    Fc : guide Coulomb friction [N] (smoothed with v_eps [m/s])
    mb, kb, cb : base support mass [kg], stiffness [N/m], damping [N.s/m] (Nakata eq. 5)
    stroke : total actuator stroke [m]; end stops at +-stroke/2
    k_stop, c_stop : end-stop contact stiffness [N/m] and damping [N.s/m]
    h_max : largest internal integration step [s]
    """

    mt: float = 260.0
    ct: float = 500.0
    Fc: float = 0.0
    v_eps: float = 1.0e-3
    mb: float = 1000.0
    kb: float = 1.0e9
    cb: float = 1.0e5
    stroke: float = 0.152
    k_stop: float = 1.0e8
    c_stop: float = 2.0e5
    h_max: float = 1.0e-4

    def validate(self):
        check_all(self, "UniaxialPlatform",
                  positives=("mt", "mb", "kb", "stroke", "v_eps", "h_max", "k_stop"),
                  nonnegatives=("ct", "Fc", "cb", "c_stop"))
        return self


@kernel()
def _acc(xt, vt, xb, vb, Fa, Fs, k):
    """Table and base acceleration [m/s2]; ``k`` as UniaxialPlatform._k."""
    ct, Fc, v_eps, mt, cb, kb, mb, half = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]
    fst = end_stop_force(xt - xb, vt - vb, half, k[8], k[9]) if abs(xt - xb) > half else 0.0
    fr = ct * vt
    if Fc > 0.0:
        fr += Fc * math.tanh(vt / v_eps)
    at = (Fa + Fs - fr + fst) / mt
    ab = (-Fa - cb * vb - kb * xb - fst) / mb
    return at, ab


def _rk4_example():
    return 2.5e-4, 3, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, UniaxialPlatform().kernel_constants()


@kernel(example=_rk4_example)
def uniaxial_rk4(h, n, xt, vt, xb, vb, Fa, Fs, k):
    """``n`` RK4 substeps over ``h`` [s] with the forces Fa, Fs [N] held; returns (xt, vt, xb, vb)."""
    dt = h / n
    h2 = 0.5 * dt
    s = dt / 6.0
    for _ in range(n):
        x0, v0, y0, w0 = xt, vt, xb, vb
        a1, b1 = _acc(x0, v0, y0, w0, Fa, Fs, k)
        a2, b2 = _acc(x0 + h2 * v0, v0 + h2 * a1, y0 + h2 * w0, w0 + h2 * b1, Fa, Fs, k)
        v2, w2 = v0 + h2 * a1, w0 + h2 * b1
        a3, b3 = _acc(x0 + h2 * v2, v0 + h2 * a2, y0 + h2 * w2, w0 + h2 * b2, Fa, Fs, k)
        v3, w3 = v0 + h2 * a2, w0 + h2 * b2
        v4, w4 = v0 + dt * a3, w0 + dt * b3
        a4, b4 = _acc(x0 + dt * v3, v4, y0 + dt * w3, w4, Fa, Fs, k)
        xt = x0 + s * (v0 + 2 * v2 + 2 * v3 + v4)
        vt = v0 + s * (a1 + 2 * a2 + 2 * a3 + a4)
        xb = y0 + s * (w0 + 2 * w2 + 2 * w3 + w4)
        vb = w0 + s * (b1 + 2 * b2 + 2 * b3 + b4)
    return xt, vt, xb, vb


class UniaxialPlatform:
    """Table + base support integrated by RK4 with the forces held over each step."""

    def __init__(self, params=None):
        self.p = (params or UniaxialParams()).validate()
        self.stop = EndStop(0.5 * self.p.stroke, self.p.k_stop, self.p.c_stop)
        self._k = self.kernel_constants()
        self._rk4 = compiled(uniaxial_rk4)
        self.stop_hits = 0
        self.reset()

    def kernel_constants(self):
        """The constants of :func:`uniaxial_rk4` (an array compiled, a tuple of floats uncompiled)."""
        p = self.p
        k = (p.ct, p.Fc, p.v_eps, p.mt, p.cb, p.kb, p.mb, self.stop.half_stroke, self.stop.k, self.stop.c)
        return constants(k)

    def reset(self):
        self.xt = self.vt = self.xb = self.vb = 0.0
        self.Fa = self.Fs = 0.0
        self.in_contact = False

    def get_state(self):
        return [self.xt, self.vt, self.xb, self.vb, self.Fa, self.Fs, float(self.in_contact),
                float(self.stop_hits)]

    def set_state(self, s):
        self.xt, self.vt, self.xb, self.vb, self.Fa, self.Fs = (float(v) for v in s[:6])
        self.in_contact = bool(s[6])
        self.stop_hits = int(s[7])

    def is_finite(self):
        return math.isfinite(self.xt + self.vt + self.xb + self.vb)  # (see HydraulicActuator.is_finite)

    @property
    def xa(self):
        return self.xt - self.xb

    @property
    def va(self):
        return self.vt - self.vb

    @property
    def stop_force(self):
        return self.stop.force(self.xt - self.xb, self.vt - self.vb)

    def accelerations(self, Fa=None, Fs=None):
        """Table and base acceleration [m/s2] at the current state for forces Fa, Fs [N]."""
        Fa = self.Fa if Fa is None else Fa
        Fs = self.Fs if Fs is None else Fs
        return _acc(self.xt, self.vt, self.xb, self.vb, Fa, Fs, self._k)

    def step(self, h, Fa, Fs=0.0):
        """Advance by ``h`` [s] with actuator force ``Fa`` and specimen shear ``Fs`` [N] held."""
        self.Fa, self.Fs = Fa, Fs
        n = max(1, int(math.ceil(h / self.p.h_max - 1e-9)))
        self.xt, self.vt, self.xb, self.vb = self._rk4(h, n, self.xt, self.vt, self.xb, self.vb, float(Fa),
                                                       float(Fs), self._k)
        contact = abs(self.xt - self.xb) > self.stop.half_stroke
        if contact and not self.in_contact:
            self.stop_hits += 1
        self.in_contact = contact


def nakata_polynomials(act, plat):
    """Coefficients of Nakata's eqs. (12)-(13) for a bare table (numpy only; descending powers of s).

    Generalized by the guide damping ``ct`` (the paper's form for ct = 0); the valve is first order
    (eq. 1) or second order, as ``act.valve_order`` says.

    Returns
    -------
    dict
        ``"xa_u"``: (num, den) of valve command [V] -> actuator displacement [m], the denominator
        ending in 0 (the integrator); ``"at_u"``: (num, den) of command -> table acceleration
        [m/s2], the numerator ending in 0; ``"D"``: the coefficients of :math:`\\bar D(s)` (eq. 14).
    """
    import numpy as np
    P = np.poly1d
    s = P([1.0, 0.0])
    Zb = P([plat.mb, plat.cb, plat.kb])
    N = P([plat.mt + plat.mb, plat.cb + plat.ct, plat.kb])
    D = act.A * N + P([act.k1, act.ke]) * P([plat.mt, plat.ct]) * Zb
    if int(act.valve_order) == 1:
        Vd = P([act.tau, 1.0])
    else:
        w = 2 * math.pi * act.f_v
        Vd = P([1.0 / w ** 2, 2 * act.zeta_v / w, 1.0])
    return {"xa_u": ((act.kv * N).coeffs.tolist(), (s * Vd * D).coeffs.tolist()),
            "at_u": ((act.kv * s * Zb).coeffs.tolist(), (Vd * D).coeffs.tolist()),
            "D": D.coeffs.tolist()}
