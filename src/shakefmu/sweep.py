"""``shakefmu sweep``: a campaign of co-simulations on dask.distributed.

A campaign (YAML) names systems, records and parameter variations::

    name: table1
    systems: [uniaxial_attc, uniaxial_dfcs]   # names in system_specs/, or .ssd paths (relative to the file)
    records: all                               # every shipped record, or a list of names or .AT2 paths
    stop_time: 20                              # [s]; default: each record's length (6-DOF: the system's)
    params: {platform.seed: 1}                 # the same overrides for every run
    grid: {platform.mt: [260, 400]}            # every combination of these values
    montecarlo:                                # and/or random draws, reproducible from the seed
      samples: 20
      seed: 1
      uniform: {actuator.beta: [0.56e9, 0.84e9]}
    nominal: true                              # also run the fixed params alone (the unperturbed case)

A component name may be a pattern (``act*.beta``): one value for every matching component.

Two studies add their own keys:

* ``frf`` (6-DOF systems): ``{duration: 12, band: [1, 100], amplitude: 1, rot_amplitude: 1,
  segment: 2}`` -- each task also measures the 6x6 acceleration FRF matrix, all six DOFs excited
  at once (:func:`shakefmu.frf.measure` ``simultaneous=True``), and the linear model's matrix for
  the same plant (:func:`shakefmu.frf.linear_frf`); coupling and bandwidth go into the row.
* ``specimen`` (uniaxial systems): ``{mass: [0, 250], freq: [1, 5], zeta: 0.02, reidentify:
  [false, true], identify_duration: 120}`` -- each task puts a one-storey specimen of that mass
  [kg] and fixed-base frequency [Hz] on the table (mass 0: the bare table). Without
  re-identification the controller is the one designed for the bare table; with it, the table
  carrying the specimen is identified first (:func:`shakefmu.design.identify.identify`) and the
  controller designed anew from that model, as a lab would before a test.

A 6-DOF task plays the record as X and the other horizontal component of its station as Y (Z:
the system's vertical ratio of X), and starts every actuator at the static load pressure of the
plant it runs (:func:`shakefmu.frf.static_preload`, applied by the earthquake run and the FRF
measurement alike): a payload other than the design's starts from its own equilibrium. The designs (the ``ctrl`` parameters) stay as the system sets them.

Every (system, record, variation) is one task with a stable id. Tasks run on a dask cluster: a
LocalCluster of ``workers`` processes by default, or an existing scheduler. Each task loads its
own FMUs in its worker process and returns its metrics: Table-1 tracking
(:func:`compare.run_metrics`) for the uniaxial table, per-DOF tracking (:func:`compare6.run_metrics`)
for the 6-DOF table. Rows are appended to ``<out>/results.csv`` as tasks finish. A task that fails
becomes a row with its cause and does not stop the others. A second run of the same campaign skips
the tasks that already succeeded. ``report.json``, ``report.md`` and ``report*.png`` summarize.
"""
import csv
import fnmatch
import hashlib
import itertools
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ConfigurationError, ShakefmuError, SpecError

log = logging.getLogger(__name__)

#: Table-1 metrics of a uniaxial run
UNIAXIAL = ("rms_time_g", "rms_freq_g2hz", "nrms_pct", "peak_err_g", "nrms_raw_pct", "pga_ref_g", "peak_xa_m",
            "peak_u_V")
#: the specimen study's own columns
SPECIMEN = ("specimen_mass_kg", "specimen_freq_hz", "reidentified", "ident_xa_fit_db", "ident_delay_ms")
_DOFS = ("x", "y", "z", "rx", "ry", "rz")
#: per-DOF tracking of a 6-DOF run [g | rad/s2, %]
SIXDOF = tuple(f"rms_{d}" for d in _DOFS) + tuple(f"nrms_{d}_pct" for d in _DOFS[:3]) + ("peak_xa_m",)
#: coupling and bandwidth from the FRF matrix, measured and (lin_) of the linear model [dB, Hz]
FRF = ("coupling_worst_db", "coupling_median_db", "coupling_rot_trans_db", "terms_above_m20db",
       "bandwidth_min_trans_hz", "diagonal_dev_max_db", "lin_coupling_worst_db", "lin_coupling_median_db",
       "lin_coupling_rot_trans_db", "lin_terms_above_m20db", "lin_diagonal_dev_max_db", "coupling_db",
       "lin_coupling_db")
BASE = ("id", "system", "record", "params", "status", "error")
KEYS = {"name", "systems", "records", "stop_time", "params", "grid", "montecarlo", "nominal", "frf", "specimen"}
FRF_KEYS = {"duration": 12.0, "band": [1.0, 100.0], "amplitude": 1.0, "rot_amplitude": 1.0, "segment": 2.0}
SPECIMEN_KEYS = {"mass", "freq", "zeta", "reidentify", "identify_duration"}
#: the terms of the rotations caused by translations, (out, in) [paper units: (rad/s2)/g]
ROT_FROM_TRANS = [(i, j) for i in (3, 4, 5) for j in (0, 1, 2)]


@dataclass
class Task:
    """One co-simulation of a campaign (``kind``: "uniaxial" or "sixdof")."""

    id: str
    system: str      # .ssd path
    record: str      # .AT2 path
    params: dict = field(default_factory=dict)
    stop_time: float = None
    kind: str = "uniaxial"
    study: dict = field(default_factory=dict)     # sample number, specimen
    options: dict = field(default_factory=dict)   # frf settings, specimen settings

    @property
    def label(self):
        extra = "".join(f", {k} {v}" for k, v in self.study.items())
        return f"{Path(self.system).stem} / {Path(self.record).stem}{extra}"


