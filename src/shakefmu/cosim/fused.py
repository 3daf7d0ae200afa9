"""The master's Gauss-Seidel loop as one compiled kernel, for a system whose every component runs
in-process with a compiled step.

In-process, each component of the shipped systems is stepped by its adapter's C entry on its array
(:meth:`~shakefmu.cosim.inprocess.InProcessInstance.row_tick`). What is left of a tick is the master's
own Python: per component, copying its inputs into its array, the call, copying its outputs back,
then the feedthrough refresh, the finiteness check and the record. For the 11 components of the
6-DOF system that is most of a tick. :func:`run_ticks` does all of it in one compiled loop over many
ticks: it calls each component's C entry (the function the FMU's binary calls) through its address,
on the adapter's own array, in the same order and with the same time and step the per-component
path passes, so the results are the same bit for bit (tested). The values of a tick are the same
slots of one float64 array the master's value list has.

The kernel returns to Python only to hand over recorded ticks, when a step returns flags (the
adapter reports them as its step would and the step stands or is refused; the loop then resumes
after that component), and when a value is not finite. The master checks Ctrl-C and moves its
progress bar between calls (at most :data:`CHUNK` ticks each).
"""
import math

import numpy as np

from ..models import jit

#: ticks per call of the kernel: about 1 ms of the uniaxial system, 5 ms of the 6-DOF one (Ctrl-C and the
#: progress bar are served between calls)
CHUNK = 1000

#: bound by :func:`_bind` when the loop is compiled: numba's carray and the two intrinsics below
carray = _call_entry = _pointer = None

# the kernel's state out: (why it returned, tick, due position, flags, records); why:
DONE, FLAGS, NOT_FINITE = 0, 1, 2


def _bind():
    """numba's carray and two intrinsics, bound as this module's globals (numba is imported only
    when a loop is built): ``_call_entry(address, t, h, array address, n)`` calls a C entry of
    ``int32 f(double, double, double *, int64)`` (:func:`shakefmu.models.jit.c_entry`), and
    ``_pointer(address)`` is a ``double *`` at an address."""
    g = globals()
    if g["_call_entry"] is not None:
        return
    from llvmlite import ir
    from numba import carray as nb_carray
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def call_entry(typingctx, fn, t, h, io, n):
        sig = types.int32(types.int64, types.float64, types.float64, types.int64, types.int64)

        def codegen(context, builder, signature, args):
            fn_, t_, h_, io_, n_ = args
            dbl = ir.DoubleType()
            fnty = ir.FunctionType(ir.IntType(32), [dbl, dbl, dbl.as_pointer(), ir.IntType(64)])
            return builder.call(builder.inttoptr(fn_, fnty.as_pointer()),
                                [t_, h_, builder.inttoptr(io_, dbl.as_pointer()), n_])
        return sig, codegen

    @intrinsic
    def pointer(typingctx, address):
        sig = types.CPointer(types.float64)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], ir.DoubleType().as_pointer())
        return sig, codegen

    g["carray"], g["_call_entry"], g["_pointer"] = nb_carray, call_entry, pointer


def due_phases(decimations):
    """The components due at each phase of their decimations' common period (the master's loop and
    this one step by it).

    Parameters
    ----------
    decimations : list of int
        Each component's, in the stepping order.

    Returns
    -------
    list of list of int
        For each tick ``n``, at ``n % len(...)``: the indices of the components that step.
    """
    period = 1
    for d in decimations:
        period = period * d // math.gcd(period, d)
    return [[i for i, d in enumerate(decimations) if p % d == 0] for p in range(period)]


def warm(progress=None):
    """Compile, or load from the cache, every model kernel and this loop: what a command that runs
    systems in-process in worker processes does first, so that none of them compiles.

    Parameters
    ----------
    progress : callable or None
        As :func:`shakefmu.models.jit.warm` takes it.

    Returns
    -------
    float
        Seconds spent compiling.
    """
    return jit.warm(progress, [m.__name__ for m in jit.kernel_modules()] + [__name__])


