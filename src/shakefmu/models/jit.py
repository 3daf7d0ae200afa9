"""Compiled model kernels: one plain-Python source, run by numba where the host has it.

A model's hot loop (the actuator's RK4 substeps, the 6-DOF Newton-Euler step, the forward
kinematics) is a module-level function of floats, ints and float64 arrays, marked
:func:`kernel`. A model takes the callable it steps with from :func:`compiled` when it is built:

* numba importable and ``SHAKEFMU_JIT`` not ``0``: every kernel of that module is handed to
  ``numba.njit`` (no fastmath, so the compiled path computes the same IEEE operations in the same
  order as the source); the module's globals are rebound to the compiled functions, so a kernel
  calling another one calls it compiled;
* otherwise the function itself, unchanged: the same numbers, about 20-40 times slower.

Compiled code is cached on disk, keyed by the module's name, the *content* of its folder's sources and
the Python version, under ``$SHAKEFMU_CACHE_DIR`` (default ``~/.cache/shakefmu``) ``/numba``. numba's
own cache is keyed by the source file's path and modification time, which never matches for an FMU:
every importer unpacks it to a new folder with new times (numba issue 10776). With a content key, every
unpacking of an FMU build finds what the first one compiled: a build compiles once per machine and
Python (the FMUs of one build share one bundle, so one compile serves all of them), and so does the
installed package.

numba is imported only when a model is built, never when a module is imported, so instantiating an
FMU stays cheap.
"""
import hashlib
import logging
import os
import subprocess
import sys
import time
from pathlib import Path

log = logging.getLogger(__name__)

#: module name -> {function name: (function, example-arguments factory or None)}
_KERNELS = {}
#: module name -> {function name: compiled dispatcher}
_COMPILED = {}
#: module name -> {function name: function}: the C entries of step kernels (:func:`c_entry`)
_C_ENTRIES = {}
#: function -> numba cfunc object (kept alive: its address is handed to C)
_CFUNCS = {}
#: C entry -> the kernel of (t, h, io) it calls
_TICKS = {}
_STATE = {"numba": None, "why": None, "locator": False}


def kernel(example=None):
    """Mark a module-level function as a compiled kernel.

    Parameters
    ----------
    example : callable or None
        Returns a tuple of arguments of the types the model calls the kernel with; :func:`warm` calls
        the kernel with them to compile it ahead of a run.

    Returns
    -------
    callable
        A decorator that registers the function and returns it unchanged.
    """
    def mark(f):
        _KERNELS.setdefault(f.__module__, {})[f.__name__] = (f, example)
        return f
    return mark


def c_entry(tick):
    """Mark a module-level function as the C entry of the step kernel ``tick``, for an FMU's binary
    to call with no Python in between: ``int32 f(double t, double h, double *io, int64 n)``, ``io``
    the model's array of ``n`` floats. Its body wraps the pointer with the module's ``carray``
    (numba's, bound when it is compiled) and calls ``tick(t, h, io)``, which a Python caller calls
    directly (:func:`tick_of`).

    Parameters
    ----------
    tick : callable
        A kernel of (t, h, io) that returns the step's flags.

    Returns
    -------
    callable
        The decorator, which registers the entry and returns it unchanged.
    """
    def mark(f):
        _C_ENTRIES.setdefault(f.__module__, {})[f.__name__] = f
        _TICKS[f] = tick
        return f
    return mark


def tick_of(entry):
    """The kernel the C entry ``entry`` calls, as the models' path runs it: a compiled dispatcher
    (a Python call of it costs about half a ctypes call of the entry), or the function itself."""
    return compiled(_TICKS[entry])


def _cache_root():
    return Path(os.environ.get("SHAKEFMU_CACHE_DIR") or Path.home() / ".cache" / "shakefmu") / "numba"


def _numba():
    """The numba module, or None with the reason in ``_STATE['why']``."""
    if _STATE["numba"] is not None or _STATE["why"] is not None:
        return _STATE["numba"]
    if os.environ.get("SHAKEFMU_JIT", "1").strip() == "0":
        _STATE["why"] = "SHAKEFMU_JIT=0"
        return None
    try:
        import numba
    except Exception as e:  # not installed, or broken: the uncompiled path is the same source
        _STATE["why"] = f"numba is not importable in this Python ({type(e).__name__}: {e})"
        return None
    _install_locator(numba)
    _STATE["numba"] = numba
    return numba


