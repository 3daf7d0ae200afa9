r"""Servo-valve controlled, double-acting hydraulic actuator.

Equations
---------
Servo valve, command :math:`u` [V] saturated at :math:`\pm u_{max}`, spool position :math:`x_v` in
volts-equivalent (steady state :math:`x_v = u`):

* first order (Nakata 2010, eq. 1):  :math:`\tau \dot x_v = u - x_v`
* second order (ADC paper, eq. 5):   :math:`\ddot x_v = \omega_v^2 (u - x_v) - 2\xi_v\omega_v \dot x_v`

Linear mode (Nakata eqs. 1-2, linearized about the centre): load pressure :math:`p_L`,

.. math:: \frac{V_t}{4\beta_e}\dot p_L = k_v x_v - A\dot x_a - C_l p_L,\qquad F_a = A p_L

with :math:`k_v = \frac{Q_r}{u_{max}}\sqrt{(P_s-P_r)/\Delta p_r}` and Nakata's
:math:`k_e = C_l/A`, :math:`k_1 = V_t/(4\beta_e A)`.

Nonlinear mode: two chambers with position-dependent volumes
:math:`V_{1,2} = A(L/2 + l_0 \pm x_a)`, turbulent orifice flow through a critically lapped
four-way valve (ADC eqs. 6-8),

.. math::
    Q_1 = K_q x_v \sqrt{P_s - p_1}\;(x_v\ge 0),\quad K_q x_v\sqrt{p_1-P_r}\;(x_v<0)

and likewise for chamber 2, internal leakage :math:`C_l (p_1-p_2)`,
:math:`\dot p_i = \beta_e/V_i\,(\pm Q_i \mp A\dot x_a \mp C_l(p_1-p_2))`, :math:`F_a = A(p_1-p_2)`.
At the centre with :math:`p_1=p_2=(P_s+P_r)/2` it linearizes exactly to the linear mode.

The stroke end stops are contact forces between rod and cylinder; they act on the bodies whose
motion the platform integrates, so :class:`EndStop` is evaluated inside the platform models.
"""
from dataclasses import dataclass, fields
import math

import numpy as np

from .checks import check_all, positive
from .jit import array_property, c_entry, compiled, constants, kernel, state_array
from ..errors import ConfigurationError


