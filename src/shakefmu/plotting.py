"""Plots people would rather look at than read.

Figures are :class:`matplotlib.figure.Figure` objects made without pyplot: writing a PNG needs no
backend, so nothing here switches the caller's (an interactive session, a notebook) and no figure
is left open in pyplot's registry."""
import numpy as np

from .signals.at2 import G


class Result:
    """What every shakefmu result offers: its numbers as JSON and a plot, drawn on the caller's axes
    or a new figure, that is returned (nothing is shown or switched globally).

    Subclasses define :meth:`to_json` and :meth:`plot`."""

    def to_json(self):
        """The result as a JSON-serializable dict (numbers in SI or the units the keys say)."""
        raise NotImplementedError

    def save_json(self, path):
        """Write :meth:`to_json` to ``path``.

        Parameters
        ----------
        path : str or Path

        Returns
        -------
        Path
        """
        import json
        from pathlib import Path
        path = Path(path)
        path.write_text(json.dumps(self.to_json(), indent=1) + "\n")
        return path

    def plot(self, ax=None):
        """Draw the result.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or array of them, optional
            Where to draw (the result's own layout says how many); default: a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        raise NotImplementedError

    def savefig(self, path, dpi=110):
        """:meth:`plot` on a new figure, written to ``path``.

        Parameters
        ----------
        path : str or Path
        dpi : int

        Returns
        -------
        Path
        """
        from pathlib import Path
        self.plot().savefig(path, dpi=dpi)
        return Path(path)


def axes(ax, nrows=1, ncols=1, figsize=None, **kw):
    """``ax`` as given, or new axes of that grid on a new figure.

    Parameters
    ----------
    ax : matplotlib.axes.Axes, array of them, or None
    nrows, ncols, figsize, **kw
        As :func:`subplots`, for a new figure.

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes or numpy.ndarray of them

    Raises
    ------
    ValueError
        If ``ax`` does not hold ``nrows`` x ``ncols`` axes.
    """
    if ax is None:
        return subplots(nrows, ncols, figsize=figsize, **kw)
    arr = np.asarray(ax, dtype=object)
    if arr.size != nrows * ncols:
        raise ValueError(f"this plot draws on {nrows} x {ncols} axes, got {arr.size}")
    first = arr.flat[0]
    if arr.size == 1:
        return first.figure, first
    # shaped as subplots squeezes them: one row or column 1-D, a grid 2-D
    return first.figure, arr.reshape(nrows, ncols) if nrows > 1 and ncols > 1 else arr.ravel()


def subplots(nrows=1, ncols=1, figsize=None, **kw):
    """A new figure and its axes, as :func:`matplotlib.pyplot.subplots` returns them.

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    figsize : tuple of float, optional
        Width and height in inches.
    **kw
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex``, ``squeeze`` ...).

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes or numpy.ndarray of them
    """
    from matplotlib.figure import Figure  # here: importing this module (the Result base) stays cheap
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


def _finish(fig, ax, path):
    """Grid every axes, lay out, write ``path`` and free the figure; return the path."""
    for a in np.ravel(ax):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def psd_limits(ax, f, psds, fmax=60.0, decades=7.0):
    """Fit a log PSD axis to what the band holds: from ``decades`` below the highest peak up to a
    little above it (a numerically tiny tail would otherwise stretch it to 1e-24 and flatten the
    part that matters)."""
    f = np.asarray(f)
    band = (f > 0) & (f <= fmax)
    top = max(float(np.max(np.asarray(p)[band])) for p in psds)
    if top > 0 and np.isfinite(top):
        ax.set_ylim(top * 10.0 ** -decades, top * 3.0)
    ax.set_xlim(0, fmax)


def plot_tracking(path, t, reference, measured, title="", zoom=None):
    """Reference vs measured table acceleration: whole record, a zoom on the peak, and the PSDs."""
    t = np.asarray(t)
    r = np.asarray(reference) / G
    m = np.asarray(measured) / G
    fs = 1.0 / np.median(np.diff(t))
    fig, ax = subplots(3, 1, figsize=(10, 9))
    # the measured trace underneath, wide and translucent; the reference thin on top, so both show
    ax[0].plot(t, m, "r", lw=1.2, alpha=0.6, label="measured")
    ax[0].plot(t, r, "k", lw=0.6, label="reference", zorder=3)
    ax[0].set_ylabel("table acceleration [g]")
    ax[0].legend(loc="upper right")
    ax[0].set_title(title)
    i = int(np.argmax(np.abs(r)))
    t1, t2 = zoom or (t[i] - 0.5, t[i] + 0.5)
    sel = (t >= t1) & (t <= t2)
    ax[1].plot(t[sel], m[sel], "r", lw=1.6, alpha=0.6, label="measured")
    ax[1].plot(t[sel], r[sel], "k", lw=0.9, label="reference", zorder=3)
    ax[1].set_ylabel("[g] (zoom)")
    ax[1].set_xlabel("time [s]")
    nper = min(r.size, int(4 * fs))
    from scipy import signal
    f, pr = signal.welch(r, fs=fs, nperseg=nper)
    _, pm = signal.welch(m, fs=fs, nperseg=nper)
    ax[2].semilogy(f, pm, "r", lw=1.4, alpha=0.6, label="measured")
    ax[2].semilogy(f, pr, "k", lw=0.8, label="reference", zorder=3)
    psd_limits(ax[2], f, (pr, pm))
    ax[2].set_xlabel("frequency [Hz]")
    ax[2].set_ylabel("PSD [g$^2$/Hz]")
    ax[2].legend(loc="upper right")
    return _finish(fig, ax, path)


def _clip_start(ax, t, series, settle=0.2):
    """y-limits from the series after the first ``settle`` s, so a start-up transient does not hide
    the record; the transient's peak is written on the axes when it is clipped."""
    late = t > t[0] + settle
    if late.sum() < 2:
        return
    hi = max(float(np.max(np.abs(y[late]))) for y in series) * 1.15 or 1.0
    peak = max(float(np.max(np.abs(y))) for y in series)
    ax.set_ylim(-hi, hi)
    if peak > hi:
        ax.text(0.01, 0.04, f"start-up transient up to {peak:.3g} (clipped)", transform=ax.transAxes, fontsize=7)


