"""One FMU instance loaded through fmpy, with its log captured and cleanup guaranteed."""
import atexit
import ctypes
import logging
import os
from pathlib import Path
import shutil

import fmpy.fmi2 as fmi2
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

from ..errors import ConfigurationError, FMUError, SimulationError, SpecError

log = logging.getLogger("shakefmu.fmu")
_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


#: set once this process has loaded an FMU's binary (see shakefmu.cli.main on process exit)
LOADED = False

#: (FMU file, mtime, size) -> its folder, extracted once per process: every instance of an FMU then
#: loads the same binary, as FMI intends. A fresh folder per instance would load a fresh copy of
#: pythonfmu's library each time, which is never unloaded (0.5 MB and a thread per instance).
_EXTRACTED = {}


def extracted(path):
    """The folder an FMU is extracted to in this process, once (removed at exit).

    Parameters
    ----------
    path : str or Path
        The .fmu file.

    Returns
    -------
    str
    """
    p = Path(path).resolve()
    st = p.stat()
    key = (str(p), st.st_mtime_ns, st.st_size)
    d = _EXTRACTED.get(key)
    if d is None or not os.path.isdir(d):
        if not _EXTRACTED:
            atexit.register(remove_extracted)
        d = _EXTRACTED[key] = extract(str(p))
    return d


def remove_extracted():
    """Remove the folders :func:`extracted` made (at exit; call it before an ``os._exit``, which runs
    no exit handler). The loaded libraries stay mapped: removing their files is safe on POSIX."""
    for d in _EXTRACTED.values():
        shutil.rmtree(d, ignore_errors=True)
    _EXTRACTED.clear()


