"""Batches of co-simulations: in worker processes (each loads its own FMUs) or in this one."""
from concurrent.futures import ProcessPoolExecutor


def map_jobs(fn, jobs, workers=1, progress=True, unit="run", desc=None):
    """Yield ``fn(job)`` for every job, in order, with a progress bar over the jobs.

    Parameters
    ----------
    fn : callable
        Picklable, of one job.
    jobs : list
        Picklable job descriptions.
    workers : int
        Processes (1: run here, in order).
    progress : bool
        Show a bar (tqdm, if installed and the output is a terminal).
    unit, desc : str
        The bar's unit and label.

    Yields
    ------
    object
        ``fn(job)``, in the order of ``jobs``.
    """
    bar = None
    if progress:
        try:
            from tqdm import tqdm
            bar = tqdm(total=len(jobs), unit=unit, desc=desc, disable=None)
        except ImportError:
            bar = None
    try:
        if workers > 1 and len(jobs) > 1:
            with ProcessPoolExecutor(max_workers=int(workers)) as ex:
                for r in ex.map(fn, jobs):
                    if bar is not None:
                        bar.update(1)
                    yield r
        else:
            for j in jobs:
                r = fn(j)
                if bar is not None:
                    bar.update(1)
                yield r
    finally:
        if bar is not None:
            bar.close()
