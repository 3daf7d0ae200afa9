"""The wheel carries the checkout's shipped system specs as package data (``shakefmu/data/system_specs``),
so an installed package runs the very files the checkout runs: regenerating them from the catalogue
on another machine would redesign the controllers with that machine's LAPACK (last-digit differences)."""
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyWithSpecs(build_py):
    def run(self):
        super().run()
        src = Path(__file__).resolve().parent / "system_specs"
        dest = Path(self.build_lib) / "shakefmu" / "data" / "system_specs"
        dest.mkdir(parents=True, exist_ok=True)
        for f in sorted(src.glob("*.ss[dv]")):
            shutil.copyfile(f, dest / f.name)


setup(cmdclass={"build_py": BuildPyWithSpecs})
