"""Command-line interface: ``shakefmu build | validate | run | demo | identify | design | compare | frf | compare-6dof | specs``."""
import argparse
import json
import logging
import os
import sys
from pathlib import Path

from .version import __version__
from .catalogue import CTRL, repo_dir
from .errors import ConfigurationError, Interrupted, ShakefmuError, SimulationError

log = logging.getLogger("shakefmu")


def cmd_build(args):
    from .fmi.build import build_all
    root = repo_dir() or Path.cwd()
    out = Path(args.out) if args.out else root / "fmus"
    for p in build_all(out, args.fmu or None):
        print(p)
    if args.ssp:
        from .catalogue import SYSTEMS, system_spec
        from .cosim.ssp import pack_ssp, read_ssd
        from .fmi.build import ensure_system_built
        # in a checkout its system_specs/; from an installed package the shipped systems' specs in
        # the user cache (written on demand), so an install packs the same archives
        specs = (sorted((root / "system_specs").glob("*.ssd")) if repo_dir() else
                 [system_spec(n) for n in SYSTEMS])
        dest = Path(args.ssp_dir) if args.ssp_dir else root / "build" / "ssp"
        for spec in specs:
            ensure_system_built(read_ssd(spec))  # the FMUs the spec names (its own fmus/ folder)
            print(pack_ssp(spec, dest))
    return 0


def cmd_validate(args):
    from .cosim.ssp import read_ssd
    from .fmi.build import validate_fmu
    root = repo_dir() or Path.cwd()
    fmus = [Path(p) for p in args.paths if p.endswith(".fmu")] or sorted((root / "fmus").glob("*.fmu"))
    specs = [Path(p) for p in args.paths if p.endswith(".ssd")] or sorted((root / "system_specs").glob("*.ssd"))
    problems = 0
    for f in fmus:
        ps = validate_fmu(f)
        problems += len(ps)
        print(f"{f}: {'ok' if not ps else f'{len(ps)} problem(s)'}")
        for p in ps:
            print(f"  {p}")
    for s in specs:
        try:
            read_ssd(s)
            print(f"{s}: ok")
        except ShakefmuError as e:
            problems += 1
            print(f"{s}: {e}")
    if not fmus and not specs:
        print("nothing to validate (no FMUs built yet? run 'shakefmu build')")
    return min(problems, 125)


def _targets(score, d):
    """The reference each scored column pair is measured against: the recorded reference, or with a
    drive ``d`` (:class:`~shakefmu.signals.drive.Drive`) the target it holds (the reference played
    is the drive)."""
    import numpy as np
    refs = score.columns[0::2]
    if d is None:
        return {c: score[c] for c in refs}
    return {c: np.interp(score.time, d.time, d.target[:, k], right=0.0) for k, c in enumerate(refs)}


def _report(res, score=None, seed=None, plot=None, in_process=None, drive=None):
    """Print metrics for a run whose system has a GroundMotion and a platform (scored on ``score``,
    the recorder :func:`shakefmu.cosim.execution.scoring` gave); write the plot. ``in_process``: say
    which path the run took (None: say nothing); ``drive``: the drive file played (scored against its
    target)."""
    import numpy as np
    from fmpy.util import read_csv
    from .metrics.tracking import table1
    data = read_csv(res.csv)
    names = data.dtype.names
    # a first run's one-off kernel compile is said apart, not passed off as the model's speed
    comp = res.info.compile_s
    wall = res.info.wall_s - comp
    path = "" if in_process is None else f", {res.info.path or ('in-process' if in_process else 'through FMI')}"
    print(f"results: {res.csv} ({data.size} rows, {wall:.1f} s wall, real-time factor "
          f"{res.info.t_end / max(wall, 1e-9):.2f}{path}"
          + (f"; and {comp:.1f} s compiling the kernels, once" if comp else "") + ")")
    for k, v in res.info.calculated.items():
        if k.endswith(".factor") and abs(v - 1.0) > 1e-12:
            print(f"reference: {k.split('.')[0]} scaled the record by {v:.3g} to stay within the table's limits")
    if score is None:
        if plot:
            log.warning("--plot: %s has no reference source and platform to compare, so no plot", res.system.name)
        return None
    target = _targets(score, res.drive)
    against = "the drive's target" if drive else "reference"
    if len(score.columns) > 2:
        return _report_sixdof(res, score, seed, plot, target, against)
    ref, meas = score.columns
    m = table1(score.time, target[ref], score[meas])
    m["noise_seed"] = seed
    t = score.time
    lim = {}
    for key, col in (("peak_xa_m", ".xa"), ("peak_va_m_s", ".va"), ("peak_Fa_N", ".Fa")):
        c = next((n for n in names if n.endswith(col)), None)
        if c:
            lim[key] = float(np.max(np.abs(data[c])))
    m.update(lim)
    print(f"tracking (measured vs {against} table acceleration, at {m['score_rate_hz']:g} Hz, noise seed {seed}):")
    # three significant digits: a quiet stretch of a record scores in the 1e-4 g range
    print(f"  time-domain RMS error   {m['rms_time_g']:.3g} g")
    print(f"  frequency-domain RMS    {m['rms_freq_g2hz']:.3e} g^2/Hz")
    print(f"  NRMS                    {m['nrms_pct']:.3g} %")
    print(f"  peak error              {m['peak_err_g']:.3g} g  (reference PGA {m['pga_ref_g']:.3g} g)")
    for k, v in lim.items():
        print(f"  {k:<23} {v:.4g}")
    if plot:
        from .plotting import plot_tracking
        ctrl = next((c.path.stem for c in res.system.components if c.name == CTRL), "")
        on = f" on {Path(res.record).stem}" if res.record else ""
        on = on or (f" on the drive {Path(drive).name}" if drive else "")
        plot_tracking(plot, t, target[ref], score[meas],
                      title=f"{res.system.name} ({ctrl}){on}: {against} vs measured table acceleration")
        print(f"plot: {plot}")
    return m