@dataclass
class ActuatorParams:
    """Hydraulic actuator parameters (defaults: docs/design.md section 5, JHU-like 27 kN actuator).

    Attributes
    ----------
    A : piston area [m2]
    stroke : total stroke, end stop to end stop [m]
    dead_length : oil column length left in a chamber at the end of stroke [m]
    beta : effective bulk modulus [Pa]
    Ps, Pr : supply and return pressure [Pa]
    Cl : internal leakage coefficient [m3/(s.Pa)]
    Q_rated : rated valve flow [m3/s] at dp_rated total valve drop [Pa] and u_max [V]
    valve_order : 1 (time constant tau [s]) or 2 (f_v [Hz], zeta_v [1])
    linear : linear flow and constant volumes (Nakata's model) instead of the nonlinear model
    h_max : largest internal integration step [s]
    pL0 : load pressure at the start [Pa] (a preloaded actuator holding a static load)
    """

    A: float = 1.31e-3
    stroke: float = 0.152
    dead_length: float = 0.035
    beta: float = 0.7e9
    Ps: float = 20.7e6
    Pr: float = 0.35e6
    Cl: float = 2.0e-12
    Q_rated: float = 38.0 / 60000.0
    dp_rated: float = 6.9e6
    u_max: float = 10.0
    valve_order: int = 1
    tau: float = 0.01
    f_v: float = 100.0
    zeta_v: float = 0.7
    linear: bool = False
    h_max: float = 1.0e-4
    pL0: float = 0.0

    def validate(self):
        """Raise :class:`ConfigurationError` naming the first non-physical parameter."""
        check_all(self, "HydraulicActuator",
                  positives=("A", "stroke", "dead_length", "beta", "Ps", "Q_rated", "dp_rated",
                             "u_max", "tau", "f_v", "h_max"),
                  nonnegatives=("Pr", "Cl", "zeta_v"), finites=("pL0",))
        if abs(self.pL0) >= self.Ps - self.Pr:
            raise ConfigurationError(f"HydraulicActuator: initial load pressure pL0={self.pL0} Pa must be within "
                                     f"+-(Ps - Pr) = +-{self.Ps - self.Pr} Pa")
        if self.Pr >= self.Ps:
            raise ConfigurationError(
                f"HydraulicActuator: return pressure Pr={self.Pr} Pa must be below supply Ps={self.Ps} Pa")
        if int(self.valve_order) not in (1, 2):
            raise ConfigurationError(
                f"HydraulicActuator: parameter 'valve_order' must be 1 or 2, got {self.valve_order}")
        return self

    @property
    def Vt(self):
        """Total oil volume of both chambers at the centre [m3]."""
        return self.A * (self.stroke + 2.0 * self.dead_length)

    @property
    def kv(self):
        """Linearized valve flow gain at zero load [m3/(s.V)]."""
        return self.Q_rated / self.u_max * math.sqrt((self.Ps - self.Pr) / self.dp_rated)

    @property
    def ke(self):
        """Nakata's flow-force coefficient C_l / A [m3/(s.N)]."""
        return self.Cl / self.A

    @property
    def k1(self):
        """Nakata's compressibility coefficient V_t / (4 beta A) [m3/N]."""
        return self.Vt / (4.0 * self.beta * self.A)

    @property
    def F_max(self):
        """Stall force A (Ps - Pr) [N]."""
        return self.A * (self.Ps - self.Pr)


@dataclass
class EndStop:
    """Stiff, damped stroke end stop acting on the actuator displacement.

    Attributes
    ----------
    half_stroke : free travel either side of the centre [m]
    k : contact stiffness [N/m]
    c : contact damping [N.s/m] (acts only while in contact and compressing)
    """

    half_stroke: float = 0.076
    k: float = 1.0e8
    c: float = 2.0e5

    def force(self, xa, va):
        """Contact force pushing the piston back towards the centre [N] (>0 pushes xa up)."""
        return end_stop_force(xa, va, self.half_stroke, self.k, self.c)


@kernel()
def end_stop_force(xa, va, half_stroke, k, c):
    """:meth:`EndStop.force` of an end stop at +-``half_stroke`` [m], stiffness ``k`` [N/m], damping
    ``c`` [N.s/m]."""
    e = abs(xa) - half_stroke
    if e <= 0.0:
        return 0.0
    if xa > 0.0:
        return -max(0.0, k * e + c * va)
    return max(0.0, k * e - c * va)


@kernel()
def count_hit(io, contact, contact_slot, hits_slot):
    """Whether ``contact`` (an end stop is in contact now) is a new hit, counted in ``io[hits_slot]``;
    ``io[contact_slot]`` keeps whether there was contact (1.0) for the next step."""
    hit = contact and io[contact_slot] == 0.0
    if hit:
        io[hits_slot] += 1.0
    io[contact_slot] = 1.0 if contact else 0.0
    return hit


DP_LAM = 1.0e4  #: below this pressure drop [Pa] the orifice flow is laminar (linear)


@kernel()
def _sqrt_signed(dp):
    """sign(dp) sqrt(|dp|), laminar (linear) below DP_LAM [Pa] so the derivative stays finite."""
    if dp >= DP_LAM:
        return math.sqrt(dp)
    if dp <= -DP_LAM:
        return -math.sqrt(-dp)
    return dp / math.sqrt(DP_LAM)


