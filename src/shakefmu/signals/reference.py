r"""Reference motion for the table: a consistent, drift-free (acceleration, velocity, displacement)
triple from one corrected acceleration signal, scaled to the table's limits.

Processing (all in the frequency domain, so the three signals are exact derivatives of one
another and no numerical integrator can drift):

1. taper both ends of the record (cosine, ``taper`` s) and pad it with ``pre`` s of rest before
   and ``post`` s after;
2. zero-phase band-pass: Butterworth high-pass magnitude at ``f_hp`` (baseline correction) and
   low-pass at ``f_lp`` (the table's band; never above the record's Nyquist frequency);
3. interpolate to the output rate ``fs`` by zero-padding the spectrum (band-limited);
4. displacement :math:`D = -A/\omega^2`, a C2-smooth window to exactly zero in the pads (so the
   acceleration starts and ends at zero too), then
   :math:`V = j\omega D` and :math:`A = -\omega^2 D` recomputed from the windowed displacement.

Scaling: the triple is multiplied by ``scale``; if its peaks exceed the limits (stroke, velocity,
acceleration) it is either scaled down with the factor reported, or refused with
:class:`~shakefmu.errors.LimitError` naming the limit.
"""
from dataclasses import dataclass
import math

import numpy as np

from ..errors import ConfigurationError, LimitError
from ..models.checks import positive, nonnegative
from ..models.jit import c_entry, compiled, kernel
from .at2 import G


@dataclass
class TableLimits:
    """Motion limits of the table the reference must respect.

    Attributes
    ----------
    stroke : peak displacement allowed [m] (half the stroke less a margin)
    velocity : peak velocity [m/s]
    acceleration : peak acceleration [m/s2] (force limit / moving mass)
    """

    stroke: float = 0.068
    velocity: float = 0.60
    acceleration: float = 3.8 * G

    def validate(self):
        for n in ("stroke", "velocity", "acceleration"):
            positive("TableLimits", n, getattr(self, n))
        return self

    def exceeded_by(self, ref):
        """The limits ``ref`` (a :class:`Reference`) goes past, as text ("" if none)."""
        units = {"stroke": "m", "velocity": "m/s", "acceleration": "m/s2"}
        over = []
        for n, x in (("stroke", ref.disp), ("velocity", ref.vel), ("acceleration", ref.acc)):
            peak = float(np.max(np.abs(x))) if len(x) else 0.0
            if peak > getattr(self, n):
                lim = getattr(self, n)
                # the excess as a ratio too: a drive iterated up to the limit passes it by a few ppm
                by = f", {100.0 * (peak / lim - 1.0):.2g} % over" if lim > 0 else ""
                over.append(f"{n} limit (peak {peak:.4g} {units[n]} > {lim:.4g} {units[n]}{by})")
        return "; ".join(over)


@dataclass
class Reference:
    """A reference triple on a uniform grid starting at t = 0.

    Attributes
    ----------
    fs : sample rate [Hz]
    acc, vel, disp : [m/s2], [m/s], [m]
    factor : total amplitude factor applied to the source (scale x limit scaling) [1]
    limit_factor : part of ``factor`` due to the limits (1 if none) [1]
    limited_by : name of the limit that set ``limit_factor`` ("" if none)
    t0 : time of the first record sample in the output [s] (the pre-pad)
    """

    fs: float
    acc: np.ndarray
    vel: np.ndarray
    disp: np.ndarray
    factor: float = 1.0
    limit_factor: float = 1.0
    limited_by: str = ""
    t0: float = 0.0

    @property
    def duration(self):
        return self.acc.size / self.fs

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)
        if name in ("acc", "vel", "disp"):  # (also after an in-place ``ref.acc *= k``)
            object.__setattr__(self, "_views", None)

    def __getstate__(self):
        s = dict(self.__dict__)
        s.pop("_views", None)  # a memoryview neither pickles nor copies
        return s

    def __setstate__(self, s):
        self.__dict__.update(s)
        self.__dict__["_views"] = None

    def _lookup(self):
        # memoryviews of the three arrays: indexing one gives a Python float, whose arithmetic is
        # several times faster than numpy scalars' and rounds the same (IEEE double either way)
        v = self.__dict__.get("_views")
        if v is None:
            v = tuple(memoryview(np.ascontiguousarray(x, dtype=np.float64)) for x in (self.acc, self.vel, self.disp))
            object.__setattr__(self, "_views", v)
        return v

    def at(self, t):
        """(acc, vel, disp) at time ``t`` [s] (linear interpolation, zero outside)."""
        a, v, d = self.__dict__.get("_views") or self._lookup()
        return table_at(a, v, d, self.fs, t)


@kernel()
def table_at(a, v, d, fs, t):
    """(acc, vel, disp) of the tables ``a``, ``v``, ``d`` sampled at ``fs`` [Hz] at time ``t`` [s]
    (linear interpolation, zero outside): :meth:`Reference.at`."""
    x = t * fs
    i = int(math.floor(x + 1e-9))
    n = len(a)
    if i < 0 or i >= n:
        return 0.0, 0.0, 0.0
    f = x - i
    if f < 1e-9 or i + 1 >= n:
        return a[i], v[i], d[i]
    return (a[i] + f * (a[i + 1] - a[i]), v[i] + f * (v[i + 1] - v[i]), d[i] + f * (d[i + 1] - d[i]))