def _report_sixdof(res, score, seed, plot=None, target=None, against="reference"):
    """The 6-DOF run's tracking per DOF (translations in g, rotations in rad/s2: their reference is
    zero, so the error is the parasitic rotation), as compare-6dof scores it, against ``target``
    (reference column -> what it is scored against); the plot."""
    from .models.sixdof import DOFS
    from .metrics.tracking import sixdof_tracking
    t, cols = score.time, score.columns
    target = target or {c: score[c] for c in cols[0::2]}
    r = sixdof_tracking(t, [target[c] for c in cols[0::2]], [score[c] for c in cols[1::2]], DOFS)
    m = {"noise_seed": seed, **r}
    print(f"tracking (measured vs {against} control-point acceleration, noise seed {seed}):")
    print(f"  {'DOF':<4} {'RMS error':>12} {'NRMS':>8}   (reference peak)")
    for k, d in enumerate(DOFS):
        unit = "g" if k < 3 else "rad/s2"
        nrms = r[f"nrms_{d}_pct"]
        nrms = f"{nrms:7.2f} %" if nrms is not None else f"{'-':>9}"
        print(f"  {d.upper() if k < 3 else 'R' + d[1]:<4} {r[f'rms_{d}']:9.5f} {unit:<6}{nrms}   "
              f"({r[f'peak_ref_{d}']:.4g} {unit})")
    if plot:
        from .plotting import plot_tracking_6dof
        ctrl = next((c.path.stem for c in res.system.components if c.name == CTRL), "")
        on = f" on {Path(res.record).stem}" if res.record else ""
        plot_tracking_6dof(plot, t, [target[c] for c in cols[0::2]], [score[c] for c in cols[1::2]],
                           title=f"{res.system.name} ({ctrl}){on}: {against} vs measured, per DOF")
        print(f"plot: {plot}")
    return m


def _plant_params(args):
    """The overrides ``--specimen`` and ``--param`` give (the specimen first, so a --param wins)."""
    from .cosim.execution import specimen_params
    return (specimen_params(args.specimen) if args.specimen else []) + (args.param or [])


def cmd_records(args):
    """The shipped records: one name per line, then their details."""
    from .signals.at2 import read_at2, shipped_records
    recs = shipped_records()
    for r in recs:
        print(r.stem)
    if args.details:
        print()
        print(f"{'record':<36} {'duration [s]':>12} {'dt [s]':>8} {'PGA [g]':>8}")
        for r in recs:
            rec = read_at2(r)
            print(f"{r.stem:<36} {rec.duration:12.2f} {rec.dt:8.4f} {rec.pga_g:8.3f}")
        print(f"\nfiles: {recs[0].parent if recs else '-'} (real PEER NGA records; SOURCES.md there)")
    return 0


def cmd_systems(args):
    """The shipped systems: one name per line, then where each spec is and what it runs."""
    from .cosim.ssp import read_ssd
    from .catalogue import SYSTEMS, system_spec
    for name in SYSTEMS:
        print(name)
    if args.details:
        print()
        for name in SYSTEMS:
            ssd = system_spec(name)
            s = read_ssd(ssd)
            counts = {}
            for c in s.components:
                counts[c.path.stem] = counts.get(c.path.stem, 0) + 1
            models = ", ".join(m if n == 1 else f"{n} x {m}" for m, n in counts.items())
            print(f"{name}: {models}\n    {ssd}")
    return 0


def cmd_run(args):
    from .cosim.execution import run_system, scoring
    from .catalogue import system_spec
    args.spec = system_spec(args.spec)
    if args.every < 1:
        raise ConfigurationError(f"--every must be >= 1, got {args.every}")
    params = _plant_params(args)
    score, seed = scoring(args.spec, params, spool=True)
    res = run_system(args.spec, record=args.record, stop_time=args.stop_time, out=args.out,
                     params=params, progress=not args.quiet, columns=args.columns,
                     record_every=args.every, observers=[score] if score else [],
                     allow_beyond_record=args.allow_beyond_record, in_process=args.in_process, drive=args.drive)
    m = _report(res, score, seed, plot=args.plot, in_process=args.in_process, drive=args.drive)
    if args.json and m is not None:
        Path(args.json).write_text(json.dumps(m, indent=2) + "\n")
    return 0


def cmd_demo(args):
    from .studies import uniaxial as cmp_
    from .fmi.build import build_all
    from .catalogue import DEFAULT_RECORD, write_specs
    out = Path(args.out)
    print(f"building FMUs into {out / 'fmus'}")
    build_all(out / "fmus")
    specs = write_specs(out / "system_specs", fmu_dir="../fmus", names=["uniaxial_attc", "uniaxial_dfcs"])[0].parent
    from .signals.at2 import find_record
    rec = find_record(args.record or DEFAULT_RECORD)
    print(f"running {rec.name} for {args.stop_time} s on the uniaxial table under ATTC and under DFCS")
    c = cmp_.compare([rec], specs, out, stop_time=args.stop_time, progress=not args.quiet)
    factors = sorted({round(r["record_factor"], 4) for r in c.runs if "record_factor" in r})
    if factors and factors != [1.0]:
        print(f"the record is scaled by {', '.join(f'{f:.3g}' for f in factors)} to stay within the table's limits")
    print(cmp_.table(c))
    s = c.summary()
    if s["failed"]:
        for f in s["failed"]:
            log.error("%s", f)
        return 3
    pngs = cmp_.plot_records(c)
    cmp_.write_json(c, out / "metrics.json")
    print(f"ATTC/DFCS time-domain RMS error: {s['ratio_median']:.3f}")
    print(f"metrics: {out / 'metrics.json'}\nplot: {pngs[0] if pngs else '-'}")
    return 0


def _delay(text, dt):
    """identify --delay: "hold" (kept as such for a system, whose control period the run knows; half of
    ``dt`` [s] for data), "fit" (None), or a value [s]."""
    if text == "fit":
        return None
    if text == "hold":
        return "hold" if dt is None else 0.5 * dt
    try:
        return float(text)
    except ValueError:
        raise ConfigurationError(f"--delay {text!r}: expected 'hold', 'fit' or a delay in seconds") from None