def _install_locator(numba):
    """Put a content-keyed cache locator first in numba's list (see the module docstring).

    One locator serves every copy of this module in the process (the installed package's and each
    FMU bundle's): the kernels it answers for are a set kept on numba's caching module."""
    try:
        from numba.core import caching
        impl = caching.CacheImpl
        base = caching._CacheLocator
    except (ImportError, AttributeError):  # a numba without these keeps its own cache
        log.debug("numba %s: no cache locator hook; its own cache is used", numba.__version__)
        return
    ours = getattr(caching, "_shakefmu_kernels", None)
    if ours is None:
        ours = caching._shakefmu_kernels = set()
    for funcs in _KERNELS.values():
        ours.update(fn for fn, _ in funcs.values())
    for funcs in _C_ENTRIES.values():
        ours.update(funcs.values())
    _STATE["locator"] = True
    if any(getattr(c, "_shakefmu", False) for c in impl._locator_classes):
        return

    class _ContentLocator(base):
        _shakefmu = True
        _digests = {}

        def __init__(self, py_func, py_file):
            self._lineno = py_func.__code__.co_firstlineno
            self._py_file = py_file  # numba's warning when a kernel cannot be cached names it
            self._digest = self._digest_of(py_file)
            # numba's cached code names its module and imports it when loaded: an FMU's bundle
            # (``sfmu_<version>_<hash>``) and the installed package compile each their own
            self._path = _cache_root() / f"{py_func.__module__}-{self._digest[:16]}"

        @classmethod
        def _digest_of(cls, py_file):
            # the module's folder: a kernel may call kernels of its sibling modules, whose changes must
            # invalidate it too
            folder = Path(py_file).parent
            d = cls._digests.get(folder)
            if d is None:
                h = hashlib.sha256()
                for f in sorted(folder.glob("*.py")):
                    h.update(f.name.encode())
                    h.update(f.read_bytes())
                d = cls._digests[folder] = h.hexdigest()
            return d

        def ensure_cache_path(self):
            self._path.mkdir(parents=True, exist_ok=True)

        def get_cache_path(self):
            return str(self._path)

        def get_source_stamp(self):
            return self._digest

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            if py_func not in caching._shakefmu_kernels:
                return None
            try:
                self = cls(py_func, py_file)
                self.ensure_cache_path()
            except OSError:
                return None  # not writable: numba's other locators are tried
            return self

    impl._locator_classes = [_ContentLocator] + list(impl._locator_classes)


def enabled():
    """True when the models run compiled in this process."""
    return _numba() is not None


def constants(values):
    """A kernel's constants as the path it takes wants them: a float64 array for numba (whose dispatch
    of a tuple costs 30 times a call), a tuple of Python floats uncompiled (indexing a tuple gives
    floats, an array numpy scalars whose arithmetic is slower)."""
    import numpy as np
    k = np.asarray(values, float).ravel()
    return np.ascontiguousarray(k) if enabled() else tuple(k.tolist())


def state_array(n):
    """A model's array of ``n`` zeros as the path it takes wants it: float64 array for numba (which
    its compiled step reads and writes in place), list of floats uncompiled."""
    if enabled():
        import numpy as np
        return np.zeros(int(n))
    return [0.0] * int(n)


def array_property(k, doc, kind=float, outputs=True):
    """A model attribute that is slot ``k`` of its array ``self.io``, read as ``kind``; set, it
    brings the model's outputs up to date (``self._outputs(self.io)``), when they derive from it.

    Parameters
    ----------
    k : int
        The slot.
    doc : str
        The attribute's docstring.
    kind : callable
        Converts the stored float to what the attribute reads as.
    outputs : bool
        Whether the model's outputs derive from the slot (False: an output or state of its own).
    """
    def put(self, x):
        self.io[k] = float(x)
        if outputs:
            self._outputs(self.io)
    return property(lambda self: kind(self.io[k]), put, doc=doc)


def c_address(f):
    """The address of the compiled C entry ``f`` (marked :func:`c_entry`), or None when the models
    run uncompiled.

    Parameters
    ----------
    f : callable
        The entry's Python function.

    Returns
    -------
    int or None
    """
    nb = _numba()
    if nb is None:
        return None
    cf = _CFUNCS.get(f)
    if cf is None:
        mod = f.__module__
        g = sys.modules[mod].__dict__
        compiled(next(iter(_KERNELS[mod].values()))[0])  # the module's kernels bound compiled
        g["carray"] = nb.carray
        _install_locator(nb)
        t = nb.types
        sig = t.int32(t.float64, t.float64, t.CPointer(t.float64), t.int64)
        cf = _CFUNCS[f] = nb.cfunc(sig, cache=True, nogil=True)(f)
    return cf.address


