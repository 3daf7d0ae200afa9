"""Build the shakefmu FMUs with pythonfmu, post-process their modelDescription, and validate them.

Bundling: the FMU's ``resources/`` holds a copy of the numpy/scipy-only parts of shakefmu under a
versioned name, ``sfmu_<version>_<hash>``, and the adapter module as ``<adapter>_<hash>``; the
adapter's ``shakefmu.`` imports are renamed to the bundle. A host that has imported an installed
``shakefmu`` (or an FMU of another version) therefore never shadows an FMU's code, and two FMUs of
the same build share one bundle.

pythonfmu writes no units, no ``InitialUnknowns`` and no output dependencies; the modelDescription's
``ModelVariables`` and ``ModelStructure`` are rewritten from the adapter's variable table (with the
value references pythonfmu assigned, checked name by name), so ``fmpy validate`` reports 0 problems
and every output declares its true dependencies.
"""
import contextlib
import fcntl
import hashlib
import importlib
import logging
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..version import __version__
from ..errors import FMUError
from ..fmus import ADAPTERS
from .units import base_unit, literal

log = logging.getLogger(__name__)

PKG = Path(__file__).resolve().parents[1]
#: the parts of shakefmu an FMU carries (numpy/scipy only)
BUNDLED = ["errors.py", "models", "control", "signals", "fmi/runtime.py", "fmus/common.py", "fmus/sixdof_common.py"]
RECORDS = PKG / "data" / "records"
#: the C launcher that fronts pythonfmu's binary on Linux (see launcher())
LAUNCHER_C = PKG / "fmi" / "launcher.c"
#: the one platform an FMU's binaries are built and run for
PLATFORM = "linux64"
#: what every FMU needs on the machine that runs it, appended to its modelDescription description.
#: needsExecutionTool is "false": the FMU loads its Python runtime itself (FMI 2.0 section 4.3.1:
#: an execution tool is a simulation tool the FMU couples to, which must already run; a runtime
#: library the FMU loads on its own, like a DLL it depends on, is not one)
REQUIREMENT = ("Runs on Linux x86-64 with a CPython >= 3.10 that has numpy and scipy, no tool: in a Python host "
               "the host's own; in a C host $SHAKEFMU_PYTHON (a python executable or a libpython), else the "
               "Python it was built with, else python3 on PATH; the choice is logged at instantiation. With "
               "numba in that Python the models run compiled (compiled once per build and machine, cached "
               "under ~/.cache/shakefmu), without it the same source runs uncompiled, slower, with the same "
               "results; the log says which.")


def _bundle_files():
    files = []
    for entry in BUNDLED:
        p = PKG / entry
        files += sorted(p.rglob("*.py")) if p.is_dir() else [p]
    return files


def bundle_hash():
    """Hash of the bundled sources and adapters (changes whenever FMU code changes)."""
    h = hashlib.sha256(__version__.encode())
    for f in _bundle_files() + sorted((PKG / "fmus").glob("*.py")) + [LAUNCHER_C]:
        h.update(str(f.relative_to(PKG)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:10]


def bundle_name():
    return "sfmu_" + __version__.replace(".", "_") + "_" + bundle_hash()


def _write_bundle(dest):
    dest.mkdir(parents=True)
    (dest / "__init__.py").write_text('"""shakefmu runtime bundled into an FMU (numpy/scipy only)."""\n'
                                      f'__version__ = "{__version__}"\n')
    for f in _bundle_files():
        rel = f.relative_to(PKG)
        out = dest / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, out)
    for d in {p.parent for p in dest.rglob("*.py")}:
        init = d / "__init__.py"
        if not init.exists():
            init.write_text("")


def adapter_class(model_name):
    """The adapter class of an FMU, imported from the installed package (for tables and docs)."""
    if model_name not in ADAPTERS:
        raise FMUError(f"unknown FMU {model_name!r}; shakefmu builds {', '.join(ADAPTERS)}")
    mod = importlib.import_module(f"shakefmu.fmus.{ADAPTERS[model_name]}")
    return getattr(mod, model_name)