@dataclass
class Campaign:
    name: str
    path: Path
    tasks: list
    columns: tuple = BASE + UNIAXIAL + ("duration_s", "wall_s")
    kind: str = "uniaxial"


def _yaml_value(v):
    """PyYAML reads 0.56e9 (no sign in the exponent) as a string: take it as the number it means
    (any other string stays one)."""
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            pass
    return v


def _number(where, v):
    v = _yaml_value(v)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SpecError(f"{where}: {v!r} is not a finite number")
    return float(v)


def _param_name(where, name):
    if not isinstance(name, str) or name.count(".") < 1 or not all(name.split(".", 1)):
        raise SpecError(f"{where}: parameter {name!r} must be named component.variable")
    return name


def _system_kind(system):
    """"sixdof" or "uniaxial", from the platform's FMU."""
    models = {Path(c.source).stem for c in system.components}
    if "SixDofPlatform" in models:
        return "sixdof"
    if "UniaxialPlatform" in models:
        return "uniaxial"
    raise SpecError(f"{system.path}: a campaign runs shake-table systems (a UniaxialPlatform or SixDofPlatform "
                    f"component); this one has {sorted(models)}")


def expand(params, components):
    """``{"comp.var": v}`` with patterns in the component part -> ["comp.var=v", ...] over ``components``."""
    out = []
    for k, v in params.items():
        comp, var = k.split(".", 1)
        hits = [c for c in components if fnmatch.fnmatchcase(c, comp)]
        out += [f"{c}.{var}={v}" for c in hits]
    return out


def _check_components(where, names, systems):
    for spec, system in systems.items():
        comps = [c.name for c in system.components]
        for k in names:
            comp = k.split(".", 1)[0]
            if not any(fnmatch.fnmatchcase(c, comp) for c in comps):
                raise SpecError(f"{where}: {k}: no component {comp!r} in {Path(spec).name} (has {', '.join(comps)})")


def _frf_options(path, doc):
    frf = doc.get("frf")
    if not isinstance(frf, dict):
        raise SpecError(f"{path}: 'frf' must be a mapping with the keys {', '.join(sorted(FRF_KEYS))}")
    unknown = set(frf) - set(FRF_KEYS)
    if unknown:
        raise SpecError(f"{path}: frf: unknown key(s) {', '.join(sorted(map(str, unknown)))}")
    opts = {**FRF_KEYS, **frf}
    band = opts["band"]
    if not (isinstance(band, list) and len(band) == 2):
        raise SpecError(f"{path}: frf: band needs [f0, f1] in Hz")
    opts["band"] = [_number(f"{path}: frf band", x) for x in band]
    if not 0 < opts["band"][0] < opts["band"][1]:
        raise SpecError(f"{path}: frf: band needs 0 < f0 < f1, got {opts['band']}")
    for k in ("duration", "amplitude", "rot_amplitude", "segment"):
        opts[k] = _number(f"{path}: frf {k}", opts[k])
        if opts[k] <= 0:
            raise SpecError(f"{path}: frf: {k} must be > 0, got {opts[k]}")
    return opts


def _specimen_variations(path, doc):
    sp = doc.get("specimen")
    if not isinstance(sp, dict) or "mass" not in sp or "freq" not in sp:
        raise SpecError(f"{path}: 'specimen' needs mass (a list of [kg]) and freq (a list of [Hz])")
    unknown = set(sp) - SPECIMEN_KEYS
    if unknown:
        raise SpecError(f"{path}: specimen: unknown key(s) {', '.join(sorted(map(str, unknown)))}")
    lists = {}
    for k in ("mass", "freq"):
        v = sp[k] if isinstance(sp[k], list) else [sp[k]]
        lists[k] = [_number(f"{path}: specimen {k}", x) for x in v]
    if any(m < 0 for m in lists["mass"]) or any(f <= 0 for f in lists["freq"]):
        raise SpecError(f"{path}: specimen: masses must be >= 0 kg and frequencies > 0 Hz")
    zeta = _number(f"{path}: specimen zeta", sp.get("zeta", 0.02))
    if zeta < 0:
        raise SpecError(f"{path}: specimen: zeta must be >= 0, got {zeta}")
    reid = sp.get("reidentify", [False])
    reid = reid if isinstance(reid, list) else [reid]
    if not reid or not all(isinstance(r, bool) for r in reid):
        raise SpecError(f"{path}: specimen: reidentify must be true, false or a list of them")
    dur = _number(f"{path}: specimen identify_duration", sp.get("identify_duration", 120.0))
    if dur < 40:
        raise SpecError(f"{path}: specimen: identify_duration must be >= 40 s (two 16 s Welch segments plus "
                        f"tapers), got {dur}")
    out = []
    for r in reid:
        for m in lists["mass"]:
            for f in ([None] if m == 0 else lists["freq"]):  # the bare table has no frequency
                out.append({"specimen_mass_kg": m, "specimen_freq_hz": f, "reidentify": r, "zeta": zeta,
                            "identify_duration": dur})
    return out


