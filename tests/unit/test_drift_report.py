"""The drift map of an ATTC-vs-DFCS grid campaign (shakefmu.campaigns): ratios, crossings, the plot."""
import json

from shakefmu.campaigns.report import _attc_dfcs_pairs, _drift_report


def _rows(ratio):
    rows = []
    for beta in (0.5e9, 0.7e9, 0.9e9):
        for m in (150, 250, 350):
            params = json.dumps({"actuator.beta": beta, "specimen.m[1]": m, "platform.seed": 1}, sort_keys=True)
            for system, rms in (("uniaxial_attc_payload", ratio(beta, m)), ("uniaxial_dfcs_payload", 1.0)):
                rows.append({"system": system, "record": "kobe", "params": params, "status": "ok",
                             "rms_time_g": str(rms)})
    return rows


def test_drift_map_finds_where_dfcs_catches_up(tmp_path):
    # ATTC's error grows with the bulk-modulus error and reaches DFCS's beyond 0.2 GPa of it
    rows = _rows(lambda b, m: 0.3 + 3.5e-9 * abs(b - 0.7e9) + 1e-4 * abs(m - 250))
    assert len(_attc_dfcs_pairs(rows)) == 9
    lines = []
    doc = _drift_report(rows, tmp_path, lines)
    assert doc["grid_points"] == 9 and doc["attc_better"] == 3
    by = {(p["actuator.beta"], p["specimen.m[1]"]): p["attc_over_dfcs"] for p in doc["points"]}
    assert by[(0.7e9, 250)] == 0.3 and by[(0.5e9, 150)] > 1.0
    text = "\n".join(lines)
    assert "ATTC better at 3 of 9 grid points" in text and "actuator.beta=5e+08" in text
    assert (tmp_path / "report_drift.png").stat().st_size > 10_000


def test_not_a_drift_campaign_without_both_controllers():
    rows = [r for r in _rows(lambda b, m: 0.5) if "attc" in r["system"]]
    assert _attc_dfcs_pairs(rows) == {}


def test_one_varied_parameter_gives_the_crossings(tmp_path):
    rows = []
    for q, r in ((0.9, 2.0), (1.0, 0.5), (1.1, 1.5)):
        params = json.dumps({"actuator.Q_rated": q, "platform.seed": 1})
        rows += [{"system": "uniaxial_attc", "record": "k", "params": params, "status": "ok", "rms_time_g": str(r)},
                 {"system": "uniaxial_dfcs", "record": "k", "params": params, "status": "ok", "rms_time_g": "1.0"}]
    doc = _drift_report(rows, tmp_path, [])
    assert doc["crossings"] == [0.9 + 0.1 * (1.0 - 2.0) / (0.5 - 2.0), 1.0 + 0.1 * 0.5 / 1.0]
    assert {k for p in doc["points"] for k in p} == {"actuator.Q_rated", "attc_over_dfcs"}  # the seed is no axis
