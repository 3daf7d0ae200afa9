"""ADC vs TVC on three-component earthquakes on the 6-DOF table: time-domain tracking error per DOF.

Each shipped record pair (two horizontal components of one station) drives X and Y; Z is the
systems' stand-in, ``vertical_ratio`` x the X component (no vertical records are shipped). The
rotations have a zero reference, so their error is the parasitic rotation the translations cause --
the coupling seen in an earthquake test.
"""
import json
import logging
from pathlib import Path

import numpy as np

from ..catalogue import MOTION, PLATFORM
from ..cosim.execution import SIXDOF_SCORE_EVERY
from ..errors import ConfigurationError, Interrupted, ShakefmuError
from .sixdof_frf import DOFS, LABELS, static_preload
from ..metrics.tracking import sixdof_tracking
from ..cosim.batch import map_jobs
from ..signals.at2 import shipped_records, station_key, station_mate

log = logging.getLogger(__name__)

CONTROLLERS = ("ADC", "TVC")


def _groups(paths):
    groups = {}
    for p in sorted(paths):
        groups.setdefault(station_key(p), []).append(Path(p))
    return groups


def shipped_pairs():
    """[(x, y or None)] of the shipped records, grouped by event and station (first sorted file -> X)."""
    groups = _groups(shipped_records())
    if not groups:
        raise ConfigurationError("no records are shipped with this install")
    return [(g[0], g[1] if len(g) > 1 else None) for g in groups.values()]


def pair_for(record):
    """(x, y or None): ``record`` plays X, the other horizontal component of its station (the file in
    the same folder with the same event_year_RSN prefix) plays Y."""
    return Path(record), station_mate(record)


def run_metrics(spec, x, y=None, params=(), stop_time=None):
    """One three-component earthquake on a 6-DOF system: RMS error per DOF [g | rad/s2], NRMS of the
    translations [%], peak actuator travel [m], run length and wall time [s].

    Parameters
    ----------
    spec : .ssd path; x, y : AT2 records for X and Y (Z: the system's vertical_ratio x X)
    params : further "comp.name=value" overrides (a perturbed plant starts at its static preload,
        :func:`shakefmu.studies.sixdof_frf.static_preload`); stop_time : [s] (default: the system's)
    """
    from ..cosim.execution import run_system
    from ..cosim.ssp import read_ssd
    if params:
        params = list(params) + static_preload(read_ssd(spec), params)
    cols = [f"{MOTION}.a_ref_{d}" for d in DOFS] + [f"{PLATFORM}.a_{d}" for d in DOFS] + [f"{PLATFORM}.xa[{i + 1}]"
                                                                                   for i in range(8)]
    params = [f"ref.record_x={x}", f"ref.record_y={y or ''}", "ref.signal=0", *params]
    res = run_system(spec, stop_time=stop_time, params=params, progress=False, csv=False, columns=cols,
                     record_every=SIXDOF_SCORE_EVERY, build=False, in_process=True)  # bit-identical to FMI
    r = res.recorder
    out = {"duration_s": float(r.time[-1]), "wall_s": res.info.wall_s}
    out.update(sixdof_tracking(r.time, [r[f"{MOTION}.a_ref_{d}"] for d in DOFS], [r[f"{PLATFORM}.a_{d}"] for d in DOFS], DOFS))
    out["peak_xa_m"] = float(max(np.max(np.abs(r[f"{PLATFORM}.xa[{i + 1}]"])) for i in range(8)))
    return out


def _run_one(job):
    spec, controller, x, y, stop_time = job
    name = Path(x).stem + (f"+{Path(y).stem.split('_')[-1]}" if y else "")
    try:
        return {"record": name, "controller": controller, **run_metrics(spec, x, y, (), stop_time)}
    except Interrupted:  # Ctrl-C or SIGTERM stops the batch; a failed run is one result of it
        raise
    except ShakefmuError as e:
        return {"record": name, "controller": controller, "error": str(e)}


def compare(pairs, specs, stop_time=None, jobs=1, progress=True):
    """Run every record pair under each system of ``specs`` ({controller: .ssd}); return the runs."""
    from ..cosim.ssp import read_ssd
    from ..fmi.build import ensure_system_built
    for sp in specs.values():
        ensure_system_built(read_ssd(sp))
    jobs_ = [(str(sp), c, str(x), str(y) if y else None, stop_time) for x, y in pairs for c, sp in specs.items()]
    runs = []
    for r in map_jobs(_run_one, jobs_, jobs, progress):
        runs.append(r)
        if "error" in r:
            log.error("%s / %s failed: %s", r["record"], r["controller"], r["error"])
    return runs


def summary(runs):
    """Per DOF, the median over records of the ADC/TVC RMS error ratio, and the failures."""
    by = {}
    for r in runs:
        if "error" not in r:
            by.setdefault(r["record"], {})[r["controller"]] = r
    s = {"records": len(by), "failed": [f"{r['record']}/{r['controller']}: {r['error']}" for r in runs if "error" in r]}
    for d in DOFS:
        ratios = [p["ADC"][f"rms_{d}"] / p["TVC"][f"rms_{d}"] for p in by.values()
                  if "ADC" in p and "TVC" in p and p["TVC"][f"rms_{d}"] > 0]
        s[f"adc_over_tvc_{d}_median"] = float(np.median(ratios)) if ratios else None
        s[f"adc_better_{d}"] = int(sum(x < 1 for x in ratios))
    return s


def table(runs):
    lines = [f"{'record':<44} {'ctrl':<4} " + " ".join(f"{lab:>8}" for lab in LABELS) + "   peak xa",
             f"{'':<44} {'':<4} " + " ".join(f"{u:>8}" for u in ("[g]",) * 3 + ("[rad/s2]",) * 3)]
    for r in sorted((r for r in runs if "error" not in r), key=lambda r: (r["record"], r["controller"])):
        lines.append(f"{r['record']:<44} {r['controller']:<4} " + " ".join(f"{r[f'rms_{d}']:8.5f}" for d in DOFS)
                     + f"   {1e3 * r['peak_xa_m']:.1f} mm")
    return "\n".join(lines)


def plot(path, runs):
    """RMS error per DOF, ADC vs TVC, one group per record."""
    from ..plotting import subplots
    by = {}
    for r in runs:
        if "error" not in r:
            by.setdefault(r["record"], {})[r["controller"]] = r
    recs = sorted(p for p in by if all(c in by[p] for c in CONTROLLERS))
    if not recs:
        return None
    fig, ax = subplots(2, 3, figsize=(15, 7), sharex=True)
    x = np.arange(len(recs))
    for k, (a, d) in enumerate(zip(ax.flat, DOFS)):
        for off, c in ((-0.2, "ADC"), (0.2, "TVC")):
            a.bar(x + off, [by[p][c][f"rms_{d}"] for p in recs], 0.4, label=c)
        a.set_title(f"{LABELS[k]}: RMS error [{'g' if k < 3 else 'rad/s2'}]", fontsize=9)
        a.set_yscale("log")
        a.grid(axis="y", alpha=0.3)
    for a in ax[1]:
        a.set_xticks(x)
        a.set_xticklabels([p[:28] for p in recs], rotation=70, ha="right", fontsize=7)
    ax[0, 0].legend()
    fig.suptitle("6-DOF table, three-component earthquakes: tracking error per DOF (rotations: parasitic motion)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def write_json(path, runs):
    Path(path).write_text(json.dumps({"runs": runs, "summary": summary(runs)}, indent=1) + "\n")
    return path


__all__ = ["shipped_pairs", "pair_for", "run_metrics", "compare", "summary", "table", "plot", "write_json"]
