"""``shakefmu bench``: co-simulation speed against the other masters and against the no-FMI floor.

Every case runs in a fresh worker process (``python -m shakefmu.bench CASE ...``), one after the
other, so each pays its own imports and FMU instantiation the way a user's run does, its peak
memory is its own, and a crash of one (pythonfmu's teardown, for example) cannot take the others
along. The cases:

========================  =========================================================================
``uniaxial_a``            the shipped ATTC system under shakefmu's master as shipped (Gauss-Seidel,
                          0.25 ms plant joint, 2 kHz control), results streamed to CSV
``uniaxial_d``            the same, with the FMUs' adapter classes in-process (no FMI): the floor
``common_a``              the same system at one common step where Jacobi is stable for the plant
                          joint (0.1 ms, docs/design.md section 4), shakefmu's master in Jacobi mode
``common_b``              the same SSP archive under ``fmpy.ssp.simulate_ssp``
``common_c``              the same SSP archive under libcosimpy (``CosimExecution.from_ssp_file``)
``common_d``              ``common_a`` in-process
``sixdof_a``/``_d``       the shipped 6-DOF ADC system, with and without FMI
``instantiate``           each shipped FMU instantiated alone in a fresh process (``repeat`` times, in
                          turn; the fastest kept)
``call_floor``            a pythonfmu FMU that does nothing (one Real in, one out), built here: the
                          cost of one fmi2SetReal / fmi2DoStep / fmi2GetReal call through
                          pythonfmu's C-to-Python boundary, the way the master calls it -- times the
                          shipped system's calls per step, the fastest any pythonfmu system can run
========================  =========================================================================

The real-time factor is simulated time over the wall time of the whole run (instantiation,
initialization and stepping); the per-step and per-call figures use the stepping part alone.
"""
import ctypes
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .errors import ConfigurationError, SimulationError

log = logging.getLogger(__name__)

UNIAXIAL = "uniaxial_attc"
SIXDOF = "sixdof_adc"
COMMON_STEP = 1e-4  #: the common Jacobi step for the three masters [s] (docs/design.md section 4)


def _specs_dir():
    from .catalogue import repo_dir
    root = repo_dir() or Path.cwd()
    d = root / "system_specs"
    if not (d / f"{UNIAXIAL}.ssd").is_file():
        raise ConfigurationError(f"system specs not found in {d} (run 'shakefmu bench' from the project, or "
                                 "'shakefmu specs' to write them)")
    return d


def _rss_mb():
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _calls_per_step(master):
    """FMI calls the master makes per macro step, averaged over the decimations."""
    n = 0.0
    for p in master.plan:
        n += (1 + (1 if p["n_in"] else 0) + (1 if p["n_out"] else 0)) / p["d"]
    n += 2 * len(master.loop_ft_plan)  # the end-of-tick feedthrough refresh: one set, one get
    return n


def _common(system, step):
    """``system`` rewritten to Jacobi at one common ``step`` for every component."""
    system.algorithm = "jacobi"
    system.step = step
    for c in system.components:
        c.decimation = 1
    return system


# -- worker side -----------------------------------------------------------------------------------
def _run_master(spec, duration, in_process, common, csv_dir):
    from .cosim.master import Master
    from .cosim.observers import CSVRecorder, MemoryRecorder
    from .cosim.ssp import read_ssd
    system = read_ssd(spec)
    if common:
        _common(system, COMMON_STEP)
    if csv_dir:
        obs = CSVRecorder(Path(csv_dir) / f"{system.name}.csv")
    else:
        obs = MemoryRecorder()
    m = Master(system, observers=[obs], in_process=in_process)
    t0 = time.perf_counter()
    info = m.run(duration)
    wall = time.perf_counter() - t0
    if not info.complete:
        raise SimulationError(f"benchmark run of {system.name} did not complete: {info.reason}")
    # outputs fed through from an input are compared out: shakefmu's master re-reads them after the
    # inputs are new, the other masters report them as computed during the step
    from .cosim.master import feedthrough
    fed = {f"{c}.{o}" for c, f in m.fmus.items() for o, d in feedthrough(f).items() if d}
    final = {k: v for k, v in zip(m.columns, m.values) if k not in fed}
    return dict(wall_s=wall, load_s=info.load_s, steps=info.steps, calls_per_step=_calls_per_step(m), path=info.path,
                final=final)


