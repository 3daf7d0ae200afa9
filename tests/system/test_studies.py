"""The campaign studies of issue 8 through the FMUs: the simultaneous-excitation FRF that the 6-DOF
robustness study measures per sample, checked against the linear model of the same (perturbed)
plant; the static preload of a perturbed plant; and both studies end to end through
``shakefmu sweep`` on a LocalCluster (6-DOF Monte-Carlo with FRF metrics; uniaxial specimen with
and without re-identification)."""
import json

import numpy as np
import pytest

from conftest import ROOT, exited_by_signal_after_finishing, once_per_run
from helpers import csv_rows, sweep_cli
from shakefmu.studies import sixdof_frf as frf
from shakefmu.cosim.ssp import read_ssd
from shakefmu.models.sixdof import Geometry

RECORD = "kobe_1995_RSN1106_KJM000"
SPECIMEN_RECORD = "elcentro_1940_RSN6_I-ELC180"
HEAVY = ["platform.m_load=217.5"]  # the design's 145 kg + 50 %


def db(h):
    return 20 * np.log10(np.abs(h))


def run_campaign(tmp_path, text, n_rows):
    """Write the campaign, run it on two workers, check that every row succeeded; (rows, out dir)."""
    c = tmp_path / "c.yaml"
    c.write_text(text)
    out = tmp_path / "out"
    r = sweep_cli([c, "--workers", "2", "--out", out], tmp_path)
    exited_by_signal_after_finishing(r, (out / "campaign.json").is_file())
    assert r.returncode == 0, r.stderr[-3000:]
    res = csv_rows(out / "results.csv")
    assert len(res) == n_rows and all(x["status"] == "ok" for x in res), res
    return res, out


@pytest.fixture(scope="module")
def simultaneous(tmp_path_factory, specs):
    """ADC nominal, ADC and TVC with a 50 % heavier payload: 10 s of simultaneous excitation each."""
    def measure(_):
        out = {}
        for name, params in (("adc", []), ("adc_heavy", HEAVY), ("tvc_heavy", HEAVY)):
            spec = specs / f"sixdof_{name.split('_')[0]}.ssd"
            system = read_ssd(spec)
            p = params + frf.static_preload(system, params)
            m = frf.measure(spec, duration=10.0, band=(1.0, 100.0), simultaneous=True, progress=False, params=p)
            out[name] = (m, frf.linear_frf(system, m.f[1:], p))
        return out
    return once_per_run(tmp_path_factory, "simultaneous_frf", measure)


@pytest.mark.slow
def test_simultaneous_frf_tracks_the_linear_model_on_the_diagonal(simultaneous):
    m, lin = simultaneous["adc"]
    assert m.excited == list(range(6)) and "multiple-input" in m.meta["method"]
    sel = (m.f[1:] >= 2.0) & (m.f[1:] <= 30.0)
    for j in range(6):
        assert np.min(m.coh[1:][sel, j, j]) > 0.98
        assert np.max(np.abs(db(m.H[1:][sel, j, j]) - db(lin.H[sel, j, j]))) < 1.0, frf.LABELS[j]


@pytest.mark.slow
def test_a_payload_error_reaches_the_plant_and_not_the_design(simultaneous):
    """With the payload 50 % heavier than the design assumes, TVC's X->Ry and Y->Rx coupling is what
    the linear model of that plant (nominal gains) predicts, and ADC's coupling rises far above its
    nominal level: the linear model's decoupling rests on the modelled inertia."""
    m, lin = simultaneous["tvc_heavy"]
    band = (m.f[1:] >= 10.0) & (m.f[1:] <= 40.0)
    for i, j in ((4, 0), (3, 1)):
        assert np.max(db(lin.H[band, i, j])) > 10.0
        # where the term is strong: below about -5 dB a 10 s measurement sees the noise floor too
        sel = band & (db(lin.H[:, i, j]) > -5.0)
        assert np.count_nonzero(sel) > 0.6 * np.count_nonzero(band)
        dev = np.abs(db(m.H[1:][sel, i, j]) - db(lin.H[sel, i, j]))
        assert np.percentile(dev, 90) < 2.0 and np.max(dev) < 4.0, (i, j)
    nominal, _ = simultaneous["adc"]
    heavy, lin_heavy = simultaneous["adc_heavy"]
    c0, c1, cl = nominal.coupling_max_db(), heavy.coupling_max_db(), lin_heavy.coupling_max_db()
    for i, j in ((4, 0), (3, 1)):
        assert c1[i][j] > c0[i][j] + 10.0, (i, j, c0[i][j], c1[i][j])
        assert cl[i][j] > 10.0
    # the controller's model is the shipped one either way: the nominal linear model decouples exactly
    _, lin0 = simultaneous["adc"]
    assert max(lin0.coupling_max_db()[i][j] for i in (3, 4, 5) for j in (0, 1, 2)) < -100.0


