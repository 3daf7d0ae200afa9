"""Test signals for identification and verification (deterministic for a given seed)."""
import numpy as np

from ..errors import ConfigurationError
from ..models.checks import positive


def band_limited_random(duration, fs, f_lo, f_hi, rms=1.0, seed=0, order=4):
    """Gaussian noise band-passed (zero-phase Butterworth) to [f_lo, f_hi] [Hz], scaled to ``rms``."""
    positive("band_limited_random", "duration", duration)
    positive("band_limited_random", "fs", fs)
    if not 0 < f_lo < f_hi < fs / 2:
        raise ConfigurationError(f"band_limited_random: need 0 < f_lo < f_hi < fs/2, got {f_lo}, {f_hi}, fs={fs}")
    n = int(round(duration * fs))
    rng = np.random.Generator(np.random.PCG64(int(seed)))
    x = rng.standard_normal(n)
    # scipy.signal is imported where it is used: importing it costs about 0.8 s, which an FMU would
    # otherwise pay while being instantiated, whether or not it needs it
    from scipy import signal
    sos = signal.butter(order, [f_lo, f_hi], btype="band", fs=fs, output="sos")
    y = signal.sosfiltfilt(sos, x)
    return y * (rms / np.sqrt(np.mean(y ** 2)))


def sine(duration, fs, freq, amplitude=1.0):
    t = np.arange(int(round(duration * fs))) / fs
    return amplitude * np.sin(2 * np.pi * freq * t)


def sweep(duration, fs, f0, f1, amplitude=1.0, method="logarithmic"):
    from scipy import signal  # (see band_limited_random)
    t = np.arange(int(round(duration * fs))) / fs
    return amplitude * signal.chirp(t, f0, duration, f1, method=method)


def multisine(period, fs, freqs, amplitude=1.0, seed=0):
    """Periodic multisine with Schroeder-like random phases on exact bins of ``period`` [s]."""
    n = int(round(period * fs))
    rng = np.random.Generator(np.random.PCG64(int(seed)))
    k = np.unique(np.round(np.asarray(freqs) * period).astype(int))
    k = k[(k > 0) & (k < n // 2)]
    t = np.arange(n) / fs
    ph = rng.uniform(0, 2 * np.pi, k.size)
    x = np.sum(np.sin(2 * np.pi * np.outer(k / period, t) + ph[:, None]), axis=0)
    return amplitude * x / np.max(np.abs(x)), k / period
