"""Runtime shared by every shakefmu FMU adapter (bundled into each FMU; needs pythonfmu + numpy).

One variable table per component (:class:`Var`) drives ``register_variable``, the units, start
values and dependencies of the modelDescription (post-processed by :mod:`shakefmu.fmi.build`), the
SSD connectors and the docs.

Error policy: a bad parameter or a failed step is logged through the FMU logger (status error) with
a message that names the component, parameter or time, and every later ``do_step`` refuses with
that message. No Python exception ever crosses into pythonfmu's C++ wrapper: 0.7 turns one into
``fmi2Fatal`` through an exception path that corrupts the host's heap, and it has no way to
return ``fmi2Error`` from Python (``do_step() -> False`` becomes ``fmi2Discard``). The FMU's binary
(the launcher, :file:`launcher.c`) returns from every call at least the worst status logged during
it, so the error logged by ``fmi2ExitInitializationMode`` or a refused ``fmi2DoStep`` is returned
as ``fmi2Error``: the status an FMU logs is the status it returns.
"""
from dataclasses import dataclass
import functools
import math
import operator
import os
import sys
import threading
import types
import weakref

import numpy as np
from pythonfmu import Fmi2Slave, Real, Integer, Boolean, String
from pythonfmu.enums import Fmi2Causality, Fmi2Variability, Fmi2Status

from ..errors import ShakefmuError
from ..models import jit as _jit

_CAUS = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
         "output": Fmi2Causality.output, "calculatedParameter": Fmi2Causality.calculatedParameter,
         "local": Fmi2Causality.local}
_VARI = {"fixed": Fmi2Variability.fixed, "tunable": Fmi2Variability.tunable,
         "continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete,
         "constant": Fmi2Variability.constant}
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}

#: one reference to an FMU module's dict per instance created (see shakefmu.fmi.build._STUB)
MODULE_DICT_REFS = []


def _calls_module():
    """The module through which the FMU's binary (:file:`launcher.c`) finds the adapter an
    ``fmi2Instantiate`` has just constructed: one per process, shared by every bundle (each FMU
    carries its own copy of this runtime), with ``take()`` -> that adapter or None (once)."""
    name = "_shakefmu_fmi_calls"
    mod = sys.modules.get(name)
    if mod is None:
        mod = types.ModuleType(name, "the adapters constructed on this thread, for the FMU binaries")
        mod.local = threading.local()

        def take():
            ref = getattr(mod.local, "slave", None)
            mod.local.slave = None
            return ref() if ref is not None else None
        mod.take = take
        sys.modules[name] = mod
    return mod


_CALLS = _calls_module()


@dataclass(frozen=True)
class Var:
    """One row of a component's variable table.

    Attributes
    ----------
    name : FMI variable name (paper notation where one exists)
    causality : "parameter", "calculatedParameter", "input" or "output"
    unit : SI unit string ("" for dimensionless or non-Real)
    description : one line
    start : start value (parameters and inputs); ``None`` for calculated values
    type : "Real", "Integer", "Boolean" or "String"
    depends : for outputs, the inputs it depends on directly within a step (``()`` = none)
    attr : Python attribute holding the value (default: ``name``); ``"list[i]"`` for array elements
    variability : overrides the default (fixed parameters, continuous Real signals)
    """

    name: str
    causality: str
    unit: str = ""
    description: str = ""
    start: object = None
    type: str = "Real"
    depends: tuple = ()
    attr: str = None
    variability: str = None

    @property
    def fmi_variability(self):
        if self.variability:
            return self.variability
        if self.causality in ("parameter", "calculatedParameter"):
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"


def array(name, n, causality, unit, description, start, attr=None, type="Real"):
    """Rows ``name[1]..name[n]`` backed by the list attribute ``attr`` (default ``name``)."""
    attr = attr or name
    starts = start if isinstance(start, (list, tuple)) else [start] * n
    return [Var(f"{name}[{i + 1}]", causality, unit, f"{description} ({i + 1})", starts[i], type,
                attr=f"{attr}[{i}]") for i in range(n)]