def cmd_identify(args):
    from .cosim.ssp import read_ssd
    from .studies.identify import analytic_frfs, identify, identify_data, plot_identification, read_data, write_data
    from .catalogue import IDENTIFIED_DIR, system_spec
    if args.save and repo_dir() is None:  # refused before the run: an install's models are not to rewrite
        raise ConfigurationError(f"identify --save updates the shipped models of a source checkout; this shakefmu "
                                 f"is an installed package ({IDENTIFIED_DIR.parent.parent}). Leave out --save: the "
                                 f"model goes to {args.out}/, and 'shakefmu design {args.out}/<name>.json' designs "
                                 f"for it")
    params = _plant_params(args)
    _delay(args.delay or "fit", None)  # a bad --delay is refused before any data is read or run
    if args.data:
        if args.spec or params:
            raise ConfigurationError("identify --data takes no SPEC, --param or --specimen: the data are the table")
        if args.compensate is not None:
            raise ConfigurationError("identify --data takes no --compensate: the data's loop compensated or did not; "
                                     "if it did, give the command before the compensation as the u column")
        try:
            columns = dict(kv.split("=", 1) for kv in args.columns.split(","))
        except ValueError:
            raise ConfigurationError(f"--columns {args.columns!r}: expected u=NAME,xa=NAME,at=NAME") from None
        u, xa, at, fs = read_data(args.data, columns)
        delay = _delay(args.delay or "fit", 1.0 / fs)
        res = identify_data(u, xa, at, fs, rest=args.rest, band=tuple(args.band), n_storeys=args.storeys,
                            noise_xa=args.noise_xa, noise_at=args.noise_at, shared=not args.free_fit,
                            segment=args.segment, delay=delay,
                            meta={"system": Path(args.data).stem, "data": str(args.data), "columns": columns})
        print(f"{args.data}: {u.size} samples at {fs:g} Hz ({u.size / fs:.1f} s)")
    else:
        if not args.spec:
            raise ConfigurationError("identify: give a system SPEC (.ssd or a shipped system's name) or --data FILE.csv")
        args.spec = system_spec(args.spec)
        res = identify(args.spec, duration=args.duration, amplitude=args.amplitude, band=tuple(args.band),
                       kp=args.kp, seed=args.seed, rest=args.rest, progress=not args.quiet, params=params,
                       shared=not args.free_fit, segment=args.segment,
                       compensate={None: "led", "none": None}.get(args.compensate, args.compensate),
                       delay=_delay(args.delay or "hold", None))
    m = res.model
    name = m.meta["system"].replace("_identify", "") or "model"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    m.save(path)
    png = plot_identification(out / f"{name}_identification.png", res,
                              analytic_frfs(read_ssd(args.spec)) if args.spec else None)
    if args.save_data:
        print(f"data: {write_data(args.save_data, res)}")
    q = m.quality
    print(f"identified {m.meta['system']}: {q['bins']} bins in {q['band_hz'][0]:.2f}-{q['band_hz'][1]:.2f} Hz")
    nx, nd = len(m.xa_num) - 1, len(m.xa_den) - 1
    for k, lab in (("xa", f"u -> xa ({nx}/{nd})"), ("at", f"u -> at ({nx + 1}/{nd - 1})")):
        print(f"  {lab:<14} fit error {q[k]['mag_rms_db']:.3f} dB RMS ({q[k]['mag_max_db']:.2f} max), "
              f"{q[k]['phase_rms_deg']:.2f} deg RMS ({q[k]['phase_max_deg']:.2f} max)")
    for note in q.get("notes", []):
        print(f"  note: {note}")
    print(f"  loop delay {1e3 * m.td:.3f} ms; sensor noise xa {m.noise_xa:.3g} m, at {m.noise_at:.3g} m/s2")
    print(f"model: {path}\nplot: {png}")
    if args.save:
        IDENTIFIED_DIR.mkdir(parents=True, exist_ok=True)
        spec = Path(m.meta.get("spec", "")).resolve()
        if spec.is_relative_to(repo_dir()):  # a shipped model names its spec as the checkout has it
            m.meta["spec"] = spec.relative_to(repo_dir()).as_posix()
        m.save(IDENTIFIED_DIR / f"{name}.json")
        print(f"shipped model updated: {IDENTIFIED_DIR / (name + '.json')} (run 'shakefmu specs' next)")
    return 0


def _design_plant(model, plant_spec):
    """(plant, where it came from) for the specs a design writes: ``--plant SPEC``, else the plant the
    identification ran (recorded in the model), else the identification spec the model names."""
    from .cosim.ssp import read_ssd
    from .studies.identify import plant_parameters
    if plant_spec:
        from .catalogue import system_spec
        plant_spec = system_spec(plant_spec)
        return plant_parameters(read_ssd(plant_spec)), f"from {plant_spec} (--plant)"
    if model.meta.get("plant") is not None:
        extra = " with " + " ".join(model.meta["params"]) if model.meta.get("params") else ""
        return model.meta["plant"], f"the identified one ({model.meta.get('spec', '?')}{extra})"
    spec = model.meta.get("spec")
    if spec and Path(spec).is_file():
        return plant_parameters(read_ssd(spec)), f"from the identification spec {spec}"
    raise ConfigurationError(f"the model names no plant (identification spec {spec!r} not found): pass "
                             "--plant SPEC, a system spec with the table the model was identified on")


def _plant_difference(plant, payload):
    """What in ``plant`` differs from the shipped table, as one line."""
    from . import catalogue as systems
    shipped = systems._uniaxial("shipped", "DFCS", "../fmus", payload, "")
    base = {(q.component, q.name): q.value for q in shipped.parameters}
    diff = []
    for model, values in sorted(plant.items()):
        comp = systems.PLANT_COMPONENTS.get(model, model)
        for k, v in sorted(values.items()):
            old = base.get((comp, k))
            if old is None or (old != v and not (isinstance(v, float) and isinstance(old, float)
                                                 and abs(v - old) <= 1e-12 * abs(old))):
                diff.append(f"{comp}.{k}={v:g}" if isinstance(v, float) else f"{comp}.{k}={v}")
    return ("differs from the shipped table in " + ", ".join(diff)) if diff else "the shipped table"


def cmd_design(args):
    from .design.attc import design_attc
    from .design.dfcs import design_dfcs
    from .design.fit import PlantModel
    from . import catalogue as systems
    m = PlantModel.load(args.model)
    payload = bool(m.meta.get("specimen_storeys"))
    plant, source = _design_plant(m, args.plant)
    print(f"plant: {source}; {_plant_difference(plant, payload)}")
    a = design_attc(m, dt=systems.STEP * systems.CONTROL_DECIMATION, f_lf=args.f_lf, f_fb=args.f_fb)
    d = design_dfcs(m.tfs()[0], td=m.td, gm_db=args.gm_dfcs)
    print(f"ATTC: G_lf Bessel order {a.lf_order} at {a.f_lf:g} Hz, tau {1e3 * a.tau:.3f} ms, kp {a.kp:.2f} V/m, "
          f"kd {a.kd:g}, Kalman q {a.q_kf:.3g} V2 / r {a.r_kf:.3g} m2 (noise gain {a.noise_gain:.3f}); loop "
          f"{a.gm_db:.1f} dB / {a.pm_deg:.1f} deg at {a.f_c:.2f} Hz; preview {1e3 * a.preview:.3f} ms")
    peak = (f" (and above 0 dB again at {d.peak[0]:.1f} Hz, the oil-column peak, {d.peak[1]:.0f} deg: phase-"
            f"stabilized, the closed loop is stable)") if d.peak else ""
    print(f"DFCS: kp {d.kp:.1f} V/m, ki {d.ki:.1f} V/(m.s); loop {d.gm_db:.1f} dB / {d.pm_deg:.1f} deg at "
          f"{d.f_c:.2f} Hz{peak}; preview {1e3 * d.preview:.3f} ms")
    root = repo_dir() or Path.cwd()
    out = Path(args.out) if args.out else root / "system_specs"
    table = {systems.spec_name("uniaxial_attc", payload):
             lambda fd: systems.uniaxial_attc(fd, payload=payload, model=m, plant=plant, design=a),
             systems.spec_name("uniaxial_dfcs", payload):
             lambda fd: systems.uniaxial_dfcs(fd, payload=payload, model=m, plant=plant, design=d)}
    for p in systems.write_specs(out, fmu_dir=args.fmu_dir, systems=table):
        print(p)
    return 0


