"""Drive iteration end to end: a drive of the reference replays the run bit for bit (through FMI and
in-process, uniaxial and 6-DOF); on a table without sensor noise, whose error all repeats, the
iteration takes most of it away; with noise, what does not repeat is measured and left alone;
bad input is refused by name."""
import json

import numpy as np
import pytest

from helpers import cli_main
from shakefmu.cosim.execution import run_system
from shakefmu.errors import ConfigurationError
from shakefmu.signals.drive import SIXDOF, UNIAXIAL, Drive, read_drive, write_drive
from shakefmu.studies.iterate import iterate

RANDOM = {"ground.signal": 1, "ground.length": 2.0, "ground.amplitude": 1.0}
QUIET = {"platform.noise_at": 0.0, "platform.noise_xa": 0.0}


def _drive_of_reference(spec, params, stop, dofs, src):
    sfx = [f"_{d}" if d else "" for d in dofs]
    cols = [f"{src}.{q}_ref{s}" for q in "avd" for s in sfx]
    r = run_system(spec, params=params, stop_time=stop, columns=cols, record_every=2, csv=False, in_process=True,
                   progress=False, build=False).recorder
    a, v, d = (np.column_stack([r[f"{src}.{q}_ref{s}"] for s in sfx]) for q in "avd")
    return Drive(2000.0, a, v, d, a, dofs, {"iteration": 0})


@pytest.mark.parametrize("system, params, stop, dofs, src", [
    ("uniaxial_attc", RANDOM, 1.0, UNIAXIAL, "ground"),
    ("sixdof_adc", {"ref.signal": 1, "ref.dof": 0, "ref.length": 1.0}, 0.2, SIXDOF, "ref"),
], ids=["uniaxial", "6-DOF"])
@pytest.mark.parametrize("in_process", [False, True], ids=["fmi", "in-process"])
def test_a_drive_of_the_reference_replays_the_run_bit_for_bit(specs, tmp_path, system, params, stop, dofs, src,
                                                              in_process):
    spec = specs / f"{system}.ssd"
    # the drive a little longer than the runs: their preview outputs look past the stop time
    path = write_drive(tmp_path / "d.csv", _drive_of_reference(spec, params, stop + 0.05, dofs, src))
    runs = [run_system(spec, params=params, stop_time=stop, csv=False, in_process=in_process, progress=False,
                       build=False, **kw) for kw in ({}, {"drive": path})]
    a, b = (r.recorder for r in runs)
    assert a.columns == b.columns and a.data.shape == b.data.shape and a.data.shape[0] > 100
    assert np.array_equal(a.data, b.data)
    whole = run_system(spec, drive=path, csv=False, in_process=True, progress=False, build=False, columns=[])
    assert whole.info.t_end == pytest.approx(stop + 0.05)  # by default the drive's length is the run's


@pytest.mark.parametrize("amplitude, frf, first", [(0.1, "linear", 0.25), (1.0, "auto", 0.5)],
                         ids=["small: the linear model", "large: each run's own FRF"])
def test_iterating_a_table_without_noise_takes_its_error_away(specs, tmp_path, amplitude, frf, first):
    # DFCS on a noise-free plant: its error on a random reference all repeats from run to run. At
    # 0.1 m/s2 RMS the table is the linear model and its inverse takes most of the error at once; at
    # 1 m/s2 the oil column has moved (the model would diverge at 40 Hz) and each run's own H1 is used
    params = {**RANDOM, **QUIET, "ground.amplitude": amplitude}
    it = iterate(specs / "uniaxial_dfcs.ssd", None, iterations=2, gain=1.0, out_dir=tmp_path, params=params,
                 stop_time=5.0, frf=frf)
    n = [x[0] for x in it.nrms_pct]
    assert it.random_pct == [0.0] and it.floor_pct == 0.0  # without noise two runs are one
    # a single pass with an error to take away (measured, small: 0.94 % -> 0.18 % -> 0.063 %, DFCS as
    # designed from the compensated 0.08 V model)
    assert n[0] > 0.5 and n[1] < first * n[0] and n[2] < 0.8 * n[1], n
    assert np.allclose(it.true_nrms_pct, n)
    assert ("H1" in it.frf) == (frf == "auto")
    assert it.best_run == 2 and it.gains == [None, 1.0, 1.0]  # every run better: the gain kept
    # the last drive is a file that replays that run: the same error again
    d = read_drive(it.drives[-1])
    assert d.meta["iteration"] == 2 and d.meta["controller"] == "DFCS"
    r = run_system(specs / "uniaxial_dfcs.ssd", drive=it.drives[-1], params=QUIET, columns=["platform.at_m"],
                   record_every=2, csv=False, in_process=True, progress=False, build=False).recorder
    from shakefmu.metrics.tracking import tracking_metrics
    assert tracking_metrics(d.target[:, 0], r["platform.at_m"], 2000.0)["nrms_pct"] == pytest.approx(n[2], rel=1e-12)
    # and 'run --drive' scores it against the drive's target, not against the drive it plays
    args = ["run", specs / "uniaxial_dfcs.ssd", "--drive", it.drives[-1], "--in-process", "--json", tmp_path / "m.json",
            "--out", tmp_path / "replay.csv", "-q"] + [a for k, v in QUIET.items() for a in ("--param", f"{k}={v}")]
    c = cli_main(args, tmp_path)
    assert c.returncode == 0, c.stderr
    assert "the drive's target" in c.stdout
    assert json.loads((tmp_path / "m.json").read_text())["nrms_pct"] == pytest.approx(n[2], rel=1e-9)


