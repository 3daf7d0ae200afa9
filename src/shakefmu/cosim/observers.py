"""Observers: they receive every recorded tick of a run.

:class:`CSVRecorder` streams to disk (time first, readable by ``fmpy.util.read_csv``) so a long run
keeps flat memory and a failed run keeps what it computed: it writes ``<name>.partial.csv`` while
running and renames it to ``<name>.csv`` only when the run completes. A sidecar ``<name>.json``
states whether the run is complete, where it ended and why.
"""
import json
import logging
import os
from pathlib import Path
import subprocess
import sys

import numpy as np

from ..errors import SimulationError, SpecError
from .csv_writer import format_rows

log = logging.getLogger(__name__)


def _indices(want, columns):
    if want is None:
        return list(range(len(columns)))
    missing = [c for c in want if c not in columns]
    if missing:
        raise SpecError(f"cannot record {', '.join(missing)}: not an output or unconnected input of the system "
                        f"(recordable: {', '.join(columns[:12])}{', ...' if len(columns) > 12 else ''})")
    return [columns.index(c) for c in want]


def partial_path(path):
    """Where a :class:`CSVRecorder` streams ``path`` until the run completes: ``<name>.partial.csv``.

    Parameters
    ----------
    path : str or Path
        The final file.

    Returns
    -------
    Path
    """
    path = Path(path)
    return path.with_name(path.stem + ".partial" + path.suffix)


class Observer:
    """What an execution tells its observers (:class:`~shakefmu.cosim.master.Execution`
    ``observers=``); an observer may also have ``every``, the ticks between its records."""

    def start(self, columns, t0):
        """The run starts.

        Parameters
        ----------
        columns : list of str
            ``component.variable`` of every value the records carry, in their order.
        t0 : float
            The start time [s].
        """

    def record(self, t, values):
        """One recorded tick.

        Parameters
        ----------
        t : float
            Its time [s].
        values : list of float
            In ``columns`` order; the list is reused: copy what is kept.
        """

    def record_block(self, times, block):
        """Recorded ticks in one call (the master's compiled loop hands them over this way): by
        default :meth:`record` of each.

        Parameters
        ----------
        times : numpy.ndarray
            Their times [s].
        block : numpy.ndarray
            (ticks, columns), a row per tick in ``columns`` order; the array is reused: copy what is
            kept.
        """
        for t, row in zip(times.tolist(), block.tolist()):
            self.record(t, row)

    def finish(self, info):
        """The run ended, complete or not.

        Parameters
        ----------
        info : RunInfo
            How it ended (``complete``, ``t_end``, ``reason``).
        """


