"""The execution object: stepped in pieces it is the whole run, bit for bit; a saved state
restored gives the same continuation; reset goes back to the start; bad calls are refused by name."""
import numpy as np
import pytest

from helpers import spec_copy
from shakefmu.cosim.master import Execution, Master
from shakefmu.cosim.observers import MemoryRecorder
from shakefmu.cosim.ssp import read_ssd
from shakefmu.errors import SpecError

STOP = 0.25  # [s]: 1000 ticks of the 0.25 ms plant joint, the controller stepping every other one


@pytest.fixture(scope="module")
def spec(tmp_path_factory, fmu_dir):
    return spec_copy(tmp_path_factory.mktemp("ex"), fmu_dir, "uniaxial_attc")


@pytest.mark.parametrize("in_process", [False, True], ids=["fmi", "in-process"])
def test_stepped_in_pieces_is_the_whole_run(spec, in_process):
    whole = MemoryRecorder()
    info = Master(read_ssd(spec), observers=[whole], in_process=in_process).run(STOP)
    assert info.complete and info.steps == 1000
    pieces = MemoryRecorder()
    with Execution(read_ssd(spec), observers=[pieces], in_process=in_process) as ex:
        ex.step(1)  # an odd tick: the controller (decimation 2) is between its steps
        ex.step(333)
        ex.simulate_until(0.1)
        assert ex.time == pytest.approx(0.1) and ex.n == 400
        ex.simulate_until(STOP)
        last = ex.value("platform", "at_m")
    assert pieces.data.shape == whole.data.shape and np.array_equal(pieces.data, whole.data)
    assert last == whole["platform.at_m"][-1] and np.max(np.abs(whole["platform.at_m"])) > 0.01
    assert ex.info.complete and ex.info.t_end == pytest.approx(STOP)


@pytest.mark.parametrize("in_process", [False, True], ids=["fmi", "in-process"])
def test_a_restored_state_continues_as_the_first_time(spec, in_process):
    cols = [("platform", "at_m"), ("actuator", "Fa"), ("ctrl", "u")]
    with Execution(read_ssd(spec), in_process=in_process) as ex:
        ex.reset()  # saves the start
        ex.simulate_until(0.1)
        s = ex.save_state()
        first = []
        for _ in range(200):
            ex.step()
            first.append([ex.value(c, v) for c, v in cols])
        ex.restore_state(s)
        assert ex.n == 400
        again = []
        for _ in range(200):
            ex.step()
            again.append([ex.value(c, v) for c, v in cols])
        ex.reset()
        assert ex.n == 0
        ex.simulate_until(0.1)
        ex.step(200)
        from_start = [ex.value(c, v) for c, v in cols]
    assert first == again and len({tuple(r) for r in first}) > 100  # it moved, and the same way
    assert from_start == first[-1]


def test_params_given_as_a_dict_reach_the_fmus(spec):
    with Execution(read_ssd(spec), params={"platform.mt": 300.0, "platform.seed": 3}) as ex:
        assert ex.fmus["platform"].get_value("mt") == 300.0 and ex.fmus["platform"].get_value("seed") == 3


def test_bad_calls_are_refused_by_name(spec):
    with pytest.raises(SpecError, match="params: 'mt'"):
        Execution(read_ssd(spec), params={"mt": 300.0})
    with Execution(read_ssd(spec)) as ex:
        ex.step(10)
        with pytest.raises(SpecError, match="before the current time"):
            ex.simulate_until(0.001)
        with pytest.raises(SpecError, match="not a whole number of steps"):
            ex.simulate_until(0.01001)
        with pytest.raises(SpecError, match="decimation 2 of"):
            ex.simulate_until(0.01 + 0.00025)
        with pytest.raises(SpecError, match="platform.nothing"):
            ex.value("platform", "nothing")
        with pytest.raises(SpecError, match="start state was not saved"):
            ex.reset()
        with pytest.raises(SpecError, match="not one of this execution's"):
            ex.restore_state(object())
        assert ex.n == 10


@pytest.mark.parametrize("system", ["uniaxial_attc", "sixdof_adc"])
def test_outputs_read_together_are_the_outputs_read_one_by_one(tmp_path, fmu_dir, system):
    """Each adapter evaluates an output group once per get_real call: a call asking for every output,
    in any order, must give what asking for each alone gives."""
    spec = spec_copy(tmp_path, fmu_dir, system)
    rng = np.random.default_rng(1)
    with Execution(read_ssd(spec), in_process=True) as ex:
        ex.step(41)  # mid-way through a controller period, the table moving
        for name, inst in ex.fmus.items():
            slave = inst.fmu.slave
            vrs = [v.valueReference for v in inst.md.modelVariables
                   if v.type == "Real" and v.causality == "output"]
            alone = {vr: slave.get_real([vr])[0] for vr in vrs}
            for order in (vrs, vrs[::-1], list(rng.permutation(vrs))):
                together = slave.get_real([int(v) for v in order])
                assert together == [alone[vr] for vr in order], name
            assert any(v != 0.0 for v in alone.values()) or name == "ctrl", name


@pytest.mark.parametrize("system", ["uniaxial_attc", "sixdof_adc"])
def test_the_benchs_fmi_calls_per_step_are_the_calls_the_master_makes(tmp_path, fmu_dir, system, monkeypatch):
    """The bench's FMI-call ceiling rests on its count of calls per step: count them instead, through
    FMI (each row's tick makes the calls FMUInstance.raw_calls gives it)."""
    from shakefmu.bench import _calls_per_step
    from shakefmu.cosim.fmu import FMUInstance
    spec = spec_copy(tmp_path, fmu_dir, system)
    calls = [0]

    def counted(f):
        def call(*a):
            calls[0] += 1
            return f(*a)
        return call
    raw = FMUInstance.raw_calls
    monkeypatch.setattr(FMUInstance, "raw_calls", lambda self: tuple(counted(f) for f in raw(self)))
    with Execution(read_ssd(spec)) as ex:
        calls[0] = 0  # the ticks' calls, not initialization's
        ex.step(40)  # a whole number of every component's decimation
    assert calls[0] / 40 == _calls_per_step(ex)
    assert calls[0] > 40 * 3 * len(ex._rows) / 2  # at least set, step and get of each, every other tick


def test_the_6dof_preview_outputs_are_the_reference_ahead(tmp_path, fmu_dir):
    """SixDofMotion's *_pre outputs are its reference 'preview' s ahead, and the shipped ADC system
    feeds them to the controller while scoring against the reference of the moment."""
    spec = spec_copy(tmp_path, fmu_dir, "sixdof_adc")
    system = read_ssd(spec)
    assert {(c.start, c.end) for c in system.connections} >= {(("ref", "a_pre_x"), ("ctrl", "a_ref_x")),
                                                              (("ref", "d_pre_rz"), ("ctrl", "d_ref_rz"))}
    with Execution(system, in_process=True) as ex:
        ref = ex.fmus["ref"].fmu.slave
        assert ref.preview == pytest.approx(2.383e-3, abs=1e-6)
        ex.simulate_until(3.0)  # into the record's motion
        t = ex.time
        for k, d in enumerate(("x", "y", "z")):
            a, v, dd = ref.refs[k].at(t + ref.preview)
            assert (ex.value("ref", f"a_pre_{d}"), ex.value("ref", f"v_pre_{d}"), ex.value("ref", f"d_pre_{d}")) == (a, v, dd)
            assert ex.value("ref", f"a_ref_{d}") == ref.refs[k].at(t)[0] != a