def _run_fmpy_ssp(ssp, duration):
    from fmpy.ssp.simulation import simulate_ssp
    from .cosim.ssp import fmpy_parameter_set
    ps = fmpy_parameter_set(ssp)
    t0 = time.perf_counter()
    res = simulate_ssp(str(ssp), stop_time=duration, step_size=COMMON_STEP, parameter_set=ps)
    wall = time.perf_counter() - t0
    # fmpy.ssp labels each row with the time at the start of the step it holds the result of, and
    # counts its steps by accumulating the step: the row of t = duration is the n-th
    n = int(round(duration / COMMON_STEP))
    if len(res) < n:
        raise SimulationError(f"fmpy.ssp returned {len(res)} steps, {n} expected")
    last = res[n - 1]
    return dict(wall_s=wall, steps=n, final={k: float(last[k]) for k in res.dtype.names[1:]})


def _run_libcosim(ssp, duration):
    import zipfile
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    with tempfile.TemporaryDirectory() as tmp:
        zipfile.ZipFile(ssp).extractall(tmp)
        t0 = time.perf_counter()
        ex = CosimExecution.from_ssp_file(tmp, step_size=int(round(COMMON_STEP * 1e9)))
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        ok = ex.simulate_until(int(round(duration * 1e9)))
        wall = time.perf_counter() - t0
        if not ok:
            raise SimulationError("libcosim stopped before the end of the benchmark run")
        final = {}
        for s in ex.slave_infos():
            name = s.name.decode()
            outs = [v for v in ex.slave_variables(s.index) if v.causality == 2 and v.type == 0]  # output, Real
            vals = obs.last_real_values(s.index, [v.reference for v in outs])
            final.update({f"{name}.{v.name.decode()}": float(x) for v, x in zip(outs, vals)})
    return dict(wall_s=wall, steps=int(round(duration / COMMON_STEP)), final=final)


def _instantiate(fmu):
    from .cosim.fmu import FMUInstance
    inst = FMUInstance(Path(fmu).stem, fmu)
    t0 = time.perf_counter()
    inst.__enter__()
    dt = time.perf_counter() - t0
    inst.close()
    return dict(wall_s=dt)


#: the do-nothing FMU of the call_floor case
NULL_FMU = """
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class NullSlave(Fmi2Slave):
    author = "shakefmu"
    description = "does nothing: the cost of an FMI call through pythonfmu"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
"""


def _call_floor(n=20000):
    """Microseconds per fmi2SetReal, fmi2DoStep and fmi2GetReal of a do-nothing pythonfmu FMU."""
    from .cosim.fmu import FMUInstance
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "NullSlave.py"
        src.write_text(NULL_FMU)
        r = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d", tmp],
                           capture_output=True, text=True)
        fmu = Path(tmp) / "NullSlave.fmu"
        if r.returncode != 0 or not fmu.is_file():
            raise SimulationError(f"bench: building the do-nothing FMU failed: {r.stderr.strip()[-300:]}")
        inst = FMUInstance("null", fmu)
        inst.__enter__()
        try:
            set_real, get_real, do_step = inst.raw_calls()
            c, one = inst.handle, ctypes.c_size_t(1)  # the arguments the master passes
            vin, bin_ = inst.real_io(["u"])
            vout, bout = inst.real_io(["y"])
            out = {}
            for name, call in (("set", lambda k: set_real(c, vin, one, bin_)),
                               ("get", lambda k: get_real(c, vout, one, bout)),
                               ("do_step", lambda k: do_step(c, k * 1e-3, 1e-3, 1))):
                t0 = time.perf_counter()
                for k in range(n):
                    call(k)
                out[name] = 1e6 * (time.perf_counter() - t0) / n
            # the bare loop's own cost, to take out
            t0 = time.perf_counter()
            for k in range(n):
                (lambda k: None)(k)
            loop = 1e6 * (time.perf_counter() - t0) / n
        finally:
            inst.close()
    us = {k: max(v - loop, 0.0) for k, v in out.items()}
    return dict(wall_s=0.0, us_set=us["set"], us_get=us["get"], us_do_step=us["do_step"],
                us_per_call=sum(us.values()) / 3.0)


