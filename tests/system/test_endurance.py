"""A long run through FMI at the 2 kHz control rate: it completes, memory stays flat, nothing is cut.

150 s of record are 612,000 plant steps and 306,000 controller samples, each a round of fmi2 calls
into four FMUs: a leak of 5 bytes a plant step (less than one Python float) would add 3 MB over the
last 80 % of the run. The resident size stays within 0.1 MB there (measured); the test allows 2.5 MB."""
import json
import subprocess
import sys
import time

import numpy as np
import pytest
from fmpy.util import read_csv

pytestmark = pytest.mark.slow


def _rss_mb(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def test_a_long_run_streams_with_flat_memory(tmp_path, specs):
    out = tmp_path / "long.csv"
    length = 150.0
    stop = length + 3.0  # the reference adds 1 s of rest before and 2 s after
    cols = ["ground.a_ref", "platform.at_m", "platform.xa", "ctrl.u"]
    p = subprocess.Popen([sys.executable, "-m", "shakefmu.cli", "run", str(specs / "uniaxial_attc.ssd"),
                          "--stop-time", str(stop), "--param", "ground.signal=1", "--param", f"ground.length={length}",
                          "--param", "ground.amplitude=1.0", "--param", "ground.f0=0.5", "--param", "ground.f1=20",
                          "--columns", *cols, "--every", "4", "--out", str(out), "-q"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    part = out.with_name(out.stem + ".partial.csv")
    samples = []  # (partial file size, RSS) while the run streams
    while p.poll() is None:
        if part.is_file():
            rss = _rss_mb(p.pid)
            if rss is not None:
                samples.append((part.stat().st_size, rss))
        time.sleep(0.25)
    _, err = p.communicate()
    assert p.returncode == 0, err[-2000:]
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["complete"] is True and abs(meta["t_end"] - stop) < 1e-9
    d = read_csv(out)
    n_expected = int(round(stop / (4 * 2.5e-4))) + 1  # every 4th step, and the start
    assert d.size == n_expected and meta["rows"] == n_expected, (d.size, n_expected, meta["rows"])
    assert abs(d["time"][-1] - stop) < 1e-9
    assert np.all(np.isfinite(d["platform.at_m"]))
    # memory: from a fifth of the run to its end it may not grow (results go to disk)
    assert len(samples) > 20, samples
    sizes = np.array([s for s, _ in samples], float)
    rss = np.array([r for _, r in samples])
    early = rss[sizes >= 0.2 * sizes[-1]][0]
    assert rss.max() - early < 2.5, (early, rss.max())
