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
from .jit import array_property, c_entry, compiled, constants, kernel, state_array
from .hydraulics import EndStop, count_hit, end_stop_force
from .sensors import BLOCK, draw_noise, noise_slots, quantize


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


#: The table's array (:attr:`UniaxialPlatform.io`), which its compiled step reads and writes: the
#: forces held over a step, the outputs, the state, the sensors' noise, and the constants.
FA, FS = 0, 1                                                  # inputs [N]
XT_O, VT_O, XB_O, VB_O, XA_O, VA_O, XAM_O, FST_O, AT_O, ATM_O = range(2, 12)  # the outputs
XT, VT, XB, VB, FA_H, FS_H, CONTACT, HITS = range(12, 20)      # the state (FA_H, FS_H: the last step's forces)
N0 = 20                                                        # the sensors' noise (sensors.noise_slots)
NX, NA, KX, KA, NOISE_I, PENDING, NOISE_DT, RMS_X, RMS_A = noise_slots(N0, 1)
RES_X, RES_A, HMAX, HALT = range(29, 33)
C0 = 33                                                        # the constants of uniaxial_rk4 (10)
BX = C0 + 10                                                   # the sensors' noise blocks (sensors.BLOCK each)
BA = BX + BLOCK
IO_SIZE = BA + BLOCK

#: flags :func:`platform_step` returns
END_STOP = 1    #: the actuator reached an end stop in this step (with ``io[HALT]``: nothing drawn after it)
NOISE_DUE = 2   #: a noise block ran out: ``io[PENDING]`` samples are still to draw (by Python)
NON_FINITE = 4  #: the state is no longer finite


@kernel()
def platform_outputs(io):
    """The outputs of the table's array ``io`` from its state, noise and current forces."""
    xt, vt, xb, vb = io[XT], io[VT], io[XB], io[VB]
    xa, va = xt - xb, vt - vb
    k = io[C0:C0 + 10]
    io[XT_O], io[VT_O], io[XB_O], io[VB_O], io[XA_O], io[VA_O] = xt, vt, xb, vb, xa, va
    y = xa + io[NX]
    io[XAM_O] = quantize(y, io[RES_X]) if io[RES_X] > 0.0 else y
    io[FST_O] = end_stop_force(xa, va, k[7], k[8], k[9])
    at = _acc(xt, vt, xb, vb, io[FA], io[FS], k)[0]
    io[AT_O] = at
    y = at + io[NA]
    io[ATM_O] = quantize(y, io[RES_A]) if io[RES_A] > 0.0 else y


def _step_example():
    return 0.0, 2.5e-4, UniaxialPlatform().io


@kernel(example=_step_example)
def platform_step(t, h, io):
    """One step from ``t`` of ``h`` [s] of the table whose array is ``io``, its forces held over the
    step; the sensors' noise drawn at the step's end (one sample per step, or with ``io[NOISE_DT]``
    > 0 one per grid point passed).

    Returns
    -------
    int
        END_STOP, NOISE_DUE and NON_FINITE, as they happened.
    """
    flags = 0
    fa, fs = io[FA], io[FS]
    io[FA_H], io[FS_H] = fa, fs
    k = io[C0:C0 + 10]
    n = max(1, int(math.ceil(h / io[HMAX] - 1e-9)))
    xt, vt, xb, vb = uniaxial_rk4(h, n, io[XT], io[VT], io[XB], io[VB], fa, fs, k)
    io[XT], io[VT], io[XB], io[VB] = xt, vt, xb, vb
    if count_hit(io, abs(xt - xb) > k[7], CONTACT, HITS):
        flags |= END_STOP
    # a halting hit refuses the step: nothing more is drawn
    if not (flags and io[HALT] != 0.0) and draw_noise(t + h, io, N0, 1, BX, BA) > 0.0:
        flags |= NOISE_DUE
    platform_outputs(io)
    if not math.isfinite(xt + vt + xb + vb):
        flags |= NON_FINITE
    return flags


