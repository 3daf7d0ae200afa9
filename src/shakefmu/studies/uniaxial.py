"""ATTC vs DFCS on real earthquakes, scored like Nakata 2010 Table 1 (and Figs. 5-6).

Every run is a full co-simulation of the shipped SSP systems (``uniaxial_attc`` and
``uniaxial_dfcs``, or their ``_payload`` variants) under shakefmu's master, on the same plant and
the same record; runs may go to several worker processes (each loads its own FMUs).
"""
from dataclasses import dataclass
import json
import logging
from pathlib import Path

import numpy as np
from scipy import signal

from ..errors import ConfigurationError, Interrupted, ShakefmuError
from ..metrics.tracking import band_limit, table1
from ..catalogue import CTRL, GROUND, PLATFORM, spec_name
from ..cosim.batch import map_jobs
from ..cosim.ssp import as_parameters
from ..signals.at2 import G

log = logging.getLogger(__name__)

CONTROLLERS = ("ATTC", "DFCS")
#: recorded per run: the reference, the measured table acceleration, the command and the stroke
COLUMNS = (f"{GROUND}.a_ref", f"{PLATFORM}.at_m", f"{CTRL}.u", f"{PLATFORM}.xa")


def spec_for(specs_dir, controller, payload=False):
    """The ``controller``'s system in ``specs_dir``: ``uniaxial_<controller>[_payload].ssd``, or, when
    the folder holds one ``uniaxial_<controller>*.ssd`` only (a design's output), that one."""
    d = Path(specs_dir)
    base = f"uniaxial_{controller.lower()}"
    p = d / f"{spec_name(base, payload)}.ssd"
    if p.is_file():
        return p
    found = sorted(d.glob(f"{base}*.ssd"))
    if len(found) == 1:
        log.info("%s: using %s", controller, found[0])
        return found[0]
    there = ", ".join(f.name for f in sorted(d.glob("*.ssd"))) or "no .ssd at all"
    raise ConfigurationError(f"no {controller} system in {d}: looked for {p.name}"
                             + (f" (several match {base}*.ssd)" if found else "")
                             + f"; the folder has {there}")


def run_metrics(spec, record, params=(), stop_time=None):
    """One co-simulation of a uniaxial system on ``record`` and its Table-1 tracking metrics.

    Parameters
    ----------
    spec : .ssd path; record : AT2 path; params : "comp.name=value" overrides; stop_time : [s]

    Returns
    -------
    (dict of metrics [g, g2/Hz, %, m, V, s], the run's MemoryRecorder)
    """
    from ..cosim.execution import run_system, scoring
    score, seed = scoring(spec, params)
    # shakefmu's own FMUs in-process: the same adapter code without the FMI calls, bit-identical to the
    # FMI run (tests/system/test_masters.py) and about 1.5 times faster
    res = run_system(spec, record=record, stop_time=stop_time, params=list(params), progress=False, csv=False,
                     columns=list(COLUMNS), record_every=score.every, build=False, in_process=True)
    rec = res.recorder
    t = rec.time
    m = table1(t, rec[f"{GROUND}.a_ref"], rec[f"{PLATFORM}.at_m"])
    out = {**{k: m[k] for k in ("rms_time_g", "rms_freq_g2hz", "nrms_pct", "peak_err_g")},
           "nrms_raw_pct": m["nrms_raw_pct"], "pga_ref_g": m["pga_ref_g"],
           "peak_xa_m": float(np.max(np.abs(rec[f"{PLATFORM}.xa"]))), "peak_u_V": float(np.max(np.abs(rec[f"{CTRL}.u"]))),
           "duration_s": float(t[-1] - t[0]), "wall_s": float(res.info.wall_s),
           "score_rate_hz": m["score_rate_hz"], "noise_seed": seed, "path": "in-process",
           "record_factor": res.info.calculated.get(f"{GROUND}.factor", 1.0)}
    return out, rec


