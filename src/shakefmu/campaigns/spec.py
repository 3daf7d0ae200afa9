"""The campaign format: a YAML file read into its tasks (:func:`load_campaign`), the columns of
its rows, and the results table they are kept in (:func:`read_results`)."""
import csv
import fnmatch
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..catalogue import CTRL
from ..cosim.ssp import parameter_from_text, parameter_from_value
from ..errors import SpecError
from ..models.sixdof import DOFS


#: Table-1 metrics of a uniaxial run
UNIAXIAL = ("rms_time_g", "rms_freq_g2hz", "nrms_pct", "peak_err_g", "nrms_raw_pct", "pga_ref_g", "peak_xa_m",
            "peak_u_V")


#: the specimen study's own columns
SPECIMEN = ("specimen_mass_kg", "specimen_freq_hz", "reidentified", "ident_xa_fit_db", "ident_delay_ms")




#: per-DOF tracking of a 6-DOF run [g | rad/s2, %]
SIXDOF = tuple(f"rms_{d}" for d in DOFS) + tuple(f"nrms_{d}_pct" for d in DOFS[:3]) + ("peak_xa_m",)


#: coupling and bandwidth from the FRF matrix, measured and (lin_) of the linear model [dB, Hz]
FRF = ("coupling_worst_db", "coupling_median_db", "coupling_rot_trans_db", "terms_above_m20db",
       "bandwidth_min_trans_hz", "diagonal_dev_max_db", "lin_coupling_worst_db", "lin_coupling_median_db",
       "lin_coupling_rot_trans_db", "lin_terms_above_m20db", "lin_diagonal_dev_max_db", "coupling_db",
       "lin_coupling_db")


BASE = ("id", "system", "record", "params", "status", "error")


KEYS = {"name", "systems", "records", "stop_time", "params", "grid", "montecarlo", "nominal", "frf", "specimen"}


FRF_KEYS = {"duration": 12.0, "band": [1.0, 100.0], "amplitude": 1.0, "rot_amplitude": 1.0, "segment": 2.0}


SPECIMEN_KEYS = {"mass", "freq", "zeta", "reidentify", "identify_duration"}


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
    """``{"comp.var": v}`` with patterns in the component part -> Parameters over ``components``. A
    number YAML left as text (``1e-3``) is read as ``--param`` text is."""
    out = []
    for k, v in params.items():
        comp, var = k.split(".", 1)
        for c in (c for c in components if fnmatch.fnmatchcase(c, comp)):
            out.append(parameter_from_text(f"{c}.{var}={v}", "campaign params") if isinstance(v, str)
                       else parameter_from_value(f"{c}.{var}", v, "campaign params"))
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
    from ..studies.identify import DURATION  # the shipped procedure's; imported only for a specimen study
    dur = _number(f"{path}: specimen identify_duration", sp.get("identify_duration", DURATION))
    if dur < 40:
        raise SpecError(f"{path}: specimen: identify_duration must be >= 40 s (two Welch segments plus "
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
    from ..studies.uniaxial import default_records
    from ..cosim.ssp import read_ssd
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
            ctrl = {c.name: Path(c.source).stem for c in s.components}.get(CTRL)
            if ctrl not in ("ATTC", "DFCS"):
                raise SpecError(f"{path}: specimen: {Path(sp).name} needs an ATTC or DFCS component named {CTRL}")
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


def read_results(results):
    if not results.is_file():
        return {}
    with open(results, newline="") as f:
        return {r["id"]: r for r in csv.DictReader(f)}
