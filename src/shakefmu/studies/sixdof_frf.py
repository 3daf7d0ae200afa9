"""The 6-DOF table's closed-loop acceleration FRF matrix (ADC paper eq. 20, Figs. 8-9).

Each DOF is excited in turn with band-limited random acceleration by the system's SixDofMotion
component (``ref``), through the full co-simulation; column ``j`` of the matrix is the H1 estimate
(Welch cross- over auto-spectrum) from the reference acceleration of DOF ``j`` to the six
control-point accelerations of the platform, with its coherence. Units as in the paper: translations
in g, rotations in rad/s2, so the diagonal is dimensionless and the off-diagonal terms are 1,
g/(rad/s2) or (rad/s2)/g.
"""
from dataclasses import dataclass, field
import json
import logging
import math
from pathlib import Path

import numpy as np
from scipy import signal

from ..errors import ConfigurationError
from ..catalogue import ACTUATORS, CTRL, MOTION, PLATFORM, params_of
from ..cosim.batch import map_jobs
from ..cosim.ssp import as_parameters
from ..plotting import Result, axes
from ..models.sixdof import DOFS, LABELS  # noqa: F401 (LABELS: the studies' import)
from ..signals.at2 import G

log = logging.getLogger(__name__)

#: band of the coupling figure of merit [Hz] (the issue's and the paper's 1-50 Hz)
COUPLING_BAND = (1.0, 50.0)
#: coherence below which a coupling maximum is flagged as mostly not the input's doing [1]
WEAK_COHERENCE = 0.5


def _unit_scale(k):
    """Factor from SI to the paper's units for DOF k (translations in g)."""
    return 1.0 / G if k < 3 else 1.0


