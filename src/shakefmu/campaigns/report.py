"""A campaign's summary from its results table: medians per system (report.json, report.md) and
the plots each study reads best in."""
import json
import math
from pathlib import Path

from .spec import BASE, read_results


def _num(row, k):
    try:
        v = float(row[k])
    except (KeyError, TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _numeric_columns(rows):
    skip = set(BASE) | {"coupling_db", "lin_coupling_db", "reidentified"}
    return [k for k in rows[0] if k not in skip and any(_num(r, k) is not None for r in rows)]


def report(results, out_dir):
    """Summaries of the successful rows: per system the median of each metric (report.json), a
    Markdown table (report.md) and plots -- the RMS error per record (report.png); for a specimen
    study the NRMS over specimen mass and frequency with and without re-identification
    (report_specimen.png); for a 6-DOF Monte-Carlo the spread of coupling and tracking over the
    samples and what drives it (report_robustness.png)."""
    every = list(read_results(Path(results)).values())
    rows = [r for r in every if r["status"] == "ok"]
    if not rows:
        return None
    import numpy as np
    out = Path(out_dir)
    failed = [r for r in every if r["status"] != "ok"]
    systems = sorted({r["system"] for r in rows})
    metrics = _numeric_columns(rows)
    med = {s: {m: float(np.median(v)) for m in metrics
               if (v := [x for r in rows if r["system"] == s if (x := _num(r, m)) is not None])}
           for s in systems}
    doc = {"median": med, "rows": len(rows)}
    lines = [f"# {out.name}: {len(rows)} successful runs", ""]
    if "specimen_mass_kg" in rows[0]:
        doc["specimen"] = _specimen_report(rows, out, lines)
    elif "coupling_db" in rows[0]:
        doc["robustness"] = _robustness_report(rows, out, lines)
    elif _attc_dfcs_pairs(rows):
        doc["drift"] = _drift_report(rows, out, lines)
    else:
        _records_plot(rows, out, results)
        lines += ["| system | " + " | ".join(metrics) + " |", "|---" * (len(metrics) + 1) + "|"]
        lines += [f"| {s} | " + " | ".join(f"{med[s].get(m, float('nan')):.4g}" for m in metrics) + " |"
                  for s in systems]
        lines += ["", "Medians over all runs of each system."]
    if failed:
        lines += [f"## {len(failed)} failed run(s)", ""]
        lines += [f"- {r['system']} / {r['record']} {r['params']}: {r['error']}" for r in failed]
        doc["failed"] = [{k: r[k] for k in ("id", "system", "record", "params", "error")} for r in failed]
    (out / "report.json").write_text(json.dumps(doc, indent=2) + "\n")
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return med


def _records_plot(rows, out, results):
    import numpy as np
    from ..plotting import subplots
    systems = sorted({r["system"] for r in rows})
    records = sorted({r["record"] for r in rows})
    key = "rms_time_g" if "rms_time_g" in rows[0] else "rms_x"
    fig, ax = subplots(figsize=(min(16.0, max(6.0, 0.5 * len(records) + 2.0)), 4.5))
    width = 0.8 / len(systems)
    for j, s in enumerate(systems):
        vals = [np.median([float(r[key]) for r in rows if r["system"] == s and r["record"] == rec] or
                          [np.nan]) for rec in records]
        ax.bar(np.arange(len(records)) + j * width, vals, width, label=s)
    ax.set_xticks(np.arange(len(records)) + 0.4 - width / 2, records, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("RMS tracking error [g]" + ("" if key == "rms_time_g" else " in X"))
    ax.set_title(f"{Path(results).parent.name}: median over the variations of each record")
    ax.legend(fontsize=8, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(out / "report.png", dpi=120)


def _specimen_report(rows, out, lines):
    """NRMS per (system, re-identified, mass, frequency); the plot and the table."""
    import numpy as np
    from ..plotting import subplots
    systems = sorted({r["system"] for r in rows})
    masses = sorted({float(r["specimen_mass_kg"]) for r in rows})
    freqs = sorted({float(r["specimen_freq_hz"]) for r in rows if r["specimen_freq_hz"] not in ("", None)})
    table = {}
    for r in rows:
        f = _num(r, "specimen_freq_hz")
        table[(r["system"], r["reidentified"] == "True", float(r["specimen_mass_kg"]), f)] = float(r["nrms_pct"])

    def val(s, reid, m, f):
        return table.get((s, reid, m, None if m == 0 else f), float("nan"))
    fig, ax = subplots(len(systems), 2, figsize=(12, 4.2 * len(systems)), squeeze=False, sharey=True)
    for i, s in enumerate(systems):
        for j, reid in enumerate((False, True)):
            a = ax[i, j]
            for m in masses:
                y = [val(s, reid, m, f) for f in freqs]
                if m == 0:
                    a.axhline(y[0], color="k", ls="--", lw=0.8, label="bare table")
                else:
                    a.plot(freqs, y, "o-", label=f"{m:g} kg")
            a.set_xscale("log")
            a.set_xlabel("specimen fixed-base frequency [Hz]")
            a.set_ylabel("NRMS acceleration error [%]")
            a.set_title(f"{s}: {'re-identified and re-designed' if reid else 'designed for the bare table'}",
                        fontsize=10)
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=8)
    fig.suptitle("Specimen on the uniaxial table: tracking error over specimen mass and frequency")
    fig.tight_layout()
    fig.savefig(out / "report_specimen.png", dpi=110)
    summary = {}
    for s in systems:
        lines += [f"## {s}: NRMS [%], designed for the bare table / re-identified", "",
                  "| mass [kg] | " + " | ".join(f"{f:g} Hz" for f in freqs) + " |",
                  "|---" * (len(freqs) + 1) + "|"]
        for m in masses:
            cells = [f"{val(s, False, m, f):.2f} / {val(s, True, m, f):.2f}" for f in freqs]
            lines.append(f"| {m:g} | " + " | ".join(cells) + " |")
        pairs = [(val(s, False, m, f), val(s, True, m, f)) for m in masses if m > 0 for f in freqs]
        pairs = [(a, b) for a, b in pairs if np.isfinite(a) and np.isfinite(b)]
        if pairs:
            worst = max(pairs, key=lambda p: p[0])
            summary[s] = {"nrms_bare_design_median_pct": float(np.median([a for a, _ in pairs])),
                          "nrms_reidentified_median_pct": float(np.median([b for _, b in pairs])),
                          "nrms_bare_design_worst_pct": worst[0], "nrms_reidentified_at_that_case_pct": worst[1],
                          "reidentification_better_in": int(sum(b < a for a, b in pairs)), "cases": len(pairs)}
            lines += ["", f"Re-identification lowers the NRMS in {summary[s]['reidentification_better_in']} of "
                          f"{len(pairs)} specimen cases; median {summary[s]['nrms_bare_design_median_pct']:.2f} % -> "
                          f"{summary[s]['nrms_reidentified_median_pct']:.2f} %.", ""]
    return summary


def _attc_dfcs_pairs(rows):
    """{variation: (ATTC row, DFCS row)} when the rows are one ATTC and one DFCS system run on the
    same variations of a grid (a drift campaign); else {}."""
    systems = sorted({r["system"] for r in rows})
    if len(systems) != 2 or not any("attc" in s for s in systems) or not any("dfcs" in s for s in systems):
        return {}
    a = next(s for s in systems if "attc" in s)
    pairs = {}
    for r in rows:
        key = (r["record"], json.dumps(json.loads(r["params"]), sort_keys=True))
        pairs.setdefault(key, {})["attc" if r["system"] == a else "dfcs"] = r
    pairs = {k: (v["attc"], v["dfcs"]) for k, v in pairs.items() if len(v) == 2}
    varied = {k for key in pairs for k in json.loads(key[1])}
    return pairs if len(pairs) >= 2 and varied else {}


def _drift_report(rows, out, lines):
    """How far the table can drift from the model both controllers were designed for before ATTC
    loses to DFCS: the ATTC/DFCS ratio of the RMS tracking error at every grid point (median over
    records), as a map over the two parameters varied most (a line for one), with ratio = 1 drawn
    and the crossings listed."""
    import numpy as np
    from ..plotting import subplots
    pairs = _attc_dfcs_pairs(rows)
    ratio = {}
    for (rec, params), (ra, rd) in pairs.items():
        a, d = _num(ra, "rms_time_g"), _num(rd, "rms_time_g")
        if a is not None and d:
            ratio.setdefault(params, []).append(a / d)
    points = [(json.loads(k), float(np.median(v))) for k, v in ratio.items()]
    # the parameters the grid varies, most values first (fixed ones, like the noise seed, are no axis)
    axes_ = sorted((k for k in {k for p, _ in points for k in p} if len({p.get(k) for p, _ in points}) > 1),
                   key=lambda k: -len({p.get(k) for p, _ in points}))
    lines += ["## ATTC / DFCS RMS tracking error over the drift grid (median over records; < 1: ATTC better)", "",
              "| " + " | ".join(axes_) + " | ATTC/DFCS |", "|---" * (len(axes_) + 1) + "|"]
    points = [({k: p[k] for k in axes_ if k in p}, r) for p, r in points]
    for p, r in sorted(points, key=lambda x: [x[0].get(k, 0) for k in axes_]):
        lines.append("| " + " | ".join(f"{p.get(k, '-'):g}" if isinstance(p.get(k), (int, float)) else str(p.get(k, "-"))
                                       for k in axes_) + f" | {r:.3f} |")
    worse = [p for p, r in points if r >= 1.0]
    lines += ["", f"ATTC better at {len(points) - len(worse)} of {len(points)} grid points"
              + (": DFCS at least as good at " + "; ".join(", ".join(f"{k}={v:g}" for k, v in p.items()) for p in worse)
                 if worse else "."), ""]
    crossings = []  # one varied parameter: where the ratio crosses 1, interpolated linearly
    if len(axes_) == 1:
        pts = sorted(points, key=lambda x: x[0][axes_[0]])
        for (p0, r0), (p1, r1) in zip(pts, pts[1:]):
            if (r0 - 1.0) * (r1 - 1.0) < 0:
                x0, x1 = p0[axes_[0]], p1[axes_[0]]
                crossings.append(x0 + (1.0 - r0) * (x1 - x0) / (r1 - r0))
        if crossings:
            lines += [f"ATTC/DFCS crosses 1 at {axes_[0]} = " + ", ".join(f"{x:.5g}" for x in crossings)
                      + " (linear between grid points)", ""]
    fig, ax = subplots(figsize=(7.5, 5.5))
    if len(axes_) >= 2:
        kx, ky = axes_[0], axes_[1]
        xs = sorted({p[kx] for p, _ in points})
        ys = sorted({p[ky] for p, _ in points})
        Z = np.full((len(ys), len(xs)), np.nan)
        for p, r in points:
            Z[ys.index(p[ky]), xs.index(p[kx])] = r
        im = ax.pcolormesh(xs, ys, Z, shading="nearest", cmap="RdYlGn_r", vmin=0.0, vmax=2.0)
        fig.colorbar(im, ax=ax, label="ATTC / DFCS RMS error")
        if np.nanmin(Z) < 1.0 < np.nanmax(Z):
            ax.contour(xs, ys, Z, levels=[1.0], colors="k", linewidths=1.5)
        for p, r in points:
            ax.annotate(f"{r:.2f}", (p[kx], p[ky]), ha="center", va="center", fontsize=8)
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
    else:
        kx = axes_[0]
        pts = sorted(points, key=lambda x: x[0][kx])
        ax.plot([p[kx] for p, _ in pts], [r for _, r in pts], "o-")
        ax.axhline(1.0, color="k", ls=":")
        for x in crossings:
            ax.axvline(x, color="r", lw=0.8)
            ax.annotate(f"{x:.4g}", (x, 1.0), textcoords="offset points", xytext=(4, 6), fontsize=8, color="r")
        ax.set_xlabel(kx)
        ax.set_ylabel("ATTC / DFCS RMS error")
        ax.grid(alpha=0.3)
    ax.set_title("Drift from the design model, both designs kept: ATTC / DFCS (1 = the line where DFCS catches up)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "report_drift.png", dpi=110)
    return {"points": [{**p, "attc_over_dfcs": r} for p, r in points], "attc_better": len(points) - len(worse),
            "grid_points": len(points), "crossings": crossings}


def _robustness_report(rows, out, lines):
    """Spread of coupling and tracking over the Monte-Carlo samples per system; per sample, how the
    first system's coupling compares with the second's (ADC vs TVC); what drives the coupling."""
    import numpy as np
    from ..plotting import subplots
    systems = sorted({r["system"] for r in rows})
    keys = ["coupling_rot_trans_db", "coupling_worst_db", "coupling_median_db", "lin_coupling_rot_trans_db",
            "rms_x", "rms_y", "rms_z", "rms_rx", "rms_ry", "rms_rz", "bandwidth_min_trans_hz", "diagonal_dev_max_db"]
    nominal = {r["system"]: r for r in rows if json.loads(r["params"]).get("sample") == "nominal"}
    samples = [r for r in rows if json.loads(r["params"]).get("sample") != "nominal"]
    summary = {}
    for s in systems:
        sel = [r for r in samples if r["system"] == s]
        summary[s] = {"samples": len(sel)}
        lines += [f"## {s}: {len(sel)} samples", "", "| metric | nominal | median | min | max |", "|---|---|---|---|---|"]
        for k in keys:
            v = [x for r in sel if (x := _num(r, k)) is not None]
            nv = _num(nominal[s], k) if s in nominal else None
            if not v:
                continue
            summary[s][k] = {"nominal": nv, "median": float(np.median(v)), "min": min(v), "max": max(v)}
            lines.append(f"| {k} | {'-' if nv is None else f'{nv:.4g}'} | {np.median(v):.4g} | {min(v):.4g} | "
                         f"{max(v):.4g} |")
        lines.append("")
    # per sample: the first system against each other one, on the 30 off-diagonal terms
    by_sample = {}
    for r in rows:
        by_sample.setdefault(json.dumps(json.loads(r["params"]), sort_keys=True), {})[r["system"]] = r
    a, others = systems[0], systems[1:]
    for b in others:
        lower, med_impr = [], []
        for pair in by_sample.values():
            if a in pair and b in pair:
                ca, cb = (np.array(json.loads(pair[x]["coupling_db"]), dtype=float) for x in (a, b))
                off = ~np.eye(6, dtype=bool)
                d = (cb - ca)[off]
                lower.append(float(np.mean(d > 0)))
                med_impr.append(float(np.median(d)))
        if lower:
            summary[f"{a}_vs_{b}"] = {"pairs": len(lower), "lower_fraction_median": float(np.median(lower)),
                                      "lower_fraction_min": min(lower), "improvement_median_db": float(np.median(med_impr)),
                                      "improvement_min_db": min(med_impr)}
            lines += [f"{a} below {b}, per sample on the 30 off-diagonal terms: median fraction "
                      f"{np.median(lower):.2f} (worst sample {min(lower):.2f}); median improvement "
                      f"{np.median(med_impr):.1f} dB (worst sample {min(med_impr):.1f} dB), {len(lower)} samples.", ""]
    # what drives the rotation-from-translation coupling: the drawn parameters by rank correlation
    from scipy.stats import spearmanr
    drawn = sorted({k for r in samples for k in json.loads(r["params"]) if k != "sample"})
    drivers = {}
    for s in systems:
        sel = [r for r in samples if r["system"] == s]
        y = [_num(r, "coupling_rot_trans_db") for r in sel]
        for k in drawn:
            x = [json.loads(r["params"]).get(k) for r in sel]
            if len(set(x)) > 2 and None not in y:
                drivers.setdefault(k, {})[s] = float(spearmanr(x, y).statistic)
    top = sorted(drivers, key=lambda k: -max(abs(v) for v in drivers[k].values()))[:4]
    summary["drivers_spearman"] = {k: drivers[k] for k in top}
    fig, ax = subplots(2, 4, figsize=(18, 8))
    for k, a_ in zip(("coupling_rot_trans_db", "coupling_worst_db", "lin_coupling_rot_trans_db", "coupling_median_db"),
                     ax[0]):
        data = [[x for r in samples if r["system"] == s if (x := _num(r, k)) is not None] for s in systems]
        a_.boxplot(data)
        a_.set_xticks(range(1, len(systems) + 1), systems)
        for i, s in enumerate(systems):
            if s in nominal and _num(nominal[s], k) is not None:
                a_.plot(i + 1, _num(nominal[s], k), "r*", ms=12, label="nominal" if i == 0 else None)
        a_.axhline(-20, color="k", ls=":", lw=0.8)
        a_.set_title(k.replace("_", " ") + " [dB]", fontsize=9)
        a_.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    for k, a_ in zip(top, ax[1]):
        for s in systems:
            sel = [r for r in samples if r["system"] == s]
            a_.plot([json.loads(r["params"])[k] for r in sel], [_num(r, "coupling_rot_trans_db") for r in sel], "o",
                    label=f"{s} (rho {drivers[k].get(s, float('nan')):+.2f})")
        a_.set_xlabel(k)
        a_.set_ylabel("rotation-from-translation coupling [dB]")
        a_.legend(fontsize=8)
        a_.grid(alpha=0.3)
    for a_ in ax[1][len(top):]:
        a_.axis("off")
    fig.suptitle("Model errors, designs kept nominal: coupling over the Monte-Carlo samples (box), nominal "
                 "(star), and the parameters it follows most (Spearman rho)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "report_robustness.png", dpi=100)
    if top:
        lines += ["Parameters the rotation-from-translation coupling follows most (Spearman rank correlation): "
                  + "; ".join(f"{k}: " + ", ".join(f"{s} {v:+.2f}" for s, v in drivers[k].items()) for k in top), ""]
    return summary