def test_static_preload_holds_the_perturbed_plant(specs):
    """The preloads balance gravity on the plant as perturbed (independent statics: the composite
    mass and centre of gravity), and equal the shipped ones for the shipped plant."""
    system = read_ssd(specs / "sixdof_adc.ssd")
    shipped = {p.component: p.value for p in frf.static_preload(system)}
    for a, v in shipped.items():
        assert v == pytest.approx(system.parameter_values(a)["pL0"], rel=1e-12)
    params = HEAVY + ["platform.c_load[1]=-0.2", "platform.c_load[3]=0.4"]
    pre = frf.static_preload(system, params)
    model, acts = frf.plant_of(system, params)
    P = model.plat
    M = P.m_table + P.m_load
    r = (P.m_table * np.array(P.c_table) + P.m_load * np.array(P.c_load)) / M
    F = np.array([p.value * a.A for p, a in zip(pre, acts)])
    wrench = Geometry(P).jacobian(np.zeros(6)).T @ F
    weight = np.array([0.0, 0.0, M * P.g])
    np.testing.assert_allclose(wrench[:3], weight, atol=1e-6 * M * P.g)
    np.testing.assert_allclose(wrench[3:], np.cross(r, weight), atol=1e-6 * M * P.g)
    # a given pL0 is kept
    assert "act3" not in {p.component for p in frf.static_preload(system, ["act3.pL0=0.0"])}


@pytest.mark.campaign
def test_robustness_campaign_end_to_end(tmp_path, specs):
    """Two controllers x (nominal + one heavy-payload sample): rows with tracking and coupling
    metrics, the linear model's coupling of the perturbed plant, and the report."""
    res, out = run_campaign(
        tmp_path, f"name: r\nsystems: [{specs / 'sixdof_adc.ssd'}, {specs / 'sixdof_tvc.ssd'}]\n"
                  f"records: [{RECORD}]\nstop_time: 0.5\nfrf: {{duration: 4, segment: 1}}\nnominal: true\n"
                  "montecarlo:\n  samples: 1\n  seed: 3\n  uniform:\n    platform.m_load: [210.0, 217.5]\n"
                  "    act*.beta: [0.6e9, 0.61e9]\n", 4)
    by = {(x["system"], json.loads(x["params"])["sample"]): x for x in res}
    for s in ("sixdof_adc", "sixdof_tvc"):
        nom, pert = by[(s, "nominal")], by[(s, 0)]
        assert 210.0 <= json.loads(pert["params"])["platform.m_load"] <= 217.5
        for x in (nom, pert):
            assert np.isfinite(float(x["rms_x"])) and float(x["rms_x"]) > 0
            assert len(json.loads(x["coupling_db"])) == 6
            assert 0 <= int(x["terms_above_m20db"]) <= 30
        # the model error shows in the linear model of the perturbed plant, the design being nominal:
        # ADC's exact decoupling is lost, TVC's coupling (from the offset load) grows
        rise = float(pert["lin_coupling_rot_trans_db"]) - float(nom["lin_coupling_rot_trans_db"])
        assert rise > (100.0 if s == "sixdof_adc" else 3.0), (s, rise)
    assert (out / "report_robustness.png").is_file()
    md = (out / "report.md").read_text()
    assert "sixdof_adc below sixdof_tvc" in md and "coupling_rot_trans_db" in md
    rep = json.loads((out / "report.json").read_text())
    assert rep["robustness"]["sixdof_adc"]["samples"] == 1


