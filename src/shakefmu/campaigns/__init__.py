"""``shakefmu sweep``: a campaign of co-simulations on dask.distributed.

A campaign (YAML) names systems, records and parameter variations::

    name: table1
    systems: [uniaxial_attc, uniaxial_dfcs]   # names in system_specs/, or .ssd paths (relative to the file)
    records: all                               # every shipped record, or a list of names or .AT2 paths
    stop_time: 20                              # [s]; default: each record's length (6-DOF: the system's)
    params: {platform.seed: 1}                 # the same overrides for every run
    grid: {platform.mt: [260, 400]}            # every combination of these values
    montecarlo:                                # and/or random draws, reproducible from the seed
      samples: 20
      seed: 1
      uniform: {actuator.beta: [0.56e9, 0.84e9]}
    nominal: true                              # also run the fixed params alone (the unperturbed case)

A component name may be a pattern (``act*.beta``): one value for every matching component.

Two studies add their own keys:

* ``frf`` (6-DOF systems): ``{duration: 12, band: [1, 100], amplitude: 1, rot_amplitude: 1,
  segment: 2}`` -- each task also measures the 6x6 acceleration FRF matrix, all six DOFs excited
  at once (:func:`shakefmu.studies.sixdof_frf.measure` ``simultaneous=True``), and the linear model's matrix for
  the same plant (:func:`shakefmu.studies.sixdof_frf.linear_frf`); coupling and bandwidth go into the row.
* ``specimen`` (uniaxial systems): ``{mass: [0, 250], freq: [1, 5], zeta: 0.02, reidentify:
  [false, true], identify_duration: 480}`` -- each task puts a one-storey specimen of that mass
  [kg] and fixed-base frequency [Hz] on the table (mass 0: the bare table). Without
  re-identification the controller is the one designed for the bare table; with it, the table
  carrying the specimen is identified first (:func:`shakefmu.studies.identify.identify`) and the
  controller designed anew from that model, as a lab would before a test.

A 6-DOF task plays the record as X and the other horizontal component of its station as Y (Z:
the system's vertical ratio of X), and starts every actuator at the static load pressure of the
plant it runs (:func:`shakefmu.studies.sixdof_frf.static_preload`, applied by the earthquake run and the FRF
measurement alike): a payload other than the design's starts from its own equilibrium. The designs (the ``ctrl`` parameters) stay as the system sets them.

Every (system, record, variation) is one task with a stable id. Tasks run on a dask cluster: a
LocalCluster of ``workers`` processes by default, or an existing scheduler. Each task loads its
own FMUs in its worker process and returns its metrics: Table-1 tracking
(:func:`shakefmu.studies.uniaxial.run_metrics`) for the uniaxial table, per-DOF tracking (:func:`shakefmu.studies.sixdof_earthquakes.run_metrics`)
for the 6-DOF table. Rows are appended to ``<out>/results.csv`` as tasks finish. A task that fails
becomes a row with its cause and does not stop the others. A second run of the same campaign skips
the tasks that already succeeded. ``report.json``, ``report.md`` and ``report*.png`` summarize.
"""
from .report import report
from .runner import sweep
from .spec import BASE, FRF, SIXDOF, SPECIMEN, UNIAXIAL, Campaign, Task, expand, load_campaign, read_results
from .tasks import frf_metrics, headline, run_task

__all__ = ["BASE", "FRF", "SIXDOF", "SPECIMEN", "UNIAXIAL", "Campaign", "Task", "expand", "frf_metrics", "headline",
           "load_campaign", "read_results", "report", "run_task", "sweep"]
