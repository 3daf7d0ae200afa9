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

pytestmark = pytest.mark.interop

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


# -- another machine: the build's Python gone, another CPython found by the launcher -----------------
def _cpython_candidates():
    """Installed CPythons >= 3.10 other than the one running the tests, another minor version first."""
    import glob
    import sys
    seen, found = {os.path.realpath(sys.executable)}, []
    paths = sorted(glob.glob("/root/.pyenv/versions/3.1[0-9]*/bin/python3")) + [
        shutil.which(f"python3.{m}") or "" for m in range(10, 15)] + ["/usr/bin/python3"]
    for p in paths:
        if p and os.path.isfile(p) and os.path.realpath(p) not in seen:
            seen.add(os.path.realpath(p))
            r = subprocess.run([p, "-c", "import sys, sysconfig; print(sys.version_info[:2] >= (3, 10) and "
                                "bool(sysconfig.get_config_var('Py_ENABLE_SHARED')), '%d.%d' % sys.version_info[:2])"],
                               capture_output=True, text=True)
            ok, _, ver = r.stdout.strip().partition(" ")
            if r.returncode == 0 and ok == "True":
                found.append((ver != "%d.%d" % sys.version_info[:2], p))
    return [p for _, p in sorted(found, key=lambda x: not x[0])]


@pytest.fixture(scope="module")
def other_python(tmp_path_factory):
    """(python3 of a venv, how it was made): a venv of another installed CPython with numpy and scipy
    from the package index; where no other CPython can get them, a venv of this interpreter that sees
    its packages (another executable and prefix all the same, the build's own path hidden below)."""
    import sys
    root = tmp_path_factory.mktemp("other_python")
    for base in _cpython_candidates():
        venv = root / f"venv{len(list(root.iterdir()))}"
        r = subprocess.run([base, "-m", "venv", str(venv)], capture_output=True, text=True)
        if r.returncode:
            continue
        r = subprocess.run([str(venv / "bin" / "python3"), "-m", "pip", "install", "-q", "numpy", "scipy"],
                           capture_output=True, text=True, timeout=900)
        if r.returncode == 0:
            return venv / "bin" / "python3", f"a venv of {base}"
    venv = root / "venv_same"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)], check=True)
    return venv / "bin" / "python3", f"a venv of {sys.executable} (no other CPython could get numpy/scipy)"


def _moved(fmu, dest):
    """The FMU unpacked as on another machine: the Python it was built with is not there."""
    root, md, vr = _unpack(fmu, dest)
    (root / "resources" / "launcher.txt").write_text("python=/nonexistent/build-machine/bin/python3\n")
    return root, md, vr


def _env(path, **extra):
    env = _clean_env()
    env.pop("SHAKEFMU_PYTHON", None)
    env.update(PATH=path, C_HOST_LOGGING="1", **extra)
    return env


def test_moved_fmu_runs_on_another_python_found_on_path(c_host, fmu_dir, tmp_path, other_python):
    """The build Python hidden, another CPython with numpy/scipy first on PATH: the launcher finds it,
    says so through the importer's logger, and the results are the Python host's bit for bit."""
    py, how = other_python
    root, md, vr = _moved(fmu_dir / "HydraulicActuator.fmu", tmp_path)
    ins, outs = {vr["u"]: 0.5, vr["va"]: 0.01}, [vr["Fa"], vr["pL"], vr["xv"]]
    args = [str(c_host), str(root / "binaries" / "linux64" / "HydraulicActuator.so"), (root / "resources").as_uri(),
            md.guid, str(STEPS), repr(H), "1", "1"] + [f"{k}={v!r}" for k, v in ins.items()] + ["--"] + [
            str(o) for o in outs]
    r = subprocess.run(args, capture_output=True, text=True, timeout=600, env=_env(f"{py.parent}:/usr/bin:/bin"))
    assert r.returncode == 0, (how, r.stderr[-2000:])
    taken = [ln for ln in r.stderr.splitlines() if "Python runtime:" in ln]
    assert taken and str(py.parent) in taken[0] and "python3 on PATH" in taken[0], (how, r.stderr)
    assert "/nonexistent/build-machine/bin/python3): not on this machine" in taken[0]
    # that venv has numpy and scipy only: the models run uncompiled, say so, and give the same numbers
    path = [ln for ln in r.stderr.splitlines() if "models run uncompiled" in ln]
    assert path and "numba is not importable in this Python" in path[0], (how, r.stderr)
    got = [float(x) for x in [ln for ln in r.stdout.splitlines() if ln.startswith("out 0 0 ")][0].split()[3:]]
    assert got == _python_host(fmu_dir / "HydraulicActuator.fmu", ins, outs) and got[0] != 0.0


def test_without_a_usable_python_instantiation_fails_with_the_reason_logged(c_host, fmu_dir, tmp_path):
    """Neither the build's Python nor a python3 on PATH: fmi2Instantiate returns NULL, and the reason,
    with every candidate tried, reaches the importer's logger as an error."""
    root, md, vr = _moved(fmu_dir / "HydraulicActuator.fmu", tmp_path)
    empty = tmp_path / "empty_path"
    empty.mkdir()
    r = subprocess.run([str(c_host), str(root / "binaries" / "linux64" / "HydraulicActuator.so"),
                        (root / "resources").as_uri(), md.guid, "10", repr(H), "1", "1", "--", str(vr["Fa"])],
                       capture_output=True, text=True, timeout=600, env=_env(str(empty)))
    assert r.returncode == 4, r.stderr  # c_host: instantiation failed
    logged = [ln for ln in r.stderr.splitlines() if ln.startswith("log [i0] status 3 logStatusError:")]
    assert logged, r.stderr
    assert "no usable Python runtime" in logged[0] and "python3 on PATH: none found" in logged[0]
    assert "not on this machine" in logged[0]


def test_shakefmu_python_naming_a_python_without_numpy_is_refused_with_the_reason(c_host, fmu_dir, tmp_path):
    import sys
    bare = tmp_path / "bare"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True)
    root, md, vr = _moved(fmu_dir / "HydraulicActuator.fmu", tmp_path / "fmu")
    r = subprocess.run([str(c_host), str(root / "binaries" / "linux64" / "HydraulicActuator.so"),
                        (root / "resources").as_uri(), md.guid, "10", repr(H), "1", "1", "--", str(vr["Fa"])],
                       capture_output=True, text=True, timeout=600,
                       env=_env("/usr/bin:/bin", SHAKEFMU_PYTHON=str(bare / "bin" / "python3")))
    assert r.returncode == 4, r.stderr
    logged = [ln for ln in r.stderr.splitlines() if ln.startswith("log [i0] status 3")]
    assert logged and "SHAKEFMU_PYTHON" in logged[0] and "lacks numpy and scipy" in logged[0], r.stderr
