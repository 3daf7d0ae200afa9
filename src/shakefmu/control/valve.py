r"""Load-pressure (delta-p) compensation of the servo-valve flow, as commercial shake-table
controllers offer it.

A critically lapped four-way valve passes :math:`q \propto x_v\sqrt{(P_s - P_r - \mathrm{sgn}(x_v)\,p_L)/2}`
(:mod:`shakefmu.models.hydraulics`), so its flow gain falls as the load pressure rises in the
direction of motion -- by 1-3 % at the forces of a real earthquake on this table, and that is the
largest nonlinearity left once a controller inverts the linear model. Dividing the command by the
same square root restores the gain the linear model (Nakata eq. 1) assumes:

.. math:: u_c = u\,\Big/\sqrt{1 - \mathrm{sgn}(u)\,p_L/(P_s - P_r)}

with the pressure ratio limited to ``r_max`` so the correction stays bounded near stall.
"""
import math

from ..models.checks import positive


class DeltaPCompensation:
    """Flow linearization of the valve command from the measured load pressure.

    Parameters
    ----------
    Ps, Pr : supply and return pressure [Pa]
    r_max : largest |p_L| / (Ps - Pr) used [1]
    """

    def __init__(self, Ps, Pr, r_max=0.9):
        self.dp = positive("delta-p compensation", "Ps - Pr", float(Ps) - float(Pr), "Pa")
        self.r_max = positive("delta-p compensation", "r_max", r_max)

    def __call__(self, u, pL):
        """Compensated command [V] for the linear command ``u`` [V] at load pressure ``pL`` [Pa]."""
        r = pL / self.dp
        r = self.r_max if r > self.r_max else (-self.r_max if r < -self.r_max else r)
        return u / math.sqrt(1.0 - r) if u >= 0.0 else u / math.sqrt(1.0 + r)