@pytest.mark.campaign
def test_specimen_study_end_to_end(tmp_path, specs):
    """A 250 kg / 3 Hz specimen with the bare-table design and re-identified: the re-identification
    runs, the specimen costs the bare-table design tracking and the new design wins it back, the
    new design is the shipped specimen design, and the report tabulates both."""
    from shakefmu.signals.at2 import find_record
    from shakefmu.studies.uniaxial import run_metrics
    res, out = run_campaign(
        tmp_path, f"name: s\nsystems: [{specs / 'uniaxial_attc.ssd'}]\nrecords: [{SPECIMEN_RECORD}]\nstop_time: 4\n"
                  "specimen: {mass: [250], freq: [3], reidentify: [false, true]}\n", 2)
    by = {x["reidentified"]: x for x in res}
    heavy_nom, heavy_re = by["False"], by["True"]
    assert heavy_nom["specimen_freq_hz"] == "3.0" and float(heavy_nom["specimen_mass_kg"]) == 250.0
    assert float(heavy_re["ident_xa_fit_db"]) < 1.0  # the fit of the new identification
    assert heavy_nom["ident_xa_fit_db"] == ""
    # the shipped systems on the same 4 s, as the campaign scores its rows: the bare table under its
    # design, and the table with this specimen (the shipped payload systems' own) under the design
    # identified on it
    rec = find_record(SPECIMEN_RECORD)
    bare = run_metrics(specs / "uniaxial_attc.ssd", rec, stop_time=4.0)[0]["nrms_pct"]
    shipped = run_metrics(specs / "uniaxial_attc_payload.ssd", rec, stop_time=4.0)[0]["nrms_pct"]
    # 4 s of El Centro (strong from 1.5 s). The specimen degrades the bare-table design (measured:
    # NRMS 0.58 % bare, 2.58 % with the specimen), and the design for the re-identified table
    # recovers much of it (1.36 %). The shipped procedure's 480 s, as the campaign's default
    nom, re_ = float(heavy_nom["nrms_pct"]), float(heavy_re["nrms_pct"])
    assert bare < 2.0
    assert nom > 2.0 * bare
    assert re_ < 0.75 * nom
    # re-identifying by the shipped procedure gives the shipped model, and its design. Not to the
    # last bit: the fit's optimum lies in a flat valley, along which the CPU's floating point and
    # the polish's path move it (the bare table re-identified on an AMD EPYC: 5e-5 of the shipped
    # model's in-band response; this NRMS there, with the analytic Jacobian: 3e-4 of the shipped
    # design's), while the free fit's design is 7e-3 off
    assert re_ == pytest.approx(shipped, rel=1e-3)
    assert (out / "report_specimen.png").is_file()
    md = (out / "report.md").read_text()
    assert "| 250 |" in md and "re-identified" in md

BAD = [
    ("uniaxial", "frf: {duration: 4}\n", "measures the 6-DOF table"),
    ("sixdof", "specimen: {mass: [1], freq: [1]}\n", "uniaxial table"),
    ("uniaxial", "specimen: {mass: [-1], freq: [1]}\n", ">= 0 kg"),
    ("uniaxial", "specimen: {mass: [1], freq: [1], identify_duration: 10}\n", "identify_duration"),
    ("uniaxial", "specimen: {mass: [1]}\n", "freq"),
    ("sixdof", "frf: {band: [50, 10]}\n", "0 < f0 < f1"),
    ("sixdof", "frf: {colour: 1}\n", "colour"),
    ("sixdof", "params: {acx*.beta: 1}\n", "no component 'acx*'"),
    ("sixdof", "nominal: true\n", "montecarlo"),
]


@pytest.mark.parametrize("kind,extra,words", BAD, ids=[w for *_, w in BAD])
def test_bad_study_keys_are_refused_by_name(tmp_path, kind, extra, words, specs):
    spec = specs / ("uniaxial_attc.ssd" if kind == "uniaxial" else "sixdof_adc.ssd")
    c = tmp_path / "c.yaml"
    c.write_text(f"systems: [{spec}]\nrecords: [{RECORD}]\n" + extra)
    r = sweep_cli([c, "--out", tmp_path / "o"], tmp_path)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and "c.yaml" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_campaign_task_counts():
    from shakefmu.campaigns import load_campaign
    rob = load_campaign(ROOT / "campaigns" / "adc_robustness.yaml")
    assert len(rob.tasks) == 2 * (1 + 16) and rob.kind == "sixdof" and "coupling_db" in rob.columns
    pay = load_campaign(ROOT / "campaigns" / "attc_payload.yaml")
    # the bare table once per design choice, every specimen mass x frequency twice
    assert len(pay.tasks) == 2 * (1 + 4 * 6) and "reidentified" in pay.columns
    assert len({t.id for t in pay.tasks}) == len(pay.tasks)
    assert load_campaign(ROOT / "campaigns" / "table1.yaml").kind == "uniaxial"


def test_one_campaign_runs_one_table(tmp_path, specs):
    c = tmp_path / "c.yaml"
    c.write_text(f"systems: [{specs / 'uniaxial_attc.ssd'}, {specs / 'sixdof_adc.ssd'}]\nrecords: [{RECORD}]\n")
    r = sweep_cli([c, "--out", tmp_path / "o"], tmp_path)
    assert r.returncode == 2 and "mix the uniaxial and the 6-DOF" in r.stderr and "Traceback" not in r.stderr
