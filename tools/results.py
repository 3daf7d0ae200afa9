"""Regenerate docs/results.md: the project's measured results, each section stamped with the date,
the commit, the machine and the commands that gave it.

Usage::

    python tools/results.py                      # every section (about 30 min on 2 cores)
    python tools/results.py --only table1 frf    # just these; the other sections are kept as they are
    python tools/results.py --list

Each section runs shakefmu's own commands (``shakefmu compare``, ``frf``, ``compare-6dof``, ``bench``,
``sweep``) in a scratch folder, reads their JSON and writes Markdown tables. A section that fails
leaves the file as it was and the tool exits non-zero.
"""
import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "results.md"
LABELS = ("X", "Y", "Z", "Rx", "Ry", "Rz")
DOFS = ("x", "y", "z", "rx", "ry", "rz")

HEAD = """# Measured results

Every table here is written by `python tools/results.py` (all sections, about 30 minutes on two
cores; `--only NAME ...` for some of them). Each section says when, at which commit, on what machine
and with which commands it was measured; what the numbers mean is in the
[README](../README.md), [the studies](studies.md) and [the design](design.md).
"""


def sh(cmd, cwd):
    """Run a shakefmu command; its console output goes to ours (progress), a failure stops the section."""
    print("$ " + " ".join(cmd), flush=True)
    r = subprocess.run([sys.executable, "-m", "shakefmu.cli", *cmd], cwd=cwd)
    if r.returncode != 0:
        raise SystemExit(f"results: 'shakefmu {' '.join(cmd)}' exited with {r.returncode}")


def shown(cmd, tmp):
    """The command as a reader would type it: without the scratch paths (and their options) or -q."""
    out, skip = [], False
    for k, c in enumerate(cmd):
        if skip or c == "-q":
            skip = False
            continue
        if c.startswith("--") and k + 1 < len(cmd) and cmd[k + 1].startswith(str(tmp)):
            skip = True
            continue
        out.append(c)
    return " ".join(out)


def load(path):
    return json.loads(Path(path).read_text())


def _md(rows):
    out = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows[1:]]
    return "\n".join(out)


# -- sections: each returns (commands as shown, Markdown body) ------------------------------------------

def table1(tmp):
    rows = [("plant", "ATTC better (time RMS)", "ATTC/DFCS median (range)", "ATTC NRMS median / max",
             "DFCS NRMS median", "ATTC better (PSD RMS)")]
    cmds = []
    for payload in (False, True):
        js = tmp / f"table1{'_payload' * payload}.json"
        cmd = ["compare", "--jobs", "2", "--json", str(js), "--out", str(tmp / "compare"), "-q"] + \
            (["--payload"] if payload else [])
        sh(cmd, tmp)
        cmds.append(shown(cmd, tmp))
        doc = load(js)
        s = doc["summary"]
        pairs = {}
        for r in doc["runs"]:
            if "error" not in r:
                pairs.setdefault(r["record"], {}).setdefault(r["controller"], r)
        both = [p for p in pairs.values() if "ATTC" in p and "DFCS" in p]
        freq = sum(p["ATTC"]["rms_freq_g2hz"] < p["DFCS"]["rms_freq_g2hz"] for p in both)
        dfcs = float(np.median([p["DFCS"]["nrms_pct"] for p in both]))
        rows.append(("250 kg, 3 Hz, 2 % specimen" if payload else "bare table",
                     f"{s['attc_better']} / {s['records']}",
                     f"{s['ratio_median']:.3f} ({s['ratio_min']:.3f}-{s['ratio_max']:.3f})",
                     f"{s['attc_nrms_median_pct']:.2f} % / {s['attc_nrms_max_pct']:.2f} %", f"{dfcs:.2f} %",
                     f"{freq} / {len(both)}"))
        if s["failed"]:
            rows.append(("failed runs", "; ".join(s["failed"]), "", "", "", ""))
    body = ("ATTC against DFCS on every shipped record, whole records, scored as Nakata 2010 Table 1 "
            "(time-domain RMS error and RMS of the PSD difference, 0-50 Hz band).\n\n" + _md(rows))
    return cmds, body