def rewrite_model_description(xml_bytes, table, default_experiment=None, description=None,
                              version=None):
    """Return the post-processed modelDescription for a variable ``table``."""
    root = ET.fromstring(xml_bytes)
    mv = root.find("ModelVariables")
    old = mv.findall("ScalarVariable")
    if [sv.get("name") for sv in old] != [v.name for v in table]:
        raise FMUError("pythonfmu's variable list does not match the adapter's variable table")
    vrs = [sv.get("valueReference") for sv in old]
    for sv in old:
        mv.remove(sv)
    index = {}
    for i, (v, vr) in enumerate(zip(table, vrs), start=1):
        index[v.name] = i
        attrs = {"name": v.name, "valueReference": vr, "causality": v.causality,
                 "variability": v.fmi_variability}
        if v.description:
            attrs["description"] = v.description
        if v.causality in ("output", "calculatedParameter"):
            attrs["initial"] = "calculated"
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        tattrs = {}
        if v.type == "Real" and v.unit:
            tattrs["unit"] = v.unit
        if v.start is not None and v.causality in ("parameter", "input"):
            tattrs["start"] = literal(v.start, v.type)
        ET.SubElement(sv, v.type, tattrs)
    for v in table:
        if v.type == "Real" and v.unit:
            base_unit(v.unit)  # raises for a unit we cannot declare
    # UnitDefinitions go before ModelVariables (after CoSimulation / LogCategories per the schema)
    for tag in ("UnitDefinitions", "ModelStructure", "DefaultExperiment"):
        e = root.find(tag)
        if e is not None:
            root.remove(e)
    units = sorted({v.unit for v in table if v.type == "Real" and v.unit})
    ud = ET.Element("UnitDefinitions")
    for u in units:
        ue = ET.SubElement(ud, "Unit", {"name": u})
        exps = base_unit(u)
        ET.SubElement(ue, "BaseUnit", {k: str(e) for k, e in exps.items()})
    children = list(root)
    # schema order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, DefaultExperiment,
    # VendorAnnotations, ModelVariables, ModelStructure
    cs_pos = [i for i, c in enumerate(children) if c.tag == "CoSimulation"][0]
    root.insert(cs_pos + 1, ud)
    if default_experiment is not None:
        de = ET.Element("DefaultExperiment", {k: repr(float(x)) for k, x in default_experiment.items()})
        root.insert(list(root).index(mv), de)
    ms = ET.SubElement(root, "ModelStructure")
    inputs = {v.name for v in table if v.causality == "input"}
    outs = [v for v in table if v.causality == "output"]
    if outs:
        oe = ET.SubElement(ms, "Outputs")
        for v in outs:
            bad = set(v.depends) - inputs
            if bad:
                raise FMUError(f"output {v.name} depends on unknown input(s) {sorted(bad)}")
            deps = " ".join(str(index[d]) for d in v.depends)
            ET.SubElement(oe, "Unknown", {"index": str(index[v.name]), "dependencies": deps,
                                          "dependenciesKind": " ".join("dependent" for _ in v.depends)})
    initial = [v for v in table if v.causality in ("output", "calculatedParameter")]
    if initial:
        ie = ET.SubElement(ms, "InitialUnknowns")
        for v in initial:
            ET.SubElement(ie, "Unknown", {"index": str(index[v.name])})
    root.find("CoSimulation").set("needsExecutionTool", "false")
    if description:
        root.set("description", f"{description}. {REQUIREMENT}")
    if version:
        root.set("version", version)
    root.set("generationTool", f"shakefmu {__version__} (pythonfmu)")
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def _rewrite_zip(path, md_bytes, model_name, launcher=None):
    """Write the post-processed modelDescription; with ``launcher`` ((binary, launcher.txt) bytes),
    the Linux binary becomes the launcher and pythonfmu's moves beside it as ``<id>_pythonfmu.so``.
    Binaries of other platforms (pythonfmu's stock win64 DLL, never run with these FMUs) are left out."""
    tmp = path.with_suffix(".tmp")
    wrapper = f"binaries/{PLATFORM}/{model_name}.so"
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename.startswith("binaries/") and not item.filename.startswith(f"binaries/{PLATFORM}/"):
                continue
            data = md_bytes if item.filename == "modelDescription.xml" else zin.read(item.filename)
            if launcher and item.filename == wrapper:
                zout.writestr(f"binaries/{PLATFORM}/{model_name}_pythonfmu.so", data)
                zout.writestr(wrapper, launcher[0])
                zout.writestr("resources/launcher.txt", launcher[1])
                continue
            zout.writestr(item.filename, data)
            if item.filename.startswith("resources/") and item.filename.endswith(".py"):
                pyc, code = _hash_pyc(item.filename, data)
                zout.writestr(pyc, code)
    os.replace(tmp, path)


