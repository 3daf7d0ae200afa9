"""DFCS design from a plant model (python-control).

Procedure (what a careful lab does with a displacement loop on a lightly damped oil column):

1. PI displacement loop ``C = kp (1 + wi/s)``; ``kp`` is set so the loop has exactly the requested
   gain margin (default 6 dB) - the oil-column peak limits the gain, not the user's taste; the
   integral corner ``wi`` sits a decade below the resulting crossover;
2. the closed loop ``Gcl = CPe / (1 + CPe)``, ``e`` the loop delay ``exp(-s td)``, is inverted and made
   proper by a low-pass ``Glp``: shaping ``S = Glp (1 + CPe) / (CPe)`` (Twitchell and Symans'
   non-iterative command shaping; ``e`` in the numerator as a first-order Pade approximant). The
   low-pass is a Bessel filter normalized for a DC group delay of ``1/(2 pi f_lp)``: nearly a pure
   delay in the band, which the reference preview takes back -- the same treatment ATTC's
   feed-forward gets, so the comparison is between control structures, not filter phase;
3. the loop delay ``td`` the identification found (hold + transport) enters the margins through a
   Pade approximant; margins are checked and returned with the design.
"""
from dataclasses import dataclass
import math

import control
import numpy as np
from scipy import signal

from ..errors import ConfigurationError
from .analytic import nakata_tfs
from .margins import frd_margins, grid, lowest_crossover


@dataclass
class DFCSDesign:
    kp: float          # [V/m]
    ki: float          # [V/(m.s)]
    num: list          # shaping numerator, descending powers of s
    den: list          # shaping denominator
    gm_db: float       # achieved gain margin [dB]
    pm_deg: float      # phase margin [deg]
    f_c: float         # loop crossover [Hz]
    preview: float = 0.0  # how far ahead the reference must be seen [s] (low-pass delay + td)
    peak: tuple = None    # (frequency [Hz], phase margin [deg]) of a further crossover near a mode

    def parameters(self):
        """FMU parameter values of the DFCS component."""
        p = {"kp": self.kp, "ki": self.ki, "kd": 0.0, "n_num": len(self.num), "n_den": len(self.den)}
        for i, v in enumerate(self.num):
            p[f"num[{i + 1}]"] = v
        for i, v in enumerate(self.den):
            p[f"den[{i + 1}]"] = v
        return p


