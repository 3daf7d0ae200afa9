"""The master's compiled loop (shakefmu.cosim.fused) against the other two paths of the same system:
in-process component by component (SHAKEFMU_FUSED=0) and through FMI. The same values bit for bit,
the same records for every kind of observer, the same run stepped in pieces, the same failures."""
import numpy as np
import pytest

from helpers import spec_copy
from shakefmu.cosim.master import Execution, Master
from shakefmu.cosim.observers import CSVRecorder, MemoryRecorder, Observer, SpoolRecorder
from shakefmu.cosim.ssp import read_ssd
from shakefmu.errors import SimulationError
from shakefmu.models import jit

pytestmark = pytest.mark.skipif(not jit.enabled(), reason="the compiled loop needs the compiled models")

FUSED = "in-process, one compiled loop"


class Plain(Observer):
    """An observer with no record_block: the master hands it the compiled loop's ticks one by one."""

    def __init__(self, every=None):
        self.every = every

    def start(self, columns, t0):
        self.rows = []

    def record(self, t, values):
        assert isinstance(values, list) and isinstance(t, float)
        self.rows.append((t, *values))


class SpoolSome(SpoolRecorder):
    """A SpoolRecorder of every fifth column, whatever the system."""

    def __init__(self, every=None):
        super().__init__([], every=every, buffer_rows=5)

    def start(self, columns, t0):
        self.want = list(columns[::5])
        super().start(columns, t0)


def _observers(csv):
    # every=None follows the master's record_every (2 here); 3 and 2 make the loop record every tick
    return [MemoryRecorder(), MemoryRecorder(every=3), SpoolSome(every=2), Plain(), Plain(every=3),
            CSVRecorder(csv, buffer_rows=7)]


def _run(spec, stop, path, csv, monkeypatch):
    monkeypatch.setenv("SHAKEFMU_FUSED", "0" if path == "rows" else "1")
    obs = _observers(csv)
    m = Master(read_ssd(spec), observers=obs, in_process=path != "fmi", record_every=2)
    info = m.run(stop)
    assert info.complete, info.reason
    return info, m.values, obs


def _records(obs):
    mem, mem3, spool, plain, plain3, csv = obs
    return [(mem.time, mem.data), (mem3.time, mem3.data), (spool.time, spool.data), np.array(plain.rows),
            np.array(plain3.rows), csv.path.read_bytes()]


@pytest.mark.parametrize("name,stop,fused", [("uniaxial_attc", 0.6, True), ("sixdof_adc", 0.3, True),
                                             ("sixdof_tvc", 0.3, True), ("uniaxial_dfcs", 0.3, False)])
def test_the_compiled_loop_is_the_component_by_component_run_bit_for_bit(tmp_path, fmu_dir, name, stop, fused,
                                                                         monkeypatch):
    """Every recorded value of every observer, the CSV bytes and the final values are those of the
    other two paths; a system with a component without a compiled step (DFCS) runs component by
    component, and says so."""
    spec = spec_copy(tmp_path, fmu_dir, name)
    got = {}
    for path in ("fused", "rows", "fmi"):
        got[path] = _run(spec, stop, path, tmp_path / f"{path}.csv", monkeypatch)
    assert got["fused"][0].path == (FUSED if fused else "in-process")
    assert got["rows"][0].path == "in-process" and got["fmi"][0].path == "through FMI"
    ref = _records(got["fused"][2])
    n_ticks = int(round(stop / read_ssd(spec).step))
    assert ref[0][1].shape[0] == n_ticks // 2 + 1 and ref[1][1].shape[0] == n_ticks // 3 + 1
    assert ref[2][1].shape == (n_ticks // 2 + 1, len(got["fused"][0].columns[::5]))
    assert np.max(np.abs(ref[0][1])) > 0  # the table moved
    for path in ("rows", "fmi"):
        info, values, obs = got[path]
        assert values == got["fused"][1], path
        for a, b in zip(ref, _records(obs)):
            if isinstance(a, bytes):
                assert a == b and len(a) > 1000, path
            elif isinstance(a, tuple):
                assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]), path
            else:
                assert np.array_equal(a, b), path


def test_the_compiled_loop_stepped_in_pieces_with_an_input_set_between_is_the_same_run(tmp_path, fmu_dir,
                                                                                       monkeypatch):
    """step, simulate_until, save_state and restore_state, and a free input set by the caller between
    pieces: the compiled loop's values are the per-component path's after the same calls."""
    spec = spec_copy(tmp_path, fmu_dir, "uniaxial_attc")
    finals = {}
    for path in ("fused", "rows"):
        monkeypatch.setenv("SHAKEFMU_FUSED", "0" if path == "rows" else "1")
        rec = MemoryRecorder()
        with Execution(read_ssd(spec), observers=[rec], in_process=True) as ex:
            assert ex.info.path == (FUSED if path == "fused" else "in-process")
            ex.step(1)
            ex.step(13)  # in the middle of a controller period
            ex.simulate_until(0.1)
            ex.set_input("platform", "Fs", 150.0)  # a specimen's force on the table [N]
            s = ex.save_state()
            ex.step(77)
            first = list(ex.values)
            ex.restore_state(s)
            ex.step(77)
            assert ex.values == first, path
            ex.set_input("platform", "Fs", -40.0)
            ex.simulate_until(0.3)
            finals[path] = (list(ex.values), ex.value("platform", "at"), ex.n)
    assert finals["fused"] == finals["rows"]
    assert finals["fused"][2] == 1200 and finals["fused"][1] != 0.0


def test_the_compiled_loop_fails_as_the_component_by_component_run(tmp_path, fmu_dir, monkeypatch):
    """A non-finite input given between pieces: the same failure, at the same time, with the same
    values left, on both paths."""
    spec = spec_copy(tmp_path, fmu_dir, "uniaxial_attc")
    out = {}
    for path in ("fused", "rows"):
        monkeypatch.setenv("SHAKEFMU_FUSED", "0" if path == "rows" else "1")
        rec = MemoryRecorder()
        with pytest.raises(SimulationError) as e:
            with Execution(read_ssd(spec), observers=[rec], in_process=True) as ex:
                ex.simulate_until(0.05)
                ex.set_input("platform", "Fs", float("nan"))
                ex.simulate_until(0.1)
        out[path] = (str(e.value), e.value.component, e.value.time, ex.n, rec.time, rec.data)
    f, r = out["fused"], out["rows"]
    assert f[:4] == r[:4] and "non-finite" in f[0] and f[3] == 200, f[0]
    assert np.array_equal(f[4], r[4]) and np.array_equal(f[5], r[5]) and f[4][-1] == pytest.approx(0.05)