def extrapolation_row():
    """The parameter of an FMU whose plant-joint inputs can be extrapolated (``EXTRAPOLATED``)."""
    return Var("extrapolate_inputs", "parameter", "",
               "hold each plant-joint input at its linear extrapolation to the middle of the step, from its "
               "values at the last two communication points (for Jacobi masters; off under Gauss-Seidel)",
               False, "Boolean")


def reference_rows(f0, f1, amplitude_unit, amplitude_description):
    """The parameters both reference sources (GroundMotion, SixDofMotion) share: record scaling and
    processing (shakefmu.signals.reference) and the test-signal settings."""
    return [
        Var("scale", "parameter", "1", "amplitude factor applied to the record(s)", 1.0),
        Var("auto_scale", "parameter", "", "scale down to the table limits (else refuse)", True, "Boolean"),
        Var("f_hp", "parameter", "Hz", "baseline-correction high-pass corner", 0.1),
        Var("f_lp", "parameter", "Hz", "band-limit low-pass corner", 50.0),
        Var("fs", "parameter", "Hz", "internal sample rate of the reference", 2000.0),
        Var("pre", "parameter", "s", "rest before the motion", 1.0),
        Var("post", "parameter", "s", "rest after the motion", 2.0),
        Var("amplitude", "parameter", amplitude_unit, amplitude_description, 1.0),
        Var("freq", "parameter", "Hz", "sine frequency", 5.0),
        Var("f0", "parameter", "Hz", "random/sweep lower frequency", f0),
        Var("f1", "parameter", "Hz", "random/sweep upper frequency", f1),
        Var("length", "parameter", "s", "test-signal length", 10.0),
        Var("seed", "parameter", "", "random-signal seed", 1, "Integer"),
    ]