def cmd_compare(args):
    from .studies import uniaxial as cmp_
    from .cosim.ssp import read_ssd
    root = repo_dir()
    specs = Path(args.specs) if args.specs else (root / "system_specs" if root else None)
    out = Path(args.out)
    if specs is None:
        from .fmi.build import build_all
        from .catalogue import spec_name, write_specs
        build_all(out / "fmus")
        names = [spec_name(f"uniaxial_{c}", args.payload) for c in ("attc", "dfcs")]
        specs = write_specs(out / "system_specs", fmu_dir="../fmus", names=names)[0].parent
    records = [Path(r) for r in args.records] if args.records else cmp_.default_records()
    for r in records:
        if not r.is_file():
            raise ConfigurationError(f"record file not found: {r}")
    used = [cmp_.spec_for(specs, c, args.payload) for c in cmp_.CONTROLLERS]
    print(f"comparing {' and '.join(f'{c} ({u})' for c, u in zip(cmp_.CONTROLLERS, used))} on {len(records)} "
          f"record(s), {len(args.seeds)} seed(s), {args.jobs} process(es)")
    c = cmp_.compare(records, specs, out, payload=args.payload, seeds=args.seeds, jobs=args.jobs,
                     stop_time=args.stop_time, progress=not args.quiet)
    print(cmp_.table(c))
    s = c.summary()
    if s["ratio_median"] is not None:
        print(f"ATTC better on {s['attc_better']}/{s['records']} records; ATTC/DFCS RMS error ratio median "
              f"{s['ratio_median']:.3f} (range {s['ratio_min']:.3f}-{s['ratio_max']:.3f}); ATTC NRMS median "
              f"{s['attc_nrms_median_pct']:.2f} %, max {s['attc_nrms_max_pct']:.2f} %")
    if "seed_spread_pct_max" in s:
        print(f"repeatability: RMS error spread over seeds at most {s['seed_spread_pct_max']:.2f} %")
    pngs = cmp_.plot_records(c) + [cmp_.plot_summary(c, out / "table1.png")]
    if args.frf:
        import numpy as np
        panels = {}
        for kind in ("ATTC", "DFCS"):
            spec = cmp_.spec_for(specs, kind, args.payload)
            f, H, coh = cmp_.closed_loop_frf(spec)
            panels[kind] = [("co-simulated (H1)", f, H, "-")]
            fth = np.linspace(0.2, 60, 600)
            try:
                th = cmp_.theory_frf(read_ssd(spec), fth)
                panels[kind].append(("theory (eq. 21)" if kind == "ATTC" else "theory", fth, th, "--"))
            except ShakefmuError:
                pass  # a specimen on the table: no analytic plant to evaluate the theory with
        pngs.append(cmp_.plot_closed_loop(out / "closed_loop_frf.png", panels))
    if args.json:
        cmp_.write_json(c, args.json)
        print(f"json: {args.json}")
    print(f"plots: {out}/ ({len(pngs)} PNG)")
    return 4 if s["failed"] else 0


def cmd_bench(args):
    from .bench import run_bench, table
    say = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    rep = run_bench(args.duration, args.common_duration, args.sixdof_duration, progress=say, repeat=args.repeat)
    print(table(rep))
    if args.json:
        Path(args.json).write_text(json.dumps(rep, indent=2) + "\n")
    return 0


def cmd_sweep(args):
    from .campaigns import load_campaign, sweep
    root = repo_dir() or Path.cwd()
    camp = load_campaign(args.campaign, specs_dir=root / "system_specs")
    out = Path(args.out) if args.out else Path("results") / "sweep" / camp.name
    say = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    s = sweep(camp, out, scheduler=args.scheduler, workers=args.workers, progress=say)
    print(f"{s['campaign']}: {s['tasks']} tasks, {s['skipped']} already done, {s['ran']} run, {s['failed']} failed "
          f"in {s['wall_s']:.1f} s -> {s['results']}")
    return 3 if s["failed"] else 0


def cmd_frf(args):
    from .studies import sixdof_frf as frf
    from .cosim.ssp import read_ssd
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dofs = [frf.LABELS.index(d) if d in frf.LABELS else -1 for d in args.dofs]
    if -1 in dofs:
        raise ConfigurationError(f"--dofs: each must be one of {', '.join(frf.LABELS)}, got {args.dofs}")
    from .catalogue import system_spec
    meas, lin = [], []
    for spec in [system_spec(a) for a in args.spec]:
        how = ("all at once (multiple-input H1), " if args.simultaneous else "in turn, ") + f"{args.duration:g} s" + \
            ("" if args.simultaneous else " each")
        print(f"{Path(spec).stem}: random excitation of {', '.join(args.dofs)} {how}, "
              f"{args.band[0]:g}-{args.band[1]:g} Hz, {args.amplitude:g} m/s2 / {args.rot_amplitude:g} rad/s2 RMS")
        m = frf.measure(spec, duration=args.duration, band=tuple(args.band), amplitude=args.amplitude,
                        rot_amplitude=args.rot_amplitude, dofs=dofs, seed=args.seed, segment=args.segment,
                        jobs=args.jobs, progress=not args.quiet, simultaneous=args.simultaneous,
                        params=args.param or ())
        meas.append(m)
        lin.append(frf.linear_frf(read_ssd(spec), m.f[m.f > 0], args.param or ()))
        print(frf.report(m))
    summ = frf.summary(meas) if len(meas) > 1 else None
    if summ:
        print(frf.report_summary(summ))
    if args.json:
        doc = meas[0].to_json() if len(meas) == 1 else {"frf": [m.to_json() for m in meas], "summary": summ}
        Path(args.json).write_text(json.dumps(doc) + "\n")
        print(f"json: {args.json}")
    if args.plot:
        name = "_".join(m.controller for m in meas)
        pngs = [frf.plot(out / f"frf_{name}.png", meas, linear=lin), frf.plot_matrix(out / f"coupling_{name}.png", meas)]
        print(f"plots: {', '.join(str(p) for p in pngs)}")
    return 0


