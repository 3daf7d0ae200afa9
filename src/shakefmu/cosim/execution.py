"""Run a system spec end to end: build missing FMUs, apply overrides, stream results, score."""
from dataclasses import dataclass
import logging
import math
from pathlib import Path

from ..errors import RecordError, SpecError
from ..fmi.build import ensure_system_built
from ..models.sixdof import DOFS
from ..signals.at2 import find_record, read_at2, station_mate
from ..signals.drive import SIXDOF, read_drive
from .master import Master
from .observers import CSVRecorder, MemoryRecorder, SpoolRecorder
from .ssp import Parameter, as_parameters, read_ssd

log = logging.getLogger(__name__)


def specimen_params(text, component="specimen"):
    """A ``--specimen`` given by mass, frequency and damping as the one-storey Specimen's parameters:
    k = m (2 pi f)^2, c = 2 zeta sqrt(k m). A lab knows its specimen that way; the FMU's
    parameters (m, k, c) stay the one source of truth.

    Parameters
    ----------
    text : str
        ``MASS,FREQ,ZETA``: mass [kg], fixed-base frequency [Hz], damping ratio.
    component : str
        The Specimen component's name.

    Returns
    -------
    list of Parameter
        The overrides.

    Raises
    ------
    SpecError, ConfigurationError
        For a malformed or non-physical specimen.
    """
    from ..errors import ConfigurationError
    try:
        mass, freq, zeta = (float(x) for x in str(text).split(","))
    except ValueError:
        raise SpecError(f"--specimen {text!r}: expected MASS,FREQ,ZETA (kg, Hz, damping ratio), e.g. 400,4,0.03") from None
    if not (mass > 0 and freq > 0 and zeta >= 0) or not all(map(math.isfinite, (mass, freq, zeta))):
        raise ConfigurationError(f"--specimen {text!r}: mass and frequency must be > 0, the damping ratio >= 0")
    return single_storey_params(mass, freq, zeta, component)


def single_storey_params(mass, freq, zeta, component="specimen"):
    """A one-storey Specimen as overrides (:meth:`~shakefmu.models.specimen.SpecimenParams.single`,
    validated).

    Parameters
    ----------
    mass : float
        Storey mass [kg].
    freq : float
        Fixed-base natural frequency [Hz].
    zeta : float
        Damping ratio.
    component : str
        The Specimen component's name.

    Returns
    -------
    list of Parameter
    """
    from ..models.specimen import SpecimenParams
    sp = SpecimenParams.single(mass, freq, zeta).validate()
    return as_parameters({f"{component}.n_storeys": 1, f"{component}.m[1]": float(sp.m[0]),
                          f"{component}.k[1]": float(sp.k[0]), f"{component}.c[1]": float(sp.c[0])}, "--specimen")


#: the 6-DOF table's DOFs, in the order of the SixDofMotion and SixDofPlatform variable names
#: a 6-DOF run is scored on every second step (2 kHz for the shipped systems), as compare-6dof scores
SIXDOF_SCORE_EVERY = 2


def scoring(spec, params=(), spool=False):
    """What a run of a system is scored on.

    Parameters
    ----------
    spec : str or Path
        The system's .ssd.
    params : list of str or Parameter
        The run's overrides (a changed noise seed is reported).
    spool : bool
        Keep the samples on disk until the run ends (long runs).

    Returns
    -------
    recorder : MemoryRecorder or SpoolRecorder or None
        The reference and measured table acceleration at
        :data:`shakefmu.metrics.tracking.SCORE_RATE`: one pair, or for a 6-DOF table one pair per
        DOF in :data:`shakefmu.models.sixdof.DOFS` order (every :data:`SIXDOF_SCORE_EVERY` steps).
        None for a system with no reference source and platform to compare.
    seed : int or None
        The noise seed the platform runs with.
    """
    from ..metrics.tracking import SCORE_RATE
    system = read_ssd(spec)
    by_model = {c.path.stem: c.name for c in system.components}
    ground, plat = by_model.get("GroundMotion"), by_model.get("UniaxialPlatform")
    if ground and plat:
        cols = [f"{ground}.a_ref", f"{plat}.at_m"]
    elif by_model.get("SixDofMotion") and by_model.get("SixDofPlatform"):  # per DOF: reference, measured
        ground, plat = by_model["SixDofMotion"], by_model["SixDofPlatform"]
        cols = [c for d in DOFS for c in (f"{ground}.a_ref_{d}", f"{plat}.a_{d}")]
    else:
        return None, None
    every = 1.0 / (SCORE_RATE * system.step) if len(cols) == 2 else SIXDOF_SCORE_EVERY
    if abs(every - round(every)) > 1e-9 or round(every) < 1:
        raise SpecError(f"{system.path}: step {system.step:g} s does not divide the {SCORE_RATE:g} Hz scoring rate")
    seed = system.parameter_values(plat).get("seed", 1)
    for p in as_parameters(params):
        if p.component == plat and p.name == "seed":
            seed = p.value
    cls = SpoolRecorder if spool else MemoryRecorder
    return cls(cols, every=int(round(every))), int(seed)


