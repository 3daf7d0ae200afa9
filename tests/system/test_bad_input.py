"""Bad input and faults through the CLI: one clear message naming the culprit, a non-zero exit, no
traceback, and nothing passed off as complete."""
import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from fmpy.util import read_csv

from conftest import PKG_RECORDS, ROOT, exited_by_signal_after_finishing
from helpers import cli_main, cli_process

SPEC = "uniaxial_attc"
KOBE = PKG_RECORDS / "kobe_1995_RSN1106_KJM000.AT2"
HEAD = "PEER NGA STRONG MOTION DATABASE RECORD\nEv, 1/1/2000, St, 0\nACCELERATION TIME SERIES IN UNITS OF G\n"


def cli(args, cwd, timeout=600):
    """The CLI in this process (main(argv)): these tests are about its messages and exit codes."""
    return cli_main(list(args) + ["-q"], cwd)


@pytest.fixture()
def spec(tmp_path, fmu_dir):
    """A copy of the shipped ATTC system pointing at the session's FMUs; edit(ssd=..., ssv=...)."""
    ssd = (ROOT / "system_specs" / f"{SPEC}.ssd").read_text().replace("../fmus/", f"{fmu_dir}/")
    ssv = (ROOT / "system_specs" / f"{SPEC}.ssv").read_text()

    def make(ssd_edit=None, ssv_edit=None):
        (tmp_path / f"{SPEC}.ssd").write_text(ssd_edit(ssd) if ssd_edit else ssd)
        (tmp_path / f"{SPEC}.ssv").write_text(ssv_edit(ssv) if ssv_edit else ssv)
        return tmp_path / f"{SPEC}.ssd"
    return make


def rep(old, new):
    def f(text):
        assert old in text, old
        return text.replace(old, new)
    return f


