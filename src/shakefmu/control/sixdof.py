r"""Controllers of the 6-DOF table: acceleration decoupling control (ADC) and three-variable control (TVC).

Both read the same signals (measured actuator displacements and accelerations, load pressures, the
task-space reference triple) and command the eight valves; both can derive the reference triple
from the acceleration with TVC's second-order input filter
:math:`r = \ddot r_{in}/(s^2 + 2\xi_0\omega_0 s + \omega_0^2)` (``f0 > 0``) or take the drift-free
triple GroundMotion already provides (``f0 = 0``).

ADC (ADC paper sections II-III, Fig. 6)
---------------------------------------
* pose from the measured lengths by forward kinematics (Fig. 5);
* modal proportional control: :math:`u'_m = P^{-1}(k_p(k_{fd} r - q) + k_{fv}\dot r + k_{fa}\ddot r)`
  with :math:`P` the eigenvectors of :math:`M_t^{-1}J^TJ` (eqs. 14-16);
* inverse actuator dynamics per mode, eq. 17,
  :math:`G_{c,i}(s) = \frac{A}{k_dk_q\lambda_i}(s^2/k_h + s\,k_{ce}/A^2 + \lambda_i)`, made proper
  by a double pole at ``f_c`` (far above the valve) and discretized by pole-zero matching, so that
  its zeros cancel the sampled oil-column poles of every mode exactly;
* :math:`u_a = J P u_m` (eq. 14);
* gravity and Coriolis compensation in joint space (eqs. 9-10):
  :math:`h_a = \Pi A p_L - (J^T)^+ M_t J^+ \ddot l_a`,
  :math:`u_d = G_d(s) h_a = \frac{k_{ce} + V_t s/(4\beta_e)}{A k_d k_q} h_a` (roll-off at ``f_c``).
  With eight actuators :math:`J` is 8x6, so the paper's inverses are pseudo-inverses and
  :math:`\Pi = (J^T)^+ J^T` keeps only the forces that act on the platform: the two internal
  (force-fight) combinations are left to the leakage, which is what damps them.

TVC (ADC paper Fig. 1), per task-space DOF :math:`j`:
:math:`u_j = k_{bf,j}\big[(k_{fd}r + k_{fv}\dot r + k_{fa}\ddot r)_j - (q + k_{bv}\dot q + k_{ba}\ddot q)_j\big]`,
mapped to the valves by :math:`u_a = J u`; :math:`\dot q = J^+\hat{\dot l}` with the actuator
velocities blended from differentiated displacement and integrated acceleration (complementary
filter, crossover ``f_cf``), :math:`\ddot q = J^+\ddot l_a`.

Both can feed back, instead of the raw measured displacement, a complementary estimate that takes
the twice-integrated accelerometer above a crossover ``f_blend`` (the same estimator for both, so
the comparison stays one of control laws).

The model both use is the one of the plant's parameter sets (:class:`SixDofModel`): the work-ready
Jacobian is constant over the small stroke (ADC eq. 3).
"""
from dataclasses import dataclass
import math

import numpy as np

from ..errors import ConfigurationError
from ..models.checks import finite, nonnegative, positive
from ..models.hydraulics import ActuatorParams
from ..models.jit import array_property, c_entry, compiled, kernel
from ..models.sixdof import Geometry, SixDofParams, forward_kinematics
from .lti import (SAMPLED_DT, SAMPLED_MADE, SAMPLED_TS, BiquadBank, biquad_prime, biquad_step, cont2discrete,
                  sample_due)
from .valve import DeltaPCompensation, dp_compensate, pressure_lead

