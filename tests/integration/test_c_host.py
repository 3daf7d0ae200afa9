"""The FMUs in a plain C FMI host (no Python in the host program, nothing preloaded): the launcher
loads libpython and forwards to pythonfmu's wrapper; results equal the Python host's bit for bit;
several instances and 100 instantiate/free cycles run without a crash at exit."""
import os
import shutil
import subprocess
import zipfile

import pytest
from fmpy import read_model_description

from conftest import ROOT

STEPS, H = 400, 2.5e-4


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler on this machine: the C-host tests need cc or gcc")
    exe = tmp_path_factory.mktemp("host") / "c_host"
    r = subprocess.run([cc, "-O2", "-o", str(exe), str(ROOT / "tests" / "data" / "c_host.c"), "-ldl"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def _clean_env():
    """No PYTHONPATH / PYTHONHOME / LD_PRELOAD: what a C tool's process has."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "LD_PRELOAD")}


def _unpack(fmu, dest):
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return dest, md, vr


def _host(exe, root, md, ins, outs, instances=1, cycles=1, steps=STEPS, binary=None):
    binary = binary or root / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    args = [str(exe), str(binary), (root / "resources").as_uri(), md.guid, str(steps), repr(H), str(instances),
            str(cycles)] + [f"{k}={v!r}" for k, v in ins.items()] + ["--"] + [str(o) for o in outs]
    return subprocess.run(args, capture_output=True, text=True, env=_clean_env(), timeout=600)


def _python_host(fmu, ins, outs, steps=STEPS):
    from shakefmu.cosim.fmu import FMUInstance
    with FMUInstance("i0", fmu) as f:
        f.initialize(0.0, [])
        for n in range(steps):
            f.fmu.setReal(list(ins), list(ins.values()))
            f.fmu.doStep(n * H, H)
        return f.fmu.getReal(outs)


@pytest.mark.parametrize("name,inputs,outputs", [
    ("HydraulicActuator", {"u": 0.5, "va": 0.01}, ["Fa", "pL", "p1", "xv"]),
    ("UniaxialPlatform", {"Fa": 800.0}, ["xt", "vt", "xa_m", "at_m"]),  # numpy, seeded sensor noise
])
def test_c_host_runs_the_fmu_as_the_python_host_does(c_host, fmu_dir, tmp_path, name, inputs, outputs):
    root, md, vr = _unpack(fmu_dir / f"{name}.fmu", tmp_path)
    ins = {vr[k]: v for k, v in inputs.items()}
    outs = [vr[k] for k in outputs]
    r = _host(c_host, root, md, ins, outs)
    assert r.returncode == 0, r.stderr[-2000:]
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("out 0 0 ")][0]
    got = [float(x) for x in line.split()[3:]]
    want = _python_host(fmu_dir / f"{name}.fmu", ins, outs)
    assert got == want and any(abs(x) > 0 for x in got), (got, want)


def test_pythonfmu_binary_alone_does_not_load_in_a_c_host(c_host, fmu_dir, tmp_path):
    """Why the launcher is there: pythonfmu's wrapper is not linked against libpython."""
    root, md, vr = _unpack(fmu_dir / "HydraulicActuator.fmu", tmp_path)
    wrapper = root / "binaries" / "linux64" / "HydraulicActuator_pythonfmu.so"
    r = _host(c_host, root, md, {}, [vr["Fa"]], binary=wrapper)
    assert r.returncode == 3 and "undefined symbol" in r.stderr, r.stderr


def test_many_instances_and_cycles_in_one_process(c_host, fmu_dir, tmp_path):
    """Three instances at a time, 100 instantiate/free cycles: all equal, flat memory, and a clean exit
    (pythonfmu 0.7 alone corrupts the heap at exit after some tens of cycles: a destructor-order bug
    the launcher works around)."""
    root, md, vr = _unpack(fmu_dir / "HydraulicActuator.fmu", tmp_path)
    rss = {}
    for cycles in (10, 100):
        r = _host(c_host, root, md, {vr["u"]: 0.3}, [vr["Fa"], vr["pL"]], instances=3, cycles=cycles, steps=20)
        assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
        lines = r.stdout.splitlines()
        outs = {ln.split(" ", 3)[3] for ln in lines if ln.startswith("out ")}
        assert len([ln for ln in lines if ln.startswith("out ")]) == 3 * cycles
        assert len(outs) == 1, outs
        rss[cycles] = int([ln for ln in lines if ln.startswith("maxrss_kb ")][0].split()[1])
    # no leak worth the name: 270 more instances cost well under 2 MB (pythonfmu 0.7 alone re-creates
    # and keeps the FMU's class per instance, about 20 kB each, 5.5 MB here)
    assert rss[100] - rss[10] < 2048, rss
