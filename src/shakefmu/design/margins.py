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


def grid(f_max, f_min=1e-2, n=4000):
    """Log-spaced frequencies [Hz] for margin evaluation."""
    return np.logspace(math.log10(f_min), math.log10(f_max), n)