#: The controller's array (:attr:`ADC.io`, :attr:`TVC.io`): the sampled controller's slots
#: (shakefmu.control.lti: made, Ts, dt), the inputs, the outputs and the pose, the configuration and
#: gains, the input filter, the geometry, scratch, the matrices, then the filter banks (each
#: :meth:`BiquadBank.place`'s layout). One layout for both; a slot holds a float.
MADE, TS, DT = SAMPLED_MADE, SAMPLED_TS, SAMPLED_DT
A_REF, V_REF, D_REF, XA_M, AA_M, PL_IN = 3, 9, 15, 21, 29, 37
U, Q = 45, 53
KIND, F0_ON, BLEND_ON, BLEND_PRIMED, DP_ON, P_PRIMED, GRAV, GD_PRIMED = 59, 60, 61, 62, 63, 64, 65, 66
UMAX, DP, RMAX, KP, KFD, KFV, KFA, AREA = 67, 68, 69, 70, 71, 72, 73, 74
IF_W, IF_C, IF_AD, IF_BD, IF_X = 75, 76, 77, 81, 83  # the input filter: w, c, Ad (2x2), Bd (2), x (2x6)
GEO = 95  # geometry_constants: U (24), B (24), l0 (8)
R, RD, RDD, LM, QN, XFB, T6A, T6B, T8A, T8B, HA, HI, UA = 151, 157, 163, 169, 177, 183, 191, 197, 203, 211, 219, 227, 235
# ADC: P^-1 (6x6), J P (8x6), the projector (8x8), the joint inertia (8x8); TVC: J^+ (6x8), J (8x6), gains (6x6)
PINV, JPM, PROJ, INERTIA = 243, 279, 327, 391
JPINV, JMAT, GAINS = 243, 291, 339
#: the banks: the displacement estimate's two, the pressure lead's two, then ADC's G_c and G_d or
#: TVC's velocity estimate's two (8 channels each, G_c 6)
B_BLEND0, B_BLEND1, B_LEAD0, B_LEAD1, B_1, B_2 = 455, 519, 583, 647, 711, 775
#: the Gauss-Newton steps of the pose a sample takes (a slot, not a constant: see :func:`_bank`)
FK_ITERS = 839
IO_SIZE = 840
#: the kinds (slot KIND)
K_ADC, K_TVC = 0.0, 1.0
#: the step's flags: nothing done, Python takes the step (the first, or a changed rate); the pose
#: not found from the lengths (the sample is refused)
NEED_PYTHON, NO_POSE = 1, 2


class SixDofModel:
    """The linear model of ADC eqs. 1-17 from the platform and actuator parameter sets.

    Attributes
    ----------
    J : work-ready Jacobian (8x6) [m/m, m/rad]
    Mt : task-space inertia at the control point (6x6) [kg, kg.m, kg.m2]
    lam : eigenvalues of Mt^-1 J^T J (6) [1/kg, 1/(kg.m2)]
    P, Pinv : modal matrix (eigenvectors as columns) and its inverse
    A : piston area [m2]; kv : valve flow gain k_d k_q [m3/(s.V)]; kce : flow-pressure coefficient
        [m3/(s.Pa)]; kh : hydraulic stiffness 4 beta A^2 / V_t [N/m]; Vt : total oil volume [m3];
        beta : bulk modulus [Pa]; wv, zv : valve natural frequency [rad/s] and damping [1]
    """

    def __init__(self, plat=None, act=None):
        self.plat = plat = (plat or SixDofParams()).validate()
        self.act = act = (act or ActuatorParams()).validate()
        self.geo = Geometry(plat)
        self.J = self.geo.jacobian(np.zeros(6))
        self.Jp = np.linalg.pinv(self.J)
        self.Mt = plat.task_inertia()
        lam, P = np.linalg.eig(np.linalg.solve(self.Mt, self.J.T @ self.J))
        if np.max(np.abs(lam.imag)) > 1e-9 * np.max(np.abs(lam.real)):
            raise ConfigurationError("ADC: M_t^-1 J^T J has complex eigenvalues (the inertia is not positive "
                                     "definite)")
        order = np.argsort(lam.real)
        self.lam = lam.real[order]
        self.P = P.real[:, order]
        self.Pinv = np.linalg.inv(self.P)
        self.A, self.kv, self.kce, self.Vt, self.beta = act.A, act.kv, act.Cl, act.Vt, act.beta
        self.kh = 4.0 * act.beta * act.A ** 2 / act.Vt
        self.wv, self.zv = 2.0 * math.pi * act.f_v, act.zeta_v
        # joint-space inertia and the projector onto the forces that move the platform (eqs. 4, 9)
        JpT = np.linalg.pinv(self.J.T)
        self.inertia_joint = JpT @ self.Mt @ self.Jp
        self.proj = JpT @ self.J.T

    def modal_frequencies(self):
        """Oil-column natural frequency of each mode, sqrt(k_h lambda_i) / 2 pi [Hz]."""
        return np.sqrt(self.kh * self.lam) / (2.0 * math.pi)

    def adc_bound(self):
        """The stability bound of ADC eq. 19, k_p < 2 xi_v omega_v [1/s]."""
        return 2.0 * self.zv * self.wv


