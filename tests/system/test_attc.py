"""ATTC through its FMUs: identification, eq. (21) against the co-simulated FRF, and the compare CLI."""
import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import cli_main
from conftest import PKG_RECORDS, once_per_run
from shakefmu.studies import uniaxial as compare
from shakefmu.cosim.ssp import read_ssd
from shakefmu.studies.identify import analytic_frfs, identify



@pytest.fixture(scope="module")
def identified(tmp_path_factory, specs):
    return once_per_run(tmp_path_factory, "identified_60s", lambda _: identify(specs / "uniaxial_identify.ssd",
                                                                              duration=60.0))


@pytest.mark.slow
def test_identification_recovers_nakata_eqs_12_13(identified, specs):
    m = identified.model
    hx, ha = analytic_frfs(read_ssd(specs / "uniaxial_identify.ssd"))
    f = np.linspace(0.5, 25.0, 50)
    mx, ma = m.frf(f)
    hold = np.exp(-1j * np.pi * f * m.dt)     # the sampled loop sees the command hold: half a period
    for fit, true in ((mx, hx(f) * hold), (ma, ha(f) * hold)):
        assert np.max(np.abs(20 * np.log10(np.abs(fit / true)))) < 0.3
        assert np.max(np.abs(np.degrees(np.angle(fit / true)))) < 3.0
    # sensor noise measured at rest = the platform's noise parameters (2 um, 0.01 m/s2)
    assert m.noise_xa == pytest.approx(2e-6, rel=0.1)
    assert m.noise_at == pytest.approx(0.01, rel=0.1)
    # the oil column is found where the physics puts it, though the band stops at 30 Hz
    poles = np.roots(m.at_den)
    f_oil = min(abs(p) / (2 * np.pi) for p in poles if p.imag > 0 and abs(p) / (2 * np.pi) > 20)
    assert f_oil == pytest.approx(39.78, rel=0.02)
    assert np.min(identified.coh_xa[(identified.f > 0.5) & (identified.f < 25)]) > 0.95


@pytest.mark.slow
def test_eq21_matches_the_co_simulated_closed_loop(specs):
    spec = specs / "uniaxial_attc.ssd"
    f, H, coh = compare.closed_loop_frf(spec, duration=60.0, band=(0.5, 50.0), rms=0.5, segment=4.0)
    th = compare.theory_frf(read_ssd(spec), f)
    sel = (f >= 1.0) & (f <= 30.0)
    assert np.min(coh[sel]) > 0.99
    r = H[sel] / th[sel]
    assert np.max(np.abs(20 * np.log10(np.abs(r)))) < 0.5
    assert np.max(np.abs(np.degrees(np.angle(r)))) < 3.0
    # and ATTC's closed loop is near unity in the band: the feed-forward does the tracking
    assert np.max(np.abs(20 * np.log10(np.abs(H[sel])))) < 0.5


@pytest.mark.slow
def test_compare_cli_scores_both_controllers(tmp_path, specs):
    out = tmp_path / "cmp.json"
    rec = PKG_RECORDS / "lomaprieta_1989_RSN753_CLS000.AT2"
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "compare", "--records", str(rec), "--stop-time", "20",
                        "--json", str(out), "--out", str(tmp_path / "cmp"), "--no-frf", "--specs", str(specs), "-q"],
                       capture_output=True, text=True)
    if r.returncode < 0 and out.is_file():
        pytest.xfail(f"known pythonfmu teardown crash at process exit (signal {-r.returncode})")
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(out.read_text())
    runs = {x["controller"]: x for x in doc["runs"]}
    assert set(runs) == {"ATTC", "DFCS"}
    for x in runs.values():
        assert x["record"] == rec.stem
        for k in ("rms_time_g", "rms_freq_g2hz", "nrms_pct", "peak_err_g"):
            assert np.isfinite(x[k]) and x[k] > 0
    assert runs["ATTC"]["rms_time_g"] < runs["DFCS"]["rms_time_g"]
    assert (tmp_path / "cmp" / f"{rec.stem}.png").is_file()
    assert "ATTC better on 1/1" in r.stdout


def test_identify_refuses_a_system_without_the_weak_loop(tmp_path, specs):
    r = cli_main(["identify", specs / "uniaxial_attc.ssd", "--duration", "5", "--out", tmp_path], tmp_path)
    assert r.returncode == 2
    assert "needs a DFCS component" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_identification_in_process_is_the_fmi_run(specs):
    """The identification runs shakefmu's FMUs in-process: bit for bit what the FMI run records."""
    spec = specs / "uniaxial_identify_payload.ssd"
    fmi, here = (identify(spec, duration=4.0, in_process=p) for p in (False, True))
    for k in ("u", "xa_m", "at_m"):
        assert np.array_equal(fmi.data[k], here.data[k]), k
    assert np.max(np.abs(here.data["xa_m"])) > 1e-4  # the table moved
    assert np.array_equal(fmi.H_xa, here.H_xa) and fmi.model.td == here.model.td
    # a member of the result family: strict JSON, and Fig. 4 on the axes given
    from matplotlib.figure import Figure
    doc = json.loads(json.dumps(here.to_json(), allow_nan=False))
    assert doc["model"]["xa_num"] == list(here.model.xa_num) and doc["fs_hz"] == here.data["fs"]
    assert len(doc["xa_db"]) == len(doc["freq_hz"]) == here.f.size
    grid = Figure().subplots(3, 2)
    assert here.plot(ax=grid) is grid[0, 0].figure and grid[0, 0].get_lines()


@pytest.mark.slow
def test_the_shipped_identification_is_the_compensated_small_signal_table(identified, specs):
    """The shipped procedure (the load-pressure compensation in the identifying loop, led as ATTC
    leads it, the responses from the command before it, the delay the command's hold) recovers the
    small-signal table: Nakata eqs. 12-13 behind the hold, within 0.3 % and 1 deg at 1-20 Hz from 60 s
    (measured: 0.05 % / 0.8 deg for u -> xa, 0.23 % / 0.09 deg for u -> at)."""
    m = identified.model
    assert m.meta["compensated"] == "led" and m.meta["delay"] == "given"
    assert m.td == pytest.approx(0.5 * m.dt, abs=1e-9)
    hx, ha = analytic_frfs(read_ssd(specs / "uniaxial_identify.ssd"))
    f = np.linspace(1.0, 20.0, 39)
    hold = np.exp(-1j * np.pi * f * m.dt)
    for fit, true in zip(m.frf(f), (hx(f) * hold, ha(f) * hold)):
        r = fit / true
        assert np.max(np.abs(np.abs(r) - 1)) < 3e-3 and np.max(np.abs(np.degrees(np.angle(r)))) < 1.0


def test_the_compensated_identification_needs_the_load_pressure(tmp_path, specs):
    text = (specs / "uniaxial_identify.ssd").read_text()
    line = '<ssd:Connection startElement="actuator" startConnector="pL" endElement="ctrl" endConnector="pL"/>'
    assert line in text
    bad = tmp_path / "uniaxial_identify.ssd"
    bad.write_text(text.replace(line, ""))
    (tmp_path / "uniaxial_identify.ssv").write_text((specs / "uniaxial_identify.ssv").read_text())
    r = cli_main(["identify", bad, "--duration", "5", "--out", tmp_path], tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "needs the actuator's pL connected to ctrl.pL" in r.stderr
    assert "--compensate none" in r.stderr