def coupling(tmp):
    from shakefmu.design.analytic import linear_ss, oil_column_mode
    from shakefmu.design.coupling import coupled_oil_column
    from shakefmu.models.hydraulics import ActuatorParams
    from shakefmu.models.uniaxial import UniaxialParams
    a, p = ActuatorParams(linear=True), UniaxialParams()
    f, z = oil_column_mode(linear_ss(a, p))
    rows = [("exchange step", "monolithic damping", "Jacobi", "Gauss-Seidel, platform first",
             "Jacobi, inputs extrapolated")]
    for h in (5e-4, 2.5e-4, 1e-4):
        zs = [coupled_oil_column(a, p, h, s)[1] for s in ("jacobi", "gauss-seidel", "jacobi-extrapolated")]
        rows.append((f"{1e3 * h:g} ms", f"{z:.4f}", *(f"{v:+.4f}" + (" (unstable)" if v < 0 else "") for v in zs)))
    body = (f"Damping ratio of the bare table's oil column ({f:.1f} Hz) with the actuator and the platform "
            "as two FMUs exchanging force and piston motion by zero-order hold: exact eigen-analysis of "
            "the sampled joint (`shakefmu.design.coupling`), which the co-simulated FMUs match "
            "(`tests/system/test_coupling.py`).\n\n" + _md(rows))
    return [], body


def _term(i, j):
    return f"h{i + 1}{j + 1}, {LABELS[j]} -> {LABELS[i]}"


def frf(tmp):
    js = tmp / "frf.json"
    cmd = ["frf", "sixdof_adc", "sixdof_tvc", "--jobs", "2", "--json", str(js), "--out", str(tmp / "frf"), "-q"]
    t0 = time.monotonic()
    sh(cmd, tmp)
    wall = time.monotonic() - t0
    doc = load(js)
    ms = {m["controller"]: m for m in doc["frf"]}
    rows = [("", *ms)]

    def worst(m):
        c = m["coupling_max_db"]
        return max(((c[i][j], i, j) for i in range(6) for j in range(6) if c[i][j] is not None))
    def bw(m):
        k = int(np.argmin(m["bandwidth_hz"]))
        return f"{'> ' if m['bandwidth_beyond_band'][k] else ''}{m['bandwidth_hz'][k]:.1f} Hz"
    rows.append(("-3 dB bandwidth, smallest of the six DOFs", *map(bw, ms.values())))
    rows.append(("largest tracking deviation over 1-50 Hz",
                 *(f"{min(m['diagonal_max_deviation_db']):.2f}-{max(m['diagonal_max_deviation_db']):.2f} dB"
                   for m in ms.values())))
    rows.append(("off-diagonal terms <= -20 dB (of 30)",
                 *(str(sum(v <= -20 for row in m["coupling_max_db"] for v in row if v is not None)) for m in ms.values())))
    rows.append(("worst off-diagonal term", *(f"{w[0]:+.1f} dB ({_term(w[1], w[2])})" for w in map(worst, ms.values()))))
    rows.append(("median off-diagonal term",
                 *(f"{doc['summary'][c]['coupling_median_db']:.1f} dB" for c in ms)))
    vs = doc["summary"].get("ADC_vs_TVC")
    more = (f"\n\nADC is below TVC on {vs['lower_in']} of {vs['terms']} off-diagonal terms, by "
            f"{vs['improvement_median_db']:.1f} dB in the median ({vs['improvement_min_db']:.1f} to "
            f"{vs['improvement_max_db']:.1f} dB).") if vs else ""
    exc = next(iter(ms.values()))["excitation"]
    body = (f"The 6-DOF closed-loop acceleration FRF matrix (ADC paper Figs. 8-9): each DOF in turn, "
            f"band-limited random acceleration {exc['band_hz'][0]:g}-{exc['band_hz'][1]:g} Hz, the default "
            f"duration per DOF, sensor noise on; coupling = max over 1-50 Hz of 20 log10 |h_ij| (translations "
            f"in g, rotations in rad/s2). Wall time for both systems: {wall:.0f} s.\n\n" + _md(rows) + more)
    return [shown(cmd, tmp)], body