class InputFilter:
    """TVC's reference generator for six DOFs: (r, r_dot, r_ddot) from the acceleration command, or a
    pass-through of a given triple when ``f0`` is 0; kept in its controller's array ``io`` (the
    step is :func:`sixdof_sample`'s).

    The filter r = a / (s^2 + 2 zeta0 w0 s + w0^2) is discretized exactly (zero-order hold); the
    acceleration it returns is s^2 r = a - 2 zeta0 w0 r_dot - w0^2 r.
    """

    def __init__(self, dt, f0=0.0, zeta0=0.7, io=None):
        self.f0 = nonnegative("input filter", "f0", f0, "Hz")
        self.zeta0 = positive("input filter", "zeta0", zeta0)
        self.io = io = np.zeros(IO_SIZE) if io is None else io
        self.x = io[IF_X:IF_X + 12].reshape(2, 6)
        self.x[...] = 0.0
        io[F0_ON] = float(self.f0 > 0.0)
        if self.f0 > 0.0:
            w = 2.0 * math.pi * self.f0
            self.w, self.c = w, 2.0 * self.zeta0 * w
            Ac = np.array([[0.0, 1.0], [-w * w, -self.c]])
            Ad, Bd, *_ = cont2discrete(Ac, np.array([[0.0], [1.0]]), np.eye(2), np.zeros((2, 1)), dt)
            io[IF_W], io[IF_C] = self.w, self.c
            io[IF_AD:IF_AD + 4] = np.asarray(Ad).ravel()
            io[IF_BD:IF_BD + 2] = np.asarray(Bd).ravel()

    def get_state(self):
        return self.x.tolist()

    def set_state(self, s):
        self.x[...] = np.array(s, float).reshape(2, 6)


def _vec(name, values, n):
    vals = np.asarray(values, float).ravel()
    if vals.size != n:
        raise ConfigurationError(f"{name}: expected {n} values, got {vals.size}")
    if not np.all(np.isfinite(vals)):
        raise ConfigurationError(f"{name}: values must be finite, got {vals.tolist()}")
    return vals