@dataclass
class RunResult:
    """What :func:`run_system` returns.

    Attributes
    ----------
    info : RunInfo
        How the run ended.
    csv : Path or None
        The complete CSV written (None when only kept in memory).
    recorder : MemoryRecorder or None
        The recorded columns, when kept in memory.
    system : System
        The system as run.
    record : Path or None
        The AT2 file the (first) GroundMotion played; None for a test signal.
    drive : Drive or None
        The drive file played, as read (:mod:`shakefmu.signals.drive`).
    """

    info: object
    csv: Path
    recorder: object
    system: object
    record: Path = None
    drive: object = None


def record_duration(path, pre=1.0, post=2.0):
    """The length of the reference built from an AT2 record: the record and the rest before and after.

    Parameters
    ----------
    path : str or Path
        The AT2 file.
    pre, post : float
        Rest before and after [s] (GroundMotion's defaults).

    Returns
    -------
    float
        [s]
    """
    return read_at2(path).duration + pre + post


def _played_record(system, ground, rec, overrides):
    """The AT2 file the GroundMotion ``ground`` plays in this run, or None (a test signal)."""
    vals = system.parameter_values(ground)
    for p in overrides:
        if p.component == ground and p.name in ("record", "signal"):
            vals[p.name] = p.value
    if rec is not None:
        return rec
    if int(vals.get("signal", 0)) != 0 or not vals.get("record"):
        return None
    try:  # a path, or the name of a record the FMU carries (the shipped ones)
        return find_record(Path(str(vals["record"])).name if not Path(str(vals["record"])).is_file()
                           else vals["record"])
    except RecordError:  # one this installation does not ship: the FMU's own check says so
        return None


def _refuse_beyond_record(system, played, stop_time, ncol, record_every):
    """Refuse a stop time past the end of the ``played`` records (one per GroundMotion, None for a test
    signal), saying how long and how large the run is (``ncol`` recorded columns, time included)."""
    for rec in played:
        if rec is None:
            continue
        end = record_duration(rec)
        if stop_time <= end + 1e-9:
            continue
        steps = int(round((stop_time - system.start_time) / system.step))
        size = steps / max(int(record_every), 1) * ncol * 23.0  # "%.17g" and a comma a value
        raise SpecError(f"{system.path}: stop time {stop_time:g} s is past the end of {Path(rec).stem} "
                        f"({end:g} s with its rest before and after): {steps:,} steps and about "
                        f"{size / 1e9:.3g} GB of CSV, the table at rest after {end:g} s. Leave the stop time "
                        "out to run the record, or allow it explicitly (--allow-beyond-record)")


def _sources(system):
    """The system's GroundMotion and SixDofMotion components, and its count of Real outputs."""
    from fmpy import read_model_description
    grounds, motions, n_outputs = [], [], 0
    for c in system.components:
        if not c.path.is_file():
            raise SpecError(f"{system.path}: component {c.name}: FMU not found at {c.path}")
        md = read_model_description(str(c.path))
        if md.modelName == "GroundMotion":
            grounds.append(c.name)
        elif md.modelName == "SixDofMotion":
            motions.append(c.name)
        n_outputs += sum(1 for v in md.modelVariables if v.causality == "output" and v.type == "Real")
    return grounds, motions, n_outputs