carray = None  # numba.carray, bound when the C entry below is compiled (shakefmu.models.jit.c_address)


@kernel()
def platform_outputs_tick(t, h, io):
    """:func:`platform_outputs` in the form of a step kernel (``t``, ``h`` unused)."""
    platform_outputs(io)
    return 0


@c_entry(platform_step)
def platform_step_c(t, h, io, n):
    """:func:`platform_step` as a C function of the array's address and length (for an FMU's binary)."""
    return platform_step(t, h, carray(io, n))


@c_entry(platform_outputs_tick)
def platform_outputs_c(t, h, io, n):
    """:func:`platform_outputs` as a C function (the binary's reads after new forces)."""
    return platform_outputs_tick(t, h, carray(io, n))


class UniaxialPlatform:
    """Table + base support integrated by RK4 with the forces held over each step.

    Parameters
    ----------
    params : UniaxialParams
    io : numpy.ndarray or list or None
        The array to keep the forces, outputs, state and sensor noise in (see ``IO_SIZE``; an FMU
        adapter's, which its binary steps); None: one of its own (no sensor noise).
    """

    def __init__(self, params=None, io=None):
        self.p = (params or UniaxialParams()).validate()
        self.stop = EndStop(0.5 * self.p.stroke, self.p.k_stop, self.p.c_stop)
        self._k = self.kernel_constants()
        self.io = io if io is not None else state_array(IO_SIZE)
        io = self.io
        io[C0:C0 + 10] = list(self._k)
        io[HMAX] = self.p.h_max
        io[KX] = io[KA] = float(BLOCK)  # no block drawn yet
        self._step = compiled(platform_step)
        self._outputs = compiled(platform_outputs)
        self.reset()

    def kernel_constants(self):
        """The constants of :func:`uniaxial_rk4` (an array compiled, a tuple of floats uncompiled)."""
        p = self.p
        k = (p.ct, p.Fc, p.v_eps, p.mt, p.cb, p.kb, p.mb, self.stop.half_stroke, self.stop.k, self.stop.c)
        return constants(k)

    def reset(self):
        io = self.io
        io[XT] = io[VT] = io[XB] = io[VB] = 0.0
        io[FA_H] = io[FS_H] = 0.0
        io[CONTACT] = 0.0
        self._outputs(io)

    xt = array_property(XT, "table displacement [m]")
    vt = array_property(VT, "table velocity [m/s]")
    xb = array_property(XB, "base displacement [m]")
    vb = array_property(VB, "base velocity [m/s]")
    Fa = array_property(FA_H, "actuator force held over the last step [N]")
    Fs = array_property(FS_H, "specimen shear held over the last step [N]")
    in_contact = array_property(CONTACT, "the actuator is on an end stop", lambda x: bool(x != 0.0))
    stop_hits = array_property(HITS, "end-stop hits so far", int)

    def get_state(self):
        return [self.xt, self.vt, self.xb, self.vb, self.Fa, self.Fs, float(self.in_contact),
                float(self.stop_hits)]

    def set_state(self, s):
        io = self.io
        io[XT], io[VT], io[XB], io[VB], io[FA_H], io[FS_H] = (float(v) for v in s[:6])
        io[CONTACT] = 1.0 if s[6] else 0.0
        io[HITS] = float(int(s[7]))
        self._outputs(io)

    def is_finite(self):
        io = self.io
        return math.isfinite(io[XT] + io[VT] + io[XB] + io[VB])  # (see HydraulicActuator.is_finite)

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

    def step(self, h, Fa, Fs=0.0, t=0.0):
        """Advance by ``h`` [s] with actuator force ``Fa`` and specimen shear ``Fs`` [N] held.

        Returns
        -------
        int
            The flags of :func:`platform_step`.
        """
        io = self.io
        io[FA], io[FS] = Fa, Fs
        return self._step(t, h, io)

    def step_held(self, t, h):
        """:meth:`step` from ``t`` [s] with the forces already in :attr:`io` (as an FMU adapter keeps them)."""
        return self._step(t, h, self.io)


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
