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
from ..models.sixdof import Geometry, SixDofParams
from .lti import BiquadBank, cont2discrete
from .valve import DeltaPCompensation, pressure_lead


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
    pass-through of a given triple when ``f0`` is 0.

    The filter r = a / (s^2 + 2 zeta0 w0 s + w0^2) is discretized exactly (zero-order hold); the
    acceleration it returns is s^2 r = a - 2 zeta0 w0 r_dot - w0^2 r.
    """

    def __init__(self, dt, f0=0.0, zeta0=0.7):
        self.f0 = nonnegative("input filter", "f0", f0, "Hz")
        self.zeta0 = positive("input filter", "zeta0", zeta0)
        self.x = np.zeros((2, 6))
        if self.f0 > 0.0:
            w = 2.0 * math.pi * self.f0
            self.w, self.c = w, 2.0 * self.zeta0 * w
            Ac = np.array([[0.0, 1.0], [-w * w, -self.c]])
            Ad, Bd, *_ = cont2discrete(Ac, np.array([[0.0], [1.0]]), np.eye(2), np.zeros((2, 1)), dt)
            self.Ad, self.Bd = np.asarray(Ad), np.asarray(Bd).ravel()

    def step(self, a, v, d):
        """(r, r_dot, r_ddot) for this sample [m | rad, per s, per s2]."""
        if self.f0 == 0.0:
            return d, v, a
        x = self.x
        r, rd = x[0], x[1]
        rdd = a - self.c * rd - self.w * self.w * r
        self.x = self.Ad @ x + np.outer(self.Bd, a)
        return r, rd, rdd

    def get_state(self):
        return self.x.tolist()

    def set_state(self, s):
        self.x = np.array(s, float).reshape(2, 6)


def _vec(name, values, n):
    vals = np.asarray(values, float).ravel()
    if vals.size != n:
        raise ConfigurationError(f"{name}: expected {n} values, got {vals.size}")
    if not np.all(np.isfinite(vals)):
        raise ConfigurationError(f"{name}: values must be finite, got {vals.tolist()}")
    return vals


def _clip(x, limit):
    """``np.clip(x, -limit, limit)`` (the same values, NaN included) at a fifth of its cost on 8 values."""
    return np.minimum(np.maximum(x, -limit), limit)


class _SixDofController:
    """Common part: forward kinematics, reference, delta-p compensation, saturation and outputs."""

    NAME = "6-DOF controller"

    def __init__(self, dt, model, f0, zeta0, u_max, dp_comp, f_blend=0.0):
        self.dt = positive(self.NAME, "dt", dt, "s")
        self.model = model
        self.ref = InputFilter(dt, f0, zeta0)
        self.u_max = positive(self.NAME, "u_max", u_max, "V")
        self.f_blend = nonnegative(self.NAME, "f_blend", f_blend, "Hz")
        if self.f_blend >= 0.25 / dt:
            raise ConfigurationError(f"{self.NAME}: f_blend = {self.f_blend:g} Hz must be below a quarter of the "
                                     f"sample rate ({0.25 / dt:g} Hz)")
        self.blend = None
        if self.f_blend > 0:
            w = 2.0 * math.pi * self.f_blend
            den = [1.0, 1.4 * w, w * w]
            name = f"{self.NAME} displacement estimate"
            self.blend = (BiquadBank([[1.4 * w, w * w]] * 8, [den] * 8, dt, name),
                          BiquadBank([[1.0]] * 8, [den] * 8, dt, name))
            self._blend_primed = False
        self.dp = DeltaPCompensation(model.act.Ps, model.act.Pr) if dp_comp else None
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
            self._p_primed = False
        self.q = np.zeros(6)
        self.u = np.zeros(8)

    def _displacement(self, xa_m, aa_m):
        """The actuator displacements fed back [m]: measured, or blended with the accelerometers."""
        if self.blend is None:
            return xa_m
        if not self._blend_primed:
            self.blend[0].prime(xa_m)
            self._blend_primed = True
        return self.blend[0].step(xa_m) + self.blend[1].step(aa_m)

    def _pose(self, xa_m):
        self.q = self.model.geo.forward(self.model.geo.l0 + xa_m, self.q, iters=3)
        return self.q

    def _finish(self, u, pL):
        if self.dp is not None:
            if not self._p_primed:
                for b in self.p_lead:
                    b.prime(pL)
                self._p_primed = True
            r = _clip(self.p_lead[1].step(self.p_lead[0].step(pL)) / self.dp.dp, self.dp.r_max)
            u = u / np.sqrt(1.0 - np.where(u >= 0.0, r, -r))
        self.u = _clip(u, self.u_max)
        return self.u

    def _state(self):
        s = {"q": self.q.tolist(), "u": self.u.tolist(), "ref": self.ref.get_state()}
        if self.dp is not None:
            s.update(p_lead=[b.get_state() for b in self.p_lead], p_primed=self._p_primed)
        if self.blend is not None:
            s.update(blend=[b.get_state() for b in self.blend], blend_primed=self._blend_primed)
        return s

    def _set(self, s):
        self.q = np.array(s["q"], float)
        self.u = np.array(s["u"], float)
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
    """

    NAME = "ADC"

    def __init__(self, dt, model, kp, kfa, kfv, kfd=1.0, f0=0.0, zeta0=0.7, f_c=400.0, gravity_comp=True,
                 u_max=10.0, dp_comp=False, f_blend=0.0):
        super().__init__(dt, model, f0, zeta0, u_max, dp_comp, f_blend)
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
        self.JP = m.J @ m.P
        self.Pinv = m.Pinv
        self._primed = False

    def step(self, a_ref, v_ref, d_ref, xa_m, aa_m, pL):
        """Valve commands (8) [V] for this sample from the references (6 each) and measurements (8 each)."""
        r, rd, rdd = self.ref.step(a_ref, v_ref, d_ref)
        q = self._pose(self._displacement(xa_m, aa_m))
        um_prime = self.Pinv @ (self.kp * (self.kfd * r - q) + self.kfv * rd + self.kfa * rdd)
        u = self.JP @ self.Gc.step(um_prime)
        if self.gravity_comp:
            m = self.model
            h_a = m.proj @ (m.A * pL) - m.inertia_joint @ aa_m
            if not self._primed:  # the table starts holding its weight: no derivative kick
                self.Gd.prime(h_a)
                self._primed = True
            u = u + self.Gd.step(h_a)
        return self._finish(u, pL)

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
    """

    NAME = "TVC"

    def __init__(self, dt, model, gains, f0=0.0, zeta0=0.7, f_cf=5.0, u_max=10.0, dp_comp=False, f_blend=0.0):
        super().__init__(dt, model, f0, zeta0, u_max, dp_comp, f_blend)
        g = gains.arrays()
        if np.any(g["kbf"] < 0) or np.any(g["kbv"] < 0) or np.any(g["kba"] < 0):
            raise ConfigurationError(f"TVC: feedback gains must be >= 0, got kbf {g['kbf'].tolist()}, "
                                     f"kbv {g['kbv'].tolist()}, kba {g['kba'].tolist()}")
        self.g = g
        wc = 2.0 * math.pi * positive("TVC", "f_cf", f_cf, "Hz")
        # v = (wc s x + a) / (s + wc): exact for a = s^2 x, no integrator drift
        self.Vx = BiquadBank([[wc, 0.0]] * 8, [[1.0, wc]] * 8, dt, "TVC velocity estimate")
        self.Va = BiquadBank([[1.0]] * 8, [[1.0, wc]] * 8, dt, "TVC velocity estimate")

    def step(self, a_ref, v_ref, d_ref, xa_m, aa_m, pL):
        """Valve commands (8) [V] for this sample from the references (6 each) and measurements (8 each)."""
        r, rd, rdd = self.ref.step(a_ref, v_ref, d_ref)
        q = self._pose(self._displacement(xa_m, aa_m))
        Jp = self.model.Jp
        qd = Jp @ (self.Vx.step(xa_m) + self.Va.step(aa_m))
        qdd = Jp @ aa_m
        g = self.g
        e = (g["kfd"] * r + g["kfv"] * rd + g["kfa"] * rdd) - (q + g["kbv"] * qd + g["kba"] * qdd)
        return self._finish(self.model.J @ (g["kbf"] * e), pL)

    def get_state(self):
        s = self._state()
        s.update(Vx=self.Vx.get_state(), Va=self.Va.get_state())
        return s

    def set_state(self, s):
        self._set(s)
        self.Vx.set_state(s["Vx"])
        self.Va.set_state(s["Va"])


__all__ = ["SixDofModel", "InputFilter", "ADC", "TVC", "TVCGains"]