class _SixDofController:
    """Common part: the array, forward kinematics, reference, delta-p compensation, saturation and
    outputs. A sample is one kernel of the array (:func:`sixdof_sample`), which the FMU's binary
    calls with no Python in between (:func:`sixdof_control_step`)."""

    NAME = "6-DOF controller"
    KIND = K_ADC

    def __init__(self, dt, model, f0, zeta0, u_max, dp_comp, f_blend=0.0, io=None):
        self.dt = positive(self.NAME, "dt", dt, "s")
        self.model = model
        if io is None:
            io = np.zeros(IO_SIZE)
        elif io.size < IO_SIZE:
            raise ConfigurationError(f"{self.NAME}: the controller needs {IO_SIZE} slots, the array has {io.size}")
        self.io = io
        io[KIND] = self.KIND
        self.ref = InputFilter(dt, f0, zeta0, io)
        self.u_max = positive(self.NAME, "u_max", u_max, "V")
        self.f_blend = nonnegative(self.NAME, "f_blend", f_blend, "Hz")
        if self.f_blend >= 0.25 / dt:
            raise ConfigurationError(f"{self.NAME}: f_blend = {self.f_blend:g} Hz must be below a quarter of the "
                                     f"sample rate ({0.25 / dt:g} Hz)")
        io[UMAX], io[FK_ITERS] = self.u_max, 3.0
        geo = model.geo
        io[GEO:GEO + 56] = np.concatenate([geo.U.ravel(), geo.B.ravel(), geo.l0])
        self.blend = None
        io[BLEND_ON] = float(self.f_blend > 0)
        if self.f_blend > 0:
            w = 2.0 * math.pi * self.f_blend
            den = [1.0, 1.4 * w, w * w]
            name = f"{self.NAME} displacement estimate"
            self.blend = (BiquadBank([[1.4 * w, w * w]] * 8, [den] * 8, dt, name),
                          BiquadBank([[1.0]] * 8, [den] * 8, dt, name))
            self.blend[0].place(io, B_BLEND0)
            self.blend[1].place(io, B_BLEND1)
        self.dp = DeltaPCompensation(model.act.Ps, model.act.Pr) if dp_comp else None
        io[DP_ON] = float(self.dp is not None)
        if self.dp is not None:
            # The flow the command meets is set by the load pressure once the spool has followed it:
            # the measured pressure is led by the inverse valve dynamics and by the delays of the
            # command hold (T/2) and of the roll-off that makes the lead proper (3/w_c),
            # V(s)^-1 (1 + tau s) / (1 + s/w_c)^3. Left to the valve's lag, the pressure-dependent flow
            # of the loaded actuators (the holding opening of the verticals) is a per-actuator damping
            # the modal model cannot represent, seen as X -> Ry coupling: -9 dB noise-free at 1 m/s2
            # with the inverse valve alone rolled off at 500 Hz, -25 dB with the delays led too
            # (shakefmu.control.valve.pressure_lead, the uniaxial controllers' lead as well).
            name = f"{self.NAME} pressure lead"
            self.p_lead = tuple(BiquadBank([n] * 8, [d] * 8, dt, name)
                                for n, d in pressure_lead(dt, 2, w_v=model.wv, zeta_v=model.zv))
            self.p_lead[0].place(io, B_LEAD0)
            self.p_lead[1].place(io, B_LEAD1)
            io[DP], io[RMAX] = self.dp.dp, self.dp.r_max
        self.q = io[Q:Q + 6]
        self.u = io[U:U + 8]
        self.q[:] = 0.0
        self.u[:] = 0.0
        io[BLEND_PRIMED] = io[P_PRIMED] = io[GD_PRIMED] = 0.0
        self._sample = compiled(sixdof_sample)

    def step(self, a_ref, v_ref, d_ref, xa_m, aa_m, pL):
        """Valve commands (8) [V] for this sample from the references (6 each) and measurements (8 each)."""
        io = self.io
        io[A_REF:A_REF + 6], io[V_REF:V_REF + 6], io[D_REF:D_REF + 6] = a_ref, v_ref, d_ref
        io[XA_M:XA_M + 8], io[AA_M:AA_M + 8], io[PL_IN:PL_IN + 8] = xa_m, aa_m, pL
        self.sample()
        return self.u.copy()

    def sample(self):
        """One sample from the inputs in the array (an adapter's inputs are views of it)."""
        self.check(self._sample(self.io))

    def check(self, flags):
        """Raise for what a sample returned.

        Parameters
        ----------
        flags : int
            :func:`sixdof_sample`'s return.

        Raises
        ------
        ConfigurationError
            :data:`NO_POSE`: the measured lengths give no pose (the sample changed nothing).
        """
        if flags & NO_POSE:
            lm = self.io[LM:LM + 8]
            raise ConfigurationError(f"forward kinematics did not converge for lengths {np.round(lm, 5).tolist()} m")

    _primed = array_property(GD_PRIMED, "G_d started at the first sample's forces", bool, outputs=False)
    _p_primed = array_property(P_PRIMED, "the pressure lead started at the first sample's pressures", bool,
                               outputs=False)
    _blend_primed = array_property(BLEND_PRIMED, "the displacement estimate started at the first sample's",
                                   bool, outputs=False)

    def _state(self):
        s = {"q": self.q.tolist(), "u": self.u.tolist(), "ref": self.ref.get_state()}
        if self.dp is not None:
            s.update(p_lead=[b.get_state() for b in self.p_lead], p_primed=self._p_primed)
        if self.blend is not None:
            s.update(blend=[b.get_state() for b in self.blend], blend_primed=self._blend_primed)
        return s

    def _set(self, s):
        self.q[:] = np.array(s["q"], float)
        self.u[:] = np.array(s["u"], float)
        self.ref.set_state(s["ref"])
        if self.dp is not None:
            for b, st in zip(self.p_lead, s["p_lead"]):
                b.set_state(st)
            self._p_primed = bool(s["p_primed"])
        if self.blend is not None:
            for b, st in zip(self.blend, s["blend"]):
                b.set_state(st)
            self._blend_primed = bool(s["blend_primed"])


