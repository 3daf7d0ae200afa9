"""Running a campaign's pending tasks on dask.distributed (a LocalCluster, or a scheduler to scale
out), rows appended to the results table as they finish."""
import csv
import json
import logging
import time
from pathlib import Path

from ..catalogue import CTRL
from ..errors import ConfigurationError, ShakefmuError
from .report import report
from .spec import read_results
from .tasks import headline, run_task

log = logging.getLogger(__name__)


def _cost(task):
    """A task's expected run time, for the order of submission: its simulated seconds, times about
    what a simulated second of a 6-DOF run costs over a uniaxial one (an integer priority)."""
    from ..signals.at2 import read_at2
    try:
        length = read_at2(task.record).duration
    except (ShakefmuError, OSError):  # an unreadable record fails in its task, where it is reported
        return 0
    if task.stop_time is not None:
        length = min(length, float(task.stop_time))
    return int(round(length * (8.0 if task.kind == "sixdof" else 1.0)))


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
    from ..cosim.ssp import read_ssd
    from ..fmi.build import ensure_built, ensure_system_built
    say = progress or (lambda s: log.info("%s", s))
    if scheduler is None and int(workers) < 1:
        raise ConfigurationError(f"sweep: workers must be >= 1, got {workers}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = out / "results.csv"
    done = read_results(results)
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
            fmu_dir = system.component(CTRL).path.parent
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
            # any free port for the dashboard: never clash with another. The workers' own logs are
            # silenced below CRITICAL: a worker whose heartbeat meets the scheduler already closing
            # logs a traceback at shutdown (dask/distributed's known shutdown race); a task's failure
            # reaches the campaign through its future, with its cause
            cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.CRITICAL)
            client = Client(cluster)
        try:
            # the longest runs first: a long record started last would leave the other workers idle
            # while it finishes (dask runs higher priorities first)
            futures = [client.submit(run_task, t, key=f"shakefmu-{t.id}", pure=False, priority=_cost(t))
                       for t in pending]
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
                    say(f"[{k}/{len(pending)}] {task.label}: {headline(row)}, {row['wall_s']:.1f} s")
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
