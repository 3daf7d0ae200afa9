"""``shakefmu sweep``: a campaign of co-simulations on dask.distributed.

A campaign (YAML) names uniaxial systems, records and parameter variations::

    name: table1
    systems: [uniaxial_attc, uniaxial_dfcs]   # names in system_specs/, or .ssd paths (relative to the file)
    records: all                               # every shipped record, or a list of names or .AT2 paths
    stop_time: 20                              # [s]; default: each record's length
    params: {platform.seed: 1}                 # the same overrides for every run
    grid: {platform.mt: [260, 400]}            # every combination of these values
    montecarlo:                                # and/or random draws, reproducible from the seed
      samples: 20
      seed: 1
      uniform: {actuator.beta: [0.56e9, 0.84e9]}

Every (system, record, variation) is one task with a stable id. Tasks run on a dask cluster: a
LocalCluster of ``workers`` processes by default, or an existing scheduler. Each task loads its
own FMUs in its worker process and returns the Table-1 tracking metrics of :func:`compare.run_metrics`.
Rows are appended to ``<out>/results.csv`` as tasks finish. A task that fails becomes a row with
its cause and does not stop the others. A second run of the same campaign skips the tasks that
already succeeded.
"""
import csv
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

METRICS = ("rms_time_g", "rms_freq_g2hz", "nrms_pct", "peak_err_g", "nrms_raw_pct", "pga_ref_g", "peak_xa_m",
           "peak_u_V", "duration_s", "wall_s")
COLUMNS = ("id", "system", "record", "params", "status", "error") + METRICS
KEYS = {"name", "systems", "records", "stop_time", "params", "grid", "montecarlo"}


@dataclass
class Task:
    """One co-simulation of a campaign."""

    id: str
    system: str      # .ssd path
    record: str      # .AT2 path
    params: dict = field(default_factory=dict)
    stop_time: float = None

    @property
    def label(self):
        return f"{Path(self.system).stem} / {Path(self.record).stem}"


@dataclass
class Campaign:
    name: str
    path: Path
    tasks: list


def _number(where, v):
    # PyYAML reads 0.56e9 (no sign in the exponent) as a string: take it as the number it means
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SpecError(f"{where}: {v!r} is not a finite number")
    return float(v)


def _param_name(where, name):
    if not isinstance(name, str) or name.count(".") < 1 or not all(name.split(".", 1)):
        raise SpecError(f"{where}: parameter {name!r} must be named component.variable")
    return name


def load_campaign(path, specs_dir=None):
    """Read a campaign file into its tasks.

    Raises
    ------
    SpecError
        Naming the file and the key for malformed YAML, unknown keys, bad values, missing systems or
        records.
    """
    import yaml
    from .compare import default_records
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
    variations = [dict(fixed)]
    grid = doc.get("grid") or {}
    if not isinstance(grid, dict):
        raise SpecError(f"{path}: 'grid' must map component.variable to a list of values")
    if grid:
        names = [_param_name(f"{path}: grid", k) for k in grid]
        for k in names:
            if not isinstance(grid[k], list) or not grid[k]:
                raise SpecError(f"{path}: grid: {k} needs a non-empty list of values")
        variations = [{**fixed, **dict(zip(names, combo))} for combo in itertools.product(*(grid[k] for k in names))]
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
        rng = np.random.default_rng(int(mc.get("seed", 0)))
        bounds = {k: tuple(_number(f"{path}: montecarlo {k}", x) for x in uni[k]) for k in sorted(uni)}
        draws = [{k: float(rng.uniform(*bounds[k])) for k in bounds} for _ in range(mc["samples"])]
        variations = [{**v, **d, "sample": i} for v in variations for i, d in enumerate(draws)]
    tasks = []
    for spec in specs:
        for rec in records:
            for v in variations:
                params = {k: v[k] for k in sorted(v)}
                key = json.dumps([spec.stem, rec.name, params, stop], sort_keys=True, default=str)
                tasks.append(Task(hashlib.sha1(key.encode()).hexdigest()[:12], str(spec), str(rec), params, stop))
    return Campaign(str(doc.get("name") or path.stem), path, tasks)


def run_task(task):
    """Run one task (in a dask worker): a row of the results table, failed or not."""
    from .compare import run_metrics
    row = {"id": task.id, "system": Path(task.system).stem, "record": Path(task.record).stem,
           "params": json.dumps(task.params, sort_keys=True), "status": "ok", "error": ""}
    params = [f"{k}={v}" for k, v in task.params.items() if k != "sample"]
    try:
        m, _ = run_metrics(task.system, task.record, params, task.stop_time)
        row.update({k: m[k] for k in METRICS})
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
    from dask.distributed import Client, LocalCluster, as_completed
    from .cosim.ssp import read_ssd
    from .fmi.build import ensure_system_built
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
        ensure_system_built(read_ssd(spec))  # before the workers load them
    # rows of this campaign that are still valid: the successful ones (failed ones run again)
    keep = [done[i] for i in (t.id for t in campaign.tasks) if i in ok_before]
    with open(results, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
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
                           "params": json.dumps(task.params, sort_keys=True), "status": "failed",
                           "error": f"{type(e).__name__}: {e}"}
                with open(results, "a", newline="") as f:
                    csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore").writerow(row)
                if row["status"] != "ok":
                    failed += 1
                    say(f"[{k}/{len(pending)}] {task.label}: FAILED: {row['error']}")
                else:
                    say(f"[{k}/{len(pending)}] {task.label}: NRMS {row['nrms_pct']:.2f} %, "
                        f"{row['wall_s']:.1f} s")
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


def report(results, out_dir):
    """Per system: the median of each metric over the successful rows (report.json), and a plot of
    the time-domain RMS error per record (report.png)."""
    rows = [r for r in _done(Path(results)).values() if r["status"] == "ok"]
    if not rows:
        return None
    import numpy as np
    systems = sorted({r["system"] for r in rows})
    med = {s: {m: float(np.median([float(r[m]) for r in rows if r["system"] == s])) for m in METRICS}
           for s in systems}
    out = Path(out_dir)
    (out / "report.json").write_text(json.dumps({"median": med, "rows": len(rows)}, indent=2) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    records = sorted({r["record"] for r in rows})
    fig, ax = plt.subplots(figsize=(min(16.0, max(6.0, 0.5 * len(records) + 2.0)), 4.5))
    width = 0.8 / len(systems)
    for j, s in enumerate(systems):
        vals = [np.median([float(r["rms_time_g"]) for r in rows if r["system"] == s and r["record"] == rec] or
                          [np.nan]) for rec in records]
        ax.bar(np.arange(len(records)) + j * width, vals, width, label=s)
    ax.set_xticks(np.arange(len(records)) + 0.4 - width / 2, records, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("RMS tracking error [g]")
    ax.set_title(f"{Path(results).parent.name}: median over the variations of each record")
    ax.legend(fontsize=8, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(out / "report.png", dpi=120)
    plt.close(fig)
    return med