@kernel()
def _deriv(xv, xvd, p1, p2, u, xa, va, k):
    """Time derivatives of (xv, xvd, p1, p2) of the nonlinear model; ``k`` as HydraulicActuator._k."""
    tau, w2, c2, Kq, Ps, Pr, Cl, A, beta, V0, Vmin = k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8], k[9], \
        k[10], k[11]
    if k[0] == 1.0:
        dxv = (u - xv) / tau
        dxvd = 0.0
    else:
        dxv = xvd
        dxvd = w2 * (u - xv) - c2 * xvd
    if xv >= 0.0:
        q1 = Kq * xv * _sqrt_signed(Ps - p1)
        q2 = Kq * xv * _sqrt_signed(p2 - Pr)
    else:
        q1 = Kq * xv * _sqrt_signed(p1 - Pr)
        q2 = Kq * xv * _sqrt_signed(Ps - p2)
    ql = Cl * (p1 - p2)
    V1 = V0 + A * xa
    V2 = V0 - A * xa
    V1 = V1 if V1 > Vmin else Vmin
    V2 = V2 if V2 > Vmin else Vmin
    av = A * va
    dp1 = beta / V1 * (q1 - av - ql)
    dp2 = beta / V2 * (-q2 + av + ql)
    return dxv, dxvd, dp1, dp2


def _rk4_example():
    return 2.5e-4, 3, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0e7, 1.0e7, HydraulicActuator().kernel_constants()


@kernel(example=_rk4_example)
def actuator_rk4(h, n, u, xa, va, xv, xvd, p1, p2, k):
    """``n`` RK4 substeps over ``h`` [s] of the nonlinear model with u, xa, va held.

    Returns
    -------
    tuple
        (xv, xvd, p1, p2, cavitated): the new state, and whether a chamber pressure had to be clamped
        at zero (the orifice model holds only for non-negative absolute pressure).
    """
    dt = h / n
    h2 = 0.5 * dt
    s = dt / 6.0
    cav = False
    for _ in range(n):
        a1, b1, c1, d1 = _deriv(xv, xvd, p1, p2, u, xa, va, k)
        a2, b2, c2, d2 = _deriv(xv + h2 * a1, xvd + h2 * b1, p1 + h2 * c1, p2 + h2 * d1, u, xa, va, k)
        a3, b3, c3, d3 = _deriv(xv + h2 * a2, xvd + h2 * b2, p1 + h2 * c2, p2 + h2 * d2, u, xa, va, k)
        a4, b4, c4, d4 = _deriv(xv + dt * a3, xvd + dt * b3, p1 + dt * c3, p2 + dt * d3, u, xa, va, k)
        xv = xv + s * (a1 + 2 * a2 + 2 * a3 + a4)
        xvd = xvd + s * (b1 + 2 * b2 + 2 * b3 + b4)
        p1 = p1 + s * (c1 + 2 * c2 + 2 * c3 + c4)
        p2 = p2 + s * (d1 + 2 * d2 + 2 * d3 + d4)
        if p1 < 0.0 or p2 < 0.0:
            cav = True
            p1 = max(p1, 0.0)
            p2 = max(p2, 0.0)
    return xv, xvd, p1, p2, cav


#: The actuator's array (:attr:`HydraulicActuator.io`), which its compiled step reads and writes:
#: the inputs held over a step, the outputs, the state, and the constants. An FMU's binary steps an
#: actuator by handing :func:`actuator_step` this array, with no Python in between.
U, XA, VA = 0, 1, 2                                 # valve command [V], piston motion [m, m/s]
FA, PL_OUT, P1_OUT, P2_OUT, XV_OUT = 3, 4, 5, 6, 7  # the outputs [N, Pa, Pa, Pa, V]
XV, XVD, P1, P2, PL, CAV = 8, 9, 10, 11, 12, 13     # the state (CAV: 1.0 once a pressure was clamped)
QUIET = 14                                          # step flags already reported (see actuator_step)
LINEAR, UMAX, HMAX, HALF, AREA, ZOH_H = 15, 16, 17, 18, 19, 20  # ZOH_H: the step of the matrices below
AD, BD = 21, 30                                     # the linear model's ZOH matrices (3 x 3, 3 x 2), row-major
K0 = 36                                             # the constants of actuator_rk4 (12)
IO_SIZE = K0 + 12