def load_campaign(path, specs_dir=None):
    """Read a campaign file into its tasks.

    Raises
    ------
    SpecError
        Naming the file and the key for malformed YAML, unknown keys, bad values, missing systems or
        records, a parameter naming no component, or a study that does not fit the systems.
    """
    import yaml
    from .compare import default_records
    from .cosim.ssp import read_ssd
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as e:
        raise SpecError(f"cannot read campaign {path}: {e}") from None
    except yaml.YAMLError as e:
        raise SpecError(f"{path}: malformed YAML: {e}") from None
    if not isinstance(doc, dict):
        raise SpecError(f"{path}: a campaign is a mapping with the keys {', '.join(sorted(KEYS))}")
    unknown = set(doc) - KEYS
    if unknown:
        raise SpecError(f"{path}: unknown key(s) {', '.join(sorted(map(str, unknown)))} "
                        f"(known: {', '.join(sorted(KEYS))})")
    base = path.parent
    specs_dir = Path(specs_dir) if specs_dir else None
    systems = doc.get("systems")
    if not systems or not isinstance(systems, list):
        raise SpecError(f"{path}: 'systems' must be a list of system names or .ssd paths")
    specs = []
    for s in systems:
        p = Path(str(s))
        cands = [base / p] if p.suffix == ".ssd" else [d / f"{s}.ssd" for d in (specs_dir, base / "system_specs",
                                                                                 base.parent / "system_specs") if d]
        hit = next((c for c in cands if c.is_file()), None)
        if hit is None:
            raise SpecError(f"{path}: system {s!r} not found (looked for {', '.join(str(c) for c in cands)})")
        specs.append(hit.resolve())
    read = {str(sp): read_ssd(sp) for sp in specs}
    kinds = {_system_kind(s) for s in read.values()}
    if len(kinds) > 1:
        raise SpecError(f"{path}: the systems mix the uniaxial and the 6-DOF table; one campaign runs one table")
    kind = kinds.pop()
    recs = doc.get("records", "all")
    shipped = {r.name: r for r in default_records()}
    if recs == "all":
        records = list(shipped.values())
    elif isinstance(recs, list) and recs:
        records = []
        for r in recs:
            p = base / str(r)
            hit = p if p.is_file() else shipped.get(str(r)) or shipped.get(f"{r}.AT2")
            if hit is None:
                raise SpecError(f"{path}: record {r!r} is neither a file nor a shipped record")
            records.append(Path(hit).resolve())
    else:
        raise SpecError(f"{path}: 'records' must be 'all' or a list of records")
    stop = doc.get("stop_time")
    if stop is not None:
        stop = _number(f"{path}: stop_time", stop)
        if stop <= 0:
            raise SpecError(f"{path}: stop_time must be > 0 s, got {stop}")
    fixed = doc.get("params") or {}
    if not isinstance(fixed, dict):
        raise SpecError(f"{path}: 'params' must map component.variable to a value")
    for k in fixed:
        _param_name(f"{path}: params", k)
    _check_components(f"{path}: params", fixed, read)
    variations = [(dict(fixed), {})]
    grid = doc.get("grid") or {}
    if not isinstance(grid, dict):
        raise SpecError(f"{path}: 'grid' must map component.variable to a list of values")
    if grid:
        names = [_param_name(f"{path}: grid", k) for k in grid]
        for k in names:
            if not isinstance(grid[k], list) or not grid[k]:
                raise SpecError(f"{path}: grid: {k} needs a non-empty list of values")
        _check_components(f"{path}: grid", names, read)
        variations = [({**fixed, **dict(zip(names, combo))}, {})
                      for combo in itertools.product(*([_yaml_value(v) for v in grid[k]] for k in names))]
    mc = doc.get("montecarlo")
    if mc:
        import numpy as np
        if not isinstance(mc, dict) or not isinstance(mc.get("samples"), int) or mc["samples"] < 1:
            raise SpecError(f"{path}: montecarlo needs 'samples' (a positive integer)")
        uni = mc.get("uniform") or {}
        if not isinstance(uni, dict) or not uni:
            raise SpecError(f"{path}: montecarlo needs 'uniform': component.variable -> [low, high]")
        for k, lh in uni.items():
            _param_name(f"{path}: montecarlo", k)
            if not (isinstance(lh, list) and len(lh) == 2):
                raise SpecError(f"{path}: montecarlo: {k} needs [low, high]")
            lo, hi = (_number(f"{path}: montecarlo {k}", x) for x in lh)
            if not lo < hi:
                raise SpecError(f"{path}: montecarlo: {k} needs low < high, got {lo}, {hi}")
        _check_components(f"{path}: montecarlo", uni, read)
        rng = np.random.default_rng(int(mc.get("seed", 0)))
        bounds = {k: tuple(_number(f"{path}: montecarlo {k}", x) for x in uni[k]) for k in sorted(uni)}
        draws = [{k: float(rng.uniform(*bounds[k])) for k in bounds} for _ in range(mc["samples"])]
        nominal = [(v, {**st, "sample": "nominal"}) for v, st in variations] if doc.get("nominal") else []
        variations = nominal + [({**v, **d}, {**st, "sample": i}) for v, st in variations
                                for i, d in enumerate(draws)]
    elif doc.get("nominal") is not None:
        raise SpecError(f"{path}: 'nominal' adds the unperturbed case to a montecarlo study; there is none")
    options = {}
    if "frf" in doc:
        if kind != "sixdof":
            raise SpecError(f"{path}: 'frf' measures the 6-DOF table; the systems are uniaxial")
        options["frf"] = _frf_options(path, doc)
    if "specimen" in doc:
        if kind != "uniaxial":
            raise SpecError(f"{path}: 'specimen' puts a specimen on the uniaxial table; the systems are 6-DOF")
        for sp, s in read.items():
            ctrl = {c.name: Path(c.source).stem for c in s.components}.get("ctrl")
            if ctrl not in ("ATTC", "DFCS"):
                raise SpecError(f"{path}: specimen: {Path(sp).name} needs an ATTC or DFCS component named ctrl")
            if "specimen" in {c.name for c in s.components}:
                raise SpecError(f"{path}: specimen: list the bare-table system ({Path(sp).name} carries a specimen "
                                "already); the study adds its own")
        studies = _specimen_variations(path, doc)
        variations = [(v, {**st, **{k: sv[k] for k in ("specimen_mass_kg", "specimen_freq_hz", "reidentify")}})
                      for v, st in variations for sv in studies]
        options["specimen"] = {"zeta": studies[0]["zeta"], "identify_duration": studies[0]["identify_duration"]}
    tasks = []
    for spec in specs:
        for rec in records:
            for v, st in variations:
                params = {k: v[k] for k in sorted(v)}
                key = json.dumps([spec.stem, rec.name, params, stop, st, options], sort_keys=True, default=str)
                tasks.append(Task(hashlib.sha1(key.encode()).hexdigest()[:12], str(spec), str(rec), params, stop,
                                  kind, st, options))
    cols = BASE + (SIXDOF if kind == "sixdof" else UNIAXIAL)
    cols += FRF if "frf" in options else ()
    cols += SPECIMEN if "specimen" in options else ()
    return Campaign(str(doc.get("name") or path.stem), path, tasks, cols + ("duration_s", "wall_s"), kind)