SSD_CASES = [  # (id, edit of the .ssd, words the message must contain)
    ("malformed XML", lambda s: s[: len(s) // 2], ["malformed XML", SPEC]),
    ("fails the XSD", rep("ssd:Elements>", "ssd:Elementz>"), ["not a valid SSP 1.0 file"]),
    ("missing FMU", rep("ATTC.fmu", "Nowhere.fmu"), ["ctrl", "FMU not found"]),
    ("unknown variable", rep('endElement="ctrl" endConnector="v_ref"', 'endElement="ctrl" endConnector="nope"'),
     ["nope"]),
    ("unknown component", rep('endElement="ctrl" endConnector="v_ref"', 'endElement="ghost" endConnector="v_ref"'),
     ["ghost"]),
    ("type mismatch", rep('<ssd:Connector name="d_pre" kind="output">\n            <ssc:Real unit="m"/>',
                          '<ssd:Connector name="d_pre" kind="output">\n            <ssc:Integer/>'),
     ["ground.d_pre", "Integer"]),
    ("causality mismatch", rep('startElement="ctrl" startConnector="u"', 'startElement="actuator" startConnector="u"'),
     ["actuator.u", "causality"]),
    ("unit mismatch", rep('startConnector="d_pre"', 'startConnector="v_pre"'), ["unit mismatch", "m/s"]),
    ("duplicate component", rep('name="ctrl" source', 'name="ground" source'), ["duplicate", "ground"]),
    ("step <= 0", rep('step="0.00025"', 'step="0"'), ["step must be > 0"]),
    ("bad decimation", rep('<sfm:Rate component="ctrl" decimation="2"/>', '<sfm:Rate component="ctrl" decimation="0"/>'),
     ["decimation", "ctrl"]),
]


@pytest.mark.parametrize("case,edit,words", SSD_CASES, ids=[c[0] for c in SSD_CASES])
def test_bad_system_spec(spec, tmp_path, case, edit, words):
    p = spec(ssd_edit=edit)
    r = cli(["run", p, "--stop-time", "0.01"], tmp_path)
    exited_by_signal_after_finishing(r, all(w in r.stderr for w in words))
    assert r.returncode == 2, (case, r.stderr)
    for w in words:
        assert w in r.stderr, (case, r.stderr)
    assert "Traceback" not in r.stderr


PARAM_CASES = [  # (--param or other args, words)
    (["--param", "platform.mt=0"], ["mt", "> 0"]),
    (["--param", "actuator.beta=-1"], ["beta"]),
    (["--param", "actuator.tau=-0.01"], ["tau"]),
    (["--param", "platform.cb=-5"], ["cb", ">= 0"]),
    (["--param", "ctrl.kp=-1"], ["kp"]),
    (["--param", "ctrl.tau=-1e-3"], ["tau"]),
    (["--param", "platform.mt=nan"], ["must be finite"]),
    (["--param", "actuator.A=inf"], ["must be finite"]),
    (["--param", "platform.mass=300"], ["mass", "its parameters: mt, ct"]),
    (["--param", "platform.mtt=300"], ["mtt", "did you mean mt"]),
    (["--param", "ghost.mt=300"], ["ghost"]),
]


@pytest.mark.parametrize("args,words", PARAM_CASES, ids=[a[1] for a, _ in PARAM_CASES])
def test_non_physical_and_unknown_parameters(spec, tmp_path, args, words):
    r = cli(["run", spec(), "--stop-time", "0.01"] + args, tmp_path)
    exited_by_signal_after_finishing(r, all(w in r.stderr for w in words))
    assert r.returncode == 2, r.stderr
    for w in words:
        assert w in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_unknown_parameter_in_the_ssv_and_bad_stop_times(spec, tmp_path):
    p = spec(ssv_edit=rep('name="platform.mt"', 'name="platform.mass"'))
    r = cli(["run", p, "--stop-time", "0.01"], tmp_path)
    assert r.returncode == 2 and "mass" in r.stderr and f"{SPEC}.ssv" in r.stderr, r.stderr
    p = spec()
    for stop, words in (("-1", ["stop time", "after the start"]),
                        ("0.00075", ["not a whole number", "decimation 2", "0.0005 or 0.001"])):
        r = cli(["run", p, "--stop-time", stop], tmp_path)
        assert r.returncode == 2, r.stderr
        for w in words:
            assert w in r.stderr, r.stderr
        assert "Traceback" not in r.stderr


RECORD_CASES = [  # (AT2 body after the three header lines, words)
    ("NPTS=5, DT=.01 SEC\n1 2 3\n", ["NPTS=5", "3 values"]),
    ("NPTS=3\n1 2 3\n", ["no DT"]),
    ("NPTS=3, DT=.01\n1 x 3\n", ["non-numeric"]),
    ("NPTS=3, DT=.01\n", ["no data"]),
]


@pytest.mark.parametrize("body,words", RECORD_CASES, ids=["wrong NPTS", "missing DT", "non-numeric", "empty body"])
def test_corrupt_records(spec, tmp_path, body, words):
    rec = tmp_path / "corrupt.AT2"
    rec.write_text(HEAD + body)
    r = cli(["run", spec(), "--record", rec], tmp_path)
    assert r.returncode == 2, r.stderr
    assert "corrupt.AT2" in r.stderr, r.stderr
    for w in words:
        assert w in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_record_beyond_the_limits_is_refused_or_scaled_with_the_factor_said(spec, tmp_path):
    r = cli(["run", spec(), "--record", KOBE, "--param", "ground.auto_scale=false", "--param", "ground.scale=1"],
            tmp_path)
    assert r.returncode == 2 and "stroke" in r.stderr and "scale by" in r.stderr, r.stderr
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "-v", "run", str(spec()), "--record", str(KOBE),
                        "--stop-time", "0.01", "-q"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "scaled by 0.3" in r.stderr and "stroke limit" in r.stderr, r.stderr


@pytest.fixture(scope="module")
def faulty_fmu(tmp_path_factory):
    """A plain pythonfmu export (no shakefmu runtime, no units, no declared dependencies), as a
    third-party FMU would come: y = gain * u, raising in do_step from ``fail_at`` on."""
    d = tmp_path_factory.mktemp("faulty")
    r = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(ROOT / "tests" / "data" / "Faulty.py"),
                        "-d", str(d)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return d / "Faulty.fmu"


def with_probe(fmu, *connections):
    """An edit adding a Faulty component named probe with these (start, end) connections."""
    comp = (f'      <ssd:Component name="probe" source="{fmu}" type="application/x-fmu-sharedlibrary">\n'
            '        <ssd:Connectors>\n'
            '          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>\n'
            '          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>\n'
            '        </ssd:Connectors>\n      </ssd:Component>\n    </ssd:Elements>')
    cons = "".join(f'      <ssd:Connection startElement="{a.split(".")[0]}" startConnector="{a.split(".")[1]}" '
                   f'endElement="{b.split(".")[0]}" endConnector="{b.split(".")[1]}"/>\n'
                   for a, b in connections) + "    </ssd:Connections>"

    def edit(text):
        for old, new in (("    </ssd:Elements>", comp), ("    </ssd:Connections>", cons),
                         ('order="ctrl platform actuator ground"', 'order="ctrl platform actuator ground probe"')):
            assert old in text, old
            text = text.replace(old, new, 1)
        return text
    return edit


def test_a_cycle_the_declared_order_cannot_resolve_is_refused(spec, tmp_path, faulty_fmu):
    # probe declares no dependencies, so its y counts as fed through from u: at -> u -> y -> Fs -> at
    p = spec(ssd_edit=with_probe(faulty_fmu, ("platform.at", "probe.u"), ("probe.y", "platform.Fs")))
    # in its own process: a third-party FMU that raises must not take the test's host down
    r = cli_process(["run", p, "--stop-time", "0.01"], tmp_path, 600)
    exited_by_signal_after_finishing(r, "algebraic loop" in r.stderr)
    assert r.returncode == 2, r.stderr
    assert "algebraic loop platform.at -> probe.u -> probe.y -> platform.Fs" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    # the same component outside any cycle runs (its missing units are said, not refused)
    p = spec(ssd_edit=with_probe(faulty_fmu, ("platform.at", "probe.u")))
    r = cli_process(["run", p, "--stop-time", "0.01"], tmp_path, 600)
    exited_by_signal_after_finishing(r, True)
    assert r.returncode == 0 and "unit not checked" in r.stderr, r.stderr


def test_run_in_process_writes_the_fmi_runs_bytes_and_refuses_a_third_party_fmu(spec, tmp_path, faulty_fmu):
    outs = []
    for flags in ([], ["--in-process"]):
        out = tmp_path / f"ip{len(flags)}.csv"
        r = cli(["run", spec(), "--record", KOBE, "--stop-time", "2", "--out", out, *flags], tmp_path)
        assert r.returncode == 0, r.stderr
        outs.append(out.read_bytes())
    assert "real-time factor" in r.stdout and ", in-process, one compiled loop)" in r.stdout, r.stdout
    assert outs[0] == outs[1] and len(outs[0]) > 50_000
    p = spec(ssd_edit=with_probe(faulty_fmu, ("platform.xa", "probe.u")))
    r = cli(["run", p, "--stop-time", "0.01", "--in-process"], tmp_path)
    assert r.returncode == 2 and "probe" in r.stderr and "cannot run in-process" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_a_third_party_fmu_raising_in_do_step_stops_the_run_cleanly(spec, tmp_path, faulty_fmu):
    out = tmp_path / "raise.csv"
    p = spec(ssd_edit=with_probe(faulty_fmu, ("platform.xa", "probe.u")))
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "-v", "run", str(p), "--stop-time", "0.2",
                        "--param", "probe.fail_at=0.05", "--out", str(out), "-q"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    exited_by_signal_after_finishing(r, "failed at" in r.stderr and out.with_suffix(".json").is_file())
    assert r.returncode == 3, r.stderr
    assert "component probe failed at t=0.05 s" in r.stderr and "sensor cable cut" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    for name in ("ground", "ctrl", "platform", "actuator", "probe"):  # every instance freed
        assert f"[{name}] freed" in r.stderr, (name, r.stderr)
    meta, d = _partial(out)
    assert meta["t_end"] == pytest.approx(0.05) and meta["steps"] == 200 and "sensor cable cut" in meta["reason"]
    assert d["time"][-1] == pytest.approx(0.05) and d.size == meta["rows"]


def _partial(out):
    meta = json.loads(out.with_suffix(".json").read_text())
    part = out.with_name(out.stem + ".partial.csv")
    assert meta["complete"] is False and not out.exists() and part.is_file()
    return meta, read_csv(part)


def test_end_stop_hit_stops_the_run_and_keeps_a_partial_result(spec, tmp_path):
    """Through FMI and in-process (where a row's set, step and get are one call) alike: the same
    message, the same time, the same partial rows."""
    got = []
    for path in ([], ["--in-process"]):
        out = tmp_path / f"stop{len(path)}.csv"
        # a reference three times the stroke: the table must run into its stops
        r = cli(["run", spec(), "--record", KOBE, "--param", "ground.stroke_limit=0.3", "--param", "ground.scale=1",
                 "--out", out] + path, tmp_path)
        assert r.returncode == 3, r.stderr
        assert "platform" in r.stderr and "end stop hit at t=" in r.stderr and "Traceback" not in r.stderr
        meta, d = _partial(out)
        assert "end stop" in meta["reason"]
        assert d["time"][-1] == pytest.approx(meta["t_end"], abs=1e-9)
        assert np.max(np.abs(d["platform.xa"])) > 0.075
        got.append((r.stderr.strip().splitlines()[-1], meta["reason"], meta["t_end"], d))
    (msg_f, why_f, t_f, d_f), (msg_i, why_i, t_i, d_i) = got
    assert (msg_f, why_f, t_f) == (msg_i, why_i, t_i)
    assert d_f.dtype.names == d_i.dtype.names and all(np.array_equal(d_f[n], d_i[n]) for n in d_f.dtype.names)


def test_state_turning_non_finite_is_named(spec, tmp_path):
    out = tmp_path / "nan.csv"
    # an explicit integrator asked to step a 16 kHz base mode at 4 kHz: it blows up
    r = cli(["run", spec(), "--stop-time", "1", "--param", "platform.kb=1e13", "--param", "platform.h_max=1",
             "--param", "platform.halt_on_end_stop=false", "--out", out], tmp_path)
    assert r.returncode == 3, r.stderr
    assert re.search(r"component (actuator|platform) failed at t=[0-9.]+ s", r.stderr), r.stderr
    assert "non-finite" in r.stderr and "Traceback" not in r.stderr, r.stderr
    meta, d = _partial(out)
    assert meta["t_end"] < 1.0 and "non-finite" in meta["reason"]


def _interrupted_run(spec, out, sig, cwd, group=False, extra=()):
    """Run Kobe to ``out`` and send ``sig`` once some rows are written, to the run's process or (as a
    terminal's Ctrl-C does) to its whole process group: (exit code, stderr, partial file)."""
    p = subprocess.Popen([sys.executable, "-m", "shakefmu.cli", "run", str(spec), "--record", str(KOBE),
                          "--out", str(out), "-q", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=cwd, start_new_session=group)
    part = out.with_name(out.stem + ".partial.csv")
    t0 = time.time()
    while not (part.is_file() and part.stat().st_size > 100_000) and time.time() - t0 < 120:
        time.sleep(0.2)
    if group:
        os.killpg(p.pid, sig)
    else:
        p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    exited_by_signal_after_finishing(subprocess.CompletedProcess(p.args, p.returncode, "", err),
                                     "interrupted" in err and out.with_suffix(".json").is_file())
    return p.returncode, err, part


@pytest.mark.parametrize("path", [(), ("--in-process",)], ids=["fmi", "compiled-loop"])
def test_ctrl_c_leaves_a_partial_result(spec, tmp_path, path):
    """Ctrl-C reaches the CSV's writer process too (shakefmu.cosim.csv_writer): every row the run
    recorded is in the partial file, as many as the sidecar says; in-process too, where the ticks
    run in the compiled loop and Ctrl-C is taken between its calls."""
    out = tmp_path / "int.csv"
    rc, err, _ = _interrupted_run(spec(), out, signal.SIGINT, tmp_path, group=True, extra=path)
    assert rc == 130, err
    assert "interrupted" in err and "Traceback" not in err
    meta, d = _partial(out)
    assert 0 < meta["t_end"] < 150 and d.size > 100
    assert d.size == meta["rows"] and d["time"][-1] == pytest.approx(meta["t_end"])


def test_same_run_twice_is_byte_identical(spec, tmp_path):
    p = spec()
    outs = []
    for k in (1, 2):
        out = tmp_path / f"det{k}.csv"
        r = cli(["run", p, "--record", KOBE, "--stop-time", "3", "--out", out], tmp_path)
        assert r.returncode == 0, r.stderr
        outs.append(out.read_bytes())
    assert outs[0] == outs[1] and len(outs[0]) > 100_000


def test_step_exception_inside_an_fmu_is_logged_and_refused_not_raised():
    """The runtime every FMU shares: an exception in the model's step becomes an error message with the
    time and an fmi2Discard, never an exception into pythonfmu."""
    from shakefmu.fmi.runtime import ShakeSlave, Var
    msgs = []

    class Boom(ShakeSlave):
        VARIABLES = [Var("x", "output", "m", "x", attr="o_x")]
        o_x = 0.0

        def setup(self):
            pass

        def step(self, t, h):
            raise ZeroDivisionError("model blew up")

        def is_finite(self):
            return True

        def log(self, msg, status=None, category=None, debug=False):
            msgs.append(msg)

    b = Boom(instance_name="boom", resources=None, visible=False)
    b.exit_initialization_mode()
    assert b.do_step(0.5, 1e-3) is False
    assert any("t=0.5 s" in m and "ZeroDivisionError" in m and "model blew up" in m for m in msgs), msgs


def test_stop_time_past_the_record_is_refused_with_the_runs_size(spec, tmp_path):
    """100000 s on the 40 s Kobe record would be 400 million steps and hundreds of GB: refused before
    anything runs, with those numbers and the way to ask for it anyway."""
    r = cli(["run", spec(), "--record", KOBE, "--stop-time", "100000", "--out", tmp_path / "long.csv"], tmp_path)
    assert r.returncode == 2, r.stderr
    assert "past the end of kobe_1995_RSN1106_KJM000" in r.stderr, r.stderr
    assert "400,000,000 steps" in r.stderr and "GB of CSV" in r.stderr and "--allow-beyond-record" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "long.partial.csv").exists()


def test_a_run_past_its_record_runs_when_allowed(spec, tmp_path):
    """A 0.5 s record (3.5 s with the rest around it): 4 s refused, and run when asked for."""
    rec = tmp_path / "short.AT2"
    rec.write_text(HEAD + "NPTS=  100, DT= .0050 SEC\n" + "\n".join(f"{0.01 * np.sin(k / 5):.6e}" for k in range(100))
                   + "\n")
    r = cli(["run", spec(), "--record", rec, "--stop-time", "4", "--out", tmp_path / "a.csv"], tmp_path)
    assert r.returncode == 2 and "past the end of short (3.5 s" in r.stderr, r.stderr
    r = cli(["run", spec(), "--record", rec, "--stop-time", "4", "--allow-beyond-record", "--out",
             tmp_path / "a.csv"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert read_csv(tmp_path / "a.csv")["time"][-1] == pytest.approx(4.0)


def test_a_shipped_record_is_found_by_name_and_a_wrong_name_gets_the_list(spec, tmp_path):
    r = cli(["run", spec(), "--record", "elcentro_1940_RSN6_I-ELC180", "--stop-time", "0.5", "--out",
             tmp_path / "e.csv"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert read_csv(tmp_path / "e.csv")["time"][-1] == pytest.approx(0.5)
    # the record is scaled to the table's limits: said on the console and kept in the sidecar
    f = json.loads((tmp_path / "e.json").read_text())["record_factor"]["ground.factor"]
    assert 0.0 < f < 1.0 and f"ground scaled the record by {f:.3g}" in r.stdout, (f, r.stdout)
    r = cli(["run", spec(), "--record", "elcentro_1904", "--stop-time", "0.5"], tmp_path)
    assert r.returncode == 2 and "no shipped record of that name" in r.stderr, r.stderr
    assert "did you mean elcentro_1940_RSN6_I-ELC180" in r.stderr and "kobe_1995_RSN1106_KJM000" in r.stderr


def test_sigterm_keeps_the_previous_result_and_marks_the_partial_one(spec, tmp_path):
    """A job scheduler's SIGTERM ends the run as Ctrl-C does: the previous complete CSV of that name
    is still there, untouched; the new rows are in the .partial.csv, and the sidecar says so."""
    out = tmp_path / "term.csv"
    r = cli(["run", spec(), "--record", KOBE, "--stop-time", "0.5", "--out", out], tmp_path)
    assert r.returncode == 0, r.stderr
    before = out.read_bytes()
    rc, err, part = _interrupted_run(spec(), out, signal.SIGTERM, tmp_path)
    assert rc == 143, err
    assert "interrupted by SIGTERM" in err and "Traceback" not in err
    assert out.read_bytes() == before
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["complete"] is False and meta["file"] == part.name and "SIGTERM" in meta["reason"]
    d = read_csv(part)
    assert 0 < meta["t_end"] < 150 and d.size == meta["rows"] and d["time"][-1] == pytest.approx(meta["t_end"])


@pytest.mark.slow
def test_a_shipped_system_runs_by_name_outside_a_checkout(tmp_path, monkeypatch):
    """Without a checkout (a plain install) a shipped system's name writes its spec into the user
    cache, its FMUs are built next to it on the first run, and a wrong name gets the closest ones."""
    from shakefmu.errors import SpecError
    from shakefmu.catalogue import system_spec
    monkeypatch.setenv("SHAKEFMU_CACHE_DIR", str(tmp_path / "cache"))
    ssd = system_spec("uniaxial_attc", checkout=tmp_path / "not_a_checkout")
    assert ssd.is_file() and (tmp_path / "cache") in ssd.parents
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "run", str(ssd), "--stop-time", "0.25", "--out",
                        str(tmp_path / "r.csv"), "-q"], capture_output=True, text=True, cwd=tmp_path, timeout=900,
                       env={**__import__("os").environ, "SHAKEFMU_CACHE_DIR": str(tmp_path / "cache")})
    assert r.returncode == 0, r.stderr[-2000:]
    assert (ssd.parent.parent / "fmus" / "ATTC.fmu").is_file()
    assert read_csv(tmp_path / "r.csv")["time"][-1] == pytest.approx(0.25)
    with pytest.raises(SpecError, match="did you mean uniaxial_attc"):
        system_spec("uniaxial_atc")
    r = cli(["run", "uniaxial_atc", "--stop-time", "0.25"], tmp_path)
    assert r.returncode == 2 and "no shipped system of that name" in r.stderr and "Traceback" not in r.stderr


def test_records_and_systems_list_one_name_a_line_then_details(tmp_path):
    from shakefmu.signals.at2 import shipped_records
    from shakefmu.catalogue import SYSTEMS
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "records"], capture_output=True, text=True,
                       cwd=tmp_path, timeout=300)
    assert r.returncode == 0 and r.stdout.split() == [p.stem for p in shipped_records()], r.stderr
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "records", "--details"], capture_output=True,
                       text=True, cwd=tmp_path, timeout=300)
    names, _, details = r.stdout.partition("\n\n")
    assert names.split() == [p.stem for p in shipped_records()] and "PGA [g]" in details
    assert re.search(r"elcentro_1940_RSN6_I-ELC180\s+53\.72\s+0\.0100\s+0\.28", details), details
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "systems"], capture_output=True, text=True,
                       cwd=tmp_path, timeout=300)
    assert r.returncode == 0 and r.stdout.split() == list(SYSTEMS), r.stderr


def test_a_campaign_without_dask_says_which_extra_to_install(tmp_path, monkeypatch):
    """dask.distributed is the campaigns' extra, not a core dependency: without it a sweep says how to
    get it, and nothing else needs it."""
    from shakefmu.errors import ConfigurationError
    from shakefmu.campaigns import load_campaign, sweep
    camp = tmp_path / "c.yaml"
    camp.write_text("name: c\nsystems: [uniaxial_attc]\nrecords: [kobe_1995_RSN1106_KJM000]\nstop_time: 1\n")
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if not installed
    c = load_campaign(camp, specs_dir=ROOT / "system_specs")
    with pytest.raises(ConfigurationError, match=r"pip install 'shakefmu\[campaigns\]'"):
        sweep(c, tmp_path / "out")
    assert not (tmp_path / "out" / "results.csv").exists()
