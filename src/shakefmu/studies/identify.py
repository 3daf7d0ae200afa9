"""System identification of the uniaxial table through its FMUs (Nakata 2010, section 5).

The table runs under shakefmu's master with a weak stabilizing displacement loop (the DFCS
component with a low proportional gain, no shaping) while band-limited random valve excitation
(0.1-30 Hz by default, the paper's band) is injected into the command (``u_ext``). Sensor noise is
in the plant, so the estimates are as noisy as a lab's. From the recorded command and measurements:

* H1 transfer functions u -> xa_m and u -> at_m with coherence (scipy.signal ``csd``, ``welch``,
  ``coherence``; Hann windows, 50 % overlap);
* the sensor noise levels, from a rest period before the excitation starts;
* the joint rational fit of :mod:`shakefmu.design.fit` with the paper's orders.

Timing: the controller samples ``xa_m`` at t_k and its command holds over [t_k, t_k+1]; the
recorded row at t_k+1 carries that command. Pairs are aligned as the controller sees them, so the
fitted delay is the hold's half sample (plus any transport delay).
"""
from dataclasses import dataclass
import logging
import math
from pathlib import Path

import numpy as np
from scipy import signal

from ..cosim.master import Master
from ..cosim.observers import MemoryRecorder
from ..cosim.ssp import as_parameters
from ..cosim.ssp import Parameter, read_ssd
from ..errors import SpecError
from ..fmi.build import ADAPTERS, ensure_built
from ..signals.test_signals import band_limited_random
from ..design.fit import fit_plant
from ..plotting import Result, axes

log = logging.getLogger(__name__)


