"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

# One BLAS thread per process, set before numpy loads (no plugin loads it earlier) and inherited by
# the CLI runs: the suite runs a process per core, and OpenBLAS's own threads on the fits' small
# matrices only contend with them (test_fit alone: 23 s of CPU with one thread, 66 s with two)
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

ROOT = Path(__file__).resolve().parents[1]


def once_per_run(tmp_path_factory, key, compute):
    """``compute(folder)`` once per test run, whichever worker process asks first; the others wait
    for it and get its (pickled) result. A module fixture that several workers need would otherwise
    run in each (pytest-xdist's own recipe; a lock file, so Linux and macOS).

    Parameters
    ----------
    tmp_path_factory : pytest.TempPathFactory
    key : str
        Names the result and its folder.
    compute : callable
        Of a folder every worker can read; returns a picklable value.
    """
    import fcntl
    import pickle
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the run's folder, shared by its workers
    done = root / f"{key}.pickle"
    with open(root / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if done.is_file():
            return pickle.loads(done.read_bytes())
        folder = root / key
        folder.mkdir(exist_ok=True)
        value = compute(folder)
        done.write_bytes(pickle.dumps(value))
        return value
SHARED_RECORDS = ROOT.parent / "shared" / "data" / "ground_motions"
PKG_RECORDS = ROOT / "src" / "shakefmu" / "data" / "records"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """Built with the CLI in its own process, as a user would (keeps pythonfmu's build imports out)."""
    d = tmp_path_factory.mktemp("fmus")
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "build", "--out", str(d)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    return d


@pytest.fixture(scope="session")
def specs(tmp_path_factory, fmu_dir):
    """The shipped system specs copied into a temporary folder, their FMUs the session's: tests run
    the shipped systems without building into the checkout."""
    d = tmp_path_factory.mktemp("specs")
    for f in sorted((ROOT / "system_specs").glob("*.ss[dv]")):
        text = f.read_text()
        (d / f.name).write_text(text.replace("../fmus/", f"{fmu_dir}/") if f.suffix == ".ssd" else text)
    return d


def exited_by_signal_after_finishing(r, done):
    """pythonfmu 0.7 sometimes corrupts the heap while the host process tears down (after every
    FMI call returned and the results are written). Report that as a known failure (xfail, shown
    in the summary), never as a pass; anything else fails."""
    if r.returncode < 0 and done:
        pytest.xfail(f"known pythonfmu teardown crash at process exit (signal {-r.returncode}): "
                     f"{r.stderr.strip()[-120:]}")


@pytest.fixture(scope="session")
def records():
    """Every record of the shared collection if present, else the shipped ones."""
    d = SHARED_RECORDS if SHARED_RECORDS.is_dir() else PKG_RECORDS
    files = sorted(d.glob("*.AT2"))
    assert files, f"no AT2 records in {d}"
    return files
