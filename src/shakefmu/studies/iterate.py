r"""Offline drive iteration, as test labs reproduce a record on a shake table.

The controllers of both papers are single-pass. A lab then iterates the *drive*, the reference the
controller is given: run, measure the table's acceleration :math:`y_k`, correct the drive by the
error through the inverse closed-loop FRF, repeat:

.. math:: D_{k+1}(f) = D_k(f) + \beta\,W(f)\,\hat H(f)^{-1}\,[T(f) - Y_k(f)]

with the target :math:`T` (the record's reference, as the system plays it), the relaxation gain
:math:`\beta`, the correction band :math:`W` (:func:`correction_band`) and :math:`\hat H` the
reference-to-table-acceleration FRF: on the uniaxial table each run's own H1 at the record's
amplitude (:func:`run_frf`), on the 6-DOF table the linear model's 6x6 matrix (the design's plant
and the controller as built, with its preview), or one measured by a random test. The correction
is applied to the displacement, brought to rest in the pads, and velocity and acceleration are
derived from it, so every drive is a drift-free triple like the record's.

Each iteration is a full co-simulation of the system; run ``k`` uses noise seed ``seed + k``, as
a lab's runs each meet their own sensor noise (with the same seed every run, the drive would learn
the noise and score below what the sensor can resolve). The single pass is run twice, seeds apart:
half their difference times :math:`\sqrt 2` is the part of the error no drive can correct, and
the correction leaves it alone (:func:`noise_weight`). The accelerometer floor, the NRMS its noise
alone gives in the scored band, is :math:`\mathrm{rms}(\bar n) / \mathrm{rms}(\bar T)` with
:math:`n` the measured minus the true table acceleration of the first run and the bar the scoring
band-limit.
"""
from dataclasses import dataclass, field
import logging
import math
from pathlib import Path

import numpy as np

from ..catalogue import CTRL, GROUND, MOTION, PLATFORM
from ..cosim.batch import map_jobs
from ..cosim.execution import run_system
from ..cosim.ssp import Parameter, as_parameters, read_ssd
from ..errors import ConfigurationError, Interrupted, ShakefmuError, SpecError
from ..fmi.build import ensure_system_built
from ..metrics.tracking import SCORE_RATE, band_limit, sixdof_tracking, tracking_metrics
from ..models.sixdof import DOFS
from ..plotting import Result, axes
from ..signals.at2 import G, find_record
from ..signals.drive import SIXDOF, UNIAXIAL, Drive, write_drive
from ..signals.reference import band_pass_mag, derivatives, pad_window

log = logging.getLogger(__name__)

#: the FRF models an iteration can invert
FRFS = ("auto", "run", "linear", "measured")
#: Welch segment [s] and least coherence [1] of the FRF taken from a run itself (``frf="run"``)
RUN_SEGMENT, RUN_COHERENCE = 0.5, 0.3
#: Tikhonov term of the inverse [1]: the FRF is near 1 in the band, so this only guards a zero
_REG = 1e-6


