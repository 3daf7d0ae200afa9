"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_RECORDS = ROOT.parent / "shared" / "data" / "ground_motions"
PKG_RECORDS = ROOT / "src" / "shakefmu" / "data" / "records"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    from shakefmu.fmi.build import build_all
    d = tmp_path_factory.mktemp("fmus")
    build_all(d)
    return d


@pytest.fixture(scope="session")
def records():
    """Every record of the shared collection if present, else the shipped ones."""
    d = SHARED_RECORDS if SHARED_RECORDS.is_dir() else PKG_RECORDS
    files = sorted(d.glob("*.AT2"))
    assert files, f"no AT2 records in {d}"
    return files