class ADC(_SixDofController):
    """Acceleration decoupling control (ADC paper Fig. 6): four tuning parameters.

    Parameters
    ----------
    dt : control period [s]
    model : SixDofModel
    kp : modal proportional gain [1/s], one for every mode; must satisfy eq. 19 (kp < 2 xi_v w_v)
    kfa, kfv, kfd : acceleration [s], velocity [1] and displacement [1] command feed-forward gains
    f0, zeta0 : input filter [Hz] (0: use the given reference triple) and damping [1]
    f_c : roll-off of the realized G_c and G_d [Hz]
    gravity_comp : compensate gravity and Coriolis forces in joint space (eqs. 9-10)
    u_max : valve command limit [V]
    dp_comp : load-pressure compensation of the valve flow (shakefmu.control.valve)
    f_blend : crossover [Hz] of a complementary displacement estimate per actuator -- the measured
        displacement below, the measured acceleration twice integrated above,
        ``x = ((2 z w s + w^2) x_m + a_m) / (s^2 + 2 z w s + w^2)``, z = 0.7 -- fed back instead of the
        raw displacement (0: the raw displacement, as in the paper). Exact for consistent signals, so
        the design and the linear model stand; it keeps the displacement sensor's noise out of the
        loop above the crossover, where the accelerometer is the better sensor
        (:func:`shakefmu.design.sixdof.blend_crossover`).
    io : numpy.ndarray or None
        The array to keep the controller in (``IO_SIZE`` floats; an FMU adapter's, which its binary
        steps); None: one of its own.
    """

    NAME = "ADC"
    KIND = K_ADC

    def __init__(self, dt, model, kp, kfa, kfv, kfd=1.0, f0=0.0, zeta0=0.7, f_c=400.0, gravity_comp=True,
                 u_max=10.0, dp_comp=False, f_blend=0.0, io=None):
        super().__init__(dt, model, f0, zeta0, u_max, dp_comp, f_blend, io)
        self.kp = positive("ADC", "kp", kp, "1/s")
        bound = model.adc_bound()
        if self.kp >= bound:
            raise ConfigurationError(f"ADC: kp = {self.kp:g} 1/s violates the stability bound of eq. 19, "
                                     f"kp < 2 xi_v omega_v = {bound:.1f} 1/s (valve {model.act.f_v:g} Hz, "
                                     f"zeta {model.zv:g})")
        self.kfa = finite("ADC", "kfa", kfa)
        self.kfv = finite("ADC", "kfv", kfv)
        self.kfd = finite("ADC", "kfd", kfd)
        self.f_c = positive("ADC", "f_c", f_c, "Hz")
        if self.f_c >= 0.5 / dt:
            raise ConfigurationError(f"ADC: roll-off f_c = {self.f_c:g} Hz must be below the Nyquist frequency "
                                     f"{0.5 / dt:g} Hz")
        self.gravity_comp = bool(gravity_comp)
        m = model
        wc = 2.0 * math.pi * self.f_c
        roll2 = np.array([1.0 / wc ** 2, 2.0 / wc, 1.0])
        nums = [m.A / (m.kv * lam) * np.array([1.0 / m.kh, m.kce / m.A ** 2, lam]) for lam in m.lam]
        # matched zeros cancel each mode's sampled oil-column poles exactly: with Tustin the modal
        # loops differ by ~1 % near the 46-72 Hz modes, and the modal mixing of the offset load turns
        # that into cross-axis coupling (about -40 dB Ry from X in SI units)
        self.Gc = BiquadBank(nums, [roll2] * 6, dt, "ADC G_c", matched=True)
        gd = np.array([m.Vt / (4.0 * m.beta), m.kce]) / (m.A * m.kv)
        self.Gd = BiquadBank([gd] * 8, [[1.0 / wc, 1.0]] * 8, dt, "ADC G_d")
        io = self.io
        self.Gc.place(io, B_1)
        self.Gd.place(io, B_2)
        self.JP = m.J @ m.P
        self.Pinv = m.Pinv
        io[PINV:PINV + 36] = self.Pinv.ravel()
        io[JPM:JPM + 48] = self.JP.ravel()
        io[PROJ:PROJ + 64] = m.proj.ravel()
        io[INERTIA:INERTIA + 64] = m.inertia_joint.ravel()
        io[KP], io[KFD], io[KFV], io[KFA] = self.kp, self.kfd, self.kfv, self.kfa
        io[GRAV], io[AREA] = float(self.gravity_comp), m.A

    def get_state(self):
        s = self._state()
        s.update(Gc=self.Gc.get_state(), Gd=self.Gd.get_state(), primed=self._primed)
        return s

    def set_state(self, s):
        self._set(s)
        self.Gc.set_state(s["Gc"])
        self.Gd.set_state(s["Gd"])
        self._primed = bool(s["primed"])