def cmd_compare6(args):
    from .studies import sixdof_earthquakes as compare6
    root = repo_dir()
    specs_dir = Path(args.specs) if args.specs else (root / "system_specs" if root else None)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if specs_dir is None:
        from .fmi.build import build_all
        from .catalogue import write_specs
        build_all(out / "fmus")
        specs_dir = write_specs(out / "system_specs", fmu_dir="../fmus", names=["sixdof_adc", "sixdof_tvc"])[0].parent
    specs = {}
    for c in compare6.CONTROLLERS:
        p = specs_dir / f"sixdof_{c.lower()}.ssd"
        if not p.is_file():
            raise ConfigurationError(f"system spec {p} not found (run 'shakefmu specs' or pass --specs)")
        specs[c] = p
    if args.records:
        if len(args.records) > 2:
            raise ConfigurationError("--records takes one or two AT2 files (X and Y components)")
        for r in args.records:
            if not Path(r).is_file():
                raise ConfigurationError(f"record file not found: {r}")
        pairs = [(Path(args.records[0]), Path(args.records[1]) if len(args.records) > 1 else None)]
    else:
        pairs = compare6.shipped_pairs() if args.all else [p for p in compare6.shipped_pairs()
                                                            if p[0].name.startswith("kobe_1995")]
    print(f"6-DOF table: {len(pairs)} record pair(s) under ADC and TVC, {args.jobs} process(es)")
    runs = compare6.compare(pairs, specs, stop_time=args.stop_time, jobs=args.jobs, progress=not args.quiet)
    print(compare6.table(runs))
    s = compare6.summary(runs)
    print("ADC/TVC RMS error, median over records: " + ", ".join(
        f"{lab} {s[f'adc_over_tvc_{d}_median']:.3f}" for lab, d in zip(compare6.LABELS, compare6.DOFS)
        if s[f"adc_over_tvc_{d}_median"] is not None))
    png = compare6.plot(out / "sixdof_earthquakes.png", runs)
    if args.json:
        compare6.write_json(args.json, runs)
        print(f"json: {args.json}")
    if png:
        print(f"plot: {png}")
    for f in s["failed"]:
        log.error("%s", f)
    return 4 if s["failed"] else 0


def cmd_iterate(args):
    from .catalogue import system_spec
    from .studies import iterate as it_
    spec = system_spec(args.spec)
    out = Path(args.out)
    path = "in-process" if not args.through_fmi else "through FMI"
    kw = dict(iterations=args.iterations, gain=args.gain, in_process=not args.through_fmi, params=_plant_params(args),
              stop_time=args.stop_time)
    records = args.record or []
    if args.all:
        from .signals.at2 import shipped_records
        records = [r.stem for r in shipped_records()]
    what = (f"{len(records)} records, {args.jobs} process(es)" if len(records) > 1 else
            (records[0] if records else "its own reference"))
    print(f"drive iteration: {Path(spec).stem} on {what}, {args.iterations} iteration(s), gain {args.gain:g}, "
          f"FRF {args.frf}, {path}")
    if len(records) > 1:
        return _iterate_many(args, spec, records, out, kw)

    def said(k, nrms):
        print(f"  run {k}{' (single pass)' if k == 0 else ''}: NRMS " + ", ".join(
            f"{x:.3g} %" if x is not None else "-" for x in nrms),
              flush=True)
    it = it_.iterate(spec, records[0] if records else None, frf=args.frf, out_dir=out, progress=not args.quiet,
                     on_run=said, **kw)
    print(f"FRF inverted: {it.frf}")
    print(f"{'run':>4}  " + "  ".join(f"{'NRMS ' + (d.upper() or 'table'):>11}" for d in it.dofs) + "   gain  drive")
    for k, (n, d, g) in enumerate(zip(it.nrms_pct, it.drives, it.gains)):
        print(f"{k:>4}  " + "  ".join(f"{x:9.3f} %" if x is not None else f"{'-':>11}" for x in n)
              + (f"  {g:5.3g}" if g else "      -") + f"  {d}" + ("  (best)" if k == it.best_run else ""))
    if it.true_nrms_pct:
        print("true table acceleration (what the accelerometer does not add): NRMS "
              + " -> ".join(f"{x:.3f} %" for x in it.true_nrms_pct))
    if it.floor_pct is not None:
        print(f"accelerometer floor (its noise alone, in the scored band): {it.floor_pct:.3f} %")
    if it.random_pct:
        print("non-repeatable part of the single pass's error (two runs, noise seeds apart; no drive corrects it): "
              + ", ".join(f"{(d.upper() + ' ') if d else ''}{x:.3f} %" for d, x in zip(it.dofs, it.random_pct)
                          if x is not None))
    print(f"best after {args.iterations} iteration(s): run {it.best_run}, " + ", ".join(
        f"{(d.upper() + ' ') if d else ''}{x / f0:.3f} x the single pass" for d, x, f0 in
        zip(it.dofs, it.best_nrms_pct, it.nrms_pct[0]) if f0 and x is not None))
    js = it.save_json(args.json or out / "iteration.json")
    png = it.savefig(args.plot or out / "iteration.png")
    print(f"replay the best drive: shakefmu run {args.spec} --drive {it.drives[it.best_run]}")
    print(f"json: {js}\nplot: {png}")
    return 0


def _iterate_many(args, spec, records, out, kw):
    """``iterate`` on several records: a line each, the medians, the JSON and the plot."""
    from .studies import iterate as it_
    runs, s = it_.iterate_records(spec, records, out_dir=out, jobs=args.jobs, progress=not args.quiet,
                                  frf=args.frf, **kw)
    for r in runs:
        if "error" in r:
            continue
        line = "  ".join(" -> ".join(f"{x[j]:.3g}" for x in r["nrms_pct"]) + " %" for j in range(len(r["dofs"]))
                         if r["nrms_pct"][0][j] is not None)
        extra = f"  best: run {r['best_run']}" + (f"; accelerometer floor {r['floor_pct']:.3g} %"
                                                   if r.get("floor_pct") is not None else "")
        print(f"  {r['record']:<36} {line}{extra}")
    if s["records"]:
        dofs = [d.upper() for d in s["dofs"]]
        print(f"median over {s['records']} records, NRMS per run [%]: " + "; ".join(
            f"{d} " + " -> ".join(f"{m[j]:.3g}" for m in s["median_nrms_pct"]) for j, d in enumerate(dofs)))
        print(f"median of each record's best run (after {args.iterations} iteration(s)) [%]: " + ", ".join(
            f"{d} {x:.3g}" for d, x in zip(dofs, s["median_best_nrms_pct"])))
        print("median best / single pass: " + ", ".join(f"{d} {x:.3f}" for d, x in zip(dofs, s["median_best_ratio"])))
        if s["median_floor_pct"] is not None:
            print(f"median accelerometer floor: {s['median_floor_pct']:.3f} %")
        if s["median_random_pct"]:
            print("median non-repeatable part of the single pass's error: "
                  + ", ".join(f"{d} {x:.3f} %" for d, x in zip(dofs, s["median_random_pct"])))
        if s["median_true_nrms_pct"]:
            print("median NRMS of the true table acceleration per run: "
                  + " -> ".join(f"{x:.3g} %" for x in s["median_true_nrms_pct"]))
    js = Path(args.json or out / "iterations.json")
    js.parent.mkdir(parents=True, exist_ok=True)
    js.write_text(json.dumps({"system": Path(spec).stem, "gain": args.gain, "iterations": args.iterations,
                              "runs": runs, "summary": s}, indent=1) + "\n")
    print(f"json: {js}")
    for f in s["failed"]:
        log.error("%s", f)
    return 4 if s["failed"] else 0


