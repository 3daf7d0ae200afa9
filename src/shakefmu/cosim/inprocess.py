"""The shipped FMUs' own adapter classes run in this process, with no FMI binary in between.

:class:`InProcessInstance` stands in for :class:`~shakefmu.cosim.fmu.FMUInstance`: it reads the
same modelDescription and answers the same fmi2 calls the master makes, but by calling the Python
adapter (:mod:`shakefmu.fmus`) directly instead of going through ctypes, the FMU's shared library and
pythonfmu's wrapper. A system run this way is the no-FMI floor of ``shakefmu bench``: the same
master loop, models, controllers, parameters and results, minus the cost of FMI.

Only FMUs that shakefmu builds can run in-process; a third-party FMU is refused by name.
"""
import copy
import operator

from fmpy.fmi1 import FMICallException

from ..errors import FMUError
from ..fmi.build import ADAPTERS, adapter_class
from ..models.jit import tick_of
from .fmu import FMUInstance, extracted


class _SlaveCalls:
    """The subset of :class:`fmpy.fmi2.FMU2Slave` the master and :class:`FMUInstance` use, answered
    by a pythonfmu slave object. Failures raise :class:`FMICallException` with the status pythonfmu's
    wrapper would return (error = 3), after the slave's log queue is passed to ``on_log``."""

    component = None

    def __init__(self, slave, on_log):
        self.slave = slave
        self._on_log = on_log

    def _drain(self):
        q = self.slave.log_queue
        if q:
            for m in q:
                self._on_log(None, None, int(m.status), m.category, m.msg)
            q.clear()

    def _check(self, fname, ok):
        self._drain()
        if ok is False:
            raise FMICallException(function=fname, status=3)

    # -- the step (the master's set/get go through InProcessInstance.raw_calls) -------------------
    def fmi2DoStep(self, c, t, h, flag):
        ok = self.slave.do_step(t, h)
        if ok is False or self.slave.log_queue:
            self._check("fmi2DoStep", ok)

    # -- lifecycle and single values ---------------------------------------------------------------
    def setupExperiment(self, startTime=0.0, **_):
        self.slave.setup_experiment(startTime, None, None)
        self._drain()

    def enterInitializationMode(self):
        self.slave.enter_initialization_mode()
        self._drain()

    def exitInitializationMode(self):
        self.slave.exit_initialization_mode()
        self._drain()

    def terminate(self):
        self.slave.terminate()
        self._drain()

    def freeInstance(self):
        self._drain()

    def getFMUstate(self):
        # a copy, as the binary's state is: the slave goes on changing its own objects
        return copy.deepcopy(self.slave._get_fmu_state())

    def setFMUstate(self, state):
        self.slave._set_fmu_state(copy.deepcopy(state))
        self._drain()

    def freeFMUstate(self, state):
        pass

    def setReal(self, vr, values):
        self.slave.set_real(list(vr), [float(v) for v in values])

    def setInteger(self, vr, values):
        self.slave.set_integer(list(vr), [int(v) for v in values])

    def setBoolean(self, vr, values):
        self.slave.set_boolean(list(vr), [bool(v) for v in values])

    def setString(self, vr, values):
        self.slave.set_string(list(vr), [str(v) for v in values])

    def getReal(self, vr):
        return self.slave.get_real(list(vr))

    def getInteger(self, vr):
        return self.slave.get_integer(list(vr))

    def getBoolean(self, vr):
        return self.slave.get_boolean(list(vr))

    def getString(self, vr):
        return self.slave.get_string(list(vr))


def _step_status(calls, ok):
    """After a step whose result is ``ok``, with its log passed on: None, or (fmi2 function, status)
    when it was refused."""
    try:
        calls._check("fmi2DoStep", ok)
    except FMICallException as e:
        return "fmi2DoStep", e.status
    return None


def _gather(src):
    """``values -> tuple`` of the values at the slots ``src`` (None for no slot)."""
    if len(src) > 1:
        return operator.itemgetter(*src)
    if src:
        s0 = src[0]
        return lambda v: (v[s0],)
    return None


