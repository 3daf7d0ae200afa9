"""The 6-DOF table through its FMUs and shakefmu's master: the frf and compare-6dof CLIs, the
co-simulated FRF against the linear model of shakefmu.design.sixdof, the reference's common scale
factor, and ADC's eq. 19 bound refused at initialization."""
import json

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import PKG_RECORDS, exited_by_signal_after_finishing, once_per_run
from helpers import cli_main, cli_process
from shakefmu.studies import sixdof_frf as frf
from shakefmu.cosim.ssp import read_ssd

def cli(args, cwd, timeout=900):
    """The CLI in this process (main(argv))."""
    return cli_main(list(args) + ["-q"], cwd)


@pytest.fixture(scope="module")
def frf_x(tmp_path_factory, specs):
    """ADC and TVC, X excited for 8 s through the frf CLI (both systems in one call), once per run."""
    def measure(d):
        out = d / "frf.json"
        # in its own process: its --jobs workers fork from it, not from the test's host
        r = cli_process(["frf", specs / "sixdof_adc.ssd", specs / "sixdof_tvc.ssd", "--dofs", "X", "--duration", "8",
                         "--json", out, "--out", d, "--jobs", "2"], d, 900)
        exited_by_signal_after_finishing(r, out.is_file())
        assert r.returncode == 0, r.stderr[-3000:]
        return json.loads(out.read_text()), r.stdout, d
    return once_per_run(tmp_path_factory, "frf_x", measure)


@pytest.mark.slow
def test_frf_json_has_the_documented_fields(frf_x):
    doc, stdout, d = frf_x
    adc, tvc = doc["frf"]
    assert (adc["controller"], tvc["controller"]) == ("ADC", "TVC")
    for m in (adc, tvc):
        assert len(m["bandwidth_hz"]) == 6 and m["bandwidth_hz"][0] is not None
        assert all(b is None for b in m["bandwidth_hz"][1:])  # only X was excited
        c = m["coupling_max_db"]
        assert len(c) == 6 and all(len(row) == 6 for row in c)
        assert all(c[i][i] is None for i in range(6))
        assert all(c[i][0] is not None for i in range(1, 6)) and all(c[i][1] is None for i in range(6))
        assert len(m["freq_hz"]) == len(m["h_db"][0][0])
        coh = m["coupling_coherence_at_max"]
        assert all(0.0 <= coh[i][0] <= 1.0 for i in range(1, 6)) and coh[0][0] is None and coh[1][1] is None
    # TVC's X -> Ry is the offset load's coupling, coherent with the input (ADC's is what noise leaves)
    assert tvc["coupling_coherence_at_max"][4][0] > 0.9
    assert doc["summary"]["ADC_vs_TVC"]["terms"] == 5
    assert (d / "frf_ADC_TVC.png").is_file() and (d / "coupling_ADC_TVC.png").is_file()
    assert "coupling, max over 1-50 Hz" in stdout


def _measured(m):
    f = np.array(m["freq_hz"])
    h = np.array(m["h_db"][0][0]), np.array(m["h_db"][4][0])  # X->X, X->Ry
    coh = np.array(m["coherence"][0][0])
    return f, h, coh


@pytest.mark.slow
def test_co_simulated_tracking_matches_the_linear_model(frf_x, specs):
    """h11 of both controllers against closed_loop_frf of their own parameters, where coherent (TVC
    below its lightly damped 35 Hz peak, which the nonlinear valve raises by about 1 dB)."""
    doc, _, _ = frf_x
    for m, spec, f_hi in zip(doc["frf"], ("sixdof_adc", "sixdof_tvc"), (40.0, 25.0)):
        f, (h11, _), coh = _measured(m)
        lin = frf.linear_frf(read_ssd(specs / f"{spec}.ssd"), f[1:])
        sel = (f[1:] >= 2.0) & (f[1:] <= f_hi)
        assert np.min(coh[1:][sel]) > 0.98
        model = 20 * np.log10(np.abs(lin.H[sel, 0, 0]))
        assert np.max(np.abs(h11[1:][sel] - model)) < 1.0, m["controller"]
        # bandwidth beyond the paper's 50 Hz
        assert m["bandwidth_hz"][0] > 50.0


@pytest.mark.slow
def test_tvc_coupling_is_the_linear_models_and_adc_removes_it(frf_x, specs):
    """TVC's Ry response to X (the load's offset centre of gravity) is what the linear model predicts;
    ADC's is far lower, and lower than TVC's on the X column as a whole."""
    doc, _, _ = frf_x
    adc, tvc = doc["frf"]
    f, (_, h51_tvc), _ = _measured(tvc)
    coh51 = np.array(tvc["coherence"][4][0])
    lin = frf.linear_frf(read_ssd(specs / "sixdof_tvc.ssd"), f[1:])
    # where it stands well above the noise floor of an 8 s measurement
    sel = (f[1:] >= 10.0) & (f[1:] <= 40.0) & (coh51[1:] >= 0.9)
    assert np.count_nonzero(sel) > 0.6 * np.count_nonzero((f >= 10.0) & (f <= 40.0))
    model = 20 * np.log10(np.abs(lin.H[sel, 4, 0]))
    assert np.max(np.abs(h51_tvc[1:][sel] - model)) < 2.0
    assert np.max(model) > 10.0  # strong, so the comparison means something
    assert adc["coupling_max_db"][4][0] < tvc["coupling_max_db"][4][0] - 15.0
    s = doc["summary"]["ADC_vs_TVC"]
    assert s["lower_in"] >= 3 and s["improvement_median_db"] > 0


