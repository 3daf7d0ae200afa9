"""The compiled model kernels: the same numbers as the same source uncompiled, a cache that an FMU
unpacked anywhere finds, and a log that says which path a run took."""
import csv
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from tests.conftest import PKG_RECORDS, ROOT

RECORD = PKG_RECORDS / "elcentro_1940_RSN6_I-ELC180.AT2"  #: strong shaking from 1.5 s on


def _run(specs, spec, out, env_extra, seconds=5.0):
    env = dict(os.environ, **env_extra)
    record = ["--record", str(RECORD)] if spec.startswith("uniaxial") else [
        "--param", f"ref.record_x={RECORD}", "--param", f"ref.record_y={RECORD.with_name('elcentro_1940_RSN6_I-ELC180.AT2')}"]
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", "run", str(specs / f"{spec}.ssd")] + record + [
                        "--stop-time", str(seconds), "--every", "4", "--out", str(out), "-q"],
                       capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    with open(out) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], float)


@pytest.mark.parametrize("spec", ["uniaxial_attc", pytest.param("sixdof_adc", marks=pytest.mark.slow)])
def test_compiled_and_uncompiled_paths_give_the_same_earthquake_run(specs, spec, tmp_path):
    """5 s of El Centro 1940 through the built FMUs, with numba and with SHAKEFMU_JIT=0 (the
    source as it is): every recorded output agrees to 1e-12 of its own peak (they are bit-identical
    on this machine; the bound allows a libm that rounds a last bit differently)."""
    cols, a = _run(specs, spec, tmp_path / "jit.csv", {})
    cols0, b = _run(specs, spec, tmp_path / "nojit.csv", {"SHAKEFMU_JIT": "0"})
    assert cols == cols0 and a.shape == b.shape and a.shape[0] > 1000
    scale = np.maximum(np.max(np.abs(a), axis=0), 1e-300)
    rel = np.max(np.abs(a - b), axis=0) / scale
    worst = int(np.argmax(rel))
    assert rel[worst] <= 1e-12, (cols[worst], rel[worst])
    # and the run moved: a comparison of two resting tables would prove nothing
    assert np.max(np.abs(a[:, cols.index("platform.at" if spec.startswith("uniaxial") else "platform.a_x")])) > 1.0


def _probe(code, env_extra, cwd, *args):
    env = dict(os.environ, **env_extra)
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, cwd=cwd,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


WARM = "from shakefmu.models import jit as _jit; _jit.warm(print); print(_jit.status())"


@pytest.mark.slow
def test_an_fmu_unpacked_anywhere_loads_the_kernels_its_build_compiled(fmu_dir, tmp_path):
    """numba keys its own cache by the source's path and time, which every unpacking of an FMU changes;
    shakefmu keys it by content. The first run of an FMU compiles its bundle's kernels; the same FMU
    unpacked to another folder, in another process, compiles nothing (the cache files are not
    rewritten) and gives the same numbers. The installed package keeps its own entries."""
    cache = tmp_path / "cache"
    step = ("import sys; from fmpy import simulate_fmu; "
            "r = simulate_fmu(sys.argv[1], stop_time=0.01, output_interval=2.5e-4, start_values={'u': 1.0}); "
            "print(float(r['Fa'][-1]))")
    forces, stamps = [], []
    for k in range(2):
        where = tmp_path / f"unpacked{k}"
        zipfile.ZipFile(fmu_dir / "HydraulicActuator.fmu").extractall(where)
        # fmpy runs an FMU from the folder it is unpacked in when given one
        out = _probe(step + "", {"SHAKEFMU_CACHE_DIR": str(cache)}, tmp_path, str(where))
        forces.append(float(out.split()[-1]))
        files = sorted((cache / "numba").rglob("*.nbc"))
        stamps.append({f: f.stat().st_mtime_ns for f in files})
    assert forces[0] == forces[1] and forces[0] != 0.0
    assert stamps[0] and stamps[1] == stamps[0], "the second unpacking compiled again"
    dirs = {f.parent.name.split("-")[0] for f in stamps[0]}
    assert dirs and all(d.startswith("sfmu_") for d in dirs), dirs
    # the installed package: compiled on its first warm-up, loaded on the next
    out = _probe(WARM, {"SHAKEFMU_CACHE_DIR": str(cache)}, tmp_path)
    assert "compiling the model kernels" in out and "models compiled with numba" in out
    assert "compiling" not in _probe(WARM, {"SHAKEFMU_CACHE_DIR": str(cache)}, tmp_path)
    assert any(f.parent.name.startswith("shakefmu.models.") for f in (cache / "numba").rglob("*.nbc"))


def test_a_system_uses_only_the_kernel_modules_of_its_components():
    """What a run compiles is found from the adapters it instantiates: the 6-DOF ADC system needs no
    uniaxial platform or ATTC kernels, the uniaxial ATTC system no 6-DOF ones."""
    import importlib
    from shakefmu.fmus import ADAPTERS
    from shakefmu.models import jit

    def used(*models):
        return {m.removeprefix("shakefmu.") for m in
                jit.modules_used(importlib.import_module(f"shakefmu.fmus.{ADAPTERS[n]}") for n in models)}
    six = used("ADC", "SixDofMotion", "SixDofPlatform", "HydraulicActuator")
    uni = used("ATTC", "GroundMotion", "UniaxialPlatform", "HydraulicActuator")
    assert {"models.sixdof", "models.hydraulics", "signals.reference"} <= six
    assert not six & {"models.uniaxial", "control.attc"}, six
    assert {"models.uniaxial", "control.attc", "models.hydraulics", "signals.reference"} <= uni
    assert "models.sixdof" not in uni, uni
    # every kernel module a run could need is one warm() compiles without being told
    assert six | uni <= {m.__name__.removeprefix("shakefmu.") for m in jit.kernel_modules()} | {
        "models.sensors", "control.valve"}