#: A reference source's array (:func:`reference_array`), which its compiled step reads and writes:
#: the time, the preview, the channels (each: present, sample rate, length, where its tables start),
#: the outputs (a, v, d of every channel, then the same ``preview`` s ahead), then the tables.
R_T, R_PREVIEW, R_NCH, R_CH = 0, 1, 2, 3


def reference_array(refs, preview):
    """The array of the references ``refs`` (a list of :class:`Reference` or None, one a channel),
    looked ahead by ``preview`` [s], as :func:`reference_seek` reads it (a float64 array)."""
    nch = len(refs)
    out0 = R_CH + 4 * nch
    base = out0 + 6 * nch
    head = [0.0, float(preview), float(nch)]
    tables = []
    for r in refs:
        if r is None:
            head += [0.0, 0.0, 0.0, 0.0]
            continue
        n = r.acc.size
        head += [1.0, float(r.fs), float(n), float(base)]
        tables += [np.asarray(r.acc, float), np.asarray(r.vel, float), np.asarray(r.disp, float)]
        base += 3 * n
    return np.concatenate([np.asarray(head + [0.0] * 6 * nch, float)] + tables)


def reference_outputs(io):
    """(first, end) of the outputs in a reference array: a (nch), v, d, then a, v, d ``preview`` s ahead."""
    nch = int(io[R_NCH])
    return R_CH + 4 * nch, R_CH + 10 * nch


@kernel()
def reference_seek(t, io):
    """The outputs of the reference array ``io`` at time ``t`` [s] (and ``io[R_PREVIEW]`` s later)."""
    io[R_T] = t
    nch = int(io[R_NCH])
    pre = io[R_PREVIEW]
    o = R_CH + 4 * nch
    for c in range(nch):
        h = R_CH + 4 * c
        a = v = d = ap = vp = dp = 0.0
        if io[h] != 0.0:
            fs, n, b = io[h + 1], int(io[h + 2]), int(io[h + 3])
            ta, tv, td = io[b:b + n], io[b + n:b + 2 * n], io[b + 2 * n:b + 3 * n]
            a, v, d = table_at(ta, tv, td, fs, t)
            ap, vp, dp = table_at(ta, tv, td, fs, t + pre) if pre != 0.0 else (a, v, d)
        io[o + c], io[o + nch + c], io[o + 2 * nch + c] = a, v, d
        io[o + 3 * nch + c], io[o + 4 * nch + c], io[o + 5 * nch + c] = ap, vp, dp


def reference_seeker():
    """:func:`reference_seek` as the models' path runs it (compiled where numba is)."""
    return compiled(reference_seek)


carray = None  # numba.carray, bound when the C entry below is compiled (shakefmu.models.jit.c_address)


@kernel()
def reference_tick(t, h, io):
    """A reference source's step: the outputs at its end."""
    reference_seek(t + h, io)
    return 0


@c_entry(reference_tick)
def reference_step_c(t, h, io, n):
    """:func:`reference_tick` as a C function of the array's address and length (for an FMU's binary)."""
    return reference_tick(t, h, carray(io, n))


def _butter_mag(f, fc, order, kind):
    with np.errstate(divide="ignore"):
        r = (f / fc) if kind == "low" else np.where(f > 0, fc / np.maximum(f, 1e-300), np.inf)
    return 1.0 / np.sqrt(1.0 + r ** (2 * order))


def _cos_ramp(n):
    return 0.5 - 0.5 * np.cos(np.pi * (np.arange(n) + 0.5) / n) if n > 0 else np.zeros(0)


def _smooth_ramp(n):
    """0 -> 1 with zero first and second derivatives at both ends (6x^5 - 15x^4 + 10x^3).

    The displacement window must be this smooth: acceleration is its second derivative, so a
    cosine ramp would make the "rest" start with a step in acceleration."""
    if n <= 0:
        return np.zeros(0)
    x = (np.arange(n) + 0.5) / n
    return x ** 3 * (10 - 15 * x + 6 * x * x)


def band_pass_mag(f, f_hp, f_lp, order=4, order_lp=None):
    """Magnitude of the reference's band-pass at ``f`` [Hz]: Butterworth high-pass at ``f_hp`` times
    low-pass at ``f_lp`` [Hz], of ``order`` (the low-pass of ``order_lp`` if given; zero phase:
    applied to a spectrum)."""
    return _butter_mag(f, f_hp, order, "high") * _butter_mag(f, f_lp, order_lp or order, "low")


def pad_window(n, fs, pre, post):
    """The window that brings a reference's displacement to rest: 1, with C2-smooth ramps from 0 over
    the first ``pre`` and to 0 over the last ``post`` seconds of ``n`` samples at ``fs`` [Hz]."""
    win = np.ones(n)
    nwp, nwq = int(round(pre * fs)), int(round(post * fs))
    if nwp:
        win[:nwp] = _smooth_ramp(nwp)
    if nwq:
        win[-nwq:] = _smooth_ramp(nwq)[::-1]
    return win