def quakes(tmp):
    js = tmp / "quakes.json"
    cmd = ["compare-6dof", "--all", "--stop-time", "30", "--jobs", "2", "--json", str(js), "--out",
           str(tmp / "compare6"), "-q"]
    t0 = time.monotonic()
    sh(cmd, tmp)
    wall = time.monotonic() - t0
    doc = load(js)
    by = {}
    for r in doc["runs"]:
        if "error" not in r:
            by.setdefault(r["record"], {})[r["controller"]] = r
    both = [p for p in by.values() if "ADC" in p and "TVC" in p]
    rows = [("", *(f"{lab} [{'g' if k < 3 else 'rad/s2'}]" for k, lab in enumerate(LABELS)))]
    for c in ("ADC", "TVC"):
        rows.append((f"{c} RMS error, median", *(f"{np.median([p[c][f'rms_{d}'] for p in both]):.5f}" for d in DOFS)))
    s = doc["summary"]
    rows.append(("ADC / TVC, median", *(f"{s[f'adc_over_tvc_{d}_median']:.2f}" for d in DOFS)))
    rows.append((f"records where ADC is lower (of {len(both)})", *(str(s[f"adc_better_{d}"]) for d in DOFS)))
    lose = [f"{rec} ({', '.join(LABELS[k] for k, d in enumerate(DOFS) if p['ADC'][f'rms_{d}'] >= p['TVC'][f'rms_{d}'])})"
            for rec, p in sorted(by.items()) if "ADC" in p and "TVC" in p and
            any(p["ADC"][f"rms_{d}"] >= p["TVC"][f"rms_{d}"] for d in DOFS)]
    body = ("ADC against TVC on the shipped three-component stations (X and Y the two horizontal "
            "components, Z = 2/3 X as a stand-in), first 30 s; the rotations' reference is zero, so their "
            f"error is the parasitic rotation. Wall time: {wall:.0f} s.\n\n" + _md(rows) +
            (f"\n\nWhere ADC is not lower: {'; '.join(lose)}." if lose else "\n\nADC is lower on every record and DOF."))
    return [shown(cmd, tmp)], body


def bench(tmp):
    js = tmp / "bench.json"
    cmd = ["bench", "--repeat", "3", "--json", str(js)]
    sh(cmd, tmp)
    rep = load(js)
    names = {"uniaxial_a": "uniaxial ATTC as shipped (Gauss-Seidel, 0.25 ms joint, 2 kHz control, CSV streamed)",
             "uniaxial_d": "the same, in-process (shakefmu's own FMUs called without FMI)",
             "common_a": "(a) shakefmu's master, Jacobi at 0.1 ms, the uniaxial archive",
             "common_b": "(b) fmpy.ssp, the same archive and step", "common_c": "(c) libcosimpy, the same archive and step",
             "common_d": "(d) (a) in-process", "sixdof_a": "6-DOF ADC as shipped (11 FMUs)",
             "sixdof_d": "the same, in-process"}
    rows = [("case", "simulated [s]", "real-time factor", "us per step", "peak RSS [MB]")]
    for k, c in rep["cases"].items():
        name = names.get(k, k) + (f" ({c['path']})" if c.get("path", "").startswith("in-process") else "")
        rows.append((name, f"{c['sim_s']:g}", f"{c['rtf']:.3g}",
                     f"{c['us_per_step']:.1f}" if "us_per_step" in c else "", f"{c['peak_rss_mb']:.0f}"))
    u, s = rep["uniaxial"], rep["sixdof"]
    body = ("Each case in a fresh process, one after the other, each run three times and the fastest kept. The "
            "real-time factor is simulated time over the wall time of the whole run (instantiation, "
            "initialization, stepping).\n\n" + _md(rows) + "\n\n" + _md([
                ("ratio", "uniaxial", "6-DOF"),
                ("FMI-call ceiling: RTF if the FMUs did nothing (do-nothing pythonfmu FMU, "
                 f"{rep['call_floor_us']['us_per_call']:.2f} us per call)",
                 f"{u['rtf_ceiling_fmi_calls']:.3g}", f"{s['rtf_ceiling_fmi_calls']:.3g}"),
                ("RTF through FMI / ceiling", f"{u['rtf_over_ceiling']:.2f}", f"{s['rtf_over_ceiling']:.2f}"),
                ("RTF in-process / ceiling", f"{u['in_process_rtf_over_ceiling']:.2f}",
                 f"{s['in_process_rtf_over_ceiling']:.2f}"),
                ("wall (a) / (b) fmpy.ssp, (a) / (c) libcosimpy", f"{u['a_over_b']:.2f}, {u['a_over_c']:.2f}", ""),
                ("wall as shipped through FMI / in-process", f"{u['shipped_a_over_d']:.2f}", f"{s['a_over_d']:.2f}"),
                ("slowest instantiation of one FMU [ms]", f"{rep['instantiate_ms_max']:.0f}", "")]) +
            f"\n\nKernels: {rep['kernels']}.")
    return [shown(cmd, tmp)], body


