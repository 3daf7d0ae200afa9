"""What a reader sees: the FMU READMEs in Markdown (converted from the docstrings), plot axes that fit."""
import subprocess
import sys

import pytest

from shakefmu.fmi.docs import fmu_readme, rst_to_markdown
from shakefmu.fmus import ADAPTERS


def test_rst_math_titles_and_roles_become_markdown():
    text = ("Title\n-----\nforce :math:`F_a = A p_L` on ``xa``, see :class:`~shakefmu.models.hydraulics.EndStop`\n\n"
            ".. math:: a = b\n\n.. math::\n    x = 1\n    y = 2\n\nafter")
    md = rst_to_markdown(text)
    assert md.splitlines()[0] == "### Title"
    assert "force $F_a = A p_L$ on `xa`, see `EndStop`" in md
    assert "$$\na = b\n$$" in md and "$$\nx = 1\ny = 2\n$$\n\nafter" in md


def test_no_fmu_readme_carries_restructuredtext():
    for name in ADAPTERS:
        md = fmu_readme(name)
        assert ":math:" not in md and ".. math::" not in md and ":class:" not in md, name


def test_psd_axis_fits_the_band_not_a_numerically_tiny_tail():
    import numpy as np
    from shakefmu.plotting import psd_limits, subplots
    f = np.linspace(0, 100, 401)
    p = np.where(f < 20, 1e-3, 1e-24)  # a band-limited reference: 1e-24 beyond its band
    _, ax = subplots()
    ax.semilogy(f, p)
    psd_limits(ax, f, [p, 1e-8 * np.ones_like(f)])
    lo, hi = ax.get_ylim()
    assert lo == pytest.approx(1e-10) and hi == pytest.approx(3e-3)
    assert ax.get_xlim() == (0.0, 60.0)


ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_PATHLIKE = __import__("re").compile(r"`((?:src|docs|tests|tools|system_specs|campaigns)/[\w./*-]+)`")


def test_the_readme_is_a_guide_of_at_most_150_lines():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 150


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_link_and_file_a_doc_names_exists(doc):
    import re
    text = doc.read_text()
    missing = [f"link to {t}" for t in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
               if not re.match(r"\w+://", t) and not (doc.parent / t).exists()]
    for path in _PATHLIKE.findall(text):
        hits = list(ROOT.glob(path)) if "*" in path else [ROOT / path]
        if not (hits and all(h.exists() for h in hits)):
            missing.append(f"names {path}")
    assert not missing, f"{doc.name}: " + "; ".join(missing)


def test_every_command_the_readme_shows_is_one_the_cli_has():
    import re
    from shakefmu.cli import make_parser
    sub = next(a for a in make_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    named = set(re.findall(r"`shakefmu ([a-z][\w-]*)", (ROOT / "README.md").read_text()))
    assert named and named <= set(sub.choices), named - set(sub.choices)


def test_plots_leave_the_callers_matplotlib_backend_alone(tmp_path):
    """Writing a study's PNG must not switch an interactive session's backend."""
    code = ("import matplotlib; matplotlib.use('pdf'); import numpy as np\n"
            "from shakefmu import plotting\n"
            "import shakefmu.studies.uniaxial, shakefmu.studies.sixdof_frf, shakefmu.campaigns\n"
            "t = np.linspace(0, 2, 2001); a = np.sin(2 * np.pi * 3 * t)\n"
            f"plotting.plot_tracking({str(tmp_path / 'p.png')!r}, t, a, 1.01 * a, title='x')\n"
            "import matplotlib.pyplot as plt; print(matplotlib.get_backend(), len(plt.get_fignums()))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["pdf", "0"]
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_a_result_plots_on_the_axes_given_and_returns_its_figure():
    import numpy as np
    from matplotlib.figure import Figure
    from shakefmu.api import SimulationResult
    r = np.zeros(5, dtype=[("time", float), ("a.x", float), ("b.y", float)]).view(SimulationResult)
    r["time"] = np.arange(5.0)
    r["a.x"] = 2.0
    ax = Figure().subplots()
    fig = r.plot(["a.x"], ax=ax)
    assert fig is ax.figure and [ln.get_label() for ln in ax.get_lines()] == ["a.x"]
    assert list(ax.get_lines()[0].get_ydata()) == [2.0] * 5


def test_every_result_kind_is_json_and_a_figure(tmp_path):
    """The result family: to_json() is strict JSON, plot() returns its figure, savefig() writes a PNG
    without leaving a figure in pyplot's registry, and plot() on the wrong number of axes says so."""
    import json
    import numpy as np
    from matplotlib.figure import Figure
    from shakefmu.api import SimulationResult
    from shakefmu.cosim.master import RunInfo
    from shakefmu.plotting import Result
    r = np.zeros(4, dtype=[("time", float), ("a.x", float)]).view(SimulationResult)
    r["time"], r["a.x"] = np.arange(4.0), [0.0, 1.0, 4.0, 9.0]
    r.info = RunInfo(True, 3.0, 3, 0.1, columns=["a.x"])
    assert isinstance(r, Result)
    doc = json.loads(json.dumps(r.to_json(), allow_nan=False))
    assert doc["columns"]["a.x"] == [0.0, 1.0, 4.0, 9.0] and doc["info"]["t_end"] == 3.0
    png = r.savefig(tmp_path / "r.png")
    assert png.stat().st_size > 5_000
    assert json.loads(r.save_json(tmp_path / "r.json").read_text()) == doc
    import matplotlib.pyplot as plt
    assert plt.get_fignums() == []
    assert isinstance(r.plot(ax=Figure().subplots()), Figure)


def test_the_frf_matrix_result_draws_on_the_axes_given():
    import json
    import numpy as np
    import pytest
    from matplotlib.figure import Figure
    from shakefmu.studies.sixdof_frf import FrfMatrix
    f = np.linspace(0.0, 150.0, 301)
    H = np.full((f.size, 6, 6), 1e-4, complex)
    for j in range(6):
        H[:, j, j] = 1.0 / (1.0 + 1j * f / 80.0)
    H[:, 4, 0] = 0.01
    m = FrfMatrix("X-only", f, H, np.ones_like(H.real), [0], (1.0, 120.0))
    doc = m.to_json()
    assert doc["coupling_max_db"][4][0] == pytest.approx(-40.0) and doc["bandwidth_hz"][0] == pytest.approx(80.0, abs=1)
    json.dumps(doc)
    grid = Figure().subplots(4, 4)
    fig = m.plot(ax=grid)
    assert fig is grid[0, 0].figure and [ln.get_label() for ln in grid[0, 0].get_lines()][0] == "X-only"
    with pytest.raises(ValueError, match="4 x 4 axes"):
        m.plot(ax=Figure().subplots(2, 2))