def frf_metrics(m, prefix=""):
    """Coupling figures of an FrfMatrix: worst, median and worst rotation-from-translation term, the
    count of terms above -20 dB, the whole matrix (JSON) [dB]; measured ones also the smallest
    translational -3 dB bandwidth [Hz] and the largest diagonal deviation [dB] over 1-50 Hz."""
    import numpy as np
    c = m.coupling_max_db()
    off = [c[i][j] for i in range(6) for j in range(6) if i != j]
    out = {f"{prefix}coupling_worst_db": max(off), f"{prefix}coupling_median_db": float(np.median(off)),
           f"{prefix}coupling_rot_trans_db": max(c[i][j] for i, j in ROT_FROM_TRANS),
           f"{prefix}terms_above_m20db": int(sum(v > -20.0 for v in off)),
           f"{prefix}diagonal_dev_max_db": max(m.diagonal_deviation_db()),
           f"{prefix}coupling_db": json.dumps([[None if v is None else round(v, 2) for v in row] for row in c])}
    if not prefix:
        out["bandwidth_min_trans_hz"] = min(m.bandwidth()[:3])
    return out


def _run_sixdof(task, system, params):
    from . import compare6, frf
    x, y = compare6.pair_for(task.record)
    out = compare6.run_metrics(task.system, x, y, params, task.stop_time)
    opts = task.options.get("frf")
    if opts:
        m = frf.measure(task.system, duration=opts["duration"], band=tuple(opts["band"]),
                        amplitude=opts["amplitude"], rot_amplitude=opts["rot_amplitude"], segment=opts["segment"],
                        progress=False, simultaneous=True, params=params)
        lin = frf.linear_frf(system, m.f[m.f > 0], params)
        out.update(frf_metrics(m))
        out.update(frf_metrics(lin, "lin_"))
        out["wall_s"] += m.meta["wall_s"]
    return out


def _run_specimen(task, system, params):
    """The specimen study: build the system with the specimen (and the controller designed for the
    bare table, or re-identified and re-designed), then run it. The campaign's params apply to the
    plant of the identification run too (not to its controller, which is the weak loop)."""
    import tempfile
    from . import catalogue as shipped
    from .compare import run_metrics
    from .design.identify import identify
    from .cosim.execution import single_storey_params
    ctrl = system.component("ctrl")
    fmu_dir = str(ctrl.path.parent.resolve())
    mass, freq, reid = (task.study[k] for k in ("specimen_mass_kg", "specimen_freq_hz", "reidentify"))
    opts = task.options["specimen"]
    payload = mass > 0
    sp_params = single_storey_params(mass, freq, opts["zeta"]) if payload else []
    extra = {"specimen_mass_kg": mass, "specimen_freq_hz": freq, "reidentified": reid}
    build = shipped.uniaxial_attc if Path(ctrl.source).stem == "ATTC" else shipped.uniaxial_dfcs
    with tempfile.TemporaryDirectory(prefix="shakefmu-specimen-") as tmp:
        if reid:
            [ident] = shipped.write_specs(tmp, fmu_dir=fmu_dir, systems={
                "identify": lambda fd: shipped.uniaxial_identify(fd, payload=payload)})
            plant = [p for p in params if not p.startswith("ctrl.")]
            res = identify(ident, duration=opts["identify_duration"], params=sp_params + plant)
            model = res.model
            extra.update(ident_xa_fit_db=model.quality["xa"]["mag_rms_db"], ident_delay_ms=1e3 * model.td)
        else:
            model = shipped.identified_model("uniaxial")
        [spec] = shipped.write_specs(tmp, fmu_dir=fmu_dir, systems={
            "run": lambda fd: build(fd, payload=payload, model=model)})
        m, _ = run_metrics(spec, task.record, sp_params + params, task.stop_time)
    return {**m, **extra}


def run_task(task):
    """Run one task (in a dask worker): a row of the results table, failed or not."""
    from .compare import run_metrics
    from .cosim.ssp import read_ssd
    row = {"id": task.id, "system": Path(task.system).stem, "record": Path(task.record).stem,
           "params": json.dumps({**task.params, **task.study}, sort_keys=True), "status": "ok", "error": ""}
    try:
        system = read_ssd(task.system)
        params = expand(task.params, [c.name for c in system.components])
        if task.kind == "sixdof":
            row.update(_run_sixdof(task, system, params))
        elif "specimen" in task.options:
            row.update(_run_specimen(task, system, params))
        else:
            row.update(run_metrics(task.system, task.record, params, task.stop_time)[0])
    except ShakefmuError as e:
        row.update(status="failed", error=str(e))
    except Exception as e:  # a bug in one run must not sink the campaign: say what it was
        row.update(status="failed", error=f"{type(e).__name__}: {e}")
    return row