def campaign(tmp):
    cmd = ["sweep", str(ROOT / "campaigns" / "table1.yaml"), "--workers", "2", "--out", str(tmp / "sweep")]
    shutil.rmtree(tmp / "sweep", ignore_errors=True)  # a re-run would skip the finished tasks: time them all
    t0 = time.monotonic()
    sh(cmd, tmp)
    wall = time.monotonic() - t0
    med = load(tmp / "sweep" / "report.json")["median"]
    rows = [("system", "median NRMS [%]", "median RMS error [g]")]
    for sname, m in med.items():
        rows.append((sname, f"{m['nrms_pct']:.2f}", f"{m['rms_time_g']:.5f}"))
    body = (f"`campaigns/table1.yaml`: every shipped record at full length under ATTC and under DFCS, on a "
            f"dask LocalCluster of two workers: {wall:.0f} s wall.\n\n" + _md(rows))
    return [shown(cmd, tmp).replace(str(ROOT) + "/", "")], body


def iterate(tmp):
    cmds, rows = [], [("system", "sensor noise", "median NRMS per run [%] (0: single pass)", "median best run",
                       "median best / single",
                       "median accelerometer floor [%]", "median non-repeatable part [%]",
                       "median true-acceleration NRMS per run [%]")]
    uni = [("uniaxial_attc", "as shipped", []), ("uniaxial_dfcs", "as shipped", []),
           ("uniaxial_dfcs", "none", ["--param", "platform.noise_xa=0", "--param", "platform.noise_at=0"])]
    t0 = time.monotonic()
    per = {}
    for k, (system, noise, extra) in enumerate(uni):
        js = tmp / f"iterate_{k}.json"
        cmd = ["iterate", system, "--all", "--jobs", "2", *extra, "--json", str(js), "--out", str(tmp / f"it{k}"), "-q"]
        sh(cmd, tmp)
        cmds.append(shown(cmd, tmp))
        doc = load(js)
        s = doc["summary"]
        per[(system, noise)] = doc["runs"]
        f = lambda x: f"{x:.3g}" if x is not None else "-"  # noqa: E731
        rows.append((system, noise, " -> ".join(f(m[0]) for m in s["median_nrms_pct"]), f(s["median_best_nrms_pct"][0]),
                     f"{s['median_best_ratio'][0]:.3f}",
                     f(s["median_floor_pct"]), f(s["median_random_pct"][0]),
                     " -> ".join(f(x) for x in s["median_true_nrms_pct"])))
    six = ["northridge_1994_RSN1084_SCS052", "chichi_1999_RSN1512_TCU078-E", "imperialvalley_1979_RSN181_H-E06140"]
    js = tmp / "iterate_6dof.json"
    cmd = ["iterate", "sixdof_adc", *[a for r in six for a in ("--record", r)], "--jobs", "2", "--json", str(js),
           "--out", str(tmp / "it6"), "-q"]
    sh(cmd, tmp)
    cmds.append(shown(cmd, tmp))
    wall = time.monotonic() - t0
    rows6 = [("record", "X NRMS per run [%]", "Y", "Z", "best run", "non-repeatable part X / Y / Z [%]")]
    for r in load(js)["runs"]:
        if "error" in r:
            rows6.append((r["record"], r["error"], "", "", "", ""))
            continue
        rows6.append((r["record"], *(" -> ".join(f"{m[j]:.3g}" for m in r["nrms_pct"]) for j in range(3)),
                      str(r["best_run"]), " / ".join(f"{x:.3g}" for x in r["random_pct"])))
    body = ("Offline drive iteration (`shakefmu iterate`): the single pass, then three corrected runs "
            "(relaxation gain 0.8, halved after a run that came out worse; each correction starts from the "
            "best drive so far), each a full co-simulation with its own noise seed; the single pass is "
            "run twice to measure the error's non-repeatable part, which the correction leaves alone. "
            "Uniaxial: every shipped record, whole; NRMS of the measured table acceleration against the "
            "record's reference in the 0-50 Hz band; the accelerometer floor is the NRMS its noise alone "
            "gives; the true-acceleration NRMS is the simulation's noise-free table acceleration, which a "
            f"lab cannot see. Wall time: {wall:.0f} s.\n\n" + _md(rows) +
            "\n\n6-DOF ADC, three stations, whole records (control-point acceleration, noise-free in the "
            "simulation; the non-repeatable part is the table's response to the actuator sensors' noise):"
            "\n\n" + _md(rows6))
    return cmds, body


