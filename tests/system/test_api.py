"""The Python API: a shipped system by name, from any directory, leaving no files behind, with the
same numbers as the CLI's run of the same system."""
import os
import subprocess
import sys

import numpy as np
import pytest
from fmpy.util import read_csv

import shakefmu
from conftest import ROOT

REC = "elcentro_1940_RSN6_I-ELC180"
COLS = ["ground.a_ref", "platform.at_m", "platform.xa"]


def test_simulate_a_shipped_system_by_name_matches_the_cli_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert "uniaxial_attc" in shakefmu.systems() and REC in shakefmu.records()
    r = shakefmu.simulate("uniaxial_attc", record=REC, stop_time=4.0, params={"platform.mt": 300.0}, outputs=COLS)
    assert list(os.listdir(tmp_path)) == []  # no files, no build, in the working directory
    assert r.dtype.names == ("time", *COLS) and r.size == 16001 and r.info.complete
    assert r["time"][-1] == pytest.approx(4.0) and np.max(np.abs(r["platform.at_m"])) > 0.5
    # the CLI's run of the same system, record, parameter and columns: the same numbers, bit for bit
    out = tmp_path / "cli.csv"
    p = subprocess.run([sys.executable, "-m", "shakefmu.cli", "run", "uniaxial_attc", "--record", REC, "--stop-time",
                        "4", "--param", "platform.mt=300", "--columns", *COLS, "--out", str(out), "-q"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    c = read_csv(out)
    for n in r.dtype.names:
        assert np.array_equal(c[n], r[n]), n
    # the parameter took effect
    r0 = shakefmu.simulate("uniaxial_attc", record=REC, stop_time=4.0, outputs=COLS)
    assert not np.array_equal(r0["platform.xa"], r["platform.xa"])
    # to_csv round-trips through fmpy's reader
    back = read_csv(r.to_csv(tmp_path / "api.csv"))
    assert all(np.array_equal(back[n], r[n]) for n in r.dtype.names)


def test_simulate_refuses_bad_names_with_the_shipped_ones():
    with pytest.raises(shakefmu.SpecError, match="did you mean uniaxial_attc"):
        shakefmu.simulate("uniaxial_atc")
    with pytest.raises(shakefmu.RecordError, match="did you mean elcentro_1940_RSN6_I-ELC180"):
        shakefmu.simulate("uniaxial_attc", record="elcentro_1904")


def test_the_api_example_runs_as_written(tmp_path, monkeypatch):
    """The module's example (the README shows the same call) runs and prints what it says."""
    import doctest
    monkeypatch.chdir(tmp_path)
    res = doctest.testmod(shakefmu.api, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted >= 3 and res.failed == 0
    assert 'shakefmu.simulate("uniaxial_attc", record="elcentro_1940_RSN6_I-ELC180"' in (ROOT / "README.md").read_text()


def test_an_execution_by_name_steps_the_run_simulate_gives(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = shakefmu.simulate("uniaxial_attc", record=REC, stop_time=1.0, params={"platform.mt": 300.0}, outputs=COLS)
    with shakefmu.execution("uniaxial_attc", record=REC, params={"platform.mt": 300.0}, outputs=COLS) as ex:
        ex.simulate_until(0.5)
        s = ex.save_state()
        ex.simulate_until(1.0)
        end = [ex.value(*c.split(".")) for c in COLS]
        ex.restore_state(s)
        ex.simulate_until(1.0)
        assert [ex.value(*c.split(".")) for c in COLS] == end
    assert list(os.listdir(tmp_path)) == []
    assert end == [r[c][-1] for c in COLS] and abs(end[1]) > 0
    rec = ex.recorder  # what it recorded: the run to 1 s, then again from 0.5 s
    assert rec.columns == COLS and rec.time.size == 4001 + 2000
    assert np.array_equal(rec.data[:4001], np.column_stack([r[c] for c in COLS]))