def _hash_pyc(name, source):
    """(archive path, bytes) of the bytecode of the archive's source ``name`` for this Python, checked
    against the source's hash (PEP 552), not its time: an importer unpacks an FMU with new file times,
    so a time-checked .pyc would never match and each instantiation compiled every bundled module again
    (40-50 ms of a 6-DOF FMU's 80-110 ms). Another Python ignores it and compiles the source as before."""
    import importlib.util
    import marshal
    folder, stem = name.rsplit("/", 1)
    code = compile(source, name, "exec", dont_inherit=True)
    flags = 0b11  # hash-based, checked
    data = (importlib.util.MAGIC_NUMBER + flags.to_bytes(4, "little") + importlib.util.source_hash(source)
            + marshal.dumps(code))
    return f"{folder}/__pycache__/{stem[:-3]}.{sys.implementation.cache_tag}.pyc", data


_launcher_cache = {}


def launcher():
    """(binary, launcher.txt) of the C launcher (:file:`launcher.c`), or None.

    The launcher lets plain C FMI hosts load the FMUs (pythonfmu's own binary needs the host to be
    Python, or libpython preloaded): it finds a Python runtime when the FMU is instantiated, so
    nothing of the build machine is needed at run time. ``launcher.txt`` names the build's Python
    only as a hint, tried after ``$SHAKEFMU_PYTHON`` and before ``python3`` on PATH. The launcher
    uses no Python header, so one binary serves any CPython >= 3.10. It is compiled once per
    process with the system C compiler; without one the FMUs keep pythonfmu's binary and a warning
    says what a C host then needs.
    """
    if "result" in _launcher_cache:
        return _launcher_cache["result"]
    import shutil as _sh
    result, why = None, ""
    cc = _sh.which(os.environ["CC"]) if os.environ.get("CC") else (_sh.which("cc") or _sh.which("gcc"))
    if not sys.platform.startswith("linux"):
        why = "not on Linux"
    elif not cc:
        why = f"no C compiler ({'$CC=' + os.environ['CC'] if os.environ.get('CC') else 'cc or gcc'} not found)"
    else:
        with tempfile.TemporaryDirectory(prefix="shakefmu_launcher_") as td:
            so = Path(td) / "launcher.so"
            try:
                r = subprocess.run([cc, "-shared", "-fPIC", "-O2", "-Wall", "-Wno-format-truncation", "-fvisibility=hidden", str(LAUNCHER_C),
                                    "-o", str(so), "-ldl", "-lpthread", "-lm"], capture_output=True, text=True, timeout=120)
                err = r.stderr.strip()[-400:] if r.returncode else ""
            except (OSError, subprocess.SubprocessError) as e:
                err = str(e)
            if err:
                why = f"{cc} failed: {err}"
            else:
                result = (so.read_bytes(), f"python={sys.executable}\n".encode())
    if result is None:
        log.warning("FMUs keep pythonfmu's own Linux binary (%s): a C host must then preload libpython "
                    "(LD_PRELOAD) and set PYTHONHOME/PYTHONPATH", why)
    _launcher_cache["result"] = result
    return result


