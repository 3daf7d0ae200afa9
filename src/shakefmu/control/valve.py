r"""Load-pressure (delta-p) compensation of the servo-valve flow, as commercial shake-table
controllers offer it.

A critically lapped four-way valve passes :math:`q \propto x_v\sqrt{(P_s - P_r - \mathrm{sgn}(x_v)\,p_L)/2}`
(:mod:`shakefmu.models.hydraulics`), so its flow gain falls as the load pressure rises in the
direction of motion -- by 1-3 % at the forces of a real earthquake on this table, and that is the
largest nonlinearity left once a controller inverts the linear model. Dividing the command by the
same square root restores the gain the linear model (Nakata eq. 1) assumes:

.. math:: u_c = u\,\Big/\sqrt{1 - \mathrm{sgn}(u)\,p_L/(P_s - P_r)}

with the pressure ratio limited to ``r_max`` so the correction stays bounded near stall.

The flow the command meets is set by the load pressure once the spool has followed the command, a
valve lag later. Compensating with the pressure as measured, the correction reaches the flow late:
the error it leaves, about the valve's delay times the rate of change of :math:`p_L`, is in phase
with the flow, so it raises the gain. The measured pressure is therefore led by the inverse valve
dynamics and by the delays of the command hold (T/2) and of the roll-off that makes the lead proper
(:func:`pressure_lead`).
"""
import math

import numpy as np

from ..errors import ConfigurationError
from ..models.checks import positive
from ..models.jit import kernel

#: roll-off of the pressure lead, as a fraction of the sample rate [1]
LEAD_FC = 0.45


def pressure_lead(dt, valve_order, tau=0.0, w_v=0.0, zeta_v=0.0):
    """The lead of the measured load pressure, V(s)^-1 (1 + T_d s) / (1 + s/w_c)^(n+1), as factors of
    order <= 2: the inverse valve rolled off at w_c = 2 pi LEAD_FC / dt, then the delays of the
    command hold and of that roll-off, T_d = dt/2 + (n + 1)/w_c.

    Parameters
    ----------
    dt : float
        Control period [s].
    valve_order : int
        1: first-order valve of time constant ``tau`` [s]; 2: second order, natural frequency ``w_v``
        [rad/s] and damping ratio ``zeta_v`` [1].

    Returns
    -------
    list of (num, den)
        Continuous factors, descending powers of s; their product is the lead (DC gain 1).
    """
    wc = 2.0 * math.pi * LEAD_FC / dt
    if int(valve_order) == 2:
        w = positive("pressure lead", "valve natural frequency", w_v, "rad/s")
        return [([1.0 / w ** 2, 2.0 * zeta_v / w, 1.0], [1.0 / wc ** 2, 2.0 / wc, 1.0]),
                ([0.5 * dt + 3.0 / wc, 1.0], [1.0 / wc, 1.0])]
    if int(valve_order) != 1:
        raise ConfigurationError(f"pressure lead: the valve order must be 1 or 2, got {valve_order}")
    tau = positive("pressure lead", "valve time constant", tau, "s")
    return [([tau, 1.0], [1.0 / wc, 1.0]), ([0.5 * dt + 2.0 / wc, 1.0], [1.0 / wc, 1.0])]


@kernel()
def dp_compensate(u, pL, dp, r_max):
    """The command [V] whose flow at load pressure ``pL`` [Pa] is the linear command ``u``'s, with
    ``dp`` = Ps - Pr [Pa] and abs(pL) / dp limited to ``r_max``."""
    r = pL / dp
    r = r_max if r > r_max else (-r_max if r < -r_max else r)
    return u / math.sqrt(1.0 - r) if u >= 0.0 else u / math.sqrt(1.0 + r)


class DeltaPCompensation:
    """Flow linearization of the valve command from the measured load pressure.

    Parameters
    ----------
    Ps, Pr : supply and return pressure [Pa]
    r_max : largest |p_L| / (Ps - Pr) used [1]
    dt : float or None
        Control period [s], with ``valve``: the measured pressure is led (:func:`pressure_lead`).
    valve : dict or None
        :func:`pressure_lead`'s ``valve_order``, ``tau``, ``w_v``, ``zeta_v``; None: no lead.
    """

    def __init__(self, Ps, Pr, r_max=0.9, dt=None, valve=None):
        self.dp = positive("delta-p compensation", "Ps - Pr", float(Ps) - float(Pr), "Pa")
        self.r_max = positive("delta-p compensation", "r_max", r_max)
        self.lead = None
        if valve is not None:
            from .lti import DiscreteLTI
            dt = positive("delta-p compensation", "dt (the control period the lead is discretized at)", dt, "s")
            num, den = np.array([1.0]), np.array([1.0])
            for n, d in pressure_lead(dt, **valve):
                num, den = np.convolve(num, n), np.convolve(den, d)
            self.lead = DiscreteLTI(num, den, dt, "bilinear", name="delta-p pressure lead")
        self._primed = False

    def __call__(self, u, pL):
        """Compensated command [V] for the linear command ``u`` [V] at load pressure ``pL`` [Pa]
        (measured now: led first, when the compensation has a lead)."""
        if self.lead is not None:
            if not self._primed:  # from the pressure the run starts at, without a start-up transient
                self.lead.reset(pL)
                self._primed = True
            pL = self.lead.step(pL)
        return dp_compensate(u, pL, self.dp, self.r_max)

    def get_state(self):
        return None if self.lead is None else {"lead": self.lead.get_state(), "primed": self._primed}

    def set_state(self, s):
        if self.lead is not None and s is not None:
            self.lead.set_state(s["lead"])
            self._primed = bool(s["primed"])


def delta_p_compensation(on, Ps, Pr, dt, lead_order=0, valve_tau=0.0, valve_f=0.0, valve_zeta=0.0):
    """The compensation a controller's parameters ask for (None when ``on`` is false).

    Parameters
    ----------
    on : bool
    Ps, Pr : supply and return pressure [Pa]
    dt : control period [s]
    lead_order : 0 (the pressure as measured), or the valve's order for the lead (1 or 2)
    valve_tau : first-order valve time constant [s]
    valve_f, valve_zeta : second-order valve natural frequency [Hz] and damping ratio [1]
    """
    if not on:
        return None
    o = "delta-p compensation"
    if lead_order not in (0, 1, 2):
        raise ConfigurationError(f"{o}: parameter 'dp_lead' must be 0 (no lead), 1 or 2 (the valve's order), "
                                 f"got {lead_order}")
    if lead_order == 0:
        return DeltaPCompensation(Ps, Pr)
    if lead_order == 1:
        valve = {"valve_order": 1, "tau": positive(o, "valve_tau", valve_tau, "s")}
    else:
        valve = {"valve_order": 2, "w_v": 2.0 * math.pi * positive(o, "valve_f", valve_f, "Hz"),
                 "zeta_v": positive(o, "valve_zeta", valve_zeta)}
    return DeltaPCompensation(Ps, Pr, dt=dt, valve=valve)
