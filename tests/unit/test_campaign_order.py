"""The order a sweep submits its tasks in: the longest first (their simulated seconds as dask priority)."""
from conftest import PKG_RECORDS
from shakefmu.campaigns.runner import _cost
from shakefmu.campaigns.spec import Task


def test_longer_records_and_6dof_tasks_come_first():
    kobe, elc = PKG_RECORDS / "kobe_1995_RSN1106_KJM000.AT2", PKG_RECORDS / "elcentro_1940_RSN6_I-ELC180.AT2"
    uni = _cost(Task("a", "s.ssd", str(kobe)))
    assert uni == 150                                           # Kobe KJM000: 150 s
    assert _cost(Task("b", "s.ssd", str(elc))) < uni             # El Centro: 54 s
    assert _cost(Task("c", "s.ssd", str(kobe), stop_time=30.0)) == 30
    assert _cost(Task("d", "s.ssd", str(kobe), stop_time=30.0, kind="sixdof")) == 240
    assert _cost(Task("e", "s.ssd", "no/such/record.AT2")) == 0  # it fails in its task, with its cause