def _worker(case, arg, duration, out):
    logging.basicConfig(level=logging.WARNING)
    if case == "instantiate":
        r = _instantiate(arg)
    elif case == "call_floor":
        r = _call_floor()
    elif case in ("uniaxial_a", "uniaxial_d", "sixdof_a", "sixdof_d", "common_a", "common_d"):
        with tempfile.TemporaryDirectory() as tmp:
            r = _run_master(arg, duration, in_process=case.endswith("_d"), common=case.startswith("common"),
                            csv_dir=None if case.startswith("common") else tmp)
    elif case == "common_b":
        r = _run_fmpy_ssp(arg, duration)
    elif case == "common_c":
        r = _run_libcosim(arg, duration)
    else:
        raise ConfigurationError(f"unknown benchmark case {case!r}")
    r["peak_rss_mb"] = _rss_mb()
    Path(out).write_text(json.dumps(r))
    from .cosim.fmu import remove_extracted
    remove_extracted()  # os._exit below runs no exit handler
    sys.stdout.flush()
    # pythonfmu 0.7 may corrupt the heap at interpreter teardown: the result is written, leave now
    os._exit(0)


# -- parent side -----------------------------------------------------------------------------------
def _spawn(case, arg, duration, timeout):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        cmd = [sys.executable, "-m", "shakefmu.bench", case, str(arg), repr(float(duration)), str(out)]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if not out.is_file():
            err = (p.stderr or "").strip().splitlines()
            raise SimulationError(f"benchmark case {case} failed (exit {p.returncode}): "
                                  f"{err[-1] if err else 'no output'}")
        return json.loads(out.read_text())


def _agreement(ref, other):
    """Largest difference over the connectors both report, relative to the larger magnitude."""
    worst, where = 0.0, ""
    for k, a in ref.items():
        if k in other:
            b = other[k]
            scale = max(abs(a), abs(b), 1e-300)
            d = abs(a - b) / scale if (a or b) else 0.0
            if d > worst:
                worst, where = d, k
    return worst, where


