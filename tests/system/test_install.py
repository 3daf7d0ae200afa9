"""A non-editable install, used from a directory outside the checkout: the shipped systems run by name
(specs and FMUs in the user cache), the archives pack from the package, and nothing is written into
the installed package or the working directory."""
import json
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest

import shakefmu
from conftest import ROOT

pytestmark = pytest.mark.interop

REC = "elcentro_1940_RSN6_I-ELC180"
COLS = ["ground.a_ref", "platform.at_m", "platform.xa"]

_RUN = """
import json, sys, numpy as np, shakefmu
r = shakefmu.simulate("uniaxial_attc", record=sys.argv[1], stop_time=0.5, outputs=sys.argv[2:])
np.save("../r.npy", np.column_stack([r[n] for n in r.dtype.names]))
print(json.dumps({"file": shakefmu.__file__, "complete": r.info.complete, "spec": str(r.spec)}))
"""


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A venv that sees this environment's dependencies, with shakefmu installed into it from the
    checkout as a wheel (no editable link back to the source)."""
    d = tmp_path_factory.mktemp("install")
    venv = d / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True,
                   capture_output=True)
    py = venv / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", "--no-deps",
                        str(ROOT)], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["SHAKEFMU_CACHE_DIR"] = str(d / "cache")
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    work = d / "work"
    work.mkdir()
    return venv, py, env, work, d / "cache"


def test_a_shipped_system_runs_by_name_after_a_non_editable_install(installed):
    venv, py, env, work, cache = installed
    r = subprocess.run([str(py), "-c", _RUN, REC, *COLS], capture_output=True, text=True, env=env, cwd=work,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["file"].startswith(str(venv)), f"ran {out['file']}, not the installed package"
    assert out["complete"] and out["spec"].startswith(str(cache))
    for ext in (".ssd", ".ssv"):  # the wheel carried the checkout's own files, not regenerated ones
        ran = (cache / "systems" / shakefmu.__version__ / "system_specs" / "uniaxial_attc").with_suffix(ext)
        assert ran.read_bytes() == (ROOT / "system_specs" / "uniaxial_attc").with_suffix(ext).read_bytes()
    assert list(os.listdir(work)) == []  # no results, FMUs or specs in the working directory
    assert sorted(p.name for p in (cache / "systems" / shakefmu.__version__ / "fmus").glob("*.fmu")) == \
        ["ATTC.fmu", "GroundMotion.fmu", "HydraulicActuator.fmu", "UniaxialPlatform.fmu"]
    # the same numbers as the checkout's own system, bit for bit
    got = np.load(work.parent / "r.npy")
    ref = shakefmu.simulate("uniaxial_attc", record=REC, stop_time=0.5, outputs=COLS)
    assert got.shape == (ref.size, 1 + len(COLS))
    for k, n in enumerate(ref.dtype.names):
        assert np.array_equal(got[:, k], ref[n]), n


def test_an_install_packs_the_archives_and_refuses_to_rewrite_its_models(installed):
    venv, py, env, work, cache = installed
    shakefmu_cmd = str(venv / "bin" / "shakefmu")
    r = subprocess.run([shakefmu_cmd, "identify", "uniaxial_identify", "--save"], capture_output=True, text=True,
                       env=env, cwd=work, timeout=300)
    assert r.returncode == 2 and "installed package" in r.stderr and "Traceback" not in r.stderr, r.stderr
    site = next(venv.glob("lib/python*/site-packages/shakefmu"))
    before = {p: p.stat().st_mtime_ns for p in (site / "data" / "identified").iterdir()}
    r = subprocess.run([shakefmu_cmd, "build", "--ssp", "--out", str(work.parent / "fmus"), "--ssp-dir",
                        str(work.parent / "ssp")], capture_output=True, text=True, env=env, cwd=work, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    archives = sorted(p.stem for p in (work.parent / "ssp").glob("*.ssp"))
    assert archives == sorted(shakefmu.systems())
    with zipfile.ZipFile(work.parent / "ssp" / "sixdof_adc.ssp") as z:
        assert "SystemStructure.ssd" in z.namelist() and "resources/ADC.fmu" in z.namelist()
    assert {p: p.stat().st_mtime_ns for p in (site / "data" / "identified").iterdir()} == before
    assert list(os.listdir(work)) == []