SECTIONS = {"table1": ("ATTC vs DFCS on every shipped record (Nakata 2010 Table 1)", table1),
            "coupling": ("The actuator-platform joint: damping by exchange step", coupling),
            "frf": ("6-DOF FRF matrix: bandwidth and coupling, ADC vs TVC", frf),
            "quakes": ("6-DOF earthquakes: ADC vs TVC, RMS error per DOF", quakes),
            "bench": ("Speed (`shakefmu bench`)", bench),
            "campaign": ("A campaign on two workers", campaign),
            "iterate": ("Drive iteration: what a second, third and fourth run take away", iterate)}


def _stamp(wall):
    sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                           text=True).stdout.strip()
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return (f"Measured {when} at commit `{sha or 'unknown'}`{' with uncommitted changes' if dirty else ''}, "
            f"{os.cpu_count()} CPUs, Python {platform.python_version()}, in {wall:.0f} s.")


def _split(text):
    """{name: block} of the sections already in the file."""
    return {m.group(1): m.group(0) for m in re.finditer(r"<!-- section (\w+) -->.*?<!-- end \1 -->", text, re.S)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="+", choices=list(SECTIONS), help="regenerate these sections only")
    ap.add_argument("--list", action="store_true", help="list the sections")
    ap.add_argument("--out", default=str(DOC), help=f"the file to write [{DOC.relative_to(ROOT)}]")
    ap.add_argument("--keep", metavar="DIR", help="keep each section's outputs (JSON, plots) in DIR/<section>")
    a = ap.parse_args(argv)
    if a.list:
        for k, (title, _) in SECTIONS.items():
            print(f"{k:<10} {title}")
        return 0
    out = Path(a.out)
    have = _split(out.read_text()) if out.is_file() else {}
    for name in a.only or list(SECTIONS):
        title, fn = SECTIONS[name]
        t0 = time.monotonic()
        if a.keep:
            work = Path(a.keep).resolve() / name
            work.mkdir(parents=True, exist_ok=True)
            cmds, body = fn(work)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                cmds, body = fn(Path(tmp))
        stamp = _stamp(time.monotonic() - t0)
        runs = ("It runs:\n\n" + "\n".join(f"    shakefmu {c}" for c in cmds)) if cmds else \
            "It calls the library directly."
        have[name] = (f"<!-- section {name} -->\n## {title}\n\n{stamp} Regenerate with `python tools/results.py "
                      f"--only {name}`. {runs}\n\n{body}\n<!-- end {name} -->")
        text = HEAD + "".join(f"\n{have[k]}\n" for k in SECTIONS if k in have)
        out.write_text(text)  # after every section, so a long run keeps what it has measured
        print(f"results: {name} written to {out}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