def run_bench(duration=40.0, common_duration=5.0, sixdof_duration=40.0, progress=None, timeout=3600, repeat=1):
    """Run every benchmark case and return the report (see the module docstring).

    Parameters
    ----------
    duration : simulated time of the shipped uniaxial runs [s]
    common_duration : simulated time of the common-step runs (a, b, c, d) [s]
    sixdof_duration : simulated time of the 6-DOF runs [s]; as long as the uniaxial ones by default,
        an earthquake's length, so that start-up (about 0.5 s: imports, instantiation, loading the
        kernels) does not stand for the stepping's speed
    progress : callable taking one line of text, or None
    timeout : wall-time limit per case [s]
    repeat : runs of each case, in turn (a, b, c, d, a, b, ...); each case keeps its fastest run, the
        usual way to see through a shared machine's noise [1]

    Returns
    -------
    dict with ``uniaxial``, ``sixdof``, ``instantiate_ms_max`` and the per-case details.
    """
    from .cosim.ssp import pack_ssp, read_ssd
    from .fmi.build import ensure_system_built
    for name, value in (("duration", duration), ("common_duration", common_duration),
                        ("sixdof_duration", sixdof_duration)):
        if not (value > 0):
            raise ConfigurationError(f"bench: {name} must be > 0 s, got {value}")
    if int(repeat) < 1:
        raise ConfigurationError(f"bench: repeat must be >= 1, got {repeat}")
    say = progress or (lambda s: log.info("%s", s))
    import importlib.util
    if importlib.util.find_spec("libcosimpy") is None:  # case c runs in a worker: say so before anything runs
        raise ConfigurationError("bench: libcosimpy is not installed (pip install libcosimpy, or the project's "
                                 "'[bench]' or '[test]' extra)")
    specs = _specs_dir()
    uni, six = specs / f"{UNIAXIAL}.ssd", specs / f"{SIXDOF}.ssd"
    for s in (uni, six):
        ensure_system_built(read_ssd(s))
    from .models import jit as _jit
    from .cosim import fused
    fused.warm(say)  # a cold cache compiles here, not inside the first case's timing
    say(_jit.status())
    cases = {}
    with tempfile.TemporaryDirectory() as tmp:
        ssp = pack_ssp(uni, tmp, common_step=COMMON_STEP)
        plan = [("uniaxial_a", uni, duration), ("uniaxial_d", uni, duration),
                ("common_a", uni, common_duration), ("common_b", ssp, common_duration),
                ("common_c", ssp, common_duration), ("common_d", uni, common_duration),
                ("sixdof_a", six, sixdof_duration), ("sixdof_d", six, sixdof_duration)]
        for k in range(int(repeat)):
            for case, arg, dur in plan:
                say(f"{case}: {dur:g} s of {Path(arg).stem}" + (f" (run {k + 1} of {repeat})" if repeat > 1 else "")
                    + " ...")
                r = _spawn(case, arg, dur, timeout)
                r["sim_s"] = dur
                r["rtf"] = dur / r["wall_s"]
                r["runs"] = k + 1
                if "load_s" in r:
                    loop = r["wall_s"] - r["load_s"]
                    r["us_per_step"] = 1e6 * loop / r["steps"]
                    r["us_per_call"] = r["us_per_step"] / r["calls_per_step"]
                say(f"  {r['wall_s']:.2f} s wall, real-time factor {r['rtf']:.3g}")
                if case not in cases or r["wall_s"] < cases[case]["wall_s"]:
                    cases[case] = r
                else:
                    cases[case]["runs"] = k + 1
        fmus = sorted({c.path for s in (uni, six) for c in read_ssd(s).components})
        inst = {}
        for _ in range(int(repeat)):  # in turn, as the cases; the fastest kept, as theirs
            for f in fmus:
                ms = 1e3 * _spawn("instantiate", f, 0.0, timeout)["wall_s"]
                inst[f.stem] = min(ms, inst.get(f.stem, ms))
        say("instantiation [ms]: " + ", ".join(f"{k} {v:.0f}" for k, v in inst.items()))
        floor = min((_spawn("call_floor", "-", 0.0, timeout) for _ in range(int(repeat))),
                    key=lambda r: r["us_per_call"])
        say(f"do-nothing pythonfmu FMU: {floor['us_per_call']:.2f} us per FMI call")

    def ratio(x, y):
        return cases[x]["wall_s"] / cases[y]["wall_s"]
    agree_b = _agreement(cases["common_a"]["final"], cases["common_b"]["final"])
    agree_c = _agreement(cases["common_a"]["final"], cases["common_c"]["final"])
    agree_d = _agreement(cases["common_a"]["final"], cases["common_d"]["final"])
    for c in cases.values():
        c.pop("final", None)
    # the FMI calls alone, at the do-nothing FMU's cost, for the shipped systems' calls per step
    h = {"uniaxial_a": read_ssd(uni).step, "sixdof_a": read_ssd(six).step}
    ceiling = {k: h[k] / (1e-6 * floor["us_per_call"] * cases[k]["calls_per_step"]) for k in h}
    return {
        "uniaxial": {
            "rtf": cases["uniaxial_a"]["rtf"],
            "a_s": cases["common_a"]["wall_s"], "b_s": cases["common_b"]["wall_s"],
            "c_s": cases["common_c"]["wall_s"], "d_s": cases["common_d"]["wall_s"],
            "a_over_b": ratio("common_a", "common_b"), "a_over_c": ratio("common_a", "common_c"),
            "a_over_d": ratio("common_a", "common_d"),
            "shipped_a_over_d": ratio("uniaxial_a", "uniaxial_d"),
            "final_rel_diff_b": agree_b[0], "final_rel_diff_c": agree_c[0], "final_rel_diff_d": agree_d[0],
            "final_rel_diff_worst": {"b": agree_b[1], "c": agree_c[1], "d": agree_d[1]},
            "rtf_ceiling_fmi_calls": ceiling["uniaxial_a"], "step_s": h["uniaxial_a"],
            "rtf_over_ceiling": cases["uniaxial_a"]["rtf"] / ceiling["uniaxial_a"],
            "rtf_in_process": cases["uniaxial_d"]["rtf"],
            "in_process_rtf_over_ceiling": cases["uniaxial_d"]["rtf"] / ceiling["uniaxial_a"],
        },
        "sixdof": {"rtf": cases["sixdof_a"]["rtf"], "a_over_d": ratio("sixdof_a", "sixdof_d"),
                   "rtf_ceiling_fmi_calls": ceiling["sixdof_a"], "step_s": h["sixdof_a"],
                   "rtf_over_ceiling": cases["sixdof_a"]["rtf"] / ceiling["sixdof_a"],
                   "rtf_in_process": cases["sixdof_d"]["rtf"],
                   "in_process_rtf_over_ceiling": cases["sixdof_d"]["rtf"] / ceiling["sixdof_a"]},
        "kernels": _jit.status(),
        "call_floor_us": floor,
        "instantiate_ms_max": max(inst.values()),
        "instantiate_ms": inst,
        "cases": cases,
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
    }