def test_with_noise_what_does_not_repeat_is_measured_and_left_alone(specs, tmp_path):
    # the shipped noise: the accelerometer floor and the non-repeatable part are measured, and the
    # iteration does not chase one run's noise (it ends no worse than the single pass)
    it = iterate(specs / "uniaxial_attc.ssd", None, iterations=1, gain=1.0, out_dir=tmp_path, params=RANDOM,
                 stop_time=5.0)
    assert 0 < it.floor_pct < it.nrms_pct[0][0]
    assert it.random_pct[0] == pytest.approx(it.floor_pct, rel=0.2)  # ATTC's random error: its accelerometer
    assert it.nrms_pct[1][0] < 1.05 * it.nrms_pct[0][0]
    assert it.seeds == [1, 2] and it.best_run == int(np.argmin([x[0] for x in it.nrms_pct]))


@pytest.mark.slow
def test_iterating_the_sixdof_table_without_noise_lowers_every_translation(specs, tmp_path):
    quiet = {"ref.signal": 1, "ref.dof": 1, "ref.length": 1.5, "platform.noise_xa": 0.0, "platform.noise_aa": 0.0}
    it = iterate(specs / "sixdof_adc.ssd", None, iterations=1, gain=1.0, out_dir=tmp_path, params=quiet,
                 stop_time=4.5)
    assert it.frf == "linear model" and it.random_pct[0] == 0.0
    x0, x1 = it.nrms_pct[0][0], it.nrms_pct[1][0]
    assert x0 > 1.0 and x1 < 0.3 * x0, it.nrms_pct
    with pytest.raises(ConfigurationError, match="cuts the reference, which is 4.5 s long"):
        iterate(specs / "sixdof_adc.ssd", None, iterations=1, out_dir=tmp_path, params=quiet, stop_time=3.0)


@pytest.mark.parametrize("args, words", [
    (["iterate", "uniaxial_attc", "--gain", "0"], ["--gain", "(0, 1.5]"]),
    (["iterate", "uniaxial_attc", "--iterations", "0"], ["--iterations", ">= 1"]),
    (["iterate", "uniaxial_attc", "--all", "--gain", "2"], ["--gain", "(0, 1.5]"]),
    (["iterate", "uniaxial_attc", "--record", "nowhere_1999"], ["nowhere_1999"]),
    (["run", "uniaxial_attc", "--drive", "nowhere.csv"], ["drive file not found", "nowhere.csv"]),
    (["run", "uniaxial_attc", "--drive", "d.csv", "--record", "kobe_1995_RSN1106_KJM000"], ["give one of them"]),
    (["run", "sixdof_adc", "--drive", "d.csv"], ["uniaxial drive", "no GroundMotion"]),
], ids=["gain", "iterations", "gain, every record", "record", "no drive file", "drive and record", "wrong kind of drive"])
def test_bad_iteration_input_is_refused_by_name(specs, tmp_path, args, words):
    write_drive(tmp_path / "d.csv", Drive(2000.0, *(np.zeros((10, 1)),) * 4, UNIAXIAL))
    args = [str(specs / f"{a}.ssd") if a in ("uniaxial_attc", "sixdof_adc") else a for a in args]
    r = cli_main(args + ["-q"], tmp_path)
    assert r.returncode == 2, r.stderr
    assert all(w in r.stderr for w in words), r.stderr
    assert "Traceback" not in r.stderr
