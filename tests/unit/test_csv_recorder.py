"""CSVRecorder: the rows formatted in its writer process are the bytes it formats itself, and every
value reads back as the double recorded."""
import math
import random
import types

import pytest

from shakefmu.cosim.observers import CSVRecorder
from shakefmu.errors import SimulationError

COLUMNS = [f"c.v{k}" for k in range(37)]
EDGES = [0.0, -0.0, 1e-320, -5e-324, 1.7976931348623157e308, math.inf, -math.inf, math.nan, 0.1, 1 / 3]


def _rows(n, seed=3):
    rnd = random.Random(seed)
    for k in range(n):
        vals = [rnd.gauss(0.0, 1.0) * 10.0 ** rnd.randint(-12, 12) for _ in COLUMNS]
        vals[k % len(COLUMNS)] = EDGES[k % len(EDGES)]
        yield k * 2.5e-4, vals


def _record(path, background, n=1234, buffer_rows=100, columns=None, started=None):
    rec = CSVRecorder(path, columns=columns, buffer_rows=buffer_rows, background=background)
    if started is not None:
        start = rec._start_writer

        def counted():
            w = start()
            started.append(w)
            return w
        rec._start_writer = counted
    rec.start(COLUMNS, 0.0)
    for t, v in _rows(n):
        rec.record(t, v)
    rec.finish(types.SimpleNamespace(complete=True, t_end=n * 2.5e-4, steps=n, wall_s=0.0, reason=""))
    return rec


@pytest.mark.parametrize("columns", [None, ["c.v3", "c.v0", "c.v36"], ["c.v5"]], ids=["all", "some", "one"])
def test_the_writer_process_writes_the_bytes_formatted_here(tmp_path, columns):
    started = []
    a = _record(tmp_path / "bg.csv", True, columns=columns, started=started)
    b = _record(tmp_path / "here.csv", False, columns=columns)
    assert len(started) == 1 and started[0] is not None, "the writer process did not run"
    assert a.rows == b.rows == 1234
    text = (tmp_path / "bg.csv").read_bytes()
    assert text == (tmp_path / "here.csv").read_bytes()
    assert text.count(b"\n") == 1235  # the header and every row
    if columns is None:
        tokens = set(text.replace(b"\n", b",").split(b","))
        assert {b"nan", b"inf", b"-inf", b"-0.0", b"0.1"} <= tokens  # 0.1, not 0.10000000000000001
    # every value reads back as the double recorded, the sign of zero and non-finite values included
    lines = text.decode().splitlines()
    idx = [COLUMNS.index(c) for c in columns] if columns else list(range(len(COLUMNS)))
    for line, (t, vals) in zip(lines[1:], _rows(1234)):
        back = [float(x) for x in line.split(",")]
        want = [t] + [vals[i] for i in idx]
        assert [math.copysign(1.0, x) for x in back] == [math.copysign(1.0, x) for x in want]
        assert all(a == b or (math.isnan(a) and math.isnan(b)) for a, b in zip(back, want))


def test_rows_recorded_one_by_one_and_as_blocks_are_the_same_file(tmp_path):
    """The master's compiled loop hands its ticks over as blocks (record_block), between rows
    recorded one by one: the same bytes, whatever the buffer's size."""
    import numpy as np
    one = _record(tmp_path / "one.csv", True, buffer_rows=50)
    for buffer_rows, background in ((50, True), (7, False), (5000, True)):
        rec = CSVRecorder(tmp_path / "blocks.csv", buffer_rows=buffer_rows, background=background)
        rec.start(COLUMNS, 0.0)
        rows = list(_rows(1234))
        k = 0
        for size in (1, 3, 200, 1, 600, 429):  # 1234 rows in all
            if size == 1:
                rec.record(*rows[k])
            else:
                rec.record_block(np.array([t for t, _ in rows[k:k + size]]), np.array([v for _, v in rows[k:k + size]]))
            k += size
        assert k == 1234
        rec.finish(types.SimpleNamespace(complete=True, t_end=0.3, steps=1234, wall_s=0.0, reason=""))
        assert rec.rows == one.rows == 1234
        assert (tmp_path / "blocks.csv").read_bytes() == (tmp_path / "one.csv").read_bytes(), buffer_rows


def test_a_run_shorter_than_one_buffer_starts_no_writer(tmp_path):
    started = []
    _record(tmp_path / "short.csv", True, n=99, started=started)
    assert started == []
    assert (tmp_path / "short.csv").read_text().count("\n") == 100


def test_a_writer_that_dies_fails_the_run_by_name_and_publishes_nothing(tmp_path):
    rec = CSVRecorder(tmp_path / "dead.csv", buffer_rows=10)
    rec.start(COLUMNS, 0.0)
    rows = _rows(100)
    for _ in range(10):
        rec.record(*next(rows))
    assert rec._writer is not None
    rec._writer.kill()
    rec._writer.wait()
    with pytest.raises(SimulationError, match="dead.partial.csv"):
        for t, v in rows:
            rec.record(t, v)
        rec.finish(types.SimpleNamespace(complete=True, t_end=0.0, steps=0, wall_s=0.0, reason=""))
    assert not (tmp_path / "dead.csv").exists()
