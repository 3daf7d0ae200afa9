"""Batches of co-simulations: in worker processes (each loads its own FMUs) or in this one."""
from concurrent.futures import ProcessPoolExecutor
import signal
import threading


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
    old = None
    if workers > 1 and len(jobs) > 1 and threading.current_thread() is threading.main_thread():
        # SIGTERM to this process stops the batch as Ctrl-C does (below), rather than leave the
        # workers running the jobs they have queued for a parent that is gone
        old = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        if workers > 1 and len(jobs) > 1:
            with ProcessPoolExecutor(max_workers=int(workers)) as ex:
                try:
                    for r in ex.map(fn, jobs):
                        if bar is not None:
                            bar.update(1)
                        yield r
                except BaseException:
                    # an interrupted or failed job, Ctrl-C here, or a consumer that stops: the jobs not
                    # yet started are dropped, not run by workers no one waits for
                    ex.shutdown(wait=True, cancel_futures=True)
                    raise
        else:
            for j in jobs:
                r = fn(j)
                if bar is not None:
                    bar.update(1)
                yield r
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
        if bar is not None:
            bar.close()


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt("SIGTERM")