def table(rep):
    """The report as text."""
    rows = [("case", "sim [s]", "wall [s]", "RTF", "us/step", "us/call", "peak RSS [MB]")]
    for k, c in rep["cases"].items():
        rows.append((k, f"{c['sim_s']:g}", f"{c['wall_s']:.2f}", f"{c['rtf']:.3g}",
                     f"{c['us_per_step']:.1f}" if "us_per_step" in c else "-",
                     f"{c['us_per_call']:.2f}" if "us_per_call" in c else "-", f"{c['peak_rss_mb']:.0f}"))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(x.ljust(w[i]) for i, x in enumerate(r)) for r in rows]
    u, s = rep["uniaxial"], rep["sixdof"]
    lines += ["",
              f"uniaxial ATTC as shipped: real-time factor {u['rtf']:.3g}, in-process {u['rtf_in_process']:.3g}",
              f"common 0.1 ms Jacobi step: a/b (fmpy.ssp) {u['a_over_b']:.3f}, a/c (libcosimpy) {u['a_over_c']:.3f},"
              f" a/d (no FMI) {u['a_over_d']:.3f} (targets < 1, < 1); as shipped a/d {u['shipped_a_over_d']:.3f} (the FMI "
              "calls' cost: in-process, one compiled loop makes none)",
              f"final values vs shakefmu's master (largest relative difference): libcosimpy "
              f"{u['final_rel_diff_c']:.2g}, in-process {u['final_rel_diff_d']:.2g}, fmpy.ssp "
              f"{u['final_rel_diff_b']:.2g} (fmpy.ssp starts every connection at 0, not at the FMUs' initial outputs)",
              f"6-DOF ADC: real-time factor {s['rtf']:.3g}, in-process {s['rtf_in_process']:.3g}, a/d {s['a_over_d']:.3f}",
              f"FMI calls alone (a do-nothing pythonfmu FMU: {rep['call_floor_us']['us_per_call']:.2f} us a call) "
              f"cap the real-time factor at {u['rtf_ceiling_fmi_calls']:.3g} (uniaxial, "
              f"{rep['cases']['uniaxial_a']['calls_per_step']:.1f} calls per {1e3 * u['step_s']:g} ms step) and "
              f"{s['rtf_ceiling_fmi_calls']:.3g} (6-DOF, {rep['cases']['sixdof_a']['calls_per_step']:.1f} calls per "
              f"{1e3 * s['step_s']:g} ms step)",
              f"over that ceiling: uniaxial {u['rtf_over_ceiling']:.2f} through FMI (target >= 0.5), "
              f"{u['in_process_rtf_over_ceiling']:.2f} in-process (>= 1.0); 6-DOF {s['rtf_over_ceiling']:.2f} "
              f"through FMI (>= 0.4), {s['in_process_rtf_over_ceiling']:.2f} in-process (>= 1.5)",
              f"instantiation: at most {rep['instantiate_ms_max']:.0f} ms per FMU (target <= 100)",
              rep.get("kernels", "")]
    return "\n".join(lines)


if __name__ == "__main__":
    _worker(sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4])
