"""Command-line interface: ``shakefmu build | validate | run | demo | specs``."""
import argparse
import json
import logging
import sys
from pathlib import Path

from . import __version__
from .errors import ShakefmuError, SimulationError

log = logging.getLogger("shakefmu")


def _repo_dir():
    """The source checkout this package runs from, if any (for fmus/ and system_specs/)."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "system_specs").is_dir() else None


def cmd_build(args):
    from .fmi.build import build_all
    out = Path(args.out) if args.out else (_repo_dir() or Path.cwd()) / "fmus"
    for p in build_all(out, args.fmu or None):
        print(p)
    return 0


def cmd_validate(args):
    from .cosim.ssp import read_ssd
    from .fmi.build import validate_fmu
    root = _repo_dir() or Path.cwd()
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


def _report(res, plot=None):
    """Print metrics for a run whose system has a GroundMotion and a platform; write the plot."""
    import numpy as np
    from fmpy.util import read_csv
    from .metrics.tracking import tracking_metrics
    data = read_csv(res.csv)
    names = data.dtype.names
    ref = next((n for n in names if n.endswith(".a_ref")), None)
    meas = next((n for n in names if n.endswith(".at_m")), None)
    print(f"results: {res.csv} ({data.size} rows, {res.info.wall_s:.1f} s wall, "
          f"real-time factor {res.info.t_end / max(res.info.wall_s, 1e-9):.2f})")
    if not (ref and meas):
        return None
    t = data["time"]
    fs = 1.0 / float(np.median(np.diff(t)))
    m = tracking_metrics(data[ref], data[meas], fs)
    lim = {}
    for key, col in (("peak_xa_m", ".xa"), ("peak_va_m_s", ".va"), ("peak_Fa_N", ".Fa")):
        c = next((n for n in names if n.endswith(col)), None)
        if c:
            lim[key] = float(np.max(np.abs(data[c])))
    m.update(lim)
    print("tracking (measured vs reference table acceleration):")
    print(f"  time-domain RMS error   {m['rms_time_g']:.4f} g")
    print(f"  frequency-domain RMS    {m['rms_freq_g2hz']:.3e} g^2/Hz")
    print(f"  NRMS                    {m['nrms_pct']:.2f} %")
    print(f"  peak error              {m['peak_err_g']:.4f} g  (reference PGA {m['pga_ref_g']:.3f} g)")
    for k, v in lim.items():
        print(f"  {k:<23} {v:.4g}")
    if plot:
        from .plotting import plot_tracking
        plot_tracking(plot, t, data[ref], data[meas], title=f"{res.system.name}: reference vs measured")
        print(f"plot: {plot}")
    return m


def cmd_run(args):
    from .cosim.execution import run_system
    res = run_system(args.spec, record=args.record, stop_time=args.stop_time, out=args.out,
                     params=args.param or (), progress=not args.quiet)
    m = _report(res, plot=args.plot)
    if args.json and m is not None:
        Path(args.json).write_text(json.dumps(m, indent=2) + "\n")
    return 0


def cmd_demo(args):
    from .cosim.execution import run_system
    from .fmi.build import build_all
    from .systems import DEFAULT_RECORD, write_specs
    out = Path(args.out)
    print(f"building FMUs into {out / 'fmus'}")
    build_all(out / "fmus")
    spec = write_specs(out / "system_specs", fmu_dir="../fmus", names=["uniaxial_dfcs"])[0]
    rec = Path(args.record) if args.record else Path(__file__).parent / "data" / "records" / DEFAULT_RECORD
    print(f"running {spec.name} on {rec.name} for {args.stop_time} s")
    res = run_system(spec, record=rec, stop_time=args.stop_time, out=out / "uniaxial_dfcs.csv",
                     progress=not args.quiet)
    m = _report(res, plot=out / "uniaxial_dfcs.png")
    (out / "metrics.json").write_text(json.dumps({"record": rec.stem, "controller": "DFCS", **m}, indent=2) + "\n")
    return 0


def cmd_specs(args):
    from .fmi.docs import write_readmes
    from .systems import write_specs
    root = _repo_dir() or Path.cwd()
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
    b.set_defaults(func=cmd_build)
    v = sub.add_parser("validate", help="validate FMUs (fmpy) and system specs (SSP XSD); exit code = problems")
    v.add_argument("paths", nargs="*", help=".fmu / .ssd files (default: fmus/*.fmu and system_specs/*.ssd)")
    v.set_defaults(func=cmd_validate)
    r = sub.add_parser("run", help="run an SSP system")
    r.add_argument("spec", help=".ssd file")
    r.add_argument("--record", help="AT2 record for the GroundMotion component")
    r.add_argument("--stop-time", type=float, help="[s] (default: record length, else the spec's)")
    r.add_argument("--out", help="result CSV (default: results/<system>.csv)")
    r.add_argument("--param", action="append", metavar="COMP.NAME=VALUE", help="parameter override (repeatable)")
    r.add_argument("--plot", help="write a PNG of reference vs measured acceleration")
    r.add_argument("--json", help="write the metrics as JSON")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)
    d = sub.add_parser("demo", help="build, run Kobe 1995 on the uniaxial DFCS table, report and plot")
    d.add_argument("--out", default="shakefmu-demo", help="output folder [shakefmu-demo]")
    d.add_argument("--record", help="AT2 record (default: Kobe 1995 KJMA 000, shipped)")
    d.add_argument("--stop-time", type=float, default=30.0, help="[s] [30]")
    d.add_argument("-q", "--quiet", action="store_true")
    d.set_defaults(func=cmd_demo)
    s = sub.add_parser("specs", help="regenerate system_specs/ and fmus/*/README.md from the package")
    s.add_argument("--out")
    s.set_defaults(func=cmd_specs)
    return p


def main(argv=None):
    args = make_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except SimulationError as e:
        log.error("%s", e)
        if "interrupted" in str(e):
            return 130
        return 3
    except ShakefmuError as e:
        log.error("%s", e)
        return 2
    except KeyboardInterrupt:
        log.error("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
