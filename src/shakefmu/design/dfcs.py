"""DFCS design from a plant model (python-control).

Procedure (what a careful lab does with a displacement loop on a lightly damped oil column):

1. PI displacement loop ``C = kp (1 + wi/s)``; ``kp`` is set so the loop has exactly the requested
   gain margin (default 6 dB) - the oil-column peak limits the gain, not the user's taste; the
   integral corner ``wi`` sits a decade below the resulting crossover;
2. the closed loop ``Gcl = CP / (1 + CP)`` is inverted and made proper by a Butterworth low-pass
   ``Glp``: shaping ``S = Glp (1 + CP) / (CP)`` (Twitchell and Symans' non-iterative command shaping);
3. margins are checked and returned with the design.
"""
from dataclasses import dataclass
import math

import control
import numpy as np
from scipy import signal

from ..errors import ConfigurationError
from .analytic import nakata_tfs


@dataclass
class DFCSDesign:
    kp: float          # [V/m]
    ki: float          # [V/(m.s)]
    num: list          # shaping numerator, descending powers of s
    den: list          # shaping denominator
    gm_db: float       # achieved gain margin [dB]
    pm_deg: float      # phase margin [deg]
    f_c: float         # loop crossover [Hz]

    def parameters(self):
        """FMU parameter values of the DFCS component."""
        p = {"kp": self.kp, "ki": self.ki, "kd": 0.0, "n_num": len(self.num), "n_den": len(self.den)}
        for i, v in enumerate(self.num):
            p[f"num[{i + 1}]"] = v
        for i, v in enumerate(self.den):
            p[f"den[{i + 1}]"] = v
        return p


def design_dfcs(plant_xa_u=None, act=None, plat=None, gm_db=6.0, f_lp=100.0, lp_order=4, wi_ratio=0.1):
    """Design DFCS for the displacement plant ``plant_xa_u`` [m/V] (default: Nakata eq. 12).

    Parameters
    ----------
    plant_xa_u : control.TransferFunction, optional
    act, plat : parameter sets for the analytic plant when ``plant_xa_u`` is None
    gm_db : gain margin of the displacement loop [dB]
    f_lp, lp_order : low-pass of the command shaping [Hz], order (>= relative degree of the plant)
    wi_ratio : integral corner as a fraction of the crossover frequency [1]

    Returns
    -------
    DFCSDesign
    """
    P = plant_xa_u if plant_xa_u is not None else nakata_tfs(act, plat)["xa_u"]
    num_p = np.atleast_1d(np.squeeze(P.num[0][0]))
    den_p = np.atleast_1d(np.squeeze(P.den[0][0]))
    reldeg = len(np.trim_zeros(den_p, "f")) - len(np.trim_zeros(num_p, "f"))
    if lp_order < reldeg:
        raise ConfigurationError(f"DFCS design: low-pass order {lp_order} is below the plant's relative degree {reldeg}")
    # P-only margin first: it fixes the crossover, then the PI corner, then the final gain
    gm1, _, _, _ = control.margin(P)
    if not np.isfinite(gm1):
        raise ConfigurationError("DFCS design: the plant has no phase crossover; cannot set a gain margin")
    kp = gm1 / 10 ** (gm_db / 20)
    for _ in range(3):
        _, _, _, wc = control.margin(kp * P)
        wi = wi_ratio * wc
        C = control.tf([kp, kp * wi], [1, 0])
        gm, pm, _, wc = control.margin(C * P)
        kp *= gm / 10 ** (gm_db / 20)
    C = control.tf([kp, kp * wi], [1, 0])
    L = C * P
    gm, pm, _, wc = control.margin(L)
    nl = np.atleast_1d(np.squeeze(L.num[0][0]))
    dl = np.atleast_1d(np.squeeze(L.den[0][0]))
    b, a = signal.butter(lp_order, 2 * math.pi * f_lp, analog=True)
    num = np.polymul(b, np.polyadd(nl, dl))
    den = np.polymul(a, nl)
    num, den = np.trim_zeros(num, "f"), np.trim_zeros(den, "f")
    k = den[0]
    return DFCSDesign(kp=float(kp), ki=float(kp * wi), num=(num / k).tolist(), den=(den / k).tolist(),
                      gm_db=float(20 * math.log10(gm)), pm_deg=float(pm), f_c=float(wc / (2 * math.pi)))
