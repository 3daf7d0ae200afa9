"""Drive files: the reference a table's controller is given, when it is not the record itself.

A lab reproduces a record by iterating the drive offline (``shakefmu iterate``): the controller is
fed a corrected reference, and the table's motion is scored against the target, the record's own
reference. A drive file holds both, on the reference's uniform grid from t = 0, as CSV (numpy
reads it; so does every other tool):

- uniaxial: ``time, a_ref, v_ref, d_ref, a_target`` [s, m/s2, m/s, m, m/s2];
- 6-DOF: ``time``, then ``a_ref_<dof>``, ``v_ref_<dof>``, ``d_ref_<dof>`` and ``a_target_<dof>`` for
  the six DOFs x, y, z, rx, ry, rz (translations in m, m/s, m/s2; rotations in rad, rad/s, rad/s2).

The first line is a comment with what made the drive (JSON). GroundMotion and SixDofMotion play
one through their ``drive`` parameter; ``shakefmu run --drive FILE`` scores the run against its
target.
"""
from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path

import numpy as np

from ..errors import ConfigurationError
from ..models.sixdof import DOFS
from .reference import Reference

#: the DOF keys of a drive: the 6-DOF table's, and the uniaxial table's one unnamed DOF
SIXDOF = tuple(DOFS)
UNIAXIAL = ("",)


def _columns(dofs):
    sfx = [f"_{d}" if d else "" for d in dofs]
    return (["time"] + [f"a_ref{s}" for s in sfx] + [f"v_ref{s}" for s in sfx] + [f"d_ref{s}" for s in sfx]
            + [f"a_target{s}" for s in sfx])


@dataclass
class Drive:
    """A drive and its target, per DOF, on a uniform grid from t = 0.

    Attributes
    ----------
    fs : float
        Sample rate [Hz].
    acc, vel, disp : numpy.ndarray
        The drive, shape (n, k) for k DOFs [m/s2, m/s, m; rad for rotations].
    target : numpy.ndarray
        The acceleration the table should reproduce, shape (n, k).
    dofs : tuple of str
        ``("",)`` for the uniaxial table, :data:`SIXDOF` for the 6-DOF one.
    meta : dict
        What made it (system, record, iteration, gain, ...), kept in the file's first line.
    """

    fs: float
    acc: np.ndarray
    vel: np.ndarray
    disp: np.ndarray
    target: np.ndarray
    dofs: tuple = UNIAXIAL
    meta: dict = field(default_factory=dict)

    @property
    def time(self):
        return np.arange(self.acc.shape[0]) / self.fs

    def references(self):
        """One :class:`~shakefmu.signals.reference.Reference` per DOF (None for a DOF at rest)."""
        out = []
        for k in range(len(self.dofs)):
            a, v, d = self.acc[:, k], self.vel[:, k], self.disp[:, k]
            out.append(Reference(fs=self.fs, acc=a.copy(), vel=v.copy(), disp=d.copy())
                       if np.any(a) or np.any(v) or np.any(d) else None)
        return out


def write_drive(path, drive):
    """Write ``drive`` to ``path`` (CSV, every value exact: 17 significant digits), atomically.

    Parameters
    ----------
    path : str or Path
        The file.
    drive : Drive
        What to write.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    cols = _columns(drive.dofs)
    data = np.column_stack([drive.time, drive.acc, drive.vel, drive.disp, drive.target])
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.write("# shakefmu drive " + json.dumps(drive.meta, sort_keys=True) + "\n")
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")
    os.replace(tmp, path)
    return path


def read_drive(path, dofs=None):
    """Read a drive file, checking its columns and grid.

    Parameters
    ----------
    path : str or Path
        The file (written by :func:`write_drive`, or by hand with the same columns).
    dofs : tuple of str, optional
        The DOFs the reader needs (:data:`UNIAXIAL` or :data:`SIXDOF`); default: whichever the
        file's columns are.

    Returns
    -------
    Drive

    Raises
    ------
    ConfigurationError
        For a missing or unreadable file, missing columns, a grid that is not uniform from 0, or
        non-finite values.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"drive file not found: {str(path)!r}")
    meta = {}
    with open(path) as fh:
        first = fh.readline()
        if first.startswith("#"):
            text = first[1:].strip()
            if text.startswith("shakefmu drive"):
                try:
                    meta = json.loads(text[len("shakefmu drive"):].strip() or "{}")
                except ValueError:
                    meta = {}
            header = fh.readline()
        else:
            header = first
        names = [c.strip() for c in header.strip().split(",")]
        try:
            data = np.loadtxt(fh, delimiter=",", ndmin=2)
        except ValueError as e:
            raise ConfigurationError(f"drive file {path}: not numeric CSV after the header ({e})") from None
    if dofs is None:
        dofs = SIXDOF if "a_ref_x" in names else UNIAXIAL
    need = _columns(dofs)
    missing = [c for c in need if c not in names]
    if missing:
        raise ConfigurationError(f"drive file {path}: missing column(s) {', '.join(missing)} (a "
                                 f"{'6-DOF' if dofs == SIXDOF else 'uniaxial'} drive has {', '.join(need)})")
    if data.shape[1] != len(names) or data.shape[0] < 8:
        raise ConfigurationError(f"drive file {path}: {data.shape[0]} rows of {data.shape[1]} values under "
                                 f"{len(names)} column names (at least 8 full rows needed)")
    if not np.all(np.isfinite(data)):
        raise ConfigurationError(f"drive file {path}: non-finite values")
    col = {n: data[:, i] for i, n in enumerate(names)}
    t = col["time"]
    dt = (t[-1] - t[0]) / (t.size - 1)
    if abs(t[0]) > 1e-9 or not dt > 0 or np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        raise ConfigurationError(f"drive file {path}: the time column must be a uniform grid from 0 s")
    fs = 1.0 / dt
    if abs(fs - round(fs)) < 1e-6 * fs:
        fs = float(round(fs))
    if not math.isfinite(fs):
        raise ConfigurationError(f"drive file {path}: bad time column")
    sfx = [f"_{d}" if d else "" for d in dofs]

    def stack(kind):
        return np.column_stack([col[f"{kind}{s}"] for s in sfx])
    return Drive(fs, stack("a_ref"), stack("v_ref"), stack("d_ref"), stack("a_target"), tuple(dofs), meta)