def _finite_list(x):
    """``x`` as a list of floats, None where not finite (JSON has no NaN)."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(x, float).ravel()]


@dataclass
class Identification(Result):
    """Measured responses and the fitted model (Nakata Fig. 4).

    Attributes
    ----------
    f : numpy.ndarray
        Frequencies [Hz].
    H_xa, H_at : numpy.ndarray
        H1 estimates of u -> xa [m/V] and u -> at [m/s2/V].
    coh_xa, coh_at : numpy.ndarray
        Their coherences [1].
    model : PlantModel
        The rational model fitted to them.
    data : dict
        The series identified from: ``u``, ``xa_m``, ``at_m`` and the rate ``fs`` [Hz].
    """

    f: np.ndarray
    H_xa: np.ndarray
    H_at: np.ndarray
    coh_xa: np.ndarray
    coh_at: np.ndarray
    model: object
    data: dict

    def to_json(self):
        """The fitted model, its quality, and the measured responses in dB and degrees."""
        from dataclasses import asdict
        out = {"model": asdict(self.model), "freq_hz": _finite_list(self.f), "fs_hz": float(self.data["fs"])}
        for name, H, coh in (("xa", self.H_xa, self.coh_xa), ("at", self.H_at, self.coh_at)):
            with np.errstate(divide="ignore", invalid="ignore"):
                out[f"{name}_db"] = _finite_list(20 * np.log10(np.abs(H)))
                out[f"{name}_deg"] = _finite_list(np.degrees(np.angle(H)))
            out[f"coh_{name}"] = _finite_list(coh)
        return out

    def plot(self, ax=None, analytic=None):
        """Fig. 4: magnitude, phase and coherence of u -> xa and u -> at, measured against fitted
        (and ``analytic``, a pair of callables of f [Hz], dashed).

        Parameters
        ----------
        ax : 3 x 2 array of matplotlib.axes.Axes, optional
            Default: a new figure.
        analytic : tuple of callable, optional

        Returns
        -------
        matplotlib.figure.Figure
        """
        f = self.f
        band = self.model.meta.get("band_hz", [0.1, 30.0])
        sel = (f >= band[0] * 0.8) & (f <= min(f[-1], 60.0))
        ff = f[sel]
        mx, ma = self.model.frf(ff)
        fig, ax = axes(ax, 3, 2, figsize=(11, 8), sharex=True)
        for j, (H, M, coh, lab) in enumerate(((self.H_xa, mx, self.coh_xa, "u -> xa [m/V]"),
                                              (self.H_at, ma, self.coh_at, "u -> at [m/s2/V]"))):
            ax[0, j].loglog(ff, np.abs(H[sel]), ".", ms=2, label="measured (H1)")
            ax[0, j].loglog(ff, np.abs(M), "-", label="fitted")
            ax[1, j].semilogx(ff, np.degrees(np.angle(H[sel])), ".", ms=2)
            ax[1, j].semilogx(ff, np.degrees(np.angle(M)), "-")
            if analytic is not None:
                A = analytic[j](ff)
                ax[0, j].loglog(ff, np.abs(A), "--", label="analytic (eqs. 12-13)")
                ax[1, j].semilogx(ff, np.degrees(np.angle(A)), "--")
            ax[2, j].semilogx(ff, coh[sel])
            ax[0, j].set_title(lab)
            ax[0, j].legend(fontsize=8)
            ax[1, j].set_ylabel("phase [deg]")
            ax[2, j].set_ylabel("coherence")
            ax[2, j].set_ylim(0, 1.05)
            ax[2, j].set_xlabel("frequency [Hz]")
            for a in ax[:, j]:
                a.axvspan(band[1], ff[-1], color="0.9")
                a.grid(True, which="both", alpha=0.3)
        fig.suptitle(f"Identification of {self.model.meta.get('system', '')} (shaded: outside the excitation band)")
        fig.tight_layout()
        return fig


def _model_name(path):
    from fmpy import read_model_description
    return read_model_description(str(path)).modelName


def built_models(system):
    """{component: FMU model name} of a system, each shakefmu FMU built first if missing or stale."""
    for c in system.components:
        ensure_built(c.path)
    return {c.name: _model_name(c.path) for c in system.components}


def find_components(system, models=None):
    """Names of the DFCS, platform and specimen components of a uniaxial system (specimen may be None);
    ``models`` as :func:`built_models` gives them (read here when not given)."""
    found = {}
    for name, model in (models or built_models(system)).items():
        found.setdefault(model, name)
    if "DFCS" not in found or "UniaxialPlatform" not in found:
        raise SpecError(f"{system.path}: identification needs a DFCS component (the weak stabilizing loop) "
                        "and a UniaxialPlatform")
    n_storeys = 0
    if "Specimen" in found:
        n_storeys = next((int(p.value) for p in system.parameters
                          if p.component == found["Specimen"] and p.name == "n_storeys"), 1)
    return found["DFCS"], found["UniaxialPlatform"], found.get("Specimen"), n_storeys


#: valve excitation RMS of an identification [V]. The table's linear model depends on the level it is
#: measured at: uncompensated, the orifice's flow at that level is in the model (0.5 V RMS, 4 m/s2,
#: made the specimen table's model 4.6 % off its small-signal response at 1-6 Hz; 0.15 V 2.1 %).
#: With the load-pressure compensation in the loop (the default) what is left is 0.1-0.2 % of gain
#: at 0.15-0.3 V; at 0.08 V RMS over 0.1-30 Hz the table moves at 0.7 m/s2 RMS, two to seven times
#: the shipped records' 0.1-0.4 m/s2, and the specimen table's model is within 0.05 % of the
#: small-signal one outside the specimen's mode (docs/studies.md).
AMPLITUDE = 0.08
#: excitation length [s] and Welch segment [s] of an identification: a 2 %-damped specimen mode
#: is 0.12 Hz wide, four 32 s bins; 480 s gives those bins 28 averages at 0.08 V
DURATION = 480.0
SEGMENT = 32.768
#: the largest loop delay a fit searches [s]
TD_MAX = 2e-3


def identify(spec, duration=DURATION, amplitude=AMPLITUDE, band=(0.1, 30.0), kp=50.0, seed=7, rest=1.0,
             segment=SEGMENT, coh_min=0.8, progress=False, params=(), in_process=None, shared=True,
             compensate="led", delay="hold"):
    """Identify the table of ``spec`` (.ssd with a DFCS controller).

    Parameters
    ----------
    spec : path of the system
    duration : excitation length [s]
    amplitude : RMS of the valve excitation [V]
    band : excitation band [Hz] (also the fit band)
    kp : proportional gain of the weak stabilizing loop [V/m]
    seed : excitation seed
    rest : rest before the excitation, used to measure the sensor noise [s]
    segment : Welch segment length [s]
    coh_min : coherence below which bins are not fitted [1]
    params : further "comp.name=value" overrides (e.g. another specimen)
    shared : bool
        Fit the responses as one table's (:func:`shakefmu.design.fit.fit_plant`); False fits them freely.
    in_process : bool or None
        Run the FMUs in this process (bit-identical to FMI, about twice as fast); None: when every
        component is an FMU shakefmu builds.
    compensate : {"led", "measured", None}
        Identify the table as a compensating controller drives it: the identifying loop applies the
        load-pressure compensation, with the pressure led by the actuator's valve (``"led"``, as
        ATTC compensates) or as measured (``"measured"``, as DFCS does), and the responses are those
        of the command before it (the loop's ``u_lin``). The model is then of the table whose
        orifice flow that compensation linearizes, rather than of the orifice at the
        identification's level, which a compensating controller would correct a second time.
        None: no compensation (the plant with its orifice, at this level).
    delay : "hold", float or None
        The loop delay of the model: ``"hold"`` half the control period (the command's hold, the one
        delay a sampled loop surely has; the rational part takes the rest), a value [s], or None to
        fit it (see :func:`identify_data`).

    Returns
    -------
    Identification
    """
    system = read_ssd(spec)
    models = built_models(system)  # each FMU's modelDescription read once
    ctrl, plat, spec_c, n_storeys = find_components(system, models)
    dec = next(c.decimation for c in system.components if c.name == ctrl)
    h = system.step
    dt = dec * h
    fs = 1.0 / dt
    exc = np.concatenate([np.zeros(int(round(rest * fs))),
                          band_limited_random(duration, fs, band[0], band[1], amplitude, seed)])
    # taper the excitation on and off over 1 s so the loop starts and ends quietly
    nt = int(round(1.0 * fs))
    r = 0.5 - 0.5 * np.cos(np.pi * np.arange(nt) / nt)
    i0 = int(round(rest * fs))
    exc[i0:i0 + nt] *= r
    exc[-nt:] *= r[::-1]
    n_ctrl = exc.size
    overrides = [Parameter(ctrl, "kp", float(kp), "Real"), Parameter(ctrl, "ki", 0.0, "Real"),
                 Parameter(ctrl, "kd", 0.0, "Real"), Parameter(ctrl, "n_num", 1, "Integer"),
                 Parameter(ctrl, "n_den", 1, "Integer"), Parameter(ctrl, "num[1]", 1.0, "Real"),
                 Parameter(ctrl, "den[1]", 1.0, "Real")]
    for name, model in models.items():
        if model == "GroundMotion":  # no reference motion: the table holds its centre
            overrides += [Parameter(name, "signal", 2, "Integer"), Parameter(name, "amplitude", 0.0, "Real")]
    params = as_parameters(params)
    overrides += params
    command = f"{ctrl}.u"
    if compensate is not None:
        overrides += _compensation(system, ctrl, models, params, compensate)
        command = f"{ctrl}.u_lin"

    def drive(n, t, master):
        if n % dec == 0:
            k = n // dec
            master.set_input(ctrl, "u_ext", float(exc[k]) if k < n_ctrl else 0.0)

    rec = MemoryRecorder([command, f"{plat}.xa_m", f"{plat}.at_m"])
    if in_process is None:
        in_process = all(model in ADAPTERS for model in models.values())
    log.info("%s: the identification run %s", system.name,
             "in-process (shakefmu's FMUs called directly, bit-identical to FMI)" if in_process else "through FMI")
    Master(system, overrides=overrides, observers=[rec], manipulators=[drive], record_every=dec,
           progress=progress, in_process=in_process).run(system.start_time + n_ctrl * dt)
    u_rows, x_rows, a_rows = rec[command], rec[f"{plat}.xa_m"], rec[f"{plat}.at_m"]
    # row k+1 holds the command computed at t_k from the measurement of row k
    u, xa, at = u_rows[1:], x_rows[:-1], a_rows[:-1]
    meta = {"spec": str(spec), "system": system.name, "duration_s": duration, "amplitude_V": amplitude,
            "kp_V_per_m": kp, "seed": seed, "params": [f"{q.component}.{q.name}={q.value}" for q in params],
            "compensated": compensate,
            "plant": plant_parameters(system, params)}
    return identify_data(u, xa, at, fs, rest=rest, band=band, segment=segment, coh_min=coh_min,
                         n_storeys=n_storeys, meta=meta, shared=shared, delay=0.5 * dt if delay == "hold" else delay)


def _compensation(system, ctrl, models, params, how):
    """The identifying loop's load-pressure compensation, from the actuator's pressures and valve
    (with ``params`` applied), its pressure ``how`` = "led" or "measured": the overrides of
    ``ctrl``'s parameters."""
    if how not in ("led", "measured"):
        raise SpecError(f"identify: compensate must be 'led' or 'measured', got {how!r}")
    from dataclasses import asdict
    from ..catalogue import delta_p_parameters, params_of
    from ..models.hydraulics import ActuatorParams
    act = next((name for name, model in models.items() if model == "HydraulicActuator"), None)
    if act is None or not any(c.start == (act, "pL") and c.end == (ctrl, "pL") for c in system.connections):
        raise SpecError(f"{system.path}: identifying with the compensation needs the actuator's pL connected "
                        f"to {ctrl}.pL (the shipped identification systems have it), or --compensate none")
    a = asdict(params_of(system, act, ActuatorParams, overrides=params))
    return delta_p_parameters(ctrl, "DFCS", a, lead=how == "led")


def identify_data(u, xa, at, fs, rest=1.0, band=(0.1, 30.0), segment=SEGMENT, coh_min=0.8, n_storeys=0,
                  noise_xa=None, noise_at=None, meta=None, shared=True, delay=None):
    """Identify a table from its measured command and responses (a lab's own data, or a co-simulation's).

    Parameters
    ----------
    u : valve command [V], sample k the command that holds from t_k
    xa : measured actuator displacement [m] at t_k
    at : measured table acceleration [m/s2] at t_k
    fs : sample rate [Hz]
    rest : quiet stretch at the start [s]: the noise levels are measured there, the responses after it
    band : fit band [Hz]; segment : Welch segment length [s]; coh_min : coherence threshold [1]
    n_storeys : specimen storeys on the table (each adds a pole/zero pair)
    noise_xa, noise_at : the sensor noise levels [m, m/s2] when known (else measured in ``rest``)
    meta : what the model records of where the data came from
    shared : bool
        Fit the responses as one table's: shared specimen zeros and a static ratio of 1
        (:func:`shakefmu.design.fit.fit_plant`); False fits them freely (sensors whose calibrations
        disagree).
    delay : float or None
        The model's loop delay [s], or None to fit it (0-2 ms). Fitted, the delay trades against the
        poles beyond the band: fits of one table gave 0-1.2 ms with in-band responses within 0.05
        deg, but the split moves the designs (ATTC's preview, DFCS's shaping), so a delay known
        from the loop is better given.

    Returns
    -------
    Identification
    """
    if delay is not None and not (isinstance(delay, (int, float)) and math.isfinite(delay) and 0.0 <= delay <= TD_MAX):
        raise SpecError(f"identification: the loop delay must be 0-{1e3 * TD_MAX:g} ms, got {delay!r} s")
    u, xa, at = (np.asarray(x, float) for x in (u, xa, at))
    if not (u.size == xa.size == at.size):
        raise SpecError(f"identification data: u, xa and at have {u.size}, {xa.size} and {at.size} samples")
    if not np.all(np.isfinite(u)) or not np.all(np.isfinite(xa)) or not np.all(np.isfinite(at)):
        raise SpecError("identification data: non-finite samples")
    n_rest = int(round(rest * fs))
    if noise_xa is None:
        noise_xa = float(np.std(xa[:n_rest])) if n_rest > 10 else 0.0
    if noise_at is None:
        noise_at = float(np.std(at[:n_rest])) if n_rest > 10 else 0.0
    sl = slice(n_rest, None)
    n = u.size - n_rest
    if n < 256:
        raise SpecError(f"identification data: {n} samples after the {rest:g} s rest; far too few to identify")
    nper = min(int(round(segment * fs)), n // 2)
    kw = dict(fs=fs, nperseg=nper, window="hann", noverlap=nper // 2)
    f, Puu = signal.welch(u[sl], **kw)
    _, Pux = signal.csd(u[sl], xa[sl], **kw)
    _, Pua = signal.csd(u[sl], at[sl], **kw)
    _, cx = signal.coherence(u[sl], xa[sl], **kw)
    _, ca = signal.coherence(u[sl], at[sl], **kw)
    with np.errstate(divide="ignore", invalid="ignore"):
        Hx, Ha = Pux / Puu, Pua / Puu
    td_range = {} if delay is None else {"td_min": float(delay), "td_max": float(delay)}
    model = fit_plant(f, Hx, Ha, cx, ca, band=band, n_extra=2 * n_storeys, coh_min=coh_min, shared=shared,
                      **td_range)
    model.noise_xa, model.noise_at, model.dt = noise_xa, noise_at, 1.0 / fs
    model.meta = {**(meta or {}), "band_hz": list(band), "segment_s": nper / fs, "specimen_storeys": n_storeys,
                  "fit": "shared" if shared else "free", "delay": "fitted" if delay is None else "given"}
    model.meta.setdefault("system", "data")
    log.info("identified %s: delay %.3g ms, xa fit %.3f dB rms, at fit %.3f dB rms, noise xa %.3g m",
             model.meta["system"], 1e3 * model.td, model.quality["xa"]["mag_rms_db"],
             model.quality["at"]["mag_rms_db"], noise_xa)
    return Identification(f, Hx, Ha, cx, ca, model, {"u": u, "xa_m": xa, "at_m": at, "fs": fs})


def read_data(path, columns):
    """(u, xa, at, fs) from a CSV with a time column first and a header row; ``columns`` maps
    ``u``, ``xa`` and ``at`` to its column names. The rate comes from the time column, which must be
    uniform."""
    import csv
    path = Path(path)
    missing = {"u", "xa", "at"} - set(columns)
    if missing:
        raise SpecError(f"--columns must name u, xa and at (missing {', '.join(sorted(missing))}), e.g. "
                        "u=ctrl.u,xa=platform.xa_m,at=platform.at_m")
    try:
        with open(path, newline="") as fh:
            header = next(csv.reader(fh))
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, StopIteration, ValueError) as e:
        raise SpecError(f"{path}: not a CSV of numbers with a header row ({e})") from None
    header = [h.strip() for h in header]
    if data.shape[1] != len(header):
        raise SpecError(f"{path}: {len(header)} column names but {data.shape[1]} columns")
    idx = {}
    for k in ("u", "xa", "at"):
        if columns[k] not in header:
            raise SpecError(f"{path}: no column {columns[k]!r} (for {k}); the columns are {', '.join(header)}")
        idx[k] = header.index(columns[k])
    t = data[:, 0]
    dt = np.diff(t)
    if t.size < 100 or not np.all(dt > 0):
        raise SpecError(f"{path}: the first column ({header[0]}) must be an increasing time, 100 samples or more")
    h = float(np.median(dt))
    if np.max(np.abs(dt - h)) > 1e-6 * h + 1e-9:
        raise SpecError(f"{path}: the time column is not uniformly sampled (steps {dt.min():.6g}-{dt.max():.6g} s)")
    return data[:, idx["u"]], data[:, idx["xa"]], data[:, idx["at"]], 1.0 / h


def write_data(path, ident):
    """The identification's aligned series as the CSV :func:`read_data` reads (time, u, xa_m, at_m)."""
    d = ident.data
    t = np.arange(d["u"].size) / d["fs"]
    np.savetxt(path, np.column_stack([t, d["u"], d["xa_m"], d["at_m"]]), delimiter=",", fmt="%.17g",
               header="time,u,xa_m,at_m", comments="")
    return Path(path)


def plot_identification(path, ident, analytic=None):
    """:meth:`Identification.plot` written to ``path`` (PNG); returns the path."""
    ident.plot(analytic=analytic).savefig(path, dpi=110)
    return path


#: the FMUs whose parameters are the plant (what an identification measures and a design is for)
PLANT_MODELS = ("HydraulicActuator", "UniaxialPlatform", "Specimen")


def _component_models(system):
    """{component: FMU model name}; shakefmu's FMUs are named after their model, so no FMU need be
    built to read a plant (another FMU's model name is read from its file)."""
    return {c.name: c.path.stem if c.path.stem in PLANT_MODELS or not c.path.is_file() else _model_name(c.path)
            for c in system.components}


def plant_parameters(system, overrides=()):
    """The plant of a uniaxial ``system``: {FMU model name: {parameter: value}} for its actuator,
    platform and specimen, the system's bindings with ``overrides`` applied (a later value wins)."""
    comps = _component_models(system)
    plant = {}
    for p in list(system.parameters) + list(overrides):
        model = comps.get(p.component)
        if model in PLANT_MODELS:
            plant.setdefault(model, {})[p.name] = p.value
    return plant


def plant_polynomials(system):
    """Nakata eqs. 12-13 ((num, den) of u -> xa and u -> at) for the plant parameters of a bare-table
    ``system``; None when it carries a specimen."""
    from ..catalogue import params_of
    from ..models.hydraulics import ActuatorParams
    from ..models.uniaxial import UniaxialParams, nakata_polynomials
    comps = {model: name for name, model in _component_models(system).items()}
    if "Specimen" in comps:
        return None
    act, plat = ((params_of(system, comps[m], cls) if m in comps else cls())
                 for m, cls in (("HydraulicActuator", ActuatorParams), ("UniaxialPlatform", UniaxialParams)))
    c = nakata_polynomials(act, plat)
    return c["xa_u"], c["at_u"]


def analytic_frfs(system):
    """Callables f [Hz] -> complex response of Nakata eqs. 12-13 for the plant of ``system`` (or None)."""
    polys = plant_polynomials(system)
    if polys is None:
        return None

    def mk(num, den):
        return lambda f: np.polyval(num, 2j * math.pi * np.asarray(f)) / np.polyval(den, 2j * math.pi * np.asarray(f))
    return mk(*polys[0]), mk(*polys[1])