def cmd_specs(args):
    from .fmi.docs import write_readmes
    from .catalogue import write_specs
    root = repo_dir() or Path.cwd()
    out = Path(args.out) if args.out else root / "system_specs"
    for p in write_specs(out) + write_readmes(root / "fmus"):
        print(p)
    return 0


def make_parser():
    p = argparse.ArgumentParser(prog="shakefmu", description="Shake tables as FMI 2.0 co-simulation FMUs")
    p.add_argument("--version", action="version", version=f"shakefmu {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log FMU messages and progress details")
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build the FMUs into fmus/")
    b.add_argument("--out", help="output folder (default: fmus/ of the checkout)")
    b.add_argument("fmu", nargs="*", help="FMU names (default: all)")
    b.add_argument("--ssp", action="store_true",
                   help="also pack every system of system_specs/ into an SSP archive (FMUs under resources/, "
                        "one parameter file per component)")
    b.add_argument("--ssp-dir", help="where the .ssp archives go (default: build/ssp/ of the checkout)")
    b.set_defaults(func=cmd_build)
    v = sub.add_parser("validate", help="validate FMUs (fmpy) and system specs (SSP XSD); exit code = problems")
    v.add_argument("paths", nargs="*", help=".fmu / .ssd files (default: fmus/*.fmu and system_specs/*.ssd)")
    v.set_defaults(func=cmd_validate)
    r = sub.add_parser("run", help="run an SSP system")
    r.add_argument("spec", help=".ssd file, or a shipped system's name (shakefmu systems)")
    r.add_argument("--record", help="AT2 record for the GroundMotion component (a 6-DOF table: X, and its station's "
                                    "other component Y): a path, or a shipped record's name (e.g. "
                                    "elcentro_1940_RSN6_I-ELC180)")
    r.add_argument("--drive", metavar="FILE.csv", help="play a drive file (from 'shakefmu iterate') instead of a "
                   "record, and score the run against the target it holds")
    r.add_argument("--stop-time", type=float, help="[s] (default: record length, else the spec's)")
    r.add_argument("--allow-beyond-record", action="store_true",
                   help="run a --stop-time past the end of the record (refused otherwise, with the run's size)")
    r.add_argument("--out", help="result CSV (default: results/<system>.csv)")
    r.add_argument("--param", action="append", metavar="COMP.NAME=VALUE", help="parameter override (repeatable)")
    r.add_argument("--specimen", metavar="MASS,FREQ,ZETA", help="the specimen by mass [kg], fixed-base frequency [Hz] and damping ratio, e.g. 400,4,0.03 "
                   "(sets specimen.m[1], k[1], c[1]; the system must have a specimen)")
    r.add_argument("--columns", nargs="+", metavar="COMP.VAR", help="record only these (default: all)")
    r.add_argument("--every", type=int, default=1, help="record every n-th step [1]")
    r.add_argument("--plot", help="write a PNG of reference vs measured acceleration")
    r.add_argument("--json", help="write the metrics as JSON")
    r.add_argument("--in-process", action="store_true",
                   help="call shakefmu's own FMUs in this process, without FMI: the same results bit for bit, "
                        "about twice as fast (a third-party FMU in the system is refused by name)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)
    d = sub.add_parser("demo", help="build, run Kobe 1995 on the uniaxial table under ATTC and DFCS, score, plot")
    d.add_argument("--out", default="shakefmu-demo", help="output folder [shakefmu-demo]")
    d.add_argument("--record", help="AT2 record (default: Kobe 1995 KJMA 000, shipped)")
    d.add_argument("--stop-time", type=float, default=30.0, help="[s] [30]")
    d.add_argument("-q", "--quiet", action="store_true")
    d.set_defaults(func=cmd_demo)
    i = sub.add_parser("identify", help="identify the table of a system (H1 + coherence, rational fit; Fig. 4)")
    i.add_argument("spec", nargs="?", help=".ssd with a DFCS controller (e.g. system_specs/uniaxial_identify.ssd)")
    i.add_argument("--data", metavar="FILE.csv", help="identify from measured data instead: a CSV with the time "
                   "first, a header row and the columns --columns names (the rate comes from the time column)")
    i.add_argument("--columns", default="u=u,xa=xa_m,at=at_m", metavar="u=NAME,xa=NAME,at=NAME",
                   help="with --data: the columns of the valve command [V], the measured actuator displacement "
                        "[m] and table acceleration [m/s2], sampled together [u=u,xa=xa_m,at=at_m]")
    i.add_argument("--rest", type=float, default=1.0, help="quiet stretch at the start, where the sensor noise is "
                   "measured [s] [1]")
    i.add_argument("--noise-xa", type=float, help="with --data: displacement noise RMS [m] (else measured in --rest)")
    i.add_argument("--noise-at", type=float, help="with --data: acceleration noise RMS [m/s2] (else measured)")
    i.add_argument("--storeys", type=int, default=0, help="with --data: specimen storeys on the table [0]")
    i.add_argument("--save-data", metavar="FILE.csv", help="also write the series identified from as a CSV that "
                   "--data reads (time, u, xa_m, at_m)")
    i.add_argument("--duration", type=float, default=480.0, help="excitation length [s] [480]; shorter costs "
                   "accuracy at a specimen's mode and below 1 Hz")
    i.add_argument("--amplitude", type=float, default=0.08, help="valve excitation RMS [V] [0.08]")
    i.add_argument("--segment", type=float, default=32.768, help="Welch segment [s] [32.768]: resolves a "
                   "lightly damped specimen mode (2 %% at 3 Hz is 0.12 Hz wide)")
    i.add_argument("--compensate", choices=("led", "measured", "none"), default=None,
                   help="the load-pressure compensation in the identifying loop, the model then of the table "
                        "it linearizes: 'led' (as ATTC compensates) [led], 'measured' (as DFCS does), 'none' "
                        "(the orifice at this level in the model)")
    i.add_argument("--delay", default=None, metavar="SECONDS|hold|fit",
                   help="the model's loop delay: 'hold' (half the control period, the command's hold) for a "
                        "system [hold], 'fit' for --data [fit], or a value [s]")
    i.add_argument("--free-fit", action="store_true", help="fit the two responses freely, not as one table's "
                   "(shared specimen zeros, a static ratio a_t/(s^2 x_a) of 1): for sensors whose calibrations "
                   "disagree")
    i.add_argument("--band", type=float, nargs=2, default=[0.1, 30.0], metavar=("F0", "F1"),
                   help="excitation and fit band [Hz] [0.1 30]")
    i.add_argument("--kp", type=float, default=50.0, help="weak stabilizing loop gain [V/m] [50]")
    i.add_argument("--seed", type=int, default=7, help="excitation seed [7]")
    i.add_argument("--out", default="results/identify", help="folder for the model JSON and plot")
    i.add_argument("--save", action="store_true", help="also update the shipped model in the package")
    i.add_argument("--specimen", metavar="MASS,FREQ,ZETA", help="the specimen by mass [kg], fixed-base frequency [Hz] and damping ratio, e.g. 400,4,0.03 "
                   "(sets specimen.m[1], k[1], c[1]; the system must have a specimen)")
    i.add_argument("--param", action="append", default=[], metavar="COMP.NAME=VALUE",
                   help="set a plant parameter (repeatable), e.g. actuator.beta=5e8; the model records the "
                        "plant, and 'shakefmu design' writes it into the specs it designs")
    i.add_argument("-q", "--quiet", action="store_true")
    i.set_defaults(func=cmd_identify)
    g = sub.add_parser("design", help="design ATTC and DFCS from an identified model; write their SSP specs")
    g.add_argument("model", help="identified model JSON (shakefmu identify)")
    g.add_argument("--out", help="folder for the .ssd/.ssv (default: system_specs/ of the checkout)")
    g.add_argument("--fmu-dir", default="../fmus", help="FMU folder as seen from the specs [../fmus]")
    g.add_argument("--f-lf", type=float, default=100.0, help="ATTC low-pass delay frequency [Hz] [100]")
    g.add_argument("--f-fb", type=float, default=1.0, help="ATTC displacement-loop crossover [Hz] [1]")
    g.add_argument("--gm-dfcs", type=float, default=6.0, help="DFCS gain margin [dB] [6]")
    g.add_argument("--plant", metavar="SPEC", help="system spec whose actuator/platform/specimen the written "
                   "specs carry (default: the plant the model was identified on)")
    g.set_defaults(func=cmd_design)
    c = sub.add_parser("compare", help="ATTC vs DFCS on earthquake records (Nakata Table 1, Figs. 5-6)")
    c.add_argument("--records", nargs="+", metavar="FILE", help="AT2 files (default: every record shipped)")
    c.add_argument("--json", help="write the runs and summary as JSON")
    c.add_argument("--out", default="results/compare", help="folder for plots and series [results/compare]")
    c.add_argument("--specs", help="folder with uniaxial_attc/dfcs(.ssd) (default: system_specs/)")
    c.add_argument("--payload", action="store_true", help="use the _payload systems (uniaxial_attc_payload.ssd, "
                   "uniaxial_dfcs_payload.ssd; shipped: the 250 kg, 3 Hz, 2 %% specimen)")
    c.add_argument("--seeds", type=int, nargs="+", default=[1], help="sensor-noise seeds (repeatability) [1]")
    c.add_argument("--jobs", type=int, default=1, help="worker processes [1]")
    c.add_argument("--stop-time", type=float, help="cut each run at this time [s]")
    c.add_argument("--no-frf", dest="frf", action="store_false", help="skip the closed-loop FRF runs (Fig. 5)")
    c.add_argument("-q", "--quiet", action="store_true")
    c.set_defaults(func=cmd_compare)
    fr = sub.add_parser("frf", help="6-DOF closed-loop acceleration FRF matrix, bandwidth and coupling (ADC paper "
                                    "Figs. 8-9)")
    fr.add_argument("spec", nargs="+", help="6-DOF .ssd file(s), e.g. system_specs/sixdof_adc.ssd "
                                           "system_specs/sixdof_tvc.ssd (the first is compared with the others)")
    fr.add_argument("--json", help="write the FRF matrix, bandwidths and coupling as JSON")
    fr.add_argument("--out", default="results/frf", help="folder for the plots [results/frf]")
    fr.add_argument("--duration", type=float, default=64.0,
                    help="excitation length per DOF [s] [64: the -20 dB couplings need it resolved]")
    fr.add_argument("--band", type=float, nargs=2, default=[1.0, 120.0], metavar=("F0", "F1"),
                    help="excitation band [Hz] [1 120]")
    fr.add_argument("--amplitude", type=float, default=1.0, help="translational excitation RMS [m/s2] [1]")
    fr.add_argument("--rot-amplitude", type=float, default=1.0, help="rotational excitation RMS [rad/s2] [1]")
    fr.add_argument("--dofs", nargs="+", default=list(("X", "Y", "Z", "Rx", "Ry", "Rz")),
                    help="DOFs to excite [X Y Z Rx Ry Rz]")
    fr.add_argument("--segment", type=float, default=2.0, help="Welch segment [s] [2]")
    fr.add_argument("--seed", type=int, default=11, help="excitation seed [11]")
    fr.add_argument("--jobs", type=int, default=2, help="worker processes [2]")
    fr.add_argument("--simultaneous", action="store_true",
                    help="excite all six DOFs at once with independent signals (one run, multiple-input H1)")
    fr.add_argument("--param", action="append", metavar="COMP.NAME=VALUE",
                    help="override a parameter in every run, e.g. platform.m_load=217.5 (the linear model "
                         "takes the same plant; the ctrl design is kept)")
    fr.add_argument("--no-plot", dest="plot", action="store_false", help="skip the PNG plots")
    fr.add_argument("-q", "--quiet", action="store_true")
    fr.set_defaults(func=cmd_frf)
    c6 = sub.add_parser("compare-6dof", help="ADC vs TVC on three-component earthquakes on the 6-DOF table: "
                                             "RMS error per DOF")
    c6.add_argument("--records", nargs="+", metavar="AT2", help="X (and Y) component (default: Kobe 1995 KJMA)")
    c6.add_argument("--all", action="store_true", help="every shipped record pair")
    c6.add_argument("--specs", help="folder with sixdof_adc/tvc.ssd (default: system_specs/)")
    c6.add_argument("--stop-time", type=float, help="cut each run at this time [s]")
    c6.add_argument("--json", help="write the runs and summary as JSON")
    c6.add_argument("--out", default="results/compare6", help="folder for the plot [results/compare6]")
    c6.add_argument("--jobs", type=int, default=1, help="worker processes [1]")
    c6.add_argument("-q", "--quiet", action="store_true")
    c6.set_defaults(func=cmd_compare6)
    it = sub.add_parser("iterate", help="iterate a system's drive on a record offline (inverse FRF, relaxation gain): "
                                       "error per iteration, the drives saved for 'run --drive'")
    it.add_argument("spec", help=".ssd file, or a shipped system's name (uniaxial or 6-DOF)")
    it.add_argument("--record", action="append", help="the record to reproduce: a path or a shipped record's name "
                                                      "(repeatable; default: what the system's reference source plays)")
    it.add_argument("--all", action="store_true", help="every shipped record (a line each, then the medians)")
    it.add_argument("--stop-time", type=float, help="the runs' stop time [s] (default: the record's length; not shorter than the reference)")
    it.add_argument("--jobs", type=int, default=1, help="worker processes for several records [1]")
    it.add_argument("--iterations", type=int, default=3, help="corrected runs after the single pass [3]")
    it.add_argument("--gain", type=float, default=0.8, help="relaxation gain, (0, 1.5] [0.8]")
    it.add_argument("--frf", default="auto", choices=("auto", "run", "linear", "measured"),
                    help="the FRF inverted: 'run' (uniaxial) each run's own H1 at the record's amplitude, the model "
                         "where it is not coherent; 'linear' the linear model; 'measured' a random test of the system; "
                         "'auto' is 'run' on the uniaxial table and 'linear' on the 6-DOF one [auto]")
    it.add_argument("--param", action="append", metavar="COMP.NAME=VALUE", help="parameter override (repeatable)")
    it.add_argument("--specimen", metavar="MASS,FREQ,ZETA", help="as for run")
    it.add_argument("--out", default="iterate", help="folder for the drives, the JSON and the plot [iterate]")
    it.add_argument("--json", help="the iteration's JSON [OUT/iteration.json]")
    it.add_argument("--plot", help="NRMS per iteration, PNG [OUT/iteration.png]")
    it.add_argument("--through-fmi", action="store_true",
                    help="run the FMUs through FMI (default: shakefmu's own in-process, bit-identical and faster)")
    it.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    it.set_defaults(func=cmd_iterate)
    bn = sub.add_parser("bench", help="co-simulation speed: shakefmu's master vs fmpy.ssp, libcosimpy and the "
                                      "no-FMI floor, on the uniaxial ATTC and 6-DOF ADC systems")
    bn.add_argument("--json", help="write the report as JSON")
    bn.add_argument("--duration", type=float, default=40.0, help="shipped uniaxial runs [s] [40]")
    bn.add_argument("--common-duration", type=float, default=5.0,
                    help="common 0.1 ms Jacobi step runs under the three masters [s] [5]")
    bn.add_argument("--sixdof-duration", type=float, default=40.0, help="6-DOF runs [s] [40]")
    bn.add_argument("--repeat", type=int, default=1,
                    help="runs of every case, in turn; each keeps its fastest (noise on a shared machine) [1]")
    bn.add_argument("-q", "--quiet", action="store_true")
    bn.set_defaults(func=cmd_bench)
    sw = sub.add_parser("sweep", help="a campaign (records x systems x parameter variations; studies: 6-DOF FRF "
                                      "under model errors, specimens with re-identification) on dask.distributed: "
                                      "one results table, failures reported, finished tasks skipped on a re-run")
    sw.add_argument("campaign", help="campaign .yaml (see campaigns/)")
    sw.add_argument("--scheduler", help="address of a running dask scheduler (default: a LocalCluster here)")
    sw.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes [2]")
    sw.add_argument("--out", help="results folder [results/sweep/<campaign name>]")
    sw.add_argument("-q", "--quiet", action="store_true")
    sw.set_defaults(func=cmd_sweep)
    rc = sub.add_parser("records", help="the shipped ground-motion records: one name per line (--details: "
                                         "duration, time step, PGA)")
    rc.add_argument("--details", action="store_true")
    rc.set_defaults(func=cmd_records)
    sy = sub.add_parser("systems", help="the shipped systems: one name per line (--details: components and the "
                                        ".ssd each name runs)")
    sy.add_argument("--details", action="store_true")
    sy.set_defaults(func=cmd_systems)
    s = sub.add_parser("specs", help="regenerate system_specs/ and fmus/*/README.md from the package")
    s.add_argument("--out")
    s.set_defaults(func=cmd_specs)
    return p


#: the commands that step models outside one master in this process (in worker processes, or directly):
#: their kernels are compiled (or loaded from the cache) first, with a line saying so when that takes a
#: noticeable time, so no run pauses unannounced at its first step. ``run`` is one master's, which
#: compiles only the kernels its components use (:meth:`shakefmu.cosim.master.Master._warm_kernels`).
SIMULATING = ("demo", "compare", "compare-6dof", "frf", "identify", "design", "sweep", "bench", "iterate")


def _warm(args):
    from .cosim import fused
    from .models import jit as _jit
    quiet = getattr(args, "quiet", False)
    fused.warm(None if quiet else (lambda line: print(line, file=sys.stderr, flush=True)))
    log.info("%s", _jit.status())


def _run(args):
    try:
        if getattr(args, "cmd", None) in SIMULATING:
            _warm(args)
        return args.func(args)
    except Interrupted as e:
        log.error("%s", e)
        return 143 if e.sigterm else 130
    except SimulationError as e:
        log.error("%s", e)
        return 3
    except ShakefmuError as e:
        log.error("%s", e)
        return 2
    except KeyboardInterrupt:
        log.error("interrupted")
        return 130
    except BrokenPipeError:  # the output piped into a reader that stopped (| head): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def main(argv=None):
    args = make_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    rc = _run(args)
    from .cosim import fmu
    if fmu.LOADED and argv is None:
        # pythonfmu 0.7's wrapper library tears down after the interpreter and corrupts the heap
        # ("corrupted double-linked list") in some exits. Everything is written and every FMU freed
        # by now, so leave without the C-level exit handlers.
        fmu.remove_extracted()
        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    return rc


if __name__ == "__main__":
    sys.exit(main())