def status():
    """One line for logs: which path the models take here, and why."""
    nb = _numba()
    if nb is None:
        return f"models run uncompiled ({_STATE['why']}); the same source and results, slower"
    where = f"cache {_cache_root()}" if _STATE["locator"] else "numba's own cache"
    return f"models compiled with numba {nb.__version__} (Python {sys.version.split()[0]}, {where})"


def compiled(f):
    """The callable a model steps ``f`` with: numba's compiled ``f``, or ``f`` itself.

    Parameters
    ----------
    f : callable
        A function marked :func:`kernel`.
    """
    nb = _numba()
    if nb is None:
        return f
    mod = f.__module__
    done = _COMPILED.get(mod)
    if done is None:
        _install_locator(nb)  # registers kernels marked since numba was first imported
        g = sys.modules[mod].__dict__
        done = _COMPILED[mod] = {}
        for name, (fn, _) in _KERNELS[mod].items():
            done[name] = nb.njit(cache=True, nogil=True)(fn)
        # kernels imported from other modules are called compiled too
        for name, value in _imported_kernels(mod):
            g[name] = compiled(value)
        for name, disp in done.items():
            g[name] = disp
    return done[f.__name__]


def _imported_kernels(mod):
    """(global name, function) of the kernels of other modules that module ``mod`` holds (calls)."""
    out = []
    for name, value in list(vars(sys.modules[mod]).items()):
        m = getattr(value, "__module__", None)
        if m != mod and m in _KERNELS and _KERNELS[m].get(getattr(value, "__name__", ""), (None,))[0] is value:
            out.append((name, value))
    return out


def kernel_modules():
    """The modules whose kernels :func:`warm` compiles (imports them)."""
    import importlib
    pkg = __name__.rsplit(".", 2)[0]
    names = ["models.hydraulics", "models.uniaxial", "models.sixdof", "control.lti", "control.attc",
             "control.sixdof", "signals.reference"]
    return [importlib.import_module(f"{pkg}.{n}") for n in names]


def modules_used(modules):
    """The kernel modules of this copy of the package that ``modules`` use: those whose functions or
    classes they hold as globals, and so on through those modules.

    Parameters
    ----------
    modules : iterable of module
        Typically the FMU adapters a system instantiates.

    Returns
    -------
    list of str
        The names of the modules with kernels among them, sorted.
    """
    pkg = __name__.rsplit(".", 2)[0] + "."
    seen, todo = set(), [m.__name__ for m in modules]
    while todo:
        name = todo.pop()
        if name in seen or name not in sys.modules:
            continue
        seen.add(name)
        for value in list(vars(sys.modules[name]).values()):
            m = value.__name__ if isinstance(value, type(sys)) else getattr(value, "__module__", None)
            if isinstance(m, str) and m.startswith(pkg) and m not in seen:
                todo.append(m)
    return sorted(n for n in seen if n in _KERNELS)


def warm(progress=None, modules=None):
    """Compile, or load from the cache, the kernels with their example arguments.

    A cold cache with two or more modules to compile, on a machine with two or more CPUs, is
    compiled in two processes: this one and a child Python that compiles about half of the modules
    into the same cache, from which this one then loads them (numba compiles one function at a time
    in a process; the 6-DOF system's kernels take 16 s in one, under 10 s in two). A child that fails
    leaves its modules to this process. ``SHAKEFMU_JIT_PROCESSES=1`` compiles in this one only.

    Parameters
    ----------
    progress : callable or None
        Takes one line of text; told when compiling takes a noticeable time (a cold cache).
    modules : iterable of str or None
        The kernel modules to compile (:func:`modules_used`); None: all of :func:`kernel_modules`.

    Returns
    -------
    float
        Seconds spent compiling; 0.0 when every kernel loaded from the cache.
    """
    if _numba() is None:
        return 0.0
    if modules is None:
        modules = [m.__name__ for m in kernel_modules()]
    modules = [m for m in modules if m in _KERNELS]
    t0 = time.perf_counter()
    cold = [m for m in modules if not _module_cached(m)]
    if not cold:
        for mod in modules:
            _load(mod)
        return 0.0
    here, there = _split(cold) if _child_python() else (cold, [])
    if progress:
        what = ", ".join(m.rsplit(".", 1)[-1] for m in cold)
        procs = " in two processes" if there else ""
        progress(f"compiling the model kernels ({what}; once for this version and Python){procs} ...")
    child = _spawn(there) if there else None
    try:
        for mod in here:
            _load(mod)
        if child is not None:
            try:
                rc = child.wait(timeout=_CHILD_TIMEOUT)
            except subprocess.TimeoutExpired:
                rc = "timed out"
            if rc != 0:
                log.info("the kernel compile of %s in a second process failed (%s); compiling them here",
                         ", ".join(there), rc)
            else:
                log.debug("%s compiled in a second process", ", ".join(there))
    finally:  # Ctrl-C, SIGTERM, a timeout: no compile left running behind
        if child is not None and child.poll() is None:
            child.kill()
            child.wait()
    for mod in there:  # loads what the child compiled (or compiles what it did not)
        _load(mod)
    dt = time.perf_counter() - t0
    if progress:
        progress(f"compiled in {dt:.1f} s")
    return dt


