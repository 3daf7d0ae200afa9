"""The compiled loop's kernel (shakefmu.cosim.fused.run_ticks) on two made-up components, against
the same ticks written out in Python: decimations, the Gauss-Seidel order, records, a step's flags
and the resume after them, a value turning non-finite."""
import math

import numpy as np
import pytest

from shakefmu.cosim import fused
from shakefmu.models import jit

pytestmark = pytest.mark.skipif(not jit.enabled(), reason="the compiled loop needs numba")

H = 1e-3
FLAG_AT, NAN_AT = 3, 4  # array slots: the tick time from which a step flags (once) or writes NaN


def _entry():
    import numba as nb
    t = nb.types
    sig = t.int32(t.float64, t.float64, t.CPointer(t.float64), t.int64)

    @nb.cfunc(sig)
    def step(tt, h, p, n):  # array: input, output, steps taken, flag time, NaN time
        io = nb.carray(p, n)
        io[2] += 1.0
        io[1] = 0.5 * io[1] + 0.25 * io[0] + tt + 10.0 * h
        if io[NAN_AT] >= 0.0 and tt >= io[NAN_AT]:
            io[1] = math.nan
        if io[FLAG_AT] >= 0.0 and tt >= io[FLAG_AT]:
            io[FLAG_AT] = -1.0
            return 7
        return 0
    return step


def _python(n_ticks, d, flag_at=(-1.0, -1.0), nan_at=(-1.0, -1.0)):
    """The same ticks in Python: a (every tick) reads b's output, b (every d-th) reads a's."""
    a, b = [0.0, 0.0, 0.0, flag_at[0], nan_at[0]], [0.0, 0.0, 0.0, flag_at[1], nan_at[1]]
    vals = [0.0, 0.0]
    for n in range(n_ticks):
        t = round(n * H * 1e9) / 1e9  # the time and step to the nanosecond, as the FMUs' binary passes them
        for io, dd, src, dst in ((a, 1, 1, 0), (b, d, 0, 1)):
            if n % dd == 0:
                io[0] = vals[src]
                io[1] = 0.5 * io[1] + 0.25 * io[0] + t + 10.0 * (round(dd * H * 1e9) / 1e9)
                io[2] += 1.0
                if io[4] >= 0.0 and t >= io[4]:
                    io[1] = math.nan
                vals[dst] = io[1]
        if not math.isfinite(sum(vals)):
            return n, vals, a, b
    return n_ticks, vals, a, b


def _loop(d, flag_at=(-1.0, -1.0), nan_at=(-1.0, -1.0), every=2):
    step = _entry()
    ios = [np.array([0.0, 0.0, 0.0, flag_at[k], nan_at[k]]) for k in range(2)]
    flagged = []
    rows = [dict(entry=step.address, addr=io.ctypes.data, n=io.size, io=io, d=dd, name=name,
                 ins=[(0, src)], outs=[(1, dst)], on_flags=lambda f, t, h, nm=name: flagged.append((nm, f, t)))
            for io, dd, name, src, dst in ((ios[0], 1, "a", 1, 0), (ios[1], d, "b", 0, 1))]
    return fused.Loop(rows, [], 2, every), ios, flagged, step


@pytest.mark.parametrize("d", [1, 3])
def test_the_kernel_ticks_as_the_python_loop(d):
    loop, ios, _, _keep = _loop(d)
    n, recs = 0, []
    while n < 2500:  # three calls of at most CHUNK ticks
        why, n_at, _, _, k = loop.run(n, 2500, 0, 0, 0.0, H)
        assert why == fused.DONE and n_at == min(2500, n + fused.CHUNK)
        recs += [(int(m), list(r)) for m, r in zip(loop.rec_n[:k], loop.rec[:k])]
        n = n_at
    _, vals, a, b = _python(2500, d)
    assert loop.vals.tolist() == vals and ios[0].tolist() == a and ios[1].tolist() == b
    assert [m for m, _ in recs] == list(range(2, 2501, 2))  # every second tick, by its end
    _, at_1000, _, _ = _python(1000, d)
    assert dict(recs)[1000] == at_1000 and a[2] == 2500 and b[2] == -(-2500 // d)


def test_a_flag_returns_the_component_and_the_loop_resumes_after_it():
    t_flag = 0.0105  # b (every 3rd tick) flags on its first step from t >= 10.5 ms: tick 12
    loop, ios, _, _keep = _loop(3, flag_at=(-1.0, t_flag))
    why, n_at, j, flags, k = loop.run(0, 40, 0, 0, 0.0, H)
    assert (why, n_at, j, flags) == (fused.FLAGS, 12, 1, 7) and k == 6  # ticks 0-11 done, every second recorded
    name, d, _ = loop.component(n_at, j)
    assert (name, d) == ("b", 3)
    why, n_at, _, _, _ = loop.run(12, 40, 1, 1, 0.0, H)  # b has stepped: its outputs on, then tick 13
    assert why == fused.DONE and n_at == 40
    _, vals, a, b = _python(40, 3)
    assert loop.vals.tolist() == vals and ios[0][:3].tolist() == a[:3] and ios[1][:3].tolist() == b[:3]


def test_a_non_finite_value_stops_the_kernel_at_its_tick():
    loop, _, _, _keep = _loop(1, nan_at=(0.0205, -1.0))
    why, n_at, _, _, k = loop.run(0, 100, 0, 0, 0.0, H)
    n_py, vals, _, _ = _python(100, 1, nan_at=(0.0205, -1.0))
    assert why == fused.NOT_FINITE and n_at == n_py == 21
    assert k == 10 and loop.rec_n[k - 1] == 20  # the ticks before it are recorded, not it
    assert [math.isnan(x) for x in loop.vals] == [math.isnan(x) for x in vals] == [True, True]