def _run_one(job):
    """One co-simulation (in a worker process): returns the metrics and where the series went."""
    spec, record, controller, seed, stop_time, series_path = job
    head = {"record": Path(record).stem, "controller": controller, "seed": seed}
    try:
        m, rec = run_metrics(spec, record, as_parameters({f"{PLATFORM}.seed": int(seed)}), stop_time)
    except Interrupted:  # Ctrl-C or SIGTERM stops the batch; a failed run is one result of it
        raise
    except ShakefmuError as e:
        return {**head, "error": str(e)}
    out = {**head, **m}
    if series_path:
        np.savez_compressed(series_path, t=rec.time, a_ref=rec[f"{GROUND}.a_ref"], at_m=rec[f"{PLATFORM}.at_m"])
        out["series"] = str(series_path)
    return out


@dataclass
class Comparison:
    runs: list
    out_dir: Path

    def pairs(self):
        """{record: {controller: run}} for the first seed of each record."""
        d = {}
        for r in self.runs:
            if "error" not in r:
                d.setdefault(r["record"], {}).setdefault(r["controller"], r)
        return d

    def summary(self):
        pairs = self.pairs()
        ratios = {rec: p["ATTC"]["rms_time_g"] / p["DFCS"]["rms_time_g"]
                  for rec, p in pairs.items() if "ATTC" in p and "DFCS" in p and p["DFCS"]["rms_time_g"] > 0}
        attc_nrms = [p["ATTC"]["nrms_pct"] for p in pairs.values() if "ATTC" in p]
        s = {"records": len(pairs), "attc_better": int(sum(r < 1 for r in ratios.values())),
             "ratio_median": float(np.median(list(ratios.values()))) if ratios else None,
             "ratio_min": float(min(ratios.values())) if ratios else None,
             "ratio_max": float(max(ratios.values())) if ratios else None,
             "attc_nrms_median_pct": float(np.median(attc_nrms)) if attc_nrms else None,
             "attc_nrms_max_pct": float(max(attc_nrms)) if attc_nrms else None,
             "failed": [f"{r['record']}/{r['controller']}: {r['error']}" for r in self.runs if "error" in r]}
        # repeatability: spread of the RMS error over seeds, per record and controller
        by = {}
        for r in self.runs:
            if "error" not in r:
                by.setdefault((r["record"], r["controller"]), []).append(r["rms_time_g"])
        spread = {f"{k[0]}/{k[1]}": 100 * (max(v) - min(v)) / np.mean(v) for k, v in by.items() if len(v) > 1}
        if spread:
            s["seed_spread_pct_max"] = float(max(spread.values()))
            s["seed_spread_pct"] = spread
        return s


