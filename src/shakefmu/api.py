"""The Python API: run a system as ``fmpy.simulate_fmu`` runs an FMU.

>>> import shakefmu
>>> r = shakefmu.simulate("uniaxial_attc", record="elcentro_1940_RSN6_I-ELC180", stop_time=10,
...                       params={"platform.mt": 300.0}, outputs=["ground.a_ref", "platform.at_m"])
>>> float(r["time"][-1]), r.info.complete, r.dtype.names
(10.0, True, ('time', 'ground.a_ref', 'platform.at_m'))
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from .plotting import Result

if TYPE_CHECKING:
    from .cosim.master import Execution


class SimulationResult(np.ndarray, Result):
    """The recorded outputs as a numpy structured array, ``time`` first (as ``fmpy.simulate_fmu``
    returns them), with the run's :class:`~shakefmu.cosim.master.RunInfo` as ``.info`` and the .ssd
    it ran as ``.spec``."""

    def to_json(self):
        """How the run ended (``info``), the spec it ran, and every recorded column as a list."""
        from dataclasses import asdict
        return {"info": asdict(self.info) if self.info is not None else None,
                "spec": str(self.spec) if self.spec is not None else None,
                "columns": {n: self[n].tolist() for n in self.dtype.names}}

    def savefig(self, path, dpi=110):
        """As :meth:`shakefmu.plotting.Result.savefig`: every output, on a figure that is not
        pyplot's (``plot()`` without axes makes a pyplot figure, to show).

        Parameters
        ----------
        path : str or Path
            The PNG to write.
        dpi : int
            Its resolution [dots per inch].

        Returns
        -------
        Path
            ``path``.
        """
        from pathlib import Path
        from .plotting import subplots
        _, ax = subplots(figsize=(9, 4))
        self.plot(ax=ax).savefig(path, dpi=dpi)
        return Path(path)

    def __array_finalize__(self, obj):
        self.info = getattr(obj, "info", None)
        self.spec = getattr(obj, "spec", None)

    def to_csv(self, path):
        """Write the result as CSV, which ``fmpy.util.read_csv`` reads back.

        Parameters
        ----------
        path : str or Path
            The file.

        Returns
        -------
        Path
        """
        from pathlib import Path
        path = Path(path)
        names = self.dtype.names
        from .cosim.csv_writer import format_rows
        with open(path, "wb") as f:
            f.write((",".join(f'"{n}"' for n in names) + "\n").encode())
            f.write(format_rows(np.column_stack([np.asarray(self[n], float) for n in names])))
        return path

    def plot(self, columns=None, ax=None):
        """Plot ``columns`` (default: every output) against time on ``ax`` (default: a new pyplot
        figure, to show in an interactive session or a notebook).

        Parameters
        ----------
        columns : list of str, optional
            Recorded outputs, ``"component.variable"``.
        ax : matplotlib.axes.Axes, optional
            Where to draw.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn on (``fig.savefig(path)`` writes it).
        """
        if ax is None:
            import matplotlib.pyplot as plt
            _, ax = plt.subplots(figsize=(9, 4))
        for n in columns or self.dtype.names[1:]:
            ax.plot(self["time"], self[n], label=n, lw=0.9)
        ax.set_xlabel("time [s]")
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, alpha=0.3)
        return ax.figure


def simulate(system: str | os.PathLike, record: str | os.PathLike | None = None, stop_time: float | None = None,
             params: dict | None = None, outputs: list[str] | None = None, in_process: bool = False,
             progress: bool = False) -> SimulationResult:
    """Run a system and return its recorded outputs; nothing is written to the working directory.

    Parameters
    ----------
    system : str or path
        A shipped system's name (:func:`systems`) or an .ssd file.
    record : str or path, optional
        A shipped record's name (:func:`records`) or an AT2 file, played by every GroundMotion.
    stop_time : float, optional
        Simulated time [s]; default the record's length, else the system's stop time. A stop time past
        the record's end is refused (run it with the CLI's ``--allow-beyond-record``).
    params : dict, optional
        Parameter overrides, ``{"platform.mt": 300.0}``.
    outputs : list of str, optional
        ``component.variable`` names to record (default: all).
    in_process : bool
        Call shakefmu's own FMUs' adapters directly (bit-identical to the FMI run, faster).
    progress : bool
        Show a progress bar.

    Returns
    -------
    SimulationResult
    """
    from .cosim.execution import run_system
    from .cosim.ssp import as_parameters
    from .catalogue import system_spec
    spec = system_spec(system)
    overrides = as_parameters(params or {})
    res = run_system(spec, record=record, stop_time=stop_time, params=overrides, progress=progress, csv=False,
                     columns=list(outputs) if outputs else None, in_process=in_process)
    rec = res.recorder
    names = ["time"] + list(rec.columns)
    out = np.empty(rec.time.size, dtype=[(n, float) for n in names]).view(SimulationResult)
    out["time"] = rec.time
    for j, n in enumerate(rec.columns):
        out[n] = rec.data[:, j]
    out.info, out.spec = res.info, spec
    return out


def execution(system: str | os.PathLike, record: str | os.PathLike | None = None, params: dict | None = None,
              outputs: list[str] | None = None, in_process: bool = False, record_every: int = 1) -> Execution:
    """A system ready to step, as libcosim's and fmpy's execution objects are: enter it to
    instantiate and initialize its FMUs, step it, read and save its state, leave it to free them.

    >>> import shakefmu
    >>> with shakefmu.execution("uniaxial_attc", record="elcentro_1940_RSN6_I-ELC180") as ex:
    ...     ex.simulate_until(5.0)
    ...     state = ex.save_state()
    ...     ex.step(400)                      # 0.1 s in 0.25 ms ticks
    ...     at = ex.value("platform", "at_m")
    ...     ex.restore_state(state)           # back to t = 5 s

    Parameters
    ----------
    system : str or path
        A shipped system's name (:func:`systems`) or an .ssd file.
    record : str or path, optional
        A shipped record's name or an AT2 file, played as :func:`simulate` plays it.
    params : dict, optional
        Parameter overrides, ``{"platform.mt": 300.0}``.
    outputs : list of str, optional
        ``component.variable`` names its :class:`~shakefmu.cosim.observers.MemoryRecorder`
        (``ex.recorder``) keeps (default: all).
    in_process : bool
        Call shakefmu's own FMUs' adapters directly (bit-identical to the FMI run, faster).
    record_every : int
        Keep every n-th tick [1].

    Returns
    -------
    shakefmu.cosim.master.Execution
        Not yet entered.
    """
    from .catalogue import system_spec
    from .cosim.execution import record_overrides
    from .cosim.master import Execution
    from .cosim.observers import MemoryRecorder
    from .cosim.ssp import as_parameters, read_ssd
    from .fmi.build import ensure_system_built
    s = read_ssd(system_spec(system))
    ensure_system_built(s)
    overrides = as_parameters(params or {})
    if record is not None:
        overrides += record_overrides(s, record)[0]
    rec = MemoryRecorder(list(outputs) if outputs else None)
    ex = Execution(s, overrides=overrides, observers=[rec], in_process=in_process, record_every=record_every)
    ex.recorder = rec
    return ex


def systems() -> list[str]:
    """The names of the shipped systems."""
    from .catalogue import SYSTEMS
    return list(SYSTEMS)


def records() -> list[str]:
    """The names of the shipped ground-motion records (real PEER NGA records)."""
    from .signals.at2 import shipped_records
    return [p.stem for p in shipped_records()]


__all__ = ["simulate", "execution", "systems", "records", "SimulationResult"]