#: flags :func:`actuator_step` returns
BEYOND_STROKE = 1  #: the piston displacement input is beyond an end stop
CAVITATION = 2     #: a chamber pressure reached zero and was clamped
NON_FINITE = 4     #: the state is no longer finite
NEW_ZOH = 8        #: the linear model needs its matrices for this step size; nothing was done
_REPORTED_ONCE = BEYOND_STROKE | CAVITATION


@kernel()
def actuator_outputs(io):
    """The outputs of the actuator's array ``io`` from its state."""
    pl = io[PL] if io[LINEAR] != 0.0 else io[P1] - io[P2]
    io[FA] = io[AREA] * pl
    io[PL_OUT] = pl
    io[P1_OUT] = io[P1]
    io[P2_OUT] = io[P2]
    io[XV_OUT] = io[XV]


def _step_example():
    return 2.5e-4, HydraulicActuator().io


@kernel(example=_step_example)
def actuator_step(h, io):
    """One step of ``h`` [s] of the actuator whose array is ``io``, its inputs held over the step.

    Returns
    -------
    int
        The flags of what happened that the caller reports (BEYOND_STROKE, CAVITATION, NON_FINITE),
        less those already reported (``io[QUIET]``); or NEW_ZOH alone, with nothing done.
    """
    flags = 0
    if io[LINEAR] != 0.0 and io[ZOH_H] != h:
        return NEW_ZOH
    umax = io[UMAX]
    u = io[U]
    u = umax if u > umax else (-umax if u < -umax else u)
    xa = io[XA]
    va = io[VA]
    if abs(xa) > io[HALF]:
        flags |= BEYOND_STROKE
    if io[LINEAR] != 0.0:
        # the exact zero-order hold of the linear model: x = [xv, pL] or [xv, xvd, pL]
        if io[K0] == 1.0:
            x0, x1 = io[XV], io[PL]
            io[XV] = io[AD] * x0 + io[AD + 1] * x1 + io[BD] * u + io[BD + 1] * va
            io[PL] = io[AD + 2] * x0 + io[AD + 3] * x1 + io[BD + 2] * u + io[BD + 3] * va
        else:
            x0, x1, x2 = io[XV], io[XVD], io[PL]
            n0 = io[AD] * x0 + io[AD + 1] * x1 + io[AD + 2] * x2 + io[BD] * u + io[BD + 1] * va
            n1 = io[AD + 3] * x0 + io[AD + 4] * x1 + io[AD + 5] * x2 + io[BD + 2] * u + io[BD + 3] * va
            n2 = io[AD + 6] * x0 + io[AD + 7] * x1 + io[AD + 8] * x2 + io[BD + 4] * u + io[BD + 5] * va
            io[XV], io[XVD], io[PL] = n0, n1, n2
    else:
        n = max(1, int(math.ceil(h / io[HMAX] - 1e-9)))
        xv, xvd, p1, p2, cav = actuator_rk4(h, n, u, xa, va, io[XV], io[XVD], io[P1], io[P2], io[K0:IO_SIZE])
        io[XV], io[XVD], io[P1], io[P2] = xv, xvd, p1, p2
        if cav:
            io[CAV] = 1.0
    if io[CAV] != 0.0:
        flags |= CAVITATION
    actuator_outputs(io)
    if not math.isfinite(io[XV] + io[XVD] + io[P1] + io[P2] + io[PL]):
        flags |= NON_FINITE
    return flags & ~int(io[QUIET])


carray = None  # numba.carray, bound when the C entry below is compiled (shakefmu.models.jit.c_address)


@kernel()
def actuator_tick(t, h, io):
    """:func:`actuator_step` from ``t`` [s] (which the actuator does not use)."""
    return actuator_step(h, io)