class ShakeSlave(Fmi2Slave):
    """Base class of the shakefmu adapters.

    Subclasses define ``VARIABLES`` (list of :class:`Var`), :meth:`setup` (build the model from the
    parameters, raising :class:`~shakefmu.errors.ShakefmuError` on bad values), :meth:`step`, and
    :meth:`get_model_state` / :meth:`set_model_state` covering every internal state.
    """

    VARIABLES = []
    #: output attribute -> (source, k): the value is ``source(self)[k]``; one get_real call evaluates
    #: each source once, however many of its elements it asks for (see sixdof_common.element_properties)
    ELEMENTS = {}
    #: continuous inputs from the other side of a plant joint (force <-> motion). Under a Jacobi
    #: master every input is the other FMU's output of the previous communication point; held over
    #: the step it lags by half a step on each side of the joint, which costs the oil column its
    #: damping (shakefmu.design.coupling). With ``extrapolate_inputs`` on, each is held at its linear
    #: extrapolation to the middle of the step instead, which removes that lag to first order.
    EXTRAPOLATED = ()
    #: inputs from a sampled controller (piecewise constant). Under a Jacobi master a new sample
    #: arrives one communication step after it was computed; with ``extrapolate_inputs`` on, the step
    #: after a change holds u_k + (u_k - u_k-1) (t_k - t_k-1)/h, which gives the command the integral
    #: over the two steps it has when applied at once (Gauss-Seidel, controller first).
    LATE = ()

    #: an adapter whose model keeps its inputs in an array (``IO_SIZE`` floats; its compiled step's,
    #: see :meth:`compiled_step`): input name -> slot. Each is a property over ``self._io``.
    IO_INPUTS = {}
    IO_SIZE = 0
    #: the array a numpy array on both paths (a model that keeps views of it), not a list uncompiled
    IO_NUMPY = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for name, k in cls.__dict__.get("IO_INPUTS", {}).items():
            setattr(cls, name, property(lambda self, k=k: float(self._io[k]),
                                        lambda self, x, k=k: self._io.__setitem__(k, float(x))))

    def __init__(self, **kwargs):
        if self.IO_INPUTS:
            self._io = [0.0] * self.IO_SIZE
            self._io_made = False
            starts = {v.name: v.start for v in self.VARIABLES}
            for name, k in self.IO_INPUTS.items():
                self._io[k] = float(starts[name] or 0.0)
        super().__init__(**kwargs)
        # pythonfmu 0.7 puts the resources folder at the head of sys.path on every instantiation;
        # keep one entry, or sys.path (and every later import's search) grows with each instance
        res = kwargs.get("resources")
        if res and sys.path.count(res) > 1:
            sys.path[:] = [res] + [p for p in sys.path if p != res]
        self._ready = False
        self._failed = ""
        self._warned = set()
        self._in_init = False
        self._stale = False
        for v in self.VARIABLES:
            if v.attr and "[" in v.attr:
                base, idx = v.attr[:-1].split("[")
                if not hasattr(self, base):
                    setattr(self, base, [])
                lst = getattr(self, base)
                while len(lst) <= int(idx):
                    lst.append(None)
                lst[int(idx)] = v.start
            elif not hasattr(type(self), v.attr or v.name):
                default = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}[v.type]
                setattr(self, v.attr or v.name, default if v.start is None else v.start)
        for v in self.VARIABLES:
            self._register(v)
        # value reference -> accessor, for the get_real / set_real fast paths
        self._rget = {vr: var.getter for vr, var in self.vars.items() if isinstance(var, Real)}
        attrs = {v.name: v.attr or v.name for v in self.VARIABLES}
        self._rgroup = {vr: self.ELEMENTS[attrs[var.name]] for vr, var in self.vars.items()
                        if attrs.get(var.name) in self.ELEMENTS}
        self._plans = {}
        self._rset = {vr: var.setter for vr, var in self.vars.items()
                      if isinstance(var, Real) and var.setter is not None}
        rows = {v.name: v for v in self.VARIABLES}
        self._xio = [self._accessors(rows[n]) for n in self.EXTRAPOLATED]
        by_name = {var.name: vr for vr, var in self.vars.items()}
        self._xvr = {by_name[n]: j for j, n in enumerate(self.EXTRAPOLATED)}
        self._lio = [self._accessors(rows[n]) for n in self.LATE]
        self._extrapolates = bool(self._xio or self._lio)
        self._xprev = None  # (time, input values) at the previous communication point
        self._xend = None   # the inputs extrapolated to the end of the last step, until new ones are set
        #: the Real inputs, which the binary may hold until the next step (see fast_step)
        self.fast_inputs = [vr for vr, var in self.vars.items()
                            if isinstance(var, Real) and var.causality == Fmi2Causality.input]
        self._fast_set = self._fast_get = (None, None)
        _CALLS.local.slave = weakref.ref(self)

    def _register(self, v):
        getter, setter = self._accessors(v)
        kw = dict(causality=_CAUS[v.causality], variability=_VARI[v.fmi_variability],
                  description=v.description or None, getter=getter, setter=setter)
        if v.start is not None:
            kw["start"] = v.start
        self.register_variable(_TYPES[v.type](v.name, **kw), nested=False)

    def _accessors(self, v):
        # partials of getattr / getitem: called every step for every connected variable, and a
        # C-level partial costs about half a Python closure
        attr = v.attr or v.name
        writable = v.causality in ("parameter", "input")
        if "[" in attr:
            base, idx = attr[:-1].split("[")
            lst, i = getattr(self, base), int(idx)
            return (functools.partial(operator.getitem, lst, i),
                    functools.partial(operator.setitem, lst, i) if writable else None)
        return (functools.partial(getattr, self, attr),
                functools.partial(setattr, self, attr) if writable else None)

    def get_real(self, vrs):
        if not self._ready:
            self._provisional_setup()
        if self._xend is not None:  # outputs at the end of an extrapolated step (see _extrapolated_step)
            io, now = self._xio, [g() for g, _ in self._xio]
            for (_, s), u in zip(io, self._xend):
                s(u)
            try:
                out = self._get_real(vrs)
            finally:
                for (_, s), u in zip(io, now):
                    s(u)
            # an input reads back as set
            return [now[self._xvr[vr]] if vr in self._xvr else x for vr, x in zip(vrs, out)]
        return self._get_real(vrs)

    def _get_real(self, vrs):
        try:
            if not self._rgroup:
                return [float(g()) for g in map(self._rget.__getitem__, vrs)]
            if not self._ready:
                return [0.0 if vr in self._rgroup else float(self._rget[vr]()) for vr in vrs]
            key = tuple(vrs)
            read = self._plans.get(key)
            if read is None:
                read = self._plans[key] = self._read_plan(vrs)
            return read(self)
        except KeyError:  # not a Real: pythonfmu's own message
            return super().get_real(vrs)

    def _read_plan(self, vrs):
        """The function that reads ``vrs``: each element group's source is evaluated once, however
        many of its elements are read, and a run of elements of one group is taken in one go."""
        runs = []  # [source or getter, is_group, element indices]
        for vr in vrs:
            ge = self._rgroup.get(vr)
            if ge is None:
                runs.append([self._rget[vr], False, None])
            elif runs and runs[-1][1] and runs[-1][0] is ge[0]:
                runs[-1][2].append(ge[1])
            else:
                runs.append([ge[0], True, [ge[1]]])
        if len(runs) == 1 and runs[0][1]:  # one group (the usual case): one call, one selection
            src, _, ks = runs[0]
            take = tuple_getter(ks)
            return lambda self: list(map(float, take(src(self))))
        srcs = list(dict.fromkeys(r[0] for r in runs if r[1]))
        steps = [(srcs.index(f), tuple_getter(ks)) if grp else (-1, f) for f, grp, ks in runs]

        def read(self):
            vals = [src(self) for src in srcs]
            out = []
            for g, take in steps:
                if g < 0:
                    out.append(float(take()))
                else:
                    out.extend(map(float, take(vals[g])))
            return out
        return read

    def set_real(self, vrs, values):
        self._xend = None
        if self._in_init:
            self._note_set()
        try:
            for s, x in zip(map(self._rset.__getitem__, vrs), values):
                s(x)
        except KeyError:
            super().set_real(vrs, values)

    def real_setter(self, vrs):
        """``set_real(vrs, values)`` with these value references looked up once: the in-process
        master's row (:meth:`shakefmu.cosim.inprocess.InProcessInstance.row_tick`) sets the same
        inputs every tick.

        Parameters
        ----------
        vrs : list of int

        Returns
        -------
        callable
            ``set(values)``.
        """
        try:
            setters = [self._rset[vr] for vr in vrs]
        except KeyError:  # not all Real: the general call
            return functools.partial(self.set_real, list(vrs))

        def set_(values):
            self._xend = None
            if self._in_init:
                self._note_set()
            for s, x in zip(setters, values):
                s(x)
        return set_

    def real_getter(self, vrs):
        """``get_real(vrs)`` with its read plan looked up once it exists (see :meth:`real_setter`).

        Parameters
        ----------
        vrs : list of int

        Returns
        -------
        callable
            ``get()`` -> list of float.
        """
        vrs = list(vrs)
        key, plans = tuple(vrs), self._plans

        def get():
            if self._ready and self._xend is None:
                read = plans.get(key)
                if read is not None:
                    return read(self)
            return self.get_real(vrs)
        return get

    # -- to be provided by the adapters ----------------------------------------------------------
    def setup(self):
        """Build the model from the parameters (called when initialization mode is left)."""
        raise NotImplementedError

    def step(self, t, h):
        raise NotImplementedError

    # adapters whose state lives in one model object (``self.model``) need not override these
    def get_model_state(self):
        return self.model.get_state()

    def set_model_state(self, s):
        self.model.set_state(s)

    def is_finite(self):
        return self.model.is_finite()

    # -- FMI ---------------------------------------------------------------------------------------
    def error(self, msg):
        self.log(f"{self.instance_name}: {msg}", Fmi2Status.error)

    def warn_once(self, key, msg):
        if key not in self._warned:
            self._warned.add(key)
            self.log(f"{self.instance_name}: {msg}", Fmi2Status.warning)

    def enter_initialization_mode(self):
        self._in_init = True
        self._stale = False

    def _provisional_setup(self):
        """Outputs read in initialization mode (libcosim reads them to propagate the start values):
        build the model from the parameters as they are now, so those outputs are the ones the first
        step starts from; exit_initialization_mode builds it again if anything was set since."""
        if self._in_init and not self._ready and not self._failed:
            try:
                self.setup()
                self._ready = True
            except Exception:  # a bad parameter is reported when initialization ends
                pass

    def _note_set(self):
        if self._in_init and self._ready:
            self._stale = True

    def set_integer(self, vrs, values):
        self._note_set()
        super().set_integer(vrs, values)

    def set_boolean(self, vrs, values):
        self._note_set()
        super().set_boolean(vrs, values)

    def set_string(self, vrs, values):
        self._note_set()
        super().set_string(vrs, values)

    def exit_initialization_mode(self):
        in_init, stale = self._in_init, self._stale
        self._in_init = False
        self._xprev = self._xend = None
        # which path the equations take here: compiled, or the same source uncompiled (and why)
        self.log(f"{self.instance_name}: {_jit.status()}", Fmi2Status.ok)
        if in_init and self._ready and not stale:
            return  # built in initialization mode from these very parameters
        self._ready = False
        try:
            self.setup()
        except ShakefmuError as e:
            self._failed = str(e)
        except Exception as e:  # never a bare traceback: say what failed
            self._failed = f"initialization failed: {type(e).__name__}: {e}"
        else:
            self._ready = True
        if self._failed:
            self.error(self._failed)

    def do_step(self, current_time, step_size):
        if self._failed or not self._ready or not 0.0 < step_size < math.inf:  # (one test on the way of a step)
            if self._failed:
                self.error(f"cannot step: {self._failed}")
            elif not self._ready:
                self.error("do_step called before initialization finished")
            else:
                self.error(f"communication step size must be > 0, got {step_size} at t={current_time}")
            return False
        # Time and step to the nearest nanosecond: masters count time differently (n h, integer
        # nanoseconds, a running sum), and the last-bit differences would otherwise reach the
        # models and grow in a lightly damped loop; this way every master gives them the same doubles
        current_time = round(current_time * 1e9) / 1e9
        step_size = round(step_size * 1e9) / 1e9 or step_size
        step = self._extrapolated_step if self._extrapolates and self.extrapolate_inputs else self.step
        return self._guarded(step, (current_time, step_size), current_time, step_size)

    def _guarded(self, f, args, current_time, step_size):
        """``f(*args)``, the step from ``current_time`` of ``step_size`` [s] or what reports it, then
        the finiteness test: True, or False with the reason logged (a refused step)."""
        try:
            f(*args)
            finite = self.is_finite()
        except ShakefmuError as e:
            self.error(f"t={current_time:.6g} s: {e}")
            return False
        except Exception as e:  # nothing may cross into pythonfmu or the binary (see the module docstring)
            self.error(f"t={current_time:.6g} s: step failed: {type(e).__name__}: {e}")
            return False
        if not finite:
            self.error(f"state became non-finite at t={current_time + step_size:.6g} s")
            return False
        return True

    def fast_step(self, t, h, vrs, values, out):
        """fmi2SetReal, fmi2DoStep and fmi2GetReal as one call from the FMU's binary
        (:file:`launcher.c`): the inputs it held since the last step, the step, and the outputs
        the host read after the previous step, which the binary answers the next fmi2GetReal from.
        The same methods run in the same order as for the three calls.

        Parameters
        ----------
        t, h : float
            Communication point and step size [s].
        vrs : list of int or None
            Inputs set since the last call (None: none), in the order they were set.
        values : list of float or None
            Their values.
        out : list of int or None
            The Real variables to read after the step.

        Returns
        -------
        list of float or None
            The values of ``out`` (empty for None), or None when the step was refused (its reason
            logged: fmi2Discard).
        """
        # the binary passes the same list objects while the host sets and reads the same variables
        if vrs is not None:
            if vrs is not self._fast_set[0]:
                self._fast_set = (vrs, self.real_setter(vrs))
            self._fast_set[1](values)
        if not self.do_step(t, h):
            return None
        if out is None:
            return []
        if out is not self._fast_get[0]:
            self._fast_get = (out, self.real_getter(out))
        return self._fast_get[1]()

    # -- the compiled step (launcher.c calls it with no Python in between) ------------------------
    #: the C entry of the adapter's step kernel (a function marked shakefmu.models.jit.c_entry), or None
    C_STEP = None
    #: the C entry that brings the outputs fed through from the inputs up to date after new inputs
    #: (the same signature; None: no output depends on an input within a step)
    C_OUTPUTS = None

    def model_array(self):
        """The adapter's array for its model to keep its inputs, outputs and state in: made at the
        first :meth:`setup` of the kind the models' path wants (:func:`shakefmu.models.jit.state_array`),
        holding the inputs set so far, and kept for the adapter's life (the binary keeps its address)."""
        if not self._io_made:
            io = np.zeros(self.IO_SIZE) if self.IO_NUMPY else _jit.state_array(self.IO_SIZE)
            io[:] = self._io
            self._io, self._io_made = io, True
        return self._io

    def compiled_io(self):
        """The array the compiled step works on, and the Real variables in it.

        Returns
        -------
        io : numpy.ndarray
            Float64, kept by the adapter for its life (the binary keeps its address).
        slots : dict
            Variable name -> index in ``io``: the step's inputs, which the binary writes there, and
            the outputs and inputs it answers reads of from there.
        """
        raise NotImplementedError

    def compiled_flags(self, flags, t, h):
        """Report the ``flags`` the step kernel returned for the step from ``t`` of ``h`` [s] (times
        rounded as :meth:`do_step` rounds them) as the Python step does; raise
        :class:`~shakefmu.errors.ShakefmuError` to refuse the step. A non-finite state is
        :meth:`do_step`'s to report."""
        raise NotImplementedError

    def compiled_step(self):
        """What the FMU's binary needs to step this adapter with no Python in between, or None: with
        no C entry, with the models uncompiled (``SHAKEFMU_JIT=0``), with ``SHAKEFMU_FMI_COMPILED=0``,
        before initialization, or with the inputs extrapolated (a Jacobi master's step is Python's).

        Returns
        -------
        list of int or None
            [entry address, array address, array length, outputs entry address (0: none), then
            (value reference, slot, is input) for each variable in the array].
        """
        entry = type(self).C_STEP  # (a plain function: not bound to the adapter)
        if entry is None or not self._ready or self._failed or self._extrapolating():
            return None
        if os.environ.get("SHAKEFMU_FMI_COMPILED", "1").strip() == "0":
            return None
        addr = _jit.c_address(entry)
        if addr is None:
            return None
        outputs = type(self).C_OUTPUTS
        io, slots = self.compiled_io()
        by_name = {var.name: (vr, var.causality == Fmi2Causality.input) for vr, var in self.vars.items()}
        out = [addr, io.ctypes.data, io.size, 0 if outputs is None else _jit.c_address(outputs)]
        for name, slot in slots.items():
            vr, is_input = by_name[name]
            out += [vr, slot, int(is_input)]
        return out

    def _extrapolating(self):
        return self._extrapolates and self.extrapolate_inputs

    def compiled_event(self, flags, t, h):
        """The binary's compiled step from ``t`` of ``h`` [s] returned ``flags``: what the Python step
        would have logged is logged, and the step stands or is refused as it would have been.

        Returns
        -------
        True or None
            None when the step was refused (fmi2Discard), its reason logged.
        """
        current_time = round(t * 1e9) / 1e9
        step_size = round(h * 1e9) / 1e9 or h
        return self._guarded(self.compiled_flags, (flags, current_time, step_size), current_time, step_size) or None

    def _extrapolated_step(self, t, h):
        """:meth:`step` with the ``EXTRAPOLATED`` inputs held at u_k + (h/2) (u_k - u_k-1)/(t_k - t_k-1).
        Until new inputs are set, outputs are evaluated with the inputs extrapolated to the end of the
        step (an output fed through from an input then belongs to the step's end, as its state does);
        the inputs themselves read back as set."""
        io, lio = self._xio, self._lio
        now = [g() for g, _ in io]
        late = [g() for g, _ in lio]
        prev = self._xprev
        end = None
        if prev is not None and t > prev[0]:
            r = h / (t - prev[0])
            for (_, s), u, p in zip(io, now, prev[1]):
                s(u + 0.5 * r * (u - p))
            end = [u + r * (u - p) for u, p in zip(now, prev[1])]
            for (_, s), u, p in zip(lio, late, prev[2]):
                if u != p:
                    s(u + (u - p) / r)
        try:
            self.step(t, h)
        finally:
            for (_, s), u in zip(io + lio, now + late):
                s(u)
        self._xprev = (t, now, late)
        self._xend = end

    def _get_fmu_state(self):
        values = {}
        for v in self.VARIABLES:
            if v.causality in ("parameter", "input"):
                values[v.name] = self.vars_by_name_get(v)
        return {"values": values, "ready": self._ready, "failed": self._failed, "warned": sorted(self._warned),
                "model": self.get_model_state() if self._ready else None,
                "xprev": None if self._xprev is None else (self._xprev[0], list(self._xprev[1]), list(self._xprev[2])),
                "xend": None if self._xend is None else list(self._xend)}

    def vars_by_name_get(self, v):
        g, _ = self._accessors(v)
        return g()

    def _set_fmu_state(self, state):
        for v in self.VARIABLES:
            if v.name in state["values"]:
                self._accessors(v)[1](state["values"][v.name])
        self._warned = set(state["warned"])
        self._failed = state["failed"]
        x = state.get("xprev")
        self._xprev = None if x is None else (x[0], list(x[1]), list(x[2]))
        self._xend = None if state.get("xend") is None else list(state["xend"])
        if state["ready"]:
            if not self._ready:
                self.setup()
                self._ready = True
            self.set_model_state(state["model"])