def validate_fmu(path):
    """fmpy's validation problems of an FMU (empty list = valid)."""
    from fmpy.validation import validate_fmu as _v
    return _v(str(path))


# Prepended to every adapter: an FMU freed earlier in this process took its extracted resources
# with it, but its bundle stays in sys.modules; a later FMU of the same build would then import
# submodules from a folder that is gone. Forget such a stale bundle so it loads from this FMU.
_STALE_GUARD = """import os as _os
import sys as _sys
_b = _sys.modules.get("{bundle}")
if _b is not None and not all(_os.path.isdir(_p) for _p in getattr(_b, "__path__", [])):
    for _k in [_k for _k in _sys.modules if _k == "{bundle}" or _k.startswith("{bundle}.")]:
        del _sys.modules[_k]
"""


# The FMU's module. pythonfmu 0.7 runs its source once per instance with the module's dict as globals
# and then releases that dict, which it only borrowed (Py_DECREF on PyModule_GetDict): one reference
# too few per instance. A module that defines its own class offsets that by accident, through the
# functions of the class it rebuilds every time; this one keeps one reference per run on purpose,
# or its dict is freed by the second instance.
_STUB = """from {bundle}.fmus.{module} import {cls}  # noqa: F401 (the class pythonfmu instantiates)
from {bundle}.fmi import runtime as _runtime
_runtime.MODULE_DICT_REFS.append(globals())
"""


def _bundled_adapter(module, bundle):
    """An adapter's source with its ``shakefmu.`` imports renamed to the bundle."""
    src = (PKG / "fmus" / f"{module}.py").read_text()
    src = re.sub(r"^(\s*)from shakefmu\.", rf"\1from {bundle}.", src, flags=re.M)
    return re.sub(r"^(\s*)import shakefmu\.", rf"\1import {bundle}.", src, flags=re.M)


