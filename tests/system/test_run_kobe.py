"""The shipped ATTC system on the full Kobe 1995 record, through the CLI (in-process): limits kept, no drift."""
import json
import subprocess
import sys

import numpy as np
import pytest
from fmpy.util import read_csv

from conftest import PKG_RECORDS, exited_by_signal_after_finishing
from shakefmu.models.hydraulics import ActuatorParams
from shakefmu.models.uniaxial import UniaxialParams
from shakefmu.signals.reference import TableLimits

pytestmark = pytest.mark.slow


CHECKED = ["platform.xa", "platform.va", "platform.F_stop", "actuator.Fa", "ctrl.u", "ground.a_ref", "platform.at_m"]


def test_run_uniaxial_attc_on_kobe(tmp_path, specs):
    out = tmp_path / "kobe.csv"
    rec = PKG_RECORDS / "kobe_1995_RSN1106_KJM000.AT2"
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "run", str(specs / "uniaxial_attc.ssd"),
                        "--record", str(rec), "--out", str(out), "--json", str(tmp_path / "m.json"), "-q",
                        "--in-process",  # bit-identical to FMI (test_bad_input), twice as fast
                        # what is checked here: all columns of 150 s would be a 350 MB CSV (the run
                        # itself refuses a non-finite value in any column)
                        "--columns", *CHECKED],
                       capture_output=True, text=True, cwd=tmp_path)
    meta_file = out.with_suffix(".json")
    finished = meta_file.is_file() and json.loads(meta_file.read_text())["complete"] and (tmp_path / "m.json").is_file()
    exited_by_signal_after_finishing(r, finished)
    assert r.returncode == 0, r.stderr[-2000:]
    meta = json.loads(meta_file.read_text())
    assert meta["complete"] is True
    d = read_csv(out)
    assert d["time"][-1] >= 150.0                      # the whole record (150 s) plus rest
    assert sorted(d.dtype.names) == sorted(["time"] + CHECKED)
    for n in d.dtype.names:
        assert np.all(np.isfinite(d[n])), n
    act, plat, lim = ActuatorParams(), UniaxialParams(), TableLimits()
    assert np.max(np.abs(d["platform.xa"])) < 0.5 * plat.stroke       # never on the end stops
    assert np.max(np.abs(d["platform.F_stop"])) == 0.0
    assert np.max(np.abs(d["platform.va"])) < lim.velocity * 1.1
    assert np.max(np.abs(d["actuator.Fa"])) < act.F_max
    assert np.max(np.abs(d["ctrl.u"])) < act.u_max                   # command never saturated
    # drift-free: after 150 s the table is back at its centre (the reference ends at rest)
    assert abs(d["platform.xa"][-1]) < 1e-3
    m = json.loads((tmp_path / "m.json").read_text())
    assert 0 < m["nrms_pct"] < 5.0                                    # ATTC target on the nominal plant