def design_dfcs(plant_xa_u=None, act=None, plat=None, gm_db=6.0, f_lp=100.0, lp_order=4, wi_ratio=0.1, td=0.0,
                lowpass="bessel"):
    """Design DFCS for the displacement plant ``plant_xa_u`` [m/V] (default: Nakata eq. 12).

    Parameters
    ----------
    plant_xa_u : control.TransferFunction, optional
    act, plat : parameter sets for the analytic plant when ``plant_xa_u`` is None
    gm_db : gain margin of the displacement loop [dB]
    f_lp, lp_order : low-pass of the command shaping [Hz], order (>= relative degree of the plant)
    wi_ratio : integral corner as a fraction of the crossover frequency [1]
    td : loop delay beyond the rational model [s] (in the margins; compensated by the preview)
    lowpass : "bessel" (delay-normalized, with preview) or "butter" (causal, no preview)

    Returns
    -------
    DFCSDesign
    """
    P = plant_xa_u if plant_xa_u is not None else nakata_tfs(act, plat)["xa_u"]
    num_p = np.atleast_1d(np.squeeze(P.num[0][0]))
    den_p = np.atleast_1d(np.squeeze(P.den[0][0]))
    reldeg = len(np.trim_zeros(den_p, "f")) - len(np.trim_zeros(num_p, "f"))
    if lowpass not in ("bessel", "butter"):
        raise ConfigurationError(f"DFCS design: lowpass must be 'bessel' or 'butter', got {lowpass!r}")
    if td < 0:
        raise ConfigurationError(f"DFCS design: delay td must be >= 0, got {td}")
    # margins on frequency-response data: the delay enters exactly
    f = grid(1e3)
    Pf = np.polyval(num_p, 2j * np.pi * f) / np.polyval(den_p, 2j * np.pi * f) * np.exp(-2j * np.pi * f * td)
    if lp_order < reldeg:
        raise ConfigurationError(f"DFCS design: low-pass order {lp_order} is below the plant's relative degree {reldeg}")
    # P-only margin first: it fixes the crossover, then the PI corner, then the final gain
    gm1, _, _ = frd_margins(Pf, f)
    if not np.isfinite(gm1):
        raise ConfigurationError("DFCS design: the plant has no phase crossover; cannot set a gain margin")
    kp = 10 ** ((gm1 - gm_db) / 20)
    for _ in range(4):
        # the corner sits below the loop's bandwidth: the lowest crossover, not one the oil-column peak
        # may add near its mode
        fc, _ = lowest_crossover(kp * Pf, f)
        wi = wi_ratio * 2 * math.pi * fc
        gm, pm, fc = frd_margins(kp * (1 + wi / (2j * np.pi * f)) * Pf, f)
        kp *= 10 ** ((gm - gm_db) / 20)
    Lf = kp * (1 + wi / (2j * np.pi * f)) * Pf
    gm, pm_min, f_min = frd_margins(Lf, f)
    # the margins at the bandwidth; a well-identified, lightly damped oil column may lift the loop above
    # 0 dB again near its mode, where the phase has passed -180 deg (phase-stabilized: reported, and
    # the closed loop checked below)
    fc, pm = lowest_crossover(Lf, f)
    peak = (float(f_min), float(pm_min)) if abs(f_min - fc) > 0.05 * fc else None
    C = control.tf([kp, kp * wi], [1, 0])
    L = C * P
    pade = control.tf(*control.pade(td, 3)) if td > 0 else 1
    if np.any(np.real(control.feedback(L * pade, 1).poles()) >= 0):
        raise ConfigurationError(f"DFCS design: the {gm_db:g} dB loop (kp {kp:.1f} V/m) is unstable on this plant "
                                 "model; ask for a larger gain margin (--gm-dfcs)")
    nl = np.atleast_1d(np.squeeze(L.num[0][0]))
    dl = np.atleast_1d(np.squeeze(L.den[0][0]))
    if lowpass == "bessel":
        b, a = signal.bessel(lp_order, 2 * math.pi * f_lp, analog=True, norm="delay")
        preview = 1.0 / (2 * math.pi * f_lp) + td
    else:
        b, a = signal.butter(lp_order, 2 * math.pi * f_lp, analog=True)
        preview = 0.0
    # The loop closes through the delay, so the closed loop to invert is C P e / (1 + C P e) with
    # e = exp(-s td): S = Glp (1 + C P e) / (C P e), of which the preview gives back exp(s td) and the
    # filter is Glp (C P e + 1) / (C P). Inverting the rational loop alone is off near the crossover
    # by the delay's phase there (a 0.3 ms delay left DFCS's PSD 2-3 % high at 5-10 Hz). A first-order
    # Pade approximant has the delay's unit gain, and its phase to 1e-4 rad up to 50 Hz for the
    # 0.25 ms hold, and near the crossover for delays up to 2 ms.
    pn, pd = (control.pade(td, 1) if td > 0 else ([1.0], [1.0]))
    num = np.polymul(b, np.polyadd(np.polymul(nl, pn), np.polymul(dl, pd)))
    den = np.polymul(a, np.polymul(nl, pd))
    num, den = np.trim_zeros(num, "f"), np.trim_zeros(den, "f")
    k = den[0]
    return DFCSDesign(kp=float(kp), ki=float(kp * wi), num=(num / k).tolist(), den=(den / k).tolist(),
                      gm_db=float(gm), pm_deg=float(pm), f_c=float(fc),
                      preview=float(preview), peak=peak)
