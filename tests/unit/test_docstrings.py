"""Every public definition of the API and of shakefmu.cosim has a numpydoc docstring that documents
each parameter, with a type in the type slot and the meaning below it (as python-control checks its
own docstrings); the API's functions and the execution's methods carry type hints."""
import importlib
import inspect
import pkgutil
import re

import pytest

import shakefmu.cosim

MODULES = ["shakefmu.api"] + [f"shakefmu.cosim.{m.name}" for m in pkgutil.iter_modules(shakefmu.cosim.__path__)]
SECTION = re.compile(r"\n(?:Parameters|Attributes)\n-{3,}\n(.*?)(?:\n\n[A-Z][a-z]+\n-{3,}|\Z)", re.S)
#: what a type slot holds: names (dotted, roles allowed), "of", "or", commas, ", optional"
TYPE = re.compile(r"^(?:[\w.`~:()]+(?: of [\w.`~:]+(?: of [\w.]+)?)?)(?:(?:,? or |, )(?:[\w.`~:()]+(?: of [\w.`~:]+)?))*"
                  r"(?:, optional)?$")


def documented(doc):
    """({parameter names}, [type slots that are not types]) of the docstring's Parameters or
    Attributes section, or (None, []) when it has none."""
    m = SECTION.search("\n" + doc)
    if not m:
        return None, []
    names, bad = set(), []
    for line in m.group(1).splitlines():
        mm = re.match(r"([\w*, ]+?)\s*:\s*(\S.*)$", line)
        if mm and not line.startswith(" "):
            names |= {n.strip().lstrip("*") for n in mm.group(1).split(",")}
            if not TYPE.match(mm.group(2).strip()):
                bad.append(mm.group(2).strip())
    return names, bad


def public(modname):
    """(qualified name, object) of each public function, class, method and property a module defines."""
    mod = importlib.import_module(modname)
    for name, obj in vars(mod).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != modname or getattr(obj, "__name__", name) != name:
            continue  # imported, private, or an alias of a class already listed
        if inspect.isfunction(obj):
            yield name, obj
        elif inspect.isclass(obj):
            yield name, obj
            for k, v in vars(obj).items():
                if not k.startswith("_") and (inspect.isfunction(v) or isinstance(v, property)):
                    yield f"{name}.{k}", getattr(obj, k)


def problems(qualname, obj):
    doc = inspect.getdoc(obj) or ""
    if not doc.strip():
        return ["no docstring"]
    if isinstance(obj, property):
        return []
    f = obj.__init__ if inspect.isclass(obj) else obj
    if inspect.isclass(obj) and f is object.__init__:
        return []
    params = [p for p in inspect.signature(f).parameters if p not in ("self", "cls")]
    if not params:
        return []
    names, bad = documented(doc)
    if names is None:
        return [f"no Parameters section for {params}"]
    out = [f"{p} is not documented" for p in params if p.lstrip("*") not in names]
    return out + [f"the type slot says {b!r}: the meaning goes on the next line" for b in bad]


CASES = [(m, q, o) for m in MODULES for q, o in public(m)]


def test_the_api_and_cosim_are_all_checked():
    assert len(CASES) > 60 and {q for _, q, _ in CASES} >= {"simulate", "execution", "Execution.step", "read_ssd"}


@pytest.mark.parametrize("modname,qualname,obj", CASES, ids=[f"{m}.{q}" for m, q, _ in CASES])
def test_public_definitions_have_numpydoc_docstrings(modname, qualname, obj):
    assert problems(qualname, obj) == []


def test_the_check_finds_what_it_looks_for():
    def bare(x, y):
        pass

    def typed_meaning(x):
        """Do.

        Parameters
        ----------
        x : the thing to do it to
        """

    def good(x, y=None):
        """Do.

        Parameters
        ----------
        x : float
            The thing [m].
        y : list of str, optional
            Names.
        """
    assert problems("bare", bare) == ["no docstring"]
    assert problems("typed_meaning", typed_meaning) == ["the type slot says 'the thing to do it to': the meaning "
                                                        "goes on the next line"]
    assert problems("good", good) == []


HINTED = ["shakefmu.api.simulate", "shakefmu.api.execution", "shakefmu.api.systems", "shakefmu.api.records",
          "shakefmu.cosim.master.Execution.step", "shakefmu.cosim.master.Execution.simulate_until",
          "shakefmu.cosim.master.Execution.value", "shakefmu.cosim.master.Execution.save_state",
          "shakefmu.cosim.master.Execution.restore_state", "shakefmu.cosim.master.Execution.reset",
          "shakefmu.cosim.master.Execution.run", "shakefmu.cosim.ssp.read_ssd"]


@pytest.mark.parametrize("path", HINTED)
def test_the_api_carries_type_hints(path):
    modname, _, rest = path.rpartition(".") if path.count(".") == 2 else (".".join(path.split(".")[:3]), None,
                                                                            ".".join(path.split(".")[3:]))
    obj = importlib.import_module(modname)
    for part in rest.split("."):
        obj = getattr(obj, part)
    sig = inspect.signature(obj)
    assert sig.return_annotation is not inspect.Signature.empty, path
    assert all(p.annotation is not inspect.Parameter.empty for n, p in sig.parameters.items() if n != "self"), path
