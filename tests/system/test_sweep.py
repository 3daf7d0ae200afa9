"""`shakefmu sweep` on a LocalCluster: one table, a failed task reported with its cause without
sinking the campaign, finished tasks skipped on a re-run; bad campaign files refused by name."""
import json

import pytest

from conftest import PKG_RECORDS, ROOT, exited_by_signal_after_finishing
from helpers import csv_rows as rows, spec_copy, sweep_cli

pytestmark = [pytest.mark.campaign, pytest.mark.slow]

RECORD = "kobe_1995_RSN1106_KJM000.AT2"


@pytest.fixture()
def campaign(tmp_path, fmu_dir):
    spec = spec_copy(tmp_path, fmu_dir, "uniaxial_attc")

    def make(body):
        p = tmp_path / "c.yaml"
        p.write_text(f"name: t\nsystems: [{spec.name}]\nrecords: [{RECORD}]\nstop_time: 0.5\n" + body)
        return p
    return make


def test_campaign_runs_reports_failures_and_skips_what_is_done(campaign, tmp_path):
    # three payload masses, one of them non-physical: two runs succeed, one fails with its cause
    c = campaign("grid:\n  platform.mt: [260, 400, -1]\n")
    out = tmp_path / "out"
    r = sweep_cli([c, "--workers", "2", "--out", out], tmp_path)
    exited_by_signal_after_finishing(r, (out / "campaign.json").is_file())
    assert r.returncode == 3, r.stderr[-3000:]
    assert "1 failed" in r.stdout and "Traceback" not in r.stderr
    res = rows(out / "results.csv")
    assert len(res) == 3
    by_mt = {json.loads(x["params"])["platform.mt"]: x for x in res}
    assert by_mt[-1]["status"] == "failed" and "mt" in by_mt[-1]["error"], by_mt[-1]
    ok = [by_mt[260], by_mt[400]]
    assert all(x["status"] == "ok" and float(x["nrms_pct"]) > 0 for x in ok)
    # a heavier table tracks differently: the variation reached the FMU
    assert by_mt[260]["rms_time_g"] != by_mt[400]["rms_time_g"]
    summary = json.loads((out / "campaign.json").read_text())
    assert summary["tasks"] == 3 and summary["ran"] == 3 and summary["failed"] == 1
    assert (out / "report.png").is_file() and (out / "report.json").is_file()
    # again: the two finished tasks are skipped, the failed one runs (and fails) again
    r = sweep_cli([c, "--workers", "1", "--out", out], tmp_path)
    exited_by_signal_after_finishing(r, True)
    assert r.returncode == 3, r.stderr[-3000:]
    summary = json.loads((out / "campaign.json").read_text())
    assert summary["skipped"] == 2 and summary["ran"] == 1
    again = rows(out / "results.csv")
    assert len(again) == 3 and {x["id"] for x in again} == {x["id"] for x in res}
    kept = {x["id"]: x for x in again}
    for x in ok:
        assert kept[x["id"]]["rms_time_g"] == x["rms_time_g"]


def test_montecarlo_draws_are_reproducible(campaign):
    from shakefmu.campaigns import load_campaign
    body = "montecarlo:\n  samples: 4\n  seed: 7\n  uniform: {actuator.beta: [0.56e9, 0.84e9]}\n"
    a, b = load_campaign(campaign(body)).tasks, load_campaign(campaign(body)).tasks
    assert [t.params for t in a] == [t.params for t in b] and len(a) == 4
    betas = [t.params["actuator.beta"] for t in a]
    assert len(set(betas)) == 4 and all(0.56e9 <= x <= 0.84e9 for x in betas)
    assert len({t.id for t in a}) == 4


BAD = [
    ("systems: [\n", "malformed YAML"),
    ("colour: red\n", "unknown key(s) colour"),
    ("grid:\n  mt: [1, 2]\n", "component.variable"),
    ("montecarlo:\n  samples: 0\n", "samples"),
    ("montecarlo:\n  samples: 2\n  uniform: {actuator.beta: [2, 1]}\n", "low < high"),
]


@pytest.mark.parametrize("extra,words", BAD, ids=[w for _, w in BAD])
def test_bad_campaign_files_are_refused_by_name(campaign, tmp_path, extra, words):
    c = campaign(extra)
    r = sweep_cli([c, "--out", tmp_path / "o"], tmp_path)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and "c.yaml" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_unknown_system_and_record_are_named(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("systems: [nosuch]\nrecords: all\n")
    r = sweep_cli([p], tmp_path)
    assert r.returncode == 2 and "nosuch" in r.stderr, r.stderr
    p.write_text(f"systems: [{ROOT / 'system_specs' / 'uniaxial_attc.ssd'}]\nrecords: [nowhere.AT2]\n")
    r = sweep_cli([p], tmp_path)
    assert r.returncode == 2 and "nowhere.AT2" in r.stderr, r.stderr
    assert PKG_RECORDS.is_dir()
