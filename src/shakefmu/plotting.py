"""Plots people would rather look at than read (matplotlib, Agg backend)."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

from .signals.at2 import G  # noqa: E402


def plot_tracking(path, t, reference, measured, title="", zoom=None):
    """Reference vs measured table acceleration: whole record, a zoom on the peak, and the PSDs."""
    t = np.asarray(t)
    r = np.asarray(reference) / G
    m = np.asarray(measured) / G
    fs = 1.0 / np.median(np.diff(t))
    fig, ax = plt.subplots(3, 1, figsize=(10, 9))
    ax[0].plot(t, r, "k", lw=0.8, label="reference")
    ax[0].plot(t, m, "r", lw=0.6, alpha=0.8, label="measured")
    ax[0].set_ylabel("table acceleration [g]")
    ax[0].legend(loc="upper right")
    ax[0].set_title(title)
    i = int(np.argmax(np.abs(r)))
    t1, t2 = zoom or (t[i] - 0.5, t[i] + 0.5)
    sel = (t >= t1) & (t <= t2)
    ax[1].plot(t[sel], r[sel], "k", lw=1.0, label="reference")
    ax[1].plot(t[sel], m[sel], "r", lw=0.8, label="measured")
    ax[1].set_ylabel("[g] (zoom)")
    ax[1].set_xlabel("time [s]")
    nper = min(r.size, int(4 * fs))
    f, pr = signal.welch(r, fs=fs, nperseg=nper)
    _, pm = signal.welch(m, fs=fs, nperseg=nper)
    ax[2].semilogy(f, pr, "k", lw=1.0, label="reference")
    ax[2].semilogy(f, pm, "r", lw=0.8, label="measured")
    ax[2].set_xlim(0, 60)
    ax[2].set_xlabel("frequency [Hz]")
    ax[2].set_ylabel("PSD [g$^2$/Hz]")
    ax[2].legend(loc="upper right")
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