def plot_tracking_6dof(path, t, references, measured, title=""):
    """The 6-DOF table's tracking: per translation the reference with the measured acceleration, the
    three errors, and the parasitic rotations (their reference is zero).

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    t : array_like
        Sample times [s].
    references, measured : sequence of array_like
        Six series each, X, Y, Z [m/s2] and Rx, Ry, Rz [rad/s2].
    title : str
        The figure's title.
    """
    t = np.asarray(t)
    fig, ax = subplots(5, 1, figsize=(10, 13), sharex=True)
    errs = []
    for k, lab in enumerate("XYZ"):
        r, m = np.asarray(references[k]) / G, np.asarray(measured[k]) / G
        ax[k].plot(t, m, "r", lw=1.2, alpha=0.6, label="measured")
        ax[k].plot(t, r, "k", lw=0.6, label="reference", zorder=3)
        ax[k].set_ylabel(f"{lab} [g]")
        ax[k].legend(loc="upper right", fontsize=8, ncol=2)
        _clip_start(ax[k], t, (r, m))
        errs.append(m - r)
    for e, lab in zip(errs, "XYZ"):
        ax[3].plot(t, e, lw=0.7, alpha=0.8, label=lab)
    ax[3].set_ylabel("error [g]")
    _clip_start(ax[3], t, errs)
    rot = [np.asarray(measured[3 + k]) for k in range(3)]
    for y, lab in zip(rot, ("Rx", "Ry", "Rz")):
        ax[4].plot(t, y, lw=0.7, alpha=0.8, label=lab)
    _clip_start(ax[4], t, rot)
    ax[4].set_ylabel("parasitic rotation [rad/s$^2$]")
    ax[4].set_xlabel("time [s]")
    for a in ax[3:]:
        a.legend(loc="upper right", fontsize=8, ncol=3)
    ax[0].set_title(title)
    return _finish(fig, ax, path)
