"""studies.direct's plain loops (no master, no adapters) run the same models and controllers as the
shipped FMU systems: built from the very objects the FMUs' adapters made, they give the system's
signals to 1e-10 of each signal's peak (measured: 1e-12 uniaxial over 10 s of Kobe, the reference
looked up at times the FMU rounds to the nanosecond; the 6-DOF loop bit for bit)."""
import numpy as np
import pytest

from helpers import spec_copy
from shakefmu.cosim.master import Execution
from shakefmu.cosim.observers import MemoryRecorder
from shakefmu.cosim.ssp import read_ssd
from shakefmu.studies.direct import simulate_sixdof, simulate_uniaxial

pytestmark = pytest.mark.slow
TOL = 1e-10


def system_run(spec, stop):
    """The system in-process (bit-identical to FMI, tests/system/test_masters.py), and its adapters."""
    rec = MemoryRecorder()
    with Execution(read_ssd(spec), observers=[rec], in_process=True) as ex:
        slaves = {n: f.fmu.slave for n, f in ex.fmus.items()}
        ex.simulate_until(stop)
    return rec, slaves


def worst(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


def test_the_uniaxial_loop_is_the_attc_system(tmp_path, fmu_dir):
    spec = spec_copy(tmp_path, fmu_dir, "uniaxial_attc")
    stop = 8.0  # Kobe moves the table well above the noise by 8 s
    rec, sl = system_run(spec, stop)
    ctl = sl["ctrl"].make_controller(2 * read_ssd(spec).step)  # the first step's controller, fresh
    p = sl["platform"]
    o = simulate_uniaxial(lambda a, v, d, xa, pL: ctl.step(v, d, xa, pL), sl["ground"].ref, stop,
                          act=sl["actuator"].model.p, plat=p.model.p, noise_xa=p.noise_xa, noise_at=p.noise_at,
                          seed=p.seed, preview=float(sl["ground"].preview), with_pressure=True)
    at = rec["platform.at_m"][2::2]  # the loop records at the control rate, after each control period
    assert at.shape == o["at_m"].shape and np.max(np.abs(at)) > 0.2  # 30 times the accelerometer noise
    assert worst(at, o["at_m"]) < TOL
    assert worst(rec["platform.xa"][2::2], o["xa"]) < TOL
    assert worst(rec["ctrl.u"][2::2], o["u"]) < TOL


def test_the_sixdof_loop_is_the_adc_system(tmp_path, fmu_dir):
    spec = spec_copy(tmp_path, fmu_dir, "sixdof_adc")
    stop = 1.0
    rec, sl = system_run(spec, stop)
    ctl = sl["ctrl"].make_controller(2 * read_ssd(spec).step)

    class Controller:
        def step(self, *signals):
            ctl.step(*signals)
            return np.array(ctl.u)

    p = sl["platform"]
    o = simulate_sixdof(Controller(), sl["ref"].refs, stop, plat=p.model.p, act=sl["act1"].model.p,
                        noise_xa=p.noise_xa, noise_aa=p.noise_aa, seed=p.seed, preview=float(sl["ref"].preview))
    assert sl["ref"].preview > 1e-3  # the shipped design's preview is in the loop
    for name, key in (("platform.xa", "xa"), ("ctrl.u", "u")):
        mine = np.column_stack([rec[f"{name}[{i + 1}]"] for i in range(8)])[2::2]
        assert mine.shape == o[key].shape and np.max(np.abs(mine)) > 0
        assert worst(mine, o[key]) < TOL, name