def drive_overrides(system, path, drive, grounds, motions):
    """The parameters that make ``system`` play the drive file ``path`` (read as ``drive``).

    Parameters
    ----------
    system : System
        The system (its FMUs built).
    path : str or Path
        The drive file.
    drive : Drive
        Its contents (:func:`shakefmu.signals.drive.read_drive`).
    grounds, motions : list of str
        The system's GroundMotion and SixDofMotion components.

    Returns
    -------
    list of Parameter
        Every GroundMotion (uniaxial drive) or SixDofMotion (6-DOF drive) plays it.

    Raises
    ------
    SpecError
        If the system has no reference source for that kind of drive.
    """
    names = motions if drive.dofs == SIXDOF else grounds
    if not names:
        kind = "6-DOF" if drive.dofs == SIXDOF else "uniaxial"
        raise SpecError(f"{system.path}: the drive {path} is a {kind} drive, and the system has no "
                        f"{'SixDofMotion' if drive.dofs == SIXDOF else 'GroundMotion'} to play it")
    where = str(Path(path).resolve())
    return [Parameter(n, "drive", where, "String", "", "--drive") for n in names]


def record_overrides(system, record, grounds=None, motions=None):
    """The parameters that make ``system`` play ``record``: every GroundMotion plays it; a
    SixDofMotion plays it in X and its station's other horizontal component in Y (Z stays the
    system's vertical ratio of X), as compare-6dof does.

    Parameters
    ----------
    system : System
        The system (its FMUs built).
    record : str or Path
        A shipped record's name or an AT2 file.
    grounds, motions : list of str, optional
        The GroundMotion and SixDofMotion components (default: found from the FMUs).

    Returns
    -------
    overrides : list of Parameter
    mate : Path or None
        The Y record of a 6-DOF system.

    Raises
    ------
    SpecError
        If the system has nothing to play a record.
    """
    rec = find_record(record)
    if grounds is None or motions is None:
        grounds, motions, _ = _sources(system)
    if not grounds and not motions:
        raise SpecError(f"{system.path}: --record given but the system has no GroundMotion or SixDofMotion "
                        f"component to play it")
    overrides = []
    for g in grounds:
        overrides += [Parameter(g, "record", str(rec), "String", "", "--record"),
                      Parameter(g, "signal", 0, "Integer", "", "--record")]
    mate = station_mate(rec) if motions else None
    for m in motions:
        overrides += [Parameter(m, "record_x", str(rec), "String", "", "--record"),
                      Parameter(m, "record_y", str(mate or ""), "String", "", "--record"),
                      Parameter(m, "signal", 0, "Integer", "", "--record")]
    if motions:
        log.info("6-DOF: %s plays X, %s Y", rec.stem, mate.stem if mate else "nothing")
    return overrides, mate