@dataclass
class Iteration(Result):
    """The outcome of :func:`iterate`.

    Attributes
    ----------
    system : str
        The system's name.
    controller : str
        Its controller (ATTC, DFCS, ADC, TVC).
    record : str
        The record iterated.
    gain : float
        Relaxation gain [1].
    frf : str
        Which FRF was inverted.
    dofs : tuple of str
        The DOFs scored (``("",)`` uniaxial; x, y, z for the 6-DOF table).
    nrms_pct : list of list of float
        Per run (0 = single pass), NRMS per scored DOF [%].
    metrics : list of dict
        Per run, the tracking metrics (Table 1's for the uniaxial table).
    floor_pct : float or None
        The measurement floor of the uniaxial table [%] (None: the 6-DOF table is scored noise-free).
    random_pct : list of float or None
        Per scored DOF, the part of the single pass's error that does not repeat from run to run
        (two runs of the record, noise seeds apart), as NRMS [%]: no drive can correct it (None:
        not measured).
    true_nrms_pct : list of float
        Uniaxial: per run, the NRMS of the true table acceleration (the simulation knows it; a lab
        does not), so the accelerometer noise is told apart from the tracking [%].
    drives : list of str
        The drive file of each run (run 0: the record itself).
    seeds : list of int
        The noise seed of each run.
    gains : list of float or None
        The gain each corrected run's drive was made with (None for the single pass): the given one,
        halved after each run that came out worse than the best so far.
    best_run : int
        The run with the least NRMS (mean over the scored DOFs): its drive is the one to keep, and
        the one the next correction started from.
    """

    system: str
    controller: str
    record: str
    gain: float
    frf: str
    dofs: tuple
    nrms_pct: list = field(default_factory=list)
    metrics: list = field(default_factory=list)
    floor_pct: float = None
    random_pct: list = None
    true_nrms_pct: list = field(default_factory=list)
    drives: list = field(default_factory=list)
    seeds: list = field(default_factory=list)
    gains: list = field(default_factory=list)
    best_run: int = 0

    @property
    def best_nrms_pct(self):
        """Per scored DOF, the NRMS of the best run [%]."""
        return self.nrms_pct[self.best_run]

    def to_json(self):
        return {"system": self.system, "controller": self.controller, "record": self.record, "gain": self.gain,
                "frf": self.frf, "dofs": [d or "x" for d in self.dofs], "nrms_pct": self.nrms_pct,
                "metrics": self.metrics, "floor_pct": self.floor_pct, "random_pct": self.random_pct,
                "true_nrms_pct": self.true_nrms_pct, "drives": self.drives, "seeds": self.seeds,
                "gains": self.gains, "best_run": self.best_run, "best_nrms_pct": self.best_nrms_pct}

    def plot(self, ax=None):
        """NRMS per iteration (log scale), per DOF, with the measurement floor."""
        fig, ax = axes(ax, figsize=(6, 4))
        k = np.arange(len(self.nrms_pct))
        y = np.array(self.nrms_pct, float)
        for j, d in enumerate(self.dofs):
            ax.semilogy(k, y[:, j], "o-", label=d.upper() if d else self.controller)
        if self.true_nrms_pct:
            ax.semilogy(k, self.true_nrms_pct, "s--", color="0.4", label="true table acceleration")
        if self.floor_pct:
            ax.axhline(self.floor_pct, color="k", ls=":", label=f"accelerometer floor {self.floor_pct:.3g} %")
        for j, x in enumerate(self.random_pct or ()):
            if x:
                ax.axhline(x, color=f"C{j}", ls="-.", lw=0.8, label=f"non-repeatable part {x:.3g} %")
        ax.axvline(self.best_run, color="0.8", lw=6, zorder=0, label=f"best: run {self.best_run}")
        ax.set_xticks(k)
        ax.set_xlabel("iteration (0: single pass)")
        ax.set_ylabel("NRMS [%]")
        ax.set_title(f"{self.system} on {self.record}: drive iteration, gain {self.gain:g}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        return fig


def _layout(system):
    """(dofs, reference source, columns recorded, measured-column names) of a uniaxial or 6-DOF system."""
    names = {c.name: c.path.stem for c in system.components}
    if names.get(GROUND) == "GroundMotion" and names.get(PLATFORM) == "UniaxialPlatform":
        cols = [f"{GROUND}.a_ref", f"{GROUND}.v_ref", f"{GROUND}.d_ref"]
        return UNIAXIAL, GROUND, cols + [f"{PLATFORM}.at_m", f"{PLATFORM}.at"], [f"{PLATFORM}.at_m"]
    if names.get(MOTION) == "SixDofMotion" and names.get(PLATFORM) == "SixDofPlatform":
        cols = [f"{MOTION}.{q}_ref_{d}" for q in "avd" for d in DOFS]
        meas = [f"{PLATFORM}.a_{d}" for d in DOFS]
        return SIXDOF, MOTION, cols + meas, meas
    raise SpecError(f"{system.path}: drive iteration needs a uniaxial system ({GROUND} GroundMotion, {PLATFORM} "
                    f"UniaxialPlatform) or a 6-DOF one ({MOTION} SixDofMotion, {PLATFORM} SixDofPlatform)")


def _source_values(system, src, overrides):
    """The reference source's parameters as the run has them: the FMU's start values, the system's,
    then the overrides."""
    from fmpy import read_model_description
    comp = system.component(src)
    if not comp.path.is_file():
        raise SpecError(f"{system.path}: component {src}: FMU not found at {comp.path}")
    vals = {v.name: v.start for v in read_model_description(str(comp.path)).modelVariables
            if v.causality == "parameter"}
    vals.update(system.parameter_values(src))
    vals.update({p.name: p.value for p in overrides if p.component == src})
    return vals


@dataclass
class FrfModel:
    """The reference-to-table-acceleration FRF an iteration inverts, in SI (picklable: it goes to
    worker processes): the linear model's, evaluated where asked, or a measured one, interpolated.

    Attributes
    ----------
    which : str
        What it is, for the report.
    spec : str
        The system's .ssd (the linear model's).
    dofs : tuple of str
        :data:`~shakefmu.signals.drive.UNIAXIAL` or :data:`~shakefmu.signals.drive.SIXDOF`.
    f, H : numpy.ndarray or None
        A measured FRF [Hz], (len(f), k, k) [SI]; None for the linear model.
    from_runs : bool
        Uniaxial: each iteration takes the FRF from the run before it where it can (:func:`run_frf`),
        this model elsewhere.
    """

    which: str
    spec: str
    dofs: tuple
    f: np.ndarray = None
    H: np.ndarray = None
    from_runs: bool = False

    def __call__(self, f):
        """The FRF at ``f`` [Hz] (all > 0), shape (len(f), k, k), ``[:, i, j]`` output i per input j."""
        if self.H is not None:
            H = np.empty((f.size,) + self.H.shape[1:], complex)
            for i in range(H.shape[1]):
                for j in range(H.shape[2]):
                    h = self.H[:, i, j]
                    ok = np.isfinite(h) & (self.f > 0)
                    H[:, i, j] = np.interp(f, self.f[ok], h[ok].real) + 1j * np.interp(f, self.f[ok], h[ok].imag)
            return H
        system = read_ssd(self.spec)
        if self.dofs == UNIAXIAL:
            from .uniaxial import theory_frf
            return theory_frf(system, f)[:, None, None]
        from .sixdof_frf import linear_frf
        return _to_si(linear_frf(system, f).H)


def _to_si(H):
    """A 6-DOF FRF matrix from the paper's units (g for translations) to SI."""
    sc = np.array([G if k < 3 else 1.0 for k in range(6)])
    return H * sc[None, :, None] / sc[None, None, :]


def frf_model(spec, kind="auto", dofs=UNIAXIAL):
    """The FRF an iteration of ``spec`` inverts.

    Parameters
    ----------
    spec : str or Path
        The system's .ssd.
    kind : str
        ``linear`` (the linear model of the plant and the controller as built), ``measured`` (a
        random test of the system: 60 s uniaxial, 16 s per DOF 6-DOF), ``run`` (uniaxial: each
        iteration's FRF from the run before it, :func:`run_frf`, and the linear or else measured
        model where that run's coherence is low) or ``auto`` (``run`` uniaxial, ``linear`` 6-DOF).
    dofs : tuple of str
        :data:`~shakefmu.signals.drive.UNIAXIAL` or :data:`~shakefmu.signals.drive.SIXDOF`.

    Returns
    -------
    FrfModel
    """
    if kind not in FRFS:
        raise ConfigurationError(f"--frf must be one of {', '.join(FRFS)}, got {kind!r}")
    spec = str(spec)
    linear = FrfModel("linear model", spec, dofs)
    if dofs == UNIAXIAL:
        from .uniaxial import closed_loop_frf
        runs = kind in ("auto", "run")
        if kind in ("auto", "run", "linear"):
            try:
                linear(np.array([1.0]))
                linear.from_runs = runs
                return linear
            except ConfigurationError as e:
                if kind == "linear":
                    raise
                log.info("%s; measuring the FRF instead", e)
        fm, Hm, _ = closed_loop_frf(spec)
        return FrfModel("measured FRF (60 s random test)", spec, dofs, fm, Hm[:, None, None], runs)
    if kind == "measured":
        from .sixdof_frf import measure
        m = measure(spec, duration=16.0, progress=False, jobs=1)
        return FrfModel("measured (16 s random test per DOF)", spec, dofs, m.f, _to_si(m.H))
    return linear


def run_frf(x, y, fs, f, fallback, segment=RUN_SEGMENT, coh_min=RUN_COHERENCE):
    """The uniaxial table's FRF at the run's own amplitude: Welch's H1 from the drive ``x`` to the
    measured ``y`` of one run, where their coherence is at least ``coh_min``; ``fallback`` elsewhere.

    A record drives the table far harder than an identification test: the oil column's response
    moves with amplitude (at 1 m/s2 RMS the bare table's closed loop leads the linear model by
    100 degrees at 40 Hz), and an inverse that far off makes the iteration diverge there. The run's
    H1 is the best linear fit at the amplitude the drive is played at.

    Parameters
    ----------
    x, y : numpy.ndarray
        Drive and measured acceleration [m/s2], at ``fs`` [Hz].
    f : numpy.ndarray
        Where the FRF is wanted [Hz].
    fallback : numpy.ndarray
        The model's FRF at ``f``, shape (len(f), 1, 1).
    segment : float
        Welch's Hann windows [s].
    coh_min : float
        Least coherence for H1 to be used [1].

    Returns
    -------
    numpy.ndarray
        Shape (len(f), 1, 1).
    """
    from scipy import signal
    nper = min(x.size, int(round(segment * fs)))
    fw, Pxx = signal.welch(x, fs=fs, nperseg=nper)
    _, Pxy = signal.csd(x, y, fs=fs, nperseg=nper)
    _, coh = signal.coherence(x, y, fs=fs, nperseg=nper)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = Pxy / Pxx
    ok = np.isfinite(h) & (coh >= coh_min)
    if np.count_nonzero(ok) < 2:
        return fallback
    hi = np.interp(f, fw[ok], h[ok].real) + 1j * np.interp(f, fw[ok], h[ok].imag)
    use = np.interp(f, fw, ok.astype(float)) > 0.5
    return np.where(use[:, None, None], hi[:, None, None], fallback)


def noise_weight(err, random, fs, f, segment=4.0):
    r"""Per DOF, the part of the error's spectrum that repeats from run to run,
    :math:`\max(0, 1 - S_{rr}/S_{ee})`, at ``f``: the correction leaves alone what a run's own noise
    explains (a drive that chases one run's noise puts it into the next run, on top of that run's).

    Parameters
    ----------
    err : numpy.ndarray
        Target minus measured, shape (n, k), at ``fs`` [Hz].
    random : numpy.ndarray
        The part of a run's measurement that does not repeat, shape (n, k): half the difference of
        two runs of the same drive with different noise seeds, times :math:`\sqrt 2`.
    f : numpy.ndarray
        Where the weight is wanted [Hz].
    segment : float
        Welch's Hann windows [s].

    Returns
    -------
    numpy.ndarray
        Shape (len(f), k), in [0, 1].
    """
    from scipy import signal
    nper = min(err.shape[0], int(round(segment * fs)))
    fw, See = signal.welch(err, fs=fs, nperseg=nper, axis=0)
    _, Srr = signal.welch(random, fs=fs, nperseg=nper, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.clip(np.nan_to_num(1.0 - Srr / See, nan=0.0, neginf=0.0), 0.0, 1.0)
    return np.column_stack([np.interp(f, fw, w[:, j]) for j in range(err.shape[1])])


def correction_band(f, f_hp, f_lp):
    """:math:`W`: the reference's high-pass at ``f_hp``, and flat through the reference's band to
    ``f_lp`` [Hz], then rolling off (8th order at 1.5 ``f_lp``): the target's edge of band is corrected
    in full, and nothing far above it, where the table no longer follows and the FRF's inverse grows."""
    return band_pass_mag(f, f_hp, 1.5 * f_lp, 4, 8)


def correction(err, fs, H, f_hp, f_lp, gain, pre, post, weight=None):
    r"""The drive's correction for the error ``err``: :math:`\beta W H^{-1} E`, as a drift-free triple.

    Parameters
    ----------
    err : numpy.ndarray
        Target minus measured acceleration, shape (n, k), at ``fs`` [Hz] [m/s2 | rad/s2].
    H : numpy.ndarray
        The FRF at the positive bins of ``numpy.fft.rfftfreq(n, 1 / fs)`` up to the band's end,
        shape (m, k, k) (above it the correction is zero).
    f_hp, f_lp : float
        The reference's band-pass corners [Hz].
    gain : float
        Relaxation gain [1].
    pre, post : float
        The rest before and after the record [s]: the correction is brought to zero there.
    weight : numpy.ndarray, optional
        Per bin and DOF, how much of the error to correct (:func:`noise_weight`), shape (m, k).

    Returns
    -------
    (acc, vel, disp) : tuple of numpy.ndarray
        Each (n, k).
    """
    n, k = err.shape
    f = np.fft.rfftfreq(n, 1.0 / fs)
    E = np.fft.rfft(err, axis=0)
    m = H.shape[0]
    Hh = np.conj(np.swapaxes(H, 1, 2))
    Ew = E[1:m + 1] * (weight if weight is not None else 1.0)
    X = np.linalg.solve(Hh @ H + _REG * np.eye(k), Hh @ Ew[:, :, None])[..., 0]
    dA = np.zeros_like(E)
    dA[1:m + 1] = gain * correction_band(f[1:m + 1], f_hp, f_lp)[:, None] * X
    w = 2 * np.pi * f
    dD = np.zeros_like(dA)
    dD[1:] = -dA[1:] / (w[1:, None] ** 2)
    win = pad_window(n, fs, pre, post)
    dd = np.fft.irfft(dD, n, axis=0) * win[:, None]
    da, dv = zip(*(derivatives(dd[:, j], fs) for j in range(k)))
    return np.column_stack(da), np.column_stack(dv), dd


def _scored(dofs, t, target, meas, fs):
    """(NRMS per scored DOF [%], the metrics) of a run."""
    if dofs == UNIAXIAL:
        m = tracking_metrics(target[:, 0], meas[:, 0], fs)
        return [m["nrms_pct"]], m
    m = sixdof_tracking(t, target.T, meas.T)
    return [m[f"nrms_{d}_pct"] for d in DOFS[:3]], m


#: the defaults of an iteration: corrected runs after the single pass, and the relaxation gain
ITERATIONS, GAIN = 3, 0.8


def _check(iterations, gain, frf):
    """Refuse bad settings of an iteration by name, before anything runs."""
    if not (isinstance(iterations, int) and iterations >= 1):
        raise ConfigurationError(f"--iterations must be a whole number >= 1, got {iterations!r}")
    if not (math.isfinite(gain) and 0 < gain <= 1.5):
        raise ConfigurationError(f"--gain must be in (0, 1.5], got {gain}")
    if not isinstance(frf, FrfModel) and frf not in FRFS:
        raise ConfigurationError(f"--frf must be one of {', '.join(FRFS)}, got {frf!r}")


def iterate(spec, record, iterations=ITERATIONS, gain=GAIN, frf="auto", out_dir="iterate", in_process=True,
            progress=False, params=(), on_run=None, weigh=True, stop_time=None):
    """Iterate a system's drive on a record: a single pass, then ``iterations`` corrected runs.

    Parameters
    ----------
    spec : str or Path
        The system's .ssd (uniaxial or 6-DOF).
    record : str or Path or None
        A shipped record's name or an AT2 file (a 6-DOF table plays it in X and its station's other
        component in Y); None: what the system's reference source plays (its parameters and
        ``params``).
    iterations : int
        Corrected runs after the single pass, >= 1.
    gain : float
        Relaxation gain, in (0, 1.5].
    frf : str or FrfModel
        The FRF inverted: a kind for :func:`frf_model`, or the model itself.
    out_dir : str or Path
        Where the drives (``drive_<k>.csv``) go.
    in_process : bool
        Run shakefmu's FMUs without the FMI calls (bit-identical, faster).
    progress : bool
        A progress bar per run.
    params : list of str or Parameter
        Further overrides for every run.
    on_run : callable, optional
        Called as ``on_run(k, nrms_pct)`` after each run.
    weigh : bool
        Run the single pass twice (noise seeds apart) and correct only the part of the error that
        repeats (:func:`noise_weight`); else correct all of it.
    stop_time : float, optional
        The runs' stop time [s] (default: the record's length; without a record, the system's stop
        time). Not shorter than the reference: a drive is iterated on the whole of it.

    Returns
    -------
    Iteration
    """
    _check(iterations, gain, frf)
    rec = find_record(record) if record is not None else None
    system = read_ssd(spec)
    dofs, src, cols, meas_cols = _layout(system)
    ensure_system_built(system)
    every = 1.0 / (SCORE_RATE * system.step)
    if abs(every - round(every)) > 1e-9:
        raise SpecError(f"{system.path}: step {system.step:g} s does not divide the {SCORE_RATE:g} Hz scoring rate")
    base = as_parameters(params)
    seed0 = int(next((p.value for p in base if p.component == PLATFORM and p.name == "seed"),
                     system.parameter_values(PLATFORM).get("seed", 1)))
    base = [p for p in base if not (p.component == PLATFORM and p.name == "seed")]
    vals = _source_values(system, src, base)
    f_hp, f_lp, pre, post = (float(vals[n]) for n in ("f_hp", "f_lp", "pre", "post"))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ctrl = next((c.path.stem for c in system.components if c.name == CTRL), "?")

    def run(k_run, drive_path):
        seed = Parameter(PLATFORM, "seed", seed0 + k_run, "Integer", "", "drive iteration")
        res = run_system(spec, record=rec if drive_path is None else None, drive=drive_path, params=base + [seed],
                         stop_time=stop_time if drive_path is None else None,
                         columns=cols, record_every=int(round(every)), csv=False, in_process=in_process,
                         progress=progress, build=False)
        return res

    name = rec.stem if rec is not None else f"the {src} of {system.name}"
    res0 = run(0, None)
    r0 = res0.recorder
    length = res0.info.calculated.get(f"{src}.duration")
    if stop_time is not None and length and stop_time < length - 1e-9:
        raise ConfigurationError(f"--stop-time {stop_time:g} s cuts the reference, which is {length:g} s long: a drive "
                                 f"is iterated on the whole of it (its correction is brought to rest in the "
                                 f"last {post:g} s); leave the stop time out or make it at least {length:g} s")
    t = r0.time
    fs = 1.0 / float(np.median(np.diff(t)))
    n = t.size
    grab = lambda r, names: np.column_stack([r[c] for c in names])  # noqa: E731
    sfx = [f"_{d}" if d else "" for d in dofs]
    target = grab(r0, [f"{src}.a_ref{s}" for s in sfx])
    drive = Drive(fs, target.copy(), grab(r0, [f"{src}.v_ref{s}" for s in sfx]),
                  grab(r0, [f"{src}.d_ref{s}" for s in sfx]), target, dofs,
                  {"system": system.name, "controller": ctrl, "record": name, "iteration": 0, "gain": gain})
    out = Iteration(system.name, ctrl, name, float(gain), "", dofs[:1] if dofs == UNIAXIAL else DOFS[:3])
    y = grab(r0, meas_cols)
    if dofs == UNIAXIAL:
        out.floor_pct = _nrms(r0[f"{PLATFORM}.at_m"] - r0[f"{PLATFORM}.at"], target[:, 0], fs)
    random = None
    if weigh:  # the single pass again, with another seed: what differs is what no drive can correct
        y_again = grab(run(iterations + 1, None).recorder, meas_cols)
        random = (y - y_again) / math.sqrt(2.0)
        out.random_pct = [_nrms(random[:, j], target[:, j], fs) for j in range(len(out.dofs))]
    f = np.fft.rfftfreq(n, 1.0 / fs)
    m_bins = int(np.searchsorted(f, min(2.0 * f_lp, fs / 2), side="right")) - 1
    model = frf if isinstance(frf, FrfModel) else frf_model(spec, frf, dofs)
    H, out.frf, from_runs = model(f[1:m_bins + 1]), model.which, model.from_runs
    if from_runs:
        out.frf = f"each run's own H1 (coherence >= {RUN_COHERENCE:g}), else the {model.which}"
    rk, best, g = r0, None, gain
    for k_run in range(iterations + 1):
        if k_run:
            # correct the best drive so far: a run that came out worse is not built on, and the
            # next step from the best one is half as long (the table is not as linear as H says there)
            drive, y = best["drive"], best["y"]
            err = target - y
            wt = noise_weight(err, random, fs, f[1:m_bins + 1]) if weigh else None
            Hk = run_frf(drive.acc[:, 0], y[:, 0], fs, f[1:m_bins + 1], H) if from_runs else H
            da, dv, dd = correction(err, fs, Hk, f_hp, f_lp, g, pre, post, wt)
            drive = Drive(fs, drive.acc + da, drive.vel + dv, drive.disp + dd, target, dofs,
                          {**drive.meta, "iteration": k_run, "from_run": best["k"], "gain": g})
            path = write_drive(out_dir / f"drive_{k_run}.csv", drive)
            rk = run(k_run, path).recorder
            y = grab(rk, meas_cols)
            out.drives.append(str(path))
        else:
            out.drives.append(str(write_drive(out_dir / "drive_0.csv", drive)))
        nrms, met = _scored(dofs, t, target, y, fs)
        out.nrms_pct.append([None if x is None else float(x) for x in nrms])
        out.gains.append(g if k_run else None)
        score = float(np.mean([x for x in nrms if x is not None]))
        if best is None or score < best["score"]:
            best = {"score": score, "drive": drive, "y": y, "k": k_run}
        elif k_run:
            g *= 0.5
        out.best_run = best["k"]
        if dofs == UNIAXIAL:
            out.true_nrms_pct.append(_nrms(rk[f"{PLATFORM}.at"] - target[:, 0], target[:, 0], fs))
        out.metrics.append(met)
        out.seeds.append(seed0 + k_run)
        log.info("%s on %s, run %d: NRMS %s %%", system.name, name, k_run,
                 ", ".join(f"{x:.3g}" if x is not None else "-" for x in nrms))
        if on_run:
            on_run(k_run, nrms)
    return out


def _nrms(x, reference, fs):
    """RMS of ``x`` over that of ``reference``, both in the scored band [%] (None: a reference at rest)."""
    r = float(np.sqrt(np.mean(band_limit(reference, fs) ** 2)))
    return float(100 * np.sqrt(np.mean(band_limit(x, fs) ** 2)) / r) if r > 0 else None


def _iterate_job(job):
    """One record's iteration (in a worker process): its JSON, or the error that stopped it."""
    spec, record, out_dir, kw = job
    try:
        return iterate(spec, record, out_dir=out_dir, **kw).to_json()
    except Interrupted:  # Ctrl-C or SIGTERM stops the batch; a failed run is one result of it
        raise
    except ShakefmuError as e:
        return {"record": Path(record).stem, "error": str(e)}


def iterate_records(spec, records, out_dir="iterate", jobs=1, progress=True, frf="auto", **kw):
    """:func:`iterate` on every record, each in ``out_dir/<record>/``, ``jobs`` processes at a time.

    The FRF is made once for all of them (a measured one is measured once).

    Parameters
    ----------
    spec : str or Path
        The system's .ssd.
    records : list of str or Path
        Shipped records' names or AT2 files.
    out_dir : str or Path
        Where each record's drives go.
    jobs : int
        Worker processes.
    progress : bool
        A bar over the records.
    frf : str
        As :func:`frf_model`.
    **kw
        :func:`iterate`'s ``iterations``, ``gain``, ``in_process``, ``params``, ``weigh``.

    Returns
    -------
    runs : list of dict
        Per record, :meth:`Iteration.to_json` (or ``record`` and ``error``).
    summary : dict
        :func:`summary` of them.
    """
    # here, not only in each worker: bad settings are one error, not a failed result per record
    _check(kw.get("iterations", ITERATIONS), kw.get("gain", GAIN), frf)
    system = read_ssd(spec)
    dofs = _layout(system)[0]
    ensure_system_built(system)
    model = frf_model(spec, frf, dofs)
    recs = [find_record(r) for r in records]
    todo = [(str(spec), str(r), str(Path(out_dir) / r.stem), {**kw, "frf": model}) for r in recs]
    runs = list(map_jobs(_iterate_job, todo, jobs, progress, unit="record", desc="iterate"))
    return runs, summary(runs)


def summary(runs):
    """Medians over records of :func:`iterate_records`' runs.

    Returns
    -------
    dict
        ``records``; ``median_nrms_pct`` per run (0 = single pass) and scored DOF [%];
        ``median_ratio`` per scored DOF, of the last run's NRMS over the single pass's [1];
        ``median_best_nrms_pct`` and ``median_best_ratio``, the same of each record's best run;
        ``median_floor_pct`` (uniaxial: the accelerometer's) and ``median_random_pct`` per DOF (the
        non-repeatable part) [%]; ``median_true_nrms_pct`` per run (uniaxial) [%]; ``failed``.
    """
    ok = [r for r in runs if "error" not in r]
    out = {"records": len(ok), "failed": [f"{r['record']}: {r['error']}" for r in runs if "error" in r]}
    if not ok:
        return out
    nrms = np.array([r["nrms_pct"] for r in ok], float)  # (records, runs, DOFs)
    out["dofs"] = ok[0]["dofs"]
    out["median_nrms_pct"] = np.median(nrms, axis=0).tolist()
    best = np.array([r["best_nrms_pct"] for r in ok], float)  # (records, DOFs)
    out["median_best_nrms_pct"] = np.median(best, axis=0).tolist()
    with np.errstate(invalid="ignore"):
        out["median_ratio"] = np.median(nrms[:, -1, :] / nrms[:, 0, :], axis=0).tolist()
        out["median_best_ratio"] = np.median(best / nrms[:, 0, :], axis=0).tolist()
    floors = [r["floor_pct"] for r in ok if r.get("floor_pct") is not None]
    out["median_floor_pct"] = float(np.median(floors)) if floors else None
    rnd = [r["random_pct"] for r in ok if r.get("random_pct")]
    out["median_random_pct"] = np.median(np.array(rnd, float), axis=0).tolist() if rnd else None
    true = [r["true_nrms_pct"] for r in ok if r.get("true_nrms_pct")]
    out["median_true_nrms_pct"] = np.median(np.array(true, float), axis=0).tolist() if true else None
    return out
