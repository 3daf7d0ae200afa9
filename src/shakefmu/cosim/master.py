"""shakefmu's co-simulation master.

Fixed-step, multi-rate master for FMI 2.0 co-simulation FMUs described by an SSP system:

* time as integer ticks of the base step (``t = t0 + n h``, no accumulated drift);
* each component steps every ``decimation`` ticks with step ``decimation * h``;
* Gauss-Seidel in the declared order (each component reads the newest outputs, docs/design.md section 4
  shows why the actuator-platform joint needs it) or Jacobi (all read the previous tick's outputs);
* connection checks that say why (causality, type, unit) and algebraic-loop detection from the
  FMUs' declared output dependencies;
* observers receive every tick's values (results streamed, see :mod:`shakefmu.cosim.observers`);
  manipulators may drive unconnected inputs before each tick;
* in-process, a system whose every component has a compiled step runs as one compiled loop
  (:mod:`shakefmu.cosim.fused`), with the same values bit for bit;
* every FMU is freed on every exit path; a failure or Ctrl-C raises :class:`SimulationError`
  naming component, time and cause, after observers were told the run is partial.
"""
from __future__ import annotations

from contextlib import ExitStack
from dataclasses import dataclass, field
import ctypes
import logging
import math
import operator
import os
import signal
import sys
import threading
import time as _time

from ..errors import ConnectionCheckError, Interrupted, SimulationError, SpecError
from .fmu import FMUInstance
from .fused import DONE as _DONE, FLAGS as _FLAGS, due_phases
from .ssp import Parameter, as_parameters

log = logging.getLogger(__name__)


class _Row:
    """One component as the loop sees it: its decimation, pointer and raw fmi2 calls, and its input
    and output buffers with their places in the value list."""

    __slots__ = ("d", "c", "set_real", "get_real", "do_step", "n_in", "in_vr", "in_buf", "src1", "gather",
                 "n_out", "out_vr", "out_buf", "o0", "o1", "name", "tick")

    def __init__(self, **kw):
        for k, v in kw.items():
            setattr(self, k, v)


# The Jacobi loop's three moves on one component row (Gauss-Seidel makes them in one call: _fmi_tick).
def _take_inputs(r, vals):
    if r.n_in:
        if r.src1 >= 0:  # one input: no gather
            r.in_buf[0] = vals[r.src1]
        else:
            r.in_buf[:] = r.gather(vals)


def _advance(r, t, h):
    if r.n_in:
        st = r.set_real(r.c, r.in_vr, r.n_in, r.in_buf)
        if st > 1:
            raise _CallFailed("fmi2SetReal", st, r.name)
    st = r.do_step(r.c, t, r.d * h, 1)
    if st > 1:
        raise _CallFailed("fmi2DoStep", st, r.name)


def _read_outputs(r, vals):
    if r.n_out:
        st = r.get_real(r.c, r.out_vr, r.n_out, r.out_buf)
        if st > 1:
            raise _CallFailed("fmi2GetReal", st, r.name)
        vals[r.o0:r.o1] = r.out_buf


def _fmi_tick(r, vals):
    """Gauss-Seidel's three moves on a row through its raw fmi2 calls as one call, as
    :meth:`~shakefmu.cosim.inprocess.InProcessInstance.row_tick` gives in-process: ``tick(t, h)`` ->
    None, or (fmi2 function, status) when a call failed. The same calls as :func:`_take_inputs`,
    :func:`_advance` and :func:`_read_outputs`, without their frames and attribute lookups."""
    c, set_real, get_real, do_step = r.c, r.set_real, r.get_real, r.do_step
    n_in, in_vr, in_buf, src1, gather = r.n_in, r.in_vr, r.in_buf, r.src1, r.gather
    n_out, out_vr, out_buf, o0, o1 = r.n_out, r.out_vr, r.out_buf, r.o0, r.o1
    has_in, has_out = bool(n_in.value), bool(n_out.value)

    def tick(t, h):
        if has_in:
            if src1 >= 0:
                in_buf[0] = vals[src1]
            else:
                in_buf[:] = gather(vals)
            st = set_real(c, in_vr, n_in, in_buf)
            if st > 1:
                return "fmi2SetReal", st
        st = do_step(c, t, h, 1)
        if st > 1:
            return "fmi2DoStep", st
        if has_out:
            st = get_real(c, out_vr, n_out, out_buf)
            if st > 1:
                return "fmi2GetReal", st
            vals[o0:o1] = out_buf
        return None
    return tick


def _fmi_refresh(set_real, get_real, c, in_vr, n_in, in_buf, src, ft_vr, n_ft, ft_buf, ft_slots, name, vals):
    """The feedthrough refresh of a component through its raw fmi2 calls: its inputs from ``vals``,
    then its fed-through outputs back into ``vals`` (a failed call raises :class:`_CallFailed`)."""
    def refresh():
        for j, sl in enumerate(src):
            in_buf[j] = vals[sl]
        st = set_real(c, in_vr, n_in, in_buf)
        if st > 1:
            raise _CallFailed("fmi2SetReal", st, name)
        st = get_real(c, ft_vr, n_ft, ft_buf)
        if st > 1:
            raise _CallFailed("fmi2GetReal", st, name)
        for j, sl in enumerate(ft_slots):
            vals[sl] = ft_buf[j]
    return refresh