def build_fmu(model_name, dest_dir):
    """Build one FMU into ``dest_dir``; return its path.

    Raises
    ------
    FMUError
        If pythonfmu fails or the result does not validate.
    """
    from pythonfmu.builder import FmuBuilder

    cls = adapter_class(model_name)
    module = ADAPTERS[model_name]
    tag = bundle_hash()
    bundle = bundle_name()
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="shakefmu_build_") as td:
        td = Path(td)
        _write_bundle(td / bundle)
        # The adapter lives in the bundle and the FMU's own module only imports it: pythonfmu 0.7
        # runs that module's source again for every instance it creates, so a class defined there
        # would be rebuilt (and retained, 23 kB) per instance. Every FMU's bundle carries every
        # adapter: FMUs of one build share the bundle first imported in a process.
        for other in sorted(set(ADAPTERS.values())):
            (td / bundle / "fmus" / f"{other}.py").write_text(_bundled_adapter(other, bundle))
        script = td / f"{module}_{tag}.py"
        script.write_text(_STALE_GUARD.format(bundle=bundle) + _STUB.format(bundle=bundle, module=module,
                                                                           cls=model_name))
        project = [td / bundle]
        if model_name in ("GroundMotion", "SixDofMotion"):
            rec = td / "records"
            rec.mkdir()
            for f in RECORDS.iterdir():
                shutil.copy2(f, rec / f.name)
            project.append(rec)
        out = td / "out"
        try:
            built = FmuBuilder.build_FMU(script, dest=out, project_files=project,
                                         canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        except Exception as e:
            raise FMUError(f"pythonfmu failed to build {model_name}: {e}") from e
        finally:
            # the build imported the bundle; forget it so FMUs loaded later use their own copy
            for name in [m for m in list(sys.modules) if m.startswith((bundle, f"{module}_{tag}"))]:
                sys.modules.pop(name, None)
        built = Path(built)
        with zipfile.ZipFile(built) as z:
            md = z.read("modelDescription.xml")
            if not any(n.startswith("binaries/") for n in z.namelist()):
                import pythonfmu
                raise FMUError(f"pythonfmu built {model_name} without binaries: the pythonfmu imported here "
                               f"({Path(pythonfmu.__file__).parent}) is an FMU's bundled copy, not the installed "
                               "package; build in a fresh process ('shakefmu build')")
        de = cls.default_experiment
        md = rewrite_model_description(
            md, list(cls.VARIABLES),
            default_experiment={"startTime": de.start_time, "stopTime": de.stop_time, "stepSize": de.step_size},
            description=cls.description, version=f"{__version__}+{tag}")
        _rewrite_zip(built, md, model_name, launcher())
        target = dest_dir / f"{model_name}.fmu"
        # copied beside the target and renamed onto it: a process loading the FMU meanwhile reads
        # the old file or the new one, never half of one
        part = dest_dir / f".{model_name}.fmu.{os.getpid()}.part"
        try:
            shutil.copyfile(built, part)
            os.replace(part, target)
        finally:
            part.unlink(missing_ok=True)
    problems = validate_fmu(target)
    if problems:
        raise FMUError(f"{target.name} fails validation:\n  " + "\n  ".join(problems))
    log.info("built %s (bundle %s)", target, bundle)
    return target


def build_all(dest_dir, names=None):
    """Build every shakefmu FMU (or ``names``) into ``dest_dir``; return their paths."""
    return [build_fmu(n, dest_dir) for n in (names or ADAPTERS)]


def built_tag(path):
    """The bundle hash an FMU was built from ("" if it is not a shakefmu FMU)."""
    try:
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except (OSError, zipfile.BadZipFile, KeyError, ET.ParseError):
        return ""
    v = root.get("version") or ""
    return v.split("+", 1)[1] if "+" in v else ""


@contextlib.contextmanager
def _build_lock(folder):
    """Hold an exclusive lock on ``folder``'s builds: processes that find the same FMU missing at
    once (parallel runs, test workers) build it one after the other, and the later one finds it
    built."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".shakefmu-build.lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def ensure_built(path):
    """Build a shakefmu FMU at ``path`` if it is missing or stale; return True if it was built."""
    path = Path(path)
    name = path.stem
    if name not in ADAPTERS:
        return False
    if path.is_file() and built_tag(path) == bundle_hash():
        return False
    with _build_lock(path.parent):
        if path.is_file() and built_tag(path) == bundle_hash():
            return False  # built by another process while this one waited
        return _build_in_subprocess(path)


def _build_in_subprocess(path):
    name = path.stem
    log.info("building %s (%s)", path.name, "stale" if path.is_file() else "missing")
    # in a fresh process: a host that has loaded a pythonfmu FMU may have imported pythonfmu from
    # that FMU's resources, a copy without the binaries a build needs
    r = subprocess.run([sys.executable, "-m", "shakefmu.fmi.build", str(path.parent), name],
                       capture_output=True, text=True)
    if r.returncode != 0 or not path.is_file():
        raise FMUError(f"building {path} failed: {(r.stderr or r.stdout).strip()[-1500:]}")
    return True


def ensure_system_built(system):
    """Build the missing or stale shakefmu FMUs of a :class:`~shakefmu.cosim.ssp.System`. Batches call
    it once before their workers start: workers building the same file at once would race."""
    for c in system.components:
        ensure_built(c.path)


def _main(argv=None):
    """``python -m shakefmu.fmi.build DIR [NAME...]``: build into DIR in a fresh process (what
    :func:`ensure_built` runs)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        sys.stderr.write("usage: python -m shakefmu.fmi.build DIR [NAME...]\n")
        return 2
    try:
        build_all(args[0], args[1:] or None)
    except FMUError as e:
        sys.stderr.write(f"error: {e}\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(_main())
