"""Every built FMU: fmpy validation, default experiment, standalone runtime, state, errors."""
import json
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description

from conftest import exited_by_signal_after_finishing
from shakefmu.fmus import ADAPTERS

NAMES = sorted(ADAPTERS)


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_cli_reports_no_problem(fmu_dir, name):
    r = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmu_dir / f"{name}.fmu")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "No problems found" in r.stdout


@pytest.mark.parametrize("name", NAMES)
def test_units_and_dependencies_declared(fmu_dir, name):
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    reals = [v for v in md.modelVariables if v.type == "Real" and v.causality in ("input", "output")]
    assert reals and all(v.unit for v in reals), "every Real signal carries a unit"
    assert len(md.outputs) == sum(v.causality == "output" for v in md.modelVariables)
    assert md.initialUnknowns
    for u in md.outputs:
        assert u.dependencies is not None, f"{u.variable.name} must declare its dependencies"
    if name == "UniaxialPlatform":
        deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
        assert deps["at"] == {"Fa", "Fs"} and deps["xa"] == set() and deps["va"] == set()
    if name == "HydraulicActuator":
        assert all(not u.dependencies for u in md.outputs)  # force is a state: no feedthrough


def _fmpy_cli_simulate(path, tmp_path):
    out = tmp_path / f"{path.stem}.csv"
    r = subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(path), "--output-file", str(out)],
                       capture_output=True, text=True)
    return r, out


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_simulate_default_experiment(fmu_dir, tmp_path, name):
    r, out = _fmpy_cli_simulate(fmu_dir / f"{name}.fmu", tmp_path)
    from fmpy.util import read_csv
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    stop = float(md.defaultExperiment.stopTime)
    done = out.is_file() and abs(read_csv(out)["time"][-1] - stop) < 1e-9
    exited_by_signal_after_finishing(r, done)
    assert r.returncode == 0, r.stderr
    data = read_csv(out)
    assert data["time"][-1] == pytest.approx(stop)
    for n in data.dtype.names:
        assert np.all(np.isfinite(data[n]))
    if name == "GroundMotion":  # plays the bundled Kobe record by default
        assert np.max(np.abs(data["a_ref"])) > 0.1


_BLOCKER = r'''
import importlib.abc, sys
BLOCK = {"shakefmu", "control", "matplotlib", "slycot", "tqdm", "dask", "pythonfmu"}
FMU_DIRS = []
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        # as if these were not installed: only a copy inside an FMU can be imported
        if path is None and name in BLOCK:
            from importlib.machinery import PathFinder
            inside = [str(p) for p in sys.path if any(str(p).startswith(d) for d in FMU_DIRS)]
            spec = PathFinder.find_spec(name, inside)
            if spec is None:
                raise ImportError(f"{name} is not available in this environment")
            return spec
        return None
sys.meta_path.insert(0, Blocker())
import json, tempfile, fmpy
from fmpy import extract, simulate_fmu
res = {}
for path in sys.argv[1:]:
    d = extract(path, unzipdir=tempfile.mkdtemp())
    FMU_DIRS.append(str(d))
    # 0.5 ms: the control rate the controllers are made for (ADC refuses a roll-off above Nyquist)
    r = simulate_fmu(d, stop_time=0.05, output_interval=5e-4, debug_logging=True,
                     logger=lambda *a: print(a, file=sys.stderr))
    res[path] = float(r["time"][-1])
mods = sorted(m for m in sys.modules if m.split(".")[0] in BLOCK)
print(json.dumps({"res": res, "mods": mods, "scipy_signal": "scipy.signal" in sys.modules}), flush=True)
'''