class _CallFailed(Exception):
    """An fmi2 call of the loop returned discard, error or fatal."""

    def __init__(self, function, status, name, t=None):
        super().__init__(function)
        self.function, self.status, self.name, self.t = function, status, name, t


@dataclass
class RunInfo:
    """How a run ended.

    Attributes
    ----------
    complete : bool
        It reached its stop time (or, stepped, left its ``with`` block normally).
    t_end : float
        The time it reached [s].
    steps : int
        Base steps done.
    wall_s : float
        Wall time from entering to the end, loading included [s].
    reason : str
        Why it stopped early ("" if complete).
    columns : list of str
        ``component.variable`` of the recorded values.
    load_s : float
        Wall time to instantiate and initialize the FMUs [s].
    compile_s : float
        Of which compiling model kernels, once per build and machine [s].
    calculated : dict
        The components' Real calculated parameters after initialization, ``"comp.name"`` -> value
        (e.g. the factor a GroundMotion scaled its record by to stay within the table's limits).
    path : str
        How the components were stepped: "through FMI", "in-process" (component by component) or
        "in-process, one compiled loop" (:mod:`shakefmu.cosim.fused`).
    """

    complete: bool
    t_end: float
    steps: int
    wall_s: float
    reason: str = ""
    columns: list = field(default_factory=list)
    load_s: float = 0.0
    compile_s: float = 0.0
    calculated: dict = field(default_factory=dict)
    path: str = ""


@dataclass(eq=False)
class ExecutionState:
    """A saved state of an :class:`Execution` (:meth:`Execution.save_state`), freed when the
    execution ends.

    Attributes
    ----------
    n : int
        The tick it was saved at.
    values : list of float
        The master's value list then.
    fmu_states : dict
        Component name -> its fmi2FMUstate (a copy of the adapter's state in-process).
    """

    n: int
    values: list
    fmu_states: dict


def _check_connection(con, fa, fb, where):
    """Raise ConnectionCheckError explaining why ``con`` cannot join these FMU variables."""
    (ca, va), (cb, vb) = con.start, con.end
    a = fa.variable(va, where)
    b = fb.variable(vb, where)
    if a.causality != "output":
        raise ConnectionCheckError(f"{where}connection {con}: start {ca}.{va} has causality "
                                   f"'{a.causality}', it must be an output")
    if b.causality != "input":
        raise ConnectionCheckError(f"{where}connection {con}: end {cb}.{vb} has causality "
                                   f"'{b.causality}', it must be an input")
    if a.type != b.type:
        raise ConnectionCheckError(f"{where}connection {con}: type mismatch ({a.type} -> {b.type})")
    if a.type != "Real":
        raise ConnectionCheckError(f"{where}connection {con}: only Real connections are supported")
    ua, ub = a.unit or "", b.unit or ""
    if not (ua and ub):
        # an FMU that declares no unit (common for third-party exports) cannot be checked; both
        # declared and different is the error
        if ua or ub:
            log.warning("%sconnection %s: unit not checked (%r -> %r: one side declares none)",
                        where, con, ua or "-", ub or "-")
    elif ua != ub:
        raise ConnectionCheckError(f"{where}connection {con}: unit mismatch ('{ua or '-'}' -> '{ub or '-'}')")


def feedthrough(fmu):
    """The inputs each output of an FMU depends on directly, from its declared dependencies (an
    output that declares none depends on every input).

    Parameters
    ----------
    fmu : FMUInstance
        The FMU (its modelDescription is read).

    Returns
    -------
    dict
        Output name -> set of input names.
    """
    out = {}
    for u in fmu.md.outputs:
        deps = u.dependencies
        if deps is None:  # undeclared: depends on every input
            out[u.variable.name] = {v.name for v in fmu.md.modelVariables if v.causality == "input"}
        else:
            out[u.variable.name] = {d.name for d in deps if d.causality == "input"}
    return out


