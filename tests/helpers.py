"""Small builders for test systems (plain SSP System objects around built FMUs)."""
import csv
import math
import subprocess
import sys

import numpy as np

from shakefmu.cosim.ssp import Component, Connection, Parameter, System


def plant_pair(fmu_dir, step, algorithm="gauss-seidel", linear=True, ct=None, noise=False, stop=1.0,
               extrapolate=False):
    """Actuator + platform joined by force and piston motion; actuator.u left free; ``extrapolate``
    turns on both FMUs' ``extrapolate_inputs``."""
    comps = [Component("platform", "UniaxialPlatform.fmu", fmu_dir / "UniaxialPlatform.fmu"),
             Component("actuator", "HydraulicActuator.fmu", fmu_dir / "HydraulicActuator.fmu")]
    cons = [Connection(("actuator", "Fa"), ("platform", "Fa")),
            Connection(("platform", "xa"), ("actuator", "xa")),
            Connection(("platform", "va"), ("actuator", "va"))]
    # growing oscillations (a Jacobi joint at too long a step) are the point here: run on at the stops
    params = [Parameter("actuator", "linear", bool(linear), "Boolean"),
              Parameter("platform", "halt_on_end_stop", False, "Boolean")]
    if ct is not None:
        params.append(Parameter("platform", "ct", float(ct), "Real"))
    if extrapolate:
        params += [Parameter(c, "extrapolate_inputs", True, "Boolean") for c in ("platform", "actuator")]
    if not noise:
        params += [Parameter("platform", "noise_xa", 0.0), Parameter("platform", "noise_at", 0.0)]
    return System("pair", comps, cons, params, step=step, algorithm=algorithm,
                  order=["platform", "actuator"], start_time=0.0, stop_time=stop)


def prony_modes(y, h, order):
    """Continuous-time poles of an AR(order) model fitted exactly to a free response ``y``."""
    y = np.asarray(y, float)
    n = y.size
    H = np.column_stack([y[order - k - 1:n - k - 1] for k in range(order)])
    a, *_ = np.linalg.lstsq(H, y[order:], rcond=None)
    z = np.roots(np.concatenate([[1.0], -a]))
    return np.log(z.astype(complex)) / h


def oil_mode(poles, lo=20.0, hi=80.0):
    c = [p for p in poles if p.imag > 0 and lo <= abs(p) / (2 * math.pi) <= hi]
    p = min(c, key=abs)
    return abs(p) / (2 * math.pi), -p.real / abs(p)


def spec_copy(dest, fmu_dir, name):
    """The shipped system ``name`` (.ssd and .ssv) copied into ``dest``, its FMUs those in ``fmu_dir``."""
    from conftest import ROOT
    ssd = (ROOT / "system_specs" / f"{name}.ssd").read_text().replace("../fmus/", f"{fmu_dir}/")
    (dest / f"{name}.ssd").write_text(ssd)
    (dest / f"{name}.ssv").write_text((ROOT / "system_specs" / f"{name}.ssv").read_text())
    return dest / f"{name}.ssd"


def cli_process(args, cwd, timeout, quiet=True):
    """shakefmu's CLI in its own process (where the process is the point: signals, a foreign FMU's
    crash, forked workers), ``-q`` added unless ``quiet`` is false."""
    return subprocess.run([sys.executable, "-m", "shakefmu.cli"] + [str(a) for a in args] + (["-q"] if quiet else []),
                          capture_output=True, text=True, cwd=cwd, timeout=timeout)


def sweep_cli(args, cwd, timeout=1200):
    """``shakefmu sweep ARGS`` in its own process."""
    return cli_process(["sweep"] + list(args), cwd, timeout, quiet=False)


def csv_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def cli_main(args, cwd, timeout=None):
    """shakefmu's CLI run in this process through ``main(argv)``, from ``cwd``, its output and log
    captured: a :class:`subprocess.CompletedProcess` as the same command in its own process gives
    (for tests not about the process itself: signals, exit handlers, a foreign FMU's crash). An
    uncaught exception is not caught here: it fails the test, as a traceback would."""
    import contextlib
    import io
    import logging
    import os
    from shakefmu.cli import main
    args = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    handler = logging.StreamHandler(err)  # where basicConfig would send the log in a process of its own
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    handler.setLevel(logging.INFO if "-v" in args or "--verbose" in args else logging.WARNING)
    root = logging.getLogger()
    level = root.level
    root.addHandler(handler)
    root.setLevel(min(level or logging.WARNING, handler.level))
    old = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(args)
            except SystemExit as e:  # argparse's usage errors
                rc = e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    finally:
        os.chdir(old)
        root.removeHandler(handler)
        root.setLevel(level)
    return subprocess.CompletedProcess(["shakefmu"] + args, rc, out.getvalue(), err.getvalue())