#: seconds a child compile may take before this process compiles its modules itself
_CHILD_TIMEOUT = 600.0


def _load(mod):
    """Compile, or load from the cache, the example kernels and the C entries of module ``mod``."""
    for fn, example in _KERNELS[mod].values():
        if example is not None:
            compiled(fn)(*example())
    for fn in _C_ENTRIES.get(mod, {}).values():
        c_address(fn)


def _module_cached(mod):
    """True when every example kernel and C entry of ``mod`` is in the cache (or loaded)."""
    for fn, example in _KERNELS[mod].values():
        if example is not None and not _cached(compiled(fn)):
            return False
    return all(fn in _CFUNCS or _cached_entry(fn) for fn in _C_ENTRIES.get(mod, {}).values())


def _weight(mod):
    """A module's compile cost, estimated by the source lines of its kernels and C entries and of the
    kernels of other modules it calls (which a process compiling it compiles too)."""
    import inspect
    fns = [fn for fn, _ in _KERNELS[mod].values()] + list(_C_ENTRIES.get(mod, {}).values())
    fns += [fn for _, fn in _imported_kernels(mod)]
    n = 0
    for fn in fns:
        try:
            n += len(inspect.getsourcelines(fn)[0])
        except (OSError, TypeError):
            n += 20
    return n


#: what a child process costs before it compiles (starting Python, importing numba), in lines of
#: kernel source (about 25 ms a line here)
_CHILD_START = 40


def _split(mods):
    """The modules in two groups of about equal cost: (this process's, heaviest first; the child's,
    lightest first), the child behind by what starting it costs. The heaviest module is this
    process's, and the child comes to its own heaviest last: by then what that one calls in this
    process's modules is in the cache, and loads instead of compiling twice. One module: all here."""
    if len(mods) < 2:
        return list(mods), []
    here, there, wh, wt = [], [], 0, _CHILD_START
    for w, m in sorted(((_weight(m), m) for m in mods), reverse=True):
        if wh <= wt:
            here.append(m)
            wh += w
        else:
            there.append(m)
            wt += w
    return here, there[::-1]


def _child_python():
    """Whether a second process may compile: two CPUs or more, not turned off, and this process a
    Python interpreter (an FMU's host may be a program of its own, whose executable is not one)."""
    if os.environ.get("SHAKEFMU_JIT_PROCESSES", "").strip() == "1" or (os.cpu_count() or 1) < 2:
        return False
    exe = sys.executable or ""
    return os.path.basename(exe).lower().startswith("python") and os.path.isfile(exe)


_CHILD = """import importlib, sys
sys.path.insert(0, sys.argv[1])
jit = importlib.import_module(sys.argv[2])
mods = sys.argv[3:]
for m in mods:
    importlib.import_module(m)
for m in mods:
    jit._load(m)
"""


def _spawn(mods):
    """A child Python compiling the modules ``mods`` of this copy of the package into the cache."""
    root = str(Path(__file__).resolve().parents[2])  # the folder holding this copy's package
    env = dict(os.environ, SHAKEFMU_JIT_PROCESSES="1")
    null = subprocess.DEVNULL
    try:
        return subprocess.Popen([sys.executable, "-c", _CHILD, root, __name__] + list(mods), env=env,
                                stdin=null, stdout=null, stderr=null)
    except OSError as e:
        log.info("no second process for the kernel compile (%s)", e)
        return None


def _cached_entry(fn):
    """True when the C entry ``fn`` has an index in the cache for this Python."""
    try:
        from numba.core.caching import FunctionCache
        impl = FunctionCache(fn)._impl
        return Path(impl.locator.get_cache_path(), impl.filename_base + ".nbi").is_file()
    except Exception:  # a numba whose cache is laid out otherwise: no announcement, no failure
        return True


def _cached(disp):
    """True when ``disp`` has an index in the cache for this Python (so it loads rather than compiles)."""
    try:
        impl = disp._cache._impl
        return Path(impl.locator.get_cache_path(), impl.filename_base + ".nbi").is_file()
    except AttributeError:
        return True


__all__ = ["kernel", "array_property", "modules_used", "c_entry", "c_address", "tick_of", "compiled", "constants", "enabled", "state_array", "status", "warm"]