def tuple_getter(keys, get=operator.itemgetter):
    """``get(*keys)`` that returns a tuple for a single key too (itemgetter and attrgetter return
    the bare element then).

    Parameters
    ----------
    keys : sequence
        Indices (itemgetter) or attribute names (attrgetter).
    get : callable
        ``operator.itemgetter`` or ``operator.attrgetter``.

    Returns
    -------
    callable
        ``f(obj)`` -> tuple of the elements, in the order of ``keys``.
    """
    if len(keys) == 1:
        one = get(keys[0])
        return lambda s: (one(s),)
    return get(*keys)


def grouped_outputs(cls, source, attrs):
    """Give ``cls`` the output properties ``attrs``, the k-th returning ``float(source(self)[k])``
    (0 before setup), and enter them in ``cls.ELEMENTS``: one get_real call evaluates ``source``
    once, however many of them it reads.

    Parameters
    ----------
    cls : type
        A :class:`ShakeSlave` subclass.
    source : callable
        ``source(slave)`` returns a sequence of floats (or a float array).
    attrs : list of str
        The attribute names, as the variable rows' ``attr``.

    Returns
    -------
    list of str
        The variables' names, in the order of ``attrs`` (of ``source``'s values).
    """
    cls.ELEMENTS = dict(cls.ELEMENTS)  # the class's own table, never its base's
    for k, attr in enumerate(attrs):
        setattr(cls, attr, property(lambda self, k=k: float(source(self)[k]) if self._ready else 0.0))
        cls.ELEMENTS[attr] = (source, k)
    names = {v.attr: v.name for v in cls.VARIABLES if v.attr}
    return [names[a] for a in attrs]


def noise_period_row():
    """The parameter that puts a platform's sensor noise on a time grid (:func:`shakefmu.models.sensors.noise_due`)."""
    return Var("noise_dt", "parameter", "s", "period of the sensor-noise samples on a grid from t = 0; 0: one "
               "sample per communication step. A fixed period keeps the noise sequence the same at any step",
               0.0)