@pytest.mark.slow
def test_earthquake_in_three_components_under_both_controllers(tmp_path):
    out = tmp_path / "eq.json"
    recs = [PKG_RECORDS / "kobe_1995_RSN1106_KJM000.AT2", PKG_RECORDS / "kobe_1995_RSN1106_KJM090.AT2"]
    r = cli(["compare-6dof", "--records", *recs, "--stop-time", "10", "--json", out, "--out", tmp_path,
             "--jobs", "2"], tmp_path)
    exited_by_signal_after_finishing(r, out.is_file())
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads(out.read_text())
    runs = {x["controller"]: x for x in doc["runs"]}
    assert set(runs) == {"ADC", "TVC"}
    for x in runs.values():
        assert x["duration_s"] == pytest.approx(10.0)
        for d in frf.DOFS:
            assert np.isfinite(x[f"rms_{d}"]) and x[f"rms_{d}"] > 0
        assert x["peak_ref_x"] > 0.1 and x["peak_ref_y"] > 0.1 and x["peak_ref_z"] > 0.05  # [g]
        assert 0 < x["nrms_x_pct"] < 30
    # the parasitic pitch under an X-Y-Z earthquake is the X->Ry coupling seen above (both controllers
    # feed back the same displacement estimate; ADC/TVC is 0.45 in the median of the shipped records)
    assert runs["ADC"]["rms_ry"] < 0.6 * runs["TVC"]["rms_ry"]
    assert (tmp_path / "sixdof_earthquakes.png").is_file()


@pytest.mark.slow
def test_run_plays_a_record_on_the_6dof_table_and_scores_it_as_compare_6dof(tmp_path, specs):
    """``run sixdof_adc --record R`` plays R in X and its station's other component in Y, and its
    per-DOF scores are compare-6dof's for that pair (through FMI there, in-process here)."""
    from shakefmu.studies.sixdof_earthquakes import pair_for, run_metrics
    x = PKG_RECORDS / "kobe_1995_RSN1106_KJM000.AT2"
    out, js, png = tmp_path / "r.csv", tmp_path / "r.json", tmp_path / "r.png"
    r = cli(["run", specs / "sixdof_adc.ssd", "--record", x.stem, "--stop-time", "2", "--out", out, "--json", js,
             "--plot", png, "-q"], tmp_path)
    exited_by_signal_after_finishing(r, js.is_file())
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Rx" in r.stdout and png.is_file()
    got = json.loads(js.read_text())
    _, y = pair_for(x)
    assert y.stem == "kobe_1995_RSN1106_KJM090"
    ref = run_metrics(specs / "sixdof_adc.ssd", x, y, stop_time=2.0)
    for d in frf.DOFS:
        assert got[f"rms_{d}"] == pytest.approx(ref[f"rms_{d}"], rel=1e-12, abs=0), d
        assert got[f"peak_ref_{d}"] == pytest.approx(ref[f"peak_ref_{d}"], rel=1e-12, abs=0), d
    assert got["peak_ref_x"] > 0 and got["peak_ref_y"] > 0 and got["rms_x"] > 0


def test_reference_keeps_the_components_proportions(fmu_dir):
    """One factor for X, Y and Z: scaled beyond the limits, the record comes down as a whole."""
    fmu = str(fmu_dir / "SixDofMotion.fmu")
    outs = ["a_ref_x", "a_ref_y", "a_ref_z", "d_ref_x", "factor"]
    peaks = {}
    for scale in (0.2, 20.0):
        r = simulate_fmu(fmu, stop_time=20.0, output_interval=0.005, output=outs,
                         start_values={"scale": scale, "vertical_ratio": 0.5})
        peaks[scale] = {k: float(np.max(np.abs(r[k]))) for k in outs[:4]}
        peaks[scale]["factor"] = float(r["factor"][-1])
    small, big = peaks[0.2], peaks[20.0]
    assert big["factor"] < 20.0 * 0.5  # scaled down ...
    for k in ("a_ref_y", "a_ref_z"):   # ... by one common factor
        assert big[k] / big["a_ref_x"] == pytest.approx(small[k] / small["a_ref_x"], rel=0.02)
    assert small["a_ref_z"] == pytest.approx(0.5 * small["a_ref_x"], rel=1e-6)
    assert big["d_ref_x"] <= 0.05 + 1e-9 and max(big["a_ref_x"], big["a_ref_y"]) <= 2 * 9.80665 + 1e-6


def test_adc_kp_beyond_the_eq19_bound_is_refused_by_the_cli(tmp_path, specs):
    r = cli(["run", specs / "sixdof_adc.ssd", "--stop-time", "0.01", "--param", "ctrl.kp=2000",
             "--out", tmp_path / "x.csv"], tmp_path)
    exited_by_signal_after_finishing(r, "eq. 19" in r.stderr)
    assert r.returncode == 2, r.stderr
    assert "eq. 19" in r.stderr and "kp" in r.stderr and "Traceback" not in r.stderr
