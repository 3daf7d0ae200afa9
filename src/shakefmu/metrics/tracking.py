"""Tracking metrics as scored by Nakata 2010, Table 1 (plus NRMS and peak error)."""
import numpy as np
from scipy import signal

from ..errors import ConfigurationError
from ..models.sixdof import DOFS
from ..signals.at2 import G


def band_limit(x, fs, f_band=50.0):
    """``x`` low-passed zero-phase to the scored band (Butterworth, 4th order, ``f_band`` [Hz])."""
    if not 0 < f_band < fs / 2:
        raise ConfigurationError(f"tracking_metrics: f_band must be in (0, {fs / 2}) Hz, got {f_band}")
    return signal.sosfiltfilt(signal.butter(4, f_band, fs=fs, output="sos"), x)


#: the rate the Table-1 metrics are taken at [Hz]: the controllers' (Nakata's 2 kHz), for every
#: command that scores a run (run, compare, sweep, the API), whatever rate its results are kept at
SCORE_RATE = 2000.0


def table1(time, reference, measured, rate=SCORE_RATE, f_band=50.0):
    """:func:`tracking_metrics` of a run on its samples at the multiples of 1/``rate`` [s].

    Parameters
    ----------
    time : array_like
        Sample times [s]; must contain every multiple of 1/``rate`` in the run.
    reference, measured : array_like
        Reference and measured table acceleration [m/s2] at ``time``.
    rate : float
        Scoring rate [Hz].

    Returns
    -------
    dict
        The metrics of :func:`tracking_metrics` and ``score_rate_hz``.
    """
    t = np.asarray(time, float)
    k = np.round(t * rate)
    on = np.abs(t * rate - k) < 1e-6
    ks = k[on]
    if ks.size < 8 or np.any(np.diff(ks) != 1):
        step = float(np.median(np.diff(t))) if t.size > 1 else float("nan")
        raise ConfigurationError(f"the Table-1 metrics are taken at {rate:g} Hz; these samples are {step:g} s "
                                 f"apart, not at every multiple of 1/{rate:g} s")
    m = tracking_metrics(np.asarray(reference, float)[on], np.asarray(measured, float)[on], rate, f_band=f_band)
    m["score_rate_hz"] = float(rate)
    return m


def tracking_metrics(reference, measured, fs, nperseg=None, f_band=50.0):
    """Compare measured with reference table acceleration.

    Both signals are first low-passed to the table's operational band (zero-phase Butterworth,
    4th order, ``f_band``): the reference carries nothing above it, and accelerometer noise
    beyond the band is not tracking error. ``nrms_raw_pct`` is the NRMS without that filter.

    Parameters
    ----------
    reference, measured : array_like
        Acceleration [m/s2] on the same time grid.
    fs : float
        Sample rate [Hz].
    nperseg : int, optional
        Welch segment length (default: 4 s of data, at most the signal).
    f_band : float or None
        Upper edge of the scored band [Hz] (None: no filter).

    Returns
    -------
    dict
        ``rms_time_g``: RMS of (measured - reference) [g]; ``rms_freq_g2hz``: RMS over frequency of
        the difference of the PSDs (Welch, in g^2/Hz) [g^2/Hz]; ``nrms_pct``: time RMS error as % of
        the reference RMS [%]; ``peak_err_g``: max |error| [g]; ``pga_ref_g``: reference peak [g].
    """
    r = np.asarray(reference, float) / G
    m = np.asarray(measured, float) / G
    if r.shape != m.shape or r.ndim != 1 or r.size < 8:
        raise ConfigurationError("tracking_metrics: reference and measured need the same length (>= 8)")
    e_raw = m - r
    if f_band is not None:
        r = band_limit(r, fs, f_band)
        m = band_limit(m, fs, f_band)
    e = m - r
    rms_ref = float(np.sqrt(np.mean(r ** 2)))
    nper = int(nperseg or min(r.size, int(4 * fs)))
    _, pr = signal.welch(r, fs=fs, nperseg=nper)
    _, pm = signal.welch(m, fs=fs, nperseg=nper)
    return {
        "rms_time_g": float(np.sqrt(np.mean(e ** 2))),
        "rms_freq_g2hz": float(np.sqrt(np.mean((pm - pr) ** 2))),
        "nrms_pct": float(100 * np.sqrt(np.mean(e ** 2)) / rms_ref) if rms_ref > 0 else float("nan"),
        "peak_err_g": float(np.max(np.abs(e))),
        "pga_ref_g": float(np.max(np.abs(r))),
        "nrms_raw_pct": float(100 * np.sqrt(np.mean(e_raw ** 2)) / rms_ref) if rms_ref > 0 else float("nan"),
    }


def sixdof_tracking(time, references, measured, dofs=DOFS):
    """Tracking per DOF of a 6-DOF run, as compare-6dof scores it: :func:`tracking_metrics` of each
    DOF's measured against reference control-point acceleration. Translations are scored in g,
    rotations in rad/s2 (their reference is zero in an earthquake: the error is the parasitic
    rotation, and it has no NRMS).

    Parameters
    ----------
    time : array_like
        Sample times [s], evenly spaced.
    references, measured : sequence of six array_like
        Per DOF, translations in m/s2 and rotations in rad/s2.
    dofs : sequence of str
        The DOFs' keys, in that order.

    Returns
    -------
    dict
        ``rms_<dof>`` [g | rad/s2], ``peak_ref_<dof>`` [g | rad/s2] and ``nrms_<dof>_pct`` [%; None
        for a rotation or a DOF at rest].
    """
    t = np.asarray(time, float)
    fs = 1.0 / float(np.median(np.diff(t)))
    out = {}
    for k, d in enumerate(dofs):
        u = 1.0 if k < 3 else G  # tracking_metrics divides by g; a rotation stays in rad/s2
        m = tracking_metrics(np.asarray(references[k]) * u, np.asarray(measured[k]) * u, fs)
        out[f"rms_{d}"] = m["rms_time_g"]
        out[f"peak_ref_{d}"] = m["pga_ref_g"]
        out[f"nrms_{d}_pct"] = m["nrms_pct"] if k < 3 and m["pga_ref_g"] > 0 else None
    return out