def test_fmus_run_without_shakefmu_or_its_design_libraries(fmu_dir, tmp_path):
    """A Python with numpy/scipy (and fmpy as host) only: the FMUs use their bundled code. Their default
    experiments do not import scipy.signal either (0.8-1.3 s of an initialization, shakefmu.control.lti)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, "-c", _BLOCKER] + [str(fmu_dir / f"{n}.fmu") for n in NAMES],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    lines = r.stdout.strip().splitlines()
    exited_by_signal_after_finishing(r, bool(lines) and lines[-1].startswith("{"))
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(lines[-1])
    assert all(abs(t - 0.05) < 1e-9 for t in out["res"].values())
    assert "shakefmu" not in out["mods"] and "control" not in out["mods"]
    assert not out["scipy_signal"]


_CLEAN_RUN = r'''
import json, sys
from fmpy import simulate_fmu
try:
    import shakefmu  # noqa: F401
    clean = False
except ImportError:
    clean = True
res = {}
for path in sys.argv[1:]:
    # 0.5 ms: the control rate the controllers are made for
    r = simulate_fmu(path, stop_time=0.05, output_interval=5e-4)
    res[path] = [float(r["time"][-1]), all(bool(abs(r[n]).max() < 1e300) for n in r.dtype.names)]
print(json.dumps({"clean": clean, "res": res}), flush=True)
'''


@pytest.mark.interop
def test_fmus_run_in_a_clean_venv_with_only_numpy_scipy_and_fmpy(fmu_dir, tmp_path):
    """A new virtual environment with numpy, scipy and fmpy installed, nothing else (the versions of
    this environment, so pip takes them from its cache): every FMU runs there."""
    import fmpy
    import numpy
    import scipy
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, capture_output=True)
    py = venv / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                        f"numpy=={numpy.__version__}", f"scipy=={scipy.__version__}", f"fmpy=={fmpy.__version__}"],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    r = subprocess.run([str(py), "-c", _CLEAN_RUN] + [str(fmu_dir / f"{n}.fmu") for n in NAMES],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=900)
    lines = r.stdout.strip().splitlines()
    exited_by_signal_after_finishing(r, bool(lines) and lines[-1].startswith("{"))
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(lines[-1])
    assert out["clean"], "shakefmu is importable in the clean venv"
    assert len(out["res"]) == len(NAMES)
    for path, (t_end, finite) in out["res"].items():
        assert abs(t_end - 0.05) < 1e-9 and finite, path


def test_bundle_is_versioned_and_names_no_installed_module(fmu_dir):
    from shakefmu.fmi.build import bundle_name
    with zipfile.ZipFile(fmu_dir / "HydraulicActuator.fmu") as z:
        names = z.namelist()
        slave = z.read("resources/slavemodule.txt").decode()
        src = z.read(f"resources/{slave}.py").decode()
    assert any(n.startswith(f"resources/{bundle_name()}/models/") for n in names)
    assert "from shakefmu." not in src and f"from {bundle_name()}." in src
    assert slave.endswith(bundle_name().rsplit("_", 1)[1])


@pytest.mark.parametrize("name", NAMES)
def test_every_bundled_module_carries_bytecode_this_python_accepts(fmu_dir, name):
    """Each resources/ source has its .pyc for this Python, checked by the source's hash (PEP 552):
    an unpacked FMU has new file times, and without it every instantiation compiled its modules."""
    import importlib.util
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
        names = set(z.namelist())
        sources = [n for n in names if n.startswith("resources/") and n.endswith(".py")]
        assert len(sources) > 20
        for src in sources:
            folder, stem = src.rsplit("/", 1)
            pyc = f"{folder}/__pycache__/{stem[:-3]}.{sys.implementation.cache_tag}.pyc"
            assert pyc in names, pyc
            head = z.read(pyc)[:16]
            assert head == (importlib.util.MAGIC_NUMBER + (3).to_bytes(4, "little")
                            + importlib.util.source_hash(z.read(src))), src


def _instance(path, name="x"):
    from shakefmu.cosim.fmu import FMUInstance
    return FMUInstance(name, path)


_SCALE = {"m": 2e-3, "m/s": 2e-2, "m/s2": 0.5, "rad": 2e-3, "rad/s": 2e-2, "rad/s2": 0.5, "Pa": 2e5, "V": 1.0,
          "N": 500.0}


def _drive(f, ins, k):
    """Deterministic, different-frequency inputs for every Real input (its unit sets the size)."""
    vals = [v[1] * (np.sin(0.37 * k * (1 + 0.13 * j)) + 0.3 * np.cos(0.11 * k + j)) for j, v in enumerate(ins)]
    # forces on the 6-DOF table around the static holding forces, so it neither falls nor flies
    vals = [x + v[2] for x, v in zip(vals, ins)]
    f.setReal([v[0] for v in ins], vals)


#: the options the Jacobi archives bind, whose state must round-trip too: the extrapolated inputs'
#: history, a controller sampling at its own period, sensor noise on a time grid
_ARCHIVE_OPTIONS = {
    "HydraulicActuator": [("extrapolate_inputs", True, "")],
    "Specimen": [("extrapolate_inputs", True, "")],
    "UniaxialPlatform": [("extrapolate_inputs", True, ""), ("noise_dt", 1e-3, "")],
    "SixDofPlatform": [("extrapolate_inputs", True, ""), ("noise_dt", 5e-4, "")],
    "ATTC": [("Ts", 1.5e-3, "")], "DFCS": [("Ts", 1.5e-3, "")], "ADC": [("Ts", 1.5e-3, "")],
    "TVC": [("Ts", 1.5e-3, "")],
}
_ROUNDTRIP = [(n, []) for n in NAMES] + sorted(_ARCHIVE_OPTIONS.items())


@pytest.mark.parametrize("name,options", _ROUNDTRIP,
                         ids=[n + ("-archive" if o else "") for n, o in _ROUNDTRIP])
def test_state_get_set_and_serialize_roundtrip(fmu_dir, name, options):
    """Every FMU, every internal state (filters, Kalman estimate, integrators, noise generators,
    reference time, extrapolated inputs' history): get state -> run -> set state -> run again is bit
    for bit the first run, and so is a serialized, deserialized state."""
    from shakefmu.cosim.fmu import FMUInstance
    path = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(path))
    h = float(md.defaultExperiment.stepSize)
    if options and name in ("ATTC", "DFCS", "ADC", "TVC"):
        h = 5e-4  # a third of Ts: samples and holds both in the runs
    with FMUInstance("s", path) as inst:
        inst.initialize(0.0, options)
        f = inst.fmu
        ins = [(v.valueReference, _SCALE.get(v.unit or "", 0.1), float(v.start or 0.0))
               for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]

        def run(k0, n=40):
            rows = []
            for k in range(k0, k0 + n):
                if ins:
                    _drive(f, ins, k)
                f.doStep(k * h, h)
                rows.append(tuple(f.getReal(outs)))
            return rows
        run(0)  # leave the initial state: filters, estimates and noise have a history
        st = f.getFMUstate()
        ser = f.serializeFMUstate(st)
        a = run(40)
        f.setFMUstate(st)
        b = run(40)
        st2 = f.deSerializeFMUstate(ser)
        f.setFMUstate(st2)
        c = run(40)
        f.freeFMUstate(st)
        f.freeFMUstate(st2)
    assert a == b == c
    assert len(set(a)) > 1, "the outputs did not change: the test drove nothing"
    assert all(np.all(np.isfinite(r)) for r in a)


def test_bad_parameter_is_reported_not_crashed(fmu_dir):
    from shakefmu.cosim.fmu import FMUInstance
    from shakefmu.errors import ConfigurationError
    with FMUInstance("act", fmu_dir / "HydraulicActuator.fmu") as a:
        with pytest.raises(ConfigurationError, match="beta"):
            a.initialize(0.0, [("beta", -1.0, "")])
    with FMUInstance("plat", fmu_dir / "UniaxialPlatform.fmu") as p:
        p.initialize(0.0, [])
        with pytest.raises(Exception):
            p.fmu.doStep(0.0, 0.0)
        assert "step size must be > 0" in p.last_error()


def test_outputs_read_in_initialization_mode_are_the_start_values(fmu_dir):
    """Hosts that propagate start values read outputs between fmi2EnterInitializationMode and
    fmi2ExitInitializationMode (libcosim does): they get the values the first step starts from, and
    a parameter set after such a read still takes effect."""
    from shakefmu.cosim.fmu import FMUInstance
    with FMUInstance("a", fmu_dir / "HydraulicActuator.fmu") as inst:
        f, vr = inst.fmu, {n: inst.vars[n].valueReference for n in ("pL0", "A", "Fa", "pL")}
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.setReal([vr["pL0"]], [2.0e6])
        fa_init, pl_init = f.getReal([vr["Fa"], vr["pL"]])
        f.setReal([vr["pL0"]], [3.0e6])  # changed after the read: rebuilt when initialization ends
        f.exitInitializationMode()
        area = f.getReal([vr["A"]])[0]
        fa, pl = f.getReal([vr["Fa"], vr["pL"]])
    assert pl_init == 2.0e6 and fa_init == pytest.approx(area * 2.0e6)
    assert pl == 3.0e6 and fa == pytest.approx(area * 3.0e6)


@pytest.mark.parametrize("name,signal,out", [("HydraulicActuator", "u", "Fa"), ("UniaxialPlatform", "Fa", "xt")])
def test_fmpy_simulate_with_an_input_file(fmu_dir, tmp_path, name, signal, out):
    """`fmpy simulate --input-file`: the input drives the FMU (a step of 1 V, or of 1 kN, at 10 ms)."""
    from fmpy.util import read_csv
    size = {"u": 1.0, "Fa": 1000.0}[signal]
    inp = tmp_path / "in.csv"
    inp.write_text(f'"time","{signal}"\n0,0\n0.01,0\n0.01,{size}\n0.05,{size}\n')
    res = tmp_path / "out.csv"
    r = subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(fmu_dir / f"{name}.fmu"), "--input-file",
                        str(inp), "--stop-time", "0.05", "--output-file", str(res)], capture_output=True, text=True)
    done = res.is_file()
    exited_by_signal_after_finishing(r, done)
    assert r.returncode == 0, r.stderr
    d = read_csv(res)
    before, after = d[out][d["time"] <= 0.009], d[out][d["time"] >= 0.04]
    assert np.all(before == before[0]) and np.all(np.abs(after - before[0]) > 0), (before[:3], after[:3])


@pytest.mark.parametrize("name", NAMES)
def test_needs_no_execution_tool_and_ships_only_the_binaries_it_runs(fmu_dir, name):
    """A self-loading Python runtime is not an execution tool; what the FMU does need is said in
    its description; only the platform that was built and run is in binaries/."""
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    assert md.coSimulation.needsExecutionTool is False
    assert "CPython >= 3.10" in md.description and "numpy and scipy" in md.description
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
        platforms = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/") and n.count("/") > 1}
    assert platforms == {"linux64"}


def test_a_refused_step_returns_the_status_it_logs(fmu_dir):
    """An end-stop hit: the error the FMU logs is the status fmi2DoStep returns (pythonfmu alone
    would return discard); a bad parameter makes fmi2ExitInitializationMode return the error too."""
    from fmpy.fmi1 import FMICallException
    from shakefmu.cosim.fmu import FMUInstance
    path = fmu_dir / "UniaxialPlatform.fmu"
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with FMUInstance("plat", path) as p:
        p.initialize(0.0, [])
        _, _, do_step = p.raw_calls()
        p.fmu.setReal([vr["Fa"]], [2.0e4])
        for k in range(4000):
            st = do_step(p.fmu.component, k * 2.5e-4, 2.5e-4, 1)
            if st != 0:
                break
        assert st == 3 and 0 < k < 3999, (st, k)
        logged = [st for st, m in p.messages if "end stop hit" in m]
        assert logged == [3], p.messages[-3:]
    with FMUInstance("act", fmu_dir / "HydraulicActuator.fmu") as a:
        a.fmu.setupExperiment(startTime=0.0)
        a.fmu.setReal([a.vars["beta"].valueReference], [-1.0])
        a.fmu.enterInitializationMode()
        with pytest.raises(FMICallException) as e:
            a.fmu.exitInitializationMode()
        assert e.value.status == 3 and any(st == 3 and "beta" in m for st, m in a.messages)


def _outputs(fmu, ins, outs, h, n, options, t_read):
    """Step ``fmu`` (inputs ``ins`` as a function of time) at ``h`` for ``n`` steps; the outputs at
    the times ``t_read``."""
    from shakefmu.cosim.fmu import FMUInstance
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    got = {}
    with FMUInstance("x", fmu) as f:
        f.initialize(0.0, options)
        for k in range(n):
            t = round(k * h, 9)  # the same doubles at the same instants, whatever h
            f.fmu.setReal([vr[i] for i in ins], [fn(t) for fn in ins.values()])
            f.fmu.doStep(t, h)
            tk = round((k + 1) * h, 9)
            if tk in t_read:
                got[tk] = tuple(f.fmu.getReal([vr[o] for o in outs]))
    return [got[t] for t in sorted(t_read)]


def test_a_controller_with_its_own_period_stepped_faster_samples_as_at_its_period(fmu_dir):
    """Ts: ATTC stepped at 0.1 ms with Ts = 0.5 ms computes, at every 0.5 ms, the command it computes
    stepped at 0.5 ms (bit for bit), and holds it in between."""
    ins = {"v_ref": lambda t: 0.05 * np.sin(9.0 * t), "d_ref": lambda t: 0.004 * np.sin(7.0 * t),
           "xa_m": lambda t: 0.003 * np.sin(7.0 * t + 0.2)}
    grid = {round(k * 5e-4, 9) for k in range(1, 200)}
    outs = ["u", "x_est"]
    slow = _outputs(fmu_dir / "ATTC.fmu", ins, outs, 5e-4, 200, [], grid)
    fast = _outputs(fmu_dir / "ATTC.fmu", ins, outs, 1e-4, 1000, [("Ts", 5e-4, "")], grid)
    between = _outputs(fmu_dir / "ATTC.fmu", ins, outs, 1e-4, 1000, [("Ts", 5e-4, "")],
                       {round(k * 5e-4 + 3e-4, 9) for k in range(199)})
    after = _outputs(fmu_dir / "ATTC.fmu", ins, outs, 1e-4, 1000, [("Ts", 5e-4, "")],
                     {round(k * 5e-4 + 1e-4, 9) for k in range(199)})
    assert len(set(slow)) > 100
    assert fast == slow
    assert between == after == slow  # sampled at t_k, out after the step from t_k, held till t_k+1


def test_sensor_noise_on_a_time_grid_does_not_depend_on_the_step(fmu_dir):
    """noise_dt: the platform stepped at 0.05 ms with noise_dt = 0.25 ms measures with the noise
    sequence it has stepped at 0.25 ms (the same draws at the same grid times)."""
    ins = {"Fa": lambda t: 0.0, "Fs": lambda t: 0.0}  # at rest: the measurement is the noise
    grid = {round(k * 2.5e-4, 9) for k in range(1, 400)}
    a = _outputs(fmu_dir / "UniaxialPlatform.fmu", ins, ["xa_m", "at_m"], 2.5e-4, 400, [], grid)
    b = _outputs(fmu_dir / "UniaxialPlatform.fmu", ins, ["xa_m", "at_m"], 5e-5, 2000,
                 [("noise_dt", 2.5e-4, "")], grid)
    assert a == b and len(set(a)) > 300


def test_a_late_command_is_made_up_for_in_the_next_step(fmu_dir):
    """extrapolate_inputs on the actuator's sampled command u: a new sample that a Jacobi master
    delivers one step late is held at u_k + (u_k - u_k-1) for that step, so the valve and the force
    a few steps on are those of the command applied on time (to second order in the step), where
    the plain late command leaves a first-order error ten times larger."""
    from shakefmu.cosim.fmu import FMUInstance
    path = fmu_dir / "HydraulicActuator.fmu"
    h, n, k0 = 5e-5, 60, 20
    outs = ["xv", "Fa"]

    def run(late, options):
        with FMUInstance("a", path) as f:
            f.initialize(0.0, options)
            vr = {k: f.vars[k].valueReference for k in ("u", *outs)}
            for k in range(n):
                on = k >= k0 + (1 if late else 0)
                f.fmu.setReal([vr["u"]], [1.0 if on else 0.2])
                f.fmu.doStep(round(k * h, 9), h)
            return np.array(f.fmu.getReal([vr[o] for o in outs]))

    on_time = run(False, [])
    made_up = run(True, [("extrapolate_inputs", True, "")])
    plain = run(True, [])
    err_made_up = np.abs(made_up - on_time) / np.abs(on_time)
    err_plain = np.abs(plain - on_time) / np.abs(on_time)
    assert np.all(err_plain > 1e-3), err_plain
    assert np.all(err_made_up < 0.1 * err_plain), (err_made_up, err_plain)


def test_extrapolated_inputs_read_back_as_set_and_outputs_belong_to_the_step_end(fmu_dir):
    """extrapolate_inputs on the platform: after a step its inputs read back as they were set, while
    a fed-through output (the table acceleration) is evaluated with the force extrapolated to the end
    of the step, until a new force is set."""
    from shakefmu.cosim.fmu import FMUInstance
    path = fmu_dir / "UniaxialPlatform.fmu"
    with FMUInstance("p", path) as f:
        f.initialize(0.0, [("extrapolate_inputs", True, ""), ("noise_xa", 0.0, ""), ("noise_at", 0.0, "")])
        vr = {k: f.vars[k].valueReference for k in ("Fa", "at")}
        h = 2.5e-4
        for k, fa in enumerate((100.0, 200.0)):
            f.fmu.setReal([vr["Fa"]], [fa])
            f.fmu.doStep(k * h, h)
        fa_back, at_end = f.fmu.getReal([vr["Fa"], vr["at"]])
        assert fa_back == 200.0
        f.fmu.setReal([vr["Fa"]], [300.0])  # the force extrapolated to the step's end, now set
        assert f.fmu.getReal([vr["at"]])[0] == at_end
        f.fmu.setReal([vr["Fa"]], [200.0])
        assert f.fmu.getReal([vr["at"]])[0] != at_end


@pytest.fixture
def one_call_steps(monkeypatch):
    """Count, per adapter the FMU binaries take at instantiation, the steps they make in one call
    (ShakeSlave.fast_step, launcher.c) and the steps Python takes at all (``do_step``, by either
    path): a list with one [one-call, Python] pair per instance whose binary took the adapter
    (none with SHAKEFMU_FMI_FAST=0)."""
    import shakefmu.fmi.runtime  # noqa: F401 -- creates the module the binaries (and bundles) share
    mod = sys.modules["_shakefmu_fmi_calls"]
    take, counts = mod.take, []

    def counted_take():
        slave = take()
        if slave is not None:
            k = len(counts)
            counts.append([0, 0])

            def counter(f, j):
                def counted(*args):
                    counts[k][j] += 1
                    return f(*args)
                return counted
            # the binary and the wrapper look the methods up on the instance after take()
            slave.fast_step = counter(slave.fast_step, 0)
            slave.do_step = counter(slave.do_step, 1)
        return slave
    monkeypatch.setattr(mod, "take", counted_take)
    return counts


def _has_compiled_step(name):
    from shakefmu.fmi.build import adapter_class
    return adapter_class(name).C_STEP is not None


def _calls_in_every_order(path, n=120):
    """What a host may do between steps, on an initialized FMU: set some, all, none or the same
    inputs twice, read inputs back before the step, read a subset of the outputs or the same outputs
    twice, ask for the last successful time. Returns everything read, in order."""
    md = read_model_description(str(path))
    h = float(md.defaultExperiment.stepSize)
    with _instance(path) as inst:
        inst.initialize(0.0, [])
        f = inst.fmu
        ins = [(v.valueReference, _SCALE.get(v.unit or "", 0.1), float(v.start or 0.0))
               for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        got = []
        for k in range(n):
            if ins and k % 7 != 3:
                if k % 5 == 1:  # in two calls
                    _drive(f, ins[: len(ins) // 2], k)
                    _drive(f, ins[len(ins) // 2:], k + 1)
                else:
                    _drive(f, ins, k)
                if k % 11 == 4:  # again: the last value set is the one stepped with
                    _drive(f, ins, k + 2)
                if k % 13 == 6:
                    got.append(("in", tuple(f.getReal([v[0] for v in ins]))))
            f.doStep(k * h, h)
            if k % 9 == 2:
                got.append(("first", tuple(f.getReal(outs[:1]))))
            got.append(("out", tuple(f.getReal(outs))))
            if k % 10 == 0:
                got.append(("again", tuple(f.getReal(outs))))
            if k % 17 == 5:
                got.append(("time", f.getRealStatus(2)))  # fmi2LastSuccessfulTime
    return got


@pytest.mark.parametrize("name", NAMES)
def test_the_one_call_step_is_the_three_calls(fmu_dir, name, one_call_steps, monkeypatch):
    """The binary's one-call step (inputs held until fmi2DoStep, outputs read back with the step)
    answers every read a host makes, in any order of sets, steps and gets, bit for bit as the wrapper
    does when every call is forwarded to it (SHAKEFMU_FMI_FAST=0); and it is the path taken. An
    adapter with a compiled step is stepped by its kernel with no Python step at all, bit for bit as
    its one-call Python step (SHAKEFMU_FMI_COMPILED=0)."""
    path = fmu_dir / f"{name}.fmu"
    compiled = _has_compiled_step(name)
    runs = {}
    for label, env in [("default", {}), ("python", {"SHAKEFMU_FMI_COMPILED": "0"}),
                       ("forwarded", {"SHAKEFMU_FMI_FAST": "0"})]:
        for k, v in env.items():
            monkeypatch.setenv(k, v)
        one_call_steps.clear()
        runs[label] = _calls_in_every_order(path)
        for k in env:
            monkeypatch.delenv(k)
        if label == "default":
            assert one_call_steps == ([[0, 0]] if compiled else [[120, 120]]), \
                "the binary did not take the compiled step" if compiled else "the binary did not step in one call"
        elif label == "python":
            assert one_call_steps == [[120, 120]], "the binary did not step in one call"
        else:
            assert one_call_steps == [], "SHAKEFMU_FMI_FAST=0 still took the binary's own step"
    assert runs["default"] == runs["python"] == runs["forwarded"]
    assert len({v for kind, v in runs["default"] if kind == "out"}) > 10, "the outputs did not change"


def test_the_compiled_step_reports_as_the_python_step_does(fmu_dir, one_call_steps, monkeypatch):
    """The actuator's compiled step, driven past its stroke end into cavitation, then to a non-finite
    state, and its linear model (whose matrices Python makes at the first step): the same outputs,
    statuses, logged messages and last successful time as its Python step and as every call
    forwarded, with no step taken by Python."""
    from fmpy.fmi1 import FMICallException
    path = fmu_dir / "HydraulicActuator.fmu"

    def run(linear):
        with _instance(path) as a:
            a.initialize(0.0, [("linear", True, "test")] if linear else [])
            f, vr = a.fmu, [a.vars[n].valueReference for n in ("u", "xa", "va")]
            outs = [a.vars[n].valueReference for n in ("Fa", "pL", "p1", "p2", "xv")]
            got, status = [], 0
            for k in range(400):
                # full opening against a piston beyond the stroke end moving fast: the chamber empties
                u, xa, va = (10.0, 0.08, 2.0) if k < 300 else (float("nan"), 0.0, 0.0)
                f.setReal(vr, [u, xa, va])
                try:
                    f.doStep(k * 2.5e-4, 2.5e-4)
                except FMICallException as e:
                    status = e.status
                    break
                got.append(tuple(f.getReal(outs)))
            msgs = [m[1] for m in a.messages if "cavitation" in m[1] or "stroke" in m[1] or "finite" in m[1]]
            return got, k, status, f.getRealStatus(2), msgs

    for linear in (False, True):
        one_call_steps.clear()
        compiled = run(linear)
        steps_compiled = list(one_call_steps)
        one_call_steps.clear()
        monkeypatch.setenv("SHAKEFMU_FMI_COMPILED", "0")
        python = run(linear)
        steps_python = list(one_call_steps)
        monkeypatch.setenv("SHAKEFMU_FMI_FAST", "0")
        forwarded = run(linear)
        monkeypatch.delenv("SHAKEFMU_FMI_COMPILED")
        monkeypatch.delenv("SHAKEFMU_FMI_FAST")
        assert compiled == python == forwarded
        got, k, status, last, msgs = compiled
        assert k == 300 and status == 3 and last == 300 * 2.5e-4
        kinds = ["stroke", "cavitation"] if not linear else ["stroke"]
        assert [next(x for x in kinds if x in m) for m in msgs[:-1]] == kinds and "non-finite" in msgs[-1]
        # no step of Python's (the flags, and the linear model's matrices, are reported to it apart)
        assert steps_compiled == [[0, 0]] and steps_python == [[301, 301]]


def _three_ways(run, one_call_steps, monkeypatch):
    """``run()`` by the compiled step (checked: no step of Python's), by the one-call Python step
    (SHAKEFMU_FMI_COMPILED=0) and with every call forwarded (SHAKEFMU_FMI_FAST=0)."""
    one_call_steps.clear()
    compiled = run()
    assert one_call_steps == [[0, 0]], "the binary did not take the compiled step"
    monkeypatch.setenv("SHAKEFMU_FMI_COMPILED", "0")
    python = run()
    monkeypatch.setenv("SHAKEFMU_FMI_FAST", "0")
    forwarded = run()
    monkeypatch.delenv("SHAKEFMU_FMI_COMPILED")
    monkeypatch.delenv("SHAKEFMU_FMI_FAST")
    return compiled, python, forwarded


@pytest.mark.parametrize("noise_dt", [0.0, 2.5e-4 / 3])
def test_the_platforms_compiled_step_draws_its_noise_as_python_does(fmu_dir, one_call_steps, monkeypatch, noise_dt):
    """The uniaxial platform's compiled step with quantized sensors, one noise sample a step or three
    (a block runs out within a step, and Python draws the rest), its state taken and restored midway,
    and the fed-through accelerations read after new forces: every value as its Python step and as
    every call forwarded."""
    path = fmu_dir / "UniaxialPlatform.fmu"

    def run():
        with _instance(path) as p:
            p.initialize(0.0, [("noise_dt", noise_dt, "test"), ("res_xa", 1e-6, "test"), ("res_at", 1e-3, "test")])
            f, fa = p.fmu, p.vars["Fa"].valueReference
            outs = [p.vars[n].valueReference for n in ("xt", "xa_m", "at", "at_m", "F_stop")]
            got, saved = [], None
            for k in range(1300):
                f.setReal([fa], [800.0 * np.sin(0.02 * k)])
                got.append(tuple(f.getReal(outs)))  # the accelerations fed through from the new force
                f.doStep(k * 2.5e-4, 2.5e-4)
                got.append(tuple(f.getReal(outs)))
                if k == 500:
                    saved = f.getFMUstate()
                if k == 900:  # back to step 501, and on from there
                    f.setFMUstate(saved)
                    got.append(tuple(f.getReal(outs)))
            return got
    compiled, python, forwarded = _three_ways(run, one_call_steps, monkeypatch)
    assert compiled == python == forwarded
    xa_m = [g[1] for g in compiled]
    assert len(set(xa_m)) > 100 and all(abs(x / 1e-6 - round(x / 1e-6)) < 1e-6 for x in xa_m)  # noisy, quantized


@pytest.mark.parametrize("noise_dt", [0.0, 2.5e-4 / 3])
def test_the_6dof_platforms_compiled_step_draws_its_noise_as_python_does(fmu_dir, one_call_steps, monkeypatch,
                                                                         noise_dt):
    """The 6-DOF platform's compiled step, one noise sample a step or three for each of its two sensor
    banks (a block runs out within a step), its state taken and restored midway, its accelerations
    read after new forces: every value as its Python step and as every call forwarded."""
    from shakefmu.models.sixdof import SixDofParams, static_forces
    path = fmu_dir / "SixDofPlatform.fmu"
    f0 = static_forces(SixDofParams())

    def run():
        with _instance(path) as p:
            p.initialize(0.0, [("noise_dt", noise_dt, "test")])
            f, fv = p.fmu, [p.vars[f"F[{i + 1}]"].valueReference for i in range(8)]
            outs = [p.vars[n].valueReference for n in ("q_x", "q_rz", "a_z", "xa[3]", "xa_m[1]", "aa_m[8]", "F_stop")]
            got, saved = [], None
            for k in range(1100):
                f.setReal(fv, list(f0 + 300.0 * np.sin(0.02 * k + np.arange(8))))
                got.append(tuple(f.getReal(outs)))
                f.doStep(k * 2.5e-4, 2.5e-4)
                got.append(tuple(f.getReal(outs)))
                if k == 400:
                    saved = f.getFMUstate()
                if k == 700:
                    f.setFMUstate(saved)
                    got.append(tuple(f.getReal(outs)))
            return got
    compiled, python, forwarded = _three_ways(run, one_call_steps, monkeypatch)
    assert compiled == python == forwarded
    assert len({g[4] for g in compiled}) > 100 and len({g[2] for g in compiled}) > 100  # noisy, moving


def test_a_6dof_end_stop_hit_refuses_the_compiled_step_as_the_python_step(fmu_dir, one_call_steps, monkeypatch):
    """Forces that drive the 6-DOF table onto an end stop: the compiled step is refused with the same
    status, message and last successful time as the Python step and every call forwarded."""
    from fmpy.fmi1 import FMICallException
    from shakefmu.models.sixdof import SixDofParams, static_forces
    path = fmu_dir / "SixDofPlatform.fmu"
    f0 = static_forces(SixDofParams())

    def run():
        with _instance(path) as p:
            p.initialize(0.0, [])
            fv = [p.vars[f"F[{i + 1}]"].valueReference for i in range(8)]
            for k in range(8000):
                p.fmu.setReal(fv, list(f0 + 4.0e3))
                try:
                    p.fmu.doStep(k * 2.5e-4, 2.5e-4)
                except FMICallException as e:
                    return k, e.status, p.fmu.getRealStatus(2), [m for m in p.messages if "end stop" in m[1]]
        return None
    compiled, python, forwarded = _three_ways(run, one_call_steps, monkeypatch)
    assert compiled is not None and compiled == python == forwarded
    assert compiled[1] == 3 and compiled[3]


def _drive_controller(c, ins, outs, inputs):
    """600 steps of 0.25 ms of the initialized controller instance ``c`` (0.5 ms from the 590th on),
    with ``inputs(k)`` at the input value references ``ins``: its state taken before the first step
    and restored at the 300th (the controller unmade again), one taken at the 150th restored at the
    450th. Returns the outputs ``outs`` read after each step, the last step, its status and the
    warnings and errors logged."""
    from fmpy.fmi1 import FMICallException
    f = c.fmu
    got, h, status = [], 2.5e-4, 0
    unmade = f.getFMUstate()
    for k in range(600):
        f.setReal(ins, list(inputs(k)))
        if k == 150:
            made = f.getFMUstate()
        if k == 300:
            f.setFMUstate(unmade)
        if k == 450:
            f.setFMUstate(made)
        try:
            f.doStep(k * h, h if k < 590 else 2 * h)
        except FMICallException as e:
            status = e.status
            break
        got.append(tuple(f.getReal(outs)))
    return got, k, status, [m[1] for m in c.messages if m[0] >= 2]


def _driven_three_ways(run, one_call_steps, monkeypatch, Ts):
    """:func:`_drive_controller` run three ways (:func:`_three_ways`): the same every way, the
    command moving, and at Ts = 0 the step of another rate refused. Returns the compiled run."""
    compiled, python, forwarded = _three_ways(run, one_call_steps, monkeypatch)
    assert compiled == python == forwarded
    got, k, status, msgs = compiled
    assert len({g[0] for g in got}) > 100
    if Ts == 0.0:
        assert (k, status) == (590, 3) and "fixed rate" in msgs[-1]
    return compiled


@pytest.mark.parametrize("Ts", [0.0, 5e-4])
def test_the_controllers_compiled_step_samples_as_python_does(fmu_dir, one_call_steps, monkeypatch, Ts):
    """ATTC's compiled step: sampling every step or every other one (Ts), its state taken before the
    first step and restored later (the controller unmade again) and one taken midway restored after
    that, then a step of another rate (refused at Ts = 0): the same outputs, statuses and messages
    as its Python step and every call forwarded."""
    path = fmu_dir / "ATTC.fmu"

    def run():
        with _instance(path) as c:
            c.initialize(0.0, [("Ts", Ts, "test")])
            ins = [c.vars[n].valueReference for n in ("v_ref", "d_ref", "xa_m", "pL")]
            outs = [c.vars[n].valueReference for n in ("u", "u_ff", "u_fb", "x_ref", "x_est")]
            return _drive_controller(c, ins, outs, lambda k: [0.05 * np.sin(0.01 * k), 1e-3 * np.cos(0.01 * k),
                                                              1e-3 * np.cos(0.0101 * k), 1e5])
    got, k, status, msgs = _driven_three_ways(run, one_call_steps, monkeypatch, Ts)
    if Ts > 0.0:  # two steps of 0.25 ms a sample: a step of 0.5 ms is a whole sample, and stands
        assert (k, status) == (599, 0) and got[0] == got[1] != got[2]


@pytest.mark.parametrize("name", ["ADC", "TVC"])
@pytest.mark.parametrize("Ts", [0.0, 5e-4])
def test_the_6dof_controllers_compiled_step_samples_as_python_does(fmu_dir, one_call_steps, monkeypatch, name, Ts):
    """ADC's and TVC's compiled step with every input moving and the displacement estimate and
    pressure compensation on, driven as ATTC is above; at Ts > 0, actuator lengths no pose has from
    the 560th step on: the same outputs, statuses and messages as its Python step and every call
    forwarded."""
    path = fmu_dir / f"{name}.fmu"
    scale = np.array([0.5] * 6 + [0.02] * 6 + [2e-4] * 6 + [1e-4] * 8 + [0.3] * 8 + [1e5] * 8)
    offset = np.array([0.0] * 34 + [2e6] * 8)

    def inputs(k):
        x = offset + scale * np.sin(0.01 * k * (1.0 + 0.05 * np.arange(42)))
        if Ts > 0.0 and k >= 560:
            x[18:26] = [0.5, -0.5] * 4  # the actuator displacements
        return x

    def run():
        with _instance(path) as c:
            c.initialize(0.0, [("Ts", Ts, "test"), ("f_blend", 10.0, "test"), ("dp_comp", True, "test")])
            names = [f"{p}_{d}" for p in ("a_ref", "v_ref", "d_ref") for d in ("x", "y", "z", "rx", "ry", "rz")]
            names += [f"{p}[{i}]" for p in ("xa_m", "aa_m", "pL") for i in range(1, 9)]
            ins = [c.vars[n].valueReference for n in names]
            return _drive_controller(c, ins, [c.vars[f"u[{i}]"].valueReference for i in range(1, 9)], inputs)
    got, k, status, msgs = _driven_three_ways(run, one_call_steps, monkeypatch, Ts)
    if Ts > 0.0:  # refused once the displacement estimate fed back has moved far enough
        assert 560 <= k < 590 and status == 3 and "forward kinematics did not converge" in msgs[-1], (k, msgs[-1:])
        assert got[0] == got[1] != got[2]


def test_a_refused_one_call_step_reports_as_the_wrapper_does(fmu_dir, one_call_steps, monkeypatch):
    """An end stop hit in a compiled step and in a one-call step: the same statuses, the same logged
    messages and the same last successful time as with every call forwarded."""
    from fmpy.fmi1 import FMICallException
    path = fmu_dir / "UniaxialPlatform.fmu"

    def run():
        with _instance(path) as p:
            p.initialize(0.0, [])
            fa = p.vars["Fa"].valueReference
            for k in range(4000):
                p.fmu.setReal([fa], [2.0e4])
                try:
                    p.fmu.doStep(k * 2.5e-4, 2.5e-4)
                except FMICallException as e:
                    status = e.status
                    break
                p.fmu.getReal([p.vars["xt"].valueReference])
            return k, status, p.fmu.getRealStatus(2), [m for m in p.messages if "end stop" in m[1]]
    compiled = run()
    assert one_call_steps == [[0, 0]], "the platform's binary did not take its compiled step"
    one_call_steps.clear()
    monkeypatch.setenv("SHAKEFMU_FMI_COMPILED", "0")
    fast = run()
    assert one_call_steps == [[fast[0] + 1] * 2], "the binary did not step in one call"
    monkeypatch.setenv("SHAKEFMU_FMI_FAST", "0")
    forwarded = run()
    assert compiled == fast == forwarded
    assert 0 < fast[0] < 3999 and fast[1] == 3 and fast[3]