def find_algebraic_loop(system, fmus):
    """A cycle of direct feedthrough through the system's connections, which no Gauss-Seidel order
    resolves.

    Parameters
    ----------
    system : System
    fmus : dict
        Component name -> :class:`FMUInstance` (their declared dependencies are read).

    Returns
    -------
    list of str or None
        The cycle as ``"component.variable"`` names, the first repeated at the end; None if there
        is none.
    """
    edges = {}
    for con in system.connections:
        edges.setdefault(con.start, set()).add(con.end)
    for c in system.components:
        for o, ins in feedthrough(fmus[c.name]).items():
            for i in ins:
                edges.setdefault((c.name, i), set()).add((c.name, o))
    state, stack = {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in edges.get(n, ()):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                r = visit(m)
                if r:
                    return r
        state[n] = 2
        stack.pop()
        return None

    for n in list(edges):
        if n not in state:
            r = visit(n)
            if r:
                return [f"{a}.{b}" for a, b in r]
    return None


class Execution:
    """Co-simulation of one :class:`~shakefmu.cosim.ssp.System` by shakefmu's master.

    Run it whole with :meth:`run`, or step it::

        with Execution(system, params={"platform.mt": 300.0}) as ex:
            ex.simulate_until(1.0)
            s = ex.save_state()
            ex.step(40)
            a = ex.value("platform", "at")
            ex.restore_state(s)   # and again from t = 1 s

    Entering instantiates and initializes the FMUs and gives the observers the start row; leaving
    frees them (an execution is entered once).

    Parameters
    ----------
    system : System
        The system, as :func:`~shakefmu.cosim.ssp.read_ssd` reads it.
    overrides : list of Parameter, optional
        Parameter values applied after the system's own (``--param``).
    params : dict, optional
        More of them as ``{"component.name": value}`` (a bool, int, float or str value).
    observers : list
        Objects with ``start(columns, t0)``, ``record(t, values)`` and ``finish(info)``.
    manipulators : list of callable
        ``f(n, t, execution)``, called before each tick ``n`` at time ``t`` [s]; may call
        :meth:`set_input` on unconnected inputs.
    record_every : int
        Observers see every ``record_every``-th tick [1].
    progress : bool
        Show a progress bar (tqdm, only on a terminal).
    in_process : bool
        Run shakefmu's own FMUs as their Python adapter classes in this process, without the FMI
        binary (:mod:`shakefmu.cosim.inprocess`; the no-FMI floor of ``shakefmu bench``).
    zero_start : bool
        Give every connected input 0 in the first step instead of its source's initial output:
        what fmpy.ssp does, for cross-checks against it (the recorded start row is unchanged).
    refresh_feedthrough : bool
        Re-read the outputs that depend directly on inputs at the end of each tick, after the inputs
        are new (default), so that every value belongs to the same instant. Off, those outputs are
        the ones computed during the step from the old inputs (and at the start, from the start
        values), as plain Jacobi masters (fmpy.ssp, libcosim) report and pass them on; for
        cross-checks.
    """

    def __init__(self, system, overrides=(), observers=(), manipulators=(), record_every=1, progress=False,
                 in_process=False, zero_start=False, refresh_feedthrough=True, params=None):
        self.system = system.check()
        self.overrides = list(overrides) + as_parameters(params or {})
        self.observers = list(observers)
        self.manipulators = list(manipulators)
        self.record_every = int(record_every)
        if self.record_every < 1:
            raise SpecError(f"record_every must be >= 1, got {record_every}")
        self.progress = progress
        self.in_process = bool(in_process)
        self.zero_start = bool(zero_start)
        self.refresh = bool(refresh_feedthrough)
        self.fmus = {}
        self.n = 0  # the current tick

    # -- setup -------------------------------------------------------------------------------------
    def _load(self, stack):
        sysname = self.system.path or self.system.name
        for c in self.system.components:
            if c.path is None or not c.path.is_file():
                raise SpecError(f"{sysname}: component {c.name}: FMU not found at {c.path} "
                                "(run 'shakefmu build')")
        if self.in_process:
            from .inprocess import InProcessInstance as instance
        else:
            instance = FMUInstance
        for c in self.system.components:
            self.fmus[c.name] = instance(c.name, c.path)
        where = f"{sysname}: "
        for c in self.system.components:
            f = self.fmus[c.name]
            for k in c.connectors:
                v = f.variable(k.name, f"{where}connector of ")
                if v.causality != k.kind and not (k.kind == "parameter" and v.causality == "parameter"):
                    raise ConnectionCheckError(f"{where}connector {c.name}.{k.name} is declared '{k.kind}' "
                                               f"but the FMU variable is '{v.causality}'")
                if k.type != v.type:
                    raise ConnectionCheckError(f"{where}connector {c.name}.{k.name} is declared {k.type} "
                                               f"but the FMU variable is {v.type}")
                if k.unit and (v.unit or "") != k.unit:
                    raise ConnectionCheckError(f"{where}connector {c.name}.{k.name} has unit '{k.unit}' "
                                               f"but the FMU variable has '{v.unit or '-'}'")
        for con in self.system.connections:
            _check_connection(con, self.fmus[con.start[0]], self.fmus[con.end[0]], where)
        if self.system.algorithm == "gauss-seidel":
            loop = find_algebraic_loop(self.system, self.fmus)
            if loop:
                raise SpecError(f"{where}algebraic loop {' -> '.join(loop)}: every output in it depends "
                                "directly on its input, so no Gauss-Seidel order can resolve it")
        params = {c.name: [] for c in self.system.components}
        for p in list(self.system.parameters) + self.overrides:
            if p.component not in params:
                raise SpecError(f"{p.origin or sysname}: parameter {p.component}.{p.name} names unknown "
                                f"component {p.component!r}")
            f = self.fmus[p.component]
            v = f.variable(p.name, f"{p.origin}: parameter of ")
            if v.causality not in ("parameter", "input"):
                raise SpecError(f"{p.origin}: {p.component}.{p.name} is '{v.causality}', not a parameter")
            if p.type == "Integer" and v.type == "Real":  # an integer literal for a Real (--param mt=300)
                p = Parameter(p.component, p.name, float(p.value), "Real", p.unit, p.origin)
            if p.type != v.type and not (p.type == "Real" and v.type == "Integer" and float(p.value).is_integer()):
                raise SpecError(f"{p.origin}: {p.component}.{p.name} is {v.type}, the value given is {p.type}")
            if p.unit and (v.unit or "") != p.unit:
                raise SpecError(f"{p.origin}: {p.component}.{p.name} has unit '{v.unit or '-'}', "
                                f"the value given is in '{p.unit}'")
            params[p.component].append((p.name, p.value, f"{p.origin}: "))
        t0 = self.system.start_time
        for c in self.system.components:
            stack.enter_context(self.fmus[c.name])
        self._warm_kernels()
        for c in self.system.components:
            self.fmus[c.name].initialize(t0, params[c.name])

    def _calculated(self):
        """The Real calculated parameters of every component, read once after initialization."""
        out = {}
        for name, f in self.fmus.items():
            names = [v.name for v in f.md.modelVariables if v.causality == "calculatedParameter" and v.type == "Real"]
            if not names:
                continue
            vrs, buf = f.real_io(names)
            _, get_real, _ = f.raw_calls()
            if get_real(f.handle, vrs, ctypes.c_size_t(len(names)), buf) <= 1:
                out.update({f"{name}.{n}": float(x) for n, x in zip(names, buf)})
        return out

    def _warm_kernels(self):
        """Compile (or load) the model kernels this run steps, before initialization, so a build's
        first run says it is compiling instead of pausing in its first steps (a C-hosted or another
        master's FMU compiles on its first step instead).

        Only the kernel modules the components' adapters use are compiled: those of the FMU bundles
        loaded in this process through FMI, this package's in-process."""
        def say(line):
            log.info("%s", line)
            if self.progress:
                try:
                    from tqdm import tqdm
                    tqdm.write(line, file=sys.stderr)
                except ImportError:
                    pass
        # only a compile is reported apart; loading from the cache is part of loading
        if self.in_process:
            from ..models import jit
            adapters = {type(f.fmu.slave).__module__ for f in self.fmus.values()}
            mods = jit.modules_used(sys.modules[a] for a in adapters)
            if self._may_fuse():
                from . import fused
                mods.append(fused.__name__)
            self._compile_s = jit.warm(say, mods)
            return
        self._compile_s = 0.0
        for name, mod in list(sys.modules.items()):
            if not (name.startswith("sfmu_") and name.endswith(".models.jit") and hasattr(mod, "warm")):
                continue
            if not hasattr(mod, "modules_used"):  # an older build's bundle: it compiles all it has
                self._compile_s += mod.warm(say)
                continue
            # the adapters the FMUs imported (not every module imported: a constant's module is
            # imported, though no kernel of it runs)
            adapters = name[:-len("models.jit")] + "fmus."
            self._compile_s += mod.warm(say, mod.modules_used(m for n, m in list(sys.modules.items())
                                                              if n.startswith(adapters)))

    def _wire(self):
        """Slots: every output and every unconnected input gets a place in one value list; each
        component's outputs sit together, those without direct feedthrough first."""
        self.slot = {}
        self.columns = []
        fts = {c.name: feedthrough(self.fmus[c.name]) for c in self.system.components}
        outs_of = {}
        for c in self.system.components:
            f = self.fmus[c.name]
            outs = [v.name for v in f.md.modelVariables if v.causality == "output" and v.type == "Real"]
            outs = [o for o in outs if not fts[c.name].get(o)] + [o for o in outs if fts[c.name].get(o)]
            outs_of[c.name] = outs
            for o in outs:
                self.slot[(c.name, o)] = len(self.columns)
                self.columns.append(f"{c.name}.{o}")
        driven = {con.end: con.start for con in self.system.connections}
        self.free_inputs = {}
        for c in self.system.components:
            f = self.fmus[c.name]
            for v in f.md.modelVariables:
                if v.causality == "input" and v.type == "Real" and (c.name, v.name) not in driven:
                    self.free_inputs[(c.name, v.name)] = len(self.columns)
                    self.slot[(c.name, v.name)] = len(self.columns)
                    self.columns.append(f"{c.name}.{v.name}")
        self.values = [0.0] * len(self.columns)
        gs = self.system.algorithm == "gauss-seidel"
        rank = {n: i for i, n in enumerate(self.system.order)} if gs else {}
        self.plan = []
        for c in self.system.components:
            f = self.fmus[c.name]
            ins = [v.name for v in f.md.modelVariables if v.causality == "input" and v.type == "Real"]
            src = [self.slot[driven.get((c.name, i), (c.name, i))] for i in ins]
            outs = outs_of[c.name]
            ft_outs = [o for o in outs if fts[c.name].get(o)]
            # An output fed through from the inputs is re-read at the end of every tick, after its
            # inputs are new. Read right after the step it is still computed from the old inputs, and
            # only a component stepping later in the same Gauss-Seidel tick could use that value: if
            # none does (or under Jacobi, where nothing reads a value within its tick), the read is
            # skipped; the 6-DOF platform's accelerations cost a full dynamics evaluation.
            later = {e[0] for e, st in driven.items() if st[0] == c.name and st[1] in ft_outs
                     and gs and rank[e[0]] > rank[c.name]}
            step_outs = outs if (later or not self.refresh) else outs[:len(outs) - len(ft_outs)]
            in_vr, in_buf = f.real_io(ins)
            out_vr, out_buf = f.real_io(step_outs)
            ft_vr, ft_buf = f.real_io(ft_outs)
            self.plan.append(dict(name=c.name, fmu=f, d=int(c.decimation), ins=ins, src=src,
                                  in_vr=in_vr, in_buf=in_buf, n_in=len(ins),
                                  out_vr=out_vr, out_buf=out_buf, n_out=len(step_outs),
                                  out_slots=[self.slot[(c.name, o)] for o in step_outs],
                                  ft_vr=ft_vr, ft_buf=ft_buf, n_ft=len(ft_outs),
                                  ft_slots=[self.slot[(c.name, o)] for o in ft_outs]))
        if gs:
            self.plan.sort(key=lambda p: rank[p["name"]])
        # outputs that depend directly on inputs (e.g. the table acceleration on the actuator force)
        # are refreshed at the end of each tick from the newest inputs, so that every recorded value
        # belongs to the same instant
        self.ft_plan = [p for p in self.plan if p["n_ft"]]
        self.loop_ft_plan = self.ft_plan if self.refresh else []
        for (c, v), s in self.free_inputs.items():
            self.values[s] = float(self.fmus[c].get_value(v))

    def set_input(self, component, name, value):
        """Drive an unconnected Real input (a manipulator does, before each tick).

        Parameters
        ----------
        component, name : str
            The input.
        value : float
            Its value from the next tick on.
        """
        try:
            self.values[self.free_inputs[(component, name)]] = value
        except KeyError:
            raise SpecError(f"{component}.{name} is not an unconnected Real input") from None

    # -- an execution, stepped by the caller --------------------------------------------------------
    def __enter__(self):
        """Instantiate and initialize the FMUs, wire them, and give the observers the start row."""
        s = self.system
        self._wall0 = _time.perf_counter()
        self.info = RunInfo(False, s.start_time, 0, 0.0)
        self._stack = ExitStack()
        self._finished = False
        self._states = []
        try:
            self._load(self._stack)
            self.info.load_s = _time.perf_counter() - self._wall0
            self.info.compile_s = self._compile_s
            self.info.calculated = self._calculated()
            self._wire()
            try:
                self._read_all()
                if self.refresh:
                    self._refresh_feedthrough()
            except _CallFailed as e:
                raise SimulationError(f"component {e.name} failed before the first step ({e.function}): "
                                      f"{self.fmus[e.name].last_error()}", e.name, s.start_time) from None
            self.info.columns = list(self.columns)
            for ob in self.observers:
                ob.start(self.columns, s.start_time)
                ob.record(s.start_time, self.values)
            if self.zero_start:
                for con in s.connections:
                    self.values[self.slot[con.start]] = 0.0
            self._rows = self._fast()
            self._ft = self._ft_rows(self.loop_ft_plan)
            by_rate = {}  # observers record every record_every ticks, or at their own ``every``
            for ob_ in self.observers:
                by_rate.setdefault(int(getattr(ob_, "every", None) or self.record_every), []).append(ob_)
            self._groups = tuple(by_rate.items())
            self._fused = self._fuse()
            self.info.path = ("through FMI" if not self.in_process else
                              "in-process" if self._fused is None else "in-process, one compiled loop")
            self._interrupted = []
            self._initial = None
        except BaseException:
            self._stack.close()
            raise
        return self

    def __exit__(self, exc_type, exc, tb):
        """Tell the observers how the execution ended (complete unless an exception leaves it) and free
        every FMU and state."""
        try:
            if not self._finished:
                if exc_type is None:
                    self.info.complete = True
                    self.info.t_end = self.time
                    self.info.steps = self.n
                elif not self.info.reason:
                    self.info.reason = f"{exc_type.__name__}: {exc}"
                self._finish(self.info, self._wall0)
        finally:
            self._free_states()
            self._stack.close()
        return False

    @property
    def time(self):
        """The current communication point [s] (``t0 + n h``)."""
        return self.system.start_time + self.n * self.system.step

    def step(self, n: int = 1) -> None:
        """Advance ``n`` base steps (ticks) of the system.

        Parameters
        ----------
        n : int
            Ticks; each component steps on the ticks its decimation falls on.

        Raises
        ------
        SimulationError
            A component failed, the run diverged, or Ctrl-C / SIGTERM arrived (the ticks before it
            are kept).
        """
        n = int(n)
        if n < 0:
            raise SpecError(f"step: n must be >= 0, got {n}")
        self._run_ticks(self.n + n, progress=False)

    def simulate_until(self, t: float) -> None:
        """Advance to a time.

        Parameters
        ----------
        t : float
            The time to reach [s]: a whole number of the system's steps ahead, and of every
            component's own steps (its decimation).

        Raises
        ------
        SpecError
            If ``t`` is not such a time, or is before the current time.
        SimulationError
            As :meth:`step`.
        """
        self._run_ticks(self._tick_of(t, "simulate_until"), progress=self.progress)

    def _tick_of(self, t, what):
        s = self.system
        t = float(t)
        k = int(round((t - s.start_time) / s.step)) if math.isfinite(t) else -1
        if not math.isfinite(t) or abs(s.start_time + k * s.step - t) > 1e-9 * max(1.0, abs(t)):
            raise SpecError(f"{what}: {t} s is not a whole number of steps of {s.step} s after {s.start_time} s")
        if k < self.n:
            raise SpecError(f"{what}: {t} s is before the current time {self.time:.9g} s")
        for c in s.components:
            if k % int(c.decimation):
                raise SpecError(f"{what}: decimation {c.decimation} of {c.name} does not divide the {k} steps to "
                                f"{t} s")
        return k

    def value(self, component: str, name: str) -> float:
        """The current value of an output or unconnected input, as the last tick left it.

        Parameters
        ----------
        component, name : str
            The variable.

        Returns
        -------
        float
        """
        try:
            return self.values[self.slot[(component, name)]]
        except KeyError:
            raise SpecError(f"{component}.{name} is not a Real output or unconnected input of the system") from None

    # -- states ------------------------------------------------------------------------------------
    def save_state(self) -> ExecutionState:
        """The state of the whole execution now: every FMU's (fmi2GetFMUstate) and the master's
        values and tick. Freed when the execution ends.

        Returns
        -------
        ExecutionState
        """
        fmu_states = {}
        for name, f in self.fmus.items():
            try:
                fmu_states[name] = f.fmu.getFMUstate()
            except Exception as e:
                raise SimulationError(f"component {name} cannot save its state: {e} {f.last_error()}", name,
                                      self.time) from None
        st = ExecutionState(self.n, list(self.values), fmu_states)
        self._states.append(st)
        return st

    def restore_state(self, state: ExecutionState) -> None:
        """Go back (or forward) to a saved state. Observers keep what they recorded and go on
        recording from that state's time.

        Parameters
        ----------
        state : ExecutionState
            One that :meth:`save_state` of this execution returned.
        """
        if state not in self._states:
            raise SpecError("restore_state: that state is not one of this execution's")
        for name, f in self.fmus.items():
            try:
                f.fmu.setFMUstate(state.fmu_states[name])
            except Exception as e:
                raise SimulationError(f"component {name} cannot restore its state: {e} {f.last_error()}", name,
                                      self.time) from None
        self.values[:] = state.values
        self.n = state.n

    def reset(self) -> None:
        """Back to the state right after initialization (the first call saves it first if no tick ran
        yet; after ticks without a saved start, say so)."""
        if self._initial is None:
            if self.n:
                raise SpecError("reset: the start state was not saved; call reset() (or save_state()) before "
                                "the first step")
            self._initial = self.save_state()
            return
        self.restore_state(self._initial)

    def _free_states(self):
        for st in self._states:
            for name, handle in st.fmu_states.items():
                f = self.fmus.get(name)
                if f is not None and f.fmu is not None:
                    try:
                        f.fmu.freeFMUstate(handle)
                    except Exception:  # freeing must never hide the run's own outcome
                        log.warning("[%s] freeing a saved state failed", name)
        self._states = []

    # -- run ---------------------------------------------------------------------------------------
    def run(self, stop_time: float | None = None) -> RunInfo:
        """Run the whole system: enter the execution, simulate until the stop time, free everything.

        Parameters
        ----------
        stop_time : float, optional
            [s]; default the system's.

        Returns
        -------
        RunInfo
        """
        s = self.system
        stop = s.stop_time if stop_time is None else float(stop_time)
        t0 = s.start_time
        if not (math.isfinite(stop) and stop > t0):
            raise SpecError(f"stop time {stop} s must be after the start time {t0} s")
        n_ticks = self._tick_of(stop, "stop time")  # refused before any FMU is loaded
        with self:
            self._run_ticks(n_ticks, progress=self.progress)
        return self.info

    def _run_ticks(self, n_to, progress):
        """The loop from the current tick to ``n_to``, with Ctrl-C and SIGTERM turned into a flag the
        loop checks between ticks (a KeyboardInterrupt raised inside an FMU's Python code would cross
        into pythonfmu as a fatal error)."""
        info = self.info
        old_handlers = {}
        if threading.current_thread() is threading.main_thread():
            # SIGTERM (a job scheduler, kill) ends the run the same way: what was computed is kept,
            # marked incomplete
            for sig in (signal.SIGINT, signal.SIGTERM):
                old_handlers[sig] = signal.signal(sig, lambda num, _f: self._interrupted.append(num))
        try:
            self._loop(self.n, n_to, info, progress)
        except KeyboardInterrupt:
            by = "SIGTERM" if signal.SIGTERM in self._interrupted else "the user"
            info.reason = f"interrupted by {by} at t={info.t_end:.6g} s"
            self._finish(info, self._wall0)
            raise Interrupted(info.reason, None, info.t_end, sigterm=signal.SIGTERM in self._interrupted) from None
        except SimulationError as e:
            info.reason = str(e)
            self._finish(info, self._wall0)
            raise
        finally:
            for sig, handler in old_handlers.items():
                if handler is not None:  # None: installed from C, not restorable from Python
                    signal.signal(sig, handler)

    def _finish(self, info, wall0):
        self._finished = True
        info.wall_s = _time.perf_counter() - wall0
        if not info.complete:  # the ticks done before the stop
            info.steps = int(round((info.t_end - self.system.start_time) / self.system.step))
        for ob in self.observers:
            try:
                ob.finish(info)
            except Exception:  # an observer must not hide the run's own outcome
                log.exception("observer failed while finishing")

    def _fast(self):
        """Per component, the :class:`_Row` the loop reads."""
        rows = []
        for p in self.plan:
            inst = p["fmu"]
            set_real, get_real, do_step = inst.raw_calls()
            slots = p["out_slots"]
            contiguous = bool(slots) and slots == list(range(slots[0], slots[0] + len(slots)))
            if p["n_out"] and not contiguous:
                raise RuntimeError(f"internal error: outputs of {p['name']} are not contiguous")
            o0 = slots[0] if slots else 0
            # the counts as size_t, as raw_calls take them (a zero count is false, as the int was)
            rows.append(_Row(d=p["d"], c=inst.handle, set_real=set_real, get_real=get_real, do_step=do_step,
                             n_in=ctypes.c_size_t(p["n_in"]), in_vr=p["in_vr"], in_buf=p["in_buf"],
                             src1=p["src"][0] if p["n_in"] == 1 else -1,
                             gather=operator.itemgetter(*p["src"]) if p["n_in"] > 1 else None,
                             n_out=ctypes.c_size_t(p["n_out"]), out_vr=p["out_vr"], out_buf=p["out_buf"], o0=o0,
                             o1=o0 + p["n_out"],
                             name=p["name"], tick=None))
            # Gauss-Seidel's three moves on a component in one call: a shakefmu FMU in-process gives
            # its own, an FMU its raw fmi2 calls in one closure (Jacobi separates the moves)
            if self.system.algorithm == "gauss-seidel":
                row_tick = getattr(inst, "row_tick", None)
                rows[-1].tick = (row_tick(list(p["in_vr"]), list(p["src"]), list(p["out_vr"]), o0, self.values)
                                 if row_tick is not None else _fmi_tick(rows[-1], self.values))
        return rows

    def _may_fuse(self):
        return (self.in_process and self.system.algorithm == "gauss-seidel" and not self.manipulators
                and os.environ.get("SHAKEFMU_FUSED", "1").strip() != "0")

    def _fuse(self):
        """The loop as one compiled kernel (:mod:`shakefmu.cosim.fused`), or None: it runs a system
        in-process under Gauss-Seidel with no manipulator when every component and feedthrough refresh
        has a compiled step (``SHAKEFMU_FUSED=0``: never)."""
        if not self._may_fuse():
            return None
        from ..models import jit
        if not jit.enabled():
            log.info("in-process, component by component: %s", jit.status())
            return None
        rows, fts = [], []
        for p in self.plan:
            r = p["fmu"].fused_row(list(p["in_vr"]), list(p["src"]), list(p["out_vr"]),
                                   p["out_slots"][0] if p["out_slots"] else 0)
            if r is None:
                log.info("in-process, component by component: %s has no compiled step", p["name"])
                return None
            r.update(name=p["name"], d=p["d"])
            rows.append(r)
        for p in self.loop_ft_plan:
            f = p["fmu"].fused_refresh(list(p["in_vr"]), list(p["src"]), list(p["ft_vr"]), list(p["ft_slots"]))
            if f is None:
                log.info("in-process, component by component: %s has no compiled refresh", p["name"])
                return None
            fts.append(f)
        every = 0
        for ev, _ in self._groups:
            every = math.gcd(every, ev)
        from .fused import Loop
        log.info("in-process, as one compiled loop of its %d components", len(rows))
        return Loop(rows, fts, len(self.values), every or (1 << 62))

    def _hand_over(self, k):
        """Give the observers the ``k`` ticks the compiled loop recorded."""
        fz = self._fused
        t0, h = self.system.start_time, self.system.step
        ticks = fz.rec_n[:k]
        for ev, obs in self._groups:
            pick = slice(None) if ev == fz.rec_every else (ticks % ev == 0)
            block = fz.rec[:k][pick]
            times = t0 + ticks[pick] * h
            for ob in obs:
                record_block = getattr(ob, "record_block", None)
                if record_block is not None:
                    record_block(times, block)
                else:
                    for tn, row in zip(times.tolist(), block.tolist()):
                        ob.record(tn, row)

    def _read_all(self):
        vals = self.values
        for p in self.plan:
            if p["n_out"]:
                _, get_real, _ = p["fmu"].raw_calls()
                self._ok(get_real(p["fmu"].handle, p["out_vr"], ctypes.c_size_t(p["n_out"]), p["out_buf"]),
                         "fmi2GetReal", p["name"])
                for j, sl in enumerate(p["out_slots"]):
                    vals[sl] = p["out_buf"][j]

    @staticmethod
    def _ok(status, fname, name):
        if status > 1:  # warning is fine; discard, error and fatal stop the run
            raise _CallFailed(fname, status, name)

    def _ft_rows(self, plan):
        """Per component with direct feedthrough, the call that refreshes it: through its raw fmi2
        calls, or for a shakefmu FMU in-process its own (:meth:`InProcessInstance.refresh_tick`)."""
        rows = []
        for p in plan:
            refresh_tick = getattr(p["fmu"], "refresh_tick", None)
            if refresh_tick is not None:
                rows.append(refresh_tick(list(p["in_vr"]), list(p["src"]), list(p["ft_vr"]), list(p["ft_slots"]),
                                         self.values))
                continue
            set_real, get_real, _ = p["fmu"].raw_calls()
            rows.append(_fmi_refresh(set_real, get_real, p["fmu"].handle, p["in_vr"], ctypes.c_size_t(p["n_in"]),
                                     p["in_buf"], p["src"], p["ft_vr"], ctypes.c_size_t(p["n_ft"]), p["ft_buf"],
                                     p["ft_slots"], p["name"],
                                     self.values))
        return rows

    def _refresh_feedthrough(self):
        """Give the FMUs with direct feedthrough their current inputs and re-read those outputs, so
        every value in the list belongs to the same instant (at the start and at each tick end)."""
        for refresh in self._ft_rows(self.ft_plan):
            refresh()

    def _loop(self, n_from, n_to, info, progress):
        vals = self.values
        rows = self._rows
        t0, h = self.system.start_time, self.system.step
        gs = self.system.algorithm == "gauss-seidel"
        manip = self.manipulators
        groups = self._groups
        isfinite = math.isfinite
        ft = self._ft
        fz = self._fused
        n_ticks = n_to - n_from
        bar = None
        if progress and n_ticks > 0:
            try:
                from tqdm import tqdm
                bar = tqdm(total=n_ticks, unit="step", disable=None, leave=False, mininterval=0.5)
            except ImportError:
                bar = None
        # the bar moves by wall time (tqdm redraws at most every 0.5 s, with its rate and ETA): a
        # chunk of at most 1000 ticks, so a long run shows progress within a second, not per 0.5 %
        chunk = max(1, min(n_ticks // 200, 1000))
        t = t0 + n_from * h
        if gs and fz is None:  # every row has its tick (_fast): the rows due at each phase
            due_at = [[(rows[i].tick, rows[i].d * h, rows[i].name) for i in phase]
                      for phase in due_phases([r.d for r in rows])]
            period = len(due_at)
        info.t_end = t  # then the end of each tick, which is the start of the next (a failed tick's)
        try:
            if fz is not None:
                self._loop_fused(n_from, n_to, info, bar)
                return
            for n in range(n_from, n_to):
                t = t0 + n * h
                if self._interrupted:
                    raise KeyboardInterrupt
                for m in manip:
                    m(n, t, self)
                if gs:
                    for tick, hr, name in due_at[n % period]:
                        failed = tick(t, hr)
                        if failed is not None:
                            raise _CallFailed(failed[0], failed[1], name)
                else:  # every input from the values at the start of the tick; a component's
                    # outputs are passed on when its step ends, at the time they belong to (as libcosim)
                    due = [r for r in rows if n % r.d == 0]
                    for r in due:
                        _take_inputs(r, vals)
                    for r in due:
                        _advance(r, t, h)
                    for r in rows:
                        if (n + 1) % r.d == 0:
                            _read_outputs(r, vals)
                for refresh in ft:
                    refresh()
                if not isfinite(sum(vals)):
                    raise self._diverged(vals, t + h)
                for ev, obs in groups:
                    if (n + 1) % ev == 0:
                        tn = t0 + (n + 1) * h
                        for ob_ in obs:
                            ob_.record(tn, vals)
                info.t_end = t0 + (n + 1) * h
                self.n = n + 1
                if bar is not None and (n + 1 - n_from) % chunk == 0:
                    bar.update(chunk)
        except _CallFailed as e:
            if e.t is not None:
                t = e.t
            status = {2: "discard", 3: "error", 4: "fatal"}.get(e.status, str(e.status))
            msg = self.fmus[e.name].last_error() if e.name in self.fmus else ""
            if e.status == 4 and e.name in self.fmus:
                self.fmus[e.name].mark_fatal()
            raise SimulationError(f"component {e.name} failed at t={t:.6g} s ({status}): {msg or e.function}",
                                  e.name, t) from None
        finally:
            if bar is not None:
                bar.close()

    def _diverged(self, vals, t):
        """The error of a tick that ended at ``t`` [s] with a value of ``vals`` not finite."""
        bad = [self.columns[i] for i, v in enumerate(vals) if not math.isfinite(v)] or ["(the values' sum)"]
        return SimulationError(f"run diverged: non-finite {', '.join(bad[:4])} at t={t:.6g} s", bad[0].split(".")[0], t)

    def _loop_fused(self, n_from, n_to, info, bar):
        """:meth:`_loop` by the compiled loop: the same ticks, values, records and failures."""
        fz = self._fused
        vals = fz.vals
        vals[:] = self.values  # as the manipulators and set_input left them
        t0, h = self.system.start_time, self.system.step
        n, j, skip = n_from, 0, 0
        try:
            while n < n_to:
                if self._interrupted:
                    raise KeyboardInterrupt
                why, at, jj, flags, k = fz.run(n, n_to, j, skip, t0, h)
                if k:
                    self._hand_over(k)
                if why == _DONE:
                    if bar is not None:
                        bar.update(at - n)
                    n, j, skip = at, 0, 0
                elif why == _FLAGS:  # reported as the component's step would, then on after it
                    self.n, info.t_end = at, t0 + at * h
                    name, d, on_flags = fz.component(at, jj)
                    failed = on_flags(flags, t0 + at * h, d * h)
                    if failed is not None:
                        raise _CallFailed(failed[0], failed[1], name, t0 + at * h)
                    n, j, skip = at, jj, 1
                    continue
                else:
                    raise self._diverged(vals, t0 + at * h + h)  # as the tick-by-tick loop says it
                self.n, info.t_end = n, t0 + n * h
        finally:
            self.values[:] = vals.tolist()


#: the name the run wrapper had: the same class
Master = Execution