def _done(results):
    if not results.is_file():
        return {}
    with open(results, newline="") as f:
        return {r["id"]: r for r in csv.DictReader(f)}


def sweep(campaign, out_dir, scheduler=None, workers=2, progress=None):
    """Run a campaign's pending tasks on dask; return the summary (also written to campaign.json).

    Parameters
    ----------
    campaign : Campaign
    out_dir : folder for ``results.csv``, ``campaign.json`` and the report
    scheduler : address of an existing dask scheduler (default: a LocalCluster here)
    workers : processes of the LocalCluster
    progress : callable taking one line of text, or None
    """
    import os
    # dask logs every scheduler and worker event at INFO; the campaign says its own progress
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigurationError("campaigns run on dask.distributed, which is not installed: "
                                 "pip install 'shakefmu[campaigns]'") from None
    from .cosim.ssp import read_ssd
    from .fmi.build import ensure_built, ensure_system_built
    say = progress or (lambda s: log.info("%s", s))
    if scheduler is None and int(workers) < 1:
        raise ConfigurationError(f"sweep: workers must be >= 1, got {workers}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = out / "results.csv"
    done = _done(results)
    ok_before = {i for i, r in done.items() if r["status"] == "ok"}
    pending = [t for t in campaign.tasks if t.id not in ok_before]
    say(f"{campaign.name}: {len(campaign.tasks)} tasks, {len(campaign.tasks) - len(pending)} already done, "
        f"{len(pending)} to run")
    for spec in sorted({t.system for t in pending}):
        system = read_ssd(spec)
        ensure_system_built(system)  # before the workers load them
        if any("specimen" in t.options for t in pending if t.system == spec):
            # the specimen study builds its systems from the listed one: its specimen, and the
            # identification's weak loop, come from the same FMU folder
            fmu_dir = system.component("ctrl").path.parent
            for name in ("Specimen", "DFCS"):
                ensure_built(fmu_dir / f"{name}.fmu")
    # rows of this campaign that are still valid: the successful ones (failed ones run again)
    keep = [done[i] for i in (t.id for t in campaign.tasks) if i in ok_before]
    with open(results, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=campaign.columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(keep)
    t0 = time.perf_counter()
    failed = 0
    if pending:
        cluster = None
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                   dashboard_address=":0")  # any free port: never clash with another
            client = Client(cluster)
        try:
            futures = [client.submit(run_task, t, key=f"shakefmu-{t.id}", pure=False) for t in pending]
            by_key = {f.key: t for f, t in zip(futures, pending)}
            for k, fut in enumerate(as_completed(futures), start=1):
                task = by_key[fut.key]
                try:
                    row = fut.result()
                except Exception as e:  # the worker died (or the task could not be sent)
                    row = {"id": task.id, "system": Path(task.system).stem, "record": Path(task.record).stem,
                           "params": json.dumps({**task.params, **task.study}, sort_keys=True), "status": "failed",
                           "error": f"{type(e).__name__}: {e}"}
                with open(results, "a", newline="") as f:
                    csv.DictWriter(f, fieldnames=campaign.columns, extrasaction="ignore").writerow(row)
                if row["status"] != "ok":
                    failed += 1
                    say(f"[{k}/{len(pending)}] {task.label}: FAILED: {row['error']}")
                else:
                    say(f"[{k}/{len(pending)}] {task.label}: {_headline(row)}, {row['wall_s']:.1f} s")
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - t0
    summary = {"campaign": campaign.name, "file": str(campaign.path), "tasks": len(campaign.tasks),
               "skipped": len(campaign.tasks) - len(pending), "ran": len(pending), "failed": failed,
               "wall_s": round(wall, 3), "workers": None if scheduler else int(workers), "scheduler": scheduler,
               "results": str(results)}
    (out / "campaign.json").write_text(json.dumps(summary, indent=2) + "\n")
    report(results, out)
    return summary


def _headline(row):
    if "nrms_pct" in row:
        return f"NRMS {row['nrms_pct']:.2f} %"
    line = f"RMS error X {row['rms_x']:.4f} g, Ry {row['rms_ry']:.4f} rad/s2"
    if "coupling_rot_trans_db" in row:
        line += f", rotation-from-translation coupling {row['coupling_rot_trans_db']:.1f} dB"
    return line


def _num(row, k):
    try:
        v = float(row[k])
    except (KeyError, TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _numeric_columns(rows):
    skip = set(BASE) | {"coupling_db", "lin_coupling_db", "reidentified"}
    return [k for k in rows[0] if k not in skip and any(_num(r, k) is not None for r in rows)]


def report(results, out_dir):
    """Summaries of the successful rows: per system the median of each metric (report.json), a
    Markdown table (report.md) and plots -- the RMS error per record (report.png); for a specimen
    study the NRMS over specimen mass and frequency with and without re-identification
    (report_specimen.png); for a 6-DOF Monte-Carlo the spread of coupling and tracking over the
    samples and what drives it (report_robustness.png)."""
    every = list(_done(Path(results)).values())
    rows = [r for r in every if r["status"] == "ok"]
    if not rows:
        return None
    import numpy as np
    out = Path(out_dir)
    failed = [r for r in every if r["status"] != "ok"]
    systems = sorted({r["system"] for r in rows})
    metrics = _numeric_columns(rows)
    med = {s: {m: float(np.median(v)) for m in metrics
               if (v := [x for r in rows if r["system"] == s if (x := _num(r, m)) is not None])}
           for s in systems}
    doc = {"median": med, "rows": len(rows)}
    lines = [f"# {out.name}: {len(rows)} successful runs", ""]
    if "specimen_mass_kg" in rows[0]:
        doc["specimen"] = _specimen_report(rows, out, lines)
    elif "coupling_db" in rows[0]:
        doc["robustness"] = _robustness_report(rows, out, lines)
    elif _attc_dfcs_pairs(rows):
        doc["drift"] = _drift_report(rows, out, lines)
    else:
        _records_plot(rows, out, results)
        lines += ["| system | " + " | ".join(metrics) + " |", "|---" * (len(metrics) + 1) + "|"]
        lines += [f"| {s} | " + " | ".join(f"{med[s].get(m, float('nan')):.4g}" for m in metrics) + " |"
                  for s in systems]
        lines += ["", "Medians over all runs of each system."]
    if failed:
        lines += [f"## {len(failed)} failed run(s)", ""]
        lines += [f"- {r['system']} / {r['record']} {r['params']}: {r['error']}" for r in failed]
        doc["failed"] = [{k: r[k] for k in ("id", "system", "record", "params", "error")} for r in failed]
    (out / "report.json").write_text(json.dumps(doc, indent=2) + "\n")
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return med


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _records_plot(rows, out, results):
    import numpy as np
    plt = _plt()
    systems = sorted({r["system"] for r in rows})
    records = sorted({r["record"] for r in rows})
    key = "rms_time_g" if "rms_time_g" in rows[0] else "rms_x"
    fig, ax = plt.subplots(figsize=(min(16.0, max(6.0, 0.5 * len(records) + 2.0)), 4.5))
    width = 0.8 / len(systems)
    for j, s in enumerate(systems):
        vals = [np.median([float(r[key]) for r in rows if r["system"] == s and r["record"] == rec] or
                          [np.nan]) for rec in records]
        ax.bar(np.arange(len(records)) + j * width, vals, width, label=s)
    ax.set_xticks(np.arange(len(records)) + 0.4 - width / 2, records, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("RMS tracking error [g]" + ("" if key == "rms_time_g" else " in X"))
    ax.set_title(f"{Path(results).parent.name}: median over the variations of each record")
    ax.legend(fontsize=8, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(out / "report.png", dpi=120)
    plt.close(fig)


def _specimen_report(rows, out, lines):
    """NRMS per (system, re-identified, mass, frequency); the plot and the table."""
    import numpy as np
    plt = _plt()
    systems = sorted({r["system"] for r in rows})
    masses = sorted({float(r["specimen_mass_kg"]) for r in rows})
    freqs = sorted({float(r["specimen_freq_hz"]) for r in rows if r["specimen_freq_hz"] not in ("", None)})
    table = {}
    for r in rows:
        f = _num(r, "specimen_freq_hz")
        table[(r["system"], r["reidentified"] == "True", float(r["specimen_mass_kg"]), f)] = float(r["nrms_pct"])

    def val(s, reid, m, f):
        return table.get((s, reid, m, None if m == 0 else f), float("nan"))
    fig, ax = plt.subplots(len(systems), 2, figsize=(12, 4.2 * len(systems)), squeeze=False, sharey=True)
    for i, s in enumerate(systems):
        for j, reid in enumerate((False, True)):
            a = ax[i, j]
            for m in masses:
                y = [val(s, reid, m, f) for f in freqs]
                if m == 0:
                    a.axhline(y[0], color="k", ls="--", lw=0.8, label="bare table")
                else:
                    a.plot(freqs, y, "o-", label=f"{m:g} kg")
            a.set_xscale("log")
            a.set_xlabel("specimen fixed-base frequency [Hz]")
            a.set_ylabel("NRMS acceleration error [%]")
            a.set_title(f"{s}: {'re-identified and re-designed' if reid else 'designed for the bare table'}",
                        fontsize=10)
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=8)
    fig.suptitle("Specimen on the uniaxial table: tracking error over specimen mass and frequency")
    fig.tight_layout()
    fig.savefig(out / "report_specimen.png", dpi=110)
    plt.close(fig)
    summary = {}
    for s in systems:
        lines += [f"## {s}: NRMS [%], designed for the bare table / re-identified", "",
                  "| mass [kg] | " + " | ".join(f"{f:g} Hz" for f in freqs) + " |",
                  "|---" * (len(freqs) + 1) + "|"]
        for m in masses:
            cells = [f"{val(s, False, m, f):.2f} / {val(s, True, m, f):.2f}" for f in freqs]
            lines.append(f"| {m:g} | " + " | ".join(cells) + " |")
        pairs = [(val(s, False, m, f), val(s, True, m, f)) for m in masses if m > 0 for f in freqs]
        pairs = [(a, b) for a, b in pairs if np.isfinite(a) and np.isfinite(b)]
        if pairs:
            worst = max(pairs, key=lambda p: p[0])
            summary[s] = {"nrms_bare_design_median_pct": float(np.median([a for a, _ in pairs])),
                          "nrms_reidentified_median_pct": float(np.median([b for _, b in pairs])),
                          "nrms_bare_design_worst_pct": worst[0], "nrms_reidentified_at_that_case_pct": worst[1],
                          "reidentification_better_in": int(sum(b < a for a, b in pairs)), "cases": len(pairs)}
            lines += ["", f"Re-identification lowers the NRMS in {summary[s]['reidentification_better_in']} of "
                          f"{len(pairs)} specimen cases; median {summary[s]['nrms_bare_design_median_pct']:.2f} % -> "
                          f"{summary[s]['nrms_reidentified_median_pct']:.2f} %.", ""]
    return summary


def _attc_dfcs_pairs(rows):
    """{variation: (ATTC row, DFCS row)} when the rows are one ATTC and one DFCS system run on the
    same variations of a grid (a drift campaign); else {}."""
    systems = sorted({r["system"] for r in rows})
    if len(systems) != 2 or not any("attc" in s for s in systems) or not any("dfcs" in s for s in systems):
        return {}
    a = next(s for s in systems if "attc" in s)
    pairs = {}
    for r in rows:
        key = (r["record"], json.dumps(json.loads(r["params"]), sort_keys=True))
        pairs.setdefault(key, {})["attc" if r["system"] == a else "dfcs"] = r
    pairs = {k: (v["attc"], v["dfcs"]) for k, v in pairs.items() if len(v) == 2}
    varied = {k for key in pairs for k in json.loads(key[1])}
    return pairs if len(pairs) >= 2 and varied else {}


def _drift_report(rows, out, lines):
    """How far the table can drift from the model both controllers were designed for before ATTC
    loses to DFCS: the ATTC/DFCS ratio of the RMS tracking error at every grid point (median over
    records), as a map over the two parameters varied most (a line for one), with ratio = 1 drawn
    and the crossings listed."""
    import numpy as np
    plt = _plt()
    pairs = _attc_dfcs_pairs(rows)
    ratio = {}
    for (rec, params), (ra, rd) in pairs.items():
        a, d = _num(ra, "rms_time_g"), _num(rd, "rms_time_g")
        if a is not None and d:
            ratio.setdefault(params, []).append(a / d)
    points = [(json.loads(k), float(np.median(v))) for k, v in ratio.items()]
    # the parameters the grid varies, most values first (fixed ones, like the noise seed, are no axis)
    axes_ = sorted((k for k in {k for p, _ in points for k in p} if len({p.get(k) for p, _ in points}) > 1),
                   key=lambda k: -len({p.get(k) for p, _ in points}))
    lines += ["## ATTC / DFCS RMS tracking error over the drift grid (median over records; < 1: ATTC better)", "",
              "| " + " | ".join(axes_) + " | ATTC/DFCS |", "|---" * (len(axes_) + 1) + "|"]
    points = [({k: p[k] for k in axes_ if k in p}, r) for p, r in points]
    for p, r in sorted(points, key=lambda x: [x[0].get(k, 0) for k in axes_]):
        lines.append("| " + " | ".join(f"{p.get(k, '-'):g}" if isinstance(p.get(k), (int, float)) else str(p.get(k, "-"))
                                       for k in axes_) + f" | {r:.3f} |")
    worse = [p for p, r in points if r >= 1.0]
    lines += ["", f"ATTC better at {len(points) - len(worse)} of {len(points)} grid points"
              + (": DFCS at least as good at " + "; ".join(", ".join(f"{k}={v:g}" for k, v in p.items()) for p in worse)
                 if worse else "."), ""]
    crossings = []  # one varied parameter: where the ratio crosses 1, interpolated linearly
    if len(axes_) == 1:
        pts = sorted(points, key=lambda x: x[0][axes_[0]])
        for (p0, r0), (p1, r1) in zip(pts, pts[1:]):
            if (r0 - 1.0) * (r1 - 1.0) < 0:
                x0, x1 = p0[axes_[0]], p1[axes_[0]]
                crossings.append(x0 + (1.0 - r0) * (x1 - x0) / (r1 - r0))
        if crossings:
            lines += [f"ATTC/DFCS crosses 1 at {axes_[0]} = " + ", ".join(f"{x:.5g}" for x in crossings)
                      + " (linear between grid points)", ""]
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    if len(axes_) >= 2:
        kx, ky = axes_[0], axes_[1]
        xs = sorted({p[kx] for p, _ in points})
        ys = sorted({p[ky] for p, _ in points})
        Z = np.full((len(ys), len(xs)), np.nan)
        for p, r in points:
            Z[ys.index(p[ky]), xs.index(p[kx])] = r
        im = ax.pcolormesh(xs, ys, Z, shading="nearest", cmap="RdYlGn_r", vmin=0.0, vmax=2.0)
        fig.colorbar(im, ax=ax, label="ATTC / DFCS RMS error")
        if np.nanmin(Z) < 1.0 < np.nanmax(Z):
            ax.contour(xs, ys, Z, levels=[1.0], colors="k", linewidths=1.5)
        for p, r in points:
            ax.annotate(f"{r:.2f}", (p[kx], p[ky]), ha="center", va="center", fontsize=8)
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
    else:
        kx = axes_[0]
        pts = sorted(points, key=lambda x: x[0][kx])
        ax.plot([p[kx] for p, _ in pts], [r for _, r in pts], "o-")
        ax.axhline(1.0, color="k", ls=":")
        for x in crossings:
            ax.axvline(x, color="r", lw=0.8)
            ax.annotate(f"{x:.4g}", (x, 1.0), textcoords="offset points", xytext=(4, 6), fontsize=8, color="r")
        ax.set_xlabel(kx)
        ax.set_ylabel("ATTC / DFCS RMS error")
        ax.grid(alpha=0.3)
    ax.set_title("Drift from the design model, both designs kept: ATTC / DFCS (1 = the line where DFCS catches up)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "report_drift.png", dpi=110)
    plt.close(fig)
    return {"points": [{**p, "attc_over_dfcs": r} for p, r in points], "attc_better": len(points) - len(worse),
            "grid_points": len(points), "crossings": crossings}


def _robustness_report(rows, out, lines):
    """Spread of coupling and tracking over the Monte-Carlo samples per system; per sample, how the
    first system's coupling compares with the second's (ADC vs TVC); what drives the coupling."""
    import numpy as np
    plt = _plt()
    systems = sorted({r["system"] for r in rows})
    keys = ["coupling_rot_trans_db", "coupling_worst_db", "coupling_median_db", "lin_coupling_rot_trans_db",
            "rms_x", "rms_y", "rms_z", "rms_rx", "rms_ry", "rms_rz", "bandwidth_min_trans_hz", "diagonal_dev_max_db"]
    nominal = {r["system"]: r for r in rows if json.loads(r["params"]).get("sample") == "nominal"}
    samples = [r for r in rows if json.loads(r["params"]).get("sample") != "nominal"]
    summary = {}
    for s in systems:
        sel = [r for r in samples if r["system"] == s]
        summary[s] = {"samples": len(sel)}
        lines += [f"## {s}: {len(sel)} samples", "", "| metric | nominal | median | min | max |", "|---|---|---|---|---|"]
        for k in keys:
            v = [x for r in sel if (x := _num(r, k)) is not None]
            nv = _num(nominal[s], k) if s in nominal else None
            if not v:
                continue
            summary[s][k] = {"nominal": nv, "median": float(np.median(v)), "min": min(v), "max": max(v)}
            lines.append(f"| {k} | {'-' if nv is None else f'{nv:.4g}'} | {np.median(v):.4g} | {min(v):.4g} | "
                         f"{max(v):.4g} |")
        lines.append("")
    # per sample: the first system against each other one, on the 30 off-diagonal terms
    by_sample = {}
    for r in rows:
        by_sample.setdefault(json.dumps(json.loads(r["params"]), sort_keys=True), {})[r["system"]] = r
    a, others = systems[0], systems[1:]
    for b in others:
        lower, med_impr = [], []
        for pair in by_sample.values():
            if a in pair and b in pair:
                ca, cb = (np.array(json.loads(pair[x]["coupling_db"]), dtype=float) for x in (a, b))
                off = ~np.eye(6, dtype=bool)
                d = (cb - ca)[off]
                lower.append(float(np.mean(d > 0)))
                med_impr.append(float(np.median(d)))
        if lower:
            summary[f"{a}_vs_{b}"] = {"pairs": len(lower), "lower_fraction_median": float(np.median(lower)),
                                      "lower_fraction_min": min(lower), "improvement_median_db": float(np.median(med_impr)),
                                      "improvement_min_db": min(med_impr)}
            lines += [f"{a} below {b}, per sample on the 30 off-diagonal terms: median fraction "
                      f"{np.median(lower):.2f} (worst sample {min(lower):.2f}); median improvement "
                      f"{np.median(med_impr):.1f} dB (worst sample {min(med_impr):.1f} dB), {len(lower)} samples.", ""]
    # what drives the rotation-from-translation coupling: the drawn parameters by rank correlation
    from scipy.stats import spearmanr
    drawn = sorted({k for r in samples for k in json.loads(r["params"]) if k != "sample"})
    drivers = {}
    for s in systems:
        sel = [r for r in samples if r["system"] == s]
        y = [_num(r, "coupling_rot_trans_db") for r in sel]
        for k in drawn:
            x = [json.loads(r["params"]).get(k) for r in sel]
            if len(set(x)) > 2 and None not in y:
                drivers.setdefault(k, {})[s] = float(spearmanr(x, y).statistic)
    top = sorted(drivers, key=lambda k: -max(abs(v) for v in drivers[k].values()))[:4]
    summary["drivers_spearman"] = {k: drivers[k] for k in top}
    fig, ax = plt.subplots(2, 4, figsize=(18, 8))
    for k, a_ in zip(("coupling_rot_trans_db", "coupling_worst_db", "lin_coupling_rot_trans_db", "coupling_median_db"),
                     ax[0]):
        data = [[x for r in samples if r["system"] == s if (x := _num(r, k)) is not None] for s in systems]
        a_.boxplot(data)
        a_.set_xticks(range(1, len(systems) + 1), systems)
        for i, s in enumerate(systems):
            if s in nominal and _num(nominal[s], k) is not None:
                a_.plot(i + 1, _num(nominal[s], k), "r*", ms=12, label="nominal" if i == 0 else None)
        a_.axhline(-20, color="k", ls=":", lw=0.8)
        a_.set_title(k.replace("_", " ") + " [dB]", fontsize=9)
        a_.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    for k, a_ in zip(top, ax[1]):
        for s in systems:
            sel = [r for r in samples if r["system"] == s]
            a_.plot([json.loads(r["params"])[k] for r in sel], [_num(r, "coupling_rot_trans_db") for r in sel], "o",
                    label=f"{s} (rho {drivers[k].get(s, float('nan')):+.2f})")
        a_.set_xlabel(k)
        a_.set_ylabel("rotation-from-translation coupling [dB]")
        a_.legend(fontsize=8)
        a_.grid(alpha=0.3)
    for a_ in ax[1][len(top):]:
        a_.axis("off")
    fig.suptitle("Model errors, designs kept nominal: coupling over the Monte-Carlo samples (box), nominal "
                 "(star), and the parameters it follows most (Spearman rho)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "report_robustness.png", dpi=100)
    plt.close(fig)
    if top:
        lines += ["Parameters the rotation-from-translation coupling follows most (Spearman rank correlation): "
                  + "; ".join(f"{k}: " + ", ".join(f"{s} {v:+.2f}" for s, v in drivers[k].items()) for k in top), ""]
    return summary
