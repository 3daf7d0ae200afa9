"""One campaign task run in a worker: the study it names, its metrics as a row of the results
table (a failed run is a row with its cause)."""
import json
from pathlib import Path

from ..errors import ShakefmuError
from .spec import expand


#: the terms of the rotations caused by translations, (out, in) [paper units: (rad/s2)/g]
ROT_FROM_TRANS = [(i, j) for i in (3, 4, 5) for j in (0, 1, 2)]


def frf_metrics(m, prefix=""):
    """Coupling figures of an FrfMatrix: worst, median and worst rotation-from-translation term, the
    count of terms above -20 dB, the whole matrix (JSON) [dB]; measured ones also the smallest
    translational -3 dB bandwidth [Hz] and the largest diagonal deviation [dB] over 1-50 Hz."""
    import numpy as np
    c = m.coupling_max_db()
    off = [c[i][j] for i in range(6) for j in range(6) if i != j]
    out = {f"{prefix}coupling_worst_db": max(off), f"{prefix}coupling_median_db": float(np.median(off)),
           f"{prefix}coupling_rot_trans_db": max(c[i][j] for i, j in ROT_FROM_TRANS),
           f"{prefix}terms_above_m20db": int(sum(v > -20.0 for v in off)),
           f"{prefix}diagonal_dev_max_db": max(m.diagonal_deviation_db()),
           f"{prefix}coupling_db": json.dumps([[None if v is None else round(v, 2) for v in row] for row in c])}
    if not prefix:
        out["bandwidth_min_trans_hz"] = min(m.bandwidth()[:3])
    return out


def _run_sixdof(task, system, params):
    from ..studies import sixdof_earthquakes as compare6, sixdof_frf as frf
    x, y = compare6.pair_for(task.record)
    out = compare6.run_metrics(task.system, x, y, params, task.stop_time)
    opts = task.options.get("frf")
    if opts:
        m = frf.measure(task.system, duration=opts["duration"], band=tuple(opts["band"]),
                        amplitude=opts["amplitude"], rot_amplitude=opts["rot_amplitude"], segment=opts["segment"],
                        progress=False, simultaneous=True, params=params)
        lin = frf.linear_frf(system, m.f[m.f > 0], params)
        out.update(frf_metrics(m))
        out.update(frf_metrics(lin, "lin_"))
        out["wall_s"] += m.meta["wall_s"]
    return out


def _run_specimen(task, system, params):
    """The specimen study: build the system with the specimen (and the controller designed for the
    bare table, or re-identified and re-designed), then run it. The campaign's params apply to the
    plant of the identification run too (not to its controller, which is the weak loop)."""
    import tempfile
    from .. import catalogue as shipped
    from ..studies.uniaxial import run_metrics
    from ..studies.identify import identify
    from ..cosim.execution import single_storey_params
    ctrl = system.component(shipped.CTRL)
    fmu_dir = str(ctrl.path.parent.resolve())
    mass, freq, reid = (task.study[k] for k in ("specimen_mass_kg", "specimen_freq_hz", "reidentify"))
    opts = task.options["specimen"]
    payload = mass > 0
    sp_params = single_storey_params(mass, freq, opts["zeta"]) if payload else []
    extra = {"specimen_mass_kg": mass, "specimen_freq_hz": freq, "reidentified": reid}
    build = shipped.uniaxial_attc if Path(ctrl.source).stem == "ATTC" else shipped.uniaxial_dfcs
    with tempfile.TemporaryDirectory(prefix="shakefmu-specimen-") as tmp:
        if reid:
            [ident] = shipped.write_specs(tmp, fmu_dir=fmu_dir, systems={
                "identify": lambda fd: shipped.uniaxial_identify(fd, payload=payload)})
            plant = [p for p in params if p.component != shipped.CTRL]
            res = identify(ident, duration=opts["identify_duration"], params=sp_params + plant)
            model = res.model
            extra.update(ident_xa_fit_db=model.quality["xa"]["mag_rms_db"], ident_delay_ms=1e3 * model.td)
        else:
            model = shipped.identified_model("uniaxial")
        [spec] = shipped.write_specs(tmp, fmu_dir=fmu_dir, systems={
            "run": lambda fd: build(fd, payload=payload, model=model)})
        m, _ = run_metrics(spec, task.record, sp_params + params, task.stop_time)
    return {**m, **extra}


def run_task(task):
    """Run one task (in a dask worker): a row of the results table, failed or not."""
    from ..studies.uniaxial import run_metrics
    from ..cosim.ssp import read_ssd
    row = {"id": task.id, "system": Path(task.system).stem, "record": Path(task.record).stem,
           "params": json.dumps({**task.params, **task.study}, sort_keys=True), "status": "ok", "error": ""}
    try:
        system = read_ssd(task.system)
        params = expand(task.params, [c.name for c in system.components])
        if task.kind == "sixdof":
            row.update(_run_sixdof(task, system, params))
        elif "specimen" in task.options:
            row.update(_run_specimen(task, system, params))
        else:
            row.update(run_metrics(task.system, task.record, params, task.stop_time)[0])
    except ShakefmuError as e:
        row.update(status="failed", error=str(e))
    except Exception as e:  # a bug in one run must not sink the campaign: say what it was
        row.update(status="failed", error=f"{type(e).__name__}: {e}")
    return row


def headline(row):
    if "nrms_pct" in row:
        return f"NRMS {row['nrms_pct']:.2f} %"
    line = f"RMS error X {row['rms_x']:.4f} g, Ry {row['rms_ry']:.4f} rad/s2"
    if "coupling_rot_trans_db" in row:
        line += f", rotation-from-translation coupling {row['coupling_rot_trans_db']:.1f} dB"
    return line