def derivatives(d, fs):
    """(acceleration, velocity) of the displacement ``d`` sampled at ``fs`` [Hz], exact in the frequency
    domain (the signal taken as periodic: it must start and end at rest, as :func:`pad_window` makes it)."""
    n = d.size
    w = 2 * np.pi * np.fft.rfftfreq(n, 1.0 / fs)
    Dw = np.fft.rfft(d)
    return np.fft.irfft(-(w ** 2) * Dw, n), np.fft.irfft(1j * w * Dw, n)


def make_reference(acc, dt, fs=2000.0, f_hp=0.1, f_lp=50.0, order=4, pre=1.0, post=2.0, taper=0.5,
                   scale=1.0, limits=None, auto_scale=True, name="record"):
    """Build a drift-free reference triple from an acceleration signal.

    Parameters
    ----------
    acc : array_like  acceleration [m/s2] sampled at ``dt`` [s]
    fs : output sample rate [Hz]
    f_hp, f_lp : band-pass corners [Hz]; ``order`` of each Butterworth magnitude
    pre, post : rest padding before and after the record [s]; ``taper`` end taper of the record [s]
    scale : amplitude factor [1] applied before the limit check
    limits : TableLimits or None (no limit check)
    auto_scale : scale down to the limits (True) or refuse (False)
    name : for messages

    Returns
    -------
    Reference
    """
    acc = np.asarray(acc, float)
    if acc.ndim != 1 or acc.size < 4:
        raise ConfigurationError(f"{name}: the acceleration signal needs at least 4 samples")
    if not np.all(np.isfinite(acc)):
        raise ConfigurationError(f"{name}: the acceleration signal has non-finite values")
    positive(name, "dt", dt)
    positive(name, "fs", fs)
    positive(name, "f_hp", f_hp)
    positive(name, "f_lp", f_lp)
    nonnegative(name, "scale", scale)
    for n_, v_ in (("pre", pre), ("post", post), ("taper", taper)):
        nonnegative(name, n_, v_)
    if f_hp >= f_lp:
        raise ConfigurationError(f"{name}: high-pass corner f_hp={f_hp} Hz must be below f_lp={f_lp} Hz")
    x = acc.copy()
    nt = min(int(round(taper / dt)), x.size // 2)
    if nt:
        r = _cos_ramp(nt)
        x[:nt] *= r
        x[-nt:] *= r[::-1]
    npre, npost = int(round(pre / dt)), int(round(post / dt))
    x = np.concatenate([np.zeros(npre), x, np.zeros(npost)])
    # frequency-domain processing at the source rate, on a length that is a whole number of
    # output samples too
    ratio = fs * dt
    n_src = x.size
    n_out = int(round(n_src * ratio))
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(n_src, dt)
    X = X * band_pass_mag(f, f_hp, min(f_lp, 0.5 / dt), order)
    # move to the output grid: same spectrum, more bins (band-limited interpolation)
    Xo = np.zeros(n_out // 2 + 1, complex)
    m = min(Xo.size, X.size)
    Xo[:m] = X[:m] * (n_out / n_src)
    if n_src % 2 == 0 and m == X.size:
        Xo[m - 1] *= 0.5  # split the source Nyquist bin (keeps a real signal real)
    w = 2 * np.pi * np.fft.rfftfreq(n_out, 1.0 / fs)
    D = np.zeros_like(Xo)
    D[1:] = -Xo[1:] / (w[1:] ** 2)
    d = np.fft.irfft(D, n_out)
    # window the displacement to exactly zero in the pads, then re-derive v and a from it
    d = d * pad_window(n_out, fs, pre, post)
    a, v = derivatives(d, fs)
    ref = Reference(fs=fs, acc=a * scale, vel=v * scale, disp=d * scale, factor=scale, t0=pre)
    if limits is not None:
        limits.validate()
        peaks = {"stroke": float(np.max(np.abs(ref.disp))), "velocity": float(np.max(np.abs(ref.vel))),
                 "acceleration": float(np.max(np.abs(ref.acc)))}
        ratios = {k: getattr(limits, k) / peaks[k] if peaks[k] > 0 else math.inf for k in peaks}
        which = min(ratios, key=ratios.get)
        if ratios[which] < 1.0:
            units = {"stroke": "m", "velocity": "m/s", "acceleration": "m/s2"}
            if not auto_scale:
                raise LimitError(
                    f"{name}: scaled motion exceeds the table's {which} limit "
                    f"(peak {peaks[which]:.4g} {units[which]} > {getattr(limits, which):.4g} {units[which]}); "
                    f"scale by {ratios[which]:.4f} or less, or enable auto_scale")
            k = ratios[which]
            ref.acc *= k
            ref.vel *= k
            ref.disp *= k
            ref.factor *= k
            ref.limit_factor = k
            ref.limited_by = which
    return ref
