"""Reader for PEER NGA ``.AT2`` acceleration records.

Format: four header lines (title; event, date, station, component; units; ``NPTS=..., DT=... SEC``
optionally followed by filter corners), then acceleration values in g, free format. The reader
accepts CRLF line endings, spaces around ``=``, blank lines and a short last line; it refuses a
missing NPTS or DT, a count that does not match NPTS, non-numeric or non-finite values.
"""
from dataclasses import dataclass
import math
import os
from pathlib import Path
import re

import numpy as np

from ..errors import RecordError, not_found

G = 9.80665  # standard gravity [m/s2]

_NPTS = re.compile(r"NPTS\s*=\s*([0-9]+)", re.IGNORECASE)
_DT = re.compile(r"DT\s*=\s*([0-9]*\.?[0-9]+(?:[EeDd][-+]?[0-9]+)?)", re.IGNORECASE)


@dataclass
class Record:
    """An acceleration record.

    Attributes
    ----------
    name : file stem
    title : header line 2 (event, date, station, component)
    dt : sample interval [s]
    acc_g : acceleration [g]
    """

    name: str
    title: str
    dt: float
    acc_g: np.ndarray

    @property
    def npts(self):
        return int(self.acc_g.size)

    @property
    def duration(self):
        """npts * dt [s]."""
        return self.npts * self.dt

    @property
    def acc(self):
        """Acceleration [m/s2]."""
        return self.acc_g * G

    @property
    def pga_g(self):
        return float(np.max(np.abs(self.acc_g)))


def parse_at2(text, name="record"):
    """Parse the text of an AT2 file; ``name`` is used in messages and as the record name."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if len(lines) < 4:
        raise RecordError(f"{name}: not a PEER AT2 file (fewer than 4 header lines)")
    header = lines[3]
    m_n = _NPTS.search(header)
    m_dt = _DT.search(header)
    if m_n is None:
        raise RecordError(f"{name}: header line 4 has no NPTS (got {header.strip()!r})")
    if m_dt is None:
        raise RecordError(f"{name}: header line 4 has no DT (got {header.strip()!r})")
    npts = int(m_n.group(1))
    dt = float(m_dt.group(1).replace("D", "E").replace("d", "e"))
    if not (math.isfinite(dt) and dt > 0):
        raise RecordError(f"{name}: DT must be > 0, got {dt}")
    if npts <= 0:
        raise RecordError(f"{name}: NPTS must be > 0, got {npts}")
    values = []
    for i, line in enumerate(lines[4:], start=5):
        for tok in line.split():
            try:
                v = float(tok.replace("D", "E").replace("d", "e"))
            except ValueError:
                raise RecordError(f"{name}: line {i}: non-numeric value {tok!r}") from None
            if not math.isfinite(v):
                raise RecordError(f"{name}: line {i}: non-finite value {tok!r}")
            values.append(v)
    if not values:
        raise RecordError(f"{name}: the record has no data values")
    if len(values) != npts:
        raise RecordError(f"{name}: header says NPTS={npts} but the file holds {len(values)} values")
    return Record(name=name, title=lines[1].strip(), dt=dt, acc_g=np.asarray(values, float))


def read_at2(path):
    """Read an AT2 file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Record
    """
    path = os.fspath(path)
    name = os.path.splitext(os.path.basename(path))[0]
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise RecordError(f"cannot read record {path}: {e.strerror}") from None
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    try:
        return parse_at2(text, name=name)
    except RecordError as e:  # name the file, not just the record
        raise RecordError(f"{path}: {str(e).split(': ', 1)[-1]}") from None


def shipped_records():
    """The AT2 records shipped with shakefmu (real PEER NGA records), sorted by name."""
    return sorted((Path(__file__).resolve().parents[1] / "data" / "records").glob("*.AT2"))


def find_record(name):
    """An AT2 file: ``name`` itself if it is a file, else the shipped record of that name (with or
    without ``.AT2``).

    Raises
    ------
    RecordError
        Naming the closest shipped records, and all of them.
    """
    p = Path(os.fspath(name))
    if p.is_file():
        return p.resolve()
    shipped = {r.stem: r for r in shipped_records()}
    key = p.name[:-4] if p.name.upper().endswith(".AT2") else p.name
    if p.name == str(p) and key in shipped:
        return shipped[key]
    raise RecordError(not_found("record", os.fspath(name), list(shipped), "file"))


def station_key(record):
    """The ``event_year_RSN`` prefix of a record's file name (PEER's naming): the same for the
    components recorded at one station in one event.

    Parameters
    ----------
    record : str or Path
        An AT2 file (only its name is read).

    Returns
    -------
    str
    """
    return "_".join(Path(record).stem.split("_")[:3])


def station_mate(record):
    """The other horizontal component of ``record``'s station: the AT2 file next to it with the same
    :func:`station_key`, or None when it has none."""
    record = Path(record)
    key = station_key(record)
    mates = sorted(p for p in record.parent.glob("*.AT2")
                   if station_key(p) == key and p.resolve() != record.resolve())
    return mates[0] if mates else None