@dataclass
class TVCGains:
    """Per-DOF TVC gains, order X, Y, Z, Rx, Ry, Rz (36 values).

    Attributes
    ----------
    kbf : loop gain [V/m | V/rad]; kbv [s], kba [s2] : velocity and acceleration feedback relative to
    displacement; kfd [1], kfv [s], kfa [s2] : command feed-forward
    """

    kbf: list
    kbv: list
    kba: list
    kfd: list
    kfv: list
    kfa: list

    NAMES = ("kbf", "kbv", "kba", "kfd", "kfv", "kfa")

    def arrays(self):
        return {n: _vec(f"TVC {n}", getattr(self, n), 6) for n in self.NAMES}


class TVC(_SixDofController):
    """Three-variable control per task-space DOF (ADC paper Fig. 1): 36 tuning parameters.

    Parameters
    ----------
    dt : control period [s]
    model : SixDofModel
    gains : TVCGains
    f0, zeta0 : input filter [Hz] (0: use the given reference triple) and damping [1]
    f_cf : crossover of the actuator velocity estimate (differentiated displacement below,
        integrated acceleration above) [Hz]
    u_max : valve command limit [V]
    dp_comp : load-pressure compensation of the valve flow
    f_blend : crossover of the displacement estimate fed back [Hz], as for :class:`ADC` (0: the raw
        displacement)
    io : numpy.ndarray or None
        As for :class:`ADC`.
    """

    NAME = "TVC"
    KIND = K_TVC

    def __init__(self, dt, model, gains, f0=0.0, zeta0=0.7, f_cf=5.0, u_max=10.0, dp_comp=False, f_blend=0.0,
                 io=None):
        super().__init__(dt, model, f0, zeta0, u_max, dp_comp, f_blend, io)
        g = gains.arrays()
        if np.any(g["kbf"] < 0) or np.any(g["kbv"] < 0) or np.any(g["kba"] < 0):
            raise ConfigurationError(f"TVC: feedback gains must be >= 0, got kbf {g['kbf'].tolist()}, "
                                     f"kbv {g['kbv'].tolist()}, kba {g['kba'].tolist()}")
        self.g = g
        wc = 2.0 * math.pi * positive("TVC", "f_cf", f_cf, "Hz")
        # v = (wc s x + a) / (s + wc): exact for a = s^2 x, no integrator drift
        self.Vx = BiquadBank([[wc, 0.0]] * 8, [[1.0, wc]] * 8, dt, "TVC velocity estimate")
        self.Va = BiquadBank([[1.0]] * 8, [[1.0, wc]] * 8, dt, "TVC velocity estimate")
        io = self.io
        self.Vx.place(io, B_1)
        self.Va.place(io, B_2)
        io[JPINV:JPINV + 48] = model.Jp.ravel()
        io[JMAT:JMAT + 48] = model.J.ravel()
        io[GAINS:GAINS + 36] = np.concatenate([g[n] for n in TVCGains.NAMES])

    def get_state(self):
        s = self._state()
        s.update(Vx=self.Vx.get_state(), Va=self.Va.get_state())
        return s

    def set_state(self, s):
        self._set(s)
        self.Vx.set_state(s["Vx"])
        self.Va.set_state(s["Va"])


@kernel()
def _bank(bank, x, y):
    """One sample of the :class:`BiquadBank` placed in ``bank`` (its slots, one channel an input of
    ``x``): outputs into ``y``.

    The callers pass views, not a slot and a count: numba compiles a kernel again for every
    distinct constant it is called with (a module's slot is one), and views give one signature."""
    n = x.size
    biquad_step(bank[:3 * n], bank[3 * n:6 * n], bank[6 * n:7 * n], bank[7 * n:8 * n], x, y)