class FMUInstance:
    """Context manager around :class:`fmpy.fmi2.FMU2Slave`.

    Parameters
    ----------
    name : str
        Instance (component) name.
    path : str or Path
        The ``.fmu`` file.
    """

    def __init__(self, name, path):
        self.name = name
        self.path = path
        self.messages = []
        self.fmu = None
        self._unzip = None
        self._instantiated = False
        self._initialized = False
        self._bare = None
        try:
            self.md = read_model_description(str(path))
        except Exception as e:
            raise FMUError(f"component {name}: cannot read FMU {path}: {e}") from None
        if self.md.coSimulation is None:
            raise FMUError(f"component {name}: {path} does not support co-simulation")
        self.vars = {v.name: v for v in self.md.modelVariables}

    # -- lifecycle ---------------------------------------------------------------------------------
    def __enter__(self):
        global LOADED
        LOADED = True
        self._unzip = extracted(self.path)
        self.fmu = fmi2.FMU2Slave(guid=self.md.guid, unzipDirectory=self._unzip,
                                  modelIdentifier=self.md.coSimulation.modelIdentifier,
                                  instanceName=self.name)
        self._logger = fmi2.fmi2CallbackLoggerTYPE(self._on_log)
        cb = fmi2.fmi2CallbackFunctions()
        cb.logger = self._logger
        cb.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
        cb.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
        self._callbacks = cb
        try:
            self.fmu.instantiate(callbacks=cb, loggingOn=True)
        except Exception as e:
            self.close()
            raise FMUError(f"component {self.name}: instantiation failed: {e} {self.last_error()}") from None
        self._instantiated = True
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self):
        """Terminate and free the instance and remove its unzip folder (each step guarded)."""
        if self.fmu is not None and self._instantiated:
            if self._initialized:
                try:
                    self.fmu.terminate()
                except Exception:
                    pass
            try:
                self.fmu.freeInstance()
                log.info("[%s] freed", self.name)
            except Exception as e:
                log.warning("[%s] freeInstance failed: %s", self.name, e)
            self._instantiated = False
        # the extracted folder stays for the other instances of this FMU (see extracted())
        self._bare = None
        self.fmu = None
        self._unzip = None

    def mark_fatal(self):
        """The instance returned fmi2Fatal: it may still be freed, but never terminated."""
        self._initialized = False

    def _on_log(self, env, instance, status, category, message):
        msg = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        self.messages.append((status, msg))
        level = logging.ERROR if status >= 3 else (logging.WARNING if status >= 1 else logging.INFO)
        log.log(level, "[%s] %s", self.name, msg)

    def last_error(self):
        """The FMU's own last error message (pythonfmu's generic 'Fatal py exception' only if alone)."""
        errs = [m for s, m in self.messages if s >= 2]
        own = [m for m in errs if not m.startswith("Fatal py exception")]
        return (own or errs or [""])[-1]

    # -- variables ---------------------------------------------------------------------------------
    def variable(self, name, where=""):
        """The modelDescription's variable ``name``.

        Parameters
        ----------
        name : str
            The variable.
        where : str
            Prefix of the error message (the file and element that named it).

        Returns
        -------
        fmpy.model_description.ScalarVariable

        Raises
        ------
        SpecError
            Naming the FMU, with the closest names it has.
        """
        try:
            return self.vars[name]
        except KeyError:
            import difflib
            close = difflib.get_close_matches(name, list(self.vars), n=4, cutoff=0.6)
            hint = (f"; did you mean {', '.join(close)}?" if close else
                    f"; its parameters: {', '.join(v.name for v in self.md.modelVariables if v.causality == 'parameter')[:400]}")
            raise SpecError(f"{where}component {self.name} ({self.md.modelName}) has no variable {name!r}{hint}") from None

    def set_value(self, name, value, where=""):
        """Set one variable, of any type.

        Parameters
        ----------
        name : str
            The variable.
        value : bool, int, float or str
            Converted to the variable's type.
        where : str
            Prefix of error messages.

        Raises
        ------
        SimulationError
            If the FMU refuses it.
        """
        v = self.variable(name, where)
        vr = [v.valueReference]
        try:
            if v.type == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.fmu.setInteger(vr, [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean(vr, [bool(value)])
            else:
                self.fmu.setString(vr, [str(value)])
        except FMICallException as e:
            raise SimulationError(f"{where}setting {self.name}.{name} = {value!r} failed: {e} "
                                  f"{self.last_error()}", self.name) from None

    def get_value(self, name):
        """The current value of one variable, of any type.

        Parameters
        ----------
        name : str
            The variable.

        Returns
        -------
        float, int, bool or str
        """
        v = self.variable(name)
        vr = [v.valueReference]
        if v.type == "Real":
            return self.fmu.getReal(vr)[0]
        if v.type in ("Integer", "Enumeration"):
            return self.fmu.getInteger(vr)[0]
        if v.type == "Boolean":
            return bool(self.fmu.getBoolean(vr)[0])
        value = self.fmu.getString(vr)[0]
        return value.decode() if isinstance(value, bytes) else value

    def initialize(self, start_time, parameters):
        """Set up the experiment, apply the parameters, enter and exit initialization mode.

        Parameters
        ----------
        start_time : float
            [s]
        parameters : list of tuple
            ``(name, value, where)``: ``where`` prefixes the message of a value refused.

        Raises
        ------
        ConfigurationError
            If the FMU refuses its parameters while initializing (a user's error).
        SimulationError
            If an initialization call fails otherwise.
        """
        try:
            self.fmu.setupExperiment(startTime=start_time)
            for name, value, where in parameters:
                self.set_value(name, value, where)
            self.fmu.enterInitializationMode()
            n_before = len(self.messages)
            try:
                self.fmu.exitInitializationMode()
            except FMICallException:
                # a shakefmu FMU returns the error it logged: its parameters (below); anything else
                # is a failed call
                if not any(st >= 3 for st, _ in self.messages[n_before:]):
                    raise
            errs = [m for st, m in self.messages[n_before:] if st >= 3]
            if errs:
                self._initialized = True  # it is in slave-initialized state: terminate on close
                # what an FMU refuses while initializing is its parameters: a user error
                raise ConfigurationError(f"component {self.name}: initialization failed: {errs[-1]}")
        except FMICallException as e:
            raise SimulationError(f"component {self.name}: initialization failed ({_STATUS.get(e.status, e.status)}): "
                                  f"{self.last_error() or e}", self.name, start_time) from None
        self._initialized = True

    # -- fast path for the master --------------------------------------------------------------------
    def raw_calls(self):
        """(fmi2SetReal, fmi2GetReal, fmi2DoStep) as bare ctypes functions: each returns the fmi2
        status and the caller checks it (fmpy's wrapper costs about a microsecond a call).

        The set and get take no ctypes argument checks (converting the arrays to fmpy's pointer
        types was half of their cost): call them with :attr:`handle`, the arrays of
        :meth:`real_io` and the count as :class:`ctypes.c_size_t`; a plain int handle would be
        truncated. fmi2DoStep keeps fmpy's argument types (floats need them)."""
        if self._bare is None:
            fns = self.fmu._functions
            bare = ctypes.CFUNCTYPE(ctypes.c_int)
            self._bare = (bare(ctypes.cast(fns["fmi2SetReal"], ctypes.c_void_p).value),
                          bare(ctypes.cast(fns["fmi2GetReal"], ctypes.c_void_p).value), fns["fmi2DoStep"])
        return self._bare

    @property
    def handle(self):
        """The fmi2Component, as the argument :meth:`raw_calls` take."""
        return ctypes.c_void_p(self.fmu.component)

    def real_io(self, names):
        """Buffers for repeated fmi2GetReal and fmi2SetReal of some variables.

        Parameters
        ----------
        names : list of str
            The Real variables.

        Returns
        -------
        vrs : ctypes array of c_uint
            Their value references.
        buf : ctypes array of c_double
            A value buffer of that length.
        """
        n = len(names)
        vrs = (ctypes.c_uint * n)(*[self.vars[x].valueReference for x in names])
        return vrs, (ctypes.c_double * n)()