def _example():
    _bind()
    i2 = np.zeros((0, 2), np.int64)
    return (0, 0, 0, 0, 0.0, 1e-3, np.zeros(1), np.zeros((0, 8), np.int64), np.zeros(2, np.int64),
            np.zeros(0, np.int64), i2, np.zeros((0, 7), np.int64), np.zeros((1, 1)), np.zeros(1, np.int64), 1,
            np.zeros(5, np.int64))


@jit.kernel(_example)
def run_ticks(n_from, n_to, j_from, skip, t0, h, vals, rows, due_ptr, due_rows, maps, ft, rec, rec_n, rec_every,
              state):
    """Gauss-Seidel ticks ``n_from`` to ``n_to`` of the components in ``rows``.

    Parameters
    ----------
    n_from, n_to : int
        Ticks of the base step from the start time.
    j_from, skip : int
        Start tick ``n_from`` at its ``j_from``-th due component; ``skip`` 1: that component has
        stepped (its flags were reported), only its outputs are copied.
    t0, h : float
        The start time and the base step [s].
    vals : numpy.ndarray
        The master's values, updated in place.
    rows : numpy.ndarray
        int64 (components, 8): C entry, array address, length, decimation, then the ranges in
        ``maps`` of its inputs and of its outputs.
    due_ptr, due_rows : numpy.ndarray
        The components due at phase ``p`` of the decimations' period: ``due_rows[due_ptr[p]:due_ptr[p + 1]]``.
    maps : numpy.ndarray
        int64 (n, 2): (array slot, value slot) of each input and output.
    ft : numpy.ndarray
        int64 (n, 7): the feedthrough refresh at each tick's end: outputs entry (0: none), array
        address, length, the ranges in ``maps`` of its inputs and of its fed-through outputs.
    rec, rec_n : numpy.ndarray
        The values and tick of every ``rec_every``-th tick, from row 0.
    rec_every : int
        Ticks between records.
    state : numpy.ndarray
        int64 (5) out: why it returned (DONE, FLAGS, NOT_FINITE), the tick, the due position, the
        flags, the records written.
    """
    period = due_ptr.size - 1
    nv = vals.size
    k = 0
    for n in range(n_from, n_to):
        t = t0 + n * h
        tr = np.rint(t * 1e9) / 1e9  # as ShakeSlave.do_step and the binary round them
        p = n % period
        j0 = due_ptr[p] + (j_from if n == n_from else 0)
        for j in range(j0, due_ptr[p + 1]):
            r = due_rows[j]
            io = carray(_pointer(rows[r, 1]), rows[r, 2])
            if not (skip != 0 and n == n_from and j == j0):
                for m in range(rows[r, 4], rows[r, 5]):
                    io[maps[m, 0]] = vals[maps[m, 1]]
                hr = rows[r, 3] * h
                hh = np.rint(hr * 1e9) / 1e9
                flags = _call_entry(rows[r, 0], tr, hh if hh != 0.0 else hr, rows[r, 1], rows[r, 2])
                if flags != 0:
                    state[0], state[1], state[2], state[3], state[4] = FLAGS, n, j - due_ptr[p], flags, k
                    return
            for m in range(rows[r, 6], rows[r, 7]):
                vals[maps[m, 1]] = io[maps[m, 0]]
        for f in range(ft.shape[0]):
            io = carray(_pointer(ft[f, 1]), ft[f, 2])
            for m in range(ft[f, 3], ft[f, 4]):
                io[maps[m, 0]] = vals[maps[m, 1]]
            if ft[f, 0] != 0:
                _call_entry(ft[f, 0], 0.0, 0.0, ft[f, 1], ft[f, 2])
            for m in range(ft[f, 5], ft[f, 6]):
                vals[maps[m, 1]] = io[maps[m, 0]]
        s = 0.0
        for i in range(nv):
            s += vals[i]
        if not np.isfinite(s):
            state[0], state[1], state[2], state[3], state[4] = NOT_FINITE, n, 0, 0, k
            return
        if (n + 1) % rec_every == 0:
            for i in range(nv):  # a loop: the slice assignment's broadcasting took 1.8 s to compile
                rec[k, i] = vals[i]
            rec_n[k] = n + 1
            k += 1
    state[0], state[1], state[2], state[3], state[4] = DONE, n_to, 0, 0, k


