"""A batch of runs stops at an interrupted one (Ctrl-C, SIGTERM) and drops the jobs not yet started,
where a failed run is one result among the others; the interruption crosses process boundaries
with what it says."""
import pickle
import time
from pathlib import Path

import pytest

from shakefmu.cosim.batch import map_jobs
from shakefmu.errors import Interrupted, SimulationError


def _job(args):
    i, folder, stop = args
    Path(folder, str(i)).write_text("ran")
    if i == 0:
        raise stop
    time.sleep(0.5)
    return i


def test_an_interruption_crosses_processes_with_its_attributes():
    e = pickle.loads(pickle.dumps(Interrupted("interrupted by SIGTERM at t=1 s", "ctrl", 1.0, sigterm=True)))
    assert isinstance(e, SimulationError) and e.sigterm and e.component == "ctrl" and e.time == 1.0
    assert str(e) == "interrupted by SIGTERM at t=1 s"


@pytest.mark.parametrize("workers", [1, 2])
def test_an_interrupted_job_stops_the_batch(tmp_path, workers):
    jobs = [(i, str(tmp_path), Interrupted("interrupted by the user")) for i in range(12)]
    with pytest.raises(Interrupted):
        list(map_jobs(_job, jobs, workers=workers, progress=False))
    ran = len(list(tmp_path.iterdir()))
    # what was running, or queued for a worker (the pool keeps workers + 1 in its queue), not the rest
    assert 1 <= ran <= 2 + 2 * workers, ran
