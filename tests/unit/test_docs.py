"""The FMU READMEs are Markdown: the models' reStructuredText docstrings are converted."""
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