class CSVRecorder(Observer):
    """Stream the chosen columns (default: all) to a CSV file.

    Parameters
    ----------
    path : str or Path
        Final file name (``.csv``).
    columns : list of str, optional
        Subset of ``component.variable`` names to write.
    buffer_rows : int
        Rows collected before each write.
    background : bool
        Format and write the rows in another process (:mod:`shakefmu.cosim.csv_writer`), started
        when the first buffer is full, so a run shorter than one buffer starts none; the same bytes
        as formatting them here (False), which is also what happens if it cannot be started.
    """

    def __init__(self, path, columns=None, buffer_rows=2000, background=True):
        self.path = Path(path)
        self.want = columns
        self.buffer_rows = buffer_rows
        self.background = background
        self.info = None
        self._writer = None

    def start(self, columns, t0):
        self.idx = _indices(self.want, columns)
        names = ["time"] + [columns[i] for i in self.idx]
        self.tmp = partial_path(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # a previous complete result of that name stays until this one is complete and replaces it
        # (the sidecar always describes the file it names)
        if self.tmp.exists():
            self.tmp.unlink()
        self.f = open(self.tmp, "wb")
        self.f.write((",".join(f'"{n}"' for n in names) + "\n").encode())
        self._all = self.idx == list(range(len(columns)))
        self._rows = []  # rows recorded one by one, (t, values), then blocks in their order
        self._blocks = []
        self._buffered = 0
        self.rows = 0
        self._writer = None
        self._spawn = self.background

    def record(self, t, values):
        self._rows.append((t, *values) if self._all else (t, *[values[i] for i in self.idx]))
        self._buffered += 1
        if self._buffered >= self.buffer_rows:
            self._flush()

    def record_block(self, times, block):
        self._pending_rows()
        self._blocks.append(np.column_stack((times, block if self._all else block[:, self.idx])))
        self._buffered += len(times)
        if self._buffered >= self.buffer_rows:
            self._flush()

    def _pending_rows(self):
        if self._rows:
            self._blocks.append(np.array(self._rows, float).reshape(len(self._rows), len(self.idx) + 1))
            self._rows = []

    def _start_writer(self):
        """The writer process, appending to the file from here on (None: it could not be started)."""
        self._spawn = False
        self.f.flush()
        script = Path(__file__).with_name("csv_writer.py")
        try:
            # in a session of its own, so a terminal's Ctrl-C reaches only the run, which then sends
            # it the rest of the rows and closes its input
            # this Python's import path, for numpy and orjson wherever they are installed
            env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
            return subprocess.Popen([sys.executable, str(script), str(self.tmp)], stdin=subprocess.PIPE,
                                    stderr=subprocess.PIPE, start_new_session=True, env=env)
        except OSError as e:
            log.info("CSV rows formatted in this process: the writer process did not start (%s)", e)
            return None

    def _flush(self):
        self._pending_rows()
        if not self._blocks:
            return
        block = self._blocks[0] if len(self._blocks) == 1 else np.concatenate(self._blocks)
        self._blocks, self._buffered = [], 0
        if self._spawn:
            self._writer = self._start_writer()
        if self._writer is not None:
            try:
                self._writer.stdin.write(np.array(block.shape, np.int64).tobytes())
                self._writer.stdin.write(np.ascontiguousarray(block).data)
                self._writer.stdin.flush()
            except OSError as e:  # it ended: say why (its own message, when it failed)
                self._end_writer()
                raise SimulationError(f"writing {self.tmp} failed: the writer process stopped reading ({e})") from None
        else:
            self.f.write(format_rows(block))
            self.f.flush()
        self.rows += len(block)

    def _end_writer(self):
        """Close the writer's input and wait until it has written everything it was sent."""
        w, self._writer = self._writer, None
        if w is None:
            return
        try:
            w.stdin.close()
        except OSError:
            pass
        err = w.stderr.read().decode(errors="replace").strip()
        w.stderr.close()
        if w.wait() != 0:
            why = err.splitlines()[-1] if err else f"the writer process exited with status {w.returncode}"
            raise SimulationError(f"writing {self.tmp} failed: {why}")

    def finish(self, info):
        self._spawn = False  # the last rows, of a run shorter than a buffer too, need no writer started
        try:
            self._flush()
        finally:
            try:
                self._end_writer()
            finally:
                self.f.close()
        self.info = info
        final = self.path if info.complete else self.tmp
        if info.complete:
            os.replace(self.tmp, self.path)
        meta = {"complete": info.complete, "file": final.name, "rows": self.rows, "t_end": info.t_end,
                "steps": info.steps, "wall_s": round(info.wall_s, 3), "reason": info.reason}
        scaled = {k: v for k, v in getattr(info, "calculated", {}).items() if k.endswith(".factor")}
        if scaled:  # a record scaled to the table's limits: the result is of the scaled record
            meta["record_factor"] = scaled
        self.path.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
        self.final = final


class MemoryRecorder(Observer):
    """Keep the recorded ticks in memory (tests, short runs, the API).

    Parameters
    ----------
    columns : list of str, optional
        Subset of ``component.variable`` names to keep.
    every : int, optional
        Record every n-th tick, whatever the master's ``record_every`` (e.g. the Table-1 scoring
        rate of a run whose CSV is thinned).
    """

    def __init__(self, columns=None, every=None):
        self.want = columns
        self.every = every

    def start(self, columns, t0):
        self.all_columns = list(columns)
        self.idx = _indices(self.want, columns)
        self.columns = [columns[i] for i in self.idx]
        self._t, self._rows, self._kept = [], [], []

    def record(self, t, values):
        self._t.append(t)
        self._rows.append([values[i] for i in self.idx])

    def record_block(self, times, block):
        self._blocks()
        self._kept.append((times.copy(), block[:, self.idx]))  # fancy indexing copies

    def _blocks(self):
        """The rows recorded one by one so far, as a block after the earlier ones."""
        if self._t:
            self._kept.append((np.asarray(self._t, float), np.asarray(self._rows, float).reshape(len(self._t), len(self.idx))))
            self._t, self._rows = [], []

    def finish(self, info):
        self.info = info
        self._blocks()
        self.time = np.concatenate([t for t, _ in self._kept]) if self._kept else np.zeros(0)
        self.data = (np.concatenate([b for _, b in self._kept]) if self._kept else np.zeros((0, len(self.idx))))

    def __getitem__(self, name):
        return self.data[:, self.columns.index(name)]


class SpoolRecorder(Observer):
    """Keep chosen columns of every ``every``-th tick on disk, not in memory (an anonymous temporary
    file, gone when the recorder is), and give them back as arrays when the run is over: what a long
    run is scored on while its memory stays flat.

    Parameters
    ----------
    columns : list of str
        ``component.variable`` names to keep.
    every : int, optional
        Record every n-th tick, whatever the master's ``record_every``.
    buffer_rows : int
        Rows collected before each write.
    """

    def __init__(self, columns, every=None, buffer_rows=4096):
        self.want = list(columns)
        self.every = every
        self.buffer_rows = buffer_rows

    def start(self, columns, t0):
        import tempfile
        self.idx = _indices(self.want, columns)
        self.columns = [columns[i] for i in self.idx]
        self._f = tempfile.TemporaryFile()
        self._rows = []

    def record(self, t, values):
        self._rows.append((t, *[values[i] for i in self.idx]))
        if len(self._rows) == self.buffer_rows:
            self._flush()

    def record_block(self, times, block):
        self._flush()
        np.column_stack((times, block[:, self.idx])).tofile(self._f)

    def _flush(self):
        if self._rows:
            np.asarray(self._rows, float).tofile(self._f)
            self._rows = []

    def finish(self, info):
        self._flush()
        self.info = info
        self._f.seek(0)
        data = np.fromfile(self._f, dtype=float).reshape(-1, len(self.idx) + 1)
        self._f.close()
        self.time, self.data = data[:, 0], data[:, 1:]

    def __getitem__(self, name):
        return self.data[:, self.columns.index(name)]