@kernel()
def _bank_prime(bank, x):
    """:meth:`BiquadBank.prime` of the bank placed in ``bank``: the steady state for the inputs ``x``."""
    n = x.size
    biquad_prime(bank[:3 * n], bank[3 * n:6 * n], bank[6 * n:7 * n], bank[7 * n:8 * n], x)


@kernel()
def _matvec(A, x, y):
    """y = A x with ``A`` the row-major matrix (``y.size`` rows, ``x.size`` columns) in a view, each
    row summed in order.

    A loop, not numpy's product: BLAS sums with fused multiply-adds in an order its CPU-specific
    kernel chooses, so numpy's numbers vary with the BLAS build and machine, where this loop's are
    the same compiled and uncompiled, everywhere; and numba's ``np.dot`` takes 3 s to compile for
    each type it is called with, against 0.1 s."""
    n = x.size
    for i in range(y.size):
        acc = 0.0
        for j in range(n):
            acc += A[i * n + j] * x[j]
        y[i] = acc


@kernel()
def _clip(x, limit):
    """x limited to +-limit, NaN kept (numpy's ``minimum(maximum(x, -limit), limit)``)."""
    if x != x:
        return x
    return min(max(x, -limit), limit)


@kernel()
def sixdof_sample(io):
    """One control sample of the ADC or TVC controller whose array is ``io`` (see the module
    docstring and :meth:`_SixDofController.step`). Returns :data:`NO_POSE` when the pose is not found
    from the measured lengths (the pose kept), else 0."""
    a_ref, v_ref, d_ref = io[A_REF:A_REF + 6], io[V_REF:V_REF + 6], io[D_REF:D_REF + 6]
    xa_m, aa_m, pL = io[XA_M:XA_M + 8], io[AA_M:AA_M + 8], io[PL_IN:PL_IN + 8]
    r, rd, rdd = io[R:R + 6], io[RD:RD + 6], io[RDD:RDD + 6]
    t6a, t6b, t8a, t8b = io[T6A:T6A + 6], io[T6B:T6B + 6], io[T8A:T8A + 8], io[T8B:T8B + 8]
    # the reference triple (InputFilter)
    if io[F0_ON] != 0.0:
        x = io[IF_X:IF_X + 12]  # (2 x 6, row by row)
        w, c = io[IF_W], io[IF_C]
        for j in range(6):
            r[j], rd[j] = x[j], x[6 + j]
            rdd[j] = a_ref[j] - c * rd[j] - w * w * r[j]
        ad = io[IF_AD:IF_AD + 4]
        for j in range(6):
            x0, x1 = x[j], x[6 + j]
            x[j] = (ad[0] * x0 + ad[1] * x1) + io[IF_BD] * a_ref[j]
            x[6 + j] = (ad[2] * x0 + ad[3] * x1) + io[IF_BD + 1] * a_ref[j]
    else:
        for j in range(6):
            r[j], rd[j], rdd[j] = d_ref[j], v_ref[j], a_ref[j]
    # the displacement fed back: measured, or blended with the accelerometers
    xfb = io[XFB:XFB + 8]
    if io[BLEND_ON] != 0.0:
        if io[BLEND_PRIMED] == 0.0:
            _bank_prime(io[B_BLEND0:B_BLEND0 + 64], xa_m)
            io[BLEND_PRIMED] = 1.0
        _bank(io[B_BLEND0:B_BLEND0 + 64], xa_m, t8a)
        _bank(io[B_BLEND1:B_BLEND1 + 64], aa_m, t8b)
        for i in range(8):
            xfb[i] = t8a[i] + t8b[i]
    else:
        for i in range(8):
            xfb[i] = xa_m[i]
    # the pose from the lengths, from the last one (three Gauss-Newton steps)
    lm, qn, q = io[LM:LM + 8], io[QN:QN + 6], io[Q:Q + 6]
    k = io[GEO:GEO + 56]
    for i in range(8):
        lm[i] = k[48 + i] + xfb[i]
    for j in range(6):
        qn[j] = q[j]
    if forward_kinematics(lm, qn, k, int(io[FK_ITERS]), 1e-12) > 1e-12:
        return NO_POSE
    for j in range(6):
        q[j] = qn[j]
    u, ua = io[U:U + 8], io[UA:UA + 8]
    if io[KIND] == K_ADC:
        kp, kfd, kfv, kfa = io[KP], io[KFD], io[KFV], io[KFA]
        for j in range(6):
            t6a[j] = kp * (kfd * r[j] - q[j]) + kfv * rd[j] + kfa * rdd[j]
        um_prime = io[T8B:T8B + 6]
        _matvec(io[PINV:PINV + 36], t6a, um_prime)
        _bank(io[B_1:B_1 + 48], um_prime, t6b)
        _matvec(io[JPM:JPM + 48], t6b, ua)
        if io[GRAV] != 0.0:
            for i in range(8):
                t8a[i] = io[AREA] * pL[i]
            h_a, h_i = io[HA:HA + 8], io[HI:HI + 8]
            _matvec(io[PROJ:PROJ + 64], t8a, h_a)
            _matvec(io[INERTIA:INERTIA + 64], aa_m, h_i)
            for i in range(8):
                h_a[i] = h_a[i] - h_i[i]
            if io[GD_PRIMED] == 0.0:  # the table starts holding its weight: no derivative kick
                _bank_prime(io[B_2:B_2 + 64], h_a)
                io[GD_PRIMED] = 1.0
            _bank(io[B_2:B_2 + 64], h_a, t8b)
            for i in range(8):
                ua[i] = ua[i] + t8b[i]
    else:
        g = io[GAINS:GAINS + 36]  # kbf, kbv, kba, kfd, kfv, kfa (6 each)
        _bank(io[B_1:B_1 + 64], xa_m, t8a)
        _bank(io[B_2:B_2 + 64], aa_m, t8b)
        for i in range(8):
            t8a[i] = t8a[i] + t8b[i]
        qd, qdd = io[HA:HA + 6], io[HI:HI + 6]
        _matvec(io[JPINV:JPINV + 48], t8a, qd)
        _matvec(io[JPINV:JPINV + 48], aa_m, qdd)
        for j in range(6):
            e = (g[18 + j] * r[j] + g[24 + j] * rd[j] + g[30 + j] * rdd[j]) - (q[j] + g[6 + j] * qd[j]
                                                                             + g[12 + j] * qdd[j])
            t6a[j] = g[j] * e
        _matvec(io[JMAT:JMAT + 48], t6a, ua)
    # the load-pressure compensation and the limit
    umax = io[UMAX]
    if io[DP_ON] != 0.0:
        if io[P_PRIMED] == 0.0:
            _bank_prime(io[B_LEAD0:B_LEAD0 + 64], pL)
            _bank_prime(io[B_LEAD1:B_LEAD1 + 64], pL)
            io[P_PRIMED] = 1.0
        _bank(io[B_LEAD0:B_LEAD0 + 64], pL, t8a)
        _bank(io[B_LEAD1:B_LEAD1 + 64], t8a, t8b)
        dp, rmax = io[DP], io[RMAX]
        for i in range(8):
            ua[i] = dp_compensate(ua[i], t8b[i], dp, rmax)
    for i in range(8):
        u[i] = _clip(ua[i], umax)
    return 0