def compare(records, specs_dir, out_dir, payload=False, seeds=(1,), jobs=1, stop_time=None, series=True,
            controllers=CONTROLLERS, progress=True):
    """Run every record under every controller (and seed); return a :class:`Comparison`.

    Parameters
    ----------
    records : list of AT2 paths
    specs_dir : folder holding ``uniaxial_attc.ssd`` / ``uniaxial_dfcs.ssd`` (and ``_payload``)
    out_dir : where series (``.npz``), plots and JSON go
    payload : use the systems with the 250 kg, 3 Hz, 2 % specimen
    seeds : sensor-noise seeds (repeatability)
    jobs : worker processes
    stop_time : cut every run at this time [s] (default: the whole record)
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    specs = {c: spec_for(specs_dir, c, payload) for c in controllers}
    from ..cosim.ssp import read_ssd
    from ..fmi.build import ensure_system_built
    for sp in specs.values():
        ensure_system_built(read_ssd(sp))
    jobs_ = []
    for rec in records:
        for c in controllers:
            for sd in seeds:
                sp = out_dir / f"{Path(rec).stem}_{c}_s{sd}.npz" if series else None
                jobs_.append((str(specs[c]), str(rec), c, int(sd), stop_time, sp))
    runs = []
    for r in map_jobs(_run_one, jobs_, jobs, progress):
        runs.append(r)
        _log_run(r)
    return Comparison(runs, out_dir)


def _log_run(r):
    if "error" in r:
        log.error("%s / %s failed: %s", r["record"], r["controller"], r["error"])
    else:
        log.info("%s / %s: RMS error %.4f g, NRMS %.2f %%", r["record"], r["controller"], r["rms_time_g"],
                 r["nrms_pct"])


def write_json(cmp, path):
    doc = {"runs": [{k: v for k, v in r.items() if k != "series"} for r in cmp.runs], "summary": cmp.summary()}
    Path(path).write_text(json.dumps(doc, indent=1) + "\n")
    return path


def table(cmp):
    """Table 1 as text."""
    lines = [f"{'record':<40} {'RMS time [g]':>21} {'RMS freq [g2/Hz]':>21} {'NRMS [%]':>15} {'ATTC/DFCS':>9}",
             f"{'':<40} {'ATTC':>10} {'DFCS':>10} {'ATTC':>10} {'DFCS':>10} {'ATTC':>7} {'DFCS':>7}"]
    for rec, p in sorted(cmp.pairs().items()):
        a, d = p.get("ATTC"), p.get("DFCS")
        if not (a and d):
            continue
        lines.append(f"{rec:<40} {a['rms_time_g']:>10.5f} {d['rms_time_g']:>10.5f} {a['rms_freq_g2hz']:>10.3e} "
                     f"{d['rms_freq_g2hz']:>10.3e} {a['nrms_pct']:>7.2f} {d['nrms_pct']:>7.2f} "
                     f"{a['rms_time_g'] / d['rms_time_g']:>9.3f}")
    return "\n".join(lines)


def plot_records(cmp, out_dir=None):
    """Fig. 6 per record: wide and zoomed time histories and the PSDs, reference vs ATTC vs DFCS."""
    from ..plotting import psd_limits, subplots
    out_dir = Path(out_dir or cmp.out_dir)
    paths = []
    for rec, p in sorted(cmp.pairs().items()):
        if not all("series" in p.get(c, {}) for c in ("ATTC", "DFCS")):
            continue
        s = {c: np.load(p[c]["series"]) for c in ("ATTC", "DFCS")}
        t = s["ATTC"]["t"]
        ref = s["ATTC"]["a_ref"] / G
        fs = 1.0 / float(np.median(np.diff(t)))
        k = int(np.argmax(np.abs(ref)))
        zoom = (t >= t[k] - 1.0) & (t <= t[k] + 1.0)
        fig, ax = subplots(4, 1, figsize=(10, 11))
        # the controller with the larger error is drawn first, so the better one is not hidden under
        # it; the reference goes on top of both
        order = sorted((("ATTC", "tab:blue"), ("DFCS", "tab:red")), key=lambda cc: -p[cc[0]]["rms_time_g"])
        psds = []
        for c, col in order:
            m = s[c]["at_m"] / G
            ax[0].plot(s[c]["t"], m, color=col, lw=0.5, alpha=0.6, label=c)
            err = band_limit(m, fs) - band_limit(ref, fs)  # the scored band, as in the metrics
            ax[1].plot(s[c]["t"], err, color=col, lw=0.5, alpha=0.8,
                       label=f"{c}: RMS {p[c]['rms_time_g']:.4f} g, NRMS {p[c]['nrms_pct']:.2f} %")
            ax[2].plot(s[c]["t"][zoom], m[zoom], color=col, lw=1.0, label=c)
            f, P = signal.welch(m, fs=fs, nperseg=min(m.size, int(4 * fs)))
            ax[3].semilogy(f, P, color=col, lw=0.9, label=c)
            psds.append(P)
        ax[0].plot(t, ref, "k", lw=0.5, label="reference", zorder=3)
        ax[2].plot(t[zoom], ref[zoom], "k--", lw=1.0, label="reference", zorder=3)
        f, P = signal.welch(ref, fs=fs, nperseg=min(ref.size, int(4 * fs)))
        ax[3].semilogy(f, P, "k", lw=0.9, label="reference", zorder=3)
        psd_limits(ax[3], f, psds + [P])
        ax[0].set(xlabel="time [s]", ylabel="table acceleration [g]", title=f"{rec}: whole record (ATTC, DFCS)")
        ax[1].set(xlabel="time [s]", ylabel="error [g]", title="tracking error (0-50 Hz, as scored)")
        ax[2].set(xlabel="time [s]", ylabel="[g]", title="zoom: 2 s around the peak")
        ax[3].set(xlabel="frequency [Hz]", ylabel="PSD [g2/Hz]", title="power spectral density")
        for a in ax:
            a.legend(fontsize=8, loc="upper right")
            a.grid(alpha=0.3)
        fig.tight_layout()
        path = out_dir / f"{rec}.png"
        fig.savefig(path, dpi=100)
        paths.append(path)
    return paths


def plot_summary(cmp, path):
    """Table 1 as bars: time-domain RMS error per record, ATTC vs DFCS."""
    from ..plotting import subplots
    pairs = {r: p for r, p in sorted(cmp.pairs().items()) if "ATTC" in p and "DFCS" in p}
    if not pairs:
        return None
    x = np.arange(len(pairs))
    fig, ax = subplots(figsize=(max(6, 0.6 * len(pairs) + 2), 4.5))
    ax.bar(x - 0.2, [p["ATTC"]["rms_time_g"] for p in pairs.values()], 0.4, label="ATTC")
    ax.bar(x + 0.2, [p["DFCS"]["rms_time_g"] for p in pairs.values()], 0.4, label="DFCS")
    ax.set_xticks(x)
    ax.set_xticklabels(list(pairs), rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("time-domain RMS error [g]")
    s = cmp.summary()
    ax.set_title(f"ATTC better on {s['attc_better']}/{s['records']} records; median ATTC/DFCS {s['ratio_median']:.2f}")
    ax.legend()
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def closed_loop_frf(spec, duration=60.0, band=(0.5, 50.0), rms=0.5, seed=3, segment=4.0):
    """Measured reference-to-table acceleration FRF of a system (Fig. 5), H1 with coherence.

    The GroundMotion plays band-limited random acceleration (RMS ``rms`` [m/s2]) through the
    system's controller; returns (f [Hz], H [1], coherence [1]).
    """
    from ..cosim.execution import run_system
    params = as_parameters({f"{GROUND}.{k}": v for k, v in (("signal", 1), ("f0", band[0]), ("f1", band[1]),
                                                            ("amplitude", rms), ("length", duration), ("seed", seed))})
    res = run_system(spec, stop_time=duration + 3.0, params=params, progress=False, csv=False,
                     columns=[f"{GROUND}.a_ref", f"{PLATFORM}.at_m"], record_every=2, in_process=True)
    r = res.recorder
    fs = 1.0 / float(np.median(np.diff(r.time)))
    a, m = r[f"{GROUND}.a_ref"], r[f"{PLATFORM}.at_m"]
    nper = int(round(segment * fs))
    kw = dict(fs=fs, nperseg=nper, noverlap=nper // 2)
    f, Paa = signal.welch(a, **kw)
    _, Pam = signal.csd(a, m, **kw)
    _, coh = signal.coherence(a, m, **kw)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Pam / Paa
    return f, H, coh


def plot_closed_loop(path, panels, f_max=60.0):
    """Fig. 5: magnitude and phase of measured and theoretical closed-loop acceleration FRFs.

    ``panels``: {controller: [(label, f, H, style), ...]}, one column each.
    """
    from ..plotting import subplots
    fig, ax = subplots(2, len(panels), figsize=(6 * len(panels), 7), sharex=True, squeeze=False)
    for j, (name, curves) in enumerate(panels.items()):
        for label, f, H, style in curves:
            sel = (f > 0) & (f <= f_max) & np.isfinite(H)
            ax[0, j].semilogx(f[sel], 20 * np.log10(np.abs(H[sel])), style, label=label, ms=2, lw=1)
            ax[1, j].semilogx(f[sel], np.degrees(np.angle(H[sel])), style, ms=2, lw=1)
        ax[0, j].set(ylabel="|at / a_ref| [dB]", title=f"{name}: reference to table acceleration", ylim=(-6, 6))
        ax[1, j].set(ylabel="phase [deg]", xlabel="frequency [Hz]", ylim=(-60, 60))
        ax[0, j].legend(fontsize=8)
        for a in ax[:, j]:
            a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def default_records():
    """Every record shipped with shakefmu."""
    from ..signals.at2 import shipped_records
    recs = shipped_records()
    if not recs:
        raise ConfigurationError("no records shipped with this installation (shakefmu/data/records)")
    return recs



def _coeffs(par, name):
    n = int(par[f"n_{name}"])
    return [float(par[f"{name}[{i + 1}]"]) for i in range(n)]


def controller_of(system):
    """(kind, sampled controller, preview [s]) rebuilt from a uniaxial system's parameters."""
    from ..control.attc import ATTC
    from ..control.dfcs import DFCS
    from ..control.valve import delta_p_compensation
    from ..fmi.build import adapter_class
    c = system.component(CTRL)
    dt = system.step * c.decimation
    pre = float(system.parameter_values(GROUND).get("preview", 0.0))
    kind = Path(c.source).stem
    if kind not in ("ATTC", "DFCS"):
        raise ConfigurationError(f"{system.path}: controller {kind} is not ATTC or DFCS")
    # what the system does not set, the FMU runs at its own default
    par = {**{v.name: v.start for v in adapter_class(kind).VARIABLES if v.causality == "parameter"},
           **system.parameter_values(CTRL)}
    dp = delta_p_compensation(par["dp_comp"], par["Ps"], par["Pr"], dt, par["dp_lead"], par["valve_tau"],
                              par["valve_f"], par["valve_zeta"])
    if kind == "ATTC":
        ctl = ATTC(dt, _coeffs(par, "at_num"), _coeffs(par, "at_den"), _coeffs(par, "xa_num"), _coeffs(par, "xa_den"),
                   int(par["lf_order"]), par["f_lf"], par["tau"], par["kp"], par["kd"], par["fd"],
                   par["q_kf"], par["r_kf"], par["u_max"], dp)
    else:
        ctl = DFCS(dt, par["kp"], par["ki"], par["kd"], par["fd"],
                   [float(par[f"num[{i + 1}]"]) for i in range(int(par["n_num"]))],
                   [float(par[f"den[{i + 1}]"]) for i in range(int(par["n_den"]))], par["u_max"], dp)
    return kind, ctl, pre


def theory_frf(system, f):
    """Closed-loop acceleration FRF of a uniaxial system from its parameters (eq. 21 for ATTC), with the
    analytic plant of its actuator and platform parameters (Nakata eqs. 12-13; bare table only)."""
    from ..design.attc import closed_loop_at, closed_loop_at_dfcs
    from .identify import plant_polynomials
    kind, ctl, pre = controller_of(system)
    polys = plant_polynomials(system)
    if polys is None:
        raise ConfigurationError(f"{system.path}: no analytic plant for a table carrying a specimen")
    px, pa = polys
    fn = closed_loop_at if kind == "ATTC" else closed_loop_at_dfcs
    f = np.asarray(f, float)
    out = np.full(f.shape, np.nan, complex)
    pos = f > 0  # the plant integrates: no response at DC
    out[pos] = fn(ctl, pre, px, pa, f[pos])
    return out