def run_system(spec, record=None, stop_time=None, out=None, params=(), progress=True, keep_in_memory=False,
               build=True, columns=None, record_every=1, csv=True, observers=(), in_process=False,
               allow_beyond_record=False, drive=None):
    """Run a system, optionally on a record and with overrides, streaming or keeping its results.

    Parameters
    ----------
    spec : str or Path
        The system's .ssd.
    record : str or Path, optional
        An AT2 file or a shipped record's name, for every GroundMotion component (sets ``record``
        and ``signal=0``); a SixDofMotion plays it in X and its station's other horizontal
        component in Y.
    stop_time : float, optional
        [s]; default the record's length if a record is given, else the system's.
    out : str or Path, optional
        The CSV (default ``results/<system>.csv``).
    params : iterable of str or Parameter
        ``component.name=value`` overrides.
    progress : bool
        Show a progress bar (on a terminal).
    keep_in_memory : bool
        Also keep the recorded columns in a MemoryRecorder (``RunResult.recorder``).
    build : bool
        Build the system's missing or stale shakefmu FMUs first.
    columns : list of str, optional
        Recorded ``component.variable`` names (default all).
    record_every : int
        Record every n-th step.
    csv : bool
        Stream the results to ``out``; else keep them in memory only.
    observers : list of Observer
        Further observers of the run (e.g. a scoring recorder with its own ``every``).
    in_process : bool
        Run shakefmu's own FMUs' adapters directly, without the FMI calls (bit-identical to the FMI
        run, ``tests/system/test_masters.py``); every component must be a shakefmu FMU.
    allow_beyond_record : bool
        Run a stop time past the end of the record the GroundMotion plays (refused otherwise, with
        the run's size: the table would sit at rest for the rest of it).
    drive : str or Path, optional
        A drive file (:mod:`shakefmu.signals.drive`, from ``shakefmu iterate``) for the system's
        GroundMotion or SixDofMotion to play instead of its record; ``stop_time`` defaults to its
        length. Not with ``record``: the drive holds its record's target.

    Returns
    -------
    RunResult

    Raises
    ------
    SpecError, RecordError
        For a bad system, record, override or stop time, before anything runs.
    SimulationError
        If a component fails or the run diverges or is interrupted (what ran is kept, marked
        partial).
    """
    system = read_ssd(spec)
    rec = None
    if drive is not None and record is not None:
        raise SpecError("a drive and a record given: the drive file already holds its record's target; "
                        "give one of them")
    played_drive = read_drive(drive) if drive is not None else None  # a bad file refused before any build
    if record is not None:  # before any FMU is built: a wrong name costs nothing
        rec = find_record(record)
        read_at2(rec)  # refuse a corrupt record before any FMU starts
    if build:
        ensure_system_built(system)
    overrides = as_parameters(params)
    grounds, motions, n_outputs = _sources(system)
    user_stop = stop_time is not None
    mate = None
    if rec is not None:
        more, mate = record_overrides(system, rec, grounds, motions)
        overrides += more
        if stop_time is None:
            stop_time = max(record_duration(r) for r in (rec, mate) if r is not None)
    if played_drive is not None:
        overrides += drive_overrides(system, drive, played_drive, grounds, motions)
        if stop_time is None:
            stop_time = system.start_time + (played_drive.acc.shape[0] - 1) / played_drive.fs
    played = [_played_record(system, g, rec, overrides) for g in grounds] + [rec for _ in motions if rec]
    if played_drive is not None:
        played = []  # the drive's length, not a record's, bounds the run
    if stop_time is not None:
        # a whole number of steps of every component: a record's length is rounded down (and said);
        # a stop time the user asked for is refused rather than silently cut
        lcm = 1
        for c in system.components:
            lcm = lcm * c.decimation // math.gcd(lcm, c.decimation)
        k = lcm * system.step
        n = (float(stop_time) - system.start_time) / k
        if not math.isfinite(n) or n <= 0:
            raise SpecError(f"{system.path}: stop time {stop_time} s must be after the start time "
                            f"{system.start_time} s")
        whole = math.floor(n + 1e-9)
        if user_stop and abs(n - round(n)) > 1e-9:
            raise SpecError(f"{system.path}: stop time {stop_time} s is not a whole number of the slowest "
                            f"component period ({k:g} s = decimation {lcm} x step {system.step:g} s); use "
                            f"{system.start_time + whole * k:g} or {system.start_time + (whole + 1) * k:g}")
        if whole < 1:
            raise SpecError(f"{system.path}: the run is shorter than one component period ({k:g} s)")
        if not user_stop and abs(n - whole) > 1e-9:
            log.info("record length %.6g s rounded down to %.6g s (a whole number of %g s periods)",
                     float(stop_time), system.start_time + whole * k, k)
        stop_time = system.start_time + whole * k
        if user_stop and not allow_beyond_record:
            _refuse_beyond_record(system, played, stop_time, 1 + (len(columns) if columns else n_outputs),
                                  record_every)
    extra, observers = list(observers), []
    rec_csv = None
    if csv:
        out = Path(out) if out else Path("results") / f"{system.name}.csv"
        rec_csv = CSVRecorder(out, columns=columns)
        observers.append(rec_csv)
    mem = None
    if keep_in_memory or not csv:
        mem = MemoryRecorder(columns)
        observers.append(mem)
    log.info("%s: %s", system.name, "shakefmu's FMUs in-process (their adapters without the FMI calls; "
             "bit-identical to the FMI run)" if in_process else "through FMI")
    master = Master(system, overrides=overrides, observers=observers + extra, progress=progress,
                    record_every=record_every, in_process=in_process)
    info = master.run(stop_time)
    return RunResult(info, rec_csv.final if rec_csv else None, mem, system, played[0] if played else None,
                     played_drive)