def _control_example():
    # the types compile the kernel: an unmade controller's array (which returns at once) will do, and
    # costs nothing to make where a controller costs 30 ms at every run's warm-up
    return 0.0, 5e-4, np.zeros(IO_SIZE)


@kernel(example=_control_example)
def sixdof_control_step(t, h, io):
    """A communication step of an ADC or TVC adapter whose controller's array is ``io``: a sample at
    the sampling instants (shakefmu.control.lti.sample_due). Returns NEED_PYTHON, having done
    nothing, before the controller is made and at a step of the wrong rate; else the sample's flags."""
    if io[MADE] == 0.0:
        return NEED_PYTHON
    due = sample_due(t, h, io[TS], io[DT])
    if due < 0:
        return NEED_PYTHON
    if due > 0:
        return sixdof_sample(io)
    return 0


carray = None  # numba.carray, bound when the C entry below is compiled (shakefmu.models.jit.c_address)


@c_entry(sixdof_control_step)
def sixdof_control_step_c(t, h, io, n):
    """:func:`sixdof_control_step` as a C function of the array's address and length (for an FMU's binary)."""
    return sixdof_control_step(t, h, carray(io, n))


__all__ = ["SixDofModel", "InputFilter", "ADC", "TVC", "TVCGains", "sixdof_sample", "sixdof_control_step"]