@c_entry(actuator_tick)
def actuator_step_c(t, h, io, n):
    """:func:`actuator_step` as a C function of the array's address and length (for an FMU's binary)."""
    return actuator_tick(t, h, carray(io, n))


class HydraulicActuator:
    """Servo valve + double-acting actuator, integrated with inputs held over each step.

    Parameters
    ----------
    params : ActuatorParams
    io : numpy.ndarray or list or None
        The array to keep the inputs, outputs and state in (see ``IO_SIZE``; an FMU adapter's, which
        its binary steps); None: one of its own.
    """

    def __init__(self, params=None, io=None):
        self.p = (params or ActuatorParams()).validate()
        p = self.p
        self.order = int(p.valve_order)
        self.linear = bool(p.linear)
        self._wv = 2.0 * math.pi * p.f_v
        self._Kq = p.Q_rated / (p.u_max * math.sqrt(p.dp_rated / 2.0))
        self._V0 = p.A * (0.5 * p.stroke + p.dead_length)
        self._Vmin = 0.05 * p.A * p.dead_length
        self._k = self.kernel_constants()
        self.io = io if io is not None else state_array(IO_SIZE)
        io = self.io
        io[LINEAR], io[UMAX], io[HMAX], io[HALF], io[AREA] = float(self.linear), p.u_max, p.h_max, 0.5 * p.stroke, p.A
        io[ZOH_H] = 0.0
        io[K0:IO_SIZE] = list(self._k)
        self._step = compiled(actuator_step)
        self._outputs = compiled(actuator_outputs)
        self.reset()

    def kernel_constants(self):
        """The constants of :func:`actuator_rk4`: a float64 array for the compiled kernel, a tuple of
        floats for the uncompiled one (indexing a tuple gives floats, an array numpy scalars)."""
        p = self.p
        k = (float(self.order), p.tau, self._wv * self._wv, 2.0 * p.zeta_v * self._wv, self._Kq, p.Ps, p.Pr,
             p.Cl, p.A, p.beta, self._V0, self._Vmin)
        return constants(k)

    # -- state -----------------------------------------------------------------------------------
    def reset(self):
        """Rest at the centre: chambers at (Ps + Pr) / 2 -+ pL0 / 2 (pL = pL0), the spool at
        :attr:`rest_opening`, where its flow makes up the leakage at pL0 (closed when pL0 = 0)."""
        io = self.io
        pm = 0.5 * (self.p.Ps + self.p.Pr)
        io[XV], io[XVD] = self.rest_opening, 0.0
        io[P1], io[P2] = pm + 0.5 * self.p.pL0, pm - 0.5 * self.p.pL0
        io[PL], io[CAV] = self.p.pL0, 0.0
        self._outputs(io)

    @property
    def rest_opening(self):
        """Spool opening [V] that holds the load pressure pL0 against the leakage with the piston at
        rest: C_l pL0 = K_q x_v sqrt((Ps - Pr - |pL0|) / 2) (orifice flow, both chambers alike), or
        C_l pL0 = k_v x_v (linear flow). A preloaded actuator holds its load with the valve open, so
        a closed spool at the start would let the load sink until the controller opens it."""
        p = self.p
        if p.pL0 == 0.0 or p.Cl == 0.0:
            return 0.0
        if self.linear:
            return p.Cl * p.pL0 / p.kv
        return p.Cl * p.pL0 / (self._Kq * math.sqrt(0.5 * (p.Ps - p.Pr - abs(p.pL0))))

    xv = array_property(XV, "spool position [V]")
    xvd = array_property(XVD, "spool velocity [V/s] (second-order valve)")
    p1 = array_property(P1, "chamber 1 pressure [Pa]")
    p2 = array_property(P2, "chamber 2 pressure [Pa]")
    pL = array_property(PL, "load pressure of the linear model [Pa]")
    cavitation = property(lambda self: bool(self.io[CAV] != 0.0), doc="a chamber pressure was clamped at zero")

    def get_state(self):
        """Internal state as a list of floats (exact round trip with :meth:`set_state`)."""
        return [float(x) for x in self.io[XV:CAV + 1]]

    def set_state(self, s):
        io = self.io
        io[XV], io[XVD], io[P1], io[P2], io[PL] = (float(v) for v in s[:5])
        io[CAV] = 1.0 if s[5] else 0.0
        self._outputs(io)

    @property
    def load_pressure(self):
        """p1 - p2 (nonlinear) or pL (linear) [Pa]."""
        return float(self.io[PL_OUT])

    @property
    def force(self):
        """Hydraulic force on the rod [N]."""
        return float(self.io[FA])

    def is_finite(self):
        # one test for all: a sum of finite values is finite, and a NaN or an infinity carries through
        io = self.io
        return math.isfinite(io[XV] + io[XVD] + io[P1] + io[P2] + io[PL])

    # -- stepping --------------------------------------------------------------------------------
    def step(self, h, u, xa, va):
        """Advance by ``h`` [s] with valve command ``u`` [V] and piston motion ``xa`` [m],
        ``va`` [m/s] held over the step.

        Returns
        -------
        int
            The flags of :func:`actuator_step` (what the caller may want to report).
        """
        io = self.io
        io[U], io[XA], io[VA] = u, xa, va
        return self.step_held(h)

    def step_held(self, h):
        """:meth:`step` with the inputs already in :attr:`io` (as an FMU adapter keeps them)."""
        flags = self._step(h, self.io)
        if flags == NEW_ZOH:
            self.zoh_matrices(h)
            flags = self._step(h, self.io)
        return flags

    def _linear_matrices(self):
        """Continuous linear model x' = Ac x + Bc [u, va], x = [xv, (xvd,) pL]."""
        p = self.p
        c = 4.0 * p.beta / p.Vt
        if self.order == 1:
            Ac = np.array([[-1.0 / p.tau, 0.0], [c * p.kv, -c * p.Cl]])
            Bc = np.array([[1.0 / p.tau, 0.0], [0.0, -c * p.A]])
        else:
            w, z = self._wv, p.zeta_v
            Ac = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * z * w, 0.0], [c * p.kv, 0.0, -c * p.Cl]])
            Bc = np.array([[0.0, 0.0], [w * w, 0.0], [0.0, -c * p.A]])
        return Ac, Bc

    def zoh_matrices(self, h):
        """Put the exact zero-order-hold discretization of the linear model for the step ``h`` [s]
        into :attr:`io` (computed when the step size changes)."""
        Ac, Bc = self._linear_matrices()
        n, m = Bc.shape
        M = np.zeros((n + m, n + m))
        M[:n, :n] = Ac
        M[:n, n:] = Bc
        from scipy.linalg import expm  # only the linear model needs it: keep scipy out of start-up
        E = expm(M * h)
        io = self.io
        io[AD:AD + n * n] = E[:n, :n].ravel().tolist()
        io[BD:BD + n * m] = E[:n, n:].ravel().tolist()
        io[ZOH_H] = h

    def derivative(self, xv, xvd, p1, p2, u, xa, va):
        """Time derivatives of (xv, xvd, p1, p2) of the nonlinear model for command ``u`` [V] and piston
        motion ``xa`` [m], ``va`` [m/s] (for linearizations and checks)."""
        return compiled(_deriv)(float(xv), float(xvd), float(p1), float(p2), float(u), float(xa), float(va),
                                self._k)


def params_from_dict(cls, values, owner):
    """Build a parameter dataclass from ``values``, naming any unknown key."""
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ConfigurationError(f"{owner}: unknown parameter(s) {', '.join(unknown)}")
    return cls(**values)


__all__ = ["ActuatorParams", "HydraulicActuator", "EndStop", "params_from_dict", "positive"]