@dataclass
class FrfMatrix(Result):
    """A measured (or modelled) 6x6 acceleration FRF matrix.

    Attributes
    ----------
    controller : name of the controller ("ADC", "TVC", ...)
    f : frequencies [Hz]
    H : (len(f), 6, 6) complex, ``H[:, i, j]`` = output DOF i / input DOF j [paper units]
    coh : (len(f), 6, 6) coherence [1] (NaN for a model)
    excited : input DOFs measured (columns; the others are NaN)
    band : excitation band [Hz]
    meta : how it was measured
    """

    controller: str
    f: np.ndarray
    H: np.ndarray
    coh: np.ndarray
    excited: list
    band: tuple
    meta: dict = field(default_factory=dict)

    def bandwidth(self, f_lo=None):
        """-3 dB bandwidth of each diagonal term [Hz]: the first frequency above ``f_lo`` (default the
        excitation's lower edge) where |h_jj| falls below -3 dB; None for a DOF not excited, the band's
        upper edge if the response stays above -3 dB throughout (see :meth:`bandwidth_censored`)."""
        f_lo = self.band[0] if f_lo is None else f_lo
        out = []
        for j in range(6):
            if j not in self.excited:
                out.append(None)
                continue
            sel = (self.f >= f_lo) & (self.f <= self.band[1])
            mag = 20 * np.log10(np.abs(self.H[sel, j, j]))
            below = np.nonzero(mag < -3.0)[0]
            out.append(float(self.f[sel][below[0]]) if below.size else float(self.f[sel][-1]))
        return out

    def bandwidth_censored(self):
        """Per DOF: True where the -3 dB point lies beyond the excitation band."""
        bw = self.bandwidth()
        top = float(self.f[self.f <= self.band[1]][-1])
        return [b is not None and b >= top for b in bw]

    def _off_diagonal(self, band, value):
        """6x6 nested list of ``value(h, coh)`` over ``band`` for each measured off-diagonal term; the
        diagonal and unexcited columns None."""
        sel = (self.f >= band[0]) & (self.f <= band[1])
        out = [[None] * 6 for _ in range(6)]
        for i in range(6):
            for j in self.excited:
                if i != j:
                    out[i][j] = value(self.H[sel, i, j], self.coh[sel, i, j])
        return out

    def coupling_max_db(self, band=COUPLING_BAND):
        """6x6 nested list: max over ``band`` of 20 log10 |h_ij| [dB], diagonal and unexcited columns None."""
        return self._off_diagonal(band, lambda h, coh: float(np.max(20 * np.log10(np.abs(h)))))

    def coupling_coherence(self, band=COUPLING_BAND):
        """6x6 nested list: the coherence at the frequency of each coupling maximum [1] (None as in
        :meth:`coupling_max_db`). Low coherence there means the maximum is mostly response to something
        other than the input -- sensor noise, distortion -- which averaging lowers only slowly."""
        def at_max(h, coh):
            c = float(coh[int(np.argmax(np.abs(h)))])
            return c if math.isfinite(c) else None
        return self._off_diagonal(band, at_max)

    def diagonal_deviation_db(self, band=COUPLING_BAND):
        """Per excited DOF, the largest |20 log10 |h_jj|| over ``band`` [dB] (flatness of tracking)."""
        sel = (self.f >= band[0]) & (self.f <= band[1])
        return [float(np.max(np.abs(20 * np.log10(np.abs(self.H[sel, j, j]))))) if j in self.excited else None
                for j in range(6)]

    def plot(self, ax=None, linear=None):
        """Figs. 8-9 of this matrix (:func:`draw`), with ``linear`` (a modelled FrfMatrix) dashed.

        Parameters
        ----------
        ax : 4 x 4 array of matplotlib.axes.Axes, optional
            Default: a new figure.
        linear : FrfMatrix, optional

        Returns
        -------
        matplotlib.figure.Figure
        """
        return draw([self], ax=ax, linear=[linear] if linear is not None else None)

    def to_json(self):
        """The figures of merit (bandwidths, coupling maxima and their coherence, flatness) and the
        whole matrix in dB with its coherence."""
        coh_band = (self.f >= COUPLING_BAND[0]) & (self.f <= COUPLING_BAND[1])
        return {"controller": self.controller,
                "units": "translations in g, rotations in rad/s2 (ADC paper eq. 20)",
                "freq_hz": self.f.tolist(),
                "bandwidth_hz": self.bandwidth(),
                "bandwidth_beyond_band": self.bandwidth_censored(),
                "coupling_max_db": self.coupling_max_db(),
                "coupling_band_hz": list(COUPLING_BAND),
                "coupling_coherence_at_max": self.coupling_coherence(),
                "diagonal_max_deviation_db": self.diagonal_deviation_db(),
                "diagonal_coherence_min": [float(np.min(self.coh[coh_band, j, j])) if j in self.excited else None
                                           for j in range(6)],
                "excitation": {"band_hz": list(self.band), **self.meta},
                "h_db": [[(20 * np.log10(np.abs(self.H[:, i, j]))).tolist() if j in self.excited else None
                          for j in range(6)] for i in range(6)],
                "coherence": [[self.coh[:, i, j].tolist() if j in self.excited else None for j in range(6)]
                              for i in range(6)]}


def mimo_h1(x, y, **welch):
    """Multiple-input H1 estimate from uncorrelated (or at least not fully correlated) inputs.

    ``H(f) = S_yx(f) S_xx(f)^-1`` with the Welch cross-spectral matrices, and the multiple coherence
    of each output, ``S_yx S_xx^-1 S_xy / S_yy`` (Bendat & Piersol, ch. 7).

    Parameters
    ----------
    x : (n_in, n) inputs; y : (n_out, n) outputs
    welch : keyword arguments of :func:`scipy.signal.csd` (fs, nperseg, noverlap, window, detrend)

    Returns
    -------
    f [Hz], H (len(f), n_out, n_in) complex, coherence (len(f), n_out) [1]
    """
    x, y = np.atleast_2d(x), np.atleast_2d(y)
    f, Sxx = signal.csd(x[:, None, :], x[None, :, :], **welch)   # Sxx[i, j] = E[conj(X_i) X_j]
    _, Sxy = signal.csd(x[:, None, :], y[None, :, :], **welch)   # Sxy[j, i] = E[conj(X_j) Y_i]
    _, Syy = signal.welch(y, **welch)
    Sxx, Sxy = np.moveaxis(Sxx, -1, 0), np.moveaxis(Sxy, -1, 0)  # (nf, n_in, n_in), (nf, n_in, n_out)
    # y = H x  =>  Sxy = Sxx H^T per bin (Sxx Hermitian): solve instead of inverting
    # bins where the inputs carry nothing independent (DC after detrending, far beyond the band) have
    # a singular input spectrum: no estimate there (NaN)
    ok = np.linalg.matrix_rank(Sxx) == Sxx.shape[1]
    Ht = np.full(Sxy.shape, np.nan, complex)
    Ht[ok] = np.linalg.solve(Sxx[ok], Sxy[ok])
    with np.errstate(divide="ignore", invalid="ignore"):
        H = np.swapaxes(Ht, 1, 2)
        num = np.einsum("fji,fji->fi", np.conj(Sxy), Ht).real
        coh = num / Syy.T
    return f, H, coh