class InProcessInstance(FMUInstance):
    """A shipped FMU's adapter class instantiated in this process (see the module docstring).

    Parameters
    ----------
    name : str
        Instance (component) name.
    path : str or Path
        The built ``.fmu`` file: its modelDescription and its resources (bundled records) are used.
    """

    def __init__(self, name, path):
        super().__init__(name, path)
        if self.md.modelName not in ADAPTERS:
            raise FMUError(f"component {name}: {self.md.modelName} is not an FMU shakefmu builds, so it "
                           "cannot run in-process")

    def __enter__(self):
        self._unzip = extracted(self.path)
        try:
            cls = adapter_class(self.md.modelName)
            slave = cls(instance_name=self.name, resources=f"{self._unzip}/resources", visible=False)
        except Exception as e:
            self.close()
            raise FMUError(f"component {self.name}: instantiation failed: {type(e).__name__}: {e}") from None
        self.fmu = _SlaveCalls(slave, self._on_log)
        self._instantiated = True
        return self

    def raw_calls(self):
        """(set, get, step) with the signature and status returns of the raw fmi2 calls."""
        calls = self.fmu

        def set_real(c, vr, n, buf):
            calls.slave.set_real(vr, buf)
            return 0

        def get_real(c, vr, n, buf):
            buf[:] = calls.slave.get_real(vr)
            return 0

        def do_step(c, t, h, flag):
            try:
                calls.fmi2DoStep(c, t, h, flag)
            except FMICallException as e:
                return e.status
            return 0
        return set_real, get_real, do_step

    def row_tick(self, in_vr, src, out_vr, o0, vals):
        """The Gauss-Seidel master's three moves on this component as one call: inputs from ``vals``
        at the slots ``src``, fmi2SetReal, fmi2DoStep, fmi2GetReal into ``vals[o0:o0 + len(out_vr)]``.
        The adapter answers the same calls as through :meth:`raw_calls`, with the value references
        looked up once and fewer Python frames on the way.

        Parameters
        ----------
        in_vr, out_vr : list of int
            Input and output value references.
        src : list of int
            The slot in ``vals`` of each input.
        o0 : int
            The slot of the first output (the outputs are contiguous).
        vals : list of float
            The master's values, updated in place.

        Returns
        -------
        callable
            ``tick(t, h)``: None, or (fmi2 function, status) when a call failed.
        """
        slave, calls = self.fmu.slave, self.fmu
        fast = self._compiled_tick(in_vr, src, out_vr, o0, vals)
        if fast is not None:
            return fast
        do_step = slave.do_step
        set_in = slave.real_setter(in_vr) if in_vr else None
        get_out = slave.real_getter(out_vr) if out_vr else None
        o1 = o0 + len(out_vr)
        gather = _gather(src)

        def tick(t, h):
            if gather is not None:
                set_in(gather(vals))
            ok = do_step(t, h)
            if ok is False or slave.log_queue:
                failed = _step_status(calls, ok)
                if failed:
                    return failed
            if get_out is not None:
                vals[o0:o1] = get_out()
            return None
        return tick

    def _compiled_plan(self, in_vr, out_vr):
        """The adapter's compiled step (ShakeSlave.compiled_step) and its variables' {value reference:
        (array slot, is input)}, or None when it has none or a row that sets ``in_vr`` and reads
        ``out_vr`` would set or read a variable outside its array."""
        plan = self.fmu.slave.compiled_step()
        if plan is None:
            return None
        slot = {plan[k]: (plan[k + 1], plan[k + 2]) for k in range(4, len(plan), 3)}
        if not all(slot.get(vr, (0, 0))[1] for vr in in_vr) or not all(vr in slot for vr in out_vr):
            return None
        return plan, slot

    def _compiled(self, in_vr, src, out_vr):
        """The adapter's compiled step for a row that sets ``in_vr`` (from the master's slots ``src``)
        and reads ``out_vr`` (see ShakeSlave.compiled_step): (step kernel, outputs kernel or None, the
        array, [(array slot, master slot)] of the inputs, ``take()`` -> the outputs), or None (see
        :meth:`_compiled_plan`)."""
        c = self._compiled_plan(in_vr, out_vr)
        if c is None:
            return None
        plan, slot = c
        out_addr = plan[3]
        io = self.fmu.slave._io
        outs = [slot[vr][0] for vr in out_vr]
        if outs and outs == list(range(outs[0], outs[0] + len(outs))):
            a, b = outs[0], outs[0] + len(outs)
            take = lambda: io[a:b].tolist()  # noqa: E731
        elif outs:  # from the span of the outputs only: the array may hold long tables
            lo, hi = min(outs), max(outs) + 1
            rel = [k - lo for k in outs]
            pick = operator.itemgetter(*rel) if len(rel) > 1 else (lambda v: (v[rel[0]],))
            take = lambda: pick(io[lo:hi].tolist())  # noqa: E731
        else:
            take = None
        # the kernels the C entries call, called from here (half a ctypes call's cost), on the same array
        cls = type(self.fmu.slave)
        step = tick_of(cls.C_STEP)
        outputs = tick_of(cls.C_OUTPUTS) if out_addr else None
        return step, outputs, io, [(slot[vr][0], s) for vr, s in zip(in_vr, src)], take

    def fused_row(self, in_vr, src, out_vr, o0):
        """This component as a row of the master's compiled loop (:mod:`shakefmu.cosim.fused`): what
        :meth:`row_tick` does, given as the adapter's C entry and array, or None when it has no
        compiled step for the row.

        Parameters
        ----------
        in_vr, out_vr : list of int
            Input and output value references.
        src : list of int
            The master's slot of each input.
        o0 : int
            The master's slot of the first output (the outputs are contiguous).

        Returns
        -------
        dict or None
            ``entry`` (C entry address), ``addr`` and ``n`` (the address and length of the adapter's
            array ``io``, which it keeps for its life), ``ins`` and ``outs`` (lists of (array slot,
            master slot)), ``on_flags(flags, t, h)`` -> None, or (fmi2 function, status)
            when the step is refused.
        """
        row = self._fused(0, in_vr, src, out_vr, range(o0, o0 + len(out_vr)))
        if row is None:
            return None
        calls, event = self.fmu, self.fmu.slave.compiled_event

        def on_flags(flags, t, h):
            return _step_status(calls, event(flags, t, h) is not None)
        row["on_flags"] = on_flags
        return row

    def fused_refresh(self, in_vr, src, ft_vr, ft_slots):
        """This component's feedthrough refresh as a row of the master's compiled loop: what
        :meth:`refresh_tick` does, as the adapter's outputs entry (address, 0 for none) and array, or
        None when it has no compiled step for it.

        Parameters
        ----------
        in_vr, ft_vr : list of int
            Input and fed-through output value references.
        src, ft_slots : list of int
            The master's slot of each input and of each of those outputs.

        Returns
        -------
        dict or None
            ``entry``, ``addr``, ``n``, ``io``, ``ins`` and ``outs`` as :meth:`fused_row` gives them.
        """
        return self._fused(3, in_vr, src, ft_vr, ft_slots) if ft_vr else None

    def _fused(self, entry, in_vr, src, out_vr, out_slots):
        """A row of the compiled loop by the plan's entry at index ``entry`` (0: the step, 3: the
        outputs), its inputs from the master's slots ``src`` and its outputs to ``out_slots``."""
        c = self._compiled_plan(in_vr, out_vr)
        if c is None:
            return None
        plan, slot = c
        return dict(entry=plan[entry], addr=plan[1], n=plan[2], io=self.fmu.slave.compiled_io()[0],
                    ins=[(slot[vr][0], s) for vr, s in zip(in_vr, src)],
                    outs=[(slot[vr][0], s) for vr, s in zip(out_vr, out_slots)])

    def _compiled_tick(self, in_vr, src, out_vr, o0, vals):
        """:meth:`row_tick` by the adapter's compiled step, as the FMU's binary takes it (the same C
        entry on the same array), or None (see :meth:`_compiled`)."""
        c = self._compiled(in_vr, src, out_vr)
        if c is None:
            return None
        entry, _, io, ins, take = c
        slave, calls = self.fmu.slave, self.fmu
        o1 = o0 + len(out_vr)
        event = slave.compiled_event

        def tick(t, h):
            for k, s in ins:
                io[k] = vals[s]
            flags = entry(round(t * 1e9) / 1e9, round(h * 1e9) / 1e9 or h, io)
            if flags:
                failed = _step_status(calls, event(flags, t, h) is not None)
                if failed:
                    return failed
            if take is not None:
                vals[o0:o1] = take()
            return None
        return tick

    def refresh_tick(self, in_vr, src, ft_vr, ft_slots, vals):
        """The master's feedthrough refresh of this component as one call: its inputs from ``vals`` at
        ``src``, then the fed-through outputs ``ft_vr`` read back into ``vals`` at ``ft_slots``.

        Parameters
        ----------
        in_vr, ft_vr : list of int
            Input and fed-through output value references.
        src, ft_slots : list of int
            The slot in ``vals`` of each input and of each of those outputs.
        vals : list of float
            The master's values, updated in place.

        Returns
        -------
        callable
            ``refresh()``. It returns nothing: an adapter's set and get have no status to give, as
            those of :meth:`raw_calls` always return OK.
        """
        slave = self.fmu.slave
        scatter = list(ft_slots)
        c = self._compiled(in_vr, src, ft_vr)
        if c is not None and ft_vr:  # as the binary answers the reads after new inputs
            _, outputs, io, ins, take = c

            def refresh():
                for k, s in ins:
                    io[k] = vals[s]
                if outputs is not None:
                    outputs(0.0, 0.0, io)
                for sl, x in zip(scatter, take()):
                    vals[sl] = x
            return refresh
        set_in = slave.real_setter(in_vr)
        get_ft = slave.real_getter(ft_vr)
        gather = _gather(src)

        def refresh():
            if gather is not None:
                set_in(gather(vals))
            for sl, x in zip(scatter, get_ft()):
                vals[sl] = x
        return refresh

    def real_io(self, names):
        """Buffers for repeated get and set of some variables, as plain lists: the adapter takes
        them as they are.

        Parameters
        ----------
        names : list of str
            The Real variables.

        Returns
        -------
        vrs : list of int
        buf : list of float
        """
        return [self.vars[x].valueReference for x in names], [0.0] * len(names)