class Loop:
    """The tables :func:`run_ticks` runs a system by.

    Parameters
    ----------
    rows : list of dict
        Per component in the Gauss-Seidel order: its decimation ``d``, ``name`` and what
        :meth:`~shakefmu.cosim.inprocess.InProcessInstance.fused_row` gives.
    refreshes : list of dict
        The feedthrough refreshes, as :meth:`~shakefmu.cosim.inprocess.InProcessInstance.fused_refresh`
        gives them.
    n_values : int
        The master's value slots.
    rec_every : int
        Record every ``rec_every``-th tick.
    """

    def __init__(self, rows, refreshes, n_values, rec_every):
        _bind()
        self._step = jit.compiled(run_ticks)
        maps = []

        def span(pairs):
            a = len(maps)
            maps.extend(pairs)
            return a, len(maps)
        table = []
        for r in rows:
            table.append((r["entry"], r["addr"], r["n"], r["d"]) + span(r["ins"]) + span(r["outs"]))
        fts = []
        for f in refreshes:
            fts.append((f["entry"], f["addr"], f["n"]) + span(f["ins"]) + span(f["outs"]))
        self.rows = np.array(table, np.int64).reshape(-1, 8)
        self.ft = np.array(fts, np.int64).reshape(-1, 7)
        self.maps = np.array(maps, np.int64).reshape(-1, 2)
        due = due_phases([r["d"] for r in rows])
        self.due_ptr = np.cumsum([0] + [len(x) for x in due]).astype(np.int64)
        self.due_rows = np.array([i for x in due for i in x], np.int64)
        self.names = [r["name"] for r in rows]
        self.decimations = [r["d"] for r in rows]
        self.on_flags = [r["on_flags"] for r in rows]
        self._keep = [r["io"] for r in rows] + [f["io"] for f in refreshes]  # the addresses stay valid
        self.rec_every = int(rec_every)
        self.vals = np.zeros(n_values)
        self.rec = np.zeros((CHUNK // self.rec_every + 1, n_values))
        self.rec_n = np.zeros(len(self.rec), np.int64)
        self.state = np.zeros(5, np.int64)

    def run(self, n_from, n_to, j_from, skip, t0, h):
        """Ticks ``n_from`` to at most ``n_from + CHUNK`` (see :func:`run_ticks`).

        Parameters
        ----------
        n_from, n_to : int
            The ticks.
        j_from, skip : int
            Where tick ``n_from`` resumes, as :func:`run_ticks` takes them.
        t0, h : float
            The start time and the base step [s].

        Returns
        -------
        why, n, j, flags, records : int
            As :func:`run_ticks` leaves them in its state; the records are ``rec[:records]``.
        """
        n_to = min(n_to, n_from + CHUNK)
        self._step(n_from, n_to, j_from, skip, t0, h, self.vals, self.rows, self.due_ptr, self.due_rows,
                   self.maps, self.ft, self.rec, self.rec_n, self.rec_every, self.state)
        return tuple(int(x) for x in self.state)

    def component(self, n, j):
        """The ``j``-th component due at tick ``n``.

        Parameters
        ----------
        n, j : int
            The tick and the due position, as :func:`run_ticks` returned them.

        Returns
        -------
        name : str
        decimation : int
        on_flags : callable
            As :meth:`~shakefmu.cosim.inprocess.InProcessInstance.fused_row` gives it.
        """
        p = n % (self.due_ptr.size - 1)
        r = int(self.due_rows[self.due_ptr[p] + j])
        return self.names[r], self.decimations[r], self.on_flags[r]