def _excite(job):
    """One co-simulation with random excitation (in a worker process, or here): the H1 estimate from the
    excited DOFs' reference accelerations to the six control-point accelerations [paper units]."""
    from ..cosim.execution import run_system
    spec, inputs, params, stop, segment, trim = job
    cols = [f"{MOTION}.a_ref_{DOFS[j]}" for j in inputs] + [f"{PLATFORM}.a_{d}" for d in DOFS]
    res = run_system(spec, stop_time=stop, params=params, progress=False, csv=False, columns=cols,
                     record_every=2, build=False, in_process=True)
    r = res.recorder
    t = r.time
    keep = (t >= trim[0]) & (t <= trim[1])
    fs = round(1.0 / float(np.median(np.diff(t))), 6)  # exact bins: the time grid carries rounding
    x = np.array([r[f"{MOTION}.a_ref_{DOFS[j]}"][keep] * _unit_scale(j) for j in inputs])
    y = np.array([r[f"{PLATFORM}.a_{d}"][keep] * _unit_scale(i) for i, d in enumerate(DOFS)])
    nper = int(round(segment * fs))
    f, H, coh = mimo_h1(x, y, fs=fs, nperseg=nper, noverlap=nper // 2, window="hann", detrend="constant")
    return inputs, f, H, coh, float(res.info.wall_s), float(t[-1])


def controller_name(system):
    return Path(system.component(CTRL).source).stem


def measure(spec, duration=64.0, band=(1.0, 120.0), amplitude=1.0, rot_amplitude=1.0, dofs=range(6), seed=11,
            segment=2.0, jobs=2, progress=True, simultaneous=False, params=()):
    """Measure the closed-loop acceleration FRF matrix of a 6-DOF system by co-simulation.

    Parameters
    ----------
    spec : .ssd of a 6-DOF system (components ``ref`` SixDofMotion, ``ctrl``, ``platform``)
    duration : excitation length per DOF [s]
    band : excitation band [Hz]
    amplitude, rot_amplitude : excitation RMS of translations [m/s2] and rotations [rad/s2]
    dofs : the DOFs to excite, 0..5 (X, Y, Z, Rx, Ry, Rz)
    seed : random seed of the first DOF's excitation (DOF j uses seed + j)
    segment : Welch segment [s] (frequency resolution 1/segment)
    jobs : worker processes (each loads its own FMUs); the runs call shakefmu's FMUs in-process
        (their adapters without the FMI calls, bit-identical to the FMI runs)
    progress : show a bar over the runs
    simultaneous : excite all six DOFs at once with independent signals (seeds ``seed + j``) and
        estimate the matrix by multiple-input H1 (:func:`mimo_h1`) from one run of ``duration``;
        ``coh[:, i, :]`` is then the multiple coherence of output ``i``
    params : further "comp.name=value" overrides for every run (e.g. a perturbed plant; the actuators
        then start at its static preload, :func:`static_preload`)

    Returns
    -------
    FrfMatrix
    """
    from ..cosim.ssp import read_ssd
    from ..fmi.build import ensure_system_built
    system = read_ssd(spec)
    names = {c.name for c in system.components}
    if not {MOTION, CTRL, PLATFORM} <= names:
        raise ConfigurationError(f"{system.path}: a 6-DOF system needs the components ref, ctrl and platform, "
                                 f"has {sorted(names)}")
    dofs = sorted({int(j) for j in dofs})
    if not dofs or not all(0 <= j < 6 for j in dofs):
        raise ConfigurationError(f"frf: DOFs must be within 0..5, got {dofs}")
    if not 0 < band[0] < band[1]:
        raise ConfigurationError(f"frf: the band must be 0 < f0 < f1, got {band}")
    for n, v in (("duration", duration), ("segment", segment), ("amplitude", amplitude),
                 ("rot_amplitude", rot_amplitude)):
        if not (math.isfinite(v) and v > 0):
            raise ConfigurationError(f"frf: {n} must be > 0, got {v}")
    taper, pre = 0.5, 0.5
    if duration < 2 * taper + 2 * segment:
        raise ConfigurationError(f"frf: duration {duration} s is too short for two {segment} s segments")
    ensure_system_built(system)
    if params:  # a perturbed plant starts from its own equilibrium
        params = list(params) + static_preload(system, params)
    stop = pre + duration
    trim = (pre + taper, pre + duration - taper)
    if simultaneous and dofs != list(range(6)):
        raise ConfigurationError("frf: simultaneous excitation drives all six DOFs")
    # the whole band must reach the table: the reference's own low-pass sits well above it, its
    # baseline high-pass at the band's lower edge (lower, a random record drifts centimetres below
    # the band, and the table's kinematic nonlinearities then colour the coupling)
    def ref(**values):
        return as_parameters({f"{MOTION}.{k}": v for k, v in values.items()})
    common = as_parameters(params) + ref(signal=1, f0=band[0], f1=band[1], length=duration, pre=pre, post=0.5,
                                         f_lp=2.0 * band[1], f_hp=band[0])
    if simultaneous:
        jobs_ = [(str(spec), dofs, common + ref(dof=0, amplitude=amplitude, rot_amplitude=rot_amplitude,
                                                seed=int(seed)), stop, segment, trim)]
    else:
        jobs_ = [(str(spec), [j], common + ref(dof=j + 1, seed=int(seed) + j,
                                               amplitude=amplitude if j < 3 else rot_amplitude),
                  stop, segment, trim) for j in dofs]
    results = []
    for r in map_jobs(_excite, jobs_, jobs, progress and not simultaneous, unit="DOF",
                      desc=f"FRF {Path(spec).stem}"):
        results.append(r)
        log.info("FRF %s: %s done (%.1f s wall)", Path(spec).stem, "+".join(LABELS[j] for j in r[0]), r[4])
    keep = results[0][1] <= 1.5 * band[1]  # beyond, nothing was excited
    f = results[0][1][keep]
    H = np.full((f.size, 6, 6), np.nan, complex)
    coh = np.full((f.size, 6, 6), np.nan)
    for inputs, _, Hj, cj, _, _ in results:
        for c, j in enumerate(inputs):
            H[:, :, j] = Hj[keep, :, c]
            coh[:, :, j] = cj[keep]  # one input: the ordinary coherence; several: each output's multiple one
    wall = sum(r[4] for r in results)
    sim = sum(r[5] for r in results)
    meta = {"duration_s": duration, "amplitude_m_s2": amplitude, "rot_amplitude_rad_s2": rot_amplitude,
            "segment_s": segment, "seed": int(seed), "wall_s": wall, "real_time_factor": sim / max(wall, 1e-9),
            "method": "simultaneous (multiple-input H1; coherence: multiple coherence of each output)"
            if simultaneous else "one DOF at a time (H1 per column)"}
    return FrfMatrix(controller_name(system), f, H, coh, dofs, tuple(band), meta)


def model_of(system):
    """(SixDofModel, controller parameters): the model a 6-DOF system's controller was designed on,
    rebuilt from its ``ctrl`` parameters."""
    from ..control.sixdof import SixDofModel
    from ..fmus.sixdof_common import ACTUATOR_MODEL, PLATFORM_ARRAYS, PLATFORM_SCALARS
    from ..models.sixdof import SixDofParams, actuator_params
    par = system.parameter_values(CTRL)
    missing = [n for n, *_ in PLATFORM_SCALARS + ACTUATOR_MODEL if n not in par]
    missing += [f"{n}[1]" for n, *_ in PLATFORM_ARRAYS if f"{n}[1]" not in par]
    if missing:
        raise ConfigurationError(f"{system.path}: the {CTRL} component lacks the model parameter(s) {missing}")
    plat = params_of(system, CTRL, SixDofParams, names={n for n, *_ in PLATFORM_SCALARS + PLATFORM_ARRAYS})
    act = {n: float(par[n]) for n, *_ in ACTUATOR_MODEL}
    return SixDofModel(plat, actuator_params(**act, stroke=plat.stroke)), par


def actuator_names(system):
    """The eight actuator components (``act1..act8``) of a 6-DOF system."""
    names = list(ACTUATORS)
    have = {c.name for c in system.components}
    if not set(names) <= have:
        raise ConfigurationError(f"{system.path}: a 6-DOF system needs the actuator components act1..act8")
    return names


def plant_of(system, params=()):
    """The plant a 6-DOF system runs, with ``params`` ("comp.name=value") applied: (SixDofModel of the
    platform and act1, the eight actuators' ActuatorParams)."""
    from ..control.sixdof import SixDofModel
    from ..cosim.ssp import as_parameters
    from ..models.hydraulics import ActuatorParams
    from ..models.sixdof import SixDofParams
    ov = as_parameters(params)
    plat = params_of(system, PLATFORM, SixDofParams, ov)
    acts = [params_of(system, a, ActuatorParams, ov) for a in actuator_names(system)]
    return SixDofModel(plat, acts[0]), acts


def static_preload(system, params=()):
    """``act<i>.pL0`` overrides that hold the platform of ``system`` (with ``params``) at rest: a plant
    with another payload starts from its own equilibrium. Actuators whose pL0 is given keep it."""
    from ..cosim.ssp import as_parameters
    from ..cosim.ssp import Parameter
    from ..models.sixdof import SixDofPlatform
    ov = as_parameters(params)
    model, acts = plant_of(system, ov)
    forces = SixDofPlatform(model.plat).static_forces()
    given = {p.component for p in ov if p.name == "pL0"}
    return [Parameter(a, "pL0", float(f / act.A), "Real", "Pa", "static preload")
            for a, act, f in zip(actuator_names(system), acts, forces) if a not in given]


def linear_frf(system, f, params=()):
    """The linear model's FRF matrix (:func:`shakefmu.design.sixdof.closed_loop_frf`) for a system's
    controller as designed (its ``ctrl`` parameters) on the system's plant with ``params`` applied
    (:func:`plant_of`), in the paper's units; from the reference of the moment, so the reference
    source's ``preview`` is an advance exp(s preview)."""
    from ..control.sixdof import TVCGains
    from ..design.sixdof import ADCDesign, TVCDesign, closed_loop_frf
    kind = controller_name(system)
    model, par = model_of(system)
    plant, acts = plant_of(system, params)
    dt = system.step * system.component(CTRL).decimation
    nan = float("nan")
    if kind == "ADC":
        d = ADCDesign(kp=float(par["kp"]), kfa=float(par["kfa"]), kfv=float(par["kfv"]), kfd=float(par["kfd"]),
                      f_c=float(par["f_c"]), gm_db=nan, pm_deg=nan, bound=nan, flat_hz=nan)
        H = closed_loop_frf(model, f, dt, adc=d, plant=plant, acts=acts)
    elif kind == "TVC":
        g = TVCGains(*([float(par[f"{n}[{j + 1}]"]) for j in range(6)] for n in TVCGains.NAMES))
        H = closed_loop_frf(model, f, dt, tvc=TVCDesign(gains=g, gm_db=[], pm_deg=[], flat_hz=[]), plant=plant,
                            acts=acts)
    else:
        raise ConfigurationError(f"{system.path}: controller {kind} is not ADC or TVC")
    sc = np.array([_unit_scale(k) for k in range(6)])
    H = H * sc[None, :, None] / sc[None, None, :]
    preview = float(system.parameter_values(MOTION).get("preview", 0.0))
    for p in as_parameters(params):
        if p.component == MOTION and p.name == "preview":
            preview = float(p.value)
    H = H * np.exp(2j * np.pi * np.asarray(f, float) * preview)[:, None, None]
    return FrfMatrix(kind + " (linear model)", np.asarray(f, float), H, np.full(H.shape, np.nan), list(range(6)),
                     (float(f[0]), float(f[-1])))


def summary(frfs):
    """Comparison of two or more FrfMatrix (the first is the reference, e.g. ADC vs TVC): per pair of the
    30 off-diagonal terms measured in both, how much lower the first's coupling is [dB]."""
    a, *others = frfs
    ca = a.coupling_max_db()
    out = {"controllers": [m.controller for m in frfs]}
    for b in others:
        cb = b.coupling_max_db()
        diff = [cb[i][j] - ca[i][j] for i in range(6) for j in range(6)
                if i != j and ca[i][j] is not None and cb[i][j] is not None]
        if diff:
            out[f"{a.controller}_vs_{b.controller}"] = {
                "terms": len(diff), "lower_in": int(sum(d > 0 for d in diff)),
                "lower_fraction": sum(d > 0 for d in diff) / len(diff),
                "improvement_median_db": float(np.median(diff)), "improvement_min_db": float(min(diff)),
                "improvement_max_db": float(max(diff))}
    for m in frfs:
        vals = [v for row in m.coupling_max_db() for v in row if v is not None]
        out[m.controller] = {"coupling_worst_db": max(vals) if vals else None,
                             "coupling_median_db": float(np.median(vals)) if vals else None,
                             "bandwidth_hz": m.bandwidth()}
    return out


def _fmt(v, spec="{:6.1f}"):
    return "     -" if v is None else spec.format(v)


def report(m):
    """The bandwidths and the coupling matrix as text."""
    bw, cens = m.bandwidth(), m.bandwidth_censored()
    dev = m.diagonal_deviation_db()
    lines = [f"{m.controller}: -3 dB bandwidth [Hz] and largest deviation from 0 dB over 1-50 Hz [dB]"]
    for j in m.excited:
        lines.append(f"  {LABELS[j]:<3} {'>' if cens[j] else ' '}{bw[j]:6.1f} Hz   {dev[j]:5.2f} dB   "
                     f"coherence >= {np.nanmin(m.coh[(m.f >= 1) & (m.f <= 50), j, j]):.3f}")
    c, coh = m.coupling_max_db(), m.coupling_coherence()
    lines.append(f"{m.controller}: coupling, max over 1-50 Hz of 20 log10 |h_ij| [dB] (row: out, column: in)")
    lines.append("       " + "".join(f"{lab + ' in':>8}" for lab in LABELS))
    weak = False
    for i in range(6):
        cells = []
        for j in range(6):
            mark = " "
            if coh[i][j] is not None and coh[i][j] < WEAK_COHERENCE:
                mark, weak = "~", True
            cells.append(f" {_fmt(c[i][j])}{mark}")
        lines.append(f"  {LABELS[i] + ' out':<6}" + "".join(cells))
    if weak:
        lines.append(f"  ~ coherence < {WEAK_COHERENCE:g} at the maximum: mostly response to sensor noise or "
                     "distortion, not to the input")
    return "\n".join(lines)


def report_summary(s):
    lines = []
    for k, v in s.items():
        if isinstance(v, dict) and "terms" in v:
            a, b = k.split("_vs_")
            lines.append(f"{a} below {b} on {v['lower_in']}/{v['terms']} off-diagonal terms; improvement median "
                         f"{v['improvement_median_db']:.1f} dB (range {v['improvement_min_db']:.1f} to "
                         f"{v['improvement_max_db']:.1f} dB)")
    for c in s["controllers"]:
        lines.append(f"{c}: worst coupling {s[c]['coupling_worst_db']:.1f} dB, median {s[c]['coupling_median_db']:.1f} dB")
    return "\n".join(lines)


def plot(path, frfs, f_max=150.0, pairs=None, linear=None):
    """:func:`draw` written to ``path`` (PNG); returns the path."""
    draw(frfs, f_max=f_max, pairs=pairs, linear=linear).savefig(path, dpi=100)
    return path


def draw(frfs, ax=None, f_max=150.0, pairs=None, linear=None):
    """Figs. 8-9: the diagonal terms and the Ry-related off-diagonal terms of each FrfMatrix.

    Parameters
    ----------
    frfs : list of FrfMatrix
        Drawn over one another, one colour each.
    ax : 4 x 4 array of matplotlib.axes.Axes, optional
        Default: a new figure.
    f_max : float
        Highest frequency drawn [Hz].
    pairs : list of (int, int), optional
        Off-diagonal (output, input) DOFs (default: those of Ry).
    linear : list of FrfMatrix, optional
        Modelled matrices, drawn dashed.

    Returns
    -------
    matplotlib.figure.Figure
    """
    ry = 4
    pairs = pairs or [(i, ry) for i in range(6) if i != ry] + [(ry, j) for j in range(6) if j != ry]
    fig, ax = axes(ax, 4, 4, figsize=(16, 12), sharex=True)
    cells = [(j, j) for j in range(6)] + list(pairs)
    colors = ("tab:blue", "tab:red", "tab:green", "tab:purple")
    for k, (i, j) in enumerate(cells[:16]):
        a = ax.flat[k]
        top = 6.0 if i == j else 10.0
        for m, col in zip(frfs, colors):
            if j not in m.excited:
                continue
            # only where the input was excited: outside its band H1 divides noise by noise
            sel = (m.f >= m.band[0]) & (m.f <= min(f_max, m.band[1]))
            db = 20 * np.log10(np.abs(m.H[sel, i, j]))
            a.semilogx(m.f[sel], db, color=col, lw=0.9, label=m.controller)
            top = max(top, float(np.nanmax(db)) + 3.0)  # a peak above the default range stays in view
        for m, col in zip(linear or [], colors):
            sel = (m.f >= frfs[0].band[0]) & (m.f <= min(f_max, frfs[0].band[1]))
            db = 20 * np.log10(np.abs(m.H[sel, i, j]))
            a.semilogx(m.f[sel], db, "--", color=col, lw=0.8, alpha=0.7, label=m.controller)
            top = max(top, float(np.nanmax(db)) + 3.0)
        a.set_title(f"h{i + 1}{j + 1}: {LABELS[j]} in -> {LABELS[i]} out", fontsize=9)
        a.axvspan(*COUPLING_BAND, color="0.9", zorder=0)
        if i == j:
            a.set_ylim(-12, top)
            a.axhline(-3, color="k", lw=0.5, ls=":")
        else:
            a.set_ylim(-80, top)
            a.axhline(-20, color="k", lw=0.5, ls=":")
        a.grid(True, which="both", alpha=0.3)
        a.tick_params(labelsize=8)
    for a in ax.flat[len(cells):]:
        a.axis("off")
    ax.flat[0].legend(fontsize=7)
    for a in ax[-1]:
        a.set_xlabel("frequency [Hz]")
    for a in ax[:, 0]:
        a.set_ylabel("|h| [dB]")
    fig.suptitle("6-DOF closed-loop acceleration FRF: diagonal (Fig. 8) and Ry-related terms (Fig. 9); "
                 "translations in g, rotations in rad/s2; shaded: 1-50 Hz", fontsize=10)
    fig.tight_layout()
    return fig


def plot_matrix(path, frfs):
    """Heat maps of the coupling figure (max over 1-50 Hz of |h_ij| in dB) for each FrfMatrix."""
    from ..plotting import subplots
    fig, ax = subplots(1, len(frfs), figsize=(5.2 * len(frfs), 4.6), squeeze=False)
    for a, m in zip(ax[0], frfs):
        c = np.array([[np.nan if v is None else v for v in row] for row in m.coupling_max_db()])
        im = a.imshow(c, vmin=-60, vmax=0, cmap="viridis")
        for i in range(6):
            for j in range(6):
                if np.isfinite(c[i, j]):
                    a.text(j, i, f"{c[i, j]:.0f}", ha="center", va="center", fontsize=8,
                           color="w" if c[i, j] < -30 else "k")
        a.set_xticks(range(6), [f"{lab} in" for lab in LABELS], fontsize=8)
        a.set_yticks(range(6), [f"{lab} out" for lab in LABELS], fontsize=8)
        a.set_title(f"{m.controller}: max |h_ij| over 1-50 Hz [dB]", fontsize=9)
        fig.colorbar(im, ax=a, shrink=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def write_json(path, frf, extra=None):
    doc = frf.to_json()
    if extra:
        doc.update(extra)
    Path(path).write_text(json.dumps(doc) + "\n")
    return path


__all__ = ["FrfMatrix", "measure", "mimo_h1", "linear_frf", "model_of", "plant_of", "static_preload", "summary",
           "report", "report_summary", "plot", "plot_matrix", "write_json"]