TWO = ("from shakefmu.models import jit; import importlib, logging, sys\n"
       "logging.basicConfig(level=logging.DEBUG, stream=sys.stdout, format='%(message)s')\n"
       "mods = ['shakefmu.control.lti', 'shakefmu.signals.reference']\n"
       "for m in mods: importlib.import_module(m)\n"
       "if len(sys.argv) > 1: jit._CHILD = 'import sys; sys.exit(3)'  # a second process that fails\n"
       "print(jit._split(mods)); jit.warm(print, mods)")


def _cache_files(cache):
    return sorted(f.relative_to(cache).as_posix() for f in (cache / "numba").rglob("*") if f.is_file())


@pytest.mark.parametrize("child", ["compiles", "fails"])
def test_a_cold_compile_in_two_processes_fills_the_cache_one_process_does(tmp_path, child):
    """A cold compile of two modules: one here, one in a second process; with the second process
    failing, this one compiles both. Either way the cache holds what one process alone writes
    (SHAKEFMU_JIT_PROCESSES=1), and the next warm-up compiles nothing."""
    args = ["fail"] if child == "fails" else []
    out = _probe(TWO, {"SHAKEFMU_CACHE_DIR": str(tmp_path / "two")}, tmp_path, *args)
    assert "in two processes" in out and "compiled in" in out, out
    said = "shakefmu.signals.reference compiled in a second process" if child == "compiles" else \
        "the kernel compile of shakefmu.signals.reference in a second process failed (3)"
    assert said in out, out
    one = _probe(TWO, {"SHAKEFMU_CACHE_DIR": str(tmp_path / "one"), "SHAKEFMU_JIT_PROCESSES": "1"}, tmp_path)
    assert "compiling the model kernels" in one and "in two processes" not in one, one
    assert _cache_files(tmp_path / "two") == _cache_files(tmp_path / "one") != []
    again = _probe(TWO, {"SHAKEFMU_CACHE_DIR": str(tmp_path / "two")}, tmp_path)
    assert "compiling" not in again, again


@pytest.mark.slow
@pytest.mark.parametrize("spec, uses, not_used, path", [
    ("sixdof_adc", {"models.sixdof", "control.sixdof"}, {"models.uniaxial", "control.attc"}, "fmi"),
    ("uniaxial_attc", {"models.uniaxial", "control.attc"}, {"models.sixdof", "control.sixdof"}, "fmi"),
    ("sixdof_adc", {"models.sixdof", "control.sixdof", "cosim.fused"}, {"models.uniaxial", "control.attc"},
     "in-process")])
def test_a_cold_first_run_compiles_once_what_its_fmus_use_and_says_so(specs, tmp_path, spec, uses, not_used, path):
    """With an empty kernel cache, ``shakefmu run`` of a shipped system through FMI compiles its FMUs'
    bundle only (not the installed package, which this run does not step), and only the modules
    those FMUs use, said on the progress line; the next run compiles nothing. In-process it compiles
    the installed package's modules those FMUs use and the compiled loop, and the run takes it."""
    env = dict(os.environ, SHAKEFMU_CACHE_DIR=str(tmp_path / "cache"))
    cmd = [sys.executable, "-m", "shakefmu.cli", "run", str(specs / f"{spec}.ssd"), "--stop-time", "0.01",
           "--out", str(tmp_path / "r.csv")] + (["--in-process"] if path == "in-process" else [])
    first = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert first.returncode == 0, first.stderr[-2000:]
    assert "compiling the model kernels" in first.stderr and "compiled in" in first.stderr, first.stderr[-2000:]
    dirs = {d.name.split("-")[0] for d in (tmp_path / "cache" / "numba").iterdir()}
    where = "sfmu_" if path == "fmi" else "shakefmu."
    assert dirs and all(d.startswith(where) for d in dirs), dirs
    if path == "in-process":
        assert "in-process, one compiled loop" in first.stdout, first.stdout
    mods = {d.split(".", 1)[1] for d in dirs}
    assert uses <= mods and not mods & not_used, mods
    again = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert again.returncode == 0 and "compiling" not in again.stderr, again.stderr[-2000:]


@pytest.mark.parametrize("jit, says", [("1", "models compiled with numba"),
                                       ("0", "models run uncompiled (SHAKEFMU_JIT=0)")])
def test_the_fmu_log_says_which_path_the_models_take(fmu_dir, tmp_path, jit, says):
    code = ("import sys; from fmpy import simulate_fmu\n"
            "msgs = []\n"
            "def logger(env, name, status, cat, msg): msgs.append(msg.decode())\n"
            "simulate_fmu(sys.argv[1], stop_time=0.001, debug_logging=True, logger=logger)\n"
            "print('\\n'.join(msgs))")
    r = subprocess.run([sys.executable, "-c", code, str(fmu_dir / "UniaxialPlatform.fmu")], capture_output=True,
                       text=True, env=dict(os.environ, SHAKEFMU_JIT=jit), cwd=tmp_path, timeout=600)
    assert says in r.stdout, (r.stdout[-2000:], r.stderr[-2000:])
