"""The package's layering (docs/design.md section 1): import-linter's layers contract in
pyproject.toml holds, every module is in a layer, no module imports another in a cycle, and no
package imports another's private names."""
import ast
import subprocess
import sys

import grimp
import pytest

from conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pytest's own dependency on 3.10
    import tomli as tomllib

PKG = ROOT / "src" / "shakefmu"


def contract_layers():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    [layers] = [c["layers"] for c in conf["contracts"] if c["type"] == "layers"]
    return [m.strip() for layer in layers for m in layer.replace(":", "|").split("|")]


def cycles(edges):
    """The strongly connected sets of more than one module of ``edges`` ({module: imported modules})
    (Tarjan's algorithm, iterative)."""
    index, low, on, stack, out, count = {}, {}, set(), [], [], [0]
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges.get(root, ()))))]
        index[root] = low[root] = count[0]
        count[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = count[0]
                    count[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_the_layers_contract_holds():
    # in a process of its own: import-linter configures logging with dictConfig, which disables every
    # logger that exists in the process it runs in (the other tests' CLI runs would lose their log)
    code = ("import sys; from importlinter.cli import lint_imports; "
            f"sys.exit(lint_imports(config_filename={str(ROOT / 'pyproject.toml')!r}))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "KEPT" in r.stdout and "0 broken" in r.stdout, r.stdout[-2000:]


def test_every_module_is_in_a_layer():
    """A new module must take its place in the layering (else the contract would not see it)."""
    layers = contract_layers()
    for p in sorted(PKG.rglob("*.py")):
        rel = p.relative_to(PKG.parent).with_suffix("")
        mod = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        if mod == "shakefmu" or (rel.name == "__init__" and "import" not in p.read_text()):
            continue  # the root re-exports the API; a package file holding only its docstring
        assert any(mod == m or mod.startswith(m + ".") for m in layers), f"{mod} is in no layer of pyproject.toml"


def test_no_import_cycle_among_modules():
    graph = grimp.build_graph("shakefmu", cache_dir=None)
    edges = {m: graph.find_modules_directly_imported_by(m) for m in graph.modules}
    assert len(edges) > 50
    assert cycles(edges) == []


def test_the_cycle_check_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def private_imports(path, package):
    """(line, module, name) of every ``from shakefmu.X import _name`` in ``path`` whose X is another
    top-level package than ``package``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            parts = path.relative_to(PKG.parent).parent.parts
            base = list(parts[:len(parts) - node.level + 1])
            mod = ".".join(base + ([node.module] if node.module else []))
        else:
            mod = node.module or ""
        if not mod.startswith("shakefmu."):
            continue
        other = mod.split(".")[1]
        for a in node.names:
            private = (a.name.startswith("_") and not a.name.startswith("__")) or any(part.startswith("_")
                                                     for part in mod.split(".")[2:])
            if other != package and private:
                found.append((node.lineno, mod, a.name))
    return found


@pytest.mark.parametrize("path", sorted(PKG.rglob("*.py")), ids=lambda p: str(p.relative_to(PKG)))
def test_no_package_imports_another_packages_private_names(path):
    rel = path.relative_to(PKG).parts
    package = rel[0][:-3] if len(rel) == 1 else rel[0]
    assert private_imports(path, package) == []
