"""Stability margins from frequency-response data (python-control FRD), so that delays enter
exactly as e^{-j w td} instead of through high-order Pade polynomials."""
import math

import control
import numpy as np


def frd_margins(L, f):
    """Gain margin [dB], phase margin [deg] and gain crossover [Hz] of a loop response ``L`` at ``f`` [Hz].

    An infinite gain margin (no phase crossover in ``f``) is returned as ``inf``.
    """
    gm, pm, _, _, wgc, _ = control.stability_margins(control.frd(np.asarray(L), 2 * np.pi * np.asarray(f)))
    gm_db = 20 * math.log10(gm) if gm and np.isfinite(gm) else math.inf
    return float(gm_db), float(pm), float(wgc / (2 * np.pi))


def lowest_crossover(L, f):
    """The lowest gain crossover [Hz] of a loop response ``L`` at ``f`` [Hz] and its phase margin [deg]:
    the loop's bandwidth, where :func:`frd_margins` gives the crossover of least phase margin (a
    lightly damped mode may lift the loop above 0 dB again far above its bandwidth). ``(nan, nan)``
    when there is none."""
    _, pm, _, _, wgc, _ = control.stability_margins(control.frd(np.asarray(L), 2 * np.pi * np.asarray(f)),
                                                     returnall=True)
    found = [(w, p) for w, p in zip(np.atleast_1d(wgc), np.atleast_1d(pm)) if np.isfinite(w)]
    if not found:
        return math.nan, math.nan
    w, p = min(found)
    return float(w / (2 * np.pi)), float(p)


def grid(f_max, f_min=1e-2, n=4000):
    """Log-spaced frequencies [Hz] for margin evaluation."""
    return np.logspace(math.log10(f_min), math.log10(f_max), n)


def fast_margins(L, f):
    """Gain margin [dB] and phase margin [deg] of a loop response ``L`` on a dense grid ``f`` [Hz].

    The same quantities as :func:`frd_margins` from the crossings on the grid (no interpolation);
    used inside design searches that evaluate thousands of candidate loops, where the FRD
    machinery costs a hundred times more. Infinite when there is no crossing.
    """
    L = np.asarray(L)
    mag = np.abs(L)
    ph = np.unwrap(np.angle(L))
    # phase crossings of -180 deg (mod 360) and gain crossings of 0 dB
    k = np.floor((ph + np.pi) / (2 * np.pi))
    pc = np.nonzero(np.diff(k) != 0)[0]
    gc = np.nonzero(np.diff(np.sign(mag - 1.0)) != 0)[0]
    gm = min((-20 * math.log10(mag[i]) for i in pc), default=math.inf)
    pm = min((math.degrees((ph[i] + np.pi) % (2 * np.pi)) for i in gc), default=math.inf)
    return float(gm), float(pm)
