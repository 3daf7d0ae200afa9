r"""DFCS: displacement feedback (PID) with command shaping (Nakata 2010, sections 1 and 5).

The reference displacement :math:`\tilde x` is shaped by the inverse of the closed-loop displacement
transfer function times a low-pass that makes it proper (Twitchell and Symans' non-iterative
command shaping), :math:`x_c = G_{lp}\,G_{cl}^{-1}\,\tilde x`; the PID acts on
:math:`e = x_c - x_{a,m}`:

.. math:: u = K_p e + K_i \int e\,dt + K_d \frac{s}{1 + s/\omega_d} e

The shaping filter arrives as continuous coefficients (designed in :mod:`shakefmu.design.dfcs`) and
is discretized here at the control rate with Tustin's method. The integrator stops while the
command saturates (anti-windup).
"""
import math

from .lti import DiscreteLTI
from ..models.checks import finite, nonnegative, positive


class DFCS:
    """Sampled DFCS controller.

    Parameters
    ----------
    dt : float
        Control period [s].
    kp : float  proportional gain [V/m]
    ki : float  integral gain [V/(m.s)]
    kd : float  derivative gain [V.s/m]
    fd : float  derivative filter corner [Hz]
    shaping_num, shaping_den : sequence of float
        Continuous command-shaping filter; ``None`` or ``[1], [1]`` disables shaping.
    u_max : float  command limit [V]
    dp_comp : DeltaPCompensation or None
        Load-pressure compensation of the valve command (:mod:`shakefmu.control.valve`).
    """

    def __init__(self, dt, kp, ki=0.0, kd=0.0, fd=200.0, shaping_num=None, shaping_den=None, u_max=10.0,
                 dp_comp=None):
        self.dt = positive("DFCS", "step size", dt)
        self.kp = nonnegative("DFCS", "kp", kp)
        self.ki = nonnegative("DFCS", "ki", ki)
        self.kd = nonnegative("DFCS", "kd", kd)
        self.fd = positive("DFCS", "fd", fd)
        self.u_max = positive("DFCS", "u_max", u_max)
        self.dp_comp = dp_comp
        num = [1.0] if shaping_num is None else [finite("DFCS", "shaping_num", v) for v in shaping_num]
        den = [1.0] if shaping_den is None else [finite("DFCS", "shaping_den", v) for v in shaping_den]
        self.shaper = DiscreteLTI(num, den, dt, "bilinear", name="DFCS command shaping")
        # Tustin discretization of the filtered derivative kd*s/(1+s/wd)
        wd = 2 * math.pi * self.fd
        self._a = (2 - wd * dt) / (2 + wd * dt)
        self._b = 2 * wd / (2 + wd * dt)
        self.reset()

    def reset(self):
        self.shaper.reset(0.0)
        self.integral = 0.0
        self.e_prev = 0.0
        self.deriv = 0.0
        self.u = 0.0
        self.u_lin = 0.0
        self.x_cmd = 0.0

    def step(self, x_ref, x_meas, u_ext=0.0, pL=0.0):
        """Command [V] for this sample from reference and measured displacement [m].

        ``u_ext`` [V] is added to the command (a drive injection, e.g. identification excitation);
        ``pL`` [Pa] is the load pressure for the delta-p compensation.
        """
        xc = self.shaper.step(x_ref)
        e = xc - x_meas
        self.deriv = self._a * self.deriv + self._b * (e - self.e_prev)
        self.e_prev = e
        u_lin = self.kp * e + self.ki * self.integral + self.kd * self.deriv + u_ext
        u = max(-self.u_max, min(self.u_max, u_lin))
        if u == u_lin or (u_lin > 0) != (e > 0):
            self.integral += e * self.dt
        self.u_lin = u
        if self.dp_comp is not None:
            u = max(-self.u_max, min(self.u_max, self.dp_comp(u, pL)))
        self.u = u
        self.x_cmd = xc
        return u

    def get_state(self):
        return {"shaper": self.shaper.get_state(), "pid": [self.integral, self.e_prev, self.deriv, self.u, self.x_cmd],
                "dp": self.dp_comp.get_state() if self.dp_comp is not None else None, "u_lin": self.u_lin}

    def set_state(self, s):
        self.shaper.set_state(s["shaper"])
        if self.dp_comp is not None:
            self.dp_comp.set_state(s.get("dp"))
        self.integral, self.e_prev, self.deriv, self.u, self.x_cmd = (float(v) for v in s["pid"])
        self.u_lin = float(s.get("u_lin", self.u))
